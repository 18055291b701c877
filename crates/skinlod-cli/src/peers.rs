//! The simplifiers users would otherwise reach for, run in-process on the same mesh so that
//! both accuracy and time can be compared in one run.

use skinlod::SkinnedMesh;

/// meshoptimizer's `meshopt_simplify` on the rest pose: an index-only simplification that keeps
/// a subset of the original vertices, each with its original skin weights. This is what
/// gltfpack does to a skinned mesh.
pub fn meshoptimizer(mesh: &SkinnedMesh, target_triangles: usize) -> SkinnedMesh {
    let positions: Vec<f32> = mesh
        .positions
        .iter()
        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let bytes: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    let adapter = meshopt::VertexDataAdapter::new(&bytes, 12, 0).expect("tightly packed positions");
    let indices: Vec<u32> = mesh.vertex_triangles().into_iter().flatten().collect();
    let out = meshopt::simplify(
        &indices,
        &adapter,
        target_triangles * 3,
        1.0,
        meshopt::SimplifyOptions::None,
        None,
    );
    let triangles: Vec<[u32; 3]> = out.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    SkinnedMesh::from_vertices(
        mesh.positions.clone(),
        mesh.influences.clone(),
        mesh.bone_count,
        triangles,
    )
}
