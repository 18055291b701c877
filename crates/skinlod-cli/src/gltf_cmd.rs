//! `skinlod simplify` and `skinlod lods`: a skinned glTF in, simplified .glb files out.
//!
//! Every glTF mesh is one part ([`skinlod_gltf::Part`]). Skinned parts are simplified with the
//! chosen method against poses sampled from the file's animations; rigid parts (meshes without
//! a skin, e.g. hanging under a joint node) always with `Method::Static`, since no pose deforms
//! them. Parts that share a border ([`skinlod_gltf::welded_groups`]) are simplified together,
//! with one set of poses and one budget, so that the border stays closed. Errors are measured
//! per part (and per group, as the one surface it makes up) on the fit and on the held-out
//! poses, relative to that part's (group's) posed bounding-box diagonal.

use crate::progress;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use skinlod::metric::{MetricOptions, Reference, Summary};
use skinlod::{Method, SimplifyOptions, SkinnedMesh, Target};
use skinlod_gltf::{
    Asset, ClipSelector, JoinedParts, LoadOptions, NormalPolicy, Part, PoseOptions, SampledPoses,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How poses are taken from the file (shared by `simplify` and `lods`).
#[derive(clap::Args, Debug, Clone)]
pub struct PoseArgs {
    /// Frames sampled per animation clip (also the number of generated poses for a file
    /// without animation).
    #[arg(long, default_value_t = 30)]
    pub frames: usize,
    /// Number of fit (example) poses, the bind pose included; of the other frames, at most
    /// 32, picked evenly, are held out for the error report.
    #[arg(long = "fit-poses", default_value_t = 8)]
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
    #[arg(long, default_value_t = 4, value_parser = parse_influences)]
    pub max_influences: usize,
    /// Error model for skinned meshes: static, mohr or articulated.
    #[arg(long, default_value = "articulated", value_parser = parse_method)]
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
    #[arg(long, default_value_t = MetricOptions::default().samples)]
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

/// `{"rms": .., "max": ..}`, fractions of the posed original's bounding-box diagonal.
#[derive(Serialize, Clone, Copy, Debug)]
struct ErrorPair {
    rms: f64,
    max: f64,
}

impl ErrorPair {
    fn of(s: &Summary, poses: usize) -> Option<ErrorPair> {
        (poses > 0).then_some(ErrorPair {
            rms: s.rms,
            max: s.max,
        })
    }
}

/// One glTF primitive: its triangles of the original measured against its triangles in the
/// LOD (primitives never merge, so each is a LOD of itself).
#[derive(Serialize, Clone, Debug)]
struct PrimitiveRecord {
    /// Index of the primitive in its glTF mesh.
    primitive: usize,
    /// The glTF material index, if any.
    material: Option<usize>,
    triangles_in: usize,
    /// 0 when simplification removed the primitive's last triangles (it is then not written).
    triangles_out: usize,
    max_influences: usize,
    /// The crease angle (degrees) of normals rebuilt on export, or null when the input's
    /// normals are carried.
    rebuilt_normals: Option<f64>,
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
}

#[derive(Serialize, Clone, Debug)]
struct PartRecord {
    mesh: usize,
    name: String,
    kind: &'static str,
    method: &'static str,
    /// The other meshes simplified together with this one, because they share a border
    /// (empty for most meshes).
    simplified_with: Vec<usize>,
    /// One entry per glTF primitive of the mesh.
    primitives: Vec<PrimitiveRecord>,
    triangles_in: usize,
    triangles_out: usize,
    max_influences: usize,
    fit_poses: usize,
    heldout_poses: usize,
    synthetic_poses: bool,
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
}

/// Meshes simplified together (they share a border), measured as the one surface they make
/// up, as a mesh of several primitives is measured as a whole.
#[derive(Serialize, Clone, Debug)]
struct GroupRecord {
    meshes: Vec<usize>,
    triangles_in: usize,
    triangles_out: usize,
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
}

#[derive(Serialize, Debug)]
struct SimplifyRecord {
    input: String,
    output: String,
    triangles_in: usize,
    triangles_out: usize,
    max_influences: usize,
    method: &'static str,
    fit_poses: usize,
    heldout_poses: usize,
    /// Means over meshes weighted by input triangles (rms) and worst mesh (max), each group
    /// of meshes simplified together counting once, as one mesh (`groups`); rigid parts count
    /// with their bind-pose error in `heldout` too.
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
    seconds: f64,
    parts: Vec<PartRecord>,
    groups: Vec<GroupRecord>,
    warnings: Vec<String>,
}

#[derive(Serialize, Debug)]
struct LodRecord {
    ratio: f64,
    output: String,
    triangles_out: usize,
    max_influences: usize,
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
    parts: Vec<PartRecord>,
    groups: Vec<GroupRecord>,
}

#[derive(Serialize, Debug)]
struct LodsRecord {
    input: String,
    output_dir: String,
    triangles_in: usize,
    method: &'static str,
    max_influences: usize,
    fit_poses: usize,
    heldout_poses: usize,
    seconds: f64,
    lods: Vec<LodRecord>,
    warnings: Vec<String>,
}

/// Parts simplified together (most parts alone): the welded part, its poses and its
/// simplifier options.
struct Group {
    joined: JoinedParts,
    poses: SampledPoses,
    options: SimplifyOptions,
}

/// The parts in groups to simplify together ([`skinlod_gltf::welded_groups`]: meshes that
/// share a border).
struct Plan {
    groups: Vec<Group>,
    /// The group of each part.
    group_of: Vec<usize>,
}

impl Plan {
    /// The group of part `part`.
    fn group(&self, part: usize) -> &Group {
        &self.groups[self.group_of[part]]
    }
}

/// Groups the parts, samples every group's poses and sets its options; prints the notes
/// this gives (generated poses) unless quiet.
fn prepare(asset: &Asset, common: &CommonArgs, warnings: &mut Vec<String>) -> Result<Plan> {
    let n_warn = warnings.len();
    let pose_options = common.poses.options();
    let (method, max_error) = (common.method, common.max_error);
    let limit = if common.max_influences == 0 {
        skinlod_gltf::MAX_EXPORT_INFLUENCES
    } else {
        common.max_influences
    };
    let mut groups = Vec::new();
    let mut group_of = vec![0; asset.parts.len()];
    let groups_of_parts = if common.separate_meshes {
        (0..asset.parts.len()).map(|i| vec![i]).collect()
    } else {
        skinlod_gltf::welded_groups(asset)
    };
    for members in groups_of_parts {
        let joined = JoinedParts::new(asset, &members)?;
        let part = &joined.part;
        let poses = skinlod_gltf::sample_poses_of(asset, part, &pose_options)?;
        if !part.is_rigid() {
            for n in poses.notes.iter().filter(|n| n.contains("generated")) {
                warnings.push(format!("{}: {n}", group_label(asset, &members)));
            }
        }
        let options = SimplifyOptions {
            method: if part.is_rigid() {
                Method::Static
            } else {
                method
            },
            max_influences: limit,
            max_error,
            ..Default::default()
        };
        if members.len() > 1 {
            warnings.push(format!(
                "{} share a border: simplified together, with one budget, so that the border stays closed in every pose",
                group_label(asset, &members)
            ));
        }
        for &m in &members {
            group_of[m] = groups.len();
        }
        groups.push(Group {
            joined,
            poses,
            options,
        });
    }
    print_notes(common.quiet, warnings, n_warn);
    Ok(Plan { groups, group_of })
}

/// `mesh 3 'Hand'`, or for meshes simplified together `meshes 3 'Hand' and 4 'Palm'`.
fn group_label(asset: &Asset, members: &[usize]) -> String {
    let named: Vec<String> = members
        .iter()
        .map(|&m| format!("{} '{}'", asset.parts[m].mesh_index, asset.parts[m].name))
        .collect();
    match named.split_last() {
        Some((last, [])) => format!("mesh {last}"),
        Some((last, rest)) => format!("meshes {} and {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// A part's original, prepared once for measuring any number of its LODs: the whole mesh,
/// and for a mesh of several primitives each primitive's own triangles.
struct PartReference {
    whole: Reference,
    /// Per primitive (empty for a single-primitive mesh, which the whole one measures):
    /// its triangle count and its triangle group's Reference, `None` when the original group
    /// is empty.
    primitives: Vec<(usize, Option<Reference>)>,
}

impl PartReference {
    fn new(part: &Part, group: &Group, samples: usize) -> PartReference {
        let p = &group.poses.poses;
        let defaults = MetricOptions {
            samples,
            ..MetricOptions::default()
        };
        let total = part.mesh.triangle_count().max(1);
        let primitives = if part.primitives.len() > 1 {
            (0..part.primitives.len() as u32)
                .map(|g| {
                    let orig = part.mesh.group(g);
                    // Samples in proportion to the primitive's share of the mesh (at least
                    // 1,000), so that the primitives together cost about what the whole does.
                    let share = orig.triangle_count() as f64 / total as f64;
                    let options = MetricOptions {
                        samples: ((defaults.samples as f64 * share) as usize)
                            .max(1000.min(samples)),
                        ..defaults
                    };
                    let n = orig.triangle_count();
                    (n, (n > 0).then(|| Reference::new(&orig, p, &options)))
                })
                .collect()
        } else {
            Vec::new()
        };
        PartReference {
            whole: Reference::new(&part.mesh, p, &defaults),
            primitives,
        }
    }
}

fn part_record(
    asset: &Asset,
    part: &Part,
    group: &Group,
    out: &SkinnedMesh,
    reference: &PartReference,
) -> PartRecord {
    let p = &group.poses.poses;
    let errors = |r: &Reference, lod: &SkinnedMesh| {
        let e = r.evaluate(lod);
        (
            ErrorPair::of(&e.fit, p.fit.len()),
            ErrorPair::of(&e.heldout, p.heldout.len()),
        )
    };
    let (fit, heldout) = errors(&reference.whole, out);
    let several = part.primitives.len() > 1;
    let primitives = part
        .primitives
        .iter()
        .enumerate()
        .map(|(g, info)| {
            let record = |triangles_in: usize, lod: &SkinnedMesh, errors| {
                let (fit, heldout) = errors;
                PrimitiveRecord {
                    primitive: info.primitive,
                    material: asset.material_of(part.mesh_index, info.primitive),
                    triangles_in,
                    triangles_out: lod.triangle_count(),
                    max_influences: lod.max_influences(),
                    rebuilt_normals: info.rebuilt_normals,
                    fit,
                    heldout,
                }
            };
            if !several {
                return record(part.mesh.triangle_count(), out, (fit, heldout));
            }
            let lod = out.group(g as u32);
            let (triangles_in, primitive_reference) = &reference.primitives[g];
            let errors = match primitive_reference {
                Some(r) if lod.triangle_count() > 0 => errors(r, &lod),
                _ => (None, None),
            };
            record(*triangles_in, &lod, errors)
        })
        .collect();
    PartRecord {
        mesh: part.mesh_index,
        name: part.name.clone(),
        kind: if part.is_rigid() { "rigid" } else { "skinned" },
        method: group.options.method.name(),
        simplified_with: group
            .joined
            .members
            .iter()
            .map(|&m| asset.parts[m].mesh_index)
            .filter(|&m| m != part.mesh_index)
            .collect(),
        primitives,
        triangles_in: part.mesh.triangle_count(),
        triangles_out: out.triangle_count(),
        max_influences: out.max_influences(),
        fit_poses: p.fit.len(),
        heldout_poses: p.heldout.len(),
        synthetic_poses: group.poses.synthetic,
        fit,
        heldout,
    }
}

/// Simplifies every group of parts through `targets` in one pass per group, each part to its
/// own share of each target (rigid parts against the bind pose alone, with the static method
/// `prepare` chose), advancing `bar`, and notes the parts that stopped above their share.
fn simplify_parts(
    asset: &Asset,
    plan: &Plan,
    targets: &[Target],
    common: &CommonArgs,
    bar: &indicatif::ProgressBar,
    warnings: &mut Vec<String>,
) -> Result<Levels> {
    let n_short = warnings.len();
    let total = asset.triangle_count().max(1);
    let mut done = 0usize;
    let mut levels = Levels {
        parts: vec![Vec::new(); asset.parts.len()],
        groups: Vec::with_capacity(plan.groups.len()),
    };
    for Group {
        joined: group,
        poses,
        options,
    } in &plan.groups
    {
        let part = &group.part;
        let tris = part.mesh.triangle_count();
        let fit: &[skinlod::Pose] = if part.is_rigid() {
            &[]
        } else {
            &poses.poses.fit
        };
        let chain = skinlod::simplify_parts_chain(
            &part.mesh,
            fit,
            group.parts(),
            targets,
            options,
            &mut |f| {
                let at = (done as f64 + f * tris as f64) / total as f64;
                bar.set_position((at * progress::SCALE as f64) as u64);
            },
        )
        .with_context(|| format!("simplifying {}", group_label(asset, &group.members)))?;
        done += tris;
        for (lod, &t) in chain.iter().zip(targets) {
            note_short_stop(asset, &group.members, lod, t, common, warnings);
        }
        if let [alone] = group.members[..] {
            levels.parts[alone] = chain;
            levels.groups.push(Vec::new());
        } else {
            for lod in &chain {
                for (&m, share) in group.members.iter().zip(group.split(lod)) {
                    levels.parts[m].push(share);
                }
            }
            // The welded LOD is kept for measuring the group as one surface.
            levels.groups.push(chain);
        }
    }
    bar.suspend(|| print_notes(common.quiet, warnings, n_short));
    Ok(levels)
}

/// What [`simplify_parts`] made: `parts[part][level]`, and for each group of several parts
/// `groups[group][level]`, the welded LOD it split them from (empty for parts alone).
struct Levels {
    parts: Vec<Vec<SkinnedMesh>>,
    groups: Vec<Vec<SkinnedMesh>>,
}

/// Says so when a mesh, or a group of meshes simplified together, stopped well above its
/// share of the target: the file is then larger than asked, and the user should know which
/// mesh holds it up and why. (Within a group the meshes share one budget, so one may keep
/// more than its own share while another keeps less; only the group's total is a promise.
/// Where one of them is held up, the others stop where they would be no worse than simplified
/// alone: `skinlod::simplify_parts_chain`.)
fn note_short_stop(
    asset: &Asset,
    members: &[usize],
    out: &SkinnedMesh,
    target: Target,
    common: &CommonArgs,
    warnings: &mut Vec<String>,
) {
    let n: usize = members
        .iter()
        .map(|&m| asset.parts[m].mesh.triangle_count())
        .sum();
    let want: usize = members
        .iter()
        .map(|&m| target.triangles(asset.parts[m].mesh.triangle_count()))
        .sum();
    // A collapse removes one or two triangles, so stopping one or two above is on target.
    if common.max_error.is_some() || out.triangle_count() <= want + 2 {
        return;
    }
    let (together, or_worse) = if members.len() > 1 {
        (
            " (simplified together: they share a border)",
            ", or make one of them worse than it would be simplified on its own",
        )
    } else {
        ("", "")
    };
    warnings.push(format!(
        "{}{together}: stopped at {} triangles of {n} (asked for {want}): every collapse left would tear a border, a UV or normal seam or a material border, or fold a triangle over{or_worse}",
        group_label(asset, members),
        out.triangle_count()
    ));
}

/// A mesh, or a group of meshes simplified together, in the file-level means.
struct Unit {
    triangles_in: usize,
    rigid: bool,
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
}

/// The file-level means' units: every mesh alone, except that the meshes of a group count as
/// one, with the group's error.
fn units(parts: &[PartRecord], groups: &[GroupRecord]) -> Vec<Unit> {
    let grouped = |m: usize| groups.iter().any(|g| g.meshes.contains(&m));
    let alone = parts.iter().filter(|p| !grouped(p.mesh)).map(|p| Unit {
        triangles_in: p.triangles_in,
        rigid: p.kind == "rigid",
        fit: p.fit,
        heldout: p.heldout,
    });
    let together = groups.iter().map(|g| Unit {
        triangles_in: g.triangles_in,
        rigid: parts
            .iter()
            .any(|p| p.mesh == g.meshes[0] && p.kind == "rigid"),
        fit: g.fit,
        heldout: g.heldout,
    });
    alone.chain(together).collect()
}

/// A rigid part's relative error is the same in every pose (its poses are rigid motions), so
/// its bind-pose error stands in for the held-out error in file-level numbers.
fn heldout_or_rigid(u: &Unit) -> Option<ErrorPair> {
    if u.rigid {
        u.heldout.or(u.fit)
    } else {
        u.heldout
    }
}

/// Triangle-weighted mean RMS and worst maximum over the units that have the summary.
fn combine(units: &[Unit], pick: fn(&Unit) -> Option<ErrorPair>) -> Option<ErrorPair> {
    let (mut w, mut rms, mut max) = (0.0, 0.0, 0.0f64);
    for u in units {
        if let Some(e) = pick(u) {
            let t = u.triangles_in.max(1) as f64;
            w += t;
            rms += t * e.rms;
            max = max.max(e.max);
        }
    }
    (w > 0.0).then(|| ErrorPair { rms: rms / w, max })
}

/// A group's original, prepared once for measuring any number of its LODs as one surface.
struct GroupReference {
    /// Index into [`Plan::groups`].
    group: usize,
    reference: Reference,
}

impl GroupReference {
    /// One per group of several meshes.
    fn all(plan: &Plan, samples: usize) -> Vec<GroupReference> {
        let options = MetricOptions {
            samples,
            ..MetricOptions::default()
        };
        (0..plan.groups.len())
            .filter(|&g| plan.groups[g].joined.members.len() > 1)
            .map(|g| {
                let group = &plan.groups[g];
                GroupReference {
                    group: g,
                    reference: Reference::new(
                        &group.joined.part.mesh,
                        &group.poses.poses,
                        &options,
                    ),
                }
            })
            .collect()
    }

    /// The group's welded LOD at `level`, measured as one surface.
    fn record(&self, asset: &Asset, plan: &Plan, levels: &Levels, level: usize) -> GroupRecord {
        let group = &plan.groups[self.group];
        let lod = &levels.groups[self.group][level];
        let e = self.reference.evaluate(lod);
        let poses = &group.poses.poses;
        GroupRecord {
            meshes: group
                .joined
                .members
                .iter()
                .map(|&m| asset.parts[m].mesh_index)
                .collect(),
            triangles_in: group.joined.part.mesh.triangle_count(),
            triangles_out: lod.triangle_count(),
            fit: ErrorPair::of(&e.fit, poses.fit.len()),
            heldout: ErrorPair::of(&e.heldout, poses.heldout.len()),
        }
    }
}

fn fmt_err(e: Option<ErrorPair>) -> String {
    match e {
        Some(e) => format!("{:.3e} / {:.3e}", e.rms, e.max),
        None => "-".into(),
    }
}

fn print_table(parts: &[PartRecord]) {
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
    check_one_skin_per_mesh(path, &asset)?;
    warnings.extend(asset.warnings.iter().cloned());
    if !quiet {
        for w in &asset.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(asset)
}

/// Fails when a mesh is drawn by two nodes whose skins differ (other joints, or other
/// inverse bind matrices): the mesh is one part, simplified once, against the poses of the
/// first node's skin and with weights optimised for that skeleton, so the other node would
/// draw a LOD made for a skeleton it does not have. (Two skins with the same joints and the
/// same inverse-bind-matrix accessor are the same skin.)
fn check_one_skin_per_mesh(path: &Path, asset: &Asset) -> Result<()> {
    let root = asset.document();
    let node_label = |i: usize| match &root.nodes[i].name {
        Some(n) => format!("node {i} '{n}'"),
        None => format!("node {i}"),
    };
    let same_skin = |a: usize, b: usize| {
        let (sa, sb) = (root.skins.get(a), root.skins.get(b));
        a == b
            || sa.zip(sb).is_some_and(|(x, y)| {
                x.joints == y.joints && x.inverse_bind_matrices == y.inverse_bind_matrices
            })
    };
    for part in &asset.parts {
        let m = part.mesh_index;
        let mut first: Option<(usize, usize)> = None;
        for (i, node) in root.nodes.iter().enumerate() {
            let (Some(mesh), Some(skin)) = (node.mesh, node.skin) else {
                continue;
            };
            if mesh.value() != m {
                continue;
            }
            let skin = skin.value();
            match first {
                None => first = Some((i, skin)),
                Some((n0, s0)) if !same_skin(s0, skin) => bail!(
                    "{}: mesh {m} '{}' is drawn by {} with skin {s0} and by {} with skin {skin}, which binds other joints or other inverse bind matrices: a mesh is simplified once, for one skeleton, so it cannot be a LOD for both; give each of these nodes its own copy of the mesh",
                    path.display(),
                    part.name,
                    node_label(n0),
                    node_label(i)
                ),
                Some(_) => {}
            }
        }
    }
    Ok(())
}

fn print_notes(quiet: bool, warnings: &[String], from: usize) {
    if !quiet {
        for w in &warnings[from..] {
            eprintln!("note: {w}");
        }
    }
}

/// Runs `skinlod simplify`: one simplified .glb.
pub fn run_simplify(args: &SimplifyArgs) -> Result<()> {
    let start = Instant::now();
    let mut warnings = Vec::new();
    let asset = load(&args.input, &args.common, &mut warnings)?;
    asset.check_output(&args.output)?;
    let total = asset.triangle_count();
    if total == 0 {
        bail!("{}: no triangles to simplify", args.input.display());
    }
    let ratio = match (args.ratio, args.triangles) {
        (Some(r), _) => r,
        (None, Some(n)) => (n as f64 / total as f64).min(1.0),
        (None, None) if args.common.max_error.is_some() => 0.0,
        (None, None) => 0.5,
    };
    let plan = prepare(&asset, &args.common, &mut warnings)?;

    let bar = progress::bar(args.common.quiet, "simplifying");
    let levels = simplify_parts(
        &asset,
        &plan,
        &[Target::Ratio(ratio)],
        &args.common,
        &bar,
        &mut warnings,
    )?;
    let outputs: Vec<&SkinnedMesh> = levels.parts.iter().map(|l| &l[0]).collect();
    bar.set_message("measuring");
    let mut parts = Vec::with_capacity(outputs.len());
    for (i, (part, out)) in asset.parts.iter().zip(&outputs).enumerate() {
        let group = plan.group(i);
        let reference = PartReference::new(part, group, args.common.samples);
        parts.push(part_record(&asset, part, group, out, &reference));
    }
    let groups: Vec<GroupRecord> = GroupReference::all(&plan, args.common.samples)
        .iter()
        .map(|g| g.record(&asset, &plan, &levels, 0))
        .collect();
    let units = units(&parts, &groups);
    bar.finish_and_clear();

    let replacements: Vec<(usize, &SkinnedMesh)> = outputs.iter().copied().enumerate().collect();
    let report = skinlod_gltf::save(&asset, &replacements, &args.output)?;
    warnings.extend(report.warnings.iter().cloned());
    print_notes(
        args.common.quiet,
        &warnings,
        warnings.len() - report.warnings.len(),
    );

    let record = SimplifyRecord {
        input: args.input.display().to_string(),
        output: args.output.display().to_string(),
        triangles_in: total,
        triangles_out: outputs.iter().map(|m| m.triangle_count()).sum(),
        max_influences: outputs
            .iter()
            .map(|m| m.max_influences())
            .max()
            .unwrap_or(0),
        method: args.common.method.name(),
        fit_poses: parts.iter().map(|p| p.fit_poses).max().unwrap_or(0),
        heldout_poses: parts.iter().map(|p| p.heldout_poses).max().unwrap_or(0),
        fit: combine(&units, |u| u.fit),
        heldout: combine(&units, heldout_or_rigid),
        seconds: start.elapsed().as_secs_f64(),
        parts,
        groups,
        warnings,
    };
    if args.common.json {
        println!("{}", serde_json::to_string_pretty(&record)?);
    } else {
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
            record.seconds
        );
    }
    Ok(())
}

/// Runs `skinlod lods`: one .glb per ratio, each level a further simplification of the last.
pub fn run_lods(args: &LodsArgs) -> Result<()> {
    let start = Instant::now();
    if args.ratios.is_empty() {
        bail!("--ratios needs at least one ratio");
    }
    let mut warnings = Vec::new();
    let asset = load(&args.input, &args.common, &mut warnings)?;
    let total = asset.triangle_count();
    if total == 0 {
        bail!("{}: no triangles to simplify", args.input.display());
    }
    let plan = prepare(&asset, &args.common, &mut warnings)?;
    let stem = args
        .input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    let paths: Vec<PathBuf> = (1..=args.ratios.len())
        .map(|i| args.output.join(format!("{stem}_lod{i}.glb")))
        .collect();
    for p in &paths {
        asset.check_output(p)?;
    }
    let targets: Vec<Target> = args.ratios.iter().map(|&r| Target::Ratio(r)).collect();

    let bar = progress::bar(args.common.quiet, "simplifying");
    let levels = simplify_parts(&asset, &plan, &targets, &args.common, &bar, &mut warnings)?;
    bar.set_message("measuring");
    let references: Vec<PartReference> = asset
        .parts
        .iter()
        .enumerate()
        .map(|(i, part)| PartReference::new(part, plan.group(i), args.common.samples))
        .collect();
    let group_references = GroupReference::all(&plan, args.common.samples);
    let mut lods = Vec::with_capacity(targets.len());
    for (l, path) in paths.iter().enumerate() {
        let mut parts = Vec::with_capacity(asset.parts.len());
        for (p, part) in asset.parts.iter().enumerate() {
            parts.push(part_record(
                &asset,
                part,
                plan.group(p),
                &levels.parts[p][l],
                &references[p],
            ));
        }
        let groups: Vec<GroupRecord> = group_references
            .iter()
            .map(|g| g.record(&asset, &plan, &levels, l))
            .collect();
        let units = units(&parts, &groups);
        lods.push(LodRecord {
            ratio: args.ratios[l],
            output: path.display().to_string(),
            triangles_out: parts.iter().map(|p| p.triangles_out).sum(),
            max_influences: parts.iter().map(|p| p.max_influences).max().unwrap_or(0),
            fit: combine(&units, |u| u.fit),
            heldout: combine(&units, heldout_or_rigid),
            parts,
            groups,
        });
    }
    bar.finish_and_clear();

    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    // The chain is written all or nothing: every level to a temporary file first, then all
    // are renamed (a failure at any level leaves the folder as it was).
    let mut staged = crate::output::Staged::default();
    for (l, path) in paths.iter().enumerate() {
        let replacements: Vec<(usize, &SkinnedMesh)> = levels
            .parts
            .iter()
            .enumerate()
            .map(|(p, chain)| (p, &chain[l]))
            .collect();
        let tmp = staged.temp_for(path)?;
        let report = skinlod_gltf::save(&asset, &replacements, &tmp).with_context(|| {
            format!(
                "cannot write level {} ({}); no level was written",
                l + 1,
                path.display()
            )
        })?;
        let from = warnings.len();
        warnings.extend(report.warnings.iter().cloned());
        print_notes(args.common.quiet, &warnings, from);
    }
    staged.commit()?;

    let fit_poses = lods
        .first()
        .map(|l| l.parts.iter().map(|p| p.fit_poses).max().unwrap_or(0))
        .unwrap_or(0);
    let heldout_poses = lods
        .first()
        .map(|l| l.parts.iter().map(|p| p.heldout_poses).max().unwrap_or(0))
        .unwrap_or(0);
    let record = LodsRecord {
        input: args.input.display().to_string(),
        output_dir: args.output.display().to_string(),
        triangles_in: total,
        method: args.common.method.name(),
        // As in every other record: the most influences any output vertex has (the flag's
        // 0 means "as many as glTF allows" and says nothing about the files written).
        max_influences: lods.iter().map(|l| l.max_influences).max().unwrap_or(0),
        fit_poses,
        heldout_poses,
        seconds: start.elapsed().as_secs_f64(),
        lods,
        warnings,
    };
    if args.common.json {
        println!("{}", serde_json::to_string_pretty(&record)?);
    } else {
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
        println!("{:.1} s", record.seconds);
    }
    Ok(())
}
