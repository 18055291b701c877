//! What [`super::simplify`] is asked: the error model, the target and the options, with their
//! checks.

use crate::{Error, Pose, SkinnedMesh};

/// Which error model drives the collapses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Method {
    /// Rest-pose quadrics only, weights carried from the endpoint nearer the new position:
    /// what gltfpack, meshoptimizer and Blender's Decimate effectively do.
    Static,
    /// Quadrics of all example poses, position optimised with carried weights, no weight
    /// optimisation (Mohr & Gleicher 2003).
    Mohr,
    /// DeCoro & Rusinkiewicz 2005: one rest-space quadric per vertex, the quadric error
    /// expected over the fit poses taken as a distribution, position optimised, weights
    /// carried from the nearer endpoint (see [`crate::decoro`]).
    Decoro,
    /// Landreneau & Schaefer 2009: position and weights optimised by alternation.
    #[default]
    Articulated,
}

impl Method {
    /// The method's name as used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Static => "static",
            Method::Mohr => "mohr",
            Method::Decoro => "decoro",
            Method::Articulated => "articulated",
        }
    }

    /// All methods, baselines first.
    pub const ALL: [Method; 4] = [
        Method::Static,
        Method::Mohr,
        Method::Decoro,
        Method::Articulated,
    ];
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "static" => Ok(Method::Static),
            "mohr" => Ok(Method::Mohr),
            "decoro" => Ok(Method::Decoro),
            "articulated" => Ok(Method::Articulated),
            _ => Err(Error::InvalidOptions(format!(
                "unknown method '{s}' (expected static, mohr, decoro or articulated)"
            ))),
        }
    }
}

/// What a collapse may do where the surface's attributes are discontinuous: an attribute seam
/// (a UV island border, a hard normal edge) or a material border.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Seams {
    /// Seams move only along themselves and their junctions never go: no triangle ever
    /// changes which UV island or material it belongs to. A seam-heavy model (a low-poly
    /// character of many small islands) then floors far above a low target.
    Keep,
    /// Seams may be crossed and their junctions removed when that costs little: a wedge of
    /// the removed vertex that no triangle of the edge carries over moves with its vertex,
    /// keeping its attributes, and the collapse is charged for the texture that slides with
    /// it (see `seam_price` in `collapse/engine.rs`), in the same units as the geometric
    /// error. A collapse that would give one wedge two different successors (tear an island
    /// open) is still refused. The default: on the shared models its held-out error is
    /// lower than `Keep`'s at every ratio it changes, and it reaches the low targets `Keep`
    /// floors above (docs/results.md).
    #[default]
    Price,
}

impl Seams {
    /// The mode's name as used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Seams::Keep => "keep",
            Seams::Price => "price",
        }
    }
}

impl std::str::FromStr for Seams {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "keep" => Ok(Seams::Keep),
            "price" => Ok(Seams::Price),
            _ => Err(Error::InvalidOptions(format!(
                "unknown seam mode '{s}' (expected keep or price)"
            ))),
        }
    }
}

/// How far to simplify.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Stop at (at most) this many triangles.
    Triangles(usize),
    /// Stop at this fraction of the input's triangles (those with three distinct vertices;
    /// degenerate ones are dropped before simplifying).
    Ratio(f64),
}

impl Target {
    /// The triangle count this target asks of a mesh with `input` triangles.
    pub fn triangles(self, input: usize) -> usize {
        match self {
            Target::Triangles(n) => n,
            Target::Ratio(r) => (input as f64 * r).round() as usize,
        }
    }
}

/// Options of [`simplify`](super::simplify).
#[derive(Clone, Debug, PartialEq)]
pub struct SimplifyOptions {
    /// Error model.
    pub method: Method,
    /// Maximum nonzero influences per output vertex; 0 means unlimited. The articulated
    /// method solves for the best weights under the limit; the baselines carry weights that
    /// already satisfy it when the input does (input weights over the limit are truncated and
    /// renormalised first).
    pub max_influences: usize,
    /// Tikhonov weight pulling optimised weights towards the interpolated ones (relative to
    /// the weights Hessian's mean diagonal). Keeps the weights problem strictly convex when
    /// the example poses do not determine all weights, so that the weights are unique. The
    /// default, 1e-6, does only that: pulling harder towards the interpolated weights does
    /// not generalise better on held-out poses (measure it with skinlod-gltf's example
    /// `regularization`; its doc gives the figures).
    pub regularization: f64,
    /// Maximum position/weights alternations per candidate.
    pub iterations: usize,
    /// Error bound: stop before a collapse whose RMS distance to its planes (square root of
    /// the quadric error over the quadric weight) exceeds this fraction of the bind-pose
    /// bounding-box diagonal. `None` simplifies to the target only.
    pub max_error: Option<f64>,
    /// Weight of border and seam constraint planes relative to the face quadrics.
    pub border_weight: f64,
    /// Add the bind pose to the example poses when they do not contain it. The mesh was
    /// authored there and it sits in the middle of most motion, so fitting it too keeps
    /// positions from over-fitting the few extreme poses given (method.md: "the bind pose
    /// itself is a valid pose").
    pub include_bind_pose: bool,
    /// Recognise rigidly segmented skinning (every triangle on one bone, every pose rigid) and
    /// simplify it with the bind pose alone: the result is then exactly the static one, which
    /// is what the method reduces to mathematically, without the rounding noise of summing
    /// poses. Tests turn it off to check that reduction.
    pub reduce_rigid: bool,
    /// Weight of the point quadric that keeps triangles evenly sized in flat regions,
    /// relative to the face quadrics (0 disables it; see `add_vertex_regularization` in
    /// `collapse/quadrics.rs`).
    pub regularize_vertices: f64,
    /// What collapses may do at attribute seams and material borders.
    pub seams: Seams,
    /// The articulated method's last step: every level's rest positions refitted to the
    /// original surface in the fit poses ([`crate::refit`]); `iterations: 0` turns it off.
    /// The baselines never refit: they stand for what their methods do.
    pub refit: crate::refit::RefitOptions,
}

impl Default for SimplifyOptions {
    fn default() -> Self {
        SimplifyOptions {
            method: Method::Articulated,
            max_influences: 4,
            regularization: 1e-6,
            iterations: 4,
            max_error: None,
            border_weight: 1.0,
            regularize_vertices: 1e-3,
            reduce_rigid: true,
            include_bind_pose: true,
            seams: Seams::Price,
            refit: crate::refit::RefitOptions::default(),
        }
    }
}

/// Fails on a ratio outside `[0, 1]`.
pub(super) fn check_targets(targets: &[Target]) -> Result<(), Error> {
    for t in targets {
        let ok = match *t {
            Target::Ratio(r) => r.is_finite() && (0.0..=1.0).contains(&r),
            Target::Triangles(_) => true,
        };
        if !ok {
            return Err(Error::InvalidOptions(format!(
                "target {t:?}: a ratio must be between 0 and 1"
            )));
        }
    }
    Ok(())
}

/// Fails on poses that do not fit the mesh and on options out of range.
pub(super) fn check_options(
    mesh: &SkinnedMesh,
    poses: &[Pose],
    options: &SimplifyOptions,
) -> Result<(), Error> {
    for (j, p) in poses.iter().enumerate() {
        if p.skin.len() != mesh.bone_count {
            return Err(Error::InvalidPose(format!(
                "pose {j} has {} skin matrices, the mesh has {} bones",
                p.skin.len(),
                mesh.bone_count
            )));
        }
        for (k, s) in p.skin.iter().enumerate() {
            if !(s.matrix3.is_finite() && s.translation.is_finite()) {
                return Err(Error::InvalidPose(format!(
                    "pose {j} has a non-finite matrix for bone {k}"
                )));
            }
        }
    }
    if !(options.regularization >= 0.0 && options.regularization.is_finite()) {
        return Err(Error::InvalidOptions(
            "regularization must be finite and >= 0".into(),
        ));
    }
    if let Some(e) = options.max_error {
        if !(e >= 0.0) {
            return Err(Error::InvalidOptions("max_error must be >= 0".into()));
        }
    }
    Ok(())
}
