//! # skinlod: levels of detail for skinned, animated meshes
//!
//! An implementation of E. Landreneau and S. Schaefer, *Simplification of Articulated Meshes*,
//! Eurographics 2009. Edges are collapsed in the order of an error that sums one quadric per
//! example pose; each new vertex gets both a rest position and new skin weights, found by
//! alternating two quadratic problems, with a hard limit on the number of influences.
//!
//! How the paper's symbols map to the code:
//!
//! | method.md | code |
//! |---|---|
//! | `v_i`, `alpha_ik` | [`SkinnedMesh::positions`], [`SkinnedMesh::influences`] |
//! | `S_k^j` | [`Pose::skin`] of pose `j` |
//! | `Q_i^j` | [`quadric::Quadric`], one per vertex and fit pose |
//! | `E(v, alpha)` | [`solve::Candidate::cost`] |
//! | step 1 (position) | [`solve::solve_position`] |
//! | step 2 (weights on the simplex) | [`weights::solve_simplex_qp`] |
//! | influence limit `n` | [`influence::limit_influences`] |
//!
//! The crate does no I/O: glTF lives in `skinlod-gltf`, the command line in `skinlod-cli`.
//!
//! Modules, in pipeline order: [`mesh`] and [`pose`] (data), [`quadric`] (per-pose plane
//! quadrics), [`weights`] (the simplex QP), [`solve`] (alternating minimisation),
//! [`influence`] (the n-influence limit), [`collapse`] (queue, topology checks, seams),
//! [`refit`] (the articulated method's last step: positions fitted to the original surface),
//! [`texcoord_fit`] (then texture coordinates fitted to the original's at corresponding points),
//! [`decoro`] (the DeCoro & Rusinkiewicz 2005 baseline's expected quadric),
//! [`join`] (meshes that share a border, simplified as one),
//! [`metric`] (pose-aware surface distance), [`models`] (built-in procedural characters).

// `!(x > 0.0)` is how this crate says "not positive, or NaN": rewriting it as `x <= 0.0` would
// let NaN through. Index loops are kept where several arrays are indexed together, as in the
// equations they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod collapse;
pub mod decoro;
pub mod influence;
pub mod join;
pub mod mesh;
pub mod metric;
pub mod models;
pub mod pose;
pub mod quadric;
pub mod refit;
pub mod rng;
pub mod solve;
#[cfg(test)]
mod test_support;
pub mod texcoord_fit;
pub mod topology;
pub mod weights;

pub use collapse::{
    simplify, simplify_chain, simplify_chain_with_progress, simplify_parts_chain,
    simplify_parts_chain_reviewed, Method, RefitReview, Seams, Simplifier, SimplifyOptions, Target,
};
pub use mesh::{Attributes, Influences, SkinnedMesh};
pub use pose::{Pose, PoseSet};

/// Errors the library reports instead of panicking.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum Error {
    /// The mesh breaks an invariant (the message names the element).
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    /// A pose does not fit the mesh (wrong bone count, non-finite matrix).
    #[error("invalid pose: {0}")]
    InvalidPose(String),
    /// The options are inconsistent.
    #[error("invalid options: {0}")]
    InvalidOptions(String),
}
