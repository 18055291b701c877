//! Animation sampling, the node hierarchy, skin matrices and the choice of example poses.

use crate::doc::Doc;
use crate::error::{ErrorKind, GltfError, KResult};
use crate::import::{Asset, Part, PartKind};
use glam::{DAffine3, DMat3, DMat4, DQuat, DVec3};
use gltf::json;
use json::animation::{Interpolation, Property};
use json::validation::Checked;
use skinlod::rng::SplitMix64;
use skinlod::{Pose, PoseSet};
use std::collections::HashSet;

/// Which animation to sample: by name, or by index in the document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ClipSelector {
    /// The animation with this name; if none has it and the text is a number, that index.
    Name(String),
    /// The animation at this index.
    Index(usize),
}

impl std::fmt::Display for ClipSelector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClipSelector::Name(n) => write!(f, "'{n}'"),
            ClipSelector::Index(i) => write!(f, "index {i}"),
        }
    }
}

impl From<&str> for ClipSelector {
    fn from(s: &str) -> Self {
        ClipSelector::Name(s.to_string())
    }
}

/// How [`sample_poses`] turns the file's animations into example and held-out poses.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseOptions {
    /// Frames sampled uniformly over each clip, both ends included (also the number of
    /// generated poses for a file without usable animation).
    pub frames_per_clip: usize,
    /// Clips to sample; `None` = all.
    pub clips: Option<Vec<ClipSelector>>,
    /// Number of fit (example) poses, the bind pose included.
    pub fit_count: usize,
    /// Fit to the bind pose and every distinct sampled frame, holding none out.
    pub all_frames_fit: bool,
    /// Largest joint rotation of generated poses, in degrees.
    pub synthetic_angle_deg: f64,
    /// At most this many held-out poses, picked evenly from the left-over frames in clip
    /// order (`None` = all). Every held-out pose costs a full surface-distance evaluation,
    /// and a file with 14 clips has hundreds of frames.
    pub max_heldout: Option<usize>,
}

impl Default for PoseOptions {
    fn default() -> Self {
        PoseOptions {
            frames_per_clip: 30,
            clips: None,
            fit_count: 8,
            all_frames_fit: false,
            synthetic_angle_deg: 35.0,
            max_heldout: Some(32),
        }
    }
}

/// Where one pose of [`SampledPoses`] came from, exactly (the labels round the time).
///
/// A [`PoseSource::Frame`] can be re-created in the scene of this file or of another file
/// with the same clip, e.g. with [`ScenePoser::pose`](crate::ScenePoser::pose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PoseSource {
    /// The bind pose: every skin matrix the identity.
    Bind,
    /// Animation `clip` (an index into the document's animations) at `time` seconds.
    Frame {
        /// Index of the animation in the document.
        clip: usize,
        /// Time in seconds, in the clip's own time line (not shifted to start at zero).
        time: f64,
    },
    /// The `n`-th pose generated from the skeleton (see [`sample_poses`]).
    Generated(usize),
}

/// The result of [`sample_poses`]: poses for one part plus where each came from.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledPoses {
    /// Fit poses (bind pose first) and held-out poses.
    pub poses: PoseSet,
    /// One label per fit pose (`bind`, `'Walk' t=0.333s`, `generated 4`).
    pub fit_labels: Vec<String>,
    /// One label per held-out pose.
    pub heldout_labels: Vec<String>,
    /// One source per fit pose, parallel to `fit_labels`.
    pub fit_sources: Vec<PoseSource>,
    /// One source per held-out pose, parallel to `heldout_labels`.
    pub heldout_sources: Vec<PoseSource>,
    /// Human-readable remarks: generated poses, missing clips, normalisation.
    pub notes: Vec<String>,
    /// True when some poses were generated rather than taken from animations.
    pub synthetic: bool,
    /// The constant `G` that every skin matrix was left-multiplied with `G^-1` (see
    /// [`sample_poses`]).
    pub normalization: DAffine3,
}

/// Minimum number of distinct animated poses below which generated poses are added.
const MIN_ANIMATED_POSES: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Trs {
    t: DVec3,
    r: DQuat,
    s: DVec3,
}

impl Trs {
    fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.s, self.r, self.t)
    }
}

#[derive(Clone, Copy, Debug)]
enum Local {
    Matrix(DMat4),
    Trs(Trs),
}

impl Local {
    fn matrix(&self) -> DMat4 {
        match self {
            Local::Matrix(m) => *m,
            Local::Trs(t) => t.matrix(),
        }
    }

    fn trs(&self) -> Trs {
        match self {
            Local::Trs(t) => *t,
            Local::Matrix(m) => {
                let (s, r, t) = m.to_scale_rotation_translation();
                let ok = s.is_finite() && r.is_finite() && t.is_finite();
                if ok {
                    Trs { t, r, s }
                } else {
                    Trs {
                        t: m.w_axis.truncate(),
                        r: DQuat::IDENTITY,
                        s: DVec3::ONE,
                    }
                }
            }
        }
    }
}

/// The node hierarchy: parents, an order with parents first, and rest transforms.
pub(crate) struct Hierarchy {
    pub(crate) parents: Vec<Option<usize>>,
    order: Vec<usize>,
    rest: Vec<Local>,
}

impl Hierarchy {
    pub(crate) fn new(root: &json::Root) -> KResult<Hierarchy> {
        let n = root.nodes.len();
        let mut parents = vec![None; n];
        for (i, node) in root.nodes.iter().enumerate() {
            for c in node.children.iter().flatten() {
                let c = c.value();
                if c >= n {
                    return Err(ErrorKind::Invalid(format!(
                        "node {i} has child {c}, which does not exist"
                    )));
                }
                if let Some(p) = parents[c] {
                    return Err(ErrorKind::Invalid(format!(
                        "node {c} has two parents ({p} and {i}); glTF nodes form a forest"
                    )));
                }
                parents[c] = Some(i);
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut stack: Vec<usize> = (0..n).rev().filter(|&i| parents[i].is_none()).collect();
        while let Some(i) = stack.pop() {
            order.push(i);
            for c in root.nodes[i].children.iter().flatten().rev() {
                stack.push(c.value());
            }
        }
        if order.len() != n {
            return Err(ErrorKind::Invalid(
                "the node hierarchy has a cycle".to_string(),
            ));
        }
        let rest = root
            .nodes
            .iter()
            .map(|node| match node.matrix {
                Some(m) => Local::Matrix(DMat4::from_cols_array(&m.map(f64::from))),
                None => {
                    let t = node.translation.unwrap_or([0.0; 3]).map(f64::from);
                    let r = node.rotation.map(|q| q.0).unwrap_or([0.0, 0.0, 0.0, 1.0]);
                    let s = node.scale.unwrap_or([1.0; 3]).map(f64::from);
                    let q = DQuat::from_xyzw(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64);
                    Local::Trs(Trs {
                        t: DVec3::from_array(t),
                        r: if q.length_squared() > 0.0 {
                            q.normalize()
                        } else {
                            DQuat::IDENTITY
                        },
                        s: DVec3::from_array(s),
                    })
                }
            })
            .collect();
        Ok(Hierarchy {
            parents,
            order,
            rest,
        })
    }

    /// World matrices of every node with `clip` applied at time `t` (`None` = rest pose).
    pub(crate) fn world_at(&self, clip: Option<&Clip>, t: f64) -> Vec<DMat4> {
        let mut locals = self.rest.clone();
        if let Some(c) = clip {
            apply_clip(c, t, &mut locals);
        }
        self.world(&locals)
    }

    fn world(&self, locals: &[Local]) -> Vec<DMat4> {
        let mut world = vec![DMat4::IDENTITY; locals.len()];
        for &i in &self.order {
            let local = locals[i].matrix();
            world[i] = match self.parents[i] {
                Some(p) => world[p] * local,
                None => local,
            };
        }
        world
    }
}

#[derive(Clone, Debug)]
struct Channel {
    node: usize,
    property: Property,
    interpolation: Interpolation,
    times: Vec<f64>,
    values: Vec<f64>,
    comps: usize,
}

#[derive(Clone, Debug)]
pub(crate) struct Clip {
    pub(crate) name: String,
    channels: Vec<Channel>,
    pub(crate) start: f64,
    pub(crate) end: f64,
}

impl Clip {
    /// The `n` times [`sample_poses`] samples: uniform from start to end, both included.
    pub(crate) fn sample_times(&self, n: usize) -> Vec<f64> {
        let n = n.max(1);
        (0..n)
            .map(|i| {
                if n == 1 {
                    self.start
                } else {
                    self.start + (self.end - self.start) * i as f64 / (n - 1) as f64
                }
            })
            .collect()
    }

    /// Every keyframe time of every node channel, sorted, exact duplicates removed.
    pub(crate) fn keyframe_times(&self) -> Vec<f64> {
        let mut t: Vec<f64> = self
            .channels
            .iter()
            .flat_map(|c| c.times.iter().copied())
            .collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        if t.is_empty() {
            t.push(self.start);
        }
        t
    }
}

pub(crate) fn load_clip(doc: &Doc, a: usize) -> KResult<Clip> {
    let anim = &doc.root.animations[a];
    let name = anim
        .name
        .clone()
        .unwrap_or_else(|| format!("animation {a}"));
    let mut channels = Vec::new();
    let (mut start, mut end) = (f64::INFINITY, f64::NEG_INFINITY);
    for (c, ch) in anim.channels.iter().enumerate() {
        let ctx = format!("animation {a} '{name}', channel {c}");
        let property = match ch.target.path {
            Checked::Valid(Property::MorphTargetWeights) => continue,
            Checked::Valid(p) => p,
            Checked::Invalid => {
                return Err(ErrorKind::Animation(format!("{ctx}: invalid target path")))
            }
        };
        let node = ch.target.node.value();
        if node >= doc.root.nodes.len() {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: targets node {node}, which does not exist"
            )));
        }
        let Some(sampler) = anim.samplers.get(ch.sampler.value()) else {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: sampler {} does not exist",
                ch.sampler.value()
            )));
        };
        let interpolation = match sampler.interpolation {
            Checked::Valid(i) => i,
            Checked::Invalid => {
                return Err(ErrorKind::Animation(format!(
                    "{ctx}: invalid interpolation"
                )))
            }
        };
        let input = doc.read_accessor(sampler.input.value(), true, &format!("{ctx}, input"))?;
        let output = doc.read_accessor(sampler.output.value(), true, &format!("{ctx}, output"))?;
        let comps = if property == Property::Rotation { 4 } else { 3 };
        if input.comps != 1 || output.comps != comps {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: input must be SCALAR and output {} for {property:?}",
                if comps == 4 { "VEC4" } else { "VEC3" }
            )));
        }
        let per_key = if interpolation == Interpolation::CubicSpline {
            3
        } else {
            1
        };
        if input.count == 0 || output.count != input.count * per_key {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: {} keyframe times but {} output values (expected {} for {interpolation:?})",
                input.count,
                output.count,
                input.count * per_key
            )));
        }
        if input.values.iter().any(|t| !t.is_finite())
            || output.values.iter().any(|v| !v.is_finite())
        {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: keyframe times or values are not finite"
            )));
        }
        if input.values.windows(2).any(|w| w[1] < w[0]) {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: keyframe times are not increasing"
            )));
        }
        start = start.min(input.values[0]);
        end = end.max(input.values[input.count - 1]);
        channels.push(Channel {
            node,
            property,
            interpolation,
            times: input.values,
            values: output.values,
            comps,
        });
    }
    if channels.is_empty() {
        start = 0.0;
        end = 0.0;
    }
    Ok(Clip {
        name,
        channels,
        start,
        end,
    })
}

impl Channel {
    /// The channel's value at time `t` (glTF Appendix C), clamped outside the key range.
    fn sample(&self, t: f64) -> [f64; 4] {
        let k = self.times.len();
        let c = self.comps;
        let cubic = self.interpolation == Interpolation::CubicSpline;
        // Value j of key i: cubic samplers store (in-tangent, value, out-tangent) per key.
        let key = |i: usize, part: usize| -> [f64; 4] {
            let base = if cubic { (3 * i + part) * c } else { i * c };
            let mut v = [0.0; 4];
            v[..c].copy_from_slice(&self.values[base..base + c]);
            v
        };
        if t <= self.times[0] || k == 1 {
            return self.finish(key(0, 1));
        }
        if t >= self.times[k - 1] {
            return self.finish(key(k - 1, 1));
        }
        let i = self
            .times
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(k - 2);
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let dt = t1 - t0;
        let s = if dt > 0.0 {
            ((t - t0) / dt).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let v = match self.interpolation {
            Interpolation::Step => key(i, 1),
            Interpolation::Linear => {
                let (a, b) = (key(i, 1), key(i + 1, 1));
                if self.property == Property::Rotation {
                    let qa = DQuat::from_array(a).normalize();
                    let mut qb = DQuat::from_array(b).normalize();
                    if qa.dot(qb) < 0.0 {
                        qb = -qb;
                    }
                    qa.slerp(qb, s).to_array()
                } else {
                    std::array::from_fn(|j| a[j] + (b[j] - a[j]) * s)
                }
            }
            Interpolation::CubicSpline => {
                let (v0, b0) = (key(i, 1), key(i, 2));
                let (a1, v1) = (key(i + 1, 0), key(i + 1, 1));
                let s2 = s * s;
                let s3 = s2 * s;
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                // Tangents are stored per unit time and scale with the key interval.
                std::array::from_fn(|j| {
                    h00 * v0[j] + h10 * dt * b0[j] + h01 * v1[j] + h11 * dt * a1[j]
                })
            }
        };
        self.finish(v)
    }

    fn finish(&self, v: [f64; 4]) -> [f64; 4] {
        if self.property == Property::Rotation {
            let q = DQuat::from_array(v);
            if q.length_squared() > 0.0 {
                return q.normalize().to_array();
            }
            return DQuat::IDENTITY.to_array();
        }
        v
    }
}

fn apply_clip(clip: &Clip, t: f64, locals: &mut [Local]) {
    for ch in &clip.channels {
        let v = ch.sample(t);
        let mut trs = locals[ch.node].trs();
        match ch.property {
            Property::Translation => trs.t = DVec3::new(v[0], v[1], v[2]),
            Property::Rotation => trs.r = DQuat::from_array(v),
            Property::Scale => trs.s = DVec3::new(v[0], v[1], v[2]),
            Property::MorphTargetWeights => {}
        }
        locals[ch.node] = Local::Trs(trs);
    }
}

/// The bones of a part: the node of each and its inverse bind matrix.
struct Bones {
    nodes: Vec<Option<usize>>,
    ibm: Vec<DMat4>,
    /// Nearest ancestor that is also a bone, per bone.
    parent_bone: Vec<Option<usize>>,
    weighted: Vec<usize>,
}

/// The joint nodes of skin `skin` and their inverse bind matrices (identity by default),
/// every index checked; `ctx` names who uses the skin in messages.
pub(crate) fn skin_joints(doc: &Doc, skin: usize, ctx: &str) -> KResult<(Vec<usize>, Vec<DMat4>)> {
    let s = doc
        .root
        .skins
        .get(skin)
        .ok_or_else(|| ErrorKind::Invalid(format!("{ctx}: skin {skin} does not exist")))?;
    let nodes: Vec<usize> = s.joints.iter().map(|j| j.value()).collect();
    for j in &nodes {
        if *j >= doc.root.nodes.len() {
            return Err(ErrorKind::Invalid(format!(
                "{ctx}: skin {skin} lists joint node {j}, which does not exist"
            )));
        }
    }
    let ibm = match s.inverse_bind_matrices {
        Some(a) => {
            let d = doc.read_accessor(
                a.value(),
                true,
                &format!("skin {skin}, inverseBindMatrices"),
            )?;
            if d.comps != 16 || d.count < nodes.len() {
                return Err(ErrorKind::Invalid(format!(
                    "skin {skin}: inverseBindMatrices must be {} MAT4, found {} elements of {} components",
                    nodes.len(),
                    d.count,
                    d.comps
                )));
            }
            (0..nodes.len())
                .map(|k| DMat4::from_cols_slice(d.get(k)))
                .collect()
        }
        None => vec![DMat4::IDENTITY; nodes.len()],
    };
    Ok((nodes, ibm))
}

fn part_bones(doc: &Doc, part: &Part, h: &Hierarchy) -> KResult<Bones> {
    let ctx = format!("mesh {} '{}'", part.mesh_index, part.name);
    let (nodes, ibm) = match part.kind {
        PartKind::Skinned { skin, .. } => {
            let (nodes, ibm) = skin_joints(doc, skin, &ctx)?;
            (nodes.into_iter().map(Some).collect(), ibm)
        }
        PartKind::Rigid { node } => (vec![node], vec![DMat4::IDENTITY]),
    };
    let bone_of: std::collections::HashMap<usize, usize> = nodes
        .iter()
        .enumerate()
        .filter_map(|(k, n)| n.map(|n| (n, k)))
        .collect();
    let parent_bone = nodes
        .iter()
        .map(|n| {
            let mut cur = n.and_then(|n| h.parents[n]);
            let mut guard = 0;
            while let Some(p) = cur {
                if let Some(&k) = bone_of.get(&p) {
                    return Some(k);
                }
                cur = h.parents[p];
                guard += 1;
                if guard > h.parents.len() {
                    break;
                }
            }
            None
        })
        .collect();
    let mut weighted: Vec<usize> = part
        .mesh
        .influences
        .iter()
        .flat_map(|i| i.0.iter().map(|p| p.0 as usize))
        .collect::<HashSet<_>>()
        .into_iter()
        .filter(|&k| k < nodes.len())
        .collect();
    weighted.sort_unstable();
    Ok(Bones {
        nodes,
        ibm,
        parent_bone,
        weighted,
    })
}

fn skin_matrices(bones: &Bones, world: &[DMat4]) -> Vec<DAffine3> {
    bones
        .nodes
        .iter()
        .zip(&bones.ibm)
        .map(|(n, ibm)| match n {
            Some(n) => DAffine3::from_mat4(world[*n] * *ibm),
            None => DAffine3::IDENTITY,
        })
        .collect()
}

fn rotation_of(m: DMat3) -> DQuat {
    let x = m.x_axis.normalize_or_zero();
    let y0 = m.y_axis - x * x.dot(m.y_axis);
    let y = y0.normalize_or_zero();
    if x == DVec3::ZERO || y == DVec3::ZERO {
        return DQuat::IDENTITY;
    }
    let z = x.cross(y);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize()
}

/// True when `s` is a rotation times a uniform scale (plus translation).
fn is_similarity(s: &DAffine3) -> bool {
    let m = s.matrix3;
    let g = m.transpose() * m;
    let d = (g.x_axis.x + g.y_axis.y + g.z_axis.z) / 3.0;
    d > 0.0
        && (g - DMat3::from_diagonal(DVec3::splat(d)))
            .abs()
            .to_cols_array()
            .iter()
            .all(|&x| x < 1e-6 * d)
}

fn quat_angle(a: DQuat, b: DQuat) -> f64 {
    2.0 * a.dot(b).abs().min(1.0).acos()
}

/// Articulation of a pose: each weighted bone's rotation relative to its parent bone.
fn articulation(bones: &Bones, skin: &[DAffine3]) -> Vec<DQuat> {
    bones
        .weighted
        .iter()
        .map(|&k| {
            let r = rotation_of(skin[k].matrix3);
            match bones.parent_bone[k] {
                Some(p) => rotation_of(skin[p].matrix3).inverse() * r,
                None => r,
            }
        })
        .collect()
}

fn pose_distance(a: &[DQuat], b: &[DQuat]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| quat_angle(x, y)).sum()
}

fn same_pose(a: &[DAffine3], b: &[DAffine3], weighted: &[usize], scale: f64) -> bool {
    weighted.iter().all(|&k| {
        let (x, y) = (&a[k], &b[k]);
        (x.matrix3 - y.matrix3)
            .abs()
            .to_cols_array()
            .iter()
            .all(|&d| d < 1e-6)
            && (x.translation - y.translation).abs().max_element() < 1e-6 * scale
    })
}

fn bbox_diagonal(part: &Part) -> f64 {
    let d = skinlod::collapse::bbox_diagonal(&part.mesh.positions);
    if d.is_finite() && d > 0.0 {
        d
    } else {
        1.0
    }
}

/// The constant left factor `G` removed from all poses (see [`sample_poses`]).
fn normalization(part: &Part, bones: &Bones, rest: &[DAffine3], diag: f64) -> (DAffine3, String) {
    if part.is_rigid() {
        let g = rest[0];
        if g.matrix3.determinant().abs() > 1e-30 && g.is_finite() {
            return (g, "poses are relative to the node's rest transform".into());
        }
        return (
            DAffine3::IDENTITY,
            "the node's rest transform is singular".into(),
        );
    }
    let Some(&k0) = bones.weighted.first() else {
        return (DAffine3::IDENTITY, "no weighted bones".into());
    };
    let g = rest[k0];
    if g.matrix3.determinant().abs() > 1e-30 && g.is_finite() {
        let gi = g.inverse();
        let rest_is_bind = bones.weighted.iter().all(|&k| {
            let m = gi * rest[k];
            (m.matrix3 - DMat3::IDENTITY)
                .abs()
                .to_cols_array()
                .iter()
                .all(|&d| d < 1e-4)
                && m.translation.abs().max_element() < 1e-4 * diag
        });
        if rest_is_bind {
            return (
                g,
                "the rest pose equals the bind pose up to one transform, which is factored out"
                    .into(),
            );
        }
    }
    let mut scales: Vec<f64> = bones
        .weighted
        .iter()
        .map(|&k| rest[k].matrix3.determinant().abs().cbrt())
        .filter(|s| s.is_finite() && *s > 0.0)
        .collect();
    scales.sort_by(f64::total_cmp);
    match scales.get(scales.len() / 2) {
        Some(&s) => (
            DAffine3::from_scale(DVec3::splat(s)),
            format!(
                "the rest pose differs from the bind pose; poses are rescaled by 1/{s:.6} to bind-space units"
            ),
        ),
        None => (DAffine3::IDENTITY, "rest skin matrices are singular".into()),
    }
}

/// A uniformly random unit vector (for generated poses' rotation axes).
fn unit_vector(rng: &mut SplitMix64) -> DVec3 {
    let z = 2.0 * rng.unit() - 1.0;
    let a = std::f64::consts::TAU * rng.unit();
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * a.cos(), r * a.sin(), z)
}

pub(crate) fn resolve_clips(doc: &Doc, sel: &Option<Vec<ClipSelector>>) -> KResult<Vec<usize>> {
    let n = doc.root.animations.len();
    let Some(sel) = sel else {
        return Ok((0..n).collect());
    };
    let names: Vec<String> = doc
        .root
        .animations
        .iter()
        .enumerate()
        .map(|(i, a)| a.name.clone().unwrap_or_else(|| format!("animation {i}")))
        .collect();
    let mut out = Vec::new();
    for s in sel {
        let idx = match s {
            ClipSelector::Index(i) => Some(*i).filter(|&i| i < n),
            ClipSelector::Name(name) => names
                .iter()
                .position(|x| x == name)
                .or_else(|| name.trim().parse::<usize>().ok().filter(|&i| i < n)),
        };
        match idx {
            Some(i) => {
                if !out.contains(&i) {
                    out.push(i)
                }
            }
            None => {
                return Err(ErrorKind::Animation(format!(
                    "no clip {s}; the file has {}",
                    if names.is_empty() {
                        "no animations".to_string()
                    } else {
                        format!("[{}]", names.join(", "))
                    }
                )))
            }
        }
    }
    Ok(out)
}

/// Samples the part's poses from the file's animations and picks the example poses.
///
/// * Every selected clip is sampled at `frames_per_clip` uniformly spaced times from its
///   first to its last keyframe. Node TRS channels are evaluated per glTF Appendix C
///   (LINEAR with shortest-path slerp for rotations, STEP, CUBICSPLINE with tangents scaled
///   by the key interval; values are clamped outside the key range); `weights` channels do
///   not move bones and are ignored. Untargeted nodes keep their rest (node) transform.
/// * A skinned part's skin matrices are `S_k = G^-1 world(joint_k) IBM_k` (IBM default
///   identity). `G` is one constant per part: when the rest pose equals the bind pose up to
///   a single transform (a Z-up root rotation, a Mixamo 0.01 scale) `G` is that transform, so
///   the rest pose is the bind pose exactly; otherwise `G` is the median uniform scale of the
///   rest skin matrices, so that every pose lives in bind-space units. `G` changes no shape
///   (all poses are congruent up to one similarity), but without it the bind pose's quadrics
///   would be 10^8 times larger or smaller than the animated ones in a Mixamo file.
/// * A rigid part has one bone whose matrix is `world_rest(node)^-1 world(node)`. When every
///   frame moves it by a rotation and uniform scale only (the usual case), no frame changes
///   its relative error, so only the bind pose is returned (with a note).
/// * Frames equal to the bind pose or to an earlier frame are dropped. The fit poses are the
///   bind pose (always first) plus `fit_count - 1` frames picked by farthest-point sampling,
///   where the distance between poses is the sum over weighted bones of the rotation angle
///   between their parent-relative rotations; ties go to the earlier frame, so the choice is
///   deterministic. The remaining frames are held out, at most `max_heldout` of them, evenly
///   spaced in clip order. With `all_frames_fit` every frame is a fit pose and none is held
///   out.
/// * If the animations give a skinned part fewer than 4 distinct poses (no animation at all,
///   or a 2-frame clip), `frames_per_clip` poses are generated from the skeleton: every joint
///   of the skin gets its rest rotation times a deterministic pseudo-random rotation of up to
///   `synthetic_angle_deg` around a random axis. The result says so in `notes` and
///   `synthetic`. Rigid parts never get generated poses.
pub fn sample_poses(
    asset: &Asset,
    part: usize,
    options: &PoseOptions,
) -> Result<SampledPoses, GltfError> {
    let inner = || {
        let p = asset.parts.get(part).ok_or_else(|| {
            ErrorKind::Invalid(format!(
                "part {part} does not exist (the asset has {})",
                asset.parts.len()
            ))
        })?;
        sample_inner(asset, p, options)
    };
    inner().map_err(|k| GltfError::new(&asset.path, k))
}

/// [`sample_poses`] for a part built from the asset's document but not one of its
/// [`Asset::parts`]: the welded meshes of a [`crate::JoinedParts`] share one set of poses.
pub fn sample_poses_of(
    asset: &Asset,
    part: &Part,
    options: &PoseOptions,
) -> Result<SampledPoses, GltfError> {
    sample_inner(asset, part, options).map_err(|k| GltfError::new(&asset.path, k))
}

fn sample_inner(asset: &Asset, part: &Part, options: &PoseOptions) -> KResult<SampledPoses> {
    let doc = &asset.doc;
    let h = Hierarchy::new(&doc.root)?;
    let bones = part_bones(doc, part, &h)?;
    let bone_count = part.mesh.bone_count;
    let diag = bbox_diagonal(part);
    let rest_world = h.world(&h.rest);
    let rest_skin = skin_matrices(&bones, &rest_world);
    let (g, gnote) = normalization(part, &bones, &rest_skin, diag);
    let gi = g.inverse();
    let normalize = |s: Vec<DAffine3>| -> Vec<DAffine3> {
        let mut out: Vec<DAffine3> = s.into_iter().map(|m| gi * m).collect();
        out.resize(bone_count, DAffine3::IDENTITY);
        out
    };
    if let Some(k) = rest_skin.iter().position(|m| !m.is_finite()) {
        return Err(ErrorKind::Invalid(format!(
            "mesh {} '{}': the rest pose gives bone {k} a non-finite skin matrix (check node transforms and inverseBindMatrices)",
            part.mesh_index, part.name
        )));
    }
    let mut notes = vec![gnote];
    let bind = Pose::bind(bone_count);

    // Candidates: ((label, source), skin matrices).
    type Cand = ((String, PoseSource), Vec<DAffine3>);
    let mut cands: Vec<Cand> = Vec::new();
    let mut non_finite = 0usize;
    let mut push = |label: (String, PoseSource), skin: Vec<DAffine3>, cands: &mut Vec<Cand>| {
        if skin.iter().any(|m| !m.is_finite()) {
            non_finite += 1;
            return;
        }
        if same_pose(&skin, &bind.skin, &bones.weighted, diag) {
            return;
        }
        if cands
            .iter()
            .any(|(_, s)| same_pose(s, &skin, &bones.weighted, diag))
        {
            return;
        }
        cands.push((label, skin));
    };
    let moving = bones.nodes.iter().any(Option::is_some);
    if moving {
        for a in resolve_clips(doc, &options.clips)? {
            let clip = load_clip(doc, a)?;
            for t in clip.sample_times(options.frames_per_clip) {
                let mut locals = h.rest.clone();
                apply_clip(&clip, t, &mut locals);
                let skin = normalize(skin_matrices(&bones, &h.world(&locals)));
                let source = PoseSource::Frame { clip: a, time: t };
                push(
                    (format!("'{}' t={t:.3}s", clip.name), source),
                    skin,
                    &mut cands,
                );
            }
        }
    }
    if part.is_rigid() && !cands.is_empty() {
        let similar = cands.iter().all(|(_, s)| is_similarity(&s[0]));
        if similar {
            notes.push(format!(
                "{} poses move this rigid part only rigidly (or with uniform scale), which changes no relative error; only the bind pose is used",
                cands.len()
            ));
            cands.clear();
        }
    }
    let mut synthetic = false;
    if !part.is_rigid() && cands.len() < MIN_ANIMATED_POSES {
        let found = cands.len();
        let seed = bones
            .nodes
            .iter()
            .flatten()
            .fold(0x005E_ED0F_5C1D_u64, |acc, &n| {
                acc.rotate_left(7) ^ n as u64
            });
        let mut rng = SplitMix64(seed);
        let max = options.synthetic_angle_deg.to_radians();
        let count = options.frames_per_clip.max(1);
        for i in 0..count {
            let mut locals = h.rest.clone();
            for n in bones.nodes.iter().flatten() {
                let mut trs = locals[*n].trs();
                let axis = unit_vector(&mut rng);
                let angle = (2.0 * rng.unit() - 1.0) * max;
                trs.r = (trs.r * DQuat::from_axis_angle(axis, angle)).normalize();
                locals[*n] = Local::Trs(trs);
            }
            let skin = normalize(skin_matrices(&bones, &h.world(&locals)));
            push(
                (format!("generated {i}"), PoseSource::Generated(i)),
                skin,
                &mut cands,
            );
        }
        synthetic = true;
        notes.push(format!(
            "the selected animations give {found} distinct pose(s) for this part; {count} poses were generated from the skeleton (rest pose with random joint rotations up to {}°)",
            options.synthetic_angle_deg
        ));
    }

    if non_finite > 0 {
        notes.push(format!(
            "{non_finite} frames gave non-finite skin matrices and were skipped"
        ));
    }
    let arts: Vec<Vec<DQuat>> = cands.iter().map(|(_, s)| articulation(&bones, s)).collect();
    let bind_art = articulation(&bones, &bind.skin);
    let mut fit_idx: Vec<usize> = Vec::new();
    if options.all_frames_fit {
        fit_idx = (0..cands.len()).collect();
    } else {
        let mut mind: Vec<f64> = arts.iter().map(|a| pose_distance(a, &bind_art)).collect();
        let mut taken = vec![false; cands.len()];
        while fit_idx.len() + 1 < options.fit_count.max(1) {
            let mut best: Option<usize> = None;
            for i in 0..cands.len() {
                if !taken[i] && best.is_none_or(|b| mind[i] > mind[b]) {
                    best = Some(i);
                }
            }
            let Some(b) = best else { break };
            taken[b] = true;
            fit_idx.push(b);
            for i in 0..cands.len() {
                mind[i] = mind[i].min(pose_distance(&arts[i], &arts[b]));
            }
        }
    }
    let in_fit: HashSet<usize> = fit_idx.iter().copied().collect();
    let mut poses = PoseSet {
        fit: vec![bind],
        heldout: Vec::new(),
    };
    let mut fit_labels = vec!["bind".to_string()];
    let mut fit_sources = vec![PoseSource::Bind];
    let mut heldout_labels = Vec::new();
    let mut heldout_sources = Vec::new();
    for &i in &fit_idx {
        poses.fit.push(Pose {
            skin: cands[i].1.clone(),
        });
        fit_labels.push(cands[i].0 .0.clone());
        fit_sources.push(cands[i].0 .1);
    }
    let rest: Vec<usize> = (0..cands.len()).filter(|i| !in_fit.contains(i)).collect();
    let keep: Vec<usize> = match options.max_heldout {
        Some(m) if rest.len() > m => {
            // Evenly spaced over the left-over frames, so every clip stays represented.
            (0..m).map(|k| rest[k * rest.len() / m]).collect()
        }
        _ => rest,
    };
    let keep: HashSet<usize> = keep.into_iter().collect();
    let dropped = cands.len() - fit_idx.len() - keep.len();
    for (i, ((label, source), skin)) in cands.into_iter().enumerate() {
        if keep.contains(&i) {
            poses.heldout.push(Pose { skin });
            heldout_labels.push(label);
            heldout_sources.push(source);
        }
    }
    if dropped > 0 {
        notes.push(format!(
            "{dropped} further frames were not kept as held-out poses (max_heldout)"
        ));
    }
    if poses.heldout.is_empty() && !options.all_frames_fit {
        notes.push("no poses are left over for held-out evaluation".into());
    }
    Ok(SampledPoses {
        poses,
        fit_labels,
        heldout_labels,
        fit_sources,
        heldout_sources,
        notes,
        synthetic,
        normalization: g,
    })
}

/// The local translation, rotation and scale of `node` at time `t` of animation `clip`
/// (`None` = the rest pose), as sampled by [`sample_poses`].
pub fn node_trs_at(
    asset: &Asset,
    clip: Option<usize>,
    node: usize,
    t: f64,
) -> Result<(DVec3, DQuat, DVec3), GltfError> {
    let inner = || -> KResult<(DVec3, DQuat, DVec3)> {
        let h = Hierarchy::new(&asset.doc.root)?;
        if node >= h.rest.len() {
            return Err(ErrorKind::Invalid(format!("node {node} does not exist")));
        }
        let mut locals = h.rest.clone();
        if let Some(c) = clip {
            if c >= asset.doc.root.animations.len() {
                return Err(ErrorKind::Animation(format!("no animation {c}")));
            }
            apply_clip(&load_clip(&asset.doc, c)?, t, &mut locals);
        }
        let trs = locals[node].trs();
        Ok((trs.t, trs.r, trs.s))
    };
    inner().map_err(|k| GltfError::new(&asset.path, k))
}

/// The raw glTF skin matrices `world(joint_k) * IBM_k` of a part at time `t` of animation
/// `clip` (`None` = the rest pose), without the normalisation of [`sample_poses`].
pub fn skin_matrices_at(
    asset: &Asset,
    part: usize,
    clip: Option<usize>,
    t: f64,
) -> Result<Vec<DAffine3>, GltfError> {
    let inner = || -> KResult<Vec<DAffine3>> {
        let p = asset
            .parts
            .get(part)
            .ok_or_else(|| ErrorKind::Invalid(format!("part {part} does not exist")))?;
        let h = Hierarchy::new(&asset.doc.root)?;
        let bones = part_bones(&asset.doc, p, &h)?;
        let mut locals = h.rest.clone();
        if let Some(c) = clip {
            if c >= asset.doc.root.animations.len() {
                return Err(ErrorKind::Animation(format!("no animation {c}")));
            }
            apply_clip(&load_clip(&asset.doc, c)?, t, &mut locals);
        }
        Ok(skin_matrices(&bones, &h.world(&locals)))
    };
    inner().map_err(|k| GltfError::new(&asset.path, k))
}
