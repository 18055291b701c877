//! Accuracy gates: the method against its baseline at equal triangle counts, and absolute
//! ceilings on the errors `skinlod simplify` and `skinlod demo` report today.
//!
//! A ranking of two LODs means something only at the same size: a method that stops early
//! keeps more triangles and so looks more accurate. Every ranking here re-runs the baseline
//! with `--triangles` of the articulated LOD's count (searching a little where seam floors
//! make the count a step function of the target) and refuses to rank what it cannot bring
//! within [`close`] of it.
//!
//! The ceilings are today's figures times [`GATE`]: relative checks alone would let every
//! method drift worse together. The metric is deterministic (fixed sample seeds), so the
//! figures are exact and the margin is for legitimate changes of the algorithm, not noise. A
//! change that moves a figure past its ceiling must say why in its commit, and re-pin.

// `!(x <= ceiling)` is "over the ceiling, or NaN": `x > ceiling` would let NaN through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;

use common::{models_dir, Scratch};

mod cli;
use cli::{f, json_of as run_json};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// How much worse than today's pinned figure a result may be before the gate fails.
const GATE: f64 = 1.25;

/// Counts that are the same budget: within two triangles (a collapse removes one or two)
/// or 1.5% of the count, whichever is larger, but never more than 5% of it (a 2-triangle
/// LOD is not one of 1).
fn close(a: usize, b: usize) -> bool {
    let allowance = 2.max((b as f64 * 0.015).ceil() as usize);
    a.abs_diff(b) <= allowance.min((b as f64 * 0.05).floor() as usize)
}

/// One LOD as `simplify --json` reports it.
#[derive(Clone, Debug)]
struct Lod {
    triangles: usize,
    fit: f64,
    heldout: f64,
}

/// `simplify --json` with the report at 20,000 samples per pose, uncapped: rankings near a
/// tie need the precision (the default caps a small mesh at 10 samples per triangle, which
/// turns RiggedFigure at 0.25, a 0.2% win, into a 0.2% loss by sampling noise alone).
fn simplify(input: &Path, out: &Path, method: &str, target: &[&str]) -> Lod {
    let mut args = vec![
        "simplify",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        method,
        "--samples",
        "20000",
    ];
    args.extend_from_slice(target);
    let v = run_json(&args);
    Lod {
        triangles: v["triangles_out"].as_u64().unwrap() as usize,
        fit: f(&v["fit"]["rms"]),
        heldout: f(&v["heldout"]["rms"]),
    }
}

/// `method` at `count` triangles: the run at `ratio` if it lands there, else `--triangles`
/// runs, corrected by how far the last one missed (on files of several meshes the count
/// reached is not the count asked: meshes held up by their seams stop above their share).
/// The closest run is returned; the caller checks that it is [`close`].
fn at_count(input: &Path, dir: &Scratch, method: &str, ratio: &str, count: usize) -> Lod {
    let out = dir.path(&format!("{method}.glb"));
    let mut best = simplify(input, &out, method, &["--ratio", ratio]);
    let mut ask = count as i64;
    for _ in 0..3 {
        if close(best.triangles, count) {
            break;
        }
        let n = ask.max(1).to_string();
        let lod = simplify(input, &out, method, &["--triangles", &n]);
        ask += count as i64 - lod.triangles as i64;
        if lod.triangles.abs_diff(count) < best.triangles.abs_diff(count) {
            best = lod;
        }
    }
    best
}

/// Articulated at a ratio, and static at articulated's triangle count.
#[derive(Clone, Debug)]
struct Cell {
    model: String,
    ratio: &'static str,
    animated: bool,
    articulated: Lod,
    static_: Lod,
}

const RATIOS: [&str; 2] = ["0.25", "0.1"];

/// Every shared model at every ratio of [`RATIOS`], computed once for the tests of this file
/// (they run in parallel threads and wait for the first to fill it); `None` without the models.
fn cells() -> Option<&'static [Cell]> {
    static CELLS: OnceLock<Option<Vec<Cell>>> = OnceLock::new();
    CELLS
        .get_or_init(|| {
            let models = models_dir()?;
            let mut cells = Vec::new();
            for input in common::shared_model_files(&models) {
                let asset = skinlod_gltf::load(&input).unwrap();
                let animated = !asset.document().animations.is_empty();
                let model = model_name(&input);
                for ratio in RATIOS {
                    let dir = Scratch::new(&format!("accuracy-{model}-{ratio}"));
                    let out = dir.path("articulated.glb");
                    let articulated =
                        simplify(&input, &out, "articulated", &["--ratio", ratio]);
                    // Only the animated models are ranked, so only they need the search.
                    let static_ = if animated {
                        at_count(&input, &dir, "static", ratio, articulated.triangles)
                    } else {
                        simplify(&input, &dir.path("static.glb"), "static", &["--ratio", ratio])
                    };
                    cells.push(Cell {
                        model: model.clone(),
                        ratio,
                        animated,
                        articulated,
                        static_,
                    });
                }
            }
            for c in &cells {
                println!(
                    "{:<16} {:>4}: articulated {:>6} tris fit {:.4e} held-out {:.4e} | static {:>6} tris fit {:.4e} held-out {:.4e}",
                    c.model, c.ratio, c.articulated.triangles, c.articulated.fit,
                    c.articulated.heldout, c.static_.triangles, c.static_.fit, c.static_.heldout
                );
            }
            Some(cells)
        })
        .as_deref()
}

fn model_name(input: &Path) -> String {
    input.file_stem().unwrap().to_string_lossy().into_owned()
}

/// Where articulated is behind static at an equal count today (held-out RMS, ratio): the
/// losses issue 14 is to turn around. The test fails when one of them becomes a win, so
/// that the list is kept true. Fox: pose-aware collapses move the rigid head's vertices to
/// the joints (README, "Real characters"); Ely: its single frame is no motion, so
/// articulated fits poses generated from the skeleton while static is at home in the rest
/// pose (4% behind). Priced seams turned RobotExpressive 0.1 into a win, and solving queue
/// entries when they come to the front (the lazy queue) Fox 0.25 (0.573% against 0.580%).
const KNOWN_LOSSES: [(&str, &str); 0] = [];

/// At an equal triangle count, articulated has a lower held-out RMS than static on every
/// shared model with an animation, at ratios 0.25 and 0.1, except the [`KNOWN_LOSSES`]
/// (strictly: a known loss that turns into a win fails, so the list is updated) and
/// BrainStem, skinned rigidly (every triangle on one bone), where every method is the same
/// QEM: the collapses, hence the triangle counts, are the same, and articulated differs only
/// by its final refit of the positions, kept where it lowers the fit poses' error (so its
/// held-out error is at most static's, within the sampling noise of 1%).
#[test]
fn articulated_beats_static_at_equal_triangle_counts() {
    let Some(cells) = cells() else {
        return;
    };
    let mut ranked = 0;
    let mut surprises = Vec::new();
    for c in cells.iter().filter(|c| c.animated) {
        let (a, s) = (&c.articulated, &c.static_);
        assert!(
            close(s.triangles, a.triangles),
            "{} {}: static reached {} triangles at best, articulated {}: not the same budget",
            c.model,
            c.ratio,
            s.triangles,
            a.triangles
        );
        if c.model == "BrainStem" {
            assert!(
                a.triangles == s.triangles && a.heldout <= 1.01 * s.heldout,
                "BrainStem {}: rigid skinning must give the same collapses, refitted or not \
                 ({} / {} triangles, held-out {:.4e} / {:.4e})",
                c.ratio,
                a.triangles,
                s.triangles,
                a.heldout,
                s.heldout
            );
            continue;
        }
        let known = KNOWN_LOSSES.contains(&(c.model.as_str(), c.ratio));
        let wins = a.heldout < s.heldout;
        if wins == known {
            surprises.push(format!(
                "{} {}: articulated {:.4e} vs static {:.4e} at {} / {} triangles ({})",
                c.model,
                c.ratio,
                a.heldout,
                s.heldout,
                a.triangles,
                s.triangles,
                if known {
                    "a known loss is now a win: remove it from KNOWN_LOSSES"
                } else {
                    "articulated lost"
                }
            ));
        }
        ranked += 1;
    }
    assert!(surprises.is_empty(), "{surprises:#?}");
    // The folder this was written against: 8 of its 9 models have a clip (KayKit has none),
    // BrainStem is checked for identity, at two ratios.
    assert!(ranked >= 14, "only {ranked} cells ranked");
}

/// Today's figures (`skinlod simplify --json`, default options but `--samples 20000`,
/// fractions of the diagonal):
/// model, ratio, articulated's triangles, fit and held-out RMS at that ratio, static's fit
/// and held-out RMS at articulated's triangle count (at the ratio for the models without a
/// clip, which are not ranked). Printed by the tests of this file (`--nocapture`).
const PINNED: [(&str, &str, usize, f64, f64, f64, f64); 18] = [
    (
        "SimpleSkin",
        "0.25",
        2,
        2.8007e-2,
        2.7689e-2,
        4.1493e-2,
        4.0901e-2,
    ),
    (
        "SimpleSkin",
        "0.1",
        1,
        5.6034e-2,
        5.4888e-2,
        8.2762e-2,
        8.1511e-2,
    ),
    (
        "RiggedFigure",
        "0.25",
        64,
        9.0158e-3,
        9.1012e-3,
        9.0704e-3,
        9.1534e-3,
    ),
    (
        "RiggedFigure",
        "0.1",
        26,
        2.4551e-2,
        2.4782e-2,
        2.7616e-2,
        2.7948e-2,
    ),
    (
        "Fox", "0.25", 144, 7.1606e-3, 7.2332e-3, 6.6522e-3, 6.1773e-3,
    ),
    ("Fox", "0.1", 92, 1.8507e-2, 1.9334e-2, 1.2915e-2, 1.3965e-2),
    (
        "RobotExpressive",
        "0.25",
        805,
        9.8017e-3,
        9.8547e-3,
        9.9050e-3,
        1.0002e-2,
    ),
    (
        "RobotExpressive",
        "0.1",
        337,
        3.0787e-2,
        3.0918e-2,
        2.9176e-2,
        2.9255e-2,
    ),
    (
        "CesiumMan",
        "0.25",
        1168,
        3.3371e-4,
        3.4316e-4,
        9.0567e-4,
        1.0141e-3,
    ),
    (
        "CesiumMan",
        "0.1",
        466,
        1.4807e-3,
        1.5173e-3,
        2.6835e-3,
        2.9327e-3,
    ),
    (
        "Michelle", "0.25", 7026, 1.7309e-4, 1.7617e-4, 3.3506e-4, 3.6543e-4,
    ),
    (
        "Michelle", "0.1", 2810, 7.3136e-4, 7.5283e-4, 1.3453e-3, 1.4730e-3,
    ),
    (
        "BrainStem",
        "0.25",
        15416,
        2.9576e-4,
        2.9500e-4,
        2.9576e-4,
        2.9500e-4,
    ),
    (
        "BrainStem",
        "0.1",
        6166,
        1.2164e-3,
        1.2150e-3,
        1.2164e-3,
        1.2150e-3,
    ),
    (
        "Ely", "0.25", 2193, 7.3075e-4, 7.2873e-4, 8.1711e-4, 7.9615e-4,
    ),
    (
        "Ely", "0.1", 876, 2.1731e-3, 2.2249e-3, 2.2597e-3, 2.2646e-3,
    ),
    (
        "manny_med_mod",
        "0.25",
        1844,
        2.0723e-2,
        2.0540e-2,
        2.1589e-2,
        2.1204e-2,
    ),
    (
        "manny_med_mod",
        "0.1",
        1578,
        3.4180e-2,
        3.3724e-2,
        3.6346e-2,
        3.5693e-2,
    ),
];

/// No shared model's error is more than [`GATE`] times today's, fit and held-out, for
/// articulated at each ratio and static at articulated's count, and articulated does not stop
/// above today's triangle count (beyond [`close`]): an absolute floor under the relative
/// checks. Every model in the folder must have its figures pinned.
#[test]
fn shared_model_errors_stay_under_their_ceilings() {
    let Some(cells) = cells() else {
        return;
    };
    let mut over = Vec::new();
    for c in cells {
        let Some(p) = PINNED.iter().find(|p| p.0 == c.model && p.1 == c.ratio) else {
            panic!(
                "{} {}: no pinned figures (add a PINNED row)",
                c.model, c.ratio
            );
        };
        // A method that stops early keeps more triangles and so gains accuracy: the count
        // is gated too.
        if !close(c.articulated.triangles, p.2) && c.articulated.triangles > p.2 {
            over.push(format!(
                "{} {} articulated stopped at {} triangles, {} today",
                c.model, c.ratio, c.articulated.triangles, p.2
            ));
        }
        let figures = [
            ("articulated fit", c.articulated.fit, p.3),
            ("articulated held-out", c.articulated.heldout, p.4),
            ("static fit", c.static_.fit, p.5),
            ("static held-out", c.static_.heldout, p.6),
        ];
        for (what, got, pinned) in figures {
            if !(got <= GATE * pinned) {
                over.push(format!(
                    "{} {} {what}: {got:.4e} > {GATE} x {pinned:.4e}",
                    c.model, c.ratio
                ));
            }
        }
    }
    assert!(over.is_empty(), "{over:#?}");
    assert_eq!(
        cells.len(),
        PINNED.len(),
        "a pinned model is missing from the folder"
    );
}

/// A demo row's pinned figures: model, target, and (fit, held-out) RMS of static, mohr and
/// articulated.
type DemoPin = (&'static str, u64, [(f64, f64); 3]);

/// `skinlod demo` as the README's first command runs it (full size, default targets), with
/// its output checked: at every target, articulated <= mohr <= static in fit and held-out
/// RMS at equal triangle counts (the demo asks for exact counts; [`close`] allows the
/// collapse that removes two), and every figure under [`GATE`] times today's.
#[test]
fn the_demo_ranks_the_methods_and_stays_under_its_ceilings() {
    let dir = Scratch::new("demo-gate");
    let out = dir.path("demo");
    let status = Command::new(env!("CARGO_BIN_EXE_skinlod"))
        .args(["demo", "--quiet", "--no-glb", "-o", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .status()
        .expect("run skinlod demo");
    assert!(status.success(), "skinlod demo failed");
    let demo: Value =
        serde_json::from_slice(&std::fs::read(PathBuf::from(&out).join("demo.json")).unwrap())
            .unwrap();
    let rows = demo["results"].as_array().unwrap();
    let find = |model: &str, method: &str, target: u64| -> &Value {
        rows.iter()
            .find(|r| {
                r["model"] == model
                    && r["method"] == method
                    && r["target_triangles"] == target
                    && r["influence_limit"] == 4
            })
            .unwrap_or_else(|| panic!("demo.json has no {model} {method} {target}"))
    };
    // Today's held-out and fit RMS of the demo (fractions of the diagonal), influence limit 4.
    let pinned: [DemoPin; 6] = [
        (
            "column",
            10_000,
            [(1.99e-4, 2.47e-4), (3.9e-5, 4.2e-5), (3.6e-5, 3.8e-5)],
        ),
        (
            "column",
            5_000,
            [(2.96e-4, 3.72e-4), (6.2e-5, 6.6e-5), (5.7e-5, 6.0e-5)],
        ),
        (
            "column",
            2_000,
            [(5.13e-4, 6.15e-4), (1.29e-4, 1.44e-4), (1.24e-4, 1.31e-4)],
        ),
        (
            "creature",
            10_000,
            [(3.44e-4, 3.18e-4), (1.34e-4, 1.41e-4), (1.33e-4, 1.38e-4)],
        ),
        (
            "creature",
            5_000,
            [(6.53e-4, 5.91e-4), (2.44e-4, 2.52e-4), (2.44e-4, 2.51e-4)],
        ),
        (
            "creature",
            2_000,
            [(6.84e-4, 6.60e-4), (6.32e-4, 6.40e-4), (6.31e-4, 6.38e-4)],
        ),
    ];
    let mut failures = Vec::new();
    for (model, target, figures) in pinned {
        let methods = ["static", "mohr", "articulated"].map(|m| find(model, m, target));
        let counts = methods.map(|r| r["triangles"].as_u64().unwrap() as usize);
        for (m, &n) in methods.iter().zip(&counts) {
            assert!(
                close(n, target as usize),
                "{model} {target}: {} made {n} triangles",
                m["method"]
            );
        }
        for key in ["fit", "heldout"] {
            let e = methods.map(|r| f(&r[key]["rms"]));
            if !(e[2] <= e[1] && e[1] <= e[0]) {
                failures.push(format!(
                    "{model} {target} {key}: static {:.4e}, mohr {:.4e}, articulated {:.4e} out of order",
                    e[0], e[1], e[2]
                ));
            }
        }
        for (m, (fit, heldout)) in methods.iter().zip(figures) {
            for (key, pinned) in [("fit", fit), ("heldout", heldout)] {
                let got = f(&m[key]["rms"]);
                if !(got <= GATE * pinned) {
                    failures.push(format!(
                        "{model} {target} {} {key}: {got:.4e} > {GATE} x {pinned:.4e}",
                        m["method"]
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
