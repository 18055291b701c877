//! `skinlod`: levels of detail for skinned, animated characters that stay accurate while they
//! animate. See the README for a tour.

mod batch;
mod bench;
mod compare;
mod demo;
mod gltf_cmd;
mod paper;
mod peers;
mod progress;

use clap::{Parser, Subcommand};

/// Counts heap bytes for `skinlod bench`'s peak memory (a relaxed atomic add per allocation)
/// and enforces `skinlod batch --max-memory` in its workers.
#[global_allocator]
static ALLOCATOR: skinlod_gltf::batch::heap::Counting = skinlod_gltf::batch::heap::Counting;

/// Makes LODs of skinned, animated meshes that stay accurate in every pose, by optimising rest
/// positions and skin weights against example poses (Landreneau & Schaefer 2009).
#[derive(Parser, Debug)]
#[command(name = "skinlod", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simplify the built-in models with every method and print the error table (default).
    Demo(demo::DemoArgs),
    /// Simplify a skinned glTF/GLB into one .glb.
    Simplify(gltf_cmd::SimplifyArgs),
    /// Write a LOD chain of a skinned glTF/GLB, one .glb per level.
    Lods(gltf_cmd::LodsArgs),
    /// LOD chains of every model under a folder, in parallel, with a manifest a re-run
    /// resumes from (files already done with the same options are skipped) and a report.
    Batch(batch::BatchArgs),
    /// One file of `skinlod batch`, in its own process (request on stdin, manifest line on
    /// stdout).
    #[command(name = "batch-worker", hide = true)]
    BatchWorker,
    /// Compare a simplified glTF/GLB (made by any tool) with its original in motion: RMS and
    /// maximum surface distance at the original's animation frames, per frame and in summary.
    Compare(compare::CompareArgs),
    /// Time the engine on the built-in models, with meshoptimizer as the in-run baseline.
    Bench(bench::BenchArgs),
    /// The paper's comparison on analogues of its five models and its 1,087,716-face input:
    /// static, Mohr, DeCoro and articulated (no limit, limits 4 and 5) at several face counts,
    /// held-out error and time of each, as DIR/paper.json (bench/paper.sh makes docs/paper.md).
    Paper(paper::PaperArgs),
    /// Peer baseline for `bench/run.sh`: meshoptimizer's `meshopt_simplify` on every mesh of a
    /// glTF/GLB (rest pose, wedge-level indices so seams are detected, no error limit), or
    /// with `--character` meshoptimizer-rs's character mode (bone weights as attribute
    /// channels), weights and attributes carried unchanged; `seconds` times the peer's call.
    #[command(name = "peer-meshopt", hide = true)]
    PeerMeshopt(peers::MeshoptArgs),
    /// Timing for `bench/run.sh`: the engine's methods and meshoptimizer on every mesh of a
    /// glTF/GLB in one process, simplification only, as a ratio to meshoptimizer.
    #[command(name = "peer-time", hide = true)]
    PeerTime(peers::TimeArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Demo(a)) => demo::run(&a),
        Some(Command::Simplify(a)) => gltf_cmd::run_simplify(&a),
        Some(Command::Lods(a)) => gltf_cmd::run_lods(&a),
        Some(Command::Batch(a)) => batch::run(&a),
        Some(Command::BatchWorker) => batch::run_worker(),
        Some(Command::Compare(a)) => compare::run(&a),
        Some(Command::Bench(a)) => bench::run(&a),
        Some(Command::Paper(a)) => paper::run(&a),
        Some(Command::PeerMeshopt(a)) => peers::run_meshopt(&a),
        Some(Command::PeerTime(a)) => peers::run_time(&a),
        None => demo::run(&demo::DemoArgs::default_args()),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
