//! Rigid meshes (no skin: parts hanging under a joint node) under the articulated method get
//! its final refit of the positions, against the bind pose, since a rigid part only ever
//! moves rigidly; the static baseline and `refit: false` keep the collapses' positions.

mod common;

use common::{write_unskinned_meshes, Scratch};
use skinlod::metric::{two_sided, MetricOptions, Surface};
use skinlod::{Method, SkinnedMesh, Target};
use skinlod_gltf::{load, AssetPlan, LodOptions};

/// A bumpy sphere of `rings x segments` quads as one unskinned mesh under one node: bumpy so
/// that a coarse LOD's placement matters.
fn bumpy_sphere(dir: &Scratch, rings: usize, segments: usize) -> skinlod_gltf::Asset {
    let path = dir.path("sphere.glb");
    write_unskinned_meshes(&path, &[common::bumpy_sphere(rings, segments, 0.0)]);
    load(&path).unwrap()
}

fn lod(asset: &skinlod_gltf::Asset, method: Method, refit: bool) -> SkinnedMesh {
    let options = LodOptions {
        method,
        refit,
        ..LodOptions::default()
    };
    let plan = AssetPlan::new(asset, &options).unwrap();
    let mut lods = plan.simplify(&[Target::Ratio(0.05)], &mut |_| {}).unwrap();
    lods.meshes[0].pop().unwrap()
}

/// The two-sided RMS distance in the rest pose, with samples of its own seed.
fn error(original: &SkinnedMesh, lod: &SkinnedMesh) -> f64 {
    let options = MetricOptions {
        samples: 20_000,
        seed: 0x5EED_F0AD,
        pose_seeds: false,
    };
    let a = Surface::new(&original.positions, &original.vertex_triangles(), &options);
    let b = Surface::new(&lod.positions, &lod.vertex_triangles(), &options);
    two_sided(&a, &b, a.diagonal()).rms
}

#[test]
fn a_rigid_part_is_refitted_under_articulated_only() {
    let dir = Scratch::new("rigid-refit");
    let asset = bumpy_sphere(&dir, 24, 48);
    let original = &asset.parts[0].mesh;
    assert!(asset.parts[0].is_rigid(), "the sphere has no skin");

    let collapsed = lod(&asset, Method::Articulated, false);
    let refitted = lod(&asset, Method::Articulated, true);
    // The same collapses, other positions, closer to the original by an independent measure.
    assert_eq!(collapsed.triangles, refitted.triangles);
    assert_eq!(collapsed.influences, refitted.influences);
    assert!(
        collapsed.positions != refitted.positions,
        "the refit moved nothing"
    );
    let (before, after) = (error(original, &collapsed), error(original, &refitted));
    assert!(
        after < 0.9 * before,
        "refit {after:.4e} against the collapses' {before:.4e}"
    );

    // The static baseline never refits, asked or not.
    assert_eq!(
        lod(&asset, Method::Static, true),
        lod(&asset, Method::Static, false)
    );
    assert_eq!(lod(&asset, Method::Static, true), collapsed);
}
