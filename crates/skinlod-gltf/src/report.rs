//! The error report of a file's LODs ([`AssetPlan::measure`]): per mesh, per primitive and
//! per weld, on the fit and on the held-out poses, relative to that mesh's (weld's) posed
//! bounding-box diagonal, and the file-level means. The records serialise to the JSON of
//! `skinlod simplify --json` and `skinlod lods --json` (field names and order are that format).

use crate::lods::{AssetLods, AssetPlan, Weld};
use crate::{Asset, Part};
use serde::{Deserialize, Serialize};
use skinlod::metric::{ErrorReport, GroupedReference, MetricOptions, Reference, Summary};
use skinlod::SkinnedMesh;

/// `{"rms": .., "max": ..}`, fractions of the posed original's bounding-box diagonal.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct ErrorPair {
    /// Area-weighted RMS surface distance, averaged over the poses.
    pub rms: f64,
    /// Largest distance in any pose.
    pub max: f64,
}

impl ErrorPair {
    /// The pair of `s`, or `None` when it summarises no poses.
    pub fn of(s: &Summary, poses: usize) -> Option<ErrorPair> {
        (poses > 0).then_some(ErrorPair {
            rms: s.rms,
            max: s.max,
        })
    }
}

/// One glTF primitive: its triangles of the original measured against its triangles in the
/// LOD (primitives never merge, so each is a LOD of itself).
#[derive(Serialize, Clone, Debug)]
pub struct PrimitiveReport {
    /// Index of the primitive in its glTF mesh.
    pub primitive: usize,
    /// The glTF material index, if any.
    pub material: Option<usize>,
    /// Triangles of the primitive in the original.
    pub triangles_in: usize,
    /// 0 when simplification removed the primitive's last triangles (it is then not written).
    pub triangles_out: usize,
    /// Most influences any of its vertices has in the LOD.
    pub max_influences: usize,
    /// The crease angle (degrees) of normals rebuilt on export, or null when the input's
    /// normals are carried.
    pub rebuilt_normals: Option<f64>,
    /// Error on the fit poses.
    pub fit: Option<ErrorPair>,
    /// Error on the held-out poses.
    pub heldout: Option<ErrorPair>,
}

/// One glTF mesh's LOD at one level.
#[derive(Serialize, Clone, Debug)]
pub struct MeshReport {
    /// The glTF mesh index.
    pub mesh: usize,
    /// The mesh's name.
    pub name: String,
    /// `skinned` or `rigid`.
    pub kind: &'static str,
    /// The method it was simplified with (`static` for rigid meshes).
    pub method: &'static str,
    /// The other meshes simplified together with this one, because they share a border
    /// (empty for most meshes).
    pub simplified_with: Vec<usize>,
    /// One entry per glTF primitive of the mesh.
    pub primitives: Vec<PrimitiveReport>,
    /// Triangles in the original.
    pub triangles_in: usize,
    /// Triangles in the LOD.
    pub triangles_out: usize,
    /// Most influences any vertex of the LOD has.
    pub max_influences: usize,
    /// Fit poses, the bind pose included.
    pub fit_poses: usize,
    /// Held-out poses.
    pub heldout_poses: usize,
    /// True when some poses were generated rather than taken from animations.
    pub synthetic_poses: bool,
    /// Error on the fit poses.
    pub fit: Option<ErrorPair>,
    /// Error on the held-out poses.
    pub heldout: Option<ErrorPair>,
}

/// Meshes simplified together (a weld), measured as the one surface they make up, as a mesh
/// of several primitives is measured as a whole.
#[derive(Serialize, Clone, Debug)]
pub struct WeldReport {
    /// The glTF mesh indices of the weld.
    pub meshes: Vec<usize>,
    /// Triangles in the original.
    pub triangles_in: usize,
    /// Triangles in the LOD.
    pub triangles_out: usize,
    /// Error on the fit poses.
    pub fit: Option<ErrorPair>,
    /// Error on the held-out poses.
    pub heldout: Option<ErrorPair>,
}

/// One level of a file: its meshes and welds, and the file-level figures.
#[derive(Clone, Debug)]
pub struct LevelReport {
    /// Triangles in the level, all meshes.
    pub triangles_out: usize,
    /// Most influences any vertex of the level has.
    pub max_influences: usize,
    /// Mean over meshes weighted by input triangles (rms) and worst mesh (max), each weld
    /// counting once, as one mesh, with its own error.
    pub fit: Option<ErrorPair>,
    /// As `fit`, on the held-out poses; rigid meshes count with their bind-pose error.
    pub heldout: Option<ErrorPair>,
    /// One per glTF mesh.
    pub meshes: Vec<MeshReport>,
    /// One per weld of several meshes.
    pub welds: Vec<WeldReport>,
}

impl LevelReport {
    fn new(meshes: Vec<MeshReport>, welds: Vec<WeldReport>) -> LevelReport {
        let shares = shares(&meshes, &welds);
        LevelReport {
            triangles_out: meshes.iter().map(|p| p.triangles_out).sum(),
            max_influences: meshes.iter().map(|p| p.max_influences).max().unwrap_or(0),
            fit: combine(&shares, |u| u.fit),
            heldout: combine(&shares, heldout_or_rigid),
            meshes,
            welds,
        }
    }

    /// The most fit poses of any mesh.
    pub fn fit_poses(&self) -> usize {
        self.meshes.iter().map(|p| p.fit_poses).max().unwrap_or(0)
    }

    /// The most held-out poses of any mesh.
    pub fn heldout_poses(&self) -> usize {
        self.meshes
            .iter()
            .map(|p| p.heldout_poses)
            .max()
            .unwrap_or(0)
    }
}

/// The area samples per pose of a file's error report when none are asked for (each mesh
/// gets its share, [`samples_of`]): 2,000, a tenth of `compare`'s default.
///
/// Each pose draws its own points ([`MetricOptions::pose_seeds`]), so a figure over the 31
/// poses of a typical file averages over some 60,000 distinct points per surface, where the
/// same 5,000 points in every pose (the default before) left a part that moves rigidly
/// measured at 5,000. Measured on the eight shared files at ratios 0.25, 0.1 and 0.05 against
/// the same report with 80,000 samples per pose (and 4,000 per primitive): the file's
/// held-out RMS is within 1.4% of it at 2,000 with a seed per pose, and was within 1.9% at
/// 5,000 with one seed; the report costs half as much on single-primitive files (Michelle
/// 0.22 -> 0.13 s, Ely 0.13 -> 0.07 s at 0.1). A maximum decided by area samples rather than
/// vertices is noisier at any count; most maxima are a vertex's and do not move.
pub const REPORT_SAMPLES: usize = 2_000;

/// The fewest area samples per pose a mesh or weld of a file is measured with (unless the
/// file's own budget is smaller).
pub const MIN_MESH_SAMPLES: usize = 1000;

/// The area samples per pose of a surface (a mesh, or a weld of meshes) of `triangles` in a
/// file of `total`, whose report has `samples` per pose: its share, in proportion to its
/// triangles, and at least [`MIN_MESH_SAMPLES`].
///
/// The file-level figures are means weighted by triangles, so with samples in the same
/// proportion their sampling noise is that of one surface of `samples` samples, however many
/// meshes the file has, while the report's cost stays that of `samples` samples and not of
/// `samples` per mesh. (A mesh's own figures are as noisy as its share makes them: noise of
/// an RMS falls as the square root of the samples.) A file of one mesh gets all of them.
///
/// With `capped` (the default budget), a small surface gets fewer: at most
/// [`SAMPLES_PER_TRIANGLE`] per triangle of the original (still at least
/// [`MIN_MESH_SAMPLES`]), since stratified samples already cover every triangle many times
/// over there (a 576-triangle character measured with 20,000 samples per pose spent most of
/// its run on the report). A budget the caller asked for is not capped.
pub fn samples_of(samples: usize, triangles: usize, total: usize, capped: bool) -> usize {
    let share = if triangles >= total {
        samples
    } else {
        let share = (samples as f64 * triangles as f64 / total.max(1) as f64).round() as usize;
        share.max(MIN_MESH_SAMPLES.min(samples))
    };
    if capped {
        share.min((SAMPLES_PER_TRIANGLE * triangles).max(MIN_MESH_SAMPLES))
    } else {
        share
    }
}

/// The most area samples per pose a surface gets per triangle of its original (see
/// [`samples_of`]).
pub const SAMPLES_PER_TRIANGLE: usize = 10;

/// The fewest area samples per pose a primitive of a mesh of several is measured with. Its
/// own figures are a diagnostic (the file-level ones come from whole meshes), so they may be
/// noisier. With a seed per pose, 100 per pose are 3,100 distinct points over 31 poses: on
/// BrainStem's 59 primitives the held-out RMS of a primitive is then within 4.5-12% of an
/// 80,000-sample report's (root mean square over primitives, at ratios 0.25-0.05; the worst
/// primitive 22-41% off), where 250 points, the same in every pose, were within 8-18% (worst
/// 34-80%).
pub const MIN_PRIMITIVE_SAMPLES: usize = 100;

/// A mesh's original, prepared once for measuring any number of its LODs: the whole mesh,
/// and for a mesh of several primitives each primitive's own triangles, in the same pass
/// ([`GroupedReference`]: a primitive's figures come from the whole mesh's queries except
/// near its borders, so they cost little beyond the whole's).
enum MeshReference {
    /// A mesh of one primitive, which the whole measures.
    Single(Reference),
    /// A mesh of several primitives, numbered as its triangle groups, and each primitive's
    /// triangles in the original.
    Grouped(GroupedReference, Vec<usize>),
}

impl MeshReference {
    fn new(part: &Part, weld: &Weld, samples: usize) -> MeshReference {
        let p = &weld.poses.poses;
        let options = MetricOptions {
            samples,
            pose_seeds: true,
            ..MetricOptions::default()
        };
        if part.primitives.len() > 1 {
            // Every primitive gets at least MIN_PRIMITIVE_SAMPLES, also on a mesh of 60
            // small primitives whose share of the whole's samples is a few dozen.
            let mut triangles = vec![0; part.primitives.len()];
            for &g in &part.mesh.triangle_group {
                triangles[g as usize] += 1;
            }
            MeshReference::Grouped(
                GroupedReference::new(
                    &part.mesh,
                    p,
                    &options,
                    part.primitives.len(),
                    MIN_PRIMITIVE_SAMPLES.min(samples),
                ),
                triangles,
            )
        } else {
            MeshReference::Single(Reference::new(&part.mesh, p, &options))
        }
    }

    /// The reports of `outs`, LODs of `part` (each pose's original posed once for all).
    fn records(
        &self,
        asset: &Asset,
        part: &Part,
        weld: &Weld,
        outs: &[SkinnedMesh],
    ) -> Vec<MeshReport> {
        let outs_ref: Vec<&SkinnedMesh> = outs.iter().collect();
        let figures: Vec<(ErrorReport, Vec<Option<ErrorReport>>)> = match self {
            MeshReference::Single(r) => r
                .evaluate_many(&outs_ref)
                .into_iter()
                .map(|e| (e, Vec::new()))
                .collect(),
            MeshReference::Grouped(r, _) => r
                .evaluate_many(&outs_ref)
                .into_iter()
                .map(|e| (e.whole, e.groups))
                .collect(),
        };
        figures
            .into_iter()
            .zip(outs)
            .map(|((whole, groups), out)| self.record(asset, part, weld, out, whole, groups))
            .collect()
    }

    /// The report of `out`, a LOD of `part`, from its figures as a whole and per group.
    fn record(
        &self,
        asset: &Asset,
        part: &Part,
        weld: &Weld,
        out: &SkinnedMesh,
        whole: ErrorReport,
        groups: Vec<Option<ErrorReport>>,
    ) -> MeshReport {
        let p = &weld.poses.poses;
        let pairs = |e: &ErrorReport| {
            (
                ErrorPair::of(&e.fit, p.fit.len()),
                ErrorPair::of(&e.heldout, p.heldout.len()),
            )
        };
        let primitive_triangles = match self {
            MeshReference::Single(_) => &[][..],
            MeshReference::Grouped(_, triangles) => &triangles[..],
        };
        let (fit, heldout) = pairs(&whole);
        let several = part.primitives.len() > 1;
        let primitives = part
            .primitives
            .iter()
            .enumerate()
            .map(|(g, info)| {
                let record = |triangles_in: usize, lod: &SkinnedMesh, errors| {
                    let (fit, heldout) = errors;
                    PrimitiveReport {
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
                let triangles_in = primitive_triangles[g];
                let errors = match groups.get(g) {
                    Some(Some(e)) => pairs(e),
                    _ => (None, None),
                };
                record(triangles_in, &lod, errors)
            })
            .collect();
        MeshReport {
            mesh: part.mesh_index,
            name: part.name.clone(),
            kind: if part.is_rigid() { "rigid" } else { "skinned" },
            method: weld.options.method.name(),
            simplified_with: weld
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
            synthetic_poses: weld.poses.synthetic,
            fit,
            heldout,
        }
    }
}

/// A weld's original, prepared once for measuring any number of its LODs as one surface.
struct WeldReference {
    /// Index into [`AssetPlan::welds`].
    weld: usize,
    reference: Reference,
}

impl WeldReference {
    /// One per weld of several meshes.
    fn all(plan: &AssetPlan, samples: usize, capped: bool) -> Vec<WeldReference> {
        let total = plan.asset.triangle_count();
        (0..plan.welds.len())
            .filter(|&w| plan.welds[w].joined.members.len() > 1)
            .map(|w| {
                let weld = &plan.welds[w];
                let options = MetricOptions {
                    samples: samples_of(
                        samples,
                        weld.joined.part.mesh.triangle_count(),
                        total,
                        capped,
                    ),
                    pose_seeds: true,
                    ..MetricOptions::default()
                };
                WeldReference {
                    weld: w,
                    reference: Reference::new(&weld.joined.part.mesh, &weld.poses.poses, &options),
                }
            })
            .collect()
    }

    /// The weld's LOD at every level, each measured as one surface.
    fn records(&self, plan: &AssetPlan, lods: &AssetLods) -> Vec<WeldReport> {
        let levels: Vec<&SkinnedMesh> = lods.welds[self.weld].iter().collect();
        let reports = self.reference.evaluate_many(&levels);
        reports
            .into_iter()
            .zip(levels)
            .map(|(e, lod)| self.record(plan, lod, e))
            .collect()
    }

    /// The report of `lod`, the weld's LOD at some level, from its figures `e`.
    fn record(&self, plan: &AssetPlan, lod: &SkinnedMesh, e: ErrorReport) -> WeldReport {
        let weld = &plan.welds[self.weld];
        let poses = &weld.poses.poses;
        WeldReport {
            meshes: weld
                .joined
                .members
                .iter()
                .map(|&m| plan.asset.parts[m].mesh_index)
                .collect(),
            triangles_in: weld.joined.part.mesh.triangle_count(),
            triangles_out: lod.triangle_count(),
            fit: ErrorPair::of(&e.fit, poses.fit.len()),
            heldout: ErrorPair::of(&e.heldout, poses.heldout.len()),
        }
    }
}

impl AssetPlan<'_> {
    /// Measures every level of `lods` against the originals on each weld's fit and held-out
    /// poses, with `options.samples` samples per pose for the whole file, each mesh (and
    /// weld) measured with its share of them ([`samples_of`]; the originals are prepared
    /// once for all levels).
    pub fn measure(&self, lods: &AssetLods) -> Vec<LevelReport> {
        let asset = self.asset;
        let total = asset.triangle_count();
        let (samples, capped) = match self.options.samples {
            Some(n) => (n, false),
            None => (REPORT_SAMPLES, true),
        };
        // One mesh (or weld) at a time, all its levels at once, so that memory holds one
        // mesh's reference.
        let mut meshes: Vec<std::vec::IntoIter<MeshReport>> = asset
            .parts
            .iter()
            .enumerate()
            .map(|(m, part)| {
                let own = samples_of(samples, part.mesh.triangle_count(), total, capped);
                let reference = MeshReference::new(part, self.weld(m), own);
                reference
                    .records(asset, part, self.weld(m), &lods.meshes[m])
                    .into_iter()
            })
            .collect();
        let mut welds: Vec<std::vec::IntoIter<WeldReport>> =
            WeldReference::all(self, samples, capped)
                .iter()
                .map(|w| w.records(self, lods).into_iter())
                .collect();
        (0..lods.targets.len())
            .map(|_| {
                let meshes = meshes
                    .iter_mut()
                    .map(|m| m.next().expect("a report per level"))
                    .collect();
                let welds = welds
                    .iter_mut()
                    .map(|w| w.next().expect("a report per level"))
                    .collect();
                LevelReport::new(meshes, welds)
            })
            .collect()
    }
}

/// A mesh, or a weld, in the file-level means.
struct Share {
    triangles_in: usize,
    rigid: bool,
    fit: Option<ErrorPair>,
    heldout: Option<ErrorPair>,
}

/// What the file-level means average: every mesh alone, except that the meshes of a weld
/// count as one, with the weld's error.
fn shares(meshes: &[MeshReport], welds: &[WeldReport]) -> Vec<Share> {
    let welded = |m: usize| welds.iter().any(|g| g.meshes.contains(&m));
    let alone = meshes.iter().filter(|p| !welded(p.mesh)).map(|p| Share {
        triangles_in: p.triangles_in,
        rigid: p.kind == "rigid",
        fit: p.fit,
        heldout: p.heldout,
    });
    let together = welds.iter().map(|g| Share {
        triangles_in: g.triangles_in,
        rigid: meshes
            .iter()
            .any(|p| p.mesh == g.meshes[0] && p.kind == "rigid"),
        fit: g.fit,
        heldout: g.heldout,
    });
    alone.chain(together).collect()
}

/// A rigid mesh's relative error is the same in every pose (its poses are rigid motions), so
/// its bind-pose error stands in for the held-out error in file-level numbers.
fn heldout_or_rigid(u: &Share) -> Option<ErrorPair> {
    if u.rigid {
        u.heldout.or(u.fit)
    } else {
        u.heldout
    }
}

/// Triangle-weighted mean RMS and worst maximum over the shares that have the summary.
fn combine(shares: &[Share], pick: fn(&Share) -> Option<ErrorPair>) -> Option<ErrorPair> {
    let picked: Vec<(&Share, ErrorPair)> =
        shares.iter().filter_map(|u| Some((u, pick(u)?))).collect();
    // One unit is its own mean, exactly (t * rms / t can be an ulp off).
    if let [(_, e)] = picked[..] {
        return Some(e);
    }
    let (mut w, mut rms, mut max) = (0.0, 0.0, 0.0f64);
    for (u, e) in picked {
        let t = u.triangles_in.max(1) as f64;
        w += t;
        rms += t * e.rms;
        max = max.max(e.max);
    }
    (w > 0.0).then(|| ErrorPair { rms: rms / w, max })
}

/// Where the time of a run went, in wall-clock seconds per stage (`--json`'s `timings`).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Reading and checking the file (omitted where the caller loaded it beforehand).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load: Option<f64>,
    /// Welding meshes and sampling every weld's poses from the clips.
    pub poses: f64,
    /// Simplifying every weld through every level.
    pub simplify: f64,
    /// Measuring every level against the fit and held-out poses (the error report).
    pub report: f64,
    /// Writing the files (while the report measures: the two overlap).
    pub write: f64,
}

/// `skinlod simplify --json`: one LOD of a file.
#[derive(Serialize, Debug)]
pub struct SimplifyReport {
    /// The input path, as given.
    pub input: String,
    /// The output path, as given.
    pub output: String,
    /// Triangles in the input.
    pub triangles_in: usize,
    /// Triangles written.
    pub triangles_out: usize,
    /// Most influences any written vertex has.
    pub max_influences: usize,
    /// The method asked for (rigid meshes use `static` whatever it is).
    pub method: &'static str,
    /// The most fit poses of any mesh.
    pub fit_poses: usize,
    /// The most held-out poses of any mesh.
    pub heldout_poses: usize,
    /// File-level fit error ([`LevelReport::fit`]).
    pub fit: Option<ErrorPair>,
    /// File-level held-out error ([`LevelReport::heldout`]).
    pub heldout: Option<ErrorPair>,
    /// Wall-clock seconds of the whole run (omitted where nobody timed it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// Seconds per stage.
    pub timings: Timings,
    /// One per glTF mesh.
    pub parts: Vec<MeshReport>,
    /// One per weld of several meshes.
    pub groups: Vec<WeldReport>,
    /// Everything worth saying: load repairs, notes of planning and simplifying, export.
    pub warnings: Vec<String>,
}

impl SimplifyReport {
    /// The report of `level` written from `input` to `output`.
    pub fn new(
        input: String,
        output: String,
        plan: &AssetPlan,
        level: LevelReport,
        warnings: Vec<String>,
        seconds: Option<f64>,
    ) -> SimplifyReport {
        SimplifyReport {
            input,
            output,
            triangles_in: plan.asset.triangle_count(),
            triangles_out: level.triangles_out,
            max_influences: level.max_influences,
            method: plan.options.method.name(),
            fit_poses: level.fit_poses(),
            heldout_poses: level.heldout_poses(),
            fit: level.fit,
            heldout: level.heldout,
            seconds,
            timings: Timings::default(),
            parts: level.meshes,
            groups: level.welds,
            warnings,
        }
    }
}

/// One level of `skinlod lods --json`.
#[derive(Serialize, Debug)]
pub struct LodReport {
    /// The level's ratio.
    pub ratio: f64,
    /// Where it was written.
    pub output: String,
    /// Triangles written.
    pub triangles_out: usize,
    /// Most influences any written vertex has.
    pub max_influences: usize,
    /// File-level fit error ([`LevelReport::fit`]).
    pub fit: Option<ErrorPair>,
    /// File-level held-out error ([`LevelReport::heldout`]).
    pub heldout: Option<ErrorPair>,
    /// One per glTF mesh.
    pub parts: Vec<MeshReport>,
    /// One per weld of several meshes.
    pub groups: Vec<WeldReport>,
}

/// `skinlod lods --json`: a chain of LODs of a file.
#[derive(Serialize, Debug)]
pub struct LodsReport {
    /// The input path, as given.
    pub input: String,
    /// The output folder, as given.
    pub output_dir: String,
    /// Triangles in the input.
    pub triangles_in: usize,
    /// The method asked for.
    pub method: &'static str,
    /// The most influences any written vertex has (a limit of 0 means "as many as glTF
    /// allows" and says nothing about the files written).
    pub max_influences: usize,
    /// The most fit poses of any mesh.
    pub fit_poses: usize,
    /// The most held-out poses of any mesh.
    pub heldout_poses: usize,
    /// Wall-clock seconds of the whole run (omitted where nobody timed it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// Seconds per stage.
    pub timings: Timings,
    /// One per level, in order.
    pub lods: Vec<LodReport>,
    /// Everything worth saying: load repairs, notes of planning and simplifying, export.
    pub warnings: Vec<String>,
}

impl LodsReport {
    /// The report of `levels`, level `i` asked for `ratios[i]` and written to `paths[i]`.
    pub fn new(
        input: String,
        output_dir: String,
        plan: &AssetPlan,
        (ratios, paths): (&[f64], &[std::path::PathBuf]),
        levels: Vec<LevelReport>,
        warnings: Vec<String>,
        seconds: Option<f64>,
    ) -> LodsReport {
        let first = levels.first();
        let fit_poses = first.map_or(0, LevelReport::fit_poses);
        let heldout_poses = first.map_or(0, LevelReport::heldout_poses);
        let lods: Vec<LodReport> = ratios
            .iter()
            .zip(paths)
            .zip(levels)
            .map(|((&ratio, path), l)| LodReport {
                ratio,
                output: path.display().to_string(),
                triangles_out: l.triangles_out,
                max_influences: l.max_influences,
                fit: l.fit,
                heldout: l.heldout,
                parts: l.meshes,
                groups: l.welds,
            })
            .collect();
        LodsReport {
            input,
            output_dir,
            triangles_in: plan.asset.triangle_count(),
            method: plan.options.method.name(),
            max_influences: lods.iter().map(|l| l.max_influences).max().unwrap_or(0),
            fit_poses,
            heldout_poses,
            seconds,
            timings: Timings::default(),
            lods,
            warnings,
        }
    }
}
