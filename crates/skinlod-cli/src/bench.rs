//! `skinlod bench`: timings of the engine on the built-in models, each method next to
//! meshoptimizer on the same mesh in the same run (ratios, since shared machines are noisy),
//! with the peak heap of each run, the output size and its held-out error beside every time.
//!
//! The default set is the paper's column (114,688 triangles, 4 poses, to 2,000) and the
//! creature (197,504 triangles, 5 poses, to 10,000), single-threaded and on every core.
//! `--scale` adds the paper's scale: the creature at four sizes from 60,000 to 1,087,716
//! triangles (9 poses; the largest also with 16, the paper's first slide), and at 240,448
//! triangles with 4 to 33 poses (the paper's table), with the log-log slopes of time against
//! triangles and poses.

use crate::peers;
use anyhow::{Context, Result};
use serde::Serialize;
use skinlod::metric::{MetricOptions, Reference};
use skinlod::{models, simplify, Method, PoseSet, SimplifyOptions, SkinnedMesh, Target};
use std::time::Instant;

/// Options of `skinlod bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Repetitions per configuration; the fastest is reported (the scale series runs once).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Tessellation scale of the default models (1.0 = the paper's sizes).
    #[arg(long, default_value_t = 1.0)]
    pub resolution: f64,
    /// Thread counts to time, comma-separated (0 = all cores).
    #[arg(long, value_delimiter = ',', default_value = "1,0")]
    pub threads: Vec<usize>,
    /// Methods to time, comma-separated (default: all).
    #[arg(long, value_delimiter = ',', value_parser = parse_method)]
    pub methods: Option<Vec<Method>>,
    /// Also the scale series (sizes up to 1,087,716 triangles, 4 to 33 poses) and its slopes;
    /// takes a few minutes and about 2 GB.
    #[arg(long)]
    pub scale: bool,
    /// Held-out poses for the accuracy column.
    #[arg(long, default_value_t = 8)]
    pub heldout: usize,
    /// The articulated method's final refit of the positions (`simplify --refit`): `off`
    /// times the collapses alone.
    #[arg(long, value_enum, default_value = "on")]
    pub refit: crate::gltf_cmd::OnOff,
    /// Print JSON instead of a Markdown table.
    #[arg(long)]
    pub json: bool,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse::<Method>().map_err(|e| e.to_string())
}

/// One model to time: a built-in model at a size, with a number of fit poses and a target.
struct Case {
    model: &'static str,
    resolution: f64,
    /// Fit poses (`None`: the model's own).
    poses: Option<usize>,
    target: usize,
    /// Part of the scale series.
    scale: bool,
}

/// One row of `bench --json`.
#[derive(Serialize, Debug, Clone)]
struct Row {
    model: String,
    triangles: usize,
    poses: usize,
    target: usize,
    method: &'static str,
    threads: usize,
    seconds: f64,
    meshoptimizer_seconds: f64,
    ratio: f64,
    peak_bytes: usize,
    output_triangles: usize,
    heldout_rms: f64,
}

/// Log-log slopes of the articulated method's time (all cores) over the scale series.
#[derive(Serialize, Debug, Default)]
struct Slopes {
    /// Against triangles, at 9 poses (1.0 is linear).
    triangles: Option<f64>,
    /// Against fit poses, at 240,448 triangles.
    poses: Option<f64>,
    /// Time at 33 poses over time at 9, same size.
    poses_33_over_9: Option<f64>,
}

#[derive(Serialize, Debug)]
struct Record {
    results: Vec<Row>,
    slopes: Slopes,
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

/// The cases: the default pair, then the scale series.
fn cases(args: &BenchArgs) -> Vec<Case> {
    let r = args.resolution;
    let mut cases = vec![
        Case {
            model: "column",
            resolution: r,
            poses: None,
            target: 2000,
            scale: false,
        },
        Case {
            model: "creature",
            resolution: r,
            poses: None,
            target: 10000,
            scale: false,
        },
    ];
    if args.scale {
        // The creature has ~197,504 r^2 triangles: 1.103 gives the paper's Human (240,448),
        // 2.347 its first slide (1,087,716).
        for res in [0.55, 1.103, 1.6, 2.347] {
            cases.push(creature_case(res, 9));
        }
        cases.push(creature_case(2.347, 16));
        for poses in [4, 5, 16, 27, 33] {
            cases.push(creature_case(1.103, poses));
        }
    }
    cases
}

fn creature_case(resolution: f64, poses: usize) -> Case {
    Case {
        model: "creature",
        resolution,
        poses: Some(poses),
        target: 10000,
        scale: true,
    }
}

/// Runs the benchmark and prints a Markdown table or JSON.
pub fn run(args: &BenchArgs) -> Result<()> {
    let methods = args.methods.clone().unwrap_or(Method::ALL.to_vec());
    let mut rows = Vec::new();
    if !args.json {
        println!(
            "| model | triangles | poses | method | threads | output | seconds | x meshoptimizer | peak MB | held-out RMS |\n|---|---:|---:|---|---:|---:|---:|---:|---:|---:|"
        );
    }
    for case in cases(args) {
        // The scale series is measured on fewer held-out poses: each is a posed copy of up to
        // a million triangles with its BVH.
        let heldout = if case.scale {
            args.heldout.min(2)
        } else {
            args.heldout
        };
        let model = match case.poses {
            Some(p) => models::creature_posed(case.resolution, p, heldout),
            None => models::by_name(case.model, case.resolution, heldout).expect("built-in model"),
        };
        let repeat = if case.scale { 1 } else { args.repeat };
        // Held-out poses only: the fit poses' surfaces of a million triangles would cost GBs.
        let heldout = PoseSet {
            fit: Vec::new(),
            heldout: model.poses.heldout.clone(),
        };
        let reference = Reference::new(&model.mesh, &heldout, &MetricOptions::default());
        let (base, lod) = fastest(repeat, || peers::meshoptimizer(&model.mesh, case.target));
        let mut emit = |row: Row| {
            if !args.json {
                println!(
                    "| {} | {} | {} | {} | {} | {} | {:.3} | {:.1} | {:.0} | {:.4}% |",
                    row.model,
                    row.triangles,
                    row.poses,
                    row.method,
                    row.threads,
                    row.output_triangles,
                    row.seconds,
                    row.ratio,
                    row.peak_bytes as f64 / 1e6,
                    100.0 * row.heldout_rms
                );
            }
            rows.push(row);
        };
        // `heldout_rms` is the LOD's, measured once per LOD (it is the same whatever the
        // thread count).
        let row = |method: &'static str, threads, seconds: f64, peak, lod: &SkinnedMesh, rms| Row {
            model: case.model.into(),
            triangles: model.mesh.triangle_count(),
            poses: model.poses.fit.len(),
            target: case.target,
            method,
            threads,
            seconds,
            meshoptimizer_seconds: base,
            ratio: seconds / base,
            peak_bytes: peak,
            output_triangles: lod.triangle_count(),
            heldout_rms: rms,
        };
        let rms = reference.evaluate(&lod).heldout.rms;
        emit(row("meshoptimizer", 1, base, 0, &lod, rms));
        for &method in &methods {
            let options = SimplifyOptions {
                method,
                refit: match args.refit {
                    crate::gltf_cmd::OnOff::On => skinlod::refit::RefitOptions::default(),
                    crate::gltf_cmd::OnOff::Off => skinlod::refit::RefitOptions::OFF,
                },
                ..SimplifyOptions::default()
            };
            // The output is the same whatever the thread count: measure it once.
            let mut measured: Option<(SkinnedMesh, f64)> = None;
            for &threads in &args.threads {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .context("cannot start the thread pool")?;
                let used = pool.current_num_threads();
                let base_bytes = skinlod_gltf::batch::heap::reset_peak();
                let (secs, lod) = pool.install(|| {
                    fastest(repeat, || {
                        simplify(
                            &model.mesh,
                            &model.poses.fit,
                            Target::Triangles(case.target),
                            &options,
                        )
                    })
                });
                let peak = skinlod_gltf::batch::heap::peak_since(base_bytes);
                let lod = lod?;
                let rms = match &measured {
                    Some((m, rms)) if *m == lod => *rms,
                    _ => reference.evaluate(&lod).heldout.rms,
                };
                emit(row(method.name(), used, secs, peak, &lod, rms));
                measured = Some((lod, rms));
            }
        }
    }
    let slopes = slopes(&rows);
    if args.json {
        let record = Record {
            results: rows,
            slopes,
        };
        println!("{}", serde_json::to_string_pretty(&record)?);
    } else {
        summary(&rows, &slopes, &methods);
    }
    Ok(())
}

/// Geometric means of the ratios per method and thread count, over the default models, and
/// the slopes.
fn summary(rows: &[Row], slopes: &Slopes, methods: &[Method]) {
    let threads: Vec<usize> = {
        let mut t: Vec<usize> = rows.iter().map(|r| r.threads).collect();
        t.sort_unstable();
        t.dedup();
        t
    };
    println!();
    for m in methods {
        for &t in &threads {
            let ratios: Vec<f64> = rows
                .iter()
                .filter(|r| r.method == m.name() && r.threads == t && is_default(r))
                .map(|r| r.ratio)
                .collect();
            if let Some(g) = geometric_mean(&ratios) {
                println!(
                    "{}: {g:.1}x meshoptimizer (geometric mean, {t} thread{})",
                    m.name(),
                    if t == 1 { "" } else { "s" }
                );
            }
        }
    }
    if let Some(s) = slopes.triangles {
        println!("articulated: time ~ triangles^{s:.2} (9 poses, 60k to 1.09M triangles)");
    }
    if let (Some(s), Some(r)) = (slopes.poses, slopes.poses_33_over_9) {
        println!("articulated: time ~ poses^{s:.2} (240k triangles); 33 poses take {r:.2}x 9");
    }
}

/// Whether a row is of the default pair (the paper's own sizes are in the scale series).
fn is_default(r: &Row) -> bool {
    (r.model == "column" && r.poses == 4) || (r.model == "creature" && r.poses == 5)
}

fn geometric_mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| (x.iter().map(|v| v.ln()).sum::<f64>() / x.len() as f64).exp())
}

/// Least-squares slope of `ln y` against `ln x`.
fn log_slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|&(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The slopes of the articulated method on the most threads timed.
fn slopes(rows: &[Row]) -> Slopes {
    let most = rows.iter().map(|r| r.threads).max().unwrap_or(1);
    let art = |r: &&Row| r.method == "articulated" && r.threads == most && r.model == "creature";
    let by_size: Vec<(f64, f64)> = rows
        .iter()
        .filter(art)
        .filter(|r| r.poses == 9)
        .map(|r| (r.triangles as f64, r.seconds))
        .collect();
    let human = |r: &&Row| (235_000..=245_000).contains(&r.triangles);
    let by_poses: Vec<(f64, f64)> = rows
        .iter()
        .filter(art)
        .filter(human)
        .map(|r| (r.poses as f64, r.seconds))
        .collect();
    let at = |p: f64| by_poses.iter().find(|q| q.0 == p).map(|q| q.1);
    let distinct_sizes = by_size.len() >= 3;
    Slopes {
        triangles: if distinct_sizes {
            log_slope(&by_size)
        } else {
            None
        },
        poses: log_slope(&by_poses),
        poses_33_over_9: at(33.0).zip(at(9.0)).map(|(a, b)| a / b),
    }
}
