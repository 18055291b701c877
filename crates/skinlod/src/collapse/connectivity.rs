//! The welded mesh the collapses edit: wedge triangles, the vertex of each wedge, which
//! triangles are still alive and the live triangles around every vertex.

use smallvec::SmallVec;

/// A short list that stays on the stack: the triangles of an edge, the neighbours of a
/// vertex. Collapses ask for these several times each, and allocating them showed in
/// profiles of a simplification (a few per cent).
pub(super) type Small<T> = SmallVec<[T; 16]>;

/// Pairs `(wedge of the removed vertex, wedge of the kept vertex it becomes)`.
pub(super) type WedgeMap = SmallVec<[(u32, u32); 4]>;

/// Triangles of wedges over welded vertices, kept up to date as edges collapse.
pub(super) struct Connectivity {
    /// Wedge indices of every input triangle (dead ones keep their last wedges).
    pub(super) triangles: Vec<[u32; 3]>,
    /// Whether each triangle is still part of the mesh.
    pub(super) tri_alive: Vec<bool>,
    /// The welded vertex of each wedge.
    pub(super) wedge_vertex: Vec<u32>,
    /// Live triangles around each vertex.
    pub(super) vertex_tris: Vec<Vec<u32>>,
    /// The welded vertex of each corner of every live triangle (`wedge_vertex` of its
    /// `triangles`), kept with them: the topological tests of every collapse read a few
    /// hundred triangles' vertices, and one load each beats a wedge lookup per corner.
    pub(super) corners: Vec<[u32; 3]>,
}

impl Connectivity {
    /// The vertices of triangle `t`.
    pub(super) fn tri_vertices(&self, t: u32) -> [u32; 3] {
        self.corners[t as usize]
    }

    /// The wedge of live triangle `t` at vertex `v` (its first corner there), if `v` is a
    /// corner of it.
    pub(super) fn wedge_at(&self, t: u32, v: u32) -> Option<u32> {
        let corners = self.tri_vertices(t);
        (0..3)
            .find(|&k| corners[k] == v)
            .map(|k| self.triangles[t as usize][k])
    }

    /// Live triangles containing both `a` and `b`.
    pub(super) fn edge_triangles(&self, a: u32, b: u32) -> Small<u32> {
        self.vertex_tris[a as usize]
            .iter()
            .copied()
            .filter(|&t| self.tri_vertices(t).contains(&b))
            .collect()
    }

    /// The vertices that share a live triangle with `v`, sorted, each once.
    pub(super) fn neighbours(&self, v: u32) -> Small<u32> {
        let mut out: Small<u32> = Small::new();
        for &t in &self.vertex_tris[v as usize] {
            for o in self.tri_vertices(t) {
                if o != v {
                    out.push(o);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Whether edge (a, b) is a border edge or a seam edge.
    pub(super) fn is_feature_edge(&self, a: u32, b: u32) -> bool {
        let tris = self.edge_triangles(a, b);
        if tris.len() != 2 {
            return tris.len() == 1;
        }
        let wedge = |t: u32, x: u32| self.wedge_at(t, x).expect("vertex in triangle");
        wedge(tris[0], a) != wedge(tris[1], a) || wedge(tris[0], b) != wedge(tris[1], b)
    }

    /// Maps each wedge of `a` to the wedge of `b` it becomes, through `shared`, the triangles
    /// that share the edge. `None` when that map is not a total function (the collapse would
    /// cross a seam), or when the edge has no triangle.
    pub(super) fn wedge_map(&self, a: u32, b: u32, shared: &[u32]) -> Option<WedgeMap> {
        let (map, moved) = self.partial_wedge_map(a, b, shared)?;
        moved.is_empty().then_some(map)
    }

    /// [`Connectivity::wedge_map`] for priced seams: the wedges of `a` the shared triangles
    /// carry over to `b` (as pairs), and the other wedges of `a` (sorted), which move to `b`
    /// whole. `None` when a wedge would have two successors (an island torn open), or when
    /// the edge has no triangle.
    pub(super) fn partial_wedge_map(
        &self,
        a: u32,
        b: u32,
        shared: &[u32],
    ) -> Option<(WedgeMap, SmallVec<[u32; 4]>)> {
        if shared.is_empty() {
            return None;
        }
        let mut map = WedgeMap::new();
        for &t in shared {
            let wa = self.wedge_at(t, a)?;
            let wb = self.wedge_at(t, b)?;
            match map.iter().find(|m| m.0 == wa) {
                Some(m) if m.1 != wb => return None,
                Some(_) => {}
                None => map.push((wa, wb)),
            }
        }
        let mut moved: SmallVec<[u32; 4]> = SmallVec::new();
        for &t in &self.vertex_tris[a as usize] {
            let wa = self.wedge_at(t, a)?;
            if !map.iter().any(|m| m.0 == wa) && !moved.contains(&wa) {
                moved.push(wa);
            }
        }
        moved.sort_unstable();
        Some((map, moved))
    }

    /// All live edges, each once, in a deterministic order.
    pub(super) fn all_edges(&self, live_triangles: usize) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(live_triangles * 3 / 2);
        for t in 0..self.triangles.len() {
            if !self.tri_alive[t] {
                continue;
            }
            let v = self.tri_vertices(t as u32);
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b)));
            }
        }
        edges.sort_unstable();
        edges.dedup();
        edges
    }
}
