//! Edge-collapse simplification driven by per-pose quadrics, in stages as in meshoptimizer's
//! simplifier, one file each:
//!
//! 1. `engine.rs` builds the weld-level adjacency (vertex -> triangles) and the posed
//!    positions for the flip test; `quadrics.rs` the per-pose area-weighted face quadrics plus
//!    constraint planes along borders and attribute seams; `kinds.rs` classifies every vertex.
//! 2. Every edge is evaluated ([`crate::solve`]) in parallel and pushed on a min-heap keyed by
//!    its cost `E(v, alpha)`, in the direction and with the placement the vertex kinds allow.
//! 3. The cheapest edge is popped, re-evaluated (its cost may be stale), checked against the
//!    error bound, the triangle budget of a mesh made of parts (`budget.rs`) and topology
//!    safety (`safety.rs`), and collapsed; the edges around the merged vertex are re-evaluated.
//!
//! ## Vertex kinds
//!
//! A vertex is *interior*, or *constrained* when it lies on a border edge or an attribute
//! seam, or *locked* where the surface is not a manifold. Interior vertices move freely, an
//! interior vertex collapses exactly onto a constrained one, constrained vertices move only
//! along their border or seam, locked ones never; `kinds.rs` states the rules in full above
//! the table that encodes them.
//!
//! ## Safety
//!
//! A collapse is refused when it breaks the link condition (would make the surface
//! non-manifold), would create a duplicate triangle, flips or degenerates a triangle in any
//! example pose (the static baseline checks only the bind pose, as rest-pose tools do), or
//! would remove the last triangle of a part.

mod budget;
mod connectivity;
mod engine;
mod kinds;
mod options;
mod quadrics;
mod queue;
mod safety;

use crate::{Error, Pose, SkinnedMesh};
use budget::Goal;
use engine::Engine;
use glam::DVec3;
use options::{check_options, check_targets};
pub use options::{Method, Seams, SimplifyOptions, Target};
use std::ops::Range;

/// Simplifies `mesh` against the example poses `poses` down to `target`.
///
/// `poses` are the fit poses; an empty slice means the bind pose only. The static method
/// ignores them (it sees the bind pose only, by definition).
pub fn simplify(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    target: Target,
    options: &SimplifyOptions,
) -> Result<SkinnedMesh, Error> {
    Ok(simplify_chain(mesh, poses, &[target], options)?.remove(0))
}

/// Simplifies once through a decreasing list of targets, returning one mesh per target: a LOD
/// chain in a single pass, each level a further simplification of the previous one.
pub fn simplify_chain(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    targets: &[Target],
    options: &SimplifyOptions,
) -> Result<Vec<SkinnedMesh>, Error> {
    simplify_chain_with_progress(mesh, poses, targets, options, &mut |_| {})
}

/// [`simplify_chain`] that reports progress as a fraction in `[0, 1]` while it works.
pub fn simplify_chain_with_progress(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    targets: &[Target],
    options: &SimplifyOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<SkinnedMesh>, Error> {
    simplify_parts_chain(mesh, poses, &[], targets, options, progress)
}

/// [`simplify_chain_with_progress`] for a mesh made of parts, e.g. the input meshes of a
/// [`crate::join::JoinedMesh`]: `parts` are disjoint ranges of triangle groups covering all of
/// the mesh's groups (empty: one part, the whole mesh).
///
/// The parts share one budget per level, allocated by error as the groups of one mesh are
/// (so a part may keep more or fewer than its own share, and borders between parts stay
/// shared), and no part loses its last triangle. A part that its borders and seams hold above
/// its own share (a ratio of its own triangles; a triangle count spread in proportion to the
/// parts' sizes) does not push the others below theirs: a first pass simplifies every part to
/// its own share to find out how far each can go, and the budget grows by what the parts are
/// held up. That costs a second simplification, for meshes of several parts only.
///
/// Nor does a held-up part crush its neighbours: where they meet, the border keeps the held
/// part's vertices, so a neighbour brought down to its share must spend its triangles on that
/// border and loses its inside (a face welded to a head its UV seams hold). At a level where
/// some part is held up, every part is also simplified alone, as if cut from the others, to
/// its share, and in the shared pass no collapse of a part costs more than the costliest one
/// it needed alone: the part then stops above its share rather than end up worse than it
/// would as a separate mesh (the level is short of its target, as it is for the held part).
pub fn simplify_parts_chain(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    parts: &[Range<u32>],
    targets: &[Target],
    options: &SimplifyOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<SkinnedMesh>, Error> {
    simplify_parts_chain_reviewed(mesh, poses, parts, targets, options, progress, None)
}

/// What [`simplify_parts_chain_reviewed`] calls after refitting each level: the level as the
/// collapses left it, and as refitted, which the caller may keep, edit or replace.
pub type RefitReview<'a> = dyn FnMut(&SkinnedMesh, &mut SkinnedMesh) + 'a;

/// [`simplify_parts_chain`], with `review`, if any, called on every level right after its
/// refit (in the order of `targets`; never when the options make no refit). Without one, no
/// copy of a level is kept.
///
/// The refit is judged here on shape alone, in the fit poses. A caller that also knows what
/// the mesh's attributes mean can judge it on those: skinlod-gltf refits the texture
/// coordinates to the refitted positions and keeps the collapses' positions where the refit
/// moved the texture more than they did (a vertex slid off a UV seam smears the texture on
/// either side of it, which no fit of the coordinates undoes).
pub fn simplify_parts_chain_reviewed(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    parts: &[Range<u32>],
    targets: &[Target],
    options: &SimplifyOptions,
    progress: &mut dyn FnMut(f64),
    mut review: Option<&mut RefitReview>,
) -> Result<Vec<SkinnedMesh>, Error> {
    check_targets(targets)?;
    let simplifier = Simplifier::with_parts(mesh, poses, parts, options)?;
    let refitting = options.method == Method::Articulated && options.refit.iterations > 0;
    let levels = |progress: &mut dyn FnMut(f64)| {
        collapse_levels(simplifier, mesh, poses, parts, targets, options, progress)
    };
    if !refitting {
        let out = levels(progress)?;
        progress(1.0);
        return Ok(out.into_iter().map(|m| m.expect("every level")).collect());
    }
    // After every level is made: the next level continues from the collapses' own positions,
    // so the refit of one level never steers the next one's collapses. The original's side
    // of the refit does not depend on the levels: it is prepared while the collapses run,
    // which leave a core idle (one mesh's collapses are one sequence), and serves every level
    // it suits (a mesh small enough: PREPARE_ALONGSIDE). The result is the same as preparing
    // it after them.
    let refit_poses = refit_poses(mesh, poses, options);
    let prepare = || crate::refit::Prepared::new(mesh, &refit_poses, &options.refit);
    let (mut out, prepared) = if mesh.triangle_count() * refit_poses.len() <= PREPARE_ALONGSIDE {
        let mut prepared = None;
        let levels = rayon::in_place_scope(|scope| {
            scope.spawn(|_| prepared = Some(prepare()));
            levels(progress)
        });
        (levels?, prepared.expect("prepared in the scope"))
    } else {
        // A large mesh: its collapses' memory is freed first.
        let out = levels(progress)?;
        (out, prepare())
    };
    for level in out.iter_mut().flatten() {
        let before = review.is_some().then(|| level.clone());
        crate::refit::refit_prepared(&prepared, level, &options.refit);
        if let (Some(review), Some(before)) = (review.as_deref_mut(), &before) {
            review(before, level);
        }
    }
    progress(1.0);
    Ok(out.into_iter().map(|m| m.expect("every level")).collect())
}

/// Most triangles times refit poses whose original [`simplify_parts_chain`] prepares for the
/// refit while the collapses run. The prepared original (posed in every pose, with its BVHs
/// and samples: about 180 bytes per triangle and pose) then shares the peak with the
/// collapses' own memory instead of following it, so a larger mesh prepares it after them:
/// at most about 128 MB more at the peak, for the meshes whose refit is a large share of
/// their time (Michelle, 28,106 triangles in 8 poses and the bind pose; BrainStem's 61,666).
const PREPARE_ALONGSIDE: usize = 700_000;

/// The collapses of [`simplify_parts_chain`]: every level of `targets` (indexed as they
/// are), without the refit.
fn collapse_levels(
    mut simplifier: Simplifier,
    mesh: &SkinnedMesh,
    poses: &[Pose],
    parts: &[Range<u32>],
    targets: &[Target],
    options: &SimplifyOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<Option<SkinnedMesh>>, Error> {
    let first = simplifier.triangle_count();
    let mut order: Vec<usize> = (0..targets.len()).collect();
    let mut counts: Vec<usize> = targets
        .iter()
        .map(|&t| simplifier.goals(t).iter().sum())
        .collect();
    // Levels are produced coarsening, whatever order they were asked in.
    order.sort_by_key(|&i| std::cmp::Reverse(counts[i]));
    let two_passes = parts.len() > 1;
    let passes = if two_passes { 2.0 } else { 1.0 };
    let mut caps: Vec<Option<Vec<f64>>> = vec![None; targets.len()];
    if two_passes {
        let last = counts.iter().copied().min().unwrap_or(first).min(first);
        let span = (first - last).max(1) as f64;
        let levels = budget::plan_levels(
            &mut simplifier,
            mesh,
            parts,
            targets,
            &order,
            options,
            &mut |live| {
                progress(((first - live.min(first)) as f64 / span / passes).clamp(0.0, 0.5));
            },
        )?;
        counts = levels.counts;
        caps = levels.caps;
        simplifier = Simplifier::with_parts(mesh, poses, parts, options)?;
    }
    let last = counts.iter().copied().min().unwrap_or(first).min(first);
    let span = (first - last).max(1) as f64;
    let base = if two_passes { 0.5 } else { 0.0 };
    let mut out: Vec<Option<SkinnedMesh>> = vec![None; counts.len()];
    for &i in &order {
        let target = if two_passes {
            Target::Triangles(counts[i])
        } else {
            targets[i]
        };
        simplifier.engine.budget.set_caps(caps[i].take());
        out[i] = Some(simplifier.simplify_to(target, &mut |live| {
            let f = (first - live.min(first)) as f64 / span;
            progress((base + f / passes).clamp(0.0, 1.0));
        }));
    }
    Ok(out)
}

/// A simplification in progress, for LOD chains and for callers that want to time or inspect
/// each level: every call to [`Simplifier::simplify_to`] continues from the previous level.
pub struct Simplifier {
    engine: Engine,
}

impl Simplifier {
    /// Prepares the quadrics of every fit pose and the queue of candidate collapses (the
    /// expensive setup, done in parallel). `poses` empty means the bind pose only.
    pub fn new(
        mesh: &SkinnedMesh,
        poses: &[Pose],
        options: &SimplifyOptions,
    ) -> Result<Self, Error> {
        Simplifier::with_parts(mesh, poses, &[], options)
    }

    /// [`Simplifier::new`] for a mesh of parts, disjoint ranges of triangle groups covering
    /// all of them (see [`simplify_parts_chain`]; empty means one part):
    /// [`Simplifier::simplify_to`] then shares each level's budget among the parts,
    /// [`Simplifier::simplify_each_to`] takes each part to its own share.
    pub fn with_parts(
        mesh: &SkinnedMesh,
        poses: &[Pose],
        parts: &[Range<u32>],
        options: &SimplifyOptions,
    ) -> Result<Self, Error> {
        mesh.validate()?;
        check_options(mesh, poses, options)?;
        let part_of_group = budget::part_of_group(mesh, parts)?;
        let fit = fit_poses(mesh, poses, options);
        let engine = Engine::new(mesh, fit, &part_of_group, parts.len().max(1), options);
        Ok(Simplifier { engine })
    }

    /// The triangle count `target` asks of each part (one entry without parts): a ratio of
    /// each part's input triangles, or a count spread in proportion to them (largest
    /// remainders first, so the shares add up to the count).
    pub fn goals(&self, target: Target) -> Vec<usize> {
        self.engine.budget.shares(target)
    }

    /// Triangles left now.
    pub fn triangle_count(&self) -> usize {
        self.engine.live_triangles()
    }

    /// True when the last call stopped short of its target: the error bound was reached or no
    /// valid collapse was left.
    pub fn is_exhausted(&self) -> bool {
        self.engine.exhausted
    }

    /// The collapse the queue would consider for edge `{x, y}` in the current mesh: the
    /// vertex removed, the vertex kept, and the merged vertex with the cost the queue orders
    /// by. `None` when the vertex kinds forbid the collapse. For tests and diagnostics.
    pub fn candidate(&mut self, x: u32, y: u32) -> Option<(u32, u32, crate::solve::Candidate)> {
        self.engine
            .evaluate(x, y)
            .map(|c| (c.remove, c.keep, c.candidate))
    }

    /// Collapses until `target` is met (a ratio refers to the input's non-degenerate
    /// triangles) and returns the mesh at that level; parts share the budget, each kept from
    /// vanishing. `progress` receives the live triangle count now and then.
    pub fn simplify_to(&mut self, target: Target, progress: &mut dyn FnMut(usize)) -> SkinnedMesh {
        let total = self.goals(target).iter().sum();
        self.engine.run(Goal::Total(total), progress);
        self.engine.extract()
    }

    /// Collapses until every part is at its own share of `target` ([`Simplifier::goals`]),
    /// or held above it: collapses that would remove triangles of finished parts only are
    /// passed over (they are considered again at the next level). Without parts, the same as
    /// [`Simplifier::simplify_to`].
    pub fn simplify_each_to(
        &mut self,
        target: Target,
        progress: &mut dyn FnMut(usize),
    ) -> SkinnedMesh {
        let goals = self.goals(target);
        self.engine.run(Goal::PerPart(goals), progress);
        self.engine.extract()
    }

    /// Live triangles of each part (one entry without parts).
    pub fn part_triangle_counts(&self) -> Vec<usize> {
        self.engine.budget.part_live().to_vec()
    }

    /// The poses the quadrics were built in.
    fn fit_poses(&self) -> &[Pose] {
        &self.engine.poses
    }

    /// The largest cost of any collapse applied so far.
    fn costliest_applied(&self) -> f64 {
        self.engine.costliest_applied
    }
}

/// The poses the quadrics are built in: the bind pose alone for the static method, without
/// poses, or for rigidly segmented skinning; otherwise `poses`, plus the bind pose if asked
/// for and missing.
fn fit_poses(mesh: &SkinnedMesh, poses: &[Pose], options: &SimplifyOptions) -> Vec<Pose> {
    if options.method == Method::Static
        || poses.is_empty()
        || (options.reduce_rigid && is_rigidly_segmented(mesh, poses))
    {
        vec![Pose::bind(mesh.bone_count)]
    } else {
        refit_poses(mesh, poses, options)
    }
}

/// The poses a level is refitted in: the fit poses as given, plus the bind pose if asked for
/// and missing. Unlike the quadrics, never the bind pose alone for rigid skinning: a LOD
/// triangle may span two bones, which only the poses themselves show.
fn refit_poses(mesh: &SkinnedMesh, poses: &[Pose], options: &SimplifyOptions) -> Vec<Pose> {
    let mut fit = poses.to_vec();
    if fit.is_empty() || (options.include_bind_pose && !fit.iter().any(Pose::is_bind)) {
        fit.push(Pose::bind(mesh.bone_count));
    }
    fit
}

/// True when every triangle lies on a single bone with weight one and every pose moves the
/// bones rigidly (up to one uniform scale per pose). Each posed quadric is then the bind-pose quadric moved rigidly, so every
/// pose-aware error is a fixed multiple of the bind-pose error and all methods make the same
/// collapses (the paper's method reduces to QEM). Using the bind pose alone gives exactly that
/// result, without the rounding noise of summing poses, and faster.
fn is_rigidly_segmented(mesh: &SkinnedMesh, poses: &[Pose]) -> bool {
    let single = |v: u32| {
        let inf = &mesh.influences[v as usize];
        (inf.len() == 1).then(|| inf.0[0].0)
    };
    let mut used = vec![false; mesh.bone_count];
    for t in 0..mesh.triangle_count() {
        let [a, b, c] = mesh.triangle_vertices(t);
        match (single(a), single(b), single(c)) {
            (Some(x), Some(y), Some(z)) if x == y && y == z => used[x as usize] = true,
            _ => return false,
        }
    }
    // Rigid up to one uniform scale per pose: each pose's error is then the bind error times
    // a constant, which does not change the order of collapses. The tolerance absorbs the
    // rounding of animation data stored as f32.
    poses.iter().all(|p| {
        let mut scale2: Option<f64> = None;
        p.skin.iter().zip(&used).filter(|(_, &u)| u).all(|(s, _)| {
            let m = s.matrix3;
            let g = m.transpose() * m;
            let s2 = *scale2.get_or_insert(g.x_axis.x);
            s2 > 0.0
                && m.determinant() > 0.0
                && (g - glam::DMat3::IDENTITY * s2)
                    .to_cols_array()
                    .iter()
                    .all(|x| x.abs() < 1e-4 * s2)
        })
    })
}

/// Bounding-box diagonal of a point set (0 for an empty set).
pub fn bbox_diagonal(points: &[DVec3]) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let (mut lo, mut hi) = (points[0], points[0]);
    for &p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (hi - lo).length()
}
