//! `skinlod bench`: timings of the engine on the built-in models, each method next to
//! meshoptimizer on the same mesh in the same run (ratios, since shared machines are noisy).

use crate::peers;
use anyhow::{Context, Result};
use skinlod::{models, simplify, Method, SimplifyOptions, Target};
use std::time::Instant;

/// Options of `skinlod bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Repetitions per configuration; the fastest is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Tessellation scale of the built-in models (1.0 = the paper's sizes).
    #[arg(long, default_value_t = 1.0)]
    pub resolution: f64,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

fn fastest<T>(repeat: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("ran once"))
}

/// Runs the benchmark and prints a Markdown table.
pub fn run(args: &BenchArgs) -> Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the thread pool")?;
    pool.install(|| run_in_pool(args))
}

fn run_in_pool(args: &BenchArgs) -> Result<()> {
    println!(
        "| model | triangles | poses | method | output | seconds | x meshoptimizer |\n|---|---:|---:|---|---:|---:|---:|"
    );
    for (name, target) in [("column", 2000usize), ("creature", 10000)] {
        let model = models::by_name(name, args.resolution, 0).expect("built-in model");
        let mesh = &model.mesh;
        let (base, lod) = fastest(args.repeat, || peers::meshoptimizer(mesh, target));
        let row = |method: &str, out: usize, secs: f64| {
            println!(
                "| {name} | {} | {} | {method} | {out} | {secs:.3} | {:.1} |",
                mesh.triangle_count(),
                model.poses.fit.len(),
                secs / base
            );
        };
        row("meshoptimizer", lod.triangle_count(), base);
        for method in Method::ALL {
            let options = SimplifyOptions {
                method,
                ..SimplifyOptions::default()
            };
            let (secs, lod) = fastest(args.repeat, || {
                simplify(mesh, &model.poses.fit, Target::Triangles(target), &options)
            });
            row(method.name(), lod?.triangle_count(), secs);
        }
    }
    Ok(())
}
