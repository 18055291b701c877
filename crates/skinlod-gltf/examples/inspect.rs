//! Prints what the importer makes of a glTF file: `cargo run --example inspect -- FILE`.

fn main() {
    for path in std::env::args().skip(1) {
        match skinlod_gltf::load(&path) {
            Err(e) => println!("ERROR {e}"),
            Ok(a) => {
                println!(
                    "{path}: {} parts, {} triangles",
                    a.parts.len(),
                    a.triangle_count()
                );
                for w in &a.warnings {
                    println!("  warning: {w}");
                }
                for (i, p) in a.parts.iter().enumerate() {
                    println!(
                        "  part {i} '{}' {:?}: {} tris, {} verts ({} glTF), {} wedges, {} bones, max inf {}, dim {}",
                        p.name,
                        p.kind,
                        p.mesh.triangle_count(),
                        p.mesh.vertex_count(),
                        p.input_vertices(),
                        p.mesh.wedge_vertex.len(),
                        p.mesh.bone_count,
                        p.mesh.max_influences(),
                        p.layout.dim
                    );
                    match skinlod_gltf::sample_poses(&a, i, &Default::default()) {
                        Err(e) => println!("    poses ERROR {e}"),
                        Ok(s) => {
                            println!(
                                "    {} fit, {} heldout; notes {:?}",
                                s.poses.fit.len(),
                                s.poses.heldout.len(),
                                s.notes
                            );
                            println!("    fit: {:?}", s.fit_labels);
                        }
                    }
                }
            }
        }
    }
}
