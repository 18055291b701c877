//! The library half of a batch on known answers: inputs found and hashed, plans that skip,
//! redo and refuse the right files, a manifest that survives an interrupted append,
//! temporaries of dead processes swept, a detached run equal to a local one.

use skinlod_gltf::batch::{self, BatchOptions, Input, ManifestLine, Planned, Status};
use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::{skinned_quad, write_glb, Scratch};

fn touch(path: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn sha256_is_the_standard_one() {
    assert_eq!(
        batch::sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    assert_eq!(
        batch::sha256_hex(b""),
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    );
}

/// Every .glb/.gltf below the folder (any case), sorted by path, hidden entries and the
/// output folder left out, other files ignored; a .gltf's external files are listed and
/// hashed, so that changing its .bin changes its identity but not its own sha256.
#[test]
fn inputs_are_every_model_below_the_folder() {
    let dir = Scratch::new("batch-inputs");
    let src = dir.path("src");
    touch(&src.join("b.glb"), b"b");
    touch(&src.join("a/deep/c.GLB"), b"c");
    touch(&src.join("a/notes.txt"), b"x");
    touch(&src.join(".hidden/d.glb"), b"d");
    touch(&src.join("a/.e.glb"), b"e");
    touch(&src.join("out/f.glb"), b"f");
    touch(&src.join("g/g.bin"), b"0123");
    touch(
        &src.join("g/g.gltf"),
        br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"g.bin","byteLength":4},{"uri":"../../etc/passwd","byteLength":4}],"images":[{"uri":"data:image/png;base64,AA=="}]}"#,
    );
    let found = batch::find_inputs(&src, Some(&src.join("out")), false).unwrap();
    let rels: Vec<&str> = found.iter().map(|i| i.rel.as_str()).collect();
    assert_eq!(rels, ["a/deep/c.GLB", "b.glb", "g/g.gltf"]);
    assert_eq!(found[1].sha256, batch::sha256_hex(b"b"));
    assert_eq!(found[1].bytes, 1);
    assert!(found[1].resources.is_empty() && found[1].resources_sha256.is_none());
    let g = &found[2];
    assert_eq!(
        g.resources,
        ["g/g.bin"],
        "the outside URI and the data: URI are not resources"
    );
    let before = g.resources_sha256.clone().unwrap();
    touch(&src.join("g/g.bin"), b"4567");
    let again = batch::find_inputs(&src, Some(&src.join("out")), false).unwrap();
    assert_eq!(again[2].sha256, g.sha256);
    assert_ne!(again[2].resources_sha256.clone().unwrap(), before);
    assert!(batch::find_inputs(&src.join("b.glb"), None, false).is_err());
}

fn input(rel: &str, content: &[u8]) -> Input {
    Input {
        rel: rel.into(),
        bytes: content.len() as u64,
        sha256: batch::sha256_hex(content),
        resources: vec![],
        resources_sha256: None,
    }
}

/// A line that finished with outputs `files` (written into `out`).
fn finished(
    i: &Input,
    options: &BatchOptions,
    out: &Path,
    files: &[(&str, &[u8])],
) -> ManifestLine {
    let mut line = ManifestLine::new(i, options, Status::Ok);
    for (path, bytes) in files {
        touch(&out.join(path), bytes);
        line.outputs.push(batch::OutputRecord {
            path: path.to_string(),
            ratio: 0.5,
            triangles: 1,
            max_influences: 1,
            fit: None,
            heldout: None,
            bytes: bytes.len() as u64,
            sha256: batch::sha256_hex(bytes),
        });
    }
    line
}

/// Skip only when input, options, version and every output still match; redo a failure,
/// a changed input, changed options or a damaged output; refuse the second of two inputs
/// that would write the same files.
#[test]
fn plans_skip_only_what_still_holds() {
    let dir = Scratch::new("batch-plan");
    let out = dir.path("out");
    let options = BatchOptions {
        ratio: Some(0.5),
        ..BatchOptions::default()
    };
    let names = ["ok.glb", "changed.glb", "failed.glb", "damaged.glb"];
    let mut previous = BTreeMap::new();
    for n in names {
        let i = input(n, n.as_bytes());
        let stem = n.trim_end_matches(".glb");
        let mut line = finished(&i, &options, &out, &[(&format!("{stem}.glb"), b"lod")]);
        if n == "failed.glb" {
            line.status = Status::Failed;
        }
        previous.insert(n.to_string(), line);
    }
    touch(&out.join("damaged.glb"), b"LOD");
    let inputs = vec![
        input("changed.glb", b"new content"),
        input("damaged.glb", b"damaged.glb"),
        input("failed.glb", b"failed.glb"),
        input("ok.glb", b"ok.glb"),
        input("ok.gltf", b"{}"),
    ];
    let plan = batch::plan(inputs.clone(), &options, &out, &previous);
    let kinds: Vec<&str> = plan
        .iter()
        .map(|p| match p {
            Planned::Run(_) => "run",
            Planned::Skip(_) => "skip",
            Planned::Clash(_) => "clash",
        })
        .collect();
    assert_eq!(kinds, ["run", "run", "run", "skip", "clash"]);
    let Planned::Clash(clash) = &plan[4] else {
        unreachable!()
    };
    let message = clash.error.as_deref().unwrap();
    assert!(
        message.contains("ok.gltf") && message.contains("ok.glb") && message.contains("overwrite"),
        "{message}"
    );
    assert_eq!(clash.status, Status::Failed);
    let Planned::Skip(skip) = &plan[3] else {
        unreachable!()
    };
    assert_eq!(skip.status, Status::Skipped);

    // Other options (and the same ones written differently) decide as they should.
    let other = BatchOptions {
        ratio: Some(0.25),
        ..options.clone()
    };
    let replan = batch::plan(inputs[3..4].to_vec(), &other, &out, &previous);
    assert!(
        matches!(replan[0], Planned::Run(_)),
        "new options redo the file"
    );
    let same = BatchOptions {
        ratios: vec![0.9],
        ..options.clone()
    };
    let replan = batch::plan(inputs[3..4].to_vec(), &same, &out, &previous);
    assert!(
        matches!(replan[0], Planned::Skip(_)),
        "ratios are unused beside a ratio"
    );
}

/// The last line per input wins, and half a line left by a killed run is ignored.
#[test]
fn a_manifest_survives_an_interrupted_append() {
    let dir = Scratch::new("batch-manifest");
    let out = dir.path("out");
    std::fs::create_dir_all(&out).unwrap();
    let options = BatchOptions::default();
    let a = input("a.glb", b"a");
    batch::append_line(
        &out,
        &ManifestLine::failed(&a, &options, "first".into(), 1.0),
    )
    .unwrap();
    let mut second = ManifestLine::failed(&a, &options, "second".into(), 2.0);
    second.warnings.push("w".into());
    batch::append_line(&out, &second).unwrap();
    let b = input("b.glb", b"b");
    let line = serde_json::to_string(&ManifestLine::failed(&b, &options, "b".into(), 0.0)).unwrap();
    let mut text = std::fs::read_to_string(out.join(batch::MANIFEST)).unwrap();
    text.push_str(&line[..line.len() / 2]);
    std::fs::write(out.join(batch::MANIFEST), text).unwrap();
    let read = batch::read_manifest(&out);
    assert_eq!(read.len(), 1);
    assert_eq!(read["a.glb"], second);
    batch::write_manifest(&out, &[second.clone()]).unwrap();
    let text = std::fs::read_to_string(out.join(batch::MANIFEST)).unwrap();
    assert_eq!(text.lines().count(), 1);
    assert_eq!(batch::read_manifest(&out)["a.glb"], second);
}

/// Bad options stop a batch before its first file, with the option's name.
#[test]
fn bad_options_are_named() {
    let bad = [
        (
            BatchOptions {
                ratio: Some(1.5),
                ..Default::default()
            },
            "ratio 1.5",
        ),
        (
            BatchOptions {
                ratios: vec![],
                ..Default::default()
            },
            "at least one level",
        ),
        (
            BatchOptions {
                method: "qem".into(),
                ..Default::default()
            },
            "unknown method 'qem'",
        ),
        (
            BatchOptions {
                normals: "soft".into(),
                ..Default::default()
            },
            "normals 'soft'",
        ),
        (
            BatchOptions {
                max_influences: 9,
                ..Default::default()
            },
            "max_influences 9",
        ),
        (
            BatchOptions {
                max_error: Some(f64::NAN),
                ..Default::default()
            },
            "max_error",
        ),
    ];
    for (o, expect) in bad {
        let e = o.check().unwrap_err();
        assert!(e.contains(expect), "{e} should contain {expect}");
    }
    BatchOptions::default().check().unwrap();
    let e = serde_json::from_str::<BatchOptions>(r#"{"ratio": 0.5, "speed": 3}"#).unwrap_err();
    assert!(e.to_string().contains("speed"), "{e}");
}

/// Temporaries of a process that is gone are removed; those of a live one, and every
/// other file, stay.
#[test]
fn temporaries_of_dead_runs_are_swept() {
    let dir = Scratch::new("batch-sweep");
    let out = dir.path("out");
    let me = std::process::id();
    let dead = 4_000_000_000u32; // above any pid_max
    for name in [
        format!(".a.glb.{dead}.tmp"),
        format!("sub/.b_lod1.glb.staged{dead}"),
        format!(".c.glb.{me}.tmp"),
        "keep.glb".to_string(),
        ".keep".to_string(),
        format!(".x.glb.{dead}x.tmp"),
    ] {
        touch(&out.join(name), b"1");
    }
    assert_eq!(batch::sweep_temporaries(&out), 2);
    let mut left: Vec<String> = Vec::new();
    for d in [out.clone(), out.join("sub")] {
        for e in std::fs::read_dir(d).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_file() {
                left.push(e.file_name().to_string_lossy().into_owned());
            }
        }
    }
    left.sort();
    assert_eq!(
        left,
        [
            format!(".c.glb.{me}.tmp"),
            ".keep".into(),
            format!(".x.glb.{dead}x.tmp"),
            "keep.glb".into()
        ]
    );
}

/// A run on a worker without the folders (bytes in, bytes out) gives the line and bytes of
/// the local run, its messages naming the driver's paths; a failure reads the same too.
#[test]
fn a_detached_run_is_the_local_run() {
    let dir = Scratch::new("batch-detached");
    let (src, out) = (dir.path("src"), dir.path("out"));
    let (doc, bin) = skinned_quad(None);
    std::fs::create_dir_all(src.join("q")).unwrap();
    write_glb(&src.join("q/quad.glb"), &doc, &bin);
    touch(&src.join("bad.glb"), b"glTF-not-really");
    let options = BatchOptions {
        ratio: Some(0.5),
        samples: Some(500),
        ..Default::default()
    };
    let planned = batch::prepare(&src, &out, &options).unwrap();
    let inputs: Vec<Input> = planned
        .into_iter()
        .map(|p| match p {
            Planned::Run(i) => i,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(inputs.len(), 2);
    for i in &inputs {
        let mut local = batch::run_one(&src, i, &options, &out);
        let files = batch::files_of(&src, i).unwrap();
        let (mut remote, outputs) = batch::run_detached(&files, i, &options, &src).unwrap();
        local.seconds = 0.0;
        local.timings = None;
        remote.seconds = 0.0;
        remote.timings = None;
        assert_eq!(local, remote, "{}", i.rel);
        for (rel, bytes) in &outputs {
            assert_eq!(&std::fs::read(out.join(rel)).unwrap(), bytes, "{rel}");
        }
        if i.rel == "bad.glb" {
            let e = remote.error.unwrap();
            assert!(
                e.starts_with(&src.join("bad.glb").display().to_string()),
                "{e}"
            );
            assert!(outputs.is_empty());
        } else {
            assert_eq!(remote.status, Status::Ok);
            assert_eq!(outputs.len(), 1);
        }
    }
    let escape = vec![("../x.glb".to_string(), vec![1u8])];
    assert!(batch::run_detached(&escape, &inputs[0], &options, &src).is_err());
}
