//! A model may only make skinlod read files inside its own folder, and only regular files:
//! buffer and image URIs that climb out of it (`..`, absolute paths, percent escapes,
//! symbolic links) are refused unless `allow_outside_paths`, pipes and devices are never
//! read (they would hang or read forever), images no texture uses are not read at all, and
//! a buffer file is read no further than its declared `byteLength`.

mod common;

use common::{skinned_quad, Scratch};
use serde_json::{json, Value};
use skinlod_gltf::{load_with, LoadOptions};
use std::path::Path;

/// The bytes of a file outside the model's folder that must never reach an output.
const SECRET: &[u8] = b"SECRET-BYTES-THAT-MUST-NOT-LEAK-0123456789abcdef";

/// `folder/model/` with the skinned quad as `model.gltf` whose buffer is `uri` (the real
/// buffer is written as `model/quad.bin` when `uri` is `None`), and `folder/secret.bin`
/// (a valid copy of the buffer followed by the secret, so that reading it would succeed).
fn model_with_buffer(dir: &Scratch, uri: Option<&str>) -> (std::path::PathBuf, Vec<u8>) {
    let (mut doc, bin) = skinned_quad(None);
    let model = dir.path("model");
    std::fs::create_dir_all(&model).unwrap();
    let mut outside = bin.clone();
    outside.extend_from_slice(SECRET);
    std::fs::write(dir.path("secret.bin"), &outside).unwrap();
    std::fs::write(model.join("quad.bin"), &bin).unwrap();
    doc["buffers"][0]["uri"] = Value::from(uri.unwrap_or("quad.bin"));
    let path = model.join("model.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    (path, bin)
}

fn allow() -> LoadOptions {
    LoadOptions {
        allow_outside_paths: true,
        ..Default::default()
    }
}

fn refused(path: &Path, needle: &str) {
    let err = load_with(path, &LoadOptions::default()).expect_err("an outside buffer loaded");
    let text = err.to_string();
    assert!(text.contains(needle), "{text}");
    assert!(
        text.contains("model.gltf"),
        "the error does not name the file: {text}"
    );
}

#[test]
fn buffers_outside_the_folder_are_refused() {
    let dir = Scratch::new("uri-out");
    let outside = dir.path("secret.bin");
    let absolute = outside.to_str().unwrap().to_string();
    for uri in [
        "../secret.bin",
        "sub/../../secret.bin",
        "%2e%2e/secret.bin",
        "%2E%2E%2Fsecret.bin",
        absolute.as_str(),
    ] {
        let (path, _) = model_with_buffer(&dir, Some(uri));
        refused(&path, "outside the model's folder");
        // The opt-in reads it (the buffer's bytes come first in the file).
        let asset = load_with(&path, &allow()).unwrap_or_else(|e| panic!("{uri}: {e}"));
        assert_eq!(asset.parts.len(), 1, "{uri}");
    }
    // The same file inside the folder is read, with or without the flag.
    let (path, _) = model_with_buffer(&dir, None);
    load_with(&path, &LoadOptions::default()).expect("a buffer next to the model");
}

#[cfg(unix)]
#[test]
fn links_out_of_the_folder_are_refused_and_links_inside_are_not() {
    let dir = Scratch::new("uri-link");
    let (path, _) = model_with_buffer(&dir, Some("link.bin"));
    let model = path.parent().unwrap();
    std::os::unix::fs::symlink(dir.path("secret.bin"), model.join("link.bin")).unwrap();
    refused(&path, "outside the model's folder");
    std::fs::remove_file(model.join("link.bin")).unwrap();
    std::os::unix::fs::symlink(model.join("quad.bin"), model.join("link.bin")).unwrap();
    load_with(&path, &LoadOptions::default()).expect("a link to a file in the folder");
}

#[cfg(unix)]
#[test]
fn pipes_and_devices_are_never_read() {
    let dir = Scratch::new("uri-fifo");
    let (path, _) = model_with_buffer(&dir, Some("pipe.bin"));
    let fifo = path.parent().unwrap().join("pipe.bin");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|s| s.success()), "mkfifo failed");
    // Reading the pipe would block forever; the check refuses it first.
    refused(&path, "not a regular file");
    // A device, even when outside paths are allowed: /dev/zero would read without end.
    let (path, _) = model_with_buffer(&dir, Some("/dev/zero"));
    let err = load_with(&path, &allow()).expect_err("/dev/zero loaded");
    assert!(err.to_string().contains("not a regular file"), "{err}");
}

#[test]
fn a_buffer_file_is_read_only_up_to_its_byte_length() {
    let dir = Scratch::new("uri-long");
    let (path, _) = model_with_buffer(&dir, None);
    // The file grows (sparsely) to 64 GiB past the declared length: reading it whole would
    // exhaust memory; only byteLength bytes may be read.
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(path.parent().unwrap().join("quad.bin"))
        .unwrap();
    file.set_len(64 << 30).unwrap();
    drop(file);
    let asset = load_with(&path, &LoadOptions::default()).expect("a longer buffer file");
    let out = dir.path("out.glb");
    skinlod_gltf::save(&asset, &[], &out).unwrap();
    assert!(std::fs::metadata(&out).unwrap().len() < (1 << 20));
}

/// A textured quad whose image `uri` is used by a material (when `used`) or by nothing.
fn model_with_image(dir: &Scratch, uri: &str, used: bool) -> std::path::PathBuf {
    let (mut doc, bin) = skinned_quad(None);
    let model = dir.path("model");
    std::fs::create_dir_all(&model).unwrap();
    std::fs::write(model.join("quad.bin"), &bin).unwrap();
    std::fs::write(dir.path("secret.png"), SECRET).unwrap();
    doc["buffers"][0]["uri"] = Value::from("quad.bin");
    doc["images"] = json!([{"uri": uri, "mimeType": "image/png"}]);
    if used {
        doc["textures"] = json!([{"source": 0}]);
        doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
        doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    }
    let path = model.join("model.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    path
}

fn contains(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}

#[test]
fn images_outside_the_folder_are_not_read_or_embedded() {
    let dir = Scratch::new("uri-image");
    for uri in ["../secret.png", "%2e%2e/secret.png"] {
        let path = model_with_image(&dir, uri, true);
        let asset = load_with(&path, &LoadOptions::default()).expect("the geometry loads");
        assert!(
            asset
                .warnings
                .iter()
                .any(|w| w.contains("image 0") && w.contains("outside the model's folder")),
            "{uri}: {:?}",
            asset.warnings
        );
        let out = dir.path("out.glb");
        skinlod_gltf::save(&asset, &[], &out).unwrap();
        assert!(
            !contains(&std::fs::read(&out).unwrap(), SECRET),
            "{uri}: the outside file was embedded"
        );
        // The opt-in embeds it, as a user who asked for it expects.
        let asset = load_with(&path, &allow()).unwrap();
        skinlod_gltf::save(&asset, &[], &out).unwrap();
        assert!(
            contains(&std::fs::read(&out).unwrap(), SECRET),
            "{uri}: opt-in"
        );
    }
}

#[cfg(unix)]
#[test]
fn an_image_no_texture_uses_is_not_read() {
    let dir = Scratch::new("uri-unused");
    let path = model_with_image(&dir, "pipe.png", false);
    let fifo = path.parent().unwrap().join("pipe.png");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|s| s.success()), "mkfifo failed");
    // Reading the pipe would block forever: an unused image is carried by reference.
    let asset = load_with(&path, &LoadOptions::default()).expect("loads without reading it");
    let out = dir.path("out.glb");
    skinlod_gltf::save(&asset, &[], &out).unwrap();
    // And a used one that is a pipe is refused with a warning, not read.
    let path = model_with_image(&dir, "pipe.png", true);
    let asset = load_with(&path, &LoadOptions::default()).expect("loads without reading it");
    assert!(
        asset
            .warnings
            .iter()
            .any(|w| w.contains("not a regular file")),
        "{:?}",
        asset.warnings
    );
}
