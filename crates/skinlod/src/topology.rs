//! Edge topology: which edges are borders, which are non-manifold, and whether a triangle
//! soup is a manifold surface. Used to classify vertices before simplification and by tests
//! to check that simplification keeps manifold input manifold.
//!
//! Public for [`manifold_report`] only: the engine tests (and any caller) check with it that
//! a LOD of a manifold mesh is still manifold.

use rustc_hash::FxHashMap as HashMap;

/// Counts the triangles around every undirected edge `(min, max)` of vertex-index triangles.
pub(crate) fn edge_counts(triangles: &[[u32; 3]]) -> HashMap<(u32, u32), u32> {
    let mut m = HashMap::with_capacity_and_hasher(triangles.len() * 3 / 2 + 1, Default::default());
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *m.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    m
}

/// What [`manifold_report`] found.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ManifoldReport {
    /// Edges shared by more than two triangles.
    pub nonmanifold_edges: usize,
    /// Edges whose two triangles traverse them in the same direction (inconsistent winding).
    pub misoriented_edges: usize,
    /// Vertices whose triangles do not form a single fan (bow-ties).
    pub nonmanifold_vertices: usize,
    /// Triangles with a repeated vertex index.
    pub degenerate_triangles: usize,
    /// Border (single-triangle) edges.
    pub border_edges: usize,
}

impl ManifoldReport {
    /// True when the surface is an oriented 2-manifold, possibly with borders.
    pub fn is_manifold(&self) -> bool {
        self.nonmanifold_edges == 0
            && self.misoriented_edges == 0
            && self.nonmanifold_vertices == 0
            && self.degenerate_triangles == 0
    }
}

/// Checks vertex-index triangles for manifoldness: every edge in at most two triangles with
/// opposite directions, and the triangles around every vertex connected through its edges.
pub fn manifold_report(triangles: &[[u32; 3]]) -> ManifoldReport {
    let mut r = ManifoldReport::default();
    let mut directed: HashMap<(u32, u32), u32> = HashMap::default();
    let mut around: HashMap<u32, Vec<usize>> = HashMap::default();
    for (ti, t) in triangles.iter().enumerate() {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            r.degenerate_triangles += 1;
            continue;
        }
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            around.entry(t[k]).or_default().push(ti);
        }
    }
    for (&(a, b), &n) in &directed {
        let back = directed.get(&(b, a)).copied().unwrap_or(0);
        if a < b || back == 0 {
            let total = n + back;
            if total > 2 {
                r.nonmanifold_edges += 1;
            } else if n > 1 {
                r.misoriented_edges += 1;
            } else if total == 1 {
                r.border_edges += 1;
            }
        }
    }
    for (&v, tris) in &around {
        // Union-find over the triangles of v, joined when they share an edge through v.
        let mut parent: Vec<usize> = (0..tris.len()).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        let mut by_other: HashMap<u32, usize> = HashMap::default();
        for (k, &ti) in tris.iter().enumerate() {
            for &o in &triangles[ti] {
                if o == v {
                    continue;
                }
                if let Some(&prev) = by_other.get(&o) {
                    let (x, y) = (find(&mut parent, prev), find(&mut parent, k));
                    parent[x] = y;
                } else {
                    by_other.insert(o, k);
                }
            }
        }
        let roots = (0..tris.len())
            .filter(|&k| find(&mut parent, k) == k)
            .count();
        if roots > 1 {
            r.nonmanifold_vertices += 1;
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_is_closed_manifold() {
        let t = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
        let r = manifold_report(&t);
        assert!(r.is_manifold(), "{r:?}");
        assert_eq!(r.border_edges, 0);
    }

    #[test]
    fn detects_fins_bowties_and_flips() {
        let fin = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        assert!(manifold_report(&fin).nonmanifold_edges > 0);
        let bowtie = [[0, 1, 2], [0, 3, 4]];
        assert_eq!(manifold_report(&bowtie).nonmanifold_vertices, 1);
        let flipped = [[0, 1, 2], [0, 1, 3]];
        assert_eq!(manifold_report(&flipped).misoriented_edges, 1);
    }
}
