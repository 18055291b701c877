//! The one error type of the crate.

use std::fmt;
use std::path::{Path, PathBuf};

/// An import, sampling or export failure. `Display` names the file first, then the problem
/// and where in the document it is (mesh, primitive, vertex, accessor, ...), e.g.
///
/// `models/Fox.glb: bad skin weights: mesh 0 'fox', primitive 0, vertex 17: weights sum to 0`
#[derive(Debug, Clone, PartialEq)]
pub struct GltfError {
    /// The file the error concerns: the input for import and sampling errors, the output
    /// for export errors.
    pub file: PathBuf,
    /// What went wrong.
    pub kind: ErrorKind,
}

impl GltfError {
    /// An error about `file`.
    pub fn new(file: impl AsRef<Path>, kind: ErrorKind) -> Self {
        GltfError {
            file: file.as_ref().to_path_buf(),
            kind,
        }
    }
}

impl fmt::Display for GltfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.kind)
    }
}

impl std::error::Error for GltfError {}

/// The category of a [`GltfError`]; every variant carries a message with the location.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The file (or an external buffer or image) could not be read or written.
    #[error("i/o error: {0}")]
    Io(String),
    /// The file has zero bytes.
    #[error("empty file (0 bytes), not a glTF file")]
    Empty,
    /// Neither the `glTF` magic of a .glb nor a JSON object.
    #[error("not a glTF file: {0}")]
    NotGltf(String),
    /// A .glb whose header or chunks claim more bytes than the file has.
    #[error("truncated .glb: {0}")]
    Truncated(String),
    /// The JSON text does not parse.
    #[error("JSON syntax error: {0}")]
    Json(String),
    /// The document parses but breaks the glTF 2.0 specification.
    #[error("invalid glTF: {0}")]
    Invalid(String),
    /// A valid feature this crate does not handle (compression, quantisation, ...).
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A buffer's bytes are missing (no uri, file not found, no GLB BIN chunk).
    #[error("missing buffer data: {0}")]
    MissingData(String),
    /// An accessor, buffer view or index reaches past the data it refers to.
    #[error("out of range: {0}")]
    OutOfRange(String),
    /// A vertex position that is NaN or infinite.
    #[error("bad vertex position: {0}")]
    BadPosition(String),
    /// Skin weights that are negative, NaN, or sum to (nearly) zero.
    #[error("bad skin weights: {0}")]
    BadWeights(String),
    /// A nonzero weight on a joint index outside the skin's `joints` array.
    #[error("joint index out of range: {0}")]
    JointOutOfRange(String),
    /// An animation that cannot be sampled, or a clip that does not exist.
    #[error("animation: {0}")]
    Animation(String),
    /// A replacement mesh passed to [`crate::save`] that does not fit its part.
    #[error("bad replacement mesh: {0}")]
    BadReplacement(String),
    /// The output cannot be written as asked (output == input, more than 8 influences, ...).
    #[error("cannot write output: {0}")]
    Output(String),
}

pub(crate) type KResult<T> = Result<T, ErrorKind>;
