//! Vertex normals rebuilt from the geometry by the crease-angle rule ("auto smooth").
//!
//! Low-poly and hard-surface characters split a vertex into several glTF vertices wherever
//! two faces meet at a hard edge, and often nowhere else. Kept as wedges, those splits
//! would make nearly every vertex a seam junction that the simplifier may not move, so the
//! mesh could barely be reduced (RobotExpressive's hands stopped at 40% of their
//! triangles). When the input's normals are what the crease rule gives anyway, the
//! importer drops them, the simplifier sees one smooth surface, and export rebuilds the
//! normals of the simplified triangles with the same rule, which is what DCC tools and
//! Simplygon's "hard edge angle" do.

use glam::DVec3;
use rayon::prelude::*;

/// The crease angles (degrees) tried when inferring a primitive's rule from its normals.
const CANDIDATE_ANGLES: [f64; 20] = [
    0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0,
    80.0, 85.0, 90.0, 180.0,
];
/// A corner whose rebuilt normal is further than this from the input's counts as changed.
pub(crate) const CHANGED_DEGREES: f64 = 10.0;
/// The automatic rule rebuilds normals only if at most this share of corners changes.
pub(crate) const MAX_CHANGED_SHARE: f64 = 0.05;

/// Smoothing groups and normals of one triangle set; built once, evaluated at any angle.
pub(crate) struct Crease {
    /// Unit face normal per triangle (zero for a degenerate triangle).
    face: Vec<DVec3>,
    /// Interior angle at each corner (`3 * t + k`), the weight of the face in the corner's
    /// vertex normal.
    angle: Vec<f64>,
    /// Manifold edges as the two pairs of corners (one pair per end vertex) that would be
    /// joined, and the cosine between the two faces' normals.
    joins: Vec<([u32; 2], [u32; 2], f64)>,
}

impl Crease {
    /// Prepares `triangles` (indices into `positions`; a triangle with a repeated index is
    /// degenerate and contributes nothing).
    pub(crate) fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let mut face = Vec::with_capacity(triangles.len());
        let mut angle = Vec::with_capacity(3 * triangles.len());
        for t in triangles {
            let p = t.map(|v| positions[v as usize]);
            face.push((p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero());
            for k in 0..3 {
                let a = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                let b = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                angle.push(a.dot(b).clamp(-1.0, 1.0).acos());
            }
        }
        // Sorting the half-edges by their vertex pair finds each edge's faces without a
        // hash map, in an order that depends only on the input.
        let mut half: Vec<(u32, u32, u32)> = Vec::with_capacity(3 * triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if a != b {
                    half.push((a.min(b), a.max(b), (3 * t + k) as u32));
                }
            }
        }
        half.sort_unstable();
        let mut joins = Vec::new();
        let mut i = 0;
        while i < half.len() {
            let mut j = i + 1;
            while j < half.len() && half[j].0 == half[i].0 && half[j].1 == half[i].1 {
                j += 1;
            }
            if j - i == 2 {
                let corner_of = |c: u32, v: u32| -> u32 {
                    let t = (c / 3) as usize;
                    let k = triangles[t].iter().position(|&x| x == v).unwrap_or(0);
                    (3 * t + k) as u32
                };
                let (c0, c1) = (half[i].2, half[i + 1].2);
                let (a, b) = (half[i].0, half[i].1);
                let cos = face[(c0 / 3) as usize].dot(face[(c1 / 3) as usize]);
                joins.push((
                    [corner_of(c0, a), corner_of(c1, a)],
                    [corner_of(c0, b), corner_of(c1, b)],
                    cos,
                ));
            }
            i = j;
        }
        Crease { face, angle, joins }
    }

    /// Unit normal per corner (`3 * t + k`) when faces meeting at more than `degrees` are
    /// split (0 gives face normals; 180 or more smooths every manifold edge). Non-manifold
    /// edges and borders always split. A corner whose group has no area gets zero.
    pub(crate) fn normals(&self, degrees: f64) -> Vec<DVec3> {
        let n = self.angle.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let up = parent[parent[i as usize] as usize];
                parent[i as usize] = up;
                i = up;
            }
            i
        }
        let min_cos = degrees.to_radians().cos();
        for &(pa, pb, cos) in &self.joins {
            if degrees >= 180.0 || cos > min_cos {
                for [x, y] in [pa, pb] {
                    let (rx, ry) = (find(&mut parent, x), find(&mut parent, y));
                    // The smaller root wins, so groups do not depend on the join order.
                    let (lo, hi) = (rx.min(ry), rx.max(ry));
                    parent[hi as usize] = lo;
                }
            }
        }
        let mut sum = vec![DVec3::ZERO; n];
        for c in 0..n {
            let r = find(&mut parent, c as u32) as usize;
            sum[r] += self.face[c / 3] * self.angle[c];
        }
        (0..n)
            .map(|c| sum[find(&mut parent, c as u32) as usize].normalize_or_zero())
            .collect()
    }

    /// How far the rule at `degrees` is from `input` (unit normal per corner): the number
    /// of corners off by more than [`CHANGED_DEGREES`], the mean of `1 - cos`, and the
    /// number of corners compared (those of triangles with area).
    fn distance(&self, degrees: f64, input: &[DVec3]) -> (usize, f64, usize) {
        let limit = CHANGED_DEGREES.to_radians().cos();
        let mut changed = 0;
        let mut sum = 0.0;
        let mut counted = 0;
        for (c, (n, m)) in self.normals(degrees).iter().zip(input).enumerate() {
            // A triangle without area is never seen, whatever its normals say.
            if self.face[c / 3] == DVec3::ZERO {
                continue;
            }
            counted += 1;
            let cos = n.dot(*m);
            changed += usize::from(cos < limit);
            sum += 1.0 - cos;
        }
        (changed, sum / counted.max(1) as f64, counted)
    }

    /// The share of corners the rule at `degrees` changes by more than
    /// [`CHANGED_DEGREES`] from `input`.
    pub(crate) fn changed_share(&self, degrees: f64, input: &[DVec3]) -> f64 {
        let (changed, _, counted) = self.distance(degrees, input);
        changed as f64 / counted.max(1) as f64
    }

    /// The crease angle that best reproduces `input` (unit normal per corner) and the share
    /// of corners it changes by more than [`CHANGED_DEGREES`]. Among equally good angles
    /// the middle one is taken, so that the rule keeps working when simplification changes
    /// the dihedral angles a little.
    pub(crate) fn fit(&self, input: &[DVec3]) -> (f64, f64) {
        // The candidates are independent passes over the mesh (a tenth of the load time
        // of a 28,000-triangle file when run one after the other).
        let scores: Vec<(usize, f64, usize)> = CANDIDATE_ANGLES
            .par_iter()
            .map(|&a| self.distance(a, input))
            .collect();
        let best_changed = scores.iter().map(|s| s.0).min().unwrap_or(0);
        let best_mean = scores
            .iter()
            .filter(|s| s.0 == best_changed)
            .map(|s| s.1)
            .fold(f64::INFINITY, f64::min);
        let ties: Vec<f64> = CANDIDATE_ANGLES
            .iter()
            .zip(&scores)
            .filter(|(_, s)| s.0 == best_changed && s.1 <= best_mean + 1e-4)
            .map(|(&a, _)| a)
            .collect();
        let angle = ties[ties.len() / 2];
        let counted = scores.first().map_or(0, |s| s.2);
        (angle, best_changed as f64 / counted.max(1) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube as 12 triangles on 8 shared vertices.
    fn cube() -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p = (0..8)
            .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (p, t)
    }

    #[test]
    fn cube_is_faceted_below_ninety_degrees_and_round_above() {
        let (p, t) = cube();
        let c = Crease::new(&p, &t);
        let sharp = c.normals(45.0);
        for (i, n) in sharp.iter().enumerate() {
            assert!(
                (n.dot(c.face[i / 3]) - 1.0).abs() < 1e-12,
                "corner {i}: {n}"
            );
        }
        // Smoothing all edges gives the corner-angle-weighted normal: the cube diagonal.
        for (i, n) in c.normals(180.0).iter().enumerate() {
            let v = p[t[i / 3][i % 3] as usize];
            let diag = (v - DVec3::splat(0.5)).normalize();
            assert!(
                (n.dot(diag) - 1.0).abs() < 1e-12,
                "corner {i}: {n} vs {diag}"
            );
        }
    }

    #[test]
    fn fit_recovers_the_rule_that_made_the_normals() {
        let (p, t) = cube();
        let c = Crease::new(&p, &t);
        let (angle, changed) = c.fit(&c.normals(30.0));
        assert!(angle < 90.0, "{angle}");
        assert_eq!(changed, 0.0);
        let (angle, changed) = c.fit(&c.normals(180.0));
        assert!(angle >= 90.0, "{angle}");
        assert_eq!(changed, 0.0);
    }

    #[test]
    fn borders_and_degenerate_triangles_do_not_join_or_weigh() {
        let p = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(2.0, 0.0, 0.0),
        ];
        // Two triangles on edge 1-2 at 90 degrees, plus a degenerate one (1, 4 and 0 are
        // collinear) that shares vertex 1 but must not tilt its normal.
        let t = vec![[0, 1, 2], [1, 3, 2], [0, 1, 4]];
        let c = Crease::new(&p, &t);
        let n = c.normals(180.0);
        let f0 = c.face[0];
        let f1 = c.face[1];
        // Vertex 0 touches only triangle 0 (and the degenerate one): its own face normal.
        assert!((n[0].dot(f0) - 1.0).abs() < 1e-12);
        // Vertex 1 on the shared edge: the angle-weighted mean of the two faces.
        let expect = (f0 * c.angle[1] + f1 * c.angle[3]).normalize();
        assert!(
            (n[1].dot(expect) - 1.0).abs() < 1e-12,
            "{} vs {expect}",
            n[1]
        );
        // The degenerate triangle's corner takes its group's normal, or none if alone.
        assert!((n[6].dot(f0) - 1.0).abs() < 1e-12);
        assert_eq!(c.normals(45.0)[6], DVec3::ZERO);
    }
}
