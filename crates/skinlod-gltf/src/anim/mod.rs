//! Animation: the node hierarchy ([`skeleton`]), clips and their sampling ([`clips`]), skin
//! matrices ([`skin`]), and the choice of fit and held-out poses, generated ones for files
//! without usable clips ([`poses`]).

mod clips;
mod poses;
mod skeleton;
mod skin;

pub(crate) use clips::{load_clip, resolve_clips, Clip};
pub(crate) use skeleton::Hierarchy;
pub(crate) use skin::skin_joints;

use crate::error::{ErrorKind, GltfError, KResult};
use crate::import::{Asset, Part};
use clips::apply_clip;
use glam::{DAffine3, DQuat, DVec3};
use skin::{part_bones, skin_matrices};
use skinlod::PoseSet;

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
        poses::sample_inner(asset, p, options)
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
    poses::sample_inner(asset, part, options).map_err(|k| GltfError::new(&asset.path, k))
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
        let h = asset.doc.hierarchy()?;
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
        let h = asset.doc.hierarchy()?;
        let bones = part_bones(&asset.doc, p, h)?;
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
