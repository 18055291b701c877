//! `write_skinned` / `write_model`: the built-in models written as .glb and read back by our
//! own importer (mesh and poses round trip), plus weight formats, groups and bad input.

mod common;

use common::Scratch;
use glam::{DAffine3, DQuat, DVec3};
use serde_json::Value;
use skinlod::models::{self, Model, Skeleton};
use skinlod::{Influences, Pose, SkinnedMesh};
use skinlod_gltf::{
    load, model_clips, sample_poses, skin_matrices_at, write_model, write_skinned, BuildOptions,
    ClipSelector, ErrorKind, PoseClip, PoseOptions, WeightFormat,
};
use std::path::{Path, PathBuf};

fn read_json(path: &Path) -> Value {
    let b = std::fs::read(path).unwrap();
    let jl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&b[20..20 + jl]).unwrap()
}

/// Largest absolute difference between two affine maps.
fn affine_diff(a: &DAffine3, b: &DAffine3) -> f64 {
    let m = (a.matrix3 - b.matrix3)
        .to_cols_array()
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    m.max((a.translation - b.translation).abs().max_element())
}

/// The loaded mesh is the original up to a renumbering of vertices: same triangles in the
/// same order (`order`: original triangle of each loaded one), positions equal to the
/// original rounded to f32, weights within `weight_tol`.
fn assert_same_mesh(orig: &SkinnedMesh, loaded: &SkinnedMesh, order: &[usize], weight_tol: f64) {
    assert_eq!(loaded.triangle_count(), orig.triangle_count());
    assert_eq!(loaded.vertex_count(), orig.vertex_count());
    assert_eq!(loaded.bone_count, orig.bone_count);
    let mut map: Vec<Option<u32>> = vec![None; orig.vertex_count()];
    let mut back: Vec<Option<u32>> = vec![None; loaded.vertex_count()];
    for (lt, &ot) in order.iter().enumerate() {
        assert_eq!(
            loaded.triangle_group[lt] as usize,
            group_rank(orig, orig.triangle_group[ot])
        );
        let (o, l) = (orig.triangle_vertices(ot), loaded.triangle_vertices(lt));
        for c in 0..3 {
            let (ov, lv) = (o[c] as usize, l[c] as usize);
            assert_eq!(*map[ov].get_or_insert(lv as u32), lv as u32, "vertex {ov}");
            assert_eq!(*back[lv].get_or_insert(ov as u32), ov as u32, "vertex {lv}");
        }
    }
    let mut worst_w = 0.0f64;
    for (ov, lv) in map.iter().enumerate() {
        let lv = lv.expect("every vertex is used") as usize;
        let p = orig.positions[ov];
        let want = DVec3::new(p.x as f32 as f64, p.y as f32 as f64, p.z as f32 as f64);
        assert_eq!(loaded.positions[lv], want, "vertex {ov}");
        let (a, b) = (&orig.influences[ov].0, &loaded.influences[lv].0);
        assert_eq!(
            a.iter().map(|p| p.0).collect::<Vec<_>>(),
            b.iter().map(|p| p.0).collect::<Vec<_>>(),
            "vertex {ov}: bones"
        );
        for (x, y) in a.iter().zip(b) {
            worst_w = worst_w.max((x.1 - y.1).abs());
        }
    }
    assert!(worst_w <= weight_tol, "weights differ by {worst_w}");
}

/// Position of `group` among the mesh's distinct groups (the loaded triangle group).
fn group_rank(mesh: &SkinnedMesh, group: u32) -> usize {
    let mut g = mesh.triangle_group.clone();
    g.sort_unstable();
    g.dedup();
    g.iter().position(|&x| x == group).unwrap()
}

/// Original triangle index of each written triangle: grouped by ascending group, stable.
fn written_order(mesh: &SkinnedMesh) -> Vec<usize> {
    let mut order: Vec<usize> = (0..mesh.triangle_count()).collect();
    order.sort_by_key(|&t| mesh.triangle_group[t]);
    order
}

fn assert_poses_eq(got: &[Pose], want: &[Pose], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: pose count");
    for (j, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.skin.len(), w.skin.len());
        for (k, (a, b)) in g.skin.iter().zip(&w.skin).enumerate() {
            let d = affine_diff(a, b);
            assert!(d <= tol, "{what}: pose {j}, bone {k} differs by {d}");
        }
    }
}

/// Runs the Khronos validator (tests/external/validate.mjs) on `files`: no error, warning,
/// info or hint. Without it (tests/external/setup.sh not run, or no node) the test skips
/// with a visible notice, or fails when `SKINLOD_REQUIRE_VALIDATOR=1`.
fn validate_if_available(files: &[PathBuf]) {
    let ext = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/external");
    // `.ci/run` installs the validator before the tests and sets SKINLOD_REQUIRE_VALIDATOR=1,
    // so there a missing validator or node fails instead of passing unchecked.
    let required = std::env::var_os("SKINLOD_REQUIRE_VALIDATOR").is_some_and(|v| v == "1");
    let unavailable = |why: String| {
        assert!(!required, "SKINLOD_REQUIRE_VALIDATOR=1 but {why}");
        common::skip(&format!("Khronos validator not run: {why}"));
    };
    if !ext.join(".node/node_modules/gltf-validator").is_dir() {
        return unavailable("it is not installed (run tests/external/setup.sh)".into());
    }
    let out = std::process::Command::new("node")
        .arg(ext.join("validate.mjs"))
        .args(files)
        .output();
    match out {
        Err(e) => unavailable(format!("cannot run node ({e})")),
        Ok(o) => {
            let text = String::from_utf8_lossy(&o.stdout);
            println!("{text}");
            assert!(
                o.status.success(),
                "validator failed:\n{text}{}",
                String::from_utf8_lossy(&o.stderr)
            );
            for line in text.lines() {
                assert!(line.contains("errors=0 warnings=0"), "{line}");
            }
            // One line per file, so a validator that printed nothing cannot pass the loop.
            assert_eq!(
                text.lines().count(),
                files.len(),
                "validator output:\n{text}"
            );
        }
    }
}

/// Writes a built-in model, reads it back, and compares mesh and poses.
fn round_trip(model: &Model, dir: &Scratch) -> PathBuf {
    let path = dir.path(&format!("{}.glb", model.name));
    let opts = BuildOptions::default();
    let report = write_model(&path, model, &opts).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert_eq!(report.bytes as u64, std::fs::metadata(&path).unwrap().len());
    assert_eq!(report.triangles, model.mesh.triangle_count());
    assert_eq!(report.animations, 2);

    let asset = load(&path).unwrap();
    assert!(asset.warnings.is_empty(), "{:?}", asset.warnings);
    assert_eq!(asset.parts.len(), 1);
    let part = &asset.parts[0];
    assert!(!part.is_rigid());
    assert_eq!(part.name, model.name);
    assert_same_mesh(&model.mesh, &part.mesh, &written_order(&model.mesh), 1e-6);
    assert_eq!(asset.clip_names(), vec!["fit", "heldout"]);

    // Normals are unit; the column's point outwards, away from its axis.
    let col = part
        .layout
        .find(&skinlod_gltf::AttributeKind::Normal)
        .unwrap();
    for (w, &v) in part.mesh.wedge_vertex.iter().enumerate() {
        let r = &part.mesh.attributes.row(w)[col.offset..col.offset + 3];
        let n = DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64);
        assert!((n.length() - 1.0).abs() < 1e-6);
        if model.name == "column" {
            let p = part.mesh.positions[v as usize];
            assert!(
                n.dot(DVec3::new(p.x, 0.0, p.z)) > 0.0,
                "wedge {w}: {n} at {p}"
            );
        }
    }

    // Skin matrices from the file's animation at every key time.
    let rest = skin_matrices_at(&asset, 0, None, 0.0).unwrap();
    assert_poses_eq(
        &[Pose { skin: rest }],
        &[Pose::bind(model.mesh.bone_count)],
        1e-6,
        "rest",
    );
    for (c, clip) in model_clips(model).iter().enumerate() {
        let mut keys = vec![Pose::bind(model.mesh.bone_count)];
        keys.extend(clip.poses.iter().cloned());
        let got: Vec<Pose> = (0..keys.len())
            .map(|i| Pose {
                skin: skin_matrices_at(&asset, 0, Some(c), i as f64 * opts.seconds_per_pose)
                    .unwrap(),
            })
            .collect();
        assert_poses_eq(&got, &keys, 1e-5, clip.name);

        // sample_poses with every key as a fit pose gives back the bind pose and the clip.
        let sampled = sample_poses(
            &asset,
            0,
            &PoseOptions {
                frames_per_clip: keys.len(),
                clips: Some(vec![ClipSelector::Name(clip.name.into())]),
                all_frames_fit: true,
                ..PoseOptions::default()
            },
        )
        .unwrap();
        assert!(!sampled.synthetic);
        assert!(affine_diff(&sampled.normalization, &DAffine3::IDENTITY) < 1e-12);
        assert!(sampled.poses.heldout.is_empty());
        assert_poses_eq(&sampled.poses.fit, &keys, 1e-5, clip.name);
    }
    path
}

#[test]
fn builtin_models_round_trip() {
    let dir = Scratch::new("build-models");
    let files = vec![
        round_trip(&models::column(0.1, 6), &dir),
        round_trip(&models::creature(0.1, 6), &dir),
    ];
    validate_if_available(&files);
}

#[test]
fn document_structure() {
    let dir = Scratch::new("build-doc");
    let model = models::creature(0.1, 3);
    let path = dir.path("c.glb");
    let opts = BuildOptions {
        seconds_per_pose: 0.5,
        ..BuildOptions::default()
    };
    write_model(&path, &model, &opts).unwrap();
    let doc = read_json(&path);
    let n = model.mesh.bone_count;
    assert_eq!(doc["nodes"].as_array().unwrap().len(), n + 1);
    assert_eq!(doc["nodes"][n]["skin"], 0);
    assert_eq!(doc["skins"][0]["skeleton"], 0);
    assert_eq!(doc["skins"][0]["joints"].as_array().unwrap().len(), n);
    assert_eq!(doc["scenes"][0]["nodes"], serde_json::json!([0, n]));
    // A leg's lower bone: rest translation knee - hip.
    let k = 12 + 1;
    let t = &doc["nodes"][k]["translation"];
    let want = model.skeleton.head[k] - model.skeleton.head[k - 1];
    for c in 0..3 {
        assert!((t[c].as_f64().unwrap() - want[c]).abs() < 1e-6);
    }
    let anim = &doc["animations"][1];
    assert_eq!(anim["name"], "heldout");
    // Translation and rotation for every joint; the rigid poses need no scale.
    assert_eq!(anim["channels"].as_array().unwrap().len(), 2 * n);
    let input = anim["samplers"][0]["input"].as_u64().unwrap() as usize;
    assert_eq!(doc["accessors"][input]["count"], 4);
    assert_eq!(doc["accessors"][input]["max"][0], 1.5);
    let prim = &doc["meshes"][0]["primitives"][0];
    assert!(prim["attributes"]["NORMAL"].is_u64());
    assert!(prim["attributes"].get("JOINTS_1").is_none());
    let idx = prim["indices"].as_u64().unwrap() as usize;
    assert_eq!(doc["accessors"][idx]["componentType"], 5123);

    // Same input, same bytes; bind_key off drops key 0.
    let again = dir.path("c2.glb");
    write_model(&again, &model, &opts).unwrap();
    assert_eq!(
        std::fs::read(&path).unwrap(),
        std::fs::read(&again).unwrap()
    );
    let nobind = dir.path("c3.glb");
    let o = BuildOptions {
        bind_key: false,
        ..opts
    };
    write_model(&nobind, &model, &o).unwrap();
    let asset = load(&nobind).unwrap();
    for (j, pose) in model.poses.heldout.iter().enumerate() {
        let s = skin_matrices_at(&asset, 0, Some(1), j as f64 * 0.5).unwrap();
        assert_poses_eq(
            &[Pose { skin: s }],
            std::slice::from_ref(pose),
            1e-5,
            "no bind",
        );
    }
}

/// A strip of 3 quads along x with 6 bones in a chain, every vertex weighted to all 6, and
/// two triangle groups.
fn six_bone_strip() -> (SkinnedMesh, Skeleton) {
    let mut positions = Vec::new();
    let mut influences = Vec::new();
    for i in 0..4 {
        for y in 0..2 {
            positions.push(DVec3::new(i as f64, y as f64, 0.0));
            let w: Vec<(u32, f64)> = (0..6)
                .map(|k| {
                    (
                        k,
                        1.0 + ((k as f64 - i as f64 * 1.7).abs() + y as f64 * 0.3),
                    )
                })
                .collect();
            influences.push(Influences(w).normalized().unwrap());
        }
    }
    let mut tris = Vec::new();
    for i in 0..3u32 {
        let (a, b, c, d) = (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1);
        tris.push([a, b, c]);
        tris.push([a, c, d]);
    }
    let mut mesh = SkinnedMesh::from_vertices(positions, influences, 6, tris);
    mesh.triangle_group = vec![5, 5, 2, 2, 5, 5];
    let skeleton = Skeleton {
        parent: (0..6).map(|k: usize| k.checked_sub(1)).collect(),
        head: (0..6)
            .map(|k| DVec3::new(0.5 * k as f64, 0.5, 0.0))
            .collect(),
    };
    (mesh, skeleton)
}

/// Skin matrices for local rotations (and a uniform scale on bone 3) about the heads.
fn chain_pose(skeleton: &Skeleton, angle: f64, scale: f64) -> Pose {
    let mut world: Vec<DAffine3> = Vec::new();
    for k in 0..skeleton.head.len() {
        let h = skeleton.head[k];
        let s = if k == 3 { scale } else { 1.0 };
        let local = DAffine3::from_translation(h)
            * DAffine3::from_scale_rotation_translation(
                DVec3::splat(s),
                DQuat::from_rotation_z(angle * k as f64) * DQuat::from_rotation_x(0.3 * angle),
                DVec3::ZERO,
            )
            * DAffine3::from_translation(-h);
        world.push(match skeleton.parent[k] {
            Some(p) => world[p] * local,
            None => local,
        });
    }
    Pose { skin: world }
}

#[test]
fn eight_influences_groups_weight_formats_and_scale() {
    let dir = Scratch::new("build-strip");
    let (mesh, skeleton) = six_bone_strip();
    let poses = vec![
        chain_pose(&skeleton, 0.2, 1.0),
        chain_pose(&skeleton, -0.4, 1.25),
        chain_pose(&skeleton, 1.4, 0.8),
    ];
    let clips = [PoseClip {
        name: "wave",
        poses: &poses,
    }];
    for (fmt, tol, ct) in [
        (WeightFormat::Float, 1e-6, 5126),
        (WeightFormat::U16, 1.0 / 65535.0 + 1e-9, 5123),
        (WeightFormat::U8, 1.0 / 255.0 + 1e-9, 5121),
    ] {
        let path = dir.path(&format!("strip-{ct}.glb"));
        let opts = BuildOptions {
            weights: fmt,
            ..BuildOptions::default()
        };
        write_skinned(&path, "strip", &mesh, &skeleton, &clips, &opts).unwrap();
        let doc = read_json(&path);
        let prims = doc["meshes"][0]["primitives"].as_array().unwrap();
        assert_eq!(prims.len(), 2);
        let w1 = prims[0]["attributes"]["WEIGHTS_1"].as_u64().unwrap() as usize;
        assert_eq!(doc["accessors"][w1]["componentType"], ct);
        // Bone 3 scales, so it alone has a scale channel.
        let scaled: Vec<u64> = doc["animations"][0]["channels"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["target"]["path"] == "scale")
            .map(|c| c["target"]["node"].as_u64().unwrap())
            .collect();
        assert_eq!(scaled, vec![3]);

        let asset = load(&path).unwrap();
        let part = &asset.parts[0];
        assert_eq!(part.primitives.len(), 2);
        assert_eq!(part.primitives[0].weight_format, Some(fmt));
        // Vertices on the group border are two wedges of one vertex after import.
        assert_eq!(part.mesh.vertex_count(), 8);
        assert_eq!(part.mesh.wedge_vertex.len(), 12);
        assert_same_mesh(&mesh, &part.mesh, &written_order(&mesh), tol);
        let mut keys = vec![Pose::bind(6)];
        keys.extend(poses.iter().cloned());
        for (i, want) in keys.iter().enumerate() {
            let s = skin_matrices_at(&asset, 0, Some(0), i as f64).unwrap();
            assert_poses_eq(
                &[Pose { skin: s }],
                std::slice::from_ref(want),
                1e-5,
                "strip",
            );
        }
    }
}

#[test]
fn bad_input_is_an_error_and_writes_nothing() {
    let dir = Scratch::new("build-bad");
    let (mesh, skeleton) = six_bone_strip();
    let good = vec![chain_pose(&skeleton, 0.2, 1.0)];
    let opts = BuildOptions::default();
    let path = dir.path("bad.glb");
    let run = |mesh: &SkinnedMesh, sk: &Skeleton, poses: &[Pose], o: &BuildOptions, p: &Path| {
        let clips = [PoseClip { name: "c", poses }];
        write_skinned(p, "bad", mesh, sk, &clips, o).unwrap_err()
    };
    let mut short = skeleton.clone();
    short.head.pop();
    short.parent.pop();
    let mut cyclic = skeleton.clone();
    cyclic.parent[0] = Some(5);
    let mut missing = skeleton.clone();
    missing.parent[2] = Some(9);
    let mut sheared = good.clone();
    sheared[0].skin[4].matrix3.x_axis.y += 0.3;
    let mut nan = good.clone();
    nan[0].skin[1].translation.x = f64::NAN;
    let mut empty = mesh.clone();
    empty.triangles.clear();
    empty.triangle_group.clear();
    let cases: Vec<(&str, skinlod_gltf::GltfError)> = vec![
        ("6 bones", run(&mesh, &short, &good, &opts, &path)),
        ("cycle", run(&mesh, &cyclic, &good, &opts, &path)),
        ("parent 9", run(&mesh, &missing, &good, &opts, &path)),
        ("shears", run(&mesh, &skeleton, &sheared, &opts, &path)),
        ("not finite", run(&mesh, &skeleton, &nan, &opts, &path)),
        (
            "5 skin matrices",
            run(&mesh, &skeleton, &[Pose::bind(5)], &opts, &path),
        ),
        ("no triangles", run(&empty, &skeleton, &good, &opts, &path)),
        (
            "seconds_per_pose",
            run(
                &mesh,
                &skeleton,
                &good,
                &BuildOptions {
                    seconds_per_pose: 0.0,
                    ..BuildOptions::default()
                },
                &path,
            ),
        ),
        (
            ".glb name",
            run(&mesh, &skeleton, &good, &opts, &dir.path("x.gltf")),
        ),
    ];
    for (needle, e) in cases {
        assert!(matches!(e.kind, ErrorKind::Output(_)), "{e}");
        assert!(e.to_string().contains(needle), "'{needle}' not in: {e}");
    }
    assert!(dir.files().is_empty(), "{:?}", dir.files());
}

#[test]
fn simplified_lod_round_trip() {
    let dir = Scratch::new("build-lod");
    let model = models::creature(0.1, 2);
    let lod = skinlod::simplify(
        &model.mesh,
        &model.poses.fit,
        skinlod::Target::Triangles(model.mesh.triangle_count() / 4),
        &skinlod::SimplifyOptions::default(),
    )
    .unwrap();
    let path = dir.path("lod.glb");
    write_skinned(
        &path,
        "creature_lod",
        &lod,
        &model.skeleton,
        &model_clips(&model),
        &BuildOptions::default(),
    )
    .unwrap();
    let asset = load(&path).unwrap();
    let part = &asset.parts[0];
    assert_eq!(part.mesh.triangle_count(), lod.triangle_count());
    for (c, clip) in model_clips(&model).iter().enumerate() {
        for (j, pose) in clip.poses.iter().enumerate() {
            let s = skin_matrices_at(&asset, 0, Some(c), (j + 1) as f64).unwrap();
            assert_poses_eq(&[Pose { skin: s }], std::slice::from_ref(pose), 1e-5, "lod");
        }
    }
    validate_if_available(&[path]);
}
