//! A bounding-volume hierarchy over a surface's triangles, for the nearest-triangle queries
//! every distance of this module, the refit ([`crate::refit`]) and the texture measure
//! ([`super::texcoord`]) are made of.
//!
//! Half of the CPU time of `skinlod simplify` on a dense file is spent here, in queries that
//! almost always arrive with a tight bound: a hint triangle (the previous sample's nearest, or
//! the same sample's nearest in another pose) whose distance is usually the answer, so the
//! search only has to prove that no other triangle is nearer. A binary tree spends most of
//! such a query descending from the root, two boxes per level; this one is four wide, with
//! up to four triangles per leaf, so a query over 60,000 triangles crosses about 7 levels
//! instead of 16 and tests a level's four boxes in one pass over a node's structure-of-arrays
//! bounds, which the compiler vectorises. A leaf's triangles are stored as their corners, in
//! tree order, so that a leaf reads one contiguous run.
//!
//! The tree is built top-down with binned surface-area splits on the triangles' centroids,
//! and `TriangleTree::refit` moves its boxes to new positions of the same triangles (a
//! posed copy of the same mesh) without changing its structure: skinning moves limbs as
//! wholes, so the rest pose's tree stays a good one. Boxes only prune; every answer is the
//! exact minimum over all triangles, so figures do not depend on the tree's shape (up to
//! which of two triangles at exactly the same distance is reported).

use glam::DVec3;
use smallvec::SmallVec;
use std::sync::Arc;

/// Children per node.
const WIDTH: usize = 4;
/// Most triangles in a leaf.
const LEAF_SIZE: usize = 4;
/// Bins of the surface-area split.
const BINS: usize = 16;

/// Four children's boxes, axis by axis, and what each child is.
#[derive(Clone, Debug)]
struct Node {
    /// Lower corner per axis, per child (`+inf` for an empty child).
    lo: [[f64; WIDTH]; 3],
    /// Upper corner per axis, per child (`-inf` for an empty child).
    hi: [[f64; WIDTH]; 3],
    /// A node's index (`count == 0`) or a leaf's first slot (`count > 0`); `u32::MAX` for an
    /// empty child.
    child: [u32; WIDTH],
    /// Triangles in the leaf, 0 for a node or an empty child.
    count: [u8; WIDTH],
}

impl Node {
    const EMPTY: Node = Node {
        lo: [[f64::INFINITY; WIDTH]; 3],
        hi: [[f64::NEG_INFINITY; WIDTH]; 3],
        child: [u32::MAX; WIDTH],
        count: [0; WIDTH],
    };

    /// Squared distance from `p` to each child's box (infinite for an empty child).
    #[inline]
    fn box_squared(&self, p: DVec3) -> [f64; WIDTH] {
        let mut d2 = [0.0; WIDTH];
        for (axis, c) in [p.x, p.y, p.z].into_iter().enumerate() {
            for (l, d) in d2.iter_mut().enumerate() {
                // Plain comparisons rather than `f64::max`, whose NaN handling keeps the loop
                // from vectorising; boxes and points are finite here.
                let below = self.lo[axis][l] - c;
                let above = c - self.hi[axis][l];
                let g = if below > above { below } else { above };
                let g = if g > 0.0 { g } else { 0.0 };
                *d += g * g;
            }
        }
        d2
    }

    /// The union of the four children's boxes.
    fn bounds(&self) -> (DVec3, DVec3) {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for axis in 0..3 {
            for l in 0..WIDTH {
                lo[axis] = lo[axis].min(self.lo[axis][l]);
                hi[axis] = hi[axis].max(self.hi[axis][l]);
            }
        }
        (DVec3::from(lo), DVec3::from(hi))
    }

    fn set_box(&mut self, lane: usize, (lo, hi): (DVec3, DVec3)) {
        for (axis, (l, h)) in [(lo.x, hi.x), (lo.y, hi.y), (lo.z, hi.z)]
            .into_iter()
            .enumerate()
        {
            self.lo[axis][lane] = l;
            self.hi[axis][lane] = h;
        }
    }
}

/// A four-wide BVH over triangles, answering which triangle is nearest to a point (see the
/// module docs).
#[derive(Clone, Debug)]
pub(crate) struct TriangleTree {
    /// Node 0 is the root; a node's children come after it, so a reverse pass refits.
    nodes: Vec<Node>,
    /// The corners of the triangle in each slot (tree order).
    corners: Vec<[DVec3; 3]>,
    /// What a refit keeps, shared by every posed copy.
    shape: Arc<Shape>,
}

/// The part of a [`TriangleTree`] that does not depend on the positions.
#[derive(Debug)]
struct Shape {
    /// The triangle (index into the list the tree was built from) in each slot.
    ids: Vec<u32>,
    /// The slot of each triangle.
    slot_of: Vec<u32>,
    /// The triangles the tree was built from, in their order.
    triangles: Vec<[u32; 3]>,
}

impl TriangleTree {
    /// A tree over `triangles` (vertex indices into `positions`, all in range, the vertices
    /// they use finite); `None` when there is no triangle.
    pub(crate) fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Option<TriangleTree> {
        if triangles.is_empty() {
            return None;
        }
        let corners: Vec<[DVec3; 3]> = triangles
            .iter()
            .map(|t| t.map(|v| positions[v as usize]))
            .collect();
        let boxes: Vec<(DVec3, DVec3)> = corners.iter().map(corner_bounds).collect();
        let centroids: Vec<DVec3> = boxes.iter().map(|(lo, hi)| (*lo + *hi) * 0.5).collect();
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let mut nodes = Vec::with_capacity(triangles.len() / 6 + 1);
        let mut build = Build {
            boxes: &boxes,
            centroids: &centroids,
            nodes: &mut nodes,
        };
        build.node(&mut order, 0);
        let mut slot_of = vec![0; triangles.len()];
        for (slot, &t) in order.iter().enumerate() {
            slot_of[t as usize] = slot as u32;
        }
        let mut tree = TriangleTree {
            nodes,
            corners: Vec::new(),
            shape: Arc::new(Shape {
                ids: order,
                slot_of,
                triangles: triangles.to_vec(),
            }),
        };
        tree.refit(positions);
        Some(tree)
    }

    /// This tree moved to new `positions` of the same triangles (see
    /// [`TriangleTree::refit`]), sharing its structure instead of copying it.
    pub(crate) fn reposed(&self, positions: &[DVec3]) -> TriangleTree {
        let mut tree = TriangleTree {
            nodes: self.nodes.clone(),
            corners: Vec::new(),
            shape: Arc::clone(&self.shape),
        };
        tree.refit(positions);
        tree
    }

    /// The triangles the tree was built from.
    pub(crate) fn triangles(&self) -> &[[u32; 3]] {
        &self.shape.triangles
    }

    /// Moves the tree to new `positions` of the same triangles (same indices, all in range,
    /// the vertices they use finite), keeping its structure.
    pub(crate) fn refit(&mut self, positions: &[DVec3]) {
        let shape = &self.shape;
        self.corners.clear();
        self.corners.extend(
            shape
                .ids
                .iter()
                .map(|&t| shape.triangles[t as usize].map(|v| positions[v as usize])),
        );
        for i in (0..self.nodes.len()).rev() {
            let (head, tail) = self.nodes.split_at_mut(i + 1);
            let node = &mut head[i];
            for lane in 0..WIDTH {
                let (child, count) = (node.child[lane], node.count[lane] as usize);
                if child == u32::MAX {
                    continue;
                }
                let bounds = if count > 0 {
                    let run = &self.corners[child as usize..child as usize + count];
                    run.iter()
                        .map(corner_bounds)
                        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
                        .expect("a leaf has a triangle")
                } else {
                    tail[child as usize - i - 1].bounds()
                };
                node.set_box(lane, bounds);
            }
        }
    }

    /// The corners of triangle `t` (an index into the list the tree was built from).
    #[inline]
    pub(crate) fn corners(&self, t: u32) -> [DVec3; 3] {
        self.corners[self.shape.slot_of[t as usize] as usize]
    }

    /// The number of triangles.
    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.shape.ids.len()
    }

    /// The triangle nearest to `p` and its squared distance, if one is nearer than
    /// `sqrt(max_squared)`; of two at the same distance, the first found. `p` must be finite.
    /// `known`, a triangle whose `squared` distance the caller has (the hint that set
    /// `max_squared`), is not measured again: the same answer, one exact test fewer.
    pub(crate) fn nearest(
        &self,
        p: DVec3,
        max_squared: f64,
        known: Option<(u32, f64)>,
        squared: impl Fn(DVec3, &[DVec3; 3]) -> f64,
    ) -> Option<(u32, f64)> {
        let mut best = max_squared;
        let mut best_slot = u32::MAX;
        let (known_slot, known_squared) = match known {
            Some((t, d2)) => (self.shape.slot_of[t as usize], d2),
            None => (u32::MAX, f64::NAN),
        };
        let mut stack: SmallVec<[(u32, f64); 64]> = SmallVec::new();
        let mut node = 0u32;
        loop {
            let n = &self.nodes[node as usize];
            let d2 = n.box_squared(p);
            // Leaves first, so that their triangles tighten the bound the nodes are tested
            // against; then the nearest node next, the others onto the stack.
            let mut near = [(u32::MAX, f64::INFINITY); WIDTH];
            let mut k = 0;
            for lane in 0..WIDTH {
                if !(d2[lane] < best) {
                    continue;
                }
                let count = n.count[lane] as u32;
                if count > 0 {
                    let first = n.child[lane];
                    for slot in first..first + count {
                        let c = &self.corners[slot as usize];
                        if !(box_squared(p, c) < best) {
                            continue;
                        }
                        let d = if slot == known_slot {
                            known_squared
                        } else {
                            squared(p, c)
                        };
                        if d < best {
                            best = d;
                            best_slot = slot;
                        }
                    }
                } else {
                    near[k] = (n.child[lane], d2[lane]);
                    k += 1;
                }
            }
            let next = match k {
                0 => None,
                1 => Some(near[0]).filter(|n| n.1 < best),
                _ => {
                    let near = &mut near[..k];
                    near.sort_unstable_by(|a, b| a.1.total_cmp(&b.1));
                    // From the farthest to the nearest: each nearer one displaces the last
                    // onto the stack, so the nearest is next and nearer ones pop first.
                    let mut next: Option<(u32, f64)> = None;
                    for &(child, d) in near.iter().rev() {
                        if d < best {
                            if let Some(farther) = next.replace((child, d)) {
                                stack.push(farther);
                            }
                        }
                    }
                    next
                }
            };
            match next {
                Some((child, _)) => node = child,
                None => loop {
                    match stack.pop() {
                        Some((child, d)) if d < best => {
                            node = child;
                            break;
                        }
                        Some(_) => continue,
                        None => {
                            return (best_slot != u32::MAX)
                                .then(|| (self.shape.ids[best_slot as usize], best));
                        }
                    }
                },
            }
        }
    }
}

/// Squared distance from `p` to the box of a triangle's corners: a lower bound of its
/// distance to the triangle that costs a fraction of the exact test.
#[inline]
fn box_squared(p: DVec3, c: &[DVec3; 3]) -> f64 {
    let (lo, hi) = corner_bounds(c);
    let g = (lo - p).max(p - hi).max(DVec3::ZERO);
    g.length_squared()
}

fn corner_bounds(c: &[DVec3; 3]) -> (DVec3, DVec3) {
    (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]))
}

/// The top-down build's inputs and output.
struct Build<'a> {
    boxes: &'a [(DVec3, DVec3)],
    centroids: &'a [DVec3],
    nodes: &'a mut Vec<Node>,
}

impl Build<'_> {
    /// Appends the node over `order` (triangle ids, reordered in place into tree order; its
    /// first slot is `first`) and its subtree; returns its index.
    fn node(&mut self, order: &mut [u32], first: usize) -> u32 {
        let index = self.nodes.len() as u32;
        self.nodes.push(Node::EMPTY);
        // Split the largest part in two until there are four, or every part fits a leaf.
        let mut parts: SmallVec<[(usize, usize); WIDTH]> = SmallVec::new();
        parts.push((0, order.len()));
        while parts.len() < WIDTH {
            let Some((k, &(start, end))) = parts
                .iter()
                .enumerate()
                .filter(|(_, (s, e))| e - s > LEAF_SIZE)
                .max_by_key(|(k, (s, e))| (e - s, usize::MAX - k))
            else {
                break;
            };
            let mid = start + self.split(&mut order[start..end]);
            parts[k] = (start, mid);
            parts.insert(k + 1, (mid, end));
        }
        for (lane, &(start, end)) in parts.iter().enumerate() {
            let (child, count) = if end - start <= LEAF_SIZE {
                ((first + start) as u32, (end - start) as u8)
            } else {
                (self.node(&mut order[start..end], first + start), 0)
            };
            let node = &mut self.nodes[index as usize];
            node.child[lane] = child;
            node.count[lane] = count;
        }
        index
    }

    /// Partitions `order` (more than one triangle) in two by the binned surface-area
    /// heuristic along the longest axis of its centroids, and returns the size of the first
    /// part (at least one, less than all). Centroids that do not spread split at the middle.
    fn split(&self, order: &mut [u32]) -> usize {
        let n = order.len();
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for &t in order.iter() {
            lo = lo.min(self.centroids[t as usize]);
            hi = hi.max(self.centroids[t as usize]);
        }
        let extent = hi - lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let (start, size) = (lo[axis], extent[axis]);
        if !(size > 0.0) {
            return n / 2;
        }
        let bin_of = |t: u32| {
            let x = (self.centroids[t as usize][axis] - start) / size * BINS as f64;
            (x as usize).min(BINS - 1)
        };
        let empty = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        let mut bins = [(0usize, empty); BINS];
        for &t in order.iter() {
            let b = &mut bins[bin_of(t)];
            let (blo, bhi) = self.boxes[t as usize];
            b.0 += 1;
            b.1 = (b.1 .0.min(blo), b.1 .1.max(bhi));
        }
        let area = |(lo, hi): (DVec3, DVec3)| {
            let e = (hi - lo).max(DVec3::ZERO);
            e.x * e.y + e.y * e.z + e.z * e.x
        };
        let merge = |a: (DVec3, DVec3), b: (DVec3, DVec3)| (a.0.min(b.0), a.1.max(b.1));
        // Cost of cutting after bin i: left count x area + right count x area.
        let mut right = [(0usize, 0.0f64); BINS];
        let mut acc = (0, empty);
        for i in (1..BINS).rev() {
            acc = (acc.0 + bins[i].0, merge(acc.1, bins[i].1));
            right[i] = (acc.0, area(acc.1));
        }
        let mut left = (0, empty);
        let mut best = (f64::INFINITY, 0);
        for i in 0..BINS - 1 {
            left = (left.0 + bins[i].0, merge(left.1, bins[i].1));
            let (rc, ra) = right[i + 1];
            if left.0 == 0 || rc == 0 {
                continue;
            }
            let cost = left.0 as f64 * area(left.1) + rc as f64 * ra;
            if cost < best.0 {
                best = (cost, i);
            }
        }
        if !best.0.is_finite() {
            return n / 2;
        }
        // In place, from both ends: deterministic, as the whole build is.
        let cut = best.1;
        let (mut i, mut j) = (0, n);
        while i < j {
            if bin_of(order[i]) <= cut {
                i += 1;
            } else {
                j -= 1;
                order.swap(i, j);
            }
        }
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use proptest::prelude::*;

    fn squared(p: DVec3, c: &[DVec3; 3]) -> f64 {
        super::super::nearest_on_triangle(p, c[0], c[1], c[2]).1
    }

    fn brute(positions: &[DVec3], triangles: &[[u32; 3]], p: DVec3) -> f64 {
        triangles
            .iter()
            .map(|t| squared(p, &t.map(|v| positions[v as usize])))
            .fold(f64::INFINITY, f64::min)
    }

    fn soup(n: usize, seed: u64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut rng = SplitMix64(seed);
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..n as u32 {
            let c = DVec3::new(rng.unit(), rng.unit(), rng.unit()) * 10.0;
            for _ in 0..3 {
                let d = DVec3::new(rng.unit(), rng.unit(), rng.unit()) - 0.5;
                positions.push(c + d);
            }
            triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        (positions, triangles)
    }

    #[test]
    fn nearest_matches_brute_force_and_every_triangle_has_a_slot() {
        let (positions, triangles) = soup(1000, 7);
        let tree = TriangleTree::new(&positions, &triangles).unwrap();
        let mut seen = vec![false; triangles.len()];
        for &t in &tree.shape.ids {
            seen[t as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        let mut rng = SplitMix64(3);
        for _ in 0..500 {
            let p = DVec3::new(rng.unit(), rng.unit(), rng.unit()) * 14.0 - 2.0;
            let (t, d2) = tree.nearest(p, f64::MAX, None, squared).unwrap();
            assert_eq!(d2, brute(&positions, &triangles, p));
            assert_eq!(d2, squared(p, &tree.corners(t)));
        }
    }

    #[test]
    fn a_bound_below_the_answer_finds_nothing() {
        let (positions, triangles) = soup(200, 11);
        let tree = TriangleTree::new(&positions, &triangles).unwrap();
        let p = DVec3::splat(30.0);
        let d2 = brute(&positions, &triangles, p);
        assert_eq!(tree.nearest(p, d2, None, squared), None);
        assert_eq!(
            tree.nearest(p, d2 * 1.000001, None, squared).map(|a| a.1),
            Some(d2)
        );
    }

    #[test]
    fn refit_answers_as_a_fresh_build() {
        let (positions, triangles) = soup(600, 5);
        let tree = TriangleTree::new(&positions, &triangles).unwrap();
        // Move the soup: a twist, so that the rest pose's tree is no longer tight.
        let moved: Vec<DVec3> = positions
            .iter()
            .map(|p| {
                let a = p.z * 0.3;
                DVec3::new(
                    p.x * a.cos() - p.y * a.sin(),
                    p.x * a.sin() + p.y * a.cos(),
                    p.z,
                )
            })
            .collect();
        let mut refitted = tree.clone();
        refitted.refit(&moved);
        let fresh = TriangleTree::new(&moved, &triangles).unwrap();
        let mut rng = SplitMix64(9);
        for _ in 0..300 {
            let p = DVec3::new(rng.unit(), rng.unit(), rng.unit()) * 20.0 - 5.0;
            let a = refitted.nearest(p, f64::MAX, None, squared).unwrap().1;
            assert_eq!(a, fresh.nearest(p, f64::MAX, None, squared).unwrap().1);
            assert_eq!(a, brute(&moved, &triangles, p));
        }
    }

    /// A known triangle's distance is taken as given, not measured: what saves the search
    /// the hint's exact test (a wrong value shows it was used).
    #[test]
    fn a_known_distance_is_not_measured_again() {
        let (positions, triangles) = soup(50, 3);
        let tree = TriangleTree::new(&positions, &triangles).unwrap();
        let p = positions[0] + DVec3::splat(0.01);
        let (t, d2) = tree.nearest(p, f64::MAX, None, squared).unwrap();
        let claimed = d2 * 0.5;
        assert_eq!(
            tree.nearest(p, d2 * 2.0, Some((t, claimed)), squared),
            Some((t, claimed))
        );
    }

    #[test]
    fn coincident_triangles_still_split() {
        // Every centroid at one point: the build must still end.
        let positions = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        let triangles = vec![[0, 1, 2]; 100];
        let tree = TriangleTree::new(&positions, &triangles).unwrap();
        assert_eq!(tree.len(), 100);
        let (_, d2) = tree.nearest(DVec3::Z, f64::MAX, None, squared).unwrap();
        assert_eq!(d2, 1.0);
        assert!(TriangleTree::new(&positions, &[]).is_none());
    }

    proptest! {
        #[test]
        fn nearest_is_the_brute_force_minimum(
            n in 1usize..80,
            seed in 0u64..1000,
            p in prop::array::uniform3(-5.0f64..15.0),
        ) {
            let (positions, triangles) = soup(n, seed);
            let tree = TriangleTree::new(&positions, &triangles).unwrap();
            let p = DVec3::from(p);
            let (t, d2) = tree.nearest(p, f64::MAX, None, squared).unwrap();
            prop_assert_eq!(d2, brute(&positions, &triangles, p));
            prop_assert_eq!(d2, squared(p, &tree.corners(t)));
            // Bounded by a hint whose distance is known, as the metric queries are: the same
            // triangle and distance (ties included), the hint not measured again.
            let hint = (seed % n as u64) as u32;
            let h2 = squared(p, &tree.corners(hint));
            let slack = h2 * (1.0 + 1e-9) + f64::MIN_POSITIVE;
            prop_assert_eq!(tree.nearest(p, slack, Some((hint, h2)), squared), Some((t, d2)));
            prop_assert_eq!(tree.nearest(p, slack, None, squared), Some((t, d2)));
        }
    }
}
