//! A whole run on a loaded file: check, plan, simplify to every level, measure, write, report.
//!
//! This is the one path of `skinlod simplify`, `skinlod lods` and Python's `Asset.simplify` /
//! `Asset.lods`; they differ only in how they show progress and notes (an [`Observer`]) and
//! in how they print the report. A single LOD is the one-level case of a chain.

use crate::error::GltfError;
use crate::{
    file_ratio, lod_paths, Asset, AssetPlan, LodOptions, LodsReport, PlanError, SimplifyReport,
    Staged, Timings,
};
use skinlod::Target;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a run writes.
#[derive(Clone, Copy, Debug)]
pub enum LodJob<'p> {
    /// One LOD of the file at `output`: `ratio` of every mesh, else `triangles` of the whole
    /// file, else as far as [`LodOptions::max_error`] allows, else [`crate::DEFAULT_RATIO`]
    /// (see [`file_ratio`]). Written through a temporary file.
    File {
        /// The .glb to write (never the input).
        output: &'p Path,
        /// Fraction of triangles to keep in every mesh, in `(0, 1]`.
        ratio: Option<f64>,
        /// Triangles to keep in the whole file.
        triangles: Option<usize>,
    },
    /// A chain into `dir` (created if missing), level `i` as `<stem>_lod<i>.glb`
    /// ([`lod_paths`]), each a further simplification of the last. Written all or nothing:
    /// every level goes to a temporary file first ([`Staged`]).
    Chain {
        /// The output folder.
        dir: &'p Path,
        /// One ratio per level, each in `(0, 1]`.
        ratios: &'p [f64],
    },
}

/// The steps of a run, in order, as [`Observer::stage`] announces them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Welding meshes and sampling every weld's poses.
    Planning,
    /// Simplifying every weld through the levels ([`Observer::progress`] reports the share
    /// of the file's triangles done).
    Simplifying,
    /// Measuring every level against the fit and held-out poses.
    Measuring,
    /// Writing the files.
    Writing,
}

/// What a caller sees of a run while it goes: stages, progress and notes. Every method has
/// a default that ignores it; `()` ignores everything.
pub trait Observer {
    /// A step starts.
    fn stage(&mut self, _stage: Stage) {}
    /// The fraction of [`Stage::Simplifying`] done, from 0 to 1.
    fn progress(&mut self, _fraction: f64) {}
    /// A note worth showing now (it is also in the report's `warnings`): generated poses,
    /// meshes welded, a mesh that stopped above its share, a remark of the export. The
    /// file's load warnings are not repeated here (the caller has the [`Asset`]).
    fn note(&mut self, _note: &str) {}
}

impl Observer for () {}

/// The report of a run, as `--json` prints it (serialised as the report it holds).
#[derive(Debug, serde::Serialize)]
#[serde(untagged)]
pub enum LodRecord {
    /// Of a [`LodJob::File`].
    File(SimplifyReport),
    /// Of a [`LodJob::Chain`].
    Chain(LodsReport),
}

impl LodRecord {
    /// Sets the wall-clock seconds of the whole run, and of loading the file, as the caller
    /// measured them (its clock starts before loading).
    pub fn set_seconds(&mut self, seconds: f64, load: f64) {
        let (total, timings) = self.clock();
        *total = Some(seconds);
        timings.load = Some(load);
    }

    /// Seconds per stage.
    pub fn timings(&self) -> Timings {
        match self {
            LodRecord::File(r) => r.timings,
            LodRecord::Chain(r) => r.timings,
        }
    }

    /// The report's total seconds and stage timings.
    fn clock(&mut self) -> (&mut Option<f64>, &mut Timings) {
        match self {
            LodRecord::File(r) => (&mut r.seconds, &mut r.timings),
            LodRecord::Chain(r) => (&mut r.seconds, &mut r.timings),
        }
    }
}

/// The targets and output paths of `job`, checked: ratios in `(0, 1]`, at least one level,
/// a file with triangles, outputs that are not the input.
fn levels_of(asset: &Asset, job: LodJob, options: &LodOptions) -> Result<Levels, PlanError> {
    let (ratios, paths) = match job {
        LodJob::File {
            output,
            ratio,
            triangles,
        } => {
            if ratio.is_some() && triangles.is_some() {
                return Err(PlanError::Options(
                    "give a ratio or a triangle count, not both".into(),
                ));
            }
            check_ratios(ratio.as_slice())?;
            let total = asset.triangle_count();
            let r = file_ratio(total, ratio, triangles, options.max_error);
            (vec![r], vec![output.to_path_buf()])
        }
        LodJob::Chain { ratios: [], .. } => {
            return Err(PlanError::Options(
                "ratios: a chain needs at least one level".into(),
            ))
        }
        LodJob::Chain { dir, ratios } => {
            check_ratios(ratios)?;
            (ratios.to_vec(), lod_paths(&asset.path, dir, ratios.len()))
        }
    };
    if asset.triangle_count() == 0 {
        return Err(PlanError::Options(format!(
            "{}: no triangles to simplify",
            asset.path.display()
        )));
    }
    match job {
        LodJob::File { output, .. } => asset.check_writable(output)?,
        // A chain's folder is made when it is written: where it exists, its files must be
        // writable; where it does not, its nearest existing ancestor must let it be made.
        LodJob::Chain { dir, .. } if dir.is_dir() => {
            for p in &paths {
                asset.check_writable(p)?;
            }
        }
        LodJob::Chain { dir, .. } => {
            check_creatable(dir)?;
            for p in &paths {
                asset.check_output(p)?;
            }
        }
    }
    Ok(Levels { ratios, paths })
}

/// Fails when folder `dir` cannot be made: something that is not a folder is in the way, or
/// the nearest existing ancestor cannot be written.
fn check_creatable(dir: &Path) -> Result<(), PlanError> {
    let mut ancestor = dir;
    while !ancestor.exists() {
        match ancestor.parent() {
            Some(p) if !p.as_os_str().is_empty() => ancestor = p,
            _ => {
                ancestor = Path::new(".");
                break;
            }
        }
    }
    let failed = |source: std::io::Error| PlanError::CreateDir {
        dir: dir.to_path_buf(),
        source,
    };
    if !ancestor.is_dir() {
        return Err(failed(std::io::Error::new(
            std::io::ErrorKind::NotADirectory,
            format!("{} is not a folder", ancestor.display()),
        )));
    }
    crate::container::probe_writable(ancestor, "skinlod").map_err(failed)
}

/// The ratio and output path of every level of a run.
struct Levels {
    ratios: Vec<f64>,
    paths: Vec<PathBuf>,
}

fn check_ratios(ratios: &[f64]) -> Result<(), PlanError> {
    match ratios.iter().find(|&&r| !(r > 0.0 && r <= 1.0)) {
        Some(r) => Err(PlanError::Options(format!("ratio {r} is not in (0, 1]"))),
        None => Ok(()),
    }
}

/// Runs `job` on `asset` with `options`: the files `skinlod simplify` / `skinlod lods`
/// write, and their report, with the seconds of each stage (`timings`; the total `seconds`
/// and the load time are the caller's to set, [`LodRecord::set_seconds`]).
///
/// Fails before anything is written if the options or outputs are unusable, the file has no
/// triangles, a mesh is drawn with two skins ([`crate::check_one_skin_per_mesh`]) or a weld
/// cannot be simplified; a failure while writing leaves no output behind.
pub fn make_lods(
    asset: &Asset,
    job: LodJob,
    options: &LodOptions,
    observer: &mut dyn Observer,
) -> Result<LodRecord, PlanError> {
    crate::check_one_skin_per_mesh(asset)?;
    let Levels { ratios, paths } = levels_of(asset, job, options)?;
    let mut warnings = asset.warnings.clone();

    let mut timings = Timings::default();
    let mut clock = Instant::now();
    let mut lap = || {
        std::mem::replace(&mut clock, Instant::now())
            .elapsed()
            .as_secs_f64()
    };

    observer.stage(Stage::Planning);
    let plan = AssetPlan::new(asset, options)?;
    note(&mut warnings, &mut *observer, &plan.notes);
    timings.poses = lap();

    observer.stage(Stage::Simplifying);
    let targets: Vec<Target> = ratios.iter().map(|&r| Target::Ratio(r)).collect();
    let lods = plan.simplify(&targets, &mut |at| observer.progress(at))?;
    note(&mut warnings, &mut *observer, &lods.notes);
    timings.simplify = lap();

    observer.stage(Stage::Measuring);
    // The report and the files both only read the finished levels: the files are written
    // while the report measures them, each stage timed on its own (so the two overlap).
    let ((mut levels, report_seconds), (written, write_seconds)) = rayon::join(
        || {
            let t = Instant::now();
            (plan.measure(&lods), t.elapsed().as_secs_f64())
        },
        || {
            let t = Instant::now();
            (write(asset, &lods, job, &paths), t.elapsed().as_secs_f64())
        },
    );
    observer.stage(Stage::Writing);
    let written = written?;
    note(&mut warnings, &mut *observer, &written);
    timings.report = report_seconds;
    timings.write = write_seconds;

    let input = asset.path.display().to_string();
    let mut record = match job {
        LodJob::File { output, .. } => LodRecord::File(SimplifyReport::new(
            input,
            output.display().to_string(),
            &plan,
            levels.remove(0),
            warnings,
            None,
        )),
        LodJob::Chain { dir, .. } => LodRecord::Chain(LodsReport::new(
            input,
            dir.display().to_string(),
            &plan,
            (&ratios, &paths),
            levels,
            warnings,
            None,
        )),
    };
    *record.clock().1 = timings;
    Ok(record)
}

/// Shows `notes` to the observer and keeps them for the report.
fn note(warnings: &mut Vec<String>, observer: &mut dyn Observer, notes: &[String]) {
    for n in notes {
        observer.note(n);
        warnings.push(n.clone());
    }
}

/// Writes level `i` to `paths[i]` and returns the export's remarks: one file straight
/// ([`crate::save`] writes through a temporary file), or a chain all or nothing.
fn write(
    asset: &Asset,
    lods: &crate::AssetLods,
    job: LodJob,
    paths: &[PathBuf],
) -> Result<Vec<String>, PlanError> {
    let dir = match job {
        LodJob::File { output, .. } => {
            return Ok(crate::save(asset, &lods.level(0), output)?.warnings)
        }
        LodJob::Chain { dir, .. } => dir,
    };
    std::fs::create_dir_all(dir).map_err(|source| PlanError::CreateDir {
        dir: dir.to_path_buf(),
        source,
    })?;
    let mut staged = Staged::default();
    let mut remarks = Vec::new();
    for (l, path) in paths.iter().enumerate() {
        let failed = |source: GltfError| PlanError::Write {
            level: l + 1,
            path: path.clone(),
            source,
        };
        let tmp = staged.temp_for(path).map_err(failed)?;
        let saved = crate::save(asset, &lods.level(l), &tmp).map_err(failed)?;
        remarks.extend(saved.warnings);
    }
    staged.commit()?;
    Ok(remarks)
}
