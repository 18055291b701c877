//! Buffer views compressed with EXT_meshopt_compression / KHR_meshopt_compression are decoded
//! on import. Hand-made streams (meshoptimizer's own encoder over the test quad) check the
//! decoding, the spec's rules, corrupt streams and the memory limit without any tool; files
//! written by gltfpack (`-c`, `-cc`, `-ce khr`) check that a compressed file reads exactly as
//! the same file uncompressed and goes through `skinlod simplify` (skipped, saying so, when
//! no gltfpack is installed: `bench/peers/setup.sh` installs it).

mod common;

use common::{gltfpack, skinned_quad, write_glb, Scratch};
use serde_json::{json, Value};
use skinlod_gltf::{load, sample_poses, Asset, ErrorKind, PoseOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

const EXT: &str = "EXT_meshopt_compression";
const KHR: &str = "KHR_meshopt_compression";

/// The quad's views: 0 POSITION, 1 NORMAL, 2 JOINTS_0, 3 WEIGHTS_0, 4 indices.
const POSITION_VIEW: usize = 0;
const INDEX_VIEW: usize = 4;

/// meshoptimizer's attribute encoding of `bytes` (elements of `stride` bytes) in codec
/// `version` 0 (EXT and KHR) or 1 (KHR only).
fn encode_attributes(bytes: &[u8], stride: usize, version: i32) -> Vec<u8> {
    let count = bytes.len() / stride;
    // SAFETY: the bound is meshoptimizer's own for these sizes; `bytes` holds count elements.
    unsafe {
        let bound = meshopt::ffi::meshopt_encodeVertexBufferBound(count, stride);
        let mut out = vec![0u8; bound];
        let n = meshopt::ffi::meshopt_encodeVertexBufferLevel(
            out.as_mut_ptr(),
            out.len(),
            bytes.as_ptr().cast(),
            count,
            stride,
            2,
            version,
        );
        assert!(n > 0, "the encoder failed");
        out.truncate(n);
        out
    }
}

/// The quad's indices (0 1 2, 0 2 3) in the TRIANGLES codec.
fn encode_triangles() -> Vec<u8> {
    meshopt::encode_index_buffer(&[0, 1, 2, 0, 2, 3], 4).unwrap()
}

/// Moves buffer view `view` of the quad into compressed storage: the encoded bytes go at the
/// end of buffer 0, the view itself onto a fallback buffer 1 with no data, and its old bytes
/// in buffer 0 are overwritten with garbage, so that a reader that ignores the extension gets
/// nonsense. `ext` is the extension's JSON without `buffer`/`byteOffset`/`byteLength`.
fn compress_view(
    doc: &mut Value,
    bin: &mut Vec<u8>,
    name: &str,
    view: usize,
    encoded: &[u8],
    ext: Value,
) {
    let v = &doc["bufferViews"][view];
    let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = v["byteLength"].as_u64().unwrap() as usize;
    bin[off..off + len].fill(0xEE);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let mut e = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": encoded.len()});
    if let (Value::Object(e), Value::Object(x)) = (&mut e, ext) {
        e.extend(x);
    }
    bin.extend_from_slice(encoded);
    doc["buffers"][0]["byteLength"] = json!(bin.len());
    if doc["buffers"].as_array().unwrap().len() < 2 {
        doc["buffers"]
            .as_array_mut()
            .unwrap()
            .push(json!({"byteLength": 0, "extensions": {name: {"fallback": true}}}));
    }
    let fallback_len = doc["buffers"][1]["byteLength"].as_u64().unwrap() as usize;
    doc["buffers"][1]["byteLength"] = json!(fallback_len + len);
    let v = &mut doc["bufferViews"][view];
    v["buffer"] = json!(1);
    v["byteOffset"] = json!(fallback_len);
    v["extensions"] = json!({ name: e });
    for list in ["extensionsUsed", "extensionsRequired"] {
        let l = doc[list].as_array().cloned().unwrap_or_default();
        if !l.contains(&json!(name)) {
            let mut l = l;
            l.push(json!(name));
            doc[list] = Value::from(l);
        }
    }
}

/// The quad with its positions (ATTRIBUTES, stride 12, codec `version`) and its indices
/// (TRIANGLES, stride 2) compressed under extension `name`.
fn compressed_quad(name: &str, version: i32) -> (Value, Vec<u8>) {
    let (mut doc, mut bin) = skinned_quad(None);
    let pos = view_of(&doc, &bin, POSITION_VIEW).to_vec();
    let enc = encode_attributes(&pos, 12, version);
    compress_view(
        &mut doc,
        &mut bin,
        name,
        POSITION_VIEW,
        &enc,
        json!({"byteStride": 12, "count": 4, "mode": "ATTRIBUTES"}),
    );
    compress_view(
        &mut doc,
        &mut bin,
        name,
        INDEX_VIEW,
        &encode_triangles(),
        json!({"byteStride": 2, "count": 6, "mode": "TRIANGLES"}),
    );
    (doc, bin)
}

fn view_of<'a>(doc: &Value, bin: &'a [u8], view: usize) -> &'a [u8] {
    let v = &doc["bufferViews"][view];
    let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = v["byteLength"].as_u64().unwrap() as usize;
    &bin[off..off + len]
}

fn load_glb(dir: &Scratch, name: &str, doc: &Value, bin: &[u8]) -> Result<Asset, String> {
    let path = dir.path(name);
    write_glb(&path, doc, bin);
    load(&path).map_err(|e| e.to_string())
}

fn plain_quad(dir: &Scratch) -> Asset {
    let (doc, bin) = skinned_quad(None);
    load_glb(dir, "plain.glb", &doc, &bin).unwrap()
}

#[test]
fn hand_made_streams_decode_to_the_uncompressed_mesh() {
    let dir = Scratch::new("meshopt-streams");
    let plain = plain_quad(&dir);
    for (name, version) in [(EXT, 0), (KHR, 0), (KHR, 1)] {
        let (doc, bin) = compressed_quad(name, version);
        let got = load_glb(&dir, "c.glb", &doc, &bin)
            .unwrap_or_else(|e| panic!("{name} v{version}: {e}"));
        assert_eq!(
            got.parts[0].mesh, plain.parts[0].mesh,
            "{name}, codec version {version}"
        );
    }
}

#[test]
fn a_required_extension_with_no_compressed_view_is_read() {
    // The refusal of a required meshopt extension is gone: it is decoded now.
    let dir = Scratch::new("meshopt-required");
    let plain = plain_quad(&dir);
    for name in [EXT, KHR] {
        let (mut doc, bin) = skinned_quad(None);
        doc["extensionsUsed"] = json!([name]);
        doc["extensionsRequired"] = json!([name]);
        let got = load_glb(&dir, "r.glb", &doc, &bin).unwrap();
        assert_eq!(got.parts[0].mesh, plain.parts[0].mesh);
    }
}

#[test]
fn the_exponential_filter_is_applied() {
    let dir = Scratch::new("meshopt-exp");
    let plain = plain_quad(&dir);
    let (mut doc, mut bin) = skinned_quad(None);
    let floats: Vec<f32> = view_of(&doc, &bin, POSITION_VIEW)
        .chunks(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let mut filtered = vec![0u8; floats.len() * 4];
    // SAFETY: `filtered` holds 4 elements of 12 bytes, `floats` 4 x 3 values.
    unsafe {
        meshopt::ffi::meshopt_encodeFilterExp(
            filtered.as_mut_ptr().cast(),
            4,
            12,
            24,
            floats.as_ptr(),
            meshopt::ffi::meshopt_EncodeExpMode_meshopt_EncodeExpSeparate,
        );
    }
    assert_ne!(
        filtered,
        view_of(&doc, &bin, POSITION_VIEW),
        "the filter changes the bytes"
    );
    let enc = encode_attributes(&filtered, 12, 0);
    compress_view(
        &mut doc,
        &mut bin,
        EXT,
        POSITION_VIEW,
        &enc,
        json!({"byteStride": 12, "count": 4, "mode": "ATTRIBUTES", "filter": "EXPONENTIAL"}),
    );
    let got = load_glb(&dir, "exp.glb", &doc, &bin).unwrap();
    // The quad's coordinates (0, +-0.5, 2) are exact in a 24-bit mantissa.
    assert_eq!(got.parts[0].mesh.positions, plain.parts[0].mesh.positions);
}

#[test]
fn compressed_animation_and_skin_data_decode_too() {
    // Every view goes through the same decoder: here the inverse bind matrices (64-byte
    // elements) and the joints are compressed as well, and the clip's keys.
    let dir = Scratch::new("meshopt-anim");
    let anim = || common::AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times: vec![0.0, 1.0],
        values: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5f32.sqrt(), 0.5f32.sqrt()],
    };
    let (doc0, bin0) = skinned_quad(Some(anim()));
    let plain = load_glb(&dir, "plain.glb", &doc0, &bin0).unwrap();
    let (mut doc, mut bin) = skinned_quad(Some(anim()));
    let views = doc["bufferViews"].as_array().unwrap().len();
    for view in 0..views {
        let bytes = view_of(&doc, &bin, view).to_vec();
        let stride = match view {
            INDEX_VIEW => continue,
            // JOINTS_0 as 4 bytes, everything else in 4-byte floats: a stride that divides
            // the view and is a multiple of 4 that the codec takes.
            _ if bytes.len().is_multiple_of(64) => 64,
            _ if bytes.len().is_multiple_of(16) => 16,
            _ if bytes.len().is_multiple_of(12) => 12,
            _ => 4,
        };
        let enc = encode_attributes(&bytes, stride, 0);
        compress_view(
            &mut doc,
            &mut bin,
            EXT,
            view,
            &enc,
            json!({"byteStride": stride, "count": bytes.len() / stride, "mode": "ATTRIBUTES"}),
        );
    }
    let got = load_glb(&dir, "all.glb", &doc, &bin).unwrap();
    assert_eq!(got.parts[0].mesh, plain.parts[0].mesh);
    let opts = PoseOptions::default();
    assert_eq!(
        sample_poses(&got, 0, &opts).unwrap(),
        sample_poses(&plain, 0, &opts).unwrap()
    );
}

#[test]
fn corrupt_streams_are_clear_errors_never_panics() {
    let dir = Scratch::new("meshopt-corrupt");
    let (doc, bin) = compressed_quad(EXT, 0);
    let ext = &doc["bufferViews"][POSITION_VIEW]["extensions"][EXT];
    let start = ext["byteOffset"].as_u64().unwrap() as usize;
    let len = ext["byteLength"].as_u64().unwrap() as usize;

    // Cut short, and one byte too many: the decoder says so, naming the view.
    for (what, new_len) in [("cut short", len - 5), ("one byte too long", len + 1)] {
        let mut d = doc.clone();
        let mut b = bin.clone();
        b.push(0);
        d["buffers"][0]["byteLength"] = json!(b.len());
        d["bufferViews"][POSITION_VIEW]["extensions"][EXT]["byteLength"] = json!(new_len);
        let err = load_glb(&dir, "cut.glb", &d, &b).expect_err(what);
        for part in [
            "cut.glb",
            "buffer view 0",
            EXT,
            "ATTRIBUTES",
            "does not decode",
        ] {
            assert!(err.contains(part), "{what}: {err:?} lacks {part:?}");
        }
    }
    // A wrong header byte, in the vertex and in the index stream.
    let istart = doc["bufferViews"][INDEX_VIEW]["extensions"][EXT]["byteOffset"]
        .as_u64()
        .unwrap() as usize;
    for (view, at) in [(POSITION_VIEW, start), (INDEX_VIEW, istart)] {
        let mut b = bin.clone();
        b[at] = 0x17;
        let err = load_glb(&dir, "hdr.glb", &doc, &b).unwrap_err();
        assert!(
            err.contains(&format!("buffer view {view} ")) && err.contains("header"),
            "{err}"
        );
    }
    // Version 1 of the attribute codec is KHR's: under EXT it is refused, naming both.
    let (d1, b1) = compressed_quad(EXT, 1);
    let err = load_glb(&dir, "v1.glb", &d1, &b1).unwrap_err();
    assert!(err.contains("0xa1") && err.contains(KHR), "{err}");

    // Every truncation and every bit flip of both streams: an error or a mesh, never a panic
    // (a flipped data bit may still decode, to other values).
    let mut errors = 0;
    let mut runs = 0;
    for view in [POSITION_VIEW, INDEX_VIEW] {
        let e = &doc["bufferViews"][view]["extensions"][EXT];
        let s = e["byteOffset"].as_u64().unwrap() as usize;
        let l = e["byteLength"].as_u64().unwrap() as usize;
        for cut in 0..l {
            let mut d = doc.clone();
            d["bufferViews"][view]["extensions"][EXT]["byteLength"] = json!(cut);
            runs += 1;
            errors += usize::from(load_glb(&dir, "t.glb", &d, &bin).is_err());
        }
        for bit in 0..l * 8 {
            let mut b = bin.clone();
            b[s + bit / 8] ^= 1 << (bit % 8);
            runs += 1;
            errors += usize::from(load_glb(&dir, "f.glb", &doc, &b).is_err());
        }
    }
    assert!(errors > 0, "none of {runs} damaged files refused");
}

/// What a case breaks, the JSON pointer of the extension object, the key, its new value (or
/// `None` to remove it), and what the message must say.
type RuleCase<'a> = (&'a str, &'a str, &'a str, Option<Value>, &'a [&'a str]);

#[test]
fn rules_of_the_spec_are_checked_before_decoding() {
    let dir = Scratch::new("meshopt-rules");
    let (doc, bin) = compressed_quad(EXT, 0);
    let p = format!("/bufferViews/{POSITION_VIEW}/extensions/{EXT}");
    let i = format!("/bufferViews/{INDEX_VIEW}/extensions/{EXT}");
    let cases: Vec<RuleCase> = vec![
        (
            "stride not a multiple of 4",
            &p,
            "byteStride",
            Some(json!(6)),
            &[
                "buffer view 0",
                "byteStride 6 is not allowed with mode ATTRIBUTES",
            ],
        ),
        (
            "size not the view's",
            &p,
            "count",
            Some(json!(5)),
            &[
                "buffer view 0",
                "count 5 x byteStride 12 is not the buffer view's byteLength 48",
            ],
        ),
        (
            "unknown mode",
            &p,
            "mode",
            Some(json!("STRIPS")),
            &["buffer view 0", "mode \"STRIPS\""],
        ),
        (
            "filter on indices",
            &i,
            "filter",
            Some(json!("OCTAHEDRAL")),
            &["buffer view 4", "mode TRIANGLES allows no filter"],
        ),
        (
            "COLOR under EXT",
            &p,
            "filter",
            Some(json!("COLOR")),
            &["buffer view 0", "COLOR", "KHR_meshopt_compression only"],
        ),
        (
            "filter stride",
            &p,
            "filter",
            Some(json!("QUATERNION")),
            &[
                "buffer view 0",
                "byteStride 12 is not allowed with filter \"QUATERNION\"",
            ],
        ),
        (
            "triangle count",
            &i,
            "count",
            Some(json!(4)),
            &["buffer view 4", "count 4 x byteStride 2"],
        ),
        (
            "compressed data past the buffer",
            &p,
            "byteOffset",
            Some(json!(1_000_000)),
            &[
                "buffer view 0",
                "compressed data",
                "of buffer 0, which has only",
            ],
        ),
        (
            "compressed data in a buffer that does not exist",
            &p,
            "buffer",
            Some(json!(7)),
            &["buffer view 0", "buffer 7, which does not exist"],
        ),
        (
            "no count",
            &p,
            "count",
            None,
            &["buffer view 0", "\"count\" is missing"],
        ),
        (
            "text count",
            &p,
            "count",
            Some(json!("4")),
            &[
                "buffer view 0",
                "\"count\" is \"4\", not a non-negative integer",
            ],
        ),
    ];
    for (what, obj, key, value, expect) in cases {
        let mut d = doc.clone();
        let o = d.pointer_mut(obj).unwrap().as_object_mut().unwrap();
        match value {
            Some(v) => o.insert(key.to_string(), v),
            None => o.remove(key),
        };
        // Stride 6 must also keep count x stride equal to the view's 48 bytes, so that the
        // stride rule (not the size rule) is what fires.
        if what == "stride not a multiple of 4" {
            o.insert("count".into(), json!(8));
        }
        let err = load_glb(&dir, "rule.glb", &d, &bin).expect_err(what);
        for part in expect {
            assert!(err.contains(part), "{what}: {err:?} lacks {part:?}");
        }
    }
    // Both extensions on one view.
    let mut d = doc.clone();
    let e = d["bufferViews"][0]["extensions"][EXT].clone();
    d["bufferViews"][0]["extensions"][KHR] = e;
    let err = load_glb(&dir, "both.glb", &d, &bin).unwrap_err();
    assert!(
        err.contains("both") && err.contains("buffer view 0"),
        "{err}"
    );
}

#[test]
fn a_decoded_size_past_the_limit_is_refused_before_allocating() {
    // 2^27 elements of 8 bytes: 1 GiB from a file of a few hundred bytes (the fallback
    // buffer only declares its length). Refused naming the view, nothing allocated.
    let dir = Scratch::new("meshopt-budget");
    let (mut doc, bin) = compressed_quad(EXT, 0);
    let n: u64 = 1 << 27;
    let v = &mut doc["bufferViews"][POSITION_VIEW];
    v["byteLength"] = json!(n * 8);
    v["extensions"][EXT]["count"] = json!(n);
    v["extensions"][EXT]["byteStride"] = json!(8);
    doc["buffers"][1]["byteLength"] = json!(n * 8 + 64);
    let err = load_glb(&dir, "huge.glb", &doc, &bin).unwrap_err();
    for part in ["buffer view 0", "1073741824 bytes", "512 MiB", "limit"] {
        assert!(err.contains(part), "{err:?} lacks {part:?}");
    }
    let kind = load(dir.path("huge.glb")).unwrap_err().kind;
    assert!(matches!(kind, ErrorKind::Unsupported(_)), "{kind:?}");
}

#[test]
fn the_output_of_a_compressed_file_has_no_compression_left() {
    let dir = Scratch::new("meshopt-save");
    let (doc, bin) = compressed_quad(KHR, 1);
    let asset = load_glb(&dir, "in.glb", &doc, &bin).unwrap();
    let out = dir.path("out.glb");
    skinlod_gltf::save(&asset, &[(0, &asset.parts[0].mesh.clone())], &out).unwrap();
    let again = load(&out).unwrap();
    assert_no_meshopt(&again);
    assert_eq!(again.parts[0].mesh, asset.parts[0].mesh);
}

fn assert_no_meshopt(asset: &Asset) {
    let root = asset.document();
    for name in [EXT, KHR] {
        assert!(
            !root.extensions_used.iter().any(|e| e == name),
            "{} still uses {name}",
            asset.path.display()
        );
        assert!(!root.extensions_required.iter().any(|e| e == name));
        for (i, v) in root.buffer_views.iter().enumerate() {
            assert!(
                !v.extensions
                    .as_ref()
                    .is_some_and(|e| e.others.contains_key(name)),
                "buffer view {i} keeps {name}"
            );
        }
    }
}

// ------------------------------------------------------------------ files from gltfpack

/// Runs gltfpack on `input` with `flags`, writing `out`.
fn pack(gp: &[String], input: &Path, out: &Path, flags: &str) {
    let o = Command::new(&gp[0])
        .args(&gp[1..])
        .arg("-i")
        .arg(input)
        .arg("-o")
        .arg(out)
        .args(flags.split_whitespace())
        .output()
        .expect("run gltfpack");
    assert!(
        o.status.success() && out.is_file(),
        "gltfpack {flags} on {} failed: {}",
        input.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The inputs: a built-in model written as .glb (always), and two shared models when the
/// shared folder is there.
fn sources(dir: &Scratch) -> Vec<PathBuf> {
    let model = skinlod::models::creature(0.25, 1);
    let built = dir.path("creature.glb");
    skinlod_gltf::write_model(&built, &model, &Default::default()).unwrap();
    let mut v = vec![built];
    if let Some(models) = common::models_dir() {
        v.push(models.join("CesiumMan.glb"));
        v.push(models.join("RiggedFigure.glb"));
    }
    v
}

/// Triangle `t` rotated to start at its smallest corner: meshoptimizer's TRIANGLES codec
/// may rotate a triangle's corners (keeping its winding and the triangle order) to code it
/// in fewer bits, so that is the form in which a decoded index list is compared.
fn rotated(t: [u32; 3]) -> [u32; 3] {
    let m = (0..3).min_by_key(|&i| t[i]).unwrap();
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

/// `a` and `b` are the same mesh: every vertex, wedge and attribute bit for bit, the same
/// triangles in the same order with the same winding (each up to rotation, see [`rotated`]).
fn assert_same_mesh(a: &skinlod::SkinnedMesh, b: &skinlod::SkinnedMesh, what: &str) {
    assert_eq!(a.positions, b.positions, "{what}: positions");
    assert_eq!(a.influences, b.influences, "{what}: influences");
    assert_eq!(a.bone_count, b.bone_count, "{what}: bones");
    assert_eq!(a.wedge_vertex, b.wedge_vertex, "{what}: wedges");
    assert_eq!(a.attributes, b.attributes, "{what}: attributes");
    assert_eq!(a.triangle_group, b.triangle_group, "{what}: groups");
    let ra: Vec<_> = a.triangles.iter().map(|&t| rotated(t)).collect();
    let rb: Vec<_> = b.triangles.iter().map(|&t| rotated(t)).collect();
    assert_eq!(ra, rb, "{what}: triangles");
}

fn requires(asset: &Asset, name: &str) -> bool {
    asset
        .document()
        .extensions_required
        .iter()
        .any(|e| e == name)
}

#[test]
fn gltfpack_compressed_files_read_exactly_as_uncompressed() {
    let Some(gp) = gltfpack() else { return };
    let dir = Scratch::new("meshopt-gltfpack");
    for src in sources(&dir) {
        let stem = src.file_stem().unwrap().to_string_lossy().into_owned();
        // Without quantisation (-noq) and with gltfpack's default quantisation: the codecs
        // are lossless, so the compressed file must read exactly as the uncompressed one.
        for (q, base) in [("-noq", "noq"), ("", "q")] {
            let plain = dir.path(&format!("{stem}-{base}.glb"));
            pack(&gp, &src, &plain, q);
            let plain = load(&plain).unwrap();
            let opts = PoseOptions::default();
            for (flags, name) in [("-c", EXT), ("-c -ce khr", KHR)] {
                let file = dir.path(&format!("{stem}-{base}-{}.glb", flags.replace(' ', "")));
                pack(&gp, &src, &file, &format!("{q} {flags}"));
                let got = load(&file).unwrap_or_else(|e| panic!("{e}"));
                assert!(requires(&got, name), "{}: not compressed", file.display());
                assert_eq!(got.parts.len(), plain.parts.len());
                for (a, b) in got.parts.iter().zip(&plain.parts) {
                    let what = format!("{}: part {}", file.display(), a.mesh_index);
                    assert_same_mesh(&a.mesh, &b.mesh, &what);
                }
                for part in 0..got.parts.len() {
                    assert_eq!(
                        sample_poses(&got, part, &opts).ok(),
                        sample_poses(&plain, part, &opts).ok(),
                        "{}: poses of part {part}",
                        file.display()
                    );
                }
            }
        }
    }
}

#[test]
fn gltfpack_filtered_files_read_within_quantisation_tolerance() {
    let Some(gp) = gltfpack() else { return };
    let dir = Scratch::new("meshopt-gltfpack-cc");
    for src in sources(&dir) {
        let stem = src.file_stem().unwrap().to_string_lossy().into_owned();
        let plain = dir.path(&format!("{stem}-q.glb"));
        pack(&gp, &src, &plain, "");
        let plain = load(&plain).unwrap();
        for (flags, name) in [("-cc", EXT), ("-cc -ce khr", KHR)] {
            let file = dir.path(&format!("{stem}-{}.glb", flags.replace(' ', "")));
            pack(&gp, &src, &file, flags);
            let got = load(&file).unwrap_or_else(|e| panic!("{e}"));
            assert!(requires(&got, name), "{}: not compressed", file.display());
            let filtered = got.document().buffer_views.iter().any(|v| {
                v.extensions
                    .as_ref()
                    .and_then(|e| e.others.get(name))
                    .and_then(|x| x.get("filter"))
                    .is_some_and(|f| f != "NONE")
            });
            assert!(filtered, "{}: no filtered view", file.display());
            assert_eq!(got.parts.len(), plain.parts.len());
            for (a, b) in got.parts.iter().zip(&plain.parts) {
                let what = format!("{}: part {}", file.display(), a.mesh_index);
                // -cc also lets gltfpack reorder vertices and triangles for a smaller file, so
                // the meshes are compared as sets of triangles.
                let (ta, tb) = (triangle_set(&a.mesh), triangle_set(&b.mesh));
                assert_eq!(ta.len(), tb.len(), "{what}");
                let mut worst = 0.0f32;
                for (x, y) in ta.iter().zip(&tb) {
                    // Filters apply to normals, tangents and rotations, never to positions,
                    // joints, weights or the triangle list: those match exactly.
                    assert_eq!(x.0, y.0, "{what}: a triangle's corners");
                    for (p, q) in x.1.iter().zip(&y.1) {
                        worst = worst.max((p - q).abs());
                    }
                }
                // gltfpack's 8-bit normals: the octahedral filter lands within two quanta
                // (2/127 = 0.0157) of the plainly quantised vector.
                assert!(worst < 0.016, "{what}: attributes differ by {worst}");
            }
        }
    }
}

/// A triangle as its group and corners (position bits and influences, rotated to start at
/// the smallest corner), with the corners' attribute rows.
type Corners = (u32, Vec<([u64; 3], Vec<(u32, u64)>)>);

/// The triangles of `m` independent of vertex, wedge and triangle order, sorted.
fn triangle_set(m: &skinlod::SkinnedMesh) -> Vec<(Corners, Vec<f32>)> {
    let corner = |w: u32| {
        let v = m.wedge_vertex[w as usize] as usize;
        let p = m.positions[v];
        let inf = m.influences[v]
            .0
            .iter()
            .map(|&(j, x)| (j, x.to_bits()))
            .collect();
        ([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()], inf)
    };
    let mut out: Vec<(Corners, Vec<f32>)> = m
        .triangles
        .iter()
        .zip(&m.triangle_group)
        .map(|(t, &g)| {
            let first = (0..3).min_by_key(|&i| corner(t[i])).unwrap();
            let ws: Vec<u32> = (0..3).map(|i| t[(first + i) % 3]).collect();
            let attrs = ws
                .iter()
                .flat_map(|&w| m.attributes.row(w as usize).to_vec())
                .collect();
            ((g, ws.iter().map(|&w| corner(w)).collect()), attrs)
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn skinlod_simplify_runs_on_a_compressed_file() {
    let Some(gp) = gltfpack() else { return };
    let Some(cli) = common::cli_binary() else {
        return;
    };
    let dir = Scratch::new("meshopt-cli");
    for src in sources(&dir).into_iter().take(2) {
        let stem = src.file_stem().unwrap().to_string_lossy().into_owned();
        for flags in ["-cc", "-cc -ce khr"] {
            let file = dir.path(&format!("{stem}-{}.glb", flags.replace(' ', "")));
            pack(&gp, &src, &file, flags);
            let before = std::fs::read(&file).unwrap();
            let out = dir.path(&format!("{stem}-{}-lod.glb", flags.replace(' ', "")));
            let o = Command::new(&cli)
                .arg("simplify")
                .arg(&file)
                .arg("-o")
                .arg(&out)
                .arg("--quiet")
                .output()
                .unwrap();
            assert!(
                o.status.success(),
                "skinlod simplify {}: {}",
                file.display(),
                String::from_utf8_lossy(&o.stderr)
            );
            assert_eq!(std::fs::read(&file).unwrap(), before, "input changed");
            let lod = load(&out).unwrap();
            assert_no_meshopt(&lod);
            let input = load(&file).unwrap();
            assert!(
                lod.triangle_count() < input.triangle_count(),
                "{}: {} -> {} triangles",
                out.display(),
                input.triangle_count(),
                lod.triangle_count()
            );
        }
    }
}
