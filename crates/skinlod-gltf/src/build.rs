//! Writing a [`SkinnedMesh`] with its skeleton and poses as a new, animated .glb.
//!
//! [`crate::save`] rewrites a file that was loaded; [`write_skinned`] builds a document from
//! scratch, for meshes that never came from a file: the built-in models of
//! [`skinlod::models`] and their LODs.

use crate::container::{float_bounds, serialise_error, BinBuilder, GlbOutput, Stream};
use crate::error::{ErrorKind, GltfError, KResult};
use crate::export::{
    index_stream, over_influence_limit, push_stream, skin_streams, MAX_EXPORT_INFLUENCES,
};
use crate::import::WeightFormat;
use glam::{DAffine3, DQuat, DVec3};
use gltf::json;
use json::animation::{Interpolation, Property};
use json::buffer::Target;
use json::mesh::{Mode, Semantic};
use json::validation::Checked;
use json::Index;
use serde_json::Value;
use skinlod::models::{Model, Skeleton};
use skinlod::{Pose, SkinnedMesh};
use std::path::Path;

/// A local joint scale closer to one than this (in every axis) is written as exactly one.
const SCALE_TOLERANCE: f64 = 1e-6;
/// Largest difference allowed between a joint's local matrix and its TRS decomposition,
/// relative to the matrix's size; beyond it the transform shears and glTF cannot hold it.
const SHEAR_TOLERANCE: f64 = 1e-6;

/// One animation of [`write_skinned`]: a name and its poses, one keyframe each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseClip<'a> {
    /// The glTF animation name.
    pub name: &'a str,
    /// The poses in key order (skin matrices `S_k`, as in [`skinlod::Pose`]).
    pub poses: &'a [Pose],
}

/// How [`write_skinned`] writes skin weights and keyframes.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildOptions {
    /// Time between consecutive keyframes of a clip, in seconds (default 1.0).
    pub seconds_per_pose: f64,
    /// Start every clip with the bind pose at time 0, so that each clip plays
    /// bind → pose 0 → pose 1 → ... (default true). Without it pose 0 is at time 0.
    pub bind_key: bool,
    /// Storage of `WEIGHTS_n`: 32-bit floats (default, the exact weights to f32 precision) or
    /// normalised bytes / shorts that sum to exactly 255 / 65535 per vertex.
    pub weights: WeightFormat,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            seconds_per_pose: 1.0,
            bind_key: true,
            weights: WeightFormat::Float,
        }
    }
}

/// What [`write_skinned`] wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BuildReport {
    /// Size of the written file.
    pub bytes: usize,
    /// glTF vertices written (one per wedge and primitive).
    pub vertices: usize,
    /// Triangles written.
    pub triangles: usize,
    /// Animations written.
    pub animations: usize,
    /// Remarks (ignored attributes, skipped empty clips, vertices without a normal, ...).
    pub warnings: Vec<String>,
}

/// The clips of a built-in model: `fit` (its fit poses) and, when it has any, `heldout`.
pub fn model_clips(model: &Model) -> Vec<PoseClip<'_>> {
    let mut clips = vec![PoseClip {
        name: "fit",
        poses: &model.poses.fit,
    }];
    if !model.poses.heldout.is_empty() {
        clips.push(PoseClip {
            name: "heldout",
            poses: &model.poses.heldout,
        });
    }
    clips
}

/// Writes a built-in model (its mesh, skeleton and the clips of [`model_clips`]) as a .glb:
/// [`write_skinned`] with the model's name.
pub fn write_model(
    path: impl AsRef<Path>,
    model: &Model,
    options: &BuildOptions,
) -> Result<BuildReport, GltfError> {
    write_skinned(
        path,
        &model.name,
        &model.mesh,
        &model.skeleton,
        &model_clips(model),
        options,
    )
}

/// Writes `mesh`, skinned to `skeleton` and animated by `clips`, as a complete glTF 2.0 .glb
/// at `path`.
///
/// The skeleton must describe the bind pose the way [`skinlod::models`] does: bone `k`'s
/// bind-pose joint frame is the pure translation to `skeleton.head[k]`, so its inverse bind
/// matrix is `translation(-head_k)`, and a pose's world joint transform is
/// `world_k = S_k * translation(head_k)`. The file holds:
///
/// * nodes `0..bone_count`, one per joint, named `joint_k`, children of their parent joint,
///   with rest transform `translation = head_k - head_parent` (roots: `head_k`) and no
///   rotation or scale, so the rest pose is the bind pose; node `bone_count` holds the mesh
///   and the skin, at the scene root without a transform (as the spec asks of skinned mesh
///   nodes). The scene lists the root joints and the mesh node. The skin's `joints` are
///   nodes `0..bone_count` in bone order, its `skeleton` is the root joint when there is
///   only one.
/// * one mesh named `name` with one primitive per triangle group (ascending group order, no
///   material). Each primitive has one vertex per wedge it uses, in ascending wedge order:
///   `POSITION` (f32, with min/max), `NORMAL` (the area-weighted normal of the wedge's vertex
///   in the welded mesh, so normals are smooth across groups; +Y where a vertex has no
///   area), `JOINTS_0`/`WEIGHTS_0` and, when some vertex has more than 4 influences,
///   `JOINTS_1`/`WEIGHTS_1` (joints u8 up to 256 bones, else u16; weights sorted by weight,
///   normalised, stored as [`BuildOptions::weights`]), and u16 indices when the primitive has
///   at most 65,535 vertices, else u32. The mesh's per-wedge attributes carry no meaning
///   here and are not written (a warning says so when `attributes.dim > 0`).
/// * one animation per clip, LINEAR, with a translation and a rotation channel for every
///   joint (and a scale channel for joints that some key scales). Key `i` is at
///   `i * seconds_per_pose`; with [`BuildOptions::bind_key`] key 0 is the bind pose and pose
///   `j` is key `j + 1`. A key holds each joint's local transform
///   `local_k = world_parent^-1 * world_k` (roots: `world_k`) split into translation,
///   rotation (unit quaternion, sign chosen so consecutive keys are less than 180° apart)
///   and scale; scales within 1e-6 of one are written as one, so the rigid poses of the
///   built-in models give no scale channels. A clip without keys is skipped with a warning.
///
/// Loading the file with [`crate::load`] gives back the mesh (positions rounded to f32,
/// vertices in first-use order, normals as attributes), and [`crate::sample_poses`] or
/// [`crate::skin_matrices_at`] at the key times give back the poses (to f32 precision).
///
/// Errors ([`ErrorKind::Output`]) name the bone, clip and pose: a mesh that fails
/// [`SkinnedMesh::validate`] or has no triangles, more than 8 influences on a vertex, a
/// skeleton whose length differs from `bone_count` or whose parents are out of range or
/// cyclic, non-finite heads, poses with the wrong number of matrices or non-finite ones, a
/// joint whose local transform shears (not representable as TRS) or whose parent is
/// singular, `seconds_per_pose` not positive and finite, or a `.gltf` output name. The file
/// is written to a temporary file in the same folder and then renamed; the same input always
/// gives the same bytes.
pub fn write_skinned(
    path: impl AsRef<Path>,
    name: &str,
    mesh: &SkinnedMesh,
    skeleton: &Skeleton,
    clips: &[PoseClip<'_>],
    options: &BuildOptions,
) -> Result<BuildReport, GltfError> {
    let path = path.as_ref();
    let inner = || -> KResult<BuildReport> {
        let output = GlbOutput::new(path, &[])?;
        let (json, bin, mut report) = build_glb(name, mesh, skeleton, clips, options)?;
        report.bytes = output.write_glb(&json, &bin)?;
        Ok(report)
    };
    inner().map_err(|k| GltfError::new(path, k))
}

fn check_input(mesh: &SkinnedMesh, skeleton: &Skeleton, options: &BuildOptions) -> KResult<()> {
    mesh.validate()
        .map_err(|e| ErrorKind::Output(format!("the mesh is not valid: {e}")))?;
    if mesh.triangles.is_empty() {
        return Err(ErrorKind::Output("the mesh has no triangles".into()));
    }
    if mesh.wedge_vertex.len() >= u32::MAX as usize {
        return Err(ErrorKind::Output(format!(
            "{} wedges do not fit u32 indices",
            mesh.wedge_vertex.len()
        )));
    }
    if let Some((v, count)) = over_influence_limit(mesh) {
        return Err(ErrorKind::Output(format!(
            "vertex {v} has {count} influences; glTF export supports at most {MAX_EXPORT_INFLUENCES} (JOINTS_0/JOINTS_1)"
        )));
    }
    let n = mesh.bone_count;
    if n == 0 {
        return Err(ErrorKind::Output("the mesh has no bones".into()));
    }
    if skeleton.parent.len() != n || skeleton.head.len() != n {
        return Err(ErrorKind::Output(format!(
            "the skeleton has {} parents and {} heads, the mesh has {n} bones",
            skeleton.parent.len(),
            skeleton.head.len()
        )));
    }
    for k in 0..n {
        if !skeleton.head[k].is_finite() {
            return Err(ErrorKind::Output(format!(
                "bone {k}: head {} is not finite",
                skeleton.head[k]
            )));
        }
        // Walking up more than n steps means a cycle.
        let mut cur = skeleton.parent[k];
        let mut steps = 0;
        while let Some(p) = cur {
            if p >= n {
                return Err(ErrorKind::Output(format!(
                    "bone {k}: parent {p} does not exist ({n} bones)"
                )));
            }
            steps += 1;
            if steps > n {
                return Err(ErrorKind::Output(format!(
                    "bone {k}: the parent chain has a cycle"
                )));
            }
            cur = skeleton.parent[p];
        }
    }
    if !(options.seconds_per_pose.is_finite() && options.seconds_per_pose > 0.0) {
        return Err(ErrorKind::Output(format!(
            "seconds_per_pose is {}, it must be positive and finite",
            options.seconds_per_pose
        )));
    }
    Ok(())
}

/// Area-weighted vertex normals of the welded mesh (+Y where a vertex has no area) and the
/// number of such vertices that are used by triangles.
fn vertex_normals(mesh: &SkinnedMesh) -> (Vec<[f32; 3]>, usize) {
    let mut sum = vec![DVec3::ZERO; mesh.positions.len()];
    let mut used = vec![false; mesh.positions.len()];
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangle_vertices(t).map(|v| v as usize);
        let (pa, pb, pc) = (mesh.positions[a], mesh.positions[b], mesh.positions[c]);
        // Twice the area times the unit normal.
        let n = (pb - pa).cross(pc - pa);
        for v in [a, b, c] {
            sum[v] += n;
            used[v] = true;
        }
    }
    let mut flat = 0;
    let normals = sum
        .iter()
        .zip(&used)
        .map(|(s, &u)| {
            let n = s.normalize_or_zero();
            let n = if n == DVec3::ZERO {
                flat += usize::from(u);
                DVec3::Y
            } else {
                n
            };
            let f = n.as_vec3().normalize();
            [f.x, f.y, f.z]
        })
        .collect();
    (normals, flat)
}

/// A clip's name and its keys.
type ClipKeys<'a> = (&'a str, Vec<PoseTrs>);

/// The keys of every clip (the bind pose first with [`BuildOptions::bind_key`]), clips
/// without keys skipped with a warning, and the bind pose's local transforms.
fn clip_keys<'a>(
    skeleton: &Skeleton,
    clips: &[PoseClip<'a>],
    options: &BuildOptions,
    report: &mut BuildReport,
) -> KResult<(PoseTrs, Vec<ClipKeys<'a>>)> {
    let n = skeleton.head.len();
    let bind: PoseTrs = (0..n)
        .map(|k| {
            let t = match skeleton.parent[k] {
                Some(p) => skeleton.head[k] - skeleton.head[p],
                None => skeleton.head[k],
            };
            (t, DQuat::IDENTITY, DVec3::ONE)
        })
        .collect();
    let mut clip_keys: Vec<ClipKeys> = Vec::new();
    for (c, clip) in clips.iter().enumerate() {
        let mut keys = Vec::new();
        if options.bind_key {
            keys.push(bind.clone());
        }
        for (j, pose) in clip.poses.iter().enumerate() {
            let ctx = format!("clip {c} '{}', pose {j}", clip.name);
            keys.push(pose_locals(skeleton, pose, &ctx)?);
        }
        if keys.is_empty() {
            report.warnings.push(format!(
                "clip {c} '{}' has no poses and is skipped",
                clip.name
            ));
            continue;
        }
        clip_keys.push((clip.name, keys));
    }
    Ok((bind, clip_keys))
}

/// One primitive per triangle group, ascending, with its streams appended to `streams`.
fn mesh_primitives(
    mesh: &SkinnedMesh,
    options: &BuildOptions,
    streams: &mut Vec<Stream>,
    report: &mut BuildReport,
) -> Vec<json::mesh::Primitive> {
    let (normals, flat) = vertex_normals(mesh);
    if flat > 0 {
        report.warnings.push(format!(
            "{flat} vertices have no triangle area around them; their normal is written as +Y"
        ));
    }
    let mut groups: Vec<u32> = mesh.triangle_group.clone();
    groups.sort_unstable();
    groups.dedup();
    let mut primitives = Vec::new();
    for &g in &groups {
        let p = write_primitive(mesh, g, &normals, options, streams);
        report.vertices += p.vertices;
        report.triangles += p.triangles;
        primitives.push(json::mesh::Primitive {
            attributes: p
                .attributes
                .into_iter()
                .map(|(s, a)| (Checked::Valid(s), Index::new(a as u32)))
                .collect(),
            extensions: None,
            extras: Default::default(),
            indices: Some(Index::new(p.indices as u32)),
            material: None,
            mode: Checked::Valid(Mode::Triangles),
            targets: None,
        });
    }
    primitives
}

/// One primitive's accessors.
struct PrimitiveAccessors {
    attributes: Vec<(Semantic, usize)>,
    indices: usize,
    vertices: usize,
    triangles: usize,
}

/// The streams of triangle group `group`: one vertex per wedge it uses, in ascending wedge
/// order (so a one-group mesh keeps its vertex order).
fn write_primitive(
    mesh: &SkinnedMesh,
    group: u32,
    normals: &[[f32; 3]],
    options: &BuildOptions,
    streams: &mut Vec<Stream>,
) -> PrimitiveAccessors {
    let mut local = vec![u32::MAX; mesh.wedge_vertex.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if mesh.triangle_group[t] == group {
            for &w in tri {
                local[w as usize] = 0;
            }
        }
    }
    let mut wedges: Vec<usize> = Vec::new();
    for (w, l) in local.iter_mut().enumerate() {
        if *l == 0 {
            *l = wedges.len() as u32;
            wedges.push(w);
        }
    }
    let mut tris: Vec<u32> = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if mesh.triangle_group[t] == group {
            tris.extend(tri.iter().map(|&w| local[w as usize]));
        }
    }
    let n = wedges.len();
    let vertex = |w: usize| mesh.wedge_vertex[w] as usize;
    let mut attributes = Vec::new();

    let pos: Vec<f32> = wedges
        .iter()
        .flat_map(|&w| {
            let p = mesh.positions[vertex(w)].as_vec3();
            [p.x, p.y, p.z]
        })
        .collect();
    let (lo, hi) = float_bounds(&pos, 3);
    let s = Stream::floats(&pos, 3, Some(Target::ArrayBuffer)).bounds(lo, hi);
    attributes.push((Semantic::Positions, push_stream(streams, s)));

    let nrm: Vec<f32> = wedges.iter().flat_map(|&w| normals[vertex(w)]).collect();
    let s = Stream::floats(&nrm, 3, Some(Target::ArrayBuffer));
    attributes.push((Semantic::Normals, push_stream(streams, s)));

    let joints_u16 = mesh.bone_count > 256;
    skin_streams(
        mesh,
        options.weights,
        joints_u16,
        &wedges,
        streams,
        &mut attributes,
    );
    let indices = push_stream(streams, index_stream(&tris, n));
    PrimitiveAccessors {
        attributes,
        indices,
        vertices: n,
        triangles: tris.len() / 3,
    }
}

/// One LINEAR animation per clip: a translation and a rotation channel for every joint, and
/// a scale channel for the joints in `scaled`.
fn animations(
    clip_keys: &[ClipKeys],
    scaled: &[bool],
    options: &BuildOptions,
    streams: &mut Vec<Stream>,
) -> KResult<Vec<json::Animation>> {
    let mut animations = Vec::new();
    for (clip_name, keys) in clip_keys {
        let times: Vec<f32> = (0..keys.len())
            .map(|i| (i as f64 * options.seconds_per_pose) as f32)
            .collect();
        if !times.iter().all(|t| t.is_finite()) || times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(ErrorKind::Output(format!(
                "clip '{clip_name}': {} keys {} s apart do not have distinct, finite f32 times",
                times.len(),
                options.seconds_per_pose
            )));
        }
        let s =
            Stream::floats(&times, 1, None).bounds(vec![times[0]], vec![times[times.len() - 1]]);
        let input = Index::new(push_stream(streams, s) as u32);
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for (k, &scaled) in scaled.iter().enumerate() {
            for (property, output) in joint_outputs(keys, k, scaled, streams) {
                samplers.push(json::animation::Sampler {
                    extensions: None,
                    extras: Default::default(),
                    input,
                    interpolation: Checked::Valid(Interpolation::Linear),
                    output: Index::new(output as u32),
                });
                channels.push(json::animation::Channel {
                    sampler: Index::new((samplers.len() - 1) as u32),
                    target: json::animation::Target {
                        extensions: None,
                        extras: Default::default(),
                        node: Index::new(k as u32),
                        path: Checked::Valid(property),
                    },
                    extensions: None,
                    extras: Default::default(),
                });
            }
        }
        animations.push(json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some(clip_name.to_string()),
            samplers,
        });
    }
    Ok(animations)
}

/// The output streams of joint `k`'s channels in one clip: translation, rotation (sign
/// chosen so that consecutive keys are less than 180° apart) and, if `scaled`, scale.
fn joint_outputs(
    keys: &[PoseTrs],
    k: usize,
    scaled: bool,
    streams: &mut Vec<Stream>,
) -> Vec<(Property, usize)> {
    let t: Vec<f32> = keys
        .iter()
        .flat_map(|key| key[k].0.as_vec3().to_array())
        .collect();
    let mut prev = DQuat::IDENTITY;
    let r: Vec<f32> = keys
        .iter()
        .flat_map(|key| {
            let mut q = key[k].1;
            if q.dot(prev) < 0.0 {
                q = -q;
            }
            prev = q;
            q.as_quat().normalize().to_array()
        })
        .collect();
    let mut outputs = vec![
        (
            Property::Translation,
            push_stream(streams, Stream::floats(&t, 3, None)),
        ),
        (
            Property::Rotation,
            push_stream(streams, Stream::floats(&r, 4, None)),
        ),
    ];
    if scaled {
        let s: Vec<f32> = keys
            .iter()
            .flat_map(|key| key[k].2.as_vec3().to_array())
            .collect();
        outputs.push((
            Property::Scale,
            push_stream(streams, Stream::floats(&s, 3, None)),
        ));
    }
    outputs
}

/// The joint nodes `joint_k` (rest translation, children) and the mesh node after them.
fn nodes(name: &str, skeleton: &Skeleton, bind: &PoseTrs) -> Vec<json::Node> {
    let n = skeleton.head.len();
    let mut nodes: Vec<json::Node> = (0..n)
        .map(|k| {
            let t = bind[k].0.as_vec3();
            let children: Vec<Index<json::Node>> = (0..n)
                .filter(|&c| skeleton.parent[c] == Some(k))
                .map(|c| Index::new(c as u32))
                .collect();
            json::Node {
                name: Some(format!("joint_{k}")),
                translation: (t != glam::Vec3::ZERO).then_some([t.x, t.y, t.z]),
                children: (!children.is_empty()).then_some(children),
                ..Default::default()
            }
        })
        .collect();
    nodes.push(json::Node {
        name: Some(name.to_string()),
        mesh: Some(Index::new(0)),
        skin: Some(Index::new(0)),
        ..Default::default()
    });
    nodes
}

/// The inverse bind matrices `translation(-head_k)`, column-major.
fn inverse_bind_matrices(skeleton: &Skeleton) -> Stream {
    let ibm: Vec<f32> = skeleton
        .head
        .iter()
        .flat_map(|h| {
            let t = (-*h).as_vec3();
            [
                1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, t.x, t.y, t.z, 1.0,
            ]
        })
        .collect();
    Stream::floats(&ibm, 16, None)
}

/// Builds the .glb's JSON and BIN; the report's `bytes` is left for the caller.
fn build_glb(
    name: &str,
    mesh: &SkinnedMesh,
    skeleton: &Skeleton,
    clips: &[PoseClip<'_>],
    options: &BuildOptions,
) -> KResult<(Vec<u8>, Vec<u8>, BuildReport)> {
    check_input(mesh, skeleton, options)?;
    let n = mesh.bone_count;
    let mut report = BuildReport::default();
    if mesh.attributes.dim > 0 {
        report.warnings.push(format!(
            "the mesh's {} attribute values per wedge have no known meaning and are not written; normals are computed from the geometry",
            mesh.attributes.dim
        ));
    }
    // Keys first: a pose that cannot be written fails before any work on the mesh.
    let (bind, clip_keys) = clip_keys(skeleton, clips, options, &mut report)?;
    let scaled: Vec<bool> = (0..n)
        .map(|k| {
            clip_keys
                .iter()
                .any(|(_, keys)| keys.iter().any(|key| key[k].2 != DVec3::ONE))
        })
        .collect();
    let mut streams = Vec::new();
    let primitives = mesh_primitives(mesh, options, &mut streams, &mut report);
    let ibm = push_stream(&mut streams, inverse_bind_matrices(skeleton));
    let animations = animations(&clip_keys, &scaled, options, &mut streams)?;
    report.animations = animations.len();
    let roots: Vec<usize> = (0..n).filter(|&k| skeleton.parent[k].is_none()).collect();
    let mut scene_nodes: Vec<Index<json::Node>> =
        roots.iter().map(|&k| Index::new(k as u32)).collect();
    scene_nodes.push(Index::new(n as u32));
    let skin = json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(Index::new(ibm as u32)),
        joints: (0..n).map(|k| Index::new(k as u32)).collect(),
        name: Some(format!("{name}_skin")),
        skeleton: match roots[..] {
            [root] => Some(Index::new(root as u32)),
            _ => None,
        },
    };
    let mut bin = BinBuilder::default();
    for s in streams {
        bin.push(s);
    }
    let root = json::Root {
        asset: json::Asset {
            copyright: None,
            extensions: None,
            extras: Default::default(),
            generator: Some(concat!("skinlod-gltf ", env!("CARGO_PKG_VERSION")).into()),
            min_version: None,
            version: "2.0".into(),
        },
        scene: Some(Index::new(0)),
        scenes: vec![json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some(name.to_string()),
            nodes: scene_nodes,
        }],
        nodes: nodes(name, skeleton, &bind),
        meshes: vec![json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(name.to_string()),
            primitives,
            weights: None,
        }],
        skins: vec![skin],
        animations,
        buffers: bin.buffers(),
        accessors: std::mem::take(&mut bin.accessors),
        buffer_views: std::mem::take(&mut bin.views),
        ..Default::default()
    };
    Ok((sorted_json(&root)?, bin.data, report))
}

/// The JSON text of a built document with every object's keys in sorted order: the layout
/// [`write_skinned`] has always written, kept so that its files stay byte for byte the
/// same. gltf-json leaves out a primitive's `mode` when it is TRIANGLES (the default), so
/// it is put back, as those files have it.
fn sorted_json(root: &json::Root) -> KResult<Vec<u8>> {
    let mut value = serde_json::to_value(root).map_err(|e| serialise_error(&e))?;
    for mesh in value["meshes"].as_array_mut().into_iter().flatten() {
        for prim in mesh["primitives"].as_array_mut().into_iter().flatten() {
            prim["mode"] = Value::from(4);
        }
    }
    serde_json::to_vec(&value).map_err(|e| serialise_error(&e))
}

/// Local TRS of every joint in one pose.
type PoseTrs = Vec<(DVec3, DQuat, DVec3)>;

fn pose_locals(skeleton: &Skeleton, pose: &Pose, ctx: &str) -> KResult<PoseTrs> {
    let n = skeleton.head.len();
    if pose.skin.len() != n {
        return Err(ErrorKind::Output(format!(
            "{ctx}: has {} skin matrices, the mesh has {n} bones",
            pose.skin.len()
        )));
    }
    if let Some(k) = pose.skin.iter().position(|m| !m.is_finite()) {
        return Err(ErrorKind::Output(format!(
            "{ctx}, bone {k}: the skin matrix is not finite"
        )));
    }
    let world: Vec<DAffine3> = (0..n)
        .map(|k| pose.skin[k] * DAffine3::from_translation(skeleton.head[k]))
        .collect();
    (0..n)
        .map(|k| {
            let local = match skeleton.parent[k] {
                Some(p) => {
                    let d = world[p].matrix3.determinant();
                    if !(d.is_finite() && d.abs() > 1e-12) {
                        return Err(ErrorKind::Output(format!(
                            "{ctx}, bone {k}: the parent bone {p} has a singular transform"
                        )));
                    }
                    world[p].inverse() * world[k]
                }
                None => world[k],
            };
            let (mut s, r, t) = local.to_scale_rotation_translation();
            let back = DAffine3::from_scale_rotation_translation(s, r, t);
            let size = local.matrix3.to_cols_array().iter().fold(1.0f64, |m, x| m.max(x.abs()));
            let err = (back.matrix3 - local.matrix3)
                .to_cols_array()
                .iter()
                .fold(0.0f64, |m, x| m.max(x.abs()));
            if err.is_nan() || err > SHEAR_TOLERANCE * size || !r.is_finite() || !s.is_finite() {
                return Err(ErrorKind::Output(format!(
                    "{ctx}, bone {k}: the joint's local transform shears (or is singular) and cannot be written as translation, rotation and scale"
                )));
            }
            if (s - DVec3::ONE).abs().max_element() <= SCALE_TOLERANCE {
                s = DVec3::ONE;
            }
            Ok((t, r.normalize(), s))
        })
        .collect()
}
