//! The two-sided distance split by region of the original: where the error sits.
//!
//! A pose-aware simplifier should win where the surface deforms (elbows, knees, shoulders)
//! and can at best tie where it moves rigidly (a head, a forearm between joints), where
//! every method measures the same rest-pose error. One RMS over the whole surface mixes the
//! two, so a character that is mostly rigid shows a small gain even when the joints gain
//! much. Here every original triangle is given a region (by the caller: e.g. deforming or
//! rigid, from [`edge_strain`] over the frames compared), and the two-sided distance is
//! split by it:
//!
//! * the original's area samples belong to the region of the triangle they lie on;
//! * the LOD's area samples belong to the region of the original's triangle nearest to them
//!   (the part of the original they stand for).
//!
//! Per region this gives its share of the original's area, its own RMS (each direction's mean
//! square over its samples in the region, the two directions averaged, as the whole RMS is),
//! and its part of the whole mean square, so that the parts add up to the whole RMS squared
//! and say which region the error comes from.

use super::{nan_max, relative, two_sided_stats, DistanceStats, Surface, NAN_STATS};
use glam::DVec3;

/// One region's share of a two-sided distance (see the module docs). Distances are
/// fractions of the diagonal, as in [`DistanceStats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RegionStats {
    /// Share of the original's area samples in the region (its share of the area).
    pub area: f64,
    /// RMS of the region's own samples, both directions weighted equally; 0 for a region
    /// without samples.
    pub rms: f64,
    /// The region's part of the whole mean square (`rms^2` of the whole surface): the parts
    /// of all regions add up to it.
    pub mean_square: f64,
}

/// [`two_sided`](super::two_sided)'s figures of `a` (the original) and `b` (the LOD), and
/// the same distances split by `region_of[t]`, the region (below `regions`) of each of `a`'s
/// triangles (as `a` was built from them). Samples whose triangle has no region (an index
/// out of range, or `region_of` too short) count in the whole only.
///
/// The whole figures are exactly [`two_sided`](super::two_sided)'s. With an invalid surface
/// every figure is NaN; with an empty one the regions' distances are infinite where they
/// have samples.
pub fn two_sided_by_region(
    a: &Surface,
    b: &Surface,
    diagonal: f64,
    region_of: &[u32],
    regions: usize,
) -> (DistanceStats, Vec<RegionStats>) {
    if !a.valid || !b.valid {
        let nan = RegionStats {
            area: f64::NAN,
            rms: f64::NAN,
            mean_square: f64::NAN,
        };
        return (NAN_STATS, vec![nan; regions]);
    }
    let ab = b.sample_distances(a, None);
    let ba = a.sample_distances(b, None);
    let plain = |v: &[super::Answer]| v.iter().map(|x| x.d).collect::<Vec<f64>>();
    let whole = two_sided_stats(
        (&plain(&ab), a.area_count),
        (&plain(&ba), b.area_count),
        diagonal,
    );
    let region = |t: u32| {
        region_of
            .get(t as usize)
            .map(|&r| r as usize)
            .filter(|&r| r < regions)
    };
    // Per region and direction: sum of squares and count of the area samples.
    let mut sums = vec![[0.0f64; 2]; regions];
    let mut counts = vec![[0usize; 2]; regions];
    let a_area = a.area_count.min(ab.len());
    for (t, answer) in a.area_triangles.iter().zip(&ab[..a_area]) {
        if let Some(r) = region(*t) {
            sums[r][0] += answer.d * answer.d;
            counts[r][0] += 1;
        }
    }
    let b_area = b.area_count.min(ba.len());
    for answer in &ba[..b_area] {
        if let Some(r) = region(answer.triangle) {
            sums[r][1] += answer.d * answer.d;
            counts[r][1] += 1;
        }
    }
    let d2 = diagonal * diagonal;
    let totals = [a_area, b_area];
    // The whole mean square averages the directions that have samples (see two_sided_stats).
    let directions = totals.iter().filter(|&&n| n > 0).count().max(1) as f64;
    let stats = (0..regions)
        .map(|r| {
            let mut part = 0.0;
            let mut own = Vec::with_capacity(2);
            for k in 0..2 {
                if totals[k] > 0 {
                    part += sums[r][k] / totals[k] as f64;
                }
                if counts[r][k] > 0 {
                    own.push(sums[r][k] / counts[r][k] as f64);
                }
            }
            let own_ms = if own.is_empty() {
                0.0
            } else {
                own.iter().sum::<f64>() / own.len() as f64
            };
            RegionStats {
                area: if a_area > 0 {
                    counts[r][0] as f64 / a_area as f64
                } else {
                    0.0
                },
                rms: relative(own_ms.sqrt(), diagonal),
                mean_square: relative(part / directions, d2),
            }
        })
        .collect();
    (whole, stats)
}

/// For each of `triangles`, the largest relative change of one of its edge lengths between
/// `rest` and `posed` (the same vertices in two poses): 0 for a triangle that moved rigidly,
/// 0.1 for one whose most stretched or squeezed edge changed by a tenth. Skinning moves a
/// triangle rigidly exactly when its corners follow one transform, so this tells the parts
/// that bend (around joints) from those carried whole. A degenerate edge (zero length at
/// rest) counts as unchanged; NaN anywhere gives NaN.
pub fn edge_strain(rest: &[DVec3], posed: &[DVec3], triangles: &[[u32; 3]]) -> Vec<f64> {
    triangles
        .iter()
        .map(|t| {
            let mut strain = 0.0;
            for k in 0..3 {
                let (i, j) = (t[k] as usize, t[(k + 1) % 3] as usize);
                let (Some(&r0), Some(&r1), Some(&p0), Some(&p1)) =
                    (rest.get(i), rest.get(j), posed.get(i), posed.get(j))
                else {
                    return f64::NAN;
                };
                let before = (r1 - r0).length();
                let after = (p1 - p0).length();
                if before > 0.0 || before.is_nan() {
                    strain = nan_max(strain, ((after - before) / before).abs());
                }
            }
            strain
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::{two_sided, MetricOptions};
    use super::*;
    use proptest::prelude::*;

    use crate::test_support::square_grid as grid;

    fn options(samples: usize) -> MetricOptions {
        MetricOptions {
            samples,
            seed: 7,
            pose_seeds: false,
        }
    }

    /// Region 1 for triangles whose centroid has x > 0.5, else 0.
    fn halves(positions: &[DVec3], triangles: &[[u32; 3]]) -> Vec<u32> {
        triangles
            .iter()
            .map(|t| {
                let cx = t.iter().map(|&v| positions[v as usize].x).sum::<f64>() / 3.0;
                u32::from(cx > 0.5)
            })
            .collect()
    }

    #[test]
    fn an_error_on_one_half_sits_in_that_half() {
        // The LOD is the flat square; the original has a bump on its right half only.
        let (pa, ta) = grid(20, |x, y| {
            if x > 0.55 {
                0.05 * ((x - 0.55) * 9.0).sin() * (y * 3.0).sin()
            } else {
                0.0
            }
        });
        let (pb, tb) = grid(20, |_, _| 0.0);
        let (a, b) = (
            Surface::new(&pa, &ta, &options(4000)),
            Surface::new(&pb, &tb, &options(4000)),
        );
        let regions = halves(&pa, &ta);
        let (whole, split) = two_sided_by_region(&a, &b, 1.0, &regions, 2);
        assert_eq!(whole, two_sided(&a, &b, 1.0));
        assert!(whole.rms > 0.0);
        // The left half is flat on both: no error there, all of it on the right.
        assert_eq!(split[0].rms, 0.0);
        assert_eq!(split[0].mean_square, 0.0);
        assert!(split[1].rms > whole.rms, "{split:?} {whole:?}");
        assert!((split[1].mean_square - whole.rms * whole.rms).abs() < 1e-12 * whole.rms);
        // Stratified samples split the area evenly between the halves.
        assert!((split[0].area - 0.5).abs() < 0.01, "{split:?}");
        assert!((split[0].area + split[1].area - 1.0).abs() < 1e-12);
    }

    #[test]
    fn samples_without_a_region_count_in_the_whole_only() {
        let (pa, ta) = grid(6, |x, _| 0.1 * x * x);
        let (pb, tb) = grid(3, |_, _| 0.0);
        let (a, b) = (
            Surface::new(&pa, &ta, &options(500)),
            Surface::new(&pb, &tb, &options(500)),
        );
        let (whole, split) = two_sided_by_region(&a, &b, 2.0, &[], 1);
        assert!(whole.rms > 0.0);
        assert_eq!(split[0], RegionStats::default());
    }

    #[test]
    fn an_invalid_surface_gives_nan_everywhere() {
        let (pa, ta) = grid(2, |_, _| 0.0);
        let mut pb = pa.clone();
        pb[0].x = f64::NAN;
        let (a, b) = (
            Surface::new(&pa, &ta, &options(50)),
            Surface::new(&pb, &ta, &options(50)),
        );
        let (whole, split) = two_sided_by_region(&a, &b, 1.0, &vec![0; ta.len()], 1);
        assert!(whole.rms.is_nan() && split[0].rms.is_nan() && split[0].mean_square.is_nan());
    }

    #[test]
    fn strain_is_zero_for_a_rigid_motion_and_the_stretch_otherwise() {
        let (rest, tris) = grid(3, |x, y| 0.2 * x * y);
        let turn = glam::DQuat::from_rotation_z(0.7);
        let moved: Vec<DVec3> = rest
            .iter()
            .map(|&p| turn * p + DVec3::new(1.0, -2.0, 0.5))
            .collect();
        assert!(edge_strain(&rest, &moved, &tris).iter().all(|&s| s < 1e-12));
        // Stretching x by 10% stretches every edge with an x extent, at most by 10%.
        let stretched: Vec<DVec3> = rest
            .iter()
            .map(|&p| DVec3::new(1.1 * p.x, p.y, p.z))
            .collect();
        let s = edge_strain(&rest, &stretched, &tris);
        assert!(s.iter().all(|&s| s > 0.01 && s <= 0.1 + 1e-12), "{s:?}");
    }

    proptest! {
        /// The regions' parts of the mean square add up to the whole's and their areas to
        /// one, and each part is that of a brute-force split of the same samples (a LOD
        /// sample equally near triangles of two regions may count in either).
        #[test]
        fn parts_match_a_brute_force_split(
            amplitude in 0.0f64..0.2,
            phase in 0.0f64..6.0,
            regions in 1usize..4,
        ) {
            let (pa, ta) = grid(8, |x, y| amplitude * (x * 5.0 + y * 3.0 + phase).sin());
            let (pb, tb) = grid(4, |x, _| amplitude * 0.5 * x);
            // Bands across x, so that most ties (on shared edges) stay inside one region.
            let region_of: Vec<u32> = ta
                .iter()
                .map(|t| {
                    let cx = t.iter().map(|&v| pa[v as usize].x).sum::<f64>() / 3.0;
                    ((cx * regions as f64) as u32).min(regions as u32 - 1)
                })
                .collect();
            let (a, b) = (
                Surface::new(&pa, &ta, &options(600)),
                Surface::new(&pb, &tb, &options(300)),
            );
            let diagonal = 1.5;
            let (whole, split) = two_sided_by_region(&a, &b, diagonal, &region_of, regions);
            let area: f64 = split.iter().map(|s| s.area).sum();
            prop_assert!((area - 1.0).abs() < 1e-12);
            let ms: f64 = split.iter().map(|s| s.mean_square).sum();
            prop_assert!((ms - whole.rms * whole.rms).abs() <= 1e-9 * (1e-12 + ms));
            // Brute force: every distance by a loop over all triangles of the other surface.
            let squared = |p: DVec3, pos: &[DVec3], tris: &[[u32; 3]]| -> Vec<f64> {
                tris.iter()
                    .map(|tri| {
                        let [x, y, z] = tri.map(|i| pos[i as usize]);
                        super::super::point_triangle_squared(p, x, y, z)
                    })
                    .collect()
            };
            let (na, nb) = (a.area_samples().len() as f64, b.area_samples().len() as f64);
            let d2 = diagonal * diagonal;
            let mut low = vec![0.0; regions];
            let mut high = vec![0.0; regions];
            for (p, &t) in a.area_samples().iter().zip(&a.area_triangles) {
                let best = squared(*p, &pb, &tb).into_iter().fold(f64::INFINITY, f64::min);
                low[region_of[t as usize] as usize] += 0.5 * best / na / d2;
                high[region_of[t as usize] as usize] += 0.5 * best / na / d2;
            }
            for p in b.area_samples() {
                let all = squared(*p, &pa, &ta);
                let best = all.iter().copied().fold(f64::INFINITY, f64::min);
                let near: Vec<usize> = (0..all.len())
                    .filter(|&t| all[t] <= best * (1.0 + 1e-9) + 1e-18)
                    .map(|t| region_of[t] as usize)
                    .collect();
                let share = 0.5 * best / nb / d2;
                if near.iter().all(|&r| r == near[0]) {
                    low[near[0]] += share;
                }
                for r in 0..regions {
                    if near.contains(&r) {
                        high[r] += share;
                    }
                }
            }
            for r in 0..regions {
                let eps = 1e-9 * (1e-12 + high[r]);
                prop_assert!(
                    split[r].mean_square >= low[r] - eps && split[r].mean_square <= high[r] + eps,
                    "region {}: {} not in [{}, {}]", r, split[r].mean_square, low[r], high[r]
                );
            }
        }
    }
}
