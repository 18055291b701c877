//! `skinlod compare` on files with a known answer, run through the built binary.
//!
//! The files are written here: UV spheres (optionally skinned to two joints and animated),
//! their copies moved along the normals, coarser spheres, and the same geometry split into
//! other primitive and mesh structures.

use glam::DVec3;
use serde_json::{json, Value};
use std::path::Path;

// ---------------------------------------------------------------------------------------------
// Running the binary. Scratch folders, the shared model folder and the glTF builder are the
// skinlod-gltf tests' helpers.

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;
use common::{models_dir, Bin, Scratch};

mod cli;
use cli::{accessors, f, p, quat, run_json, skinlod, uv_sphere, Geom};

/// `skinlod compare --json -q ORIG SIMP extra...`, parsed.
fn compare(orig: &Path, simp: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["compare", p(orig), p(simp), "--json", "-q"];
    args.extend_from_slice(extra);
    let r = skinlod(&args);
    assert!(r.ok, "compare failed: {}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{e}: {}", r.stdout))
}

// ---------------------------------------------------------------------------------------------
// Geometry.

/// Smallest distance from the centre to a face plane, over the radius: every point of the
/// polyhedron lies between `r * h` and `r` from the centre.
fn min_face_height(g: &Geom, r: f64) -> f64 {
    g.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| g.positions[v as usize]);
            let n = (b - a).cross(c - a).normalize();
            n.dot(a).abs() / r
        })
        .fold(f64::INFINITY, f64::min)
}

/// One glTF primitive: its own vertices (only those its triangles use) and triangles.
#[derive(Clone)]
struct Prim {
    positions: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
}

/// The primitive made of triangles `range` of `g`, re-indexed.
fn prim(g: &Geom, range: std::ops::Range<usize>) -> Prim {
    let mut map = vec![u32::MAX; g.positions.len()];
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in &g.triangles[range] {
        triangles.push(t.map(|v| {
            if map[v as usize] == u32::MAX {
                map[v as usize] = positions.len() as u32;
                positions.push(g.positions[v as usize]);
            }
            map[v as usize]
        }));
    }
    Prim {
        positions,
        triangles,
    }
}

fn whole(g: &Geom) -> Prim {
    prim(g, 0..g.triangles.len())
}

// ---------------------------------------------------------------------------------------------
// A tiny glTF writer.

/// Where joint 1 sits above joint 0 (and where skin weights blend from one to the other).
const JOINT1_Y: f64 = 0.5;

/// Which animations a skinned file gets.
#[derive(Clone, Copy, PartialEq)]
enum Clips {
    /// None.
    None,
    /// `spin` (the whole skeleton turns and moves: every frame is a rigid motion), then
    /// `bend` (joint 1 turns about Z relative to joint 0).
    SpinBend,
    /// The same clips in the other order.
    BendSpin,
    /// `spin` only.
    Spin,
}

/// A scene layout.
struct Layout {
    /// Meshes, each a list of primitives; one node per mesh.
    meshes: Vec<Vec<Prim>>,
    /// Skinned to two joints (weights blending with height) or rigid under a parent node.
    skinned: bool,
    clips: Clips,
    /// The rigid meshes' parent node transform (JSON TRS fields).
    parent: Value,
    /// Skinned meshes each get their own copy of the skin (as some exporters write it).
    skin_copies: bool,
}

/// Skin weight of joint 1 at a vertex: 0 at the bottom of a unit sphere, 1 at the top.
fn weight1(p: DVec3) -> f32 {
    ((p.y + 1.0) / 2.0).clamp(0.0, 1.0) as f32
}

fn write_glb(path: &Path, layout: &Layout) {
    let mut bin = Bin::default();
    let mut meshes = Vec::new();
    for m in &layout.meshes {
        let mut prims = Vec::new();
        for pr in m {
            let pos = accessors::positions(&mut bin, &pr.positions);
            let nrm = accessors::normals(&mut bin, pr.positions.iter().map(|v| v.normalize()));
            let ind = accessors::indices(&mut bin, &pr.triangles);
            let mut attributes = json!({"POSITION": pos, "NORMAL": nrm});
            if layout.skinned {
                let joints: Vec<u8> = pr.positions.iter().flat_map(|_| [0u8, 1, 0, 0]).collect();
                let j = bin.accessor(&joints, pr.positions.len(), 5121, "VEC4", json!({}));
                let weights: Vec<f32> = pr
                    .positions
                    .iter()
                    .flat_map(|&v| {
                        let w1 = weight1(v);
                        [1.0 - w1, w1, 0.0, 0.0]
                    })
                    .collect();
                let w = bin.floats(&weights, 4, "VEC4", json!({}));
                attributes["JOINTS_0"] = json!(j);
                attributes["WEIGHTS_0"] = json!(w);
            }
            prims.push(json!({"attributes": attributes, "indices": ind}));
        }
        meshes.push(json!({"name": format!("mesh{}", meshes.len()), "primitives": prims}));
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "skinlod-cli compare tests"},
        "scene": 0,
        "meshes": meshes,
    });
    let n = layout.meshes.len();
    if layout.skinned {
        let mut nodes = vec![
            json!({"name": "j0", "children": [1]}),
            json!({"name": "j1", "translation": [0.0, JOINT1_Y, 0.0]}),
        ];
        for m in 0..n {
            let skin = if layout.skin_copies { m } else { 0 };
            nodes.push(json!({"name": format!("body{m}"), "mesh": m, "skin": skin}));
        }
        #[rustfmt::skip]
        let ibm: Vec<f32> = vec![
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            0.0, -JOINT1_Y as f32, 0.0, 1.0,
        ];
        let ibm = bin.floats(&ibm, 16, "MAT4", json!({}));
        let mut roots = vec![0];
        roots.extend(2..2 + n);
        doc["nodes"] = json!(nodes);
        doc["scenes"] = json!([{"nodes": roots}]);
        let copies = if layout.skin_copies { n.max(1) } else { 1 };
        doc["skins"] = json!(vec![
            json!({"joints": [0, 1], "inverseBindMatrices": ibm});
            copies
        ]);
        let mut anims = Vec::new();
        let key = |bin: &mut Bin, times: [f32; 2], node: usize, path: &str, v: Vec<f32>| {
            let input = bin.floats(
                &times,
                1,
                "SCALAR",
                json!({"min": [times[0]], "max": [times[1]]}),
            );
            let (comps, ty) = if path == "rotation" {
                (4, "VEC4")
            } else {
                (3, "VEC3")
            };
            let output = bin.floats(&v, comps, ty, json!({}));
            (input, output, node, path.to_string())
        };
        let spin = {
            let r = key(
                &mut bin,
                [0.0, 1.0],
                0,
                "rotation",
                [quat(DVec3::X, 0.0), quat(DVec3::new(1.0, 1.0, 0.0), 90.0)].concat(),
            );
            let t = key(
                &mut bin,
                [0.0, 1.0],
                0,
                "translation",
                vec![0.0, 0.0, 0.0, 1.0, 2.0, 3.0],
            );
            ("spin", vec![r, t])
        };
        let bend = {
            let r = key(
                &mut bin,
                [0.0, 0.5],
                1,
                "rotation",
                [quat(DVec3::Z, 0.0), quat(DVec3::Z, 45.0)].concat(),
            );
            ("bend", vec![r])
        };
        let order = match layout.clips {
            Clips::None => vec![],
            Clips::SpinBend => vec![spin, bend],
            Clips::BendSpin => vec![bend, spin],
            Clips::Spin => vec![spin],
        };
        for (name, channels) in order {
            let samplers: Vec<Value> = channels
                .iter()
                .map(|(i, o, _, _)| json!({"input": i, "output": o, "interpolation": "LINEAR"}))
                .collect();
            let chans: Vec<Value> = channels
                .iter()
                .enumerate()
                .map(|(s, (_, _, node, path))| {
                    json!({"sampler": s, "target": {"node": node, "path": path}})
                })
                .collect();
            anims.push(json!({"name": name, "samplers": samplers, "channels": chans}));
        }
        if !anims.is_empty() {
            doc["animations"] = json!(anims);
        }
    } else {
        let mut parent = layout.parent.clone();
        parent["name"] = json!("parent");
        parent["children"] = json!((1..=n).collect::<Vec<_>>());
        let mut nodes = vec![parent];
        for m in 0..n {
            nodes.push(json!({"name": format!("piece{m}"), "mesh": m}));
        }
        doc["nodes"] = json!(nodes);
        doc["scenes"] = json!([{"nodes": [0]}]);
    }
    bin.finish(&mut doc);
    common::write_glb(path, &doc, &bin.data);
}

fn skinned(meshes: Vec<Vec<Prim>>, clips: Clips) -> Layout {
    Layout {
        meshes,
        skinned: true,
        clips,
        parent: json!({}),
        skin_copies: false,
    }
}

/// Every frame's rms and max, with its set.
fn frames(v: &Value) -> Vec<(String, f64, f64, f64)> {
    v["per_frame"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["set"].as_str().unwrap().to_string(),
                f(&r["rms"]),
                f(&r["max"]),
                f(&r["diagonal"]),
            )
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Tests.

#[test]
fn identical_files_score_exactly_zero() {
    let dir = Scratch::new("identical");
    let g = uv_sphere(DVec3::ZERO, 1.0, 24, 12);
    let a = dir.path("a.glb");
    let b = dir.path("b.glb");
    write_glb(&a, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    std::fs::copy(&a, &b).unwrap();
    let v = compare(&a, &b, &[]);
    for key in ["mean_rms", "worst_rms", "worst_max"] {
        assert_eq!(f(&v[key]), 0.0, "{key}");
    }
    assert_eq!(
        v["triangles"],
        json!([g.triangles.len(), g.triangles.len()])
    );
    assert_eq!(v["max_influences"], json!([2, 2]));
    assert_eq!(v["frame_selection"], "split");
    let fr = frames(&v);
    assert_eq!(v["frames"].as_u64().unwrap() as usize, fr.len());
    assert_eq!(fr[0].0, "rest");
    assert_eq!(v["per_frame"][0]["label"], "rest");
    let fit = fr.iter().filter(|r| r.0 == "fit").count();
    let held = fr.iter().filter(|r| r.0 == "heldout").count();
    assert_eq!(
        fit, 7,
        "simplify's default --fit-poses 8 minus the bind pose"
    );
    assert!(held > 0);
    assert_eq!(fit + held + 1, fr.len());
    assert_eq!(v["fit"]["frames"].as_u64().unwrap() as usize, fit);
    assert_eq!(v["heldout"]["frames"].as_u64().unwrap() as usize, held);
    assert!(fr.iter().all(|r| r.1 == 0.0 && r.2 == 0.0 && r.3 > 0.0));
    // Both clips appear, matched by name.
    let clips = v["clips"].as_array().unwrap();
    assert_eq!(clips.len(), 2);
    assert!(clips.iter().all(|c| c["matched_by"] == "name"));
    // The same file given twice works as well.
    assert_eq!(f(&compare(&a, &a, &["--frames", "5"])["worst_max"]), 0.0);

    // Human output: a table and the summary lines.
    let r = skinlod(&["compare", p(&a), p(&b), "-q"]);
    assert!(r.ok, "{}", r.stderr);
    for want in ["rest", "'spin' t=", "held-out", "fit", "triangles"] {
        assert!(r.stdout.contains(want), "no '{want}' in:\n{}", r.stdout);
    }

    // --frames all: simplify's fit frames plus every keyframe (2 per clip here).
    let all = compare(&a, &b, &["--frames", "all"]);
    assert_eq!(all["frame_selection"], "all");
    let fa = frames(&all);
    assert_eq!(fa.iter().filter(|r| r.0 == "fit").count(), 7);
    let held: Vec<&Value> = all["per_frame"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["set"] == "heldout")
        .collect();
    assert!(held.len() <= 4 && !held.is_empty(), "{held:?}");
    assert!(held.iter().all(|r| {
        let t = f(&r["time"]);
        t == 0.0 || t == 0.5 || t == 1.0
    }));
    assert_eq!(f(&all["worst_max"]), 0.0);
}

#[test]
fn offset_along_normals_gives_the_offset() {
    let dir = Scratch::new("offset");
    let (r, d) = (1.0, 0.01);
    let g = uv_sphere(DVec3::ZERO, r, 48, 24);
    let mut moved = g.clone();
    for v in &mut moved.positions {
        *v += v.normalize() * d;
    }
    let h = min_face_height(&g, r);
    assert!(h > 0.99, "{h}");
    let a = dir.path("sphere.glb");
    let b = dir.path("moved.glb");
    write_glb(&a, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    write_glb(&b, &skinned(vec![vec![whole(&moved)]], Clips::SpinBend));
    // `spin` moves the sphere rigidly, so every frame is the same concentric pair: every
    // distance lies in [d h, d] (see min_face_height), up to f32 storage.
    let v = compare(&a, &b, &["--clips", "spin"]);
    let eps = 2e-6;
    let fr = frames(&v);
    assert!(fr.len() > 8, "{} frames", fr.len());
    // The rest bounding box is the cube of side 2r.
    assert!(
        (fr[0].3 - 2.0 * 3f64.sqrt() * r).abs() < 1e-5,
        "{}",
        fr[0].3
    );
    for (set, rms, max, diag) in &fr {
        let (rms, max) = (rms * diag, max * diag);
        assert!(rms >= d * h - eps && rms <= d + eps, "{set}: rms {rms}");
        assert!(max >= d * h - eps && max <= d + eps, "{set}: max {max}");
        assert!(*diag >= 2.0 * r * h - eps && *diag <= 2.0 * 3f64.sqrt() * (r + eps));
    }
    for key in ["mean_rms", "worst_rms", "worst_max"] {
        let x = f(&v[key]);
        let diag = fr[0].3;
        assert!((x * diag - d).abs() < 0.02 * d, "{key} {x}");
    }
    // Swapping the files gives the same distances (two-sided), up to the diagonal, which is
    // now the moved sphere's.
    let w = compare(&b, &a, &["--clips", "spin"]);
    let (x, y) = (
        f(&v["worst_max"]) * fr[0].3,
        f(&w["worst_max"]) * frames(&w)[0].3,
    );
    assert!((x - y).abs() < eps, "{x} vs {y}");
}

#[test]
fn the_error_is_split_into_deforming_and_rigid_parts() {
    let dir = Scratch::new("regions");
    let g = uv_sphere(DVec3::ZERO, 1.0, 32, 16);
    let mut moved = g.clone();
    for v in &mut moved.positions {
        *v += v.normalize() * 0.01;
    }
    let a = dir.path("sphere.glb");
    let b = dir.path("moved.glb");
    write_glb(&a, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    write_glb(&b, &skinned(vec![vec![whole(&moved)]], Clips::SpinBend));
    let figures = |v: &Value, region: &str| {
        let r = &v["regions"][region];
        (f(&r["area"]), f(&r["mean_rms"]), f(&r["error_share"]))
    };
    // `spin` moves the sphere rigidly: every triangle is rigid, and so is all of the error.
    let spin = compare(&a, &b, &["--clips", "spin"]);
    assert_eq!(spin["regions"]["strain"], json!(0.02));
    assert_eq!(spin["regions"]["over"], "heldout");
    assert_eq!(figures(&spin, "deforming"), (0.0, 0.0, 0.0));
    let (area, rms, share) = figures(&spin, "rigid");
    assert_eq!(area, 1.0);
    assert!((share - 1.0).abs() < 1e-12, "{share}");
    let whole_rms = f(&spin["heldout"]["mean_rms"]);
    assert!(
        (rms - whole_rms).abs() <= 1e-12 * whole_rms,
        "{rms} vs {whole_rms}"
    );
    // `bend` turns joint 1 against joint 0, and the weights blend over the whole height:
    // nearly all of the sphere stretches, but for small caps at its poles.
    let bend = compare(&a, &b, &["--clips", "bend"]);
    let (da, drms, dshare) = figures(&bend, "deforming");
    let (ra, rrms, rshare) = figures(&bend, "rigid");
    assert!(da > 0.9 && ra > 0.0, "deforming {da}, rigid {ra}");
    assert!((da + ra - 1.0).abs() < 1e-12 && (dshare + rshare - 1.0).abs() < 1e-9);
    // The offset is the same everywhere, so are the regions' errors (up to the poses
    // stretching the moved copy slightly differently).
    assert!((drms / rrms - 1.0).abs() < 0.2, "{drms} vs {rrms}");
    // Per frame too, and identical files have no error anywhere.
    let frame = &bend["per_frame"][1]["regions"];
    assert!(f(&frame["deforming"]["area"]) + f(&frame["rigid"]["area"]) > 0.999);
    let same = compare(&a, &a, &["--clips", "bend"]);
    assert_eq!(figures(&same, "deforming").1, 0.0);
    assert_eq!(figures(&same, "rigid").2, 0.0);
    // Human output names both.
    let r = skinlod(&["compare", p(&a), p(&b), "--clips", "bend", "-q"]);
    assert!(r.ok, "{}", r.stderr);
    for want in [
        "where ORIG deforms",
        "where it moves rigidly",
        "of the squared error",
    ] {
        assert!(r.stdout.contains(want), "no '{want}' in:\n{}", r.stdout);
    }
}

#[test]
fn coarse_sphere_is_within_the_sagitta_bound() {
    let dir = Scratch::new("sagitta");
    let r = 1.0;
    let fine = uv_sphere(DVec3::ZERO, r, 64, 32);
    let coarse = uv_sphere(DVec3::ZERO, r, 12, 6);
    let (hf, hc) = (min_face_height(&fine, r), min_face_height(&coarse, r));
    assert!(hc < hf);
    let a = dir.path("fine.glb");
    let b = dir.path("coarse.glb");
    // Unskinned, under a parent node that scales by 2 (and turns and moves): world radius 2.
    let s = 2.0;
    let parent = json!({
        "translation": [3.0, -1.0, 2.0],
        "rotation": quat(DVec3::new(0.3, 1.0, 0.2), 40.0),
        "scale": [s, s, s]
    });
    for (path, g) in [(&a, &fine), (&b, &coarse)] {
        let layout = Layout {
            meshes: vec![vec![whole(g)]],
            skinned: false,
            clips: Clips::None,
            parent: parent.clone(),
            skin_copies: false,
        };
        write_glb(path, &layout);
    }
    let v = compare(&a, &b, &[]);
    assert_eq!(v["frames"], 1);
    assert_eq!(v["frame_selection"], "rest");
    assert!(v["fit"].is_null() && v["heldout"].is_null());
    assert!(v["notes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|n| n.as_str().unwrap().contains("no animations")));
    assert_eq!(
        v["triangles"],
        json!([fine.triangles.len(), coarse.triangles.len()])
    );
    assert_eq!(v["max_influences"], json!([0, 0]));
    let diag = f(&v["per_frame"][0]["diagonal"]);
    // A sphere of radius 2r: its bounding box, whatever the rotation, lies between the
    // cube of side 2 * 2r * hf and the rotated cube's box.
    assert!(diag > 2.0 * s * r * hf * 3f64.sqrt() - 1e-4 && diag < 2.0 * s * r * 3.0);
    // Both polyhedra lie between radius s r hc and s r: no point is further from the other
    // surface than s r (1 - hc).
    let bound = s * r * (1.0 - hc);
    let (rms, max) = (f(&v["mean_rms"]) * diag, f(&v["worst_max"]) * diag);
    assert!(rms > 0.0 && rms <= max, "rms {rms} max {max}");
    assert!(max <= bound + 1e-5, "max {max} > bound {bound}");
    // The coarse faces do sink in by about the sagitta difference.
    assert!(
        max >= 0.5 * s * r * (hf - hc),
        "max {max} vs {}",
        s * r * (hf - hc)
    );
}

#[test]
fn structure_changes_give_zero() {
    let dir = Scratch::new("structure");
    let g = uv_sphere(DVec3::ZERO, 1.0, 24, 12);
    let n = g.triangles.len();
    let orig = dir.path("orig.glb");
    write_glb(&orig, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    // One mesh with two primitives.
    let two_prims = dir.path("two-prims.glb");
    write_glb(
        &two_prims,
        &skinned(
            vec![vec![prim(&g, 0..n / 3), prim(&g, n / 3..n)]],
            Clips::SpinBend,
        ),
    );
    // Two meshes on two skinned nodes, and the clips stored in the other order.
    let two_meshes = dir.path("two-meshes.glb");
    write_glb(
        &two_meshes,
        &skinned(
            vec![vec![prim(&g, 0..n / 2)], vec![prim(&g, n / 2..n)]],
            Clips::BendSpin,
        ),
    );
    for simp in [&two_prims, &two_meshes] {
        let v = compare(&orig, simp, &[]);
        for (set, rms, max, _) in frames(&v) {
            assert_eq!((rms, max), (0.0, 0.0), "{}: {set}", simp.display());
        }
        assert_eq!(v["triangles"], json!([n, n]));
        assert!(v["clips"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["matched_by"] == "name" && c["original"] == c["simplified"]));
    }
    // And the other way round, merged back.
    let v = compare(&two_meshes, &orig, &[]);
    assert_eq!(f(&v["worst_max"]), 0.0);
}

#[test]
fn a_simplified_file_without_the_clip_is_an_error() {
    let dir = Scratch::new("noclip");
    let g = uv_sphere(DVec3::ZERO, 1.0, 12, 6);
    let orig = dir.path("orig.glb");
    let spin = dir.path("spin-only.glb");
    let none = dir.path("static.glb");
    write_glb(&orig, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    write_glb(&spin, &skinned(vec![vec![whole(&g)]], Clips::Spin));
    write_glb(&none, &skinned(vec![vec![whole(&g)]], Clips::None));
    // SIMP has no clip 1 ('bend' is neither a name nor an index there).
    let r = skinlod(&["compare", p(&orig), p(&spin), "-q"]);
    assert!(!r.ok);
    assert!(
        r.stderr.contains("no clip matching") && r.stderr.contains("'bend'"),
        "{}",
        r.stderr
    );
    // Only the clip they share works.
    let v = compare(&orig, &spin, &["--clips", "spin"]);
    assert_eq!(f(&v["worst_max"]), 0.0);
    // SIMP without animations at all.
    let r = skinlod(&["compare", p(&orig), p(&none), "-q"]);
    assert!(!r.ok);
    assert!(r.stderr.contains("no animations"), "{}", r.stderr);
    // An unknown --clips name lists ORIG's clips.
    let r = skinlod(&["compare", p(&orig), p(&orig), "--clips", "walk"]);
    assert!(!r.ok);
    assert!(
        r.stderr.contains("walk") && r.stderr.contains("spin"),
        "{}",
        r.stderr
    );
    // ORIG without animations: the rest pose only, whatever SIMP has.
    let v = compare(&none, &orig, &[]);
    assert_eq!(v["frames"], 1);
    assert_eq!(f(&v["worst_max"]), 0.0);
}

#[test]
fn bad_inputs_fail_clearly() {
    let dir = Scratch::new("bad");
    let g = uv_sphere(DVec3::ZERO, 1.0, 12, 6);
    let good = dir.path("good.glb");
    write_glb(&good, &skinned(vec![vec![whole(&g)]], Clips::Spin));
    let missing = dir.path("missing.glb");
    let text = dir.path("notes.glb");
    std::fs::write(&text, "these are not the droids").unwrap();

    let r = skinlod(&["compare", p(&missing), p(&good)]);
    assert!(!r.ok);
    assert!(
        r.stderr.contains("missing.glb") && r.stderr.contains("no such file"),
        "{}",
        r.stderr
    );
    let r = skinlod(&["compare", p(&good), p(&missing)]);
    assert!(!r.ok && r.stderr.contains("SIMP"), "{}", r.stderr);
    let r = skinlod(&["compare", p(&good), p(&text)]);
    assert!(!r.ok);
    assert!(
        r.stderr.contains("notes.glb") && r.stderr.contains("not a glTF"),
        "{}",
        r.stderr
    );
    let r = skinlod(&["compare", p(&good), p(&good), "--frames", "many"]);
    assert!(!r.ok && r.stderr.contains("'many'"), "{}", r.stderr);
    let r = skinlod(&["compare", p(&good)]);
    assert!(!r.ok);
}

#[test]
fn an_empty_scene_is_infinitely_far_or_an_error() {
    let dir = Scratch::new("empty");
    let g = uv_sphere(DVec3::ZERO, 1.0, 12, 6);
    let sphere = dir.path("sphere.glb");
    let empty = dir.path("empty.glb");
    let rigid = |meshes| Layout {
        meshes,
        skinned: false,
        clips: Clips::None,
        parent: json!({}),
        skin_copies: false,
    };
    write_glb(&sphere, &rigid(vec![vec![whole(&g)]]));
    write_glb(&empty, &rigid(vec![]));
    // Everything was lost: infinite distances, which JSON writes as null.
    let v = compare(&sphere, &empty, &[]);
    assert_eq!(v["triangles"], json!([g.triangles.len(), 0]));
    assert!(v["worst_max"].is_null() && v["mean_rms"].is_null(), "{v}");
    // Nothing to compare against.
    let r = skinlod(&["compare", p(&empty), p(&sphere)]);
    assert!(!r.ok && r.stderr.contains("no triangles"), "{}", r.stderr);
}

#[test]
fn shared_models_agree_with_the_simplify_report() {
    let Some(models) = models_dir() else {
        return;
    };
    let dir = Scratch::new("shared");
    for name in ["Fox.glb", "CesiumMan.glb"] {
        let input = models.join(name);
        assert!(input.is_file(), "{} is absent", input.display());
        let out = dir.path(&format!("lod-{name}"));
        let s = run_json("simplify", &input, &out, &["--ratio", "0.25"]);
        let v = compare(&input, &out, &[]);
        for key in ["mean_rms", "worst_rms", "worst_max"] {
            let x = f(&v[key]);
            assert!(x.is_finite() && x > 0.0 && x < 0.5, "{name} {key} {x}");
        }
        assert_eq!(v["triangles"][0], s["triangles_in"], "{name}");
        assert_eq!(v["triangles"][1], s["triangles_out"], "{name}");
        assert_eq!(v["max_influences"][1], s["max_influences"], "{name}");
        // The same frames: simplify's fit poses are the bind pose plus our fit frames.
        assert_eq!(
            v["fit"]["frames"].as_u64().unwrap() + 1,
            s["fit_poses"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(v["heldout"]["frames"], s["heldout_poses"], "{name}");
        // The same metric on the same frames: only the world-space scene, the .glb round
        // trip (f32 positions, quantised weights) and the rest-vs-bind frame differ.
        let (ours, theirs) = (f(&v["heldout"]["mean_rms"]), f(&s["heldout"]["rms"]));
        assert!(
            (ours - theirs).abs() <= 0.05 * theirs,
            "{name}: compare held-out rms {ours} vs simplify {theirs}"
        );
        let (ours, theirs) = (f(&v["heldout"]["worst_max"]), f(&s["heldout"]["max"]));
        assert!(
            (ours - theirs).abs() <= 0.1 * theirs,
            "{name}: compare held-out max {ours} vs simplify {theirs}"
        );
        println!(
            "{name}: compare held-out rms {:.4e} (simplify {:.4e}), {:.2} s",
            f(&v["heldout"]["mean_rms"]),
            f(&s["heldout"]["rms"]),
            f(&v["seconds"])
        );
    }
}

/// Extreme targets never leave a mesh empty (which no glTF can hold): RobotExpressive has
/// 19 meshes, and `--triangles 10` asks for less than one triangle each.
#[test]
fn extreme_targets_keep_every_mesh() {
    let Some(models) = models_dir() else {
        return;
    };
    let dir = Scratch::new("extreme");
    let input = models.join("RobotExpressive.glb");
    let out = dir.path("tiny.glb");
    let v = run_json("simplify", &input, &out, &["--triangles", "10"]);
    let parts = v["parts"].as_array().unwrap();
    assert_eq!(parts.len(), 19);
    for part in parts {
        assert!(part["triangles_out"].as_u64().unwrap() > 0, "{part}");
    }
    assert!(out.is_file());
}

/// A mesh, or a group of meshes simplified together, that cannot reach its share of the
/// target is named, with where it stopped, in the JSON's warnings and on stderr, and no other
/// is: at `--ratio 0.1` with `--seams keep` most of KayKit's meshes stop at their seam floor
/// (a fifth of their vertices are UV-seam junctions), its head and face among them, which
/// share a border. The face, welded to the held-up head, is not crushed against it: it stops
/// where it is no worse than simplified on its own (`--separate-meshes`). With the default
/// priced seams, every mesh reaches its share, at 0.1 and at 0.05.
#[test]
fn meshes_held_up_above_their_target_are_named() {
    let Some(models) = models_dir() else {
        return;
    };
    let dir = Scratch::new("held-up");
    let input = models.join("KayKitMannequin/manny_med_mod.gltf");
    let out = dir.path("lod.glb");
    for ratio in ["0.1", "0.05"] {
        let priced = run_json(
            "simplify",
            &input,
            &out,
            &["--ratio", ratio, "--method", "static", "--samples", "500"],
        );
        // Meshes welded together share their budget: the file's total is the promise.
        let parts = priced["parts"].as_array().unwrap();
        let want: u64 = parts
            .iter()
            .map(|part| {
                let n = part["triangles_in"].as_u64().unwrap() as f64;
                (n * ratio.parse::<f64>().unwrap()).round() as u64
            })
            .sum();
        let got = priced["triangles_out"].as_u64().unwrap();
        assert!(
            got <= want + 2 * parts.len() as u64,
            "priced seams, {ratio}: {got} for {want}"
        );
        assert!(
            !priced.to_string().contains("stopped at"),
            "priced seams, {ratio}: {}",
            priced["warnings"]
        );
    }
    let options = [
        "--ratio",
        "0.1",
        "--method",
        "static",
        "--samples",
        "500",
        "--seams",
        "keep",
    ];
    let v = run_json("simplify", &input, &out, &options);
    let warnings: Vec<&str> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    // Meshes by group (a mesh and the meshes simplified with it): names and triangle counts.
    let mut groups: std::collections::BTreeMap<Vec<u64>, (Vec<String>, u64, u64, u64)> =
        Default::default();
    for part in v["parts"].as_array().unwrap() {
        let mut members: Vec<u64> = part["simplified_with"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m.as_u64().unwrap())
            .collect();
        members.push(part["mesh"].as_u64().unwrap());
        members.sort_unstable();
        let n = part["triangles_in"].as_u64().unwrap();
        let g = groups.entry(members).or_default();
        g.0.push(format!("'{}'", part["name"].as_str().unwrap()));
        g.1 += n;
        g.2 += (n as f64 * 0.1).round() as u64;
        g.3 += part["triangles_out"].as_u64().unwrap();
    }
    let (mut held_up, mut groups_held_up) = (0, 0);
    for (members, (names, n, want, got)) in &groups {
        let line = format!("stopped at {got} triangles of {n} (asked for {want})");
        let named = warnings
            .iter()
            .any(|w| w.contains(&line) && names.iter().all(|name| w.contains(name.as_str())));
        // One or two above is on target: a collapse removes one or two triangles.
        assert_eq!(
            named,
            *got > want + 2,
            "{names:?}: {got} of {n}, warnings {warnings:?}"
        );
        held_up += usize::from(named);
        groups_held_up += usize::from(named && members.len() > 1);
    }
    assert!(held_up >= 4, "most meshes should be held up: {warnings:?}");
    assert_eq!(groups_held_up, 1, "the head and face: {warnings:?}");
    let stops = warnings.iter().filter(|w| w.contains("stopped at")).count();
    assert_eq!(stops, held_up, "{warnings:?}");
    let r = skinlod(&[&["simplify", p(&input), "-o", p(&out)][..], &options].concat());
    assert!(r.ok, "{}", r.stderr);
    for w in warnings.iter().filter(|w| w.contains("stopped at")) {
        assert!(r.stderr.contains(&format!("note: {w}")), "{}", r.stderr);
    }
    let separate = run_json(
        "simplify",
        &input,
        &out,
        &[&options[..], &["--separate-meshes"]].concat(),
    );
    let face = |v: &Value| {
        let parts = v["parts"].as_array().unwrap();
        let face = parts
            .iter()
            .find(|p| p["name"] == "Mannequin_Medium_Head.006")
            .unwrap();
        (
            f(&face["fit"]["rms"]),
            face["triangles_out"].as_u64().unwrap(),
        )
    };
    let ((joined, n_joined), (alone, n_alone)) = (face(&v), face(&separate));
    assert!(
        joined <= alone,
        "the face: {n_joined} triangles at {joined} welded, {n_alone} at {alone} alone"
    );
}

/// RobotExpressive's hands are two meshes each, with a copy of the skin each, that make up a
/// closed surface: it stays closed in the LOD, whatever the method.
#[test]
fn robot_hands_stay_closed() {
    let Some(models) = models_dir() else {
        return;
    };
    let dir = Scratch::new("robot-welded");
    let input = models.join("RobotExpressive.glb");
    let orig = skinlod_gltf::load(&input).unwrap();
    let hand = |a: &skinlod_gltf::Asset, name: &str| {
        let i = |n: String| a.parts.iter().position(|p| p.name == n).unwrap();
        [i(format!("{name}_1")), i(format!("{name}_2"))]
    };
    for name in ["HandR", "HandL"] {
        assert_eq!(
            open_edges_of(&orig, &hand(&orig, name)),
            0,
            "{name} in the input"
        );
    }
    for method in ["static", "mohr", "articulated"] {
        let out = dir.path(&format!("{method}.glb"));
        let options = ["--ratio", "0.1", "--method", method, "--samples", "500"];
        run_json("simplify", &input, &out, &options);
        let lod = skinlod_gltf::load(&out).unwrap();
        for name in ["HandR", "HandL"] {
            assert_eq!(open_edges_of(&lod, &hand(&lod, name)), 0, "{method} {name}");
        }
    }
}

/// `simplify --json` has one entry per glTF primitive: triangles in and out that add up to
/// the mesh's, and each primitive's own error (a single primitive's is the mesh's); the
/// table has a line per primitive.
#[test]
fn simplify_reports_every_primitive() {
    let dir = Scratch::new("primitives");
    let g = uv_sphere(DVec3::ZERO, 1.0, 24, 12);
    let n = g.triangles.len();
    let one = dir.path("one.glb");
    write_glb(&one, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    let two = dir.path("two.glb");
    write_glb(
        &two,
        &skinned(
            vec![vec![prim(&g, 0..n / 3), prim(&g, n / 3..n)]],
            Clips::SpinBend,
        ),
    );
    let out = dir.path("out.glb");
    let json_of = |input: &Path| run_json("simplify", input, &out, &["--ratio", "0.5"]);
    let v = json_of(&one);
    let part = &v["parts"][0];
    assert_eq!(part["primitives"].as_array().unwrap().len(), 1);
    assert_eq!(part["primitives"][0]["heldout"], part["heldout"]);
    assert_eq!(
        part["primitives"][0]["triangles_out"],
        part["triangles_out"]
    );

    let v = json_of(&two);
    let part = &v["parts"][0];
    let prims = part["primitives"].as_array().unwrap();
    assert_eq!(prims.len(), 2);
    let sum = |k: &str| prims.iter().map(|q| q[k].as_u64().unwrap()).sum::<u64>();
    assert_eq!(sum("triangles_in"), part["triangles_in"].as_u64().unwrap());
    assert_eq!(
        sum("triangles_out"),
        part["triangles_out"].as_u64().unwrap()
    );
    assert_eq!(prims[0]["triangles_in"].as_u64().unwrap() as usize, n / 3);
    for q in prims {
        let rms = f(&q["heldout"]["rms"]);
        assert!(rms > 0.0 && rms < 0.05, "{q}");
        assert!(f(&q["heldout"]["max"]) >= rms, "{q}");
    }
    let r = skinlod(&["simplify", p(&two), "-o", p(&out), "--ratio", "0.5"]);
    assert!(r.ok, "{}", r.stderr);
    assert!(
        r.stdout.contains("primitive 0") && r.stdout.contains("primitive 1"),
        "{}",
        r.stdout
    );
}

/// `--samples` sets how densely the report measures, and nothing else: the written file is
/// the same, the errors close (a sphere at half its triangles, 300 against 20,000 samples).
#[test]
fn report_samples_change_the_report_not_the_file() {
    let dir = Scratch::new("samples");
    let g = uv_sphere(DVec3::ZERO, 1.0, 24, 12);
    let input = dir.path("ball.glb");
    write_glb(&input, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    let run = |samples: &str| -> (Value, Vec<u8>) {
        let out = dir.path(&format!("out-{samples}.glb"));
        let v = run_json(
            "simplify",
            &input,
            &out,
            &["--ratio", "0.5", "--samples", samples],
        );
        (v, std::fs::read(&out).unwrap())
    };
    let (dense, dense_file) = run("20000");
    let (sparse, sparse_file) = run("300");
    assert!(
        dense_file == sparse_file,
        "--samples changed the output file"
    );
    let (d, s) = (f(&dense["heldout"]["rms"]), f(&sparse["heldout"]["rms"]));
    assert!(
        d > 0.0 && (s - d).abs() < 0.25 * d,
        "held-out rms {s} with 300 samples vs {d}"
    );
    assert_ne!(dense["heldout"], sparse["heldout"], "--samples was ignored");
}

/// `lods` writes one file per ratio, named after the input, and each level is the file
/// `simplify --ratio` writes for that ratio, byte for byte: the chain is one pass of the same
/// collapse sequence, stopped at each level. The JSON has a record per level and, like every
/// other record, reports the output's influence maximum (not the `--max-influences` flag).
#[test]
fn lods_writes_each_level_as_simplify_would() {
    let dir = Scratch::new("lods");
    let g = uv_sphere(DVec3::ZERO, 1.0, 24, 12);
    let input = dir.path("ball.glb");
    write_glb(&input, &skinned(vec![vec![whole(&g)]], Clips::SpinBend));
    let out = dir.path("levels");
    let ratios = ["0.5", "0.25", "0.1"];
    let joined = ratios.join(",");
    let v = run_json(
        "lods",
        &input,
        &out,
        &["--ratios", &joined, "--max-influences", "0"],
    );
    let lods = v["lods"].as_array().unwrap();
    assert_eq!(lods.len(), ratios.len());
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["ball_lod1.glb", "ball_lod2.glb", "ball_lod3.glb"]);
    let tin = v["triangles_in"].as_u64().unwrap();
    assert_eq!(tin as usize, g.triangles.len());
    let mut previous = tin;
    for (lod, ratio) in lods.iter().zip(ratios) {
        let tout = lod["triangles_out"].as_u64().unwrap();
        assert!(tout < previous, "{lod}");
        previous = tout;
        let expected = dir.path(&format!("simplify-{ratio}.glb"));
        let extra = ["--ratio", ratio, "--max-influences", "0"];
        let sv = run_json("simplify", &input, &expected, &extra);
        let level = std::fs::read(lod["output"].as_str().unwrap()).unwrap();
        assert!(
            level == std::fs::read(&expected).unwrap(),
            "ratio {ratio}: lods and simplify wrote different files"
        );
        assert_eq!(lod["triangles_out"], sv["triangles_out"]);
        assert_eq!(lod["heldout"], sv["heldout"]);
        assert_eq!(lod["max_influences"], sv["max_influences"]);
    }
    let most = lods
        .iter()
        .map(|l| l["max_influences"].as_u64().unwrap())
        .max();
    assert_eq!(v["max_influences"].as_u64(), most);
    assert!((1..=8).contains(&most.unwrap()), "{v}");
}

/// Edges of the meshes of a file, all together and keyed by their rest end points, that
/// fewer or more than two triangles use: none where the meshes make up a closed surface
/// without cracks.
fn open_edges(file: &Path) -> usize {
    let asset = skinlod_gltf::load(file).unwrap();
    open_edges_of(&asset, &(0..asset.parts.len()).collect::<Vec<_>>())
}

/// [`open_edges`] of some of the asset's meshes.
fn open_edges_of(asset: &skinlod_gltf::Asset, parts: &[usize]) -> usize {
    let mut count: std::collections::HashMap<[[u64; 3]; 2], usize> = Default::default();
    for &p in parts {
        let m = &asset.parts[p].mesh;
        for t in 0..m.triangle_count() {
            let v = m.triangle_vertices(t);
            for k in 0..3 {
                let key = |i: u32| m.positions[i as usize].to_array().map(f64::to_bits);
                let (a, b) = (key(v[k]), key(v[(k + 1) % 3]));
                *count.entry([a.min(b), a.max(b)]).or_default() += 1;
            }
        }
    }
    count.values().filter(|&&n| n != 2).count()
}

/// A closed sphere written as two meshes that meet at the equator (skinned with one skin,
/// with a copy of the skin each, or rigid under one node) stays closed in every LOD: the two
/// meshes are simplified together, the JSON and a note say so, and the file keeps the
/// budget. With `--separate-meshes`, and as separate files, the halves open at the equator,
/// which shows the check can fail. A sphere and its double-sided copy are not joined.
#[test]
fn meshes_that_share_a_border_stay_welded() {
    let dir = Scratch::new("welded");
    let g = uv_sphere(DVec3::ZERO, 1.0, 48, 24);
    let n = g.triangles.len();
    let halves = || vec![vec![prim(&g, 0..n / 2)], vec![prim(&g, n / 2..n)]];
    let layouts = [
        ("one-skin", skinned(halves(), Clips::SpinBend)),
        (
            "skin-copies",
            Layout {
                skin_copies: true,
                ..skinned(halves(), Clips::SpinBend)
            },
        ),
        (
            "rigid",
            Layout {
                meshes: halves(),
                skinned: false,
                clips: Clips::None,
                parent: json!({"translation": [1.0, 2.0, 3.0]}),
                skin_copies: false,
            },
        ),
    ];
    for (name, layout) in &layouts {
        let input = dir.path(&format!("{name}.glb"));
        write_glb(&input, layout);
        assert_eq!(open_edges(&input), 0, "{name}: the input is closed");
        for method in ["static", "articulated"] {
            let out = dir.path(&format!("{name}-{method}.glb"));
            let v = run_json(
                "simplify",
                &input,
                &out,
                &["--ratio", "0.1", "--method", method],
            );
            assert_eq!(open_edges(&out), 0, "{name} {method}: the LOD cracked");
            let parts = v["parts"].as_array().unwrap();
            assert_eq!(parts[0]["simplified_with"], json!([1]), "{name}");
            assert_eq!(parts[1]["simplified_with"], json!([0]), "{name}");
            assert!(parts.iter().all(|p| f(&p["triangles_out"]) > 0.0), "{name}");
            let out_tris = f(&v["triangles_out"]);
            assert!(
                out_tris <= 0.1 * n as f64 + 2.0,
                "{name} {method}: {out_tris}"
            );
            // The two meshes are measured together too, as one surface, and that is the
            // file's error (they are its only unit).
            let groups = v["groups"].as_array().unwrap();
            assert_eq!(groups.len(), 1, "{name}");
            assert_eq!(groups[0]["meshes"], json!([0, 1]), "{name}");
            assert_eq!(f(&groups[0]["triangles_in"]), n as f64, "{name}");
            assert_eq!(f(&groups[0]["triangles_out"]), out_tris, "{name}");
            let set = if *name == "rigid" { "fit" } else { "heldout" };
            assert_eq!(v["heldout"], groups[0][set], "{name} {method}");
            assert_eq!(v["fit"], groups[0]["fit"], "{name} {method}");
            let warnings = v["warnings"].as_array().unwrap();
            assert!(
                warnings.iter().any(|w| w
                    .as_str()
                    .unwrap()
                    .contains("meshes 0 'mesh0' and 1 'mesh1' share a border")),
                "{name}: {warnings:?}"
            );
        }
        // Asked to keep them apart, the meshes go one by one and the equator opens.
        let apart = dir.path(&format!("{name}-apart.glb"));
        let v = run_json(
            "simplify",
            &input,
            &apart,
            &["--ratio", "0.1", "--separate-meshes"],
        );
        assert_eq!(v["groups"], json!([]), "{name}");
        assert!(
            open_edges(&apart) > 10,
            "{name}: simplified apart, it should crack"
        );
        // A LOD chain: every level closed.
        let lods = dir.path(&format!("{name}-lods"));
        run_json("lods", &input, &lods, &["--ratios", "0.5,0.2,0.05"]);
        for i in 1..=3 {
            let level = lods.join(format!("{name}_lod{i}.glb"));
            assert_eq!(open_edges(&level), 0, "{name} level {i} cracked");
        }
    }
    // A sphere and its double-sided copy (the same vertices, triangles reversed) overlap
    // rather than meet: not joined (welded, every edge would have four triangles).
    let mut back = whole(&g);
    back.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    let input = dir.path("double-sided.glb");
    write_glb(
        &input,
        &skinned(vec![vec![whole(&g)], vec![back]], Clips::SpinBend),
    );
    let v = run_json(
        "simplify",
        &input,
        &dir.path("double-sided-lod.glb"),
        &["--ratio", "0.1"],
    );
    assert_eq!(v["groups"], json!([]));
    for part in v["parts"].as_array().unwrap() {
        assert_eq!(part["simplified_with"], json!([]), "{part}");
        assert!(f(&part["triangles_out"]) <= 0.1 * n as f64 + 2.0, "{part}");
    }
    // The halves as separate files, simplified separately and put back together.
    let mut soup = Vec::new();
    for (i, half) in halves().into_iter().enumerate() {
        let input = dir.path(&format!("half{i}.glb"));
        write_glb(&input, &skinned(vec![half], Clips::SpinBend));
        let out = dir.path(&format!("half{i}-lod.glb"));
        run_json("simplify", &input, &out, &["--ratio", "0.1"]);
        let lod = skinlod_gltf::load(&out).unwrap();
        soup.push(lod.parts[0].mesh.clone());
    }
    let both = dir.path("halves-apart.glb");
    let mut layout = skinned(Vec::new(), Clips::SpinBend);
    for m in &soup {
        layout.meshes.push(vec![Prim {
            positions: m.positions.clone(),
            triangles: m.vertex_triangles(),
        }]);
    }
    write_glb(&both, &layout);
    assert!(
        open_edges(&both) > 10,
        "halves simplified apart should crack"
    );
}

/// `--frames all` on a clip of more keyframes than a comparison takes is refused up front,
/// with the way out (`--frames N`), rather than posing and measuring both files tens of
/// thousands of times.
#[test]
fn frames_all_is_bounded() {
    let dir = Scratch::new("many-keys");
    let n = 25_000;
    let times: Vec<f32> = (0..n).map(|k| k as f32 * 0.01).collect();
    let values: Vec<f32> = (0..n)
        .flat_map(|k| {
            let h = (k as f32 * 0.001).sin() * 0.3;
            [0.0, 0.0, h.sin(), h.cos()]
        })
        .collect();
    let (doc, bin) = common::skinned_quad(Some(common::AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times,
        values,
    }));
    let file = dir.path("keys.glb");
    common::write_glb(&file, &doc, &bin);
    let r = skinlod(&["compare", p(&file), p(&file), "--frames", "all"]);
    assert!(!r.ok, "{}", r.stdout);
    assert!(
        r.stderr.contains("25000 keyframes") && r.stderr.contains("--frames N"),
        "{}",
        r.stderr
    );
    let r = skinlod(&["compare", p(&file), p(&file), "--frames", "5", "--json"]);
    assert!(r.ok, "{}", r.stderr);
}

// ---------------------------------------------------------------------------------------------
// Texture fidelity.

/// `path`'s GLB with its JSON chunk edited by `edit`, written to `out`.
fn edit_glb(path: &Path, out: &Path, edit: impl FnOnce(&mut Value)) {
    let bytes = std::fs::read(path).unwrap();
    let word = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    let json_len = word(12);
    let mut doc: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    edit(&mut doc);
    let mut json = serde_json::to_vec(&doc).unwrap();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let rest = &bytes[20 + json_len..];
    let mut glb = Vec::new();
    glb.extend_from_slice(&bytes[..8]);
    glb.extend_from_slice(&((20 + json.len() + rest.len()) as u32).to_le_bytes());
    glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json);
    glb.extend_from_slice(rest);
    std::fs::write(out, glb).unwrap();
}

/// The texture error is zero for a copy, the offset itself for a texture transform that
/// shifts every coordinate, and near zero for gltfpack's quantised UVs read through the
/// `KHR_texture_transform` that dequantises them (without it they would be off by the
/// transform's scale of about 16).
#[test]
fn texture_error_has_known_answers() {
    let Some(models) = models_dir() else {
        return;
    };
    let input = models.join("CesiumMan.glb");
    let dir = Scratch::new("texture");
    let texture = |simp: &Path| compare(&input, simp, &["--samples", "4000"])["texture"].clone();

    let same = texture(&input);
    assert!(
        f(&same["median"]) < 1e-12 && f(&same["p95"]) < 1e-12,
        "{same}"
    );
    assert_eq!(f(&same["moved"]), 0.0);

    let shifted = dir.path("shifted.glb");
    edit_glb(&input, &shifted, |doc| {
        let info = &mut doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"];
        info["extensions"] = json!({"KHR_texture_transform": {"offset": [0.3, 0.4]}});
        doc["extensionsUsed"] = json!(["KHR_texture_transform"]);
    });
    let t = texture(&shifted);
    assert!((f(&t["median"]) - 0.5).abs() < 1e-6, "{t}");
    assert!((f(&t["p95"]) - 0.5).abs() < 1e-6, "{t}");
    assert_eq!(f(&t["moved"]), 1.0);
    assert_eq!(f(&t["unmatched"]), 0.0);

    // A material renamed in SIMP is a material SIMP lacks: its surface counts as moved.
    let renamed = dir.path("renamed.glb");
    edit_glb(&input, &renamed, |doc| {
        for m in doc["materials"].as_array_mut().unwrap() {
            m["name"] = json!("something else");
        }
    });
    let t = texture(&renamed);
    assert_eq!((f(&t["unmatched"]), f(&t["moved"])), (1.0, 1.0), "{t}");

    let Some(gltfpack) = common::gltfpack() else {
        eprintln!(
            "skipping the gltfpack part: gltfpack not found (bench/peers/setup.sh installs it)"
        );
        return;
    };
    let packed = dir.path("packed.glb");
    let mut cmd = std::process::Command::new(&gltfpack[0]);
    cmd.args(&gltfpack[1..])
        .args(["-i", p(&input), "-o", p(&packed)]);
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = texture(&packed);
    assert!(f(&t["p95"]) < 1e-3 && f(&t["moved"]) < 0.01, "{t}");
}
