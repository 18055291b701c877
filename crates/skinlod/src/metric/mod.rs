//! Pose-aware surface distance between an original and a simplified skinned mesh.
//!
//! This is how method.md ("How results are judged") scores a simplification: for every
//! evaluation pose, pose the original and the simplified mesh, each with its **own** skin
//! weights, and take the two-sided (METRO-style) surface distance between them. Sample points are
//! spread over each surface, the distance from every sample to the *other* surface is measured,
//! and the distances give an RMS (over area samples, both directions weighted equally) and a
//! maximum (over area samples and vertices), both divided by the bounding-box diagonal
//! of the posed original so that models of any size are comparable. Poses are summarised
//! separately for the fit poses (the ones the simplifier saw) and the held-out poses (the honest
//! test).
//!
//! The pieces, from small to large:
//!
//! * [`Surface`]: one posed triangle surface, with a four-wide BVH for closest-point queries
//!   (`tree`) and a fixed, deterministic set of sample points (area-weighted stratified
//!   samples plus every vertex).
//! * [`two_sided`]: the distance between two [`Surface`]s, as [`DistanceStats`].
//! * [`Reference`]: the original mesh posed at every pose of a [`PoseSet`], prepared once, so that
//!   the many simplified meshes of a run (one per face count, per method) are cheap to score.
//! * [`evaluate`]: the one-call convenience for a single comparison.
//!
//! # Morph targets are not measured
//!
//! A [`SkinnedMesh`] is posed by its skin alone: its positions are the base shape, and morph
//! target deltas (which skinlod-gltf carries as attribute columns, like UVs) never move a
//! surface here. Every distance is therefore the distance between the base shapes at morph
//! weight 0, and a LOD whose morph deltas are wrong or missing scores as well as one whose
//! deltas are right. The same holds for everything built on this module: `skinlod
//! simplify`'s report and `skinlod compare` (which ignores the meshes' default weights and
//! the clips' `weights` channels too, and notes when a file has morph targets). That the
//! deltas survive simplification is tested separately, on a hand-built morphed mesh, in
//! skinlod-gltf's `tests/attributes.rs`.
//!
//! # Determinism
//!
//! Sampling uses a hand-written SplitMix64 stream seeded from [`MetricOptions::seed`], never a
//! global or time-based RNG. Distance queries run in parallel with rayon, but every per-sample
//! distance is collected in sample order and reduced sequentially, so results are bit-identical
//! whatever the number of threads.
//!
//! # Degenerate input
//!
//! Nothing here panics on bad geometry; the special cases give documented values:
//!
//! * A surface without triangles is empty. Every point is [`f64::INFINITY`] away from it, so
//!   comparing a non-empty surface with an empty one gives an infinite RMS and maximum (the
//!   simplification lost the whole surface). Two empty surfaces are at distance zero.
//! * Zero-area triangles get no area samples but stay in the BVH (measured as the union of
//!   their edges), and their vertices are still samples.
//! * Vertices that no triangle uses are not part of the surface: they are neither sampled nor
//!   counted in the bounding box.
//! * A non-finite coordinate on a used vertex, a triangle index past the vertex list, or a pose
//!   that names a bone it does not have makes the surface *invalid*: its distances, and every
//!   statistic computed from it, are NaN. NaN is never dropped on the way (the maxima here
//!   propagate it, unlike [`f64::max`]), so a NaN in a report always means broken input and is
//!   never produced by valid input.
//! * Distances below `1e-12` times the coordinate magnitude of the surface are floating-point
//!   rounding of "on the surface" and are reported as exactly zero, so that a mesh compared with
//!   itself scores exactly zero.

use crate::mesh::SkinnedMesh;
use crate::pose::{Pose, PoseSet};
use crate::rng::SplitMix64;
use glam::DVec3;
use rayon::prelude::*;

mod grouped;
mod regions;
pub mod tree;
use tree::TriangleTree;
pub mod texcoord;
pub use grouped::{GroupedReference, GroupedReport};
pub use regions::{edge_strain, two_sided_by_region, RegionStats};

/// Distances below this fraction of a surface's coordinate magnitude are treated as rounding
/// noise and reported as exactly zero. Coordinates carry about `1.1e-16` relative error, and
/// barycentric interpolation plus projection amplify that by a few orders of magnitude at
/// most, while any simplification error worth reporting is many orders of magnitude larger.
const SNAP_RELATIVE: f64 = 1e-12;

/// Number of consecutive samples one rayon task queries, each bounded by its predecessor's
/// distance (see `Surface::query`; the texture fit's correspondences are chunked alike).
/// Large enough to amortise the task and to let the bound work, small enough to balance two
/// or more threads. It does not affect results.
pub(crate) const QUERY_CHUNK: usize = 1024;

/// A sample's distance to a surface and the triangle it was measured to (`u32::MAX` for
/// none: an empty or invalid surface, a non-finite point).
#[derive(Clone, Copy, Debug)]
struct Answer {
    d: f64,
    triangle: u32,
    /// False when `d` is only the distance to `triangle`, an upper bound of the distance to
    /// the surface, given where it cannot change the maximum it serves.
    exact: bool,
}

impl Answer {
    fn exact(d: f64, triangle: Option<u32>) -> Answer {
        Answer {
            d,
            triangle: triangle.unwrap_or(u32::MAX),
            exact: true,
        }
    }
}

/// RMS and maximum of a distance sample set, as fractions of a bounding-box diagonal.
///
/// Relative numbers make models of different sizes comparable, as in METRO and the paper's
/// error plots. Both fields are `0.0` for identical surfaces, [`f64::INFINITY`] when one surface
/// is empty and the other is not, and NaN only for invalid (non-finite) input.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DistanceStats {
    /// Root mean square distance over the area samples of both directions (each direction
    /// weighted equally), divided by the diagonal.
    pub rms: f64,
    /// Largest sample distance, divided by the diagonal.
    pub max: f64,
}

/// How densely surfaces are sampled, and the seed of the sampling.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricOptions {
    /// Number of area-weighted random points sampled on each surface per pose (the vertices are
    /// sampled in addition). Default 20 000, which puts the RMS's sampling noise well below the
    /// differences between simplification methods while keeping a pose cheap.
    pub samples: usize,
    /// Seed of the sampling stream, so that every run samples the same points.
    pub seed: u64,
    /// Draw each pose's area samples with a seed of its own (derived from `seed` and the
    /// pose) instead of the same stream in every pose. A figure over poses then averages over as many distinct
    /// points as all its poses have, not over one pose's: a part that moves rigidly is
    /// otherwise measured at the same points in every pose, so its sampling error never
    /// averages out. Off by default (`skinlod compare`, the judge of docs/results.md,
    /// measures the same points in every pose); the error report of `skinlod simplify`
    /// turns it on and spends fewer samples per pose for the same precision.
    pub pose_seeds: bool,
}

/// The seed of pose `k`'s samples from the first pose's `seed` (pose 0 keeps `seed`): a
/// stream of its own per pose, the same on every run. The stratification keeps sample `i`
/// in the same slice of the surface's area in every pose, so one pose's nearest triangles
/// still seed another's queries.
pub(crate) fn pose_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(k as u64))
}

impl MetricOptions {
    /// The options pose `k` samples with: these, with its own seed if
    /// [`MetricOptions::pose_seeds`].
    pub(crate) fn for_pose(&self, k: usize) -> MetricOptions {
        if self.pose_seeds {
            MetricOptions {
                seed: pose_seed(self.seed, k),
                ..self.clone()
            }
        } else {
            self.clone()
        }
    }
}

impl Default for MetricOptions {
    /// 20 000 samples per surface and a fixed seed.
    fn default() -> Self {
        MetricOptions {
            samples: 20_000,
            seed: 0x5EED_5C1A_u64,
            pose_seeds: false,
        }
    }
}

/// A posed triangle surface prepared for distance queries: a BVH over its triangles and
/// deterministic area-weighted sample points (plus its vertices), built once.
///
/// Building the BVH is the expensive part of a distance query set, so a surface is built once
/// per posed mesh and then queried by every sample of every surface it is compared with.
#[derive(Clone)]
pub struct Surface {
    /// The BVH over the usable triangles; `None` for an empty or invalid surface.
    mesh: Option<TriangleTree>,
    /// Sample points: the area-weighted samples, then every used vertex in index order.
    samples: Vec<DVec3>,
    /// How many of `samples` are area samples (the rest are vertices).
    area_count: usize,
    /// The triangle (index into the triangles it was built from) of each area sample, so
    /// that per-group figures ([`GroupedReference`]) can tell which group a sample is on.
    area_triangles: Vec<u32>,
    /// Bounding-box diagonal of the used vertices.
    diagonal: f64,
    /// Distances below this are rounding noise and snap to zero.
    snap: f64,
    /// False when the input had non-finite coordinates or broken indices.
    valid: bool,
    /// True when the BVH was refitted from another surface's instead of built.
    refitted: bool,
}

impl Surface {
    /// Prepares the surface of `triangles` (vertex indices into `positions`) for distance
    /// queries: builds the BVH and draws `options.samples` stratified, area-weighted samples
    /// (zero-area triangles get none), then appends every vertex a triangle uses.
    ///
    /// Never panics: an index past `positions` or a non-finite used position gives an invalid
    /// surface whose distances are NaN (see the module docs).
    pub fn new(positions: &[DVec3], triangles: &[[u32; 3]], options: &MetricOptions) -> Surface {
        Self::build(positions, triangles, options, None)
    }

    /// The same surface as [`Surface::new`] gives for these positions of the triangles `self`
    /// was built from (the same `triangles`), with the BVH refitted to them
    /// instead of built anew.
    ///
    /// Refitting is linear in the triangles where a build is not, and as exact: it keeps the
    /// tree's structure and only moves its boxes, which the nearest-point query uses to
    /// prune, never to decide. A skinned pose moves limbs as wholes, so the bind-pose tree
    /// stays a good one (measured: `skinlod simplify` user time on the 114,688-triangle
    /// column 6.5 -> 5.3 s; BrainStem and Michelle faster too, with identical reports).
    pub fn reposed(
        &self,
        positions: &[DVec3],
        triangles: &[[u32; 3]],
        options: &MetricOptions,
    ) -> Surface {
        Self::build(positions, triangles, options, self.mesh.as_ref())
    }

    fn build(
        positions: &[DVec3],
        triangles: &[[u32; 3]],
        options: &MetricOptions,
        template: Option<&TriangleTree>,
    ) -> Surface {
        let n = positions.len();
        let mut used = vec![false; n];
        let mut valid = true;
        for tri in triangles {
            for &v in tri {
                match used.get_mut(v as usize) {
                    Some(u) => *u = true,
                    None => valid = false,
                }
            }
        }
        if valid {
            valid = used
                .iter()
                .zip(positions)
                .all(|(&u, p)| !u || p.is_finite());
        }
        if !valid {
            return Surface {
                mesh: None,
                samples: Vec::new(),
                area_count: 0,
                area_triangles: Vec::new(),
                diagonal: f64::NAN,
                snap: 0.0,
                valid: false,
                refitted: false,
            };
        }

        // Bounding box and coordinate magnitude of the used vertices.
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let mut any = false;
        for (p, _) in positions.iter().zip(&used).filter(|(_, &u)| u) {
            lo = lo.min(*p);
            hi = hi.max(*p);
            any = true;
        }
        let (diagonal, magnitude) = if any {
            let d = (hi - lo).length();
            (d, lo.abs().max(hi.abs()).max_element().max(d))
        } else {
            (0.0, 0.0)
        };

        let (mut samples, area_triangles) = area_samples(positions, triangles, options);
        let area_count = samples.len();
        samples.extend(
            positions
                .iter()
                .zip(&used)
                .filter(|(_, &u)| u)
                .map(|(p, _)| *p),
        );

        let mut refitted = false;
        let mesh = match template {
            Some(t) if t.triangles() == triangles => {
                refitted = true;
                Some(t.reposed(positions))
            }
            _ => TriangleTree::new(positions, triangles),
        };

        Surface {
            mesh,
            samples,
            area_count,
            area_triangles,
            diagonal,
            snap: SNAP_RELATIVE * magnitude,
            valid: true,
            refitted,
        }
    }

    /// Whether [`Surface::reposed`] could refit the template's BVH (the same
    /// triangles) rather than fall back to a build. Both answer the same; this says which
    /// path ran, so that tests and profiles can tell.
    pub fn refitted(&self) -> bool {
        self.refitted
    }

    /// Bounding-box diagonal of the surface (of the vertices its triangles use); `0.0` for an
    /// empty surface, NaN for an invalid one. [`Reference`] divides distances by the posed
    /// original's diagonal.
    pub fn diagonal(&self) -> f64 {
        self.diagonal
    }

    /// Distance from `p` to the nearest point of the surface.
    ///
    /// [`f64::INFINITY`] for an empty surface; NaN for an invalid surface or a non-finite `p`;
    /// exactly `0.0` when `p` lies on the surface up to rounding (see the module docs).
    pub fn distance(&self, p: DVec3) -> f64 {
        if !self.valid || !p.is_finite() {
            return f64::NAN;
        }
        let Some(mesh) = &self.mesh else {
            return f64::INFINITY;
        };
        match nearest_squared(mesh, p, f64::MAX, None) {
            Some((_, d2)) => self.snap_distance(d2.sqrt()),
            None => f64::INFINITY,
        }
    }

    /// [`Surface::distance`] and the nearest triangle (its index in the BVH), for a valid,
    /// non-empty surface and a finite `q`; `hint`, a triangle near `q` (the predecessor's
    /// nearest) with its squared distance, bounds the search by that distance: an exact upper
    /// bound, far tighter than the triangle inequality gives, so the traversal prunes most of
    /// the tree. The bound only prunes: the distance is the exact minimum whatever the hint.
    fn distance_near(
        &self,
        mesh: &TriangleTree,
        q: DVec3,
        hint: Option<(u32, f64)>,
    ) -> (f64, Option<u32>) {
        match nearest_hinted(mesh, q, hint) {
            Some((leaf, d2)) => (self.snap_distance(d2.sqrt()), Some(leaf)),
            None => (f64::INFINITY, None),
        }
    }

    /// The distance from `p` to the surface as an [`Answer`]: with a `cap` and a `hint`
    /// whose own distance is not above the cap, that distance (an upper bound, not exact);
    /// otherwise the exact minimum, the hint bounding the search as in
    /// [`Surface::distance_near`]. Any surface, any point (see [`Surface::distance`]).
    ///
    /// Under a cap, a seed that already proves its point below the cap is the answer without
    /// measuring the predecessor's triangle too: most vertex samples of a dense original end
    /// there, so that is one exact triangle test per vertex and pose instead of two. The
    /// bound is then the seed's rather than the nearer of the two, which changes no figure:
    /// a bound is only given where it cannot raise the maximum it serves.
    fn answer(&self, p: DVec3, hint: Option<u32>, seed: u32, cap: Option<f64>) -> Answer {
        let Some(mesh) = self.mesh.as_ref().filter(|_| self.valid && p.is_finite()) else {
            return Answer::exact(self.distance(p), None);
        };
        // A triangle's distance as the answer, when it is within the cap.
        let within_cap = |known: Option<(u32, f64)>| {
            let (cap, (leaf, d2)) = (cap?, known?);
            let bound = self.snap_distance(d2.sqrt());
            (bound <= cap).then_some(Answer {
                d: bound,
                triangle: leaf,
                exact: false,
            })
        };
        let seeded = (seed < mesh.len() as u32).then(|| (seed, triangle_squared(mesh, p, seed)));
        if let Some(a) = within_cap(seeded) {
            return a;
        }
        let hint = nearer_hint(mesh, p, hint, seeded);
        if let Some(a) = within_cap(hint) {
            return a;
        }
        let (d, leaf) = self.distance_near(mesh, p, hint);
        Answer::exact(d, leaf)
    }

    /// The nearest point of the surface to each of `points`, in order: its triangle (an index
    /// into the triangles the surface was built from), its barycentric coordinates there and
    /// the point itself; `None` for an empty or invalid surface or a non-finite point. Exact
    /// whatever the chunking and the `seeds` (a triangle per point near which to start, e.g.
    /// its nearest in an earlier round; `u32::MAX` for none), as [`Surface::query`]: the
    /// refit of a LOD's vertices ([`crate::refit`]) pulls each sample's correspondence
    /// through these coordinates.
    pub(crate) fn nearest_points(
        &self,
        points: &[DVec3],
        seeds: Option<&[u32]>,
    ) -> Vec<Option<Nearest>> {
        let Some(mesh) = self.mesh.as_ref().filter(|_| self.valid) else {
            return vec![None; points.len()];
        };
        self.query(points, None, seeds)
            .iter()
            .zip(points)
            .map(|(a, &p)| {
                if a.triangle as usize >= mesh.len() {
                    return None;
                }
                let [x, y, z] = mesh.corners(a.triangle);
                let (point, bary) = closest_point(p, x, y, z);
                Some(Nearest {
                    triangle: a.triangle,
                    bary,
                    point,
                })
            })
            .collect()
    }

    /// The sample points of this surface, in a fixed order: the area-weighted samples, then
    /// every used vertex by increasing index. Exposed so that callers and tests can check or
    /// visualise what is measured.
    pub fn samples(&self) -> &[DVec3] {
        &self.samples
    }

    /// The area-weighted samples only (the first part of [`Surface::samples`]): the ones the
    /// RMS integrates over.
    pub fn area_samples(&self) -> &[DVec3] {
        &self.samples[..self.area_count]
    }

    /// False when the surface was built from non-finite positions or out-of-range indices; its
    /// distances are then NaN.
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// The distances of `from`'s samples (area samples, then vertices) to this surface, in
    /// order: exact for the area samples; a vertex's may instead be an upper bound not above
    /// the largest area sample's distance.
    ///
    /// Vertices are samples for the maximum only, and most lie far closer to the other
    /// surface than its worst area sample: for those, the distance to the triangle nearest
    /// the previous sample already proves they cannot raise the maximum, and the BVH need not
    /// be searched (on a dense original, its vertices are most of the queries). The RMS
    /// (area samples) and the maximum of [`two_sided_stats`] are exactly what exact
    /// distances give.
    ///
    /// `seeds`, where `from`'s samples found their nearest triangles of this surface in
    /// another pose of the same two meshes, give each query a second hint.
    fn sample_distances(&self, from: &Surface, seeds: Option<&Seeds>) -> Vec<Answer> {
        let split = from.area_count.min(from.samples.len());
        let (area, vertices) = from.samples.split_at(split);
        let seed = seeds.map(|s| s.of(from));
        let (area_seeds, vertex_seeds) = match &seed {
            Some(s) => {
                let (a, v) = s.split_at(split);
                (Some(a), Some(v))
            }
            None => (None, None),
        };
        let mut out = self.query(area, None, area_seeds);
        let cap = out.iter().fold(0.0, |m, a| nan_max(m, a.d));
        out.extend(self.query(vertices, cap.is_finite().then_some(cap), vertex_seeds));
        out
    }

    /// The distances of `from`'s area samples to this surface, in order, exact; seeded as in
    /// [`Surface::sample_distances`].
    fn area_distances(&self, from: &Surface, seeds: Option<&Seeds>) -> Vec<Answer> {
        let seed = seeds.map(|s| s.of(from));
        let seed = seed.as_ref().map(|s| &s[..from.area_count]);
        self.query(from.area_samples(), None, seed)
    }

    /// [`Surface::answer`] for each of `points` in order, in parallel over fixed chunks,
    /// each point's hints being its predecessor's triangle in the chunk and its seed, if any
    /// (so that answers do not depend on the thread count).
    ///
    /// Inside a chunk, the triangle nearest to the previous point bounds the next point's
    /// distance by its own (see [`Surface::distance_near`]), which lets the BVH traversal
    /// prune most of the tree when consecutive samples are close, as they are (samples
    /// follow the triangle order, vertices the index order). The bound only prunes: every
    /// exact distance is still the exact minimum, so results do not depend on the chunking.
    fn query(&self, points: &[DVec3], cap: Option<f64>, seeds: Option<&[u32]>) -> Vec<Answer> {
        let mut out = vec![Answer::exact(0.0, None); points.len()];
        out.par_chunks_mut(QUERY_CHUNK)
            .zip(points.par_chunks(QUERY_CHUNK))
            .enumerate()
            .for_each(|(chunk, (out, points))| {
                let mut hint = None;
                let first = chunk * QUERY_CHUNK;
                for (i, (o, &p)) in out.iter_mut().zip(points).enumerate() {
                    let seed = seeds.map_or(u32::MAX, |s| s[first + i]);
                    *o = self.answer(p, hint, seed, cap);
                    if o.triangle != u32::MAX {
                        hint = Some(o.triangle);
                    }
                }
            });
        out
    }

    #[inline]
    fn snap_distance(&self, d: f64) -> f64 {
        if d <= self.snap {
            0.0
        } else {
            d
        }
    }
}

/// The point of a surface nearest to a query point (see [`Surface::nearest_points`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Nearest {
    /// The triangle, as an index into the triangles the surface was built from.
    pub triangle: u32,
    /// Barycentric coordinates of the point in it.
    pub bary: [f64; 3],
    /// The point.
    pub point: DVec3,
}

/// Where the samples of one surface found their nearest triangles of another in one pose:
/// the hints for the same queries in another pose of the same two meshes.
///
/// A skinned pose moves the surface locally rigidly, so a sample's nearest triangle rarely
/// changes from pose to pose: started from it, a query prunes almost all of the tree, and a
/// vertex that cannot raise the maximum is told so without a search. Seeds only prune, as
/// every hint: distances, hence figures, are the same without them. Area samples are drawn
/// anew in each pose, so theirs are kept per triangle of the sampled surface (the last
/// sample's), the vertices' per vertex. A dense surface has fewer area samples per pose than
/// triangles, so most triangles got none in the seeding pose: theirs start where the vertex
/// sample of their first corner ended, a triangle next to the answer.
pub(crate) struct Seeds {
    by_triangle: Vec<u32>,
    by_vertex: Vec<u32>,
}

impl Seeds {
    /// The seeds of `from`'s samples from their `answers` (as [`Surface::sample_distances`]
    /// gave them).
    fn new(from: &Surface, answers: &[Answer]) -> Seeds {
        let split = from.area_count.min(answers.len());
        let by_vertex = answers[split..].iter().map(|a| a.triangle).collect();
        Seeds::with_vertices(from, &answers[..split], by_vertex)
    }

    /// The seeds of `from`'s area samples from their `area` answers, and of its vertex
    /// samples `by_vertex` (found by other queries: [`Seeds::new`] takes them from the same
    /// answers).
    fn with_vertices(from: &Surface, area: &[Answer], by_vertex: Vec<u32>) -> Seeds {
        // A surface without a tree has no triangles, hence no area samples.
        let mut by_triangle = match &from.mesh {
            Some(mesh) => corner_seeds(mesh.triangles(), &by_vertex),
            None => Vec::new(),
        };
        for (t, a) in from.area_triangles.iter().zip(area) {
            by_triangle[*t as usize] = a.triangle;
        }
        Seeds {
            by_triangle,
            by_vertex,
        }
    }

    /// One seed per sample of `from` (`u32::MAX`: none), in the order of its samples.
    fn of(&self, from: &Surface) -> Vec<u32> {
        let area = from.area_triangles.iter().map(|&t| {
            self.by_triangle
                .get(t as usize)
                .copied()
                .unwrap_or(u32::MAX)
        });
        let vertices = (0..from.samples.len() - from.area_count)
            .map(|k| self.by_vertex.get(k).copied().unwrap_or(u32::MAX));
        area.chain(vertices).collect()
    }
}

/// Per triangle of `triangles`, the seed of its first corner's vertex sample (`by_vertex`, in
/// the order of the vertices the triangles use, as a [`Surface`]'s vertex samples are).
fn corner_seeds(triangles: &[[u32; 3]], by_vertex: &[u32]) -> Vec<u32> {
    let n = triangles
        .iter()
        .flatten()
        .max()
        .map_or(0, |&v| v as usize + 1);
    let rank = vertex_ranks(n, triangles);
    triangles
        .iter()
        .map(|t| {
            by_vertex
                .get(rank[t[0] as usize] as usize)
                .copied()
                .unwrap_or(u32::MAX)
        })
        .collect()
}

/// Per vertex of `0..n`, its place among the vertices `triangles` use, in index order (the
/// order of a [`Surface`]'s vertex samples); `u32::MAX` for one no triangle uses (or past
/// `n`).
fn vertex_ranks(n: usize, triangles: &[[u32; 3]]) -> Vec<u32> {
    let mut rank = vec![u32::MAX; n];
    for &v in triangles.iter().flatten() {
        if let Some(r) = rank.get_mut(v as usize) {
            *r = 0;
        }
    }
    for (next, r) in rank.iter_mut().filter(|r| **r == 0).enumerate() {
        *r = next as u32;
    }
    rank
}

/// Of the predecessor's triangle `hint` and the `seed` triangle with its squared distance to
/// `p` (already measured), the one nearer to `p`, with its squared distance (computed once:
/// every later use of the hint, the cap and the search's bound, needs it).
#[inline]
fn nearer_hint(
    mesh: &TriangleTree,
    p: DVec3,
    hint: Option<u32>,
    seed: Option<(u32, f64)>,
) -> Option<(u32, f64)> {
    let Some(s) = seed else {
        return hint.map(|t| (t, triangle_squared(mesh, p, t)));
    };
    match hint {
        Some(h) if h != s.0 => {
            let h = (h, triangle_squared(mesh, p, h));
            Some(if s.1 < h.1 { s } else { h })
        }
        _ => Some(s),
    }
}

/// The nearest triangle of `mesh` to `p` and its squared distance, the search bounded by
/// `hint`, a triangle and its squared distance (which only prunes: the same minimum without
/// it), falling back to an unbounded search.
#[inline]
fn nearest_hinted(mesh: &TriangleTree, p: DVec3, hint: Option<(u32, f64)>) -> Option<(u32, f64)> {
    let bounded = hint.and_then(|(t, d2)| {
        // Slack so that rounding never excludes the hint itself.
        let slack = d2 * (1.0 + 1e-9) + f64::MIN_POSITIVE;
        d2.is_finite()
            .then(|| nearest_squared(mesh, p, slack, Some((t, d2))))
            .flatten()
    });
    bounded.or_else(|| nearest_squared(mesh, p, f64::MAX, None))
}

/// Squared distance from `p` to triangle `t` of `mesh`.
#[inline]
fn triangle_squared(mesh: &TriangleTree, p: DVec3, t: u32) -> f64 {
    let [a, b, c] = mesh.corners(t);
    point_triangle_squared(p, a, b, c)
}

/// The nearest triangle of `mesh` to `p` and its squared distance, if one is nearer than
/// `sqrt(max_squared)`: the tree's search with the plain closest-point test.
#[inline]
fn nearest_squared(
    mesh: &TriangleTree,
    p: DVec3,
    max_squared: f64,
    known: Option<(u32, f64)>,
) -> Option<(u32, f64)> {
    mesh.nearest(p, max_squared, known, |p, [a, b, c]| {
        point_triangle_squared(p, *a, *b, *c)
    })
}

/// Squared distance from `p` to triangle `abc` (see [`closest_point`]).
#[inline]
fn point_triangle_squared(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    (p - closest_point(p, a, b, c).0).length_squared()
}

/// The point of triangle `abc` nearest to `p` and its barycentric coordinates, by the
/// Voronoi regions of its vertices, edges and face (Ericson, Real-Time Collision Detection,
/// 5.1.5). A triangle without area is the union of its edges, and is measured as such.
/// The distance queries and the texture measure ([`texcoord`]) share it, so that both find
/// the same point.
fn closest_point(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let on_edges = || {
        let corners = [a, b, c];
        let mut best = (a, [1.0, 0.0, 0.0], f64::INFINITY);
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            let (x, t) = on_segment(p, corners[i], corners[j]);
            let d2 = (p - x).length_squared();
            if d2 < best.2 {
                let mut w = [0.0; 3];
                w[i] += 1.0 - t;
                w[j] += t;
                best = (x, w, d2);
            }
        }
        (best.0, best.1)
    };
    let (ab, ac, ap) = (b - a, c - a, p - a);
    // The regions below divide by |ab|^2, |ac|^2, |bc|^2 and the squared doubled area.
    if !(ab.cross(ac).length_squared() > 0.0) {
        return on_edges();
    }
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    if !(denom > 0.0) {
        // Rounding on an almost flat triangle: its edges are as near as its face.
        return on_edges();
    }
    let (v, w) = (vb / denom, vc / denom);
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// The point of segment `ab` nearest to `p` (`a` when `a == b`) and its parameter along it.
fn on_segment(p: DVec3, a: DVec3, b: DVec3) -> (DVec3, f64) {
    let ab = b - a;
    let l2 = ab.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t, t)
}

/// Barycentric coordinates of the point of triangle `abc` nearest to `p`, and its squared
/// distance: [`closest_point`] for this crate's vectors (the simplifier places attributes
/// with it).
pub(crate) fn nearest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> ([f64; 3], f64) {
    let (x, w) = closest_point(p, a, b, c);
    (w, (p - x).length_squared())
}

/// The area samples [`Surface::new`] would draw on these triangles with `options`, without
/// building a surface: a second, independent sample set of a surface whose BVH exists.
pub(crate) fn draw_area_samples(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    options: &MetricOptions,
) -> Vec<DVec3> {
    area_samples(positions, triangles, options).0
}

/// `count` area-weighted samples on the triangles, stratified along the cumulative area: sample
/// `i` falls in the `i`-th of `count` equal slices of total area, so every part of the surface
/// gets its share (lower variance than independent draws). Inside its triangle a sample is
/// uniform. Triangles with zero (or non-finite) area are skipped.
pub(crate) fn area_samples(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    options: &MetricOptions,
) -> (Vec<DVec3>, Vec<u32>) {
    let corners = |t: &[u32; 3]| {
        [
            positions[t[0] as usize],
            positions[t[1] as usize],
            positions[t[2] as usize],
        ]
    };
    // (triangle, cumulative area up to and including it), positive-area triangles only.
    let mut cumulative: Vec<(usize, f64)> = Vec::with_capacity(triangles.len());
    let mut total = 0.0;
    for (i, t) in triangles.iter().enumerate() {
        let [a, b, c] = corners(t);
        let area = 0.5 * (b - a).cross(c - a).length();
        if area > 0.0 && area.is_finite() {
            total += area;
            cumulative.push((i, total));
        }
    }
    let count = options.samples;
    if cumulative.is_empty() || count == 0 || !total.is_finite() {
        return (Vec::new(), Vec::new());
    }

    let mut rng = SplitMix64(options.seed);
    let mut out = Vec::with_capacity(count);
    let mut on = Vec::with_capacity(count);
    let mut j = 0;
    let last = cumulative.len() - 1;
    for i in 0..count {
        let u = ((i as f64 + rng.unit()) / count as f64 * total).min(total);
        // `u` increases with `i`, so the triangle pointer only moves forward.
        while j < last && cumulative[j].1 <= u {
            j += 1;
        }
        let [a, b, c] = corners(&triangles[cumulative[j].0]);
        let s = rng.unit().sqrt();
        let r = rng.unit();
        out.push(a * (1.0 - s) + b * (s * (1.0 - r)) + c * (s * r));
        on.push(cumulative[j].0 as u32);
    }
    (out, on)
}

/// Maximum that propagates NaN (unlike [`f64::max`], which drops it), so that invalid input
/// can never hide behind a valid pose.
#[inline]
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Divides a raw distance by the diagonal, keeping an exact zero at zero even when the diagonal
/// is zero (a surface compared with itself).
#[inline]
fn relative(raw: f64, diagonal: f64) -> f64 {
    if raw == 0.0 {
        0.0
    } else {
        raw / diagonal
    }
}

/// Two-sided (METRO-style) distance: samples of a to surface b and samples of b to surface a.
/// The RMS is `sqrt((ms(a->b) + ms(b->a)) / 2)` over area samples, the max covers every sample
/// including vertices; both are divided by `diagonal` (callers pass the original's posed bbox
/// diagonal).
///
/// Two-sided because either one-sided distance misses errors: a simplified mesh can lie close
/// to the original everywhere while leaving holes or shrinking a limb, which only the samples
/// of the original see, and vice versa. With no samples at all (two empty surfaces) the result
/// is zero. A zero `diagonal` turns any nonzero distance into infinity.
pub fn two_sided(a: &Surface, b: &Surface, diagonal: f64) -> DistanceStats {
    two_sided_seeded(a, b, diagonal, None).0
}

/// The figures of a comparison with an invalid surface.
const NAN_STATS: DistanceStats = DistanceStats {
    rms: f64::NAN,
    max: f64::NAN,
};

/// `measure(k, seeds)` for every pose `k` of `poses`, in order: the first alone (its queries
/// in parallel), then the others in parallel, each seeded by the seeds the first returned
/// ([`Seeds`]). The figures are those of unseeded queries; the tree walks are fewer.
fn seeded_over_poses<T: Send, S: Sync>(
    poses: usize,
    measure: impl Fn(usize, Option<&S>) -> (T, Option<S>) + Sync,
) -> Vec<T> {
    let mut out = Vec::with_capacity(poses);
    if poses > 0 {
        let (first, seeds) = measure(0, None);
        out.push(first);
        let rest: Vec<T> = (1..poses)
            .into_par_iter()
            .map(|k| measure(k, seeds.as_ref()).0)
            .collect();
        out.extend(rest);
    }
    out
}

/// [`two_sided`] with the seeds of both directions from another pose (a's samples on b,
/// then b's on a), and this pose's seeds for the next.
fn two_sided_seeded(
    a: &Surface,
    b: &Surface,
    diagonal: f64,
    seeds: Option<&(Seeds, Seeds)>,
) -> (DistanceStats, Option<(Seeds, Seeds)>) {
    if !a.valid || !b.valid {
        return (NAN_STATS, None);
    }
    let ab = b.sample_distances(a, seeds.map(|s| &s.0));
    let ba = a.sample_distances(b, seeds.map(|s| &s.1));
    let next = (Seeds::new(a, &ab), Seeds::new(b, &ba));
    let plain = |v: &[Answer]| v.iter().map(|a| a.d).collect::<Vec<f64>>();
    let stats = two_sided_stats(
        (&plain(&ab), a.area_count),
        (&plain(&ba), b.area_count),
        diagonal,
    );
    (stats, Some(next))
}

/// The statistics of [`two_sided`] from its two lists of distances, each given with the
/// number of area samples at its front (the rest are vertices, counted in the maximum only).
fn two_sided_stats(
    (ab, a_area): (&[f64], usize),
    (ba, b_area): (&[f64], usize),
    diagonal: f64,
) -> DistanceStats {
    if ab.is_empty() && ba.is_empty() {
        return DistanceStats::default();
    }
    // RMS integrates over area: each direction's mean square over its area samples, and the
    // two directions weigh the same whatever their sample counts. Vertices are extra samples
    // for the maximum only (a dense original would otherwise dominate the RMS).
    let mean_sq = |d: &[f64]| -> Option<f64> {
        (!d.is_empty()).then(|| d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64)
    };
    let ms: Vec<f64> = [
        mean_sq(&ab[..a_area.min(ab.len())]),
        mean_sq(&ba[..b_area.min(ba.len())]),
    ]
    .into_iter()
    .flatten()
    .collect();
    let sum_sq = if ms.is_empty() {
        0.0
    } else {
        ms.iter().sum::<f64>() / ms.len() as f64
    };
    let mut max = 0.0;
    for &d in ab.iter().chain(ba) {
        max = nan_max(max, d);
    }
    DistanceStats {
        rms: relative(sum_sq.sqrt(), diagonal),
        max: relative(max, diagonal),
    }
}

/// Summary over a list of poses: rms = mean over poses of per-pose rms; max = worst pose's max;
/// worst_rms = largest per-pose rms.
///
/// The mean RMS is the headline number (how good the LOD looks on average), the maximum and
/// worst RMS show whether some pose breaks it.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Mean over poses of the per-pose RMS.
    pub rms: f64,
    /// Largest per-pose maximum.
    pub max: f64,
    /// Largest per-pose RMS.
    pub worst_rms: f64,
    /// The per-pose statistics, in pose order.
    pub per_pose: Vec<DistanceStats>,
}

impl Summary {
    /// Summarises per-pose statistics (in pose order). An empty list gives all zeros and an
    /// empty `per_pose`; a NaN in any pose makes the corresponding summary fields NaN.
    pub fn from_poses(per_pose: Vec<DistanceStats>) -> Summary {
        if per_pose.is_empty() {
            return Summary::default();
        }
        let mut sum = 0.0;
        let mut max = 0.0;
        let mut worst_rms = 0.0;
        for s in &per_pose {
            sum += s.rms;
            max = nan_max(max, s.max);
            worst_rms = nan_max(worst_rms, s.rms);
        }
        Summary {
            rms: sum / per_pose.len() as f64,
            max,
            worst_rms,
            per_pose,
        }
    }
}

/// The error of one simplified mesh: summaries over the fit poses and over the held-out poses.
///
/// Kept apart because the simplifier optimised for the fit poses; only the held-out numbers show
/// whether the result generalises to poses it never saw.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ErrorReport {
    /// Over [`PoseSet::fit`].
    pub fit: Summary,
    /// Over [`PoseSet::heldout`].
    pub heldout: Summary,
}

/// The original mesh posed at every fit and held-out pose, prepared once so many simplified
/// versions can be measured against it cheaply.
///
/// The first pose's [`Surface`] (BVH, samples, diagonal) is built once and kept, and so are
/// the original's positions in every other pose; an evaluation refits a copy of the first
/// pose's tree to each other pose as it measures it. Keeping every pose's tree instead (as
/// this once did) made `skinlod simplify` on BrainStem (61,666 triangles, 31 poses, and its
/// 60 primitives' own trees) peak at 774 MB instead of 177 MB, and touching that much fresh
/// memory cost more than the refits it saved; [`Reference::evaluate_many`] measures several LODs per posed
/// original, so a chain of levels refits each pose once.
pub struct Reference {
    /// The poses, fit first, then held-out.
    poses: Vec<Pose>,
    /// Number of fit poses at the front of `poses`.
    fit_count: usize,
    /// The original's triangles (vertex indices) and its positions in every pose.
    triangles: Vec<[u32; 3]>,
    posed: Vec<Vec<DVec3>>,
    /// The posed original in the first pose, whose tree the others refit.
    first: Option<Surface>,
    options: MetricOptions,
}

impl Reference {
    /// Poses `original` (with its own weights) at every pose of `poses` and prepares the
    /// first posed surface.
    pub fn new(original: &SkinnedMesh, poses: &PoseSet, options: &MetricOptions) -> Reference {
        let all: Vec<Pose> = poses.fit.iter().chain(&poses.heldout).cloned().collect();
        let triangles = safe_vertex_triangles(original);
        let posed: Vec<Vec<DVec3>> = all
            .par_iter()
            .map(|pose| posed_positions(pose, original))
            .collect();
        // One BVH, built in the first pose (the bind pose, where poses come from a file) and
        // refitted to the others: building is most of the cost of a posed surface.
        let first = posed.first().map(|p| Surface::new(p, &triangles, options));
        Reference {
            poses: all,
            fit_count: poses.fit.len(),
            triangles,
            posed,
            first,
            options: options.clone(),
        }
    }

    /// The posed original in pose `k`: the first pose's surface, or its tree refitted.
    fn with_surface<R>(&self, k: usize, f: impl FnOnce(&Surface) -> R) -> R {
        let first = self
            .first
            .as_ref()
            .expect("a reference with poses has a first");
        if k == 0 {
            f(first)
        } else {
            let options = self.options.for_pose(k);
            f(&first.reposed(&self.posed[k], &self.triangles, &options))
        }
    }

    /// Poses `simplified` (with ITS OWN weights, crate::Pose::skin_mesh) at the same poses and
    /// measures it against the original.
    ///
    /// Each pose's distance is [`two_sided`] divided by the posed original's diagonal.
    pub fn evaluate(&self, simplified: &SkinnedMesh) -> ErrorReport {
        self.evaluate_many(&[simplified])
            .pop()
            .expect("one report per mesh")
    }

    /// [`Reference::evaluate`] of each of `simplified` (e.g. the levels of a LOD chain), with
    /// each pose's original posed once for all of them.
    pub fn evaluate_many(&self, simplified: &[&SkinnedMesh]) -> Vec<ErrorReport> {
        let triangles: Vec<Vec<[u32; 3]>> = simplified
            .iter()
            .map(|m| safe_vertex_triangles(m))
            .collect();
        type PoseSeeds = Vec<(Option<(Seeds, Seeds)>, Surface)>;
        // Pose 0's answers seed the other poses' queries, and its LOD trees are refitted to
        // them (the figures are those of unseeded queries on fresh trees).
        let measure = |k: usize, first: Option<&PoseSeeds>| {
            self.with_surface(k, |original| {
                let mut stats = Vec::with_capacity(simplified.len());
                let mut next: PoseSeeds = Vec::with_capacity(simplified.len());
                let options = self.options.for_pose(k);
                for (m, mesh) in simplified.iter().enumerate() {
                    let posed = posed_positions(&self.poses[k], mesh);
                    let template = first.map(|f| &f[m]);
                    let s = match template {
                        Some((_, t)) => t.reposed(&posed, &triangles[m], &options),
                        None => Surface::new(&posed, &triangles[m], &options),
                    };
                    let seeds = template.and_then(|(s, _)| s.as_ref());
                    let (st, seeds) = two_sided_seeded(original, &s, original.diagonal(), seeds);
                    stats.push(st);
                    next.push((seeds, s));
                }
                (stats, Some(next))
            })
        };
        let per_pose = seeded_over_poses(self.poses.len(), measure);
        (0..simplified.len())
            .map(|m| {
                let stats: Vec<DistanceStats> = per_pose.iter().map(|p| p[m]).collect();
                ErrorReport {
                    fit: Summary::from_poses(stats[..self.fit_count].to_vec()),
                    heldout: Summary::from_poses(stats[self.fit_count..].to_vec()),
                }
            })
            .collect()
    }
}

/// Convenience: Reference::new(original, poses, options).evaluate(simplified).
///
/// Use a [`Reference`] directly when measuring several simplified meshes against the same
/// original: it prepares the original only once.
pub fn evaluate(
    original: &SkinnedMesh,
    simplified: &SkinnedMesh,
    poses: &PoseSet,
    options: &MetricOptions,
) -> ErrorReport {
    Reference::new(original, poses, options).evaluate(simplified)
}

/// [`SkinnedMesh::vertex_triangles`] without its panic on a wedge index past the wedge list:
/// such a corner becomes `u32::MAX`, which [`Surface::new`] reports as an invalid surface.
fn safe_vertex_triangles(mesh: &SkinnedMesh) -> Vec<[u32; 3]> {
    mesh.triangles
        .iter()
        .map(|t| {
            t.map(|w| {
                mesh.wedge_vertex
                    .get(w as usize)
                    .copied()
                    .unwrap_or(u32::MAX)
            })
        })
        .collect()
}

/// [`Pose::skin_mesh`], except that a mesh the pose cannot skin (weights naming a bone the pose
/// lacks, or a weight list per vertex missing) gives all-NaN positions instead of a panic, so
/// that the surface is invalid and the report says NaN.
fn posed_positions(pose: &Pose, mesh: &SkinnedMesh) -> Vec<DVec3> {
    let skinnable = mesh.influences.len() == mesh.positions.len()
        && mesh
            .influences
            .iter()
            .all(|inf| inf.0.iter().all(|&(b, _)| (b as usize) < pose.skin.len()));
    if skinnable {
        pose.skin_mesh(mesh)
    } else {
        vec![DVec3::NAN; mesh.positions.len()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference builds one tree and refits it to every other pose (the cost its docs
    /// claim): a fallback to a build per pose would still answer right, so only this sees it.
    #[test]
    fn reference_refits_every_pose_after_the_first() {
        let model = crate::models::column(0.1, 2);
        let options = MetricOptions {
            samples: 100,
            seed: 1,
            pose_seeds: false,
        };
        let reference = Reference::new(&model.mesh, &model.poses, &options);
        assert!(reference.posed.len() > 2);
        assert!(reference.with_surface(0, |s| !s.refitted()));
        assert!((1..reference.posed.len()).all(|k| reference.with_surface(k, Surface::refitted)));
    }

    /// The model at `poses` bind poses (every pose the same shape), and a copy of it whose
    /// vertices are pushed off the surface by a fixed bumpy pattern: the "LOD" of the tests
    /// of [`MetricOptions::pose_seeds`], whose distance from the original is the same in
    /// every pose, so that only the sampling tells the poses apart.
    fn same_shape_in_every_pose(poses: usize) -> (SkinnedMesh, SkinnedMesh, PoseSet) {
        let model = crate::models::column(0.1, 2);
        let mut bumpy = model.mesh.clone();
        for (i, p) in bumpy.positions.iter_mut().enumerate() {
            let h =
                ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as f64 / (1u64 << 24) as f64;
            *p += DVec3::new(h - 0.5, 0.5 - h, h) * 0.02;
        }
        let bind = crate::Pose::bind(model.mesh.bone_count);
        let set = PoseSet {
            fit: vec![bind; poses],
            heldout: Vec::new(),
        };
        (model.mesh, bumpy, set)
    }

    /// With `pose_seeds` pose 0 samples what it always did and every other pose points of
    /// its own; without, every pose samples the same points (here all poses are the bind
    /// pose, so equal points are equal samples).
    #[test]
    fn pose_seeds_give_every_pose_points_of_its_own() {
        let (original, _, poses) = same_shape_in_every_pose(3);
        let samples = |pose_seeds: bool| -> Vec<Vec<DVec3>> {
            let options = MetricOptions {
                samples: 200,
                seed: 5,
                pose_seeds,
            };
            let reference = Reference::new(&original, &poses, &options);
            (0..3)
                .map(|k| reference.with_surface(k, |s| s.area_samples().to_vec()))
                .collect()
        };
        let (same, own) = (samples(false), samples(true));
        assert!(same.iter().all(|s| *s == same[0]));
        assert_eq!(own[0], same[0]);
        assert!(own[1] != own[0] && own[2] != own[0] && own[2] != own[1]);
        assert!(own.iter().all(|s| s.len() == same[0].len()));
    }

    /// What a seed per pose is for: over poses that do not change the distance, one seed
    /// measures the same points again, so the mean over poses is one pose's estimate, while a
    /// seed per pose averages independent ones. Over eight seeds, the mean over 16 poses of
    /// 200 samples is at least twice as close to a dense measure (20,000 samples) with a seed
    /// per pose (about four times, by the square root of 16, in expectation).
    #[test]
    fn pose_seeds_average_the_sampling_noise_out_over_poses() {
        let (original, lod, poses) = same_shape_in_every_pose(16);
        let dense_options = MetricOptions {
            samples: 20_000,
            seed: 1,
            pose_seeds: false,
        };
        let one = PoseSet {
            fit: poses.fit[..1].to_vec(),
            heldout: Vec::new(),
        };
        let dense = evaluate(&original, &lod, &one, &dense_options).fit.rms;
        assert!(dense > 0.0);
        let mut squared = [0.0f64; 2];
        for seed in 0..8u64 {
            for (i, pose_seeds) in [false, true].into_iter().enumerate() {
                let options = MetricOptions {
                    samples: 200,
                    seed: 100 + seed,
                    pose_seeds,
                };
                let report = evaluate(&original, &lod, &poses, &options);
                if !pose_seeds {
                    let first = report.fit.per_pose[0];
                    assert!(report.fit.per_pose.iter().all(|p| *p == first));
                }
                squared[i] += (report.fit.rms - dense).powi(2);
            }
        }
        let [same, own] = squared.map(f64::sqrt);
        assert!(own > 0.0 && own < 0.5 * same, "{own} vs {same}");
    }

    /// Seeds carry one pose's nearest triangles to another pose's samples (each vertex its
    /// own, each area sample its triangle's or, on a triangle without one, its first
    /// corner's), and a seed that proves a vertex cannot raise
    /// the maximum answers it without a search: the pruning [`Seeds`] exist for. (That
    /// seeded figures equal unseeded ones is `reference_is_the_per_pose_two_sided_distance`
    /// in tests/metric.rs and the grouped brute-force tests.)
    #[test]
    fn seeds_carry_nearest_triangles_across_poses() {
        let model = crate::models::column(0.05, 2);
        let options = MetricOptions {
            samples: 300,
            seed: 3,
            pose_seeds: false,
        };
        let mut lod = model.mesh.arrays().compact(|t| t % 3 != 0);
        for p in &mut lod.positions {
            p.x += 1e-3;
        }
        let poses: Vec<&Pose> = model.poses.fit.iter().collect();
        let surface = |mesh: &SkinnedMesh, pose: &Pose| {
            Surface::new(
                &posed_positions(pose, mesh),
                &mesh.vertex_triangles(),
                &options,
            )
        };
        let (a0, b0) = (surface(&model.mesh, poses[0]), surface(&lod, poses[0]));
        let answers = b0.sample_distances(&a0, None);
        let seeds = Seeds::new(&a0, &answers);
        let a1 = surface(&model.mesh, poses[1]);
        let of = seeds.of(&a1);
        assert_eq!(of.len(), a1.samples.len());
        for (k, a) in answers[a0.area_count..].iter().enumerate() {
            assert_eq!(of[a1.area_count + k], a.triangle, "vertex {k}");
        }
        // An area sample's seed is the last one's on its triangle in pose 0, else its first
        // corner's vertex's (every vertex of the column is used, so vertex samples are in
        // vertex order).
        let triangles = model.mesh.vertex_triangles();
        let (mut by_area, mut by_corner) = (0, 0);
        for (i, &t) in a1.area_triangles.iter().enumerate() {
            let last = a0
                .area_triangles
                .iter()
                .zip(&answers)
                .rfind(|(&u, _)| u == t)
                .map(|(_, a)| a.triangle);
            let corner = answers[a0.area_count + triangles[t as usize][0] as usize].triangle;
            assert_eq!(of[i], last.unwrap_or(corner), "area sample {i}");
            if last.is_some() {
                by_area += 1;
            } else {
                by_corner += 1;
            }
        }
        assert!(by_area > 10 && by_corner > 10, "{by_area} / {by_corner}");
        // Every vertex of pose 0 again, seeded by itself, with the cap of its own largest
        // area-sample distance: a vertex whose seed is within the cap needs no search.
        let cap = answers[..a0.area_count]
            .iter()
            .fold(0.0, |m, a| nan_max(m, a.d));
        let mut shortcut = 0;
        for (k, a) in answers[a0.area_count..].iter().enumerate() {
            let p = a0.samples[a0.area_count + k];
            let seeded = b0.answer(p, None, a.triangle, Some(cap));
            if a.d <= cap {
                assert!(!seeded.exact && seeded.triangle == a.triangle, "vertex {k}");
                shortcut += 1;
            }
        }
        assert!(shortcut > 0);
    }
}
