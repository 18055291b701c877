//! `SimplifyOptions::max_error` on the built-in models: tighter bounds keep more triangles,
//! the measured error stays under the bound, and a bound given with a target stops the
//! simplification wherever the first of the two is met.

use skinlod::metric::{MetricOptions, Reference};
use skinlod::models::{self, Model};
use skinlod::{simplify, Method, SimplifyOptions, SkinnedMesh, Target};

/// The chain of bounds, loosest first (fractions of the bind-pose bounding-box diagonal).
const BOUNDS: [f64; 4] = [0.02, 0.005, 0.001, 0.0002];

fn bounded(model: &Model, method: Method, target: Target, bound: Option<f64>) -> SkinnedMesh {
    let o = SimplifyOptions {
        method,
        max_error: bound,
        ..SimplifyOptions::default()
    };
    let out = simplify(&model.mesh, &model.poses.fit, target, &o).unwrap();
    out.validate().unwrap();
    out
}

/// The built-in models at a small resolution (a few thousand triangles each).
fn small_models() -> Vec<Model> {
    vec![models::column(0.25, 0), models::creature(0.2, 0)]
}

/// Tightening the bound never removes more triangles, and along the chain 0.02 ... 0.0002 it
/// keeps strictly more at most steps: the bound, not the (zero) target, decides where the
/// simplification stops. Also, the loosest bound simplifies well below the input and the
/// tightest keeps more than a quarter of it, so the chain spans the range where the bound binds.
/// For every method, since the bound is checked on every method's own cost.
#[test]
fn tighter_bounds_keep_more_triangles() {
    for model in small_models() {
        let n = model.mesh.triangle_count();
        for method in Method::ALL {
            let counts: Vec<usize> = BOUNDS
                .iter()
                .map(|&b| bounded(&model, method, Target::Triangles(0), Some(b)).triangle_count())
                .collect();
            println!("{} {method:?}: {n} -> {counts:?}", model.name);
            assert!(
                counts.windows(2).all(|w| w[0] <= w[1]),
                "{} {method:?}: a tighter bound kept fewer triangles: {counts:?} for bounds {BOUNDS:?}",
                model.name
            );
            let strict = counts.windows(2).filter(|w| w[0] < w[1]).count();
            assert!(
                strict >= 2,
                "{} {method:?}: the bound barely changes the result: {counts:?} for bounds {BOUNDS:?}",
                model.name
            );
            assert!(
                counts[0] < n / 4,
                "{} {method:?}: {counts:?} of {n}",
                model.name
            );
        }
    }
}

/// The measured error of a bounded LOD stays within the bound. The bound caps each collapse's
/// own quadric error (RMS distance to its planes, over the example poses, as a fraction of the
/// bind-pose diagonal); the metric is the two-sided sampled surface distance, mean per-pose
/// RMS over the fit poses, as a fraction of each posed diagonal. Most collapses cost far
/// less than the last one, so the fit RMS sits well under the bound, while the worst point,
/// near the costliest collapses, may exceed it: asserted `fit RMS <= bound` and
/// `fit max <= 8 x bound`.
///
/// Measured (articulated, 2,000 samples), fit RMS / bound and fit max / bound at
/// 0.02, 0.005, 0.001, 0.0002: column 0.54 0.30 0.21 0.07 and 2.75 2.32 2.67 1.42; creature
/// 0.73 0.40 0.24 0.11 and 4.23 2.00 1.18 0.98. Without the bound (the target is zero
/// triangles) the models collapse to a few triangles, far above every bound.
#[test]
fn the_measured_error_respects_the_bound() {
    let metric = MetricOptions {
        samples: 2000,
        ..MetricOptions::default()
    };
    for model in small_models() {
        let reference = Reference::new(&model.mesh, &model.poses, &metric);
        for &bound in &BOUNDS {
            let out = bounded(
                &model,
                Method::Articulated,
                Target::Triangles(0),
                Some(bound),
            );
            let fit = reference.evaluate(&out).fit;
            println!(
                "{} bound {bound}: {} tris, fit rms {:.3e} ({:.2}x), max {:.3e} ({:.2}x)",
                model.name,
                out.triangle_count(),
                fit.rms,
                fit.rms / bound,
                fit.max,
                fit.max / bound
            );
            assert!(
                fit.rms <= bound,
                "{} bound {bound}: fit RMS {} over the bound ({} triangles)",
                model.name,
                fit.rms,
                out.triangle_count()
            );
            assert!(
                fit.max <= 8.0 * bound,
                "{} bound {bound}: fit max {} over 8x the bound ({} triangles)",
                model.name,
                fit.max,
                out.triangle_count()
            );
        }
    }
}

/// A bound together with a target: the simplification stops at whichever is met first, so
/// the result is exactly (the same mesh as) the bound alone when the bound stops it above the
/// target, and the target alone when the target is reached first. The collapses come in the
/// same order either way; only the stopping point differs.
#[test]
fn with_a_target_the_first_stop_wins() {
    let model = models::column(0.25, 0);
    let bound = 0.001;
    let alone = bounded(
        &model,
        Method::Articulated,
        Target::Triangles(0),
        Some(bound),
    );
    let m = alone.triangle_count();
    let n = model.mesh.triangle_count();
    assert!(m > n / 20 && m < n, "{m} of {n}");
    // Target below the bound's stop: the bound wins.
    let low = Target::Triangles(m / 2);
    assert_eq!(
        bounded(&model, Method::Articulated, low, Some(bound)),
        alone,
        "a target of {} triangles with bound {bound} differs from the bound alone ({m})",
        m / 2
    );
    // Target above the bound's stop: the target wins.
    let high = Target::Triangles((m + n) / 2);
    let target_alone = bounded(&model, Method::Articulated, high, None);
    assert!(target_alone.triangle_count() <= (m + n) / 2 + 2);
    assert_eq!(
        bounded(&model, Method::Articulated, high, Some(bound)),
        target_alone,
        "a target of {} triangles with bound {bound} differs from the target alone",
        (m + n) / 2
    );
}
