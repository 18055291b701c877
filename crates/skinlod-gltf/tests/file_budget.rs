//! A file's triangle budget is the file's: when one mesh stops above its share of a target
//! (here a mesh of closed tetrahedra, none of which can lose an edge without pinching into a
//! non-manifold surface), the other meshes go below theirs so that the file still meets it.

mod common;

use common::{bumpy_sphere, write_unskinned_meshes, Scratch};
use skinlod::Target;
use skinlod_gltf::{load, AssetPlan, LodOptions};

/// `n` closed tetrahedra in a row: 4n triangles that no collapse can reduce.
fn tetrahedra(n: usize) -> (Vec<f32>, Vec<u32>) {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in 0..n {
        let (x, base) = (3.0 + 0.5 * t as f32, 4 * t as u32);
        positions.extend([x, 0.0, 0.0, x + 0.3, 0.0, 0.0, x, 0.3, 0.0, x, 0.0, 0.3]);
        for [a, b, c] in [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] {
            triangles.extend([base + a, base + b, base + c]);
        }
    }
    (positions, triangles)
}

/// One unskinned mesh per `(positions, triangles)`, each under its own node, loaded.
fn file(dir: &Scratch, meshes: &[(Vec<f32>, Vec<u32>)]) -> skinlod_gltf::Asset {
    let path = dir.path("file.glb");
    write_unskinned_meshes(&path, meshes);
    load(&path).unwrap()
}

#[test]
fn meshes_that_can_go_further_take_over_a_held_mesh_share() {
    let dir = Scratch::new("file-budget");
    let asset = file(
        &dir,
        &[
            bumpy_sphere(20, 40, 0.0),
            tetrahedra(40),
            bumpy_sphere(10, 20, -3.0),
        ],
    );
    let counts: Vec<usize> = asset
        .parts
        .iter()
        .map(|p| p.mesh.triangle_count())
        .collect();
    let targets = [Target::Ratio(0.5), Target::Ratio(0.25), Target::Ratio(0.1)];
    let plan = AssetPlan::new(&asset, &LodOptions::default()).unwrap();
    let lods = plan.simplify(&targets, &mut |_| {}).unwrap();
    for (level, target) in targets.iter().enumerate() {
        let asked: usize = counts.iter().map(|&n| target.triangles(n)).sum();
        let got: Vec<usize> = lods
            .meshes
            .iter()
            .map(|chain| chain[level].triangle_count())
            .collect();
        // The tetrahedra cannot go below their 160 triangles...
        assert_eq!(got[1], counts[1], "level {level}: {got:?}");
        // ...and the spheres make up for them: the file meets its target (a collapse takes
        // two triangles, so within two below), each sphere below its own share.
        let total: usize = got.iter().sum();
        assert!(
            total <= asked && total + 2 >= asked,
            "level {level}: {total} triangles for {asked} ({got:?})"
        );
        assert!(got[0] < target.triangles(counts[0]) && got[2] < target.triangles(counts[2]));
        // In proportion to their size: the larger sphere gives more.
        let gave = |m: usize| target.triangles(counts[m]) - got[m];
        assert!(gave(0) > gave(2), "level {level}: {got:?}");
    }
    assert!(
        lods.notes
            .iter()
            .any(|n| n.contains("went below their share")),
        "{:?}",
        lods.notes
    );
    assert!(lods
        .notes
        .iter()
        .any(|n| n.contains("mesh 1") && n.contains("stopped at 160")));
}

#[test]
fn an_error_bound_keeps_every_mesh_to_its_own_stop() {
    // Under an error bound the bound is the promise, not the count: nobody goes further.
    let dir = Scratch::new("file-budget-bound");
    let asset = file(&dir, &[bumpy_sphere(20, 40, 0.0), tetrahedra(40)]);
    let options = LodOptions {
        max_error: Some(1.0),
        ..LodOptions::default()
    };
    let plan = AssetPlan::new(&asset, &options).unwrap();
    let bounded = plan.simplify(&[Target::Ratio(0.25)], &mut |_| {}).unwrap();
    let sphere_share = Target::Ratio(0.25).triangles(asset.parts[0].mesh.triangle_count());
    assert!(bounded.meshes[0][0].triangle_count() >= sphere_share - 2);
    assert!(!bounded.notes.iter().any(|n| n.contains("went below")));
}
