//! Test helpers: the shared model folder, scratch directories and a tiny glTF builder.
#![allow(dead_code)]

use base64::Engine;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// `/work/shared/models`, found as `$SKINLOD_SHARED/models` when that is set, else as
/// `../../../shared/models` relative to this crate (the folder beside the clone); `None`
/// (with a [`skip`] notice) when absent. A set `SKINLOD_SHARED` is the only place looked
/// in, so a wrong one is reported rather than papered over by the default. With
/// `SKINLOD_REQUIRE_SHARED=1` (always set by `.ci/run`) absence is a failure instead, so
/// that neither a runner without the models nor a test whose lookup broke passes by skipping.
pub fn models_dir() -> Option<PathBuf> {
    let candidates: Vec<PathBuf> = match std::env::var_os("SKINLOD_SHARED") {
        Some(dir) => vec![PathBuf::from(dir)],
        None => vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared")],
    };
    for c in &candidates {
        let m = c.join("models");
        if m.join("MANIFEST.md").is_file() {
            return Some(m);
        }
    }
    let reason = format!(
        "no shared model folder (looked in {candidates:?}; set SKINLOD_SHARED to the folder that holds models/)"
    );
    assert!(
        !require_shared(),
        "SKINLOD_REQUIRE_SHARED is set but there is {reason}"
    );
    skip(&reason);
    None
}

static SKIPS: AtomicUsize = AtomicUsize::new(0);

/// Tells the user that the calling test skipped, and why. Written to the stderr handle
/// itself: libtest captures `println!`/`eprintln!` of passing tests, which would hide the
/// skip, but not direct writes to the handle. libtest names each test's thread after the
/// test, so the line says which test skipped; the number counts the skips so far in this
/// test binary (the last one printed is the binary's total).
pub fn skip(reason: &str) {
    use std::io::Write;
    let n = SKIPS.fetch_add(1, Ordering::SeqCst) + 1;
    let current = std::thread::current();
    let test = current.name().unwrap_or("(unnamed test)");
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test} (skip #{n} in test binary `{}`): {reason}",
        env!("CARGO_CRATE_NAME")
    );
}

/// Whether tests must find the shared models rather than skip (`SKINLOD_REQUIRE_SHARED=1`).
pub fn require_shared() -> bool {
    std::env::var_os("SKINLOD_REQUIRE_SHARED").is_some_and(|v| v == "1")
}

/// Every .glb/.gltf in the shared model folder or one level below it (a model with its own
/// folder), sorted: tests that must cover every model file (rather than the MANIFEST's rows)
/// take their list from here, so a model added to the folder is covered without editing them.
pub fn shared_model_files(models: &Path) -> Vec<PathBuf> {
    let is_model = |p: &Path| {
        p.is_file()
            && p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(models).expect("read the shared model folder") {
        let path = entry.expect("folder entry").path();
        if path.is_dir() {
            for inner in std::fs::read_dir(&path).expect("read a model folder") {
                let inner = inner.expect("folder entry").path();
                if is_model(&inner) {
                    out.push(inner);
                }
            }
        } else if is_model(&path) {
            out.push(path);
        }
    }
    out.sort();
    out
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh empty directory under the system temp dir, removed on drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Scratch {
        let n = COUNTER.fetch_add(1, Ordering::SeqCst);
        let dir = std::env::temp_dir().join(format!(
            "skinlod-gltf-test-{}-{tag}-{n}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Names of the files in the directory.
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Builds buffer views and accessors into one binary blob.
#[derive(Default)]
pub struct Bin {
    pub data: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
}

impl Bin {
    /// Appends `bytes` as a new buffer view; returns the view index.
    pub fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        self.views.push(json!({
            "buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()
        }));
        self.data.extend_from_slice(bytes);
        self.views.len() - 1
    }

    /// Appends an accessor over a new view; returns the accessor index.
    pub fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        ct: u32,
        ty: &str,
        extra: Value,
    ) -> usize {
        let v = self.view(bytes);
        let mut a = json!({"bufferView": v, "count": count, "componentType": ct, "type": ty});
        if let (Value::Object(a), Value::Object(e)) = (&mut a, extra) {
            a.extend(e);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    pub fn floats(&mut self, v: &[f32], comps: usize, ty: &str, extra: Value) -> usize {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.accessor(&bytes, v.len() / comps, 5126, ty, extra)
    }

    /// Puts the accessors, buffer views and the one buffer into `doc`.
    pub fn finish(&self, doc: &mut Value) {
        doc["accessors"] = Value::from(self.accessors.clone());
        doc["bufferViews"] = Value::from(self.views.clone());
        doc["buffers"] = json!([{"byteLength": self.data.len()}]);
    }
}

/// Positions and triangle indices of a bumpy sphere of `rings x segments` quads centred at
/// `x` on the x axis: bumpy so that collapses have a price and a coarse LOD's placement
/// matters.
pub fn bumpy_sphere(rings: usize, segments: usize, x: f64) -> (Vec<f32>, Vec<u32>) {
    let mut positions: Vec<f32> = Vec::new();
    let mut push = |p: [f64; 3]| positions.extend([(x + p[0]) as f32, p[1] as f32, p[2] as f32]);
    let point = |theta: f64, phi: f64| {
        let r = 1.0 + 0.08 * (5.0 * theta).sin() * (4.0 * phi).cos();
        [
            theta.sin() * phi.cos() * r,
            theta.cos() * r,
            theta.sin() * phi.sin() * r,
        ]
    };
    push([0.0, 1.0, 0.0]);
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            push(point(
                theta,
                std::f64::consts::TAU * j as f64 / segments as f64,
            ));
        }
    }
    push([0.0, -1.0, 0.0]);
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let last = (1 + (rings - 1) * segments) as u32;
    let mut indices: Vec<u32> = Vec::new();
    for j in 0..segments {
        indices.extend([0, ring(1, j + 1), ring(1, j)]);
        indices.extend([last, ring(rings - 1, j), ring(rings - 1, j + 1)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            indices.extend([a, b, d, a, d, c]);
        }
    }
    (positions, indices)
}

/// A GLB at `path` of one unskinned mesh per `(positions, triangle indices)`, each under its
/// own node.
pub fn write_unskinned_meshes(path: &Path, meshes: &[(Vec<f32>, Vec<u32>)]) {
    let mut bin = Bin::default();
    let mut gltf_meshes = Vec::new();
    for (positions, triangles) in meshes {
        let (lo, hi) = positions
            .chunks(3)
            .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                    [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
                )
            });
        let p = bin.floats(positions, 3, "VEC3", json!({"min": lo, "max": hi}));
        let bytes: Vec<u8> = triangles.iter().flat_map(|i| i.to_le_bytes()).collect();
        let ix = bin.accessor(&bytes, triangles.len(), 5125, "SCALAR", json!({}));
        gltf_meshes.push(json!({"primitives": [{"attributes": {"POSITION": p}, "indices": ix}]}));
    }
    let nodes: Vec<_> = (0..meshes.len()).map(|m| json!({"mesh": m})).collect();
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": (0..meshes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": gltf_meshes,
    });
    bin.finish(&mut doc);
    write_glb(path, &doc, &bin.data);
}

/// Interpolation and keys of the test joint's animation.
pub struct AnimSpec {
    pub interpolation: &'static str,
    pub path: &'static str,
    pub times: Vec<f32>,
    /// Per key: 3 (translation) or 4 (rotation) values, times 3 for CUBICSPLINE.
    pub values: Vec<f32>,
}

/// A two-joint skinned quad (4 vertices, 2 triangles): joint 0 at the origin, joint 1 at
/// (0, 1, 0), vertices 0/1 on joint 0, 2/3 on joint 1. Returns the JSON and the binary.
pub fn skinned_quad(anim: Option<AnimSpec>) -> (Value, Vec<u8>) {
    let mut bin = Bin::default();
    let pos: Vec<f32> = vec![-0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 2.0, 0.0, -0.5, 2.0, 0.0];
    let p = bin.floats(
        &pos,
        3,
        "VEC3",
        json!({"min": [-0.5, 0.0, 0.0], "max": [0.5, 2.0, 0.0]}),
    );
    let nrm: Vec<f32> = [0.0, 0.0, 1.0].repeat(4);
    let n = bin.floats(&nrm, 3, "VEC3", json!({}));
    let joints: Vec<u8> = vec![0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0];
    let j = bin.accessor(&joints, 4, 5121, "VEC4", json!({}));
    let w: Vec<f32> = [1.0, 0.0, 0.0, 0.0].repeat(4);
    let w = bin.floats(&w, 4, "VEC4", json!({}));
    let idx: Vec<u8> = [0u16, 1, 2, 0, 2, 3]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let i = bin.accessor(&idx, 6, 5123, "SCALAR", json!({}));
    let primitive = json!({
        "attributes": {"POSITION": p, "NORMAL": n, "JOINTS_0": j, "WEIGHTS_0": w},
        "indices": i
    });
    let doc = two_joint_doc(&mut bin, "quad", primitive, anim);
    (doc, bin.data)
}

/// The document around one skinned primitive: joint 0 at the origin with joint 1 at
/// (0, 1, 0) under it, their inverse bind matrices, a node `name` using mesh 0 with that
/// skin, and, with `anim`, the clip `bend` driving joint 1. Finishes `bin` into it.
pub fn two_joint_doc(bin: &mut Bin, name: &str, primitive: Value, anim: Option<AnimSpec>) -> Value {
    #[rustfmt::skip]
    let ibm: Vec<f32> = vec![
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 1.0,
    ];
    let ibm = bin.floats(&ibm, 16, "MAT4", json!({}));
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "skinlod-gltf tests"},
        "scene": 0,
        "scenes": [{"nodes": [0, 2]}],
        "nodes": [
            {"name": "root", "children": [1]},
            {"name": "joint1", "translation": [0.0, 1.0, 0.0]},
            {"name": name, "mesh": 0, "skin": 0}
        ],
        "skins": [{"joints": [0, 1], "inverseBindMatrices": ibm}],
        "meshes": [{"name": name, "primitives": [primitive]}],
    });
    if let Some(a) = anim {
        let comps = if a.path == "rotation" { 4 } else { 3 };
        let kind = if comps == 4 { "VEC4" } else { "VEC3" };
        let input = bin.floats(
            &a.times,
            1,
            "SCALAR",
            json!({"min": [a.times[0]], "max": [*a.times.last().unwrap()]}),
        );
        let output = bin.floats(&a.values, comps, kind, json!({}));
        doc["animations"] = json!([{
            "name": "bend",
            "samplers": [{"input": input, "output": output, "interpolation": a.interpolation}],
            "channels": [{"sampler": 0, "target": {"node": 1, "path": a.path}}]
        }]);
    }
    bin.finish(&mut doc);
    doc
}

/// Bytes of a .glb holding `doc` and `bin`.
pub fn glb_bytes(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).unwrap();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// Writes a .glb.
pub fn write_glb(path: &Path, doc: &Value, bin: &[u8]) {
    std::fs::write(path, glb_bytes(doc, bin)).unwrap();
}

/// Writes a .gltf with the buffer embedded as a base64 data URI.
pub fn write_gltf_embedded(path: &Path, doc: &Value, bin: &[u8]) {
    let mut doc = doc.clone();
    let b64 = base64::engine::general_purpose::STANDARD.encode(bin);
    doc["buffers"][0]["uri"] = Value::from(format!("data:application/octet-stream;base64,{b64}"));
    std::fs::write(path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
}

/// The skinlod binary to run: `$SKINLOD_CLI` if set, else the workspace's built binary when
/// the CLI has the glTF commands wired in (`mod gltf_cmd` in skinlod-cli's main.rs). `None`
/// comes with a [`skip`] notice, since its callers skip then and would otherwise do so unseen.
pub fn cli_binary() -> Option<PathBuf> {
    let found = find_cli_binary();
    if found.is_none() {
        skip("the skinlod CLI is not wired in or not built (run `cargo build --release -p skinlod-cli`)");
    }
    found
}

fn find_cli_binary() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SKINLOD_CLI") {
        return Some(PathBuf::from(p));
    }
    let main_rs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../skinlod-cli/src/main.rs");
    let wired = std::fs::read_to_string(main_rs)
        .map(|s| s.contains("mod gltf_cmd"))
        .unwrap_or(false);
    if !wired {
        return None;
    }
    // target/<profile>/deps/<test binary>, so the CLI is two levels up.
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?.parent()?;
    let bin = dir.join(format!("skinlod{}", std::env::consts::EXE_SUFFIX));
    bin.is_file().then_some(bin)
}

/// How to run gltfpack: `$GLTFPACK` (an executable, or its npm `cli.js`), the copy that
/// `bench/peers/setup.sh` installs, or `gltfpack` on the PATH; `None` with a skip notice.
pub fn gltfpack() -> Option<Vec<String>> {
    let node_cli = |p: &Path| vec!["node".to_string(), p.display().to_string()];
    if let Some(p) = std::env::var_os("GLTFPACK") {
        let p = PathBuf::from(p);
        return Some(if p.extension().is_some_and(|e| e == "js") {
            node_cli(&p)
        } else {
            vec![p.display().to_string()]
        });
    }
    let peers = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../bench/.peers/node/node_modules/gltfpack/cli.js");
    if peers.is_file()
        && std::process::Command::new("node")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    {
        return Some(node_cli(&peers));
    }
    if std::process::Command::new("gltfpack")
        .arg("-v")
        .output()
        .is_ok_and(|o| o.status.success() || !o.stdout.is_empty())
    {
        return Some(vec!["gltfpack".into()]);
    }
    skip("no gltfpack (run bench/peers/setup.sh, or set GLTFPACK to a gltfpack binary or its cli.js)");
    None
}
