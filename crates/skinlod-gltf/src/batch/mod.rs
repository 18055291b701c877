//! A whole asset library through one set of settings: the library half of `skinlod batch`
//! and of Python's `skinlod.batch` (local or on a Ray cluster).
//!
//! A batch is: [`find_inputs`] (every .glb/.gltf under the source folder, hashed),
//! [`plan`] against the last run's [`read_manifest`] (a file whose sha256, resources,
//! options and skinlod version match a finished line whose outputs are intact is skipped),
//! [`run_one`] per file (load, [`crate::make_lods`], the manifest line; a failure or a
//! panic becomes a failed line with the message `skinlod simplify` prints), each line
//! [`append_line`]d as it finishes (so a killed run resumes), then [`write_manifest`] and
//! [`write_report`]. Where the files run (threads, processes with time and memory limits,
//! a cluster) is the caller's choice: none of this spawns anything.

pub mod heap;
mod inputs;
mod manifest;
mod options;
mod report;

pub use inputs::{find_inputs, sha256_hex, Input};
pub use manifest::{
    append_line, output_paths, plan, read_manifest, write_manifest, write_outputs, ManifestLine,
    OutputRecord, Planned, Status, MANIFEST,
};
pub use options::BatchOptions;
pub use report::{write_report, REPORT, REPORT_PLOT};

use crate::{LodJob, LodRecord};
use std::path::Path;
use std::time::Instant;

/// Files carried to or from a worker without the batch's folders: (path relative to the
/// source or output folder, `/`-separated; contents).
pub type Files = Vec<(String, Vec<u8>)>;

/// `e` and its chain of causes, `outer: inner: ...`: the text `skinlod simplify` prints
/// after `error: ` for the same failure.
pub fn error_message(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Simplifies `input` (under `src`) into `out` as [`output_paths`] names its files, and
/// returns its manifest line: status ok with every level's triangles, errors and hashes,
/// or failed with the message `skinlod simplify` would print. Never panics: a panic in the
/// pipeline (a bug) becomes a failed line that says so.
pub fn run_one(src: &Path, input: &Input, options: &BatchOptions, out: &Path) -> ManifestLine {
    let start = Instant::now();
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        simplify_into(src, input, options, out)
    }));
    let seconds = start.elapsed().as_secs_f64();
    let mut line = match run {
        Ok(Ok(line)) => line,
        Ok(Err(message)) => ManifestLine::failed(input, options, message, seconds),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown cause".into());
            let message = format!(
                "{}: skinlod stopped on an internal error (a bug; please report it with the file): {what}",
                src.join(&input.rel).display()
            );
            ManifestLine::failed(input, options, message, seconds)
        }
    };
    line.seconds = seconds;
    line
}

fn simplify_into(
    src: &Path,
    input: &Input,
    options: &BatchOptions,
    out: &Path,
) -> Result<ManifestLine, String> {
    let start = Instant::now();
    options.check()?;
    let path = src.join(&input.rel);
    let asset = crate::load_with(&path, &options.load_options()?).map_err(|e| error_message(&e))?;
    let load = start.elapsed().as_secs_f64();
    let lod_options = options.lod_options()?;
    let rel_outputs = output_paths(&input.rel, options);
    let outputs: Vec<_> = rel_outputs.iter().map(|p| out.join(p)).collect();
    let record = match options.ratio {
        Some(ratio) => {
            if let Some(dir) = outputs[0].parent() {
                std::fs::create_dir_all(dir)
                    .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            }
            let job = LodJob::File {
                output: &outputs[0],
                ratio: Some(ratio),
                triangles: None,
            };
            crate::make_lods(&asset, job, &lod_options, &mut ())
        }
        None => {
            let dir = outputs[0].parent().unwrap_or(out);
            let job = LodJob::Chain {
                dir,
                ratios: &options.ratios,
            };
            crate::make_lods(&asset, job, &lod_options, &mut ())
        }
    }
    .map_err(|e| error_message(&e))?;

    let mut line = ManifestLine::new(input, options, Status::Ok);
    let mut timings = record.timings();
    timings.load = Some(load);
    line.timings = Some(timings);
    let levels: Vec<(f64, usize, usize, _, _)> = match &record {
        LodRecord::File(r) => vec![(
            options.ratio.unwrap_or(1.0),
            r.triangles_out,
            r.max_influences,
            r.fit,
            r.heldout,
        )],
        LodRecord::Chain(r) => r
            .lods
            .iter()
            .map(|l| (l.ratio, l.triangles_out, l.max_influences, l.fit, l.heldout))
            .collect(),
    };
    let (triangles_in, warnings) = match &record {
        LodRecord::File(r) => (r.triangles_in, &r.warnings),
        LodRecord::Chain(r) => (r.triangles_in, &r.warnings),
    };
    line.triangles_in = Some(triangles_in);
    line.warnings = warnings.clone();
    for ((rel, path), (ratio, triangles, max_influences, fit, heldout)) in
        rel_outputs.iter().zip(&outputs).zip(levels)
    {
        let bytes =
            std::fs::read(path).map_err(|e| format!("cannot read back {}: {e}", path.display()))?;
        line.outputs.push(OutputRecord {
            path: rel.clone(),
            ratio,
            triangles,
            max_influences,
            fit,
            heldout,
            bytes: bytes.len() as u64,
            sha256: sha256_hex(&bytes),
        });
    }
    Ok(line)
}

/// Checks a batch and plans it: the options, `src` a folder, `out` not `src` (created if
/// missing), every input under `src` but not under `out`, the last run's manifest. A
/// failure here stops the batch before its first file.
pub fn prepare(src: &Path, out: &Path, options: &BatchOptions) -> Result<Vec<Planned>, String> {
    options.check()?;
    if !src.is_dir() {
        return Err(format!("{}: not a folder", src.display()));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let same = std::fs::canonicalize(src).ok() == std::fs::canonicalize(out).ok();
    if same {
        return Err(format!(
            "{}: the output folder is the source folder; give another (outputs are never written over inputs)",
            out.display()
        ));
    }
    sweep_temporaries(out);
    let inputs = find_inputs(src, Some(out), options.allow_outside_paths)?;
    Ok(plan(inputs, options, out, &read_manifest(out)))
}

/// Removes the temporary files a killed run left under `out` (`.<name>.<pid>.tmp` of a
/// single output, `.<name>.staged<pid>` of a chain) when their process is gone; returns how
/// many. Only where `/proc` tells which processes live: elsewhere nothing is removed.
pub fn sweep_temporaries(out: &Path) -> usize {
    fn pid_of(name: &str) -> Option<&str> {
        let name = name.strip_prefix('.')?;
        if let Some(rest) = name.strip_suffix(".tmp") {
            let (_, pid) = rest.rsplit_once('.')?;
            return Some(pid);
        }
        let (_, pid) = name.rsplit_once(".staged")?;
        Some(pid)
    }
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return 0;
    }
    let mut removed = 0;
    let mut dirs = vec![out.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let (path, name) = (e.path(), e.file_name().to_string_lossy().into_owned());
            match e.file_type() {
                Ok(t) if t.is_dir() => dirs.push(path),
                Ok(t) if t.is_file() => {
                    let dead = pid_of(&name).is_some_and(|pid| {
                        !pid.is_empty()
                            && pid.bytes().all(|b| b.is_ascii_digit())
                            && !proc.join(pid).exists()
                    });
                    if dead && std::fs::remove_file(&path).is_ok() {
                        removed += 1;
                    }
                }
                _ => {}
            }
        }
    }
    removed
}

/// The message of a file whose worker ran longer than `seconds` and was stopped.
pub fn timeout_message(src: &Path, input: &Input, seconds: f64) -> String {
    format!(
        "{}: stopped after {seconds} s, the batch's time limit (--timeout); nothing was written",
        src.join(&input.rel).display()
    )
}

/// The message of a file whose worker went over the heap limit of `bytes`.
pub fn memory_message(src: &Path, input: &Input, bytes: u64) -> String {
    format!(
        "{}: needed more than {:.2} GB of memory, the batch's limit (--max-memory); nothing was written",
        src.join(&input.rel).display(),
        bytes as f64 / 1e9
    )
}

/// The message of a file whose worker died without a result (`how`: a signal, an exit code).
pub fn crash_message(src: &Path, input: &Input, how: &str) -> String {
    format!(
        "{}: the worker stopped without a result ({how}); nothing was written",
        src.join(&input.rel).display()
    )
}

/// The input and its external files ([`Input::resources`]) as (path relative to `src`,
/// bytes): what a worker without the source folder needs to run it.
pub fn files_of(src: &Path, input: &Input) -> Result<Files, String> {
    std::iter::once(&input.rel)
        .chain(&input.resources)
        .map(|rel| {
            let path = src.join(rel);
            std::fs::read(&path)
                .map(|b| (rel.clone(), b))
                .map_err(|e| format!("cannot read {}: {e}", path.display()))
        })
        .collect()
}

/// [`run_one`] on a worker that has no access to the source or output folders: `files`
/// ([`files_of`]) are written to a private temporary folder, run there, and the outputs
/// come back as (path relative to the output folder, bytes) with the manifest line, paths
/// in its messages shown under `src_display` (the driver's source folder) so that the line
/// reads as the driver's own run would.
pub fn run_detached(
    files: &[(String, Vec<u8>)],
    input: &Input,
    options: &BatchOptions,
    src_display: &Path,
) -> Result<(ManifestLine, Files), String> {
    let root = std::env::temp_dir().join(format!(
        "skinlod-batch-{}-{}",
        std::process::id(),
        sha256_hex(format!("{:?}{:?}", input.rel, Instant::now()).as_bytes())
    ));
    let result = detached_in(&root, files, input, options, src_display);
    let _ = std::fs::remove_dir_all(&root);
    result
}

fn detached_in(
    root: &Path,
    files: &[(String, Vec<u8>)],
    input: &Input,
    options: &BatchOptions,
    src_display: &Path,
) -> Result<(ManifestLine, Files), String> {
    let (src, out) = (root.join("src"), root.join("out"));
    for (rel, bytes) in files {
        if Path::new(rel)
            .components()
            .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return Err(format!(
                "{rel}: a batch file must be a relative path without '..'"
            ));
        }
        let path = src.join(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        std::fs::write(&path, bytes)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut line = run_one(&src, input, options, &out);
    let (from, to) = (src.display().to_string(), src_display.display().to_string());
    let shown = |s: &str| s.replace(&from, &to);
    line.error = line.error.as_deref().map(shown);
    line.warnings = line.warnings.iter().map(|w| shown(w)).collect();
    let outputs = line
        .outputs
        .iter()
        .map(|o| {
            std::fs::read(out.join(&o.path))
                .map(|b| (o.path.clone(), b))
                .map_err(|e| format!("cannot read back {}: {e}", o.path))
        })
        .collect::<Result<_, _>>()?;
    Ok((line, outputs))
}
