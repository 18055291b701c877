//! The settings of a batch, as the manifest records them and a re-run compares them.

use crate::{
    ClipSelector, LoadOptions, LodOptions, NormalPolicy, PoseOptions, DEFAULT_LOD_RATIOS,
    MAX_EXPORT_INFLUENCES,
};
use serde::{Deserialize, Serialize};
use skinlod::{Method, Seams};

/// Every choice that changes what a batch writes for a file: the levels and the options
/// of `skinlod simplify` / `skinlod lods`, flat and by their flag names, so that a line of
/// `manifest.jsonl` says how its outputs were made and a re-run can tell whether they
/// still match (limits such as a timeout do not change the bytes and are not here).
///
/// `ratio` makes one LOD per file, as `skinlod simplify --ratio`; otherwise `ratios` (by
/// default [`DEFAULT_LOD_RATIOS`]) makes a chain, as `skinlod lods --ratios`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatchOptions {
    /// One LOD per file keeping this fraction of every mesh (`<stem>.glb`).
    pub ratio: Option<f64>,
    /// A chain per file, level `i` as `<stem>_lod<i>.glb` (ignored when `ratio` is set).
    pub ratios: Vec<f64>,
    /// Error model: `static`, `mohr`, `decoro` or `articulated`.
    pub method: String,
    /// Most influences per vertex (0 = as many as glTF allows).
    pub max_influences: usize,
    /// Error bound, a fraction of each mesh's bounding-box diagonal.
    pub max_error: Option<f64>,
    /// `auto`, `keep` or `rebuild`.
    pub normals: String,
    /// Crease angle in degrees for rebuilt normals (`None`: inferred).
    pub crease_angle: Option<f64>,
    /// Read external files outside each model's folder too.
    pub allow_outside_paths: bool,
    /// Frames sampled per clip.
    pub frames: usize,
    /// Fit (example) poses, the bind pose included.
    pub fit_poses: usize,
    /// Clips to sample by name or index (`None`: all).
    pub clips: Option<Vec<String>>,
    /// Fit to every sampled frame.
    pub all_frames: bool,
    /// Simplify meshes that share a border separately.
    pub separate_meshes: bool,
    /// Samples per pose for the error report (`None`: the default budget).
    pub samples: Option<usize>,
    /// `keep` or `price`: what collapses may do at seams ([`skinlod::Seams`]).
    pub seams: String,
    /// Refit the articulated method's positions to the original surface
    /// ([`LodOptions::refit`]).
    pub refit: bool,
}

impl Default for BatchOptions {
    fn default() -> Self {
        let lod = LodOptions::default();
        BatchOptions {
            ratio: None,
            ratios: DEFAULT_LOD_RATIOS.to_vec(),
            method: lod.method.name().into(),
            max_influences: lod.max_influences,
            max_error: lod.max_error,
            normals: "auto".into(),
            crease_angle: None,
            allow_outside_paths: false,
            frames: lod.poses.frames_per_clip,
            fit_poses: lod.poses.fit_count,
            clips: None,
            all_frames: lod.poses.all_frames_fit,
            separate_meshes: lod.separate_meshes,
            samples: lod.samples,
            seams: lod.seams.name().into(),
            refit: lod.refit,
        }
    }
}

impl BatchOptions {
    /// Fails with a message naming the option when a value is out of range, so that a bad
    /// batch stops before its first file rather than failing every one.
    pub fn check(&self) -> Result<(), String> {
        let ratios = match self.ratio {
            Some(r) => vec![r],
            None => self.ratios.clone(),
        };
        if ratios.is_empty() {
            return Err("ratios: a chain needs at least one level".into());
        }
        if let Some(r) = ratios.iter().find(|&&r| !(r > 0.0 && r <= 1.0)) {
            return Err(format!("ratio {r} is not in (0, 1]"));
        }
        self.method()?;
        self.seams()?;
        self.normal_policy()?;
        if self.max_influences > MAX_EXPORT_INFLUENCES {
            return Err(format!(
                "max_influences {}: glTF files carry at most {MAX_EXPORT_INFLUENCES} influences per vertex",
                self.max_influences
            ));
        }
        if let Some(e) = self.max_error {
            if !(e >= 0.0 && e.is_finite()) {
                return Err(format!("max_error {e} must be a finite fraction >= 0"));
            }
        }
        if let Some(a) = self.crease_angle {
            if !(0.0..=180.0).contains(&a) {
                return Err(format!("crease_angle {a} is not in [0, 180] degrees"));
            }
        }
        Ok(())
    }

    /// The options as a manifest records them: with a single `ratio`, `ratios` is empty
    /// (it is not used), so that two callers asking for the same LOD write the same line.
    pub fn normalized(&self) -> BatchOptions {
        let mut o = self.clone();
        if o.ratio.is_some() {
            o.ratios.clear();
        }
        o
    }

    fn method(&self) -> Result<Method, String> {
        self.method
            .parse()
            .map_err(|e: skinlod::Error| e.to_string())
    }

    fn seams(&self) -> Result<Seams, String> {
        self.seams
            .parse()
            .map_err(|e: skinlod::Error| e.to_string())
    }

    fn normal_policy(&self) -> Result<NormalPolicy, String> {
        match self.normals.as_str() {
            "auto" => Ok(NormalPolicy::Auto),
            "keep" => Ok(NormalPolicy::Keep),
            "rebuild" => Ok(NormalPolicy::Rebuild),
            other => Err(format!("normals '{other}': expected auto, keep or rebuild")),
        }
    }

    /// How files are read, as `skinlod simplify` reads them with the same flags.
    pub fn load_options(&self) -> Result<LoadOptions, String> {
        Ok(LoadOptions {
            normals: self.normal_policy()?,
            crease_angle: self.crease_angle,
            allow_outside_paths: self.allow_outside_paths,
        })
    }

    /// How files are simplified, as `skinlod simplify` does with the same flags.
    pub fn lod_options(&self) -> Result<LodOptions, String> {
        Ok(LodOptions {
            method: self.method()?,
            max_influences: self.max_influences,
            max_error: self.max_error,
            poses: PoseOptions {
                frames_per_clip: self.frames,
                clips: self
                    .clips
                    .as_ref()
                    .map(|c| c.iter().map(|s| ClipSelector::Name(s.clone())).collect()),
                fit_count: self.fit_poses,
                all_frames_fit: self.all_frames,
                ..PoseOptions::default()
            },
            separate_meshes: self.separate_meshes,
            samples: self.samples,
            seams: self.seams()?,
            refit: self.refit,
        })
    }
}
