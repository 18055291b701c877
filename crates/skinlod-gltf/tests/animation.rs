//! Animation sampling against closed forms, on a hand-built two-joint glTF.

mod common;

use common::{skinned_quad, write_glb, AnimSpec, Scratch};
use glam::{DAffine3, DQuat, DVec3};
use skinlod_gltf::{load, node_trs_at, sample_poses, skin_matrices_at, PoseOptions};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn z_quat(deg: f64) -> [f32; 4] {
    let h = deg * DEG / 2.0;
    [0.0, 0.0, h.sin() as f32, h.cos() as f32]
}

fn z_angle(q: DQuat) -> f64 {
    let q = if q.w < 0.0 { -q } else { q };
    2.0 * q.z.atan2(q.w) / DEG
}

fn asset_with(spec: AnimSpec, dir: &Scratch) -> skinlod_gltf::Asset {
    let (doc, bin) = skinned_quad(Some(spec));
    let path = dir.path("anim.glb");
    write_glb(&path, &doc, &bin);
    load(&path).unwrap()
}

/// The skin matrix of joint 1 when it is rotated by `deg` about Z: T(0,1,0) R T(0,-1,0).
fn joint1_skin(deg: f64) -> DAffine3 {
    DAffine3::from_translation(DVec3::Y)
        * DAffine3::from_quat(DQuat::from_rotation_z(deg * DEG))
        * DAffine3::from_translation(-DVec3::Y)
}

fn assert_affine_eq(a: &DAffine3, b: &DAffine3, tol: f64) {
    let d = (a.matrix3 - b.matrix3).abs().to_cols_array();
    let t = (a.translation - b.translation).abs();
    assert!(
        d.iter().all(|&x| x < tol) && t.max_element() < tol,
        "{a:?} != {b:?}"
    );
}

#[test]
fn linear_rotation_is_slerp() {
    let dir = Scratch::new("linear");
    let mut values = Vec::new();
    for d in [0.0, 90.0, 180.0] {
        values.extend(z_quat(d));
    }
    let asset = asset_with(
        AnimSpec {
            interpolation: "LINEAR",
            path: "rotation",
            times: vec![0.0, 1.0, 2.0],
            values,
        },
        &dir,
    );
    for &t in &[0.0, 0.25, 0.5, 1.0, 1.3, 1.75, 2.0, 3.0, -1.0] {
        let (tr, r, s) = node_trs_at(&asset, Some(0), 1, t).unwrap();
        let want = 90.0 * t.clamp(0.0, 2.0);
        assert!(
            (z_angle(r) - want).abs() < 1e-4,
            "t={t}: {} vs {want}",
            z_angle(r)
        );
        assert!((tr - DVec3::Y).length() < 1e-12 && (s - DVec3::ONE).length() < 1e-12);
        let skin = skin_matrices_at(&asset, 0, Some(0), t).unwrap();
        assert_affine_eq(&skin[0], &DAffine3::IDENTITY, 1e-6);
        assert_affine_eq(&skin[1], &joint1_skin(want), 1e-5);
    }
}

#[test]
fn step_holds_the_previous_key() {
    let dir = Scratch::new("step");
    let mut values = Vec::new();
    for d in [10.0, 50.0, 120.0] {
        values.extend(z_quat(d));
    }
    let asset = asset_with(
        AnimSpec {
            interpolation: "STEP",
            path: "rotation",
            times: vec![0.0, 1.0, 2.0],
            values,
        },
        &dir,
    );
    for &(t, want) in &[
        (0.0, 10.0),
        (0.5, 10.0),
        (0.999, 10.0),
        (1.0, 50.0),
        (1.7, 50.0),
        (2.0, 120.0),
        (5.0, 120.0),
    ] {
        let (_, r, _) = node_trs_at(&asset, Some(0), 1, t).unwrap();
        assert!((z_angle(r) - want).abs() < 1e-4, "t={t}: {}", z_angle(r));
    }
}

#[test]
fn cubic_spline_translation_reproduces_a_cubic() {
    // Hermite splines reproduce cubics exactly when the tangents are the derivatives, and
    // only when the stored tangents are scaled by the key interval (here 1 s and 2 s).
    let dir = Scratch::new("cubic");
    let times = [0.0f32, 1.0, 3.0];
    let f = |t: f64| t * t * t - 2.0 * t;
    let df = |t: f64| 3.0 * t * t - 2.0;
    let mut values = Vec::new();
    for &t in &times {
        let t = t as f64;
        let tangent = [df(t) as f32, 0.0, 0.0];
        values.extend(tangent);
        values.extend([f(t) as f32, 1.0, 0.0]);
        values.extend(tangent);
    }
    let asset = asset_with(
        AnimSpec {
            interpolation: "CUBICSPLINE",
            path: "translation",
            times: times.to_vec(),
            values,
        },
        &dir,
    );
    for i in 0..=30 {
        let t = i as f64 * 0.1;
        let (tr, _, _) = node_trs_at(&asset, Some(0), 1, t).unwrap();
        assert!((tr.x - f(t)).abs() < 1e-4, "t={t}: {} vs {}", tr.x, f(t));
        assert!((tr.y - 1.0).abs() < 1e-6);
    }
}

#[test]
fn cubic_spline_rotation_with_zero_tangents_is_smoothstep_nlerp() {
    let dir = Scratch::new("cubicrot");
    let mut values = Vec::new();
    for d in [0.0, 90.0] {
        values.extend([0.0; 4]);
        values.extend(z_quat(d));
        values.extend([0.0; 4]);
    }
    let asset = asset_with(
        AnimSpec {
            interpolation: "CUBICSPLINE",
            path: "rotation",
            times: vec![0.0, 2.0],
            values,
        },
        &dir,
    );
    let half = 45.0 * DEG;
    for i in 0..=20 {
        let t = i as f64 * 0.1;
        let s = t / 2.0;
        let u = 3.0 * s * s - 2.0 * s * s * s;
        // normalize((1-u) q0 + u q1) with q0 = identity, q1 = 90 deg about Z.
        let want = 2.0 * (u * half.sin()).atan2((1.0 - u) + u * half.cos()) / DEG;
        let (_, r, _) = node_trs_at(&asset, Some(0), 1, t).unwrap();
        assert!(
            (z_angle(r) - want).abs() < 1e-4,
            "t={t}: {} vs {want}",
            z_angle(r)
        );
        assert!((r.length() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn sampled_poses_follow_the_animation() {
    let dir = Scratch::new("poses");
    let mut values = Vec::new();
    for d in [0.0, 90.0] {
        values.extend(z_quat(d));
    }
    let asset = asset_with(
        AnimSpec {
            interpolation: "LINEAR",
            path: "rotation",
            times: vec![0.0, 1.0],
            values,
        },
        &dir,
    );
    let opts = PoseOptions {
        frames_per_clip: 11,
        fit_count: 4,
        ..Default::default()
    };
    let s = sample_poses(&asset, 0, &opts).unwrap();
    // t = 0 is the bind pose, so 10 distinct frames remain: 3 fit, 7 held out.
    assert_eq!(s.poses.fit.len(), 4);
    assert_eq!(s.poses.heldout.len(), 7);
    assert!(!s.synthetic);
    assert_eq!(s.fit_labels[0], "bind");
    assert_eq!(s.poses.fit[0], skinlod::Pose::bind(2));
    // Farthest first: the end of the clip, then the middle.
    assert_eq!(s.fit_labels[1], "'bend' t=1.000s");
    assert_eq!(s.fit_labels[2], "'bend' t=0.500s");
    for (pose, label) in s
        .poses
        .fit
        .iter()
        .chain(&s.poses.heldout)
        .zip(s.fit_labels.iter().chain(&s.heldout_labels))
        .skip(1)
    {
        let t: f64 = label
            .trim_start_matches("'bend' t=")
            .trim_end_matches('s')
            .parse()
            .unwrap();
        assert_affine_eq(&pose.skin[1], &joint1_skin(90.0 * t), 1e-5);
        assert_affine_eq(&pose.skin[0], &DAffine3::IDENTITY, 1e-9);
    }
    // Deterministic.
    assert_eq!(sample_poses(&asset, 0, &opts).unwrap(), s);
    // All frames as fit poses.
    let all = sample_poses(
        &asset,
        0,
        &PoseOptions {
            all_frames_fit: true,
            ..opts.clone()
        },
    )
    .unwrap();
    assert_eq!(all.poses.fit.len(), 11);
    assert!(all.poses.heldout.is_empty());
    // Unknown clip names are errors that list the clips.
    let err = sample_poses(
        &asset,
        0,
        &PoseOptions {
            clips: Some(vec!["nope".into()]),
            ..opts.clone()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("bend"), "{err}");
    // Clips by index work too.
    let by_index = sample_poses(
        &asset,
        0,
        &PoseOptions {
            clips: Some(vec![skinlod_gltf::ClipSelector::Index(0)]),
            ..opts
        },
    )
    .unwrap();
    assert_eq!(by_index.poses, s.poses);
}

#[test]
fn no_animation_generates_poses() {
    let dir = Scratch::new("noanim");
    let (doc, bin) = skinned_quad(None);
    let path = dir.path("static.glb");
    write_glb(&path, &doc, &bin);
    let asset = load(&path).unwrap();
    let opts = PoseOptions::default();
    let s = sample_poses(&asset, 0, &opts).unwrap();
    assert!(s.synthetic);
    assert!(
        s.notes.iter().any(|n| n.contains("generated")),
        "{:?}",
        s.notes
    );
    assert_eq!(s.poses.fit.len(), opts.fit_count);
    assert_eq!(
        s.poses.fit.len() + s.poses.heldout.len(),
        1 + opts.frames_per_clip
    );
    // Joint 1's rotation is at most 35 degrees from rest (joint 0 rotates it too, so its
    // skin matrix can turn up to 70 degrees).
    for p in s.poses.fit.iter().chain(&s.poses.heldout) {
        let r0 = DQuat::from_mat3(&p.skin[0].matrix3);
        let r1 = DQuat::from_mat3(&p.skin[1].matrix3);
        assert!(r0.angle_between(DQuat::IDENTITY) <= 35.0 * DEG + 1e-9);
        assert!((r0.inverse() * r1).angle_between(DQuat::IDENTITY) <= 35.0 * DEG + 1e-9);
    }
    assert_eq!(sample_poses(&asset, 0, &opts).unwrap(), s);
}

/// A file of very many clips is sampled within a frame budget (fewer frames per clip, then
/// evenly spaced clips), with a note saying how; it used to take minutes.
#[test]
fn many_clips_are_sampled_within_the_frame_budget() {
    let dir = Scratch::new("many-clips");
    let half = |deg: f32| (deg.to_radians() / 2.0).sin_cos();
    let (s, c) = half(60.0);
    let (mut doc, bin) = skinned_quad(Some(AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times: vec![0.0, 1.0],
        values: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s, c],
    }));
    for (n, expect) in [
        (300, "300 clips x 30 frames is more than the 4096 frames a part is sampled at: every clip sampled at 13 frames"),
        (3000, "3000 clips x 30 frames is more than the 4096 frames a part is sampled at: 2048 of them, evenly spaced, sampled at 2 frames"),
    ] {
        let clip = doc["animations"][0].clone();
        doc["animations"] = serde_json::Value::from(
            (0..n)
                .map(|i| {
                    let mut c = clip.clone();
                    c["name"] = serde_json::json!(format!("clip{i}"));
                    c
                })
                .collect::<Vec<_>>(),
        );
        let path = dir.path(&format!("clips{n}.glb"));
        write_glb(&path, &doc, &bin);
        let asset = load(&path).unwrap();
        let poses = sample_poses(&asset, 0, &PoseOptions::default()).unwrap();
        assert!(poses.notes.iter().any(|x| x == expect), "{n}: {:?}", poses.notes);
        assert!(poses.poses.fit.len() >= 2, "{n}: the clip's poses are still found");
    }
}
