//! Tests of the simplification engine against independent references.

use glam::{DAffine3, DQuat, DVec3};
use proptest::prelude::*;
use skinlod::metric::{MetricOptions, Reference};
use skinlod::models::{self, SplitMix64};
use skinlod::topology::manifold_report;
use skinlod::weights::{qp_objective, solve_dense, solve_simplex_qp, QpWorkspace};
use skinlod::{
    simplify, Influences, Method, Pose, PoseSet, Simplifier, SimplifyOptions, SkinnedMesh, Target,
};

/// Brute force for the simplex QP: every support set, its equality-constrained KKT point,
/// the best feasible one.
fn brute_force_qp(g: &[f64], c: &[f64], n: usize) -> f64 {
    let mut best = f64::INFINITY;
    for mask in 1u32..(1 << n) {
        let free: Vec<usize> = (0..n).filter(|i| mask & (1 << i) != 0).collect();
        let m = free.len();
        let k = m + 1;
        let mut a = vec![0.0; k * k];
        let mut b = vec![0.0; k];
        for (r, &i) in free.iter().enumerate() {
            for (s, &j) in free.iter().enumerate() {
                a[r * k + s] = g[i * n + j];
            }
            a[r * k + m] = 1.0;
            a[m * k + r] = 1.0;
            b[r] = -c[i];
        }
        b[m] = 1.0;
        if !solve_dense(&mut a, &mut b, k) {
            continue;
        }
        if b[..m].iter().any(|&x| x < -1e-12) {
            continue;
        }
        let mut x = vec![0.0; n];
        for (r, &i) in free.iter().enumerate() {
            x[i] = b[r].max(0.0);
        }
        best = best.min(qp_objective(g, c, &x));
    }
    best
}

fn random_psd(n: usize, rank: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = SplitMix64(seed);
    let a: Vec<f64> = (0..rank * n).map(|_| rng.range(-1.0, 1.0)).collect();
    let mut g = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            g[i * n + j] = (0..rank).map(|r| a[r * n + i] * a[r * n + j]).sum();
        }
    }
    let c: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    (g, c)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn weights_qp_matches_brute_force(n in 1usize..=8, rank_gap in 0usize..3, seed in any::<u64>()) {
        let rank = n.saturating_sub(rank_gap).max(1);
        let (g, c) = random_psd(n, rank, seed);
        let mut x = vec![0.0; n];
        let mut ws = QpWorkspace::default();
        let r = solve_simplex_qp(&g, &c, None, &mut x, &mut ws);
        prop_assert!(x.iter().all(|&v| v >= 0.0));
        prop_assert!((x.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let brute = brute_force_qp(&g, &c, n);
        let scale = 1.0 + brute.abs();
        // Never worse than the best support set, and never better (it is feasible).
        prop_assert!(r.objective <= brute + 1e-9 * scale, "active set {} > brute {}", r.objective, brute);
        prop_assert!(r.objective >= brute - 1e-9 * scale, "active set {} < brute {}", r.objective, brute);
    }

    #[test]
    fn restricted_qp_respects_its_support(n in 2usize..=8, seed in any::<u64>()) {
        let (g, c) = random_psd(n, n, seed);
        let allowed: Vec<bool> = (0..n).map(|i| (seed >> i) & 1 == 1 || i == 0).collect();
        let mut x = vec![0.0; n];
        let mut ws = QpWorkspace::default();
        solve_simplex_qp(&g, &c, Some(&allowed), &mut x, &mut ws);
        for i in 0..n {
            prop_assert!(allowed[i] || x[i] == 0.0);
        }
        // Equal to the brute force over the allowed variables only.
        let idx: Vec<usize> = (0..n).filter(|&i| allowed[i]).collect();
        let m = idx.len();
        let gs: Vec<f64> = idx.iter().flat_map(|&i| idx.iter().map(move |&j| (i, j))).map(|(i, j)| g[i * n + j]).collect();
        let cs: Vec<f64> = idx.iter().map(|&i| c[i]).collect();
        let brute = brute_force_qp(&gs, &cs, m);
        let obj = qp_objective(&g, &c, &x);
        prop_assert!((obj - brute).abs() <= 1e-9 * (1.0 + brute.abs()));
    }
}

/// A UV sphere with radial noise (irregular, so no two collapses tie) and one bone.
fn noisy_sphere(rings: u32, segments: u32, bones: usize, seed: u64) -> SkinnedMesh {
    let mut rng = SplitMix64(seed);
    let mut positions = vec![DVec3::new(0.0, 1.0, 0.0)];
    for r in 1..rings {
        let th = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let ph = std::f64::consts::TAU * s as f64 / segments as f64;
            let rad = 1.0 + rng.range(-0.05, 0.05);
            positions.push(rad * DVec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()));
        }
    }
    positions.push(DVec3::new(0.0, -1.0, 0.0));
    let last = positions.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut tris = Vec::new();
    for s in 0..segments {
        tris.push([0, ring(1, s + 1), ring(1, s)]);
        tris.push([last, ring(rings - 1, s), ring(rings - 1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            tris.push([ring(r, s), ring(r, s + 1), ring(r + 1, s + 1)]);
            tris.push([ring(r, s), ring(r + 1, s + 1), ring(r + 1, s)]);
        }
    }
    // Bones split the sphere by height, blended smoothly in between.
    let influences = positions
        .iter()
        .map(|p| {
            if bones == 1 {
                return Influences::rigid(0);
            }
            let t = ((p.y + 1.0) / 2.0 * (bones - 1) as f64).clamp(0.0, (bones - 1) as f64);
            let k = (t.floor() as usize).min(bones - 2);
            let f = t - k as f64;
            Influences::from_pairs([(k as u32, 1.0 - f), (k as u32 + 1, f)])
        })
        .collect();
    SkinnedMesh::from_vertices(positions, influences, bones, tris)
}

fn rigid_pose(seed: u64) -> Pose {
    let mut rng = SplitMix64(seed);
    let q = DQuat::from_euler(
        glam::EulerRot::XYZ,
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
    );
    let t = DVec3::new(
        rng.range(-2.0, 2.0),
        rng.range(-2.0, 2.0),
        rng.range(-2.0, 2.0),
    );
    Pose {
        skin: vec![DAffine3::from_rotation_translation(q, t)],
    }
}

/// The collapses alone: these tests compare the error models, which the articulated
/// method's final refit of the positions (tested in `refit.rs`) would blur.
fn opts(method: Method) -> SimplifyOptions {
    SimplifyOptions {
        method,
        refit: skinlod::refit::RefitOptions::OFF,
        ..SimplifyOptions::default()
    }
}

#[test]
fn single_bone_mesh_reduces_to_static_qem() {
    let mesh = noisy_sphere(24, 48, 1, 7);
    let poses: Vec<Pose> = (0..3).map(rigid_pose).collect();
    let target = Target::Triangles(300);
    let s = simplify(&mesh, &poses, target, &opts(Method::Static)).unwrap();
    for method in [Method::Mohr, Method::Articulated] {
        // With the shortcut, identical by construction; without it, by the mathematics.
        let a = simplify(&mesh, &poses, target, &opts(method)).unwrap();
        assert_eq!(a, s);
        let o = SimplifyOptions {
            reduce_rigid: false,
            ..opts(method)
        };
        let a = simplify(&mesh, &poses, target, &o).unwrap();
        assert_eq!(a.triangle_count(), s.triangle_count());
        // Same collapses in the same order: the same triangles, and positions equal up to the
        // rounding of summing rigidly transformed quadrics.
        assert_eq!(a.vertex_triangles(), s.vertex_triangles(), "{method:?}");
        for (p, q) in a.positions.iter().zip(&s.positions) {
            assert!((*p - *q).length() < 1e-9, "{method:?}: {p} vs {q}");
        }
    }
}

#[test]
fn bind_pose_only_gives_static_error() {
    let mesh = noisy_sphere(20, 40, 4, 11);
    let bind = vec![Pose::bind(4); 4];
    let eval = PoseSet {
        fit: vec![Pose::bind(4)],
        heldout: vec![],
    };
    let reference = Reference::new(&mesh, &eval, &MetricOptions::default());
    let target = Target::Triangles(250);
    let e_static =
        reference.evaluate(&simplify(&mesh, &bind, target, &opts(Method::Static)).unwrap());
    for method in [Method::Mohr, Method::Articulated] {
        let e = reference.evaluate(&simplify(&mesh, &bind, target, &opts(method)).unwrap());
        let rel = (e.fit.rms - e_static.fit.rms).abs() / e_static.fit.rms;
        assert!(
            rel < 1e-6,
            "{method:?}: {} vs static {}",
            e.fit.rms,
            e_static.fit.rms
        );
    }
}

/// The queue's cost is exactly the pose-summed, area-weighted squared distance of the merged
/// vertex, posed with its new weights, to the planes of the original triangles around both
/// endpoints in every pose (each shared triangle counted once per endpoint).
#[test]
fn queue_cost_is_the_modelled_plane_distance() {
    let model = models::creature(0.08, 0);
    let mesh = &model.mesh;
    let poses = &model.poses.fit;
    let options = SimplifyOptions {
        regularize_vertices: 0.0,
        max_influences: 0,
        include_bind_pose: false,
        ..SimplifyOptions::default()
    };
    assert_eq!(
        manifold_report(&mesh.vertex_triangles()).border_edges,
        0,
        "closed mesh: no border planes"
    );
    let mut simplifier = Simplifier::new(mesh, poses, &options).unwrap();
    let tris = mesh.vertex_triangles();
    let posed: Vec<Vec<DVec3>> = poses.iter().map(|p| p.skin_mesh(mesh)).collect();
    let mut checked = 0;
    // Edges in joint regions, where several bones blend and the weights are optimised.
    for t in tris.iter().step_by(37) {
        let (x, y) = (t[0], t[1]);
        let Some((a, b, cand)) = simplifier.candidate(x, y) else {
            continue;
        };
        let mut expected = 0.0;
        // Evaluating a quadric cancels terms of size area * |p|^2; rounding is relative to that.
        let mut scale = 0.0;
        for (j, pose) in poses.iter().enumerate() {
            let p = pose.skin_point(cand.position, &cand.weights);
            for f in &tris {
                let k = f.contains(&a) as u32 + f.contains(&b) as u32;
                if k == 0 {
                    continue;
                }
                let [p0, p1, p2] = f.map(|v| posed[j][v as usize]);
                let cross = (p1 - p0).cross(p2 - p0);
                let area = 0.5 * cross.length();
                let n = cross.normalize();
                let d = n.dot(p - p0);
                expected += k as f64 * area * d * d;
                scale += k as f64 * area * (1.0 + p.length_squared() + p0.length_squared());
            }
        }
        assert!(
            (cand.cost - expected).abs() <= 1e-9 * expected + 1e-13 * scale,
            "edge ({a},{b}): queue cost {} vs direct {}",
            cand.cost,
            expected
        );
        checked += 1;
    }
    assert!(checked > 20);
}

#[test]
fn no_collapse_flips_a_triangle_in_any_fit_pose() {
    let model = models::column(0.25, 0);
    let mesh = &model.mesh;
    let out = simplify(
        mesh,
        &model.poses.fit,
        Target::Triangles(600),
        &opts(Method::Articulated),
    )
    .unwrap();
    let tris = mesh.vertex_triangles();
    for pose in &model.poses.fit {
        let orig = pose.skin_mesh(mesh);
        let simp = pose.skin_mesh(&out);
        for t in out.vertex_triangles() {
            let [p0, p1, p2] = t.map(|v| simp[v as usize]);
            let n = (p1 - p0).cross(p2 - p0);
            assert!(n.length() > 0.0, "degenerate output triangle");
            let c = (p0 + p1 + p2) / 3.0;
            // The nearest original triangle (by centroid) must face the same way.
            let nearest = tris
                .iter()
                .min_by(|a, b| {
                    let ca =
                        (orig[a[0] as usize] + orig[a[1] as usize] + orig[a[2] as usize]) / 3.0;
                    let cb =
                        (orig[b[0] as usize] + orig[b[1] as usize] + orig[b[2] as usize]) / 3.0;
                    (ca - c)
                        .length_squared()
                        .total_cmp(&(cb - c).length_squared())
                })
                .unwrap();
            let [q0, q1, q2] = nearest.map(|v| orig[v as usize]);
            let m = (q1 - q0).cross(q2 - q0);
            assert!(
                n.dot(m) > 0.0,
                "output triangle {t:?} is flipped in a fit pose"
            );
        }
    }
}

#[test]
fn manifold_input_stays_manifold() {
    for model in [models::column(0.25, 0), models::creature(0.15, 0)] {
        assert!(manifold_report(&model.mesh.vertex_triangles()).is_manifold());
        for method in Method::ALL {
            let n = model.mesh.triangle_count() / 10;
            let out = simplify(
                &model.mesh,
                &model.poses.fit,
                Target::Triangles(n),
                &opts(method),
            )
            .unwrap();
            let r = manifold_report(&out.vertex_triangles());
            assert!(r.is_manifold(), "{} {method:?}: {r:?}", model.name);
            assert!(out.triangle_count() <= n);
        }
    }
}

/// A noisy sphere skinned to `bones` bones stacked along y with wide, overlapping weights
/// (up to 5 influences per vertex), and random poses bending every bone.
fn many_influence_blob(bones: usize, poses: usize) -> (SkinnedMesh, Vec<Pose>) {
    let mut mesh = noisy_sphere(24, 48, bones, 3);
    for (p, inf) in mesh.positions.iter().zip(&mut mesh.influences) {
        let pairs = (0..bones).map(|k| {
            let c = -1.0 + 2.0 * (k as f64 + 0.5) / bones as f64;
            (k as u32, (-((p.y - c) / 0.45).powi(2)).exp())
        });
        let w = Influences::from_pairs(pairs.filter(|x| x.1 > 0.03));
        *inf = w.normalized().unwrap();
    }
    let mut rng = SplitMix64(99);
    let poses = (0..poses)
        .map(|_| {
            let skin = (0..bones)
                .map(|k| {
                    let c = DVec3::new(0.0, -1.0 + 2.0 * k as f64 / bones as f64, 0.0);
                    let q = DQuat::from_euler(
                        glam::EulerRot::XYZ,
                        rng.range(-0.5, 0.5),
                        0.0,
                        rng.range(-0.5, 0.5),
                    );
                    DAffine3::from_translation(c)
                        * DAffine3::from_quat(q)
                        * DAffine3::from_translation(-c)
                })
                .collect();
            Pose { skin }
        })
        .collect();
    (mesh, poses)
}

#[test]
fn influence_limit_holds_and_weights_are_on_the_simplex() {
    let (mesh, poses) = many_influence_blob(8, 4);
    assert!(mesh.max_influences() >= 4, "{}", mesh.max_influences());
    for limit in [1usize, 2, 4] {
        for method in Method::ALL {
            let o = SimplifyOptions {
                method,
                max_influences: limit,
                ..SimplifyOptions::default()
            };
            let out = simplify(&mesh, &poses, Target::Ratio(0.1), &o).unwrap();
            for inf in &out.influences {
                assert!(inf.len() <= limit && !inf.is_empty());
                assert!(inf.0.iter().all(|p| p.1 > 0.0));
                assert!((inf.sum() - 1.0).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn the_limit_costs_accuracy_only_where_it_binds() {
    // With no limit the optimiser may use the union of both endpoints' bones; a tight limit
    // must then cost some accuracy on the fit poses, a loose one none.
    let (mesh, poses) = many_influence_blob(8, 4);
    let set = PoseSet {
        fit: poses.clone(),
        heldout: vec![],
    };
    let reference = Reference::new(&mesh, &set, &MetricOptions::default());
    let run = |limit: usize| {
        let o = SimplifyOptions {
            max_influences: limit,
            ..SimplifyOptions::default()
        };
        let out = simplify(&mesh, &poses, Target::Ratio(0.1), &o).unwrap();
        out.validate().unwrap();
        (out.max_influences(), reference.evaluate(&out).fit.rms)
    };
    let (n_free, e_free) = run(0);
    let (n1, e1) = run(1);
    assert!(n_free > 1 && n1 == 1);
    assert!(
        e1 > e_free,
        "a single influence ({e1}) should cost accuracy over {n_free} ({e_free})"
    );
}

#[test]
fn thread_count_does_not_change_the_output() {
    let model = models::creature(0.15, 0);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                Method::ALL.map(|m| {
                    simplify(&model.mesh, &model.poses.fit, Target::Ratio(0.1), &opts(m)).unwrap()
                })
            })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn lod_chain_equals_separate_runs() {
    let model = models::column(0.25, 0);
    let chain = skinlod::simplify_chain(
        &model.mesh,
        &model.poses.fit,
        &[Target::Ratio(0.5), Target::Ratio(0.1)],
        &opts(Method::Articulated),
    )
    .unwrap();
    let direct = simplify(
        &model.mesh,
        &model.poses.fit,
        Target::Ratio(0.1),
        &opts(Method::Articulated),
    )
    .unwrap();
    assert_eq!(chain[1], direct);
    assert!(chain[0].triangle_count() > chain[1].triangle_count());
}

/// The open unit quad of two triangles, one rigid bone.
fn unit_quad() -> SkinnedMesh {
    SkinnedMesh::from_vertices(
        vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ],
        vec![Influences::rigid(0); 4],
        1,
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

/// Whatever the target, a mesh keeps some triangles: asked for none, a closed sphere and an
/// open quad both stop at their last valid collapse instead of vanishing.
#[test]
fn a_mesh_never_vanishes() {
    // A closed surface stops at the tetrahedron: below it every collapse breaks the link
    // condition (this half tests the link condition, not the vanishing rule).
    let sphere = noisy_sphere(6, 8, 1, 3);
    for method in [Method::Static, Method::Mohr, Method::Articulated] {
        let out = simplify(&sphere, &[], Target::Triangles(0), &opts(method)).unwrap();
        assert_eq!(out.triangle_count(), 4, "{method:?}");
    }
    // An open quad can legally lose both triangles (a lone triangle passes the link condition
    // and has no surviving neighbour to flip): only the vanishing rule keeps the last one.
    let quad = unit_quad();
    for method in [Method::Static, Method::Mohr, Method::Articulated] {
        let out = simplify(&quad, &[], Target::Ratio(0.0), &opts(method)).unwrap();
        assert_eq!(out.triangle_count(), 1, "{method:?}");
    }
}

#[test]
fn error_bound_stops_early() {
    let model = models::column(0.25, 0);
    let o = SimplifyOptions {
        max_error: Some(1e-4),
        ..SimplifyOptions::default()
    };
    let bounded = simplify(&model.mesh, &model.poses.fit, Target::Triangles(0), &o).unwrap();
    let unbounded = simplify(
        &model.mesh,
        &model.poses.fit,
        Target::Triangles(100),
        &opts(Method::Articulated),
    )
    .unwrap();
    assert!(bounded.triangle_count() > unbounded.triangle_count());
    assert!(bounded.triangle_count() < model.mesh.triangle_count());
}

#[test]
fn bad_input_is_reported_not_panicked() {
    let mut mesh = noisy_sphere(6, 8, 2, 1);
    mesh.positions[3].x = f64::NAN;
    let e = simplify(&mesh, &[], Target::Ratio(0.5), &opts(Method::Static)).unwrap_err();
    assert!(e.to_string().contains("vertex 3"), "{e}");
    let mut mesh = noisy_sphere(6, 8, 2, 1);
    mesh.influences[5] = Influences(vec![(0, 0.3), (1, 0.3)]);
    let e = simplify(&mesh, &[], Target::Ratio(0.5), &opts(Method::Static)).unwrap_err();
    assert!(e.to_string().contains("summing to"), "{e}");
    let mesh = noisy_sphere(6, 8, 2, 1);
    let e = simplify(
        &mesh,
        &[Pose::bind(3)],
        Target::Ratio(0.5),
        &opts(Method::Mohr),
    )
    .unwrap_err();
    assert!(e.to_string().contains("bones"), "{e}");
    let e = simplify(&mesh, &[], Target::Ratio(1.5), &opts(Method::Mohr)).unwrap_err();
    assert!(e.to_string().contains("ratio"), "{e}");
}

/// Two rank-one problems where the active-set method stopped at its starting point, 0.48 and
/// 0.56 above the optimum (the first found in CI by the articulated-candidate proptest of
/// solve.rs, the second by a 200,000-case sweep): G's entries were small enough that the
/// ridge fell below the elimination's singularity threshold.
#[test]
fn weights_qp_rank_one_regressions() {
    for seed in [6331307809370235754, 865755830561476426] {
        let (g, c) = random_psd(3, 1, seed);
        let mut x = vec![0.0; 3];
        let r = solve_simplex_qp(&g, &c, None, &mut x, &mut QpWorkspace::default());
        let brute = brute_force_qp(&g, &c, 3);
        assert!(
            (r.objective - brute).abs() <= 1e-9 * (1.0 + brute.abs()),
            "seed {seed}: {} vs {brute}",
            r.objective
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The QP's answer does not depend on the size of G: rank-deficient G scaled down by up
    /// to 10^8 (few poses, a small mesh) still gives the brute-force optimum.
    #[test]
    fn weights_qp_is_scale_free(n in 2usize..=6, rank_gap in 1usize..3, exponent in 0i32..=8, seed in any::<u64>()) {
        let rank = n.saturating_sub(rank_gap).max(1);
        let (mut g, c) = random_psd(n, rank, seed);
        let scale = 10f64.powi(-exponent);
        g.iter_mut().for_each(|v| *v *= scale);
        let c: Vec<f64> = c.iter().map(|v| v * scale).collect();
        let mut x = vec![0.0; n];
        let r = solve_simplex_qp(&g, &c, None, &mut x, &mut QpWorkspace::default());
        let brute = brute_force_qp(&g, &c, n);
        prop_assert!((r.objective - brute).abs() <= 1e-9 * (scale + brute.abs()), "{} vs brute {}", r.objective, brute);
    }
}

/// `mesh` cut in two by the plane `x = cut`, each half a compact mesh of one group (0).
fn halves(mesh: &SkinnedMesh, cut: f64) -> [SkinnedMesh; 2] {
    let mut tagged = mesh.clone();
    tagged.triangle_group = (0..mesh.triangle_count())
        .map(|t| {
            let c: DVec3 = mesh
                .triangle_vertices(t)
                .iter()
                .map(|&v| mesh.positions[v as usize])
                .sum();
            u32::from(c.x / 3.0 >= cut)
        })
        .collect();
    [0, 1].map(|g| {
        let mut half = tagged.group(g);
        half.triangle_group.fill(0);
        half
    })
}

/// Edges of the meshes together, keyed by their rest end points' bits, that fewer or more
/// than two triangles use: none where the pieces make up a closed surface without cracks.
fn open_edges(meshes: &[SkinnedMesh]) -> usize {
    let mut count: std::collections::HashMap<[[u64; 3]; 2], usize> = Default::default();
    for m in meshes {
        for t in 0..m.triangle_count() {
            let v = m.triangle_vertices(t);
            for k in 0..3 {
                let p = |i: u32| {
                    let x = m.positions[i as usize];
                    [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()]
                };
                let (a, b) = (p(v[k]), p(v[(k + 1) % 3]));
                *count.entry([a.min(b), a.max(b)]).or_default() += 1;
            }
        }
    }
    count.values().filter(|&&n| n != 2).count()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// Joining welds the cut back (the original vertex count) and splitting the joined mesh
    /// gives back exactly the pieces.
    #[test]
    fn joined_pieces_split_back_to_themselves(seed in 0u64..1000, cut in -0.6f64..0.6) {
        let mesh = noisy_sphere(10, 20, 3, seed);
        let pieces = halves(&mesh, cut);
        let joined = skinlod::join::JoinedMesh::new(&[&pieces[0], &pieces[1]]).unwrap();
        prop_assert_eq!(joined.mesh.vertex_count(), mesh.vertex_count());
        prop_assert_eq!(joined.mesh.triangle_count(), mesh.triangle_count());
        prop_assert_eq!(&joined.groups, &vec![0..1, 1..2]);
        prop_assert_eq!(joined.split(&joined.mesh), pieces.to_vec());
        let contacts = skinlod::join::contacts(&[&pieces[0], &pieces[1]]);
        prop_assert_eq!(contacts.meeting, vec![(0, 1)]);
        prop_assert!(contacts.overlapping.is_empty());
    }
}

/// Pieces of one surface simplified together still meet along their cut in the LOD, for
/// every method; simplified one by one they do not (which shows the check can fail).
#[test]
fn joined_pieces_keep_their_shared_border() {
    let (mesh, poses) = many_influence_blob(4, 6);
    let pieces = halves(&mesh, 0.1);
    assert_eq!(
        open_edges(&pieces),
        0,
        "the pieces make up the closed sphere"
    );
    for method in [Method::Static, Method::Mohr, Method::Articulated] {
        let joined = skinlod::join::JoinedMesh::new(&[&pieces[0], &pieces[1]]).unwrap();
        let lod = simplify(&joined.mesh, &poses, Target::Ratio(0.1), &opts(method)).unwrap();
        let split = joined.split(&lod);
        assert_eq!(
            split.iter().map(|m| m.triangle_count()).sum::<usize>(),
            lod.triangle_count()
        );
        assert!(split.iter().all(|m| m.triangle_count() > 0), "{method:?}");
        assert_eq!(
            open_edges(&split),
            0,
            "{method:?}: the joined LOD has cracks"
        );
        let alone: Vec<SkinnedMesh> = pieces
            .iter()
            .map(|p| simplify(p, &poses, Target::Ratio(0.1), &opts(method)).unwrap())
            .collect();
        assert!(
            open_edges(&alone) > 10,
            "{method:?}: pieces simplified alone should crack"
        );
    }
}

/// Only meshes of one skeleton and layout are joined, and two coincident vertices of one mesh
/// stay two vertices (the mesh had them apart), while another mesh welds to the first.
#[test]
fn join_refuses_other_skeletons_and_keeps_a_mesh_own_splits() {
    let quad = |x: f64, bones: usize| {
        SkinnedMesh::from_vertices(
            vec![
                DVec3::new(x, 0.0, 0.0),
                DVec3::new(x + 1.0, 0.0, 0.0),
                DVec3::new(x + 1.0, 1.0, 0.0),
                DVec3::new(x, 1.0, 0.0),
            ],
            vec![Influences::rigid(0); 4],
            bones,
            vec![[0, 1, 2], [0, 2, 3]],
        )
    };
    let err = skinlod::join::JoinedMesh::new(&[&quad(0.0, 1), &quad(1.0, 2)]).unwrap_err();
    assert!(err.to_string().contains("one skeleton"), "{err}");
    // A mesh with vertex 4 a copy of vertex 1 (a crease it keeps), and a neighbour on x = 1.
    let mut split_mesh = quad(0.0, 1);
    split_mesh.positions.push(split_mesh.positions[1]);
    split_mesh.influences.push(Influences::rigid(0));
    split_mesh.wedge_vertex.push(4);
    split_mesh.triangles[1] = [4, 2, 3];
    let joined = skinlod::join::JoinedMesh::new(&[&split_mesh, &quad(1.0, 1)]).unwrap();
    // 5 of the first, 2 new of the second (its x = 1 vertices weld to vertices 1 and 2).
    assert_eq!(joined.mesh.vertex_count(), 7);
    assert_eq!(joined.mesh.triangle_vertices(2), [1, 5, 6]);
    assert_eq!(joined.mesh.triangle_vertices(3), [1, 6, 2]);
}

/// `pieces` joined, with every triangle of the first given wedges of its own (distinct
/// attributes), so that each of its vertices is a seam junction: with kept seams
/// ([`skinlod::Seams::Keep`]) only a vertex on the cut with a single triangle of the first
/// piece can still move, along the cut.
fn joined_with_a_frozen_first_piece(pieces: &[SkinnedMesh; 2]) -> skinlod::join::JoinedMesh {
    let freeze = |m: &SkinnedMesh| {
        let mut out = m.clone();
        out.wedge_vertex.clear();
        out.attributes = skinlod::Attributes {
            dim: 1,
            values: Vec::new(),
        };
        for (t, tri) in m.triangles.iter().enumerate() {
            let w = tri.map(|w| m.wedge_vertex[w as usize]);
            out.triangles[t] = [0, 1, 2].map(|k| {
                out.wedge_vertex.push(w[k]);
                out.attributes.values.push(t as f32);
                (out.wedge_vertex.len() - 1) as u32
            });
        }
        out
    };
    let with_attr = |m: &SkinnedMesh| {
        let mut out = m.clone();
        out.attributes = skinlod::Attributes {
            dim: 1,
            values: vec![0.0; m.wedge_vertex.len()],
        };
        out
    };
    skinlod::join::JoinedMesh::new(&[&freeze(&pieces[0]), &with_attr(&pieces[1])]).unwrap()
}

/// Parts share one budget, but a part that cannot be simplified does not push the others
/// below their own share, nor crush them against the border it holds: each stops where it is
/// no worse than simplified alone (with one budget for the whole mesh it is crushed), and a
/// single part is exactly the plain chain.
#[test]
fn a_held_up_part_neither_pushes_nor_crushes_the_others() {
    let (mesh, poses) = many_influence_blob(4, 6);
    let pieces = halves(&mesh, 0.3);
    let joined = joined_with_a_frozen_first_piece(&pieces);
    let (n0, n1) = (pieces[0].triangle_count(), pieces[1].triangle_count());
    let ratios = [0.5, 0.3, 0.1];
    let targets = ratios.map(Target::Ratio);
    let set = skinlod::PoseSet {
        fit: poses.clone(),
        heldout: vec![],
    };
    let error = |m: &SkinnedMesh| {
        skinlod::metric::evaluate(&pieces[1], m, &set, &Default::default())
            .fit
            .rms
    };
    for method in [Method::Static, Method::Articulated] {
        // Kept seams are what freeze the first piece (priced, its junctions could go).
        let o = SimplifyOptions {
            seams: skinlod::Seams::Keep,
            ..opts(method)
        };
        let chain = skinlod::simplify_parts_chain(
            &joined.mesh,
            &poses,
            &joined.groups,
            &targets,
            &o,
            &mut |_| {},
        )
        .unwrap();
        let whole = skinlod::simplify_chain(&joined.mesh, &poses, &targets, &o).unwrap();
        let alone = skinlod::simplify_chain(&pieces[1], &poses, &targets, &o).unwrap();
        for (k, r) in ratios.into_iter().enumerate() {
            let parts = joined.split(&chain[k]);
            // Its cut vertices with one triangle of its own can still slide along the cut.
            let frozen = parts[0].triangle_count();
            assert!(
                frozen * 100 >= n0 * 97,
                "{method:?}: the frozen piece at {frozen}"
            );
            let share = (r * n1 as f64).round() as usize;
            let got = parts[1].triangle_count();
            // Near its share, and never far above it: no worse than alone is not "kept".
            assert!(
                got * 10 >= share * 9 && got <= 2 * share,
                "{method:?} {r}: {got} for a share of {share}"
            );
            let (e, e_alone) = (error(&parts[1]), error(&alone[k]));
            assert!(
                e <= e_alone * 1.02,
                "{method:?} {r}: {got} triangles at {e}, alone {e_alone}"
            );
            // One budget for the whole mesh takes the frozen piece's excess from this one
            // (at 0.1 that is all it has: it ends where its pinned border stops it).
            let one_budget = joined.split(&whole[k])[1].triangle_count();
            if r >= 0.3 {
                assert!(
                    one_budget * 2 < share,
                    "{method:?} {r}: one budget gives {one_budget}"
                );
            }
        }
        // What the cost caps prevent: the free piece brought down to its share against the
        // frozen border (one shared budget of the same total) is crushed.
        let mut shared =
            skinlod::Simplifier::with_parts(&joined.mesh, &poses, &joined.groups, &o).unwrap();
        let share = (0.1 * n1 as f64).round() as usize;
        let crushed = joined.split(&shared.simplify_to(
            Target::Triangles(joined.split(&chain[2])[0].triangle_count() + share),
            &mut |_| {},
        ))[1]
            .clone();
        assert!(
            error(&crushed) > 2.0 * error(&alone[2]),
            "{method:?}: at its share against the frozen border, {} vs alone {}",
            error(&crushed),
            error(&alone[2])
        );
        // A part without triangles changes nothing (and is never simplified alone).
        let with_empty = skinlod::simplify_parts_chain(
            &joined.mesh,
            &poses,
            &[0..1, 1..2, 2..3],
            &targets,
            &o,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(with_empty, chain, "{method:?}");
        let one_part = skinlod::simplify_parts_chain(
            &mesh,
            &poses,
            &[std::ops::Range { start: 0, end: 1 }],
            &targets,
            &o,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(
            one_part,
            skinlod::simplify_chain(&mesh, &poses, &targets, &o).unwrap()
        );
    }
}

/// No part vanishes, whatever the target, and parts must be disjoint and cover every group.
#[test]
fn parts_never_vanish_and_must_cover_the_groups() {
    let (mesh, poses) = many_influence_blob(4, 3);
    let pieces = halves(&mesh, 0.8);
    let joined = skinlod::join::JoinedMesh::new(&[&pieces[0], &pieces[1]]).unwrap();
    let o = opts(Method::Articulated);
    let lod = skinlod::simplify_parts_chain(
        &joined.mesh,
        &poses,
        &joined.groups,
        &[Target::Triangles(0)],
        &o,
        &mut |_| {},
    )
    .unwrap();
    assert!(joined.split(&lod[0]).iter().all(|m| m.triangle_count() > 0));
    let only_first = std::ops::Range { start: 0, end: 1 };
    for bad in [vec![only_first], vec![0..2, 1..2]] {
        let err = skinlod::simplify_parts_chain(
            &joined.mesh,
            &poses,
            &bad,
            &[Target::Ratio(0.5)],
            &o,
            &mut |_| {},
        )
        .unwrap_err();
        assert!(err.to_string().contains("group"), "{bad:?}: {err}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// A triangle count spread over parts adds up to the count, each share within one of
    /// its proportional value.
    #[test]
    fn triangle_targets_are_spread_in_proportion(
        sizes in proptest::collection::vec(1usize..40, 1..5),
        n in 0usize..300,
    ) {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut groups = Vec::new();
        for (g, &size) in sizes.iter().enumerate() {
            for _ in 0..size {
                let base = positions.len() as u32;
                let x = base as f64;
                positions.extend([DVec3::new(x, 0.0, 0.0), DVec3::new(x + 1.0, 0.0, 0.0), DVec3::new(x, 1.0, 0.0)]);
                triangles.push([base, base + 1, base + 2]);
                groups.push(g as u32);
            }
        }
        let mut mesh = SkinnedMesh::from_vertices(
            positions.clone(),
            vec![Influences::rigid(0); positions.len()],
            1,
            triangles,
        );
        mesh.triangle_group = groups;
        let parts: Vec<std::ops::Range<u32>> = (0..sizes.len() as u32).map(|g| g..g + 1).collect();
        let s = Simplifier::with_parts(&mesh, &[], &parts, &opts(Method::Static)).unwrap();
        let goals = s.goals(Target::Triangles(n));
        let total: usize = sizes.iter().sum();
        prop_assert_eq!(goals.iter().sum::<usize>(), n);
        for (g, &size) in goals.iter().zip(&sizes) {
            let exact = n as f64 * size as f64 / total as f64;
            prop_assert!((*g as f64 - exact).abs() < 1.0, "{} vs {}", g, exact);
        }
        prop_assert_eq!(s.part_triangle_counts(), sizes);
    }
}

/// A surface and its double-sided copy (the same vertices, the triangles reversed) overlap
/// rather than meet: welded, every edge would have four triangles. The copy still meets the
/// other half of the surface along the cut.
#[test]
fn a_double_sided_copy_overlaps_rather_than_meets() {
    let mesh = noisy_sphere(10, 20, 3, 5);
    let [top, bottom] = halves(&mesh, 0.0);
    let mut back = top.clone();
    back.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    let c = skinlod::join::contacts(&[&top, &bottom, &back]);
    assert_eq!(c.meeting, vec![(0, 1), (1, 2)]);
    assert_eq!(c.overlapping, vec![(0, 2)]);
}

/// `mesh` cut into `k` pieces by the angle of each triangle's centre about the Y axis.
fn sectors(mesh: &SkinnedMesh, k: u32) -> Vec<SkinnedMesh> {
    let mut tagged = mesh.clone();
    tagged.triangle_group = (0..mesh.triangle_count())
        .map(|t| {
            let c: DVec3 = mesh
                .triangle_vertices(t)
                .iter()
                .map(|&v| mesh.positions[v as usize])
                .sum();
            let a = c.z.atan2(c.x) + std::f64::consts::PI;
            ((a / std::f64::consts::TAU * k as f64) as u32).min(k - 1)
        })
        .collect();
    (0..k)
        .map(|g| {
            let mut piece = tagged.group(g);
            piece.triangle_group.fill(0);
            piece
        })
        .collect()
}

/// The welding rule of [`skinlod::join::weld_groups`] done the slow, obvious way: pairs of
/// meshes with a common vertex (at most `MAX_MESHES_AT_A_VERTEX` meshes there) in order,
/// merged when joinable and when the triangles per edge of the merged group, counted from
/// scratch, are all two or fewer.
fn weld_groups_by_brute_force(
    meshes: &[SkinnedMesh],
    joinable: impl Fn(usize, usize) -> bool,
) -> Vec<Vec<usize>> {
    type Key = ([u64; 3], Vec<(u32, u64)>);
    let key = |m: &SkinnedMesh, v: u32| -> Key {
        skinlod::join::vertex_key(m.positions[v as usize], &m.influences[v as usize])
    };
    let keys: Vec<std::collections::BTreeSet<Key>> = meshes
        .iter()
        .map(|m| (0..m.vertex_count() as u32).map(|v| key(m, v)).collect())
        .collect();
    let n = meshes.len();
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let crowded = |k: &Key| {
                keys.iter().filter(|s| s.contains(k)).count()
                    > skinlod::join::MAX_MESHES_AT_A_VERTEX
            };
            if keys[i].iter().any(|k| keys[j].contains(k) && !crowded(k)) {
                pairs.push((i, j));
            }
        }
    }
    let mut group: Vec<usize> = (0..n).collect();
    for (i, j) in pairs {
        let (gi, gj) = (group[i], group[j]);
        if gi == gj || !joinable(i, j) {
            continue;
        }
        let mut count: std::collections::HashMap<(Key, Key), usize> = Default::default();
        for m in (0..n).filter(|&m| group[m] == gi || group[m] == gj) {
            let mesh = &meshes[m];
            for t in 0..mesh.triangle_count() {
                let v = mesh.triangle_vertices(t);
                for k in 0..3 {
                    let (a, b) = (key(mesh, v[k]), key(mesh, v[(k + 1) % 3]));
                    *count
                        .entry(if a < b { (a, b) } else { (b, a) })
                        .or_default() += 1;
                }
            }
        }
        if count.values().all(|&c| c <= 2) {
            for g in group.iter_mut() {
                if *g == gj {
                    *g = gi;
                }
            }
        }
    }
    let mut out: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (m, g) in group.into_iter().enumerate() {
        out.entry(g).or_default().push(m);
    }
    let mut groups: Vec<Vec<usize>> = out.into_values().collect();
    groups.sort();
    groups
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Pieces of a surface, some of them repeated as they are or reversed (a double-sided
    /// copy), in any order, under a rule that keeps some apart: the groups equal the brute
    /// force's, and no group has an edge of more than two triangles.
    #[test]
    fn weld_groups_match_the_brute_force(
        seed in 0u64..1000,
        k in 2u32..6,
        copies in proptest::collection::vec((0usize..6, proptest::bool::ANY), 0..5),
        order in proptest::collection::vec(0usize..100, 12),
        apart in 0usize..12,
    ) {
        let mesh = noisy_sphere(6, 12, 2, seed);
        let mut meshes = sectors(&mesh, k);
        for (c, reversed) in copies {
            let mut m = meshes[c % k as usize].clone();
            if reversed {
                m.triangles.iter_mut().for_each(|t| t.swap(1, 2));
            }
            meshes.push(m);
        }
        let n = meshes.len();
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by_key(|&i| (order[i % order.len()], i));
        let meshes: Vec<SkinnedMesh> = idx.into_iter().map(|i| meshes[i].clone()).collect();
        let joinable = |i: usize, j: usize| i != apart && j != apart;
        let refs: Vec<&SkinnedMesh> = meshes.iter().collect();
        let fast = skinlod::join::weld_groups(&refs, joinable);
        prop_assert_eq!(&fast, &weld_groups_by_brute_force(&meshes, joinable));
        let mut seen: Vec<usize> = fast.iter().flatten().copied().collect();
        seen.sort_unstable();
        prop_assert_eq!(seen, (0..n).collect::<Vec<_>>());
        if n == k as usize && apart >= n {
            prop_assert_eq!(fast, vec![(0..n).collect::<Vec<_>>()], "the pieces alone weld into one");
        }
    }
}

/// Copies of one triangle, each its own mesh: pairwise two copies meet (two triangles per
/// edge), but a third would make three, so they pair up and no further; a pile of more
/// copies than `MAX_MESHES_AT_A_VERTEX` makes no pairs at all (and no quadratic work).
#[test]
fn copies_of_a_triangle_pair_up_and_piles_stay_apart() {
    let tri = SkinnedMesh::from_vertices(
        vec![DVec3::ZERO, DVec3::X, DVec3::Y],
        vec![Influences::from_pairs([(0, 1.0)]); 3],
        1,
        vec![[0, 1, 2]],
    );
    let few: Vec<&SkinnedMesh> = std::iter::repeat_n(&tri, 5).collect();
    assert_eq!(
        skinlod::join::weld_groups(&few, |_, _| true),
        vec![vec![0, 1], vec![2, 3], vec![4]]
    );
    let pile: Vec<&SkinnedMesh> =
        std::iter::repeat_n(&tri, skinlod::join::MAX_MESHES_AT_A_VERTEX + 1).collect();
    let groups = skinlod::join::weld_groups(&pile, |_, _| true);
    assert_eq!(groups.len(), pile.len(), "{groups:?}");
    assert!(skinlod::join::contacts(&pile).meeting.is_empty());
    let many: Vec<&SkinnedMesh> = std::iter::repeat_n(&tri, 20_000).collect();
    assert_eq!(skinlod::join::weld_groups(&many, |_, _| true).len(), 20_000);
}

/// No triangle group (a glTF primitive: one material) vanishes, however far the mesh is
/// simplified: an open quad of two one-triangle groups keeps both, and a sphere of twelve
/// groups taken as far as it goes keeps each of them.
#[test]
fn no_triangle_group_vanishes() {
    let mut quad = unit_quad();
    quad.triangle_group = vec![0, 1];
    for method in [Method::Static, Method::Mohr, Method::Articulated] {
        let out = simplify(&quad, &[], Target::Ratio(0.0), &opts(method)).unwrap();
        let mut groups = out.triangle_group.clone();
        groups.sort_unstable();
        groups.dedup();
        assert_eq!(groups, [0, 1], "{method:?}");
    }
    // The sphere in twelve sectors welded back into one mesh: sector g is group g.
    let pieces = sectors(&noisy_sphere(10, 24, 2, 7), 12);
    let sphere = skinlod::join::JoinedMesh::new(&pieces.iter().collect::<Vec<_>>())
        .unwrap()
        .mesh;
    let out = simplify(&sphere, &[], Target::Triangles(0), &opts(Method::Static)).unwrap();
    let mut groups = out.triangle_group.clone();
    groups.sort_unstable();
    groups.dedup();
    assert_eq!(groups, (0..12).collect::<Vec<u32>>());
}
