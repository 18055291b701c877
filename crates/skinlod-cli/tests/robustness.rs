//! Robustness of the glTF commands, run through the built binary: writes that fail leave the
//! folder as it was, the thread count changes nothing, `lods` on files of many meshes is
//! `simplify` level by level, and files with several skins are handled or refused clearly.

use glam::DVec3;
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;
use common::{models_dir, Bin, Scratch};

mod cli;
use cli::{accessors, f, p, quat, run_json, skinlod, skinlod_in, uv_sphere, Geom, Run};

// ---------------------------------------------------------------------------------------------
// Test files: UV spheres skinned to two-joint skeletons.

/// Where joint 1 sits above joint 0.
const JOINT1_Y: f64 = 0.5;

/// A node drawing mesh `mesh` with skin `skin`.
struct Instance {
    mesh: usize,
    skin: usize,
}

/// Writes a .glb of skinned spheres: skeleton `s` is joint `j0_s` at `origins[s]` with
/// `j1_s` `JOINT1_Y` above it, skin `s` binds them in that rest pose, and every mesh blends
/// from joint 0 at its bottom to joint 1 at its top. Clip `bend` turns skeleton 0's joint 1
/// about Z (60° over a second); clip `wave`, when there is a second skeleton, turns its
/// joint 1 about X over half a second and holds it there for the other half, so that the two
/// skeletons give different numbers of distinct poses.
fn write_rigs(path: &Path, meshes: &[Geom], origins: &[DVec3], instances: &[Instance]) {
    let mut bin = Bin::default();
    let mut gl_meshes = Vec::new();
    for (m, g) in meshes.iter().enumerate() {
        let pos = accessors::positions(&mut bin, &g.positions);
        let nrm = accessors::normals(
            &mut bin,
            g.positions.iter().map(|&v| (v - g.centre).normalize()),
        );
        let ind = accessors::indices(&mut bin, &g.triangles);
        let joints: Vec<u8> = g.positions.iter().flat_map(|_| [0u8, 1, 0, 0]).collect();
        let j = bin.accessor(&joints, g.positions.len(), 5121, "VEC4", json!({}));
        let weights: Vec<f32> = g
            .positions
            .iter()
            .flat_map(|&v| {
                let w1 = ((v.y - g.centre.y + 1.0) / 2.0).clamp(0.0, 1.0) as f32;
                [1.0 - w1, w1, 0.0, 0.0]
            })
            .collect();
        let w = bin.floats(&weights, 4, "VEC4", json!({}));
        gl_meshes.push(json!({
            "name": format!("ball{m}"),
            "primitives": [{
                "attributes": {"POSITION": pos, "NORMAL": nrm, "JOINTS_0": j, "WEIGHTS_0": w},
                "indices": ind
            }]
        }));
    }
    let mut nodes = Vec::new();
    let mut skins = Vec::new();
    let mut roots = Vec::new();
    for (s, o) in origins.iter().enumerate() {
        roots.push(nodes.len());
        nodes.push(json!({
            "name": format!("j0_{s}"), "children": [nodes.len() + 1],
            "translation": [o.x, o.y, o.z]
        }));
        nodes.push(json!({"name": format!("j1_{s}"), "translation": [0.0, JOINT1_Y, 0.0]}));
        #[rustfmt::skip]
        let ibm: Vec<f32> = vec![
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            -o.x as f32, -o.y as f32, -o.z as f32, 1.0,
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            -o.x as f32, -(o.y + JOINT1_Y) as f32, -o.z as f32, 1.0,
        ];
        let ibm = bin.floats(&ibm, 16, "MAT4", json!({}));
        skins.push(json!({"joints": [2 * s, 2 * s + 1], "inverseBindMatrices": ibm}));
    }
    for (i, inst) in instances.iter().enumerate() {
        roots.push(nodes.len());
        nodes.push(json!({"name": format!("body{i}"), "mesh": inst.mesh, "skin": inst.skin}));
    }
    let clip = |bin: &mut Bin, name: &str, node: usize, times: &[f32], rot: &[[f32; 4]]| {
        let input = bin.floats(
            times,
            1,
            "SCALAR",
            json!({"min": [times[0]], "max": [times[times.len() - 1]]}),
        );
        let output = bin.floats(&rot.concat(), 4, "VEC4", json!({}));
        json!({
            "name": name,
            "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": node, "path": "rotation"}}]
        })
    };
    let mut animations = vec![clip(
        &mut bin,
        "bend",
        1,
        &[0.0, 1.0],
        &[quat(DVec3::Z, 0.0), quat(DVec3::Z, 60.0)],
    )];
    if origins.len() > 1 {
        animations.push(clip(
            &mut bin,
            "wave",
            3,
            &[0.0, 0.5, 1.0],
            &[
                quat(DVec3::X, 0.0),
                quat(DVec3::X, 60.0),
                quat(DVec3::X, 60.0),
            ],
        ));
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "skinlod-cli robustness tests"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "skins": skins,
        "meshes": gl_meshes,
        "animations": animations,
    });
    bin.finish(&mut doc);
    common::write_glb(path, &doc, &bin.data);
}

/// The names of the files and folders in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The binary with `args`, run by `sh` under a file-size limit of `blocks` (512 or 1,024
/// bytes each, as the shell counts them) with SIGXFSZ ignored (inherited through `exec`), so
/// that a write past the limit fails with EFBIG instead of killing the process.
fn skinlod_size_limited(blocks: u64, args: &[&str]) -> Run {
    let script = format!("trap '' XFSZ; ulimit -f {blocks}; exec \"$0\" \"$@\"");
    let out = Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_skinlod"))
        .args(args)
        .output()
        .expect("run sh");
    Run {
        ok: out.status.success(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// One skinned, animated sphere of `segments` x `segments / 2` (one skeleton, clip `bend`).
fn ball(path: &Path, segments: usize) {
    write_rigs(
        path,
        &[uv_sphere(DVec3::ZERO, 1.0, segments, segments / 2)],
        &[DVec3::ZERO],
        &[Instance { mesh: 0, skin: 0 }],
    );
}

// ---------------------------------------------------------------------------------------------
// Atomic writes.

/// A `simplify` whose save fails after the temporary file was made (the write of the
/// temporary file hits a file-size limit; or the final rename fails because the output is an
/// existing folder) exits non-zero with an error naming the output, leaves an existing output
/// byte-identical and no temporary file in the folder. `demo`'s reports (written through the
/// CLI's own atomic writer) behave the same.
#[test]
fn a_failed_save_leaves_the_folder_as_it_was() {
    let dir = Scratch::new("atomic");
    let input = dir.path("ball.glb");
    ball(&input, 64);
    let out = dir.path("out.glb");
    let previous = b"a previous output, not a glb".to_vec();
    std::fs::write(&out, &previous).unwrap();
    // 8 blocks are at most 8 KiB; the output of 2,000 triangles is several times larger.
    let r = skinlod_size_limited(
        8,
        &[
            "simplify",
            p(&input),
            "-o",
            p(&out),
            "-q",
            "--samples",
            "500",
        ],
    );
    assert!(
        !r.ok,
        "simplify succeeded under the size limit: {}",
        r.stdout
    );
    assert!(
        r.stderr.contains(p(&out)),
        "the error does not name the output: {}",
        r.stderr
    );
    assert!(r.stderr.contains("File too large"), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    assert!(
        std::fs::read(&out).unwrap() == previous,
        "the existing output changed"
    );
    assert_eq!(
        names(&dir.0),
        ["ball.glb", "out.glb"],
        "a temporary file was left"
    );

    // The rename fails: the output is a folder.
    let folder = dir.path("folder.glb");
    std::fs::create_dir(&folder).unwrap();
    let r = skinlod(&[
        "simplify",
        p(&input),
        "-o",
        p(&folder),
        "-q",
        "--samples",
        "500",
    ]);
    assert!(!r.ok, "simplify over a folder succeeded");
    assert!(
        r.stderr.contains(p(&folder)),
        "the error does not name the output: {}",
        r.stderr
    );
    assert!(folder.is_dir() && names(&folder).is_empty());
    assert_eq!(
        names(&dir.0),
        ["ball.glb", "folder.glb", "out.glb"],
        "a temporary file was left"
    );

    // demo.json (about 2 KB) cannot be written under a limit of one block.
    let demo = Scratch::new("atomic-demo");
    let (json_before, md_before) = (b"old demo.json".to_vec(), b"old demo.md".to_vec());
    std::fs::write(demo.path("demo.json"), &json_before).unwrap();
    std::fs::write(demo.path("demo.md"), &md_before).unwrap();
    let args = [
        "demo",
        "--models",
        "column",
        "--resolution",
        "0.05",
        "--targets",
        "100",
        "--samples",
        "500",
        "--heldout",
        "2",
        "--no-glb",
        "--quiet",
        "-o",
        p(&demo.0),
    ];
    let r = skinlod_size_limited(1, &args);
    assert!(!r.ok, "demo succeeded under the size limit");
    assert!(r.stderr.contains("demo.json"), "{}", r.stderr);
    assert!(
        std::fs::read(demo.path("demo.json")).unwrap() == json_before,
        "demo.json changed"
    );
    assert!(
        std::fs::read(demo.path("demo.md")).unwrap() == md_before,
        "demo.md changed"
    );
    assert_eq!(
        names(&demo.0),
        ["demo.json", "demo.md"],
        "a temporary file was left"
    );
}

/// `lods` writes its chain all or nothing. When level 2 cannot be written (its file is too
/// large for a file-size limit that level 1 fits under; or its name is an existing folder, so
/// that its rename fails after level 1's succeeded), it exits non-zero naming level 2, and
/// the folder is as it was: no new level file, no temporary file, and the level files that
/// were there before byte-identical. A later run that succeeds replaces them and leaves no
/// temporary or backup file.
#[test]
fn lods_writes_every_level_or_none() {
    let dir = Scratch::new("lods-atomic");
    let input = dir.path("ball.glb");
    ball(&input, 64);
    let common = ["-q", "--samples", "500"];

    // The sizes of the two levels, written without a limit: level 1 (ratio 0.05) is small,
    // level 2 (ratio 0.5) large, so a limit between them fails at level 2.
    let free = dir.path("free");
    let mut args = vec!["lods", p(&input), "-o", p(&free), "--ratios", "0.05,0.5"];
    args.extend(common);
    let r = skinlod(&args);
    assert!(r.ok, "{}", r.stderr);
    let size = |n: &str| std::fs::metadata(free.join(n)).unwrap().len();
    let (small, large) = (size("ball_lod1.glb"), size("ball_lod2.glb"));
    let blocks = small.div_ceil(512) + 1;
    assert!(
        large > 2 * 512 * blocks,
        "level 2 ({large} bytes) is not large enough to fail where level 1 ({small}) fits"
    );

    let out = dir.path("levels");
    std::fs::create_dir(&out).unwrap();
    let old1 = b"the previous level 1".to_vec();
    std::fs::write(out.join("ball_lod1.glb"), &old1).unwrap();
    let mut args = vec!["lods", p(&input), "-o", p(&out), "--ratios", "0.05,0.5"];
    args.extend(common);
    let r = skinlod_size_limited(blocks, &args);
    assert!(!r.ok, "lods succeeded under the size limit");
    assert!(
        r.stderr.contains("ball_lod2.glb"),
        "the error does not name level 2: {}",
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    assert_eq!(
        names(&out),
        ["ball_lod1.glb"],
        "a level or temporary file was left"
    );
    assert!(
        std::fs::read(out.join("ball_lod1.glb")).unwrap() == old1,
        "level 1 was replaced"
    );

    // Level 2's name is a folder: levels 1 and 3 exist and must survive the failed rename.
    let old3 = b"the previous level 3".to_vec();
    std::fs::write(out.join("ball_lod3.glb"), &old3).unwrap();
    std::fs::create_dir(out.join("ball_lod2.glb")).unwrap();
    let mut args = vec!["lods", p(&input), "-o", p(&out), "--ratios", "0.5,0.25,0.1"];
    args.extend(common);
    let r = skinlod(&args);
    assert!(!r.ok, "lods over a folder succeeded");
    assert!(
        r.stderr.contains("ball_lod2.glb"),
        "the error does not name level 2: {}",
        r.stderr
    );
    assert_eq!(
        names(&out),
        ["ball_lod1.glb", "ball_lod2.glb", "ball_lod3.glb"]
    );
    assert!(
        std::fs::read(out.join("ball_lod1.glb")).unwrap() == old1,
        "level 1 was replaced"
    );
    assert!(
        std::fs::read(out.join("ball_lod3.glb")).unwrap() == old3,
        "level 3 was replaced"
    );
    assert!(names(&out.join("ball_lod2.glb")).is_empty());

    // Without the folder the same run succeeds, replaces the old levels and leaves nothing else.
    std::fs::remove_dir(out.join("ball_lod2.glb")).unwrap();
    let r = skinlod(&args);
    assert!(r.ok, "{}", r.stderr);
    assert_eq!(
        names(&out),
        ["ball_lod1.glb", "ball_lod2.glb", "ball_lod3.glb"]
    );
    for (n, old) in [("ball_lod1.glb", &old1), ("ball_lod3.glb", &old3)] {
        let now = std::fs::read(out.join(n)).unwrap();
        assert!(
            &now != old && now.starts_with(b"glTF"),
            "{n} was not replaced"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Determinism across thread counts.

/// Drops every `seconds` and `timings` field (the timing in the records), at any depth.
fn strip_timing(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.remove("seconds");
            m.remove("timings");
            m.values_mut().for_each(strip_timing);
        }
        Value::Array(a) => a.iter_mut().for_each(strip_timing),
        _ => {}
    }
}

/// Where `a` and `b` first differ (a JSON path and both values), if they do.
fn first_difference(a: &Value, b: &Value, at: &str) -> Option<String> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => {
            x.iter().find_map(|(k, v)| match y.get(k) {
                Some(w) => first_difference(v, w, &format!("{at}.{k}")),
                None => Some(format!("{at}.{k} is missing")),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(v, w, &format!("{at}[{i}]"))),
        _ => (a != b).then(|| format!("{at}: {a} vs {b}")),
    }
}

/// Files by relative name, with their bytes.
type Files = Vec<(String, Vec<u8>)>;

/// Every file under `dir` (one level of folders), by relative name, with its bytes.
fn tree(dir: &Path) -> Files {
    let mut out = Vec::new();
    for n in names(dir) {
        let path = dir.join(&n);
        if path.is_dir() {
            for (m, bytes) in tree(&path) {
                out.push((format!("{n}/{m}"), bytes));
            }
        } else {
            out.push((n, std::fs::read(path).unwrap()));
        }
    }
    out
}

/// `simplify` and `lods` on the multi-mesh real files (RobotExpressive: 19 meshes in 4
/// skins, with welded groups; KayKit: 8 meshes, one skin) with rayon's pool at 1, 2 and 8
/// threads (`RAYON_NUM_THREADS`, which the CLI's global pool honours, as `peer-time`'s
/// `threads` shows) write the same bytes and print the same JSON, timing aside: parallel
/// quadric fills, candidate evaluation and the error metric must not depend on how the work
/// is split.
#[test]
fn the_thread_count_changes_no_byte_and_no_number() {
    let Some(models) = models_dir() else { return };
    for threads in ["1", "2", "8"] {
        let r = skinlod_in(
            None,
            &[("RAYON_NUM_THREADS", threads)],
            &[
                "peer-time",
                p(&models.join("Fox.glb")),
                "--methods",
                "static",
                "--baseline-repeat",
                "1",
                "--json",
            ],
        );
        assert!(r.ok, "{}", r.stderr);
        let v: Value = serde_json::from_str(&r.stdout).unwrap();
        assert_eq!(
            v["threads"].as_u64(),
            Some(threads.parse().unwrap()),
            "RAYON_NUM_THREADS ignored"
        );
    }
    let files = [
        models.join("RobotExpressive.glb"),
        models.join("KayKitMannequin/manny_med_mod.gltf"),
    ];
    let runs: [&[&str]; 2] = [
        &["simplify", "-o", "out.glb", "--ratio", "0.25"],
        &["lods", "-o", "levels", "--ratios", "0.5,0.1,0.25"],
    ];
    for file in &files {
        for run in runs {
            let mut first: Option<(Files, Value)> = None;
            for threads in ["1", "2", "8"] {
                // Each run in its own folder with the same relative output names, so that the
                // JSON's output paths agree too.
                let dir = Scratch::new("threads");
                let mut args = vec![run[0], p(file)];
                args.extend_from_slice(&run[1..]);
                args.extend(["--samples", "500", "--json", "-q"]);
                let r = skinlod_in(Some(&dir.0), &[("RAYON_NUM_THREADS", threads)], &args);
                assert!(r.ok, "{args:?}: {}", r.stderr);
                let mut json: Value = serde_json::from_str(&r.stdout).unwrap();
                strip_timing(&mut json);
                let files = tree(&dir.0);
                assert!(!files.is_empty());
                match &first {
                    None => first = Some((files, json)),
                    Some((files1, json1)) => {
                        let what = format!("{} {}", run[0], file.display());
                        assert_eq!(
                            files.iter().map(|f| &f.0).collect::<Vec<_>>(),
                            files1.iter().map(|f| &f.0).collect::<Vec<_>>(),
                            "{what}: other files at {threads} threads"
                        );
                        for ((name, bytes), (_, bytes1)) in files.iter().zip(files1) {
                            assert!(
                                bytes == bytes1,
                                "{what}: {name} differs at {threads} threads from 1 thread"
                            );
                        }
                        if let Some(d) = first_difference(&json, json1, "") {
                            panic!(
                                "{what}: the JSON differs at {threads} threads from 1 thread: {d}"
                            );
                        }
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// `lods` on files of many meshes.

/// `lods --ratios 0.1,0.5,0.25` on RobotExpressive (19 meshes, two welded groups) and KayKit
/// (8 meshes): level i is the i-th ratio as given (`<stem>_lod<i>.glb`, its record's `ratio`),
/// each level's file is byte-identical to `simplify --ratio r`'s, and, ordered by ratio, the
/// triangle counts of the file, of every group and of every mesh never grow; the file's and
/// each lone mesh's and group's shrink strictly, unless the coarser level is held up above
/// its own target at the finer level's count (a floor: no collapse is left).
#[test]
fn lods_on_multi_mesh_files_is_simplify_level_by_level() {
    let Some(models) = models_dir() else { return };
    let files = [
        models.join("RobotExpressive.glb"),
        models.join("KayKitMannequin/manny_med_mod.gltf"),
    ];
    let given = ["0.1", "0.5", "0.25"];
    for file in &files {
        let dir = Scratch::new("lods-multi");
        let out = dir.path("levels");
        let v = run_json(
            "lods",
            file,
            &out,
            &["--ratios", &given.join(","), "--samples", "500"],
        );
        let stem = file.file_stem().unwrap().to_string_lossy().into_owned();
        let expected: Vec<String> = (1..=3).map(|i| format!("{stem}_lod{i}.glb")).collect();
        assert_eq!(names(&out), expected);
        let lods = v["lods"].as_array().unwrap();
        assert_eq!(lods.len(), 3);
        assert!(v["groups"].is_null());
        assert!(
            !lods[0]["groups"].as_array().unwrap().is_empty(),
            "{stem} has no welded group"
        );
        for (i, (lod, ratio)) in lods.iter().zip(given).enumerate() {
            assert_eq!(
                f(&lod["ratio"]),
                ratio.parse::<f64>().unwrap(),
                "level {} of {stem}",
                i + 1
            );
            assert!(lod["output"].as_str().unwrap().ends_with(&expected[i]));
            let single = dir.path(&format!("simplify-{ratio}.glb"));
            let sv = run_json(
                "simplify",
                file,
                &single,
                &["--ratio", ratio, "--samples", "500"],
            );
            assert!(
                std::fs::read(out.join(&expected[i])).unwrap() == std::fs::read(&single).unwrap(),
                "{stem}: level {} (ratio {ratio}) differs from simplify --ratio {ratio}",
                i + 1
            );
            assert_eq!(lod["triangles_out"], sv["triangles_out"]);
            assert_eq!(lod["parts"], sv["parts"]);
            assert_eq!(lod["groups"], sv["groups"]);
        }
        // Finest first: 0.5, 0.25, 0.1.
        let mut by_ratio: Vec<&Value> = lods.iter().collect();
        by_ratio.sort_by(|a, b| f(&b["ratio"]).total_cmp(&f(&a["ratio"])));
        let count = |x: &Value| x["triangles_out"].as_u64().unwrap();
        for w in by_ratio.windows(2) {
            let (fine, coarse) = (w[0], w[1]);
            let level = format!("{stem}: ratio {} -> {}", fine["ratio"], coarse["ratio"]);
            assert!(
                count(coarse) < count(fine),
                "{level}: the file did not shrink"
            );
            let grouped: Vec<u64> = fine["groups"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|g| {
                    g["meshes"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|m| m.as_u64().unwrap())
                })
                .collect();
            // Lone meshes and groups: strictly smaller unless the finer level is at its floor
            // (above its target by more than the one or two triangles of a collapse).
            let units = |lod: &Value| -> Vec<Value> {
                let lone = lod["parts"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|p| !grouped.contains(&p["mesh"].as_u64().unwrap()))
                    .cloned();
                lone.chain(lod["groups"].as_array().unwrap().iter().cloned())
                    .collect()
            };
            let r_coarse = f(&coarse["ratio"]);
            for (a, b) in units(fine).iter().zip(units(coarse)) {
                let (tin, ta, tb) = (a["triangles_in"].as_u64().unwrap(), count(a), count(&b));
                let unit = match a.get("meshes") {
                    Some(m) => format!("group {m}"),
                    None => format!("mesh {}", a["mesh"]),
                };
                assert!(tb <= ta, "{level}: {unit} grew from {ta} to {tb}");
                // Equal counts: the coarser level stopped at the finer one's count, above its
                // own target, i.e. at a floor.
                let target = (r_coarse * tin as f64).round() as u64;
                assert!(
                    tb < ta || tb > target + 2,
                    "{level}: {unit} stayed at {tb} of {tin} triangles (target {target}) without being held up"
                );
            }
            for (a, b) in fine["parts"]
                .as_array()
                .unwrap()
                .iter()
                .zip(coarse["parts"].as_array().unwrap())
            {
                assert!(
                    count(b) <= count(a),
                    "{level}: mesh {} grew from {} to {}",
                    a["mesh"],
                    count(a),
                    count(b)
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Several skins.

/// A mesh drawn by two nodes with different skins (two skeletons) cannot be one LOD for
/// both: the mesh is simplified once, against one skin's poses, so the other node would
/// draw a LOD fitted to a skeleton it does not have. `simplify` and `lods` refuse it with an
/// error naming the file, the mesh and both nodes, and write nothing. The same mesh drawn
/// twice with one skin is fine.
#[test]
fn a_mesh_drawn_with_two_skins_is_refused() {
    let dir = Scratch::new("two-skins");
    let shared = dir.path("shared.glb");
    write_rigs(
        &shared,
        &[uv_sphere(DVec3::ZERO, 1.0, 24, 12)],
        &[DVec3::ZERO, DVec3::ZERO],
        &[Instance { mesh: 0, skin: 0 }, Instance { mesh: 0, skin: 1 }],
    );
    for (cmd, out) in [
        ("simplify", dir.path("out.glb")),
        ("lods", dir.path("levels")),
    ] {
        let r = skinlod(&[cmd, p(&shared), "-o", p(&out), "-q", "--samples", "500"]);
        assert!(!r.ok, "{cmd} accepted a mesh drawn with two skins");
        for needle in [
            p(&shared),
            "mesh 0 'ball0'",
            "node 4 'body0'",
            "skin 0",
            "node 5 'body1'",
            "skin 1",
        ] {
            assert!(
                r.stderr.contains(needle),
                "{cmd}: the error does not say {needle}: {}",
                r.stderr
            );
        }
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert!(!out.exists(), "{cmd} wrote {}", out.display());
    }
    assert_eq!(names(&dir.0), ["shared.glb"]);

    let twice = dir.path("twice.glb");
    write_rigs(
        &twice,
        &[uv_sphere(DVec3::ZERO, 1.0, 24, 12)],
        &[DVec3::ZERO],
        &[Instance { mesh: 0, skin: 0 }, Instance { mesh: 0, skin: 0 }],
    );
    let out = dir.path("twice-out.glb");
    let v = run_json("simplify", &twice, &out, &["--samples", "500"]);
    assert_eq!(v["parts"].as_array().unwrap().len(), 1);
}

/// Two characters in one file, each a mesh with its own skin and skeleton, simplify as two
/// independent characters: each mesh is fitted to its own skeleton's motion and `compare`
/// accepts the output with a small, finite error. `bend` moves skeleton 0 only: ball0 gets
/// its 29 moving frames (t = 0 is the bind pose), 7 fit (8 fit poses with the bind pose) and
/// 22 held out, and none from `wave`. `wave` moves skeleton 1 only and stops half-way: ball1
/// gets 15 distinct frames, 7 fit and 8 held out. A part posed by the other skeleton would
/// get the other's counts.
#[test]
fn two_characters_in_one_file_follow_their_own_skeletons() {
    let dir = Scratch::new("two-characters");
    let input = dir.path("pair.glb");
    let (left, right) = (DVec3::new(-2.0, 0.0, 0.0), DVec3::new(2.0, 0.0, 0.0));
    write_rigs(
        &input,
        &[uv_sphere(left, 1.0, 24, 12), uv_sphere(right, 1.0, 32, 16)],
        &[left, right],
        &[Instance { mesh: 0, skin: 0 }, Instance { mesh: 1, skin: 1 }],
    );
    let out = dir.path("pair-out.glb");
    let v = run_json(
        "simplify",
        &input,
        &out,
        &["--ratio", "0.25", "--samples", "500"],
    );
    let parts = v["parts"].as_array().unwrap();
    assert_eq!(parts.len(), 2);
    let poses = |q: &Value| {
        (
            q["fit_poses"].as_u64().unwrap(),
            q["heldout_poses"].as_u64().unwrap(),
        )
    };
    assert_eq!(
        poses(&parts[0]),
        (8, 22),
        "ball0 is not posed by skeleton 0 alone: {}",
        parts[0]
    );
    assert_eq!(
        poses(&parts[1]),
        (8, 8),
        "ball1 is not posed by skeleton 1 alone: {}",
        parts[1]
    );
    for q in parts {
        assert_eq!(q["synthetic_poses"], json!(false));
        assert_eq!(q["simplified_with"], json!([]));
        let e = f(&q["heldout"]["rms"]);
        assert!(e > 0.0 && e < 0.01, "{q}");
    }
    let r = skinlod(&[
        "compare",
        p(&input),
        p(&out),
        "--json",
        "-q",
        "--samples",
        "500",
    ]);
    assert!(r.ok, "compare rejected the output: {}", r.stderr);
    let c: Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(c["triangles"], json!([528 + 960, v["triangles_out"]]));
    for key in ["mean_rms", "worst_rms", "worst_max"] {
        let e = f(&c[key]);
        assert!(e > 0.0 && e < 0.03, "compare {key} = {e}: {c}");
    }
}

/// `bench --json` has the documented shape (one row per model, method and thread count, with
/// meshoptimizer's time and the ratio measured in the same run), and every thread count gives
/// the same output and error. No time is asserted: a benchmark is not a test.
#[test]
fn bench_json_has_its_documented_shape() {
    let r = skinlod(&[
        "bench",
        "--resolution",
        "0.3",
        "--repeat",
        "1",
        "--threads",
        "1,2",
        "--heldout",
        "2",
        "--json",
    ]);
    assert!(r.ok, "bench failed: {}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{e}: {}", r.stdout));
    let rows = v["results"].as_array().expect("results");
    let keys = [
        "model",
        "triangles",
        "poses",
        "target",
        "method",
        "threads",
        "seconds",
        "meshoptimizer_seconds",
        "ratio",
        "peak_bytes",
        "output_triangles",
        "heldout_rms",
    ];
    for r in rows {
        for k in keys {
            assert!(!r[k].is_null(), "row without {k}: {r}");
        }
        let ratio = f(&r["seconds"]) / f(&r["meshoptimizer_seconds"]);
        assert!((f(&r["ratio"]) - ratio).abs() <= 1e-9 * ratio, "{r}");
        assert!(f(&r["heldout_rms"]) > 0.0, "{r}");
    }
    for model in ["column", "creature"] {
        for method in ["static", "mohr", "articulated"] {
            let of: Vec<&Value> = rows
                .iter()
                .filter(|r| r["model"] == model && r["method"] == method)
                .collect();
            assert_eq!(of.len(), 2, "{model} {method}: one row per thread count");
            assert_eq!(of[0]["threads"], 1);
            assert_eq!(of[1]["threads"], 2);
            assert_eq!(of[0]["output_triangles"], of[1]["output_triangles"]);
            assert_eq!(of[0]["heldout_rms"], of[1]["heldout_rms"]);
            assert!(
                cli::u(&of[0]["peak_bytes"]) > 0,
                "{model} {method}: no peak counted"
            );
        }
    }
    assert!(v["slopes"].is_object());
}

/// An output that cannot be written is refused before the simplification starts, with a
/// message that names it: a missing folder, a `.gltf` name, a chain folder that cannot be
/// made (a file is in its way). Nothing is left behind.
#[test]
fn unwritable_outputs_are_refused_before_any_work() {
    let dir = Scratch::new("unwritable");
    let input = dir.path("ball.glb");
    ball(&input, 24);
    let missing = dir.path("no-such-folder/out.glb");
    let gltf = dir.path("out.gltf");
    let blocker = dir.path("blocker");
    std::fs::write(&blocker, b"a file, not a folder").unwrap();
    let chain = dir.path("blocker/levels");
    let cases: [(&str, &std::path::Path, &str); 3] = [
        ("simplify", &missing, "does not exist"),
        ("simplify", &gltf, "give it a .glb name"),
        ("lods", &chain, "not a folder"),
    ];
    for (cmd, out, needle) in cases {
        let r = skinlod(&[cmd, p(&input), "-o", p(out)]);
        assert!(!r.ok, "{cmd} -o {} succeeded", out.display());
        assert!(r.stderr.contains(needle), "{cmd}: {}", r.stderr);
        assert!(r.stdout.is_empty(), "{cmd}: {}", r.stdout);
    }
    assert_eq!(
        names(&dir.0),
        ["ball.glb", "blocker"],
        "something was written"
    );
}

/// Out of memory (here a `ulimit -v` of 300 MB on a 115,000-triangle model, which needs
/// 350-400 MB of address space) is an error that says so, exit code 87 and no file, not an
/// abort with a core dump and half a backtrace.
#[test]
fn running_out_of_memory_is_a_clear_error() {
    let dir = common::Scratch::new("oom");
    let input = dir.path("column.glb");
    skinlod_gltf::write_model(
        &input,
        &skinlod::models::column(1.0, 3),
        &Default::default(),
    )
    .unwrap();
    let out = dir.path("lod.glb");
    let status = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 300000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_skinlod"))
        .args(["simplify", p(&input), "-o", p(&out), "--ratio", "0.5", "-q"])
        .output()
        .expect("run sh");
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert_eq!(status.status.code(), Some(87), "{stderr}");
    assert!(
        stderr.contains("error: out of memory") && stderr.contains("nothing was written"),
        "{stderr}"
    );
    assert!(!stderr.contains("backtrace"), "{stderr}");
    assert_eq!(
        names(&dir.0),
        ["column.glb"],
        "no output and no temporary file"
    );
}
