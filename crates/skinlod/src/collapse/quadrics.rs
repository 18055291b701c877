//! The quadric `Q_v^j` of every vertex `v` in every fit pose `j`: area-weighted face
//! quadrics, a faint point quadric that regularises flat regions, and constraint planes along
//! borders and seams.

use super::connectivity::Connectivity;
use crate::quadric::Quadric;
use glam::DVec3;
use rayon::prelude::*;

/// How the quadrics are weighted, from [`super::SimplifyOptions`].
pub(super) struct QuadricWeights {
    /// Weight of the vertex regularisation (0 disables it).
    pub(super) regularize: f64,
    /// Weight of border and seam constraint planes (0 or less disables them).
    pub(super) border: f64,
}

/// `quadrics[v * J + j]` for the `J` fit poses, from the posed positions `posed[v * J + j]`.
pub(super) fn vertex_quadrics(
    conn: &Connectivity,
    posed: &[DVec3],
    j: usize,
    weights: &QuadricWeights,
) -> Vec<Quadric> {
    let nv = conn.vertex_tris.len();
    let mut quadrics = vec![Quadric::default(); nv * j];
    let area = add_face_quadrics(&mut quadrics, conn, posed, j);
    if weights.regularize > 0.0 {
        add_vertex_regularization(&mut quadrics, posed, &area, j, weights.regularize);
    }
    // `!(w <= 0)` rather than `w > 0`: a NaN weight adds (NaN) planes, as it always has.
    if !(weights.border <= 0.0) {
        add_constraint_planes(&mut quadrics, conn, posed, j, weights.border);
    }
    quadrics
}

/// Adds every live triangle's quadric, in every pose, to its three vertices, and returns a
/// third of each vertex's triangles' area summed over the poses.
///
/// In parallel over vertices, each vertex summing its own triangles in increasing order
/// (`vertex_tris` is sorted when the engine starts), so the sums are the same whatever the
/// thread count. A triangle's quadric is computed once for each of its corners rather than
/// stored: a table of them, one per triangle and pose, was the largest allocation of the
/// whole simplification (88 bytes x triangles x poses: 1.5 GB for a million triangles in 16
/// poses, twice that while it was collected).
fn add_face_quadrics(
    quadrics: &mut [Quadric],
    conn: &Connectivity,
    posed: &[DVec3],
    j: usize,
) -> Vec<f64> {
    let mut area = vec![0.0f64; conn.vertex_tris.len()];
    if j == 0 {
        return area;
    }
    quadrics
        .par_chunks_mut(j)
        .zip(area.par_iter_mut())
        .enumerate()
        .for_each(|(v, (qv, av))| {
            let tris = &conn.vertex_tris[v];
            debug_assert!(tris.windows(2).all(|w| w[0] < w[1]), "sorted triangles");
            for &t in tris {
                let tv = conn.tri_vertices(t);
                for (pj, q) in qv.iter_mut().enumerate() {
                    let p = |k: usize| posed[tv[k] as usize * j + pj];
                    let face = Quadric::from_triangle(p(0), p(1), p(2));
                    *q += face;
                    *av += face.weight / 3.0;
                }
            }
        });
    area
}

/// Vertex regularisation: a faint point quadric at every vertex's own position, weighted by a
/// third of its triangles' area (`area`, summed over the poses). On flat or ruled regions the
/// plane quadrics are zero or singular and every collapse ties; this term then prefers
/// merging nearby vertices with small areas, which keeps triangles evenly sized instead of
/// growing fans (and keeps the position solve well posed). Below a deviation of about
/// sqrt(regularize) times the edge length it is negligible next to the plane error.
fn add_vertex_regularization(
    quadrics: &mut [Quadric],
    posed: &[DVec3],
    area: &[f64],
    j: usize,
    regularize: f64,
) {
    for (v, &a) in area.iter().enumerate() {
        let w = regularize * a / j as f64;
        for pj in 0..j {
            let p = posed[v * j + pj];
            let q = &mut quadrics[v * j + pj];
            for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                let mut pq = Quadric::from_plane(axis, -axis.dot(p), w);
                // The point term must not count as surface in the error bound.
                pq.weight = 0.0;
                *q += pq;
            }
        }
    }
}

/// How much of a constraint plane the edge `k` of live triangle `t` gets: the whole of
/// `border_weight` on a border, half on each side of a seam, `None` inside a wedge fan or on
/// a non-manifold edge.
fn constraint_factor(conn: &Connectivity, t: usize, k: usize, border_weight: f64) -> Option<f64> {
    let v = conn.tri_vertices(t as u32);
    let w = conn.triangles[t];
    let (a, b) = (v[k], v[(k + 1) % 3]);
    let (wa, wb) = (w[k], w[(k + 1) % 3]);
    let others = conn.edge_triangles(a, b);
    match others.len() {
        1 => Some(border_weight),
        2 => {
            let o = if others[0] == t as u32 {
                others[1]
            } else {
                others[0]
            };
            let ow = conn.triangles[o as usize];
            let ov = conn.tri_vertices(o);
            let same = |x: u32, wx: u32| (0..3).any(|i| ov[i] == x && ow[i] == wx);
            if same(a, wa) && same(b, wb) {
                return None;
            }
            // Each side of a seam adds half of the plane.
            Some(0.5 * border_weight)
        }
        _ => None,
    }
}

/// Constraint planes: through a border or seam edge, perpendicular to its triangle, so moving
/// the edge sideways costs as much as it would if the surface continued.
fn add_constraint_planes(
    quadrics: &mut [Quadric],
    conn: &Connectivity,
    posed: &[DVec3],
    j: usize,
    border_weight: f64,
) {
    for t in 0..conn.triangles.len() {
        if !conn.tri_alive[t] {
            continue;
        }
        let v = conn.tri_vertices(t as u32);
        for k in 0..3 {
            let Some(factor) = constraint_factor(conn, t, k, border_weight) else {
                continue;
            };
            let (a, b) = (v[k], v[(k + 1) % 3]);
            for pj in 0..j {
                let p0 = posed[a as usize * j + pj];
                let p1 = posed[b as usize * j + pj];
                let p2 = posed[v[(k + 2) % 3] as usize * j + pj];
                let e = p1 - p0;
                let n = e.cross(p2 - p0);
                let m = e.cross(n);
                let len = m.length();
                if !(len > 0.0) {
                    continue;
                }
                let m = m / len;
                let q = Quadric::from_plane(m, -m.dot(p0), factor * e.length_squared());
                quadrics[a as usize * j + pj] += q;
                quadrics[b as usize * j + pj] += q;
            }
        }
    }
}
