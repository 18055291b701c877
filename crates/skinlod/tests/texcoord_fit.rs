//! The texture-coordinate refit against known answers: grids cut into square UV islands whose
//! coordinates are a linear map of the rest position (each island offset far from the
//! others; `common::island_grid`), so the coordinate every point *should* have is known in
//! closed form.

mod common;

use common::{island_grid, largest_slide};
use glam::DVec2;
use proptest::prelude::*;
use skinlod::metric::texcoord::{texcoord_error, TexcoordError, TexturedSurface, MOVED_THRESHOLD};
use skinlod::metric::MetricOptions;
use skinlod::texcoord_fit::{fit_texcoords, moved_share, TexcoordFitOptions};
use skinlod::SkinnedMesh;

/// Adds `noise`-sized random offsets to every wedge's coordinates.
fn smear(mesh: &mut SkinnedMesh, noise: f64, seed: u64) {
    let mut rng = skinlod::models::SplitMix64(seed);
    for w in 0..mesh.wedge_vertex.len() {
        for k in 0..2 {
            mesh.attributes.values[w * 3 + k] += rng.range(-noise, noise) as f32;
        }
    }
}

/// `lod`'s texture error against `original` by the metric's own measure (another seed than
/// the fit's), every triangle one material.
fn measured(original: &SkinnedMesh, lod: &SkinnedMesh) -> TexcoordError {
    let owned = |m: &SkinnedMesh| {
        let tris = m.vertex_triangles();
        let uvs: Vec<[DVec2; 3]> = m
            .triangles
            .iter()
            .map(|t| {
                t.map(|w| {
                    let r = m.attributes.row(w as usize);
                    DVec2::new(r[0] as f64, r[1] as f64)
                })
            })
            .collect();
        (tris, uvs, vec![0u32; m.triangles.len()])
    };
    let (a, b) = (owned(original), owned(lod));
    texcoord_error(
        &TexturedSurface {
            positions: &original.positions,
            triangles: &a.0,
            corner_uvs: &a.1,
            materials: &a.2,
        },
        &TexturedSurface {
            positions: &lod.positions,
            triangles: &b.0,
            corner_uvs: &b.1,
            materials: &b.2,
        },
        &MetricOptions {
            samples: 20_000,
            seed: 5,
            pose_seeds: false,
        },
        MOVED_THRESHOLD,
    )
}

#[test]
fn a_smeared_copy_gets_its_texture_back() {
    let original = island_grid(16, 4, 0.05, 1);
    let mut lod = original.clone();
    smear(&mut lod, 0.03, 2);
    let before = measured(&original, &lod);
    let fit = fit_texcoords(&original, &mut lod, &[0], &TexcoordFitOptions::default());
    let after = measured(&original, &lod);
    assert_eq!(fit.kept, fit.tried, "{fit:?}");
    assert!(fit.tried > 0);
    assert!(before.median > 0.01, "{before:?}");
    assert!(after.median < 1e-4 && after.p95 < 1e-3, "{after:?}");
    assert!(largest_slide(&lod) < 2e-3, "{}", largest_slide(&lod));
    // Only the coordinates change: the island ids and everything else stay.
    let islands = |m: &SkinnedMesh| -> Vec<f32> {
        (0..m.wedge_vertex.len())
            .map(|w| m.attributes.row(w)[2])
            .collect()
    };
    assert_eq!(islands(&lod), islands(&original));
    assert_eq!(lod.positions, original.positions);
}

#[test]
fn exact_coordinates_stay_exact() {
    // A coarser flat grid over the same square, cut at the same island borders: its linear
    // coordinates are already the original's at every corresponding point.
    let original = island_grid(16, 4, 0.0, 1);
    let mut lod = island_grid(4, 1, 0.0, 1);
    let fit = fit_texcoords(&original, &mut lod, &[0], &TexcoordFitOptions::default());
    assert!(
        largest_slide(&lod) < 1e-5,
        "{} ({fit:?})",
        largest_slide(&lod)
    );
}

#[test]
fn samples_across_a_seam_do_not_drag_an_island() {
    // The LOD slid by a tenth of a quad along x: samples of the original in the strip just
    // left of each seam find the triangle of the island to the right, whose coordinates are
    // far away (10 UV units). Plain least squares would pull the right island's border wedges
    // towards the left island's coordinates; the robust weights let those samples go.
    let original = island_grid(16, 4, 0.0, 3);
    let mut lod = original.clone();
    for p in &mut lod.positions {
        if p.x > 0.0 && p.x < 1.0 {
            p.x += 0.1 / 16.0;
        }
    }
    // The coordinates the slid LOD should have: the island's at the point each wedge stands
    // for, which is where the vertex was.
    let truth = original.attributes.clone();
    smear(&mut lod, 0.02, 4);
    let fit = fit_texcoords(&original, &mut lod, &[0], &TexcoordFitOptions::default());
    assert_eq!(fit.kept, fit.tried, "{fit:?}");
    let worst = (0..lod.wedge_vertex.len())
        .map(|w| {
            let (a, b) = (lod.attributes.row(w), truth.row(w));
            ((a[0] - b[0]) as f64).hypot((a[1] - b[1]) as f64)
        })
        .fold(0.0, f64::max);
    assert!(
        worst < 0.01,
        "a wedge moved {worst} UV units from its own island's"
    );
}

#[test]
fn a_fit_that_does_not_help_is_not_kept() {
    // Plain least squares (no robust weights) on the slid LOD: the samples across the seams
    // drag the border wedges towards the neighbouring islands, which raises the error on the
    // check's samples, so the fit is dropped and the coordinates stay as they were.
    let original = island_grid(16, 4, 0.0, 3);
    let mut lod = original.clone();
    for p in &mut lod.positions {
        if p.x > 0.0 && p.x < 1.0 {
            p.x += 0.1 / 16.0;
        }
    }
    smear(&mut lod, 0.02, 4);
    let smeared = lod.attributes.clone();
    let plain = TexcoordFitOptions {
        scale: 1e9,
        ..TexcoordFitOptions::default()
    };
    let fit = fit_texcoords(&original, &mut lod, &[0], &plain);
    assert_eq!((fit.tried, fit.kept), (1, 0));
    assert_eq!(lod.attributes, smeared);
}

#[test]
fn the_same_coordinates_on_one_and_two_threads() {
    let original = island_grid(16, 4, 0.05, 1);
    let mut lod = island_grid(6, 2, 0.05, 9);
    smear(&mut lod, 0.02, 3);
    let run = |threads: usize| {
        let mut l = lod.clone();
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fit_texcoords(&original, &mut l, &[0], &TexcoordFitOptions::default()));
        l.attributes.values
    };
    let (one, two) = (run(1), run(2));
    assert!(one
        .iter()
        .zip(&two)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn off_and_out_of_range_pairs_change_nothing() {
    let original = island_grid(8, 4, 0.05, 7);
    let mut lod = original.clone();
    smear(&mut lod, 0.02, 1);
    let smeared = lod.clone();
    let off = TexcoordFitOptions {
        rounds: 0,
        ..TexcoordFitOptions::default()
    };
    assert_eq!(fit_texcoords(&original, &mut lod, &[0], &off).tried, 0);
    assert_eq!(
        fit_texcoords(&original, &mut lod, &[2, 5], &TexcoordFitOptions::default()).tried,
        0
    );
    assert_eq!(lod, smeared);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    /// On random bumpy grids and smears, the fit never raises the metric's error (measured
    /// with samples of another seed than both of the fit's) beyond sampling noise, and brings
    /// a copy's median back to near zero.
    #[test]
    fn the_fit_lowers_the_measured_error(
        seed in any::<u64>(),
        noise in 0.005f64..0.05,
        bump in 0.0f64..0.1,
        block in 2u32..6,
    ) {
        let original = island_grid(12, block, bump, seed);
        let mut lod = original.clone();
        smear(&mut lod, noise, seed ^ 1);
        let before = measured(&original, &lod);
        fit_texcoords(&original, &mut lod, &[0], &TexcoordFitOptions::default());
        let after = measured(&original, &lod);
        prop_assert!(after.median <= before.median, "{before:?} -> {after:?}");
        prop_assert!(after.moved <= before.moved + 0.005, "{before:?} -> {after:?}");
        prop_assert!(after.median < 0.1 * noise, "{before:?} -> {after:?}");
    }
}

#[test]
fn moved_share_has_the_known_answers() {
    let original = island_grid(16, 4, 0.05, 7);
    let options = TexcoordFitOptions::default();
    assert_eq!(moved_share(&original, &original, &[0], &options), 0.0);
    // Every coordinate shifted by twice the threshold: all of the surface moved; by a fifth
    // of it: none.
    let shifted = |by: f32| {
        let mut m = original.clone();
        for w in 0..m.wedge_vertex.len() {
            m.attributes.values[w * 3] += by;
        }
        m
    };
    let far = 2.0 * MOVED_THRESHOLD as f32;
    assert_eq!(moved_share(&original, &shifted(far), &[0], &options), 1.0);
    let near = 0.2 * MOVED_THRESHOLD as f32;
    assert_eq!(moved_share(&original, &shifted(near), &[0], &options), 0.0);
    // No pair to measure: nothing moved.
    assert_eq!(moved_share(&original, &shifted(far), &[], &options), 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    /// On random grids, smears and slides across the seams, the share agrees with the
    /// metric's own measure (other samples, an implementation of its own) within the
    /// sampling noise of a share.
    #[test]
    fn moved_share_agrees_with_the_metric(
        seed in any::<u64>(),
        noise in 0.0f64..0.15,
        slide in 0.0f64..0.05,
        block in 2u32..6,
    ) {
        let original = island_grid(12, block, 0.02, seed);
        let mut lod = original.clone();
        smear(&mut lod, noise, seed ^ 3);
        for p in &mut lod.positions {
            if p.x > 0.0 && p.x < 1.0 {
                p.x += slide;
            }
        }
        let share = moved_share(&original, &lod, &[0], &TexcoordFitOptions::default());
        let metric = measured(&original, &lod).moved;
        // Binomial noise of two samples of at least 5,000 and 20,000 points.
        let sd = (metric * (1.0 - metric)).max(1e-4).sqrt() * (1.0 / 5_000f64 + 1.0 / 20_000f64).sqrt();
        prop_assert!((share - metric).abs() <= 5.0 * sd + 2e-3, "{share} vs the metric's {metric}");
    }
}
