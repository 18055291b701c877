//! Every shared model: import counts against MANIFEST.md, poses, and an export round trip.

mod common;

use common::{models_dir, Scratch};
use serde_json::Value;
use skinlod_gltf::{load, sample_poses, save, Asset, AttributeKind, PoseOptions, WeightFormat};
use std::path::{Path, PathBuf};

#[derive(Debug)]
struct Expect {
    file: PathBuf,
    triangles: usize,
    skinned_triangles: Option<usize>,
    vertices: usize,
    joints: usize,
    weighted_joints: Option<usize>,
    max_influences: usize,
    animations: usize,
    texcoord0: bool,
}

fn first_number(s: &str) -> Option<usize> {
    let digits: String = s
        .chars()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(|c| c.is_ascii_digit() || *c == ',')
        .filter(|c| c.is_ascii_digit())
        .collect();
    digits.parse().ok()
}

fn parse_manifest(dir: &Path) -> Vec<Expect> {
    let text = std::fs::read_to_string(dir.join("MANIFEST.md")).unwrap();
    let mut out = Vec::new();
    for line in text.lines() {
        if !line.starts_with("| `") {
            continue;
        }
        let cols: Vec<&str> = line.split('|').map(str::trim).collect();
        // The models table has 9 data columns; the details table is recognisable by its
        // byte counts in column 2.
        if cols.len() < 11 || cols[4].parse::<usize>().is_err() && !cols[4].contains("skinned") {
            continue;
        }
        let name = cols[1].split('`').nth(1).unwrap();
        let mut file = dir.join(name);
        if name.ends_with('/') {
            file = std::fs::read_dir(&file)
                .unwrap()
                .map(|e| e.unwrap().path())
                .find(|p| p.extension().is_some_and(|e| e == "gltf" || e == "glb"))
                .unwrap();
        }
        let tri_col = cols[4];
        let skinned_triangles = tri_col.split_once('(').and_then(|(_, r)| first_number(r));
        let joints_col = cols[6];
        let (joints, weighted_joints) = match joints_col.split_once('×') {
            Some((_, r)) => (first_number(r).unwrap(), None),
            None => (
                first_number(joints_col).unwrap(),
                joints_col
                    .split_once('(')
                    .and_then(|(_, r)| first_number(r)),
            ),
        };
        out.push(Expect {
            file,
            triangles: first_number(tri_col).unwrap(),
            skinned_triangles,
            vertices: first_number(cols[5]).unwrap(),
            joints,
            weighted_joints,
            max_influences: first_number(cols[7]).unwrap(),
            animations: first_number(cols[8]).unwrap(),
            texcoord0: cols[9].starts_with("yes"),
        });
    }
    out
}

fn check_counts(e: &Expect, a: &Asset) {
    let name = e.file.display();
    let input_tris: usize = a
        .parts
        .iter()
        .flat_map(|p| &p.primitives)
        .map(|p| p.input_triangles)
        .sum();
    assert_eq!(input_tris, e.triangles, "{name}: triangles");
    // Welding may make a few zero-area triangles degenerate; they are dropped, with a warning.
    let kept = a.triangle_count();
    assert!(
        kept <= input_tris && kept + input_tris / 500 + 3 >= input_tris,
        "{name}: kept {kept}"
    );
    if kept < input_tris {
        assert!(
            a.warnings.iter().any(|w| w.contains("degenerate")),
            "{name}"
        );
    }
    if let Some(s) = e.skinned_triangles {
        let skinned: usize = a
            .parts
            .iter()
            .filter(|p| !p.is_rigid())
            .flat_map(|p| &p.primitives)
            .map(|p| p.input_triangles)
            .sum();
        assert_eq!(skinned, s, "{name}: skinned triangles");
    }
    let verts: usize = a.parts.iter().map(|p| p.input_vertices()).sum();
    assert_eq!(verts, e.vertices, "{name}: vertices");
    for s in &a.document().skins {
        assert_eq!(s.joints.len(), e.joints, "{name}: joints");
    }
    if let Some(w) = e.weighted_joints {
        let mut bones: Vec<u32> = a
            .parts
            .iter()
            .filter(|p| !p.is_rigid())
            .flat_map(|p| {
                p.mesh
                    .influences
                    .iter()
                    .flat_map(|i| i.0.iter().map(|x| x.0))
            })
            .collect();
        bones.sort_unstable();
        bones.dedup();
        assert_eq!(bones.len(), w, "{name}: weighted joints");
    }
    let max_inf = a
        .parts
        .iter()
        .filter(|p| !p.is_rigid())
        .map(|p| p.mesh.max_influences())
        .max()
        .unwrap_or(0);
    assert_eq!(max_inf, e.max_influences, "{name}: max influences");
    assert_eq!(
        a.document().animations.len(),
        e.animations,
        "{name}: animations"
    );
    let has_uv = a
        .parts
        .iter()
        .any(|p| p.layout.find(&AttributeKind::TexCoord(0)).is_some());
    assert_eq!(has_uv, e.texcoord0, "{name}: TEXCOORD_0");
    for p in &a.parts {
        p.mesh.validate().unwrap();
        assert_eq!(p.mesh.triangle_group.len(), p.mesh.triangles.len());
        assert!(p.mesh.wedge_vertex.len() <= p.input_vertices());
        assert!(p.mesh.vertex_count() <= p.mesh.wedge_vertex.len());
    }
}

fn check_poses(e: &Expect, a: &Asset) {
    let opts = PoseOptions::default();
    for (i, p) in a.parts.iter().enumerate() {
        let s = sample_poses(a, i, &opts).unwrap();
        assert_eq!(s.poses.fit[0], skinlod::Pose::bind(p.mesh.bone_count));
        assert_eq!(s.fit_labels.len(), s.poses.fit.len());
        assert_eq!(s.heldout_labels.len(), s.poses.heldout.len());
        if !p.is_rigid() {
            assert_eq!(s.poses.fit.len(), opts.fit_count, "{}", e.file.display());
            assert!(!s.poses.heldout.is_empty());
            // Poses are generated when the clips give fewer than 4 distinct poses: a file
            // without animation, or one whose clips only step between a few keyframes (Ely's
            // one clip has 2, MANIFEST.md).
            let few_poses = clip_poses_at_most(a) < 4;
            assert_eq!(
                s.synthetic,
                few_poses,
                "{}: synthetic poses",
                e.file.display()
            );
        }
        let bind_diag = diag(&p.mesh.positions);
        for pose in s.poses.fit.iter().chain(&s.poses.heldout) {
            assert_eq!(pose.skin.len(), p.mesh.bone_count);
            assert!(pose.skin.iter().all(|m| m.is_finite()));
            // Poses are in bind-space units: a posed character has about its bind size.
            let d = diag(&pose.skin_mesh(&p.mesh));
            assert!(
                d > 0.2 * bind_diag && d < 5.0 * bind_diag,
                "{} part {i}: posed size {d} vs bind {bind_diag}",
                e.file.display()
            );
        }
    }
}

/// The distinct poses a file's clips can give, read from the document alone: a STEP sampler
/// holds one value per keyframe, while any interpolating sampler with two keys moves
/// continuously (unbounded). A clip counts its longest sampler's keys, which bounds its poses
/// when its samplers share their key times (as exporters write them, Ely included); it is not
/// a bound for STEP channels keyed at different instants.
fn clip_poses_at_most(a: &Asset) -> usize {
    use gltf::json::animation::Interpolation;
    let doc = a.document();
    let mut total = 0usize;
    for anim in &doc.animations {
        let mut keys = 0usize;
        for sampler in &anim.samplers {
            let count = doc.accessors[sampler.input.value()].count.0 as usize;
            if sampler.interpolation.unwrap() != Interpolation::Step && count > 1 {
                return usize::MAX;
            }
            keys = keys.max(count);
        }
        total += keys;
    }
    total
}

fn diag(p: &[glam::DVec3]) -> f64 {
    let lo = p.iter().fold(glam::DVec3::INFINITY, |a, b| a.min(*b));
    let hi = p.iter().fold(glam::DVec3::NEG_INFINITY, |a, b| a.max(*b));
    (hi - lo).length()
}

/// Reads a .glb's JSON and BIN chunks, checking the container layout.
fn read_glb(path: &Path) -> (Value, Vec<u8>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[0..4], b"glTF");
    let u = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize;
    assert_eq!(u(4), 2);
    assert_eq!(u(8), b.len());
    let jl = u(12);
    assert_eq!(&b[16..20], b"JSON");
    assert_eq!(jl % 4, 0);
    let json: Value = serde_json::from_slice(&b[20..20 + jl]).unwrap();
    let mut bin = Vec::new();
    if 20 + jl < b.len() {
        let bl = u(20 + jl);
        assert_eq!(&b[24 + jl..28 + jl], b"BIN\0");
        assert_eq!(bl % 4, 0);
        bin = b[28 + jl..28 + jl + bl].to_vec();
    }
    (json, bin)
}

fn comp_size(ct: u64) -> usize {
    match ct {
        5120 | 5121 => 1,
        5122 | 5123 => 2,
        _ => 4,
    }
}

fn ncomp(ty: &str) -> usize {
    match ty {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        _ => 16,
    }
}

/// Reads accessor `i` (no sparse, tightly packed or strided) as f64 without normalisation.
fn raw_accessor(doc: &Value, bin: &[u8], i: usize) -> (usize, Vec<f64>) {
    let a = &doc["accessors"][i];
    let v = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let ct = a["componentType"].as_u64().unwrap();
    let n = ncomp(a["type"].as_str().unwrap());
    let cs = comp_size(ct);
    let count = a["count"].as_u64().unwrap() as usize;
    let start = v["byteOffset"].as_u64().unwrap_or(0) as usize
        + a["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = v["byteStride"]
        .as_u64()
        .map(|s| s as usize)
        .unwrap_or(n * cs);
    let mut out = Vec::with_capacity(count * n);
    for e in 0..count {
        for c in 0..n {
            let at = start + e * stride + c * cs;
            let x = &bin[at..at + cs];
            out.push(match ct {
                5121 => x[0] as f64,
                5123 => u16::from_le_bytes([x[0], x[1]]) as f64,
                5125 => u32::from_le_bytes(x.try_into().unwrap()) as f64,
                5126 => f32::from_le_bytes(x.try_into().unwrap()) as f64,
                _ => panic!("unexpected component type {ct}"),
            });
        }
    }
    (n, out)
}

/// Structural checks on an exported .glb.
fn check_export(out: &Path, input: &Asset, output: &Asset) {
    let (doc, bin) = read_glb(out);
    let buffers = doc["buffers"].as_array().unwrap();
    assert_eq!(buffers.len(), 1);
    assert!(buffers[0].get("uri").is_none());
    assert!(buffers[0]["byteLength"].as_u64().unwrap() as usize <= bin.len());
    for v in doc["bufferViews"].as_array().unwrap() {
        let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
        assert!(off + v["byteLength"].as_u64().unwrap() as usize <= bin.len());
        if let Some(s) = v["byteStride"].as_u64() {
            assert_eq!(s % 4, 0);
        }
    }
    for a in doc["accessors"].as_array().unwrap() {
        let v = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let cs = comp_size(a["componentType"].as_u64().unwrap());
        let off = v["byteOffset"].as_u64().unwrap_or(0) + a["byteOffset"].as_u64().unwrap_or(0);
        assert_eq!(off as usize % cs, 0, "misaligned accessor {a}");
        let n = ncomp(a["type"].as_str().unwrap());
        let stride = v["byteStride"]
            .as_u64()
            .map(|s| s as usize)
            .unwrap_or(n * cs);
        let count = a["count"].as_u64().unwrap() as usize;
        let end = a["byteOffset"].as_u64().unwrap_or(0) as usize + stride * (count - 1) + n * cs;
        assert!(end <= v["byteLength"].as_u64().unwrap() as usize);
    }
    for img in doc["images"].as_array().into_iter().flatten() {
        match img.get("uri").and_then(Value::as_str) {
            Some(u) => assert!(u.starts_with("data:"), "external image left: {u}"),
            None => assert!(img["bufferView"].is_u64() && img["mimeType"].is_string()),
        }
    }
    let root = input.document();
    let count = |k: &str| doc[k].as_array().map(Vec::len).unwrap_or(0);
    assert_eq!(count("nodes"), root.nodes.len());
    assert_eq!(count("skins"), root.skins.len());
    assert_eq!(count("animations"), root.animations.len());
    assert_eq!(count("materials"), root.materials.len());
    assert_eq!(count("textures"), root.textures.len());
    assert_eq!(count("images"), root.images.len());
    // Compared through the typed model, since f32 values print differently as f64.
    let orig = serde_json::to_value(root).unwrap();
    let copy = serde_json::to_value(output.document()).unwrap();
    for key in [
        "nodes",
        "materials",
        "textures",
        "samplers",
        "extensionsUsed",
        "extensionsRequired",
        "scenes",
        "asset",
        "extensions",
        "extras",
    ] {
        assert_eq!(copy.get(key), orig.get(key), "{key} changed");
    }
    for (k, (a, b)) in root.skins.iter().zip(&output.document().skins).enumerate() {
        assert_eq!(a.joints.len(), b.joints.len(), "skin {k}");
        assert_eq!(a.skeleton.map(|x| x.value()), b.skeleton.map(|x| x.value()));
    }
    for (a, b) in root.animations.iter().zip(&output.document().animations) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.channels.len(), b.channels.len());
    }
    for (m, (a, b)) in root
        .meshes
        .iter()
        .zip(&output.document().meshes)
        .enumerate()
    {
        assert_eq!(a.name, b.name);
        assert_eq!(a.weights, b.weights);
        for (pa, pb) in a.primitives.iter().zip(&b.primitives) {
            assert_eq!(
                pa.material.map(|x| x.value()),
                pb.material.map(|x| x.value()),
                "mesh {m}"
            );
            assert_eq!(
                pa.targets.as_ref().map(Vec::len),
                pb.targets.as_ref().map(Vec::len)
            );
        }
    }
    for (m, mesh) in doc["meshes"].as_array().unwrap().iter().enumerate() {
        let part = &input.parts[m];
        for (p, prim) in mesh["primitives"].as_array().unwrap().iter().enumerate() {
            let attrs = &prim["attributes"];
            let pos = attrs["POSITION"].as_u64().unwrap() as usize;
            let (_, pv) = raw_accessor(&doc, &bin, pos);
            let acc = &doc["accessors"][pos];
            for c in 0..3 {
                let lo = pv
                    .iter()
                    .skip(c)
                    .step_by(3)
                    .fold(f64::INFINITY, |a, &b| a.min(b));
                let hi = pv
                    .iter()
                    .skip(c)
                    .step_by(3)
                    .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
                // glTF bounds are f32; serde_json's default f64 parsing may be 1 ulp off.
                assert_eq!(acc["min"][c].as_f64().unwrap() as f32, lo as f32);
                assert_eq!(acc["max"][c].as_f64().unwrap() as f32, hi as f32);
            }
            let nverts = pv.len() / 3;
            let (_, idx) = raw_accessor(&doc, &bin, prim["indices"].as_u64().unwrap() as usize);
            assert!(idx.iter().all(|&i| (i as usize) < nverts));
            assert_eq!(prim.get("mode").and_then(Value::as_u64).unwrap_or(4), 4);
            if part.is_rigid() {
                assert!(attrs.get("WEIGHTS_0").is_none());
                continue;
            }
            let fmt = part.primitives[p].weight_format.unwrap();
            let mut sums = vec![0.0; nverts];
            let mut last = vec![f64::INFINITY; nverts];
            for set in 0..2 {
                let Some(w) = attrs.get(format!("WEIGHTS_{set}")) else {
                    continue;
                };
                let j = attrs[format!("JOINTS_{set}")].as_u64().unwrap() as usize;
                let (_, wv) = raw_accessor(&doc, &bin, w.as_u64().unwrap() as usize);
                let (_, jv) = raw_accessor(&doc, &bin, j);
                for v in 0..nverts {
                    for c in 0..4 {
                        let x = wv[v * 4 + c];
                        assert!(x <= last[v], "weights not sorted");
                        last[v] = x;
                        sums[v] += x;
                        if x > 0.0 {
                            assert!((jv[v * 4 + c] as usize) < part.mesh.bone_count);
                        } else {
                            assert_eq!(jv[v * 4 + c], 0.0);
                        }
                    }
                }
            }
            for s in sums {
                match fmt.quantum() {
                    Some(q) => assert_eq!(s, q as f64),
                    None => assert!((s - 1.0).abs() < 1e-5),
                }
            }
        }
    }
}

fn check_round_trip(a: &Asset, b: &Asset) {
    assert_eq!(a.parts.len(), b.parts.len());
    for (pa, pb) in a.parts.iter().zip(&b.parts) {
        assert_eq!(pa.kind, pb.kind);
        assert_eq!(pa.layout, pb.layout, "{}", pa.name);
        let (ma, mb) = (&pa.mesh, &pb.mesh);
        assert_eq!(ma.triangle_count(), mb.triangle_count(), "{}", pa.name);
        assert_eq!(ma.triangle_group, mb.triangle_group);
        assert_eq!(ma.vertex_count(), mb.vertex_count(), "{}", pa.name);
        let tol = match pa.primitives.first().and_then(|p| p.weight_format) {
            Some(WeightFormat::U8) => 1.0 / 255.0,
            Some(WeightFormat::U16) => 1.0 / 65535.0,
            _ => 1e-6,
        };
        for t in 0..ma.triangle_count() {
            for c in 0..3 {
                let (wa, wb) = (ma.triangles[t][c] as usize, mb.triangles[t][c] as usize);
                let (va, vb) = (ma.wedge_vertex[wa] as usize, mb.wedge_vertex[wb] as usize);
                assert_eq!(ma.positions[va], mb.positions[vb]);
                let (ia, ib) = (&ma.influences[va], &mb.influences[vb]);
                for bone in ia.0.iter().chain(&ib.0).map(|p| p.0) {
                    let d = (ia.weight(bone) - ib.weight(bone)).abs();
                    assert!(d <= tol + 1e-9, "{}: weight differs by {d}", pa.name);
                }
                let (ra, rb) = (ma.attributes.row(wa), mb.attributes.row(wb));
                for col in &pa.layout.columns {
                    let r = col.offset..col.offset + col.width;
                    let (x, y) = (&ra[r.clone()], &rb[r]);
                    match col.kind {
                        AttributeKind::Normal => {
                            let n = glam::Vec3::from_slice(x).normalize_or_zero();
                            let m = glam::Vec3::from_slice(y);
                            assert!(n == glam::Vec3::ZERO || (n - m).length() < 1e-5);
                        }
                        AttributeKind::Tangent => {
                            assert_eq!(x[3].signum(), y[3]);
                        }
                        AttributeKind::Color(_) => {
                            for (p, q) in x.iter().zip(y) {
                                assert!((p.clamp(0.0, 1.0) - q).abs() < 1e-6);
                            }
                        }
                        _ => assert_eq!(x, y, "{:?}", col.kind),
                    }
                }
            }
        }
    }
}

#[test]
fn shared_models_import_sample_and_round_trip() {
    let Some(dir) = models_dir() else { return };
    let expects = parse_manifest(&dir);
    assert!(expects.len() >= 9, "manifest rows: {}", expects.len());
    let scratch = Scratch::new("models");
    for e in &expects {
        let t0 = std::time::Instant::now();
        let a = load(&e.file).unwrap_or_else(|err| panic!("{err}"));
        check_counts(e, &a);
        check_poses(e, &a);
        let out = scratch.path(&format!(
            "{}.glb",
            e.file.file_stem().unwrap().to_string_lossy()
        ));
        let reps: Vec<(usize, &skinlod::SkinnedMesh)> = a
            .parts
            .iter()
            .enumerate()
            .map(|(i, p)| (i, &p.mesh))
            .collect();
        let report = save(&a, &reps, &out).unwrap_or_else(|err| panic!("{err}"));
        let b = load(&out).unwrap_or_else(|err| panic!("{err}"));
        check_export(&out, &a, &b);
        // Deterministic bytes.
        let again = scratch.path("again.glb");
        save(&a, &reps, &again).unwrap();
        assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&out).unwrap());
        check_round_trip(&a, &b);
        // Unused data is dropped: the copy is not much bigger than the input.
        let in_bytes: u64 = if e.file.extension().is_some_and(|x| x == "gltf") {
            std::fs::read_dir(e.file.parent().unwrap())
                .unwrap()
                .map(|f| f.unwrap().metadata().unwrap().len())
                .sum()
        } else {
            std::fs::metadata(&e.file).unwrap().len()
        };
        assert!(
            (report.bytes as u64) < in_bytes * 3 / 2 + 4096,
            "{}: {} bytes out vs {in_bytes} in",
            e.file.display(),
            report.bytes
        );
        // Saving without replacements keeps the geometry too.
        let same = scratch.path("same.glb");
        save(&a, &[], &same).unwrap();
        let c = load(&same).unwrap();
        for (pa, pc) in a.parts.iter().zip(&c.parts) {
            assert_eq!(pa.mesh, pc.mesh);
        }
        println!(
            "{}: {} parts, {} triangles, round trip ok in {:.2}s",
            e.file.display(),
            a.parts.len(),
            a.triangle_count(),
            t0.elapsed().as_secs_f64()
        );
    }
    // Only the outputs are left: no temporary files.
    assert!(scratch
        .files()
        .iter()
        .all(|f| f.ends_with(".glb") && !f.starts_with('.')));
}

/// Simplified meshes survive export: reloading the .glb gives the simplifier's triangles,
/// positions (to f32) and weights (to the file's quantum).
#[test]
fn simplified_models_export_and_reload() {
    let Some(dir) = models_dir() else { return };
    let scratch = Scratch::new("simplified");
    for name in [
        "SimpleSkin/SimpleSkin.gltf",
        "Fox.glb",
        "RobotExpressive.glb",
        "KayKitMannequin/manny_med_mod.gltf",
        "CesiumMan.glb",
    ] {
        let a = load(dir.join(name)).unwrap();
        let mut outs = Vec::new();
        for (i, p) in a.parts.iter().enumerate() {
            let poses = sample_poses(&a, i, &PoseOptions::default()).unwrap();
            let options = skinlod::SimplifyOptions {
                method: if p.is_rigid() {
                    skinlod::Method::Static
                } else {
                    skinlod::Method::Articulated
                },
                ..Default::default()
            };
            let fit: &[skinlod::Pose] = if p.is_rigid() { &[] } else { &poses.poses.fit };
            let s = skinlod::simplify(&p.mesh, fit, skinlod::Target::Ratio(0.5), &options)
                .unwrap_or_else(|e| panic!("{name} part {i}: {e}"));
            // What export relies on: same bones, attribute layout and groups.
            assert_eq!(s.bone_count, p.mesh.bone_count);
            assert_eq!(s.attributes.dim, p.layout.dim);
            assert!(s
                .triangle_group
                .iter()
                .all(|&g| (g as usize) < p.primitives.len()));
            assert!(s.max_influences() <= 4);
            outs.push(s);
        }
        let out = scratch.path("lod.glb");
        let reps: Vec<(usize, &skinlod::SkinnedMesh)> = outs.iter().enumerate().collect();
        save(&a, &reps, &out).unwrap();
        let b = load(&out).unwrap_or_else(|e| panic!("{e}"));
        check_export(&out, &a, &b);
        for ((pa, s), pb) in a.parts.iter().zip(&outs).zip(&b.parts) {
            let m = &pb.mesh;
            assert_eq!(m.triangle_count(), s.triangle_count(), "{name} {}", pa.name);
            let tol = match pa.primitives[0].weight_format {
                Some(WeightFormat::U8) => 1.0 / 255.0,
                Some(WeightFormat::U16) => 1.0 / 65535.0,
                _ => 1e-6,
            };
            // Export writes primitives in group order, so compare per group in order.
            let mut order: Vec<usize> = (0..s.triangle_count()).collect();
            order.sort_by_key(|&t| s.triangle_group[t]);
            for (tb, &ts) in order.iter().enumerate() {
                let vs = s.triangle_vertices(ts);
                let vb = m.triangle_vertices(tb);
                for c in 0..3 {
                    let (ps, pb) = (s.positions[vs[c] as usize], m.positions[vb[c] as usize]);
                    assert!((ps - pb).abs().max_element() <= 1e-6 * (1.0 + ps.abs().max_element()));
                    let (is, ib) = (&s.influences[vs[c] as usize], &m.influences[vb[c] as usize]);
                    for bone in is.0.iter().chain(&ib.0).map(|p| p.0) {
                        assert!((is.weight(bone) - ib.weight(bone)).abs() <= tol + 1e-6);
                    }
                }
            }
        }
        println!(
            "{name}: simplified export reloads ({} -> {} triangles)",
            a.triangle_count(),
            b.triangle_count()
        );
    }
}
