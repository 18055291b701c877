//! Any bytes as a small skinned mesh (positions, triangles, two-bone weights) and a pose:
//! every method must simplify it or refuse it with an error, never panic, and keep its
//! promises (no more triangles than the input, weights on the simplex).
#![no_main]

use glam::{DAffine3, DQuat, DVec3};
use libfuzzer_sys::fuzz_target;
use skinlod::{Influences, Method, Pose, SimplifyOptions, SkinnedMesh, Target};

fuzz_target!(|data: &[u8]| {
    if data.len() < 8 {
        return;
    }
    let n = 3 + data[0] as usize % 60;
    let mut bytes = data[1..].iter().copied().cycle();
    let mut next = || bytes.next().unwrap_or(0);
    let positions: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(next() as f64, next() as f64, next() as f64) / 16.0)
        .collect();
    let influences: Vec<Influences> = (0..n)
        .map(|_| {
            let w = next() as f64 / 255.0;
            Influences::from_pairs([(0, 1.0 - w), (1, w)])
        })
        .collect();
    let t = (data.len() / 3).clamp(1, 200);
    let triangles: Vec<[u32; 3]> = (0..t)
        .map(|_| [next(), next(), next()].map(|x| x as u32 % n as u32))
        .collect();
    let mesh = SkinnedMesh::from_vertices(positions, influences, 2, triangles);
    let angle = next() as f64 / 40.0;
    let pose = Pose {
        skin: vec![
            DAffine3::IDENTITY,
            DAffine3::from_rotation_translation(DQuat::from_rotation_z(angle), DVec3::Y),
        ],
    };
    let ratio = (next() as f64 / 255.0).max(0.01);
    for method in [Method::Static, Method::Mohr, Method::Articulated] {
        let options = SimplifyOptions {
            method,
            ..Default::default()
        };
        if let Ok(lod) = skinlod::simplify(&mesh, &[pose.clone()], Target::Ratio(ratio), &options) {
            assert!(lod.triangle_count() <= mesh.triangle_count());
            for inf in &lod.influences {
                let s = inf.sum();
                assert!((s - 1.0).abs() < 1e-6 && inf.0.iter().all(|&(_, w)| w >= 0.0), "{inf:?}");
            }
        }
    }
});
