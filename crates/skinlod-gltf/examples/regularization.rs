//! Measures the Tikhonov weight `regularization` (method.md, "Our additions: measure them"):
//! held-out RMS of articulated LODs of the skinned meshes of each file, per value.
//!
//! `cargo run --release -p skinlod-gltf --example regularization -- RATIO FILE...`
//! (the built-in models are written as .glb by the `builtin` example). The error is the
//! triangle-weighted mean over the file's skinned meshes of skinlod's per-mesh held-out RMS,
//! as `skinlod simplify` reports it.
//!
//! Measured 2026-12-13 on the shared models and the built-in ones (10 files, ratios 0.1 and
//! 0.25): 1e-6 to 1e-4 give the same errors; 1e-3 (the default until then) is within 0.5% of
//! them except on RobotExpressive's hands at 0.1 (1.7% worse); 1e-1 is up to 59% worse (Fox
//! at 0.1); 0 jumps around on RobotExpressive's hands (better at 0.1, worse at 0.25), which
//! sit at their border floor. Hence the default 1e-6.

use skinlod::Target;
use skinlod_gltf::{AssetPlan, LodOptions};

const VALUES: [f64; 7] = [0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((ratio, files)) = args.split_first() else {
        eprintln!("usage: regularization RATIO FILE...");
        std::process::exit(2);
    };
    let ratio: f64 = ratio.parse().expect("RATIO is a number");
    print!("| file | ratio |");
    for v in VALUES {
        print!(" {v:e} |");
    }
    println!();
    println!("|---|---:|{}", "---:|".repeat(VALUES.len()));
    for path in files {
        let asset = skinlod_gltf::load(path).unwrap_or_else(|e| panic!("{e}"));
        // Every mesh alone, as the value was measured (welding would mix meshes' errors).
        let options = LodOptions {
            separate_meshes: true,
            ..LodOptions::default()
        };
        let mut plan = AssetPlan::new(&asset, &options).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut sums = [0.0; VALUES.len()];
        let mut weight = 0.0;
        for (k, &value) in VALUES.iter().enumerate() {
            for weld in &mut plan.welds {
                weld.options.regularization = value;
            }
            let lods = plan
                .simplify(&[Target::Ratio(ratio)], &mut |_| {})
                .unwrap_or_else(|e| panic!("{path}: {e}"));
            let level = &plan.measure(&lods)[0];
            weight = 0.0;
            for mesh in level.meshes.iter().filter(|m| m.kind == "skinned") {
                let w = mesh.triangles_in as f64;
                sums[k] += w * mesh.heldout.map_or(0.0, |e| e.rms);
                weight += w;
            }
        }
        let name = std::path::Path::new(path)
            .file_name()
            .unwrap()
            .to_string_lossy();
        print!("| {name} | {ratio} |");
        for s in sums {
            print!(" {:.4} |", 100.0 * s / weight);
        }
        println!();
    }
}
