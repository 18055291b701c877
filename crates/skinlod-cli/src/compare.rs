//! `skinlod compare ORIG SIMP`: how far a simplified glTF is from its original, in motion.
//!
//! The two files may come from any tool and have any structure (meshes merged or split,
//! primitives regrouped, other vertex counts and weights), so they are compared as whole
//! scenes in world space: at every frame both files are posed with their **own** skins and
//! animations ([`skinlod_gltf::ScenePoser`]) and the two-sided surface distance
//! ([`skinlod::metric::two_sided`]) between the two triangle soups is divided by the bounding-box
//! diagonal of the posed original.
//!
//! Frames are taken from the original's clips exactly as `skinlod simplify` takes them: the
//! same sample times and the same fit / held-out split ([`skinlod_gltf::sample_poses`] of the
//! largest skinned mesh, with the same `--frames`, `--fit-poses`, `--clips` and
//! `--all-frames`), plus the rest pose. The simplified file is posed with its clip of the same
//! name (else the same index) at the same time.
//!
//! How the numbers relate to `simplify`'s report: for a file with one skinned mesh the held-out
//! numbers are the same measurement on the same frames (up to the .glb round trip), since
//! relative distances do not change under the similarity by which simplify's bind-space poses
//! differ from the world-space ones. For several meshes they differ on purpose: simplify
//! scores each mesh against its own diagonal, this command the whole scene against the
//! scene's. Simplify's fit set starts with the bind pose; here the rest pose is its own frame
//! (set `rest`), counted in the overall summary only. A non-finite distance (an empty SIMP
//! gives infinity, broken transforms NaN) is `null` in JSON.
//!
//! Morph targets are not applied: both scenes are posed from their base shapes (morph
//! weight 0 everywhere; the meshes' default `weights` and the clips' `weights` channels are
//! ignored), so a LOD whose morph targets are wrong or missing scores as well as one whose
//! morph targets are right. When either file has morph targets a note says so (in `notes`
//! of the JSON too); for files without morph targets the output is unchanged.

use crate::progress;
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use skinlod::metric::texcoord::{texcoord_error, TexcoordError, TexturedSurface, MOVED_THRESHOLD};
use skinlod::metric::{
    edge_strain, two_sided_by_region, DistanceStats, MetricOptions, RegionStats, Summary, Surface,
};
use skinlod_gltf::{Asset, AttributeKind, ClipSelector, PoseOptions, PoseSource, ScenePoser};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The most keyframes `--frames all` measures: each is a full posing and surface distance
/// of both files, and a small file can hold a clip of ten million keys.
const MAX_ALL_FRAMES: usize = 20_000;

/// What `compare --help` says about morph targets, after the options.
const MORPH_HELP: &str = "Morph targets are not measured: both files are posed from their base shapes (morph weight 0; \
default mesh weights and the clips' weights channels are ignored), so wrong or missing morph targets in SIMP do not \
change the distances. A note says so when either file has morph targets.";

/// A triangle of ORIG one of whose edges stretches or shrinks by more than this share of its
/// rest length in some compared frame counts as deforming (around a joint); the others move
/// rigidly. Two per cent separates the bending skin around joints from the parts one bone
/// carries whole (whose edges keep their lengths to rounding) and from the slight stretch of
/// smoothly weighted areas far from a joint (see docs/analysis.md for the shares it gives).
const DEFORMING_STRAIN: f64 = 0.02;

/// Frames sampled per clip when `--frames all` is given (for the fit frames), as `simplify`.
fn default_frames() -> usize {
    skinlod_gltf::PoseOptions::default().frames_per_clip
}

/// `--frames`: a number of frames per clip, or every keyframe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frames {
    /// Frames sampled uniformly per clip, both ends included (as `simplify --frames`).
    PerClip(usize),
    /// Every keyframe of every selected clip.
    All,
}

/// As `--frames` takes it (clap shows the default with this).
impl std::fmt::Display for Frames {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Frames::PerClip(n) => write!(f, "{n}"),
            Frames::All => f.write_str("all"),
        }
    }
}

fn parse_frames(s: &str) -> Result<Frames, String> {
    if s.eq_ignore_ascii_case("all") {
        return Ok(Frames::All);
    }
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(Frames::PerClip(n)),
        _ => Err(format!(
            "'{s}' is neither a number of frames per clip (at least 1) nor 'all'"
        )),
    }
}

/// Options of `skinlod compare`.
#[derive(clap::Args, Debug)]
#[command(after_help = MORPH_HELP)]
pub struct CompareArgs {
    /// The original .glb or .gltf: its animation frames are the ones compared (node
    /// animation only: morph targets are not applied, see below).
    #[arg(value_name = "ORIG")]
    pub original: PathBuf,
    /// The simplified version, made by any tool; posed with its own skins and clips.
    #[arg(value_name = "SIMP")]
    pub simplified: PathBuf,
    /// Frames sampled per clip, split into fit and held-out frames exactly as
    /// `simplify --frames N` does; or `all`: simplify's fit frames (at 30 per clip) plus every
    /// keyframe of every clip as held-out frames.
    #[arg(long, default_value_t = Frames::PerClip(default_frames()), value_parser = parse_frames)]
    pub frames: Frames,
    /// Fit poses, the bind pose included, as `simplify --fit-poses` (to reproduce its split).
    #[arg(long = "fit-poses", default_value_t = skinlod_gltf::PoseOptions::default().fit_count)]
    pub fit_poses: usize,
    /// Clips to use, by name or index, comma-separated (default: all of ORIG's).
    #[arg(long, value_delimiter = ',')]
    pub clips: Option<Vec<String>>,
    /// Treat every sampled frame as a fit frame, as `simplify --all-frames` (none held out).
    #[arg(long)]
    pub all_frames: bool,
    /// Area-weighted samples per surface and frame (the vertices are sampled too).
    #[arg(long, default_value_t = MetricOptions::default().samples)]
    pub samples: usize,
    /// Print the result as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// No progress bar, warnings or notes.
    #[arg(long, short)]
    pub quiet: bool,
    /// Read external buffers and images outside each file's folder too (refused by default).
    #[arg(long)]
    pub allow_outside_paths: bool,
}

/// Which part of the evaluation a frame belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
enum Set {
    /// The rest pose (every node at its own transform, no clip).
    Rest,
    /// A frame `simplify` fitted to.
    Fit,
    /// A frame `simplify` never saw.
    Heldout,
}

impl Set {
    fn name(self) -> &'static str {
        match self {
            Set::Rest => "rest",
            Set::Fit => "fit",
            Set::Heldout => "heldout",
        }
    }
}

/// One frame to compare: ORIG's clip `clip` (`None` = rest pose) at `time`.
#[derive(Clone, Debug)]
struct FrameSpec {
    set: Set,
    clip: Option<usize>,
    time: f64,
}

/// Summary of a set of frames, fractions of the posed original's bounding-box diagonal.
#[derive(Serialize, Clone, Debug)]
struct SetSummary {
    frames: usize,
    /// Mean over frames of the per-frame RMS distance.
    mean_rms: f64,
    /// Largest per-frame RMS distance.
    worst_rms: f64,
    /// Largest distance of any sample in any frame.
    worst_max: f64,
}

impl SetSummary {
    fn of(stats: Vec<DistanceStats>) -> Option<SetSummary> {
        let frames = stats.len();
        (frames > 0).then(|| {
            let s = Summary::from_poses(stats);
            SetSummary {
                frames,
                mean_rms: s.rms,
                worst_rms: s.worst_rms,
                worst_max: s.max,
            }
        })
    }
}

#[derive(Serialize, Clone, Debug)]
struct FrameRecord {
    /// `rest`, or `'Clip' t=1.250s`.
    label: String,
    set: Set,
    /// ORIG's clip name (`None` for the rest frame).
    clip: Option<String>,
    /// Seconds in the clip's time line (`None` for the rest frame).
    time: Option<f64>,
    rms: f64,
    max: f64,
    /// Bounding-box diagonal of the posed original, in ORIG's world units.
    diagonal: f64,
    /// The frame's distance split into where ORIG deforms and where it moves rigidly
    /// (`null` when the split is not measured: see [`RegionSummary`]).
    regions: Option<FrameRegions>,
}

/// One frame's distance where ORIG deforms and where it moves rigidly
/// ([`skinlod::metric::two_sided_by_region`]).
#[derive(Serialize, Clone, Copy, Debug)]
struct FrameRegions {
    deforming: RegionStats,
    rigid: RegionStats,
}

/// Where the error sits: the distance over the held-out frames (every frame when there are
/// none) split into ORIG's triangles that deform in some compared frame (an edge stretches
/// or shrinks by more than `strain`: the skin around joints) and those that move rigidly.
/// A pose-aware simplifier gains at the first; at the second every method measures a
/// rest-pose error.
#[derive(Serialize, Clone, Debug)]
struct RegionSummary {
    /// The edge strain above which a triangle counts as deforming.
    strain: f64,
    /// `heldout`, or `all` for a file without held-out frames.
    over: &'static str,
    deforming: RegionFigures,
    rigid: RegionFigures,
}

/// One region's figures over a set of frames.
#[derive(Serialize, Clone, Copy, Debug)]
struct RegionFigures {
    /// Its share of ORIG's area (mean over the frames).
    area: f64,
    /// Mean over the frames of its own RMS distance.
    mean_rms: f64,
    /// Its share of the squared error: its parts of the frames' mean squares over their sum.
    error_share: f64,
}

impl RegionSummary {
    /// The summary of `frames`' split (held-out ones if any); `None` without a split.
    fn of(frames: &[FrameRecord]) -> Option<RegionSummary> {
        let heldout = frames.iter().any(|f| f.set == Set::Heldout);
        let chosen: Vec<(FrameRegions, f64)> = frames
            .iter()
            .filter(|f| !heldout || f.set == Set::Heldout)
            .map(|f| f.regions.map(|r| (r, f.rms)))
            .collect::<Option<_>>()?;
        if chosen.is_empty() {
            return None;
        }
        let n = chosen.len() as f64;
        let total: f64 = chosen.iter().map(|(_, rms)| rms * rms).sum();
        let figures = |pick: fn(&FrameRegions) -> RegionStats| {
            let stats: Vec<RegionStats> = chosen.iter().map(|(r, _)| pick(r)).collect();
            let part: f64 = stats.iter().map(|s| s.mean_square).sum();
            RegionFigures {
                area: stats.iter().map(|s| s.area).sum::<f64>() / n,
                mean_rms: stats.iter().map(|s| s.rms).sum::<f64>() / n,
                error_share: if total > 0.0 { part / total } else { 0.0 },
            }
        };
        Some(RegionSummary {
            strain: DEFORMING_STRAIN,
            over: if heldout { "heldout" } else { "all" },
            deforming: figures(|r| r.deforming),
            rigid: figures(|r| r.rigid),
        })
    }
}

#[derive(Serialize, Clone, Debug)]
struct ClipMatch {
    original_index: usize,
    original: String,
    simplified_index: usize,
    simplified: String,
    /// `name` or `index`.
    matched_by: &'static str,
}

#[derive(Serialize, Debug)]
struct CompareRecord {
    original: String,
    simplified: String,
    /// Number of frames compared (rest frame included).
    frames: usize,
    /// Over every frame: mean of the per-frame RMS, worst RMS, worst maximum.
    mean_rms: f64,
    worst_rms: f64,
    worst_max: f64,
    fit: Option<SetSummary>,
    heldout: Option<SetSummary>,
    /// Where the error sits: deforming against rigid parts of ORIG (`null` when ORIG's
    /// triangles differ between frames, which posing never gives).
    regions: Option<RegionSummary>,
    /// `[original, simplified]`, triangles drawn by the scene.
    triangles: [usize; 2],
    /// `[original, simplified]`, largest count of nonzero skin weights on a vertex.
    max_influences: [usize; 2],
    /// `split` (simplify's fit / held-out frames), `all` (fit frames + every keyframe) or
    /// `rest` (ORIG has no animation).
    frame_selection: &'static str,
    frames_per_clip: Option<usize>,
    samples: usize,
    /// How far SIMP moved the texture, in the rest pose (`null` when ORIG has no textured
    /// triangles): see [`texture_error`].
    texture: Option<TexcoordError>,
    clips: Vec<ClipMatch>,
    notes: Vec<String>,
    seconds: f64,
    per_frame: Vec<FrameRecord>,
}

fn load(path: &Path, what: &str, quiet: bool, allow_outside_paths: bool) -> Result<Asset> {
    if !path.exists() {
        bail!("{what} {}: no such file", path.display());
    }
    let options = skinlod_gltf::LoadOptions {
        allow_outside_paths,
        ..Default::default()
    };
    let asset =
        skinlod_gltf::load_with(path, &options).with_context(|| format!("cannot load {what}"))?;
    if !quiet {
        for w in &asset.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(asset)
}

/// Number of primitives of the asset that have morph targets.
fn morph_primitives(asset: &Asset) -> usize {
    asset
        .parts
        .iter()
        .map(|part| {
            part.primitives
                .iter()
                .filter(|p| {
                    part.layout
                        .columns
                        .iter()
                        .zip(&p.present)
                        .any(|(c, &present)| {
                            present
                                && matches!(
                                    c.kind,
                                    AttributeKind::MorphPosition(_)
                                        | AttributeKind::MorphNormal(_)
                                        | AttributeKind::MorphTangent(_)
                                )
                        })
                })
                .count()
        })
        .sum()
}

/// The skinned part with the most triangles (the first of equals): its fit / held-out split
/// is the one used for the whole scene.
fn main_skinned_part(asset: &Asset) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, p) in asset.parts.iter().enumerate() {
        if !p.is_rigid()
            && best.is_none_or(|b| p.mesh.triangle_count() > asset.parts[b].mesh.triangle_count())
        {
            best = Some(i);
        }
    }
    best
}

fn same_frame(a: &FrameSpec, clip: usize, time: f64) -> bool {
    a.clip == Some(clip) && (a.time - time).abs() <= 1e-9 * time.abs().max(1.0)
}

/// The frames to compare, rest frame first, and which selection made them.
fn select_frames(
    orig: &Asset,
    poser: &ScenePoser,
    args: &CompareArgs,
    notes: &mut Vec<String>,
) -> Result<(Vec<FrameSpec>, &'static str)> {
    let mut frames = vec![FrameSpec {
        set: Set::Rest,
        clip: None,
        time: 0.0,
    }];
    let selectors: Option<Vec<ClipSelector>> = args
        .clips
        .as_ref()
        .map(|c| c.iter().map(|s| ClipSelector::Name(s.clone())).collect());
    let clips = skinlod_gltf::select_clips(orig, selectors.as_deref())?;
    if clips.is_empty() {
        notes.push(if poser.clip_count() == 0 {
            "ORIG has no animations: compared in the rest pose only".to_string()
        } else {
            "no clip selected: compared in the rest pose only".to_string()
        });
        return Ok((frames, "rest"));
    }
    let per_clip = match args.frames {
        Frames::PerClip(n) => n,
        Frames::All => default_frames(),
    };
    let split = matches!(args.frames, Frames::PerClip(_));
    match main_skinned_part(orig) {
        Some(p) => {
            let options = PoseOptions {
                frames_per_clip: per_clip,
                clips: selectors,
                fit_count: args.fit_poses,
                all_frames_fit: args.all_frames,
                ..PoseOptions::default()
            };
            let sampled = skinlod_gltf::sample_poses(orig, p, &options)?;
            let part = &orig.parts[p];
            if orig.parts.iter().filter(|q| !q.is_rigid()).count() > 1 {
                notes.push(format!(
                    "frames follow the fit / held-out split of mesh {} '{}', the largest skinned mesh (simplify splits every mesh's frames separately)",
                    part.mesh_index, part.name
                ));
            }
            let mut generated = 0usize;
            let mut push = |s: &PoseSource, set: Set, frames: &mut Vec<FrameSpec>| match *s {
                PoseSource::Frame { clip, time } => frames.push(FrameSpec {
                    set,
                    clip: Some(clip),
                    time,
                }),
                PoseSource::Generated(_) => generated += 1,
                // The bind pose of simplify's fit set is the rest frame here.
                PoseSource::Bind => {}
            };
            for s in &sampled.fit_sources {
                push(s, Set::Fit, &mut frames);
            }
            // Farthest-point order is no help to a reader: list fit frames in clip order.
            let rank = |f: &FrameSpec| f.clip.and_then(|c| clips.iter().position(|&x| x == c));
            frames[1..].sort_by(|a, b| rank(a).cmp(&rank(b)).then(a.time.total_cmp(&b.time)));
            if split {
                for s in &sampled.heldout_sources {
                    push(s, Set::Heldout, &mut frames);
                }
            }
            if generated > 0 {
                notes.push(format!(
                    "simplify would add {generated} poses generated from the skeleton (the clips give too few distinct poses); they are not animation frames and are not compared"
                ));
            }
            // The first note is about simplify's bind-space normalisation, which does not
            // apply here.
            for n in sampled.notes.iter().skip(1) {
                if !n.contains("generated") {
                    notes.push(format!("frame selection: {n}"));
                }
            }
        }
        None => {
            notes.push(
                "ORIG has no skinned mesh, so simplify fits no poses: every sampled frame is held out"
                    .into(),
            );
            if split {
                for &c in &clips {
                    for time in poser.sample_times(c, per_clip)? {
                        frames.push(FrameSpec {
                            set: Set::Heldout,
                            clip: Some(c),
                            time,
                        });
                    }
                }
            }
        }
    }
    if !split {
        let keys: Vec<Vec<f64>> = clips
            .iter()
            .map(|&c| poser.keyframe_times(c))
            .collect::<Result<_, _>>()?;
        let total: usize = keys.iter().map(Vec::len).sum();
        if total > MAX_ALL_FRAMES {
            bail!(
                "ORIG's clips have {total} keyframes: `--frames all` would pose and measure both files at every one of them, more than the {MAX_ALL_FRAMES} a comparison takes; give `--frames N` (frames sampled evenly per clip) instead"
            );
        }
        // The keyframes of a clip are distinct, so each is checked against the fit
        // frames only (checking the list as it grows made this quadratic in the keys).
        let fit = frames.len();
        for (&c, times) in clips.iter().zip(keys) {
            for time in times {
                if !frames[..fit].iter().any(|f| same_frame(f, c, time)) {
                    frames.push(FrameSpec {
                        set: Set::Heldout,
                        clip: Some(c),
                        time,
                    });
                }
            }
        }
    }
    Ok((frames, if split { "split" } else { "all" }))
}

/// SIMP's clip for ORIG's clip `c`: the one with the same name, else the one at the same
/// index (with a note), else an error.
fn match_clip(
    orig: &Asset,
    c: usize,
    simp: &Asset,
    simp_path: &Path,
    notes: &mut Vec<String>,
) -> Result<ClipMatch> {
    let orig_names = orig.clip_names();
    let simp_names = simp.clip_names();
    let own_name = orig.document().animations[c].name.as_deref();
    let by_name = own_name.and_then(|n| {
        simp.document()
            .animations
            .iter()
            .position(|a| a.name.as_deref() == Some(n))
    });
    let (index, by) = match by_name {
        Some(i) => (i, "name"),
        None if c < simp_names.len() => {
            if let Some(n) = own_name {
                notes.push(format!(
                    "ORIG's clip {c} '{n}' is matched by index with SIMP's clip {c} '{}' (no clip of SIMP has its name)",
                    simp_names[c]
                ));
            }
            (c, "index")
        }
        None => bail!(
            "{} has no clip matching ORIG's clip {c} '{}' (by name or by index); it has {}",
            simp_path.display(),
            orig_names[c],
            if simp_names.is_empty() {
                "no animations".to_string()
            } else {
                format!("[{}]", simp_names.join(", "))
            }
        ),
    };
    Ok(ClipMatch {
        original_index: c,
        original: orig_names[c].clone(),
        simplified_index: index,
        simplified: simp_names[index].clone(),
        matched_by: by,
    })
}

fn fmt_set(name: &str, s: &Option<SetSummary>) -> String {
    match s {
        Some(s) => format!(
            "{name:<9}{:>5} frames: mean rms {:.3e}, worst rms {:.3e}, worst max {:.3e}",
            s.frames, s.mean_rms, s.worst_rms, s.worst_max
        ),
        None => format!("{name:<9}    0 frames"),
    }
}

/// Says so when either file has morph targets, which the metric does not apply.
fn note_morph_targets(orig: &Asset, simp: &Asset, notes: &mut Vec<String>) {
    for (what, asset) in [("ORIG", orig), ("SIMP", simp)] {
        let n = morph_primitives(asset);
        if n > 0 {
            notes.push(format!(
                "{what} has morph targets on {n} primitive(s); they are not applied (every frame is measured on the base shapes, morph weight 0), so their accuracy is not measured"
            ));
        }
    }
}

/// The region of each of ORIG's triangles for [`two_sided_by_region`]: 0 where one of its
/// edges stretches or shrinks by more than [`DEFORMING_STRAIN`] from the rest pose in some
/// of `frames`, else 1 (rigid). `None` when ORIG's triangles are not the same in every
/// frame (posing keeps them; the split is then left out rather than guessed).
///
/// Every frame is posed here and again when it is measured: keeping each frame's posed
/// positions instead would hold them all at once, and posing costs little beside the
/// frame's distance queries.
fn deforming_regions(orig: &ScenePoser, frames: &[FrameSpec]) -> Result<Option<Vec<u32>>> {
    let rest = orig.pose(None, 0.0)?;
    let strains: Vec<Option<Vec<f64>>> = frames
        .par_iter()
        .map(|f| {
            let o = orig.pose(f.clip, f.time)?;
            Ok((o.triangles == rest.triangles)
                .then(|| edge_strain(&rest.positions, &o.positions, &o.triangles)))
        })
        .collect::<Result<_>>()?;
    let mut most = vec![0.0f64; rest.triangles.len()];
    for s in strains {
        let Some(s) = s else { return Ok(None) };
        for (m, x) in most.iter_mut().zip(s) {
            // NaN (broken transforms) counts as deforming: it is not rigid.
            *m = if x.is_nan() { f64::INFINITY } else { m.max(x) };
        }
    }
    Ok(Some(
        most.iter()
            .map(|&m| u32::from(m <= DEFORMING_STRAIN))
            .collect(),
    ))
}

/// One record per compared frame, labelled by clip name and time (`names`: ORIG's clips).
fn frame_records(
    frames: &[FrameSpec],
    results: Vec<Result<(DistanceStats, f64, Option<FrameRegions>)>>,
    names: &[String],
) -> Result<Vec<FrameRecord>> {
    let mut per_frame = Vec::with_capacity(frames.len());
    for (f, r) in frames.iter().zip(results) {
        let (stats, diagonal, regions) = r?;
        let (label, clip, time) = match f.clip {
            Some(c) => (
                format!("'{}' t={:.3}s", names[c], f.time),
                Some(names[c].clone()),
                Some(f.time),
            ),
            None => ("rest".to_string(), None, None),
        };
        per_frame.push(FrameRecord {
            label,
            set: f.set,
            clip,
            time,
            rms: stats.rms,
            max: stats.max,
            diagonal,
            regions,
        });
    }
    Ok(per_frame)
}

/// The texture-coordinate error of SIMP against ORIG in the rest pose
/// ([`skinlod::metric::texcoord`]): ORIG's surface sampled as for the distances, each
/// sample's texture coordinate against SIMP's at the closest point of SIMP's triangles of
/// the material of the same name, each file's coordinates through its own
/// `KHR_texture_transform` (gltfpack dequantises UVs with it). `None` when ORIG has no
/// textured triangles.
fn texture_error(
    orig: &ScenePoser,
    simp: &ScenePoser,
    metric: &MetricOptions,
    notes: &mut Vec<String>,
) -> Result<Option<TexcoordError>> {
    let mut keys = Vec::new();
    let a = orig.rest_textured(&mut keys)?;
    let b = simp.rest_textured(&mut keys)?;
    if a.triangles.is_empty() {
        return Ok(None);
    }
    for (what, s) in [("ORIG", &a), ("SIMP", &b)] {
        if s.untextured > 0 {
            notes.push(format!(
                "{what}: {} triangle(s) without the texture coordinates their material reads are left out of the texture error",
                s.untextured
            ));
        }
    }
    fn view(s: &skinlod_gltf::TexturedScene) -> TexturedSurface<'_> {
        TexturedSurface {
            positions: &s.positions,
            triangles: &s.triangles,
            corner_uvs: &s.corner_uvs,
            materials: &s.materials,
        }
    }
    Ok(Some(texcoord_error(
        &view(&a),
        &view(&b),
        metric,
        MOVED_THRESHOLD,
    )))
}

/// Runs `skinlod compare`.
pub fn run(args: &CompareArgs) -> Result<()> {
    let start = Instant::now();
    let orig = load(&args.original, "ORIG", args.quiet, args.allow_outside_paths)?;
    let simp = load(
        &args.simplified,
        "SIMP",
        args.quiet,
        args.allow_outside_paths,
    )?;
    let orig_poser = ScenePoser::new(&orig)?;
    let simp_poser = ScenePoser::new(&simp)?;
    if orig_poser.triangle_count() == 0 {
        bail!(
            "{}: the scene draws no triangles, nothing to compare",
            args.original.display()
        );
    }
    let mut notes = Vec::new();
    let (frames, selection) = select_frames(&orig, &orig_poser, args, &mut notes)?;
    note_morph_targets(&orig, &simp, &mut notes);

    // ORIG clip index -> SIMP clip index.
    let mut clip_map: Vec<Option<usize>> = vec![None; orig_poser.clip_count()];
    let mut clips = Vec::new();
    for f in &frames {
        if let Some(c) = f.clip {
            if clip_map[c].is_none() {
                let m = match_clip(&orig, c, &simp, &args.simplified, &mut notes)?;
                clip_map[c] = Some(m.simplified_index);
                clips.push(m);
            }
        }
    }
    if simp_poser.triangle_count() == 0 {
        notes.push("SIMP draws no triangles: every distance is infinite".into());
    }
    if !args.quiet {
        for n in &notes {
            eprintln!("note: {n}");
        }
    }

    let metric = MetricOptions {
        samples: args.samples,
        ..MetricOptions::default()
    };
    let bar = progress::bar(args.quiet, "comparing frames");
    let region_of = deforming_regions(&orig_poser, &frames)?;
    let done = AtomicUsize::new(0);
    let results: Vec<Result<(DistanceStats, f64, Option<FrameRegions>)>> = frames
        .par_iter()
        .map(|f| {
            let o = orig_poser.pose(f.clip, f.time)?;
            let s = simp_poser.pose(f.clip.and_then(|c| clip_map[c]), f.time)?;
            let so = Surface::new(&o.positions, &o.triangles, &metric);
            let ss = Surface::new(&s.positions, &s.triangles, &metric);
            let d = so.diagonal();
            let regions = region_of
                .as_deref()
                .filter(|r| r.len() == o.triangles.len());
            let (stats, split) = two_sided_by_region(&so, &ss, d, regions.unwrap_or(&[]), 2);
            let split = regions.map(|_| FrameRegions {
                deforming: split[0],
                rigid: split[1],
            });
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            bar.set_position((k * progress::SCALE as usize / frames.len()) as u64);
            Ok((stats, d, split))
        })
        .collect();
    bar.finish_and_clear();

    let texture = texture_error(&orig_poser, &simp_poser, &metric, &mut notes)?;
    let per_frame = frame_records(&frames, results, &orig.clip_names())?;
    let stats_of = |want: Option<Set>| -> Vec<DistanceStats> {
        per_frame
            .iter()
            .filter(|r| want.is_none_or(|w| r.set == w))
            .map(|r| DistanceStats {
                rms: r.rms,
                max: r.max,
            })
            .collect()
    };
    let overall = SetSummary::of(stats_of(None)).context("no frames")?;
    let record = CompareRecord {
        original: args.original.display().to_string(),
        simplified: args.simplified.display().to_string(),
        frames: per_frame.len(),
        mean_rms: overall.mean_rms,
        worst_rms: overall.worst_rms,
        worst_max: overall.worst_max,
        fit: SetSummary::of(stats_of(Some(Set::Fit))),
        heldout: SetSummary::of(stats_of(Some(Set::Heldout))),
        regions: RegionSummary::of(&per_frame),
        triangles: [orig_poser.triangle_count(), simp_poser.triangle_count()],
        max_influences: [orig_poser.max_influences(), simp_poser.max_influences()],
        frame_selection: selection,
        frames_per_clip: match (selection, args.frames) {
            ("rest", _) => None,
            (_, Frames::PerClip(n)) => Some(n),
            (_, Frames::All) => Some(default_frames()),
        },
        samples: args.samples,
        texture,
        clips,
        notes,
        seconds: start.elapsed().as_secs_f64(),
        per_frame,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&record)?);
        return Ok(());
    }
    print_human(&record, &overall);
    Ok(())
}

fn print_human(record: &CompareRecord, overall: &SetSummary) {
    println!(
        "ORIG {}: {} triangles, {} influences max",
        record.original, record.triangles[0], record.max_influences[0]
    );
    println!(
        "SIMP {}: {} triangles, {} influences max",
        record.simplified, record.triangles[1], record.max_influences[1]
    );
    let count = |s: &Option<SetSummary>| s.as_ref().map_or(0, |s| s.frames);
    let how = match record.frame_selection {
        "split" => format!(
            "simplify's split at {} frames per clip",
            record.frames_per_clip.unwrap_or(0)
        ),
        "all" => "simplify's fit frames + every keyframe".to_string(),
        _ => "no animation".to_string(),
    };
    println!(
        "frames: rest + {} fit + {} held-out ({how}); {} samples per surface; distances are fractions of the posed original's bounding-box diagonal",
        count(&record.fit),
        count(&record.heldout),
        record.samples
    );
    println!(
        "{:>4}  {:<7}  {:<36} {:>10} {:>10}",
        "#", "set", "frame", "rms", "max"
    );
    for (i, f) in record.per_frame.iter().enumerate() {
        let mut label = f.label.clone();
        if label.chars().count() > 36 {
            label = label.chars().take(35).collect::<String>() + "~";
        }
        println!(
            "{i:>4}  {:<7}  {label:<36} {:>10.3e} {:>10.3e}",
            f.set.name(),
            f.rms,
            f.max
        );
    }
    println!("{}", fmt_set("fit", &record.fit));
    println!("{}", fmt_set("held-out", &record.heldout));
    println!("{}", fmt_set("all", &Some(overall.clone())));
    if let Some(r) = &record.regions {
        let over = if r.over == "heldout" {
            "held-out"
        } else {
            "all frames"
        };
        for (name, f) in [
            ("where ORIG deforms", r.deforming),
            ("where it moves rigidly", r.rigid),
        ] {
            println!(
                "{over}, {name} ({:.0}% of its area; an edge strained by more than {}%): mean rms {:.3e}, {:.0}% of the squared error",
                100.0 * f.area,
                100.0 * r.strain,
                f.mean_rms,
                100.0 * f.error_share
            );
        }
    }
    if let Some(t) = &record.texture {
        println!(
            "texture (rest pose, UV units): median {:.2e}, 95th percentile {:.2e}, {:.1}% of the surface moved by more than {}{}",
            t.median,
            t.p95,
            100.0 * t.moved,
            t.threshold,
            if t.unmatched > 0.0 {
                format!(" ({:.1}% on materials SIMP lacks)", 100.0 * t.unmatched)
            } else {
                String::new()
            }
        );
    }
    println!(
        "triangles {} -> {}, max influences {} -> {}, {:.1} s",
        record.triangles[0],
        record.triangles[1],
        record.max_influences[0],
        record.max_influences[1],
        record.seconds
    );
}
