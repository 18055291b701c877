//! `skinlod simplify` and `skinlod lods`: a skinned glTF in, simplified .glb files out.
//!
//! The pipeline is the library's ([`skinlod_gltf::AssetPlan`]: welds, poses, the rigid rule,
//! budgets, the influence limit, the error report); this module is its flags, its printing
//! and the writing of the files. `simplify` is the one-level case of `lods`.

use crate::progress;
use anyhow::Result;
use indicatif::ProgressBar;
use skinlod::Method;
use skinlod_gltf::batch::BatchOptions;
use skinlod_gltf::{
    Asset, ErrorPair, LoadOptions, LodJob, LodOptions, LodRecord, LodsReport, MeshReport, Observer,
    PoseOptions, SimplifyReport, Stage, Timings,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How poses are taken from the file (shared by `simplify` and `lods`).
#[derive(clap::Args, Debug, Clone)]
pub struct PoseArgs {
    /// Frames sampled per animation clip (also the number of generated poses for a file
    /// without animation).
    #[arg(long, default_value_t = PoseOptions::default().frames_per_clip)]
    pub frames: usize,
    /// Number of fit (example) poses, the bind pose included; of the other frames, at most
    /// 32, picked evenly, are held out for the error report. The collapses see every fit
    /// pose; the final refit of the positions at most 17 of them, the bind pose and those
    /// farthest apart (more cost it time and buy it little).
    #[arg(long = "fit-poses", default_value_t = PoseOptions::default().fit_count)]
    pub fit_poses: usize,
    /// Clips to sample, by name or index, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub clips: Option<Vec<String>>,
    /// Fit to every sampled frame (nothing is held out).
    #[arg(long)]
    pub all_frames: bool,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse::<Method>().map_err(|e| e.to_string())
}

fn parse_influences(s: &str) -> Result<usize, String> {
    let n: usize = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if n > skinlod_gltf::MAX_EXPORT_INFLUENCES {
        return Err(format!(
            "glTF files carry at most {} influences per vertex (JOINTS_0/1)",
            skinlod_gltf::MAX_EXPORT_INFLUENCES
        ));
    }
    Ok(n)
}

fn parse_max_error(s: &str) -> Result<f64, String> {
    let e: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(e >= 0.0 && e.is_finite()) {
        return Err(format!("max error {s} must be a finite fraction >= 0"));
    }
    Ok(e)
}

/// Parses a ratio in `(0, 1]` for clap (shared by every command that takes `--ratio`).
pub(crate) fn parse_ratio(s: &str) -> Result<f64, String> {
    let r: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(r > 0.0 && r <= 1.0) {
        return Err(format!("ratio {s} is not in (0, 1]"));
    }
    Ok(r)
}

/// What to do with `NORMAL`s (see `skinlod_gltf::NormalPolicy`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalsArg {
    /// Rebuild where the crease-angle rule reproduces the input's hard edges, else keep.
    Auto,
    /// Carry the input's normals; hard edges stay seams.
    Keep,
    /// Rebuild every primitive's normals (except where tangents exist).
    Rebuild,
}

/// A switch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OnOff {
    /// Do it.
    On,
    /// Do not.
    Off,
}

/// What collapses may do at seams (see `skinlod::Seams`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeamsArg {
    /// Seams move only along themselves; junctions stay.
    Keep,
    /// Seams may be crossed and junctions removed, priced by the texture that slides.
    Price,
}

/// Options shared by `simplify` and `lods`.
#[derive(clap::Args, Debug)]
pub struct CommonArgs {
    /// Maximum influences per vertex in the output (1 to 8; 0 = as many as glTF allows, 8).
    #[arg(long, default_value_t = skinlod_gltf::DEFAULT_MAX_INFLUENCES, value_parser = parse_influences)]
    pub max_influences: usize,
    /// Error model for skinned meshes: static, mohr, decoro or articulated.
    #[arg(long, default_value = LodOptions::default().method.name(), value_parser = parse_method)]
    pub method: Method,
    /// Error bound: never make a collapse whose error (RMS distance to the surface it
    /// replaces, averaged over the example poses) exceeds this fraction of the mesh's
    /// bounding-box diagonal, e.g. 0.001. Alone, it simplifies as far as the bound allows.
    #[arg(long, value_parser = parse_max_error)]
    pub max_error: Option<f64>,
    /// Normals: `auto` rebuilds them on export from the simplified geometry when the
    /// input's are what a crease angle gives (flat or hard-edged models; their hard edges
    /// would otherwise lock vertices), `keep` carries them, `rebuild` always rebuilds.
    #[arg(long, value_enum, default_value = "auto")]
    pub normals: NormalsArg,
    /// Crease angle in degrees for rebuilt normals (default: inferred per primitive).
    #[arg(long, value_name = "DEG", value_parser = parse_crease)]
    pub crease_angle: Option<f64>,
    /// Seams (UV island borders, hard normal edges, material borders): `keep` moves them
    /// only along themselves and never removes a junction, so seam-heavy models floor above
    /// low targets; `price` lets collapses cross them and remove junctions, charging the
    /// texture that slides as if the surface moved that far (the default: lower error on the
    /// shared models, and no seam floor).
    #[arg(long, value_enum, default_value = "price")]
    pub seams: SeamsArg,
    /// Refit the articulated method's vertex positions to the original surface in the fit
    /// poses once the collapses are done (rigid meshes in the bind pose; triangles and
    /// weights kept; kept only where it lowers the fit poses' error), then the texture
    /// coordinates to the original's at corresponding points (kept only where they move
    /// less of the texture): `off` leaves the collapses' own positions and coordinates,
    /// faster and less accurate (on the shared models at 0.1 the refit lowers held-out RMS
    /// by 14-38%).
    #[arg(long, value_enum, default_value = "on")]
    pub refit: OnOff,
    /// Read external buffers and images outside the input's folder too (refused by
    /// default: a model must not make skinlod read other files of the machine).
    #[arg(long)]
    pub allow_outside_paths: bool,
    #[command(flatten)]
    pub poses: PoseArgs,
    /// Simplify every mesh on its own, also meshes that share a border (one surface written
    /// as a mesh per material). Their border may then open into cracks; by default such
    /// meshes are simplified together so that it stays closed.
    #[arg(long)]
    pub separate_meshes: bool,
    /// Area-weighted samples per pose for the error report of the whole file (the vertices
    /// are sampled too), as `compare --samples`: each mesh is measured with its share, in
    /// proportion to its triangles and at least 1,000, so the file-level figures are as
    /// precise as one mesh's with this many. Each pose draws its own points, so a figure
    /// over the poses averages over all of them. Default 2,000 (held-out RMS within 1.4% of
    /// an 80,000-sample report on the shared models; the same 5,000 points in every pose
    /// were within 1.9%), and then at most 10 per triangle of a mesh; a number given here is
    /// used as it is. The report measures every fit and held-out pose; fewer samples make it
    /// faster and noisier.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Print the result as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Quiet: no progress bar, warnings, notes or table (errors still go to stderr, and
    /// `--json` still prints its record).
    #[arg(long, short)]
    pub quiet: bool,
}

impl CommonArgs {
    /// A batch's record of these flags with its levels (`ratio`, else `ratios`), so that
    /// `skinlod batch` makes what `simplify` / `lods` make with the same flags.
    pub(crate) fn batch_options(&self, ratio: Option<f64>, ratios: Option<&[f64]>) -> BatchOptions {
        let mut o = BatchOptions {
            ratio,
            method: self.method.name().into(),
            max_influences: self.max_influences,
            max_error: self.max_error,
            normals: match self.normals {
                NormalsArg::Auto => "auto",
                NormalsArg::Keep => "keep",
                NormalsArg::Rebuild => "rebuild",
            }
            .into(),
            crease_angle: self.crease_angle,
            seams: match self.seams {
                SeamsArg::Keep => "keep",
                SeamsArg::Price => "price",
            }
            .into(),
            refit: self.refit == OnOff::On,
            allow_outside_paths: self.allow_outside_paths,
            frames: self.poses.frames,
            fit_poses: self.poses.fit_poses,
            clips: self.poses.clips.clone(),
            all_frames: self.poses.all_frames,
            separate_meshes: self.separate_meshes,
            samples: self.samples,
            ..BatchOptions::default()
        };
        if let Some(r) = ratios {
            o.ratios = r.to_vec();
        }
        o.normalized()
    }

    /// The library's load and simplification options for these flags: the batch record's,
    /// so that every command maps its flags the one same way.
    fn options(&self) -> Result<(LoadOptions, LodOptions)> {
        let o = self.batch_options(None, None);
        let load = o.load_options().map_err(anyhow::Error::msg)?;
        Ok((load, o.lod_options().map_err(anyhow::Error::msg)?))
    }
}

fn parse_crease(s: &str) -> Result<f64, String> {
    let a: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(0.0..=180.0).contains(&a) {
        return Err(format!("crease angle {s} is not in [0, 180] degrees"));
    }
    Ok(a)
}

/// Options of `skinlod simplify`.
#[derive(clap::Args, Debug)]
pub struct SimplifyArgs {
    /// Input .glb or .gltf (external buffers and images next to it are read and embedded).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Output .glb (never the input).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Fraction of triangles to keep, in every mesh (default 0.5).
    #[arg(long, value_parser = parse_ratio, conflicts_with = "triangles")]
    pub ratio: Option<f64>,
    /// Triangles to keep in the whole file, spread over the meshes in proportion to their size.
    #[arg(long)]
    pub triangles: Option<usize>,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Options of `skinlod lods`.
#[derive(clap::Args, Debug)]
pub struct LodsArgs {
    /// Input .glb or .gltf.
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Output folder; level i is written as `<stem>_lod<i>.glb` (created if missing).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Fractions of triangles to keep, one LOD each, computed in one pass per mesh.
    #[arg(long, value_delimiter = ',', value_parser = parse_ratio, default_value = "0.5,0.25,0.1")]
    pub ratios: Vec<f64>,
    #[command(flatten)]
    pub common: CommonArgs,
}

fn fmt_err(e: Option<ErrorPair>) -> String {
    match e {
        Some(e) => format!("{:.3e} / {:.3e}", e.rms, e.max),
        None => "-".into(),
    }
}

fn print_table(parts: &[MeshReport]) {
    println!(
        "{:>4}  {:<28} {:<8} {:>8} -> {:<8} {:>4}  {:>5} {:>5}  {:>21}  {:>21}",
        "mesh",
        "name",
        "kind",
        "tris in",
        "out",
        "infl",
        "fit",
        "held",
        "fit rms / max",
        "held-out rms / max"
    );
    for p in parts {
        let mut name = p.name.clone();
        if name.chars().count() > 28 {
            name = name.chars().take(27).collect::<String>() + "~";
        }
        println!(
            "{:>4}  {:<28} {:<8} {:>8} -> {:<8} {:>4}  {:>5} {:>5}  {:>21}  {:>21}",
            p.mesh,
            name,
            p.kind,
            p.triangles_in,
            p.triangles_out,
            p.max_influences,
            p.fit_poses,
            p.heldout_poses,
            fmt_err(p.fit),
            fmt_err(p.heldout)
        );
        if p.primitives.len() > 1 {
            for q in &p.primitives {
                let what = match q.material {
                    Some(m) => format!("  primitive {} (material {m})", q.primitive),
                    None => format!("  primitive {}", q.primitive),
                };
                println!(
                    "{:>4}  {:<28} {:<8} {:>8} -> {:<8} {:>4}  {:>5} {:>5}  {:>21}  {:>21}",
                    "",
                    what,
                    "",
                    q.triangles_in,
                    q.triangles_out,
                    q.max_influences,
                    "",
                    "",
                    fmt_err(q.fit),
                    fmt_err(q.heldout)
                );
            }
        }
    }
}

/// Loads the file, printing its warnings unless quiet.
fn load(path: &Path, common: &CommonArgs, options: &LoadOptions) -> Result<Asset> {
    let asset = skinlod_gltf::load_with(path, options)?;
    if !common.quiet {
        for w in &asset.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(asset)
}

/// The run as the terminal shows it: a progress bar over simplifying and measuring, notes
/// on stderr (above the bar while it is drawn), nothing when quiet.
struct Terminal {
    quiet: bool,
    bar: Option<ProgressBar>,
}

impl Observer for Terminal {
    fn stage(&mut self, stage: Stage) {
        match stage {
            Stage::Planning => {}
            Stage::Simplifying => self.bar = Some(progress::bar(self.quiet, "simplifying")),
            Stage::Measuring => self.bar.iter().for_each(|b| b.set_message("measuring")),
            Stage::Writing => {
                if let Some(b) = self.bar.take() {
                    b.finish_and_clear()
                }
            }
        }
    }

    fn progress(&mut self, fraction: f64) {
        if let Some(b) = &self.bar {
            b.set_position((fraction * progress::SCALE as f64) as u64)
        }
    }

    fn note(&mut self, note: &str) {
        if self.quiet {
            return;
        }
        match &self.bar {
            Some(b) => b.suspend(|| eprintln!("note: {note}")),
            None => eprintln!("note: {note}"),
        }
    }
}

/// Runs `skinlod simplify`: one simplified .glb.
pub fn run_simplify(args: &SimplifyArgs) -> Result<()> {
    let job = LodJob::File {
        output: &args.output,
        ratio: args.ratio,
        triangles: args.triangles,
    };
    run(&args.input, &args.common, job)
}

/// Runs `skinlod lods`: one .glb per ratio, each level a further simplification of the last.
pub fn run_lods(args: &LodsArgs) -> Result<()> {
    let job = LodJob::Chain {
        dir: &args.output,
        ratios: &args.ratios,
    };
    run(&args.input, &args.common, job)
}

/// `simplify` and `lods`, one path: load, the library's run ([`skinlod_gltf::make_lods`]),
/// print.
fn run(input: &Path, common: &CommonArgs, job: LodJob) -> Result<()> {
    let start = Instant::now();
    let (load_options, lod_options) = common.options()?;
    let asset = load(input, common, &load_options)?;
    let load_seconds = start.elapsed().as_secs_f64();
    let mut terminal = Terminal {
        quiet: common.quiet,
        bar: None,
    };
    let mut record = skinlod_gltf::make_lods(&asset, job, &lod_options, &mut terminal)?;
    record.set_seconds(start.elapsed().as_secs_f64(), load_seconds);
    if common.json {
        println!("{}", serde_json::to_string_pretty(&record)?);
    } else if !common.quiet {
        match &record {
            LodRecord::File(r) => print_simplify(r),
            LodRecord::Chain(r) => print_lods(r),
        }
        println!("{}", fmt_timings(&record.timings()));
    }
    Ok(())
}

/// `load 0.02 s, poses 0.10 s, ...`: where the time went.
fn fmt_timings(t: &Timings) -> String {
    let stages = [
        ("load", t.load.unwrap_or(0.0)),
        ("poses", t.poses),
        ("simplify", t.simplify),
        ("report", t.report),
        ("write", t.write),
    ];
    let parts: Vec<String> = stages
        .iter()
        .map(|(name, s)| format!("{name} {s:.2} s"))
        .collect();
    parts.join(", ")
}

fn print_simplify(record: &SimplifyReport) {
    print_table(&record.parts);
    println!(
        "{} -> {}: {} -> {} triangles, {} ({} influences max), fit {}, held-out {}, {:.1} s",
        record.input,
        record.output,
        record.triangles_in,
        record.triangles_out,
        record.method,
        record.max_influences,
        fmt_err(record.fit),
        fmt_err(record.heldout),
        record.seconds.unwrap_or(0.0)
    );
}

fn print_lods(record: &LodsReport) {
    for lod in &record.lods {
        println!(
            "LOD ratio {}: {} -> {} triangles, fit {}, held-out {}  ({})",
            lod.ratio,
            record.triangles_in,
            lod.triangles_out,
            fmt_err(lod.fit),
            fmt_err(lod.heldout),
            lod.output
        );
        print_table(&lod.parts);
    }
    println!("{:.1} s", record.seconds.unwrap_or(0.0));
}
