//! Skin matrices: a part's bones (joint nodes and inverse bind matrices) and the constant
//! normalisation `G` of its poses.

use super::skeleton::Hierarchy;
use crate::doc::Doc;
use crate::error::{ErrorKind, KResult};
use crate::import::{Part, PartKind};
use glam::{DAffine3, DMat3, DMat4, DVec3};
use std::collections::HashSet;

/// The bones of a part: the node of each and its inverse bind matrix.
pub(super) struct Bones {
    pub(super) nodes: Vec<Option<usize>>,
    ibm: Vec<DMat4>,
    /// Nearest ancestor that is also a bone, per bone.
    pub(super) parent_bone: Vec<Option<usize>>,
    /// The bones some vertex has weight on, ascending.
    pub(super) weighted: Vec<usize>,
}

/// The most joints a skin may list: what an unsigned-short JOINTS_n can refer to.
pub(crate) const MAX_SKIN_JOINTS: usize = 65_536;

/// The joint nodes of skin `skin` and their inverse bind matrices (identity by default),
/// every index checked; `ctx` names who uses the skin in messages.
pub(crate) fn skin_joints(doc: &Doc, skin: usize, ctx: &str) -> KResult<(Vec<usize>, Vec<DMat4>)> {
    let s = doc
        .root
        .skins
        .get(skin)
        .ok_or_else(|| ErrorKind::Invalid(format!("{ctx}: skin {skin} does not exist")))?;
    // JOINTS_n can name at most 65,536 joints (unsigned short); a longer list is no skin
    // a mesh can use, and sampling its poses would take gigabytes (2^20 joints: 3.6 GB).
    if s.joints.len() > MAX_SKIN_JOINTS {
        return Err(ErrorKind::Unsupported(format!(
            "{ctx}: skin {skin} has {} joints; JOINTS_n can refer to at most {MAX_SKIN_JOINTS}",
            s.joints.len()
        )));
    }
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

/// The bones of a part: its skin's joints, or for a rigid part its node.
pub(super) fn part_bones(doc: &Doc, part: &Part, h: &Hierarchy) -> KResult<Bones> {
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
    check_inverse_binds(&ibm, &nodes, &weighted, &ctx)?;
    Ok(Bones {
        nodes,
        ibm,
        parent_bone,
        weighted,
    })
}

/// Fails when a joint that some vertex is weighted to has an inverse bind matrix that is not
/// finite or not invertible (all zeros, as some exporters write for joints they think
/// unused): its vertices would collapse to a point in every pose, and every error figure
/// measured on them would mean nothing.
fn check_inverse_binds(
    ibm: &[DMat4],
    nodes: &[Option<usize>],
    weighted: &[usize],
    ctx: &str,
) -> KResult<()> {
    for &k in weighted {
        let m = ibm[k];
        let linear = glam::DMat3::from_mat4(m);
        let scale = linear
            .to_cols_array()
            .iter()
            .map(|x| x.abs())
            .fold(0.0, f64::max);
        let det = linear.determinant();
        if !m.is_finite() || det.abs() <= 1e-12 * scale * scale * scale {
            let node = nodes[k].map_or(String::new(), |n| format!(" (node {n})"));
            return Err(ErrorKind::Invalid(format!(
                "{ctx}: joint {k}{node} has vertices weighted to it but its inverse bind matrix is {} (determinant {det:e}): it cannot map the bind pose",
                if m.is_finite() { "singular" } else { "not finite" }
            )));
        }
    }
    Ok(())
}

/// `world(joint_k) * IBM_k` of every bone.
pub(super) fn skin_matrices(bones: &Bones, world: &[DMat4]) -> Vec<DAffine3> {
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

/// The part's bounding-box diagonal (1 when it is empty or degenerate): the length scale of
/// pose comparisons.
pub(super) fn bbox_diagonal(part: &Part) -> f64 {
    let d = skinlod::collapse::bbox_diagonal(&part.mesh.positions);
    if d.is_finite() && d > 0.0 {
        d
    } else {
        1.0
    }
}

/// The constant left factor `G` removed from all poses (see [`crate::sample_poses`]).
pub(super) fn normalization(
    part: &Part,
    bones: &Bones,
    rest: &[DAffine3],
    diag: f64,
) -> (DAffine3, String) {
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
