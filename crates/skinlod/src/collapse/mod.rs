//! Edge-collapse simplification driven by per-pose quadrics.
//!
//! The pipeline, in the order of the code below:
//!
//! 1. `State::new`: weld-level adjacency (vertex -> triangles), per-pose area-weighted face
//!    quadrics plus constraint planes along borders and attribute seams, posed positions for
//!    the flip test.
//! 2. Every edge is evaluated ([`crate::solve::solve_candidate`]) in parallel and pushed on a
//!    min-heap keyed by its cost `E(v, alpha)`.
//! 3. The cheapest edge is popped, re-evaluated (its cost may be stale), checked for
//!    topology safety and collapsed; the edges around the merged vertex are re-evaluated.
//!
//! ## Vertex kinds
//!
//! A vertex is *interior*, or *constrained* when it lies on a border edge (one triangle) or on
//! an attribute seam (its triangles use more than one wedge; material borders are seams because
//! groups never share wedges). The rules, as in meshoptimizer:
//!
//! * interior + interior: free placement;
//! * interior + constrained: the merged vertex stays exactly at the constrained one;
//! * constrained + constrained: only along a border or seam edge, and the merged vertex stays
//!   on that edge (so borders and seams move only along themselves); otherwise refused.
//!
//! Wedges are mapped through the triangles that share the edge: each wedge of the removed
//! vertex must map to exactly one wedge of the kept vertex. That rule alone forbids collapsing
//! across a seam and locks seam junctions, so no triangle ever straddles a seam.
//!
//! ## Safety
//!
//! A collapse is refused when it breaks the link condition (would make the surface
//! non-manifold), would create a duplicate triangle, or flips or degenerates a triangle in any
//! example pose (the static baseline checks only the bind pose, as rest-pose tools do).
//! Vertices on non-manifold edges are locked.

use crate::mesh::MeshArrays;
use crate::quadric::Quadric;
use crate::solve::{solve_candidate, EdgeProblem, Placement, SolveScratch, SolveSettings};
use crate::{Error, Influences, Pose, SkinnedMesh};
use glam::DVec3;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::ops::Range;

/// Which error model drives the collapses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Method {
    /// Rest-pose quadrics only, weights carried from the endpoint nearer the new position:
    /// what gltfpack, meshoptimizer and Blender's Decimate effectively do.
    Static,
    /// Quadrics of all example poses, position optimised with carried weights, no weight
    /// optimisation (Mohr & Gleicher 2003).
    Mohr,
    /// Landreneau & Schaefer 2009: position and weights optimised by alternation.
    #[default]
    Articulated,
}

impl Method {
    /// The method's name as used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Static => "static",
            Method::Mohr => "mohr",
            Method::Articulated => "articulated",
        }
    }

    /// All methods, baselines first.
    pub const ALL: [Method; 3] = [Method::Static, Method::Mohr, Method::Articulated];
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "static" => Ok(Method::Static),
            "mohr" => Ok(Method::Mohr),
            "articulated" => Ok(Method::Articulated),
            _ => Err(Error::InvalidOptions(format!(
                "unknown method '{s}' (expected static, mohr or articulated)"
            ))),
        }
    }
}

/// How far to simplify.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Stop at (at most) this many triangles.
    Triangles(usize),
    /// Stop at this fraction of the input's triangles (those with three distinct vertices;
    /// degenerate ones are dropped before simplifying).
    Ratio(f64),
}

impl Target {
    /// The triangle count this target asks of a mesh with `input` triangles.
    pub fn triangles(self, input: usize) -> usize {
        match self {
            Target::Triangles(n) => n,
            Target::Ratio(r) => (input as f64 * r).round() as usize,
        }
    }
}

/// Options of [`simplify`].
#[derive(Clone, Debug, PartialEq)]
pub struct SimplifyOptions {
    /// Error model.
    pub method: Method,
    /// Maximum nonzero influences per output vertex; 0 means unlimited. The articulated
    /// method solves for the best weights under the limit; the baselines carry weights that
    /// already satisfy it when the input does (input weights over the limit are truncated and
    /// renormalised first).
    pub max_influences: usize,
    /// Tikhonov weight pulling optimised weights towards the interpolated ones (relative to
    /// the weights Hessian's mean diagonal). Keeps the weights problem strictly convex when
    /// the example poses do not determine all weights, so that the weights are unique. The
    /// default, 1e-6, does only that: pulling harder towards the interpolated weights does
    /// not generalise better on held-out poses (measure it with skinlod-gltf's example
    /// `regularization`; its doc gives the figures).
    pub regularization: f64,
    /// Maximum position/weights alternations per candidate.
    pub iterations: usize,
    /// Error bound: stop before a collapse whose RMS distance to its planes (square root of
    /// the quadric error over the quadric weight) exceeds this fraction of the bind-pose
    /// bounding-box diagonal. `None` simplifies to the target only.
    pub max_error: Option<f64>,
    /// Weight of border and seam constraint planes relative to the face quadrics.
    pub border_weight: f64,
    /// Add the bind pose to the example poses when they do not contain it. The mesh was
    /// authored there and it sits in the middle of most motion, so fitting it too keeps
    /// positions from over-fitting the few extreme poses given (method.md: "the bind pose
    /// itself is a valid pose").
    pub include_bind_pose: bool,
    /// Recognise rigidly segmented skinning (every triangle on one bone, every pose rigid) and
    /// simplify it with the bind pose alone: the result is then exactly the static one, which
    /// is what the method reduces to mathematically, without the rounding noise of summing
    /// poses. Tests turn it off to check that reduction.
    pub reduce_rigid: bool,
    /// Weight of the point quadric that keeps triangles evenly sized in flat regions,
    /// relative to the face quadrics (0 disables it; see `fill_quadrics`).
    pub regularize_vertices: f64,
}

impl Default for SimplifyOptions {
    fn default() -> Self {
        SimplifyOptions {
            method: Method::Articulated,
            max_influences: 4,
            regularization: 1e-6,
            iterations: 4,
            max_error: None,
            border_weight: 1.0,
            regularize_vertices: 1e-3,
            reduce_rigid: true,
            include_bind_pose: true,
        }
    }
}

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
    check_targets(targets)?;
    let mut simplifier = Simplifier::with_parts(mesh, poses, parts, options)?;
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
        let goals: Vec<Vec<usize>> = targets.iter().map(|&t| simplifier.goals(t)).collect();
        let mut held = vec![false; targets.len()];
        for &i in &order {
            simplifier.simplify_each_to(targets[i], &mut |live| {
                progress(((first - live.min(first)) as f64 / span / passes).clamp(0.0, 0.5));
            });
            let live = simplifier.part_triangle_counts();
            // A collapse removes one or two triangles: that far above its goal, a part is
            // on target, not held up.
            held[i] = live.iter().zip(&goals[i]).any(|(&l, &g)| l > g + 2);
            counts[i] = live.iter().zip(&goals[i]).map(|(&l, &g)| l.max(g)).sum();
        }
        if held.iter().any(|&h| h) {
            let fit = &simplifier.state.poses;
            caps = alone_costs(mesh, fit, parts, &goals, &order, options)?
                .into_iter()
                .zip(&held)
                .map(|(c, &h)| h.then_some(c))
                .collect();
        }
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
        simplifier.state.caps = caps[i].take();
        out[i] = Some(simplifier.simplify_to(target, &mut |live| {
            let f = (first - live.min(first)) as f64 / span;
            progress((base + f / passes).clamp(0.0, 1.0));
        }));
    }
    progress(1.0);
    Ok(out.into_iter().map(|m| m.expect("every level")).collect())
}

/// For every level (indexed as `goals`, each part's share of it), the costliest collapse each
/// part needs to reach its share when simplified alone: the part's triangles cut from the
/// mesh, so that its borders with the other parts are open borders, with the poses `fit` the
/// whole mesh's simplifier uses (the same cost units, even where a part alone would be rigid
/// and the whole not). Levels run in `order`, coarsening.
fn alone_costs(
    mesh: &SkinnedMesh,
    fit: &[Pose],
    parts: &[Range<u32>],
    goals: &[Vec<usize>],
    order: &[usize],
    options: &SimplifyOptions,
) -> Result<Vec<Vec<f64>>, Error> {
    let alone_options = SimplifyOptions {
        include_bind_pose: false,
        reduce_rigid: false,
        ..options.clone()
    };
    let mut costs = vec![vec![0.0; parts.len()]; goals.len()];
    for (p, range) in parts.iter().enumerate() {
        let mut alone = Simplifier::new(&mesh.groups(range.clone()), fit, &alone_options)?;
        for &i in order {
            alone.simplify_to(Target::Triangles(goals[i][p]), &mut |_| {});
            costs[i][p] = alone.state.reached;
        }
    }
    Ok(costs)
}

/// A simplification in progress, for LOD chains and for callers that want to time or inspect
/// each level: every call to [`Simplifier::simplify_to`] continues from the previous level.
pub struct Simplifier {
    state: State,
    /// Live input triangles of each part.
    input_triangles: Vec<usize>,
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
        let part_of_group = part_of_group(mesh, parts)?;
        let fit: Vec<Pose> = if options.method == Method::Static
            || poses.is_empty()
            || (options.reduce_rigid && is_rigidly_segmented(mesh, poses))
        {
            vec![Pose::bind(mesh.bone_count)]
        } else {
            let mut fit = poses.to_vec();
            let bind = Pose::bind(mesh.bone_count);
            if options.include_bind_pose && !fit.iter().any(is_bind) {
                fit.push(bind);
            }
            fit
        };
        let state = State::new(mesh, fit, part_of_group, parts.len().max(1), options);
        Ok(Simplifier {
            input_triangles: state.part_live.clone(),
            state,
        })
    }

    /// The triangle count `target` asks of each part (one entry without parts): a ratio of
    /// each part's input triangles, or a count spread in proportion to them (largest
    /// remainders first, so the shares add up to the count).
    pub fn goals(&self, target: Target) -> Vec<usize> {
        let inputs = &self.input_triangles;
        match target {
            Target::Ratio(_) => inputs.iter().map(|&n| target.triangles(n)).collect(),
            Target::Triangles(n) => {
                let total: usize = inputs.iter().sum();
                if inputs.len() == 1 || total == 0 {
                    return inputs.iter().map(|_| n).collect();
                }
                let exact: Vec<f64> = inputs
                    .iter()
                    .map(|&m| n as f64 * m as f64 / total as f64)
                    .collect();
                let mut goals: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
                let mut order: Vec<usize> = (0..goals.len()).collect();
                order.sort_by(|&a, &b| {
                    let (ra, rb) = (exact[a] - exact[a].floor(), exact[b] - exact[b].floor());
                    rb.total_cmp(&ra).then(a.cmp(&b))
                });
                let short = n.saturating_sub(goals.iter().sum());
                for &p in order.iter().take(short) {
                    goals[p] += 1;
                }
                goals
            }
        }
    }

    /// Triangles left now.
    pub fn triangle_count(&self) -> usize {
        self.state.live_triangles()
    }

    /// True when the last call stopped short of its target: the error bound was reached or no
    /// valid collapse was left.
    pub fn is_exhausted(&self) -> bool {
        self.state.exhausted
    }

    /// The collapse the queue would consider for edge `{x, y}` in the current mesh: the
    /// vertex removed, the vertex kept, and the merged vertex with the cost the queue orders
    /// by. `None` when the vertex kinds forbid the collapse. For tests and diagnostics.
    pub fn candidate(&mut self, x: u32, y: u32) -> Option<(u32, u32, crate::solve::Candidate)> {
        self.state.evaluate(x, y).map(|p| (p.a, p.b, p.cand))
    }

    /// Collapses until `target` is met (a ratio refers to the input's non-degenerate
    /// triangles) and returns the mesh at that level; parts share the budget, each kept from
    /// vanishing. `progress` receives the live triangle count now and then.
    pub fn simplify_to(&mut self, target: Target, progress: &mut dyn FnMut(usize)) -> SkinnedMesh {
        let total = self.goals(target).iter().sum();
        self.state.run(Goal::Total(total), progress);
        self.state.extract()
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
        self.state.run(Goal::PerPart(goals), progress);
        self.state.extract()
    }

    /// Live triangles of each part (one entry without parts).
    pub fn part_triangle_counts(&self) -> Vec<usize> {
        self.state.part_live.clone()
    }
}

/// How far one level goes: a triangle count for the whole mesh, or one for each part.
enum Goal {
    Total(usize),
    PerPart(Vec<usize>),
}

/// The part of each triangle group (all 0 without parts), checking that the ranges are
/// disjoint and cover every group the mesh uses.
fn part_of_group(mesh: &SkinnedMesh, parts: &[Range<u32>]) -> Result<Vec<u32>, Error> {
    let groups = mesh
        .triangle_group
        .iter()
        .max()
        .map_or(0, |&g| g as usize + 1);
    if parts.is_empty() {
        return Ok(vec![0; groups]);
    }
    let mut part = vec![u32::MAX; groups];
    for (p, r) in parts.iter().enumerate() {
        for g in r.clone() {
            if let Some(slot) = part.get_mut(g as usize) {
                if *slot != u32::MAX {
                    return Err(Error::InvalidOptions(format!(
                        "parts {} and {p} both claim triangle group {g}",
                        *slot
                    )));
                }
                *slot = p as u32;
            }
        }
    }
    if let Some(t) = mesh
        .triangle_group
        .iter()
        .position(|&g| part[g as usize] == u32::MAX)
    {
        return Err(Error::InvalidOptions(format!(
            "triangle {t} is in group {}, which no part claims",
            mesh.triangle_group[t]
        )));
    }
    Ok(part)
}

fn check_targets(targets: &[Target]) -> Result<(), Error> {
    for t in targets {
        let ok = match *t {
            Target::Ratio(r) => r.is_finite() && (0.0..=1.0).contains(&r),
            Target::Triangles(_) => true,
        };
        if !ok {
            return Err(Error::InvalidOptions(format!(
                "target {t:?}: a ratio must be between 0 and 1"
            )));
        }
    }
    Ok(())
}

fn check_options(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    options: &SimplifyOptions,
) -> Result<(), Error> {
    for (j, p) in poses.iter().enumerate() {
        if p.skin.len() != mesh.bone_count {
            return Err(Error::InvalidPose(format!(
                "pose {j} has {} skin matrices, the mesh has {} bones",
                p.skin.len(),
                mesh.bone_count
            )));
        }
        for (k, s) in p.skin.iter().enumerate() {
            if !(s.matrix3.is_finite() && s.translation.is_finite()) {
                return Err(Error::InvalidPose(format!(
                    "pose {j} has a non-finite matrix for bone {k}"
                )));
            }
        }
    }
    if !(options.regularization >= 0.0 && options.regularization.is_finite()) {
        return Err(Error::InvalidOptions(
            "regularization must be finite and >= 0".into(),
        ));
    }
    if let Some(e) = options.max_error {
        if !(e >= 0.0) {
            return Err(Error::InvalidOptions("max_error must be >= 0".into()));
        }
    }
    Ok(())
}

/// A heap entry: an edge and the cost it had when its endpoints had these versions.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    cost: f64,
    a: u32,
    b: u32,
    va: u32,
    vb: u32,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // Reversed: BinaryHeap is a max-heap and we pop the cheapest. Ties are broken by the
        // vertex indices so the order, hence the output, is fully deterministic.
        o.cost
            .total_cmp(&self.cost)
            .then_with(|| o.a.cmp(&self.a))
            .then_with(|| o.b.cmp(&self.b))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// A collapse ready to apply: remove `a`, move `b` to the candidate.
struct Plan {
    a: u32,
    b: u32,
    cand: crate::solve::Candidate,
}

struct State {
    poses: Vec<Pose>,
    settings: SolveSettings,
    positions: Vec<DVec3>,
    weights: Vec<Influences>,
    /// `quadrics[v * J + j]` is `Q_v^j`.
    quadrics: Vec<Quadric>,
    /// `posed[v * J + j]`: posed position of v in pose j, for the flip test.
    posed: Vec<DVec3>,
    vertex_tris: Vec<Vec<u32>>,
    version: Vec<u32>,
    alive: Vec<bool>,
    locked: Vec<bool>,
    /// Cached [`State::compute_constrained`] of every vertex, refreshed around each collapse.
    constrained: Vec<bool>,
    triangles: Vec<[u32; 3]>,
    tri_alive: Vec<bool>,
    triangle_group: Vec<u32>,
    wedge_vertex: Vec<u32>,
    attr_dim: usize,
    attributes: Vec<f32>,
    bone_count: usize,
    /// The part of each triangle group, the live triangles of each part, and the goal of
    /// the current level (see [`simplify_parts_chain`]).
    part_of_group: Vec<u32>,
    part_live: Vec<usize>,
    goal: Goal,
    /// Whether this level passed over collapses because their part had met its goal: the
    /// next level, with lower goals, must consider them again.
    passed_over: bool,
    /// Whether the error bound stopped the simplification (for good, unlike running out of
    /// collapses while parts were passed over).
    bound_reached: bool,
    /// The current level's cost cap of each part, if any (see [`simplify_parts_chain`]):
    /// collapses that remove a triangle of a part and cost more than its cap are passed over.
    caps: Option<Vec<f64>>,
    /// The largest cost of any collapse applied so far.
    reached: f64,
    heap: BinaryHeap<Entry>,
    scratch: SolveScratch,
    /// Squared error bound in the units of `cost / weight`, if any.
    max_error2: Option<f64>,
    regularize: f64,
    exhausted: bool,
}

impl State {
    fn new(
        mesh: &SkinnedMesh,
        poses: Vec<Pose>,
        part_of_group: Vec<u32>,
        parts: usize,
        options: &SimplifyOptions,
    ) -> Self {
        let nv = mesh.vertex_count();
        let j = poses.len();
        let mut weights = mesh.influences.clone();
        if options.max_influences > 0 {
            for w in &mut weights {
                crate::influence::limit_influences(w, options.max_influences);
            }
        }
        // Triangles with a repeated vertex have no area and no orientation: drop them.
        let mut tri_alive: Vec<bool> = (0..mesh.triangle_count())
            .map(|t| {
                let v = mesh.triangle_vertices(t);
                v[0] != v[1] && v[1] != v[2] && v[0] != v[2]
            })
            .collect();
        let mut vertex_tris: Vec<Vec<u32>> = vec![Vec::new(); nv];
        for (t, alive) in tri_alive.iter().enumerate() {
            if *alive {
                for v in mesh.triangle_vertices(t) {
                    vertex_tris[v as usize].push(t as u32);
                }
            }
        }
        let posed: Vec<DVec3> = (0..nv)
            .into_par_iter()
            .flat_map_iter(|v| {
                let w = &weights[v];
                poses
                    .iter()
                    .map(move |p| p.skin_point(mesh.positions[v], w))
            })
            .collect();
        let live = tri_alive.iter().filter(|&&a| a).count();
        let mut part_live = vec![0usize; parts];
        for (t, &alive) in tri_alive.iter().enumerate() {
            if alive {
                part_live[part_of_group[mesh.triangle_group[t] as usize] as usize] += 1;
            }
        }
        let diag = bbox_diagonal(&mesh.positions);
        let mut s = State {
            poses,
            settings: SolveSettings {
                method: options.method,
                max_influences: options.max_influences,
                regularization: options.regularization,
                iterations: options.iterations,
            },
            positions: mesh.positions.clone(),
            weights,
            quadrics: vec![Quadric::default(); nv * j],
            posed,
            vertex_tris,
            version: vec![0; nv],
            alive: vec![true; nv],
            locked: vec![false; nv],
            constrained: vec![false; nv],
            triangles: mesh.triangles.clone(),
            tri_alive: std::mem::take(&mut tri_alive),
            triangle_group: mesh.triangle_group.clone(),
            wedge_vertex: mesh.wedge_vertex.clone(),
            attr_dim: mesh.attributes.dim,
            attributes: mesh.attributes.values.clone(),
            bone_count: mesh.bone_count,
            part_of_group,
            goal: Goal::Total(live),
            part_live,
            passed_over: false,
            bound_reached: false,
            caps: None,
            reached: 0.0,
            heap: BinaryHeap::new(),
            scratch: SolveScratch::default(),
            max_error2: options.max_error.map(|e| (e * diag) * (e * diag)),
            regularize: options.regularize_vertices,
            exhausted: false,
        };
        s.fill_quadrics(options.border_weight);
        s.lock_nonmanifold();
        let this = &s;
        let constrained: Vec<bool> = (0..nv as u32)
            .into_par_iter()
            .map(|v| this.compute_constrained(v))
            .collect();
        s.constrained = constrained;
        s.fill_heap();
        s
    }

    fn vertex_of(&self, w: u32) -> u32 {
        self.wedge_vertex[w as usize]
    }

    fn tri_vertices(&self, t: u32) -> [u32; 3] {
        let w = self.triangles[t as usize];
        [
            self.vertex_of(w[0]),
            self.vertex_of(w[1]),
            self.vertex_of(w[2]),
        ]
    }

    /// Face quadrics of every pose, and constraint planes along borders and seams.
    fn fill_quadrics(&mut self, border_weight: f64) {
        let j = self.poses.len();
        let nt = self.triangles.len();
        // Per-triangle quadrics are computed in parallel, then accumulated sequentially in
        // triangle order so that the sums do not depend on the thread count.
        let this = &*self;
        let per_tri: Vec<Quadric> = (0..nt)
            .into_par_iter()
            .flat_map_iter(|t| {
                let alive = this.tri_alive[t];
                let v = this.tri_vertices(t as u32);
                (0..j).map(move |pj| {
                    if !alive {
                        return Quadric::default();
                    }
                    let p = |k: usize| this.posed[v[k] as usize * j + pj];
                    Quadric::from_triangle(p(0), p(1), p(2))
                })
            })
            .collect();
        for t in 0..nt {
            if !self.tri_alive[t] {
                continue;
            }
            let v = self.tri_vertices(t as u32);
            for pj in 0..j {
                let q = per_tri[t * j + pj];
                for &vi in &v {
                    self.quadrics[vi as usize * j + pj] += q;
                }
            }
        }
        // Vertex regularisation: a faint point quadric at every vertex's own position, weighted
        // by a third of its triangles' area. On flat or ruled regions the plane quadrics are
        // zero or singular and every collapse ties; this term then prefers merging nearby
        // vertices with small areas, which keeps triangles evenly sized instead of growing fans
        // (and keeps the position solve well posed). Below a deviation of about
        // sqrt(regularize) times the edge length it is negligible next to the plane error.
        if self.regularize > 0.0 {
            let mut area = vec![0.0f64; self.positions.len()];
            for t in 0..nt {
                if self.tri_alive[t] {
                    let v = self.tri_vertices(t as u32);
                    for pj in 0..j {
                        let w = per_tri[t * j + pj].weight / 3.0;
                        for &vi in &v {
                            area[vi as usize] += w;
                        }
                    }
                }
            }
            for (v, &a) in area.iter().enumerate() {
                let w = self.regularize * a / j as f64;
                for pj in 0..j {
                    let p = self.posed[v * j + pj];
                    let q = &mut self.quadrics[v * j + pj];
                    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                        let mut pq = Quadric::from_plane(axis, -axis.dot(p), w);
                        // The point term must not count as surface in the error bound.
                        pq.weight = 0.0;
                        *q += pq;
                    }
                }
            }
        }
        if border_weight <= 0.0 {
            return;
        }
        // Constraint planes: through a border or seam edge, perpendicular to its triangle, so
        // moving the edge sideways costs as much as it would if the surface continued.
        for t in 0..nt {
            if !self.tri_alive[t] {
                continue;
            }
            let v = self.tri_vertices(t as u32);
            let w = self.triangles[t];
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                let (wa, wb) = (w[k], w[(k + 1) % 3]);
                let others = self.edge_triangles(a, b);
                let factor = match others.len() {
                    1 => border_weight,
                    2 => {
                        let o = if others[0] == t as u32 {
                            others[1]
                        } else {
                            others[0]
                        };
                        let ow = self.triangles[o as usize];
                        let ov = self.tri_vertices(o);
                        let same = |x: u32, wx: u32| (0..3).any(|i| ov[i] == x && ow[i] == wx);
                        if same(a, wa) && same(b, wb) {
                            continue;
                        }
                        // Each side of a seam adds half of the plane.
                        0.5 * border_weight
                    }
                    _ => continue,
                };
                for pj in 0..j {
                    let p0 = self.posed[a as usize * j + pj];
                    let p1 = self.posed[b as usize * j + pj];
                    let p2 = self.posed[v[(k + 2) % 3] as usize * j + pj];
                    let e = p1 - p0;
                    let n = e.cross(p2 - p0);
                    let m = e.cross(n);
                    let len = m.length();
                    if !(len > 0.0) {
                        continue;
                    }
                    let m = m / len;
                    let q = Quadric::from_plane(m, -m.dot(p0), factor * e.length_squared());
                    self.quadrics[a as usize * j + pj] += q;
                    self.quadrics[b as usize * j + pj] += q;
                }
            }
        }
    }

    /// Live triangles containing both `a` and `b`.
    fn edge_triangles(&self, a: u32, b: u32) -> Vec<u32> {
        self.vertex_tris[a as usize]
            .iter()
            .copied()
            .filter(|&t| self.tri_vertices(t).contains(&b))
            .collect()
    }

    /// Locks vertices where the surface is not a manifold (edges of three or more triangles,
    /// or more than two border edges meeting): no collapse rule is safe there.
    fn lock_nonmanifold(&mut self) {
        let live: Vec<[u32; 3]> = (0..self.triangles.len())
            .filter(|&t| self.tri_alive[t])
            .map(|t| self.tri_vertices(t as u32))
            .collect();
        let counts = crate::topology::edge_counts(&live);
        let mut border_edges = vec![0u32; self.positions.len()];
        let mut keys: Vec<_> = counts.into_iter().collect();
        keys.sort_unstable();
        for ((a, b), n) in keys {
            if n > 2 {
                self.locked[a as usize] = true;
                self.locked[b as usize] = true;
            } else if n == 1 {
                border_edges[a as usize] += 1;
                border_edges[b as usize] += 1;
            }
        }
        for (v, &n) in border_edges.iter().enumerate() {
            if n > 2 {
                self.locked[v] = true;
            }
        }
    }

    /// Whether `v` lies on a border edge or an attribute seam.
    fn compute_constrained(&self, v: u32) -> bool {
        let tris = &self.vertex_tris[v as usize];
        let mut first_wedge = None;
        for &t in tris {
            let w = self.triangles[t as usize];
            for k in 0..3 {
                if self.vertex_of(w[k]) == v {
                    match first_wedge {
                        None => first_wedge = Some(w[k]),
                        Some(f) if f != w[k] => return true,
                        _ => {}
                    }
                }
            }
        }
        // Border: some edge (v, o) has a single triangle, i.e. o appears once around v.
        let mut others: Vec<u32> = Vec::with_capacity(2 * tris.len());
        for &t in tris {
            others.extend(self.tri_vertices(t).into_iter().filter(|&o| o != v));
        }
        others.sort_unstable();
        let mut i = 0;
        while i < others.len() {
            let mut j = i + 1;
            while j < others.len() && others[j] == others[i] {
                j += 1;
            }
            if j - i == 1 {
                return true;
            }
            i = j;
        }
        false
    }

    /// Whether edge (a, b) is a border edge or a seam edge.
    fn is_feature_edge(&self, a: u32, b: u32) -> bool {
        let tris = self.edge_triangles(a, b);
        if tris.len() != 2 {
            return tris.len() == 1;
        }
        let wedge = |t: u32, x: u32| {
            let w = self.triangles[t as usize];
            (0..3)
                .map(|k| w[k])
                .find(|&wk| self.vertex_of(wk) == x)
                .expect("vertex in triangle")
        };
        wedge(tris[0], a) != wedge(tris[1], a) || wedge(tris[0], b) != wedge(tris[1], b)
    }

    /// Decides direction and placement of the collapse of edge {x, y}: `Some((remove, keep,
    /// placement))`, or `None` when the kinds forbid it.
    fn orient(&self, x: u32, y: u32) -> Option<(u32, u32, Placement)> {
        if self.locked[x as usize] || self.locked[y as usize] {
            return None;
        }
        let (cx, cy) = (self.constrained[x as usize], self.constrained[y as usize]);
        match (cx, cy) {
            (false, false) => Some((x.max(y), x.min(y), Placement::Free)),
            (true, false) => Some((y, x, Placement::AtB)),
            (false, true) => Some((x, y, Placement::AtB)),
            (true, true) => {
                self.is_feature_edge(x, y)
                    .then_some((x.max(y), x.min(y), Placement::Segment))
            }
        }
    }

    fn evaluate(&mut self, x: u32, y: u32) -> Option<Plan> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let plan = self.evaluate_with(x, y, &mut scratch);
        self.scratch = scratch;
        plan
    }

    /// The collapse of edge {x, y} as `orient` allows it, with its best merged vertex,
    /// solved with the caller's scratch buffers (one per thread when filling the heap).
    fn evaluate_with(&self, x: u32, y: u32, scratch: &mut SolveScratch) -> Option<Plan> {
        let (a, b, placement) = self.orient(x, y)?;
        let j = self.poses.len();
        let (ai, bi) = (a as usize, b as usize);
        let problem = EdgeProblem {
            pa: self.positions[ai],
            pb: self.positions[bi],
            wa: &self.weights[ai],
            wb: &self.weights[bi],
            qa: &self.quadrics[ai * j..(ai + 1) * j],
            qb: &self.quadrics[bi * j..(bi + 1) * j],
            poses: &self.poses,
            placement,
        };
        let cand = solve_candidate(&problem, &self.settings, scratch);
        Some(Plan { a, b, cand })
    }

    /// All live edges, each once, in a deterministic order.
    fn all_edges(&self) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(self.live_triangles() * 3 / 2);
        for t in 0..self.triangles.len() {
            if !self.tri_alive[t] {
                continue;
            }
            let v = self.tri_vertices(t as u32);
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b)));
            }
        }
        edges.sort_unstable();
        edges.dedup();
        edges
    }

    fn fill_heap(&mut self) {
        let edges = self.all_edges();
        let this = &*self;
        let entries: Vec<Option<Entry>> = edges
            .par_iter()
            .map_init(SolveScratch::default, |scratch, &(x, y)| {
                let p = this.evaluate_with(x, y, scratch)?;
                Some(this.entry(p.a, p.b, p.cand.cost))
            })
            .collect();
        self.heap = entries.into_iter().flatten().collect();
    }

    fn entry(&self, a: u32, b: u32, cost: f64) -> Entry {
        Entry {
            cost,
            a,
            b,
            va: self.version[a as usize],
            vb: self.version[b as usize],
        }
    }

    /// Collapses until the mesh (or, for [`Goal::PerPart`], every part) is at its goal, the
    /// error bound is reached, or no valid collapse is left.
    fn run(&mut self, goal: Goal, progress: &mut dyn FnMut(usize)) {
        let several = matches!(&goal, Goal::PerPart(g) if g.len() > 1);
        self.goal = goal;
        if self.passed_over {
            // The last level dropped the collapses of parts that had met their goals or their
            // cost caps; with lower goals and higher caps they may be wanted now.
            self.passed_over = false;
            self.exhausted = self.bound_reached;
            if !self.exhausted {
                self.fill_heap();
            }
        }
        let mut since_report = 0usize;
        let mut rebuilt_without_progress = false;
        while self.above_goal() && !self.exhausted {
            let Some(e) = self.heap.pop() else {
                // Edges refused earlier may have become valid as their neighbourhood changed:
                // one fresh pass over all edges before giving up.
                if rebuilt_without_progress {
                    self.exhausted = true;
                    break;
                }
                rebuilt_without_progress = true;
                self.fill_heap();
                continue;
            };
            let (ai, bi) = (e.a as usize, e.b as usize);
            if !self.alive[ai]
                || !self.alive[bi]
                || self.version[ai] != e.va
                || self.version[bi] != e.vb
            {
                continue;
            }
            let Some(plan) = self.evaluate(e.a, e.b) else {
                continue;
            };
            if (plan.a, plan.b) != (e.a, e.b) || plan.cand.cost > e.cost * (1.0 + 1e-9) + 1e-300 {
                // The neighbourhood changed its kind since the entry was made: requeue.
                // (Always a new entry: the versions match, so the kind or the cost changed.)
                self.heap.push(self.entry(plan.a, plan.b, plan.cand.cost));
                continue;
            }
            if let Some(bound) = self.max_error2 {
                let j = self.poses.len();
                let w: f64 = (0..j)
                    .map(|pj| self.quadrics[ai * j + pj].weight + self.quadrics[bi * j + pj].weight)
                    .sum();
                if w > 0.0 && plan.cand.cost / w > bound {
                    self.exhausted = true;
                    self.bound_reached = true;
                    break;
                }
            }
            // The triangles the collapse removes, listed once for the checks that follow.
            let shared = self.edge_triangles(plan.a, plan.b);
            let Some(map) = self.wedge_map(plan.a, plan.b, &shared) else {
                continue;
            };
            if (several && self.removes_from_finished_part(&shared))
                || self.over_cap(&shared, plan.cand.cost)
            {
                self.passed_over = true;
                continue;
            }
            if !self.is_safe(&plan, &shared) {
                continue;
            }
            self.reached = self.reached.max(plan.cand.cost);
            self.apply(&plan, &map);
            rebuilt_without_progress = false;
            since_report += 1;
            if since_report >= 1024 {
                since_report = 0;
                progress(self.live_triangles());
            }
        }
        progress(self.live_triangles());
    }

    /// Live triangles of the whole mesh.
    fn live_triangles(&self) -> usize {
        self.part_live.iter().sum()
    }

    /// Whether the mesh, or some part, has more triangles than its goal.
    fn above_goal(&self) -> bool {
        match &self.goal {
            Goal::Total(n) => self.live_triangles() > *n,
            Goal::PerPart(goals) => self.part_live.iter().zip(goals).any(|(l, g)| l > g),
        }
    }

    fn part_of_triangle(&self, t: u32) -> usize {
        self.part_of_group[self.triangle_group[t as usize] as usize] as usize
    }

    /// Whether a collapse removing the triangles `shared` would remove triangles of parts
    /// that have met their goals only.
    fn removes_from_finished_part(&self, shared: &[u32]) -> bool {
        let Goal::PerPart(goals) = &self.goal else {
            return false;
        };
        shared.iter().all(|&t| {
            let p = self.part_of_triangle(t);
            self.part_live[p] <= goals[p]
        })
    }

    /// Whether a collapse of this cost, removing the triangles `shared`, removes a triangle of
    /// a part whose cost cap it exceeds.
    fn over_cap(&self, shared: &[u32], cost: f64) -> bool {
        let Some(caps) = &self.caps else {
            return false;
        };
        shared
            .iter()
            .any(|&t| cost > caps[self.part_of_triangle(t)])
    }

    /// Maps each wedge of `a` to the wedge of `b` it becomes, through `shared`, the triangles
    /// that share the edge. `None` when that map is not a total function (the collapse would
    /// cross a seam), or when the edge has no triangle.
    fn wedge_map(&self, a: u32, b: u32, shared: &[u32]) -> Option<Vec<(u32, u32)>> {
        if shared.is_empty() {
            return None;
        }
        let mut map: Vec<(u32, u32)> = Vec::with_capacity(2);
        for &t in shared {
            let w = self.triangles[t as usize];
            let wa = w.iter().copied().find(|&x| self.vertex_of(x) == a)?;
            let wb = w.iter().copied().find(|&x| self.vertex_of(x) == b)?;
            match map.iter().find(|m| m.0 == wa) {
                Some(m) if m.1 != wb => return None,
                Some(_) => {}
                None => map.push((wa, wb)),
            }
        }
        for &t in &self.vertex_tris[a as usize] {
            let w = self.triangles[t as usize];
            let wa = w.iter().copied().find(|&x| self.vertex_of(x) == a)?;
            if !map.iter().any(|m| m.0 == wa) {
                return None;
            }
        }
        Some(map)
    }

    /// Link condition, a mesh that would vanish, duplicate faces, and flips or degeneracies
    /// in every checked pose; `shared` are the triangles of the edge.
    fn is_safe(&self, plan: &Plan, shared: &[u32]) -> bool {
        let (a, b) = (plan.a, plan.b);
        let mut na: Vec<u32> = Vec::with_capacity(16);
        let mut nb: Vec<u32> = Vec::with_capacity(16);
        for (v, out) in [(a, &mut na), (b, &mut nb)] {
            for &t in &self.vertex_tris[v as usize] {
                for o in self.tri_vertices(t) {
                    if o != v {
                        out.push(o);
                    }
                }
            }
            out.sort_unstable();
            out.dedup();
        }
        // A mesh, and each of its parts, never vanishes: whatever the target, the last
        // triangles stay (an empty mesh cannot be written, and a LOD that drops a whole part
        // is not a LOD).
        for &t in shared {
            let p = self.part_of_triangle(t);
            let removed = shared
                .iter()
                .filter(|&&u| self.part_of_triangle(u) == p)
                .count();
            if removed >= self.part_live[p] {
                return false;
            }
        }
        let mut opposite: Vec<u32> = shared
            .iter()
            .flat_map(|&t| self.tri_vertices(t))
            .filter(|&o| o != a && o != b)
            .collect();
        opposite.sort_unstable();
        opposite.dedup();
        let common = na.iter().filter(|x| nb.binary_search(x).is_ok()).count();
        if common != opposite.len() {
            return false;
        }
        // Surviving triangles around a and b, with a replaced by b.
        let j = self.poses.len();
        let mut seen: Vec<[u32; 3]> = Vec::with_capacity(16);
        let new_posed: Vec<DVec3> = self
            .poses
            .iter()
            .map(|p| p.skin_point(plan.cand.position, &plan.cand.weights))
            .collect();
        for v in [a, b] {
            for &t in &self.vertex_tris[v as usize] {
                let tv = self.tri_vertices(t);
                if tv.contains(&a) && tv.contains(&b) {
                    continue;
                }
                let nv = tv.map(|x| if x == a { b } else { x });
                let mut key = nv;
                key.sort_unstable();
                if v == a {
                    seen.push(key);
                } else if seen.contains(&key) {
                    return false;
                }
                // In the bind pose, refuse near-flips too (the normal turning by more than
                // about 78 degrees), as rest-pose simplifiers do to keep triangles well shaped.
                // In the example poses, refuse true flips and slivers only: near joints a
                // triangle legitimately turns a lot, and a stricter test there leaves the
                // pose-aware methods too few legal collapses near the end of a simplification.
                let rest_old = tv.map(|x| self.positions[x as usize]);
                let rest_new = nv.map(|x| {
                    if x == b {
                        plan.cand.position
                    } else {
                        self.positions[x as usize]
                    }
                });
                if !keeps_orientation(rest_old, rest_new, 0.2) {
                    return false;
                }
                for pj in 0..j {
                    let old = tv.map(|x| self.posed[x as usize * j + pj]);
                    let new = nv.map(|x| {
                        if x == b {
                            new_posed[pj]
                        } else {
                            self.posed[x as usize * j + pj]
                        }
                    });
                    if !keeps_orientation(old, new, 0.0) {
                        return false;
                    }
                }
            }
        }
        true
    }

    fn apply(&mut self, plan: &Plan, map: &[(u32, u32)]) {
        let (a, b) = (plan.a, plan.b);
        let (ai, bi) = (a as usize, b as usize);
        let j = self.poses.len();
        let tris_a = std::mem::take(&mut self.vertex_tris[ai]);
        for &t in &tris_a {
            let tv = self.tri_vertices(t);
            if tv.contains(&b) {
                self.tri_alive[t as usize] = false;
                let p = self.part_of_triangle(t);
                self.part_live[p] -= 1;
                for &o in &tv {
                    if o != a {
                        self.vertex_tris[o as usize].retain(|&x| x != t);
                    }
                }
            } else {
                let w = &mut self.triangles[t as usize];
                for wk in w.iter_mut() {
                    if self.wedge_vertex[*wk as usize] == a {
                        *wk = map.iter().find(|m| m.0 == *wk).expect("mapped wedge").1;
                    }
                }
                self.vertex_tris[bi].push(t);
            }
        }
        self.vertex_tris[bi].sort_unstable();
        // Attributes follow the position along the edge.
        let t = plan.cand.t as f32;
        let d = self.attr_dim;
        for &(wa, wb) in map {
            for c in 0..d {
                let xa = self.attributes[wa as usize * d + c];
                let xb = &mut self.attributes[wb as usize * d + c];
                // This form keeps an attribute that both wedges share exactly unchanged.
                *xb = xa + t * (*xb - xa);
            }
        }
        for pj in 0..j {
            let qa = self.quadrics[ai * j + pj];
            self.quadrics[bi * j + pj] += qa;
        }
        self.positions[bi] = plan.cand.position;
        self.weights[bi] = plan.cand.weights.clone();
        for (pj, p) in self.poses.iter().enumerate() {
            self.posed[bi * j + pj] = p.skin_point(plan.cand.position, &plan.cand.weights);
        }
        self.alive[ai] = false;
        self.version[bi] += 1;
        // Re-evaluate the edges of the merged vertex.
        let mut nbrs: Vec<u32> = Vec::with_capacity(16);
        for &tt in &self.vertex_tris[bi] {
            for o in self.tri_vertices(tt) {
                if o != b {
                    nbrs.push(o);
                }
            }
        }
        nbrs.sort_unstable();
        nbrs.dedup();
        // Kinds may change only where triangles changed: at b and around it.
        self.constrained[bi] = self.compute_constrained(b);
        for &o in &nbrs {
            self.constrained[o as usize] = self.compute_constrained(o);
        }
        for o in nbrs {
            if let Some(p) = self.evaluate(b, o) {
                let e = self.entry(p.a, p.b, p.cand.cost);
                self.heap.push(e);
            }
        }
    }

    /// The current mesh, compacted.
    fn extract(&self) -> SkinnedMesh {
        MeshArrays {
            positions: &self.positions,
            influences: &self.weights,
            wedge_vertex: &self.wedge_vertex,
            attribute_dim: self.attr_dim,
            attributes: &self.attributes,
            triangles: &self.triangles,
            triangle_group: &self.triangle_group,
            bone_count: self.bone_count,
        }
        .compact(|t| self.tri_alive[t])
    }
}

/// Whether every skin matrix of `pose` is the identity (to rounding).
fn is_bind(pose: &Pose) -> bool {
    pose.skin.iter().all(|s| {
        (s.matrix3 - glam::DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .all(|x| x.abs() < 1e-9)
            && s.translation.length() < 1e-9
    })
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

/// Whether a triangle moved from `old` to `new` corners keeps its orientation: the normal
/// turns by less than `acos(min_cos)` and the area does not vanish. A degenerate `old`
/// triangle has no orientation to keep.
fn keeps_orientation(old: [DVec3; 3], new: [DVec3; 3], min_cos: f64) -> bool {
    let n0 = (old[1] - old[0]).cross(old[2] - old[0]);
    let n1 = (new[1] - new[0]).cross(new[2] - new[0]);
    let (l0, l1) = (n0.length(), n1.length());
    if l0 == 0.0 {
        return true;
    }
    n0.dot(n1) > min_cos * l0 * l1 && l1 > 1e-12 * l0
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
