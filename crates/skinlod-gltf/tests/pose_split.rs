//! The fit / held-out split of sampled poses: a held-out pose is never one the simplifier
//! was fitted to, on real files with several clips and on a built-in model.

mod common;

use common::{models_dir, Scratch};
use glam::DAffine3;
use skinlod::Pose;
use skinlod_gltf::{load, sample_poses, Asset, BuildOptions, PoseOptions, PoseSource};

/// Whether two poses have the same skin matrices to 1e-9.
fn same_pose(a: &Pose, b: &Pose) -> bool {
    a.skin.len() == b.skin.len()
        && a.skin
            .iter()
            .zip(&b.skin)
            .all(|(x, y): (&DAffine3, &DAffine3)| x.abs_diff_eq(*y, 1e-9))
}

/// Fit and held-out pose counts, and the clips of the held-out frames.
type Split = (usize, usize, Vec<usize>);

/// Checks the split of every skinned part of `asset` under `options`; returns the number of
/// fit and held-out frames of the part with the most triangles and the clips its held-out
/// frames come from.
fn check_split(asset: &Asset, options: &PoseOptions, what: &str) -> Split {
    let mut main: Option<(usize, Split)> = None;
    for (i, part) in asset.parts.iter().enumerate() {
        if part.is_rigid() {
            continue;
        }
        let s = sample_poses(asset, i, options).unwrap();
        let label = format!(
            "{what}, mesh {} '{}', {options:?}",
            part.mesh_index, part.name
        );
        assert_eq!(s.fit_sources.len(), s.poses.fit.len(), "{label}");
        assert_eq!(s.heldout_sources.len(), s.poses.heldout.len(), "{label}");
        assert_eq!(s.fit_sources.first(), Some(&PoseSource::Bind), "{label}");
        assert!(
            !s.heldout_sources.contains(&PoseSource::Bind),
            "{label}: the bind pose is held out"
        );
        for (h, src) in s.heldout_sources.iter().enumerate() {
            assert!(
                !s.fit_sources.contains(src),
                "{label}: held-out frame {} ({src:?}) is also a fit frame",
                s.heldout_labels[h]
            );
            assert!(
                !s.heldout_sources[..h].contains(src),
                "{label}: held-out frame {src:?} is listed twice"
            );
            let pose = &s.poses.heldout[h];
            if let Some(f) = s.poses.fit.iter().position(|q| same_pose(q, pose)) {
                panic!(
                    "{label}: held-out frame {} is the fit pose {}",
                    s.heldout_labels[h], s.fit_labels[f]
                );
            }
        }
        let clips: Vec<usize> = {
            let mut c: Vec<usize> = s
                .heldout_sources
                .iter()
                .filter_map(|src| match src {
                    PoseSource::Frame { clip, .. } => Some(*clip),
                    _ => None,
                })
                .collect();
            c.sort();
            c.dedup();
            c
        };
        let tris = part.mesh.triangle_count();
        if main.as_ref().is_none_or(|(t, _)| tris > *t) {
            main = Some((tris, (s.poses.fit.len(), s.poses.heldout.len(), clips)));
        }
    }
    main.expect("a skinned part").1
}

/// The option sets checked: the defaults (8 fit poses, at most 32 held out), every frame
/// left over held out, and fewer frames and fit poses.
fn option_sets() -> Vec<PoseOptions> {
    vec![
        PoseOptions::default(),
        PoseOptions {
            max_heldout: None,
            ..PoseOptions::default()
        },
        PoseOptions {
            frames_per_clip: 10,
            fit_count: 4,
            ..PoseOptions::default()
        },
    ]
}

/// On Fox (3 clips), RobotExpressive (14 clips, 19 meshes) and CesiumMan (1 clip), no
/// held-out (clip, time) of any skinned mesh is a fit one, none is the bind pose or listed
/// twice, and no held-out pose has a fit pose's skin matrices; the main mesh has fit and
/// held-out frames (the check is not vacuous) and, on the multi-clip files with the default
/// options, held-out frames from more than one clip.
#[test]
fn held_out_frames_are_not_fit_frames_on_real_files() {
    let Some(models) = models_dir() else { return };
    for (file, clips) in [
        ("Fox.glb", 3),
        ("RobotExpressive.glb", 14),
        ("CesiumMan.glb", 1),
    ] {
        let asset = load(models.join(file)).unwrap();
        assert_eq!(asset.clip_names().len(), clips, "{file}");
        for options in option_sets() {
            let (fit, held, from) = check_split(&asset, &options, file);
            assert!(
                fit > 1 && held > 0,
                "{file} {options:?}: {fit} fit, {held} held out"
            );
            if clips > 1 {
                assert!(
                    from.len() > 1,
                    "{file} {options:?}: held-out frames from clips {from:?}"
                );
            }
        }
    }
}

/// The built-in models' own pose sets hold out poses that are not fit poses, and, written
/// as a .glb (clips `fit` and `heldout`) and sampled back, the file's split is disjoint too.
#[test]
fn held_out_frames_are_not_fit_frames_on_built_in_models() {
    let dir = Scratch::new("pose-split");
    for model in [
        skinlod::models::column(0.1, 6),
        skinlod::models::creature(0.1, 6),
    ] {
        let ps = &model.poses;
        assert!(!ps.fit.is_empty() && !ps.heldout.is_empty());
        for (h, pose) in ps.heldout.iter().enumerate() {
            assert!(
                !ps.fit.iter().any(|q| same_pose(q, pose)),
                "{}: held-out pose {h} is a fit pose",
                model.name
            );
        }
        let path = dir.path(&format!("{}.glb", model.name));
        skinlod_gltf::write_model(&path, &model, &BuildOptions::default()).unwrap();
        let asset = load(&path).unwrap();
        for options in option_sets() {
            let (fit, held, from) = check_split(&asset, &options, &model.name);
            assert!(
                fit > 1 && held > 0,
                "{} {options:?}: {fit} fit, {held} held out",
                model.name
            );
            assert!(!from.is_empty());
        }
    }
}
