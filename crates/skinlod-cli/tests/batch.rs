//! `skinlod batch`, run through the built binary: a library of real characters with broken
//! files among them fails exactly the broken ones (with `simplify`'s own messages) and
//! writes the rest byte for byte as `simplify` / `lods` do; a re-run skips and rewrites
//! nothing; a killed run resumes; the time and memory limits fail their file alone.

use serde_json::Value;
use std::collections::BTreeMap;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;
use common::{models_dir, shared_model_files, skinned_quad, write_glb, Scratch};

mod cli;
use cli::{p, skinlod};

/// The lines of `out`'s manifest by input.
fn manifest(out: &Path) -> BTreeMap<String, Value> {
    std::fs::read_to_string(out.join("manifest.jsonl"))
        .expect("a manifest")
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).expect("a JSON line");
            (v["input"].as_str().unwrap().to_string(), v)
        })
        .collect()
}

fn status(line: &Value) -> &str {
    line["status"].as_str().unwrap()
}

/// (size, mtime in ns, inode) of every file under `dir`, by relative path.
fn stamps(dir: &Path) -> BTreeMap<String, (u64, i64, u64)> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                todo.push(path);
            } else {
                let m = std::fs::metadata(&path).unwrap();
                let rel = path
                    .strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.insert(
                    rel,
                    (m.len(), m.mtime() * 1_000_000_000 + m.mtime_nsec(), m.ino()),
                );
            }
        }
    }
    out
}

/// A folder of models for a batch: every shared model (a .glb linked, a model with its own
/// folder copied with its files, since its buffers must lie inside its folder), and in
/// `broken/` a truncated .glb, one with the wrong magic and one with a NaN position.
fn library(src: &Path, models: &Path) -> Vec<String> {
    std::fs::create_dir_all(src).unwrap();
    let mut names = Vec::new();
    for file in shared_model_files(models) {
        let rel = file.strip_prefix(models).unwrap();
        let dest = src.join(rel);
        if rel.components().count() > 1 {
            std::fs::create_dir_all(dest.parent().unwrap()).unwrap();
            for e in std::fs::read_dir(file.parent().unwrap()).unwrap() {
                let f = e.unwrap().path();
                std::fs::copy(&f, dest.parent().unwrap().join(f.file_name().unwrap())).unwrap();
            }
        } else {
            std::os::unix::fs::symlink(&file, &dest).unwrap();
        }
        names.push(rel.to_string_lossy().into_owned());
    }
    let broken = src.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    let cesium = std::fs::read(models.join("CesiumMan.glb")).unwrap();
    std::fs::write(broken.join("truncated.glb"), &cesium[..1000]).unwrap();
    let mut magic = cesium.clone();
    magic[..4].copy_from_slice(b"glTX");
    std::fs::write(broken.join("wrong_magic.glb"), magic).unwrap();
    let (doc, mut bin) = skinned_quad(None);
    bin[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
    write_glb(&broken.join("nan.glb"), &doc, &bin);
    names
}

const FAST: &[&str] = &["--samples", "2000"];

/// The bytes `skinlod simplify` writes for `input` at ratio 0.25, or its error message.
fn simplify(input: &Path, dir: &Path) -> Result<Vec<u8>, String> {
    let out = dir.join("one.glb");
    let _ = std::fs::remove_file(&out);
    let mut args = vec!["simplify", p(input), "-o", p(&out), "--ratio", "0.25", "-q"];
    args.extend_from_slice(FAST);
    let r = skinlod(&args);
    if r.ok {
        Ok(std::fs::read(&out).unwrap())
    } else {
        Err(r
            .stderr
            .trim()
            .strip_prefix("error: ")
            .unwrap_or(&r.stderr)
            .to_string())
    }
}

/// Every shared model with three broken files among them: exactly those fail, each with
/// the message `simplify` prints for it; every other output is `simplify`'s, byte for byte;
/// the report counts them. A second run skips every finished file and rewrites nothing; a
/// broken file mended in between is the only one done again.
#[test]
fn a_library_fails_exactly_its_broken_files_and_reruns_skip_the_rest() {
    let Some(models) = models_dir() else {
        return;
    };
    let dir = Scratch::new("batch-library");
    let (src, out) = (dir.path("src"), dir.path("out"));
    let good = library(&src, &models);
    let broken = [
        "broken/nan.glb",
        "broken/truncated.glb",
        "broken/wrong_magic.glb",
    ];

    let mut args = vec![
        "batch",
        p(&src),
        "-o",
        p(&out),
        "--ratio",
        "0.25",
        "--jobs",
        "2",
    ];
    args.extend_from_slice(FAST);
    let r = skinlod(&args);
    assert!(!r.ok, "a batch with broken files must fail");
    let summary = format!(
        "{} files: {} simplified, 0 skipped, 3 failed",
        good.len() + 3,
        good.len()
    );
    assert!(r.stderr.contains(&summary), "{}", r.stderr);

    let lines = manifest(&out);
    assert_eq!(lines.len(), good.len() + 3, "one line per input");
    let failed: Vec<&str> = lines
        .values()
        .filter(|l| status(l) == "failed")
        .map(|l| l["input"].as_str().unwrap())
        .collect();
    assert_eq!(failed, broken);
    let scratch = dir.path("simplify");
    std::fs::create_dir_all(&scratch).unwrap();
    for name in &broken {
        let expected = simplify(&src.join(name), &scratch).expect_err("a broken file fails");
        assert_eq!(lines[*name]["error"].as_str().unwrap(), expected, "{name}");
    }
    for name in &good {
        let line = &lines[name];
        assert_eq!(status(line), "ok", "{name}: {line}");
        let outputs = line["outputs"].as_array().unwrap();
        assert_eq!(outputs.len(), 1);
        let written = std::fs::read(out.join(outputs[0]["path"].as_str().unwrap())).unwrap();
        let expected = simplify(&src.join(name), &scratch).expect("a shared model simplifies");
        assert!(written == expected, "{name}: not the bytes of simplify");
        assert!(
            outputs[0]["heldout"]["rms"].as_f64().is_some()
                || outputs[0]["fit"]["rms"].as_f64().is_some()
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains(&format!("{} simplified, 0 skipped, 3 failed", good.len())),
        "{report}"
    );
    for name in &broken {
        assert!(
            report.contains(&format!("- `{name}`: ")),
            "{name} in the failures: {report}"
        );
    }
    let svg = std::fs::read_to_string(out.join("report.svg")).unwrap();
    assert_eq!(
        svg.matches("<circle").count(),
        good.len() + 1,
        "a point per output + legend"
    );

    // The second run: nothing to do but the broken files; no output touched.
    let outputs: Vec<String> = good
        .iter()
        .map(|n| lines[n]["outputs"][0]["path"].as_str().unwrap().to_string())
        .collect();
    let before = stamps(&out);
    let mut again = args.clone();
    again[7] = "1"; // --jobs 1
    let r = skinlod(&again);
    assert!(!r.ok);
    let summary = format!("{} skipped, 3 failed", good.len());
    assert!(r.stderr.contains(&summary), "{}", r.stderr);
    let after = stamps(&out);
    for o in &outputs {
        assert_eq!(before[o], after[o], "{o} was rewritten");
    }
    let relines = manifest(&out);
    for name in &good {
        assert_eq!(status(&relines[name]), "skipped", "{name}");
        assert_eq!(relines[name]["outputs"], lines[name]["outputs"], "{name}");
    }

    // Mend one broken file: it alone is done.
    let (doc, bin) = skinned_quad(None);
    write_glb(&src.join("broken/nan.glb"), &doc, &bin);
    let r = skinlod(&again);
    assert!(!r.ok);
    assert!(
        r.stderr
            .contains(&format!("1 simplified, {} skipped, 2 failed", good.len())),
        "{}",
        r.stderr
    );
    assert_eq!(status(&manifest(&out)["broken/nan.glb"]), "ok");
}

/// A library of built-in characters (no shared files needed): `n` animated models, a few
/// of them in a subfolder.
fn generated_library(src: &Path, n: usize) -> Vec<String> {
    let mut names = Vec::new();
    for i in 0..n {
        let rel = if i % 2 == 0 {
            format!("m{i}.glb")
        } else {
            format!("sub/m{i}.glb")
        };
        let path = src.join(&rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let model = skinlod::models::column(0.35 + 0.05 * i as f64, 3);
        skinlod_gltf::write_model(&path, &model, &Default::default()).unwrap();
        names.push(rel);
    }
    names
}

/// Every file of `dir` (relative path -> bytes), the manifest and report left out.
fn outputs_of(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    stamps(dir)
        .into_keys()
        .filter(|k| !k.starts_with("manifest") && !k.starts_with("report"))
        .map(|k| {
            let bytes = std::fs::read(dir.join(&k)).unwrap();
            (k, bytes)
        })
        .collect()
}

/// A batch killed (SIGKILL, no chance to clean up) while it works: the files it finished
/// are skipped by the next run, the rest are done, and the result is byte for byte the
/// uninterrupted batch's, which is `skinlod lods` of each file; no worker outlives the
/// driver, and no temporary file is left.
#[test]
fn a_killed_batch_resumes_where_it_stopped() {
    let dir = Scratch::new("batch-killed");
    let src = dir.path("src");
    let names = generated_library(&src, 6);
    let ratios = ["--ratios", "0.5,0.2", "--samples", "1000", "-q"];

    let whole = dir.path("whole");
    let mut args = vec!["batch", p(&src), "-o", p(&whole), "--jobs", "2"];
    args.extend_from_slice(&ratios);
    let r = skinlod(&args);
    assert!(r.ok, "{}", r.stderr);
    let expected = outputs_of(&whole);
    assert_eq!(expected.len(), 2 * names.len(), "{:?}", expected.keys());
    // A chain is `skinlod lods` of the file.
    let lods = dir.path("lods");
    for name in &names {
        let sub = lods.join(Path::new(name).parent().unwrap());
        let r = skinlod(&[
            "lods",
            p(&src.join(name)),
            "-o",
            p(&sub),
            "--ratios",
            "0.5,0.2",
            "--samples",
            "1000",
            "-q",
        ]);
        assert!(r.ok, "{}", r.stderr);
    }
    assert!(
        outputs_of(&lods) == expected,
        "batch chains are not the bytes of lods"
    );

    let out = dir.path("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_skinlod"))
        .args(["batch", p(&src), "-o", p(&out), "--jobs", "1"])
        .args(ratios)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    let done_before_kill = loop {
        let n = std::fs::read_to_string(out.join("manifest.jsonl"))
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if n >= 2 {
            break n;
        }
        assert!(Instant::now() < deadline, "the batch made no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the batch ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let killed = manifest(&out);
    assert!(
        killed.len() >= done_before_kill && killed.len() < names.len(),
        "{} lines",
        killed.len()
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(
        manifest(&out).len(),
        killed.len(),
        "a worker outlived its driver"
    );

    let mut args = vec!["batch", p(&src), "-o", p(&out), "--jobs", "2"];
    args.extend_from_slice(&ratios);
    let r = skinlod(&args);
    assert!(r.ok, "{}", r.stderr);
    let resumed = manifest(&out);
    for name in &names {
        let want = if killed.contains_key(name) {
            "skipped"
        } else {
            "ok"
        };
        assert_eq!(status(&resumed[name]), want, "{name}");
    }
    assert!(
        outputs_of(&out) == expected,
        "the resumed batch differs from the whole one"
    );
    let hidden: Vec<String> = stamps(&out)
        .into_keys()
        .filter(|k| k.split('/').any(|c| c.starts_with('.')))
        .collect();
    assert!(hidden.is_empty(), "temporary files left: {hidden:?}");
}

/// A time limit and a memory limit each fail the files over them, with messages that say
/// which limit, while the batch goes on to the end and writes every line; a file within the
/// limits succeeds in the same batch.
#[test]
fn limits_fail_their_file_alone() {
    let dir = Scratch::new("batch-limits");
    let src = dir.path("src");
    let big = src.join("big.glb");
    std::fs::create_dir_all(&src).unwrap();
    skinlod_gltf::write_model(&big, &skinlod::models::column(1.0, 3), &Default::default()).unwrap();
    let (doc, bin) = skinned_quad(None);
    write_glb(&src.join("quad.glb"), &doc, &bin);

    let run = |out: &PathBuf, limit: &[&str]| {
        let mut args = vec![
            "batch",
            p(&src),
            "-o",
            p(out),
            "--ratio",
            "0.5",
            "-q",
            "--samples",
            "1000",
        ];
        args.extend_from_slice(limit);
        let r = skinlod(&args);
        (r, manifest(out))
    };
    let (r, lines) = run(&dir.path("mem"), &["--max-memory", "30M"]);
    assert!(
        !r.ok && r.stderr.contains("1 simplified, 0 skipped, 1 failed"),
        "{}",
        r.stderr
    );
    let e = lines["big.glb"]["error"].as_str().unwrap();
    assert!(
        e.contains("big.glb") && e.contains("0.03 GB") && e.contains("--max-memory"),
        "{e}"
    );
    assert_eq!(status(&lines["quad.glb"]), "ok");

    let (r, lines) = run(&dir.path("time"), &["--timeout", "2"]);
    assert!(!r.ok && r.stderr.contains("1 failed"), "{}", r.stderr);
    let e = lines["big.glb"]["error"].as_str().unwrap();
    assert!(e.contains("big.glb") && e.contains("--timeout"), "{e}");
    assert_eq!(status(&lines["quad.glb"]), "ok");
    assert!(
        !dir.path("time").join("big.glb").exists(),
        "a stopped file wrote an output"
    );
}

/// Refused before any file: the output folder being the source, a source that is no
/// folder; `--help` documents the command.
#[test]
fn bad_batches_are_refused_up_front() {
    let dir = Scratch::new("batch-refused");
    let src = dir.path("src");
    std::fs::create_dir_all(&src).unwrap();
    let r = skinlod(&["batch", p(&src), "-o", p(&src)]);
    assert!(
        !r.ok && r.stderr.contains("the output folder is the source folder"),
        "{}",
        r.stderr
    );
    let r = skinlod(&["batch", p(&dir.path("nothing")), "-o", p(&dir.path("out"))]);
    assert!(!r.ok && r.stderr.contains("not a folder"), "{}", r.stderr);
    let r = skinlod(&["batch", "--help"]);
    assert!(r.ok && r.stdout.contains("--max-memory") && r.stdout.contains("--jobs"));
}

/// A worker killed from outside (as the OOM killer or a crash would end it) fails its
/// file with the signal in the message; the batch goes on and the other file succeeds.
#[test]
fn a_worker_that_dies_fails_its_file_alone() {
    let dir = Scratch::new("batch-crash");
    let src = dir.path("src");
    std::fs::create_dir_all(&src).unwrap();
    skinlod_gltf::write_model(
        src.join("big.glb"),
        &skinlod::models::column(1.0, 3),
        &Default::default(),
    )
    .unwrap();
    let (doc, bin) = skinned_quad(None);
    write_glb(&src.join("quad.glb"), &doc, &bin);
    let out = dir.path("out");
    let mut batch = Command::new(env!("CARGO_BIN_EXE_skinlod"))
        .args([
            "batch",
            p(&src),
            "-o",
            p(&out),
            "--ratio",
            "0.5",
            "--jobs",
            "1",
            "-q",
            "--samples",
            "1000",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first worker (the big file: largest first) is a child of one of the batch's
    // threads; kill it.
    let tasks = PathBuf::from(format!("/proc/{}/task", batch.id()));
    let deadline = Instant::now() + Duration::from_secs(60);
    let worker = loop {
        let children: String = std::fs::read_dir(&tasks)
            .map(|d| {
                d.flatten()
                    .map(|t| std::fs::read_to_string(t.path().join("children")).unwrap_or_default())
                    .collect()
            })
            .unwrap_or_default();
        if let Some(pid) = children.split_whitespace().next() {
            break pid.to_string();
        }
        assert!(Instant::now() < deadline, "no worker started");
        std::thread::sleep(Duration::from_millis(2));
    };
    std::thread::sleep(Duration::from_millis(200));
    let killed = Command::new("kill").args(["-9", &worker]).status().unwrap();
    assert!(killed.success());
    let exit = batch.wait().unwrap();
    assert!(!exit.success(), "a failed file fails the batch");
    let lines = manifest(&out);
    let e = lines["big.glb"]["error"].as_str().unwrap();
    assert!(
        e.contains("big.glb") && e.contains("signal 9") && e.contains("nothing was written"),
        "{e}"
    );
    assert_eq!(status(&lines["quad.glb"]), "ok");
    assert!(!out.join("big.glb").exists());
}
