//! The n-influence limit (method.md, "Influence limit"; the paper's "weight reduction").
//!
//! Engines skin with a fixed number of influences per vertex (4, sometimes 8). Truncating the
//! optimal weights afterwards loses accuracy, so the limit is part of the optimisation: solve,
//! keep the `n` largest weights, and solve again with the support restricted to those bones.
//! Because every collapse produces limited weights, the limit holds at every level of a LOD
//! chain, not only the last.

/// Marks the `n` largest entries of `x` in `mask` (ties broken towards the lower index, so the
/// choice is deterministic). Entries that are zero are never selected, so fewer than `n` may
/// be marked. Returns how many entries were marked.
pub fn top_n_mask(x: &[f64], n: usize, mask: &mut Vec<bool>) -> usize {
    mask.clear();
    mask.resize(x.len(), false);
    let mut order: Vec<usize> = (0..x.len()).filter(|&i| x[i] > 0.0).collect();
    order.sort_by(|&i, &j| x[j].total_cmp(&x[i]).then(i.cmp(&j)));
    order.truncate(n);
    for &i in &order {
        mask[i] = true;
    }
    order.len()
}

/// Number of strictly positive entries.
pub fn support_size(x: &[f64]) -> usize {
    x.iter().filter(|&&v| v > 0.0).count()
}

/// Keeps the `n` largest weights and renormalises them to sum to one (no re-solve). This is
/// what the baselines do to weights they carry, and what exporters do to imported weights
/// with too many influences; the articulated method instead re-solves (see module docs).
/// `n == 0` means unlimited.
pub fn limit_influences(weights: &mut crate::Influences, n: usize) {
    if n == 0 || weights.len() <= n {
        return;
    }
    let x: Vec<f64> = weights.0.iter().map(|p| p.1).collect();
    let mut mask = Vec::new();
    top_n_mask(&x, n, &mut mask);
    let kept: Vec<(u32, f64)> = weights
        .0
        .iter()
        .zip(&mask)
        .filter(|(_, &m)| m)
        .map(|(p, _)| *p)
        .collect();
    let s: f64 = kept.iter().map(|p| p.1).sum();
    weights.0 = kept.into_iter().map(|(b, w)| (b, w / s)).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_n_keeps_largest_and_breaks_ties_by_index() {
        let mut m = Vec::new();
        assert_eq!(top_n_mask(&[0.1, 0.3, 0.3, 0.0, 0.3], 2, &mut m), 2);
        assert_eq!(m, vec![false, true, true, false, false]);
        assert_eq!(top_n_mask(&[0.0, 1.0, 0.0], 4, &mut m), 1);
    }

    #[test]
    fn limit_renormalises() {
        let mut w = crate::Influences(vec![(0, 0.1), (1, 0.5), (2, 0.4)]);
        limit_influences(&mut w, 2);
        assert_eq!(w.0.len(), 2);
        assert!((w.sum() - 1.0).abs() < 1e-12);
        assert_eq!(w.0[0].0, 1);
    }
}
