//! `manifest.jsonl`: one line per input of a batch, what a re-run reads to skip work.

use super::{BatchOptions, Input};
use crate::{ErrorPair, Timings};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The manifest's file name inside the output folder.
pub const MANIFEST: &str = "manifest.jsonl";

/// What became of an input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Simplified and written in this run.
    Ok,
    /// Not simplified: see the line's `error`.
    Failed,
    /// Left alone: a finished line of an earlier run has the same input, resources,
    /// options and skinlod version, and its outputs are still there, unchanged.
    Skipped,
}

/// One written level of an input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputRecord {
    /// Path relative to the output folder, `/`-separated.
    pub path: String,
    /// The level's ratio.
    pub ratio: f64,
    /// Triangles written.
    pub triangles: usize,
    /// Most influences of a vertex written.
    pub max_influences: usize,
    /// Error at the fit poses (fractions of the posed original's bounding-box diagonal).
    pub fit: Option<ErrorPair>,
    /// Error at the held-out poses, which the simplifier never saw.
    pub heldout: Option<ErrorPair>,
    /// Size of the file.
    pub bytes: u64,
    /// sha256 of the file, in hex.
    pub sha256: String,
}

/// One line of `manifest.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestLine {
    /// The input, relative to the source folder, `/`-separated.
    pub input: String,
    /// Its size.
    pub bytes: u64,
    /// Its sha256.
    pub sha256: String,
    /// sha256 over a .gltf's external files ([`Input::resources_sha256`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resources_sha256: Option<String>,
    /// The skinlod version that made the outputs (another may write other bytes).
    pub skinlod: String,
    /// The options of the run.
    pub options: BatchOptions,
    /// What became of it.
    pub status: Status,
    /// For a failure, the message `skinlod simplify` prints for the same file (without
    /// its `error: `), or what stopped the worker (a time or memory limit, a crash).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Triangles of the input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub triangles_in: Option<usize>,
    /// The levels written, in order.
    #[serde(default)]
    pub outputs: Vec<OutputRecord>,
    /// The load and run warnings, as `simplify` prints them.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Wall-clock seconds of the file (for a skipped line, of the run that made it).
    #[serde(default)]
    pub seconds: f64,
    /// Seconds per stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timings: Option<Timings>,
}

impl ManifestLine {
    /// A line for `input` with no outputs yet.
    pub fn new(input: &Input, options: &BatchOptions, status: Status) -> ManifestLine {
        ManifestLine {
            input: input.rel.clone(),
            bytes: input.bytes,
            sha256: input.sha256.clone(),
            resources_sha256: input.resources_sha256.clone(),
            skinlod: crate::VERSION.into(),
            options: options.normalized(),
            status,
            error: None,
            triangles_in: None,
            outputs: Vec::new(),
            warnings: Vec::new(),
            seconds: 0.0,
            timings: None,
        }
    }

    /// A failure of `input`, with `error` as its message.
    pub fn failed(input: &Input, options: &BatchOptions, error: String, seconds: f64) -> Self {
        let mut line = ManifestLine::new(input, options, Status::Failed);
        line.error = Some(error);
        line.seconds = seconds;
        line
    }

    /// Whether this line of an earlier run lets `input` be skipped under `options`: it
    /// finished, nothing that changes the bytes differs, and every output it lists is in
    /// `out` with the sha256 it recorded.
    pub fn still_holds(&self, input: &Input, options: &BatchOptions, out: &Path) -> bool {
        self.status != Status::Failed
            && self.input == input.rel
            && self.sha256 == input.sha256
            && self.resources_sha256 == input.resources_sha256
            && self.skinlod == crate::VERSION
            && self.options == options.normalized()
            && !self.outputs.is_empty()
            && self.outputs.iter().all(|o| {
                std::fs::read(out.join(&o.path))
                    .is_ok_and(|b| b.len() as u64 == o.bytes && super::sha256_hex(&b) == o.sha256)
            })
    }
}

/// The last line per input of `out`'s manifest (an interrupted run may have appended the
/// same input twice, or left half a line at the end: lines that do not parse are ignored,
/// and their inputs are simply done again). No manifest: nothing.
pub fn read_manifest(out: &Path) -> BTreeMap<String, ManifestLine> {
    let text = std::fs::read_to_string(out.join(MANIFEST)).unwrap_or_default();
    text.lines()
        .filter_map(|l| serde_json::from_str::<ManifestLine>(l).ok())
        .map(|l| (l.input.clone(), l))
        .collect()
}

/// Appends `line` to `out`'s manifest and flushes it, so that a run killed after this
/// point skips the file on its next run.
pub fn append_line(out: &Path, line: &ManifestLine) -> std::io::Result<()> {
    let mut text = serde_json::to_string(line).map_err(std::io::Error::other)?;
    text.push('\n');
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out.join(MANIFEST))?;
    f.write_all(text.as_bytes())?;
    f.sync_data()
}

/// Replaces `out`'s manifest, atomically, with exactly `lines` (one per input of the run,
/// in input order): lines of inputs that are gone and the duplicates of appending go.
pub fn write_manifest(out: &Path, lines: &[ManifestLine]) -> Result<(), crate::GltfError> {
    let mut text = String::new();
    for l in lines {
        text.push_str(&serde_json::to_string(l).expect("a manifest line serialises"));
        text.push('\n');
    }
    crate::write_atomic(out.join(MANIFEST), text.as_bytes())
}

/// The outputs an input gets under the output folder, relative to it: `<rel>.glb` with one
/// `ratio`, else `<dir>/<stem>_lod<i>.glb` per level (the names of `skinlod lods`).
pub fn output_paths(rel: &str, options: &BatchOptions) -> Vec<String> {
    let rel = Path::new(rel);
    match options.ratio {
        Some(_) => vec![super::inputs::slashed(&rel.with_extension("glb"))],
        None => {
            let dir = rel.parent().unwrap_or(Path::new(""));
            crate::lod_paths(rel, dir, options.ratios.len())
                .iter()
                .map(|p| super::inputs::slashed(p))
                .collect()
        }
    }
}

/// What a batch does with each input: run it, skip it (an earlier run's line still
/// holds), or refuse it because its outputs are another input's.
#[derive(Clone, Debug)]
pub enum Planned {
    /// To simplify.
    Run(Input),
    /// Already done: the line to record, status [`Status::Skipped`].
    Skip(ManifestLine),
    /// Refused: the failed line to record.
    Clash(ManifestLine),
}

/// Plans a batch of `inputs` into `out` under `options`, given the earlier run's lines:
/// inputs whose outputs another input (earlier in path order) already claims fail with a
/// message naming both (e.g. `a.glb` and `a.gltf` in one folder).
pub fn plan(
    inputs: Vec<Input>,
    options: &BatchOptions,
    out: &Path,
    previous: &BTreeMap<String, ManifestLine>,
) -> Vec<Planned> {
    let mut owner: BTreeMap<String, String> = BTreeMap::new();
    inputs
        .into_iter()
        .map(|input| {
            let paths = output_paths(&input.rel, options);
            if let Some(first) = paths.iter().find_map(|p| owner.get(p)) {
                let message = format!(
                    "{}: its outputs ({}) would overwrite those of {first}, in the same folder with the same name; rename one of them",
                    input.rel,
                    paths.join(", ")
                );
                return Planned::Clash(ManifestLine::failed(&input, options, message, 0.0));
            }
            for p in paths {
                owner.insert(p, input.rel.clone());
            }
            match previous.get(&input.rel) {
                Some(line) if line.still_holds(&input, options, out) => {
                    let mut line = line.clone();
                    line.status = Status::Skipped;
                    Planned::Skip(line)
                }
                _ => Planned::Run(input),
            }
        })
        .collect()
}

/// Writes `files` (paths relative to `out`, contents) all or nothing, each through a
/// temporary file beside it: what a driver does with the bytes a remote worker returns.
pub fn write_outputs(out: &Path, files: &[(String, Vec<u8>)]) -> Result<(), crate::GltfError> {
    let mut staged = crate::Staged::default();
    for (rel, bytes) in files {
        let path: PathBuf = out.join(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| {
                crate::GltfError::new(
                    dir,
                    crate::ErrorKind::Io(format!("cannot create the folder: {e}")),
                )
            })?;
        }
        let tmp = staged.temp_for(&path)?;
        std::fs::write(&tmp, bytes).map_err(|e| {
            crate::GltfError::new(&path, crate::ErrorKind::Io(format!("cannot write: {e}")))
        })?;
    }
    staged.commit()
}
