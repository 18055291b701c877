//! Writes the built-in models as animated .glb files:
//! `cargo run --release -p skinlod-gltf --example builtin -- OUT_DIR [RESOLUTION] [HELDOUT]`
//! writes `OUT_DIR/column.glb` and `OUT_DIR/creature.glb` (default resolution 1.0, i.e. full
//! size, and 8 held-out poses), each with the clips `fit` and `heldout`.

use skinlod::models;
use skinlod_gltf::{write_model, BuildOptions};
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = || -> ! {
        eprintln!("usage: builtin OUT_DIR [RESOLUTION] [HELDOUT]");
        std::process::exit(2);
    };
    let (dir, resolution, heldout) = match &args[..] {
        [d] => (d, 1.0, 8),
        [d, r] => (d, r.parse().unwrap_or_else(|_| usage()), 8),
        [d, r, h] => (
            d,
            r.parse().unwrap_or_else(|_| usage()),
            h.parse().unwrap_or_else(|_| usage()),
        ),
        _ => usage(),
    };
    let resolution: f64 = resolution;
    if !(resolution.is_finite() && resolution > 0.0) {
        usage();
    }
    let dir = PathBuf::from(dir);
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("error: cannot create {}: {e}", dir.display());
        std::process::exit(1);
    }
    for name in models::NAMES {
        let model = models::by_name(name, resolution, heldout).expect("built-in name");
        let path = dir.join(format!("{name}.glb"));
        match write_model(&path, &model, &BuildOptions::default()) {
            Ok(r) => {
                println!(
                    "{}: {} bytes, {} triangles, {} vertices, {} bones, {} animations",
                    path.display(),
                    r.bytes,
                    r.triangles,
                    r.vertices,
                    model.mesh.bone_count,
                    r.animations
                );
                for w in r.warnings {
                    println!("  warning: {w}");
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    }
}
