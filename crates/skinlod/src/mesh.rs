//! The skinned mesh the simplifier works on.
//!
//! Geometry is split in two levels, as in meshoptimizer and most game pipelines:
//!
//! * a **vertex** is a point of the surface: a rest (bind-space) position and its skin weights.
//!   Topology (edges, the link condition, collapses) is defined on vertices.
//! * a **wedge** is a render vertex: one vertex plus one set of attributes (normal, UVs, colours,
//!   morph deltas, ...). Triangles index wedges. Where a vertex has more than one wedge, the
//!   surface has an attribute seam there (a UV island border, a hard normal edge, or the border
//!   between two materials, since wedges are never shared between material groups).
//!
//! A mesh without attributes simply has one wedge per vertex.

use glam::DVec3;

/// Skin weights of one vertex: `(bone, weight)` pairs sorted by bone index, weights > 0.
///
/// This is the sparse form of the row `alpha_i` of method.md: bones that are not listed have
/// weight zero. The simplifier keeps the invariant "sorted, positive, sums to one".
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Influences(pub Vec<(u32, f64)>);

impl Influences {
    /// A single bone with weight one (a rigid vertex).
    pub fn rigid(bone: u32) -> Self {
        Influences(vec![(bone, 1.0)])
    }

    /// Builds influences from arbitrary `(bone, weight)` pairs: merges duplicate bones, drops
    /// zero weights and sorts by bone. Does not normalise (see [`Influences::normalized`]).
    pub fn from_pairs(pairs: impl IntoIterator<Item = (u32, f64)>) -> Self {
        let mut v: Vec<(u32, f64)> = pairs.into_iter().filter(|p| p.1 != 0.0).collect();
        v.sort_by_key(|p| p.0);
        let mut out: Vec<(u32, f64)> = Vec::with_capacity(v.len());
        for (b, w) in v {
            match out.last_mut() {
                Some(last) if last.0 == b => last.1 += w,
                _ => out.push((b, w)),
            }
        }
        out.retain(|p| p.1 != 0.0);
        Influences(out)
    }

    /// The same influences scaled to sum to one. Returns `None` when the sum is not positive
    /// and finite, since such weights cannot be repaired without guessing.
    pub fn normalized(&self) -> Option<Self> {
        let s = self.sum();
        if !(s.is_finite() && s > 0.0) {
            return None;
        }
        Some(Influences(
            self.0.iter().map(|&(b, w)| (b, w / s)).collect(),
        ))
    }

    /// Sum of the weights (one for valid skin weights).
    pub fn sum(&self) -> f64 {
        self.0.iter().map(|p| p.1).sum()
    }

    /// Weight of `bone` (zero when absent).
    pub fn weight(&self, bone: u32) -> f64 {
        match self.0.binary_search_by_key(&bone, |p| p.0) {
            Ok(i) => self.0[i].1,
            Err(_) => 0.0,
        }
    }

    /// Number of bones with nonzero weight.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// True when no bone influences the vertex (invalid for a skinned vertex).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Linear interpolation `(1 - t) * self + t * other`, merged over the union of bones.
    pub fn lerp(&self, other: &Influences, t: f64) -> Influences {
        let mut out = Vec::with_capacity(self.0.len() + other.0.len());
        let (mut i, mut j) = (0, 0);
        while i < self.0.len() || j < other.0.len() {
            let a = self.0.get(i).copied();
            let b = other.0.get(j).copied();
            match (a, b) {
                (Some(a), Some(b)) if a.0 == b.0 => {
                    out.push((a.0, (1.0 - t) * a.1 + t * b.1));
                    i += 1;
                    j += 1;
                }
                (Some(a), Some(b)) if a.0 < b.0 => {
                    out.push((a.0, (1.0 - t) * a.1));
                    i += 1;
                }
                (Some(a), None) => {
                    out.push((a.0, (1.0 - t) * a.1));
                    i += 1;
                }
                (_, Some(b)) => {
                    out.push((b.0, t * b.1));
                    j += 1;
                }
                (None, None) => unreachable!(),
            }
        }
        out.retain(|p| p.1 > 0.0);
        Influences(out)
    }
}

/// Per-wedge attributes as a dense `count x dim` matrix of `f32`, interpolated linearly when
/// edges collapse. What the columns mean (normal, UV, colour, morph delta) is the caller's
/// business; the simplifier only needs them to be linear quantities.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Attributes {
    /// Number of `f32` values per wedge.
    pub dim: usize,
    /// `dim` values per wedge, wedge-major.
    pub values: Vec<f32>,
}

impl Attributes {
    /// The attribute row of wedge `w`.
    pub fn row(&self, w: usize) -> &[f32] {
        &self.values[w * self.dim..(w + 1) * self.dim]
    }
}

/// A skinned triangle mesh in bind space: the input and output of the simplifier.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinnedMesh {
    /// Rest (bind-space) position of each vertex.
    pub positions: Vec<DVec3>,
    /// Skin weights of each vertex (same length as `positions`).
    pub influences: Vec<Influences>,
    /// Number of bones the weights may refer to (length of every pose's matrix list).
    pub bone_count: usize,
    /// The vertex of each wedge.
    pub wedge_vertex: Vec<u32>,
    /// Attributes of each wedge (may have `dim == 0`).
    pub attributes: Attributes,
    /// Triangles as three wedge indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Group of each triangle (material or glTF primitive). Collapses never merge groups:
    /// wedges of different groups are different wedges, so group borders behave as seams.
    pub triangle_group: Vec<u32>,
}

impl SkinnedMesh {
    /// Builds a mesh with one wedge per vertex, no attributes and a single group, which is the
    /// common case for procedural models and tests.
    pub fn from_vertices(
        positions: Vec<DVec3>,
        influences: Vec<Influences>,
        bone_count: usize,
        triangles: Vec<[u32; 3]>,
    ) -> Self {
        let n = positions.len() as u32;
        let t = triangles.len();
        SkinnedMesh {
            positions,
            influences,
            bone_count,
            wedge_vertex: (0..n).collect(),
            attributes: Attributes::default(),
            triangles,
            triangle_group: vec![0; t],
        }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The three vertex indices of triangle `t`.
    pub fn triangle_vertices(&self, t: usize) -> [u32; 3] {
        let w = self.triangles[t];
        [
            self.wedge_vertex[w[0] as usize],
            self.wedge_vertex[w[1] as usize],
            self.wedge_vertex[w[2] as usize],
        ]
    }

    /// The triangles of group `g` alone, as a compact mesh (vertices and wedges they do not
    /// use dropped, the group kept): per-material or per-primitive reports measure a group
    /// of the original against the same group of its LOD.
    pub fn group(&self, g: u32) -> SkinnedMesh {
        self.groups(g..g + 1)
    }

    /// [`SkinnedMesh::group`] for the groups in `range` together (group numbers kept): one
    /// mesh of a [`crate::join::JoinedMesh`], or one part of a mesh simplified in parts.
    pub fn groups(&self, range: std::ops::Range<u32>) -> SkinnedMesh {
        self.arrays()
            .compact(|t| range.contains(&self.triangle_group[t]))
    }

    /// The mesh's arrays as the borrowed view compaction works on.
    pub(crate) fn arrays(&self) -> MeshArrays<'_> {
        MeshArrays {
            positions: &self.positions,
            influences: &self.influences,
            wedge_vertex: &self.wedge_vertex,
            attribute_dim: self.attributes.dim,
            attributes: &self.attributes.values,
            triangles: &self.triangles,
            triangle_group: &self.triangle_group,
            bone_count: self.bone_count,
        }
    }

    /// Triangles as vertex triples (wedges resolved), e.g. for posing and distance queries.
    pub fn vertex_triangles(&self) -> Vec<[u32; 3]> {
        (0..self.triangles.len())
            .map(|t| self.triangle_vertices(t))
            .collect()
    }

    /// Largest number of nonzero influences on any vertex.
    pub fn max_influences(&self) -> usize {
        self.influences.iter().map(|i| i.len()).max().unwrap_or(0)
    }

    /// Checks the invariants the simplifier relies on and reports the first violation with the
    /// element it concerns. Callers that import data (glTF) should call this and show the error.
    pub fn validate(&self) -> Result<(), crate::Error> {
        use crate::Error::InvalidMesh as E;
        if self.influences.len() != self.positions.len() {
            return Err(E(format!(
                "{} vertices but {} influence lists",
                self.positions.len(),
                self.influences.len()
            )));
        }
        if self.triangle_group.len() != self.triangles.len() {
            return Err(E(format!(
                "{} triangles but {} triangle groups",
                self.triangles.len(),
                self.triangle_group.len()
            )));
        }
        if self.attributes.values.len() != self.attributes.dim * self.wedge_vertex.len() {
            return Err(E(format!(
                "attributes hold {} values, expected {} wedges x {}",
                self.attributes.values.len(),
                self.wedge_vertex.len(),
                self.attributes.dim
            )));
        }
        for (i, p) in self.positions.iter().enumerate() {
            if !p.is_finite() {
                return Err(E(format!("vertex {i} has a non-finite position {p}")));
            }
        }
        for (i, inf) in self.influences.iter().enumerate() {
            if inf.is_empty() {
                return Err(E(format!("vertex {i} has no skin weights")));
            }
            let mut prev: Option<u32> = None;
            for &(b, w) in &inf.0 {
                if b as usize >= self.bone_count {
                    return Err(E(format!(
                        "vertex {i} refers to bone {b}, but there are {} bones",
                        self.bone_count
                    )));
                }
                if !(w.is_finite() && w > 0.0) {
                    return Err(E(format!("vertex {i} has weight {w} on bone {b}")));
                }
                if prev.is_some_and(|p| p >= b) {
                    return Err(E(format!("vertex {i} lists its bones out of order")));
                }
                prev = Some(b);
            }
            let s = inf.sum();
            if (s - 1.0).abs() > 1e-4 {
                return Err(E(format!(
                    "vertex {i} has skin weights summing to {s}, not 1"
                )));
            }
        }
        for (w, &v) in self.wedge_vertex.iter().enumerate() {
            if v as usize >= self.positions.len() {
                return Err(E(format!("wedge {w} refers to missing vertex {v}")));
            }
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            for &w in tri {
                if w as usize >= self.wedge_vertex.len() {
                    return Err(E(format!("triangle {t} refers to missing wedge {w}")));
                }
            }
        }
        Ok(())
    }
}

/// The arrays of a mesh, borrowed: the simplifier's working state is laid out differently from
/// [`SkinnedMesh`] (flat attributes, dead triangles), and both compact through this one view.
pub(crate) struct MeshArrays<'a> {
    pub positions: &'a [DVec3],
    pub influences: &'a [Influences],
    pub wedge_vertex: &'a [u32],
    pub attribute_dim: usize,
    /// `attribute_dim` values per wedge.
    pub attributes: &'a [f32],
    pub triangles: &'a [[u32; 3]],
    pub triangle_group: &'a [u32],
    pub bone_count: usize,
}

impl MeshArrays<'_> {
    /// The triangles for which `keep` holds, as a mesh of only the vertices and wedges they
    /// use, numbered in order of first use (so the result depends only on the kept triangles
    /// and their order, never on what was dropped).
    pub(crate) fn compact(&self, keep: impl Fn(usize) -> bool) -> SkinnedMesh {
        let d = self.attribute_dim;
        let mut vmap = vec![u32::MAX; self.positions.len()];
        let mut wmap = vec![u32::MAX; self.wedge_vertex.len()];
        let mut out = SkinnedMesh {
            bone_count: self.bone_count,
            attributes: Attributes {
                dim: d,
                values: Vec::new(),
            },
            ..Default::default()
        };
        for (t, tri) in self.triangles.iter().enumerate() {
            if !keep(t) {
                continue;
            }
            let mut nt = [0u32; 3];
            for (k, &w) in tri.iter().enumerate() {
                let w = w as usize;
                if wmap[w] == u32::MAX {
                    let v = self.wedge_vertex[w] as usize;
                    if vmap[v] == u32::MAX {
                        vmap[v] = out.positions.len() as u32;
                        out.positions.push(self.positions[v]);
                        out.influences.push(self.influences[v].clone());
                    }
                    wmap[w] = out.wedge_vertex.len() as u32;
                    out.wedge_vertex.push(vmap[v]);
                    out.attributes
                        .values
                        .extend_from_slice(&self.attributes[w * d..(w + 1) * d]);
                }
                nt[k] = wmap[w];
            }
            out.triangles.push(nt);
            out.triangle_group.push(self.triangle_group[t]);
        }
        out
    }
}
