//! Vertex kinds, and the rules of which kinds may collapse onto which.
//!
//! A vertex is *interior*, or *constrained* when it lies on a border edge (one triangle) or on
//! an attribute seam (its triangles use more than one wedge; material borders are seams because
//! groups never share wedges). The rules, as in meshoptimizer:
//!
//! * interior + interior: free placement;
//! * interior + constrained: the merged vertex stays exactly at the constrained one;
//! * constrained + constrained: only along a border or seam edge, and the merged vertex stays
//!   on that edge (so borders and seams move only along themselves); otherwise refused.
//!
//! Vertices where the surface is not a manifold are *locked*: no rule is safe there.
//!
//! With seams priced ([`crate::Seams::Price`]) two constrained vertices may also collapse
//! across the surface (the merged vertex at the kept one), and both directions of such an
//! edge and of a feature edge are candidates: removing a seam junction, not only the plain
//! seam vertex beside it, is then possible, and the engine keeps the cheaper direction.
//! Along a seam edge the merged vertex then stays at the kept endpoint too (along a border
//! it may still go anywhere on the edge), so the LOD's seams stay inscribed in the input's.
//!
//! Wedges are mapped through the triangles that share the edge: each wedge of the removed
//! vertex must map to exactly one wedge of the kept vertex
//! ([`Connectivity::wedge_map`]). With kept seams that rule alone forbids collapsing across a
//! seam and locks seam junctions; with priced seams the other wedges move whole
//! ([`Connectivity::partial_wedge_map`]). Either way no triangle ever straddles a seam.

use super::connectivity::Connectivity;
use crate::solve::Placement;
use rayon::prelude::*;

/// What a vertex's neighbourhood allows a collapse to do with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum VertexKind {
    /// Inside a single-wedge fan: free to move.
    Interior,
    /// On a border edge or an attribute seam: moves only along it.
    Constrained,
    /// On a non-manifold edge, or where more than two border edges meet: never collapses.
    Locked,
}

/// How an edge `{x, y}` may collapse, by the kinds of its endpoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rule {
    /// Not at all.
    Refuse,
    /// Either way: the higher index is removed (a fixed choice, for determinism), the merged
    /// vertex goes anywhere.
    Free,
    /// `y` is removed, the merged vertex stays exactly at `x`.
    OntoX,
    /// `x` is removed, the merged vertex stays exactly at `y`.
    OntoY,
    /// Only along a border or seam edge: the higher index is removed, the merged vertex stays
    /// on the edge.
    AlongFeatureEdge,
}

/// `RULES[kind of x][kind of y]`, the rules of the module doc as a table.
#[rustfmt::skip]
const RULES: [[Rule; 3]; 3] = {
    use Rule::*;
    [
        // y: Interior  Constrained        Locked
        [Free,          OntoY,             Refuse], // x: Interior
        [OntoX,         AlongFeatureEdge,  Refuse], // x: Constrained
        [Refuse,        Refuse,            Refuse], // x: Locked
    ]
};

/// The rule for an edge whose endpoints have kinds `x` and `y`.
fn rule(x: VertexKind, y: VertexKind) -> Rule {
    RULES[x as usize][y as usize]
}

/// Decides the direction and placement of the collapse of edge `{x, y}`: `Some((remove,
/// keep, placement))`, or `None` when the kinds forbid it.
pub(super) fn collapse_direction(
    kinds: &[VertexKind],
    conn: &Connectivity,
    x: u32,
    y: u32,
) -> Option<(u32, u32, Placement)> {
    match rule(kinds[x as usize], kinds[y as usize]) {
        Rule::Refuse => None,
        Rule::Free => Some((x.max(y), x.min(y), Placement::Free)),
        Rule::OntoX => Some((y, x, Placement::AtKept)),
        Rule::OntoY => Some((x, y, Placement::AtKept)),
        Rule::AlongFeatureEdge => {
            conn.is_feature_edge(x, y)
                .then_some((x.max(y), x.min(y), Placement::Segment))
        }
    }
}

/// [`collapse_direction`] when seams are priced: up to two `(remove, keep, placement)`
/// candidates (see the module doc), the one the unpriced rules give first.
pub(super) fn priced_directions(
    kinds: &[VertexKind],
    conn: &Connectivity,
    x: u32,
    y: u32,
) -> [Option<(u32, u32, Placement)>; 2] {
    let (lo, hi) = (x.min(y), x.max(y));
    match rule(kinds[x as usize], kinds[y as usize]) {
        Rule::AlongFeatureEdge => {
            // Along a border the merged vertex may go anywhere on the edge; along a seam, and
            // across the surface, it stays at the kept endpoint (both directions are tried): a
            // vertex placed inside a seam edge would lie on the chord of the original's seam
            // curve, and the strip between chord and curve would take the other island's
            // texture, while at an endpoint the seam stays inscribed in the original's.
            let placement = if conn.edge_triangles(x, y).len() == 1 {
                Placement::Segment
            } else {
                Placement::AtKept
            };
            [Some((hi, lo, placement)), Some((lo, hi, placement))]
        }
        _ => [collapse_direction(kinds, conn, x, y), None],
    }
}

/// Whether the kinds let edge `{x, y}` collapse in some direction ([`collapse_direction`],
/// or with priced seams [`priced_directions`]): what a queue entry made before solving must
/// know.
pub(super) fn may_collapse(
    kinds: &[VertexKind],
    conn: &Connectivity,
    x: u32,
    y: u32,
    seams: crate::Seams,
) -> bool {
    match seams {
        crate::Seams::Keep => collapse_direction(kinds, conn, x, y).is_some(),
        crate::Seams::Price => priced_directions(kinds, conn, x, y)
            .iter()
            .any(Option::is_some),
    }
}

/// The kind of every vertex of a fresh mesh.
pub(super) fn classify_all(conn: &Connectivity) -> Vec<VertexKind> {
    let locked = nonmanifold_vertices(conn);
    (0..conn.vertex_tris.len() as u32)
        .into_par_iter()
        .map(|v| {
            if locked[v as usize] {
                VertexKind::Locked
            } else {
                free_kind(conn, v)
            }
        })
        .collect()
}

/// The kind of `v` after the triangles around it changed: a locked vertex stays locked
/// (collapses never touch it), the others are classified again.
pub(super) fn reclassify(kinds: &mut [VertexKind], conn: &Connectivity, v: u32) {
    let k = &mut kinds[v as usize];
    if *k != VertexKind::Locked {
        *k = free_kind(conn, v);
    }
}

/// Vertices where the surface is not a manifold: on edges of three or more triangles, or
/// where more than two border edges meet.
fn nonmanifold_vertices(conn: &Connectivity) -> Vec<bool> {
    let nv = conn.vertex_tris.len();
    let mut locked = vec![false; nv];
    let live: Vec<[u32; 3]> = (0..conn.triangles.len())
        .filter(|&t| conn.tri_alive[t])
        .map(|t| conn.tri_vertices(t as u32))
        .collect();
    let counts = crate::topology::edge_counts(&live);
    let mut border_edges = vec![0u32; nv];
    let mut keys: Vec<_> = counts.into_iter().collect();
    keys.sort_unstable();
    for ((a, b), n) in keys {
        if n > 2 {
            locked[a as usize] = true;
            locked[b as usize] = true;
        } else if n == 1 {
            border_edges[a as usize] += 1;
            border_edges[b as usize] += 1;
        }
    }
    for (v, &n) in border_edges.iter().enumerate() {
        if n > 2 {
            locked[v] = true;
        }
    }
    locked
}

/// [`VertexKind::Constrained`] when `v` lies on a border edge or an attribute seam, else
/// [`VertexKind::Interior`].
fn free_kind(conn: &Connectivity, v: u32) -> VertexKind {
    if on_seam(conn, v) || on_border(conn, v) {
        VertexKind::Constrained
    } else {
        VertexKind::Interior
    }
}

/// Whether the triangles around `v` use more than one of its wedges.
fn on_seam(conn: &Connectivity, v: u32) -> bool {
    let mut first_wedge = None;
    for &t in &conn.vertex_tris[v as usize] {
        let (w, corners) = (conn.triangles[t as usize], conn.tri_vertices(t));
        for k in 0..3 {
            if corners[k] == v {
                match first_wedge {
                    None => first_wedge = Some(w[k]),
                    Some(f) if f != w[k] => return true,
                    _ => {}
                }
            }
        }
    }
    false
}

/// Whether some edge `(v, o)` has a single triangle, i.e. `o` appears once around `v`.
fn on_border(conn: &Connectivity, v: u32) -> bool {
    let tris = &conn.vertex_tris[v as usize];
    let mut others: super::connectivity::Small<u32> = Default::default();
    for &t in tris {
        others.extend(conn.tri_vertices(t).into_iter().filter(|&o| o != v));
    }
    others.sort_unstable();
    let mut i = 0;
    while i < others.len() {
        let mut j = i + 1;
        while j < others.len() && others[j] == others[i] {
            j += 1;
        }
        if j - i == 1 {
            return true;
        }
        i = j;
    }
    false
}
