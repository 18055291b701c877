//! # skinlod-gltf: glTF 2.0 in and out of [`skinlod`]
//!
//! * [`load`] reads a .glb or .gltf (external buffers and images resolved next to it) and
//!   turns every glTF mesh into a [`Part`]: one welded [`skinlod::SkinnedMesh`] combining the
//!   mesh's triangle primitives, with an [`AttributeLayout`] that says how normals, tangents,
//!   UVs, colours and morph deltas are packed into the per-wedge attributes.
//! * [`sample_poses`] samples the file's animations into a [`skinlod::PoseSet`]: fit poses
//!   (the bind pose plus farthest-point-sampled frames) and held-out poses, or generated
//!   poses when the file has no usable animation.
//! * [`welded_groups`] finds the meshes that share a border (one surface written as a mesh
//!   per material) and [`JoinedParts`] welds them into one part to simplify, with
//!   [`sample_poses_of`] for its poses and [`JoinedParts::split`] back to each mesh, so that
//!   the LOD does not crack open along the border.
//! * [`make_lods`] is the whole job of `skinlod simplify` / `skinlod lods` on a loaded file:
//!   [`AssetPlan`] (welds, poses, the rigid rule, budgets, the influence limit, all defaults
//!   in [`LodOptions`]), simplification to every level, the error report, the files written
//!   (a chain all or nothing), and the report of `--json`.
//! * [`ScenePoser`] poses the whole scene (every mesh node, skinned or rigid) in world space
//!   at any time of any clip, as one triangle soup: what a viewer draws, independent of how
//!   the file splits it into nodes, meshes and primitives (used by `skinlod compare`).
//! * [`save`] writes a .glb with the geometry of chosen parts replaced (e.g. by
//!   `skinlod::simplify` output) and everything else (materials, textures, skins,
//!   animations, node hierarchy, extensions) kept.
//! * [`write_skinned`] (and [`write_model`] for the built-in [`skinlod::models`]) writes a
//!   mesh that never came from a file as a new animated .glb: a joint node hierarchy, a
//!   skin, the mesh with computed normals, and one animation per clip of poses.
//!
//! Every failure is a [`GltfError`] that names the file and the place in it; no input
//! makes these functions panic: every index into the document or its buffers is checked.
//!
//! Compressed and quantised files are read: `KHR_mesh_quantization` (gltfpack's default
//! output), sparse accessors, and buffer views compressed with `EXT_meshopt_compression` or
//! `KHR_meshopt_compression` (`gltfpack -c`/`-cc`/`-ce khr`), decoded once per view with
//! meshoptimizer's decoders after checking the extension against its spec, within the
//! import's memory budget (docs/security.md); the output is written uncompressed.
//!
//! Not supported (refused with [`ErrorKind::Unsupported`]): `KHR_draco_mesh_compression`
//! when required, because no Draco decoder fit for untrusted files can be built in yet (the
//! one pure-Rust decoder is an alpha pre-release, the others run Google's C++ library, where
//! a malformed stream can crash the process instead of failing cleanly): decompress with
//! glTF Transform or Blender first (gltfpack does not read Draco). An optional Draco
//! extension is read from its uncompressed fallback. Also refused: URIs with a scheme other
//! than `data:`.
//!
//! ```no_run
//! let asset = skinlod_gltf::load("Fox.glb")?;
//! let poses = skinlod_gltf::sample_poses(&asset, 0, &skinlod_gltf::PoseOptions::default())?;
//! println!("{} fit poses, {} held out", poses.poses.fit.len(), poses.poses.heldout.len());
//! let copy = asset.parts[0].mesh.clone();
//! skinlod_gltf::save(&asset, &[(0, &copy)], "Fox-copy.glb")?;
//! # Ok::<(), skinlod_gltf::GltfError>(())
//! ```

#![warn(missing_docs)]

mod anim;
pub mod batch;
mod build;
mod container;
mod doc;
mod error;
mod export;
mod import;
mod job;
mod join;
mod lods;
mod meshopt;
mod normals;
mod quantize;
mod report;
mod scene;

/// The version of skinlod that writes the files (in a batch's manifest: another version may
/// write other bytes, so a re-run redoes the files).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

pub use anim::{
    node_trs_at, sample_poses, sample_poses_of, skin_matrices_at, ClipSelector, PoseOptions,
    PoseSource, SampledPoses,
};
pub use build::{model_clips, write_model, write_skinned, BuildOptions, BuildReport, PoseClip};
pub use container::{write_atomic, Staged};
pub use error::{ErrorKind, GltfError};
pub use export::{save, SaveReport, MAX_EXPORT_INFLUENCES};
pub use import::{
    load, load_with, Asset, AttributeColumn, AttributeKind, AttributeLayout, LoadOptions,
    NormalPolicy, Part, PartKind, PrimitiveInfo, WeightFormat,
};
pub use job::{make_lods, LodJob, LodRecord, Observer, Stage};
pub use join::{welded_groups, JoinedParts};
pub use lods::{
    check_one_skin_per_mesh, file_ratio, influence_limit, lod_paths, AssetLods, AssetPlan,
    LodOptions, PlanError, Weld, DEFAULT_LOD_RATIOS, DEFAULT_MAX_INFLUENCES, DEFAULT_RATIO,
};
pub use quantize::{float_weights, quantize_weights};
pub use report::{
    samples_of, ErrorPair, LevelReport, LodReport, LodsReport, MeshReport, PrimitiveReport,
    SimplifyReport, Timings, WeldReport, MIN_MESH_SAMPLES, MIN_PRIMITIVE_SAMPLES, REPORT_SAMPLES,
    SAMPLES_PER_TRIANGLE,
};
pub use scene::{posed_scene, select_clips, MeshInstance, ScenePoser, SceneSoup, TexturedScene};

/// The glTF JSON model used by [`Asset::document`] (re-exported `gltf-json`).
pub use gltf::json;
