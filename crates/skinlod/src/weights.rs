//! The weights problem of method.md, step 2: a convex quadratic program on the simplex,
//!
//! ```text
//! minimise  1/2 x^T G x + g^T x   subject to  sum(x) = 1,  x >= 0,  x_i = 0 where not allowed
//! ```
//!
//! solved exactly by a primal active-set method (Nocedal & Wright, *Numerical Optimization*,
//! algorithm 16.3). The problems are tiny (the bones of two vertices, rarely more than 16), so
//! every equality-constrained subproblem is a dense KKT solve, and the method terminates in a
//! handful of iterations with the exact optimum, which a projected-gradient method would only
//! approach.
//!
//! `G` must be symmetric positive semi-definite. A semi-definite `G` (too few poses to pin all
//! weights down) is handled by a tiny ridge, far below the precision the caller can observe.

/// Scratch buffers, reused across calls to avoid allocating in the simplifier's inner loop.
#[derive(Default, Debug, Clone)]
pub struct QpWorkspace {
    kkt: Vec<f64>,
    rhs: Vec<f64>,
    free: Vec<usize>,
    grad: Vec<f64>,
    active: Vec<bool>,
}

/// Outcome of [`solve_simplex_qp`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpResult {
    /// The objective `1/2 x^T G x + g^T x` at the solution.
    pub objective: f64,
    /// Active-set iterations used.
    pub iterations: usize,
}

/// The objective `1/2 x^T G x + g^T x` (G row-major `n x n`).
pub fn qp_objective(gm: &[f64], gv: &[f64], x: &[f64]) -> f64 {
    let n = x.len();
    let mut f = 0.0;
    for i in 0..n {
        let mut row = 0.0;
        for j in 0..n {
            row += gm[i * n + j] * x[j];
        }
        f += x[i] * (0.5 * row + gv[i]);
    }
    f
}

/// Solves the simplex QP above. `x` holds the starting point on entry (it is replaced by the
/// uniform distribution over the allowed variables when it is not feasible) and the solution on
/// exit. `allowed` restricts the support (the influence limit uses it); `None` allows all.
///
/// # Panics
/// If the dimensions disagree or no variable is allowed (programming errors).
pub fn solve_simplex_qp(
    gm: &[f64],
    gv: &[f64],
    allowed: Option<&[bool]>,
    x: &mut [f64],
    ws: &mut QpWorkspace,
) -> QpResult {
    let n = x.len();
    assert_eq!(gm.len(), n * n);
    assert_eq!(gv.len(), n);
    let is_allowed = |i: usize| allowed.is_none_or(|a| a[i]);
    let n_allowed = (0..n).filter(|&i| is_allowed(i)).count();
    assert!(n_allowed > 0, "simplex QP with no allowed variable");

    feasible_start(x, is_allowed, n_allowed);

    // A ridge relative to G's diagonal makes every KKT matrix regular without changing the
    // optimum beyond ~1e-13 relative. The constraint row is scaled to the same size
    // (`s 1^T y = s`, multiplier `mu / s`): with the plain row of ones, a G much smaller than
    // one made the ridge fall below the elimination's singularity threshold, and the method
    // stopped at its starting point. Where G is singular on the free set, the ridged
    // subproblem's minimiser lies far along a direction of zero curvature, so the step below
    // goes along it to the first bound, which is the active-set move for that case.
    let diag_scale = (0..n).map(|i| gm[i * n + i].abs()).fold(0.0, f64::max);
    let row = if diag_scale > 0.0 { diag_scale } else { 1.0 };
    let ridge = 1e-13 * row;

    ws.active.clear();
    ws.active.extend((0..n).map(|i| x[i] == 0.0));
    ws.grad.resize(n, 0.0);
    let max_iter = 8 * n + 20;
    let mut iterations = 0;
    while iterations < max_iter {
        iterations += 1;
        let Some(mu) = free_set_minimiser(gm, gv, ridge, row, ws) else {
            // Cannot happen with the ridge and m >= 1; keep the current feasible point.
            break;
        };
        if let Some(i) = step_towards_minimiser(x, ws) {
            x[i] = 0.0;
            ws.active[i] = true;
            continue;
        }
        match bound_to_release(gm, gv, x, mu, diag_scale, is_allowed, ws) {
            Some(i) => ws.active[i] = false,
            None => break,
        }
    }
    // Clean up rounding so the result is exactly on the simplex.
    for v in x.iter_mut() {
        if *v < 0.0 {
            *v = 0.0;
        }
    }
    let s: f64 = x.iter().sum();
    for v in x.iter_mut() {
        *v /= s;
    }
    QpResult {
        objective: qp_objective(gm, gv, x),
        iterations,
    }
}

/// A feasible start: the caller's point if it is one (renormalised), else the barycentre of
/// the `n_allowed` allowed variables.
fn feasible_start(x: &mut [f64], is_allowed: impl Fn(usize) -> bool, n_allowed: usize) {
    let sum: f64 = x.iter().sum();
    let feasible = (sum - 1.0).abs() < 1e-9
        && x.iter()
            .enumerate()
            .all(|(i, &v)| v >= 0.0 && (is_allowed(i) || v == 0.0));
    if feasible {
        for v in x.iter_mut() {
            *v /= sum;
        }
    } else {
        for (i, v) in x.iter_mut().enumerate() {
            *v = if is_allowed(i) {
                1.0 / n_allowed as f64
            } else {
                0.0
            };
        }
    }
}

/// The equality-constrained minimiser on the free set (the variables not in `ws.active`):
/// `G_FF y + g_F + mu 1 = 0, sum y = 1`, solved with the ridge and the constraint row scaled
/// by `row`. Leaves `y` in `ws.rhs[..m]` and returns `mu`; `None` if the KKT matrix is
/// singular.
fn free_set_minimiser(
    gm: &[f64],
    gv: &[f64],
    ridge: f64,
    row: f64,
    ws: &mut QpWorkspace,
) -> Option<f64> {
    let n = gv.len();
    ws.free.clear();
    ws.free.extend((0..n).filter(|&i| !ws.active[i]));
    let m = ws.free.len();
    let k = m + 1;
    ws.kkt.clear();
    ws.kkt.resize(k * k, 0.0);
    ws.rhs.clear();
    ws.rhs.resize(k, 0.0);
    for (r, &i) in ws.free.iter().enumerate() {
        for (c, &j) in ws.free.iter().enumerate() {
            ws.kkt[r * k + c] = gm[i * n + j];
        }
        ws.kkt[r * k + r] += ridge;
        ws.kkt[r * k + m] = row;
        ws.kkt[m * k + r] = row;
        ws.rhs[r] = -gv[i];
    }
    ws.rhs[m] = row;
    if !solve_dense(&mut ws.kkt, &mut ws.rhs, k) {
        return None;
    }
    Some(ws.rhs[m] * row)
}

/// Steps `x` towards the free-set minimiser in `ws.rhs`, stopping at the first bound it
/// crosses, and returns that bound's variable (`None` when the step reached the minimiser, or
/// did not move).
fn step_towards_minimiser(x: &mut [f64], ws: &QpWorkspace) -> Option<usize> {
    let mut step = 1.0;
    let mut blocking = None;
    let mut moved = 0.0f64;
    for (r, &i) in ws.free.iter().enumerate() {
        let d = ws.rhs[r] - x[i];
        moved = moved.max(d.abs());
        if d < 0.0 {
            let t = -x[i] / d;
            if t < step {
                step = t;
                blocking = Some(i);
            }
        }
    }
    if !(moved > 1e-15) {
        return None;
    }
    for (r, &i) in ws.free.iter().enumerate() {
        x[i] += step * (ws.rhs[r] - x[i]);
    }
    blocking
}

/// At the subproblem's minimiser `x`: the active bound with the most negative multiplier
/// `lambda_i = (G x + g)_i + mu`, to release, or `None` when `x` is optimal.
fn bound_to_release(
    gm: &[f64],
    gv: &[f64],
    x: &[f64],
    mu: f64,
    diag_scale: f64,
    is_allowed: impl Fn(usize) -> bool,
    ws: &mut QpWorkspace,
) -> Option<usize> {
    let n = x.len();
    for i in 0..n {
        let mut s = gv[i];
        for j in 0..n {
            s += gm[i * n + j] * x[j];
        }
        ws.grad[i] = s;
    }
    let tol = 1e-12 * (diag_scale + gv.iter().fold(0.0f64, |a, &b| a.max(b.abs())));
    let mut release = None;
    let mut most_negative = -tol;
    for i in 0..n {
        if ws.active[i] && is_allowed(i) {
            let lambda = ws.grad[i] + mu;
            if lambda < most_negative {
                most_negative = lambda;
                release = Some(i);
            }
        }
    }
    release
}

/// Solves the dense system `A x = b` in place (`b` becomes `x`) by Gaussian elimination with
/// partial pivoting. Returns false when `A` is singular to working precision.
pub fn solve_dense(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    let scale = a.iter().fold(0.0f64, |m, &v| m.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return false;
    }
    for col in 0..n {
        let mut piv = col;
        for r in col + 1..n {
            if a[r * n + col].abs() > a[piv * n + col].abs() {
                piv = r;
            }
        }
        if a[piv * n + col].abs() <= 1e-15 * scale {
            return false;
        }
        if piv != col {
            for c in 0..n {
                a.swap(col * n + c, piv * n + c);
            }
            b.swap(col, piv);
        }
        let p = a[col * n + col];
        for r in col + 1..n {
            let f = a[r * n + col] / p;
            if f != 0.0 {
                for c in col..n {
                    a[r * n + c] -= f * a[col * n + c];
                }
                b[r] -= f * b[col];
            }
        }
    }
    for col in (0..n).rev() {
        let mut s = b[col];
        for c in col + 1..n {
            s -= a[col * n + c] * b[c];
        }
        b[col] = s / a[col * n + col];
    }
    b.iter().all(|v| v.is_finite())
}
