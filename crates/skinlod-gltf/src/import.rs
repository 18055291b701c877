//! glTF meshes to [`SkinnedMesh`] parts: welding, wedges, attribute packing, skin weights.

use crate::doc::{check_count, AccessorData, Doc};
use crate::error::{ErrorKind, GltfError, KResult};
use crate::normals::{Crease, MAX_CHANGED_SHARE};
use glam::DVec3;
use gltf::json;
use json::accessor::ComponentType;
use json::mesh::{Mode, Semantic};
use json::validation::Checked;
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};
use skinlod::join::{vertex_key, VertexKey};
use skinlod::{Attributes, Influences, SkinnedMesh};
use std::path::{Path, PathBuf};

/// Weight sums further than this from one are reported when renormalised.
const WEIGHT_SUM_WARN: f64 = 1e-3;
/// Weight sums below this cannot be renormalised meaningfully.
const WEIGHT_SUM_MIN: f64 = 1e-6;

/// What one column group of [`SkinnedMesh::attributes`] holds.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AttributeKind {
    /// `NORMAL` (3 values; renormalised on export).
    Normal,
    /// `TANGENT` (4 values: xyz renormalised on export, w exported as its sign, ±1).
    Tangent,
    /// `TEXCOORD_n` (2 values).
    TexCoord(u32),
    /// `COLOR_n` (4 values; a VEC3 colour gets alpha 1 here and is written back as VEC3).
    Color(u32),
    /// An application-specific attribute `_NAME` (its component count, at most 16).
    Custom(String),
    /// `POSITION` delta of morph target `t` (3 values).
    MorphPosition(usize),
    /// `NORMAL` delta of morph target `t` (3 values).
    MorphNormal(usize),
    /// `TANGENT` (xyz) delta of morph target `t` (3 values).
    MorphTangent(usize),
}

impl AttributeKind {
    /// The glTF attribute name (`NORMAL`, `TEXCOORD_1`, ...; morph deltas by target).
    pub fn gltf_name(&self) -> String {
        match self {
            AttributeKind::Normal => "NORMAL".into(),
            AttributeKind::Tangent => "TANGENT".into(),
            AttributeKind::TexCoord(n) => format!("TEXCOORD_{n}"),
            AttributeKind::Color(n) => format!("COLOR_{n}"),
            AttributeKind::Custom(s) => format!("_{s}"),
            AttributeKind::MorphPosition(t) => format!("target {t} POSITION"),
            AttributeKind::MorphNormal(t) => format!("target {t} NORMAL"),
            AttributeKind::MorphTangent(t) => format!("target {t} TANGENT"),
        }
    }
}

/// A column group of the packed attributes: `width` values from `offset` in every row.
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeColumn {
    /// What the values mean.
    pub kind: AttributeKind,
    /// First column in [`Attributes::values`] rows.
    pub offset: usize,
    /// Number of columns.
    pub width: usize,
}

/// How a part's [`Attributes`] rows are laid out: the union of the attributes of all its
/// primitives. A primitive lacking a column has zeros there (see [`PrimitiveInfo::present`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttributeLayout {
    /// Column groups in row order.
    pub columns: Vec<AttributeColumn>,
    /// Total row width (equals `mesh.attributes.dim`).
    pub dim: usize,
}

impl AttributeLayout {
    /// The column group of `kind`, if any primitive has it.
    pub fn find(&self, kind: &AttributeKind) -> Option<&AttributeColumn> {
        self.columns.iter().find(|c| &c.kind == kind)
    }
}

/// How the input stored a primitive's skin weights; export writes the same type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightFormat {
    /// 32-bit float.
    Float,
    /// Normalised unsigned byte: each vertex's weights sum to exactly 255 on export.
    U8,
    /// Normalised unsigned short: each vertex's weights sum to exactly 65535 on export.
    U16,
}

impl WeightFormat {
    /// The integer sum of one vertex's quantised weights, `None` for floats.
    pub fn quantum(self) -> Option<u32> {
        match self {
            WeightFormat::Float => None,
            WeightFormat::U8 => Some(255),
            WeightFormat::U16 => Some(65535),
        }
    }
}

/// Per-primitive facts needed to write the primitive back.
#[derive(Clone, Debug, PartialEq)]
pub struct PrimitiveInfo {
    /// Index of the primitive in the glTF mesh (its triangles have this `triangle_group`
    /// position in [`Part::primitives`]).
    pub primitive: usize,
    /// For each [`AttributeLayout::columns`] entry: whether this primitive had it.
    pub present: Vec<bool>,
    /// For each column: the input's component count (3 or 4 for colours).
    pub components: Vec<usize>,
    /// Weight storage of the input (`None` when the primitive has no skin attributes or the
    /// part is rigid).
    pub weight_format: Option<WeightFormat>,
    /// Whether the input stored joints as unsigned shorts (else bytes).
    pub joints_u16: bool,
    /// The input's primitive mode (4 = TRIANGLES, 5 = strip, 6 = fan); export writes 4.
    pub input_mode: u32,
    /// Number of glTF vertices (accessor count) in the input.
    pub input_vertices: usize,
    /// Number of triangles in the input (after strip/fan conversion, whose joining
    /// triangles, a corner repeated, are no triangles; before dropping triangles that
    /// welding made degenerate).
    pub input_triangles: usize,
    /// The crease angle in degrees when the primitive's normals are rebuilt rather than
    /// carried (see [`NormalPolicy`]): 0 for a flat-shaded primitive. Such normals are not
    /// imported as attributes (their splits would make most vertices seam junctions and
    /// lock them); export computes the normals of the simplified triangles, splitting
    /// faces that meet at more than this angle.
    pub rebuilt_normals: Option<f64>,
}

/// What to do with a primitive's `NORMAL`s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NormalPolicy {
    /// Rebuild them for a flat-shaded primitive (every corner's normal its face's), and
    /// for hard edges that split vertices when the crease-angle rule reproduces the input
    /// (at most 5% of corners off by more than 10 degrees at the best angle) and some split
    /// differs in the normal alone; otherwise carry them as attributes, hard edges as seams.
    #[default]
    Auto,
    /// Always carry the input's normals (authored normals stay exact where vertices
    /// survive; hard edges are seams the simplifier keeps).
    Keep,
    /// Rebuild every primitive's normals with the crease-angle rule (primitives with
    /// `TANGENT`s keep theirs, since tangents would no longer match).
    Rebuild,
}

/// Options of [`load_with`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// What to do with normals.
    pub normals: NormalPolicy,
    /// The crease angle (degrees) for rebuilt normals; `None` infers it per primitive
    /// from the input's normals.
    pub crease_angle: Option<f64>,
    /// Read external buffers and images outside the model's own folder too. Off by default:
    /// a model from a stranger must not make skinlod read (and embed in its output) other
    /// files of the machine.
    pub allow_outside_paths: bool,
}

/// Where a part's geometry lives in the scene.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PartKind {
    /// Deformed by skin `skin`, found on node `node` (the first node using the mesh with a
    /// skin). Bone `k` of the mesh is `skins[skin].joints[k]`.
    Skinned {
        /// Index into the document's skins.
        skin: usize,
        /// The first node that instantiates the mesh with that skin.
        node: usize,
    },
    /// No skin: the mesh moves rigidly with `node` (`None` if no node uses the mesh). It is
    /// imported with one bone in the node's local space and should be simplified with
    /// `Method::Static`.
    Rigid {
        /// The first node that instantiates the mesh.
        node: Option<usize>,
    },
}

/// One glTF mesh, all its triangle primitives combined into one [`SkinnedMesh`].
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Index of the mesh in the document.
    pub mesh_index: usize,
    /// Mesh name (or the node's, or `mesh N`).
    pub name: String,
    /// Skinned or rigid.
    pub kind: PartKind,
    /// The welded mesh: `triangle_group` indexes [`Part::primitives`].
    pub mesh: SkinnedMesh,
    /// Meaning of the attribute columns.
    pub layout: AttributeLayout,
    /// One entry per primitive, in glTF order.
    pub primitives: Vec<PrimitiveInfo>,
}

impl Part {
    /// True for meshes without a skin (one bone, to simplify statically).
    pub fn is_rigid(&self) -> bool {
        matches!(self.kind, PartKind::Rigid { .. })
    }

    /// The skin index of a skinned part.
    pub fn skin(&self) -> Option<usize> {
        match self.kind {
            PartKind::Skinned { skin, .. } => Some(skin),
            PartKind::Rigid { .. } => None,
        }
    }

    /// Total glTF vertices of the input primitives.
    pub fn input_vertices(&self) -> usize {
        self.primitives.iter().map(|p| p.input_vertices).sum()
    }
}

/// A loaded glTF file: the document, its buffers and one [`Part`] per mesh.
#[derive(Clone, Debug)]
pub struct Asset {
    /// The file it was loaded from.
    pub path: PathBuf,
    /// One part per glTF mesh, in mesh order (`parts[i].mesh_index == i`).
    pub parts: Vec<Part>,
    /// Things that were repaired or ignored while loading (renormalised weights, ...).
    pub warnings: Vec<String>,
    pub(crate) doc: Doc,
}

impl Asset {
    /// The parsed glTF JSON document, for inspection.
    pub fn document(&self) -> &json::Root {
        &self.doc.root
    }

    /// The material index of primitive `primitive` of glTF mesh `mesh`, if it has one.
    pub fn material_of(&self, mesh: usize, primitive: usize) -> Option<usize> {
        self.doc
            .root
            .meshes
            .get(mesh)?
            .primitives
            .get(primitive)?
            .material
            .map(|m| m.value())
    }

    /// The animation names, `animation N` for unnamed ones, in document order.
    pub fn clip_names(&self) -> Vec<String> {
        self.doc
            .root
            .animations
            .iter()
            .enumerate()
            .map(|(i, a)| a.name.clone().unwrap_or_else(|| format!("animation {i}")))
            .collect()
    }

    /// Total triangles over all parts.
    pub fn triangle_count(&self) -> usize {
        self.parts.iter().map(|p| p.mesh.triangle_count()).sum()
    }
}

/// Loads a .glb or .gltf file (external buffers and images are resolved relative to it).
///
/// Every glTF mesh becomes one [`Part`]. Vertices with bit-identical position and identical
/// skin are welded across the mesh's primitives; every distinct (primitive, attributes) pair
/// is a wedge, so UV and normal seams and material borders become wedges of one vertex.
/// TRIANGLE_STRIP and TRIANGLE_FAN are converted to triangles; POINTS and LINES primitives are
/// no surface to simplify: they are left out of the part (a mesh of nothing else is a part
/// without triangles) and [`save`](crate::save) writes them back unchanged, with a warning.
/// Triangles that welding makes degenerate (two corners on one vertex) are dropped with a
/// warning. Skin weights are renormalised (with a warning beyond 1e-3); weights that are
/// NaN, negative or sum below 1e-6, and nonzero weights on joints outside the skin, are
/// errors naming the mesh, primitive and vertex. Nonzero padding joints with zero weight are
/// ignored. A mesh used by a skinned node takes the first such node's skin (the node's own
/// transform is ignored, as the spec says), and each of its primitives must have
/// JOINTS_0/WEIGHTS_0; every JOINTS_n/WEIGHTS_n set is read. A mesh that has no skinned node
/// is a rigid part (see [`PartKind::Rigid`]); if its primitives carry JOINTS/WEIGHTS anyway,
/// those are dropped with a warning.
pub fn load(path: impl AsRef<Path>) -> Result<Asset, GltfError> {
    load_with(path, &LoadOptions::default())
}

/// [`load`] with options (how normals are treated).
pub fn load_with(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Asset, GltfError> {
    let path = path.as_ref();
    let mut warnings = Vec::new();
    let doc = Doc::load(path, options.allow_outside_paths, &mut warnings)
        .map_err(|k| GltfError::new(path, k))?;
    let parts = build_parts(&doc, options, &mut warnings).map_err(|k| GltfError::new(path, k))?;
    doc.end_import_budget();
    if parts.iter().all(Part::is_rigid) {
        warnings.push(
            "no mesh has a skin (the file has no skins or no node uses them): every mesh is rigid and will be simplified statically".into(),
        );
    }
    Ok(Asset {
        path: path.to_path_buf(),
        parts,
        warnings,
        doc,
    })
}

fn build_parts(doc: &Doc, options: &LoadOptions, warnings: &mut Vec<String>) -> KResult<Vec<Part>> {
    let root = &doc.root;
    let mut parts = Vec::with_capacity(root.meshes.len());
    for (m, mesh) in root.meshes.iter().enumerate() {
        let skinned_node = root
            .nodes
            .iter()
            .enumerate()
            .find(|(_, n)| n.mesh.map(|x| x.value()) == Some(m) && n.skin.is_some());
        let kind = match skinned_node {
            Some((node, n)) => PartKind::Skinned {
                skin: n.skin.map(|s| s.value()).unwrap_or(0),
                node,
            },
            None => PartKind::Rigid {
                node: root
                    .nodes
                    .iter()
                    .position(|n| n.mesh.map(|x| x.value()) == Some(m)),
            },
        };
        let name = mesh
            .name
            .clone()
            .or_else(|| {
                let node = match kind {
                    PartKind::Skinned { node, .. } => Some(node),
                    PartKind::Rigid { node } => node,
                };
                node.and_then(|i| root.nodes.get(i))
                    .and_then(|n| n.name.clone())
            })
            .unwrap_or_else(|| format!("mesh {m}"));
        parts.push(build_part(doc, m, name, kind, options, warnings)?);
    }
    Ok(parts)
}

/// The attribute columns a primitive has, with the accessor of each.
fn primitive_columns(prim: &json::mesh::Primitive) -> Vec<(AttributeKind, usize)> {
    let mut out = Vec::new();
    for (sem, acc) in &prim.attributes {
        let kind = match sem {
            Checked::Valid(Semantic::Normals) => AttributeKind::Normal,
            Checked::Valid(Semantic::Tangents) => AttributeKind::Tangent,
            Checked::Valid(Semantic::TexCoords(n)) => AttributeKind::TexCoord(*n),
            Checked::Valid(Semantic::Colors(n)) => AttributeKind::Color(*n),
            Checked::Valid(Semantic::Extras(s)) => AttributeKind::Custom(s.clone()),
            _ => continue,
        };
        out.push((kind, acc.value()));
    }
    for (t, target) in prim.targets.iter().flatten().enumerate() {
        if let Some(a) = target.positions {
            out.push((AttributeKind::MorphPosition(t), a.value()));
        }
        if let Some(a) = target.normals {
            out.push((AttributeKind::MorphNormal(t), a.value()));
        }
        if let Some(a) = target.tangents {
            out.push((AttributeKind::MorphTangent(t), a.value()));
        }
    }
    out
}

fn kind_width(kind: &AttributeKind, comps: usize) -> usize {
    match kind {
        AttributeKind::Normal => 3,
        AttributeKind::Tangent => 4,
        AttributeKind::TexCoord(_) => 2,
        AttributeKind::Color(_) => 4,
        AttributeKind::Custom(_) => comps,
        _ => 3,
    }
}

fn check_comps(kind: &AttributeKind, comps: usize, ctx: &str) -> KResult<()> {
    let ok = match kind {
        AttributeKind::Normal => comps == 3,
        AttributeKind::Tangent => comps == 4,
        AttributeKind::TexCoord(_) => comps == 2,
        AttributeKind::Color(_) => comps == 3 || comps == 4,
        AttributeKind::Custom(_) => (1..=16).contains(&comps),
        _ => comps == 3,
    };
    if ok {
        Ok(())
    } else {
        Err(ErrorKind::Invalid(format!(
            "{ctx}: attribute {} has {comps} components per element",
            kind.gltf_name()
        )))
    }
}

struct PrimData {
    positions: AccessorData,
    columns: Vec<(usize, AccessorData)>,
    skin_sets: Vec<(AccessorData, AccessorData)>,
    corners: Vec<u32>,
    info: PrimitiveInfo,
}

/// Reads glTF mesh `m` as one part: its bone count, the attribute layout, every primitive,
/// then the welded mesh over all of them.
fn build_part(
    doc: &Doc,
    m: usize,
    name: String,
    kind: PartKind,
    options: &LoadOptions,
    warnings: &mut Vec<String>,
) -> KResult<Part> {
    let root = &doc.root;
    let mesh = &root.meshes[m];
    let mesh_ctx = format!("mesh {m} '{name}'");
    let bone_count = part_bone_count(root, &kind, &mesh_ctx)?;
    // Points and lines are no surface to simplify; they stay in the file as they are (the
    // export keeps every primitive that is not a part's), so a file with a wireframe or a
    // point cloud beside its character is still made into LODs.
    let surfaces: Vec<usize> = (0..mesh.primitives.len())
        .filter(|&p| {
            !carried_unchanged(
                &mesh.primitives[p],
                &format!("{mesh_ctx}, primitive {p}"),
                warnings,
            )
        })
        .collect();
    let layout = mesh_layout(root, mesh, &surfaces, &mesh_ctx)?;
    let mut prims = Vec::with_capacity(surfaces.len());
    for &p in &surfaces {
        let prim = &mesh.primitives[p];
        let ctx = format!("{mesh_ctx}, primitive {p}");
        prims.push(read_primitive(
            doc, prim, p, &ctx, &layout, &kind, warnings,
        )?);
    }
    let mut welder = Welder::new(&layout, &kind, bone_count);
    let mut infos = Vec::with_capacity(prims.len());
    for (g, mut pd) in prims.into_iter().enumerate() {
        let ctx = format!("{mesh_ctx}, primitive {}", pd.info.primitive);
        let normal_col = layout
            .columns
            .iter()
            .position(|c| c.kind == AttributeKind::Normal);
        pd.info.rebuilt_normals = normal_col.and_then(|c| normal_rule(&pd, c, &layout, options));
        let stats = welder.add_primitive(g, &pd, &ctx)?;
        if stats.renormalised > 0 {
            let (v, s) = stats.worst.unwrap_or((0, 1.0));
            warnings.push(format!(
                "{ctx}: {} vertices had skin weights not summing to 1 (worst: vertex {v}, sum {s}); renormalised",
                stats.renormalised
            ));
        }
        if stats.ignored_skin {
            warnings.push(format!(
                "{ctx}: has JOINTS/WEIGHTS but no node gives the mesh a skin; imported as rigid, the skin attributes are dropped on export"
            ));
        }
        infos.push(pd.info);
    }
    if welder.duplicate > 0 {
        warnings.push(format!(
            "{mesh_ctx}: dropped {} triangles that repeat another of their primitive (same corners, same winding: drawn twice in one place, they only flicker, and would lock their edges)",
            welder.duplicate
        ));
    }
    if welder.back_to_back > 0 {
        warnings.push(format!(
            "{mesh_ctx}: {} triangles are back-to-back copies of others (double-sided geometry made by duplication): each of their edges has four triangles, which no collapse keeps a surface, so they stay as they are; one copy with a material of doubleSided: true draws both sides and simplifies",
            welder.back_to_back
        ));
    }
    let degenerate = welder.degenerate;
    if degenerate > 0 {
        warnings.push(format!(
            "{mesh_ctx}: dropped {degenerate} {} degenerate after welding",
            if degenerate == 1 {
                "triangle that is"
            } else {
                "triangles that are"
            }
        ));
    }
    let skinned = welder.finish();
    skinned
        .validate()
        .map_err(|e| ErrorKind::Invalid(format!("{mesh_ctx}: {e}")))?;
    Ok(Part {
        mesh_index: m,
        name,
        kind,
        mesh: skinned,
        layout,
        primitives: infos,
    })
}

/// The number of bones of a part: its skin's joints, or 1 for a rigid part.
fn part_bone_count(root: &json::Root, kind: &PartKind, mesh_ctx: &str) -> KResult<usize> {
    let bone_count = match *kind {
        PartKind::Skinned { skin, .. } => match root.skins.get(skin) {
            Some(s) => s.joints.len(),
            None => {
                return Err(ErrorKind::Invalid(format!(
                    "{mesh_ctx}: its node refers to skin {skin}, which does not exist"
                )))
            }
        },
        PartKind::Rigid { .. } => 1,
    };
    if bone_count == 0 {
        return Err(ErrorKind::Invalid(format!(
            "{mesh_ctx}: its skin has an empty joints array"
        )));
    }
    Ok(bone_count)
}

/// The attribute layout of a mesh: the sorted union of its primitives' columns, so that it
/// does not depend on primitive order beyond what the data says.
fn mesh_layout(
    root: &json::Root,
    mesh: &json::Mesh,
    surfaces: &[usize],
    mesh_ctx: &str,
) -> KResult<AttributeLayout> {
    let mut kinds: Vec<(AttributeKind, usize)> = Vec::new();
    for &p in surfaces {
        let prim = &mesh.primitives[p];
        let ctx = format!("{mesh_ctx}, primitive {p}");
        for (k, acc) in primitive_columns(prim) {
            let comps = match root.accessors.get(acc).map(|a| a.type_) {
                Some(Checked::Valid(t)) => t.multiplicity(),
                _ => {
                    return Err(ErrorKind::OutOfRange(format!(
                        "{ctx}: attribute {} refers to accessor {acc}, which does not exist or has an invalid type",
                        k.gltf_name()
                    )))
                }
            };
            check_comps(&k, comps, &ctx)?;
            let w = kind_width(&k, comps);
            match kinds.iter_mut().find(|(kk, _)| *kk == k) {
                Some(e) => e.1 = e.1.max(w),
                None => kinds.push((k, w)),
            }
        }
    }
    kinds.sort();
    let mut layout = AttributeLayout::default();
    for (k, w) in kinds {
        layout.columns.push(AttributeColumn {
            kind: k,
            offset: layout.dim,
            width: w,
        });
        layout.dim += w;
    }
    Ok(layout)
}

/// What welding one primitive found, for its warnings.
#[derive(Default)]
struct WeldStats {
    /// Vertices whose weights did not sum to 1.
    renormalised: usize,
    /// The vertex whose weight sum was farthest from 1, and that sum.
    worst: Option<(usize, f64)>,
    /// A rigid part's primitive had skin attributes.
    ignored_skin: bool,
}

/// The welded mesh of a part being built, primitive after primitive: glTF vertices with the
/// same position and influences become one vertex, corners of one primitive with the same
/// vertex and attribute row one wedge.
struct Welder<'a> {
    layout: &'a AttributeLayout,
    kind: &'a PartKind,
    bone_count: usize,
    positions: Vec<DVec3>,
    influences: Vec<Influences>,
    wedge_vertex: Vec<u32>,
    attr_values: Vec<f32>,
    triangles: Vec<[u32; 3]>,
    triangle_group: Vec<u32>,
    vertex_of: HashMap<VertexKey, u32>,
    wedge_of: HashMap<(u32, u32, Vec<u32>), u32>,
    /// Triangles dropped because two corners welded into one vertex.
    degenerate: usize,
    /// Triangles dropped because the same primitive already has one on the same vertices
    /// with the same winding.
    duplicate: usize,
    /// Triangles kept that are the reverse of another of the part (a double-sided copy).
    back_to_back: usize,
    /// Every triangle kept so far, by its group and its vertices rotated to start at the
    /// smallest (winding kept).
    seen: HashSet<(u32, [u32; 3])>,
    /// The same, whatever the group.
    faces: HashSet<[u32; 3]>,
    /// Scratch attribute row.
    row: Vec<f32>,
}

impl<'a> Welder<'a> {
    fn new(layout: &'a AttributeLayout, kind: &'a PartKind, bone_count: usize) -> Welder<'a> {
        Welder {
            layout,
            kind,
            bone_count,
            positions: Vec::new(),
            influences: Vec::new(),
            wedge_vertex: Vec::new(),
            attr_values: Vec::new(),
            triangles: Vec::new(),
            triangle_group: Vec::new(),
            vertex_of: HashMap::default(),
            wedge_of: HashMap::default(),
            degenerate: 0,
            duplicate: 0,
            back_to_back: 0,
            seen: Default::default(),
            faces: Default::default(),
            row: vec![0f32; layout.dim],
        }
    }

    /// Adds the triangles of primitive `pd` as triangle group `g`.
    fn add_primitive(&mut self, g: usize, pd: &PrimData, ctx: &str) -> KResult<WeldStats> {
        let mut local: Vec<u32> = vec![u32::MAX; pd.positions.count];
        let mut stats = WeldStats::default();
        for tri in pd.corners.chunks_exact(3) {
            let mut w = [0u32; 3];
            for (c, &v) in tri.iter().enumerate() {
                let v = v as usize;
                if local[v] == u32::MAX {
                    local[v] = self.add_vertex(g, pd, v, ctx, &mut stats)?;
                }
                w[c] = local[v];
            }
            let [a, b, c] = w.map(|x| self.wedge_vertex[x as usize]);
            if a == b || b == c || a == c {
                self.degenerate += 1;
                continue;
            }
            // A repeat of a triangle is drawn twice in one place and only flickers; it
            // also gives its edges four triangles, which locks them: it goes. A reversed
            // copy (double-sided geometry) is kept, and counted for the warning.
            if !self.seen.insert((g as u32, rotated([a, b, c]))) {
                self.duplicate += 1;
                continue;
            }
            self.faces.insert(rotated([a, b, c]));
            if self.faces.contains(&rotated([a, c, b])) {
                self.back_to_back += 1;
            }
            self.triangles.push(w);
            self.triangle_group.push(g as u32);
        }
        Ok(stats)
    }

    /// The wedge of glTF vertex `v` of primitive `pd` (group `g`), added if new.
    fn add_vertex(
        &mut self,
        g: usize,
        pd: &PrimData,
        v: usize,
        ctx: &str,
        stats: &mut WeldStats,
    ) -> KResult<u32> {
        let p = pd.positions.get(v);
        let pos = DVec3::new(p[0], p[1], p[2]);
        if !pos.is_finite() {
            return Err(ErrorKind::BadPosition(format!(
                "{ctx}, vertex {v}: position ({}, {}, {}) is not finite",
                p[0], p[1], p[2]
            )));
        }
        let inf = match self.kind {
            PartKind::Skinned { .. } => {
                let (inf, sum) = vertex_influences(&pd.skin_sets, v, self.bone_count, ctx)?;
                if (sum - 1.0).abs() > WEIGHT_SUM_WARN {
                    stats.renormalised += 1;
                    if stats
                        .worst
                        .is_none_or(|(_, s)| (s - 1.0).abs() < (sum - 1.0).abs())
                    {
                        stats.worst = Some((v, sum));
                    }
                }
                inf
            }
            PartKind::Rigid { .. } => {
                stats.ignored_skin |= !pd.skin_sets.is_empty();
                Influences::rigid(0)
            }
        };
        let key = vertex_key(pos, &inf);
        let (positions, influences) = (&mut self.positions, &mut self.influences);
        let vid = *self.vertex_of.entry(key).or_insert_with(|| {
            positions.push(pos);
            influences.push(inf);
            (positions.len() - 1) as u32
        });
        let row = &mut self.row;
        row.iter_mut().for_each(|x| *x = 0.0);
        for (col, data) in &pd.columns {
            let column = &self.layout.columns[*col];
            let vals = data.get(v);
            for (i, &x) in vals.iter().enumerate().take(column.width) {
                row[column.offset + i] = x as f32;
            }
            if matches!(column.kind, AttributeKind::Color(_)) && vals.len() == 3 {
                row[column.offset + 3] = 1.0;
            }
            if pd.info.rebuilt_normals.is_some() && column.kind == AttributeKind::Normal {
                row[column.offset..column.offset + column.width].fill(0.0);
            }
        }
        let wkey = (g as u32, vid, row.iter().map(|x| x.to_bits()).collect());
        let (wedge_vertex, attr_values) = (&mut self.wedge_vertex, &mut self.attr_values);
        let wid = *self.wedge_of.entry(wkey).or_insert_with(|| {
            wedge_vertex.push(vid);
            attr_values.extend_from_slice(row);
            (wedge_vertex.len() - 1) as u32
        });
        Ok(wid)
    }

    fn finish(self) -> SkinnedMesh {
        SkinnedMesh {
            positions: self.positions,
            influences: self.influences,
            bone_count: self.bone_count,
            wedge_vertex: self.wedge_vertex,
            attributes: Attributes {
                dim: self.layout.dim,
                values: self.attr_values,
            },
            triangles: self.triangles,
            triangle_group: self.triangle_group,
        }
    }
}

/// `t` rotated to start at its smallest vertex: one key per triangle and winding.
fn rotated(t: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

/// The crease angle at which the primitive's normals are rebuilt on export, or `None` to
/// carry them (see [`NormalPolicy`]).
fn normal_rule(
    pd: &PrimData,
    normal_col: usize,
    layout: &AttributeLayout,
    options: &LoadOptions,
) -> Option<f64> {
    let (_, normals) = pd.columns.iter().find(|(c, _)| *c == normal_col)?;
    let has_tangents = pd
        .columns
        .iter()
        .any(|(c, _)| layout.columns[*c].kind == AttributeKind::Tangent);
    if options.normals == NormalPolicy::Keep || has_tangents {
        return None;
    }
    if options.crease_angle.is_none() && is_flat_shaded(pd, normal_col) {
        return Some(0.0);
    }
    // Corners that share a position share a vertex here, whatever else differs, since the
    // rule smooths across UV seams and skin changes alike.
    let mut welded: HashMap<[u64; 3], u32> = HashMap::default();
    let mut positions: Vec<DVec3> = Vec::new();
    let mut vertex_of = vec![u32::MAX; pd.positions.count];
    // The glTF vertices at each welded position.
    let mut sharing: Vec<u32> = Vec::new();
    for &v in &pd.corners {
        let v = v as usize;
        if vertex_of[v] != u32::MAX {
            continue;
        }
        let p = pd.positions.get(v);
        vertex_of[v] = *welded
            .entry([p[0].to_bits(), p[1].to_bits(), p[2].to_bits()])
            .or_insert_with(|| {
                positions.push(DVec3::new(p[0], p[1], p[2]));
                sharing.push(0);
                (positions.len() - 1) as u32
            });
        sharing[vertex_of[v] as usize] += 1;
    }
    // Rebuilding only helps where a split differs in the normal alone: other splits stay
    // seams anyway. Only positions shared by several glTF vertices can have a split, so the
    // others (most of a mesh) need no key of their other attributes.
    let mut first_normal: HashMap<(u32, Vec<u64>), &[f64]> = HashMap::default();
    let mut normal_only_split = false;
    // Each glTF vertex a corner uses is looked at once: the key depends on it alone.
    for v in 0..pd.positions.count {
        if vertex_of[v] == u32::MAX || sharing[vertex_of[v] as usize] < 2 {
            continue;
        }
        let rest: Vec<u64> = pd
            .columns
            .iter()
            .filter(|(c, _)| *c != normal_col)
            .flat_map(|(_, d)| d.get(v).iter().map(|x| x.to_bits()))
            .chain(pd.skin_sets.iter().flat_map(|(j, w)| {
                j.get(v)
                    .iter()
                    .chain(w.get(v))
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            }))
            .collect();
        let n = normals.get(v);
        let seen = first_normal.entry((vertex_of[v], rest)).or_insert(n);
        if *seen != n {
            normal_only_split = true;
            break;
        }
    }
    if !normal_only_split && options.normals == NormalPolicy::Auto {
        return None;
    }
    // Triangles with two corners at one position have no face normal to judge a corner
    // by (and the welder drops them): the rule looks at the others only.
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(pd.corners.len() / 3);
    let mut input: Vec<DVec3> = Vec::with_capacity(pd.corners.len());
    for t in pd.corners.chunks_exact(3) {
        let w = [0, 1, 2].map(|k| vertex_of[t[k] as usize]);
        if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
            continue;
        }
        triangles.push(w);
        input.extend(t.iter().map(|&v| {
            let n = normals.get(v as usize);
            DVec3::new(n[0], n[1], n[2]).normalize_or_zero()
        }));
    }
    let crease = Crease::new(&positions, &triangles);
    let (angle, changed) = match options.crease_angle {
        Some(a) => (a, crease.changed_share(a, &input)),
        None => crease.fit(&input),
    };
    (options.normals == NormalPolicy::Rebuild || changed <= MAX_CHANGED_SHARE).then_some(angle)
}

/// Whether every corner normal of the primitive equals its triangle's face normal (within
/// about 1.5 degrees), i.e. the primitive is flat shaded. Degenerate triangles are ignored;
/// a primitive without a proper triangle is not flat.
fn is_flat_shaded(pd: &PrimData, normal_col: usize) -> bool {
    let Some((_, normals)) = pd.columns.iter().find(|(c, _)| *c == normal_col) else {
        return false;
    };
    let mut any = false;
    for tri in pd.corners.chunks_exact(3) {
        let p = |k: usize| {
            let q = pd.positions.get(tri[k] as usize);
            DVec3::new(q[0], q[1], q[2])
        };
        let face = (p(1) - p(0)).cross(p(2) - p(0));
        let Some(face) = face.try_normalize() else {
            continue;
        };
        for &v in tri {
            let q = normals.get(v as usize);
            let n = DVec3::new(q[0], q[1], q[2]).normalize_or_zero();
            if n.dot(face) < 0.9997 {
                return false;
            }
        }
        any = true;
    }
    any
}

/// The normalised influences of glTF vertex `v` and the raw weight sum.
fn vertex_influences(
    sets: &[(AccessorData, AccessorData)],
    v: usize,
    bone_count: usize,
    ctx: &str,
) -> KResult<(Influences, f64)> {
    let mut pairs: Vec<(u32, f64)> = Vec::with_capacity(4 * sets.len());
    for (set, (joints, weights)) in sets.iter().enumerate() {
        for (&j, &w) in joints.get(v).iter().zip(weights.get(v)) {
            if !w.is_finite() || w < 0.0 {
                return Err(ErrorKind::BadWeights(format!(
                    "{ctx}, vertex {v}: WEIGHTS_{set} has weight {w} (weights must be finite and >= 0)"
                )));
            }
            if w == 0.0 {
                continue;
            }
            if j < 0.0 || j >= bone_count as f64 || j.fract() != 0.0 {
                return Err(ErrorKind::JointOutOfRange(format!(
                    "{ctx}, vertex {v}: JOINTS_{set} refers to joint {j} with weight {w}, but the skin has {bone_count} joints"
                )));
            }
            pairs.push((j as u32, w));
        }
    }
    let inf = Influences::from_pairs(pairs);
    // `+ 0.0` turns the empty sum's -0 into 0 for the message.
    let sum = inf.sum() + 0.0;
    if sum.is_nan() || sum < WEIGHT_SUM_MIN {
        return Err(ErrorKind::BadWeights(format!(
            "{ctx}, vertex {v}: skin weights sum to {} (at least {WEIGHT_SUM_MIN:e} needed to renormalise)",
            if sum == 0.0 { "0".to_string() } else { format!("{:e}", sum as f32) }
        )));
    }
    let norm = inf.normalized().ok_or_else(|| {
        ErrorKind::BadWeights(format!("{ctx}, vertex {v}: skin weights sum to {sum}"))
    })?;
    Ok((norm, sum))
}

/// Reads one primitive: its triangles as corner lists, positions, the layout's columns it
/// has and its skin attribute sets, every accessor checked.
fn read_primitive(
    doc: &Doc,
    prim: &json::mesh::Primitive,
    p: usize,
    ctx: &str,
    layout: &AttributeLayout,
    kind: &PartKind,
    warnings: &mut Vec<String>,
) -> KResult<PrimData> {
    let mode = triangle_mode(prim, ctx, warnings)?;
    let Some(pos_acc) = prim.attributes.get(&Checked::Valid(Semantic::Positions)) else {
        return Err(ErrorKind::Invalid(format!("{ctx}: no POSITION attribute")));
    };
    let positions = doc.read_accessor(pos_acc.value(), true, &format!("{ctx}, POSITION"))?;
    if positions.comps != 3 {
        return Err(ErrorKind::Invalid(format!(
            "{ctx}: POSITION has {} components, expected VEC3",
            positions.comps
        )));
    }
    // Core glTF positions are floats; integers only with KHR_mesh_quantization. Without
    // it, integer positions are more likely float data under a wrong type than quantised
    // ones, and would be read as garbage.
    let quantized = doc
        .root
        .extensions_used
        .iter()
        .any(|e| e == "KHR_mesh_quantization");
    if positions.component_type != Some(ComponentType::F32) && !quantized {
        return Err(ErrorKind::Invalid(format!(
            "{ctx}: POSITION has component type {:?}; glTF allows other than FLOAT only with KHR_mesh_quantization, which the file does not declare in extensionsUsed",
            positions.component_type
        )));
    }
    let n = positions.count;
    if n > u32::MAX as usize / 2 {
        return Err(ErrorKind::Unsupported(format!("{ctx}: {n} vertices")));
    }

    let mut present = vec![false; layout.columns.len()];
    let mut components = vec![0usize; layout.columns.len()];
    let mut columns = Vec::new();
    for (k, acc) in primitive_columns(prim) {
        let Some(col) = layout.columns.iter().position(|c| c.kind == k) else {
            continue;
        };
        let actx = format!("{ctx}, {}", k.gltf_name());
        let data = doc.read_accessor(acc, true, &actx)?;
        check_count(&data, n, ctx, &k.gltf_name())?;
        present[col] = true;
        components[col] = data.comps;
        columns.push((col, data));
    }

    let (skin_sets, mut weight_format, joints_u16) = read_skin_sets(doc, prim, n, ctx, warnings)?;
    match kind {
        PartKind::Skinned { .. } if skin_sets.is_empty() => {
            return Err(ErrorKind::Invalid(format!(
                "{ctx}: the mesh is used with a skin but this primitive has no JOINTS_0/WEIGHTS_0"
            )))
        }
        PartKind::Rigid { .. } => weight_format = None,
        _ => {}
    }
    let indices = read_indices(doc, prim, n, ctx)?;
    let corners = triangle_corners(mode, indices, ctx, warnings);
    let info = PrimitiveInfo {
        primitive: p,
        present,
        components,
        weight_format,
        joints_u16,
        input_mode: mode.as_gl_enum(),
        input_vertices: n,
        input_triangles: corners.len() / 3,
        rebuilt_normals: None,
    };
    Ok(PrimData {
        positions,
        columns,
        skin_sets,
        corners,
        info,
    })
}

/// Whether a primitive is points or lines, which are carried into the output unchanged
/// (noted in `warnings`); an invalid mode is left to [`triangle_mode`] to refuse.
fn carried_unchanged(prim: &json::mesh::Primitive, ctx: &str, warnings: &mut Vec<String>) -> bool {
    let Checked::Valid(mode) = prim.mode else {
        return false;
    };
    let carried = matches!(
        mode,
        Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip
    );
    if carried {
        warnings.push(format!(
            "{ctx}: mode {} ({mode:?}) is carried into the output unchanged (only triangles are simplified)",
            mode.as_gl_enum()
        ));
    }
    carried
}

/// The mode of a triangle primitive (noting a Draco fallback, whose uncompressed data is
/// what is read).
fn triangle_mode(
    prim: &json::mesh::Primitive,
    ctx: &str,
    warnings: &mut Vec<String>,
) -> KResult<Mode> {
    let mode = match prim.mode {
        Checked::Valid(m) => m,
        Checked::Invalid => {
            return Err(ErrorKind::Invalid(format!("{ctx}: invalid primitive mode")))
        }
    };
    if prim
        .extensions
        .as_ref()
        .is_some_and(|e| e.others.contains_key("KHR_draco_mesh_compression"))
    {
        warnings.push(format!(
            "{ctx}: has a KHR_draco_mesh_compression fallback; the uncompressed data is used"
        ));
    }
    Ok(mode)
}

/// The JOINTS_n/WEIGHTS_n pairs of a primitive of `n` vertices, with the weight format and
/// joint width of set 0 (what export writes back).
type SkinSets = (
    Vec<(AccessorData, AccessorData)>,
    Option<WeightFormat>,
    bool,
);

fn read_skin_sets(
    doc: &Doc,
    prim: &json::mesh::Primitive,
    n: usize,
    ctx: &str,
    warnings: &mut Vec<String>,
) -> KResult<SkinSets> {
    let mut skin_sets = Vec::new();
    let mut weight_format = None;
    let mut joints_u16 = false;
    // Every set present, in order: a file that skips a number (JOINTS_2 without JOINTS_1)
    // breaks the spec, but its influences are still influences, so they are read, not lost.
    let mut sets: Vec<u32> = prim
        .attributes
        .keys()
        .filter_map(|s| match s {
            Checked::Valid(Semantic::Joints(k) | Semantic::Weights(k)) => Some(*k),
            _ => None,
        })
        .collect();
    sets.sort_unstable();
    sets.dedup();
    if sets.iter().enumerate().any(|(i, &k)| i as u32 != k) {
        warnings.push(format!(
            "{ctx}: its JOINTS_n/WEIGHTS_n sets are numbered {sets:?}, with a gap (glTF numbers them from 0 without gaps); every set is read"
        ));
    }
    for set in sets {
        let j = prim.attributes.get(&Checked::Valid(Semantic::Joints(set)));
        let w = prim.attributes.get(&Checked::Valid(Semantic::Weights(set)));
        let (j, w) = match (j, w) {
            (None, None) => continue,
            (Some(j), Some(w)) => (j.value(), w.value()),
            _ => {
                return Err(ErrorKind::Invalid(format!(
                    "{ctx}: JOINTS_{set} and WEIGHTS_{set} must come in pairs"
                )))
            }
        };
        let jd = doc.read_accessor(j, false, &format!("{ctx}, JOINTS_{set}"))?;
        let wd = doc.read_accessor(w, true, &format!("{ctx}, WEIGHTS_{set}"))?;
        check_count(&jd, n, ctx, &format!("JOINTS_{set}"))?;
        check_count(&wd, n, ctx, &format!("WEIGHTS_{set}"))?;
        if jd.comps != 4 || wd.comps != 4 {
            return Err(ErrorKind::Invalid(format!(
                "{ctx}: JOINTS_{set}/WEIGHTS_{set} must be VEC4"
            )));
        }
        if set == 0 {
            weight_format = Some(match wd.component_type {
                Some(ComponentType::U8) => WeightFormat::U8,
                Some(ComponentType::U16) => WeightFormat::U16,
                _ => WeightFormat::Float,
            });
            joints_u16 = jd.component_type != Some(ComponentType::U8);
        }
        skin_sets.push((jd, wd));
    }
    Ok((skin_sets, weight_format, joints_u16))
}

/// The primitive's indices (0..n without an index accessor), each checked against `n`.
fn read_indices(doc: &Doc, prim: &json::mesh::Primitive, n: usize, ctx: &str) -> KResult<Vec<u32>> {
    Ok(match prim.indices {
        Some(acc) => {
            let d = doc.read_accessor(acc.value(), false, &format!("{ctx}, indices"))?;
            if d.comps != 1 {
                return Err(ErrorKind::Invalid(format!("{ctx}: indices must be SCALAR")));
            }
            // The spec allows unsigned integers only; a FLOAT accessor would be truncated.
            if !matches!(
                d.component_type,
                Some(ComponentType::U8 | ComponentType::U16 | ComponentType::U32)
            ) {
                return Err(ErrorKind::Invalid(format!(
                    "{ctx}: indices have component type {:?}; glTF allows only UNSIGNED_BYTE, UNSIGNED_SHORT and UNSIGNED_INT",
                    d.component_type
                )));
            }
            let mut out = Vec::with_capacity(d.count);
            for (i, &x) in d.values.iter().enumerate() {
                if x < 0.0 || x >= n as f64 {
                    return Err(ErrorKind::OutOfRange(format!(
                        "{ctx}: index {i} is {x}, but the primitive has only {n} vertices"
                    )));
                }
                out.push(x as u32);
            }
            out
        }
        None => (0..n as u32).collect(),
    })
}

/// Three corners per triangle from the indices of a TRIANGLES, TRIANGLE_STRIP or
/// TRIANGLE_FAN primitive.
fn triangle_corners(
    mode: Mode,
    indices: Vec<u32>,
    ctx: &str,
    warnings: &mut Vec<String>,
) -> Vec<u32> {
    match mode {
        Mode::Triangles => {
            if !indices.len().is_multiple_of(3) {
                warnings.push(format!(
                    "{ctx}: {} indices is not a multiple of 3; the last {} are ignored",
                    indices.len(),
                    indices.len() % 3
                ));
            }
            let mut c = indices;
            c.truncate(c.len() / 3 * 3);
            c
        }
        // A strip (or fan) joins its runs with triangles that repeat a corner: they are
        // how the format is written, not geometry, so they go here, silently, before
        // anything (the crease rule, the welder's count of degenerate triangles) sees them.
        Mode::TriangleStrip => {
            let mut c = Vec::with_capacity(indices.len().saturating_sub(2) * 3);
            for i in 0..indices.len().saturating_sub(2) {
                // glTF 3.7.2.1: odd triangles swap their first two corners to keep winding.
                let t = if i % 2 == 0 {
                    [indices[i], indices[i + 1], indices[i + 2]]
                } else {
                    [indices[i + 1], indices[i], indices[i + 2]]
                };
                if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                    c.extend(t);
                }
            }
            c
        }
        _ => {
            let mut c = Vec::with_capacity(indices.len().saturating_sub(2) * 3);
            for i in 1..indices.len().saturating_sub(1) {
                let t = [indices[i], indices[i + 1], indices[0]];
                if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                    c.extend(t);
                }
            }
            c
        }
    }
}
