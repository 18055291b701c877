//! Properties of the export weight quantisation.

use proptest::prelude::*;
use skinlod_gltf::{float_weights, quantize_weights};

fn influences() -> impl Strategy<Value = Vec<(u32, f64)>> {
    proptest::collection::btree_map(0u32..300, 1e-6f64..1.0, 1..=8)
        .prop_map(|m| m.into_iter().collect())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn quantised_weights_sum_exactly(inf in influences(), big in any::<bool>(), slots8 in any::<bool>()) {
        let quantum = if big { 65535 } else { 255 };
        let slots = if slots8 || inf.len() > 4 { 8 } else { 4 };
        let q = quantize_weights(&inf, quantum, slots);
        prop_assert_eq!(q.len(), slots);
        prop_assert_eq!(q.iter().map(|p| p.1).sum::<u32>(), quantum);
        // Sorted by weight, descending.
        prop_assert!(q.windows(2).all(|w| w[0].1 >= w[1].1));
        // Slots without weight are (0, 0), and only trailing slots are empty.
        let used = q.iter().filter(|p| p.1 > 0).count();
        prop_assert!(used <= inf.len());
        prop_assert!(q[used..].iter().all(|&p| p == (0, 0)));
        // Every weight is within one quantum of the normalised float weight.
        let sum: f64 = inf.iter().map(|p| p.1).sum();
        for &(j, w) in &inf {
            let units = q.iter().find(|p| p.0 == j && p.1 > 0).map(|p| p.1).unwrap_or(0);
            let err = (units as f64 / quantum as f64 - w / sum).abs();
            prop_assert!(err <= 1.0 / quantum as f64 + 1e-12, "joint {} err {}", j, err);
        }
        // No joint appears twice.
        let mut joints: Vec<u32> = q.iter().filter(|p| p.1 > 0).map(|p| p.0).collect();
        joints.sort_unstable();
        joints.dedup();
        prop_assert_eq!(joints.len(), used);
    }

    #[test]
    fn float_weights_are_sorted_and_normalised(inf in influences()) {
        let f = float_weights(&inf, 8);
        prop_assert!(f.windows(2).all(|w| w[0].1 >= w[1].1));
        let s: f64 = f.iter().map(|p| p.1 as f64).sum();
        prop_assert!((s - 1.0).abs() < 1e-6);
        prop_assert!(f[inf.len()..].iter().all(|&p| p == (0, 0.0)));
    }
}

#[test]
fn degenerate_inputs_do_not_panic() {
    assert_eq!(
        quantize_weights(&[], 255, 4),
        vec![(0, 255), (0, 0), (0, 0), (0, 0)]
    );
    assert_eq!(quantize_weights(&[(3, f64::NAN)], 255, 4)[0], (0, 255));
    assert_eq!(quantize_weights(&[(3, 1.0)], 255, 0), vec![]);
    let many: Vec<(u32, f64)> = (0..12).map(|j| (j, 1.0 + j as f64)).collect();
    let q = quantize_weights(&many, 65535, 8);
    assert_eq!(q.iter().map(|p| p.1).sum::<u32>(), 65535);
    assert_eq!(q[0].0, 11);
}
