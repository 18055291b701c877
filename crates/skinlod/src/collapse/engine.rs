//! The collapse engine: the welded mesh with its per-pose quadrics, posed positions and vertex
//! kinds, the queue of candidate collapses, and the loop that pops, checks and applies them
//! until the [`Budget`] says the level is done.

use super::budget::{Budget, Goal};
use super::connectivity::{Connectivity, Small, WedgeMap};
use super::kinds::{self, VertexKind};
use super::quadrics::{vertex_quadrics, QuadricWeights};
use super::queue::Queue;
use super::{bbox_diagonal, Seams, SimplifyOptions};
use crate::mesh::MeshArrays;
use crate::quadric::Quadric;
use crate::solve::{
    solve_candidate, Candidate, EdgeProblem, Placement, SolveScratch, SolveSettings,
};
use crate::{Influences, Pose, SkinnedMesh};
use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use smallvec::SmallVec;

/// A heap entry: an edge and the cost it had when its endpoints had these versions.
///
/// Ordered cheapest first, ties broken by the vertex indices, then the versions, so that the
/// order is total and the output fully deterministic. The fields are packed so that this
/// order is that of three integers (the queue compares entries at every level of every push
/// and pop, and moves them: 24 bytes rather than 32 with a flag of its own): `cost` as the
/// bits [`f64::total_cmp`] orders by, then whether the entry is exact, then `(a, b)`, then
/// `(va, vb)`.
///
/// An entry is *exact* (its cost is the collapse's, `a` removed into `b`) or a *bound* (a
/// lower bound of the cost of edge `{a, b}` in either direction, see [`Engine::lazy`]). At
/// equal costs bounds come first, so that every bound tied with an exact entry is solved
/// before that entry is applied, and ties among exact entries are broken by their indices
/// as when every entry is solved up front.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Entry {
    cost_key: u64,
    /// The exact flag in the top bit (vertex indices stay below 2^31), then `a`, then `b`.
    edge: u64,
    versions: u64,
}

/// The queue length [`Engine::drop_stale_entries`] counts with when the queue is shorter:
/// a small queue is filtered every 2,048 pops, not every few.
const MIN_PURGE: usize = 4096;

/// The exact flag's bit in [`Entry::edge`].
const EXACT: u64 = 1 << 63;

impl Entry {
    fn new(cost: f64, a: u32, b: u32, va: u32, vb: u32) -> Entry {
        debug_assert!(a < 1 << 31, "vertex indices stay below 2^31");
        Entry {
            cost_key: total_order_key(cost),
            edge: EXACT | (u64::from(a) << 32) | u64::from(b),
            versions: (u64::from(va) << 32) | u64::from(vb),
        }
    }

    /// A bound entry (see the type's doc), otherwise as [`Entry::new`].
    fn bound(cost: f64, a: u32, b: u32, va: u32, vb: u32) -> Entry {
        let e = Entry::new(cost, a, b, va, vb);
        Entry {
            edge: e.edge & !EXACT,
            ..e
        }
    }

    fn exact(&self) -> bool {
        self.edge & EXACT != 0
    }

    fn cost(&self) -> f64 {
        f64::from_bits(from_total_order_key(self.cost_key))
    }

    fn a(&self) -> u32 {
        ((self.edge & !EXACT) >> 32) as u32
    }

    fn b(&self) -> u32 {
        self.edge as u32
    }

    fn va(&self) -> u32 {
        (self.versions >> 32) as u32
    }

    fn vb(&self) -> u32 {
        self.versions as u32
    }

    /// The directed edge `(a, b)` as one key.
    fn edge_key(&self) -> u64 {
        self.edge & !EXACT
    }
}

/// An unsigned integer that orders as [`f64::total_cmp`] orders `x` (negative values with
/// their magnitude bits flipped, the sign bit flipped for all).
fn total_order_key(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

/// The inverse of [`total_order_key`].
fn from_total_order_key(k: u64) -> u64 {
    if k >> 63 == 1 {
        k & !(1 << 63)
    } else {
        !k
    }
}

/// A collapse ready to apply: remove vertex `remove`, move vertex `keep` to the candidate.
pub(super) struct Collapse {
    pub(super) remove: u32,
    pub(super) keep: u32,
    /// Where the vertex kinds let the merged vertex go.
    placement: Placement,
    /// Its position, weights and cost; with priced seams the cost includes
    /// [`Engine::seam_price`].
    pub(super) candidate: Candidate,
}

/// One solved direction of an edge: the merged vertex of removing `remove` into `keep` with
/// `placement`, before any seam price.
#[derive(Clone, Debug)]
struct Solved {
    remove: u32,
    keep: u32,
    placement: Placement,
    candidate: Candidate,
}

/// The solves of one bound entry that went back into the queue exact (see [`Engine::lazy`]),
/// at the vertex versions they were made at.
#[derive(Debug)]
struct Memo {
    versions: u64,
    solved: SmallVec<[Solved; 1]>,
}

/// Scratch buffers of an evaluation, one per thread when filling the heap: the solver's, and
/// the solves an evaluation may reuse (`reuse`) or is to keep (`record`, when `recording`).
#[derive(Default)]
pub(super) struct EvalScratch {
    solve: SolveScratch,
    reuse: SmallVec<[Solved; 1]>,
    record: SmallVec<[Solved; 1]>,
    recording: bool,
    /// Merged vertices solved with these buffers (not taken from `reuse`).
    solves: usize,
}

/// What became of one popped queue entry.
enum Step {
    /// Applied.
    Collapsed,
    /// Stale, refused, requeued or passed over.
    Skipped,
    /// It costs more than the error bound allows: the simplification ends.
    BoundReached,
}

/// A simplification in progress (see the module doc of [`super`] for the stages).
pub(super) struct Engine {
    /// The fit poses the quadrics were built in.
    pub(super) poses: Vec<Pose>,
    settings: SolveSettings,
    seams: Seams,
    /// Rest positions of the vertices.
    pub(super) positions: Vec<DVec3>,
    weights: Vec<Influences>,
    /// `quadrics[v * stride + j]` is `Q_v^j`; for [`crate::Method::Decoro`], `quadrics[v]` is
    /// vertex v's expected quadric ([`crate::decoro`]).
    quadrics: Vec<Quadric>,
    /// Quadrics per vertex: the number of fit poses, or 1 for [`crate::Method::Decoro`].
    stride: usize,
    /// `posed[v * J + j]`: posed position of v in pose j, for the flip test.
    pub(super) posed: Vec<DVec3>,
    pub(super) conn: Connectivity,
    version: Vec<u32>,
    alive: Vec<bool>,
    /// The kind of every vertex, refreshed around each collapse.
    kinds: Vec<VertexKind>,
    triangle_group: Vec<u32>,
    attr_dim: usize,
    attributes: Vec<f32>,
    bone_count: usize,
    /// Live triangles of each part against the level's goal and caps.
    pub(super) budget: Budget,
    /// Whether this level passed over collapses because of the budget (a part had met its
    /// goal or its cost cap): the next level, with lower goals, must consider them again.
    passed_over: bool,
    /// Whether the error bound stopped the simplification (for good, unlike running out of
    /// collapses while parts were passed over).
    bound_reached: bool,
    /// The largest cost of any collapse applied so far.
    pub(super) costliest_applied: f64,
    heap: Queue<Entry>,
    /// The merged vertices already solved for the exact entries waiting in `heap`, by their
    /// directed edge ([`Entry::edge_key`]): a bound entry is solved when it comes to the
    /// front, and most go back exact (another entry is cheaper), to be solved again when
    /// they come to the front with the same endpoints, a third of all solves on Michelle.
    /// The solve depends only on the endpoints' positions, weights and quadrics, which
    /// change only with their versions, and on the placement, which is part of the key
    /// here: reusing it gives the same merged vertex. (Any seam price is added anew, since
    /// it depends on the neighbours' triangles.)
    memos: FxHashMap<u64, Memo>,
    /// Whether `memos` is kept (always, but for the test that compares with solving again).
    memoize: bool,
    /// Whether stale entries are dropped in bulk ([`Engine::drop_stale_entries`]; always,
    /// but for the test that compares with popping them one by one).
    drop_stale: bool,
    /// Stale entries popped so far (each a sift down the queue for nothing).
    stale_pops: usize,
    scratch: EvalScratch,
    /// Squared error bound in the units of `cost / weight`, if any.
    max_error2: Option<f64>,
    /// Whether the last level stopped short of its goal.
    pub(super) exhausted: bool,
    /// See [`Engine::lazy`].
    lazy_queue: bool,
}

impl Engine {
    /// Weld-level adjacency, posed positions, quadrics and vertex kinds of `mesh` in the fit
    /// poses `poses`, and the queue of every edge's collapse. `part_of_group` maps triangle
    /// groups to the `parts` parts.
    pub(super) fn new(
        mesh: &SkinnedMesh,
        poses: Vec<Pose>,
        part_of_group: &[u32],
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
        let conn = welded_connectivity(mesh);
        // Filled in place: collecting a parallel iterator would hold it twice at its peak.
        let mut posed = vec![DVec3::ZERO; nv * j];
        if j > 0 {
            posed.par_chunks_mut(j).enumerate().for_each(|(v, out)| {
                for (o, p) in out.iter_mut().zip(&poses) {
                    *o = p.skin_point(mesh.positions[v], &weights[v]);
                }
            });
        }
        let budget = Budget::new(&mesh.triangle_group, part_of_group, parts, &conn.tri_alive);
        let quadric_weights = QuadricWeights {
            regularize: options.regularize_vertices,
            border: options.border_weight,
        };
        let mut quadrics = vertex_quadrics(&conn, &posed, j, &quadric_weights);
        let mut stride = j;
        if options.method == crate::Method::Decoro {
            // Each vertex's per-pose quadrics become one expected quadric, pulled back through
            // its own weights, once: from here on the cost does not depend on the pose count.
            quadrics = crate::decoro::expected_vertex_quadrics(&quadrics, &poses, &weights);
            stride = 1;
        }
        let kinds = kinds::classify_all(&conn);
        let diag = bbox_diagonal(&mesh.positions);
        let mut engine = Engine {
            poses,
            settings: SolveSettings {
                method: options.method,
                max_influences: options.max_influences,
                regularization: options.regularization,
                iterations: options.iterations,
            },
            seams: options.seams,
            positions: mesh.positions.clone(),
            weights,
            quadrics,
            stride,
            posed,
            conn,
            version: vec![0; nv],
            alive: vec![true; nv],
            kinds,
            triangle_group: mesh.triangle_group.clone(),
            attr_dim: mesh.attributes.dim,
            attributes: mesh.attributes.values.clone(),
            bone_count: mesh.bone_count,
            budget,
            passed_over: false,
            bound_reached: false,
            costliest_applied: 0.0,
            heap: Queue::default(),
            memos: FxHashMap::default(),
            memoize: true,
            drop_stale: true,
            stale_pops: 0,
            scratch: EvalScratch::default(),
            max_error2: options.max_error.map(|e| (e * diag) * (e * diag)),
            exhausted: false,
            lazy_queue: options.method == crate::Method::Articulated && stride > 1,
        };
        engine.fill_heap();
        engine
    }

    /// Live triangles of the whole mesh.
    pub(super) fn live_triangles(&self) -> usize {
        self.budget.live_triangles()
    }

    /// [`Engine::evaluate_with`] with the engine's own scratch buffers.
    pub(super) fn evaluate(&mut self, x: u32, y: u32) -> Option<Collapse> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let collapse = self.evaluate_with(x, y, &mut scratch);
        self.scratch = scratch;
        collapse
    }

    /// The collapse of edge {x, y} as the vertex kinds allow it, with its best merged vertex,
    /// solved with the caller's scratch buffers (one per thread when filling the heap).
    fn evaluate_with(&self, x: u32, y: u32, scratch: &mut EvalScratch) -> Option<Collapse> {
        if self.seams == Seams::Price {
            return self.evaluate_priced(x, y, scratch);
        }
        let (a, b, placement) = kinds::collapse_direction(&self.kinds, &self.conn, x, y)?;
        Some(self.solve_direction(a, b, placement, scratch))
    }

    /// [`Engine::evaluate_with`] with priced seams: every direction the kinds allow whose
    /// wedges can follow, its cost plus the texture it slides, the cheapest kept (the first
    /// on a tie).
    fn evaluate_priced(&self, x: u32, y: u32, scratch: &mut EvalScratch) -> Option<Collapse> {
        let interior = |v: u32| self.kinds[v as usize] == VertexKind::Interior;
        if interior(x) && interior(y) {
            // One wedge each, so the map is total and nothing moves: no price, and the
            // edges of most of a surface skip the wedge bookkeeping.
            let (a, b, placement) = kinds::collapse_direction(&self.kinds, &self.conn, x, y)?;
            return Some(self.solve_direction(a, b, placement, scratch));
        }
        let mut best: Option<Collapse> = None;
        for (a, b, placement) in kinds::priced_directions(&self.kinds, &self.conn, x, y)
            .into_iter()
            .flatten()
        {
            let shared = self.conn.edge_triangles(a, b);
            let Some((map, moved)) = self.conn.partial_wedge_map(a, b, &shared) else {
                continue;
            };
            let mut c = self.solve_direction(a, b, placement, scratch);
            c.candidate.cost += self.seam_price(&c, &map, &moved, &shared);
            if best
                .as_ref()
                .is_none_or(|o| c.candidate.cost < o.candidate.cost)
            {
                best = Some(c);
            }
        }
        best
    }

    /// What the collapse of `a` into `b` at `p` costs in texture, in the units of the quadric
    /// error. A wedge that keeps its attributes while its corner moves slides the texture over
    /// its triangles by the corner's displacement at that corner and by its barycentric share
    /// of it inside, a mean square of `d^2 / 6` over each triangle: the wedges `moved` of `a`
    /// (moved whole, `d = |p - a|`) and the wedges of `b` that no wedge of `a` maps onto
    /// (`map`), which stay as they are while `b` goes to `p` (`d = |p - b|`). Weighted by
    /// rest-pose area and counted once per fit pose, as the face quadrics are, a slide costs
    /// what moving the surface that far would. (The mapped wedges are interpolated where the
    /// vertex lands, so they do not slide.)
    fn seam_price(&self, c: &Collapse, map: &WedgeMap, moved: &[u32], shared: &[u32]) -> f64 {
        let p = c.candidate.position;
        let slid_area = |v: u32, slides: &dyn Fn(u32) -> bool| -> f64 {
            let mut area = 0.0;
            for &t in &self.conn.vertex_tris[v as usize] {
                if shared.contains(&t) {
                    continue;
                }
                let Some(wv) = self.conn.wedge_at(t, v) else {
                    continue;
                };
                if !slides(wv) {
                    continue;
                }
                let [p0, p1, p2] = self
                    .conn
                    .tri_vertices(t)
                    .map(|u| self.positions[u as usize]);
                area += 0.5 * (p1 - p0).cross(p2 - p0).length();
            }
            area
        };
        let (a, b) = (c.remove, c.keep);
        let mut price = 0.0;
        if !moved.is_empty() {
            let d2 = (p - self.positions[a as usize]).length_squared();
            price += d2 * slid_area(a, &|w| moved.contains(&w));
        }
        let d2 = (p - self.positions[b as usize]).length_squared();
        if d2 > 0.0 {
            price += d2 * slid_area(b, &|w| !map.iter().any(|m| m.1 == w));
        }
        self.stride as f64 * price / 6.0
    }

    /// The merged vertex of the collapse that removes `a` into `b` with `placement`: the one
    /// in `scratch.reuse` if it is there, else solved (and kept in `scratch.record` when
    /// recording).
    fn solve_direction(
        &self,
        a: u32,
        b: u32,
        placement: Placement,
        scratch: &mut EvalScratch,
    ) -> Collapse {
        if let Some(k) = scratch
            .reuse
            .iter()
            .position(|s| (s.remove, s.keep, s.placement) == (a, b, placement))
        {
            let solved = scratch.reuse.swap_remove(k);
            return Collapse {
                remove: a,
                keep: b,
                placement,
                candidate: solved.candidate,
            };
        }
        let j = self.stride;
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
        let candidate = solve_candidate(&problem, &self.settings, &mut scratch.solve);
        scratch.solves += 1;
        if scratch.recording {
            scratch.record.push(Solved {
                remove: a,
                keep: b,
                placement,
                candidate: candidate.clone(),
            });
        }
        Collapse {
            remove: a,
            keep: b,
            placement,
            candidate,
        }
    }

    /// Evaluates every live edge, in parallel, into a fresh queue.
    fn fill_heap(&mut self) {
        let edges = self.conn.all_edges(self.live_triangles());
        let this = &*self;
        let entries: Vec<Option<Entry>> = edges
            .par_iter()
            .map_init(EvalScratch::default, |scratch, &(x, y)| {
                this.edge_entry(x, y, scratch)
            })
            .collect();
        self.heap = Queue::from_vec(entries.into_iter().flatten().collect());
        self.memos.clear();
    }

    /// Whether the queue holds lower bounds of the costs instead of the costs, each solved
    /// only when its entry comes to the front: for the articulated method in several poses,
    /// whose alternating solve costs about ten times the bound. (Mohr's solve costs about
    /// twice the bound: measured, it was no faster lazily.)
    ///
    /// A collapse requeues the ten or so edges around the merged vertex, and most of those
    /// entries go stale (another collapse moves an endpoint) before they are popped: solving
    /// them was most of a simplification. Popping the smallest key and solving it, the
    /// collapse is applied when its cost is not above the next key, a lower bound of every
    /// other cost (else it goes back, exact): the greedy order of solving every entry up
    /// front, with a solve only for the entries that come to the front. (The one difference:
    /// an entry solved up front keeps its key when its cost changes without its endpoints
    /// changing, as a seam price does when a neighbour collapses; solved at the front, it
    /// is ordered by its cost then.)
    fn lazy(&self) -> bool {
        self.lazy_queue
    }

    /// The bound entry of edge `{x, y}`: `sum_j min Q^j`, the least the merged per-pose
    /// quadrics can cost anywhere (each pose's term of the error is one of them at some
    /// point), whatever the position, weights, placement or direction, and the seam price is
    /// never negative. `None` when the vertex kinds refuse the edge.
    fn bound_entry(&self, x: u32, y: u32) -> Option<Entry> {
        if !kinds::may_collapse(&self.kinds, &self.conn, x, y, self.seams) {
            return None;
        }
        let j = self.stride;
        let (xi, yi) = (x as usize, y as usize);
        let bound: f64 = (0..j)
            .map(|k| (self.quadrics[xi * j + k] + self.quadrics[yi * j + k]).minimum_bound())
            .sum();
        let versions = (self.version[xi], self.version[yi]);
        Some(Entry::bound(bound, x, y, versions.0, versions.1))
    }

    /// The queue entry of edge `{x, y}`: a bound when [`Engine::lazy`], else its solved
    /// collapse.
    fn edge_entry(&self, x: u32, y: u32, scratch: &mut EvalScratch) -> Option<Entry> {
        if self.lazy() {
            return self.bound_entry(x, y);
        }
        let c = self.evaluate_with(x, y, scratch)?;
        Some(self.entry(&c))
    }

    /// The queue entry of collapse `c` at the current vertex versions.
    fn entry(&self, c: &Collapse) -> Entry {
        Entry::new(
            c.candidate.cost,
            c.remove,
            c.keep,
            self.version[c.remove as usize],
            self.version[c.keep as usize],
        )
    }

    /// Collapses until the mesh (or, for [`Goal::PerPart`], every part) is at its goal, the
    /// error bound is reached, or no valid collapse is left.
    pub(super) fn run(&mut self, goal: Goal, progress: &mut dyn FnMut(usize)) {
        self.budget.set_goal(goal);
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
        let mut pops_since_purge = 0usize;
        while self.budget.above_goal() && !self.exhausted {
            pops_since_purge += 1;
            if self.drop_stale && 2 * pops_since_purge >= self.heap.len().max(MIN_PURGE) {
                self.drop_stale_entries();
                pops_since_purge = 0;
            }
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
            match self.step(e) {
                Step::Skipped => {}
                Step::BoundReached => {
                    self.exhausted = true;
                    self.bound_reached = true;
                    break;
                }
                Step::Collapsed => {
                    rebuilt_without_progress = false;
                    since_report += 1;
                    if since_report >= 1024 {
                        since_report = 0;
                        progress(self.live_triangles());
                    }
                }
            }
        }
        progress(self.live_triangles());
    }

    /// Whether an entry of edge `(a, b)` made at vertex versions `(va, vb)` is current: both
    /// endpoints alive and at those versions. Versions only grow and dead vertices stay dead,
    /// so an entry that is not current never is again.
    fn is_current(&self, a: u32, b: u32, va: u32, vb: u32) -> bool {
        let (a, b) = (a as usize, b as usize);
        self.alive[a] && self.alive[b] && self.version[a] == va && self.version[b] == vb
    }

    /// Drops the stale entries from the queue, and the memos of solves made at versions that
    /// are gone.
    ///
    /// A collapse requeues the edges around the merged vertex, and the next collapses nearby
    /// make most of those entries stale before they come to the front: on the column to
    /// 2,000 triangles 79% of the pops were stale (504,000 of 640,000), each a sift down a
    /// full-size heap. Dropped in one pass every time the pops since the last pass reach half
    /// the queue's length, they cost a linear filter and heapify, amortised over those pops.
    /// The current entries pop in the same order as before (it is a total order), so the
    /// simplification is the same.
    fn drop_stale_entries(&mut self) {
        let mut heap = std::mem::take(&mut self.heap);
        heap.retain(|e| self.is_current(e.a(), e.b(), e.va(), e.vb()));
        self.heap = heap;
        let mut memos = std::mem::take(&mut self.memos);
        memos.retain(|&key, m| {
            let (va, vb) = ((m.versions >> 32) as u32, m.versions as u32);
            self.is_current((key >> 32) as u32, key as u32, va, vb)
        });
        self.memos = memos;
    }

    /// Handles one popped entry: drops it when stale, requeues it when its cost or direction
    /// changed, and otherwise checks the bound, the budget and safety before collapsing.
    fn step(&mut self, e: Entry) -> Step {
        let (ea, eb) = (e.a(), e.b());
        let key = e.edge_key();
        let memo_matches = self
            .memos
            .get(&key)
            .is_some_and(|m| m.versions == e.versions);
        if !self.is_current(ea, eb, e.va(), e.vb()) {
            self.stale_pops += 1;
            if memo_matches {
                // Versions only grow: solves at these versions are of no further use.
                self.memos.remove(&key);
            }
            return Step::Skipped;
        }
        // An exact entry's solves, made when it was a bound at these versions.
        let memo = if memo_matches && e.exact() {
            self.memos
                .remove(&key)
                .map(|m| m.solved)
                .unwrap_or_default()
        } else {
            SmallVec::new()
        };
        self.scratch.reuse = memo;
        self.scratch.recording = self.memoize && !e.exact();
        let evaluated = self.evaluate(ea, eb);
        self.scratch.recording = false;
        self.scratch.reuse.clear();
        let recorded = std::mem::take(&mut self.scratch.record);
        let Some(c) = evaluated else {
            return Step::Skipped;
        };
        if !e.exact() {
            // A bound: the collapse is the cheapest of all when its cost is not above the next
            // key, itself a lower bound of every other entry's cost; otherwise it waits, exact.
            let exact = self.entry(&c);
            if self.heap.peek().is_some_and(|next| exact > *next) {
                self.memos.insert(
                    exact.edge_key(),
                    Memo {
                        versions: exact.versions,
                        solved: recorded,
                    },
                );
                self.heap.push(exact);
                return Step::Skipped;
            }
        } else if (c.remove, c.keep) != (ea, eb)
            || c.candidate.cost > e.cost() * (1.0 + 1e-9) + 1e-300
        {
            // The neighbourhood changed its kind since the entry was made: requeue.
            // (Always a new entry: the versions match, so the kind or the cost changed.)
            self.heap.push(self.entry(&c));
            return Step::Skipped;
        }
        if self.exceeds_error_bound(&c) {
            return Step::BoundReached;
        }
        // The triangles the collapse removes, listed once for the checks that follow.
        let shared = self.conn.edge_triangles(c.remove, c.keep);
        let maps = match self.seams {
            Seams::Keep => self
                .conn
                .wedge_map(c.remove, c.keep, &shared)
                .map(|m| (m, Default::default())),
            Seams::Price => self.conn.partial_wedge_map(c.remove, c.keep, &shared),
        };
        let Some((map, moved)) = maps else {
            return Step::Skipped;
        };
        if self.budget.passes_over(&shared, c.candidate.cost) {
            self.passed_over = true;
            return Step::Skipped;
        }
        if !self.is_safe(&c, &shared) {
            return Step::Skipped;
        }
        self.costliest_applied = self.costliest_applied.max(c.candidate.cost);
        self.apply(&c, &map, &moved, &shared);
        Step::Collapsed
    }

    /// Whether collapse `c`'s RMS distance to its planes exceeds the error bound.
    fn exceeds_error_bound(&self, c: &Collapse) -> bool {
        let Some(bound) = self.max_error2 else {
            return false;
        };
        let (ai, bi) = (c.remove as usize, c.keep as usize);
        let j = self.stride;
        let w: f64 = (0..j)
            .map(|pj| self.quadrics[ai * j + pj].weight + self.quadrics[bi * j + pj].weight)
            .sum();
        w > 0.0 && c.candidate.cost / w > bound
    }

    /// Applies collapse `c`, whose wedges map as `map` ([`Connectivity::wedge_map`]) or move
    /// to the kept vertex whole (`moved`, priced seams only), and requeues the edges around
    /// the merged vertex.
    fn apply(&mut self, c: &Collapse, map: &[(u32, u32)], moved: &[u32], shared: &[u32]) {
        let projected = self.attributes_at(c, map);
        // The vertices that lose triangles, besides the kept one: the corners opposite the
        // edge in the triangles it removes.
        let opposite: Small<u32> = shared
            .iter()
            .flat_map(|&t| self.conn.tri_vertices(t))
            .filter(|&o| o != c.remove && o != c.keep)
            .collect();
        self.rewire(c.remove, c.keep, map, moved);
        let d = self.attr_dim;
        if let Some((wb, values)) = projected {
            self.attributes[wb as usize * d..(wb as usize + 1) * d].copy_from_slice(&values);
        } else {
            // Attributes follow the position along the edge.
            let t = c.candidate.t as f32;
            for &(wa, wb) in map {
                for k in 0..d {
                    let xa = self.attributes[wa as usize * d + k];
                    let xb = &mut self.attributes[wb as usize * d + k];
                    // This form keeps an attribute that both wedges share exactly unchanged.
                    *xb = xa + t * (*xb - xa);
                }
            }
        }
        self.merge_vertex(c);
        self.requeue_around(c.keep, &opposite);
    }

    /// The attributes of a freely placed merged vertex: those of the surface where it lands,
    /// interpolated in the triangle around either endpoint nearest to it. Both endpoints are
    /// interior, so their triangles are one continuous patch of one island and one group, and
    /// the texture stays where it was on the surface; interpolating along the edge instead
    /// would slide it by as far as the vertex lands off the edge. `None` for the other
    /// placements, which stay on the edge, where the edge interpolation is exact.
    fn attributes_at(&self, c: &Collapse, map: &[(u32, u32)]) -> Option<(u32, Vec<f32>)> {
        let d = self.attr_dim;
        if c.placement != Placement::Free || d == 0 || map.len() != 1 {
            return None;
        }
        let p = c.candidate.position;
        let mut best: Option<(u32, [f64; 3], f64)> = None;
        let around = [c.remove, c.keep].map(|v| &self.conn.vertex_tris[v as usize]);
        for &t in around[0].iter().chain(around[1].iter()) {
            let [a, b, q] = self
                .conn
                .tri_vertices(t)
                .map(|v| self.positions[v as usize]);
            let (w, d2) = crate::metric::nearest_on_triangle(p, a, b, q);
            if best.is_none_or(|(_, _, e)| d2 < e) {
                best = Some((t, w, d2));
            }
        }
        let (t, w, _) = best?;
        let corners = self.conn.triangles[t as usize];
        let values = (0..d)
            .map(|k| {
                let x = corners.map(|wc| self.attributes[wc as usize * d + k]);
                if x[0] == x[1] && x[1] == x[2] {
                    // An attribute the whole triangle shares stays exactly as it is.
                    return x[0];
                }
                (0..3).map(|i| w[i] * x[i] as f64).sum::<f64>() as f32
            })
            .collect();
        Some((map[0].1, values))
    }

    /// Removes the triangles of edge `(a, b)` and moves the other triangles of `a` to `b`,
    /// their wedges of `a` replaced through `map`, or, for those in `moved`, kept and made
    /// wedges of `b`.
    fn rewire(&mut self, a: u32, b: u32, map: &[(u32, u32)], moved: &[u32]) {
        let bi = b as usize;
        let tris_a = std::mem::take(&mut self.conn.vertex_tris[a as usize]);
        for &t in &tris_a {
            let tv = self.conn.tri_vertices(t);
            if tv.contains(&b) {
                self.conn.tri_alive[t as usize] = false;
                self.budget.remove(t);
                for &o in &tv {
                    if o != a {
                        self.conn.vertex_tris[o as usize].retain(|&x| x != t);
                    }
                }
            } else {
                let conn = &mut self.conn;
                let w = &mut conn.triangles[t as usize];
                for wk in w.iter_mut() {
                    if conn.wedge_vertex[*wk as usize] == a {
                        if let Some(m) = map.iter().find(|m| m.0 == *wk) {
                            *wk = m.1;
                        } else {
                            debug_assert!(moved.contains(wk), "a wedge neither mapped nor moved");
                        }
                    }
                }
                conn.corners[t as usize] = tv.map(|x| if x == a { b } else { x });
                conn.vertex_tris[bi].push(t);
            }
        }
        for &w in moved {
            self.conn.wedge_vertex[w as usize] = b;
        }
        self.conn.vertex_tris[bi].sort_unstable();
    }

    /// Gives the kept vertex of `c` the merged quadrics and the candidate's position and
    /// weights, and retires the removed vertex.
    fn merge_vertex(&mut self, c: &Collapse) {
        let (ai, bi) = (c.remove as usize, c.keep as usize);
        let qj = self.stride;
        for k in 0..qj {
            let qa = self.quadrics[ai * qj + k];
            self.quadrics[bi * qj + k] += qa;
        }
        let j = self.poses.len();
        self.positions[bi] = c.candidate.position;
        self.weights[bi] = c.candidate.weights.clone();
        for (pj, p) in self.poses.iter().enumerate() {
            self.posed[bi * j + pj] = p.skin_point(c.candidate.position, &c.candidate.weights);
        }
        self.alive[ai] = false;
        self.version[bi] += 1;
    }

    /// Reclassifies `b` and the corners `opposite` the collapsed edge, and queues the
    /// collapses of `b`'s edges.
    ///
    /// Kinds change only where a vertex's triangles changed other than by a new name for a
    /// corner: at `b`, and at the corners `opposite` the collapsed edge, which lost the
    /// triangles it removed. Any other neighbour of the removed vertex keeps its triangles
    /// (the removed vertex renamed `b` in them) and its wedges, and its neighbours keep
    /// their counts, since the link condition every collapse passed leaves it no edge to
    /// `b` before: it keeps its kind. (Reclassifying all of `b`'s neighbours was a fifth of a
    /// simplification on a many-material file; the removed vertex's neighbours, 7% on the
    /// column.)
    fn requeue_around(&mut self, b: u32, opposite: &[u32]) {
        let nbrs = self.conn.neighbours(b);
        kinds::reclassify(&mut self.kinds, &self.conn, b);
        for &o in opposite {
            kinds::reclassify(&mut self.kinds, &self.conn, o);
        }
        // Solved one by one, in neighbour order: the costly solves are deferred (see
        // [`Engine::lazy`]), and the others cost less than waking a thread (measured: the
        // baselines, and articulated on a rigidly skinned character, were slower in parallel).
        let mut scratch = std::mem::take(&mut self.scratch);
        for &o in &nbrs {
            if let Some(e) = self.edge_entry(b, o, &mut scratch) {
                self.heap.push(e);
            }
        }
        self.scratch = scratch;
    }

    /// The current mesh, compacted.
    pub(super) fn extract(&self) -> SkinnedMesh {
        MeshArrays {
            positions: &self.positions,
            influences: &self.weights,
            wedge_vertex: &self.conn.wedge_vertex,
            attribute_dim: self.attr_dim,
            attributes: &self.attributes,
            triangles: &self.conn.triangles,
            triangle_group: &self.triangle_group,
            bone_count: self.bone_count,
        }
        .compact(|t| self.conn.tri_alive[t])
    }
}

/// The connectivity of `mesh` with triangles that repeat a vertex dropped: they have no area
/// and no orientation.
fn welded_connectivity(mesh: &SkinnedMesh) -> Connectivity {
    let tri_alive: Vec<bool> = (0..mesh.triangle_count())
        .map(|t| {
            let v = mesh.triangle_vertices(t);
            v[0] != v[1] && v[1] != v[2] && v[0] != v[2]
        })
        .collect();
    let mut vertex_tris: Vec<Vec<u32>> = vec![Vec::new(); mesh.vertex_count()];
    for (t, alive) in tri_alive.iter().enumerate() {
        if *alive {
            for v in mesh.triangle_vertices(t) {
                vertex_tris[v as usize].push(t as u32);
            }
        }
    }
    let corners = (0..mesh.triangle_count())
        .map(|t| mesh.triangle_vertices(t))
        .collect();
    Connectivity {
        triangles: mesh.triangles.clone(),
        tri_alive,
        wedge_vertex: mesh.wedge_vertex.clone(),
        vertex_tris,
        corners,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Entries order exactly as comparing (cost by `total_cmp`, a, b, va, vb) field by
        /// field does, and give their fields back: packing them changes no queue order.
        #[test]
        fn packed_entries_order_as_their_fields(
            x in (any::<f64>(), 0u32..4, 0u32..4, 0u32..3, 0u32..3),
            y in (any::<f64>(), 0u32..4, 0u32..4, 0u32..3, 0u32..3),
            same_cost in any::<bool>(),
        ) {
            let y = if same_cost { (x.0, y.1, y.2, y.3, y.4) } else { y };
            let (ex, ey) = (Entry::new(x.0, x.1, x.2, x.3, x.4), Entry::new(y.0, y.1, y.2, y.3, y.4));
            let fields = x.0.total_cmp(&y.0).then((x.1, x.2, x.3, x.4).cmp(&(y.1, y.2, y.3, y.4)));
            prop_assert_eq!(ex.cmp(&ey), fields);
            prop_assert_eq!(ex.cost().to_bits(), x.0.to_bits());
            prop_assert_eq!((ex.a(), ex.b(), ex.va(), ex.vb()), (x.1, x.2, x.3, x.4));
        }
    }

    /// The column (0.25, 2 poses) run to 400 triangles by a lazy engine that `set_up` may
    /// change first.
    fn column_to_400(set_up: impl Fn(&mut Engine)) -> Engine {
        let model = crate::models::column(0.25, 2);
        let options = SimplifyOptions::default();
        let fit = super::super::fit_poses(&model.mesh, &model.poses.fit, &options);
        let mut engine = Engine::new(&model.mesh, fit, &[0], 1, &options);
        assert!(engine.lazy());
        set_up(&mut engine);
        engine.run(Goal::Total(400), &mut |_| {});
        engine
    }

    /// The lazy queue (bounds, solved when they come to the front) makes the collapses of
    /// the eager one (every entry solved when pushed) in the same order wherever no cost
    /// changes while its endpoints stay (no seams here): on the column, the same mesh bit
    /// for bit. Applying bounds unsolved, or solved without comparing with the next key,
    /// takes collapses out of cost order; a bound above its cost by rounding reorders
    /// near-equal ones (both seen to fail this).
    #[test]
    fn lazy_queue_matches_eager_solving() {
        let run = |lazy: bool| {
            column_to_400(|engine| {
                engine.lazy_queue = lazy;
                engine.fill_heap();
            })
            .extract()
        };
        let (lazy, eager) = (run(true), run(false));
        assert!(lazy.triangle_count() <= 400 && lazy.triangle_count() > 300);
        assert!(
            lazy == eager,
            "the lazy and eager queues made different meshes"
        );
    }

    /// The solves kept for exact entries give the same mesh as solving them again, with at
    /// least a fifth fewer solves on this model.
    #[test]
    fn kept_solves_give_the_same_mesh_with_fewer_solves() {
        let run = |memoize: bool| {
            let engine = column_to_400(|engine| engine.memoize = memoize);
            (engine.extract(), engine.scratch.solves)
        };
        let ((kept, kept_solves), (again, again_solves)) = (run(true), run(false));
        assert!(kept == again, "reusing solves changed the mesh");
        assert!(
            (kept_solves as f64) < 0.8 * again_solves as f64,
            "{kept_solves} solves with kept ones, {again_solves} without"
        );
    }

    /// Dropping the stale entries in bulk gives the same mesh as popping them one by one,
    /// with at most half as many stale pops on this model.
    #[test]
    fn dropping_stale_entries_gives_the_same_mesh() {
        let run = |drop: bool| {
            let engine = column_to_400(|engine| engine.drop_stale = drop);
            (engine.extract(), engine.stale_pops)
        };
        let ((dropped, dropped_pops), (popped, popped_pops)) = (run(true), run(false));
        assert!(dropped == popped, "dropping stale entries changed the mesh");
        assert!(
            2 * dropped_pops <= popped_pops,
            "{dropped_pops} stale pops with drops, {popped_pops} without"
        );
    }

    /// Every vertex's kind is the one a fresh classification gives after every collapse,
    /// and every live triangle's corners are the vertices of its wedges at the end, along a
    /// simplification to 400 triangles that moved and mapped wedges across seams: the
    /// column with one side of it (x > 0) an island and every seventh triangle of the other
    /// side an island of its own, seams priced.
    #[test]
    fn triangle_corners_and_kinds_follow_the_collapses() {
        let model = crate::models::column(0.25, 2);
        let mut mesh = model.mesh.clone();
        let mut island: FxHashMap<(u32, i64), u32> = FxHashMap::default();
        let d = mesh.attributes.dim;
        for t in 0..mesh.triangles.len() {
            let centre: DVec3 = mesh
                .triangle_vertices(t)
                .iter()
                .map(|&v| mesh.positions[v as usize])
                .sum::<DVec3>()
                / 3.0;
            // One side of the column (x > 0) an island, and every seventh triangle of the
            // other side an island of its own: its corners lose their seam when it goes.
            let band = match (centre.x > 0.0, t % 7 == 0) {
                (true, _) => -1,
                (false, true) => t as i64,
                (false, false) => continue,
            };
            for k in 0..3 {
                let w = mesh.triangles[t][k];
                let copy = *island.entry((w, band)).or_insert_with(|| {
                    mesh.wedge_vertex.push(mesh.wedge_vertex[w as usize]);
                    let row = mesh.attributes.values[w as usize * d..(w as usize + 1) * d].to_vec();
                    mesh.attributes.values.extend(row);
                    (mesh.wedge_vertex.len() - 1) as u32
                });
                mesh.triangles[t][k] = copy;
            }
        }
        let options = SimplifyOptions {
            seams: Seams::Price,
            ..SimplifyOptions::default()
        };
        let fit = super::super::fit_poses(&mesh, &model.poses.fit, &options);
        let mut engine = Engine::new(&mesh, fit, &[0], 1, &options);
        let seam_vertices = engine
            .kinds
            .iter()
            .filter(|&&k| k == VertexKind::Constrained)
            .count();
        assert!(seam_vertices > 50, "{seam_vertices} seam vertices");
        // One collapse at a time: the kinds after each against a fresh classification.
        let mut changed_kinds = 0;
        while engine.live_triangles() > 400 && !engine.exhausted {
            let before = engine.kinds.clone();
            engine.run(Goal::Total(engine.live_triangles() - 1), &mut |_| {});
            let conn = &engine.conn;
            let mut fresh = engine.kinds.clone();
            for v in (0..fresh.len() as u32).filter(|&v| engine.alive[v as usize]) {
                kinds::reclassify(&mut fresh, conn, v);
                assert_eq!(
                    fresh[v as usize], engine.kinds[v as usize],
                    "vertex {v}'s kind"
                );
            }
            changed_kinds += (0..fresh.len())
                .filter(|&v| engine.alive[v] && fresh[v] != before[v])
                .count();
        }
        let conn = &engine.conn;
        for t in (0..conn.triangles.len()).filter(|&t| conn.tri_alive[t]) {
            let from_wedges = conn.triangles[t].map(|w| conn.wedge_vertex[w as usize]);
            assert_eq!(conn.corners[t], from_wedges, "triangle {t}");
        }
        assert!(engine.live_triangles() <= 400);
        assert!(changed_kinds > 10, "{changed_kinds} vertices changed kind");
    }

    #[test]
    fn cost_keys_order_special_values() {
        let order = [
            f64::NEG_INFINITY,
            -1.0,
            -0.0,
            0.0,
            1e-300,
            1.0,
            f64::INFINITY,
            f64::NAN,
        ];
        for w in order.windows(2) {
            assert!(
                total_order_key(w[0]) < total_order_key(w[1]),
                "{} !< {}",
                w[0],
                w[1]
            );
        }
    }
}
