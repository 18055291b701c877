//! Poses generated for files without usable animation are real, distinct poses.
//!
//! `sample_poses` makes `frames_per_clip` poses from the skeleton when the clips give fewer
//! than 4 distinct poses (every joint turned by up to `synthetic_angle_deg` about a random
//! axis). An upper bound on the joint angles alone is passed by a generator that returns the
//! bind pose, the same pose over and over, or poses that barely move; the simplifier would
//! then fit the bind pose only and its held-out report would measure nothing. These tests
//! check, on a built-in model written without clips and on a real clip-less character, that
//! every generated pose (fit and held out) differs from the bind pose and from every other
//! one by a real rotation, and moves the surface by a real fraction of its size.

mod common;

use common::Scratch;
use glam::{DMat3, DVec3};
use skinlod::{Pose, SkinnedMesh};
use skinlod_gltf::{sample_poses, Asset, BuildOptions, PoseOptions, PoseSource};

/// Smallest rotation, in degrees, by which every generated pose must turn some weighted
/// bone relative to the bind pose.
const MIN_ANGLE_DEG: f64 = 10.0;

/// Smallest rotation, in degrees, by which any two generated poses must differ on some
/// weighted bone. Lower than `MIN_ANGLE_DEG`: a mesh on few bones (KayKit's head) sees few
/// random rotations, and two of 30 draws can come within a few degrees of each other; equal
/// to rounding would be below 1e-4 degrees.
const MIN_BETWEEN_DEG: f64 = 5.0;

/// Smallest mean vertex displacement of a generated pose, as a fraction of the part's
/// bind-pose bounding-box diagonal.
const MIN_MEAN_MOTION: f64 = 0.02;

/// Rotation angle (degrees) of the rotation part of `m` (a rotation times a positive
/// uniform scale, as skin matrices of rigid skeletons are).
fn rotation_angle_deg(m: DMat3) -> f64 {
    let s = m.determinant().abs().cbrt();
    let r = m * (1.0 / s);
    let c = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0);
    c.acos().to_degrees()
}

/// Largest rotation angle between the skin matrices of `a` and `b` over `bones`.
fn pose_angle_deg(a: &Pose, b: &Pose, bones: &[usize]) -> f64 {
    bones
        .iter()
        .map(|&k| {
            let (ma, mb) = (a.skin[k].matrix3, b.skin[k].matrix3);
            rotation_angle_deg(ma.inverse() * mb)
        })
        .fold(0.0, f64::max)
}

/// Bones that carry weight on some vertex.
fn weighted_bones(mesh: &SkinnedMesh) -> Vec<usize> {
    let mut v: Vec<usize> = mesh
        .influences
        .iter()
        .flat_map(|i| i.0.iter().filter(|p| p.1 > 0.0).map(|p| p.0 as usize))
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn diagonal(points: &[DVec3]) -> f64 {
    let lo = points.iter().fold(DVec3::INFINITY, |a, &p| a.min(p));
    let hi = points.iter().fold(DVec3::NEG_INFINITY, |a, &p| a.max(p));
    (hi - lo).length()
}

/// Figures of one part's generated poses, for the messages.
struct Figures {
    /// Smallest, over generated poses, of the largest bone rotation from the bind pose.
    min_from_bind: f64,
    /// Smallest largest-bone rotation between two generated poses.
    min_between: f64,
    /// Smallest mean vertex displacement of a pose, fraction of the diagonal.
    min_motion: f64,
}

/// Checks the generated poses of part `part` of `asset`; returns the figures.
fn check_generated(asset: &Asset, part: usize, what: &str) -> Figures {
    let opts = PoseOptions::default();
    let s = sample_poses(asset, part, &opts).unwrap();
    let mesh = &asset.parts[part].mesh;
    assert!(
        s.synthetic,
        "{what}: poses are not generated: {:?}",
        s.notes
    );
    // Every generated pose survives the removal of bind-equal and repeated frames.
    assert_eq!(
        s.poses.fit.len() + s.poses.heldout.len(),
        1 + opts.frames_per_clip,
        "{what}: generated poses were dropped as equal to the bind pose or to each other"
    );
    assert_eq!(s.poses.fit.len(), opts.fit_count, "{what}");
    assert!(!s.poses.heldout.is_empty(), "{what}: nothing held out");
    assert_eq!(s.fit_sources[0], PoseSource::Bind, "{what}");
    let generated: Vec<(&Pose, String)> = s
        .poses
        .fit
        .iter()
        .zip(&s.fit_labels)
        .skip(1)
        .chain(s.poses.heldout.iter().zip(&s.heldout_labels))
        .map(|(p, l)| (p, l.clone()))
        .collect();
    for src in s.fit_sources.iter().skip(1).chain(&s.heldout_sources) {
        assert!(
            matches!(src, PoseSource::Generated(_)),
            "{what}: {src:?} is not a generated pose"
        );
    }
    let bones = weighted_bones(mesh);
    let bind = Pose::bind(mesh.bone_count);
    let diag = diagonal(&mesh.positions);
    let mut f = Figures {
        min_from_bind: f64::INFINITY,
        min_between: f64::INFINITY,
        min_motion: f64::INFINITY,
    };
    for (i, (p, label)) in generated.iter().enumerate() {
        let from_bind = pose_angle_deg(&bind, p, &bones);
        assert!(
            from_bind > MIN_ANGLE_DEG,
            "{what}: {label} turns no weighted bone by more than {from_bind:.3} degrees from the bind pose"
        );
        f.min_from_bind = f.min_from_bind.min(from_bind);
        let posed = p.skin_mesh(mesh);
        let motion = posed
            .iter()
            .zip(&mesh.positions)
            .map(|(a, b)| (*a - *b).length())
            .sum::<f64>()
            / mesh.positions.len() as f64
            / diag;
        assert!(
            motion >= MIN_MEAN_MOTION,
            "{what}: {label} moves the vertices by {:.3}% of the diagonal on average",
            100.0 * motion
        );
        f.min_motion = f.min_motion.min(motion);
        for (q, other) in &generated[..i] {
            let between = pose_angle_deg(q, p, &bones);
            assert!(
                between > MIN_BETWEEN_DEG,
                "{what}: {label} and {other} differ by at most {between:.3} degrees on any bone"
            );
            f.min_between = f.min_between.min(between);
        }
    }
    println!(
        "{what}: {} generated poses; from bind >= {:.1} deg, between poses >= {:.1} deg, mean motion >= {:.1}% of the diagonal",
        generated.len(),
        f.min_from_bind,
        f.min_between,
        100.0 * f.min_motion
    );
    f
}

/// The built-in creature (60 bones) written as a .glb without clips: its generated poses
/// are 30 distinct poses, none the bind pose, each turning some bone by more than
/// `MIN_ANGLE_DEG` from the bind pose and by more than `MIN_BETWEEN_DEG` from every other
/// pose, and moving the vertices by
/// at least `MIN_MEAN_MOTION` of the diagonal on average.
#[test]
fn generated_poses_of_a_clipless_model_are_distinct_and_move() {
    let dir = Scratch::new("genposes");
    let model = skinlod::models::by_name("creature", 0.05, 0).unwrap();
    let path = dir.path("creature.glb");
    skinlod_gltf::write_skinned(
        &path,
        "creature",
        &model.mesh,
        &model.skeleton,
        &[],
        &BuildOptions::default(),
    )
    .unwrap();
    let asset = skinlod_gltf::load(&path).unwrap();
    assert!(asset.document().animations.is_empty());
    check_generated(&asset, 0, "creature");
}

/// The KayKit mannequin ships without clips: every one of its 8 skinned meshes gets
/// generated poses that pass the same checks as the creature's.
#[test]
fn generated_poses_of_kaykit_are_distinct_and_move() {
    let Some(dir) = common::models_dir() else {
        return;
    };
    let asset = skinlod_gltf::load(dir.join("KayKitMannequin/manny_med_mod.gltf")).unwrap();
    assert!(asset.document().animations.is_empty());
    assert_eq!(asset.parts.len(), 8);
    for (i, part) in asset.parts.iter().enumerate() {
        assert!(!part.is_rigid());
        check_generated(&asset, i, &format!("KayKit mesh {i} '{}'", part.name));
    }
}
