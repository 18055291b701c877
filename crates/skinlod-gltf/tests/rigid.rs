//! Rigid meshes (no skin: parts hanging under a joint node) under the articulated method get
//! its final refit of the positions, against the bind pose, since a rigid part only ever
//! moves rigidly; the static baseline and `refit: false` keep the collapses' positions.

mod common;

use common::{write_glb, Bin, Scratch};
use glam::DVec3;
use serde_json::json;
use skinlod::metric::{two_sided, MetricOptions, Surface};
use skinlod::{Method, SkinnedMesh, Target};
use skinlod_gltf::{load, AssetPlan, LodOptions};

/// A bumpy sphere of `rings x segments` quads as one unskinned mesh under one node: bumpy so
/// that a coarse LOD's placement matters.
fn bumpy_sphere(dir: &Scratch, rings: usize, segments: usize) -> skinlod_gltf::Asset {
    let mut positions: Vec<f32> = Vec::new();
    let mut push = |p: DVec3| positions.extend([p.x as f32, p.y as f32, p.z as f32]);
    let point = |theta: f64, phi: f64| {
        let r = 1.0 + 0.08 * (5.0 * theta).sin() * (4.0 * phi).cos();
        DVec3::new(
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        ) * r
    };
    push(DVec3::Y);
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            push(point(
                theta,
                std::f64::consts::TAU * j as f64 / segments as f64,
            ));
        }
    }
    push(-DVec3::Y);
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let last = (1 + (rings - 1) * segments) as u32;
    let mut indices: Vec<u32> = Vec::new();
    for j in 0..segments {
        indices.extend([0, ring(1, j + 1), ring(1, j)]);
        indices.extend([last, ring(rings - 1, j), ring(rings - 1, j + 1)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            indices.extend([a, b, d, a, d, c]);
        }
    }
    let mut bin = Bin::default();
    let (lo, hi) = positions
        .chunks(3)
        .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        });
    let p = bin.floats(&positions, 3, "VEC3", json!({"min": lo, "max": hi}));
    let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let ix = bin.accessor(&bytes, indices.len(), 5125, "SCALAR", json!({}));
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": p}, "indices": ix}]}],
    });
    bin.finish(&mut doc);
    let path = dir.path("sphere.glb");
    write_glb(&path, &doc, &bin.data);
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
