//! Choosing the example poses: candidate frames from the clips, generated poses for files
//! without usable ones, farthest-point sampling of the fit poses and the held-out rest.

use super::clips::{apply_clip, load_clip, resolve_clips};
use super::skeleton::{Hierarchy, Local};
use super::skin::{bbox_diagonal, normalization, part_bones, skin_matrices, Bones};
use super::{PoseOptions, PoseSource, SampledPoses};
use crate::doc::Doc;
use crate::error::{ErrorKind, KResult};
use crate::import::{Asset, Part};
use glam::{DAffine3, DMat3, DQuat, DVec3};
use skinlod::rng::SplitMix64;
use skinlod::{Pose, PoseSet};
use std::collections::HashSet;

/// Minimum number of distinct animated poses below which generated poses are added.
const MIN_ANIMATED_POSES: usize = 4;

/// The most frames a part's clips are sampled at in all. Every candidate frame is compared
/// with the distinct ones kept before it (and the fit poses are picked among them), so
/// their number must stay bounded: the time grew as the square of the clips (800 clips
/// at 30 frames each took 2 s, 2,000 tens of seconds). Past it, each clip gets fewer frames (at least 2, its ends), and past
/// 2 frames per clip, clips are taken evenly spaced; a note says so. 136 clips of 30 frames
/// fit.
pub(crate) const MAX_SAMPLED_FRAMES: usize = 4096;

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

/// A uniformly random unit vector (for generated poses' rotation axes).
fn unit_vector(rng: &mut SplitMix64) -> DVec3 {
    let z = 2.0 * rng.unit() - 1.0;
    let a = std::f64::consts::TAU * rng.unit();
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * a.cos(), r * a.sin(), z)
}

/// Skin matrices `S_k = G^-1 world(joint_k) IBM_k` of one pose, padded with identities to
/// the mesh's bone count.
struct Normalizer {
    gi: DAffine3,
    bone_count: usize,
}

impl Normalizer {
    fn apply(&self, s: Vec<DAffine3>) -> Vec<DAffine3> {
        let mut out: Vec<DAffine3> = s.into_iter().map(|m| self.gi * m).collect();
        out.resize(self.bone_count, DAffine3::IDENTITY);
        out
    }
}

/// A candidate pose: its (label, source) and skin matrices.
type Cand = ((String, PoseSource), Vec<DAffine3>);

/// The distinct candidate poses, in the order found.
struct Candidates<'a> {
    list: Vec<Cand>,
    /// Poses skipped for non-finite skin matrices.
    non_finite: usize,
    bind: &'a [DAffine3],
    weighted: &'a [usize],
    diag: f64,
}

impl Candidates<'_> {
    /// Keeps `skin` unless it is non-finite, the bind pose, or a pose already kept.
    fn offer(&mut self, label: (String, PoseSource), skin: Vec<DAffine3>) {
        if skin.iter().any(|m| !m.is_finite()) {
            self.non_finite += 1;
            return;
        }
        if same_pose(&skin, self.bind, self.weighted, self.diag) {
            return;
        }
        if self
            .list
            .iter()
            .any(|(_, s)| same_pose(s, &skin, self.weighted, self.diag))
        {
            return;
        }
        self.list.push((label, skin));
    }
}

/// [`crate::sample_poses`]'s steps: the part's bones and normalisation, candidate frames
/// from the clips, generated poses when they are too few, then the fit / held-out split.
pub(super) fn sample_inner(
    asset: &Asset,
    part: &Part,
    options: &PoseOptions,
) -> KResult<SampledPoses> {
    let doc = &asset.doc;
    let h = doc.hierarchy()?;
    let bones = part_bones(doc, part, h)?;
    let bone_count = part.mesh.bone_count;
    let diag = bbox_diagonal(part);
    let rest_skin = skin_matrices(&bones, &h.rest_world);
    let (g, gnote) = normalization(part, &bones, &rest_skin, diag);
    let normalizer = Normalizer {
        gi: g.inverse(),
        bone_count,
    };
    if let Some(k) = rest_skin.iter().position(|m| !m.is_finite()) {
        return Err(ErrorKind::Invalid(format!(
            "mesh {} '{}': the rest pose gives bone {k} a non-finite skin matrix (check node transforms and inverseBindMatrices)",
            part.mesh_index, part.name
        )));
    }
    let mut notes = vec![gnote];
    let bind = Pose::bind(bone_count);
    let mut cands = Candidates {
        list: Vec::new(),
        non_finite: 0,
        bind: &bind.skin,
        weighted: &bones.weighted,
        diag,
    };
    let moving = bones.nodes.iter().any(Option::is_some);
    if moving {
        sample_clips(doc, h, &bones, options, &normalizer, &mut cands, &mut notes)?;
    }
    if part.is_rigid() && !cands.list.is_empty() {
        let similar = cands.list.iter().all(|(_, s)| is_similarity(&s[0]));
        if similar {
            notes.push(format!(
                "{} poses move this rigid part only rigidly (or with uniform scale), which changes no relative error; only the bind pose is used",
                cands.list.len()
            ));
            cands.list.clear();
        }
    }
    let mut synthetic = false;
    if !part.is_rigid() && cands.list.len() < MIN_ANIMATED_POSES {
        let found = cands.list.len();
        let count = generate_poses(h, &bones, options, &normalizer, &mut cands);
        synthetic = true;
        notes.push(format!(
            "the selected animations give {found} distinct pose(s) for this part; {count} poses were generated from the skeleton (rest pose with random joint rotations up to {}°)",
            options.synthetic_angle_deg
        ));
    }
    if cands.non_finite > 0 {
        notes.push(format!(
            "{} frames gave non-finite skin matrices and were skipped",
            cands.non_finite
        ));
    }
    let cands = cands.list;
    let fit_idx = choose_fit(&bones, &cands, &bind, options);
    let mut out = split_poses(bind, cands, &fit_idx, options, &mut notes);
    out.notes = notes;
    out.synthetic = synthetic;
    out.normalization = g;
    Ok(out)
}

/// `e`, the error of clip `a`, with a hint that the other `selected` clips can be sampled
/// without it (one broken clip need not refuse a file of many).
fn with_other_clips(e: ErrorKind, a: usize, selected: &[usize]) -> ErrorKind {
    let others: Vec<String> = selected
        .iter()
        .filter(|&&c| c != a)
        .map(|c| c.to_string())
        .collect();
    if others.is_empty() {
        return e;
    }
    let hint = |m: String| {
        format!(
            "{m}; to sample the other clips without it, select them: --clips {} (Python: clips=[{}])",
            others.join(","),
            others
                .iter()
                .map(|c| format!("\"{c}\""))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    match e {
        ErrorKind::Animation(m) => ErrorKind::Animation(hint(m)),
        ErrorKind::OutOfRange(m) => ErrorKind::OutOfRange(hint(m)),
        ErrorKind::Invalid(m) => ErrorKind::Invalid(hint(m)),
        ErrorKind::MissingData(m) => ErrorKind::MissingData(hint(m)),
        other => other,
    }
}

/// Offers every sampled frame of the selected clips.
fn sample_clips(
    doc: &Doc,
    h: &Hierarchy,
    bones: &Bones,
    options: &PoseOptions,
    normalizer: &Normalizer,
    cands: &mut Candidates,
    notes: &mut Vec<String>,
) -> KResult<()> {
    let selected = resolve_clips(doc, &options.clips)?;
    let (clips, frames) = frame_budget(&selected, options.frames_per_clip);
    if clips.len() < selected.len() || frames < options.frames_per_clip {
        let which = if clips.len() == selected.len() {
            "every clip".to_string()
        } else {
            format!("{} of them, evenly spaced,", clips.len())
        };
        notes.push(format!(
            "{} clips x {} frames is more than the {MAX_SAMPLED_FRAMES} frames a part is sampled at: {which} sampled at {frames} frames",
            selected.len(),
            options.frames_per_clip,
        ));
    }
    for &a in &clips {
        let clip = load_clip(doc, a).map_err(|e| with_other_clips(e, a, &selected))?;
        for t in clip.sample_times(frames) {
            let mut locals = h.rest.clone();
            apply_clip(&clip, t, &mut locals);
            let skin = normalizer.apply(skin_matrices(bones, &h.world(&locals)));
            let source = PoseSource::Frame { clip: a, time: t };
            cands.offer((format!("'{}' t={t:.3}s", clip.name), source), skin);
        }
    }
    Ok(())
}

/// The clips to sample and the frames per clip, within [`MAX_SAMPLED_FRAMES`] in all:
/// every clip at `frames_per_clip` when that fits, else fewer frames each (not under 2),
/// else 2 frames of evenly spaced clips.
fn frame_budget(selected: &[usize], frames_per_clip: usize) -> (Vec<usize>, usize) {
    let n = selected.len().max(1);
    if n * frames_per_clip <= MAX_SAMPLED_FRAMES {
        return (selected.to_vec(), frames_per_clip);
    }
    let frames = (MAX_SAMPLED_FRAMES / n).clamp(2, frames_per_clip.max(2));
    let keep = (MAX_SAMPLED_FRAMES / frames).min(selected.len());
    let clips = (0..keep)
        .map(|i| selected[i * selected.len() / keep])
        .collect();
    (clips, frames)
}

/// Offers `frames_per_clip` poses made from the rest pose by rotating every joint of the
/// skin by a pseudo-random rotation (seeded by the joints, so deterministic); returns how
/// many were made.
fn generate_poses(
    h: &Hierarchy,
    bones: &Bones,
    options: &PoseOptions,
    normalizer: &Normalizer,
    cands: &mut Candidates,
) -> usize {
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
        let skin = normalizer.apply(skin_matrices(bones, &h.world(&locals)));
        cands.offer((format!("generated {i}"), PoseSource::Generated(i)), skin);
    }
    count
}

/// The candidates that become fit poses: all with `all_frames_fit`, else `fit_count - 1`
/// by farthest-point sampling from the bind pose (ties to the earlier candidate).
fn choose_fit(bones: &Bones, cands: &[Cand], bind: &Pose, options: &PoseOptions) -> Vec<usize> {
    if options.all_frames_fit {
        return (0..cands.len()).collect();
    }
    let mut fit_idx: Vec<usize> = Vec::new();
    let arts: Vec<Vec<DQuat>> = cands.iter().map(|(_, s)| articulation(bones, s)).collect();
    let bind_art = articulation(bones, &bind.skin);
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
    fit_idx
}

/// The bind pose and the chosen candidates as fit poses, at most `max_heldout` of the rest
/// (evenly spaced) as held-out poses, with their labels and sources. `notes`,
/// `synthetic` and `normalization` are left for the caller.
fn split_poses(
    bind: Pose,
    cands: Vec<Cand>,
    fit_idx: &[usize],
    options: &PoseOptions,
    notes: &mut Vec<String>,
) -> SampledPoses {
    let in_fit: HashSet<usize> = fit_idx.iter().copied().collect();
    let mut poses = PoseSet {
        fit: vec![bind],
        heldout: Vec::new(),
    };
    let mut fit_labels = vec!["bind".to_string()];
    let mut fit_sources = vec![PoseSource::Bind];
    let mut heldout_labels = Vec::new();
    let mut heldout_sources = Vec::new();
    for &i in fit_idx {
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
    SampledPoses {
        poses,
        fit_labels,
        heldout_labels,
        fit_sources,
        heldout_sources,
        notes: Vec::new(),
        synthetic: false,
        normalization: DAffine3::IDENTITY,
    }
}

#[cfg(test)]
mod tests {
    use super::{frame_budget, MAX_SAMPLED_FRAMES};

    /// Within the budget nothing changes; past it, frames per clip go down to 2, then clips
    /// are taken evenly spaced, in order, never twice, the first one always.
    #[test]
    fn the_frame_budget_holds() {
        let clips = |n: usize| (0..n).collect::<Vec<_>>();
        assert_eq!(frame_budget(&clips(136), 30), (clips(136), 30));
        assert_eq!(frame_budget(&clips(137), 30), (clips(137), 29));
        assert_eq!(frame_budget(&clips(2000), 30), (clips(2000), 2));
        for n in [2049, 5000, 100_000] {
            let (kept, frames) = frame_budget(&clips(n), 30);
            assert_eq!(frames, 2);
            assert_eq!(kept.len(), MAX_SAMPLED_FRAMES / 2);
            assert_eq!(kept[0], 0);
            assert!(kept.windows(2).all(|w| w[0] < w[1]), "{n}");
            assert!(kept.len() * frames <= MAX_SAMPLED_FRAMES);
        }
        for (n, f) in [(1, 30), (10, 500), (300, 30), (4096, 1), (7, 2)] {
            let (kept, frames) = frame_budget(&clips(n), f);
            assert!(kept.len() * frames <= MAX_SAMPLED_FRAMES, "{n} x {f}");
            assert!(frames >= 2.min(f) && frames <= f.max(2));
        }
    }
}
