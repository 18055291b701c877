//! `skinlod peer-meshopt`, the benchmark's meshoptimizer peers, run through the built binary:
//! plain `meshopt_simplify` and meshoptimizer-rs's character mode (`--character`,
//! `--best-of`). They are index-only, so what is checked is that they stay so (the LOD's
//! vertices and weights are the input's), reach their target, and, on a real character,
//! how the character mode ranks against the plain simplifier in motion.

use serde_json::Value;
use std::path::Path;

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;
use common::{models_dir, Scratch};

mod cli;
use cli::{f, p, run_json, skinlod, u};

/// The built-in characters as .glb files at small resolutions, with clips, and a ratio at
/// which the crate's character mode reaches its target: the column (7 bones) and the
/// creature (60 bones: more bone channels than the crate's public 32-component attribute
/// views take, so its wide path). The creature is asked for half: from about 0.2 to 0.3 the
/// crate's attribute-aware simplifier ends below its target on it (0.25: 734 triangles for
/// 825, where the plain one gives 824), which is the crate's behaviour, not this wrapper's.
fn builtin_glbs(dir: &Scratch) -> Vec<(std::path::PathBuf, f64)> {
    let models = [
        (skinlod::models::column(0.15, 3), 0.25),
        (skinlod::models::creature(0.12, 3), 0.5),
    ];
    models
        .into_iter()
        .map(|(model, ratio)| {
            let path = dir.path(&format!("{}.glb", model.name));
            skinlod_gltf::write_model(&path, &model, &Default::default()).unwrap();
            (path, ratio)
        })
        .collect()
}

/// `skinlod peer-meshopt IN -o OUT --ratio R extra... --json -q`, parsed.
fn peer(input: &Path, out: &Path, ratio: f64, extra: &[&str]) -> Value {
    let r = ratio.to_string();
    let mut args = vec!["--ratio", r.as_str()];
    args.extend_from_slice(extra);
    run_json("peer-meshopt", input, out, &args)
}

/// `skinlod compare ORIG LOD --json -q`, parsed.
fn compare(orig: &Path, lod: &Path) -> Value {
    let r = skinlod(&["compare", p(orig), p(lod), "--json", "-q"]);
    assert!(r.ok, "compare failed: {}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{e}: {}", r.stdout))
}

/// A vertex: rest position and skin weights (bone, weight).
type Vertex = ([f64; 3], Vec<(u32, f64)>);

/// Every vertex of every mesh of `file`.
fn vertices(file: &Path) -> Vec<Vec<Vertex>> {
    let asset = skinlod_gltf::load(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    asset
        .parts
        .iter()
        .map(|part| {
            part.mesh.validate().unwrap();
            part.mesh
                .positions
                .iter()
                .zip(&part.mesh.influences)
                .map(|(q, w)| ([q.x, q.y, q.z], w.0.clone()))
                .collect()
        })
        .collect()
}

/// Asserts that every vertex of `lod` is a vertex of `orig` (same mesh), position and
/// weights: what index-only means. Weights to 2e-3, since the .glb may store them
/// quantised; positions to 1e-6 of the coordinate.
fn assert_index_only(orig: &Path, lod: &Path) {
    let (a, b) = (vertices(orig), vertices(lod));
    assert_eq!(a.len(), b.len(), "mesh count");
    for (m, (va, vb)) in a.iter().zip(&b).enumerate() {
        assert!(
            vb.len() <= va.len(),
            "mesh {m}: {} > {}",
            vb.len(),
            va.len()
        );
        let close = |x: &Vertex, y: &Vertex| {
            (0..3).all(|k| (x.0[k] - y.0[k]).abs() <= 1e-6 * (1.0 + x.0[k].abs()))
                && x.1.len() == y.1.len()
                && x.1
                    .iter()
                    .zip(&y.1)
                    .all(|(i, j)| i.0 == j.0 && (i.1 - j.1).abs() <= 2e-3)
        };
        for (i, v) in vb.iter().enumerate() {
            assert!(
                va.iter().any(|w| close(v, w)),
                "mesh {m}: LOD vertex {i} {v:?} is not an input vertex"
            );
        }
    }
}

/// The triangles a run reached against its target, summed over the meshes.
fn reached(v: &Value) -> (usize, usize) {
    let parts = v["parts"].as_array().unwrap();
    let target = parts.iter().map(|p| u(&p["target"])).sum();
    (u(&v["triangles_out"]), target)
}

#[test]
fn character_mode_is_index_only_and_reaches_the_target() {
    let dir = Scratch::new("peer-character");
    for (input, ratio) in builtin_glbs(&dir) {
        let name = input.file_stem().unwrap().to_string_lossy().into_owned();
        for (extra, method) in [
            (&["--character"][..], "meshoptimizer-rs-character"),
            (
                &["--character", "--best-of"][..],
                "meshoptimizer-rs-best-of",
            ),
        ] {
            let out = dir.path(&format!("{name}-{method}.glb"));
            let v = peer(&input, &out, ratio, extra);
            assert_eq!(v["method"], method);
            let (tris, target) = reached(&v);
            let tin = u(&v["triangles_in"]);
            assert!(
                (tris as f64 - ratio * tin as f64).abs() <= 4.0,
                "{name} {method}: {tris} triangles for a target of {target} ({ratio} of {tin})"
            );
            assert!(f(&v["seconds"]) > 0.0, "{name} {method}: {v}");
            let sel = &v["parts"][0]["best_of"];
            if method.ends_with("best-of") {
                assert!(
                    sel["method"] == "plain" || sel["method"] == "character",
                    "{name}: {sel}"
                );
            } else {
                assert!(sel.is_null(), "{name}: {sel}");
            }
            assert_index_only(&input, &out);
            // The file is whole: compare reads it, poses it and finds the same triangles.
            let c = compare(&input, &out);
            assert_eq!(u(&c["triangles"][1]), tris, "{name} {method}");
            assert!(f(&c["mean_rms"]).is_finite(), "{name} {method}: {c}");
        }
    }
}

#[test]
fn character_flags_are_checked() {
    let dir = Scratch::new("peer-flags");
    let (input, _) = builtin_glbs(&dir).swap_remove(0);
    let out = dir.path("out.glb");
    for args in [
        vec!["--character", "--regularize"],
        vec!["--best-of"],
        vec!["--best-of", "--regularize"],
    ] {
        let mut all = vec!["peer-meshopt", p(&input), "-o", p(&out), "--ratio", "0.5"];
        all.extend_from_slice(&args);
        let r = skinlod(&all);
        assert!(!r.ok, "{args:?} was accepted");
        assert!(
            r.stderr.contains("cannot be used with") || r.stderr.contains("required"),
            "{args:?}: {}",
            r.stderr
        );
        assert!(!out.exists(), "{args:?} wrote a file");
    }
}

/// The held-out mean RMS of `lod` against `orig`, and its triangles.
fn heldout(orig: &Path, lod: &Path) -> (f64, usize) {
    let c = compare(orig, lod);
    (f(&c["heldout"]["mean_rms"]), u(&c["triangles"][1]))
}

/// On Michelle at 0.1, the character mode (bone weights weighed) is more accurate in motion
/// than the plain simplifier, and best_of, which keeps whichever of plain and character is
/// closer to the source in the bind pose, is not much worse than the character mode
/// (measured: 0.390%, 0.140% and 0.140% at 2,810 triangles; best_of keeps the character
/// candidate). The figures are printed; run with --nocapture to see them.
#[test]
fn michelle_character_mode_against_plain() {
    let Some(models) = models_dir() else {
        return;
    };
    let input = models.join("Michelle.glb");
    assert!(input.is_file(), "{} is absent", input.display());
    let dir = Scratch::new("peer-michelle");
    let mut rows = Vec::new();
    for (name, extra) in [
        ("plain", &[][..]),
        ("character", &["--character"][..]),
        ("best-of", &["--character", "--best-of"][..]),
    ] {
        let out = dir.path(&format!("{name}.glb"));
        let v = peer(&input, &out, 0.1, extra);
        let (rms, tris) = heldout(&input, &out);
        println!(
            "Michelle 0.1 {name}: {tris} triangles, held-out mean RMS {:.4}%, {:.3} s{}",
            100.0 * rms,
            f(&v["seconds"]),
            v["parts"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|p| p.get("best_of").map(|b| format!(" {b}")))
                .collect::<String>()
        );
        rows.push((rms, tris));
    }
    let [(plain, tp), (character, tc), (best, tb)] = rows[..] else {
        unreachable!()
    };
    for t in [tp, tc, tb] {
        assert!(tp.abs_diff(t) <= 4, "triangle counts differ: {rows:?}");
    }
    assert!(
        character < plain,
        "character mode {character} is not below plain meshopt_simplify {plain}"
    );
    assert!(
        best <= 1.02 * character,
        "best_of {best} is more than 2% above the character mode {character}"
    );
}
