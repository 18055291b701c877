//! Helpers of the CLI tests: running the built binary, reading its JSON, and the UV sphere
//! the test files are made of. (Scratch folders, the shared model folder and the glTF
//! builder are the skinlod-gltf tests' helpers, in `common`.)
#![allow(dead_code)]

use glam::{DQuat, DVec3};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// What a run of the binary gave.
pub struct Run {
    /// Exit status 0.
    pub ok: bool,
    pub stdout: String,
    pub stderr: String,
}

/// Runs the binary with `args`, optionally in folder `cwd` and with environment `env`.
pub fn skinlod_in(cwd: Option<&Path>, env: &[(&str, &str)], args: &[&str]) -> Run {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_skinlod"));
    cmd.args(args);
    if let Some(d) = cwd {
        cmd.current_dir(d);
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("run skinlod");
    Run {
        ok: out.status.success(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs the binary with `args`.
pub fn skinlod(args: &[&str]) -> Run {
    skinlod_in(None, &[], args)
}

/// A path as an argument.
pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// `skinlod ARGS --json -q`, which must succeed, parsed.
pub fn json_of(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.extend(["--json", "-q"]);
    let r = skinlod(&all);
    assert!(r.ok, "skinlod {args:?}: {}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{e}: {args:?}: {}", r.stdout))
}

/// `skinlod CMD IN -o OUT extra... --json -q`, which must succeed, parsed.
pub fn run_json(cmd: &str, input: &Path, out: &Path, extra: &[&str]) -> Value {
    let mut args = vec![cmd, p(input), "-o", p(out)];
    args.extend_from_slice(extra);
    json_of(&args)
}

/// A JSON number.
pub fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// A JSON count.
pub fn u(v: &Value) -> usize {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}")) as usize
}

/// The rotation by `deg` degrees about `axis`, as glTF's `[x, y, z, w]`.
pub fn quat(axis: DVec3, deg: f64) -> [f32; 4] {
    let q = DQuat::from_axis_angle(axis.normalize(), deg.to_radians());
    [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
}

/// A UV sphere: positions and counter-clockwise triangles.
#[derive(Clone)]
pub struct Geom {
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    pub centre: DVec3,
}

/// A UV sphere of radius `r` about `centre`: poles on ±Y, `rings` latitude bands, `segments`
/// longitudes (a multiple of 4 makes the rest bounding box the cube of side 2r).
pub fn uv_sphere(centre: DVec3, r: f64, segments: usize, rings: usize) -> Geom {
    use std::f64::consts::PI;
    let mut positions = vec![DVec3::new(0.0, r, 0.0)];
    for i in 1..rings {
        let th = PI * i as f64 / rings as f64;
        for j in 0..segments {
            let ph = 2.0 * PI * j as f64 / segments as f64;
            positions.push(DVec3::new(
                r * th.sin() * ph.cos(),
                r * th.cos(),
                r * th.sin() * ph.sin(),
            ));
        }
    }
    positions.push(DVec3::new(0.0, -r, 0.0));
    let south = (positions.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let mut triangles = Vec::new();
    for j in 0..segments {
        triangles.push([0, ring(1, j + 1), ring(1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j + 1),
                ring(i + 1, j),
            );
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    for j in 0..segments {
        triangles.push([south, ring(rings - 1, j), ring(rings - 1, j + 1)]);
    }
    Geom {
        positions: positions.into_iter().map(|v| v + centre).collect(),
        triangles,
        centre,
    }
}

/// Accessors of the test files' vertex and index data, for `common::Bin`.
pub mod accessors {
    use crate::common::Bin;
    use glam::DVec3;
    use serde_json::json;

    /// A `VEC3` float accessor of `points`, with the `min` / `max` glTF requires of positions.
    pub fn positions(bin: &mut Bin, points: &[DVec3]) -> usize {
        let flat: Vec<f32> = points
            .iter()
            .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32])
            .collect();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for c in flat.chunks(3) {
            for k in 0..3 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
        bin.floats(&flat, 3, "VEC3", json!({"min": lo, "max": hi}))
    }

    /// A `VEC3` float accessor of `normals`.
    pub fn normals(bin: &mut Bin, normals: impl Iterator<Item = DVec3>) -> usize {
        let flat: Vec<f32> = normals
            .flat_map(|n| [n.x as f32, n.y as f32, n.z as f32])
            .collect();
        bin.floats(&flat, 3, "VEC3", json!({}))
    }

    /// A `u32` index accessor of `triangles`.
    pub fn indices(bin: &mut Bin, triangles: &[[u32; 3]]) -> usize {
        let idx: Vec<u8> = triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        bin.accessor(&idx, triangles.len() * 3, 5125, "SCALAR", json!({}))
    }
}
