//! The whole-file pipeline: a skinned glTF's meshes to LODs of the file, as `skinlod simplify`
//! and `skinlod lods` (and Python's `Asset.simplify` / `Asset.lods`) make them.
//!
//! Words, one each: a *mesh* is a glTF mesh ([`Part`](crate::Part)); a *primitive* is one of
//! its triangle groups (one glTF primitive, one material); a *weld* is a set of meshes that
//! share a border ([`welded_groups`](crate::welded_groups)) and are simplified as one surface,
//! with one set of poses and one budget, so that the border stays closed. Most welds hold
//! one mesh.
//!
//! Skinned meshes are simplified with the chosen method against poses sampled from the file's
//! animations; rigid meshes (no skin, e.g. hanging under a joint node) always with
//! [`Method::Static`], since no pose deforms them (under articulated, with its final refit
//! of the positions against the bind pose). [`AssetPlan::new`] makes these choices once;
//! [`AssetPlan::simplify`] then makes any number of levels in one pass per weld, and
//! [`AssetPlan::measure`](crate::AssetPlan::measure) reports their errors. [`crate::make_lods`]
//! runs these stages and writes the files.

use crate::error::{ErrorKind, GltfError};
use crate::{Asset, JoinedParts, PoseOptions, SampledPoses, MAX_EXPORT_INFLUENCES};
use rayon::prelude::*;
use skinlod::{Method, Seams, SimplifyOptions, SkinnedMesh, Target};
use std::path::{Path, PathBuf};

/// Influences per vertex kept by default: what real-time skinning shaders read (one
/// `JOINTS_0`/`WEIGHTS_0` pair).
pub const DEFAULT_MAX_INFLUENCES: usize = 4;

/// The fraction of triangles kept when neither a ratio, a triangle count nor an error bound
/// is given.
pub const DEFAULT_RATIO: f64 = 0.5;

/// The ratios of a LOD chain when none are given: three levels, each about half the last.
pub const DEFAULT_LOD_RATIOS: [f64; 3] = [0.5, 0.25, 0.1];

/// How a file is simplified: every choice [`AssetPlan::new`] needs, with the defaults of
/// `skinlod simplify` (this `Default` is the one place they are written).
#[derive(Clone, Debug)]
pub struct LodOptions {
    /// Error model for skinned meshes (rigid ones always use [`Method::Static`]).
    pub method: Method,
    /// Most influences per vertex in the output; 0 means as many as glTF allows
    /// ([`MAX_EXPORT_INFLUENCES`], see [`influence_limit`]).
    pub max_influences: usize,
    /// Never make a collapse whose error exceeds this fraction of the mesh's bounding-box
    /// diagonal (see [`SimplifyOptions::max_error`]).
    pub max_error: Option<f64>,
    /// How poses are sampled from the file's animations.
    pub poses: PoseOptions,
    /// Simplify every mesh alone, also meshes that share a border (which may then crack).
    pub separate_meshes: bool,
    /// Area-weighted samples per pose for the error report of the whole file, each mesh
    /// measured with its share ([`crate::samples_of`]); each pose draws its own points.
    /// `None`: [`crate::REPORT_SAMPLES`] (2,000) and at most [`crate::SAMPLES_PER_TRIANGLE`]
    /// per triangle of a mesh, so that small files are measured quickly; `Some(n)`: `n`, as
    /// asked, however small the meshes.
    pub samples: Option<usize>,
    /// What collapses may do at UV seams, hard normal edges and material borders
    /// ([`Seams`]).
    pub seams: Seams,
    /// Refit the articulated method's positions to the original surface in the fit poses
    /// once the connectivity is final ([`skinlod::refit`]), and a rigid mesh's in the bind
    /// pose when the method is articulated, then every mesh's texture coordinates to the
    /// original's at corresponding points ([`skinlod::texcoord_fit`]); off makes the
    /// collapses' own positions and coordinates the result (faster, less accurate).
    pub refit: bool,
}

impl Default for LodOptions {
    fn default() -> Self {
        LodOptions {
            method: Method::Articulated,
            max_influences: DEFAULT_MAX_INFLUENCES,
            max_error: None,
            poses: PoseOptions::default(),
            separate_meshes: false,
            samples: None,
            seams: Seams::Price,
            refit: true,
        }
    }
}

/// The one rule for an influence limit: 0 means as many as a glTF file carries
/// ([`MAX_EXPORT_INFLUENCES`]), since a LOD must be writable; anything else is itself.
pub fn influence_limit(max_influences: usize) -> usize {
    if max_influences == 0 {
        MAX_EXPORT_INFLUENCES
    } else {
        max_influences
    }
}

/// The fraction of a file's `total` triangles to keep: `ratio`, else `triangles` of the whole
/// file spread over the meshes in proportion to their size, else nothing but what
/// `max_error` allows (0), else [`DEFAULT_RATIO`].
pub fn file_ratio(
    total: usize,
    ratio: Option<f64>,
    triangles: Option<usize>,
    max_error: Option<f64>,
) -> f64 {
    match (ratio, triangles) {
        (Some(r), _) => r,
        (None, Some(n)) => (n as f64 / total.max(1) as f64).min(1.0),
        (None, None) if max_error.is_some() => 0.0,
        (None, None) => DEFAULT_RATIO,
    }
}

/// Where level `i` (from 1) of a chain for `input` goes: `<dir>/<stem>_lod<i>.glb`.
pub fn lod_paths(input: &Path, dir: &Path, levels: usize) -> Vec<PathBuf> {
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    (1..=levels)
        .map(|i| dir.join(format!("{stem}_lod{i}.glb")))
        .collect()
}

/// Why a file could not be planned or simplified.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Reading the file's skins, poses or meshes failed.
    #[error(transparent)]
    Gltf(#[from] GltfError),
    /// The simplifier refused a weld (`what` names its meshes, e.g. `mesh 3 'Hand'`).
    #[error("simplifying {what}")]
    Simplify {
        /// The meshes of the weld, as in the notes.
        what: String,
        /// The simplifier's error.
        #[source]
        source: skinlod::Error,
    },
    /// The options cannot make a LOD of this file (a ratio outside `(0, 1]`, a chain of no
    /// levels, a file without triangles); the message says which.
    #[error("{0}")]
    Options(String),
    /// The output folder of a chain cannot be created.
    #[error("cannot create {}", dir.display())]
    CreateDir {
        /// The folder.
        dir: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Level `level` (from 1) of a chain could not be written; no level was.
    #[error("cannot write level {level} ({}); no level was written", path.display())]
    Write {
        /// The level, from 1.
        level: usize,
        /// Its final path.
        path: PathBuf,
        /// The export's error.
        #[source]
        source: GltfError,
    },
}

/// Fails when a mesh is drawn by two nodes whose skins differ (other joints, or other
/// inverse bind matrices): the mesh is simplified once, against the poses of the first
/// node's skin and with weights optimised for that skeleton, so the other node would draw a
/// LOD made for a skeleton it does not have. (Two skins with the same joints and the same
/// inverse-bind-matrix accessor are the same skin.)
pub fn check_one_skin_per_mesh(asset: &Asset) -> Result<(), GltfError> {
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
                Some((n0, s0)) if !same_skin(s0, skin) => {
                    return Err(GltfError::new(
                        &asset.path,
                        ErrorKind::Unsupported(format!(
                            "mesh {m} '{}' is drawn by {} with skin {s0} and by {} with skin {skin}, which binds other joints or other inverse bind matrices: a mesh is simplified once, for one skeleton, so it cannot be a LOD for both; give each of these nodes its own copy of the mesh",
                            part.name,
                            node_label(n0),
                            node_label(i)
                        )),
                    ))
                }
                Some(_) => {}
            }
        }
    }
    Ok(())
}

/// Meshes simplified together (most meshes alone): the welded mesh, its poses and its
/// simplifier options.
pub struct Weld {
    /// The meshes, welded into one part to simplify (a lone mesh is its own part).
    pub joined: JoinedParts,
    /// The weld's poses, sampled once for all its meshes.
    pub poses: SampledPoses,
    /// The simplifier options: the chosen method, or static for a rigid weld.
    pub options: SimplifyOptions,
}

impl Weld {
    /// The poses to simplify against: the fit poses, or none for a rigid weld (no pose
    /// deforms it, so the bind pose alone says everything).
    pub fn fit_poses(&self) -> &[skinlod::Pose] {
        if self.joined.part.is_rigid() {
            &[]
        } else {
            &self.poses.poses.fit
        }
    }
}

/// Simplifies weld `w` of a plan through a chain of targets, as [`AssetPlan::simplify`] does.
type SimplifyWeld<'s> = dyn Fn(usize, &[Target]) -> Result<Vec<SkinnedMesh>, PlanError> + Sync + 's;

/// A file ready to simplify: its meshes in welds, each with its poses and options.
pub struct AssetPlan<'a> {
    /// The file.
    pub asset: &'a Asset,
    /// The options it was planned with.
    pub options: LodOptions,
    /// The welds, ordered by their first mesh.
    pub welds: Vec<Weld>,
    /// The weld of each mesh, an index into `welds`.
    pub weld_of: Vec<usize>,
    /// What planning found worth saying: generated poses, meshes welded together.
    pub notes: Vec<String>,
}

/// What [`AssetPlan::simplify`] made.
pub struct AssetLods {
    /// `meshes[mesh][level]`: every mesh's LOD at every level, ready for [`crate::save`].
    pub meshes: Vec<Vec<SkinnedMesh>>,
    /// `welds[weld][level]`: the welded LOD each weld of several meshes was split from,
    /// kept for measuring it as one surface (empty for a lone mesh).
    pub welds: Vec<Vec<SkinnedMesh>>,
    /// The targets, one per level.
    pub targets: Vec<Target>,
    /// Meshes (or welds) that stopped well above their share of a target, and why.
    pub notes: Vec<String>,
}

impl AssetLods {
    /// Level `level` as [`crate::save`] takes it: every mesh index with its LOD.
    pub fn level(&self, level: usize) -> Vec<(usize, &SkinnedMesh)> {
        self.meshes
            .iter()
            .enumerate()
            .map(|(m, chain)| (m, &chain[level]))
            .collect()
    }
}

/// `mesh 3 'Hand'`, or for meshes simplified together `meshes 3 'Hand' and 4 'Palm'`.
pub(crate) fn weld_label(asset: &Asset, members: &[usize]) -> String {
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

impl<'a> AssetPlan<'a> {
    /// Welds the meshes that share a border (unless `options.separate_meshes`), samples every
    /// weld's poses and sets its options (static for rigid welds, the influence limit by
    /// [`influence_limit`]), noting generated poses and welded meshes.
    pub fn new(asset: &'a Asset, options: &LodOptions) -> Result<AssetPlan<'a>, PlanError> {
        let mut notes = Vec::new();
        let mut welds = Vec::new();
        let mut weld_of = vec![0; asset.parts.len()];
        let members_of_welds = if options.separate_meshes {
            (0..asset.parts.len()).map(|i| vec![i]).collect()
        } else {
            crate::welded_groups(asset)
        };
        for members in members_of_welds {
            let joined = JoinedParts::new(asset, &members)?;
            let part = &joined.part;
            let poses = crate::sample_poses_of(asset, part, &options.poses)?;
            if !part.is_rigid() {
                // Generated poses, and clips sampled at fewer frames than asked, change
                // what the LOD is fitted to: worth the user's eye (the other notes of
                // sampling are bookkeeping).
                let worth = |n: &&String| {
                    n.contains("generated") || n.contains("frames a part is sampled at")
                };
                for n in poses.notes.iter().filter(worth) {
                    notes.push(format!("{}: {n}", weld_label(asset, &members)));
                }
            }
            let simplify_options = SimplifyOptions {
                method: if part.is_rigid() {
                    Method::Static
                } else {
                    options.method
                },
                max_influences: influence_limit(options.max_influences),
                max_error: options.max_error,
                seams: options.seams,
                refit: if options.refit {
                    skinlod::refit::RefitOptions {
                        budget_share: part.mesh.triangle_count() as f64
                            / asset.triangle_count().max(1) as f64,
                        ..Default::default()
                    }
                } else {
                    skinlod::refit::RefitOptions::OFF
                },
                ..Default::default()
            };
            if members.len() > 1 {
                notes.push(format!(
                    "{} share a border: simplified together, with one budget, so that the border stays closed in every pose",
                    weld_label(asset, &members)
                ));
            }
            for &m in &members {
                weld_of[m] = welds.len();
            }
            welds.push(Weld {
                joined,
                poses,
                options: simplify_options,
            });
        }
        Ok(AssetPlan {
            asset,
            options: options.clone(),
            welds,
            weld_of,
            notes,
        })
    }

    /// Switches the skinned welds to `method` (rigid ones stay static), so that one plan,
    /// one pose sampling, serves several methods (as `skinlod time` runs them).
    pub fn set_method(&mut self, method: Method) {
        self.options.method = method;
        for weld in &mut self.welds {
            if !weld.joined.part.is_rigid() {
                weld.options.method = method;
            }
        }
    }

    /// The weld of mesh `mesh`.
    pub fn weld(&self, mesh: usize) -> &Weld {
        &self.welds[self.weld_of[mesh]]
    }

    /// Simplifies every weld through `targets` in one pass per weld, each mesh to its own
    /// share of each target (rigid welds against the bind pose alone), calling `progress`
    /// with the fraction of the file's triangles done; where a weld stopped above its share,
    /// the others are simplified again below theirs so that the file meets the target
    /// (`rebalance`), and both are noted.
    pub fn simplify(
        &self,
        targets: &[Target],
        progress: &mut dyn FnMut(f64),
    ) -> Result<AssetLods, PlanError> {
        let asset = self.asset;
        let total = asset.triangle_count().max(1) as f64;
        let mut lods = AssetLods {
            meshes: vec![Vec::new(); asset.parts.len()],
            welds: Vec::with_capacity(self.welds.len()),
            targets: targets.to_vec(),
            notes: Vec::new(),
        };
        let simplify = |weld: &Weld, targets: &[Target], progress: &mut dyn FnMut(f64)| {
            let joined = &weld.joined;
            let mesh = &joined.part.mesh;
            let articulated = self.options.method == Method::Articulated;
            // Refitted positions slid along the surface with their old texture coordinates:
            // the coordinates follow, fitted to the original's at corresponding points, and
            // a refit that moved the texture anyway is dropped (`fit_texture`).
            let texture = articulated && self.options.refit;
            let pairs: Vec<usize> = joined
                .part
                .layout
                .columns
                .iter()
                .filter(|c| matches!(c.kind, crate::AttributeKind::TexCoord(_)))
                .map(|c| c.offset)
                .collect();
            let mut reviewed = 0;
            let mut review = |before: &SkinnedMesh, level: &mut SkinnedMesh| {
                fit_texture(mesh, Some(before), level, &pairs);
                reviewed += 1;
            };
            let mut chain = skinlod::simplify_parts_chain_reviewed(
                mesh,
                weld.fit_poses(),
                joined.parts(),
                targets,
                &weld.options,
                progress,
                texture.then_some(&mut review as &mut skinlod::RefitReview),
            )
            .map_err(|source| PlanError::Simplify {
                what: weld_label(asset, &joined.members),
                source,
            })?;
            // A rigid weld is simplified statically (it only ever moves rigidly, so the
            // bind pose's error is every pose's), which has no refit of its own; under the
            // articulated method it gets the same final refit, against the bind pose.
            if joined.part.is_rigid() && articulated {
                let bind = [skinlod::Pose::bind(mesh.bone_count)];
                for level in &mut chain {
                    let before = texture.then(|| level.clone());
                    skinlod::refit::refit(mesh, level, &bind, &weld.options.refit);
                    if let Some(before) = before {
                        review(&before, level);
                    }
                }
            } else if texture && reviewed == 0 {
                for level in &mut chain {
                    fit_texture(mesh, None, level, &pairs);
                }
            }
            Ok(chain)
        };
        // The welds are independent: simplified in parallel (each is deterministic, so the
        // result does not depend on the thread count), which matters on files of many small
        // meshes, whose own work parallelises little. Progress comes back to this thread.
        let chains: Vec<Result<Vec<SkinnedMesh>, PlanError>> =
            if rayon::current_thread_index().is_some() {
                // Inside a pool, this thread works too; progress at the end of each weld.
                let chains: Vec<_> = self
                    .welds
                    .par_iter()
                    .map(|weld| simplify(weld, targets, &mut |_| {}))
                    .collect();
                let mut done = 0.0;
                for weld in &self.welds {
                    done += weld.joined.part.mesh.triangle_count() as f64;
                    progress(done / total);
                }
                chains
            } else {
                let (sender, receiver) = std::sync::mpsc::channel::<(usize, f64)>();
                rayon::in_place_scope(|scope| {
                    let (welds, simplify) = (&self.welds, &simplify);
                    let (out_sender, out) = std::sync::mpsc::channel();
                    scope.spawn(move |_| {
                        let chains: Vec<_> = welds
                            .par_iter()
                            .enumerate()
                            .map_with(sender, |sender, (w, weld)| {
                                simplify(weld, targets, &mut |f| {
                                    let _ = sender.send((w, f));
                                })
                            })
                            .collect();
                        let _ = out_sender.send(chains);
                    });
                    // Until every weld's sender is gone.
                    let tris: Vec<f64> = welds
                        .iter()
                        .map(|w| w.joined.part.mesh.triangle_count() as f64)
                        .collect();
                    let mut fraction = vec![0.0; welds.len()];
                    for (w, f) in receiver {
                        fraction[w] = f;
                        let done: f64 = fraction.iter().zip(&tris).map(|(f, t)| f * t).sum();
                        progress(done / total);
                    }
                    out.recv().expect("the welds' results")
                })
            };
        let mut chains = chains.into_iter().collect::<Result<Vec<_>, _>>()?;
        self.rebalance(targets, &mut chains, &mut lods.notes, &|w, t| {
            simplify(&self.welds[w], t, &mut |_| {})
        })?;
        for (weld, chain) in self.welds.iter().zip(chains) {
            let joined = &weld.joined;
            for (lod, &t) in chain.iter().zip(targets) {
                if let Some(note) = self.short_stop(&joined.members, lod, t) {
                    lods.notes.push(note);
                }
            }
            if let [alone] = joined.members[..] {
                lods.meshes[alone] = chain;
                lods.welds.push(Vec::new());
            } else {
                for lod in &chain {
                    for (&m, share) in joined.members.iter().zip(joined.split(lod)) {
                        lods.meshes[m].push(share);
                    }
                }
                lods.welds.push(chain);
            }
        }
        Ok(lods)
    }

    /// The triangles a weld is asked for at `target`: its meshes' shares, summed.
    fn share(&self, weld: usize, target: Target) -> usize {
        self.welds[weld]
            .joined
            .members
            .iter()
            .map(|&m| target.triangles(self.asset.parts[m].mesh.triangle_count()))
            .sum()
    }

    /// Hands the triangles of welds that stopped above their share of a level to the welds
    /// that reached theirs, which are simplified again (`simplify(weld, targets)`) to lower
    /// counts, so that the file as a whole meets the target: a mesh held up by its seams or
    /// folds must not make the file larger than asked. Each receiver gives up triangles in
    /// proportion to its count (a large mesh loses a little of its detail, a 4-triangle
    /// foot keeps its shape); a receiver that floors in turn hands on its part, over at
    /// most three rounds. Nothing changes under an error bound (the bound, not the count, is
    /// the promise there) or where every weld reached its share.
    fn rebalance(
        &self,
        targets: &[Target],
        chains: &mut [Vec<SkinnedMesh>],
        notes: &mut Vec<String>,
        simplify: &SimplifyWeld,
    ) -> Result<(), PlanError> {
        let welds = self.welds.len();
        if self.options.max_error.is_some() || welds < 2 {
            return Ok(());
        }
        let count =
            |chains: &[Vec<SkinnedMesh>], w: usize, level: usize| chains[w][level].triangle_count();
        // `asked[w][level]`: what weld `w` is asked for now (its share, then lowered).
        let mut asked: Vec<Vec<usize>> = (0..welds)
            .map(|w| targets.iter().map(|&t| self.share(w, t)).collect())
            .collect();
        let mut weld_targets: Vec<Vec<Target>> = vec![targets.to_vec(); welds];
        let want: Vec<usize> = (0..targets.len())
            .map(|level| (0..welds).map(|w| asked[w][level]).sum())
            .collect();
        let mut held = vec![vec![false; targets.len()]; welds];
        for _round in 0..3 {
            let mut changed = vec![false; welds];
            for level in 0..targets.len() {
                let want = want[level];
                let got: usize = (0..welds).map(|w| count(chains, w, level)).sum();
                if got <= want {
                    continue;
                }
                for w in 0..welds {
                    if count(chains, w, level) > asked[w][level] {
                        held[w][level] = true;
                    }
                }
                // A receiver keeps at least one triangle per primitive (the simplifier
                // never lets a part vanish).
                let floor = |w: usize| self.welds[w].joined.parts().len().max(1);
                let receivers: Vec<usize> = (0..welds)
                    .filter(|&w| !held[w][level] && count(chains, w, level) > floor(w))
                    .collect();
                // Given in pairs: an interior collapse removes two triangles, so asking a
                // mesh for one fewer takes two, and spreading single triangles over many
                // meshes would overshoot.
                let room: Vec<usize> = receivers
                    .iter()
                    .map(|&w| (count(chains, w, level) - floor(w)) / 2)
                    .collect();
                let pairs = (got - want).div_ceil(2).min(room.iter().sum());
                for (&w, give) in receivers.iter().zip(apportion(pairs, &room)) {
                    let give = 2 * give;
                    if give > 0 {
                        asked[w][level] = count(chains, w, level) - give;
                        weld_targets[w][level] = Target::Triangles(asked[w][level]);
                        changed[w] = true;
                    }
                }
            }
            let again: Vec<usize> = (0..welds).filter(|&w| changed[w]).collect();
            if again.is_empty() {
                break;
            }
            let redone: Vec<Result<Vec<SkinnedMesh>, PlanError>> = again
                .par_iter()
                .map(|&w| simplify(w, &weld_targets[w]))
                .collect();
            for (&w, chain) in again.iter().zip(redone) {
                chains[w] = chain?;
            }
        }
        for (level, &target) in targets.iter().enumerate() {
            let lowered: Vec<usize> = (0..welds)
                .filter(|&w| weld_targets[w][level] != target)
                .collect();
            if lowered.is_empty() || !(0..welds).any(|w| held[w][level]) {
                continue;
            }
            let want = want[level];
            let got: usize = (0..welds).map(|w| count(chains, w, level)).sum();
            let members: Vec<usize> = lowered
                .iter()
                .flat_map(|&w| self.welds[w].joined.members.iter().copied())
                .collect();
            let which = if members.len() <= 3 {
                weld_label(self.asset, &members)
            } else {
                format!("{} other meshes", members.len())
            };
            let level = if targets.len() > 1 {
                format!("level {}: ", level + 1)
            } else {
                String::new()
            };
            notes.push(format!(
                "{level}{which} went below their share to make up for the meshes that stopped above theirs: {got} triangles for the {want} asked"
            ));
        }
        Ok(())
    }

    /// Says so when a mesh, or a weld, stopped well above its share of the target: the file
    /// is then larger than asked, and the user should know which mesh holds it up and why.
    /// (Within a weld the meshes share one budget, so one may keep more than its own share
    /// while another keeps less; only the weld's total is a promise. Where one of them is
    /// held up, the others stop where they would be no worse than simplified alone:
    /// `skinlod::simplify_parts_chain`.)
    fn short_stop(&self, members: &[usize], out: &SkinnedMesh, target: Target) -> Option<String> {
        let asset = self.asset;
        let n: usize = members
            .iter()
            .map(|&m| asset.parts[m].mesh.triangle_count())
            .sum();
        let want: usize = members
            .iter()
            .map(|&m| target.triangles(asset.parts[m].mesh.triangle_count()))
            .sum();
        // A collapse removes one or two triangles, so stopping one or two above is on target.
        if self.options.max_error.is_some() || out.triangle_count() <= want + 2 {
            return None;
        }
        let (together, or_worse) = if members.len() > 1 {
            (
                " (simplified together: they share a border)",
                ", or make one of them worse than it would be simplified on its own",
            )
        } else {
            ("", "")
        };
        let why = match self.options.seams {
            Seams::Keep => "tear a border, a UV or normal seam or a material border (`--seams price` lets seams be crossed at a price)",
            Seams::Price => "tear a border or a UV island open, pinch the surface into a non-manifold one",
        };
        Some(format!(
            "{}{together}: stopped at {} triangles of {n} (asked for {want}): every collapse left would {why}, or fold a triangle over{or_worse}",
            weld_label(asset, members),
            out.triangle_count()
        ))
    }
}

/// How much more of the surface a refit may leave with its texture moved (by more than
/// [`skinlod::metric::texcoord::MOVED_THRESHOLD`]) than the collapses' own positions did,
/// before the level keeps those instead: twice their share plus half a percent of the
/// surface.
///
/// The refit slides vertices along the surface to fit its shape. A vertex on a UV seam that
/// slides off the original's seam takes the seam with it, and the texture on either side
/// then comes from the wrong island; fitting the coordinates cannot undo that. On the shared
/// models at 0.5, 0.25, 0.1 and 0.05 this happened on Fox at 0.5 alone: 1.44% of the surface
/// moved after the refit, 0.20% without it, whose shape (0.222% held-out RMS against 0.168%)
/// is still ahead of every peer's. At 0.25 the refit moves 4.9% against 4.0% and takes the
/// shape from 0.62% to 0.43%: a trade worth keeping, which the factor keeps.
pub const REFIT_TEXTURE_SLACK: (f64, f64) = (2.0, 0.005);

/// Fits `level`'s texture coordinate pairs `pairs` to `original`'s
/// ([`skinlod::texcoord_fit::fit_texcoords`]); given `before`, the level as the collapses
/// left it ahead of a refit, keeps that one instead (its coordinates fitted alike) when the
/// refitted level moves the texture on more of the surface than `before` does, beyond
/// [`REFIT_TEXTURE_SLACK`] ([`skinlod::texcoord_fit::moved_share`], on samples neither fit
/// chose by).
fn fit_texture(
    original: &SkinnedMesh,
    before: Option<&SkinnedMesh>,
    level: &mut SkinnedMesh,
    pairs: &[usize],
) {
    use skinlod::texcoord_fit::{fit_texcoords, moved_share, TexcoordFitOptions};
    let fit = TexcoordFitOptions::default();
    fit_texcoords(original, level, pairs, &fit);
    let Some(before) = before else { return };
    if pairs.is_empty() || before.positions == level.positions {
        return;
    }
    // Most levels stop here: a share within the slack cannot exceed another by more.
    let (factor, slack) = REFIT_TEXTURE_SLACK;
    let refitted = moved_share(original, level, pairs, &fit);
    if refitted <= slack {
        return;
    }
    if refitted > factor * moved_share(original, before, pairs, &fit) + slack {
        let mut kept = before.clone();
        fit_texcoords(original, &mut kept, pairs, &fit);
        *level = kept;
    }
}

/// Splits `total` into integers in proportion to `weights`, each at most its weight, summing
/// to `total` (when the weights allow): the largest remainders round up, ties to the
/// larger weight, then to the earlier index, so the split is deterministic.
fn apportion(total: usize, weights: &[usize]) -> Vec<usize> {
    let sum: usize = weights.iter().sum();
    if sum == 0 {
        return vec![0; weights.len()];
    }
    let total = total.min(sum);
    let mut out: Vec<usize> = weights.iter().map(|&w| total * w / sum).collect();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    // Remainders compared exactly: (total * w) mod sum.
    order.sort_by_key(|&i| {
        (
            std::cmp::Reverse(total * weights[i] % sum),
            std::cmp::Reverse(weights[i]),
            i,
        )
    });
    // Fewer units are left than weights with a remainder, and each of those is below its
    // weight (a remainder means `total < sum`), so one pass in that order places them all.
    let left = total - out.iter().sum::<usize>();
    for &i in order.iter().take(left) {
        out[i] += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{apportion, fit_texture};
    use glam::DVec3;
    use skinlod::{Attributes, Influences, SkinnedMesh};

    /// An `n` x `n` grid over the unit square, cut at x = 1/2 into two UV islands whose
    /// coordinates are half the position, the right one offset by 10 (one material).
    fn two_islands(n: u32) -> SkinnedMesh {
        let side = n + 1;
        let mut positions = Vec::new();
        for j in 0..side {
            for i in 0..side {
                positions.push(DVec3::new(i as f64 / n as f64, j as f64 / n as f64, 0.0));
            }
        }
        let (mut wedge_vertex, mut values, mut triangles) = (Vec::new(), Vec::new(), Vec::new());
        let mut wedges = std::collections::HashMap::new();
        for j in 0..n {
            for i in 0..n {
                let island = u32::from(2 * i >= n);
                let quad = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)].map(|(a, b)| {
                    let v = b * side + a;
                    *wedges.entry((v, island)).or_insert_with(|| {
                        let p = positions[v as usize];
                        wedge_vertex.push(v);
                        values.extend([0.5 * p.x as f32 + 10.0 * island as f32, 0.5 * p.y as f32]);
                        wedge_vertex.len() as u32 - 1
                    })
                });
                triangles.push([quad[0], quad[1], quad[2]]);
                triangles.push([quad[0], quad[2], quad[3]]);
            }
        }
        SkinnedMesh {
            influences: vec![Influences::from_pairs([(0, 1.0)]); positions.len()],
            positions,
            bone_count: 1,
            wedge_vertex,
            attributes: Attributes { dim: 2, values },
            triangle_group: vec![0; triangles.len()],
            triangles,
        }
    }

    #[test]
    fn a_refit_that_slides_a_seam_is_dropped_and_one_inside_an_island_kept() {
        let original = two_islands(8);
        // The seam slid by half a quad: the left island's triangles now cover a strip of
        // the right one's texture (6% of the surface), which no fit of the coordinates
        // undoes.
        let mut slid = original.clone();
        for p in &mut slid.positions {
            if (p.x - 0.5).abs() < 1e-9 && p.y > 0.0 && p.y < 1.0 {
                p.x += 0.5 / 8.0;
            }
        }
        let mut level = slid.clone();
        fit_texture(&original, Some(&original), &mut level, &[0]);
        assert_eq!(
            level.positions, original.positions,
            "the slid seam was kept"
        );
        // Without the positions before the refit there is nothing to go back to.
        let mut alone = slid.clone();
        fit_texture(&original, None, &mut alone, &[0]);
        assert_eq!(alone.positions, slid.positions);
        // A vertex slid inside the left island moves no texture once its coordinates follow.
        let mut inside = original.clone();
        inside.positions[8 + 1 + 2] += DVec3::new(0.3 / 8.0, 0.2 / 8.0, 0.0);
        let mut level = inside.clone();
        fit_texture(&original, Some(&original), &mut level, &[0]);
        assert_eq!(
            level.positions, inside.positions,
            "a harmless refit was dropped"
        );
    }

    #[test]
    fn apportion_is_proportional_and_exact() {
        assert_eq!(apportion(9, &[36, 22, 4, 4]), vec![5, 3, 1, 0]);
        assert_eq!(apportion(0, &[3, 4]), vec![0, 0]);
        assert_eq!(apportion(5, &[0, 0]), vec![0, 0]);
        assert_eq!(apportion(10, &[2, 3]), vec![2, 3]);
        assert_eq!(apportion(3, &[1, 1, 1, 1]), vec![1, 1, 1, 0]);
    }

    proptest::proptest! {
        #[test]
        fn apportion_sums_and_stays_within_weights(
            total in 0usize..200,
            weights in proptest::collection::vec(0usize..60, 1..12),
        ) {
            let out = apportion(total, &weights);
            let sum: usize = weights.iter().sum();
            proptest::prop_assert_eq!(out.iter().sum::<usize>(), total.min(sum));
            for (o, w) in out.iter().zip(&weights) {
                proptest::prop_assert!(o <= w);
                // Within one of the exact proportion.
                let exact = total.min(sum) as f64 * *w as f64 / sum.max(1) as f64;
                proptest::prop_assert!((*o as f64 - exact).abs() < 1.0 + 1e-9);
            }
        }
    }
}
