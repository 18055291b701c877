//! Skin weight quantisation for export.

/// Sorts influences by weight (descending, ties by joint) and drops non-positive or
/// non-finite weights, keeping at most `slots`.
fn sorted(influences: &[(u32, f64)], slots: usize) -> Vec<(u32, f64)> {
    let mut v: Vec<(u32, f64)> = influences
        .iter()
        .copied()
        .filter(|&(_, w)| w.is_finite() && w > 0.0)
        .collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    v.truncate(slots);
    v
}

/// Quantises one vertex's weights to integers summing to exactly `quantum` (255 for
/// normalised bytes, 65535 for normalised shorts) by largest-remainder rounding.
///
/// Returns exactly `slots` `(joint, units)` pairs sorted by units descending; slots past the
/// last nonzero weight (including weights that round to zero units) are `(0, 0)`. Each
/// weight is normalised by the sum of the kept weights first, and its quantised value
/// differs from it by less than one unit (`1/quantum`). Influences beyond `slots` are
/// dropped (the caller should have limited them). A vertex with no positive weight gets all
/// units on joint 0.
pub fn quantize_weights(influences: &[(u32, f64)], quantum: u32, slots: usize) -> Vec<(u32, u32)> {
    let mut out = vec![(0u32, 0u32); slots];
    if slots == 0 {
        return out;
    }
    let v = sorted(influences, slots);
    let sum: f64 = v.iter().map(|p| p.1).sum();
    if v.is_empty() || sum.is_nan() || sum <= 0.0 {
        out[0] = (0, quantum);
        return out;
    }
    let q = quantum as f64;
    let scaled: Vec<f64> = v.iter().map(|p| p.1 / sum * q).collect();
    let mut units: Vec<u32> = scaled.iter().map(|s| s.floor().min(q) as u32).collect();
    let used: u32 = units.iter().sum();
    let mut left = quantum.saturating_sub(used) as usize;
    // Stable sort keeps the heavier weight first among equal remainders, which keeps the
    // output sorted by units.
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| {
        let ra = scaled[a] - units[a] as f64;
        let rb = scaled[b] - units[b] as f64;
        rb.total_cmp(&ra)
    });
    for &i in &order {
        if left == 0 {
            break;
        }
        units[i] += 1;
        left -= 1;
    }
    // Floating-point sums of the floors can leave a unit over; give it to the largest.
    if left > 0 {
        units[0] += left as u32;
    }
    let mut pairs: Vec<(u32, u32)> = v.iter().map(|p| p.0).zip(units).collect();
    pairs.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    for (slot, (j, u)) in out.iter_mut().zip(pairs) {
        if u > 0 {
            *slot = (j, u);
        }
    }
    out
}

/// Float weights for export: sorted descending, normalised to sum to one, `slots` entries
/// with `(0, 0.0)` padding.
pub fn float_weights(influences: &[(u32, f64)], slots: usize) -> Vec<(u32, f32)> {
    let v = sorted(influences, slots);
    let sum: f64 = v.iter().map(|p| p.1).sum();
    let mut out = vec![(0u32, 0f32); slots];
    if v.is_empty() || sum.is_nan() || sum <= 0.0 {
        if let Some(first) = out.first_mut() {
            first.1 = 1.0;
        }
        return out;
    }
    for (slot, (j, w)) in out.iter_mut().zip(v) {
        *slot = (j, (w / sum) as f32);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirds() {
        let q = quantize_weights(&[(3, 1.0), (1, 1.0), (2, 1.0)], 255, 4);
        assert_eq!(q, vec![(1, 85), (2, 85), (3, 85), (0, 0)]);
        let q = quantize_weights(&[(0, 0.5), (1, 0.25), (2, 0.25)], 255, 4);
        // 127.5, 63.75, 63.75: the two larger remainders get the two spare units.
        assert_eq!(q, vec![(0, 127), (1, 64), (2, 64), (0, 0)]);
    }

    #[test]
    fn tiny_weights_vanish_to_zero_slots() {
        let q = quantize_weights(&[(5, 1.0), (6, 1e-9)], 255, 4);
        assert_eq!(q, vec![(5, 255), (0, 0), (0, 0), (0, 0)]);
    }
}
