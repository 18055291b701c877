//! # skinlod for Python
//!
//! The module `skinlod`: the engine and the glTF layer with numpy arrays, for pipelines
//! that script their LODs. This crate is its extension, `skinlod._skinlod`; the package
//! (python/skinlod/) re-exports it and adds `skinlod.batch`, a whole folder locally or on a
//! Ray cluster (`python -m skinlod.batch`), on the private functions of `batch.rs`. A
//! file goes through in four calls:
//!
//! ```python
//! import skinlod
//! asset = skinlod.load("Fox.glb")
//! poses = asset.poses(0)                      # fit and held-out poses from the clips
//! lod = skinlod.simplify(asset.parts[0].mesh, poses, ratio=0.25)
//! print(skinlod.evaluate(asset.parts[0].mesh, lod, poses)["heldout"])
//! asset.save("Fox_lod.glb", {0: lod})
//! ```
//!
//! A whole file goes through in one call, the CLI's own path (same files, byte for byte):
//! `asset.simplify("Fox_lod.glb", ratio=0.25)` or `asset.lods("out", [0.5, 0.25])`, each
//! returning the CLI's `--json` report as a dict.
//!
//! Meshes that share a border (one surface written as a mesh per material) go through
//! together, so that the border stays closed: `Asset.welded_groups()` lists them and
//! `Asset.join(group)` welds them (`Joined.mesh`, `.poses()`, `.parts` for `simplify`,
//! `.split(lod)` back to each mesh), for pipelines that drive the meshes themselves.
//!
//! Arrays come out as copies (`float64` positions and weights, `uint32` indices); meshes
//! built from arrays (`skinlod.Mesh.from_arrays`) are validated like any input. Long calls
//! release the GIL. Errors raise `ValueError` (bad input, with the place named) or `OSError`
//! (files).

use numpy::ndarray::{Array2, Array4};
use numpy::{IntoPyArray, PyArray2, PyArray4, PyReadonlyArray2, PyReadonlyArray4};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skinlod::metric::{MetricOptions, Reference, Summary};
use skinlod::{Influences, Method, Pose, PoseSet, Seams, SimplifyOptions, SkinnedMesh, Target};
use skinlod_gltf::{
    ErrorKind, GltfError, LoadOptions, LodJob, LodOptions, NormalPolicy, PlanError, PoseOptions,
    DEFAULT_MAX_INFLUENCES,
};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

mod batch;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn gltf_error(e: GltfError) -> PyErr {
    match e.kind {
        ErrorKind::Io(_) => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A skinned triangle mesh in bind space: what `simplify` takes and returns. Its arrays
/// are per vertex; UVs, normals and the other glTF attributes ride along inside (per wedge)
/// when the mesh came from a file, so a simplified part can be saved back with them.
#[pyclass(name = "Mesh", module = "skinlod", frozen)]
#[derive(Clone)]
struct PyMesh {
    mesh: SkinnedMesh,
}

#[pymethods]
impl PyMesh {
    /// Builds a mesh from arrays: positions (n, 3), triangles (m, 3) of vertex indices
    /// (counter-clockwise), joints and weights (n, k) with k influences per vertex (zero
    /// weights are ignored; a row not summing to 1 within 1e-9 is renormalised). `bone_count` defaults to the largest
    /// joint index plus one.
    #[staticmethod]
    #[pyo3(signature = (positions, triangles, joints, weights, bone_count=None))]
    fn from_arrays(
        positions: PyReadonlyArray2<'_, f64>,
        triangles: PyReadonlyArray2<'_, u32>,
        joints: PyReadonlyArray2<'_, u32>,
        weights: PyReadonlyArray2<'_, f64>,
        bone_count: Option<usize>,
    ) -> PyResult<PyMesh> {
        let (p, t, j, w) = (
            positions.as_array(),
            triangles.as_array(),
            joints.as_array(),
            weights.as_array(),
        );
        if p.ncols() != 3 || t.ncols() != 3 {
            return Err(value_error(format!(
                "positions must be (n, 3) and triangles (m, 3); got {:?} and {:?}",
                p.shape(),
                t.shape()
            )));
        }
        if j.shape() != w.shape() || j.nrows() != p.nrows() {
            return Err(value_error(format!(
                "joints {:?} and weights {:?} must both be (n, k) with n = {} vertices",
                j.shape(),
                w.shape(),
                p.nrows()
            )));
        }
        let positions: Vec<glam::DVec3> = p
            .rows()
            .into_iter()
            .map(|r| glam::DVec3::new(r[0], r[1], r[2]))
            .collect();
        let mut influences = Vec::with_capacity(p.nrows());
        for (v, (jr, wr)) in j.rows().into_iter().zip(w.rows()).enumerate() {
            let pairs = jr.iter().zip(wr.iter()).filter(|(_, &x)| x != 0.0);
            let inf = Influences::from_pairs(pairs.map(|(&b, &x)| (b, x)));
            // Rows that already sum to one stay bit-exact (an array round trip is lossless).
            let sum = inf.sum();
            if (sum - 1.0).abs() <= 1e-9 && inf.0.iter().all(|p| p.1 > 0.0 && p.1.is_finite()) {
                influences.push(inf);
                continue;
            }
            let inf = inf.normalized().ok_or_else(|| {
                value_error(format!(
                    "vertex {v}: weights {:?} do not sum to a positive finite number",
                    wr.to_vec()
                ))
            })?;
            influences.push(inf);
        }
        let bones =
            bone_count.unwrap_or_else(|| j.iter().map(|&b| b as usize + 1).max().unwrap_or(1));
        let tris: Vec<[u32; 3]> = t.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
        let mesh = SkinnedMesh::from_vertices(positions, influences, bones, tris);
        mesh.validate().map_err(value_error)?;
        Ok(PyMesh { mesh })
    }

    /// Rest positions, (n, 3) float64.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let m = &self.mesh;
        Array2::from_shape_fn((m.vertex_count(), 3), |(v, k)| m.positions[v][k]).into_pyarray(py)
    }

    /// Triangles as vertex indices, (m, 3) uint32.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u32>> {
        let t = self.mesh.vertex_triangles();
        Array2::from_shape_fn((t.len(), 3), |(i, k)| t[i][k]).into_pyarray(py)
    }

    /// Joint indices, (n, k) uint32, k = the largest number of influences, sorted by
    /// decreasing weight; unused slots are 0.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u32>> {
        let (n, k) = (self.mesh.vertex_count(), self.mesh.max_influences().max(1));
        let sorted = self.sorted_influences();
        Array2::from_shape_fn((n, k), |(v, s)| sorted[v].get(s).map_or(0, |x| x.0)).into_pyarray(py)
    }

    /// Weights, (n, k) float64, matching `joints`; each row sums to 1.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (n, k) = (self.mesh.vertex_count(), self.mesh.max_influences().max(1));
        let sorted = self.sorted_influences();
        Array2::from_shape_fn((n, k), |(v, s)| sorted[v].get(s).map_or(0.0, |x| x.1))
            .into_pyarray(py)
    }

    /// Number of bones the weights may refer to.
    #[getter]
    fn bone_count(&self) -> usize {
        self.mesh.bone_count
    }

    /// Number of triangles.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.mesh.triangle_count()
    }

    /// Number of vertices.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.mesh.vertex_count()
    }

    /// The largest number of nonzero influences on a vertex.
    #[getter]
    fn max_influences(&self) -> usize {
        self.mesh.max_influences()
    }

    fn __repr__(&self) -> String {
        format!(
            "Mesh({} vertices, {} triangles, {} bones, <= {} influences)",
            self.mesh.vertex_count(),
            self.mesh.triangle_count(),
            self.mesh.bone_count,
            self.mesh.max_influences()
        )
    }
}

impl PyMesh {
    fn sorted_influences(&self) -> Vec<Vec<(u32, f64)>> {
        self.mesh
            .influences
            .iter()
            .map(|i| {
                let mut v = i.0.clone();
                v.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
                v
            })
            .collect()
    }
}

/// Example (fit) poses and held-out poses: per pose, one 3x4 affine skin matrix per bone
/// (bind space to posed space), as arrays (poses, bones, 3, 4).
#[pyclass(name = "Poses", module = "skinlod", frozen)]
#[derive(Clone)]
struct PyPoses {
    set: PoseSet,
    fit_labels: Vec<String>,
    heldout_labels: Vec<String>,
    synthetic: bool,
}

fn poses_to_array(poses: &[Pose], bones: usize) -> Array4<f64> {
    Array4::from_shape_fn((poses.len(), bones, 3, 4), |(p, b, r, c)| {
        let m = &poses[p].skin[b];
        if c == 3 {
            m.translation[r]
        } else {
            m.matrix3.col(c)[r]
        }
    })
}

fn poses_from_array(a: &PyReadonlyArray4<'_, f64>, what: &str) -> PyResult<Vec<Pose>> {
    let a = a.as_array();
    if a.shape()[2] != 3 || a.shape()[3] != 4 {
        return Err(value_error(format!(
            "{what} must be (poses, bones, 3, 4); got {:?}",
            a.shape()
        )));
    }
    Ok((0..a.shape()[0])
        .map(|p| Pose {
            skin: (0..a.shape()[1])
                .map(|b| {
                    let m = |r: usize, c: usize| a[[p, b, r, c]];
                    glam::DAffine3 {
                        matrix3: glam::DMat3::from_cols(
                            glam::DVec3::new(m(0, 0), m(1, 0), m(2, 0)),
                            glam::DVec3::new(m(0, 1), m(1, 1), m(2, 1)),
                            glam::DVec3::new(m(0, 2), m(1, 2), m(2, 2)),
                        ),
                        translation: glam::DVec3::new(m(0, 3), m(1, 3), m(2, 3)),
                    }
                })
                .collect(),
        })
        .collect())
}

#[pymethods]
impl PyPoses {
    /// Poses from arrays (poses, bones, 3, 4); `heldout` defaults to none.
    #[staticmethod]
    #[pyo3(signature = (fit, heldout=None))]
    fn from_arrays(
        fit: PyReadonlyArray4<'_, f64>,
        heldout: Option<PyReadonlyArray4<'_, f64>>,
    ) -> PyResult<PyPoses> {
        let fit = poses_from_array(&fit, "fit")?;
        let heldout = match heldout {
            Some(h) => poses_from_array(&h, "heldout")?,
            None => Vec::new(),
        };
        Ok(PyPoses {
            fit_labels: (0..fit.len()).map(|i| format!("fit {i}")).collect(),
            heldout_labels: (0..heldout.len()).map(|i| format!("heldout {i}")).collect(),
            set: PoseSet { fit, heldout },
            synthetic: false,
        })
    }

    /// Fit poses, (poses, bones, 3, 4) float64.
    #[getter]
    fn fit<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray4<f64>> {
        let bones = self.set.fit.first().map_or(0, |p| p.skin.len());
        poses_to_array(&self.set.fit, bones).into_pyarray(py)
    }

    /// Held-out poses, (poses, bones, 3, 4) float64.
    #[getter]
    fn heldout<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray4<f64>> {
        let bones = self
            .set
            .heldout
            .first()
            .or(self.set.fit.first())
            .map_or(0, |p| p.skin.len());
        poses_to_array(&self.set.heldout, bones).into_pyarray(py)
    }

    /// Where each fit pose came from (`bind`, `'Walk' t=0.333s`, ...).
    #[getter]
    fn fit_labels(&self) -> Vec<String> {
        self.fit_labels.clone()
    }

    /// Where each held-out pose came from.
    #[getter]
    fn heldout_labels(&self) -> Vec<String> {
        self.heldout_labels.clone()
    }

    /// True when poses were generated from the skeleton (the file had no usable clip).
    #[getter]
    fn synthetic(&self) -> bool {
        self.synthetic
    }

    fn __repr__(&self) -> String {
        format!(
            "Poses({} fit, {} held out{})",
            self.set.fit.len(),
            self.set.heldout.len(),
            if self.synthetic { ", generated" } else { "" }
        )
    }
}

/// One glTF mesh of a loaded file.
#[pyclass(name = "Part", module = "skinlod", frozen)]
struct PyPart {
    /// Index of the glTF mesh (the key for `Asset.save`).
    #[pyo3(get)]
    index: usize,
    /// Mesh name.
    #[pyo3(get)]
    name: String,
    /// `"skinned"` or `"rigid"` (no skin: simplify it with `method="static"`).
    #[pyo3(get)]
    kind: &'static str,
    /// Number of glTF primitives combined in it.
    #[pyo3(get)]
    primitives: usize,
    /// The welded mesh.
    #[pyo3(get)]
    mesh: Py<PyMesh>,
}

#[pymethods]
impl PyPart {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Part({}, '{}', {}, {})",
            self.index,
            self.name,
            self.kind,
            self.mesh.borrow(py).__repr__()
        )
    }
}

/// A loaded .glb or .gltf: its meshes as parts, its clips, and what was repaired on load.
#[pyclass(name = "Asset", module = "skinlod", frozen)]
struct PyAsset {
    asset: Arc<skinlod_gltf::Asset>,
    parts: Vec<Py<PyPart>>,
}

#[pymethods]
impl PyAsset {
    /// One part per glTF mesh, in mesh order.
    #[getter]
    fn parts(&self, py: Python<'_>) -> Vec<Py<PyPart>> {
        self.parts.iter().map(|p| p.clone_ref(py)).collect()
    }

    /// The file it was loaded from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.asset.path.clone()
    }

    /// The animation names.
    #[getter]
    fn clip_names(&self) -> Vec<String> {
        self.asset.clip_names()
    }

    /// What was repaired or ignored while loading.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.asset.warnings.clone()
    }

    /// Samples part `part`'s poses from the file's clips, as `skinlod simplify` does:
    /// `frames` per clip, `fit_poses` of them (the bind pose included) picked by
    /// farthest-point sampling as fit poses, the rest held out (at most 32); `clips` by
    /// name; `all_frames` fits to every frame. A file without clips gets generated poses.
    #[pyo3(signature = (part, frames=default_frames(), fit_poses=default_fit_poses(), clips=None, all_frames=false))]
    fn poses(
        &self,
        py: Python<'_>,
        part: usize,
        frames: usize,
        fit_poses: usize,
        clips: Option<Vec<String>>,
        all_frames: bool,
    ) -> PyResult<PyPoses> {
        let options = pose_options(frames, fit_poses, clips, all_frames);
        let asset = Arc::clone(&self.asset);
        let s = py
            .detach(move || skinlod_gltf::sample_poses(&asset, part, &options))
            .map_err(gltf_error)?;
        Ok(py_poses(s))
    }

    /// The meshes to simplify together because they share a border (one surface written as
    /// a mesh per material), as `skinlod simplify` groups them: lists of glTF mesh indices,
    /// every mesh in exactly one (most alone).
    fn welded_groups(&self) -> Vec<Vec<usize>> {
        skinlod_gltf::welded_groups(&self.asset)
    }

    /// The meshes `members` (a group of `welded_groups`) welded into one, to simplify
    /// together: `simplify(joined.mesh, joined.poses(), parts=joined.parts, ...)`, then
    /// `joined.split(lod)` gives each member's LOD for `save`.
    fn join(&self, py: Python<'_>, members: Vec<usize>) -> PyResult<PyJoined> {
        let joined = skinlod_gltf::JoinedParts::new(&self.asset, &members).map_err(gltf_error)?;
        let mesh = Py::new(
            py,
            PyMesh {
                mesh: joined.part.mesh.clone(),
            },
        )?;
        Ok(PyJoined {
            asset: Arc::clone(&self.asset),
            joined,
            mesh,
        })
    }

    /// Writes a .glb: the same document with the meshes in `lods` (glTF mesh index ->
    /// Mesh, e.g. from `simplify`) replaced; returns the export's remarks. Never writes
    /// over the input, and writes through a temporary file.
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        lods: HashMap<usize, Py<PyMesh>>,
    ) -> PyResult<Vec<String>> {
        let mut meshes: Vec<(usize, SkinnedMesh)> = lods
            .into_iter()
            .map(|(i, m)| (i, m.borrow(py).mesh.clone()))
            .collect();
        meshes.sort_by_key(|(i, _)| *i);
        self.asset.check_output(&path).map_err(gltf_error)?;
        let asset = Arc::clone(&self.asset);
        let report = py
            .detach(move || {
                let refs: Vec<(usize, &SkinnedMesh)> =
                    meshes.iter().map(|(i, m)| (*i, m)).collect();
                skinlod_gltf::save(&asset, &refs, &path)
            })
            .map_err(gltf_error)?;
        Ok(report.warnings)
    }

    /// Writes one LOD of the whole file to `path`, exactly as `skinlod simplify` does with
    /// the same options (byte for byte): meshes that share a border welded, poses sampled
    /// per weld, rigid meshes static, `ratio` of every mesh or `triangles` of the whole file
    /// (default 0.5; with only `max_error`, as far as the bound allows). Returns the report
    /// of `skinlod simplify --json`, without `seconds` (its `timings` say where the time went, without `load`).
    #[pyo3(signature = (path, ratio=None, triangles=None, method="articulated", max_influences=DEFAULT_MAX_INFLUENCES, max_error=None, frames=default_frames(), fit_poses=default_fit_poses(), clips=None, all_frames=false, separate_meshes=false, samples=None, seams="price", refit=true))]
    #[allow(clippy::too_many_arguments)]
    fn simplify(
        &self,
        py: Python<'_>,
        path: PathBuf,
        ratio: Option<f64>,
        triangles: Option<usize>,
        method: &str,
        max_influences: usize,
        max_error: Option<f64>,
        frames: usize,
        fit_poses: usize,
        clips: Option<Vec<String>>,
        all_frames: bool,
        separate_meshes: bool,
        samples: Option<usize>,
        seams: &str,
        refit: bool,
    ) -> PyResult<Py<PyAny>> {
        let poses = pose_options(frames, fit_poses, clips, all_frames);
        let options = lod_options(
            method,
            max_influences,
            max_error,
            poses,
            separate_meshes,
            samples,
            seams,
            refit,
        )?;
        let job = LodJob::File {
            output: &path,
            ratio,
            triangles,
        };
        make_lods(py, &self.asset, job, &options)
    }

    /// Writes a LOD chain of the whole file into `dir` (created if missing), level i as
    /// `<stem>_lod<i>.glb`, each a further simplification of the last, exactly as
    /// `skinlod lods` does with the same options (byte for byte). Returns the report of
    /// `skinlod lods --json`, without `seconds` (its `timings` without `load`).
    #[pyo3(signature = (dir, ratios=skinlod_gltf::DEFAULT_LOD_RATIOS.to_vec(), method="articulated", max_influences=DEFAULT_MAX_INFLUENCES, max_error=None, frames=default_frames(), fit_poses=default_fit_poses(), clips=None, all_frames=false, separate_meshes=false, samples=None, seams="price", refit=true))]
    #[allow(clippy::too_many_arguments)]
    fn lods(
        &self,
        py: Python<'_>,
        dir: PathBuf,
        ratios: Vec<f64>,
        method: &str,
        max_influences: usize,
        max_error: Option<f64>,
        frames: usize,
        fit_poses: usize,
        clips: Option<Vec<String>>,
        all_frames: bool,
        separate_meshes: bool,
        samples: Option<usize>,
        seams: &str,
        refit: bool,
    ) -> PyResult<Py<PyAny>> {
        let poses = pose_options(frames, fit_poses, clips, all_frames);
        let options = lod_options(
            method,
            max_influences,
            max_error,
            poses,
            separate_meshes,
            samples,
            seams,
            refit,
        )?;
        let job = LodJob::Chain {
            dir: &dir,
            ratios: &ratios,
        };
        make_lods(py, &self.asset, job, &options)
    }

    fn __repr__(&self) -> String {
        format!(
            "Asset('{}', {} parts, {} triangles)",
            self.asset.path.display(),
            self.asset.parts.len(),
            self.asset.triangle_count()
        )
    }
}

/// Frames per clip by default, as everywhere: the library's `PoseOptions::default()`.
fn default_frames() -> usize {
    PoseOptions::default().frames_per_clip
}

/// Fit poses by default, the library's.
fn default_fit_poses() -> usize {
    PoseOptions::default().fit_count
}

/// The library's options of `Asset.simplify` / `Asset.lods` (0 influences: as many as glTF
/// allows, by the library's one rule; more than that cannot be written).
#[allow(clippy::too_many_arguments)]
fn lod_options(
    method: &str,
    max_influences: usize,
    max_error: Option<f64>,
    poses: PoseOptions,
    separate_meshes: bool,
    samples: Option<usize>,
    seams: &str,
    refit: bool,
) -> PyResult<LodOptions> {
    if max_influences > skinlod_gltf::MAX_EXPORT_INFLUENCES {
        return Err(value_error(format!(
            "glTF files carry at most {} influences per vertex (JOINTS_0/1)",
            skinlod_gltf::MAX_EXPORT_INFLUENCES
        )));
    }
    if let Some(e) = max_error {
        if !(e >= 0.0 && e.is_finite()) {
            return Err(value_error(format!(
                "max error {e} must be a finite fraction >= 0"
            )));
        }
    }
    Ok(LodOptions {
        method: method.parse::<Method>().map_err(value_error)?,
        max_influences,
        max_error,
        poses,
        separate_meshes,
        samples,
        seams: seams.parse::<Seams>().map_err(value_error)?,
        refit,
    })
}

/// A failed run as the Python exception of its cause: `OSError` for i/o, else `ValueError`.
fn plan_error(e: PlanError) -> PyErr {
    let text = match std::error::Error::source(&e) {
        Some(cause) if !matches!(e, PlanError::Gltf(_)) => format!("{e}: {cause}"),
        _ => e.to_string(),
    };
    let io = match &e {
        PlanError::Gltf(g) | PlanError::Write { source: g, .. } => {
            matches!(g.kind, ErrorKind::Io(_))
        }
        PlanError::CreateDir { .. } => true,
        _ => false,
    };
    if io {
        PyOSError::new_err(text)
    } else {
        PyValueError::new_err(text)
    }
}

/// `Asset.simplify` / `Asset.lods`: the library's run, the one `skinlod simplify` /
/// `skinlod lods` make, without progress or printing.
fn make_lods(
    py: Python<'_>,
    asset: &skinlod_gltf::Asset,
    job: LodJob,
    options: &LodOptions,
) -> PyResult<Py<PyAny>> {
    let record = py
        .detach(|| skinlod_gltf::make_lods(asset, job, options, &mut ()))
        .map_err(plan_error)?;
    to_python(py, &record)
}

/// A report as Python data (dicts, lists, numbers), through its JSON.
fn to_python(py: Python<'_>, report: &impl serde::Serialize) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(report).map_err(value_error)?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

fn pose_options(
    frames: usize,
    fit_poses: usize,
    clips: Option<Vec<String>>,
    all_frames: bool,
) -> PoseOptions {
    PoseOptions {
        frames_per_clip: frames,
        clips: clips.map(|c| {
            c.into_iter()
                .map(skinlod_gltf::ClipSelector::Name)
                .collect()
        }),
        fit_count: fit_poses,
        all_frames_fit: all_frames,
        ..PoseOptions::default()
    }
}

fn py_poses(s: skinlod_gltf::SampledPoses) -> PyPoses {
    PyPoses {
        set: s.poses,
        fit_labels: s.fit_labels,
        heldout_labels: s.heldout_labels,
        synthetic: s.synthetic,
    }
}

/// Meshes of a file that share a border, welded into one mesh (`Asset.join`), so that
/// simplifying them together keeps the border closed.
#[pyclass(name = "Joined", module = "skinlod", frozen)]
struct PyJoined {
    asset: Arc<skinlod_gltf::Asset>,
    joined: skinlod_gltf::JoinedParts,
    mesh: Py<PyMesh>,
}

#[pymethods]
impl PyJoined {
    /// The glTF mesh indices joined, increasing.
    #[getter]
    fn members(&self) -> Vec<usize> {
        self.joined.members.clone()
    }

    /// The welded mesh (each member's primitives are consecutive triangle groups).
    #[getter]
    fn mesh(&self, py: Python<'_>) -> Py<PyMesh> {
        self.mesh.clone_ref(py)
    }

    /// Each member's triangle groups as `(start, end)`, for `simplify(parts=...)`: the
    /// members then share one budget without one pushing another below its share or
    /// crushing it against their border. Empty for a single member.
    #[getter]
    fn parts(&self) -> Vec<(u32, u32)> {
        self.joined
            .parts()
            .iter()
            .map(|r| (r.start, r.end))
            .collect()
    }

    /// The members' poses, sampled as `Asset.poses` samples a mesh's.
    #[pyo3(signature = (frames=default_frames(), fit_poses=default_fit_poses(), clips=None, all_frames=false))]
    fn poses(
        &self,
        py: Python<'_>,
        frames: usize,
        fit_poses: usize,
        clips: Option<Vec<String>>,
        all_frames: bool,
    ) -> PyResult<PyPoses> {
        let options = pose_options(frames, fit_poses, clips, all_frames);
        let (asset, part) = (&self.asset, &self.joined.part);
        let s = py
            .detach(|| skinlod_gltf::sample_poses_of(asset, part, &options))
            .map_err(gltf_error)?;
        Ok(py_poses(s))
    }

    /// Each member's share of `lod` (a simplification of `mesh`), in member order, each
    /// in its own primitives and attribute layout: the meshes to give `Asset.save`.
    fn split(&self, lod: &PyMesh) -> Vec<PyMesh> {
        self.joined
            .split(&lod.mesh)
            .into_iter()
            .map(|mesh| PyMesh { mesh })
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Joined({:?}, {} triangles)",
            self.joined.members,
            self.joined.part.mesh.triangle_count()
        )
    }
}

/// Loads a .glb or .gltf. `normals`: `"auto"` rebuilds hard-edged normals by a crease angle
/// on export when that reproduces the input, `"keep"` carries them as seams, `"rebuild"`
/// always rebuilds (at `crease_angle` degrees, default inferred). External buffers and
/// images are read only inside the model's folder unless `allow_outside_paths`.
#[pyfunction]
#[pyo3(signature = (path, normals="auto", crease_angle=None, allow_outside_paths=false))]
fn load(
    py: Python<'_>,
    path: PathBuf,
    normals: &str,
    crease_angle: Option<f64>,
    allow_outside_paths: bool,
) -> PyResult<PyAsset> {
    let normals = match normals {
        "auto" => NormalPolicy::Auto,
        "keep" => NormalPolicy::Keep,
        "rebuild" => NormalPolicy::Rebuild,
        other => {
            return Err(value_error(format!(
                "normals must be 'auto', 'keep' or 'rebuild', not '{other}'"
            )))
        }
    };
    let options = LoadOptions {
        normals,
        crease_angle,
        allow_outside_paths,
    };
    let asset = py
        .detach(move || skinlod_gltf::load_with(&path, &options))
        .map_err(gltf_error)?;
    let parts = asset
        .parts
        .iter()
        .map(|p| {
            Py::new(
                py,
                PyPart {
                    index: p.mesh_index,
                    name: p.name.clone(),
                    kind: if p.is_rigid() { "rigid" } else { "skinned" },
                    primitives: p.primitives.len(),
                    mesh: Py::new(
                        py,
                        PyMesh {
                            mesh: p.mesh.clone(),
                        },
                    )?,
                },
            )
        })
        .collect::<PyResult<_>>()?;
    Ok(PyAsset {
        asset: Arc::new(asset),
        parts,
    })
}

fn options(
    method: &str,
    max_influences: usize,
    max_error: Option<f64>,
    seams: &str,
    refit: bool,
) -> PyResult<SimplifyOptions> {
    Ok(SimplifyOptions {
        method: method.parse::<Method>().map_err(value_error)?,
        // The library's one rule: 0 is as many as a glTF file carries, so that every LOD
        // can be saved.
        max_influences: skinlod_gltf::influence_limit(max_influences),
        max_error,
        seams: seams.parse::<Seams>().map_err(value_error)?,
        refit: if refit {
            skinlod::refit::RefitOptions::default()
        } else {
            skinlod::refit::RefitOptions::OFF
        },
        ..SimplifyOptions::default()
    })
}

fn target(
    ratio: Option<f64>,
    triangles: Option<usize>,
    max_error: Option<f64>,
) -> PyResult<Target> {
    match (ratio, triangles) {
        (Some(_), Some(_)) => Err(value_error("give ratio or triangles, not both")),
        (Some(r), None) => Ok(Target::Ratio(r)),
        (None, Some(n)) => Ok(Target::Triangles(n)),
        (None, None) if max_error.is_some() => Ok(Target::Triangles(0)),
        (None, None) => Ok(Target::Ratio(0.5)),
    }
}

/// Simplifies `mesh` against the fit poses of `poses` (none: the bind pose only) to
/// `ratio` of its triangles or to `triangles`, with `method` `"articulated"` (new rest
/// positions and weights per collapse, the paper's method), `"decoro"`, `"mohr"` or
/// `"static"`, at most `max_influences` per vertex (0: as many as glTF allows, 8). `max_error` stops early at that RMS error,
/// a fraction of the bounding-box diagonal (alone, it simplifies as far as it allows).
/// `seams`: `"price"` (default) lets collapses cross UV seams and remove their junctions,
/// charged for the texture that slides; `"keep"` moves seams only along themselves.
/// `refit` (default on): the articulated method's positions are refitted to the original
/// surface in the fit poses once the collapses are done (`skinlod::refit`).
///
/// `parts` (e.g. `Joined.parts`): ranges `(start, end)` of triangle groups that share the
/// budget, each kept from vanishing, and from being pushed below its own share, or crushed
/// against their border, by a part its seams hold up (it then stops where it is no worse
/// than simplified alone).
#[pyfunction]
#[pyo3(signature = (mesh, poses=None, ratio=None, triangles=None, method="articulated", max_influences=DEFAULT_MAX_INFLUENCES, max_error=None, parts=None, seams="price", refit=true))]
#[allow(clippy::too_many_arguments)]
fn simplify(
    py: Python<'_>,
    mesh: &PyMesh,
    poses: Option<&PyPoses>,
    ratio: Option<f64>,
    triangles: Option<usize>,
    method: &str,
    max_influences: usize,
    max_error: Option<f64>,
    parts: Option<Vec<(u32, u32)>>,
    seams: &str,
    refit: bool,
) -> PyResult<PyMesh> {
    let t = target(ratio, triangles, max_error)?;
    let o = options(method, max_influences, max_error, seams, refit)?;
    let fit: &[Pose] = poses.map_or(&[], |p| &p.set.fit);
    let m = &mesh.mesh;
    let parts = ranges(parts);
    let mut out = py
        .detach(|| skinlod::simplify_parts_chain(m, fit, &parts, &[t], &o, &mut |_| {}))
        .map_err(value_error)?;
    Ok(PyMesh {
        mesh: out.remove(0),
    })
}

fn ranges(parts: Option<Vec<(u32, u32)>>) -> Vec<std::ops::Range<u32>> {
    parts
        .unwrap_or_default()
        .into_iter()
        .map(|(a, b)| a..b)
        .collect()
}

/// A LOD chain in one pass: one mesh per ratio, each a further simplification of the last
/// (`parts` as in `simplify`).
#[pyfunction]
#[pyo3(signature = (mesh, poses, ratios, method="articulated", max_influences=DEFAULT_MAX_INFLUENCES, parts=None, seams="price", refit=true))]
#[allow(clippy::too_many_arguments)]
fn simplify_chain(
    py: Python<'_>,
    mesh: &PyMesh,
    poses: Option<&PyPoses>,
    ratios: Vec<f64>,
    method: &str,
    max_influences: usize,
    parts: Option<Vec<(u32, u32)>>,
    seams: &str,
    refit: bool,
) -> PyResult<Vec<PyMesh>> {
    let o = options(method, max_influences, None, seams, refit)?;
    let fit: &[Pose] = poses.map_or(&[], |p| &p.set.fit);
    let targets: Vec<Target> = ratios.into_iter().map(Target::Ratio).collect();
    let m = &mesh.mesh;
    let parts = ranges(parts);
    let out = py
        .detach(|| skinlod::simplify_parts_chain(m, fit, &parts, &targets, &o, &mut |_| {}))
        .map_err(value_error)?;
    Ok(out.into_iter().map(|mesh| PyMesh { mesh }).collect())
}

fn summary<'py>(
    py: Python<'py>,
    s: &Summary,
    poses: usize,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    if poses == 0 {
        return Ok(None);
    }
    let d = PyDict::new(py);
    d.set_item("rms", s.rms)?;
    d.set_item("max", s.max)?;
    d.set_item("worst_rms", s.worst_rms)?;
    d.set_item(
        "per_pose_rms",
        s.per_pose.iter().map(|p| p.rms).collect::<Vec<_>>(),
    )?;
    Ok(Some(d))
}

/// The pose-aware error of `simplified` against `original`: two-sided sampled surface
/// distance in each fit and held-out pose of `poses`, as fractions of the posed original's
/// bounding-box diagonal. Returns `{"fit": {...}, "heldout": {...}}` with `rms` (mean over
/// poses), `max` (worst pose), `worst_rms` and `per_pose_rms`; a set without poses is None.
#[pyfunction]
#[pyo3(signature = (original, simplified, poses, samples=20000))]
fn evaluate<'py>(
    py: Python<'py>,
    original: &PyMesh,
    simplified: &PyMesh,
    poses: &PyPoses,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let (o, s, set) = (&original.mesh, &simplified.mesh, &poses.set);
    let options = MetricOptions {
        samples,
        ..MetricOptions::default()
    };
    let report = py.detach(|| Reference::new(o, set, &options).evaluate(s));
    let d = PyDict::new(py);
    d.set_item("fit", summary(py, &report.fit, poses.set.fit.len())?)?;
    d.set_item(
        "heldout",
        summary(py, &report.heldout, poses.set.heldout.len())?,
    )?;
    Ok(d)
}

/// The built-in `column` (a tessellated square column on 7 bones, 4 fit poses; 114,688
/// triangles at resolution 1) with `heldout` held-out poses: (Mesh, Poses).
#[pyfunction]
#[pyo3(signature = (resolution=1.0, heldout=8))]
fn column(resolution: f64, heldout: usize) -> (PyMesh, PyPoses) {
    model(skinlod::models::column(resolution, heldout))
}

/// The built-in `creature` (a body with 24 legs on 60 bones, 5 fit poses; 197,504
/// triangles at resolution 1): (Mesh, Poses).
#[pyfunction]
#[pyo3(signature = (resolution=1.0, heldout=8))]
fn creature(resolution: f64, heldout: usize) -> (PyMesh, PyPoses) {
    model(skinlod::models::creature(resolution, heldout))
}

fn model(m: skinlod::models::Model) -> (PyMesh, PyPoses) {
    let poses = PyPoses {
        fit_labels: (0..m.poses.fit.len()).map(|i| format!("fit {i}")).collect(),
        heldout_labels: (0..m.poses.heldout.len())
            .map(|i| format!("heldout {i}"))
            .collect(),
        set: m.poses,
        synthetic: false,
    };
    (PyMesh { mesh: m.mesh }, poses)
}

/// The extension module, `skinlod._skinlod`: everything the package `skinlod`
/// (python/skinlod/__init__.py) re-exports, plus the private functions of
/// `skinlod.batch` (see the `batch` module here).
#[pymodule]
#[pyo3(name = "_skinlod")]
fn skinlod_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMesh>()?;
    m.add_class::<PyPoses>()?;
    m.add_class::<PyPart>()?;
    m.add_class::<PyAsset>()?;
    m.add_class::<PyJoined>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(simplify, m)?)?;
    m.add_function(wrap_pyfunction!(simplify_chain, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(column, m)?)?;
    m.add_function(wrap_pyfunction!(creature, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    batch::register(m)?;
    Ok(())
}
