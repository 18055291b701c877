//! Writing the document back as a .glb with replaced meshes.

use crate::container::{
    check_not_input, document_json, float_bounds, guess_mime, BinBuilder, GlbOutput, Stream,
};
use crate::doc::{Doc, ImageSource};
use crate::error::{ErrorKind, GltfError, KResult};
use crate::import::{
    Asset, AttributeColumn, AttributeKind, Part, PartKind, PrimitiveInfo, WeightFormat,
};
use crate::normals::Crease;
use crate::quantize::{float_weights, quantize_weights};
use gltf::json;
use json::accessor::{ComponentType, Type};
use json::buffer::Target;
use json::mesh::{Mode, MorphTarget, Semantic};
use json::validation::{Checked, USize64};
use json::Index;
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};
use serde_json::Value;
use skinlod::SkinnedMesh;
use std::collections::BTreeMap;
use std::path::Path;

/// Most influences per vertex a .glb can carry here (JOINTS_0/1 and WEIGHTS_0/1).
pub const MAX_EXPORT_INFLUENCES: usize = 8;

/// What [`save`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SaveReport {
    /// Remarks (dropped empty primitives, data kept for unknown extensions, ...).
    pub warnings: Vec<String>,
    /// Size of the written file.
    pub bytes: usize,
    /// Triangles written for the replaced parts.
    pub replaced_triangles: usize,
}

/// Extensions known not to hold accessor, buffer view or buffer indices, so unreferenced
/// data can be dropped and the rest renumbered safely while they are present. Any other
/// extension makes export keep every old accessor and buffer view in place.
fn extension_is_index_free(name: &str) -> bool {
    name.starts_with("KHR_materials_")
        || [
            "KHR_texture_transform",
            "KHR_texture_basisu",
            "KHR_lights_punctual",
            "KHR_animation_pointer",
            "KHR_xmp_json_ld",
            "KHR_xmp",
            "KHR_mesh_quantization",
            "EXT_texture_webp",
            "EXT_texture_avif",
            "MSFT_texture_dds",
            "MSFT_lod",
            "EXT_lights_image_based",
            "EXT_mesh_gpu_instancing",
            "KHR_draco_mesh_compression",
            "EXT_meshopt_compression",
            "KHR_meshopt_compression",
        ]
        .contains(&name)
}

/// Accessors of a rebuilt primitive, as indices into the list of new [`Stream`]s.
struct Built {
    attributes: Vec<(Semantic, usize)>,
    indices: usize,
    targets: Vec<[Option<usize>; 3]>,
    triangles: usize,
}

/// A rebuilt primitive and the place in the document it replaces.
struct NewPrimitive {
    mesh: usize,
    primitive: usize,
    attributes: Vec<(Semantic, usize)>,
    indices: usize,
    targets: Vec<[Option<usize>; 3]>,
}

/// The new streams of every rebuilt primitive, and the primitives left without triangles.
#[derive(Default)]
struct Rebuilt {
    streams: Vec<Stream>,
    news: Vec<NewPrimitive>,
    removed: Vec<(usize, usize)>,
}

/// Output vertices of one triangle group: the wedge each comes from, the triangles over
/// them, and with rebuilt normals the normal of each.
struct Corners {
    wedges: Vec<usize>,
    tris: Vec<u32>,
    rebuilt: Vec<glam::Vec3>,
}

/// The triangles of group `g` over output vertices numbered in first-use order.
fn group_corners(m: &SkinnedMesh, g: usize, info: &PrimitiveInfo) -> Corners {
    let group: Vec<usize> = (0..m.triangle_count())
        .filter(|&t| m.triangle_group[t] as usize == g)
        .collect();
    let mut wedges: Vec<usize> = Vec::new();
    let mut tris: Vec<u32> = Vec::new();
    // Rebuilt normals (one per corner) split a wedge wherever the crease rule puts a hard
    // edge; `rebuilt[i]` is the normal of output vertex `i`.
    let mut rebuilt: Vec<glam::Vec3> = Vec::new();
    if let Some(angle) = info.rebuilt_normals {
        let corners: Vec<[u32; 3]> = group.iter().map(|&t| m.triangle_vertices(t)).collect();
        let normals = Crease::new(&m.positions, &corners).normals(angle);
        let mut local: HashMap<(u32, [u32; 3]), u32> = HashMap::default();
        for (i, &t) in group.iter().enumerate() {
            for (k, &w) in m.triangles[t].iter().enumerate() {
                let n = normals[3 * i + k].as_vec3();
                let key = (w, n.to_array().map(f32::to_bits));
                let next = wedges.len() as u32;
                let id = *local.entry(key).or_insert(next);
                if id == next {
                    wedges.push(w as usize);
                    rebuilt.push(n);
                }
                tris.push(id);
            }
        }
    } else {
        let mut local = vec![u32::MAX; m.wedge_vertex.len()];
        for &t in &group {
            for &w in &m.triangles[t] {
                let w = w as usize;
                if local[w] == u32::MAX {
                    local[w] = wedges.len() as u32;
                    wedges.push(w);
                }
                tris.push(local[w]);
            }
        }
    }
    Corners {
        wedges,
        tris,
        rebuilt,
    }
}

/// Appends a stream; returns its index among the new streams.
pub(crate) fn push_stream(streams: &mut Vec<Stream>, s: Stream) -> usize {
    streams.push(s);
    streams.len() - 1
}

/// A new vertex attribute stream (f32, on an array buffer view).
fn vertex_floats(values: Vec<f32>, comps: usize, with_bounds: bool) -> Stream {
    let s = Stream::floats(&values, comps, Some(Target::ArrayBuffer));
    if with_bounds {
        let (lo, hi) = float_bounds(&values, comps);
        s.bounds(lo, hi)
    } else {
        s
    }
}

/// Builds the vertex data of primitive `info` (group `g`) from a replacement mesh. Returns
/// `None` when the group has no triangles left.
fn build_primitive(
    part: &Part,
    m: &SkinnedMesh,
    g: usize,
    info: &PrimitiveInfo,
    streams: &mut Vec<Stream>,
    warn: &mut Vec<String>,
) -> Option<Built> {
    let corners = group_corners(m, g, info);
    if corners.tris.is_empty() {
        return None;
    }
    let mut attributes = Vec::new();
    let pos: Vec<f32> = corners
        .wedges
        .iter()
        .flat_map(|&w| {
            let p = m.positions[m.wedge_vertex[w] as usize];
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .collect();
    attributes.push((
        Semantic::Positions,
        push_stream(streams, vertex_floats(pos, 3, true)),
    ));
    let (targets, zero_normals) =
        attribute_streams(part, m, info, &corners, streams, &mut attributes);
    if zero_normals > 0 {
        warn.push(format!(
            "mesh {} '{}', primitive {}: {zero_normals} zero-length normals written as +Z",
            part.mesh_index, part.name, info.primitive
        ));
    }
    if let (PartKind::Skinned { .. }, Some(fmt)) = (&part.kind, info.weight_format) {
        let joints_u16 = info.joints_u16 || m.bone_count > 256;
        skin_streams(
            m,
            fmt,
            joints_u16,
            &corners.wedges,
            streams,
            &mut attributes,
        );
    }
    let indices = push_stream(streams, index_stream(&corners.tris, corners.wedges.len()));
    Some(Built {
        attributes,
        indices,
        targets,
        triangles: corners.tris.len() / 3,
    })
}

/// The streams of the part's attribute columns present in the primitive, in column order:
/// vertex attributes go to `attributes`, morph deltas to the returned targets (position,
/// normal, tangent accessor of each). Also returns the number of zero-length normals.
fn attribute_streams(
    part: &Part,
    m: &SkinnedMesh,
    info: &PrimitiveInfo,
    corners: &Corners,
    streams: &mut Vec<Stream>,
    attributes: &mut Vec<(Semantic, usize)>,
) -> (Vec<[Option<usize>; 3]>, usize) {
    let mut targets: Vec<[Option<usize>; 3]> = Vec::new();
    let mut zero_normals = 0usize;
    for (c, col) in part.layout.columns.iter().enumerate() {
        if !info.present[c] {
            continue;
        }
        let (vals, comps) = column_values(m, col, info.components[c], corners, &mut zero_normals);
        let is_morph_pos = matches!(col.kind, AttributeKind::MorphPosition(_));
        let acc = push_stream(streams, vertex_floats(vals, comps, is_morph_pos));
        let mut target_slot = |t: usize, k: usize| {
            if targets.len() <= t {
                targets.resize(t + 1, [None; 3]);
            }
            targets[t][k] = Some(acc);
        };
        match &col.kind {
            AttributeKind::Normal => attributes.push((Semantic::Normals, acc)),
            AttributeKind::Tangent => attributes.push((Semantic::Tangents, acc)),
            AttributeKind::TexCoord(i) => attributes.push((Semantic::TexCoords(*i), acc)),
            AttributeKind::Color(i) => attributes.push((Semantic::Colors(*i), acc)),
            AttributeKind::Custom(s) => attributes.push((Semantic::Extras(s.clone()), acc)),
            AttributeKind::MorphPosition(t) => target_slot(*t, 0),
            AttributeKind::MorphNormal(t) => target_slot(*t, 1),
            AttributeKind::MorphTangent(t) => target_slot(*t, 2),
        }
    }
    (targets, zero_normals)
}

/// One attribute column unpacked for every output vertex, and its component count:
/// normals renormalised (+Z when zero, counted in `zero_normals`), tangent xyz renormalised
/// (+X when zero) with w = ±1, colours clamped to [0, 1] with the input's 3 or 4 components,
/// everything else as stored.
fn column_values(
    m: &SkinnedMesh,
    col: &AttributeColumn,
    components: usize,
    corners: &Corners,
    zero_normals: &mut usize,
) -> (Vec<f32>, usize) {
    let wedges = &corners.wedges;
    let row = |w: usize| &m.attributes.row(w)[col.offset..col.offset + col.width];
    let mut vals: Vec<f32> = Vec::with_capacity(wedges.len() * col.width);
    let comps;
    match &col.kind {
        AttributeKind::Normal => {
            comps = 3;
            for (i, &w) in wedges.iter().enumerate() {
                let r = row(w);
                let v = match corners.rebuilt.get(i) {
                    Some(&n) => n,
                    None => glam::Vec3::new(r[0], r[1], r[2]),
                };
                let u = v.normalize_or_zero();
                if u == glam::Vec3::ZERO {
                    *zero_normals += 1;
                }
                let u = if u == glam::Vec3::ZERO {
                    glam::Vec3::Z
                } else {
                    u
                };
                vals.extend([u.x, u.y, u.z]);
            }
        }
        AttributeKind::Tangent => {
            comps = 4;
            for &w in wedges {
                let r = row(w);
                let u = glam::Vec3::new(r[0], r[1], r[2]).normalize_or_zero();
                let u = if u == glam::Vec3::ZERO {
                    glam::Vec3::X
                } else {
                    u
                };
                vals.extend([u.x, u.y, u.z, if r[3] < 0.0 { -1.0 } else { 1.0 }]);
            }
        }
        AttributeKind::Color(_) => {
            comps = components.clamp(3, 4);
            for &w in wedges {
                vals.extend(row(w)[..comps].iter().map(|x| x.clamp(0.0, 1.0)));
            }
        }
        _ => {
            comps = col.width;
            for &w in wedges {
                vals.extend_from_slice(row(w));
            }
        }
    }
    (vals, comps)
}

/// `JOINTS_n`/`WEIGHTS_n` of the output vertices (`wedges`): one set, or two when some vertex
/// has more than 4 influences; joints u16 or u8; weights sorted by weight, stored as `fmt`,
/// quantised so that normalised ones sum exactly to 255 / 65535.
pub(crate) fn skin_streams(
    m: &SkinnedMesh,
    fmt: WeightFormat,
    joints_u16: bool,
    wedges: &[usize],
    streams: &mut Vec<Stream>,
    attributes: &mut Vec<(Semantic, usize)>,
) {
    let n = wedges.len();
    let max_inf = wedges
        .iter()
        .map(|&w| m.influences[m.wedge_vertex[w] as usize].len())
        .max()
        .unwrap_or(0);
    let sets = if max_inf > 4 { 2 } else { 1 };
    let (joints, mut wbytes) = skin_slots(m, wedges, fmt, sets);
    for s in 0..sets {
        let jb: Vec<u8> = if joints_u16 {
            joints[s]
                .iter()
                .flat_map(|&j| (j as u16).to_le_bytes())
                .collect()
        } else {
            joints[s].iter().map(|&j| j as u8).collect()
        };
        let jct = if joints_u16 {
            ComponentType::U16
        } else {
            ComponentType::U8
        };
        let ja = Stream::new(jb, n, jct, Type::Vec4, Some(Target::ArrayBuffer));
        let ja = push_stream(streams, ja);
        let wct = match fmt {
            WeightFormat::Float => ComponentType::F32,
            WeightFormat::U8 => ComponentType::U8,
            WeightFormat::U16 => ComponentType::U16,
        };
        let mut wa = Stream::new(
            std::mem::take(&mut wbytes[s]),
            n,
            wct,
            Type::Vec4,
            Some(Target::ArrayBuffer),
        );
        wa.normalized = fmt != WeightFormat::Float;
        let wa = push_stream(streams, wa);
        attributes.push((Semantic::Joints(s as u32), ja));
        attributes.push((Semantic::Weights(s as u32), wa));
    }
}

/// Per set of 4 slots, the joint indices and the weight bytes of every output vertex.
fn skin_slots(
    m: &SkinnedMesh,
    wedges: &[usize],
    fmt: WeightFormat,
    sets: usize,
) -> (Vec<Vec<u32>>, Vec<Vec<u8>>) {
    let n = wedges.len();
    let slots = 4 * sets;
    let mut joints: Vec<Vec<u32>> = vec![Vec::with_capacity(n * 4); sets];
    let mut wbytes: Vec<Vec<u8>> = vec![Vec::with_capacity(n * 16); sets];
    for &w in wedges {
        let inf = &m.influences[m.wedge_vertex[w] as usize].0;
        match fmt.quantum() {
            Some(q) => {
                for (s, (j, u)) in quantize_weights(inf, q, slots).into_iter().enumerate() {
                    joints[s / 4].push(j);
                    if q == 255 {
                        wbytes[s / 4].push(u as u8);
                    } else {
                        wbytes[s / 4].extend((u as u16).to_le_bytes());
                    }
                }
            }
            None => {
                for (s, (j, x)) in float_weights(inf, slots).into_iter().enumerate() {
                    joints[s / 4].push(j);
                    wbytes[s / 4].extend(x.to_le_bytes());
                }
            }
        }
    }
    (joints, wbytes)
}

/// The index stream of `tris` over `vertices` output vertices: u16 when every index fits
/// below 65535 (the primitive-restart value, which glTF forbids as an index), else u32.
pub(crate) fn index_stream(tris: &[u32], vertices: usize) -> Stream {
    let (ct, bytes) = if vertices <= 65535 {
        (
            ComponentType::U16,
            tris.iter()
                .flat_map(|&i| (i as u16).to_le_bytes())
                .collect(),
        )
    } else {
        (
            ComponentType::U32,
            tris.iter().flat_map(|&i| i.to_le_bytes()).collect(),
        )
    };
    Stream::new(
        bytes,
        tris.len(),
        ct,
        Type::Scalar,
        Some(Target::ElementArrayBuffer),
    )
}

/// The first vertex with more influences than [`MAX_EXPORT_INFLUENCES`], and how many.
pub(crate) fn over_influence_limit(m: &SkinnedMesh) -> Option<(usize, usize)> {
    m.influences
        .iter()
        .enumerate()
        .find(|(_, i)| i.len() > MAX_EXPORT_INFLUENCES)
        .map(|(v, i)| (v, i.len()))
}

fn check_replacement(part: &Part, m: &SkinnedMesh, idx: usize) -> KResult<()> {
    let ctx = format!(
        "replacement for part {idx} (mesh {} '{}')",
        part.mesh_index, part.name
    );
    m.validate()
        .map_err(|e| ErrorKind::BadReplacement(format!("{ctx}: {e}")))?;
    if m.bone_count != part.mesh.bone_count {
        return Err(ErrorKind::BadReplacement(format!(
            "{ctx}: has {} bones, the part has {}",
            m.bone_count, part.mesh.bone_count
        )));
    }
    // Parts are plain data that callers may have edited; make sure the layout still agrees
    // with itself before indexing with it.
    let layout_ok = part
        .layout
        .columns
        .iter()
        .all(|c| c.offset + c.width <= part.layout.dim)
        && part.primitives.iter().all(|p| {
            p.present.len() == part.layout.columns.len()
                && p.components.len() == part.layout.columns.len()
        });
    if !layout_ok {
        return Err(ErrorKind::BadReplacement(format!(
            "{ctx}: the part's attribute layout is inconsistent with its primitives"
        )));
    }
    if m.attributes.dim != part.layout.dim {
        return Err(ErrorKind::BadReplacement(format!(
            "{ctx}: attribute rows have {} values, the part's layout has {}",
            m.attributes.dim, part.layout.dim
        )));
    }
    if let Some((t, g)) = m
        .triangle_group
        .iter()
        .enumerate()
        .find(|(_, &g)| g as usize >= part.primitives.len())
    {
        return Err(ErrorKind::BadReplacement(format!(
            "{ctx}: triangle {t} is in group {g}, but the mesh has {} primitives",
            part.primitives.len()
        )));
    }
    if !part.is_rigid() {
        if let Some((v, count)) = over_influence_limit(m) {
            return Err(ErrorKind::Output(format!(
                "{ctx}: vertex {v} has {count} influences; glTF export supports at most {MAX_EXPORT_INFLUENCES} (JOINTS_0/JOINTS_1), simplify with max_influences <= 8"
            )));
        }
    }
    Ok(())
}

/// Accessor indices referenced from the JSON of an extension (`EXT_mesh_gpu_instancing`
/// attributes), remapped in place by `f`.
fn remap_instancing(node: &mut json::Node, f: &mut dyn FnMut(usize) -> Option<usize>) {
    let Some(ext) = node.extensions.as_mut() else {
        return;
    };
    let Some(Value::Object(inst)) = ext.others.get_mut("EXT_mesh_gpu_instancing") else {
        return;
    };
    if let Some(Value::Object(attrs)) = inst.get_mut("attributes") {
        for v in attrs.values_mut() {
            if let Some(i) = v.as_u64() {
                if let Some(n) = f(i as usize) {
                    *v = Value::from(n as u64);
                }
            }
        }
    }
}

/// Writes `asset` as a .glb at `path`, replacing the geometry of some parts.
///
/// `replacements` pairs a part index with its new mesh (typically the simplifier's output
/// for `asset.parts[i].mesh`); it must keep the part's bone count, attribute layout and
/// triangle groups. Each group becomes the glTF primitive it came from, with one vertex per
/// wedge it uses: positions from the wedge's vertex, attributes unpacked (normals
/// renormalised, tangent xyz renormalised with w = ±1, colours clamped to [0, 1]), morph
/// deltas, and skin weights sorted by weight and quantised in the input's component type so
/// that normalised weights sum exactly to 255 or 65535; JOINTS_1/WEIGHTS_1 are written when
/// a primitive has vertices with more than 4 influences (more than 8 is an error). Indices
/// are u16 when they fit, else u32; mode becomes TRIANGLES. A primitive left without
/// triangles is removed (with a warning). Materials, extensions, skins, animations, nodes and
/// images are kept; external images are embedded. Accessors and buffer views only the
/// replaced primitives used are dropped, unless the file uses an extension that might
/// refer to them by index, in which case they stay (with a warning). All data goes into the
/// single BIN buffer. The file is written to a temporary file in the same folder and then
/// renamed; writing over any file the asset was read from, or to a `.gltf` name, is an
/// error. The same input and replacements always give the same bytes.
pub fn save(
    asset: &Asset,
    replacements: &[(usize, &SkinnedMesh)],
    path: impl AsRef<Path>,
) -> Result<SaveReport, GltfError> {
    let path = path.as_ref();
    save_inner(asset, replacements, path).map_err(|k| GltfError::new(path, k))
}

fn check_output(asset: &Asset, path: &Path) -> KResult<()> {
    check_not_input(path, &asset.doc.sources)
}

impl Asset {
    /// Fails (as [`save`] would) when `path` is the input file or one of its external
    /// buffers or images; lets a caller refuse a bad output before a long simplification.
    pub fn check_output(&self, path: impl AsRef<Path>) -> Result<(), GltfError> {
        let path = path.as_ref();
        check_output(self, path).map_err(|k| GltfError::new(path, k))
    }

    /// [`Asset::check_output`], and also every other way writing `path` would fail: a
    /// `.gltf` name, a folder, a missing or unwritable folder (probed by creating and
    /// removing a hidden file in it). What `skinlod simplify` checks before it starts.
    pub fn check_writable(&self, path: impl AsRef<Path>) -> Result<(), GltfError> {
        let path = path.as_ref();
        crate::container::check_writable(path, &self.doc.sources)
            .map_err(|k| GltfError::new(path, k))
    }
}

/// [`save`]'s steps: rebuild the replaced primitives, find the old data still referenced,
/// lay out old and new data in one buffer, renumber every reference, embed external
/// images, write.
fn save_inner(
    asset: &Asset,
    replacements: &[(usize, &SkinnedMesh)],
    path: &Path,
) -> KResult<SaveReport> {
    let output = GlbOutput::new(path, &asset.doc.sources)?;
    let mut report = SaveReport::default();
    let doc = &asset.doc;
    let mut root = doc.root.clone();
    let rebuilt = rebuild_parts(asset, replacements, &mut report)?;
    let replaced: HashSet<(usize, usize)> = rebuilt
        .news
        .iter()
        .map(|n| (n.mesh, n.primitive))
        .chain(rebuilt.removed.iter().copied())
        .collect();
    let keep_all = keeps_all_data(&root, &mut report);
    let (live_acc, live_view) = live_data(&mut root, &replaced, keep_all);
    let mut bin = BinBuilder::default();
    let map = Renumbering {
        view: copy_live_views(doc, &root, &live_view, &mut bin)?,
        accessor: renumbered(&live_acc),
    };
    copy_live_accessors(&root, &live_acc, &map, &mut bin);
    let first_new = bin.accessors.len();
    for s in rebuilt.streams {
        bin.push(s);
    }
    rewrite_meshes(
        &mut root,
        &rebuilt.news,
        &rebuilt.removed,
        &replaced,
        first_new,
        &map,
    );
    rewrite_other_references(&mut root, &map);
    embed_images(doc, &mut root, &map, &mut bin, &mut report);
    drop_decompressed_extensions(&mut root);
    root.accessors = std::mem::take(&mut bin.accessors);
    root.buffer_views = std::mem::take(&mut bin.views);
    root.buffers = bin.buffers();
    let json = document_json(&root)?;
    report.bytes = output.write_glb(&json, &bin.data)?;
    Ok(report)
}

/// Checks every replacement and rebuilds the primitives of its part.
fn rebuild_parts(
    asset: &Asset,
    replacements: &[(usize, &SkinnedMesh)],
    report: &mut SaveReport,
) -> KResult<Rebuilt> {
    let mut seen = HashSet::default();
    let mut out = Rebuilt::default();
    for &(pi, mesh) in replacements {
        let part = asset.parts.get(pi).ok_or_else(|| {
            ErrorKind::BadReplacement(format!(
                "part {pi} does not exist (the asset has {})",
                asset.parts.len()
            ))
        })?;
        if !seen.insert(pi) {
            return Err(ErrorKind::BadReplacement(format!(
                "part {pi} is replaced twice"
            )));
        }
        // A mesh of points or lines only has no triangle primitive to rebuild: it is
        // written back as it was, like every primitive that is not a part's.
        if part.primitives.is_empty() && mesh.triangle_count() == 0 {
            continue;
        }
        check_replacement(part, mesh, pi)?;
        for (g, info) in part.primitives.iter().enumerate() {
            match build_primitive(part, mesh, g, info, &mut out.streams, &mut report.warnings) {
                Some(b) => {
                    report.replaced_triangles += b.triangles;
                    out.news.push(NewPrimitive {
                        mesh: part.mesh_index,
                        primitive: info.primitive,
                        attributes: b.attributes,
                        indices: b.indices,
                        targets: b.targets,
                    })
                }
                None => {
                    report.warnings.push(format!(
                        "mesh {} '{}', primitive {}: no triangles left, the primitive is removed",
                        part.mesh_index, part.name, info.primitive
                    ));
                    out.removed.push((part.mesh_index, info.primitive));
                }
            }
        }
        let left = part.primitives.len()
            - out
                .removed
                .iter()
                .filter(|(m, _)| *m == part.mesh_index)
                .count();
        if left == 0 {
            return Err(ErrorKind::BadReplacement(format!(
                "part {pi} (mesh {} '{}') has no triangles",
                part.mesh_index, part.name
            )));
        }
    }
    Ok(out)
}

/// True (with a warning) when the file uses an extension that may refer to accessors or
/// buffer views by index, so that no old data may be dropped.
fn keeps_all_data(root: &json::Root, report: &mut SaveReport) -> bool {
    let unknown: Vec<&String> = root
        .extensions_used
        .iter()
        .chain(&root.extensions_required)
        .filter(|e| !extension_is_index_free(e))
        .collect();
    let keep_all = !unknown.is_empty();
    if keep_all {
        report.warnings.push(format!(
            "the file uses {:?}, which may refer to accessors or buffer views by index; all original data is kept",
            unknown
        ));
    }
    keep_all
}

/// Which old accessors and buffer views are still referenced once the replaced primitives
/// go (all of them with `keep_all`).
fn live_data(
    root: &mut json::Root,
    replaced: &HashSet<(usize, usize)>,
    keep_all: bool,
) -> (Vec<bool>, Vec<bool>) {
    let mut live_acc = vec![keep_all; root.accessors.len()];
    let mut live_view = vec![keep_all; root.buffer_views.len()];
    let mark = |i: usize, live: &mut Vec<bool>| {
        if let Some(x) = live.get_mut(i) {
            *x = true;
        }
    };
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if replaced.contains(&(m, p)) {
                continue;
            }
            for a in prim.attributes.values() {
                mark(a.value(), &mut live_acc);
            }
            if let Some(a) = prim.indices {
                mark(a.value(), &mut live_acc);
            }
            for t in prim.targets.iter().flatten() {
                for a in [t.positions, t.normals, t.tangents].into_iter().flatten() {
                    mark(a.value(), &mut live_acc);
                }
            }
            if let Some(Value::Object(d)) = prim
                .extensions
                .as_ref()
                .and_then(|e| e.others.get("KHR_draco_mesh_compression"))
            {
                if let Some(v) = d.get("bufferView").and_then(Value::as_u64) {
                    mark(v as usize, &mut live_view);
                }
            }
        }
    }
    for s in &root.skins {
        if let Some(a) = s.inverse_bind_matrices {
            mark(a.value(), &mut live_acc);
        }
    }
    for a in &root.animations {
        for s in &a.samplers {
            mark(s.input.value(), &mut live_acc);
            mark(s.output.value(), &mut live_acc);
        }
    }
    for node in root.nodes.iter_mut() {
        remap_instancing(node, &mut |i| {
            if let Some(x) = live_acc.get_mut(i) {
                *x = true;
            }
            None
        });
    }
    for (i, acc) in root.accessors.iter().enumerate() {
        if !live_acc[i] {
            continue;
        }
        if let Some(v) = acc.buffer_view {
            mark(v.value(), &mut live_view);
        }
        if let Some(s) = &acc.sparse {
            mark(s.indices.buffer_view.value(), &mut live_view);
            mark(s.values.buffer_view.value(), &mut live_view);
        }
    }
    for img in &root.images {
        if let Some(v) = img.buffer_view {
            mark(v.value(), &mut live_view);
        }
    }
    (live_acc, live_view)
}

/// New numbers of old items: live ones keep their order, dropped ones have none.
fn renumbered(live: &[bool]) -> Vec<Option<usize>> {
    let mut next = 0;
    live.iter()
        .map(|&l| {
            l.then(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

/// Old accessor and buffer view numbers to new ones.
struct Renumbering {
    accessor: Vec<Option<usize>>,
    view: Vec<Option<usize>>,
}

impl Renumbering {
    fn view(&self, v: Index<json::buffer::View>) -> Index<json::buffer::View> {
        Index::new(self.view.get(v.value()).copied().flatten().unwrap_or(0) as u32)
    }

    fn accessor(&self, a: Index<json::Accessor>) -> Index<json::Accessor> {
        Index::new(self.accessor.get(a.value()).copied().flatten().unwrap_or(0) as u32)
    }
}

/// Copies the live old buffer views into the new buffer; returns their new numbers.
fn copy_live_views(
    doc: &Doc,
    root: &json::Root,
    live_view: &[bool],
    bin: &mut BinBuilder,
) -> KResult<Vec<Option<usize>>> {
    let mut view_map: Vec<Option<usize>> = vec![None; live_view.len()];
    for (i, live) in live_view.iter().enumerate() {
        if !*live {
            continue;
        }
        let bytes = doc.view_bytes(i)?;
        let old = &root.buffer_views[i];
        // Keep the old offset's residue mod 4 so accessors inside stay aligned.
        bin.align(old.byte_offset.map(|o| o.0 as usize).unwrap_or(0) % 4);
        let mut v = old.clone();
        v.buffer = Index::new(0);
        v.byte_offset = Some(USize64(bin.data.len() as u64));
        v.byte_length = USize64(bytes.len() as u64);
        if let Some(e) = v.extensions.as_mut() {
            e.others.remove("EXT_meshopt_compression");
            e.others.remove("KHR_meshopt_compression");
        }
        bin.data.extend_from_slice(bytes);
        view_map[i] = Some(bin.views.len());
        bin.views.push(v);
    }
    Ok(view_map)
}

/// Copies the live old accessors, pointing at their views' new numbers.
fn copy_live_accessors(
    root: &json::Root,
    live_acc: &[bool],
    map: &Renumbering,
    bin: &mut BinBuilder,
) {
    for (i, acc) in root.accessors.iter().enumerate() {
        if !live_acc[i] {
            continue;
        }
        let mut a = acc.clone();
        a.buffer_view = a.buffer_view.map(|v| map.view(v));
        if let Some(s) = a.sparse.as_mut() {
            s.indices.buffer_view = map.view(s.indices.buffer_view);
            s.values.buffer_view = map.view(s.values.buffer_view);
        }
        bin.accessors.push(a);
    }
}

/// Points rebuilt primitives at their new accessors, renumbers the kept ones, and removes
/// the primitives left without triangles.
fn rewrite_meshes(
    root: &mut json::Root,
    news: &[NewPrimitive],
    removed: &[(usize, usize)],
    replaced: &HashSet<(usize, usize)>,
    first_new: usize,
    map: &Renumbering,
) {
    for (m, mesh) in root.meshes.iter_mut().enumerate() {
        for (p, prim) in mesh.primitives.iter_mut().enumerate() {
            if let Some(np) = news.iter().find(|n| n.mesh == m && n.primitive == p) {
                set_rebuilt(prim, np, first_new);
            } else if !replaced.contains(&(m, p)) {
                renumber_primitive(prim, map);
            }
        }
        let mut p = mesh.primitives.len();
        while p > 0 {
            p -= 1;
            if removed.contains(&(m, p)) {
                mesh.primitives.remove(p);
            }
        }
    }
}

/// Gives `prim` the accessors of its rebuilt data (new accessor `i` is `first_new + i`).
fn set_rebuilt(prim: &mut json::mesh::Primitive, np: &NewPrimitive, first_new: usize) {
    let na = |i: usize| Index::new((first_new + i) as u32);
    prim.attributes = np
        .attributes
        .iter()
        .map(|(s, a)| (Checked::Valid(s.clone()), na(*a)))
        .collect::<BTreeMap<_, _>>();
    prim.indices = Some(na(np.indices));
    prim.mode = Checked::Valid(Mode::Triangles);
    let old_targets = prim.targets.as_ref().map(Vec::len).unwrap_or(0);
    if old_targets > 0 || !np.targets.is_empty() {
        let count = old_targets.max(np.targets.len());
        prim.targets = Some(
            (0..count)
                .map(|t| {
                    let s = np.targets.get(t).copied().unwrap_or([None; 3]);
                    MorphTarget {
                        positions: s[0].map(na),
                        normals: s[1].map(na),
                        tangents: s[2].map(na),
                    }
                })
                .collect(),
        );
    }
    if let Some(e) = prim.extensions.as_mut() {
        e.others.remove("KHR_draco_mesh_compression");
    }
}

/// Renumbers the references of a primitive that is kept as it was.
fn renumber_primitive(prim: &mut json::mesh::Primitive, map: &Renumbering) {
    prim.attributes = std::mem::take(&mut prim.attributes)
        .into_iter()
        .map(|(s, a)| (s, map.accessor(a)))
        .collect();
    prim.indices = prim.indices.map(|a| map.accessor(a));
    for t in prim.targets.iter_mut().flatten() {
        t.positions = t.positions.map(|a| map.accessor(a));
        t.normals = t.normals.map(|a| map.accessor(a));
        t.tangents = t.tangents.map(|a| map.accessor(a));
    }
    if let Some(Value::Object(d)) = prim
        .extensions
        .as_mut()
        .and_then(|e| e.others.get_mut("KHR_draco_mesh_compression"))
    {
        if let Some(v) = d.get("bufferView").and_then(Value::as_u64) {
            let n = map.view.get(v as usize).copied().flatten().unwrap_or(0);
            d.insert("bufferView".into(), Value::from(n as u64));
        }
    }
}

/// Renumbers the accessors of skins, animations and instancing.
fn rewrite_other_references(root: &mut json::Root, map: &Renumbering) {
    for s in root.skins.iter_mut() {
        s.inverse_bind_matrices = s.inverse_bind_matrices.map(|a| map.accessor(a));
    }
    for a in root.animations.iter_mut() {
        for s in a.samplers.iter_mut() {
            s.input = map.accessor(s.input);
            s.output = map.accessor(s.output);
        }
    }
    for node in root.nodes.iter_mut() {
        remap_instancing(node, &mut |i| map.accessor.get(i).copied().flatten());
    }
}

/// Renumbers the images' buffer views and embeds the external images that were read.
fn embed_images(
    doc: &Doc,
    root: &mut json::Root,
    map: &Renumbering,
    bin: &mut BinBuilder,
    report: &mut SaveReport,
) {
    for (i, img) in root.images.iter_mut().enumerate() {
        img.buffer_view = img.buffer_view.map(|v| map.view(v));
        if let Some(ImageSource::External { path: src, bytes }) = doc.images.get(i) {
            match bytes {
                Ok(bytes) => {
                    let name = img.uri.clone().unwrap_or_default();
                    let mime = img
                        .mime_type
                        .as_ref()
                        .map(|m| m.0.clone())
                        .or_else(|| guess_mime(bytes, &name).map(str::to_string));
                    let Some(mime) = mime else {
                        report.warnings.push(format!(
                            "image {i} ({}): unknown image type, the uri is kept and the file must travel with the .glb",
                            src.display()
                        ));
                        continue;
                    };
                    let view = bin.view(bytes, None, None);
                    img.buffer_view = Some(Index::new(view as u32));
                    img.mime_type = Some(json::image::MimeType(mime));
                    img.uri = None;
                }
                Err(e) => report.warnings.push(format!(
                    "image {i} ({}): not embedded ({e}); the uri is kept",
                    src.display()
                )),
            }
        }
    }
}

/// Removes the compression extensions whose data was decompressed on reading (meshopt
/// always, Draco when no kept primitive still uses it).
fn drop_decompressed_extensions(root: &mut json::Root) {
    for list in [&mut root.extensions_used, &mut root.extensions_required] {
        list.retain(|e| e != "EXT_meshopt_compression" && e != "KHR_meshopt_compression");
    }
    let draco_left = root.meshes.iter().any(|m| {
        m.primitives.iter().any(|p| {
            p.extensions
                .as_ref()
                .is_some_and(|e| e.others.contains_key("KHR_draco_mesh_compression"))
        })
    });
    if !draco_left {
        root.extensions_used
            .retain(|e| e != "KHR_draco_mesh_compression");
    }
}
