//! Where the vertex of a collapsed edge goes, and with which skin weights.
//!
//! For an edge `(a, b)` the merged vertex inherits the quadrics `Q^j = Q_a^j + Q_b^j` of every
//! example pose `j`, and its error is (method.md)
//!
//! ```text
//! E(v, alpha) = sum_j [v;1]^T T_j(alpha)^T Q^j T_j(alpha) [v;1],   T_j(alpha) = sum_k alpha_k S_k^j
//! ```
//!
//! quartic jointly but quadratic in each of `v` and `alpha`. `solve_candidate` alternates:
//! [`solve_position`] (a 3x3 QEM solve on the pulled-back quadric `sum_j T_j^T Q^j T_j`) and the
//! weights QP on the simplex ([`crate::weights`]), with the influence limit applied inside the
//! weights step ([`crate::influence`]). Because `E` is not convex jointly, the alternation can
//! settle above what simply keeping one endpoint's weights gives; the candidate is then the
//! better of the two, so the method is never worse by its own error than the `mohr` baseline.
//!
//! The same code computes the two baselines, so that the comparison measures the error model
//! and not implementation details: `static` sees only the bind pose and carries the weights of
//! the endpoint nearest to the new position; `mohr` sees all poses and optimises the position
//! for each endpoint's weights, keeping the better; `decoro` ([`crate::decoro`]) places the
//! vertex on one expected quadric per endpoint and carries the nearer endpoint's weights.

use crate::influence::top_n_mask;
use crate::quadric::Quadric;
use crate::weights::{solve_simplex_qp, QpWorkspace};
use crate::{Influences, Method, Pose};
use glam::{DAffine3, DMat3, DVec3};

/// Where the merged vertex may be placed. Seam and border vertices must stay on their seam or
/// border, which the collapse logic expresses through this.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Placement {
    /// Anywhere: the quadric's minimiser (falling back to the edge when ill-conditioned).
    Free,
    /// On the segment from `a` to `b` (collapses along a border or seam edge).
    Segment,
    /// Exactly at `b`, the endpoint the collapse keeps (an interior vertex collapsing onto a
    /// border or seam vertex).
    AtKept,
}

/// The parameters of one candidate evaluation that do not change during a simplification.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SolveSettings {
    /// Error model.
    pub method: Method,
    /// Maximum nonzero weights (0 = unlimited).
    pub max_influences: usize,
    /// Tikhonov weight `lambda` pulling the weights towards the interpolated ones, relative to
    /// the mean diagonal of the weights Hessian.
    pub regularization: f64,
    /// Maximum number of position/weights alternations.
    pub iterations: usize,
}

/// The best merged vertex found for an edge.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Rest position of the merged vertex.
    pub position: DVec3,
    /// Its skin weights.
    pub weights: Influences,
    /// `E(v, alpha)`: the pose-summed, area-weighted squared plane distance.
    pub cost: f64,
    /// Where the position projects onto the edge (0 at `a`, 1 at `b`), used to interpolate
    /// wedge attributes.
    pub t: f64,
}

/// Everything [`solve_candidate`] needs to know about one edge.
pub(crate) struct EdgeProblem<'a> {
    /// Rest positions of the endpoints.
    pub pa: DVec3,
    /// See `pa`.
    pub pb: DVec3,
    /// Weights of the endpoints.
    pub wa: &'a Influences,
    /// See `wa`.
    pub wb: &'a Influences,
    /// Quadrics of `a`, one per pose of `poses` (for [`Method::Decoro`], one expected
    /// quadric, already in rest space: see [`crate::decoro`]).
    pub qa: &'a [Quadric],
    /// Quadrics of `b`, as `qa`.
    pub qb: &'a [Quadric],
    /// The poses the quadrics were built in.
    pub poses: &'a [Pose],
    /// Placement constraint.
    pub placement: Placement,
}

/// Scratch buffers reused across evaluations.
#[derive(Default, Debug, Clone)]
pub(crate) struct SolveScratch {
    q: Vec<Quadric>,
    bones: Vec<u32>,
    alpha: Vec<f64>,
    alpha0: Vec<f64>,
    best_alpha: Vec<f64>,
    wa: Vec<f64>,
    wb: Vec<f64>,
    h: Vec<f64>,
    gm: Vec<f64>,
    gv: Vec<f64>,
    u: Vec<DVec3>,
    qu: Vec<(DVec3, f64)>,
    mask: Vec<bool>,
    qp: QpWorkspace,
}

/// `sum_j T_j^T Q^j T_j` for weights `alpha` over `bones`: the quadric of the rest position.
fn pulled_back_quadric(q: &[Quadric], poses: &[Pose], bones: &[u32], alpha: &[f64]) -> Quadric {
    let mut m = Quadric::default();
    for (qj, pose) in q.iter().zip(poses) {
        let mut mat = DMat3::ZERO;
        let mut tr = DVec3::ZERO;
        for (&b, &w) in bones.iter().zip(alpha) {
            if w != 0.0 {
                let s = &pose.skin[b as usize];
                mat += s.matrix3 * w;
                tr += s.translation * w;
            }
        }
        m += qj.pulled_back(&DAffine3 {
            matrix3: mat,
            translation: tr,
        });
    }
    m
}

/// Method.md step 1: the rest position minimising `v^T M v` under the placement constraint.
/// A free placement falls back to the best point of the edge when `M` is ill-conditioned or
/// its minimiser lies far from the edge (a nearly flat or linear neighbourhood, where the
/// unconstrained optimum is numerically meaningless).
pub fn solve_position(m: &Quadric, pa: DVec3, pb: DVec3, placement: Placement) -> DVec3 {
    match placement {
        Placement::AtKept => pb,
        Placement::Segment => m.segment_minimizer(pa, pb).0,
        Placement::Free => {
            let mid = 0.5 * (pa + pb);
            let reach = (pb - pa).length().max(1e-12);
            match m.minimizer() {
                Some(p) if (p - mid).length() <= 2.0 * reach => p,
                _ => m.segment_minimizer(pa, pb).0,
            }
        }
    }
}

/// Where `p` projects onto the edge from `pa` (0) to `pb` (1), clamped to the edge.
pub(crate) fn edge_parameter(pa: DVec3, pb: DVec3, p: DVec3) -> f64 {
    let e = pb - pa;
    let l2 = e.length_squared();
    if l2 > 0.0 {
        ((p - pa).dot(e) / l2).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

/// Dense weights over `bones` from sparse influences.
fn densify(inf: &Influences, bones: &[u32], out: &mut [f64]) {
    for (o, b) in out.iter_mut().zip(bones) {
        *o = inf.weight(*b);
    }
}

fn sparsify(bones: &[u32], alpha: &[f64]) -> Influences {
    Influences(
        bones
            .iter()
            .zip(alpha)
            .filter(|(_, &w)| w > 0.0)
            .map(|(&b, &w)| (b, w))
            .collect(),
    )
}

/// Method.md step 2's Hessian: `H_kl = sum_j [S_k^j v;1]^T Q^j [S_l^j v;1]`, so that
/// `E(alpha) = alpha^T H alpha` on the simplex.
fn weights_hessian(s: &mut SolveScratch, poses: &[Pose], v: DVec3) {
    let n = s.bones.len();
    s.h.clear();
    s.h.resize(n * n, 0.0);
    for (qj, pose) in s.q.iter().zip(poses) {
        s.u.clear();
        s.qu.clear();
        for &b in &s.bones {
            let u = pose.skin[b as usize].transform_point3(v);
            s.u.push(u);
            s.qu.push(qj.mul_homogeneous(u, 1.0));
        }
        for k in 0..n {
            for l in k..n {
                let val = s.u[k].dot(s.qu[l].0) + s.qu[l].1;
                s.h[k * n + l] += val;
            }
        }
    }
    for k in 0..n {
        for l in 0..k {
            s.h[k * n + l] = s.h[l * n + k];
        }
    }
}

fn quadratic_form(h: &[f64], x: &[f64]) -> f64 {
    let n = x.len();
    let mut e = 0.0;
    for k in 0..n {
        let mut row = 0.0;
        for l in 0..n {
            row += h[k * n + l] * x[l];
        }
        e += x[k] * row;
    }
    e
}

/// Method.md step 2 with the influence limit: weights at position `v` minimising
/// `alpha^T H alpha + lambda' |alpha - alpha0|^2` on the simplex, limited to
/// `max_influences` bones by keep-the-largest-and-re-solve. Leaves the result in `s.alpha`.
fn solve_weights(s: &mut SolveScratch, poses: &[Pose], v: DVec3, settings: &SolveSettings) {
    weights_hessian(s, poses, v);
    let n = s.bones.len();
    let trace: f64 = (0..n).map(|k| s.h[k * n + k]).sum();
    let lambda = settings.regularization * trace / n as f64;
    s.gm.clear();
    s.gm.extend(s.h.iter().map(|h| 2.0 * h));
    for k in 0..n {
        s.gm[k * n + k] += 2.0 * lambda;
    }
    s.gv.clear();
    s.gv.extend(s.alpha0.iter().map(|a| -2.0 * lambda * a));
    solve_simplex_qp(&s.gm, &s.gv, None, &mut s.alpha, &mut s.qp);
    let limit = settings.max_influences;
    if limit > 0 && crate::influence::support_size(&s.alpha) > limit {
        let mut mask = std::mem::take(&mut s.mask);
        top_n_mask(&s.alpha, limit, &mut mask);
        for (a, &m) in s.alpha.iter_mut().zip(&mask) {
            if !m {
                *a = 0.0;
            }
        }
        let sum: f64 = s.alpha.iter().sum();
        s.alpha.iter_mut().for_each(|a| *a /= sum);
        solve_simplex_qp(&s.gm, &s.gv, Some(&mask), &mut s.alpha, &mut s.qp);
        s.mask = mask;
    }
}

/// Finds the merged vertex of an edge under the given error model.
pub(crate) fn solve_candidate(
    p: &EdgeProblem<'_>,
    settings: &SolveSettings,
    s: &mut SolveScratch,
) -> Candidate {
    if settings.method == Method::Decoro {
        // One expected quadric per endpoint, already in rest space: no pose to pull back.
        return crate::decoro::decoro_candidate(p);
    }
    s.q.clear();
    s.q.extend(p.qa.iter().zip(p.qb).map(|(a, b)| *a + *b));
    match settings.method {
        Method::Static | Method::Mohr => carried_weights_candidate(p, settings, s),
        Method::Articulated => articulated_candidate(p, settings, s),
        Method::Decoro => unreachable!("handled above"),
    }
}

/// Baselines: the weights of one endpoint are carried unchanged.
fn carried_weights_candidate(
    p: &EdgeProblem<'_>,
    settings: &SolveSettings,
    s: &mut SolveScratch,
) -> Candidate {
    if settings.method != Method::Static {
        return endpoint_weights_candidate(p, s);
    }
    // Rest-pose error does not depend on the weights: one solve, then carry the weights of
    // the endpoint nearer to the new position.
    let placed = position_for_weights(p, p.wb, s);
    let kept = if placed.t >= 0.5 { p.wb } else { p.wa };
    placed.with_weights(kept)
}

/// The cheaper of keeping `b`'s or `a`'s weights, each with the position that is optimal for
/// them (b first, so that on a tie the kept endpoint is b, as in a half-edge collapse a -> b).
fn endpoint_weights_candidate(p: &EdgeProblem<'_>, s: &mut SolveScratch) -> Candidate {
    let at_b = position_for_weights(p, p.wb, s);
    if p.wa == p.wb {
        return at_b.with_weights(p.wb);
    }
    let at_a = position_for_weights(p, p.wa, s);
    if at_a.cost < at_b.cost {
        at_a.with_weights(p.wa)
    } else {
        at_b.with_weights(p.wb)
    }
}

/// A position with its error and edge parameter, before weights are attached (so that only
/// the chosen candidate's weights are cloned).
struct Placed {
    position: DVec3,
    cost: f64,
    t: f64,
}

impl Placed {
    fn with_weights(self, w: &Influences) -> Candidate {
        Candidate {
            position: self.position,
            weights: w.clone(),
            cost: self.cost,
            t: self.t,
        }
    }
}

/// The optimal position, and its error, for fixed weights `w`.
fn position_for_weights(p: &EdgeProblem<'_>, w: &Influences, s: &mut SolveScratch) -> Placed {
    s.bones.clear();
    s.bones.extend(w.0.iter().map(|x| x.0));
    s.alpha.clear();
    s.alpha.extend(w.0.iter().map(|x| x.1));
    let m = pulled_back_quadric(&s.q, p.poses, &s.bones, &s.alpha);
    let v = solve_position(&m, p.pa, p.pb, p.placement);
    Placed {
        position: v,
        cost: m.error(v).max(0.0),
        t: edge_parameter(p.pa, p.pb, v),
    }
}

/// The paper's method: alternate position and weights until the error stops decreasing.
fn articulated_candidate(
    p: &EdgeProblem<'_>,
    settings: &SolveSettings,
    s: &mut SolveScratch,
) -> Candidate {
    // Candidate bones: the union of both endpoints' bones (both lists are sorted).
    s.bones.clear();
    s.bones.extend(p.wa.0.iter().map(|x| x.0));
    s.bones.extend(p.wb.0.iter().map(|x| x.0));
    s.bones.sort_unstable();
    s.bones.dedup();
    let n = s.bones.len();
    if n == 1 {
        // One candidate bone: the weights are fixed at 1 and E is quadratic in the position
        // alone, so one position solve is exact (this is most of a character's surface).
        return endpoint_weights_candidate(p, s);
    }
    s.alpha.resize(n, 0.0);
    s.alpha0.resize(n, 0.0);
    let mut wa = std::mem::take(&mut s.wa);
    let mut wb = std::mem::take(&mut s.wb);
    wa.resize(n, 0.0);
    wb.resize(n, 0.0);
    densify(p.wa, &s.bones, &mut wa);
    densify(p.wb, &s.bones, &mut wb);
    for k in 0..n {
        s.alpha[k] = 0.5 * (wa[k] + wb[k]);
    }

    let mut best_cost = f64::INFINITY;
    let mut best_v = p.pb;
    s.best_alpha.clear();
    s.best_alpha.extend_from_slice(&s.alpha);
    let mut prev = f64::INFINITY;
    for _ in 0..settings.iterations.max(1) {
        let m = pulled_back_quadric(&s.q, p.poses, &s.bones, &s.alpha);
        let v = solve_position(&m, p.pa, p.pb, p.placement);
        let cost_v = m.error(v);
        if cost_v < best_cost {
            best_cost = cost_v;
            best_v = v;
            s.best_alpha.copy_from_slice(&s.alpha);
        }
        // Regularise towards the weights interpolated where the new vertex sits on the edge.
        let t = edge_parameter(p.pa, p.pb, v);
        for k in 0..n {
            s.alpha0[k] = (1.0 - t) * wa[k] + t * wb[k];
        }
        solve_weights(s, p.poses, v, settings);
        let cost_alpha = quadratic_form(&s.h, &s.alpha);
        if cost_alpha < best_cost {
            best_cost = cost_alpha;
            best_v = v;
            s.best_alpha.copy_from_slice(&s.alpha);
        }
        if !(cost_alpha < prev * (1.0 - 1e-6)) {
            break;
        }
        prev = cost_alpha;
    }
    // The starting weights are interpolated and may exceed the influence limit: they never
    // leave this function. Then one last position step for the final weights (method.md: "then
    // re-solve the position").
    if settings.max_influences > 0
        && crate::influence::support_size(&s.best_alpha) > settings.max_influences
    {
        s.best_alpha.copy_from_slice(&s.alpha);
        best_cost = f64::INFINITY;
    }
    let m = pulled_back_quadric(&s.q, p.poses, &s.bones, &s.best_alpha);
    let v = solve_position(&m, p.pa, p.pb, p.placement);
    let cost = m.error(v);
    if cost < best_cost {
        best_cost = cost;
        best_v = v;
    }
    s.wa = wa;
    s.wb = wb;
    let alternated = Candidate {
        position: best_v,
        weights: sparsify(&s.bones, &s.best_alpha),
        cost: best_cost.max(0.0),
        t: edge_parameter(p.pa, p.pb, best_v),
    };
    // E is quartic jointly, so the alternation finds a local minimum from its start (the
    // interpolated weights). Keeping an endpoint's weights is a feasible point too (within
    // the limit, since the endpoints are), and near joints, where one side's weights describe
    // the merged region better than any blend the alternation reaches, it can be cheaper: the
    // method then never does worse, by its own measure, than the `mohr` baseline.
    let kept = endpoint_weights_candidate(p, s);
    if kept.cost < alternated.cost {
        kept
    } else {
        alternated
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::influence::limit_influences;
    use crate::rng::SplitMix64;
    use glam::DQuat;
    use proptest::prelude::*;

    /// A random edge problem: `bones` bones posed by random rigid-plus-stretch transforms in each
    /// pose, endpoints with random weights over random subsets of the bones, and each endpoint's
    /// quadric built from a few random triangles near it in every pose.
    struct RandomEdge {
        pa: DVec3,
        pb: DVec3,
        wa: Influences,
        wb: Influences,
        qa: Vec<Quadric>,
        qb: Vec<Quadric>,
        poses: Vec<Pose>,
    }

    fn random_edge(bones: usize, poses: usize, seed: u64) -> RandomEdge {
        let mut rng = SplitMix64(seed);
        let v3 = |rng: &mut SplitMix64, s: f64| {
            DVec3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s))
        };
        let poses: Vec<Pose> = (0..poses)
            .map(|j| Pose {
                skin: (0..bones)
                    .map(|_| {
                        if j == 0 {
                            return DAffine3::IDENTITY;
                        }
                        let axis = v3(&mut rng, 1.0).normalize_or(DVec3::X);
                        let q = DQuat::from_axis_angle(axis, rng.range(-1.2, 1.2));
                        let s = DVec3::splat(1.0) + v3(&mut rng, 0.1);
                        DAffine3::from_scale_rotation_translation(s, q, v3(&mut rng, 0.5))
                    })
                    .collect(),
            })
            .collect();
        let weights = |rng: &mut SplitMix64| {
            let k = 1 + (rng.next_u64() % bones.min(4) as u64) as usize;
            let mut pairs: Vec<(u32, f64)> = Vec::new();
            while pairs.len() < k {
                let b = (rng.next_u64() % bones as u64) as u32;
                if pairs.iter().all(|p| p.0 != b) {
                    pairs.push((b, rng.range(0.05, 1.0)));
                }
            }
            Influences::from_pairs(pairs)
                .normalized()
                .expect("positive weights")
        };
        let (wa, wb) = (weights(&mut rng), weights(&mut rng));
        let pa = v3(&mut rng, 1.0);
        let pb = pa + v3(&mut rng, 0.3);
        let quadrics = |rng: &mut SplitMix64, p: DVec3, w: &Influences| -> Vec<Quadric> {
            let tris: Vec<[DVec3; 2]> = (0..4)
                .map(|_| [p + v3(rng, 0.4), p + v3(rng, 0.4)])
                .collect();
            poses
                .iter()
                .map(|pose| {
                    let mut q = Quadric::default();
                    for [x, y] in &tris {
                        let s = |r: DVec3| pose.skin_point(r, w);
                        q += Quadric::from_triangle(s(p), s(*x), s(*y));
                    }
                    q
                })
                .collect()
        };
        let qa = quadrics(&mut rng, pa, &wa);
        let qb = quadrics(&mut rng, pb, &wb);
        RandomEdge {
            pa,
            pb,
            wa,
            wb,
            qa,
            qb,
            poses,
        }
    }

    impl RandomEdge {
        fn problem(&self, placement: Placement) -> EdgeProblem<'_> {
            EdgeProblem {
                pa: self.pa,
                pb: self.pb,
                wa: &self.wa,
                wb: &self.wb,
                qa: &self.qa,
                qb: &self.qb,
                poses: &self.poses,
                placement,
            }
        }

        /// `E(v, alpha)` evaluated directly: each pose's merged quadric at the skinned point.
        fn error(&self, v: DVec3, w: &Influences) -> f64 {
            self.poses
                .iter()
                .zip(self.qa.iter().zip(&self.qb))
                .map(|(pose, (a, b))| (*a + *b).error(pose.skin_point(v, w)))
                .sum()
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// The articulated candidate reports its true error, respects the simplex and the
        /// influence limit, and is never worse by that error than keeping either endpoint's
        /// weights (the `mohr` baseline, a feasible point of the same problem).
        #[test]
        fn articulated_candidate_is_honest_and_beats_kept_weights(
            bones in 2usize..=6,
            poses in 1usize..=5,
            limit in 1usize..=4,
            placement in 0usize..3,
            seed in any::<u64>(),
        ) {
            let mut edge = random_edge(bones, poses, seed);
            let placement = [Placement::Free, Placement::Segment, Placement::AtKept][placement];
            // The engine limits every vertex before it collapses anything; do the same here.
            limit_influences(&mut edge.wa, limit);
            limit_influences(&mut edge.wb, limit);
            let settings = |method| SolveSettings {
                method,
                max_influences: limit,
                regularization: 1e-3,
                iterations: 8,
            };
            let mut scratch = SolveScratch::default();
            let art = solve_candidate(&edge.problem(placement), &settings(Method::Articulated), &mut scratch);
            let mohr = solve_candidate(&edge.problem(placement), &settings(Method::Mohr), &mut scratch);
            let w = &art.weights;
            prop_assert!(w.len() <= limit, "{} influences > {limit}", w.len());
            prop_assert!(w.0.iter().all(|&(_, x)| x > 0.0));
            prop_assert!((w.sum() - 1.0).abs() < 1e-9, "weights sum to {}", w.sum());
            for c in [&art, &mohr] {
                let direct = edge.error(c.position, &c.weights);
                prop_assert!((c.cost - direct).abs() <= 1e-8 * (1.0 + direct), "cost {} vs direct {direct}", c.cost);
            }
            prop_assert!(art.cost <= mohr.cost * (1.0 + 1e-12) + 1e-15, "articulated {} > mohr {}", art.cost, mohr.cost);
            // The lazy queue's bound (sum over poses of the merged quadric's least value) is
            // below what either method costs, whatever the placement.
            let bound: f64 = edge.qa.iter().zip(&edge.qb).map(|(a, b)| (*a + *b).minimum_bound()).sum();
            prop_assert!(bound <= art.cost * (1.0 + 1e-9) + 1e-12, "bound {bound} > articulated {}", art.cost);
            match placement {
                Placement::AtKept => prop_assert!((art.position - edge.pb).length() == 0.0),
                Placement::Segment => {
                    let e = edge.pb - edge.pa;
                    let off = (art.position - edge.pa).cross(e).length() / e.length();
                    prop_assert!(off < 1e-9 * (1.0 + e.length()), "{off} off the segment");
                }
                Placement::Free => {}
            }
        }
    }
}
