//! Tests of the pose-aware surface distance (`skinlod::metric`), through the public API only.

use glam::{DAffine3, DQuat, DVec3};
use proptest::prelude::*;
use skinlod::metric::{
    evaluate, two_sided, DistanceStats, MetricOptions, Reference, Summary, Surface,
};
use skinlod::rng::SplitMix64;
use skinlod::{Influences, Pose, PoseSet, SkinnedMesh};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// Distance from `p` to the segment `ab` (a point when `a == b`).
fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).length()
}

/// Brute-force distance from `p` to the triangle `abc`: the plane distance when the foot of the
/// perpendicular lies inside the triangle, else the nearest of the three edges. Written
/// independently of the metric's Voronoi-region code.
fn triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let edges = segment_distance(p, a, b)
        .min(segment_distance(p, b, c))
        .min(segment_distance(p, c, a));
    let n = (b - a).cross(c - a);
    let n2 = n.length_squared();
    if n2 == 0.0 {
        return edges;
    }
    let foot = p - n * ((p - a).dot(n) / n2);
    let inside = (b - a).cross(foot - a).dot(n) >= 0.0
        && (c - b).cross(foot - b).dot(n) >= 0.0
        && (a - c).cross(foot - c).dot(n) >= 0.0;
    if inside {
        edges.min((p - foot).length())
    } else {
        edges
    }
}

/// Brute-force distance from `p` to a triangle soup (infinity when there are no triangles).
fn brute_distance(p: DVec3, positions: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            triangle_distance(
                p,
                positions[t[0] as usize],
                positions[t[1] as usize],
                positions[t[2] as usize],
            )
        })
        .fold(f64::INFINITY, f64::min)
}

/// A flat `n x n`-cell grid in the z = 0 plane, spanning `[0, size]^2`, normal +z.
fn grid(n: u32, size: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            positions.push(DVec3::new(
                size * i as f64 / n as f64,
                size * j as f64 / n as f64,
                0.0,
            ));
        }
    }
    let mut triangles = Vec::new();
    let row = n + 1;
    for j in 0..n {
        for i in 0..n {
            let v = j * row + i;
            triangles.push([v, v + 1, v + row + 1]);
            triangles.push([v, v + row + 1, v + row]);
        }
    }
    (positions, triangles)
}

/// A closed UV sphere of radius `radius` with all vertices on the sphere: `stacks` latitude bands
/// (poles are single vertices) and `slices` longitude segments; counter-clockwise outside.
fn uv_sphere(stacks: u32, slices: u32, radius: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    use std::f64::consts::PI;
    let mut positions = vec![DVec3::new(0.0, 0.0, radius)];
    for s in 1..stacks {
        let theta = PI * s as f64 / stacks as f64;
        for k in 0..slices {
            let phi = 2.0 * PI * k as f64 / slices as f64;
            positions.push(
                radius
                    * DVec3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    ),
            );
        }
    }
    let south = positions.len() as u32;
    positions.push(DVec3::new(0.0, 0.0, -radius));
    let ring = |s: u32, k: u32| 1 + (s - 1) * slices + (k % slices);
    let mut triangles = Vec::new();
    for k in 0..slices {
        triangles.push([0, ring(1, k), ring(1, k + 1)]);
    }
    for s in 1..stacks - 1 {
        for k in 0..slices {
            let (a, b) = (ring(s, k), ring(s, k + 1));
            let (c, d) = (ring(s + 1, k), ring(s + 1, k + 1));
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
    }
    for k in 0..slices {
        triangles.push([south, ring(stacks - 1, k + 1), ring(stacks - 1, k)]);
    }
    (positions, triangles)
}

/// Circumradius of a triangle.
fn circumradius(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (la, lb, lc) = ((b - c).length(), (c - a).length(), (a - b).length());
    let twice_area = (b - a).cross(c - a).length();
    la * lb * lc / (2.0 * twice_area)
}

/// A rigid single-bone skinned mesh.
fn rigid_mesh(positions: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> SkinnedMesh {
    let n = positions.len();
    SkinnedMesh::from_vertices(positions, vec![Influences::rigid(0); n], 1, triangles)
}

/// A strip along x bending at x = 0 between two bones: vertex weights blend linearly from bone 0
/// (x <= -0.5) to bone 1 (x >= 0.5), so a rotation of bone 1 bends the strip smoothly.
fn bending_strip() -> SkinnedMesh {
    let (mut positions, triangles) = grid(16, 2.0);
    for p in &mut positions {
        p.x -= 1.0;
        p.y = (p.y - 1.0) * 0.25;
    }
    let influences = positions
        .iter()
        .map(|p| {
            let t = (p.x + 0.5).clamp(0.0, 1.0);
            Influences::from_pairs([(0, 1.0 - t), (1, t)])
        })
        .collect();
    SkinnedMesh::from_vertices(positions, influences, 2, triangles)
}

/// Bone 0 fixed, bone 1 rotated by `angle` about the y axis through the origin.
fn bend(angle: f64) -> Pose {
    Pose {
        skin: vec![
            DAffine3::IDENTITY,
            DAffine3::from_quat(DQuat::from_rotation_y(angle)),
        ],
    }
}

fn small_options() -> MetricOptions {
    MetricOptions {
        samples: 500,
        seed: 7,
        pose_seeds: false,
    }
}

fn assert_bits_eq(a: &DistanceStats, b: &DistanceStats) {
    assert_eq!(
        a.rms.to_bits(),
        b.rms.to_bits(),
        "rms {} vs {}",
        a.rms,
        b.rms
    );
    assert_eq!(
        a.max.to_bits(),
        b.max.to_bits(),
        "max {} vs {}",
        a.max,
        b.max
    );
}

/// Random small triangle soups: 3 to 12 vertices in the unit cube, 1 to 16 triangles with random
/// (possibly repeated, hence degenerate) indices.
fn random_mesh() -> impl Strategy<Value = (Vec<DVec3>, Vec<[u32; 3]>)> {
    (3usize..12).prop_flat_map(|n| {
        let point =
            (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(x, y, z)| DVec3::new(x, y, z));
        let index = 0..n as u32;
        (
            prop::collection::vec(point, n),
            prop::collection::vec([index.clone(), index.clone(), index], 1..16),
        )
    })
}

fn random_point(extent: f64) -> impl Strategy<Value = DVec3> {
    (-extent..extent, -extent..extent, -extent..extent).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

// ---------------------------------------------------------------------------------------------
// (1) Against a brute-force closest point on triangles
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// `Surface::distance` agrees with the brute-force minimum over triangles.
    #[test]
    fn distance_matches_brute_force(
        (positions, triangles) in random_mesh(),
        queries in prop::collection::vec(random_point(2.0), 1..20),
    ) {
        let surface = Surface::new(&positions, &triangles, &small_options());
        for p in queries {
            let got = surface.distance(p);
            let want = brute_distance(p, &positions, &triangles);
            prop_assert!((got - want).abs() <= 1e-9 * (1.0 + want), "p {p}: got {got}, want {want}");
        }
    }

    /// A surface refitted to new positions ([`Surface::reposed`]) answers like the brute force
    /// on those positions, and samples them exactly as [`Surface::new`] does, even when the
    /// move scrambles the vertices (the worst case for a refitted tree).
    #[test]
    fn reposed_matches_brute_force(
        (positions, triangles) in random_mesh(),
        moved_seed in any::<u64>(),
        queries in prop::collection::vec(random_point(2.0), 1..20),
    ) {
        let options = small_options();
        let base = Surface::new(&positions, &triangles, &options);
        let mut rng = SplitMix64(moved_seed);
        let moved: Vec<DVec3> = positions
            .iter()
            .map(|_| DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
            .collect();
        let reposed = base.reposed(&moved, &triangles, &options);
        prop_assert!(reposed.refitted());
        let fresh = Surface::new(&moved, &triangles, &options);
        prop_assert!(!fresh.refitted());
        prop_assert_eq!(reposed.samples(), fresh.samples());
        prop_assert_eq!(reposed.diagonal(), fresh.diagonal());
        for p in queries {
            let got = reposed.distance(p);
            let want = brute_distance(p, &moved, &triangles);
            prop_assert!((got - want).abs() <= 1e-9 * (1.0 + want), "p {p}: got {got}, want {want}");
        }
    }

    /// `two_sided` equals the brute-force RMS (both directions' area samples, each direction
    /// weighted equally) and max (all samples).
    #[test]
    fn two_sided_matches_brute_force(
        (pa, ta) in random_mesh(),
        (pb, tb) in random_mesh(),
        offset in random_point(0.5),
    ) {
        let pb: Vec<DVec3> = pb.into_iter().map(|p| p + offset).collect();
        let options = MetricOptions { samples: 200, seed: 3, pose_seeds: false };
        let a = Surface::new(&pa, &ta, &options);
        let b = Surface::new(&pb, &tb, &options);
        let d: Vec<f64> = a.samples().iter().map(|&p| brute_distance(p, &pb, &tb))
            .chain(b.samples().iter().map(|&p| brute_distance(p, &pa, &ta)))
            .collect();
        let diagonal = 2.5;
        let ms = |s: &[DVec3], p: &[DVec3], t: &[[u32; 3]]| -> Option<f64> {
            (!s.is_empty()).then(|| s.iter().map(|&q| brute_distance(q, p, t).powi(2)).sum::<f64>() / s.len() as f64)
        };
        let both: Vec<f64> = [ms(a.area_samples(), &pb, &tb), ms(b.area_samples(), &pa, &ta)].into_iter().flatten().collect();
        let rms = if both.is_empty() { 0.0 } else { (both.iter().sum::<f64>() / both.len() as f64).sqrt() / diagonal };
        let max = d.iter().cloned().fold(0.0, f64::max) / diagonal;
        let got = two_sided(&a, &b, diagonal);
        prop_assert!((got.rms - rms).abs() <= 1e-9 * (1.0 + rms), "rms {} vs {}", got.rms, rms);
        prop_assert!((got.max - max).abs() <= 1e-9 * (1.0 + max), "max {} vs {}", got.max, max);
    }
}

/// Every sample lies on its own surface, the vertices are samples, and there are
/// `options.samples` area samples in addition.
#[test]
fn samples_lie_on_the_surface_and_include_vertices() {
    let (positions, triangles) = uv_sphere(8, 12, 1.0);
    let options = MetricOptions {
        samples: 1000,
        seed: 1,
        pose_seeds: false,
    };
    let s = Surface::new(&positions, &triangles, &options);
    assert_eq!(s.samples().len(), 1000 + positions.len());
    assert_eq!(&s.samples()[1000..], &positions[..]);
    for &p in s.samples() {
        assert!(brute_distance(p, &positions, &triangles) < 1e-12);
        assert_eq!(s.distance(p), 0.0);
    }
}

/// Sampling depends on the seed only: same seed, same points; other seed, other points.
#[test]
fn sampling_is_deterministic_and_seeded() {
    let (positions, triangles) = uv_sphere(10, 16, 1.0);
    let o1 = MetricOptions {
        samples: 300,
        seed: 11,
        pose_seeds: false,
    };
    let o2 = MetricOptions {
        seed: 12,
        ..o1.clone()
    };
    let a = Surface::new(&positions, &triangles, &o1);
    let b = Surface::new(&positions, &triangles, &o1);
    let c = Surface::new(&positions, &triangles, &o2);
    assert_eq!(a.samples(), b.samples());
    assert_ne!(&a.samples()[..300], &c.samples()[..300]);
}

/// Area weighting: on two triangles of area ratio 3 : 1, stratified sampling splits the samples
/// 3 : 1 (up to one sample per stratum boundary).
#[test]
fn sampling_is_area_weighted() {
    let positions = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(3.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(10.0, 0.0, 0.0),
        DVec3::new(11.0, 0.0, 0.0),
        DVec3::new(10.0, 1.0, 0.0),
    ];
    let triangles = vec![[0, 1, 2], [3, 4, 5], [0, 0, 1]];
    let options = MetricOptions {
        samples: 4000,
        seed: 5,
        pose_seeds: false,
    };
    let s = Surface::new(&positions, &triangles, &options);
    let left = s.samples()[..4000].iter().filter(|p| p.x < 5.0).count();
    assert!((2999..=3001).contains(&left), "{left}");
}

// ---------------------------------------------------------------------------------------------
// (2) A mesh against itself moved by a known offset along its normal
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// A flat grid and its copy moved by `d` along the normal, in an arbitrary orientation and
    /// position: every sample of either is exactly `d` from the other, so rms == max == d/diag.
    #[test]
    fn grid_offset_along_normal_gives_the_offset(
        d in 1e-4f64..0.5,
        axis in random_point(1.0).prop_filter("axis", |a| a.length() > 0.1),
        angle in 0.0f64..std::f64::consts::TAU,
        shift in random_point(10.0),
    ) {
        let (positions, triangles) = grid(12, 2.0);
        let motion = DAffine3::from_rotation_translation(
            DQuat::from_axis_angle(axis.normalize(), angle),
            shift,
        );
        let normal = motion.transform_vector3(DVec3::Z);
        let a: Vec<DVec3> = positions.iter().map(|&p| motion.transform_point3(p)).collect();
        let b: Vec<DVec3> = a.iter().map(|&p| p + normal * d).collect();
        let options = MetricOptions { samples: 2000, seed: 9, pose_seeds: false };
        let sa = Surface::new(&a, &triangles, &options);
        let sb = Surface::new(&b, &triangles, &options);
        // The bounding box is not rotation invariant; divide by a fixed length.
        let diag = 8f64.sqrt();
        let got = two_sided(&sa, &sb, diag);
        let want = d / diag;
        prop_assert!((got.rms - want).abs() <= 1e-9 * want, "rms {} want {}", got.rms, want);
        prop_assert!((got.max - want).abs() <= 1e-9 * want, "max {} want {}", got.max, want);
    }
}

// ---------------------------------------------------------------------------------------------
// (3) A UV sphere against a coarser one, within the chord-sagitta bound
// ---------------------------------------------------------------------------------------------

/// Both spheres are inscribed in the unit sphere and star-shaped about the origin, so the ray
/// from the origin through any point of one hits the other, and both points lie between radius
/// `r_min` and 1, where `r_min` is the smallest distance from the origin to a triangle. That
/// distance is at least the triangle's plane distance `sqrt(1 - R^2)` (`R` its circumradius,
/// the chord circle), so every sample distance is at most the largest sagitta
/// `1 - sqrt(1 - R^2)` over both meshes.
#[test]
fn sphere_against_coarser_sphere_is_within_sagitta_bound() {
    let fine = uv_sphere(48, 96, 1.0);
    let coarse = uv_sphere(8, 16, 1.0);
    let sagitta = |(p, t): &(Vec<DVec3>, Vec<[u32; 3]>)| {
        t.iter()
            .map(|t| {
                let r = circumradius(p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
                1.0 - (1.0 - r * r).max(0.0).sqrt()
            })
            .fold(0.0, f64::max)
    };
    let bound = sagitta(&fine).max(sagitta(&coarse));
    let options = MetricOptions {
        samples: 20_000,
        seed: 2,
        pose_seeds: false,
    };
    let sf = Surface::new(&fine.0, &fine.1, &options);
    let sc = Surface::new(&coarse.0, &coarse.1, &options);
    let diag = sf.diagonal();
    let got = two_sided(&sf, &sc, diag);
    let (rms, max) = (got.rms * diag, got.max * diag);
    assert!(max <= bound * (1.0 + 1e-9), "max {max} > bound {bound}");
    assert!(rms <= max);
    // Not trivially small either: the coarse faces' centres are well inside the fine sphere.
    assert!(max >= 0.5 * bound, "max {max} vs bound {bound}");
    assert!(rms >= 0.05 * bound, "rms {rms} vs bound {bound}");
    // The coarse-to-fine distance is symmetric in the arguments.
    let swapped = two_sided(&sc, &sf, diag);
    assert!((swapped.rms - got.rms).abs() <= 1e-12 * got.rms);
    assert_eq!(swapped.max, got.max);
}

// ---------------------------------------------------------------------------------------------
// (4) Identical meshes give exactly zero
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The same triangles, sampled with different seeds, are at distance exactly zero.
    #[test]
    fn identical_random_meshes_give_exactly_zero(
        (positions, triangles) in random_mesh(),
        shift in random_point(100.0),
        seed in any::<u64>(),
    ) {
        let positions: Vec<DVec3> = positions.into_iter().map(|p| p + shift).collect();
        let a = Surface::new(&positions, &triangles, &MetricOptions { samples: 300, seed, pose_seeds: false });
        let b = Surface::new(&positions, &triangles, &MetricOptions { samples: 300, seed: seed ^ 1, pose_seeds: false });
        let got = two_sided(&a, &b, a.diagonal());
        prop_assert_eq!(got.rms, 0.0);
        prop_assert_eq!(got.max, 0.0);
    }
}

/// A skinned mesh evaluated against itself scores exactly zero at every pose.
#[test]
fn identical_skinned_meshes_give_exactly_zero() {
    let mesh = bending_strip();
    let poses = PoseSet {
        fit: vec![bend(0.0), bend(0.7)],
        heldout: vec![bend(-0.4), bend(1.3)],
    };
    let report = evaluate(&mesh, &mesh, &poses, &MetricOptions::default());
    for s in [&report.fit, &report.heldout] {
        assert_eq!(s.rms, 0.0);
        assert_eq!(s.max, 0.0);
        assert_eq!(s.worst_rms, 0.0);
        assert_eq!(s.per_pose, vec![DistanceStats::default(); 2]);
    }

    let (p, t) = uv_sphere(40, 80, 3.0);
    let sphere = rigid_mesh(p, t);
    let report = evaluate(
        &sphere,
        &sphere.clone(),
        &PoseSet {
            fit: vec![Pose::bind(1)],
            heldout: vec![],
        },
        &MetricOptions::default(),
    );
    assert_eq!(report.fit.per_pose, vec![DistanceStats::default()]);
}

// ---------------------------------------------------------------------------------------------
// (5) Bit-identical results whatever the thread count
// ---------------------------------------------------------------------------------------------

#[test]
fn results_do_not_depend_on_thread_count() {
    let (p, t) = uv_sphere(60, 120, 1.0);
    let original = rigid_mesh(p, t);
    let (p, t) = uv_sphere(12, 20, 1.0);
    let simplified = rigid_mesh(p, t);
    let twist = |a: f64| Pose {
        skin: vec![DAffine3::from_rotation_translation(
            DQuat::from_rotation_x(a),
            DVec3::new(a, 0.0, 0.0),
        )],
    };
    let poses = PoseSet {
        fit: vec![Pose::bind(1), twist(0.5)],
        heldout: vec![twist(1.0)],
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| evaluate(&original, &simplified, &poses, &MetricOptions::default()))
    };
    let one = run(1);
    for threads in [2, 3] {
        let other = run(threads);
        for (x, y) in one
            .fit
            .per_pose
            .iter()
            .chain(&one.heldout.per_pose)
            .zip(other.fit.per_pose.iter().chain(&other.heldout.per_pose))
        {
            assert_bits_eq(x, y);
        }
        assert_eq!(one.fit.rms.to_bits(), other.fit.rms.to_bits());
        assert_eq!(one, other);
    }
    assert!(one.fit.rms > 0.0);
}

// ---------------------------------------------------------------------------------------------
// Poses, summaries, references
// ---------------------------------------------------------------------------------------------

/// The metric is pose-aware: the same geometry with rigid instead of blended weights is exact in
/// the bind pose but not when bent.
#[test]
fn error_depends_on_the_pose_and_the_weights() {
    let original = bending_strip();
    let mut rigid = original.clone();
    for (inf, p) in rigid.influences.iter_mut().zip(&original.positions) {
        *inf = Influences::rigid(u32::from(p.x > 0.0));
    }
    let poses = PoseSet {
        fit: vec![Pose::bind(2)],
        heldout: vec![bend(0.8)],
    };
    let report = evaluate(&original, &rigid, &poses, &small_options());
    assert_eq!(report.fit.rms, 0.0);
    assert!(report.heldout.rms > 1e-3, "{:?}", report.heldout);
    assert!(report.heldout.max >= report.heldout.rms);
}

/// The report composed by hand from its documented parts: each pose of the fit list, then of
/// the held-out list, poses the original with its weights and the other mesh with ITS OWN
/// weights ([`Pose::skin_mesh`]), measures [`two_sided`] relative to the posed original's
/// diagonal, and summarises fit and held-out separately. Catches a swapped or shifted pose
/// split, and a simplified mesh posed with the original's weights.
#[test]
fn reference_is_the_per_pose_two_sided_distance() {
    let original = bending_strip();
    let poses = PoseSet {
        fit: vec![bend(0.3), bend(0.9)],
        heldout: vec![bend(-0.6)],
    };
    let options = small_options();
    let reference = Reference::new(&original, &poses, &options);
    let triangles = original.vertex_triangles();
    let by_hand = |other: &SkinnedMesh, list: &[Pose]| {
        Summary::from_poses(
            list.iter()
                .map(|pose| {
                    let a = Surface::new(&pose.skin_mesh(&original), &triangles, &options);
                    let b =
                        Surface::new(&pose.skin_mesh(other), &other.vertex_triangles(), &options);
                    two_sided(&a, &b, a.diagonal())
                })
                .collect(),
        )
    };
    for angle in [0.0, 0.2, -0.5] {
        let mut other = original.clone();
        for p in &mut other.positions {
            p.z += angle * p.x * p.x;
        }
        // Weights unlike the original's: rigid to the bone that moves.
        for w in &mut other.influences {
            *w = Influences::rigid(1);
        }
        let report = reference.evaluate(&other);
        assert_eq!(
            report.fit,
            by_hand(&other, &poses.fit),
            "angle {angle}: fit"
        );
        assert_eq!(
            report.heldout,
            by_hand(&other, &poses.heldout),
            "angle {angle}: held-out"
        );
        assert!(report.fit.rms > 0.0 && report.heldout.rms > 0.0);
        assert_ne!(report.fit, report.heldout);
        // The convenience function is the same computation.
        assert_eq!(report, evaluate(&original, &other, &poses, &options));
    }
}

/// Other triangles than the template's cannot reuse its tree: `reposed` builds one, and
/// answers as a fresh surface does.
#[test]
fn reposed_with_other_triangles_builds_anew() {
    let strip = bending_strip();
    let options = small_options();
    let triangles = strip.vertex_triangles();
    let posed = Pose::bind(2).skin_mesh(&strip);
    let bind = Surface::new(&posed, &triangles, &options);
    let fewer = &triangles[..triangles.len() / 2];
    let half = bind.reposed(&posed, fewer, &options);
    assert!(!half.refitted());
    let fresh = Surface::new(&posed, fewer, &options);
    let (q, u) = uv_sphere(6, 10, 0.3);
    let other = Surface::new(&q, &u, &options);
    assert_eq!(
        two_sided(&half, &other, 1.0),
        two_sided(&fresh, &other, 1.0)
    );
}

/// On a mesh large enough for a deep tree, bent far from the pose the tree was built in, the
/// refitted surface measures what a freshly built one does.
#[test]
fn reposed_surface_measures_like_a_fresh_one() {
    let strip = bending_strip();
    let options = small_options();
    let triangles = strip.vertex_triangles();
    let bind = Surface::new(&Pose::bind(2).skin_mesh(&strip), &triangles, &options);
    let (q, u) = uv_sphere(6, 10, 0.3);
    for angle in [0.4, 1.2, 2.5] {
        let posed = bend(angle).skin_mesh(&strip);
        let reposed = bind.reposed(&posed, &triangles, &options);
        assert!(reposed.refitted());
        let fresh = Surface::new(&posed, &triangles, &options);
        let other = Surface::new(&q, &u, &options);
        let (a, b) = (
            two_sided(&reposed, &other, 1.0),
            two_sided(&fresh, &other, 1.0),
        );
        assert!(
            (a.rms - b.rms).abs() <= 1e-12 * b.rms,
            "{angle}: {a:?} vs {b:?}"
        );
        assert!(
            (a.max - b.max).abs() <= 1e-12 * b.max,
            "{angle}: {a:?} vs {b:?}"
        );
        assert!(b.rms > 0.0);
    }
}

/// Distances are relative to the posed original's diagonal: scaling both meshes changes nothing
/// (up to rounding).
#[test]
fn report_is_scale_invariant() {
    let (p, t) = uv_sphere(16, 32, 1.0);
    let (q, u) = uv_sphere(6, 10, 1.0);
    let poses = PoseSet {
        fit: vec![Pose::bind(1)],
        heldout: vec![],
    };
    let base = evaluate(
        &rigid_mesh(p.clone(), t.clone()),
        &rigid_mesh(q.clone(), u.clone()),
        &poses,
        &small_options(),
    );
    let scaled = evaluate(
        &rigid_mesh(p.iter().map(|&x| x * 250.0).collect(), t),
        &rigid_mesh(q.iter().map(|&x| x * 250.0).collect(), u),
        &poses,
        &small_options(),
    );
    assert!((base.fit.rms - scaled.fit.rms).abs() < 1e-9 * base.fit.rms);
    assert!((base.fit.max - scaled.fit.max).abs() < 1e-9 * base.fit.max);
}

#[test]
fn summary_over_poses() {
    let s = Summary::from_poses(vec![
        DistanceStats { rms: 0.1, max: 0.5 },
        DistanceStats { rms: 0.3, max: 0.4 },
    ]);
    assert!((s.rms - 0.2).abs() < 1e-15);
    assert_eq!(s.max, 0.5);
    assert_eq!(s.worst_rms, 0.3);
    assert_eq!(s.per_pose.len(), 2);
    assert_eq!(Summary::from_poses(vec![]), Summary::default());
    assert!(Summary::default().per_pose.is_empty());
}

// ---------------------------------------------------------------------------------------------
// Degenerate input
// ---------------------------------------------------------------------------------------------

/// A surface without triangles is infinitely far from everything; two of them are at zero.
#[test]
fn empty_surfaces() {
    let (p, t) = grid(2, 1.0);
    let full = Surface::new(&p, &t, &small_options());
    let empty = Surface::new(&p, &[], &small_options());
    assert!(empty.samples().is_empty());
    assert_eq!(empty.diagonal(), 0.0);
    assert_eq!(empty.distance(DVec3::ZERO), f64::INFINITY);
    let d = two_sided(&full, &empty, full.diagonal());
    assert_eq!(d.rms, f64::INFINITY);
    assert_eq!(d.max, f64::INFINITY);
    assert_eq!(two_sided(&empty, &empty, 0.0), DistanceStats::default());
    let none = Surface::new(&[], &[], &small_options());
    assert_eq!(two_sided(&none, &empty, 1.0), DistanceStats::default());

    // A simplified mesh that lost every triangle.
    let mesh = rigid_mesh(p.clone(), t);
    let gone = rigid_mesh(p, vec![]);
    let poses = PoseSet {
        fit: vec![Pose::bind(1)],
        heldout: vec![],
    };
    let r = evaluate(&mesh, &gone, &poses, &small_options());
    assert_eq!(r.fit.rms, f64::INFINITY);
    assert_eq!(r.heldout, Summary::default());
}

/// Zero-area triangles get no area samples but do not break anything; a mesh of nothing but
/// degenerate triangles is measured through its vertices and edges.
#[test]
fn degenerate_triangles() {
    let positions = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(5.0, 5.0, 5.0), // unused
    ];
    let triangles = vec![[0, 1, 2], [1, 1, 1], [0, 0, 2]];
    let s = Surface::new(&positions, &triangles, &small_options());
    assert!(s.is_valid());
    assert_eq!(s.samples().len(), 3, "vertices only, not the unused one");
    assert_eq!(s.diagonal(), 2.0);
    assert!((s.distance(DVec3::new(1.5, 1.0, 0.0)) - 1.0).abs() < 1e-12);
    assert!((s.distance(DVec3::new(3.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
    let t = two_sided(&s, &s, 2.0);
    assert_eq!(t, DistanceStats::default());
}

/// Non-finite coordinates and broken indices give NaN, and NaN survives summarising.
#[test]
fn invalid_input_gives_nan_and_does_not_panic() {
    let (p, t) = grid(2, 1.0);
    let good = Surface::new(&p, &t, &small_options());
    let mut bad_p = p.clone();
    bad_p[4] = DVec3::new(f64::NAN, 0.0, 0.0);
    let bad = Surface::new(&bad_p, &t, &small_options());
    assert!(!bad.is_valid());
    assert!(bad.distance(DVec3::ZERO).is_nan());
    assert!(good.distance(DVec3::splat(f64::NAN)).is_nan());
    let d = two_sided(&good, &bad, 1.0);
    assert!(d.rms.is_nan() && d.max.is_nan());

    let broken = Surface::new(&p, &[[0, 1, 99]], &small_options());
    assert!(!broken.is_valid());
    assert!(two_sided(&broken, &good, 1.0).max.is_nan());

    // NaN in one pose is not hidden by a good pose.
    let s = Summary::from_poses(vec![d, DistanceStats { rms: 0.1, max: 0.2 }]);
    assert!(s.rms.is_nan() && s.max.is_nan() && s.worst_rms.is_nan());
    let s = Summary::from_poses(vec![DistanceStats { rms: 0.1, max: 0.2 }, d]);
    assert!(s.max.is_nan() && s.worst_rms.is_nan());

    // A pose without the bones the weights name, a non-finite pose, a broken wedge index.
    let mesh = bending_strip();
    let poses = PoseSet {
        fit: vec![Pose::bind(1)],
        heldout: vec![Pose {
            skin: vec![DAffine3::from_translation(DVec3::splat(f64::NAN)); 2],
        }],
    };
    let r = evaluate(&mesh, &mesh, &poses, &small_options());
    assert!(r.fit.rms.is_nan());
    assert!(r.heldout.max.is_nan());
    let mut torn = mesh.clone();
    torn.triangles[0][1] = 10_000;
    let r = evaluate(
        &mesh,
        &torn,
        &PoseSet {
            fit: vec![Pose::bind(2)],
            heldout: vec![],
        },
        &small_options(),
    );
    assert!(r.fit.rms.is_nan());
}

// ---------------------------------------------------------------------------------------------
// Timing (run with `cargo test --release -p skinlod --test metric -- --ignored --nocapture`)
// ---------------------------------------------------------------------------------------------

/// Times `Surface::new` and `two_sided` on a 200k-triangle mesh with the default 20k samples,
/// and a `Reference` over 12 poses.
#[test]
#[ignore]
fn timing_200k_triangles() {
    use std::time::Instant;
    let (p, t) = uv_sphere(250, 400, 1.0);
    // Bumps so that the surfaces are not trivially close.
    let p: Vec<DVec3> = p
        .iter()
        .map(|&x| x * (1.0 + 0.02 * (7.0 * x.x).sin() * (5.0 * x.y).cos()))
        .collect();
    let (q, u) = uv_sphere(80, 125, 1.0);
    let options = MetricOptions::default();
    println!(
        "threads {}, big {} triangles / {} vertices, small {} triangles",
        rayon::current_num_threads(),
        t.len(),
        p.len(),
        u.len()
    );

    let start = Instant::now();
    let big = Surface::new(&p, &t, &options);
    let build_big = start.elapsed();
    let start = Instant::now();
    let small = Surface::new(&q, &u, &options);
    let build_small = start.elapsed();
    let start = Instant::now();
    let d = two_sided(&big, &small, big.diagonal());
    let query = start.elapsed();
    println!(
        "Surface::new 200k: {build_big:?}; Surface::new 20k: {build_small:?}; \
         two_sided 200k vs 20k: {query:?} ({} + {} samples); {d:?}",
        big.samples().len(),
        small.samples().len()
    );
    let big2 = Surface::new(
        &p,
        &t,
        &MetricOptions {
            seed: 1,
            ..options.clone()
        },
    );
    let start = Instant::now();
    let d = two_sided(&big, &big2, big.diagonal());
    println!("two_sided 200k vs 200k: {:?}; {d:?}", start.elapsed());

    let original = rigid_mesh(p, t);
    let simplified = rigid_mesh(q, u);
    let poses: Vec<Pose> = (0..12)
        .map(|i| Pose {
            skin: vec![DAffine3::from_quat(DQuat::from_rotation_z(0.3 * i as f64))],
        })
        .collect();
    let poses = PoseSet {
        fit: poses[..8].to_vec(),
        heldout: poses[8..].to_vec(),
    };
    let start = Instant::now();
    let reference = Reference::new(&original, &poses, &options);
    let build = start.elapsed();
    let start = Instant::now();
    let r = reference.evaluate(&simplified);
    println!(
        "Reference::new 12 poses: {build:?}; evaluate 20k mesh at 12 poses: {:?}; fit rms {}",
        start.elapsed(),
        r.fit.rms
    );
}
