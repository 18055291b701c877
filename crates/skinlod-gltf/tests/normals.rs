//! Normals rebuilt by the crease-angle rule: hard edges that split vertices only in their
//! normal are recognised, dropped before simplification and rebuilt on export.

mod common;

use common::{AnimSpec, Bin, Scratch};
use glam::DVec3;
use serde_json::{json, Value};
use skinlod::{simplify, Method, SimplifyOptions, SkinnedMesh, Target};
use skinlod_gltf::{AttributeKind, LoadOptions, NormalPolicy, Part};

const SEGMENTS: usize = 16;
const RINGS: usize = 8;

/// How the test cylinder's normals are made.
#[derive(Clone, Copy)]
enum Normals {
    /// Radial on the side, +-Y on the caps: what the crease rule gives at any angle between
    /// the side's 22.5 degrees and the rim's 90.
    HardRim,
    /// HardRim with every side normal tilted by a pseudo-random 15-30 degrees: authored
    /// normals that no crease angle reproduces.
    Authored,
}

/// A closed, capped cylinder of radius 0.5 from y = 0 to y = 2, skinned to two joints (the
/// second at y = 1, bending about Z in a clip), with the caps split from the side at the rim
/// by their normals only. With `tangents`, every vertex also has a TANGENT.
fn cylinder(normals: Normals, tangents: bool) -> (Value, Vec<u8>) {
    let mut pos: Vec<[f32; 3]> = Vec::new();
    let mut nrm: Vec<[f32; 3]> = Vec::new();
    let mut tris: Vec<[u16; 3]> = Vec::new();
    let ring = |i: usize, j: usize| {
        let a = std::f64::consts::TAU * j as f64 / SEGMENTS as f64;
        let y = 2.0 * i as f64 / RINGS as f64;
        (
            DVec3::new(0.5 * a.cos(), y, 0.5 * a.sin()),
            DVec3::new(a.cos(), 0.0, a.sin()),
        )
    };
    let mut tilt = 0x2545F491u32;
    let push = |p: DVec3, n: DVec3, pos: &mut Vec<[f32; 3]>, nrm: &mut Vec<[f32; 3]>| {
        pos.push(p.as_vec3().to_array());
        nrm.push(n.normalize().as_vec3().to_array());
        (pos.len() - 1) as u16
    };
    // Outward winding: flip a triangle whose normal points inwards.
    let tri = |t: [u16; 3], out: DVec3, pos: &[[f32; 3]], tris: &mut Vec<[u16; 3]>| {
        let p = t.map(|i| glam::Vec3::from(pos[i as usize]).as_dvec3());
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        tris.push(if n.dot(out) >= 0.0 {
            t
        } else {
            [t[0], t[2], t[1]]
        });
    };
    let mut side = vec![vec![0u16; SEGMENTS]; RINGS + 1];
    for (i, row) in side.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            let (p, mut n) = ring(i, j);
            if let Normals::Authored = normals {
                tilt = tilt.wrapping_mul(1_103_515_245).wrapping_add(12345);
                let angle = (15.0 + 15.0 * ((tilt >> 8) as f64 / (1u32 << 24) as f64)).to_radians();
                n = n * angle.cos() + DVec3::Y * angle.sin();
            }
            *v = push(p, n, &mut pos, &mut nrm);
        }
    }
    for i in 0..RINGS {
        for j in 0..SEGMENTS {
            let k = (j + 1) % SEGMENTS;
            let out = ring(i, j).1 + ring(i, k).1;
            tri(
                [side[i][j], side[i + 1][j], side[i + 1][k]],
                out,
                &pos,
                &mut tris,
            );
            tri(
                [side[i][j], side[i + 1][k], side[i][k]],
                out,
                &pos,
                &mut tris,
            );
        }
    }
    for (i, up) in [(0usize, -1.0f64), (RINGS, 1.0)] {
        let n = DVec3::Y * up;
        let centre = push(
            DVec3::new(0.0, 2.0 * i as f64 / RINGS as f64, 0.0),
            n,
            &mut pos,
            &mut nrm,
        );
        let rim: Vec<u16> = (0..SEGMENTS)
            .map(|j| push(ring(i, j).0, n, &mut pos, &mut nrm))
            .collect();
        for j in 0..SEGMENTS {
            tri(
                [centre, rim[j], rim[(j + 1) % SEGMENTS]],
                n,
                &pos,
                &mut tris,
            );
        }
    }

    let mut bin = Bin::default();
    let flat_pos: Vec<f32> = pos.iter().flatten().copied().collect();
    let p = bin.floats(
        &flat_pos,
        3,
        "VEC3",
        json!({"min": [-0.5, 0.0, -0.5], "max": [0.5, 2.0, 0.5]}),
    );
    let flat_nrm: Vec<f32> = nrm.iter().flatten().copied().collect();
    let n = bin.floats(&flat_nrm, 3, "VEC3", json!({}));
    let joints: Vec<u8> = pos.iter().flat_map(|_| [0u8, 1, 0, 0]).collect();
    let j = bin.accessor(&joints, pos.len(), 5121, "VEC4", json!({}));
    let w: Vec<f32> = pos
        .iter()
        .flat_map(|p| {
            let b = (p[1] - 0.5).clamp(0.0, 1.0);
            [1.0 - b, b, 0.0, 0.0]
        })
        .collect();
    let w = bin.floats(&w, 4, "VEC4", json!({}));
    let idx: Vec<u8> = tris
        .iter()
        .flatten()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let i = bin.accessor(&idx, 3 * tris.len(), 5123, "SCALAR", json!({}));
    let times: Vec<f32> = (0..5).map(|k| k as f32 * 0.25).collect();
    let values: Vec<f32> = times
        .iter()
        .flat_map(|t| {
            let h = (t * 70.0f32).to_radians() / 2.0;
            [0.0, 0.0, h.sin(), h.cos()]
        })
        .collect();
    let mut attributes = json!({"POSITION": p, "NORMAL": n, "JOINTS_0": j, "WEIGHTS_0": w});
    if tangents {
        let t: Vec<f32> = pos.iter().flat_map(|_| [1.0, 0.0, 0.0, 1.0]).collect();
        attributes["TANGENT"] = json!(bin.floats(&t, 4, "VEC4", json!({})));
    }
    let primitive = json!({"attributes": attributes, "indices": i});
    let anim = AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times,
        values,
    };
    let doc = common::two_joint_doc(&mut bin, "cylinder", primitive, Some(anim));
    (doc, bin.data)
}

fn write(scratch: &Scratch, name: &str, normals: Normals, tangents: bool) -> std::path::PathBuf {
    let (doc, bin) = cylinder(normals, tangents);
    let path = scratch.path(name);
    common::write_glb(&path, &doc, &bin);
    path
}

fn load(
    path: &std::path::Path,
    normals: NormalPolicy,
    crease_angle: Option<f64>,
) -> skinlod_gltf::Asset {
    skinlod_gltf::load_with(
        path,
        &LoadOptions {
            normals,
            crease_angle,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Each corner's (position, unit normal) as written: the part loaded with normals kept.
fn corner_normals(part: &Part) -> Vec<[(DVec3, DVec3); 3]> {
    let col = part
        .layout
        .find(&AttributeKind::Normal)
        .expect("normals written");
    let m = &part.mesh;
    m.triangles
        .iter()
        .map(|t| {
            t.map(|w| {
                let r = &m.attributes.row(w as usize)[col.offset..col.offset + 3];
                let n = DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64).normalize();
                (m.positions[m.wedge_vertex[w as usize] as usize], n)
            })
        })
        .collect()
}

fn static_lod(m: &SkinnedMesh, ratio: f64) -> SkinnedMesh {
    static_lod_with(m, ratio, skinlod::Seams::default())
}

fn static_lod_with(m: &SkinnedMesh, ratio: f64, seams: skinlod::Seams) -> SkinnedMesh {
    let o = SimplifyOptions {
        method: Method::Static,
        seams,
        ..SimplifyOptions::default()
    };
    simplify(m, &[], Target::Ratio(ratio), &o).unwrap()
}

#[test]
fn hard_edges_split_only_by_normals_are_recognised() {
    let s = Scratch::new("normals-detect");
    let path = write(&s, "hard.glb", Normals::HardRim, false);
    let auto = load(&path, NormalPolicy::Auto, None);
    let angle = auto.parts[0].primitives[0]
        .rebuilt_normals
        .expect("rebuilt");
    assert!(
        angle > 22.5 && angle < 90.0,
        "inferred crease angle {angle}"
    );
    // The normals are no longer wedge attributes, so the rim is not a seam: one wedge per
    // vertex.
    let m = &auto.parts[0].mesh;
    assert_eq!(m.wedge_vertex.len(), m.vertex_count());

    let kept = load(&path, NormalPolicy::Keep, None);
    assert_eq!(kept.parts[0].primitives[0].rebuilt_normals, None);
    assert!(kept.parts[0].mesh.wedge_vertex.len() > kept.parts[0].mesh.vertex_count());

    let authored = write(&s, "authored.glb", Normals::Authored, false);
    let a = load(&authored, NormalPolicy::Auto, None);
    assert_eq!(
        a.parts[0].primitives[0].rebuilt_normals, None,
        "authored normals are kept"
    );
    let forced = load(&authored, NormalPolicy::Rebuild, Some(40.0));
    assert_eq!(forced.parts[0].primitives[0].rebuilt_normals, Some(40.0));

    // Tangents would no longer match rebuilt normals: such primitives keep theirs.
    let tangent = write(&s, "tangent.glb", Normals::HardRim, true);
    let t = load(&tangent, NormalPolicy::Rebuild, None);
    assert_eq!(t.parts[0].primitives[0].rebuilt_normals, None);
}

#[test]
fn unsimplified_export_reproduces_the_input_normals() {
    let s = Scratch::new("normals-roundtrip");
    let path = write(&s, "hard.glb", Normals::HardRim, false);
    let input = load(&path, NormalPolicy::Keep, None);
    let asset = load(&path, NormalPolicy::Auto, None);
    let out = s.path("out.glb");
    skinlod_gltf::save(&asset, &[(0, &asset.parts[0].mesh)], &out).unwrap();
    let back = load(&out, NormalPolicy::Keep, None);
    let expected = corner_normals(&input.parts[0]);
    let got = corner_normals(&back.parts[0]);
    assert_eq!(expected.len(), got.len());
    // Same triangles in the same order; every corner's normal within 0.01 degrees.
    for (e, g) in expected.iter().zip(&got) {
        for k in 0..3 {
            assert!((e[k].0 - g[k].0).length() < 1e-6);
            assert!(
                e[k].1.dot(g[k].1) > 0.01f64.to_radians().cos(),
                "{:?} vs {:?}",
                e[k],
                g[k]
            );
        }
    }
}

#[test]
fn simplified_export_keeps_the_hard_rim_and_smooth_side() {
    let s = Scratch::new("normals-lod");
    let path = write(&s, "hard.glb", Normals::HardRim, false);
    let asset = load(&path, NormalPolicy::Auto, None);
    let lod = static_lod(&asset.parts[0].mesh, 0.3);
    let out = s.path("lod.glb");
    skinlod_gltf::save(&asset, &[(0, &lod)], &out).unwrap();
    let back = load(&out, NormalPolicy::Keep, None);
    let corners = corner_normals(&back.parts[0]);
    assert_eq!(corners.len(), lod.triangle_count());
    let angle = asset.parts[0].primitives[0].rebuilt_normals.unwrap();
    let reference = brute_force_crease(&corners, angle);
    for (t, tri) in corners.iter().enumerate() {
        for k in 0..3 {
            let (p, n) = tri[k];
            assert!(
                n.dot(reference[t][k]) > 1e-3f64.to_radians().cos(),
                "corner at {p}: {n} vs {}",
                reference[t][k]
            );
        }
    }
    // The hard rim survived: each rim vertex has a cap normal and a side normal.
    for rim_y in [0.0, 2.0] {
        let on_rim = |p: DVec3| (p.y - rim_y).abs() < 1e-3 && (p.x.hypot(p.z) - 0.5).abs() < 1e-3;
        let normals: Vec<DVec3> = corners
            .iter()
            .flatten()
            .filter(|c| on_rim(c.0))
            .map(|c| c.1)
            .collect();
        assert!(!normals.is_empty());
        assert!(
            normals.iter().any(|n| n.y.abs() > 0.99),
            "rim y={rim_y} has no cap normal"
        );
        assert!(
            normals.iter().any(|n| n.y.abs() < 0.3),
            "rim y={rim_y} has no side normal"
        );
    }
    // The rim vertices are written twice (cap and side), the rest once.
    let m = &back.parts[0].mesh;
    assert!(m.wedge_vertex.len() > m.vertex_count());
}

/// The crease rule by definition, one corner at a time: the faces reachable around the
/// corner's vertex through manifold edges whose faces are less than `degrees` apart, their
/// unit normals weighted by the corner angle.
fn brute_force_crease(corners: &[[(DVec3, DVec3); 3]], degrees: f64) -> Vec<[DVec3; 3]> {
    let key = |p: DVec3| p.to_array().map(f64::to_bits);
    let face = |t: usize| {
        let c = &corners[t];
        (c[1].0 - c[0].0).cross(c[2].0 - c[0].0).normalize_or_zero()
    };
    let has = |t: usize, p: DVec3| corners[t].iter().any(|c| key(c.0) == key(p));
    let edge_faces = |a: DVec3, b: DVec3| {
        (0..corners.len())
            .filter(|&t| has(t, a) && has(t, b))
            .collect::<Vec<_>>()
    };
    let corner_angle = |t: usize, p: DVec3| {
        let k = (0..3).find(|&k| key(corners[t][k].0) == key(p)).unwrap();
        let (a, b, c) = (
            corners[t][k].0,
            corners[t][(k + 1) % 3].0,
            corners[t][(k + 2) % 3].0,
        );
        (b - a)
            .normalize()
            .dot((c - a).normalize())
            .clamp(-1.0, 1.0)
            .acos()
    };
    let min_cos = degrees.to_radians().cos();
    (0..corners.len())
        .map(|t| {
            [0, 1, 2].map(|k| {
                let v = corners[t][k].0;
                let mut group = vec![t];
                let mut i = 0;
                while i < group.len() {
                    let g = group[i];
                    for c in &corners[g] {
                        if key(c.0) == key(v) {
                            continue;
                        }
                        let shared = edge_faces(v, c.0);
                        if shared.len() != 2 {
                            continue;
                        }
                        for f in shared {
                            if !group.contains(&f) && face(f).dot(face(g)) > min_cos {
                                group.push(f);
                            }
                        }
                    }
                    i += 1;
                }
                group
                    .iter()
                    .map(|&f| face(f) * corner_angle(f, v))
                    .sum::<DVec3>()
                    .normalize()
            })
        })
        .collect()
}

#[test]
fn crease_angle_zero_gives_a_faceted_lod() {
    let s = Scratch::new("normals-flat");
    let path = write(&s, "hard.glb", Normals::HardRim, false);
    let asset = load(&path, NormalPolicy::Rebuild, Some(0.0));
    let lod = static_lod(&asset.parts[0].mesh, 0.5);
    let out = s.path("flat.glb");
    skinlod_gltf::save(&asset, &[(0, &lod)], &out).unwrap();
    // Loaded back with the automatic rule, the output is recognised as flat shaded.
    let back = load(&out, NormalPolicy::Auto, None);
    assert_eq!(back.parts[0].primitives[0].rebuilt_normals, Some(0.0));
}

/// RobotExpressive's hands are hard-edged: nearly every vertex is split by normals only.
/// Kept as seams that never go ([`skinlod::Seams::Keep`]), those splits lock the hands at
/// 40% of their triangles at ratio 0.1; rebuilt, they reach their border floor (about
/// 15-20%), and so they do kept but priced (the default seams).
#[test]
fn robot_hands_are_no_longer_locked_by_hard_edges() {
    let Some(dir) = common::models_dir() else {
        return;
    };
    let path = dir.join("RobotExpressive.glb");
    let auto = load(&path, NormalPolicy::Auto, None);
    let kept = load(&path, NormalPolicy::Keep, None);
    let mut hands = 0;
    for (a, k) in auto.parts.iter().zip(&kept.parts) {
        if !a.name.starts_with("Hand") {
            continue;
        }
        hands += 1;
        assert!(a.primitives[0].rebuilt_normals.is_some(), "{}", a.name);
        let (la, lk) = (
            static_lod(&a.mesh, 0.1),
            static_lod_with(&k.mesh, 0.1, skinlod::Seams::Keep),
        );
        let priced = static_lod(&k.mesh, 0.1);
        let n = a.mesh.triangle_count();
        assert!(
            la.triangle_count() * 5 <= n,
            "{}: {} of {n} with rebuilt normals",
            a.name,
            la.triangle_count()
        );
        assert!(
            lk.triangle_count() * 4 > n,
            "{}: {} of {n} with kept normals",
            a.name,
            lk.triangle_count()
        );
        assert!(
            priced.triangle_count() * 5 <= n,
            "{}: {} of {n} with kept normals, seams priced",
            a.name,
            priced.triangle_count()
        );
    }
    assert_eq!(hands, 4, "RobotExpressive has four skinned hand meshes");
}

/// The cylinder's triangles as one TRIANGLE_STRIP, each triangle joined to the next by
/// zero-area triangles (its last corner twice, the next one's first twice: the usual
/// stitching, which keeps every real triangle at an even place so its winding holds).
fn as_strip(doc: &mut Value, bin: &mut Vec<u8>) {
    let acc = doc["meshes"][0]["primitives"][0]["indices"]
        .as_u64()
        .unwrap() as usize;
    let a = &doc["accessors"][acc];
    let view = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let count = a["count"].as_u64().unwrap() as usize;
    let list: Vec<u16> = (0..count)
        .map(|i| u16::from_le_bytes([bin[start + 2 * i], bin[start + 2 * i + 1]]))
        .collect();
    let mut strip: Vec<u16> = Vec::new();
    for t in list.chunks_exact(3) {
        if let Some(&last) = strip.last() {
            strip.extend([last, last, t[0]]);
        }
        strip.extend_from_slice(t);
    }
    let mut b = Bin {
        data: std::mem::take(bin),
        views: doc["bufferViews"].as_array().unwrap().clone(),
        accessors: doc["accessors"].as_array().unwrap().clone(),
    };
    let bytes: Vec<u8> = strip.iter().flat_map(|i| i.to_le_bytes()).collect();
    let i = b.accessor(&bytes, strip.len(), 5123, "SCALAR", json!({}));
    doc["meshes"][0]["primitives"][0]["indices"] = json!(i);
    doc["meshes"][0]["primitives"][0]["mode"] = json!(5);
    doc["accessors"] = Value::from(b.accessors);
    doc["bufferViews"] = Value::from(b.views);
    doc["buffers"][0]["byteLength"] = json!(b.data.len());
    *bin = b.data;
}

/// A strip's zero-area joining triangles are dropped before the crease rule looks at the
/// normals, so the strip is recognised as the list is (same angle, same part, same LOD):
/// they used to make the rule fail and keep the hard rim as a seam.
#[test]
fn a_strip_is_read_as_its_triangle_list() {
    let s = Scratch::new("normals-strip");
    let list = write(&s, "list.glb", Normals::HardRim, false);
    let (mut doc, mut bin) = cylinder(Normals::HardRim, false);
    as_strip(&mut doc, &mut bin);
    let strip = s.path("strip.glb");
    common::write_glb(&strip, &doc, &bin);
    let a = load(&list, NormalPolicy::Auto, None);
    let b = load(&strip, NormalPolicy::Auto, None);
    let (pa, pb) = (&a.parts[0], &b.parts[0]);
    assert_eq!(pb.primitives[0].input_mode, 5);
    assert_eq!(
        pb.primitives[0].rebuilt_normals,
        pa.primitives[0].rebuilt_normals
    );
    assert!(pb.primitives[0].rebuilt_normals.is_some());
    assert_eq!(
        pb.mesh.triangles, pa.mesh.triangles,
        "the same triangles, in order"
    );
    assert_eq!(pb.mesh.positions, pa.mesh.positions);
    let (la, lb) = (static_lod(&pa.mesh, 0.25), static_lod(&pb.mesh, 0.25));
    assert_eq!(la.triangles, lb.triangles);
}
