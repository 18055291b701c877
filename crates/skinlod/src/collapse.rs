//! Edge-collapse simplification driven by per-pose quadrics (STUB: being written).

use crate::{Error, Pose, SkinnedMesh};

/// Which error model drives the collapses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Method {
    /// Rest-pose quadrics only, weights carried from the kept endpoint: what gltfpack,
    /// meshoptimizer and Blender's Decimate effectively do.
    Static,
    /// Quadrics of all example poses, position optimised with carried weights, no weight
    /// optimisation (Mohr & Gleicher 2003).
    Mohr,
    /// Landreneau & Schaefer 2009: position and weights optimised by alternation.
    #[default]
    Articulated,
}

/// How far to simplify.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Stop at (at most) this many triangles.
    Triangles(usize),
    /// Stop at this fraction of the input's triangles.
    Ratio(f64),
}

/// Options of [`simplify`].
#[derive(Clone, Debug, PartialEq)]
pub struct SimplifyOptions {
    /// Error model.
    pub method: Method,
    /// Maximum nonzero influences per output vertex; 0 means unlimited.
    pub max_influences: usize,
}

impl Default for SimplifyOptions {
    fn default() -> Self {
        SimplifyOptions {
            method: Method::Articulated,
            max_influences: 4,
        }
    }
}

/// Simplifies `mesh` against the example poses `poses` down to `target`.
pub fn simplify(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    target: Target,
    options: &SimplifyOptions,
) -> Result<SkinnedMesh, Error> {
    let _ = (mesh, poses, target, options);
    unimplemented!()
}

/// Simplifies once through a decreasing list of targets, returning one mesh per target.
pub fn simplify_chain(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    targets: &[Target],
    options: &SimplifyOptions,
) -> Result<Vec<SkinnedMesh>, Error> {
    simplify_chain_with_progress(mesh, poses, targets, options, &mut |_| {})
}

/// [`simplify_chain`] that reports progress as a fraction in `[0, 1]` while it works.
pub fn simplify_chain_with_progress(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    targets: &[Target],
    options: &SimplifyOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<SkinnedMesh>, Error> {
    let _ = (mesh, poses, targets, options, progress);
    unimplemented!()
}
