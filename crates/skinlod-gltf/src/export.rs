//! Writing the document back as a .glb with replaced meshes.

use crate::container::{guess_mime, write_glb};
use crate::doc::{fmt_json_error, ImageSource};
use crate::error::{ErrorKind, GltfError, KResult};
use crate::import::{Asset, AttributeKind, Part, PartKind, PrimitiveInfo, WeightFormat};
use crate::normals::Crease;
use crate::quantize::{float_weights, quantize_weights};
use gltf::json;
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::buffer::Target;
use json::mesh::{Mode, MorphTarget, Semantic};
use json::validation::{Checked, USize64};
use json::Index;
use serde_json::Value;
use skinlod::SkinnedMesh;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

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

/// Vertex data waiting for its final buffer view and accessor index.
struct Pending {
    bytes: Vec<u8>,
    count: usize,
    component_type: ComponentType,
    type_: Type,
    normalized: bool,
    min: Option<Value>,
    max: Option<Value>,
    indices: bool,
}

/// Pending accessor indices of a rebuilt primitive.
struct Built {
    attributes: Vec<(Semantic, usize)>,
    indices: usize,
    targets: Vec<[Option<usize>; 3]>,
    triangles: usize,
}

struct NewPrimitive {
    mesh: usize,
    primitive: usize,
    attributes: Vec<(Semantic, usize)>,
    indices: usize,
    targets: Vec<[Option<usize>; 3]>,
}

fn floats(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

fn float_pending(values: Vec<f32>, comps: usize, with_bounds: bool) -> Pending {
    let count = values.len() / comps.max(1);
    let (min, max) = if with_bounds {
        let mut lo = vec![f32::INFINITY; comps];
        let mut hi = vec![f32::NEG_INFINITY; comps];
        for row in values.chunks_exact(comps) {
            for c in 0..comps {
                lo[c] = lo[c].min(row[c]);
                hi[c] = hi[c].max(row[c]);
            }
        }
        let j = |v: Vec<f32>| Value::from(v.into_iter().map(|x| x as f64).collect::<Vec<_>>());
        (Some(j(lo)), Some(j(hi)))
    } else {
        (None, None)
    };
    Pending {
        bytes: floats(values),
        count,
        component_type: ComponentType::F32,
        type_: match comps {
            1 => Type::Scalar,
            2 => Type::Vec2,
            3 => Type::Vec3,
            4 => Type::Vec4,
            9 => Type::Mat3,
            16 => Type::Mat4,
            _ => Type::Vec4,
        },
        normalized: false,
        min,
        max,
        indices: false,
    }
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
        if let Some((v, inf)) = m
            .influences
            .iter()
            .enumerate()
            .find(|(_, i)| i.len() > MAX_EXPORT_INFLUENCES)
        {
            return Err(ErrorKind::Output(format!(
                "{ctx}: vertex {v} has {} influences; glTF export supports at most {MAX_EXPORT_INFLUENCES} (JOINTS_0/JOINTS_1), simplify with max_influences <= 8",
                inf.len()
            )));
        }
    }
    Ok(())
}

/// Builds the vertex data of primitive `info` (group `g`) from a replacement mesh. Returns
/// `None` when the group has no triangles left.
fn build_primitive(
    part: &Part,
    m: &SkinnedMesh,
    g: usize,
    info: &PrimitiveInfo,
    pending: &mut Vec<Pending>,
    warn: &mut Vec<String>,
) -> Option<Built> {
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
        let mut local: HashMap<(u32, [u32; 3]), u32> = HashMap::new();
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
    if tris.is_empty() {
        return None;
    }
    let mut push = |p: Pending| {
        pending.push(p);
        pending.len() - 1
    };
    let n = wedges.len();
    let mut attributes = Vec::new();
    let pos: Vec<f32> = wedges
        .iter()
        .flat_map(|&w| {
            let p = m.positions[m.wedge_vertex[w] as usize];
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .collect();
    attributes.push((Semantic::Positions, push(float_pending(pos, 3, true))));

    let mut targets: Vec<[Option<usize>; 3]> = Vec::new();
    let mut zero_normals = 0usize;
    for (c, col) in part.layout.columns.iter().enumerate() {
        if !info.present[c] {
            continue;
        }
        let row = |w: usize| &m.attributes.row(w)[col.offset..col.offset + col.width];
        let mut vals: Vec<f32> = Vec::with_capacity(n * col.width);
        let comps;
        match &col.kind {
            AttributeKind::Normal => {
                comps = 3;
                for (i, &w) in wedges.iter().enumerate() {
                    let r = row(w);
                    let v = match rebuilt.get(i) {
                        Some(&n) => n,
                        None => glam::Vec3::new(r[0], r[1], r[2]),
                    };
                    let u = v.normalize_or_zero();
                    if u == glam::Vec3::ZERO {
                        zero_normals += 1;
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
                for &w in &wedges {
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
                comps = info.components[c].clamp(3, 4);
                for &w in &wedges {
                    vals.extend(row(w)[..comps].iter().map(|x| x.clamp(0.0, 1.0)));
                }
            }
            _ => {
                comps = col.width;
                for &w in &wedges {
                    vals.extend_from_slice(row(w));
                }
            }
        }
        let is_morph_pos = matches!(col.kind, AttributeKind::MorphPosition(_));
        let acc = push(float_pending(vals, comps, is_morph_pos));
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
    if zero_normals > 0 {
        warn.push(format!(
            "mesh {} '{}', primitive {}: {zero_normals} zero-length normals written as +Z",
            part.mesh_index, part.name, info.primitive
        ));
    }

    if let (PartKind::Skinned { .. }, Some(fmt)) = (&part.kind, info.weight_format) {
        let max_inf = wedges
            .iter()
            .map(|&w| m.influences[m.wedge_vertex[w] as usize].len())
            .max()
            .unwrap_or(0);
        let sets = if max_inf > 4 { 2 } else { 1 };
        let slots = 4 * sets;
        let joints_u16 = info.joints_u16 || m.bone_count > 256;
        let mut joints: Vec<Vec<u32>> = vec![Vec::with_capacity(n * 4); sets];
        let mut wbytes: Vec<Vec<u8>> = vec![Vec::with_capacity(n * 16); sets];
        for &w in &wedges {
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
        for s in 0..sets {
            let jb: Vec<u8> = if joints_u16 {
                joints[s]
                    .iter()
                    .flat_map(|&j| (j as u16).to_le_bytes())
                    .collect()
            } else {
                joints[s].iter().map(|&j| j as u8).collect()
            };
            let ja = push(Pending {
                bytes: jb,
                count: n,
                component_type: if joints_u16 {
                    ComponentType::U16
                } else {
                    ComponentType::U8
                },
                type_: Type::Vec4,
                normalized: false,
                min: None,
                max: None,
                indices: false,
            });
            let wa = push(Pending {
                bytes: std::mem::take(&mut wbytes[s]),
                count: n,
                component_type: match fmt {
                    WeightFormat::Float => ComponentType::F32,
                    WeightFormat::U8 => ComponentType::U8,
                    WeightFormat::U16 => ComponentType::U16,
                },
                type_: Type::Vec4,
                normalized: fmt != WeightFormat::Float,
                min: None,
                max: None,
                indices: false,
            });
            attributes.push((Semantic::Joints(s as u32), ja));
            attributes.push((Semantic::Weights(s as u32), wa));
        }
    }

    // 65535 is the primitive-restart value, which glTF forbids as an index.
    let (ct, bytes) = if n <= 65535 {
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
    let indices = push(Pending {
        bytes,
        count: tris.len(),
        component_type: ct,
        type_: Type::Scalar,
        normalized: false,
        min: None,
        max: None,
        indices: true,
    });
    Some(Built {
        attributes,
        indices,
        targets,
        triangles: tris.len() / 3,
    })
}

fn same_file(a: &Path, b: &Path) -> bool {
    fn canon(p: &Path) -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let parent = match p.parent() {
            Some(x) if !x.as_os_str().is_empty() => x.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    }
    a == b || matches!((canon(a), canon(b)), (Some(x), Some(y)) if x == y)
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
    for src in &asset.doc.sources {
        if same_file(src, path) {
            return Err(ErrorKind::Output(format!(
                "the output is the input file {} (refusing to overwrite an input)",
                src.display()
            )));
        }
    }
    Ok(())
}

impl Asset {
    /// Fails (as [`save`] would) when `path` is the input file or one of its external
    /// buffers or images; lets a caller refuse a bad output before a long simplification.
    pub fn check_output(&self, path: impl AsRef<Path>) -> Result<(), GltfError> {
        let path = path.as_ref();
        check_output(self, path).map_err(|k| GltfError::new(path, k))
    }
}

fn save_inner(
    asset: &Asset,
    replacements: &[(usize, &SkinnedMesh)],
    path: &Path,
) -> KResult<SaveReport> {
    check_output(asset, path)?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"))
    {
        return Err(ErrorKind::Output(
            "the output is always a binary .glb; give it a .glb name".into(),
        ));
    }
    let mut report = SaveReport::default();
    let doc = &asset.doc;
    let mut root = doc.root.clone();
    let mut seen = HashSet::new();
    let mut pending: Vec<Pending> = Vec::new();
    let mut news: Vec<NewPrimitive> = Vec::new();
    let mut removed: Vec<(usize, usize)> = Vec::new();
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
        check_replacement(part, mesh, pi)?;
        for (g, info) in part.primitives.iter().enumerate() {
            match build_primitive(part, mesh, g, info, &mut pending, &mut report.warnings) {
                Some(b) => {
                    report.replaced_triangles += b.triangles;
                    news.push(NewPrimitive {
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
                    removed.push((part.mesh_index, info.primitive));
                }
            }
        }
        let left = part.primitives.len()
            - removed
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
    let replaced: HashSet<(usize, usize)> = news
        .iter()
        .map(|n| (n.mesh, n.primitive))
        .chain(removed.iter().copied())
        .collect();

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

    // Which old accessors and views are still referenced once the replaced primitives go.
    let na = root.accessors.len();
    let nv = root.buffer_views.len();
    let mut live_acc = vec![keep_all; na];
    let mut live_view = vec![keep_all; nv];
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

    // New numbering: live old items keep their order, new ones follow.
    let acc_map: Vec<Option<usize>> = {
        let mut next = 0;
        live_acc
            .iter()
            .map(|&l| {
                l.then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect()
    };
    let mut bin: Vec<u8> = Vec::new();
    let mut views: Vec<json::buffer::View> = Vec::new();
    let mut view_map: Vec<Option<usize>> = vec![None; nv];
    for (i, live) in live_view.iter().enumerate() {
        if !*live {
            continue;
        }
        let bytes = doc.view_bytes(i)?;
        let old = &root.buffer_views[i];
        // Keep the old offset's residue mod 4 so accessors inside stay aligned.
        let want = old.byte_offset.map(|o| o.0 as usize).unwrap_or(0) % 4;
        while bin.len() % 4 != want {
            bin.push(0);
        }
        let mut v = old.clone();
        v.buffer = Index::new(0);
        v.byte_offset = Some(USize64(bin.len() as u64));
        v.byte_length = USize64(bytes.len() as u64);
        if let Some(e) = v.extensions.as_mut() {
            e.others.remove("EXT_meshopt_compression");
            e.others.remove("KHR_meshopt_compression");
        }
        bin.extend_from_slice(bytes);
        view_map[i] = Some(views.len());
        views.push(v);
    }
    let vmap = |v: Index<json::buffer::View>| -> Index<json::buffer::View> {
        Index::new(view_map.get(v.value()).copied().flatten().unwrap_or(0) as u32)
    };
    let amap = |a: Index<json::Accessor>| -> Index<json::Accessor> {
        Index::new(acc_map.get(a.value()).copied().flatten().unwrap_or(0) as u32)
    };
    let mut accessors: Vec<json::Accessor> = Vec::new();
    for (i, acc) in root.accessors.iter().enumerate() {
        if !live_acc[i] {
            continue;
        }
        let mut a = acc.clone();
        a.buffer_view = a.buffer_view.map(vmap);
        if let Some(s) = a.sparse.as_mut() {
            s.indices.buffer_view = vmap(s.indices.buffer_view);
            s.values.buffer_view = vmap(s.values.buffer_view);
        }
        accessors.push(a);
    }
    let first_new = accessors.len();
    for p in pending {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let elem = p.component_type.size() * p.type_.multiplicity();
        views.push(json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64(p.bytes.len() as u64),
            byte_offset: Some(USize64(bin.len() as u64)),
            byte_stride: (!p.indices).then_some(json::buffer::Stride(elem)),
            name: None,
            target: Some(Checked::Valid(if p.indices {
                Target::ElementArrayBuffer
            } else {
                Target::ArrayBuffer
            })),
            extensions: None,
            extras: Default::default(),
        });
        bin.extend_from_slice(&p.bytes);
        accessors.push(json::Accessor {
            buffer_view: Some(Index::new((views.len() - 1) as u32)),
            byte_offset: None,
            count: USize64(p.count as u64),
            component_type: Checked::Valid(GenericComponentType(p.component_type)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(p.type_),
            min: p.min,
            max: p.max,
            name: None,
            normalized: p.normalized,
            sparse: None,
        });
    }

    // Rewrite references.
    for (m, mesh) in root.meshes.iter_mut().enumerate() {
        for (p, prim) in mesh.primitives.iter_mut().enumerate() {
            if let Some(np) = news.iter().find(|n| n.mesh == m && n.primitive == p) {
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
            } else if !replaced.contains(&(m, p)) {
                prim.attributes = std::mem::take(&mut prim.attributes)
                    .into_iter()
                    .map(|(s, a)| (s, amap(a)))
                    .collect();
                prim.indices = prim.indices.map(amap);
                for t in prim.targets.iter_mut().flatten() {
                    t.positions = t.positions.map(amap);
                    t.normals = t.normals.map(amap);
                    t.tangents = t.tangents.map(amap);
                }
                if let Some(Value::Object(d)) = prim
                    .extensions
                    .as_mut()
                    .and_then(|e| e.others.get_mut("KHR_draco_mesh_compression"))
                {
                    if let Some(v) = d.get("bufferView").and_then(Value::as_u64) {
                        let n = view_map.get(v as usize).copied().flatten().unwrap_or(0);
                        d.insert("bufferView".into(), Value::from(n as u64));
                    }
                }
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
    for s in root.skins.iter_mut() {
        s.inverse_bind_matrices = s.inverse_bind_matrices.map(amap);
    }
    for a in root.animations.iter_mut() {
        for s in a.samplers.iter_mut() {
            s.input = amap(s.input);
            s.output = amap(s.output);
        }
    }
    for node in root.nodes.iter_mut() {
        remap_instancing(node, &mut |i| acc_map.get(i).copied().flatten());
    }
    for (i, img) in root.images.iter_mut().enumerate() {
        img.buffer_view = img.buffer_view.map(vmap);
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
                    while bin.len() % 4 != 0 {
                        bin.push(0);
                    }
                    views.push(json::buffer::View {
                        buffer: Index::new(0),
                        byte_length: USize64(bytes.len() as u64),
                        byte_offset: Some(USize64(bin.len() as u64)),
                        byte_stride: None,
                        name: None,
                        target: None,
                        extensions: None,
                        extras: Default::default(),
                    });
                    bin.extend_from_slice(bytes);
                    img.buffer_view = Some(Index::new((views.len() - 1) as u32));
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
    root.accessors = accessors;
    root.buffer_views = views;
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    root.buffers = if bin.is_empty() {
        Vec::new()
    } else {
        vec![json::Buffer {
            byte_length: USize64(bin.len() as u64),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        }]
    };
    let json = serde_json::to_vec(&root).map_err(|e| match fmt_json_error(&e) {
        ErrorKind::Json(m) | ErrorKind::Invalid(m) => {
            ErrorKind::Output(format!("cannot serialise the document: {m}"))
        }
        other => other,
    })?;
    if json.len() as u64 + bin.len() as u64 + 64 > u32::MAX as u64 {
        return Err(ErrorKind::Output(format!(
            "the result ({} bytes) exceeds the 4 GiB limit of a .glb",
            json.len() + bin.len()
        )));
    }
    let glb = write_glb(&json, &bin);
    report.bytes = glb.len();
    write_atomically(path, &glb)?;
    Ok(report)
}

pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> KResult<()> {
    let name = path
        .file_name()
        .ok_or_else(|| ErrorKind::Output("the output path has no file name".into()))?;
    let tmp = path.with_file_name(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(ErrorKind::Io(format!("cannot write: {e}")));
    }
    Ok(())
}
