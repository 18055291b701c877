//! The last step of the articulated method: the LOD's rest positions refitted to the
//! original's surface in the fit poses, its triangles and weights fixed.
//!
//! Edge collapses place every vertex once, when its edge goes, at the minimum of the
//! quadrics it has gathered; later collapses around it never move it again. At a few dozen
//! or hundred triangles the accumulated planes are a poor picture of the surface they came
//! from (they sum distances to infinite planes, not to the triangles), and where the greedy
//! order went is fixed by then. So once the connectivity is final, the positions are fitted
//! to the surface itself, as Hoppe et al.'s mesh optimisation (SIGGRAPH 1993) does for one
//! pose: minimise, summed over the fit poses, the squared two-sided distance the error
//! report measures,
//!
//! ```text
//! E(v) = sum_j [ mean_s |x_s^j - P_j(v)(s)|^2  +  mean_t |P_j(v)(t) - c_t^j|^2 ]
//! ```
//!
//! where `x_s^j` are area samples of the posed original, `P_j(v)(s)` their nearest points on
//! the posed LOD, and `c_t^j` the nearest points of the posed original to samples `t` of the
//! posed LOD. A posed LOD vertex is `T_ij v_i` with its blended skin matrix `T_ij` fixed, so
//! with the correspondences (triangle and barycentrics) held, `E` is a linear least-squares
//! problem in the rest positions: one sparse 3x3-block system, solved by block-Jacobi
//! preconditioned conjugate gradients. Finding the correspondences anew and solving again
//! (iterative closest points) lowers the sampled `E` as long as the correspondences change
//! little between rounds, which a proximal term sees to by keeping each step near the
//! current positions (and vertices few samples see put); a vertex whose move would flip or
//! collapse one of its triangles in any fit pose keeps its position, and a final check on
//! samples the fit never saw decides whether the refit is kept at all.
//!
//! Only the fit poses are used: the held-out figures of the report stay what they say.

use crate::metric::{draw_area_samples, MetricOptions, Nearest, Surface};
use crate::{Pose, SkinnedMesh};
use glam::{DAffine3, DMat3, DVec3};
use rayon::prelude::*;

/// How hard the refit works.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefitOptions {
    /// Rounds of correspondence search and solve of a LOD with the full sample budget (0
    /// turns the refit off); a smaller LOD gets up to sixteen times as many, within the same
    /// number of queries per pose times [`RefitOptions::budget_share`], and keeps the best
    /// of its counts (see `refit`).
    pub iterations: usize,
    /// Most area samples of the original per pose and round (a small LOD gets fewer: 20 per
    /// vertex, at least 500); the LOD is sampled with three points per triangle, at most
    /// twice as many in all.
    pub samples: usize,
    /// Weight of the proximal term relative to each vertex's own share of the fit: larger
    /// values take smaller, safer steps.
    pub damping: f64,
    /// The share of a full-size LOD's queries this one may spend on extra rounds: 1 for a
    /// mesh on its own; a mesh of a file of several gets its share of the file's triangles,
    /// so that a file of many small meshes takes no longer than one of its size.
    pub budget_share: f64,
    /// The most poses the refit fits and checks (0: all): of more, the bind pose and those
    /// farthest from the poses already chosen ([`spread_poses`]). Every pose costs the refit
    /// the same (posing the original, its queries), while poses close to others add little:
    /// on the creature with 33 poses, 239,310 triangles to 10,000, the refit in 17 spread
    /// poses ends 0.9% above all 33's held-out RMS (0.01061 against 0.01052%; 49,728
    /// triangles to 5,000: 0.3%) at half the refit's time, and 16 poses given (17 with the
    /// bind pose) are refitted in all of them. The default, 17, leaves files at the default
    /// 8 fit poses, and up to 16, exactly as they were.
    pub max_poses: usize,
}

impl RefitOptions {
    /// No refit: the collapses' own positions are the result.
    pub const OFF: RefitOptions = RefitOptions {
        iterations: 0,
        samples: 4_000,
        damping: 0.1,
        budget_share: 1.0,
        max_poses: MAX_POSES,
    };
}

/// The default [`RefitOptions::max_poses`].
pub const MAX_POSES: usize = 17;

impl Default for RefitOptions {
    /// Two rounds of 4,000 samples per pose (more for a small LOD), damping 0.1, the whole
    /// budget.
    fn default() -> Self {
        RefitOptions {
            iterations: 2,
            samples: 4_000,
            damping: 0.1,
            budget_share: 1.0,
            max_poses: MAX_POSES,
        }
    }
}

/// Barycentric sample points of a LOD triangle: three points towards its corners, which
/// together fix the triangle's plane (a centroid alone would let it tilt about it).
const LOD_SAMPLES: [[f64; 3]; 3] = [
    [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
    [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
    [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
];

/// The most rounds a small LOD gets per round of [`RefitOptions::iterations`] (see `rounds`).
const MAX_ROUNDS_PER_ITERATION: usize = 16;

/// Samples of the original per LOD vertex and pose, below [`RefitOptions::samples`].
const SAMPLES_PER_VERTEX: usize = 20;

/// The fewest samples of the original per pose.
const MIN_SAMPLES: usize = 500;

/// The most area samples per pose (of the original, and as many of the LOD) the final check
/// measures each candidate with. The check only ranks a few candidates (the start and the
/// checkpoints) on the same points, so it needs far fewer than the fit, whose samples
/// shape every vertex: at 1,000 instead of the fit's 4,000 it picks the same candidate in
/// every LOD of the shared models (9 files at ratios 0.5, 0.25, 0.1 and 0.05: the same
/// output bytes) and costs a quarter; the check was two fifths of the refit on BrainStem and
/// Michelle.
const CHECK_SAMPLES: usize = 1_000;

/// Seed of the samples that check the refit, apart from those it fits to.
const CHECK_SEED: u64 = 0xC4EC_5EED;

/// Refits `lod`'s rest positions to `original`'s surface in `poses` (see the module docs).
/// Both meshes are in the same bind space with the same bones; `lod`'s triangles, weights
/// and attributes are left as they are. The refit is kept only where it lowers the two-sided
/// error of the fit poses measured with samples of its own (another seed than those it
/// fitted), so that it never trades a real error for a lower sampled one. Deterministic:
/// the result does not depend on the thread count.
pub fn refit(
    original: &SkinnedMesh,
    lod: &mut SkinnedMesh,
    poses: &[Pose],
    options: &RefitOptions,
) {
    if !worth_refitting(lod, poses, options) {
        return;
    }
    let samples = lod_samples(options, lod.positions.len());
    let prepared = Prepared::with_samples(original, poses, options, samples);
    refit_with(&prepared.originals, lod, options);
}

/// The original's side of a refit: the fit poses it uses ([`spread_poses`] of more than
/// [`RefitOptions::max_poses`]), and the original posed in them with its BVHs and area
/// samples. It depends on the original, the poses and the options alone, so it can be made
/// while the collapses run (on a core they leave idle) and serve every level of a chain:
/// [`refit_prepared`].
pub struct Prepared<'a> {
    originals: PosedOriginals<'a>,
}

impl<'a> Prepared<'a> {
    /// The original's side of refitting LODs of `original` in `poses` with `options`: for
    /// every LOD of at least [`RefitOptions::samples`] / 20 vertices, which gets the whole
    /// sample budget (smaller ones are sampled less, and [`refit_prepared`] prepares them
    /// their own). `poses` must not be empty.
    pub fn new(original: &'a SkinnedMesh, poses: &[Pose], options: &RefitOptions) -> Self {
        Prepared::with_samples(original, poses, options, options.samples)
    }

    fn with_samples(
        original: &'a SkinnedMesh,
        poses: &[Pose],
        options: &RefitOptions,
        samples: usize,
    ) -> Self {
        let poses = if options.max_poses > 0 && poses.len() > options.max_poses {
            spread_poses(original, poses, options.max_poses)
        } else {
            poses.to_vec()
        };
        let metric = MetricOptions {
            samples,
            ..MetricOptions::default()
        };
        Prepared {
            originals: PosedOriginals::new(original, original.vertex_triangles(), poses, metric),
        }
    }
}

/// [`refit`] with the original's side `prepared` for `original` and the same `poses` and
/// `options` (it is prepared again if `lod` is too small for its samples): the same result.
pub fn refit_prepared(prepared: &Prepared<'_>, lod: &mut SkinnedMesh, options: &RefitOptions) {
    let originals = &prepared.originals;
    if !worth_refitting(lod, &originals.poses, options) {
        return;
    }
    let samples = lod_samples(options, lod.positions.len());
    if samples == originals.metric.samples {
        refit_with(originals, lod, options);
    } else {
        let own = Prepared::with_samples(originals.original, &originals.poses, options, samples);
        refit_with(&own.originals, lod, options);
    }
}

/// Whether there is a refit to do at all.
fn worth_refitting(lod: &SkinnedMesh, poses: &[Pose], options: &RefitOptions) -> bool {
    options.iterations > 0
        && !lod.positions.is_empty()
        && !lod.triangles.is_empty()
        && !poses.is_empty()
}

/// A small LOD has few unknowns: samples in proportion to its `vertices`, up to the budget.
fn lod_samples(options: &RefitOptions, vertices: usize) -> usize {
    options
        .samples
        .min((SAMPLES_PER_VERTEX * vertices).max(MIN_SAMPLES))
}

/// The refit of `lod` against `originals`, prepared with `lod`'s samples (see [`refit`]).
fn refit_with(originals: &PosedOriginals<'_>, lod: &mut SkinnedMesh, options: &RefitOptions) {
    let n = lod.positions.len();
    let poses = &originals.poses[..];
    let lod_tris = lod.vertex_triangles();
    let original_tris = &originals.triangles;
    // A full-size LOD's queries per pose and round: all the samples, twice as many points.
    let full_queries = 3 * options.samples;
    let options = &RefitOptions {
        samples: originals.metric.samples,
        ..*options
    };
    let metric = originals.metric.clone();
    let check_metric = MetricOptions {
        samples: options.samples.min(CHECK_SAMPLES),
        seed: CHECK_SEED,
        pose_seeds: false,
    };
    if !originals.template.is_valid() {
        return;
    }
    let blends: Vec<Vec<DAffine3>> = poses
        .iter()
        .map(|p| lod.influences.iter().map(|w| p.blend(w)).collect())
        .collect();
    let system = BlockSystem::new(n, &lod_tris);
    // Three points per LOD triangle, or, where that would be more than twice the original's
    // samples, one point on every k-th triangle (towards a corner in turn), weighted by k.
    let budget = 2 * options.samples.max(1);
    let (per_triangle, stride) = if lod_tris.len() * LOD_SAMPLES.len() <= budget {
        (LOD_SAMPLES.len(), 1)
    } else {
        (1, lod_tris.len().div_ceil(budget))
    };
    let lod_points: Vec<(usize, [f64; 3])> = (0..lod_tris.len())
        .step_by(stride)
        .enumerate()
        .flat_map(|(k, t)| {
            (0..per_triangle).map(move |c| {
                let corner = if per_triangle == 1 { k % 3 } else { c };
                (t, LOD_SAMPLES[corner])
            })
        })
        .collect();
    let rounds = rounds(options, options.samples + lod_points.len(), full_queries);
    let lod_metric = MetricOptions {
        samples: 0,
        ..metric
    };
    // Each query starts from the triangle it found in the last round, or in the first round
    // where pose 0 found it: the surfaces move little between rounds and, locally rigidly,
    // between poses, so most searches end at once (seeds only prune: see `Surface::query`).
    let mut seeds: Vec<(Vec<u32>, Vec<u32>)> = vec![(Vec::new(), Vec::new()); poses.len()];
    let mut template: Option<Surface> = None;
    let start = lod.positions.clone();
    // The positions after rounds `iterations`, twice as many, four times... (but the round
    // before the last) and the last: the check picks the best of them. A small LOD's many rounds help most LODs (RiggedFigure
    // and Fox at 0.1 and 0.05 3-7% lower held-out RMS at 32 than at 8), but rounds of
    // nearest-point fitting need not lower the error every time (SimpleSkin's 4-triangle LOD
    // was 5% worse after 32 than after 2), and the check sees which count went furthest.
    let mut checkpoints: Vec<Vec<DVec3>> = Vec::new();
    let mut next_checkpoint = options.iterations;
    for round in 1..=rounds {
        let current = lod.positions.clone();
        // One pose's share of the normal equations, and its queries' triangles as seeds.
        let fit_pose = |j: usize, template: Option<&Surface>, seeds: &(Vec<u32>, Vec<u32>)| {
            let pose_blend = &blends[j];
            originals.with_pose(j, |original_posed, _| {
                let mut sys = system.zeroed();
                let posed = skinned(&current, pose_blend);
                let surface = surface_like(template, &posed, &lod_tris, &lod_metric);
                // Original -> LOD: each area sample against its nearest point of the LOD.
                let samples = original_posed.area_samples();
                let weight = 1.0 / samples.len().max(1) as f64;
                let nearest = surface.nearest_points(samples, seed_of(&seeds.0, samples.len()));
                for (x, near) in samples.iter().zip(&nearest) {
                    if let Some(Nearest { triangle, bary, .. }) = *near {
                        let tri = lod_tris[triangle as usize];
                        sys.add(
                            &system,
                            triangle as usize,
                            tri,
                            bary,
                            pose_blend,
                            *x,
                            weight,
                        );
                    }
                }
                let to_lod = seed_list(&nearest);
                // LOD -> original: fixed barycentric points of each LOD triangle, by area.
                let mut points = Vec::with_capacity(lod_points.len());
                let mut weights = Vec::with_capacity(lod_points.len());
                let mut total = 0.0;
                for &(t, bary) in &lod_points {
                    let [a, b, c] = lod_tris[t].map(|i| posed[i as usize]);
                    let area = 0.5 * (b - a).cross(c - a).length();
                    points.push(a * bary[0] + b * bary[1] + c * bary[2]);
                    weights.push(area);
                    total += area;
                }
                let mut to_original = Vec::new();
                if total > 0.0 {
                    let nearest =
                        original_posed.nearest_points(&points, seed_of(&seeds.1, points.len()));
                    for (k, near) in nearest.iter().enumerate() {
                        let Some(near) = near else { continue };
                        let (t, bary) = lod_points[k];
                        let w = weights[k] / total;
                        sys.add(&system, t, lod_tris[t], bary, pose_blend, near.point, w);
                    }
                    to_original = seed_list(&nearest);
                }
                (sys, (to_lod, to_original), surface)
            })
        };
        // Pose 0 first; its surface is the others' BVH template and, in the first round, its
        // answers their seeds. The others then run in parallel where their originals are
        // cached (else one at a time, to hold one posed original); either way the equations
        // are summed in pose order, so the result does not depend on the thread count.
        let (mut sys, first_seeds, surface) = fit_pose(0, template.as_ref(), &seeds[0]);
        seeds[0] = first_seeds;
        let rest = originals.over_poses(1..poses.len(), |j| {
            let own = &seeds[j];
            let seeds = if own.0.is_empty() { &seeds[0] } else { own };
            let (sys, seeds, _) = fit_pose(j, Some(&surface), seeds);
            (sys, seeds)
        });
        for (j, (other, pose_seeds)) in rest.into_iter().enumerate() {
            sys.absorb(&other);
            seeds[j + 1] = pose_seeds;
        }
        template = Some(surface);
        let Some(next) = sys.solve(&system, &current, options.damping) else {
            break;
        };
        let accepted = keep_unflipped(&current, next, &lod_tris, &blends);
        let moved = accepted.iter().zip(&current).any(|(a, b)| a != b);
        lod.positions = accepted;
        if !moved {
            break;
        }
        if round == next_checkpoint || round == rounds {
            // Not the round before the last: one proximal step apart, the two differ by less
            // than the check can tell (Michelle 0.1: 0.8% in the check's own figures), and on
            // the shared models (9 files x 4 ratios, 120 refits) such a checkpoint was never
            // picked over the last. A large LOD's refit has three rounds, so this is a third
            // of its check.
            if round == rounds || round + 1 < rounds {
                checkpoints.push(lod.positions.clone());
            }
            next_checkpoint *= 2;
        }
    }
    if checkpoints.last() != Some(&lod.positions) {
        checkpoints.push(lod.positions.clone());
    }
    checkpoints.retain(|c| *c != start);
    if checkpoints.is_empty() {
        lod.positions = start;
        return;
    }
    let mut candidates: Vec<&[DVec3]> = vec![&start];
    candidates.extend(checkpoints.iter().map(|c| &c[..]));
    let errors = checked_errors(
        originals,
        original_tris,
        &candidates,
        &lod_tris,
        &blends,
        &check_metric,
    );
    lod.positions = candidates[first_lowest(&errors)].to_vec();
}

/// `k` of `poses` (all of them if there are no more), in their order: the bind pose if
/// there is one (most motion is around it; else the first pose), then, one at a time, the
/// pose farthest from those chosen (the largest distance to its nearest chosen pose, the
/// first such on a tie). A pose's distance to another is the mean squared distance between
/// the places it and the other put the same vertices of `mesh`, a few hundred of them spread
/// over the mesh: what the poses change of the surface the refit fits, in its own units.
pub fn spread_poses(mesh: &SkinnedMesh, poses: &[Pose], k: usize) -> Vec<Pose> {
    if poses.len() <= k {
        return poses.to_vec();
    }
    let step = (mesh.positions.len() / 512).max(1);
    let probes: Vec<usize> = (0..mesh.positions.len()).step_by(step).collect();
    let posed: Vec<Vec<DVec3>> = poses
        .iter()
        .map(|pose| {
            probes
                .iter()
                .map(|&v| pose.skin_point(mesh.positions[v], &mesh.influences[v]))
                .collect()
        })
        .collect();
    let distance = |a: usize, b: usize| -> f64 {
        let sum: f64 = posed[a]
            .iter()
            .zip(&posed[b])
            .map(|(x, y)| x.distance_squared(*y))
            .sum();
        sum / probes.len().max(1) as f64
    };
    let first = poses.iter().position(Pose::is_bind).unwrap_or(0);
    let mut chosen = vec![first];
    let mut nearest: Vec<f64> = (0..poses.len()).map(|p| distance(p, first)).collect();
    while chosen.len() < k {
        let Some(next) = (0..poses.len())
            .filter(|p| !chosen.contains(p))
            .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]).then(b.cmp(&a)))
        else {
            break;
        };
        chosen.push(next);
        for (p, d) in nearest.iter_mut().enumerate() {
            *d = d.min(distance(p, next));
        }
    }
    chosen.sort_unstable();
    chosen.into_iter().map(|i| poses[i].clone()).collect()
}

/// The index of the first lowest of `errors` (0 for an empty list; nothing is lower than a
/// NaN, which a broken start gives, and a NaN is never lower than anything): with
/// the start first and the checkpoints by rounds, the start unless a refit is strictly
/// better, and the fewest rounds among equals.
fn first_lowest(errors: &[f64]) -> usize {
    let mut best = 0;
    for (k, &e) in errors.iter().enumerate() {
        if e < errors[best] {
            best = k;
        }
    }
    best
}

/// The rounds of a LOD whose rounds make `queries` queries per pose, where a full-size LOD's
/// make `full_queries` (see [`RefitOptions::iterations`]).
///
/// A small LOD's queries are few: it gets more rounds, as many as keep its queries per pose
/// within a full-size LOD's `iterations` rounds times its [`RefitOptions::budget_share`], up
/// to sixteen times `iterations`. The proximal
/// term makes each round a short step, and on the shared models at 0.1 and 0.05 the LODs of
/// up to a few hundred vertices were still improving after two (Fox 0.05 -16%, KayKit -15% at
/// eight rounds; RiggedFigure 0.1 and 0.05 another -7% at 32 rather than 8); a large LOD with
/// fewer samples than unknowns overfits them with more (BrainStem 0.1 +5.5% at eight), and
/// keeps `iterations`.
fn rounds(options: &RefitOptions, queries: usize, full_queries: usize) -> usize {
    let full = (options.iterations * full_queries) as f64;
    let budget = (full * options.budget_share.clamp(0.0, 1.0)) as usize;
    (budget / queries.max(1)).clamp(
        options.iterations,
        MAX_ROUNDS_PER_ITERATION * options.iterations,
    )
}

/// Most triangles times fit poses whose posed originals [`PosedOriginals`] keeps in memory
/// (measured: the creature's 197,504 triangles in 5 more poses added 175 MB of peak heap in
/// `skinlod bench`, so at most about 350 MB): below it every pose is
/// posed once for all rounds and the check, and the poses run in parallel; above it, one
/// posed original at a time, made again when needed.
const CACHED_TRIANGLE_POSES: usize = 2_000_000;

/// The original posed in each fit pose: a BVH built in the first pose and refitted to the
/// others, kept for every pose where they fit in [`CACHED_TRIANGLE_POSES`], else made one at
/// a time as they are needed, so that memory holds one posed original whatever the number of
/// poses.
struct PosedOriginals<'a> {
    original: &'a SkinnedMesh,
    /// The original's triangles, as vertex indices.
    triangles: Vec<[u32; 3]>,
    poses: Vec<Pose>,
    /// The area samples' count and seed (pose 0's; each other pose has a seed of its own).
    metric: MetricOptions,
    /// The first pose's surface, with its samples.
    template: Surface,
    /// The first pose's positions.
    first: Vec<DVec3>,
    /// Poses `1..` surfaces and positions, when cached.
    cached: Option<Vec<(Surface, Vec<DVec3>)>>,
}

impl<'a> PosedOriginals<'a> {
    fn new(
        original: &'a SkinnedMesh,
        triangles: Vec<[u32; 3]>,
        poses: Vec<Pose>,
        metric: MetricOptions,
    ) -> Self {
        let first = poses[0].skin_mesh(original);
        let template = Surface::new(&first, &triangles, &metric);
        let mut originals = PosedOriginals {
            original,
            triangles,
            poses,
            metric,
            template,
            first,
            cached: None,
        };
        if (originals.triangles.len()).saturating_mul(originals.poses.len() - 1)
            <= CACHED_TRIANGLE_POSES
        {
            let posed = (1..originals.poses.len())
                .into_par_iter()
                .map(|j| originals.pose(j))
                .collect();
            originals.cached = Some(posed);
        }
        originals
    }

    /// The original's surface and positions in pose `j`, posed anew, with pose `j`'s own
    /// area samples. A part that moves rigidly has the same shape in every pose, so with one
    /// seed the poses fitted it to the same points again (on the rigidly skinned BrainStem,
    /// eight poses of the same 4,000 points); with a seed per pose they fit it to eight times
    /// as many (`skinlod simplify BrainStem.glb`, held-out RMS 0.1: -10%, 0.05: -7.5%), at the
    /// same cost.
    fn pose(&self, j: usize) -> (Surface, Vec<DVec3>) {
        let posed = self.poses[j].skin_mesh(self.original);
        let metric = MetricOptions {
            pose_seeds: true,
            ..self.metric.clone()
        }
        .for_pose(j);
        let surface = surface_like(Some(&self.template), &posed, &self.triangles, &metric);
        (surface, posed)
    }

    /// `f` of the original's surface (BVH and area samples) and positions in pose `j`.
    fn with_pose<R>(&self, j: usize, f: impl FnOnce(&Surface, &[DVec3]) -> R) -> R {
        if j == 0 {
            return f(&self.template, &self.first);
        }
        if let Some(cached) = &self.cached {
            let (surface, posed) = &cached[j - 1];
            return f(surface, posed);
        }
        let (surface, posed) = self.pose(j);
        f(&surface, &posed)
    }

    /// `f` of every pose of `range`, in order: in parallel when the posed originals are
    /// cached, else one after the other (each posing its original while it runs).
    fn over_poses<R: Send>(
        &self,
        range: std::ops::Range<usize>,
        f: impl Fn(usize) -> R + Sync + Send,
    ) -> Vec<R> {
        if self.cached.is_some() {
            range.into_par_iter().map(f).collect()
        } else {
            range.map(f).collect()
        }
    }
}

/// For each of the LOD's `candidates` (positions), the mean over poses of the two-sided RMS
/// distance between the posed original and the posed LOD, with samples of another seed than
/// the fit's (the original's BVH reused, each pose's original posed once for all candidates).
fn checked_errors(
    originals: &PosedOriginals<'_>,
    original_tris: &[[u32; 3]],
    candidates: &[&[DVec3]],
    lod_tris: &[[u32; 3]],
    blends: &[Vec<DAffine3>],
    metric: &MetricOptions,
) -> Vec<f64> {
    let no_samples = MetricOptions {
        samples: 0,
        ..metric.clone()
    };
    // One pose's mean squares of every candidate, and their queries' triangles as seeds;
    // the LOD's trees refitted from `templates` (pose 0's) where given.
    type Seeded = (Vec<u32>, Vec<u32>);
    let check_pose = |j: usize, templates: Option<&[Surface]>, seeds: Option<&[Seeded]>| {
        originals.with_pose(j, |original_posed, original_positions| {
            let a = draw_area_samples(original_positions, original_tris, metric);
            let mut out: Vec<(f64, Seeded, Option<Surface>)> = Vec::with_capacity(candidates.len());
            for (k, positions) in candidates.iter().enumerate() {
                let posed = skinned(positions, &blends[j]);
                let template = templates.map(|t| &t[k]);
                let surface = surface_like(template, &posed, lod_tris, &no_samples);
                let mean_square = |from: &[DVec3], to: &Surface, seeds: Option<&Vec<u32>>| {
                    let near = to.nearest_points(from, seeds.and_then(|s| seed_of(s, from.len())));
                    let total: f64 = from
                        .iter()
                        .zip(&near)
                        .map(|(p, n)| n.map_or(f64::INFINITY, |n| (n.point - *p).length_squared()))
                        .sum();
                    (total / from.len().max(1) as f64, seed_list(&near))
                };
                let b = draw_area_samples(&posed, lod_tris, metric);
                let seeds = seeds.map(|s| &s[k]);
                let (to_lod, seeds_a) = mean_square(&a, &surface, seeds.map(|s| &s.0));
                let (to_original, seeds_b) = mean_square(&b, original_posed, seeds.map(|s| &s.1));
                out.push((
                    (0.5 * (to_lod + to_original)).sqrt(),
                    (seeds_a, seeds_b),
                    Some(surface),
                ));
            }
            out
        })
    };
    // Pose 0 first, the others seeded by its answers and refitting its trees (see `refit`).
    let first = check_pose(0, None, None);
    let mut sums: Vec<f64> = first.iter().map(|f| f.0).collect();
    let seeds: Vec<Seeded> = first.iter().map(|f| f.1.clone()).collect();
    let first: Vec<Surface> = first
        .into_iter()
        .map(|(_, _, s)| s.expect("every candidate measured"))
        .collect();
    let rest = originals.over_poses(1..blends.len(), |j| {
        check_pose(j, Some(&first), Some(&seeds))
            .into_iter()
            .map(|(e, _, _)| e)
            .collect::<Vec<f64>>()
    });
    for errors in rest {
        for (sum, e) in sums.iter_mut().zip(errors) {
            *sum += e;
        }
    }
    sums.iter().map(|s| s / blends.len() as f64).collect()
}

/// `positions` moved by each vertex's blended skin matrix: the posed LOD.
fn skinned(positions: &[DVec3], blend: &[DAffine3]) -> Vec<DVec3> {
    positions
        .iter()
        .zip(blend)
        .map(|(&v, t)| t.transform_point3(v))
        .collect()
}

/// The surface of `triangles` at `positions`, its BVH refitted from `template`'s (the same
/// triangles in another pose or round) where there is one, else built.
fn surface_like(
    template: Option<&Surface>,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    options: &MetricOptions,
) -> Surface {
    match template {
        Some(t) => t.reposed(positions, triangles, options),
        None => Surface::new(positions, triangles, options),
    }
}

/// `seeds` as the seeds of `count` queries, when there is one per query.
fn seed_of(seeds: &[u32], count: usize) -> Option<&[u32]> {
    (seeds.len() == count && count > 0).then_some(seeds)
}

/// The triangle of each answer, as seeds for the same queries in the next round.
fn seed_list(nearest: &[Option<Nearest>]) -> Vec<u32> {
    nearest
        .iter()
        .map(|n| n.map_or(u32::MAX, |n| n.triangle))
        .collect()
}

/// `next`, except that vertices whose move flips or collapses a triangle in some pose (its
/// posed normal turns by more than 90 degrees or its area falls below a tenth) stay at
/// `current`, as do, in turn, the vertices of triangles that mixing old and new positions
/// breaks.
fn keep_unflipped(
    current: &[DVec3],
    mut next: Vec<DVec3>,
    triangles: &[[u32; 3]],
    blends: &[Vec<DAffine3>],
) -> Vec<DVec3> {
    let normal = |p: &[DVec3], blend: &[DAffine3], tri: &[u32; 3]| {
        let [a, b, c] = tri.map(|i| blend[i as usize].transform_point3(p[i as usize]));
        (b - a).cross(c - a)
    };
    loop {
        let mut reverted = false;
        for tri in triangles {
            if tri.iter().all(|&i| next[i as usize] == current[i as usize]) {
                continue;
            }
            let bad = blends.iter().any(|blend| {
                let before = normal(current, blend, tri);
                let after = normal(&next, blend, tri);
                !(after.dot(before) > 0.0 && after.length() >= 0.1 * before.length())
            });
            if bad {
                for &i in tri {
                    if next[i as usize] != current[i as usize] {
                        next[i as usize] = current[i as usize];
                        reverted = true;
                    }
                }
            }
        }
        if !reverted {
            return next;
        }
    }
}

/// The sparsity of the normal equations: a 3x3 block for every pair of vertices that share a
/// triangle (each vertex with itself included), rows in compressed form.
struct BlockSystem {
    /// Start of each row's blocks in `columns`.
    rows: Vec<usize>,
    /// Column (vertex) of each block, sorted within a row.
    columns: Vec<u32>,
    /// For each triangle, the block of each of its nine corner pairs `(m, n)` at `3m + n`.
    corner_blocks: Vec<[usize; 9]>,
}

/// The normal equations of one round, accumulated over poses and samples.
struct Equations {
    blocks: Vec<DMat3>,
    rhs: Vec<DVec3>,
}

impl BlockSystem {
    fn new(n: usize, triangles: &[[u32; 3]]) -> BlockSystem {
        let mut neighbours: Vec<Vec<u32>> = (0..n as u32).map(|i| vec![i]).collect();
        for tri in triangles {
            for &a in tri {
                for &b in tri {
                    neighbours[a as usize].push(b);
                }
            }
        }
        let mut rows = Vec::with_capacity(n + 1);
        let mut columns = Vec::new();
        rows.push(0);
        for list in &mut neighbours {
            list.sort_unstable();
            list.dedup();
            columns.extend_from_slice(list);
            rows.push(columns.len());
        }
        let block = |a: u32, b: u32| {
            let row = &columns[rows[a as usize]..rows[a as usize + 1]];
            rows[a as usize]
                + row
                    .binary_search(&b)
                    .expect("a triangle's corners are neighbours")
        };
        let corner_blocks = triangles
            .iter()
            .map(|tri| {
                let mut out = [0; 9];
                for m in 0..3 {
                    for k in 0..3 {
                        out[3 * m + k] = block(tri[m], tri[k]);
                    }
                }
                out
            })
            .collect();
        BlockSystem {
            rows,
            columns,
            corner_blocks,
        }
    }

    fn zeroed(&self) -> Equations {
        Equations {
            blocks: vec![DMat3::ZERO; self.columns.len()],
            rhs: vec![DVec3::ZERO; self.rows.len() - 1],
        }
    }

    /// `y = A x` for the blocks `a`.
    fn multiply(&self, a: &[DMat3], x: &[DVec3], y: &mut [DVec3]) {
        for (i, out) in y.iter_mut().enumerate() {
            let mut s = DVec3::ZERO;
            for k in self.rows[i]..self.rows[i + 1] {
                s += a[k] * x[self.columns[k] as usize];
            }
            *out = s;
        }
    }

    /// The diagonal block of each row.
    fn diagonal(&self, a: &[DMat3]) -> Vec<DMat3> {
        (0..self.rows.len() - 1)
            .map(|i| {
                let row = &self.columns[self.rows[i]..self.rows[i + 1]];
                let k = row
                    .binary_search(&(i as u32))
                    .expect("rows hold their vertex");
                a[self.rows[i] + k]
            })
            .collect()
    }
}

impl Equations {
    /// Adds `other`'s equations (of the same system) to these.
    fn absorb(&mut self, other: &Equations) {
        for (a, b) in self.blocks.iter_mut().zip(&other.blocks) {
            *a += *b;
        }
        for (a, b) in self.rhs.iter_mut().zip(&other.rhs) {
            *a += *b;
        }
    }

    /// Adds the residual `sum_m bary_m T_m v_m - target` (weight `w`) of a point of LOD
    /// triangle `t` (corners `tri`) in the pose whose blended matrices are `blend`.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        system: &BlockSystem,
        t: usize,
        tri: [u32; 3],
        bary: [f64; 3],
        blend: &[DAffine3],
        target: DVec3,
        w: f64,
    ) {
        if !(w > 0.0) {
            return;
        }
        let m = tri.map(|i| blend[i as usize]);
        // The residual's constant part moves to the target: g = target - sum_m bary_m b_m.
        let g = target - (0..3).fold(DVec3::ZERO, |s, k| s + m[k].translation * bary[k]);
        let blocks = &system.corner_blocks[t];
        for a in 0..3 {
            let at = m[a].matrix3.transpose();
            self.rhs[tri[a] as usize] += at * g * (w * bary[a]);
            for b in 0..3 {
                let scale = w * bary[a] * bary[b];
                if scale != 0.0 {
                    self.blocks[blocks[3 * a + b]] += at * m[b].matrix3 * scale;
                }
            }
        }
    }

    /// Solves `(A + D) v = rhs + D v0` by block-Jacobi preconditioned conjugate gradients,
    /// with `D` the proximal term: per vertex `damping` times its diagonal block's mean
    /// eigenvalue, plus a floor relative to the whole system's that holds vertices no sample
    /// sees. `None` when the system is not finite.
    fn solve(mut self, system: &BlockSystem, v0: &[DVec3], damping: f64) -> Option<Vec<DVec3>> {
        let n = v0.len();
        let diag = system.diagonal(&self.blocks);
        let traces: Vec<f64> = diag
            .iter()
            .map(|d| (d.x_axis.x + d.y_axis.y + d.z_axis.z) / 3.0)
            .collect();
        let mean = traces.iter().sum::<f64>() / n as f64;
        if !(mean > 0.0 && mean.is_finite()) {
            return None;
        }
        let floor = 1e-3 * mean;
        for (i, &tr) in traces.iter().enumerate() {
            let d = damping * tr + floor;
            let row = &system.columns[system.rows[i]..system.rows[i + 1]];
            let k = system.rows[i] + row.binary_search(&(i as u32)).ok()?;
            self.blocks[k] += DMat3::from_diagonal(DVec3::splat(d));
            self.rhs[i] += v0[i] * d;
        }
        let preconditioner: Vec<DMat3> = system
            .diagonal(&self.blocks)
            .iter()
            .map(|d| d.inverse())
            .collect();
        if preconditioner.iter().any(|p| !p.is_finite()) {
            return None;
        }
        // Conjugate gradients from v0.
        let mut x = v0.to_vec();
        let mut ax = vec![DVec3::ZERO; n];
        system.multiply(&self.blocks, &x, &mut ax);
        let mut r: Vec<DVec3> = self.rhs.iter().zip(&ax).map(|(b, a)| *b - *a).collect();
        let mut z: Vec<DVec3> = preconditioner
            .iter()
            .zip(&r)
            .map(|(p, r)| *p * *r)
            .collect();
        let mut p = z.clone();
        let mut rz = dot(&r, &z);
        let target = 1e-18 * dot(&self.rhs, &self.rhs).max(f64::MIN_POSITIVE);
        let mut ap = vec![DVec3::ZERO; n];
        for _ in 0..(3 * n + 20).min(300) {
            if dot(&r, &r) <= target {
                break;
            }
            system.multiply(&self.blocks, &p, &mut ap);
            let pap = dot(&p, &ap);
            if !(pap > 0.0) {
                break;
            }
            let alpha = rz / pap;
            for i in 0..n {
                x[i] += p[i] * alpha;
                r[i] -= ap[i] * alpha;
            }
            for i in 0..n {
                z[i] = preconditioner[i] * r[i];
            }
            let rz_next = dot(&r, &z);
            let beta = rz_next / rz;
            rz = rz_next;
            for i in 0..n {
                p[i] = z[i] + p[i] * beta;
            }
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

fn dot(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::{evaluate, MetricOptions};
    use crate::{Influences, PoseSet, SimplifyOptions, Target};
    use proptest::prelude::*;

    /// A square of `n x n` quads in the plane z = 0 on one bone, side 1.
    fn grid(n: usize) -> SkinnedMesh {
        let mut positions = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                positions.push(DVec3::new(i as f64 / n as f64, j as f64 / n as f64, 0.0));
            }
        }
        let at = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        let influences = vec![Influences::rigid(0); positions.len()];
        SkinnedMesh::from_vertices(positions, influences, 1, triangles)
    }

    fn turned() -> Pose {
        Pose {
            skin: vec![DAffine3::from_rotation_x(0.7) * DAffine3::from_translation(DVec3::X)],
        }
    }

    /// The mean fit-pose RMS with samples the refit never drew.
    fn error(original: &SkinnedMesh, lod: &SkinnedMesh, poses: &[Pose]) -> f64 {
        let poses = PoseSet {
            fit: poses.to_vec(),
            heldout: Vec::new(),
        };
        let options = MetricOptions {
            samples: 20_000,
            seed: 77,
            pose_seeds: false,
        };
        evaluate(original, lod, &poses, &options).fit.rms
    }

    #[test]
    fn an_offset_plane_comes_back_onto_the_original() {
        let original = grid(24);
        let mut lod = grid(3);
        for p in &mut lod.positions {
            p.z += 0.05;
        }
        let poses = [Pose::bind(1), turned()];
        let before = error(&original, &lod, &poses);
        refit(&original, &mut lod, &poses, &RefitOptions::default());
        // Each round keeps a tenth of the offset (damping 0.1 against a weight of one).
        for p in &lod.positions {
            assert!(p.z.abs() < 1e-3, "{p}");
        }
        let after = error(&original, &lod, &poses);
        assert!(after < 0.05 * before, "{before} -> {after}");
    }

    /// The creature (0.3) and its 2% LOD as the collapses leave it (no refit).
    fn unrefitted_creature_lod() -> (crate::models::Model, SkinnedMesh) {
        let model = crate::models::creature(0.3, 0);
        let options = SimplifyOptions {
            refit: RefitOptions::OFF,
            ..SimplifyOptions::default()
        };
        let lod =
            crate::simplify(&model.mesh, &model.poses.fit, Target::Ratio(0.02), &options).unwrap();
        (model, lod)
    }

    /// One preparation serves LODs of any size: a LOD with the whole sample budget uses it,
    /// a small one (fewer samples) prepares its own, and both end as `refit` leaves them;
    /// with more poses than `max_poses` the prepared ones are the spread ones.
    #[test]
    fn a_prepared_original_refits_as_refit_does() {
        let (model, lod) = unrefitted_creature_lod();
        let mut poses = model.poses.fit.clone();
        poses.push(Pose::bind(model.mesh.bone_count));
        let options = RefitOptions::default();
        let small = crate::simplify(
            &model.mesh,
            &model.poses.fit,
            Target::Triangles(40),
            &SimplifyOptions {
                refit: RefitOptions::OFF,
                ..SimplifyOptions::default()
            },
        )
        .unwrap();
        assert!(SAMPLES_PER_VERTEX * lod.positions.len() >= options.samples);
        assert!(SAMPLES_PER_VERTEX * small.positions.len() < options.samples);
        let few = RefitOptions {
            max_poses: 3,
            ..options
        };
        for options in [options, few] {
            let prepared = Prepared::new(&model.mesh, &poses, &options);
            for unrefitted in [&lod, &small] {
                let (mut direct, mut through) = (unrefitted.clone(), unrefitted.clone());
                refit(&model.mesh, &mut direct, &poses, &options);
                refit_prepared(&prepared, &mut through, &options);
                assert_ne!(direct.positions, unrefitted.positions, "the refit moved it");
                assert_eq!(direct, through);
            }
        }
    }

    #[test]
    fn a_coarse_lod_of_a_skinned_model_gets_closer_over_the_fit_poses() {
        let (model, lod) = unrefitted_creature_lod();
        let mut poses = model.poses.fit.clone();
        poses.push(Pose::bind(model.mesh.bone_count));
        let mut refitted = lod.clone();
        refit(&model.mesh, &mut refitted, &poses, &RefitOptions::default());
        assert_eq!(refitted.triangles, lod.triangles);
        assert_eq!(refitted.influences, lod.influences);
        let before = error(&model.mesh, &lod, &poses);
        let after = error(&model.mesh, &refitted, &poses);
        assert!(after < 0.9 * before, "{before} -> {after}");
        // Through `simplify`, the articulated method refits by default.
        let default = crate::simplify(
            &model.mesh,
            &model.poses.fit,
            Target::Ratio(0.02),
            &SimplifyOptions::default(),
        )
        .unwrap();
        assert_eq!(default.positions, refitted.positions);
    }

    #[test]
    fn the_same_positions_on_one_and_two_threads() {
        let model = crate::models::creature(0.3, 0);
        let options = SimplifyOptions::default();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    crate::simplify(&model.mesh, &model.poses.fit, Target::Ratio(0.05), &options)
                        .unwrap()
                })
        };
        assert_eq!(run(1), run(2));
    }

    /// One bone turned by `angle` about x (radians), the grid's bone.
    fn turned_by(angle: f64) -> Pose {
        Pose {
            skin: vec![DAffine3::from_rotation_x(angle)],
        }
    }

    /// The spread starts at the bind pose, then takes the farthest pose, then the one
    /// farthest from both: of the bind pose and turns by 0.1 to 1.0, the bind pose, 1.0
    /// and the turn half-way (0.5), in their given order; all of them when asked for as many.
    #[test]
    fn spread_poses_are_the_bind_pose_then_the_farthest_apart() {
        let mesh = grid(4);
        let mut poses: Vec<Pose> = (1..=10).map(|k| turned_by(0.1 * k as f64)).collect();
        poses.insert(3, Pose::bind(1));
        let spread = spread_poses(&mesh, &poses, 3);
        assert_eq!(spread, vec![Pose::bind(1), turned_by(0.5), turned_by(1.0)]);
        assert_eq!(spread_poses(&mesh, &poses, 11), poses);
        assert_eq!(spread_poses(&mesh, &poses, 20), poses);
    }

    /// With more poses than `max_poses`, the refit is the refit of the spread poses alone;
    /// with `max_poses` 0, of all of them (here another answer).
    #[test]
    fn many_poses_are_refitted_in_the_spread_ones() {
        let (model, lod) = unrefitted_creature_lod();
        // The creature's poses and their halves (each bone's turn taken half-way).
        let mut poses = model.poses.fit.clone();
        for p in &model.poses.fit {
            let skin = p
                .skin
                .iter()
                .map(|s| {
                    let (scale, rotation, translation) = s.to_scale_rotation_translation();
                    DAffine3::from_scale_rotation_translation(
                        scale,
                        glam::DQuat::IDENTITY.slerp(rotation, 0.5),
                        translation * 0.5,
                    )
                })
                .collect();
            poses.push(Pose { skin });
        }
        let capped = RefitOptions {
            max_poses: 4,
            ..RefitOptions::default()
        };
        let with = |poses: &[Pose], options: &RefitOptions| {
            let mut l = lod.clone();
            refit(&model.mesh, &mut l, poses, options);
            l.positions
        };
        let spread = spread_poses(&model.mesh, &poses, 4);
        assert_eq!(spread.len(), 4);
        let all = RefitOptions {
            max_poses: 0,
            ..RefitOptions::default()
        };
        assert_eq!(with(&poses, &capped), with(&spread, &all));
        assert_ne!(with(&poses, &capped), with(&poses, &all));
    }

    /// Each fit pose fits the original at points of its own: with the same pose twice, the
    /// second's area samples are as many as the first's and none of them the same point.
    #[test]
    fn every_fit_pose_samples_other_points() {
        let model = crate::models::column(0.1, 2);
        let poses = vec![Pose::bind(model.mesh.bone_count); 3];
        let tris = model.mesh.vertex_triangles();
        let metric = MetricOptions {
            samples: 500,
            seed: 1,
            pose_seeds: false,
        };
        let originals = PosedOriginals::new(&model.mesh, tris, poses.clone(), metric);
        let samples: Vec<Vec<DVec3>> = (0..poses.len())
            .map(|j| originals.with_pose(j, |s, _| s.area_samples().to_vec()))
            .collect();
        assert_eq!(samples[0].len(), 500);
        for j in 1..poses.len() {
            assert_eq!(samples[j].len(), samples[0].len());
            for i in 0..j {
                assert!(
                    samples[j].iter().all(|p| !samples[i].contains(p)),
                    "{i} {j}"
                );
            }
        }
    }

    #[test]
    fn the_check_keeps_the_first_lowest_error() {
        assert_eq!(first_lowest(&[]), 0);
        assert_eq!(first_lowest(&[1.0]), 0);
        // The start stays unless a refit is strictly better.
        assert_eq!(first_lowest(&[1.0, 1.0, 1.0]), 0);
        // Not the last round's when an earlier count was better.
        assert_eq!(first_lowest(&[1.0, 0.5, 0.7]), 1);
        assert_eq!(first_lowest(&[1.0, 0.9, 0.4, 0.4]), 2);
        assert_eq!(first_lowest(&[f64::NAN, 2.0, 1.0]), 0);
        assert_eq!(first_lowest(&[1.0, f64::NAN]), 0);
    }

    #[test]
    fn small_lods_get_more_rounds_within_the_budget() {
        let full = RefitOptions::default();
        // A full-size LOD (4,000 samples and 8,000 LOD points) keeps its two rounds.
        assert_eq!(rounds(&full, 12_000, 12_000), 2);
        assert_eq!(rounds(&full, 40_000, 12_000), 2);
        // Half the queries, twice the rounds; a tiny LOD at most sixteen times as many.
        assert_eq!(rounds(&full, 6_000, 12_000), 4);
        assert_eq!(rounds(&full, 1_000, 12_000), 24);
        assert_eq!(rounds(&full, 100, 12_000), 32);
        // A mesh of a tenth of a file spends a tenth of the budget.
        let tenth = RefitOptions {
            budget_share: 0.1,
            ..full
        };
        assert_eq!(rounds(&tenth, 1_200, 12_000), 2);
        assert_eq!(rounds(&tenth, 600, 12_000), 4);
        // Off stays off.
        assert_eq!(rounds(&RefitOptions::OFF, 100, 12_000), 0);
    }

    #[test]
    fn a_move_that_flips_a_triangle_is_taken_back() {
        // Two triangles sharing the edge 1-2; vertex 3 moves across it, vertex 0 moves a bit.
        let current = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0)];
        let triangles = [[0, 1, 2], [1, 3, 2]];
        let mut next = current.clone();
        next[0] = DVec3::new(-0.1, -0.1, 0.0);
        next[3] = DVec3::new(0.2, 0.2, 0.0);
        let blends = vec![vec![DAffine3::IDENTITY; 4]];
        let kept = keep_unflipped(&current, next.clone(), &triangles, &blends);
        assert_eq!(kept[3], current[3]);
        assert_eq!(kept[0], next[0]);
        // A move that is safe in the bind pose but flips the triangle in another pose (where
        // vertex 3's bone shifts it next to the edge 1-2) is taken back too.
        let mut next = current.clone();
        next[3] = DVec3::new(0.9, 0.9, 0.0);
        let bind = vec![DAffine3::IDENTITY; 4];
        assert_eq!(
            keep_unflipped(
                &current,
                next.clone(),
                &triangles,
                std::slice::from_ref(&bind)
            )[3],
            next[3]
        );
        let mut shifted = bind.clone();
        shifted[3] = DAffine3::from_translation(DVec3::new(-0.45, -0.45, 0.0));
        let kept = keep_unflipped(&current, next, &triangles, &[bind, shifted]);
        assert_eq!(kept[3], current[3]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// The block conjugate-gradient solve of random normal equations (a strip of
        /// triangles, random skin matrices, targets and barycentrics) equals a dense solve.
        #[test]
        fn conjugate_gradients_match_a_dense_solve(
            seed in any::<u64>(),
            strip in 1usize..6,
            damping in 0.01f64..1.0,
        ) {
            let mut rng = crate::rng::SplitMix64(seed);
            let mut unit = || rng.unit() * 2.0 - 1.0;
            let n = strip + 2;
            let triangles: Vec<[u32; 3]> =
                (0..strip as u32).map(|t| [t, t + 1, t + 2]).collect();
            let system = BlockSystem::new(n, &triangles);
            let blend: Vec<DAffine3> = (0..n)
                .map(|_| DAffine3 {
                    matrix3: DMat3::IDENTITY
                        + DMat3::from_cols_array(&std::array::from_fn(|_| 0.3 * unit())),
                    translation: DVec3::new(unit(), unit(), unit()),
                })
                .collect();
            let mut sys = system.zeroed();
            for t in 0..strip {
                for _ in 0..4 {
                    let (x, y) = (unit().abs(), unit().abs());
                    let (x, y) = if x + y > 1.0 { (1.0 - x, 1.0 - y) } else { (x, y) };
                    let target = DVec3::new(unit(), unit(), unit());
                    sys.add(&system, t, triangles[t], [1.0 - x - y, x, y], &blend, target, 0.25);
                }
            }
            let v0: Vec<DVec3> = (0..n).map(|_| DVec3::new(unit(), unit(), unit())).collect();
            // The same damped system, dense.
            let mut a = vec![vec![0.0; 3 * n]; 3 * n];
            let mut b = vec![0.0; 3 * n];
            for i in 0..n {
                for k in system.rows[i]..system.rows[i + 1] {
                    let j = system.columns[k] as usize;
                    let m = sys.blocks[k];
                    for r in 0..3 {
                        for c in 0..3 {
                            a[3 * i + r][3 * j + c] = m.col(c)[r];
                        }
                    }
                }
                b[3 * i..3 * i + 3].copy_from_slice(&sys.rhs[i].to_array());
            }
            let traces: Vec<f64> = (0..n)
                .map(|i| (a[3 * i][3 * i] + a[3 * i + 1][3 * i + 1] + a[3 * i + 2][3 * i + 2]) / 3.0)
                .collect();
            let floor = 1e-3 * traces.iter().sum::<f64>() / n as f64;
            for i in 0..n {
                let d = damping * traces[i] + floor;
                for r in 0..3 {
                    a[3 * i + r][3 * i + r] += d;
                    b[3 * i + r] += d * v0[i][r];
                }
            }
            let expected = crate::test_support::dense_solve(a, b);
            let got = sys.solve(&system, &v0, damping).unwrap();
            for i in 0..n {
                for r in 0..3 {
                    prop_assert!((got[i][r] - expected[3 * i + r]).abs() < 1e-6 * (1.0 + expected[3 * i + r].abs()),
                        "vertex {} axis {}: {} vs {}", i, r, got[i][r], expected[3 * i + r]);
                }
            }
        }

        /// Whatever the LOD, the refit keeps its result only when the error it checks on
        /// samples of its own went down, and never makes a triangle flip in a fit pose.
        #[test]
        fn refit_never_raises_the_checked_error(seed in any::<u64>(), scale in 0.0f64..0.2) {
            let mut rng = crate::rng::SplitMix64(seed);
            let original = grid(12);
            let mut lod = grid(3);
            for p in &mut lod.positions {
                *p += DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5) * scale;
            }
            let poses = [Pose::bind(1), turned()];
            let start = lod.clone();
            refit(&original, &mut lod, &poses, &RefitOptions::default());
            // The same LOD with no budget for extra rounds: `iterations` rounds, whose result
            // is among the checkpoints the many rounds chose from.
            let mut few = start.clone();
            let no_extra = RefitOptions { budget_share: 0.0, ..RefitOptions::default() };
            refit(&original, &mut few, &poses, &no_extra);
            let tris = lod.vertex_triangles();
            let blends: Vec<Vec<DAffine3>> = poses
                .iter()
                .map(|p| lod.influences.iter().map(|w| p.blend(w)).collect())
                .collect();
            let original_tris = original.vertex_triangles();
            let fit_metric = MetricOptions { samples: 500, ..MetricOptions::default() };
            let originals = PosedOriginals::new(&original, original_tris.clone(), poses.to_vec(), fit_metric);
            let metric = MetricOptions { samples: 500, seed: CHECK_SEED, pose_seeds: false };
            let [before, after, after_few] = checked_errors(
                &originals,
                &original_tris,
                &[&start.positions, &lod.positions, &few.positions],
                &tris,
                &blends,
                &metric,
            )[..] else {
                unreachable!("three candidates, three errors")
            };
            prop_assert!(after <= before, "{} -> {}", before, after);
            prop_assert!(after <= after_few, "{} rounds' {} above the first rounds' {}",
                rounds(&RefitOptions::default(), 1, 1), after, after_few);
            for blend in &blends {
                for tri in &tris {
                    let n = |p: &[DVec3]| {
                        let [a, b, c] = tri.map(|i| blend[i as usize].transform_point3(p[i as usize]));
                        (b - a).cross(c - a)
                    };
                    prop_assert!(n(&lod.positions).dot(n(&start.positions)) > 0.0);
                }
            }
        }
    }
}
