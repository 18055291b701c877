//! The simplifiers users would otherwise reach for, run in-process on the same mesh so that
//! both accuracy and time can be compared in one run.

use crate::gltf_cmd::parse_ratio;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use skinlod::{SkinnedMesh, Target};
use std::path::PathBuf;
use std::time::Instant;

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
        // meshoptimizer asserts that the target is no larger than the input.
        (target_triangles * 3).min(indices.len()),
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

/// meshoptimizer's `meshopt_simplify` on a mesh with attribute seams and triangle groups, as
/// gltfpack runs it on a glTF primitive: the index buffer is the wedge-level one (glTF's split
/// vertices) and every wedge gets its vertex's rest position, so meshoptimizer's own position
/// remap finds the seams (wedges sharing a position) and keeps them consistent. Index-only:
/// the result has the same vertices, weights, wedges and attributes, only fewer triangles;
/// each output triangle keeps the group of its wedges (wedges never span groups).
///
/// `options` are meshoptimizer's (`None` for the plain simplifier; gltfpack adds `Regularize`
/// for skinned meshes and `Prune`). Returns the simplified mesh and the seconds spent in
/// `meshopt_simplify` alone.
pub fn meshoptimizer_wedges(
    mesh: &SkinnedMesh,
    target_triangles: usize,
    options: meshopt::SimplifyOptions,
) -> (SkinnedMesh, f64) {
    let bytes: Vec<u8> = mesh
        .wedge_vertex
        .iter()
        .flat_map(|&v| {
            let p = mesh.positions[v as usize];
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .flat_map(f32::to_le_bytes)
        .collect();
    let adapter = meshopt::VertexDataAdapter::new(&bytes, 12, 0).expect("tightly packed positions");
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    // Wedges never span groups, so a wedge's group is that of any triangle using it.
    let mut wedge_group = vec![0u32; mesh.wedge_vertex.len()];
    for (tri, &g) in mesh.triangles.iter().zip(&mesh.triangle_group) {
        for &w in tri {
            wedge_group[w as usize] = g;
        }
    }
    let start = Instant::now();
    let out = meshopt::simplify(
        &indices,
        &adapter,
        (target_triangles * 3).min(indices.len()),
        1.0,
        options,
        None,
    );
    let seconds = start.elapsed().as_secs_f64();
    let triangles: Vec<[u32; 3]> = out.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let triangle_group = triangles
        .iter()
        .map(|t| wedge_group[t[0] as usize])
        .collect();
    let lod = SkinnedMesh {
        triangles,
        triangle_group,
        ..mesh.clone()
    };
    (lod, seconds)
}

fn meshopt_options(regularize: bool) -> meshopt::SimplifyOptions {
    if regularize {
        meshopt::SimplifyOptions::Regularize
    } else {
        meshopt::SimplifyOptions::None
    }
}

/// Options of `skinlod peer-meshopt`.
#[derive(clap::Args, Debug)]
pub struct MeshoptArgs {
    /// Input .glb or .gltf.
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Output .glb (never the input).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Fraction of triangles to keep, in every mesh.
    #[arg(long, default_value_t = 0.5, value_parser = parse_ratio)]
    pub ratio: f64,
    /// Add meshoptimizer's `Regularize` option (more even triangles; gltfpack sets it for
    /// skinned and morphed meshes). Default: no option at all.
    #[arg(long)]
    pub regularize: bool,
    /// Print the result as JSON on stdout instead of one line.
    #[arg(long)]
    pub json: bool,
    /// No warnings or notes.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Serialize, Debug)]
struct MeshoptPart {
    mesh: usize,
    name: String,
    kind: &'static str,
    triangles_in: usize,
    target: usize,
    triangles_out: usize,
    seconds: f64,
}

#[derive(Serialize, Debug)]
struct MeshoptRecord {
    input: String,
    output: String,
    method: &'static str,
    ratio: f64,
    triangles_in: usize,
    triangles_out: usize,
    max_influences: usize,
    /// Seconds in `meshopt_simplify` alone, summed over the meshes (no I/O, no set-up).
    seconds: f64,
    parts: Vec<MeshoptPart>,
    warnings: Vec<String>,
}

/// Runs `skinlod peer-meshopt`: every mesh of the file through `meshopt_simplify`
/// ([`meshoptimizer_wedges`]), weights and attributes carried, saved as .glb.
pub fn run_meshopt(args: &MeshoptArgs) -> Result<()> {
    let asset = skinlod_gltf::load(&args.input)?;
    let mut warnings = asset.warnings.clone();
    asset.check_output(&args.output)?;
    let total = asset.triangle_count();
    if total == 0 {
        bail!("{}: no triangles to simplify", args.input.display());
    }
    let mut outputs = Vec::with_capacity(asset.parts.len());
    let mut parts = Vec::with_capacity(asset.parts.len());
    for part in &asset.parts {
        let tris = part.mesh.triangle_count();
        let target = Target::Ratio(args.ratio).triangles(tris);
        let (lod, seconds) =
            meshoptimizer_wedges(&part.mesh, target, meshopt_options(args.regularize));
        lod.validate()
            .with_context(|| format!("meshopt output of mesh {}", part.mesh_index))?;
        parts.push(MeshoptPart {
            mesh: part.mesh_index,
            name: part.name.clone(),
            kind: if part.is_rigid() { "rigid" } else { "skinned" },
            triangles_in: tris,
            target,
            triangles_out: lod.triangle_count(),
            seconds,
        });
        outputs.push(lod);
    }
    let replacements: Vec<(usize, &SkinnedMesh)> = outputs.iter().enumerate().collect();
    let report = skinlod_gltf::save(&asset, &replacements, &args.output)?;
    warnings.extend(report.warnings.iter().cloned());
    if !args.quiet {
        for w in &warnings {
            eprintln!("note: {w}");
        }
    }
    let record = MeshoptRecord {
        input: args.input.display().to_string(),
        output: args.output.display().to_string(),
        method: if args.regularize {
            "meshoptimizer-regularize"
        } else {
            "meshoptimizer"
        },
        ratio: args.ratio,
        triangles_in: total,
        triangles_out: outputs.iter().map(SkinnedMesh::triangle_count).sum(),
        max_influences: outputs
            .iter()
            .map(SkinnedMesh::max_influences)
            .max()
            .unwrap_or(0),
        seconds: parts.iter().map(|p| p.seconds).sum(),
        parts,
        warnings,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&record)?);
    } else {
        println!(
            "{} -> {}: {} -> {} triangles, meshopt_simplify {:.4} s",
            record.input, record.output, record.triangles_in, record.triangles_out, record.seconds
        );
    }
    Ok(())
}

/// Options of `skinlod peer-time`.
#[derive(clap::Args, Debug)]
pub struct TimeArgs {
    /// Input .glb or .gltf.
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Fraction of triangles to keep, in every mesh.
    #[arg(long, default_value_t = 0.5, value_parser = parse_ratio)]
    pub ratio: f64,
    /// Engine methods to time, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "static,mohr,articulated")]
    pub methods: Vec<String>,
    /// Runs per engine method; the fastest is reported.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Runs of the meshoptimizer baseline (milliseconds each); the fastest is reported.
    #[arg(long, default_value_t = 5)]
    pub baseline_repeat: usize,
    /// Print the result as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize, Debug)]
struct TimeRow {
    method: String,
    triangles_out: usize,
    /// Fastest run, simplification only (no loading, pose sampling, measuring or saving).
    seconds: f64,
    /// `seconds` / meshoptimizer's `seconds` on the same meshes in the same process.
    ratio_to_meshoptimizer: f64,
}

#[derive(Serialize, Debug)]
struct TimeRecord {
    input: String,
    ratio: f64,
    triangles_in: usize,
    threads: usize,
    /// Seconds spent sampling the example poses from the clips (once, shared by the methods).
    pose_seconds: f64,
    rows: Vec<TimeRow>,
}

/// Runs `skinlod peer-time`: on every mesh of the file, the engine's methods (poses and
/// options as `skinlod simplify` takes them: 30 frames per clip, 8 fit poses, at most 4
/// influences, rigid meshes static, meshes that share a border together) and meshoptimizer
/// ([`meshoptimizer_wedges`], plain and with `Regularize`) timed in one process,
/// simplification only.
pub fn run_time(args: &TimeArgs) -> Result<()> {
    use skinlod::{Method, Target};
    let asset = skinlod_gltf::load(&args.input)?;
    let total = asset.triangle_count();
    if total == 0 {
        bail!("{}: no triangles to simplify", args.input.display());
    }
    let start = Instant::now();
    // As `simplify`: meshes that share a border go through together, with one set of poses.
    let mut plan = skinlod_gltf::AssetPlan::new(&asset, &Default::default())?;
    let pose_seconds = start.elapsed().as_secs_f64();

    let meshopt_run = |regularize: bool| {
        let mut best = f64::INFINITY;
        let mut best_tris = 0;
        for _ in 0..args.baseline_repeat.max(1) {
            let (mut secs, mut tris) = (0.0, 0);
            for part in &asset.parts {
                let target = Target::Ratio(args.ratio).triangles(part.mesh.triangle_count());
                let (lod, s) =
                    meshoptimizer_wedges(&part.mesh, target, meshopt_options(regularize));
                secs += s;
                tris += lod.triangle_count();
            }
            best = best.min(secs);
            best_tris = tris;
        }
        (best, best_tris)
    };
    let (base, base_tris) = meshopt_run(false);
    let (reg, reg_tris) = meshopt_run(true);
    let mut rows = vec![
        TimeRow {
            method: "meshoptimizer".into(),
            triangles_out: base_tris,
            seconds: base,
            ratio_to_meshoptimizer: 1.0,
        },
        TimeRow {
            method: "meshoptimizer-regularize".into(),
            triangles_out: reg_tris,
            seconds: reg,
            ratio_to_meshoptimizer: reg / base,
        },
    ];
    for name in &args.methods {
        let method: Method = name.parse().map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut best = f64::INFINITY;
        let mut tris = 0;
        plan.set_method(method);
        for _ in 0..args.repeat.max(1) {
            let (mut secs, mut t) = (0.0, 0);
            for weld in &plan.welds {
                let part = &weld.joined.part;
                let clock = Instant::now();
                let lod = skinlod::simplify_parts_chain(
                    &part.mesh,
                    weld.fit_poses(),
                    weld.joined.parts(),
                    &[Target::Ratio(args.ratio)],
                    &weld.options,
                    &mut |_| {},
                )
                .with_context(|| format!("simplifying mesh {} '{}'", part.mesh_index, part.name))?;
                secs += clock.elapsed().as_secs_f64();
                t += lod[0].triangle_count();
            }
            best = best.min(secs);
            tris = t;
        }
        rows.push(TimeRow {
            method: method.name().into(),
            triangles_out: tris,
            seconds: best,
            ratio_to_meshoptimizer: best / base,
        });
    }
    let record = TimeRecord {
        input: args.input.display().to_string(),
        ratio: args.ratio,
        triangles_in: total,
        threads: rayon::current_num_threads(),
        pose_seconds,
        rows,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&record)?);
    } else {
        println!("| method | triangles | seconds | x meshoptimizer |\n|---|---:|---:|---:|");
        for r in &record.rows {
            println!(
                "| {} | {} | {:.4} | {:.1} |",
                r.method, r.triangles_out, r.seconds, r.ratio_to_meshoptimizer
            );
        }
    }
    Ok(())
}
