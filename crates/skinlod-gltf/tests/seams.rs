//! UV seams survive simplification: no output triangle straddles a seam.
//!
//! The check is independent of how the simplifier handles seams. Every input wedge is tagged
//! with the id of its UV island (triangles connected through shared wedges), appended as an extra attribute column. Attributes are interpolated only between
//! wedges that collapse onto each other, so a triangle whose corners carry different ids, or a
//! non-integer id, would be a triangle whose texture spans two islands: a new UV discontinuity.

mod common;

use skinlod::{simplify, Method, SimplifyOptions, SkinnedMesh, Target};
use std::collections::HashMap;

/// UV island of every wedge: triangles connected through shared wedges (unused wedges get
/// `u32::MAX`).
fn wedge_islands(mesh: &SkinnedMesh) -> Vec<u32> {
    let nt = mesh.triangles.len();
    let mut parent: Vec<usize> = (0..nt).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    // Triangles that share a wedge are continuous in UV there: the same island.
    let mut by_wedge: HashMap<u32, usize> = HashMap::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &w in tri {
            if let Some(&o) = by_wedge.get(&w) {
                let (x, y) = (find(&mut parent, o), find(&mut parent, t));
                parent[x] = y;
            } else {
                by_wedge.insert(w, t);
            }
        }
    }
    let mut island = vec![u32::MAX; mesh.wedge_vertex.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let r = find(&mut parent, t) as u32;
        for &w in tri {
            island[w as usize] = r;
        }
    }
    island
}

fn with_island_column(mesh: &SkinnedMesh) -> (SkinnedMesh, usize) {
    let islands = wedge_islands(mesh);
    let d = mesh.attributes.dim;
    let mut out = mesh.clone();
    out.attributes.dim = d + 1;
    out.attributes.values = (0..mesh.wedge_vertex.len())
        .flat_map(|w| {
            let mut row = mesh.attributes.row(w).to_vec();
            row.push(islands[w] as f32);
            row
        })
        .collect();
    (out, d)
}

#[test]
fn no_output_triangle_straddles_a_uv_seam() {
    let Some(dir) = common::models_dir() else {
        return;
    };
    for name in ["CesiumMan.glb", "Fox.glb", "Michelle.glb"] {
        let asset = skinlod_gltf::load(dir.join(name)).unwrap();
        let part = asset.parts.iter().position(|p| !p.is_rigid()).unwrap();
        let poses = skinlod_gltf::sample_poses(&asset, part, &Default::default()).unwrap();
        let (tagged, col) = with_island_column(&asset.parts[part].mesh);
        let islands_in = wedge_islands(&tagged);
        let distinct_in = {
            let mut v = islands_in.clone();
            v.sort_unstable();
            v.dedup();
            v.len()
        };
        assert!(distinct_in > 1, "{name}: expected several UV islands");
        for method in Method::ALL {
            let o = SimplifyOptions {
                method,
                ..SimplifyOptions::default()
            };
            let out = simplify(&tagged, &poses.poses.fit, Target::Ratio(0.1), &o).unwrap();
            let id = |w: u32| out.attributes.row(w as usize)[col];
            for tri in &out.triangles {
                let ids = tri.map(id);
                assert!(
                    ids.iter().all(|&x| x == x.round()) && ids[0] == ids[1] && ids[1] == ids[2],
                    "{name} {method:?}: triangle {tri:?} spans UV islands {ids:?}"
                );
            }
            assert!(
                out.triangle_count() < tagged.triangle_count() / 2,
                "{name} {method:?} did not simplify"
            );
        }
    }
}

/// Flat-shaded primitives (RobotExpressive's rigid parts) would lock every vertex if their
/// per-face normals were seams. They are recognised, simplified as one surface, and written
/// back with the face normals of the new triangles, so the faceted look survives.
#[test]
fn flat_shaded_parts_simplify_and_stay_flat() {
    let Some(dir) = common::models_dir() else {
        return;
    };
    let asset = skinlod_gltf::load(dir.join("RobotExpressive.glb")).unwrap();
    let flat: Vec<usize> = (0..asset.parts.len())
        .filter(|&i| {
            asset.parts[i]
                .primitives
                .iter()
                .all(|p| p.rebuilt_normals == Some(0.0))
        })
        .filter(|&i| asset.parts[i].mesh.triangle_count() >= 200)
        .collect();
    assert!(!flat.is_empty(), "RobotExpressive has flat-shaded parts");
    let o = SimplifyOptions {
        method: Method::Static,
        ..SimplifyOptions::default()
    };
    let lods: Vec<(usize, SkinnedMesh)> = flat
        .iter()
        .map(|&i| {
            let m = &asset.parts[i].mesh;
            let lod = simplify(m, &[], Target::Ratio(0.25), &o).unwrap();
            assert!(
                lod.triangle_count() <= m.triangle_count() * 3 / 10,
                "{}: {} -> {}",
                asset.parts[i].name,
                m.triangle_count(),
                lod.triangle_count()
            );
            (i, lod)
        })
        .collect();
    let scratch = common::Scratch::new("flat");
    let out = scratch.0.join("robot.glb");
    let refs: Vec<(usize, &SkinnedMesh)> = lods.iter().map(|(i, m)| (*i, m)).collect();
    skinlod_gltf::save(&asset, &refs, &out).unwrap();
    let back = skinlod_gltf::load(&out).unwrap();
    for (i, lod) in &lods {
        let part = back
            .parts
            .iter()
            .find(|p| p.mesh_index == asset.parts[*i].mesh_index)
            .unwrap();
        assert_eq!(part.mesh.triangle_count(), lod.triangle_count());
        assert!(
            part.primitives
                .iter()
                .all(|p| p.rebuilt_normals == Some(0.0)),
            "{}: written normals are not the face normals",
            part.name
        );
    }
}
