//! Poses and linear blend skinning.
//!
//! A pose gives every bone `k` a skin matrix `S_k` (method.md's `S_k^j`): the affine map from
//! bind space to posed space, `world(joint_k) * inverseBindMatrix_k` in glTF terms. The bind
//! pose is every `S_k = I`.

use crate::mesh::{Influences, SkinnedMesh};
use glam::{DAffine3, DVec3};

/// One example or evaluation pose: a skin matrix per bone.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// `S_k`, indexed by bone.
    pub skin: Vec<DAffine3>,
}

impl Pose {
    /// The bind pose of `bone_count` bones (all identity).
    pub fn bind(bone_count: usize) -> Self {
        Pose {
            skin: vec![DAffine3::IDENTITY; bone_count],
        }
    }

    /// Whether every skin matrix is the identity (to rounding): the bind pose, however it
    /// was made (a file's rest frame, or [`Pose::bind`]).
    pub fn is_bind(&self) -> bool {
        self.skin.iter().all(|s| {
            (s.matrix3 - glam::DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|x| x.abs() < 1e-9)
                && s.translation.length() < 1e-9
        })
    }

    /// The blended matrix `T(alpha) = sum_k alpha_k S_k` of a vertex with these influences.
    pub fn blend(&self, influences: &Influences) -> DAffine3 {
        let mut m = glam::DMat3::ZERO;
        let mut t = DVec3::ZERO;
        for &(b, w) in &influences.0 {
            let s = &self.skin[b as usize];
            m += s.matrix3 * w;
            t += s.translation * w;
        }
        DAffine3 {
            matrix3: m,
            translation: t,
        }
    }

    /// Linear blend skinning of one point: `sum_k alpha_k S_k [v; 1]`.
    pub fn skin_point(&self, rest: DVec3, influences: &Influences) -> DVec3 {
        let mut p = DVec3::ZERO;
        for &(b, w) in &influences.0 {
            p += self.skin[b as usize].transform_point3(rest) * w;
        }
        p
    }

    /// Posed positions of every vertex of `mesh`.
    pub fn skin_mesh(&self, mesh: &SkinnedMesh) -> Vec<DVec3> {
        mesh.positions
            .iter()
            .zip(&mesh.influences)
            .map(|(&p, inf)| self.skin_point(p, inf))
            .collect()
    }
}

/// The poses a model comes with: those the simplifier fits to, and held-out poses drawn from
/// the same distribution that it never sees, for an honest error report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PoseSet {
    /// Example poses used to build the per-pose quadrics.
    pub fit: Vec<Pose>,
    /// Evaluation-only poses.
    pub heldout: Vec<Pose>,
}
