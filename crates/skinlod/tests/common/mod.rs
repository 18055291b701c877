//! Test meshes shared by the integration tests.

use glam::DVec3;
use skinlod::{Influences, SkinnedMesh};

/// An `n` x `n` quad grid over the unit square, cut into islands of `block` x `block`
/// quads. Attributes per wedge: `u, v` (the island's linear map of the rest position) and the
/// island's id. Heights are `bump * noise`; two bones blend along x.
pub fn island_grid(n: u32, block: u32, bump: f64, seed: u64) -> SkinnedMesh {
    let mut rng = skinlod::models::SplitMix64(seed);
    let side = n + 1;
    let mut positions = Vec::new();
    let mut influences = Vec::new();
    for j in 0..side {
        for i in 0..side {
            let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
            positions.push(DVec3::new(x, y, bump * rng.range(-1.0, 1.0)));
            influences.push(Influences::from_pairs([(0, 1.0 - x), (1, x)]));
        }
    }
    let islands_per_row = n.div_ceil(block);
    let mut wedge_vertex = Vec::new();
    let mut values = Vec::new();
    let mut wedge_of = std::collections::HashMap::new();
    let mut wedge = |v: u32, island: u32, p: DVec3| -> u32 {
        *wedge_of.entry((v, island)).or_insert_with(|| {
            wedge_vertex.push(v);
            let [u, w] = island_uv(island, p);
            values.extend([u as f32, w as f32, island as f32]);
            (wedge_vertex.len() - 1) as u32
        })
    };
    let mut triangles = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let island = (j / block) * islands_per_row + i / block;
            let v = |a: u32, b: u32| b * side + a;
            let quad = [v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)];
            let w = quad.map(|q| wedge(q, island, positions[q as usize]));
            triangles.push([w[0], w[1], w[2]]);
            triangles.push([w[0], w[2], w[3]]);
        }
    }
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

/// The texture coordinate island `island` has at rest position `p`: each island its own
/// corner of the atlas, far from the others.
pub fn island_uv(island: u32, p: DVec3) -> [f64; 2] {
    [0.5 * p.x + 10.0 * island as f64, 0.5 * p.y]
}

/// The largest distance between a wedge's texture coordinate and the one its island has at
/// the wedge's position: how far the texture slid.
pub fn largest_slide(out: &SkinnedMesh) -> f64 {
    (0..out.wedge_vertex.len())
        .map(|w| {
            let row = out.attributes.row(w);
            let want = island_uv(row[2] as u32, out.positions[out.wedge_vertex[w] as usize]);
            (row[0] as f64 - want[0]).hypot(row[1] as f64 - want[1])
        })
        .fold(0.0, f64::max)
}
