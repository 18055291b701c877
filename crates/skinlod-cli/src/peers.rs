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
    let bytes: Vec<u8> = wedge_positions(mesh)
        .into_iter()
        .flatten()
        .flat_map(f32::to_le_bytes)
        .collect();
    let adapter = meshopt::VertexDataAdapter::new(&bytes, 12, 0).expect("tightly packed positions");
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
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
    (index_only(mesh, &out), seconds)
}

/// Every wedge's rest position, as f32: a wedge-level vertex buffer in which the wedges of
/// one vertex coincide, which is how meshoptimizer recognises an attribute seam.
fn wedge_positions(mesh: &SkinnedMesh) -> Vec<[f32; 3]> {
    mesh.wedge_vertex
        .iter()
        .map(|&v| {
            let p = mesh.positions[v as usize];
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .collect()
}

/// `mesh` with its triangles replaced by the wedge-level index list `indices` (a subset of
/// its wedges), everything else unchanged. Wedges never span groups, so each triangle takes
/// the group of its first wedge.
fn index_only(mesh: &SkinnedMesh, indices: &[u32]) -> SkinnedMesh {
    let mut wedge_group = vec![0u32; mesh.wedge_vertex.len()];
    for (tri, &g) in mesh.triangles.iter().zip(&mesh.triangle_group) {
        for &w in tri {
            wedge_group[w as usize] = g;
        }
    }
    let triangles: Vec<[u32; 3]> = indices
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let triangle_group = triangles
        .iter()
        .map(|t| wedge_group[t[0] as usize])
        .collect();
    SkinnedMesh {
        triangles,
        triangle_group,
        ..mesh.clone()
    }
}

/// No error limit for meshoptimizer-rs: the level stops at its triangle target only, as
/// `meshopt_simplify` does with its relative limit of 1. The character error adds the
/// bone-weight terms (each weight in [0, 1], one channel per bone), so it is not on that
/// scale, and 1 would not mean "no limit" here. Finite, as the crate requires, and small
/// enough that its square stays finite in f32.
const CHARACTER_NO_ERROR_LIMIT: f32 = 1e10;

/// Which of meshoptimizer-rs's two candidates a `best_of` level kept, and both scores (the
/// crate's worst sampled two-sided distance to the source, in the bind pose: no other
/// poses are given to it). Kept for the JSON report: it says whether `--best-of` differs
/// from `--character` on a mesh and why.
#[derive(Serialize, Debug, Clone, Copy)]
pub struct CharacterSelection {
    /// `plain` or `character` (`other` for a method a later crate version adds).
    pub method: &'static str,
    /// Score of the plain candidate (meshoptimizer's simplifier without attributes).
    pub plain_max: f64,
    /// Score of the character candidate (bone weights as attributes).
    pub character_max: f64,
}

/// [`character_wedges`] with the `best_of` selection when there is one.
pub fn character_wedges_selected(
    mesh: &SkinnedMesh,
    target_triangles: usize,
    best_of: bool,
) -> Result<(SkinnedMesh, f64, Option<CharacterSelection>)> {
    use meshoptimizer_rs::{
        build_character_lod_chain, CharacterInputs, CharacterLodMethod, CharacterOptions,
        CharacterSkin, Limits, LodChainOptions, LodErrors, LodQualityOptions, LodTargets,
        Positions, Workspace,
    };
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let target = target_triangles.saturating_mul(3);
    // The crate wants a target below the input; at or above it there is nothing to remove,
    // which is what `meshopt_simplify` returns too.
    if target >= indices.len() {
        return Ok((mesh.clone(), 0.0, None));
    }
    let positions = wedge_positions(mesh);
    // A rigid part (one bone: every vertex fully on it) gives one constant channel, which
    // carries nothing; without a skin the crate runs its plain simplifier, as it does for
    // any mesh without deformation inputs.
    let skinned = mesh.bone_count > 1;
    let influences = if mesh.max_influences() > 4 { 8 } else { 4 };
    let (mut joints, mut weights) = (Vec::new(), Vec::new());
    if skinned {
        // Per vertex, then copied to its wedges (the crate's streams are wedge-level, like
        // the positions): padded with zero weights, renormalised in f32 because the crate
        // checks the sum to 0.001. A vertex with more than 8 influences (the crate's most)
        // gives its 8 largest; this only shapes the metric, the LOD keeps the original
        // weights.
        let mut per_vertex = Vec::with_capacity(mesh.vertex_count());
        for (v, inf) in mesh.influences.iter().enumerate() {
            let mut pairs = inf.0.clone();
            if pairs.len() > influences {
                pairs.sort_by(|a, b| b.1.total_cmp(&a.1));
                pairs.truncate(influences);
            }
            let sum: f64 = pairs.iter().map(|p| p.1).sum();
            if !(sum.is_finite() && sum > 0.0) {
                bail!("vertex {v} has no usable skin weights (sum {sum})");
            }
            let mut row = [(0u32, 0f32); 8];
            for (slot, &(b, w)) in row.iter_mut().zip(&pairs) {
                *slot = (b, (w / sum) as f32);
            }
            per_vertex.push(row);
        }
        joints.reserve(mesh.wedge_vertex.len() * influences);
        weights.reserve(mesh.wedge_vertex.len() * influences);
        for &v in &mesh.wedge_vertex {
            for &(b, w) in &per_vertex[v as usize][..influences] {
                joints.push(b);
                weights.push(w);
            }
        }
    }
    let importance = vec![1.0f32; mesh.bone_count];
    let mut inputs = CharacterInputs::new();
    if skinned {
        inputs.skin = Some(CharacterSkin::new(
            &joints,
            &weights,
            influences,
            &importance,
        ));
    }
    let mut options = CharacterOptions::default();
    options.best_of = best_of;
    let counts = [target];
    let chain_options = LodChainOptions::new(
        LodTargets::Counts(&counts),
        LodErrors::Uniform(CHARACTER_NO_ERROR_LIMIT),
    );
    // The default limits (1 GiB, 2^34 work units) guard against hostile input; these files
    // are the benchmark's own, and a large character with best_of can need more work (the
    // crate's own character evaluation raises it the same way).
    let mut workspace = Workspace::new(Limits {
        max_bytes: usize::MAX >> 1,
        max_work: 1 << 42,
    });
    let start = Instant::now();
    let result = build_character_lod_chain(
        &indices,
        Positions::from_packed(&positions),
        &inputs,
        &options,
        &chain_options,
        &LodQualityOptions::default(),
        &mut workspace,
    );
    let seconds = start.elapsed().as_secs_f64();
    let chain = result.map_err(|e| {
        anyhow::anyhow!(
            "meshoptimizer-rs build_character_lod_chain{}: {e}",
            if best_of { " (best_of)" } else { "" }
        )
    })?;
    let selection = chain.selections.first().map(|s| CharacterSelection {
        method: match s.method {
            CharacterLodMethod::Plain => "plain",
            CharacterLodMethod::Character => "character",
            _ => "other",
        },
        plain_max: s.plain_max,
        character_max: s.character_max,
    });
    let level = chain
        .chain
        .levels
        .first()
        .context("meshoptimizer-rs returned no level")?;
    Ok((index_only(mesh, &level.indices), seconds, selection))
}

/// meshoptimizer-rs's character mode (`build_character_lod_chain`) on the same wedge-level
/// buffer as [`meshoptimizer_wedges`]: the peer a user of that crate would reach for on a
/// skinned mesh. It is meshoptimizer's attribute-aware simplifier with one attribute channel
/// per bone (the vertex's weight on it, importance 1), so collapses that change a vertex's
/// bone weights cost more, which is the crate's stand-in for pose awareness; there are no
/// example poses. Index-only like `meshopt_simplify`: the LOD keeps a subset of the wedges
/// with their original weights and attributes, and each triangle the group of its wedges.
/// With `best_of` the crate also builds the plain candidate and keeps the one with the lower
/// worst sampled distance to the source (in the bind pose, the only pose it is given).
/// A rigid part (one bone) is simplified without a skin, i.e. plainly. No error limit.
///
/// Returns the LOD and the seconds spent in the crate's call alone (which includes its own
/// quality sampling of the result). Errors are the crate's, for the caller to name the mesh.
pub fn character_wedges(
    mesh: &SkinnedMesh,
    target_triangles: usize,
    best_of: bool,
) -> Result<(SkinnedMesh, f64)> {
    character_wedges_selected(mesh, target_triangles, best_of).map(|(m, s, _)| (m, s))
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
    /// Use meshoptimizer-rs's character mode (`build_character_lod_chain`) instead of
    /// `meshopt_simplify`: bone weights as attribute channels of meshoptimizer's
    /// attribute-aware simplifier, still index-only. It is the skin-aware option of a
    /// meshoptimizer user, so the benchmark ranks skinlod against it too.
    #[arg(long, conflicts_with = "regularize")]
    pub character: bool,
    /// With `--character`: per mesh, also build the plain candidate and keep whichever has
    /// the lower worst sampled distance to the source (meshoptimizer-rs's `best_of`, bind
    /// pose only), which the crate offers as the safe choice when the metric misjudges.
    // Conflicting with `--regularize` too: clap waives a requirement when a conflicting
    // argument is present, so `--best-of --regularize` would otherwise run the plain peer.
    #[arg(long, requires = "character", conflicts_with = "regularize")]
    pub best_of: bool,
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
    /// `--best-of`: the candidate meshoptimizer-rs kept, and both scores.
    #[serde(skip_serializing_if = "Option::is_none")]
    best_of: Option<CharacterSelection>,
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
    /// Seconds in the simplifier's call alone (`meshopt_simplify`, or meshoptimizer-rs's
    /// `build_character_lod_chain`), summed over the meshes (no I/O, no set-up).
    seconds: f64,
    parts: Vec<MeshoptPart>,
    warnings: Vec<String>,
}

/// The benchmark's name of the peer-meshopt variant `args` asks for (its `method` field, and
/// `bench/run.py`'s method key).
fn meshopt_method(args: &MeshoptArgs) -> &'static str {
    match (args.character, args.best_of, args.regularize) {
        (true, true, _) => "meshoptimizer-rs-best-of",
        (true, false, _) => "meshoptimizer-rs-character",
        (false, _, true) => "meshoptimizer-regularize",
        (false, _, false) => "meshoptimizer",
    }
}

/// Runs `skinlod peer-meshopt`: every mesh of the file through `meshopt_simplify`
/// ([`meshoptimizer_wedges`]) or, with `--character`, meshoptimizer-rs's character mode
/// ([`character_wedges`]), weights and attributes carried, saved as .glb.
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
        let (lod, seconds, best_of) = if args.character {
            character_wedges_selected(&part.mesh, target, args.best_of).with_context(|| {
                format!(
                    "{}: mesh {} '{}'",
                    args.input.display(),
                    part.mesh_index,
                    part.name
                )
            })?
        } else {
            let (lod, seconds) =
                meshoptimizer_wedges(&part.mesh, target, meshopt_options(args.regularize));
            (lod, seconds, None)
        };
        lod.validate().with_context(|| {
            format!(
                "{} output of mesh {}",
                meshopt_method(args),
                part.mesh_index
            )
        })?;
        parts.push(MeshoptPart {
            mesh: part.mesh_index,
            name: part.name.clone(),
            kind: if part.is_rigid() { "rigid" } else { "skinned" },
            triangles_in: tris,
            target,
            triangles_out: lod.triangle_count(),
            seconds,
            best_of,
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
        method: meshopt_method(args),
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
            "{} -> {}: {} -> {} triangles, {} {:.4} s",
            record.input,
            record.output,
            record.triangles_in,
            record.triangles_out,
            if args.character {
                "build_character_lod_chain"
            } else {
                "meshopt_simplify"
            },
            record.seconds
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
    /// Runs of each meshoptimizer baseline (meshopt plain and +Regularize, meshoptimizer-rs's
    /// character mode and its best_of; milliseconds each); the fastest is reported.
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
/// influences, rigid meshes static, meshes that share a border together), meshoptimizer
/// ([`meshoptimizer_wedges`], plain and with `Regularize`) and meshoptimizer-rs's character
/// mode ([`character_wedges`], alone and with `best_of`) timed in one process,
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
    let character_run = |best_of: bool| -> Result<(f64, usize)> {
        let mut best = f64::INFINITY;
        let mut best_tris = 0;
        for _ in 0..args.baseline_repeat.max(1) {
            let (mut secs, mut tris) = (0.0, 0);
            for part in &asset.parts {
                let target = Target::Ratio(args.ratio).triangles(part.mesh.triangle_count());
                let (lod, s) =
                    character_wedges(&part.mesh, target, best_of).with_context(|| {
                        format!(
                            "{}: mesh {} '{}'",
                            args.input.display(),
                            part.mesh_index,
                            part.name
                        )
                    })?;
                secs += s;
                tris += lod.triangle_count();
            }
            best = best.min(secs);
            best_tris = tris;
        }
        Ok((best, best_tris))
    };
    // A crate failure costs its own row only, not the engine's timing of this file.
    for (name, best_of) in [
        ("meshoptimizer-rs-character", false),
        ("meshoptimizer-rs-best-of", true),
    ] {
        match character_run(best_of) {
            Ok((secs, tris)) => rows.push(TimeRow {
                method: name.into(),
                triangles_out: tris,
                seconds: secs,
                ratio_to_meshoptimizer: secs / base,
            }),
            Err(e) => eprintln!("note: {name} not timed: {e:#}"),
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use skinlod::Influences;

    /// The built-in column (7 bones, 5 more that nothing uses), its weights spread so that
    /// `extra` bones beyond each vertex's own get a small share, and its triangles in two
    /// groups (halves by index).
    fn column(extra: u32) -> SkinnedMesh {
        let mut mesh = skinlod::models::column(0.15, 1).mesh;
        mesh.bone_count += 5;
        let bones = mesh.bone_count as u32;
        for inf in &mut mesh.influences {
            let own = inf.0.clone();
            let mut pairs: Vec<(u32, f64)> = own.iter().map(|&(b, w)| (b, 0.9 * w)).collect();
            let free: Vec<u32> = (0..bones).filter(|b| inf.weight(*b) == 0.0).collect();
            for &b in free.iter().take(extra as usize) {
                pairs.push((b, 0.1 / extra as f64));
            }
            *inf = Influences::from_pairs(pairs).normalized().unwrap();
        }
        let half = mesh.triangle_count() / 2;
        mesh.triangle_group = (0..mesh.triangle_count())
            .map(|t| u32::from(t >= half))
            .collect();
        mesh
    }

    /// Wedges per group in `mesh`, given that a wedge's group is its triangles'.
    fn groups_of_wedges(mesh: &SkinnedMesh) -> Vec<Option<u32>> {
        let mut g = vec![None; mesh.wedge_vertex.len()];
        for (t, &grp) in mesh.triangles.iter().zip(&mesh.triangle_group) {
            for &w in t {
                g[w as usize] = Some(grp);
            }
        }
        g
    }

    /// More than 4 influences takes the crate's 8-wide layout, and more than 8 its largest 8;
    /// either way the LOD is index-only (the same vertices, weights and wedges, a subset of
    /// the triangles' wedges), at the target, with every triangle in its wedges' group.
    #[test]
    fn character_wedges_with_many_influences() {
        for extra in [0, 3, 9] {
            let mut mesh = column(extra);
            // Wedges never span groups: where the groups meet, the second gets its own wedge
            // of the vertex (a seam, as glTF's split vertices give; no wedge left unused).
            let half = mesh.triangle_count() / 2;
            let first: std::collections::HashSet<u32> =
                mesh.triangles[..half].iter().flatten().copied().collect();
            let mut remap = std::collections::HashMap::new();
            for t in half..mesh.triangle_count() {
                for w in &mut mesh.triangles[t] {
                    if !first.contains(w) {
                        continue;
                    }
                    let v = mesh.wedge_vertex[*w as usize];
                    *w = *remap.entry(*w).or_insert_with(|| {
                        mesh.wedge_vertex.push(v);
                        (mesh.wedge_vertex.len() - 1) as u32
                    });
                }
            }
            assert!(!remap.is_empty());
            mesh.validate().unwrap();
            let infl = mesh.max_influences();
            let target = mesh.triangle_count() / 4;
            for best_of in [false, true] {
                let (lod, seconds) = character_wedges(&mesh, target, best_of)
                    .unwrap_or_else(|e| panic!("{infl} influences: {e:#}"));
                lod.validate().unwrap();
                assert!(seconds > 0.0);
                assert!(extra == 0 || infl > if extra < 9 { 4 } else { 8 }, "{infl}");
                assert_eq!(lod.positions, mesh.positions);
                assert_eq!(lod.influences, mesh.influences);
                assert_eq!(lod.wedge_vertex, mesh.wedge_vertex);
                assert!(
                    lod.triangle_count().abs_diff(target) <= 2,
                    "{infl} influences, best_of {best_of}: {} for {target}",
                    lod.triangle_count()
                );
                let g = groups_of_wedges(&mesh);
                for (t, &grp) in lod.triangles.iter().zip(&lod.triangle_group) {
                    for &w in t {
                        assert_eq!(g[w as usize], Some(grp));
                    }
                }
            }
        }
    }

    /// The crate's refusals are errors, not panics: here a non-finite position.
    #[test]
    fn character_wedges_reports_the_crates_errors() {
        let mut mesh = column(0);
        mesh.positions[3].x = f64::NAN;
        for best_of in [false, true] {
            let e = character_wedges(&mesh, mesh.triangle_count() / 2, best_of).unwrap_err();
            let msg = format!("{e:#}");
            assert!(msg.contains("meshoptimizer-rs"), "{msg}");
        }
    }

    /// A target at or above the input is the input, as with `meshopt_simplify`.
    #[test]
    fn character_wedges_with_nothing_to_remove() {
        let mesh = column(0);
        let (lod, _) = character_wedges(&mesh, mesh.triangle_count(), false).unwrap();
        assert_eq!(lod, mesh);
    }
}
