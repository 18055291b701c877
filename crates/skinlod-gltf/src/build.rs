//! Writing a [`SkinnedMesh`] with its skeleton and poses as a new, animated .glb.
//!
//! [`crate::save`] rewrites a file that was loaded; [`write_skinned`] builds a document from
//! scratch, for meshes that never came from a file: the built-in models of
//! [`skinlod::models`] and their LODs.

use crate::container::write_glb;
use crate::error::{ErrorKind, GltfError, KResult};
use crate::export::{write_atomically, MAX_EXPORT_INFLUENCES};
use crate::import::WeightFormat;
use crate::quantize::{float_weights, quantize_weights};
use glam::{DAffine3, DQuat, DVec3};
use serde_json::{json, Value};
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
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf"))
        {
            return Err(ErrorKind::Output(
                "the output is always a binary .glb; give it a .glb name".into(),
            ));
        }
        let (glb, mut report) = build_glb(name, mesh, skeleton, clips, options)?;
        write_atomically(path, &glb)?;
        report.bytes = glb.len();
        Ok(report)
    };
    inner().map_err(|k| GltfError::new(path, k))
}

/// Binary data with its buffer views and accessors.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    /// Appends an accessor over its own buffer view; returns the accessor index.
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        bytes: &[u8],
        count: usize,
        component_type: u32,
        type_: &str,
        elem_size: usize,
        target: Option<u32>,
        normalized: bool,
        bounds: Option<(Vec<f32>, Vec<f32>)>,
    ) -> usize {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
        let mut view = json!({
            "buffer": 0,
            "byteOffset": self.data.len(),
            "byteLength": bytes.len(),
        });
        if let Some(t) = target {
            view["target"] = json!(t);
            if t == ARRAY_BUFFER {
                view["byteStride"] = json!(elem_size);
            }
        }
        self.data.extend_from_slice(bytes);
        self.views.push(view);
        let mut acc = json!({
            "bufferView": self.views.len() - 1,
            "componentType": component_type,
            "count": count,
            "type": type_,
        });
        if normalized {
            acc["normalized"] = json!(true);
        }
        if let Some((lo, hi)) = bounds {
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// Float accessor of `comps` components per element (no buffer-view target).
    fn floats(&mut self, values: &[f32], comps: usize, type_: &str, target: Option<u32>) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.push(
            &bytes,
            values.len() / comps,
            FLOAT,
            type_,
            4 * comps,
            target,
            false,
            None,
        )
    }
}

const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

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
    if let Some((v, inf)) = mesh
        .influences
        .iter()
        .enumerate()
        .find(|(_, i)| i.len() > MAX_EXPORT_INFLUENCES)
    {
        return Err(ErrorKind::Output(format!(
            "vertex {v} has {} influences; glTF export supports at most {MAX_EXPORT_INFLUENCES} (JOINTS_0/JOINTS_1)",
            inf.len()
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

/// One primitive's accessors.
struct PrimitiveAccessors {
    attributes: Vec<(String, usize)>,
    indices: usize,
    vertices: usize,
    triangles: usize,
}

fn write_primitive(
    mesh: &SkinnedMesh,
    group: u32,
    normals: &[[f32; 3]],
    options: &BuildOptions,
    bin: &mut Bin,
) -> PrimitiveAccessors {
    let mut local = vec![u32::MAX; mesh.wedge_vertex.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if mesh.triangle_group[t] == group {
            for &w in tri {
                local[w as usize] = 0;
            }
        }
    }
    // Ascending wedge order, so a one-group mesh keeps its vertex order.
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
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in pos.chunks_exact(3) {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    let bytes: Vec<u8> = pos.iter().flat_map(|x| x.to_le_bytes()).collect();
    let a = bin.push(
        &bytes,
        n,
        FLOAT,
        "VEC3",
        12,
        Some(ARRAY_BUFFER),
        false,
        Some((lo.to_vec(), hi.to_vec())),
    );
    attributes.push(("POSITION".to_string(), a));

    let nrm: Vec<f32> = wedges.iter().flat_map(|&w| normals[vertex(w)]).collect();
    let a = bin.floats(&nrm, 3, "VEC3", Some(ARRAY_BUFFER));
    attributes.push(("NORMAL".to_string(), a));

    let max_inf = wedges
        .iter()
        .map(|&w| mesh.influences[vertex(w)].len())
        .max()
        .unwrap_or(0);
    let sets = if max_inf > 4 { 2 } else { 1 };
    let slots = 4 * sets;
    let joints_u16 = mesh.bone_count > 256;
    let mut joints: Vec<Vec<u8>> = vec![Vec::new(); sets];
    let mut weights: Vec<Vec<u8>> = vec![Vec::new(); sets];
    for &w in &wedges {
        let inf = &mesh.influences[vertex(w)].0;
        let mut joint = |s: usize, j: u32| {
            if joints_u16 {
                joints[s / 4].extend((j as u16).to_le_bytes());
            } else {
                joints[s / 4].push(j as u8);
            }
        };
        match options.weights.quantum() {
            Some(q) => {
                for (s, (j, u)) in quantize_weights(inf, q, slots).into_iter().enumerate() {
                    joint(s, j);
                    if q == 255 {
                        weights[s / 4].push(u as u8);
                    } else {
                        weights[s / 4].extend((u as u16).to_le_bytes());
                    }
                }
            }
            None => {
                for (s, (j, x)) in float_weights(inf, slots).into_iter().enumerate() {
                    joint(s, j);
                    weights[s / 4].extend(x.to_le_bytes());
                }
            }
        }
    }
    let (jct, jsize) = if joints_u16 {
        (UNSIGNED_SHORT, 8)
    } else {
        (UNSIGNED_BYTE, 4)
    };
    let (wct, wsize) = match options.weights {
        WeightFormat::Float => (FLOAT, 16),
        WeightFormat::U8 => (UNSIGNED_BYTE, 4),
        WeightFormat::U16 => (UNSIGNED_SHORT, 8),
    };
    for s in 0..sets {
        let j = bin.push(
            &joints[s],
            n,
            jct,
            "VEC4",
            jsize,
            Some(ARRAY_BUFFER),
            false,
            None,
        );
        let w = bin.push(
            &weights[s],
            n,
            wct,
            "VEC4",
            wsize,
            Some(ARRAY_BUFFER),
            options.weights != WeightFormat::Float,
            None,
        );
        attributes.push((format!("JOINTS_{s}"), j));
        attributes.push((format!("WEIGHTS_{s}"), w));
    }

    // 65535 is the primitive-restart value, which glTF forbids as an index.
    let (ct, bytes): (u32, Vec<u8>) = if n <= 65535 {
        (
            UNSIGNED_SHORT,
            tris.iter()
                .flat_map(|&i| (i as u16).to_le_bytes())
                .collect(),
        )
    } else {
        (
            UNSIGNED_INT,
            tris.iter().flat_map(|&i| i.to_le_bytes()).collect(),
        )
    };
    let indices = bin.push(
        &bytes,
        tris.len(),
        ct,
        "SCALAR",
        0,
        Some(ELEMENT_ARRAY_BUFFER),
        false,
        None,
    );
    PrimitiveAccessors {
        attributes,
        indices,
        vertices: n,
        triangles: tris.len() / 3,
    }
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

/// Builds the .glb bytes; the report's `bytes` is left for the caller.
fn build_glb(
    name: &str,
    mesh: &SkinnedMesh,
    skeleton: &Skeleton,
    clips: &[PoseClip<'_>],
    options: &BuildOptions,
) -> KResult<(Vec<u8>, BuildReport)> {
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
    let bind: PoseTrs = (0..n)
        .map(|k| {
            let t = match skeleton.parent[k] {
                Some(p) => skeleton.head[k] - skeleton.head[p],
                None => skeleton.head[k],
            };
            (t, DQuat::IDENTITY, DVec3::ONE)
        })
        .collect();
    let mut clip_keys: Vec<(&str, Vec<PoseTrs>)> = Vec::new();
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
    let scaled: Vec<bool> = (0..n)
        .map(|k| {
            clip_keys
                .iter()
                .any(|(_, keys)| keys.iter().any(|key| key[k].2 != DVec3::ONE))
        })
        .collect();

    let mut bin = Bin::default();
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
        let p = write_primitive(mesh, g, &normals, options, &mut bin);
        report.vertices += p.vertices;
        report.triangles += p.triangles;
        let attributes: serde_json::Map<String, Value> = p
            .attributes
            .into_iter()
            .map(|(s, a)| (s, json!(a)))
            .collect();
        primitives.push(json!({
            "attributes": attributes,
            "indices": p.indices,
            "mode": 4,
        }));
    }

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
    let ibm = bin.floats(&ibm, 16, "MAT4", None);

    let mut animations = Vec::new();
    for (clip_name, keys) in &clip_keys {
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
        let bytes: Vec<u8> = times.iter().flat_map(|x| x.to_le_bytes()).collect();
        let input = bin.push(
            &bytes,
            times.len(),
            FLOAT,
            "SCALAR",
            4,
            None,
            false,
            Some((vec![times[0]], vec![times[times.len() - 1]])),
        );
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for k in 0..n {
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
                ("translation", bin.floats(&t, 3, "VEC3", None)),
                ("rotation", bin.floats(&r, 4, "VEC4", None)),
            ];
            if scaled[k] {
                let s: Vec<f32> = keys
                    .iter()
                    .flat_map(|key| key[k].2.as_vec3().to_array())
                    .collect();
                outputs.push(("scale", bin.floats(&s, 3, "VEC3", None)));
            }
            for (property, output) in outputs {
                samplers.push(json!({
                    "input": input,
                    "output": output,
                    "interpolation": "LINEAR",
                }));
                channels.push(json!({
                    "sampler": samplers.len() - 1,
                    "target": {"node": k, "path": property},
                }));
            }
        }
        animations.push(json!({
            "name": clip_name,
            "samplers": samplers,
            "channels": channels,
        }));
    }
    report.animations = animations.len();

    let mut nodes: Vec<Value> = (0..n)
        .map(|k| {
            let t = bind[k].0.as_vec3();
            let mut node = json!({"name": format!("joint_{k}")});
            if t != glam::Vec3::ZERO {
                node["translation"] = json!([t.x, t.y, t.z]);
            }
            let children: Vec<usize> = (0..n).filter(|&c| skeleton.parent[c] == Some(k)).collect();
            if !children.is_empty() {
                node["children"] = json!(children);
            }
            node
        })
        .collect();
    nodes.push(json!({"name": name, "mesh": 0, "skin": 0}));
    let roots: Vec<usize> = (0..n).filter(|&k| skeleton.parent[k].is_none()).collect();
    let mut scene_nodes = roots.clone();
    scene_nodes.push(n);
    let mut skin = json!({
        "name": format!("{name}_skin"),
        "joints": (0..n).collect::<Vec<_>>(),
        "inverseBindMatrices": ibm,
    });
    if let [root] = roots[..] {
        skin["skeleton"] = json!(root);
    }

    while bin.data.len() % 4 != 0 {
        bin.data.push(0);
    }
    let mut root = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("skinlod-gltf ", env!("CARGO_PKG_VERSION")),
        },
        "scene": 0,
        "scenes": [{"name": name, "nodes": scene_nodes}],
        "nodes": nodes,
        "meshes": [{"name": name, "primitives": primitives}],
        "skins": [skin],
        "accessors": bin.accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.data.len()}],
    });
    if !animations.is_empty() {
        root["animations"] = json!(animations);
    }
    let json = serde_json::to_vec(&root)
        .map_err(|e| ErrorKind::Output(format!("cannot serialise the document: {e}")))?;
    if json.len() as u64 + bin.data.len() as u64 + 64 > u32::MAX as u64 {
        return Err(ErrorKind::Output(format!(
            "the result ({} bytes) exceeds the 4 GiB limit of a .glb",
            json.len() + bin.data.len()
        )));
    }
    Ok((write_glb(&json, &bin.data), report))
}
