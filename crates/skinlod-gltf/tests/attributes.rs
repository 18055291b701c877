//! Per-wedge attributes after simplification: a UV that is a known linear function of the
//! rest position, and a morph target whose delta varies over the surface.
//!
//! How attributes are carried (`apply` in skinlod's collapse/engine.rs): when edge `a -> b`
//! collapses to the new rest position `p`, the wedge of `b` gets the attributes of the point
//! `q` nearest to `p` on the triangles around `a` and `b`, interpolated from that triangle's
//! corners with `q`'s barycentric coordinates `w` (on the edge, where constrained vertices are
//! placed, that is `u_a + t (u_b - u_a)`). For an attribute that is a linear function
//! `f(x) = g . x + c` of the rest position, the error `e = u - f(x)` of the new wedge is
//! therefore, by construction,
//!
//! `e_new = sum_i w_i e_i + g . (q - p)`, so `|e_new| <= sum_i w_i |e_i| + |g . (q - p)|`:
//!
//! exact (to f32 rounding) while every merged vertex lies on the surface it replaces, and
//! otherwise off by at most the accumulated off-surface displacement of the placements in the
//! vertex's history. On a curved surface free placement moves `p` off the triangles, so a
//! linear UV is not reproduced exactly there; the tests below assert that budget, and
//! exactness where it holds.

mod common;

use common::{two_joint_doc, write_glb, AnimSpec, Bin, Scratch};
use glam::DVec3;
use serde_json::json;
use skinlod::{simplify, Method, Simplifier, SimplifyOptions, SkinnedMesh, Target};
use skinlod_gltf::{load, sample_poses, save, Asset, AttributeKind, PoseOptions};
use std::collections::HashMap;
use std::path::Path;

/// Slack for f32 storage and interpolation of attributes of size about one.
const F32_SLACK: f64 = 1e-5;

/// Vertex data of a hand-built skinned primitive on the two-joint skeleton of
/// `common::two_joint_doc` (joint 1 at y = 1).
struct Surface {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    /// Weight of joint 1 (joint 0 has the rest).
    weight1: Vec<f32>,
    /// POSITION delta of morph target 0, if any.
    morph: Option<Vec<[f32; 3]>>,
    triangles: Vec<[u32; 3]>,
}

/// The linear UV of every test surface: `u = x + 0.5`, `v = y / 2` (in [0, 1] on them).
fn uv_of(p: DVec3) -> [f64; 2] {
    [p.x + 0.5, p.y / 2.0]
}

/// Blend from joint 0 to joint 1 around the joint at y = 1.
fn weight1(y: f64) -> f32 {
    let s = ((y - 0.7) / 0.6).clamp(0.0, 1.0);
    (s * s * (3.0 - 2.0 * s)) as f32
}

/// An open cylinder of radius 0.5 around the y axis from y = 0 to 2: `around` vertices per
/// ring, `rings + 1` rings. With `bulge`, morph target 0 pushes one side out along the
/// normal by up to `bulge`, smoothly: `bulge * exp(-((y - 1.4) / 0.3)^2) * max(cos θ, 0)^2`.
fn cylinder(around: usize, rings: usize, bulge: Option<f64>) -> Surface {
    let mut s = Surface {
        positions: Vec::new(),
        normals: Vec::new(),
        uvs: Vec::new(),
        weight1: Vec::new(),
        morph: bulge.map(|_| Vec::new()),
        triangles: Vec::new(),
    };
    for r in 0..=rings {
        let y = 2.0 * r as f64 / rings as f64;
        for c in 0..around {
            let a = std::f64::consts::TAU * c as f64 / around as f64;
            let n = DVec3::new(a.cos(), 0.0, a.sin());
            let p = DVec3::new(0.5 * n.x, y, 0.5 * n.z).as_vec3().as_dvec3();
            s.positions.push(p.as_vec3().to_array());
            s.normals.push(n.as_vec3().to_array());
            let uv = uv_of(p);
            s.uvs.push([uv[0] as f32, uv[1] as f32]);
            s.weight1.push(weight1(y));
            if let (Some(m), Some(b)) = (&mut s.morph, bulge) {
                let amount = b * (-((y - 1.4) / 0.3).powi(2)).exp() * a.cos().max(0.0).powi(2);
                m.push((n * amount).as_vec3().to_array());
            }
        }
    }
    let v = |r: usize, c: usize| (r * around + c % around) as u32;
    for r in 0..rings {
        for c in 0..around {
            s.triangles.push([v(r, c), v(r + 1, c), v(r, c + 1)]);
            s.triangles
                .push([v(r, c + 1), v(r + 1, c), v(r + 1, c + 1)]);
        }
    }
    s
}

/// A flat grid in the plane z = 0, x in [-0.5, 0.5], y in [0, 2].
fn plane(nx: usize, ny: usize) -> Surface {
    let mut s = Surface {
        positions: Vec::new(),
        normals: Vec::new(),
        uvs: Vec::new(),
        weight1: Vec::new(),
        morph: None,
        triangles: Vec::new(),
    };
    for j in 0..=ny {
        for i in 0..=nx {
            let p = DVec3::new(i as f64 / nx as f64 - 0.5, 2.0 * j as f64 / ny as f64, 0.0)
                .as_vec3()
                .as_dvec3();
            s.positions.push(p.as_vec3().to_array());
            s.normals.push([0.0, 0.0, 1.0]);
            let uv = uv_of(p);
            s.uvs.push([uv[0] as f32, uv[1] as f32]);
            s.weight1.push(weight1(p.y));
        }
    }
    let v = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    for j in 0..ny {
        for i in 0..nx {
            s.triangles.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
            s.triangles.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
        }
    }
    s
}

/// Joint 1 swinging about z and about x: enough distinct frames that no poses are generated.
fn swing() -> AnimSpec {
    let q = |axis: DVec3, deg: f64| {
        glam::DQuat::from_axis_angle(axis, deg.to_radians())
            .as_quat()
            .to_array()
    };
    let keys = [
        q(DVec3::Z, 0.0),
        q(DVec3::Z, 50.0),
        q(DVec3::Z, -50.0),
        q(DVec3::X, 50.0),
        q(DVec3::X, -50.0),
    ];
    AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times: vec![0.0, 1.0, 2.0, 3.0, 4.0],
        values: keys.concat(),
    }
}

/// Writes `s` as a .glb (one skinned primitive, the `swing` clip) and loads it.
fn write_and_load(s: &Surface, path: &Path) -> Asset {
    let flat3 = |v: &[[f32; 3]]| v.concat();
    let bounds = |v: &[[f32; 3]]| {
        let lo = (0..3).map(|k| v.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min));
        let hi = (0..3).map(|k| v.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max));
        json!({"min": lo.collect::<Vec<_>>(), "max": hi.collect::<Vec<_>>()})
    };
    let mut bin = Bin::default();
    let p = bin.floats(&flat3(&s.positions), 3, "VEC3", bounds(&s.positions));
    let n = bin.floats(&flat3(&s.normals), 3, "VEC3", json!({}));
    let uv = bin.floats(&s.uvs.concat(), 2, "VEC2", json!({}));
    let joints: Vec<u8> = [0u8, 1, 0, 0].repeat(s.positions.len());
    let j = bin.accessor(&joints, s.positions.len(), 5121, "VEC4", json!({}));
    let w: Vec<f32> = s
        .weight1
        .iter()
        .flat_map(|&w| [1.0 - w, w, 0.0, 0.0])
        .collect();
    let w = bin.floats(&w, 4, "VEC4", json!({}));
    let idx: Vec<u8> = s
        .triangles
        .iter()
        .flatten()
        .flat_map(|&i| (i as u16).to_le_bytes())
        .collect();
    let i = bin.accessor(&idx, s.triangles.len() * 3, 5123, "SCALAR", json!({}));
    let mut primitive = json!({
        "attributes": {"POSITION": p, "NORMAL": n, "TEXCOORD_0": uv, "JOINTS_0": j, "WEIGHTS_0": w},
        "indices": i
    });
    if let Some(m) = &s.morph {
        let t = bin.floats(&flat3(m), 3, "VEC3", bounds(m));
        primitive["targets"] = json!([{"POSITION": t}]);
    }
    let doc = two_joint_doc(&mut bin, "surface", primitive, Some(swing()));
    write_glb(path, &doc, &bin.data);
    load(path).unwrap()
}

/// Offset of the two columns of `kind` in the part's attribute rows.
fn column(asset: &Asset, kind: AttributeKind) -> usize {
    asset.parts[0]
        .layout
        .find(&kind)
        .unwrap_or_else(|| panic!("no {kind:?} column"))
        .offset
}

/// `|u - f(x)|` per coordinate of `uv_of`, for every wedge of `mesh`.
fn uv_errors(mesh: &SkinnedMesh, uv_col: usize) -> Vec<[f64; 2]> {
    (0..mesh.wedge_vertex.len())
        .map(|w| {
            let want = uv_of(mesh.positions[mesh.wedge_vertex[w] as usize]);
            let row = mesh.attributes.row(w);
            [0, 1].map(|k| (row[uv_col + k] as f64 - want[k]).abs())
        })
        .collect()
}

fn key(p: DVec3) -> [u64; 3] {
    p.to_array().map(f64::to_bits)
}

/// On a flat mesh simplified against the bind pose alone, every merged vertex stays on its
/// edge line (the plane quadrics have no in-plane part, so free placement is the weighted
/// centroid of the merged vertices, which lies between the two merged centroids; border and
/// seam placements are on the edge by rule), so the linear UV `u = x + 0.5, v = y / 2` is
/// reproduced exactly: every output wedge, written to .glb and read back, within 1e-5 of it,
/// for every method, at ratios 0.25 and 0.1. A UV taken from the wrong wedge, or not
/// interpolated, is off by about an edge length (0.03 and more here).
#[test]
fn linear_uv_is_exact_on_a_flat_mesh() {
    let dir = Scratch::new("attr-plane");
    let asset = write_and_load(&plane(16, 32), &dir.path("plane.glb"));
    let uv = column(&asset, AttributeKind::TexCoord(0));
    let input = &asset.parts[0].mesh;
    assert!(uv_errors(input, uv).iter().flatten().all(|&e| e < 1e-6));
    for method in Method::ALL {
        for ratio in [0.25, 0.1] {
            let o = SimplifyOptions {
                method,
                ..SimplifyOptions::default()
            };
            let lod = simplify(input, &[], Target::Ratio(ratio), &o).unwrap();
            assert!(lod.triangle_count() <= (input.triangle_count() as f64 * ratio) as usize);
            let out = dir.path(&format!("plane-{}-{ratio}.glb", method.name()));
            save(&asset, &[(0, &lod)], &out).unwrap();
            let back = load(&out).unwrap();
            let col = column(&back, AttributeKind::TexCoord(0));
            let mesh = &back.parts[0].mesh;
            assert_eq!(mesh.triangle_count(), lod.triangle_count());
            let worst = uv_errors(mesh, col)
                .into_iter()
                .flatten()
                .fold(0.0, f64::max);
            println!(
                "plane {} {ratio}: {} triangles, worst |uv - f(x)| {worst:.2e}",
                method.name(),
                mesh.triangle_count()
            );
            assert!(
                worst <= F32_SLACK,
                "{} at {ratio}: a linear UV is off by {worst:.3e} on a flat mesh",
                method.name()
            );
        }
    }
}

/// The budget of the module doc, followed collapse by collapse on a curved, posed mesh.
///
/// A cylinder (576 triangles, UV `u = x + 0.5, v = y / 2`) is simplified with the paper's
/// method against the poses of its clip, one collapse at a time ([`Simplifier::simplify_to`]
/// one triangle below the current count). Each step is identified from the meshes before
/// and after it (the two vertices that vanished and the one that appeared) and each vertex
/// keeps a budget per UV coordinate, `B_new = sum_i w_i B_i + |g . (q - p)|` over the corners
/// of the triangle nearest to `p` around the two vanished vertices (zero at the start). After every step every wedge must satisfy `|u - f(x)| <= B + 1e-5`. The
/// stepwise result must equal the one-shot `simplify` to 0.25, and that LOD, written to .glb
/// and read back, must satisfy the same bound. The off-edge displacement is real here (the
/// largest error is printed; it is a few thousandths of the UV range), and the bound is
/// tight: a UV kept from `b` or taken from `a`, or interpolated along the edge, breaks it.
#[test]
fn linear_uv_error_is_within_the_off_edge_budget_on_a_curved_mesh() {
    let dir = Scratch::new("attr-cylinder");
    let asset = write_and_load(&cylinder(24, 12, None), &dir.path("cylinder.glb"));
    let uv = column(&asset, AttributeKind::TexCoord(0));
    let input = asset.parts[0].mesh.clone();
    let poses = sample_poses(&asset, 0, &PoseOptions::default()).unwrap();
    assert!(!poses.synthetic);
    let fit = &poses.poses.fit;
    // `Simplifier` makes the collapses alone; the one-shot `simplify` it is compared with
    // below must not refit the positions afterwards either.
    let o = SimplifyOptions {
        refit: skinlod::refit::RefitOptions::OFF,
        ..SimplifyOptions::default()
    };
    let goal = Target::Ratio(0.25).triangles(input.triangle_count());

    let mut budget: HashMap<[u64; 3], [f64; 2]> = input
        .positions
        .iter()
        .map(|&p| (key(p), [0.0; 2]))
        .collect();
    let mut s = Simplifier::new(&input, fit, &o).unwrap();
    let mut cur = input.clone();
    let (mut steps, mut off_edge_steps) = (0usize, 0usize);
    let (mut worst, mut worst_budget) = (0.0f64, 0.0f64);
    while s.triangle_count() > goal {
        let next = s.simplify_to(Target::Triangles(s.triangle_count() - 1), &mut |_| {});
        assert!(!s.is_exhausted(), "stuck at {}", s.triangle_count());
        let old: HashMap<[u64; 3], DVec3> = cur.positions.iter().map(|&p| (key(p), p)).collect();
        let new: HashMap<[u64; 3], DVec3> = next.positions.iter().map(|&p| (key(p), p)).collect();
        let appeared: Vec<DVec3> = new
            .iter()
            .filter(|(k, _)| !old.contains_key(*k))
            .map(|(_, &p)| p)
            .collect();
        let mut vanished: Vec<DVec3> = old
            .iter()
            .filter(|(k, _)| !new.contains_key(*k))
            .map(|(_, &p)| p)
            .collect();
        vanished.sort_by(|a, b| a.to_array().partial_cmp(&b.to_array()).unwrap());
        match (appeared.as_slice(), vanished.as_slice()) {
            // The merged vertex stayed at b: its wedges keep b's values (t = 1).
            ([], [_a]) => {}
            ([p], [xa, xb]) => {
                // The nearest point to p on the triangles around the two vanished vertices.
                let around = cur.vertex_triangles().into_iter().filter(|t| {
                    t.iter()
                        .any(|&v| [*xa, *xb].contains(&cur.positions[v as usize]))
                });
                let (mut q, mut b, mut d) = (*p, [0.0; 2], f64::INFINITY);
                for t in around {
                    let c = t.map(|v| cur.positions[v as usize]);
                    let w = closest_barycentric(*p, c[0], c[1], c[2]);
                    let at = c[0] * w[0] + c[1] * w[1] + c[2] * w[2];
                    if (at - *p).length() < d {
                        d = (at - *p).length();
                        q = at;
                        b = [0, 1].map(|k| (0..3).map(|i| w[i] * budget[&key(c[i])][k]).sum());
                    }
                }
                let step = [(q.x - p.x).abs(), (q.y - p.y).abs() / 2.0];
                let e = *xb - *xa;
                let t = ((*p - *xa).dot(e) / e.length_squared()).clamp(0.0, 1.0);
                if (*xa + e * t - *p).length() > 1e-9 {
                    off_edge_steps += 1;
                }
                budget.insert(key(*p), [0, 1].map(|k| b[k] + step[k]));
            }
            (a, v) => panic!(
                "step {steps}: {} vertices appeared and {} vanished; expected one collapse",
                a.len(),
                v.len()
            ),
        }
        for (w, err) in uv_errors(&next, uv).into_iter().enumerate() {
            let p = next.positions[next.wedge_vertex[w] as usize];
            let b = budget[&key(p)];
            for k in 0..2 {
                assert!(
                    err[k] <= b[k] + F32_SLACK,
                    "step {steps}: wedge {w} at {p}: |uv[{k}] - f(x)| = {:.3e} exceeds its off-edge budget {:.3e}",
                    err[k],
                    b[k]
                );
                worst = worst.max(err[k]);
                worst_budget = worst_budget.max(b[k]);
            }
        }
        cur = next;
        steps += 1;
    }
    println!(
        "cylinder: {steps} collapses to {} triangles, {off_edge_steps} placed off their edge; worst |uv - f(x)| {worst:.3e}, worst budget {worst_budget:.3e}",
        cur.triangle_count()
    );
    assert!(
        off_edge_steps > steps / 10,
        "the curved mesh should exercise off-edge placement"
    );

    // The one-shot LOD is the same mesh, and survives the round trip within the budget.
    let lod = simplify(&input, fit, Target::Ratio(0.25), &o).unwrap();
    assert_eq!(lod, cur, "stepwise and one-shot simplification differ");
    let out = dir.path("cylinder-lod.glb");
    save(&asset, &[(0, &lod)], &out).unwrap();
    let back = load(&out).unwrap();
    let col = column(&back, AttributeKind::TexCoord(0));
    let mesh = &back.parts[0].mesh;
    assert_eq!(mesh.triangle_count(), lod.triangle_count());
    // Positions were written as f32: find each vertex's budget by its rounded position.
    let by_f32: HashMap<[u32; 3], [f64; 2]> = lod
        .positions
        .iter()
        .map(|&p| (p.as_vec3().to_array().map(f32::to_bits), budget[&key(p)]))
        .collect();
    for (w, err) in uv_errors(mesh, col).into_iter().enumerate() {
        let p = mesh.positions[mesh.wedge_vertex[w] as usize];
        let b = by_f32[&p.as_vec3().to_array().map(f32::to_bits)];
        for k in 0..2 {
            assert!(
                err[k] <= b[k] + F32_SLACK,
                "written LOD, wedge {w}: |uv[{k}] - f(x)| = {:.3e} exceeds {:.3e}",
                err[k],
                b[k]
            );
        }
    }
}

/// Largest error of the morph deltas carried to a LOD, as a fraction of the largest delta:
/// the simplifier does not see morph targets (its quadrics are of the base surface), so a
/// delta is only as good as its interpolation along the collapsed edges; see the morph test.
const MORPH_TRANSFER: f64 = 0.1;

/// Distance from `p` to triangle `abc`.
fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let w = closest_barycentric(p, a, b, c);
    (p - (a * w[0] + b * w[1] + c * w[2])).length()
}

/// Barycentric coordinates of the point of triangle `abc` nearest to `p` (by Voronoi
/// regions, Ericson 5.1.5).
fn closest_barycentric(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    [1.0 - v - w, v, w]
}

/// Largest distance from any of `points` to the triangle soup (`corners`, `triangles`).
fn max_distance(points: &[DVec3], corners: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    points
        .iter()
        .map(|&p| {
            triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| corners[i as usize]);
                    point_triangle_distance(p, a, b, c)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// Rest positions of a mesh's wedges displaced by `weight` times the morph delta in
/// attribute columns `col..col + 3`, and its triangles over wedges.
fn morphed(mesh: &SkinnedMesh, col: usize, weight: f64) -> Vec<DVec3> {
    (0..mesh.wedge_vertex.len())
        .map(|w| {
            let r = &mesh.attributes.row(w)[col..col + 3];
            let d = DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64);
            mesh.positions[mesh.wedge_vertex[w] as usize] + d * weight
        })
        .collect()
}

/// A simplified morphed mesh morphs into the original's morphed shape.
///
/// A cylinder (radius 0.5, 1152 triangles) with a morph target that bulges one side out by
/// up to 0.15 along the normal (a smooth, non-constant delta) is simplified to 0.5 and 0.25
/// with the paper's method against its clip's poses, written to .glb and read back. For
/// morph weights 0, 0.5 and 1, the largest distance from an output vertex (base + weight x
/// delta, as written) to the original's surface at the same weight must stay within twice
/// the unmorphed error (weight 0) plus 0.02 of the bulge. Dropping the deltas on export puts
/// the output on the base surface, up to 0.15 from the bulge; deltas on the wrong vertices
/// put pieces of bulge where the original has none.
#[test]
fn simplified_morph_target_follows_the_original_morphed_surface() {
    let dir = Scratch::new("attr-morph");
    let bulge = 0.15;
    let asset = write_and_load(&cylinder(32, 18, Some(bulge)), &dir.path("morph.glb"));
    let morph = column(&asset, AttributeKind::MorphPosition(0));
    let input = &asset.parts[0].mesh;
    let poses = sample_poses(&asset, 0, &PoseOptions::default()).unwrap();
    let tris_in: Vec<[u32; 3]> = input.triangles.clone();
    let mut failures = Vec::new();
    for ratio in [0.5, 0.25] {
        let lod = simplify(
            input,
            &poses.poses.fit,
            Target::Ratio(ratio),
            &SimplifyOptions::default(),
        )
        .unwrap();
        let out = dir.path(&format!("morph-{ratio}.glb"));
        save(&asset, &[(0, &lod)], &out).unwrap();
        let back = load(&out).unwrap();
        let col = column(&back, AttributeKind::MorphPosition(0));
        let mesh = &back.parts[0].mesh;
        assert_eq!(mesh.triangle_count(), lod.triangle_count());
        let base = max_distance(
            &morphed(mesh, col, 0.0),
            &morphed(input, morph, 0.0),
            &tris_in,
        );
        for weight in [0.0, 0.5, 1.0] {
            let orig = morphed(input, morph, weight);
            let got = max_distance(&morphed(mesh, col, weight), &orig, &tris_in);
            let dropped = max_distance(&morphed(mesh, col, 0.0), &orig, &tris_in);
            println!(
                "morph {ratio} weight {weight}: {} triangles, max distance {got:.4} (unmorphed {base:.4}; with the deltas dropped {dropped:.4})",
                mesh.triangle_count()
            );
            let bound = base + weight * MORPH_TRANSFER * bulge;
            failures.extend((got > bound).then(|| format!(
                "ratio {ratio}, weight {weight}: the morphed LOD is {got:.4} from the original's morphed surface, more than {bound:.4} (the unmorphed error {base:.4} plus {weight} x {MORPH_TRANSFER} x the bulge)"
            )));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// `skinlod compare` does not apply morph targets, and says so: comparing a morphed file
/// with its LOD gives a `notes` entry naming the morph targets for ORIG and for SIMP, and a
/// file without morph targets gets no such note (its output is as before). Skipped when
/// the CLI binary is not built.
#[test]
fn compare_notes_that_morph_targets_are_not_measured() {
    let Some(cli) = common::cli_binary() else {
        println!("SKIPPED: no skinlod binary");
        return;
    };
    let dir = Scratch::new("attr-compare");
    let notes = |name: &str, bulge: Option<f64>| -> Vec<String> {
        let asset = write_and_load(&cylinder(16, 8, bulge), &dir.path(&format!("{name}.glb")));
        let lod = simplify(
            &asset.parts[0].mesh,
            &[],
            Target::Ratio(0.5),
            &SimplifyOptions::default(),
        )
        .unwrap();
        let simp = dir.path(&format!("{name}-lod.glb"));
        save(&asset, &[(0, &lod)], &simp).unwrap();
        let out = std::process::Command::new(&cli)
            .args([
                "compare",
                "--json",
                "--quiet",
                "--samples",
                "500",
                "--frames",
                "5",
            ])
            .arg(dir.path(&format!("{name}.glb")))
            .arg(&simp)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        j["notes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap().to_string())
            .collect()
    };
    let morphed = notes("morphed", Some(0.15));
    for who in ["ORIG", "SIMP"] {
        assert!(
            morphed.iter().any(|n| n.starts_with(who)
                && n.contains("morph targets")
                && n.contains("not applied")),
            "no morph note for {who}: {morphed:?}"
        );
    }
    let plain = notes("plain", None);
    assert!(
        !plain.iter().any(|n| n.contains("morph")),
        "a file without morph targets got a morph note: {plain:?}"
    );
}
