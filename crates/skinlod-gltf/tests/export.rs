//! Export details on hand-built files: 8 influences, weight component types, u32 indices,
//! embedded images, morph targets and seams.

mod common;

use common::{skinned_quad, write_glb, Bin, Scratch};
use glam::DVec3;
use serde_json::{json, Value};
use skinlod::{Influences, SkinnedMesh};
use skinlod_gltf::{load, save, AttributeKind, WeightFormat};

fn read_json(path: &std::path::Path) -> (Value, Vec<u8>) {
    let b = std::fs::read(path).unwrap();
    let jl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let json: Value = serde_json::from_slice(&b[20..20 + jl]).unwrap();
    let bin = b.get(28 + jl..).map(<[u8]>::to_vec).unwrap_or_default();
    (json, bin)
}

/// The quad with a skin of `n` joints (extra joints under the root), weights stored as
/// `weights_ct` (5126 float, 5121 u8, 5123 u16).
fn quad_with(n: usize, weights_ct: u32) -> (Value, Vec<u8>) {
    let (mut doc, bin) = skinned_quad(None);
    let mut b = Bin {
        data: bin,
        views: doc["bufferViews"].as_array().unwrap().clone(),
        accessors: doc["accessors"].as_array().unwrap().clone(),
    };
    let mut joints = vec![json!(0), json!(1)];
    for k in 2..n {
        doc["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({"name": format!("extra{k}"), "translation": [k as f32, 0.0, 0.0]}));
        let idx = doc["nodes"].as_array().unwrap().len() - 1;
        doc["nodes"][0]["children"]
            .as_array_mut()
            .unwrap()
            .push(json!(idx));
        joints.push(json!(idx));
    }
    let mut ibm = Vec::new();
    for k in 0..n {
        let t = match k {
            0 => [0.0, 0.0, 0.0],
            1 => [0.0, -1.0, 0.0],
            _ => [-(k as f32), 0.0, 0.0],
        };
        ibm.extend([1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        ibm.extend([t[0], t[1], t[2], 1.0]);
    }
    let ibm = b.floats(&ibm, 16, "MAT4", json!({}));
    doc["skins"][0]["joints"] = Value::from(joints);
    doc["skins"][0]["inverseBindMatrices"] = json!(ibm);
    let w = match weights_ct {
        5121 => b.accessor(
            &[255, 0, 0, 0].repeat(4),
            4,
            5121,
            "VEC4",
            json!({"normalized": true}),
        ),
        5123 => {
            let one: Vec<u8> = [65535u16, 0, 0, 0]
                .iter()
                .flat_map(|x| x.to_le_bytes())
                .collect();
            b.accessor(&one.repeat(4), 4, 5123, "VEC4", json!({"normalized": true}))
        }
        _ => 3,
    };
    doc["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"] = json!(w);
    doc["accessors"] = Value::from(b.accessors);
    doc["bufferViews"] = Value::from(b.views);
    doc["buffers"][0]["byteLength"] = json!(b.data.len());
    (doc, b.data)
}

#[test]
fn eight_influences_use_joints_1_in_the_input_weight_type() {
    for (ct, fmt) in [
        (5126, WeightFormat::Float),
        (5121, WeightFormat::U8),
        (5123, WeightFormat::U16),
    ] {
        let dir = Scratch::new("eight");
        let (doc, bin) = quad_with(8, ct);
        let path = dir.path("in.glb");
        write_glb(&path, &doc, &bin);
        let a = load(&path).unwrap();
        let part = &a.parts[0];
        assert_eq!(part.primitives[0].weight_format, Some(fmt));
        assert_eq!(part.mesh.bone_count, 8);
        let mut m = part.mesh.clone();
        // Vertex 0 gets 6 influences, vertex 1 eight, with awkward ratios.
        m.influences[0] = Influences::from_pairs((0..6).map(|b| (b, 1.0 + b as f64)))
            .normalized()
            .unwrap();
        m.influences[1] = Influences::from_pairs((0..8).map(|b| (b, 1.0 / (1.0 + b as f64))))
            .normalized()
            .unwrap();
        let out = dir.path("out.glb");
        save(&a, &[(0, &m)], &out).unwrap();
        let (j, _) = read_json(&out);
        let attrs = &j["meshes"][0]["primitives"][0]["attributes"];
        assert!(
            attrs["JOINTS_1"].is_u64() && attrs["WEIGHTS_1"].is_u64(),
            "{attrs}"
        );
        for set in ["WEIGHTS_0", "WEIGHTS_1"] {
            let acc = &j["accessors"][attrs[set].as_u64().unwrap() as usize];
            assert_eq!(acc["componentType"].as_u64().unwrap(), ct as u64);
            assert_eq!(acc["normalized"].as_bool().unwrap_or(false), ct != 5126);
        }
        let b = load(&out).unwrap();
        let mb = &b.parts[0].mesh;
        let tol = match fmt {
            WeightFormat::U8 => 1.0 / 255.0,
            WeightFormat::U16 => 1.0 / 65535.0,
            WeightFormat::Float => 1e-6,
        };
        for t in 0..m.triangle_count() {
            for c in 0..3 {
                let va = m.triangle_vertices(t)[c] as usize;
                let vb = mb.triangle_vertices(t)[c] as usize;
                assert_eq!(m.positions[va], mb.positions[vb]);
                let (ia, ib) = (&m.influences[va], &mb.influences[vb]);
                assert!(ib.len() <= ia.len());
                for bone in 0..8 {
                    assert!((ia.weight(bone) - ib.weight(bone)).abs() <= tol + 1e-9);
                }
            }
        }
        assert_eq!(mb.max_influences(), 8);

        // Nine influences cannot be written.
        let mut nine = a.clone();
        nine.parts[0].mesh.bone_count = 9;
        let mut m9 = m.clone();
        m9.bone_count = 9;
        m9.influences[2] = Influences::from_pairs((0..9).map(|b| (b, 1.0 / 9.0)));
        let err = save(&nine, &[(0, &m9)], dir.path("nine.glb")).unwrap_err();
        assert!(
            err.to_string().contains("vertex 2 has 9 influences"),
            "{err}"
        );
        assert!(!dir.path("nine.glb").exists());
    }
}

#[test]
fn large_primitives_get_u32_indices() {
    let dir = Scratch::new("u32");
    let (doc, bin) = skinned_quad(None);
    let path = dir.path("in.glb");
    write_glb(&path, &doc, &bin);
    let a = load(&path).unwrap();
    // A 300 x 240 grid: 72,000 vertices, more than u16 indices can address.
    let (w, h) = (300u32, 240u32);
    let mut positions = Vec::new();
    let mut influences = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let p = DVec3::new(x as f64 / w as f64 - 0.5, 2.0 * y as f64 / h as f64, 0.0);
            positions.push(p);
            let t = p.y / 2.0;
            influences.push(
                Influences::from_pairs([(0, 1.0 - t), (1, t)])
                    .normalized()
                    .unwrap(),
            );
        }
    }
    let mut triangles = Vec::new();
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            let i = y * w + x;
            triangles.push([i, i + 1, i + w + 1]);
            triangles.push([i, i + w + 1, i + w]);
        }
    }
    let mut m = SkinnedMesh::from_vertices(positions, influences, 2, triangles);
    m.attributes = skinlod::Attributes {
        dim: 3,
        values: [0.0, 0.0, 1.0].repeat(m.wedge_vertex.len()),
    };
    let out = dir.path("big.glb");
    save(&a, &[(0, &m)], &out).unwrap();
    let (j, _) = read_json(&out);
    let idx = j["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
    assert_eq!(j["accessors"][idx]["componentType"], json!(5125));
    let b = load(&out).unwrap();
    assert_eq!(b.parts[0].mesh.triangle_count(), m.triangle_count());
    assert_eq!(b.parts[0].mesh.vertex_count(), m.vertex_count());
    let mb = &b.parts[0].mesh;
    for t in 0..m.triangle_count() {
        let (va, vb) = (m.triangle_vertices(t), mb.triangle_vertices(t));
        for c in 0..3 {
            let (x, y) = (m.positions[va[c] as usize], mb.positions[vb[c] as usize]);
            assert_eq!(x.as_vec3(), y.as_vec3());
        }
    }
}

/// Two primitives with a UV seam, COLOR_0 as normalised u8 VEC3 on one only, a morph target,
/// an external PNG: everything comes back, and the image is embedded.
#[test]
fn seams_colours_morphs_and_images_round_trip() {
    let dir = Scratch::new("attrs");
    let mut bin = Bin::default();
    // Primitive 0: quad (4 vertices) with UVs; primitive 1: a triangle sharing an edge with
    // the quad's right side (vertices 1 and 2 by position), with colours.
    // Two UV islands: vertices 4 and 5 repeat the positions of 2 and 3 with other UVs;
    // vertex 3 itself is never referenced.
    let pos0: Vec<f32> = vec![
        0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0., 1., 1., 0., 0., 1., 0.,
    ];
    let p0 = bin.floats(
        &pos0,
        3,
        "VEC3",
        json!({"min": [0, 0, 0], "max": [1, 1, 0]}),
    );
    let uv: Vec<f32> = vec![0., 0., 1., 0., 1., 1., 0., 1., 0.5, 0.5, 0.25, 0.5];
    let uv = bin.floats(&uv, 2, "VEC2", json!({}));
    let morph: Vec<f32> = [0.0, 0.0, 0.5].repeat(6);
    let morph = bin.floats(
        &morph,
        3,
        "VEC3",
        json!({"min": [0, 0, 0.5], "max": [0, 0, 0.5]}),
    );
    let i0: Vec<u8> = [0u16, 1, 2, 0, 4, 5]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let i0 = bin.accessor(&i0, 6, 5123, "SCALAR", json!({}));
    let pos1: Vec<f32> = vec![1., 0., 0., 2., 0.5, 0., 1., 1., 0.];
    let p1 = bin.floats(
        &pos1,
        3,
        "VEC3",
        json!({"min": [1, 0, 0], "max": [2, 1, 0]}),
    );
    let col: Vec<u8> = vec![255, 0, 0, 0, 0, 255, 0, 0, 0, 255, 0, 0];
    let col = bin.accessor(&col, 3, 5121, "VEC3", json!({"normalized": true}));
    let png: Vec<u8> = b"\x89PNG\r\n\x1a\n not really a png".to_vec();
    std::fs::write(dir.path("tex.png"), &png).unwrap();
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_texture_transform"],
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "static"}],
        "materials": [
            {"name": "a", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0,
                "extensions": {"KHR_texture_transform": {"scale": [2, 2]}}}},
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 3}},
             "extras": {"keep": "me"}},
            {"name": "b"}
        ],
        "textures": [{"source": 0}],
        "images": [{"uri": "tex.png"}],
        "meshes": [{"name": "two", "weights": [0.5], "primitives": [
            {"attributes": {"POSITION": p0, "TEXCOORD_0": uv}, "indices": i0, "material": 0,
             "targets": [{"POSITION": morph}], "extras": {"prim": 0}},
            {"attributes": {"POSITION": p1, "COLOR_0": col}, "material": 1, "targets": [{}]}
        ]}],
    });
    doc["accessors"] = Value::from(bin.accessors.clone());
    doc["bufferViews"] = Value::from(bin.views.clone());
    doc["buffers"] = json!([{"byteLength": bin.data.len(), "uri": "data.bin"}]);
    std::fs::write(dir.path("data.bin"), &bin.data).unwrap();
    let path = dir.path("scene.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();

    let a = load(&path).unwrap();
    let part = &a.parts[0];
    assert!(part.is_rigid());
    // 4 distinct positions in primitive 0, plus (2, 0.5, 0) in primitive 1: welded to 5.
    assert_eq!(part.mesh.vertex_count(), 5);
    // Wedges: the 5 referenced vertices of primitive 0 (two share a position but not their
    // UVs), and 3 in primitive 1 (a material border: its corners on the quad are wedges of
    // the quad's vertices).
    assert_eq!(part.mesh.wedge_vertex.len(), 8);
    let kinds: Vec<AttributeKind> = part.layout.columns.iter().map(|c| c.kind.clone()).collect();
    assert_eq!(
        kinds,
        vec![
            AttributeKind::TexCoord(0),
            AttributeKind::Color(0),
            AttributeKind::MorphPosition(0)
        ]
    );
    assert_eq!(part.primitives[0].present, vec![true, false, true]);
    assert_eq!(part.primitives[1].present, vec![false, true, false]);
    let c = part.layout.find(&AttributeKind::Color(0)).unwrap();
    let row = part.mesh.attributes.row(part.mesh.triangles[2][0] as usize);
    assert_eq!(&row[c.offset..c.offset + 4], &[1.0, 0.0, 0.0, 1.0]);

    let out = dir.path("out.glb");
    save(&a, &[(0, &part.mesh)], &out).unwrap();
    let (j, bin_out) = read_json(&out);
    assert_eq!(j["images"][0]["mimeType"], json!("image/png"));
    assert!(j["images"][0].get("uri").is_none());
    let v = &j["bufferViews"][j["images"][0]["bufferView"].as_u64().unwrap() as usize];
    let off = v["byteOffset"].as_u64().unwrap() as usize;
    assert_eq!(&bin_out[off..off + png.len()], &png[..]);
    let prims = &j["meshes"][0]["primitives"];
    assert_eq!(prims[0]["material"], json!(0));
    assert_eq!(prims[0]["extras"], json!({"prim": 0}));
    assert_eq!(prims[1]["targets"].as_array().unwrap().len(), 1);
    let col_acc = &j["accessors"][prims[1]["attributes"]["COLOR_0"].as_u64().unwrap() as usize];
    assert_eq!(col_acc["type"], json!("VEC3"));
    let morph_acc = &j["accessors"][prims[0]["targets"][0]["POSITION"].as_u64().unwrap() as usize];
    assert_eq!(morph_acc["min"], json!([0.0, 0.0, 0.5]));
    assert_eq!(j["meshes"][0]["weights"], json!([0.5]));
    assert_eq!(j["materials"][0]["extras"], json!({"keep": "me"}));
    assert_eq!(
        j["materials"][0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
            .as_f64(),
        Some(3.0)
    );
    assert!(
        j["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"]
            ["KHR_texture_transform"]
            .is_object()
    );
    let b = load(&out).unwrap();
    assert_eq!(b.parts[0].mesh, part.mesh);
    assert_eq!(b.parts[0].layout, part.layout);
    // The .glb stands alone: it loads after the sources are gone.
    std::fs::remove_file(dir.path("tex.png")).unwrap();
    std::fs::remove_file(dir.path("data.bin")).unwrap();
    assert!(load(&out).is_ok());
}

/// The quad with a LINES primitive (its outline) in its mesh, and a second mesh of POINTS
/// on a node of its own.
fn quad_with_lines_and_points() -> (Value, Vec<u8>) {
    let (mut doc, bin) = skinned_quad(None);
    let mut b = Bin {
        data: bin,
        views: doc["bufferViews"].as_array().unwrap().clone(),
        accessors: doc["accessors"].as_array().unwrap().clone(),
    };
    let outline: Vec<u8> = [0u16, 1, 1, 2, 2, 3, 3, 0]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let lines = b.accessor(&outline, 8, 5123, "SCALAR", json!({}));
    doc["meshes"][0]["primitives"]
        .as_array_mut()
        .unwrap()
        .push(json!({"attributes": {"POSITION": 0}, "indices": lines, "mode": 1}));
    let cloud = b.floats(
        &[0.0, 3.0, 0.0, 1.0, 3.0, 0.0, 2.0, 3.0, 0.0],
        3,
        "VEC3",
        json!({"min": [0.0, 3.0, 0.0], "max": [2.0, 3.0, 0.0]}),
    );
    doc["meshes"].as_array_mut().unwrap().push(
        json!({"name": "cloud", "primitives": [{"attributes": {"POSITION": cloud}, "mode": 0}]}),
    );
    doc["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "cloud", "mesh": 1}));
    doc["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(3));
    doc["accessors"] = Value::from(b.accessors);
    doc["bufferViews"] = Value::from(b.views);
    doc["buffers"][0]["byteLength"] = json!(b.data.len());
    (doc, b.data)
}

/// The bytes of accessor `a` of a written .glb (tightly packed, as skinlod writes them).
fn accessor_bytes(doc: &Value, bin: &[u8], a: usize) -> Vec<u8> {
    let acc = &doc["accessors"][a];
    let view = &doc["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
        + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let size = match (
        acc["componentType"].as_u64().unwrap(),
        acc["type"].as_str().unwrap(),
    ) {
        (5123, "SCALAR") => 2,
        (5125, "SCALAR") => 4,
        (5126, "VEC3") => 12,
        other => panic!("{other:?}"),
    };
    bin[start..start + size * acc["count"].as_u64().unwrap() as usize].to_vec()
}

/// Points and lines are no surface to simplify, but a file that has them beside its
/// triangles is still made into a LOD: they are written back as they were (mode, indices,
/// positions), with a note; a file of nothing but points or lines has nothing to simplify
/// and says so.
#[test]
fn points_and_lines_are_carried_unchanged() {
    let dir = Scratch::new("carried");
    let input = dir.path("mixed.glb");
    let (doc, bin) = quad_with_lines_and_points();
    write_glb(&input, &doc, &bin);
    let asset = load(&input).unwrap();
    assert_eq!(asset.parts.len(), 2, "a part per mesh");
    assert_eq!(asset.parts[0].mesh.triangle_count(), 2);
    assert_eq!(
        asset.parts[0].primitives.len(),
        1,
        "only the triangles are the part's"
    );
    assert_eq!(asset.parts[1].mesh.triangle_count(), 0);
    for what in [
        "primitive 1: mode 1 (Lines)",
        "primitive 0: mode 0 (Points)",
    ] {
        assert!(
            asset
                .warnings
                .iter()
                .any(|w| w.contains(what) && w.contains("unchanged")),
            "{what}: {:?}",
            asset.warnings
        );
    }
    let out = dir.path("out.glb");
    let job = skinlod_gltf::LodJob::File {
        output: &out,
        ratio: Some(0.5),
        triangles: None,
    };
    skinlod_gltf::make_lods(&asset, job, &Default::default(), &mut ()).unwrap();
    let (written, wbin) = read_json(&out);
    let prims = written["meshes"][0]["primitives"].as_array().unwrap();
    assert_eq!(prims.len(), 2);
    assert_eq!(prims[1]["mode"], json!(1));
    let lines_in = accessor_bytes(
        &doc,
        &bin,
        doc["meshes"][0]["primitives"][1]["indices"]
            .as_u64()
            .unwrap() as usize,
    );
    let lines_out = accessor_bytes(
        &written,
        &wbin,
        prims[1]["indices"].as_u64().unwrap() as usize,
    );
    assert_eq!(lines_in, lines_out, "the outline's indices");
    let pos = |d: &Value, b: &[u8], m: usize, p: usize| {
        accessor_bytes(
            d,
            b,
            d["meshes"][m]["primitives"][p]["attributes"]["POSITION"]
                .as_u64()
                .unwrap() as usize,
        )
    };
    assert_eq!(
        pos(&doc, &bin, 0, 1),
        pos(&written, &wbin, 0, 1),
        "the outline's positions"
    );
    let cloud = &written["meshes"][1]["primitives"][0];
    assert_eq!(cloud["mode"], json!(0));
    assert_eq!(
        pos(&doc, &bin, 1, 0),
        pos(&written, &wbin, 1, 0),
        "the point cloud"
    );
    assert!(load(&out).is_ok(), "the output loads again");

    let only_lines = dir.path("lines.glb");
    let (mut d, b) = skinned_quad(None);
    d["meshes"][0]["primitives"][0]["mode"] = json!(1);
    write_glb(&only_lines, &d, &b);
    let asset = load(&only_lines).unwrap();
    let job = skinlod_gltf::LodJob::File {
        output: &out,
        ratio: Some(0.5),
        triangles: None,
    };
    let e = skinlod_gltf::make_lods(&asset, job, &Default::default(), &mut ()).unwrap_err();
    assert!(e.to_string().contains("no triangles to simplify"), "{e}");
}

/// The built-in column as a .glb, with every triangle of its one primitive written again:
/// as it is (`reversed` false) or with its winding reversed (a double-sided copy).
fn column_with_copies(path: &std::path::Path, reversed: bool) -> usize {
    let model = skinlod::models::column(0.15, 2);
    skinlod_gltf::write_model(path, &model, &Default::default()).unwrap();
    let (mut doc, bin) = read_json(path);
    let acc = doc["meshes"][0]["primitives"][0]["indices"]
        .as_u64()
        .unwrap() as usize;
    let a = doc["accessors"][acc].clone();
    let view = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let count = a["count"].as_u64().unwrap() as usize;
    let wide = a["componentType"].as_u64() == Some(5125);
    let index = |i: usize| -> u32 {
        if wide {
            u32::from_le_bytes(bin[start + 4 * i..start + 4 * i + 4].try_into().unwrap())
        } else {
            u16::from_le_bytes([bin[start + 2 * i], bin[start + 2 * i + 1]]) as u32
        }
    };
    let mut all: Vec<u32> = (0..count).map(index).collect();
    for t in 0..count / 3 {
        let [x, y, z] = [all[3 * t], all[3 * t + 1], all[3 * t + 2]];
        all.extend(if reversed { [x, z, y] } else { [x, y, z] });
    }
    let mut b = Bin {
        data: bin,
        views: doc["bufferViews"].as_array().unwrap().clone(),
        accessors: doc["accessors"].as_array().unwrap().clone(),
    };
    let bytes: Vec<u8> = all.iter().flat_map(|i| i.to_le_bytes()).collect();
    let i = b.accessor(&bytes, all.len(), 5125, "SCALAR", json!({}));
    doc["meshes"][0]["primitives"][0]["indices"] = json!(i);
    doc["accessors"] = Value::from(b.accessors);
    doc["bufferViews"] = Value::from(b.views);
    doc["buffers"][0]["byteLength"] = json!(b.data.len());
    write_glb(path, &doc, &b.data);
    count / 3
}

/// Triangles written twice are dropped with a warning, so the file simplifies as the
/// original does (they used to lock every edge: 768 -> 768); a double-sided copy (each
/// triangle again, reversed) is kept and the warning says why it cannot be simplified and
/// what to do instead.
#[test]
fn repeated_triangles_go_and_double_sided_copies_are_named() {
    let dir = Scratch::new("copies");
    let plain = dir.path("plain.glb");
    skinlod_gltf::write_model(
        &plain,
        &skinlod::models::column(0.15, 2),
        &Default::default(),
    )
    .unwrap();
    let twice = dir.path("twice.glb");
    let n = column_with_copies(&twice, false);
    let original = load(&plain).unwrap();
    let doubled = load(&twice).unwrap();
    assert_eq!(
        doubled.parts[0].mesh.triangles,
        original.parts[0].mesh.triangles
    );
    let note = format!("dropped {n} triangles that repeat another of their primitive");
    assert!(
        doubled.warnings.iter().any(|w| w.contains(&note)),
        "{:?}",
        doubled.warnings
    );
    let lod = |asset: &skinlod_gltf::Asset, out: &std::path::Path| {
        let job = skinlod_gltf::LodJob::File {
            output: out,
            ratio: Some(0.5),
            triangles: None,
        };
        match skinlod_gltf::make_lods(asset, job, &Default::default(), &mut ()).unwrap() {
            skinlod_gltf::LodRecord::File(r) => r.triangles_out,
            _ => unreachable!(),
        }
    };
    let (a, b) = (
        lod(&original, &dir.path("a.glb")),
        lod(&doubled, &dir.path("b.glb")),
    );
    assert_eq!(a, b);
    assert!(b <= n * 55 / 100, "{b} of {n}");

    let sided = dir.path("sided.glb");
    column_with_copies(&sided, true);
    let two_sided = load(&sided).unwrap();
    assert_eq!(two_sided.parts[0].mesh.triangle_count(), 2 * n);
    let note = format!("{n} triangles are back-to-back copies of others");
    assert!(
        two_sided
            .warnings
            .iter()
            .any(|w| w.contains(&note) && w.contains("doubleSided")),
        "{:?}",
        two_sided.warnings
    );
}
