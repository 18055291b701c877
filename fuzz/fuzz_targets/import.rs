//! Any bytes as a .glb (or .gltf: JSON starts with `{`): loading, sampling every part's
//! poses, posing the scene and saving must return errors, never panic, hang or abort.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("skinlod-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    dir.join(name)
}

fuzz_target!(|data: &[u8]| {
    let input = scratch(if data.first() == Some(&b'{') { "in.gltf" } else { "in.glb" });
    if std::fs::write(&input, data).is_err() {
        return;
    }
    let Ok(asset) = skinlod_gltf::load(&input) else {
        return;
    };
    let options = skinlod_gltf::PoseOptions {
        frames_per_clip: 4,
        ..Default::default()
    };
    for p in 0..asset.parts.len() {
        let _ = skinlod_gltf::sample_poses(&asset, p, &options);
    }
    if let Ok(poser) = skinlod_gltf::ScenePoser::new(&asset) {
        let _ = poser.pose(None, 0.0);
    }
    let copies: Vec<_> = asset.parts.iter().map(|p| p.mesh.clone()).collect();
    let replacements: Vec<_> = copies.iter().enumerate().collect();
    let _ = skinlod_gltf::save(&asset, &replacements, scratch("out.glb"));
});
