//! `skinlod simplify` and `skinlod lods`: a skinned glTF in, simplified .glb files out.
//!
//! The pipeline is the library's ([`skinlod_gltf::AssetPlan`]: welds, poses, the rigid rule,
//! budgets, the influence limit, the error report); this module is its flags, its printing
//! and the writing of the files. `simplify` is the one-level case of `lods`.

use crate::progress;
use anyhow::{bail, Context, Result};
use skinlod::{Method, Target};
use skinlod_gltf::{
    Asset, AssetLods, AssetPlan, ClipSelector, ErrorPair, LoadOptions, LodOptions, LodsReport,
    MeshReport, NormalPolicy, PlanError, PoseOptions, SimplifyReport,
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
    /// 32, picked evenly, are held out for the error report.
    #[arg(long = "fit-poses", default_value_t = PoseOptions::default().fit_count)]
    pub fit_poses: usize,
    /// Clips to sample, by name or index, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub clips: Option<Vec<String>>,
    /// Fit to every sampled frame (nothing is held out).
    #[arg(long)]
    pub all_frames: bool,
}

impl PoseArgs {
    fn options(&self) -> PoseOptions {
        PoseOptions {
            frames_per_clip: self.frames,
            clips: self
                .clips
                .as_ref()
                .map(|c| c.iter().map(|s| ClipSelector::Name(s.clone())).collect()),
            fit_count: self.fit_poses,
            all_frames_fit: self.all_frames,
            ..PoseOptions::default()
        }
    }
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

/// Options shared by `simplify` and `lods`.
#[derive(clap::Args, Debug)]
pub struct CommonArgs {
    /// Maximum influences per vertex in the output (1 to 8; 0 = as many as glTF allows, 8).
    #[arg(long, default_value_t = skinlod_gltf::DEFAULT_MAX_INFLUENCES, value_parser = parse_influences)]
    pub max_influences: usize,
    /// Error model for skinned meshes: static, mohr or articulated.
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
    #[command(flatten)]
    pub poses: PoseArgs,
    /// Simplify every mesh on its own, also meshes that share a border (one surface written
    /// as a mesh per material). Their border may then open into cracks; by default such
    /// meshes are simplified together so that it stays closed.
    #[arg(long)]
    pub separate_meshes: bool,
    /// Area-weighted samples per mesh and pose for the error report (the vertices are
    /// sampled too), as `compare --samples`. The report measures every fit and held-out pose
    /// of every mesh, so on a file of many small meshes it takes most of the run; fewer
    /// samples make it faster and its per-mesh figures noisier (2,000 moves held-out RMS by ~1-2%).
    #[arg(long, default_value_t = LodOptions::default().samples)]
    pub samples: usize,
    /// Print the result as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// No progress bar, warnings or notes.
    #[arg(long, short)]
    pub quiet: bool,
}

impl CommonArgs {
    fn load_options(&self) -> LoadOptions {
        LoadOptions {
            normals: match self.normals {
                NormalsArg::Auto => NormalPolicy::Auto,
                NormalsArg::Keep => NormalPolicy::Keep,
                NormalsArg::Rebuild => NormalPolicy::Rebuild,
            },
            crease_angle: self.crease_angle,
        }
    }

    /// The library's options for these flags.
    fn lod_options(&self) -> LodOptions {
        LodOptions {
            method: self.method,
            max_influences: self.max_influences,
            max_error: self.max_error,
            poses: self.poses.options(),
            separate_meshes: self.separate_meshes,
            samples: self.samples,
        }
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

fn load(path: &Path, common: &CommonArgs, warnings: &mut Vec<String>) -> Result<Asset> {
    let quiet = common.quiet;
    let asset = skinlod_gltf::load_with(path, &common.load_options())?;
    skinlod_gltf::check_one_skin_per_mesh(&asset)?;
    warnings.extend(asset.warnings.iter().cloned());
    if !quiet {
        for w in &asset.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(asset)
}

fn print_notes(quiet: bool, warnings: &[String], from: usize) {
    if !quiet {
        for w in &warnings[from..] {
            eprintln!("note: {w}");
        }
    }
}

/// The anyhow error of a failed plan or simplification, worded as the CLI always has.
fn plan_error(e: PlanError) -> anyhow::Error {
    match e {
        PlanError::Gltf(e) => e.into(),
        PlanError::Simplify { what, source } => {
            anyhow::Error::new(source).context(format!("simplifying {what}"))
        }
    }
}

/// What a run writes: one file (`simplify`) or a chain of levels into a folder (`lods`).
#[derive(Clone, Copy)]
enum Job<'a> {
    One {
        output: &'a Path,
        ratio: Option<f64>,
        triangles: Option<usize>,
    },
    Chain {
        dir: &'a Path,
        ratios: &'a [f64],
    },
}

/// Runs `skinlod simplify`: one simplified .glb.
pub fn run_simplify(args: &SimplifyArgs) -> Result<()> {
    let job = Job::One {
        output: &args.output,
        ratio: args.ratio,
        triangles: args.triangles,
    };
    run(&args.input, &args.common, job)
}

/// Runs `skinlod lods`: one .glb per ratio, each level a further simplification of the last.
pub fn run_lods(args: &LodsArgs) -> Result<()> {
    let job = Job::Chain {
        dir: &args.output,
        ratios: &args.ratios,
    };
    run(&args.input, &args.common, job)
}

/// `simplify` and `lods`, one path: load, plan, simplify to every level, measure, write,
/// report.
fn run(input: &Path, common: &CommonArgs, job: Job) -> Result<()> {
    let start = Instant::now();
    if let Job::Chain { ratios: [], .. } = job {
        bail!("--ratios needs at least one ratio");
    }
    let mut warnings = Vec::new();
    let asset = load(input, common, &mut warnings)?;
    if let Job::One { output, .. } = job {
        asset.check_output(output)?;
    }
    let total = asset.triangle_count();
    if total == 0 {
        bail!("{}: no triangles to simplify", input.display());
    }
    let (ratios, paths) = match job {
        Job::One {
            output,
            ratio,
            triangles,
        } => (
            vec![skinlod_gltf::file_ratio(
                total,
                ratio,
                triangles,
                common.max_error,
            )],
            vec![output.to_path_buf()],
        ),
        Job::Chain { dir, ratios } => (
            ratios.to_vec(),
            skinlod_gltf::lod_paths(input, dir, ratios.len()),
        ),
    };
    let plan = AssetPlan::new(&asset, &common.lod_options()).map_err(plan_error)?;
    add_notes(common.quiet, &mut warnings, &plan.notes);
    if let Job::Chain { .. } = job {
        for p in &paths {
            asset.check_output(p)?;
        }
    }
    let targets: Vec<Target> = ratios.iter().map(|&r| Target::Ratio(r)).collect();

    let bar = progress::bar(common.quiet, "simplifying");
    let lods = plan
        .simplify(&targets, &mut |at| {
            bar.set_position((at * progress::SCALE as f64) as u64)
        })
        .map_err(plan_error)?;
    bar.suspend(|| add_notes(common.quiet, &mut warnings, &lods.notes));
    bar.set_message("measuring");
    let levels = plan.measure(&lods);
    bar.finish_and_clear();

    write(&asset, &lods, &paths, job, common.quiet, &mut warnings)?;
    let seconds = Some(start.elapsed().as_secs_f64());
    let (input, mut levels) = (input.display().to_string(), levels);
    match job {
        Job::One { output, .. } => {
            let level = levels.remove(0);
            let output = output.display().to_string();
            let record = SimplifyReport::new(input, output, &plan, level, warnings, seconds);
            print_simplify(&record, common.json)
        }
        Job::Chain { dir, .. } => {
            let dir = dir.display().to_string();
            let chain = (ratios.as_slice(), paths.as_slice());
            let record = LodsReport::new(input, dir, &plan, chain, levels, warnings, seconds);
            print_lods(&record, common.json)
        }
    }
}

/// Adds `notes` to `warnings`, printing them unless quiet.
fn add_notes(quiet: bool, warnings: &mut Vec<String>, notes: &[String]) {
    let from = warnings.len();
    warnings.extend(notes.iter().cloned());
    print_notes(quiet, warnings, from);
}

/// Writes level `i` to `paths[i]`: one file straight (`simplify`), or a chain all or
/// nothing: every level to a temporary file first, then all are renamed (a failure at any
/// level leaves the folder as it was).
fn write(
    asset: &Asset,
    lods: &AssetLods,
    paths: &[PathBuf],
    job: Job,
    quiet: bool,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let dir = match job {
        Job::One { output, .. } => {
            let report = skinlod_gltf::save(asset, &lods.level(0), output)?;
            add_notes(quiet, warnings, &report.warnings);
            return Ok(());
        }
        Job::Chain { dir, .. } => dir,
    };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut staged = crate::output::Staged::default();
    for (l, path) in paths.iter().enumerate() {
        let tmp = staged.temp_for(path)?;
        let report = skinlod_gltf::save(asset, &lods.level(l), &tmp).with_context(|| {
            format!(
                "cannot write level {} ({}); no level was written",
                l + 1,
                path.display()
            )
        })?;
        add_notes(quiet, warnings, &report.warnings);
    }
    staged.commit()?;
    Ok(())
}

fn print_simplify(record: &SimplifyReport, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(record)?);
        return Ok(());
    }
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
    Ok(())
}

fn print_lods(record: &LodsReport, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(record)?);
        return Ok(());
    }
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
    Ok(())
}
