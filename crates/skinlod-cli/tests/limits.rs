//! `skinlod simplify --max-error` and `--max-influences` on real characters, end to end:
//! the binary is run on the shared models and the .glb files it writes are read back, down
//! to the raw `JOINTS_n` / `WEIGHTS_n` accessors an engine would see.
//!
//! The shared files all store float weights with at most 4 influences, so the influence
//! tests also run on copies of CesiumMan whose `WEIGHTS_0` were rewritten here as normalised
//! bytes and shorts: the export then quantises the simplified weights, and their integer sums
//! must be exact.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;
use common::{models_dir, write_glb, Scratch};

mod cli;
use cli::{f, run_json, u};

/// The shared model `name`, or `None` (the test then skips, or fails under
/// `SKINLOD_REQUIRE_SHARED=1`, in `models_dir`).
fn shared(name: &str) -> Option<PathBuf> {
    let path = models_dir()?.join(name);
    assert!(path.is_file(), "{} is missing", path.display());
    Some(path)
}

/// The most influences on any vertex of the file, as skinlod_gltf loads it.
fn loaded_max_influences(path: &Path) -> usize {
    let asset = skinlod_gltf::load(path).unwrap();
    asset
        .parts
        .iter()
        .map(|p| p.mesh.max_influences())
        .max()
        .unwrap()
}

/// Options that keep a run short: the error report's sampling dominates on small files.
const QUICK: [&str; 2] = ["--samples", "500"];

// ---------------------------------------------------------------------------------------------
// Reading a .glb's raw accessors.

struct Glb {
    json: Value,
    bin: Vec<u8>,
}

fn read_glb(path: &Path) -> Glb {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[0..4], b"glTF", "{}", path.display());
    let jl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let json: Value = serde_json::from_slice(&b[20..20 + jl]).unwrap();
    let at = 20 + jl;
    let bl = u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(&b[at + 4..at + 8], b"BIN\0");
    Glb {
        json,
        bin: b[at + 8..at + 8 + bl].to_vec(),
    }
}

const F32: u64 = 5126;
const U8: u64 = 5121;
const U16: u64 = 5123;

impl Glb {
    /// Accessor `a`'s component type and its elements as raw numbers (integers as stored,
    /// not normalised).
    fn accessor(&self, a: usize) -> (u64, Vec<Vec<f64>>) {
        let acc = &self.json["accessors"][a];
        let ct = acc["componentType"].as_u64().unwrap();
        let comps = match acc["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            t => panic!("accessor type {t}"),
        };
        let size = match ct {
            F32 => 4,
            U16 => 2,
            U8 => 1,
            _ => panic!("component type {ct}"),
        };
        let view = &self.json["bufferViews"][u(&acc["bufferView"])];
        assert_eq!(view["buffer"].as_u64().unwrap_or(0), 0);
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
        let stride = view["byteStride"]
            .as_u64()
            .map_or(comps * size, |s| s as usize);
        let rows = (0..u(&acc["count"]))
            .map(|i| {
                (0..comps)
                    .map(|c| {
                        let o = start + i * stride + c * size;
                        let b = &self.bin[o..o + size];
                        match ct {
                            F32 => f32::from_le_bytes(b.try_into().unwrap()) as f64,
                            U16 => u16::from_le_bytes(b.try_into().unwrap()) as f64,
                            _ => b[0] as f64,
                        }
                    })
                    .collect()
            })
            .collect();
        (ct, rows)
    }

    /// Every skinned primitive's weights per vertex, `WEIGHTS_0` and `WEIGHTS_1` (when
    /// present) side by side, with their component type.
    fn skin_weights(&self) -> Vec<(u64, Vec<Vec<f64>>)> {
        let mut out = Vec::new();
        for mesh in self.json["meshes"].as_array().unwrap() {
            for prim in mesh["primitives"].as_array().unwrap() {
                let attrs = &prim["attributes"];
                let Some(w0) = attrs.get("WEIGHTS_0") else {
                    continue;
                };
                let (ct, mut rows) = self.accessor(u(w0));
                assert!(
                    attrs.get("JOINTS_0").is_some(),
                    "WEIGHTS_0 without JOINTS_0"
                );
                if let Some(w1) = attrs.get("WEIGHTS_1") {
                    assert!(
                        attrs.get("JOINTS_1").is_some(),
                        "WEIGHTS_1 without JOINTS_1"
                    );
                    let (ct1, more) = self.accessor(u(w1));
                    assert_eq!(ct1, ct, "WEIGHTS_0 and WEIGHTS_1 of different types");
                    assert_eq!(more.len(), rows.len());
                    for (r, m) in rows.iter_mut().zip(more) {
                        r.extend(m);
                    }
                }
                out.push((ct, rows));
            }
        }
        out
    }
}

/// Checks every vertex of the written file: at most `limit` nonzero weights, and weights
/// that sum to exactly 255 / 65535 (normalised bytes / shorts) or to 1 within f32 rounding
/// (floats). Returns the file's weight component type and the most nonzero weights any
/// vertex has.
fn check_weights(path: &Path, limit: usize) -> (u64, usize) {
    let glb = read_glb(path);
    let prims = glb.skin_weights();
    assert!(
        !prims.is_empty(),
        "{}: no skinned primitive",
        path.display()
    );
    let mut most = 0;
    let ct = prims[0].0;
    for (ct, rows) in prims {
        for (v, w) in rows.iter().enumerate() {
            let nonzero = w.iter().filter(|&&x| x != 0.0).count();
            most = most.max(nonzero);
            assert!(
                nonzero <= limit,
                "{}: vertex {v} has {nonzero} influences, over the limit {limit}: {w:?}",
                path.display()
            );
            let sum: f64 = w.iter().sum();
            match ct {
                U8 => assert_eq!(sum, 255.0, "{}: vertex {v}: {w:?}", path.display()),
                U16 => assert_eq!(sum, 65535.0, "{}: vertex {v}: {w:?}", path.display()),
                _ => assert!(
                    (sum - 1.0).abs() <= 1e-6,
                    "{}: vertex {v}: float weights sum to {sum}: {w:?}",
                    path.display()
                ),
            }
        }
    }
    (ct, most)
}

/// A copy of the .glb at `src` in `dir` whose float `WEIGHTS_0` are normalised integers of
/// component type `ct` (each vertex's summing exactly to 255 or 65535, by largest
/// remainder), appended to the binary chunk.
fn with_integer_weights(src: &Path, dir: &Scratch, ct: u64) -> PathBuf {
    let mut glb = read_glb(src);
    let quantum = if ct == U8 { 255.0 } else { 65535.0 };
    let weights: Vec<usize> = glb.json["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| m["primitives"].as_array().unwrap().iter())
        .filter_map(|p| p["attributes"].get("WEIGHTS_0").map(u))
        .collect();
    assert!(!weights.is_empty());
    for a in weights {
        let (from, rows) = glb.accessor(a);
        assert_eq!(
            from,
            F32,
            "{}: the source weights are not floats",
            src.display()
        );
        let mut bytes = Vec::new();
        for w in &rows {
            let sum: f64 = w.iter().sum();
            let scaled: Vec<f64> = w.iter().map(|x| x / sum * quantum).collect();
            let mut units: Vec<f64> = scaled.iter().map(|s| s.floor()).collect();
            let mut order: Vec<usize> = (0..4).collect();
            order.sort_by(|&i, &j| (scaled[j] - units[j]).total_cmp(&(scaled[i] - units[i])));
            let left = quantum - units.iter().sum::<f64>();
            for &i in order.iter().take(left as usize) {
                units[i] += 1.0;
            }
            for x in units {
                if ct == U8 {
                    bytes.push(x as u8);
                } else {
                    bytes.extend((x as u16).to_le_bytes());
                }
            }
        }
        while !glb.bin.len().is_multiple_of(4) {
            glb.bin.push(0);
        }
        let views = glb.json["bufferViews"].as_array_mut().unwrap();
        views.push(json!({"buffer": 0, "byteOffset": glb.bin.len(), "byteLength": bytes.len()}));
        let view = views.len() - 1;
        glb.bin.extend(bytes);
        let acc = &mut glb.json["accessors"][a];
        acc["bufferView"] = json!(view);
        acc["byteOffset"] = json!(0);
        acc["componentType"] = json!(ct);
        acc["normalized"] = json!(true);
        if let Some(o) = acc.as_object_mut() {
            o.remove("min");
            o.remove("max");
        }
    }
    while !glb.bin.len().is_multiple_of(4) {
        glb.bin.push(0);
    }
    glb.json["buffers"][0]["byteLength"] = json!(glb.bin.len());
    let stem = src.file_stem().unwrap().to_string_lossy();
    let out = dir.path(&format!(
        "{stem}-{}.glb",
        if ct == U8 { "u8" } else { "u16" }
    ));
    write_glb(&out, &glb.json, &glb.bin);
    out
}

// ---------------------------------------------------------------------------------------------
// --max-error

/// The chain of bounds, loosest first.
const BOUNDS: [&str; 4] = ["0.02", "0.005", "0.001", "0.0002"];

/// `--max-error` alone on real characters, for a chain of bounds 0.02 ... 0.0002: the
/// triangle counts do not decrease as the bound tightens and grow strictly at most steps,
/// and the reported fit error (two-sided sampled surface distance over the fit poses, a
/// fraction of each posed diagonal) stays under the bound: asserted `fit RMS <= bound` and
/// `fit max <= 8 x bound`. The bound caps each collapse's own quadric error (RMS distance
/// to its planes over the example poses, a fraction of the bind-pose diagonal), and most
/// collapses cost far less than the last, so the mean sits well under it; the max of a
/// few points near the costliest collapses can exceed it.
///
/// Measured with `--samples 500` (fit RMS / bound, fit max / bound, at 0.02 ... 0.0002):
/// CesiumMan 0.45 0.34 0.15 0.06, 2.5 2.5 2.3 2.0; Fox 0.32 0.22 0.06 0.04, 3.3 2.6 1.8 1.6;
/// Michelle 0.30 0.21 0.16 0.06, 1.8 2.5 2.6 2.5. Ignoring the bound simplifies to the
/// zero-triangle target (a handful of triangles): fit RMS far above every bound.
#[test]
fn tighter_bounds_keep_more_triangles_and_the_error_stays_under_them() {
    let Some(_) = models_dir() else { return };
    let dir = Scratch::new("max-error");
    for name in ["CesiumMan.glb", "Fox.glb", "Michelle.glb"] {
        let src = shared(name).unwrap();
        let mut counts = Vec::new();
        for bound in BOUNDS {
            let out = dir.path(&format!("{name}-{bound}.glb"));
            let mut extra = vec!["--max-error", bound];
            extra.extend(QUICK);
            let r = run_json("simplify", &src, &out, &extra);
            let (b, n) = (bound.parse::<f64>().unwrap(), u(&r["triangles_out"]));
            let (rms, max) = (f(&r["fit"]["rms"]), f(&r["fit"]["max"]));
            println!(
                "{name} {bound}: {n} of {} triangles, fit rms {rms:.3e} ({:.2}x), max {max:.3e} ({:.2}x)",
                u(&r["triangles_in"]),
                rms / b,
                max / b
            );
            assert!(
                rms <= b,
                "{name} --max-error {bound}: fit RMS {rms} over the bound ({n} triangles)"
            );
            assert!(
                max <= 8.0 * b,
                "{name} --max-error {bound}: fit max {max} over 8x the bound ({n} triangles)"
            );
            // The report counts the triangles of the file written.
            let back = skinlod_gltf::load(&out).unwrap();
            assert_eq!(back.triangle_count(), n, "{name} {bound}");
            counts.push(n);
        }
        assert!(
            counts.windows(2).all(|w| w[0] <= w[1]),
            "{name}: a tighter bound kept fewer triangles: {counts:?} for {BOUNDS:?}"
        );
        assert!(
            counts.windows(2).filter(|w| w[0] < w[1]).count() >= 2,
            "{name}: the bound barely changes the result: {counts:?} for {BOUNDS:?}"
        );
    }
}

/// `--ratio` together with `--max-error`: the simplification stops at whichever is met
/// first, so the file written is byte for byte the one of the flag that stops first alone.
/// On CesiumMan (4,672 triangles) `--max-error 0.001` alone stops at 1,618: with
/// `--ratio 0.3` (1,402) the bound stops first, with `--ratio 0.5` (2,336) the ratio does.
#[test]
fn ratio_with_max_error_stops_at_whichever_comes_first() {
    let Some(src) = shared("CesiumMan.glb") else {
        return;
    };
    let dir = Scratch::new("ratio-max-error");
    let run = |tag: &str, extra: &[&str]| {
        let out = dir.path(&format!("{tag}.glb"));
        let mut args = extra.to_vec();
        args.extend(QUICK);
        let r = run_json("simplify", &src, &out, &args);
        (u(&r["triangles_out"]), std::fs::read(&out).unwrap())
    };
    let (bound_n, bound_file) = run("bound", &["--max-error", "0.001"]);
    let total = 4672;
    // Between the two ratios' counts (1,402 and 2,336), so that each flag stops first once.
    assert!(
        (1402..2336).contains(&bound_n),
        "the bound alone keeps {bound_n}: not between the two ratios' 1,402 and 2,336"
    );
    for ratio in ["0.3", "0.5"] {
        let (ratio_n, ratio_file) = run(&format!("ratio-{ratio}"), &["--ratio", ratio]);
        let (both_n, both_file) = run(
            &format!("both-{ratio}"),
            &["--ratio", ratio, "--max-error", "0.001"],
        );
        let want = (ratio.parse::<f64>().unwrap() * total as f64).round() as usize;
        assert!(ratio_n.abs_diff(want) <= 2, "--ratio {ratio}: {ratio_n}");
        assert_eq!(
            both_n,
            bound_n.max(ratio_n),
            "--ratio {ratio} --max-error 0.001: {both_n} triangles; the ratio alone gives {ratio_n}, the bound alone {bound_n}"
        );
        let first = if bound_n > ratio_n {
            &bound_file
        } else {
            &ratio_file
        };
        assert!(
            &both_file == first,
            "--ratio {ratio} --max-error 0.001 wrote a different file from the flag that stops first"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// --max-influences

const METHODS: [&str; 3] = ["static", "mohr", "articulated"];

/// `--max-influences 1`, `2` and `3` on CesiumMan (4 influences on many vertices), for
/// every method and for the file as it is (float weights) and rewritten with normalised u8
/// and u16 weights: the report's `max_influences` equals the limit (it binds), and in the
/// written .glb every vertex has at most that many nonzero weights, summing to exactly 255
/// or 65535 (floats: to 1 within 1e-6). The written file loads back with the same limit.
#[test]
fn limits_1_2_3_hold_in_the_written_files() {
    let Some(src) = shared("CesiumMan.glb") else {
        return;
    };
    let dir = Scratch::new("limits");
    let inputs = [
        (F32, src.clone()),
        (U8, with_integer_weights(&src, &dir, U8)),
        (U16, with_integer_weights(&src, &dir, U16)),
    ];
    for (ct, input) in &inputs {
        let input_max = loaded_max_influences(input);
        assert_eq!(input_max, 4, "{}", input.display());
        for method in METHODS {
            for limit in ["1", "2", "3"] {
                let out = dir.path(&format!("{ct}-{method}-{limit}.glb"));
                let mut extra = vec![
                    "--method",
                    method,
                    "--max-influences",
                    limit,
                    "--ratio",
                    "0.2",
                ];
                extra.extend(QUICK);
                let r = run_json("simplify", input, &out, &extra);
                let n: usize = limit.parse().unwrap();
                let what = format!("{} {method} --max-influences {limit}", input.display());
                assert_eq!(u(&r["max_influences"]), n, "{what}: reported");
                let (written_ct, most) = check_weights(&out, n);
                assert_eq!(written_ct, *ct, "{what}: weights written as another type");
                assert_eq!(most, n, "{what}: the file's most influences");
                assert_eq!(loaded_max_influences(&out), n, "{what}: reloaded");
            }
        }
    }
}

/// A limit at or above what the simplification would use changes nothing, and what that
/// is depends on the method. CesiumMan's input has at most 4 influences (float weights here,
/// normalised bytes in the second run, so the quantised sums are checked too).
///
/// * static and mohr carry one endpoint's weights, so no vertex ever has more than the
///   input's 4: `--max-influences 4`, `5`, `8` and `0` (as many as glTF allows, 8) write
///   byte-identical files.
/// * articulated solves for weights over the union of both endpoints' bones, which grows
///   past the input's maximum as vertices merge: at `4` the limit still binds (the file
///   differs from the unlimited one, which has more than 4 on some vertex and so writes
///   JOINTS_1/WEIGHTS_1). The limit changes nothing only once it is at or above every
///   candidate's bone union (not merely above the unlimited output's maximum: on Michelle,
///   whose unlimited output has 5, limit 5 differs from 6): `8` and `0` write the same file,
///   which has more than 4 and at most 8 influences with exact sums.
/// * at limit 1 there is nothing to optimise: every vertex keeps one endpoint's single bone,
///   so articulated without its final refit (`--refit off`) writes exactly mohr's file.
#[test]
fn a_limit_at_or_above_what_is_used_changes_nothing() {
    let Some(src) = shared("CesiumMan.glb") else {
        return;
    };
    let dir = Scratch::new("limit-above");
    let inputs = [src.clone(), with_integer_weights(&src, &dir, U8)];
    for (i, input) in inputs.iter().enumerate() {
        let run_with = |method: &str, limit: &str, more: &[&str]| {
            let out = dir.path(&format!("{i}-{method}-{limit}{}.glb", more.join("")));
            let mut extra = vec![
                "--method",
                method,
                "--max-influences",
                limit,
                "--ratio",
                "0.2",
            ];
            extra.extend(QUICK);
            extra.extend(more);
            let r = run_json("simplify", input, &out, &extra);
            let cap = match limit {
                "0" => 8,
                l => l.parse().unwrap(),
            };
            let (ct, most) = check_weights(&out, cap);
            // The report counts the simplified mesh's influences; quantising may round a tiny
            // weight to zero units (the u8 run's unlimited file: 6 reported, 5 written).
            let reported = u(&r["max_influences"]);
            if ct == F32 {
                assert_eq!(reported, most, "{method} {limit}");
            } else {
                assert!(reported >= most, "{method} {limit}: {reported} < {most}");
            }
            (most, std::fs::read(&out).unwrap())
        };
        let run = |method: &str, limit: &str| run_with(method, limit, &[]);
        let name = input.display();
        for method in ["static", "mohr"] {
            let (most, at_input) = run(method, "4");
            assert_eq!(most, 4, "{name} {method}");
            for limit in ["5", "8", "0"] {
                assert!(
                    run(method, limit).1 == at_input,
                    "{name} {method}: --max-influences {limit} wrote a different file from 4, the input's maximum"
                );
            }
        }
        let (most4, at4) = run("articulated", "4");
        let (most8, at8) = run("articulated", "8");
        let (most0, at0) = run("articulated", "0");
        assert_eq!(most4, 4, "{name}");
        assert!(
            most8 > 4 && most8 == most0,
            "{name}: articulated unlimited uses {most8} / {most0} influences"
        );
        assert!(
            at8 == at0,
            "{name}: articulated --max-influences 8 and 0 differ"
        );
        assert!(
            at4 != at8,
            "{name}: articulated at limit 4 equals the unlimited file"
        );
        assert!(
            read_glb(&dir.path(&format!("{i}-articulated-0.glb")))
                .json
                .to_string()
                .contains("WEIGHTS_1"),
            "{name}: more than 4 influences but no WEIGHTS_1"
        );
        // Without the articulated method's final refit of the positions (mohr has none).
        assert!(
            run_with("articulated", "1", &["--refit", "off"]).1 == run("mohr", "1").1,
            "{name}: at limit 1 articulated and mohr differ"
        );
    }
}
