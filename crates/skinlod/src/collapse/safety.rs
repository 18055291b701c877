//! The checks a collapse must pass before it is applied, each a named function: no part
//! and no triangle group vanishes, the link condition holds, no face is duplicated, and no triangle flips or
//! degenerates in the bind pose or any fit pose.

use super::connectivity::Small;
use super::engine::{Collapse, Engine};
use glam::DVec3;

impl Engine {
    /// Whether the collapse `c`, which removes the triangles `shared` of its edge, keeps the
    /// mesh a valid LOD: see the module doc.
    pub(super) fn is_safe(&self, c: &Collapse, shared: &[u32]) -> bool {
        !self.budget.empties_a_part(shared)
            && !self.budget.empties_a_group(shared)
            && self.link_condition(c.remove, c.keep, shared)
            && !self.creates_duplicate_face(c.remove, c.keep)
            && self.keeps_orientations(c)
    }

    /// The link condition of edge `(a, b)` with triangles `shared`: the vertices both
    /// endpoints see are exactly the opposite corners of the edge's triangles. Otherwise the
    /// collapse would pinch the surface into a non-manifold one.
    fn link_condition(&self, a: u32, b: u32, shared: &[u32]) -> bool {
        let na = self.conn.neighbours(a);
        let nb = self.conn.neighbours(b);
        let mut opposite: Small<u32> = shared
            .iter()
            .flat_map(|&t| self.conn.tri_vertices(t))
            .filter(|&o| o != a && o != b)
            .collect();
        opposite.sort_unstable();
        opposite.dedup();
        let common = na.iter().filter(|x| nb.binary_search(x).is_ok()).count();
        common == opposite.len()
    }

    /// Whether some surviving triangle of `a`, with `a` replaced by `b`, would have the same
    /// corners as a triangle of `b`.
    fn creates_duplicate_face(&self, a: u32, b: u32) -> bool {
        let mut seen: Small<[u32; 3]> = Small::new();
        for &t in &self.conn.vertex_tris[a as usize] {
            let tv = self.conn.tri_vertices(t);
            if tv.contains(&b) {
                continue;
            }
            let mut key = tv.map(|x| if x == a { b } else { x });
            key.sort_unstable();
            seen.push(key);
        }
        self.conn.vertex_tris[b as usize].iter().any(|&t| {
            let mut key = self.conn.tri_vertices(t);
            if key.contains(&a) {
                return false;
            }
            key.sort_unstable();
            seen.contains(&key)
        })
    }

    /// Whether every surviving triangle around the edge keeps its orientation when the
    /// removed vertex moves onto the kept one and that moves to the candidate, in the bind
    /// pose and in every fit pose.
    ///
    /// In the bind pose, near-flips are refused too (the normal turning by more than about 78
    /// degrees), as rest-pose simplifiers do to keep triangles well shaped. In the example
    /// poses, only true flips and slivers are: near joints a triangle legitimately turns a
    /// lot, and a stricter test there leaves the pose-aware methods too few legal collapses
    /// near the end of a simplification.
    fn keeps_orientations(&self, c: &Collapse) -> bool {
        let (a, b) = (c.remove, c.keep);
        let j = self.poses.len();
        let new_posed: Small<DVec3> = self
            .poses
            .iter()
            .map(|p| p.skin_point(c.candidate.position, &c.candidate.weights))
            .collect();
        let at = |x: u32, moved: DVec3, old: DVec3| if x == b { moved } else { old };
        [a, b].iter().all(|&v| {
            self.conn.vertex_tris[v as usize].iter().all(|&t| {
                let tv = self.conn.tri_vertices(t);
                if tv.contains(&a) && tv.contains(&b) {
                    return true;
                }
                let nv = tv.map(|x| if x == a { b } else { x });
                let rest_old = tv.map(|x| self.positions[x as usize]);
                let rest_new = nv.map(|x| at(x, c.candidate.position, self.positions[x as usize]));
                keeps_orientation(rest_old, rest_new, 0.2)
                    && (0..j).all(|pj| {
                        let posed = |x: u32| self.posed[x as usize * j + pj];
                        let old = tv.map(posed);
                        let new = nv.map(|x| at(x, new_posed[pj], posed(x)));
                        does_not_flip(old, new)
                    })
            })
        })
    }
}

/// Whether a triangle moved from `old` to `new` corners keeps its orientation: the normal
/// turns by less than `acos(min_cos)` and the area does not vanish. A degenerate `old`
/// triangle has no orientation to keep.
fn keeps_orientation(old: [DVec3; 3], new: [DVec3; 3], min_cos: f64) -> bool {
    let n0 = (old[1] - old[0]).cross(old[2] - old[0]);
    let n1 = (new[1] - new[0]).cross(new[2] - new[0]);
    let (l0, l1) = (n0.length(), n1.length());
    if l0 == 0.0 {
        return true;
    }
    n0.dot(n1) > min_cos * l0 * l1 && l1 > 1e-12 * l0
}

/// [`keeps_orientation`] with `min_cos` 0, the test of every fit pose (most of a collapse's
/// checks), without its square roots: the normal turns by less than 90 degrees and the
/// squared area does not vanish relative to the old one (`1e-24`, the square of
/// `keeps_orientation`'s `1e-12`). Non-finite normals are refused, as there.
fn does_not_flip(old: [DVec3; 3], new: [DVec3; 3]) -> bool {
    let n0 = (old[1] - old[0]).cross(old[2] - old[0]);
    let n1 = (new[1] - new[0]).cross(new[2] - new[0]);
    let (s0, s1) = (n0.length_squared(), n1.length_squared());
    if s0 == 0.0 {
        return true;
    }
    n0.dot(n1) > 0.0 && s0.is_finite() && s1.is_finite() && s1 > 1e-24 * s0
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn corner() -> impl Strategy<Value = DVec3> {
        prop::array::uniform3(-10.0f64..10.0).prop_map(DVec3::from)
    }

    proptest! {
        /// The pose test without square roots decides as the general one with `min_cos` 0,
        /// also for slivers near its area threshold and for flat old triangles.
        #[test]
        fn does_not_flip_matches_keeps_orientation(
            old in prop::array::uniform3(corner()),
            new in prop::array::uniform3(corner()),
            squash in prop::sample::select(vec![1.0, 1e-5, 1e-11, 1e-12, 1e-13, 0.0]),
        ) {
            // `squash` flattens the new triangle towards its first edge, across the threshold.
            let mut new = new;
            let e = new[1] - new[0];
            let foot = new[0] + e * ((new[2] - new[0]).dot(e) / e.length_squared().max(1e-300));
            new[2] = foot + (new[2] - foot) * squash;
            prop_assert_eq!(does_not_flip(old, new), keeps_orientation(old, new, 0.0));
            prop_assert_eq!(does_not_flip(old, old), keeps_orientation(old, old, 0.0));
        }
    }

    #[test]
    fn flips_and_degenerate_triangles() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let flipped = [DVec3::ZERO, DVec3::Y, DVec3::X];
        let flat = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        assert!(does_not_flip(t, t));
        assert!(!does_not_flip(t, flipped));
        assert!(!does_not_flip(t, flat));
        assert!(
            does_not_flip(flat, flipped),
            "a flat old triangle has nothing to keep"
        );
        let huge = [DVec3::ZERO, DVec3::X * 1e200, DVec3::Y * 1e200];
        assert_eq!(does_not_flip(t, huge), keeps_orientation(t, huge, 0.0));
    }
}
