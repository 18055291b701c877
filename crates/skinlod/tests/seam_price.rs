//! Priced seams ([`Seams::Price`]): seam junctions go and seams are crossed, so a model of
//! many UV islands reaches low targets, while no triangle ever spans two islands and the
//! texture slides only as far as the price (in the units of the geometric error) allows.
//!
//! The meshes are grids cut into square UV islands: every island has its own wedges, and its
//! texture coordinates are a linear map of the rest position with an offset of its own, so
//! that the coordinate the texture *should* have at any point of an island is known in
//! closed form.

mod common;

use common::{island_grid, island_uv, largest_slide};
use glam::{DAffine3, DQuat, DVec3};
use proptest::prelude::*;
use skinlod::{simplify, Influences, Method, Pose, Seams, SimplifyOptions, SkinnedMesh, Target};

/// A closed UV sphere of `rings` x `segments` whose every face (quad or pole triangle) has
/// wedges of its own, attributes `u, v, id` as in `island_grid`; two bones blend along x.
fn island_sphere(rings: u32, segments: u32) -> SkinnedMesh {
    let mut positions = vec![DVec3::new(0.0, 0.0, 1.0)];
    for r in 1..rings {
        let theta = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            positions.push(DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    positions.push(DVec3::new(0.0, 0.0, -1.0));
    let south = positions.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut faces: Vec<Vec<u32>> = Vec::new();
    for s in 0..segments {
        faces.push(vec![0, ring(1, s), ring(1, s + 1)]);
        faces.push(vec![south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            faces.push(vec![
                ring(r, s),
                ring(r + 1, s),
                ring(r + 1, s + 1),
                ring(r, s + 1),
            ]);
        }
    }
    let mut wedge_vertex = Vec::new();
    let mut values = Vec::new();
    let mut triangles = Vec::new();
    for (island, face) in faces.iter().enumerate() {
        let w: Vec<u32> = face
            .iter()
            .map(|&v| {
                wedge_vertex.push(v);
                let [u, t] = island_uv(island as u32, positions[v as usize]);
                values.extend([u as f32, t as f32, island as f32]);
                (wedge_vertex.len() - 1) as u32
            })
            .collect();
        for k in 1..w.len() - 1 {
            triangles.push([w[0], w[k], w[k + 1]]);
        }
    }
    let influences = positions
        .iter()
        .map(|p| {
            let x = 0.5 * (p.x + 1.0);
            Influences::from_pairs([(0, 1.0 - x), (1, x)])
        })
        .collect();
    let t = triangles.len();
    SkinnedMesh {
        positions,
        influences,
        bone_count: 2,
        wedge_vertex,
        attributes: skinlod::Attributes { dim: 3, values },
        triangles,
        triangle_group: vec![0; t],
    }
}

/// The collapses alone (no final refit of the positions): these tests are about what the
/// seam price lets collapses do.
fn options(seams: Seams) -> SimplifyOptions {
    SimplifyOptions {
        seams,
        regularize_vertices: 0.0,
        refit: skinlod::refit::RefitOptions::OFF,
        ..SimplifyOptions::default()
    }
}

/// Bends bone 1 about the y axis through x = 0.5.
fn bend(angle: f64) -> Pose {
    let pivot = DVec3::new(0.5, 0.0, 0.0);
    let rot = DAffine3::from_translation(pivot)
        * DAffine3::from_quat(DQuat::from_rotation_y(angle))
        * DAffine3::from_translation(-pivot);
    Pose {
        skin: vec![DAffine3::IDENTITY, rot],
    }
}

/// No output triangle spans two islands: its three wedges carry the same, integral id.
fn assert_no_triangle_spans_islands(out: &SkinnedMesh) {
    out.validate().unwrap();
    for tri in &out.triangles {
        let ids = tri.map(|w| out.attributes.row(w as usize)[2]);
        assert!(
            ids.iter().all(|&x| x == x.round()) && ids[0] == ids[1] && ids[1] == ids[2],
            "triangle {tri:?} spans islands {ids:?}"
        );
    }
}

/// A closed sphere whose every quad (and every pole triangle) is a UV island of its own, as
/// in palette-textured low-poly models: every vertex is a junction, so kept seams cannot
/// collapse a single edge; priced, it reaches the target, with no triangle across islands.
#[test]
fn priced_seams_have_no_junction_floor() {
    let mesh = island_sphere(12, 16);
    let poses = [bend(0.6), bend(-0.6), bend(1.2)];
    let target = Target::Ratio(0.05);
    let want = target.triangles(mesh.triangle_count());
    for method in Method::ALL {
        let kept = simplify(
            &mesh,
            &poses,
            target,
            &SimplifyOptions {
                method,
                ..options(Seams::Keep)
            },
        )
        .unwrap();
        let priced = simplify(
            &mesh,
            &poses,
            target,
            &SimplifyOptions {
                method,
                ..options(Seams::Price)
            },
        )
        .unwrap();
        assert_eq!(
            kept.triangle_count(),
            mesh.triangle_count(),
            "{method:?}: kept seams cannot collapse an edge here"
        );
        assert!(
            priced.triangle_count() <= want + 2,
            "{method:?}: priced seams stopped at {} for {want}",
            priced.triangle_count()
        );
        assert_no_triangle_spans_islands(&kept);
        assert_no_triangle_spans_islands(&priced);
    }
}

/// On a flat grid, without the constraint planes of borders and seams (`border_weight` 0,
/// which alone would hold the junctions), every collapse is free geometrically, so only the
/// seam price can stop the texture from sliding: under a tiny error bound the islands
/// simplify inside and along their seams (a seam vertex onto its neighbour on the seam, whose
/// wedges it maps onto) and no wedge slides; without the bound, removing junctions does slide
/// some. With the price at zero the bounded run slides too.
#[test]
fn the_price_is_what_keeps_the_texture_in_place() {
    let mesh = island_grid(16, 4, 0.0, 1);
    let bounded = simplify(
        &mesh,
        &[],
        Target::Triangles(0),
        &SimplifyOptions {
            max_error: Some(1e-9),
            border_weight: 0.0,
            ..options(Seams::Price)
        },
    )
    .unwrap();
    assert!(
        bounded.triangle_count() < mesh.triangle_count() / 4,
        "free collapses were not made: {} of {}",
        bounded.triangle_count(),
        mesh.triangle_count()
    );
    let slide = largest_slide(&bounded);
    assert!(slide < 1e-5, "texture slid by {slide} under the bound");
    let free = simplify(&mesh, &[], Target::Ratio(0.02), &options(Seams::Price)).unwrap();
    assert!(
        largest_slide(&free) > 1e-3,
        "junctions went without sliding"
    );
    assert_no_triangle_spans_islands(&free);
}

#[test]
fn priced_seams_do_not_depend_on_the_thread_count() {
    let mesh = island_grid(20, 5, 0.02, 3);
    let poses = [bend(0.8), bend(-0.4)];
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                Method::ALL.map(|method| {
                    simplify(
                        &mesh,
                        &poses,
                        Target::Ratio(0.08),
                        &SimplifyOptions {
                            method,
                            ..options(Seams::Price)
                        },
                    )
                    .unwrap()
                })
            })
    };
    assert_eq!(run(1), run(2));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Any grid, any island size, any target, any method: a valid mesh that kept a triangle,
    /// and no triangle across islands.
    #[test]
    fn priced_seams_keep_islands_whole(
        n in 3u32..14,
        block in 1u32..6,
        bump in 0.0f64..0.05,
        seed in any::<u64>(),
        ratio in 0.0f64..0.6,
        method in 0usize..4,
    ) {
        let mesh = island_grid(n, block, bump, seed);
        let poses = [bend(0.7), bend(-0.5)];
        let o = SimplifyOptions { method: Method::ALL[method], ..options(Seams::Price) };
        let out = simplify(&mesh, &poses, Target::Ratio(ratio), &o).unwrap();
        assert_no_triangle_spans_islands(&out);
        prop_assert!(out.triangle_count() >= 1);
        prop_assert!(out.triangle_count() <= mesh.triangle_count());
    }
}

/// Inside an island a vertex placed freely, off its edge, takes the texture coordinate of the
/// surface where it lands: on a flat island with a linear map nothing slides at any level
/// (interpolating along the edge would slide each such vertex by how far off it lands).
#[test]
fn a_freely_placed_vertex_takes_the_texture_where_it_lands() {
    let mesh = island_grid(20, 20, 0.0, 5);
    for method in Method::ALL {
        for ratio in [0.3, 0.1, 0.03] {
            let o = SimplifyOptions {
                method,
                ..SimplifyOptions::default()
            };
            let out = simplify(&mesh, &[bend(0.5)], Target::Ratio(ratio), &o).unwrap();
            let slide = largest_slide(&out);
            assert!(slide < 1e-5, "{method:?} {ratio}: texture slid by {slide}");
        }
    }
}

/// With priced seams a seam vertex collapses onto its neighbour, never into the middle of
/// the seam edge: every vertex left on a seam (inside the square, away from the mesh border,
/// where collapses along the border may still place a vertex inside its edge) sits exactly
/// where a vertex of the input does, so the LOD's seams are inscribed in the input's instead
/// of cutting chords across the islands beside them.
#[test]
fn seam_vertices_stay_on_input_vertices() {
    let mesh = island_grid(20, 5, 0.03, 5);
    let poses = [bend(0.6), bend(-0.6)];
    let inputs: std::collections::HashSet<[u64; 3]> = mesh
        .positions
        .iter()
        .map(|p| p.to_array().map(f64::to_bits))
        .collect();
    for method in Method::ALL {
        let out = simplify(
            &mesh,
            &poses,
            Target::Ratio(0.2),
            &SimplifyOptions {
                method,
                ..options(Seams::Price)
            },
        )
        .unwrap();
        let mut wedges_of = vec![std::collections::BTreeSet::new(); out.positions.len()];
        for tri in &out.triangles {
            for &w in tri {
                wedges_of[out.wedge_vertex[w as usize] as usize].insert(w);
            }
        }
        let mut seam_vertices = 0;
        for (v, wedges) in wedges_of.iter().enumerate() {
            let p = out.positions[v];
            let inside = p.x > 1e-9 && p.x < 1.0 - 1e-9 && p.y > 1e-9 && p.y < 1.0 - 1e-9;
            if wedges.len() >= 2 && inside {
                seam_vertices += 1;
                assert!(
                    inputs.contains(&p.to_array().map(f64::to_bits)),
                    "{method:?}: seam vertex {v} at {p} is no input vertex"
                );
            }
        }
        assert!(
            seam_vertices > 10,
            "{method:?}: {seam_vertices} seam vertices"
        );
    }
}
