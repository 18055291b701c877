//! Meshes that share a border, welded into one so that they are simplified together.
//!
//! Files often split one surface into several meshes, typically one per material (a hand in
//! two colours, a head and its face plate). Simplified one by one, each mesh collapses its side
//! of the shared border on its own: the two sides stop matching and the LOD opens cracks along
//! every such border. Welded into one mesh, the shared border becomes a border between triangle
//! groups, which the simplifier treats as a seam: its vertices stay shared and move only along
//! it, so both sides keep meeting in every pose.
//!
//! Vertices are welded across meshes when their rest positions and skin weights are bitwise
//! equal (the test the glTF importer uses within a mesh); a vertex whose weights differ from
//! its neighbour's across the border is not the same point in motion and stays separate.

use crate::mesh::{Attributes, Influences, SkinnedMesh};
use crate::Error;
use glam::DVec3;
use rustc_hash::FxHashMap as HashMap;
use std::ops::Range;

/// Several meshes of one skeleton welded into one, with the triangle groups of each.
#[derive(Clone, Debug, PartialEq)]
pub struct JoinedMesh {
    /// The welded mesh. Mesh `i`'s group `g` is group `groups[i].start + g` here.
    pub mesh: SkinnedMesh,
    /// The range of groups of each input mesh, in input order.
    pub groups: Vec<Range<u32>>,
}

/// Bit pattern of a rest position and its weights: equal keys are one vertex, here and in
/// the glTF importer's welding within a mesh.
pub type VertexKey = ([u64; 3], Vec<(u32, u64)>);

/// The [`VertexKey`] of a vertex at `position` with `influences`.
pub fn vertex_key(position: DVec3, influences: &Influences) -> VertexKey {
    (
        position.to_array().map(f64::to_bits),
        influences
            .0
            .iter()
            .map(|&(b, w)| (b, w.to_bits()))
            .collect(),
    )
}

fn key(mesh: &SkinnedMesh, v: usize) -> VertexKey {
    vertex_key(mesh.positions[v], &mesh.influences[v])
}

impl JoinedMesh {
    /// Welds `meshes` into one. They must share the bone numbering (`bone_count`) and the
    /// attribute layout (`attributes.dim`); each keeps its own wedges and triangle groups, so
    /// attributes are never interpolated across meshes. Two vertices of the same input mesh are
    /// never merged, even where they coincide: that mesh had them apart on purpose.
    pub fn new(meshes: &[&SkinnedMesh]) -> Result<JoinedMesh, Error> {
        let Some(first) = meshes.first() else {
            return Err(Error::InvalidMesh("no meshes to join".into()));
        };
        let (bones, dim) = (first.bone_count, first.attributes.dim);
        let mut out = SkinnedMesh {
            bone_count: bones,
            attributes: Attributes {
                dim,
                values: Vec::new(),
            },
            ..SkinnedMesh::default()
        };
        let mut groups = Vec::with_capacity(meshes.len());
        // Joined vertex of each key, with the last input mesh that used it.
        let mut welded: HashMap<VertexKey, (u32, usize)> = HashMap::default();
        for (i, m) in meshes.iter().enumerate() {
            if m.bone_count != bones || m.attributes.dim != dim {
                return Err(Error::InvalidMesh(format!(
                    "mesh {i} has {} bones and {} attribute values per wedge, mesh 0 has {bones} and {dim}: only meshes of one skeleton and one layout are joined",
                    m.bone_count, m.attributes.dim
                )));
            }
            let vertex: Vec<u32> = (0..m.positions.len())
                .map(|v| {
                    let k = key(m, v);
                    match welded.get_mut(&k) {
                        Some(entry) if entry.1 != i => {
                            entry.1 = i;
                            entry.0
                        }
                        found => {
                            let id = out.positions.len() as u32;
                            out.positions.push(m.positions[v]);
                            out.influences.push(m.influences[v].clone());
                            // A coincident vertex of the same mesh stays apart; the key keeps
                            // pointing at the first one, which later meshes weld to.
                            if found.is_none() {
                                welded.insert(k, (id, i));
                            }
                            id
                        }
                    }
                })
                .collect();
            let wedge0 = out.wedge_vertex.len() as u32;
            out.wedge_vertex
                .extend(m.wedge_vertex.iter().map(|&v| vertex[v as usize]));
            out.attributes
                .values
                .extend_from_slice(&m.attributes.values);
            let group0 = groups.last().map_or(0, |r: &Range<u32>| r.end);
            let count = m.triangle_group.iter().max().map_or(0, |&g| g + 1);
            out.triangles
                .extend(m.triangles.iter().map(|t| t.map(|w| w + wedge0)));
            out.triangle_group
                .extend(m.triangle_group.iter().map(|&g| g + group0));
            groups.push(group0..group0 + count);
        }
        Ok(JoinedMesh { mesh: out, groups })
    }

    /// The triangles of each input mesh in `lod` (a simplification of [`JoinedMesh::mesh`],
    /// which keeps triangle groups), as one compact mesh per input with its own group numbers.
    pub fn split(&self, lod: &SkinnedMesh) -> Vec<SkinnedMesh> {
        self.groups
            .iter()
            .map(|r| {
                let mut m = lod.groups(r.clone());
                m.triangle_group.iter_mut().for_each(|g| *g -= r.start);
                m
            })
            .collect()
    }
}

/// Which meshes of a list have vertices in common (bitwise equal rest position and weights),
/// as pairs `(i, j)`, `i < j`, in increasing order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Contacts {
    /// Pairs that meet: welded together they stay a manifold (no edge used by more than two
    /// of their triangles), as two pieces of one surface do. The candidates for
    /// [`JoinedMesh::new`]; whether two may be joined (one skeleton, one coordinate frame) is
    /// the caller's call.
    pub meeting: Vec<(usize, usize)>,
    /// Pairs that overlap rather than meet, such as a surface and its double-sided copy:
    /// welded, their common edges would have three or more triangles and no vertex there
    /// could move. They are not to be joined, also not through a third mesh.
    pub overlapping: Vec<(usize, usize)>,
}

/// The most meshes one vertex may be shared by and still pair them up as candidates to
/// weld. A surface cut into pieces has a handful of pieces at any vertex; hundreds of meshes
/// piled on one point (10,000 one-triangle meshes sharing one set of positions) are no
/// surface, and pairing them would take time and memory quadratic in their number. Such a
/// vertex is not a reason to weld (the meshes may still meet elsewhere).
pub const MAX_MESHES_AT_A_VERTEX: usize = 64;

/// What welding looks at: every vertex's id (equal [`VertexKey`]s, one id), the candidate
/// pairs (meshes with a vertex in common, in increasing order), and each mesh's triangles
/// per edge.
struct Shared {
    pairs: Vec<(usize, usize)>,
    edge_use: Vec<HashMap<(u32, u32), u32>>,
}

fn shared(meshes: &[&SkinnedMesh]) -> Shared {
    let mut ids: HashMap<VertexKey, u32> = HashMap::default();
    let mut owners: Vec<Vec<usize>> = Vec::new();
    let vertex_ids: Vec<Vec<u32>> = meshes
        .iter()
        .enumerate()
        .map(|(j, m)| {
            (0..m.positions.len())
                .map(|v| {
                    let next = ids.len() as u32;
                    let id = *ids.entry(key(m, v)).or_insert(next);
                    if id == next {
                        owners.push(Vec::new());
                    }
                    let list = &mut owners[id as usize];
                    if list.last() != Some(&j) {
                        list.push(j);
                    }
                    id
                })
                .collect()
        })
        .collect();
    let mut pairs: Vec<(usize, usize)> = owners
        .iter()
        .filter(|list| list.len() <= MAX_MESHES_AT_A_VERTEX)
        .flat_map(|list| {
            list.iter()
                .enumerate()
                .flat_map(move |(k, &i)| list[k + 1..].iter().map(move |&j| (i, j)))
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    let edge_use = meshes
        .iter()
        .zip(&vertex_ids)
        .map(|(m, ids)| {
            let mut count = HashMap::default();
            for t in 0..m.triangle_count() {
                let v = m.triangle_vertices(t).map(|x| ids[x as usize]);
                for k in 0..3 {
                    let (a, b) = (v[k], v[(k + 1) % 3]);
                    *count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                }
            }
            count
        })
        .collect();
    Shared { pairs, edge_use }
}

/// Whether welding two surfaces with these triangles per edge keeps every edge at two
/// triangles or fewer (the smaller map is looked up in the larger).
fn stays_manifold(a: &HashMap<(u32, u32), u32>, b: &HashMap<(u32, u32), u32>) -> bool {
    let (small, large) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    small
        .iter()
        .all(|(e, &n)| large.get(e).is_none_or(|&m| m + n <= 2))
}

/// The [`Contacts`] of `meshes` (vertices shared by more than [`MAX_MESHES_AT_A_VERTEX`]
/// meshes make no pairs).
pub fn contacts(meshes: &[&SkinnedMesh]) -> Contacts {
    let Shared { pairs, edge_use } = shared(meshes);
    let (meeting, overlapping) = pairs
        .into_iter()
        .partition(|&(i, j)| stays_manifold(&edge_use[i], &edge_use[j]));
    Contacts {
        meeting,
        overlapping,
    }
}

/// The groups of `meshes` to weld: the [`contacts`] candidates, in increasing order, merge
/// two groups when `joinable(i, j)` (the caller's rule: one skeleton, one frame) and the
/// welded group stays a manifold, counted over the whole group, not the pair alone (three
/// copies of one triangle meet pairwise, yet would put three triangles on each edge). Every
/// mesh is in one group; groups list their meshes in increasing order and are ordered by
/// their first. Near linear in the meshes: each merge looks up the smaller group's edges in
/// the larger's.
pub fn weld_groups(
    meshes: &[&SkinnedMesh],
    mut joinable: impl FnMut(usize, usize) -> bool,
) -> Vec<Vec<usize>> {
    let Shared { pairs, edge_use } = shared(meshes);
    let n = meshes.len();
    // Group of each mesh (its representative), and each group's members and edge use.
    let mut group: Vec<usize> = (0..n).collect();
    let mut members: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
    let mut edges = edge_use;
    for (i, j) in pairs {
        let (gi, gj) = (group[i], group[j]);
        if gi == gj || !joinable(i, j) {
            continue;
        }
        let (big, small) = if members[gi].len() >= members[gj].len() {
            (gi, gj)
        } else {
            (gj, gi)
        };
        if !stays_manifold(&edges[small], &edges[big]) {
            continue;
        }
        let moved = std::mem::take(&mut members[small]);
        for &m in &moved {
            group[m] = big;
        }
        members[big].extend(moved);
        let gone = std::mem::take(&mut edges[small]);
        for (e, c) in gone {
            *edges[big].entry(e).or_insert(0) += c;
        }
    }
    let mut out: Vec<Vec<usize>> = members.into_iter().filter(|m| !m.is_empty()).collect();
    for m in &mut out {
        m.sort_unstable();
    }
    out.sort_unstable();
    out
}
