//! How far a LOD moved the texture: the texture-coordinate error at corresponding points.
//!
//! A simplifier can keep the surface in place and still smear its texture, by collapsing
//! across a UV seam or sliding vertices along the surface without interpolating their
//! coordinates. The geometric distance of [`two_sided`](super::two_sided) cannot see that.
//! Here the original surface is sampled (area-weighted, stratified, seeded as the geometric
//! metric is); each sample's corresponding point on the LOD is the closest point of the LOD's
//! triangles *of the same material* (a texture only means something on its own material);
//! the error of the sample is the distance, in UV units, between the original's texture
//! coordinate at the sample and the LOD's at its corresponding point, both interpolated
//! barycentrically. Over the samples: the median, the 95th percentile, and the share of the
//! surface whose coordinate moved by more than a threshold (0.05 UV units by default: a
//! twentieth of the texture, a visible smear at any texture size).
//!
//! Coordinates are compared as given: callers apply any texture transform first
//! (skinlod-gltf applies `KHR_texture_transform`, with which gltfpack dequantises UVs).
//! Closest points are ambiguous across a seam: a sample right at a seam may find the LOD's
//! triangle on the seam's other side, whose coordinates belong to another island, so an
//! exact copy scores 0 but a LOD whose surface moved by a hair near a seam may show a few
//! such samples; that is part of what the share measures and why a median and a 95th
//! percentile are given beside it. Samples whose material the LOD no longer has count as
//! moved (the texture is gone there) and are counted apart too.

use super::tree::TriangleTree;
use super::{area_samples, closest_point, nearest_hinted, triangle_squared, MetricOptions};
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// A textured triangle surface: positions, triangles, each triangle's corner texture
/// coordinates and its material (any key; triangles of equal keys share a texture).
#[derive(Clone, Copy, Debug)]
pub struct TexturedSurface<'a> {
    /// Vertex positions (the rest pose, in one space for both surfaces compared).
    pub positions: &'a [DVec3],
    /// Triangles as indices into `positions`.
    pub triangles: &'a [[u32; 3]],
    /// Per triangle, the texture coordinate at each corner (after any texture transform).
    pub corner_uvs: &'a [[DVec2; 3]],
    /// Per triangle, its material key.
    pub materials: &'a [u32],
}

/// The texture-coordinate error of a LOD, over area samples of the original.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct TexcoordError {
    /// Area samples of the original measured.
    pub samples: usize,
    /// Median UV distance (0 for no samples).
    pub median: f64,
    /// 95th percentile of the UV distance.
    pub p95: f64,
    /// The share of the original's surface whose coordinate moved by more than `threshold`
    /// (samples on a material the LOD lacks included).
    pub moved: f64,
    /// The threshold of `moved`, in UV units.
    pub threshold: f64,
    /// The share of the original's surface on materials the LOD has no triangle of.
    pub unmatched: f64,
}

/// The default threshold of [`TexcoordError::moved`]: 0.05 UV units.
pub const MOVED_THRESHOLD: f64 = 0.05;

/// Measures how far `lod`'s texture coordinates are from `original`'s at corresponding
/// points (see the module docs), with `options.samples` area samples of the original.
///
/// Triangles with non-finite positions or coordinates are skipped on both sides; `NaN`
/// never reaches the figures.
pub fn texcoord_error(
    original: &TexturedSurface,
    lod: &TexturedSurface,
    options: &MetricOptions,
    threshold: f64,
) -> TexcoordError {
    let finite = |s: &TexturedSurface, t: usize| {
        s.triangles[t].iter().all(|&v| {
            s.positions
                .get(v as usize)
                .is_some_and(|p: &DVec3| p.is_finite())
        }) && s.corner_uvs[t].iter().all(|u| u.is_finite())
    };
    let keep: Vec<usize> = (0..original.triangles.len())
        .filter(|&t| finite(original, t))
        .collect();
    let kept: Vec<[u32; 3]> = keep.iter().map(|&t| original.triangles[t]).collect();
    let (points, on) = area_samples(original.positions, &kept, options);
    // One tree per material of the LOD, over its triangles of that material.
    let mut keys: Vec<u32> = (0..lod.triangles.len())
        .filter(|&t| finite(lod, t))
        .map(|t| lod.materials[t])
        .collect();
    keys.sort_unstable();
    keys.dedup();
    let trees: Vec<(u32, MaterialTree)> = keys
        .iter()
        .filter_map(|&k| {
            let members = (0..lod.triangles.len())
                .filter(|&t| lod.materials[t] == k && finite(lod, t))
                .collect();
            MaterialTree::new(lod.positions, lod.triangles, members).map(|t| (k, t))
        })
        .collect();
    let errors: Vec<f64> = points
        .par_iter()
        .zip(&on)
        .map(|(&p, &t)| {
            let t = keep[t as usize];
            let [a, b, c] = original.triangles[t].map(|v| original.positions[v as usize]);
            let uv = interpolate(&original.corner_uvs[t], barycentric_of(p, a, b, c));
            match trees.binary_search_by_key(&original.materials[t], |(k, _)| *k) {
                Ok(i) => (trees[i].1.uv_at(lod, p) - uv).length(),
                Err(_) => f64::INFINITY,
            }
        })
        .collect();
    summarise(errors, threshold)
}

/// The figures of a list of per-sample errors (infinite: a sample on a lost material).
fn summarise(mut errors: Vec<f64>, threshold: f64) -> TexcoordError {
    let n = errors.len();
    if n == 0 {
        return TexcoordError {
            threshold,
            ..TexcoordError::default()
        };
    }
    let share = |k: usize| k as f64 / n as f64;
    let unmatched = share(errors.iter().filter(|e| e.is_infinite()).count());
    let moved = share(errors.iter().filter(|&&e| e > threshold).count());
    errors.sort_by(f64::total_cmp);
    // Nearest rank: the smallest error at or above the share `q` of the samples.
    let quantile = |q: f64| errors[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
    TexcoordError {
        samples: n,
        median: quantile(0.5),
        p95: quantile(0.95),
        moved,
        threshold,
        unmatched,
    }
}

/// One material's (or group's) triangles of a surface, for closest-point queries.
pub(crate) struct MaterialTree {
    tree: TriangleTree,
    /// The surface's index of each triangle the tree was built from, in that order.
    triangles: Vec<usize>,
}

impl MaterialTree {
    /// A tree over `members`, indices into `triangles` (vertex indices into `positions`);
    /// `None` when there is no member.
    pub(crate) fn new(
        positions: &[DVec3],
        triangles: &[[u32; 3]],
        members: Vec<usize>,
    ) -> Option<MaterialTree> {
        let own: Vec<[u32; 3]> = members.iter().map(|&t| triangles[t]).collect();
        let tree = TriangleTree::new(positions, &own)?;
        Some(MaterialTree {
            tree,
            triangles: members,
        })
    }

    /// The member triangle nearest to `p` and the barycentric coordinates of its point
    /// nearest to `p`.
    pub(crate) fn nearest(&self, p: DVec3) -> Option<(usize, [f64; 3])> {
        self.nearest_from(p, None).map(|(t, w, _)| (t, w))
    }

    /// [`MaterialTree::nearest`], the search bounded by the distance to `hint` (a member,
    /// as the third value of an earlier answer: the tree's own numbering), which only
    /// prunes; with that number of the answer, the next query's hint.
    pub(crate) fn nearest_from(
        &self,
        p: DVec3,
        hint: Option<u32>,
    ) -> Option<(usize, [f64; 3], u32)> {
        let hint = hint
            .filter(|&h| (h as usize) < self.tree.len())
            .map(|h| (h, triangle_squared(&self.tree, p, h)));
        let (t, _) = nearest_hinted(&self.tree, p, hint)?;
        let [a, b, c] = self.tree.corners(t);
        Some((self.triangles[t as usize], closest_point(p, a, b, c).1, t))
    }

    /// The LOD's texture coordinate at the point of this material nearest to `p`.
    fn uv_at(&self, lod: &TexturedSurface, p: DVec3) -> DVec2 {
        match self.nearest(p) {
            Some((t, w)) => interpolate(&lod.corner_uvs[t], w),
            None => DVec2::splat(f64::INFINITY),
        }
    }
}

fn interpolate(uv: &[DVec2; 3], w: [f64; 3]) -> DVec2 {
    uv[0] * w[0] + uv[1] * w[1] + uv[2] * w[2]
}

/// Barycentric coordinates of `p` (a point of triangle `abc`'s plane) in the triangle;
/// the centroid's for a triangle without area.
pub(crate) fn barycentric_of(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let (e0, e1, ep) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
    let (d20, d21) = (ep.dot(e0), ep.dot(e1));
    let den = d00 * d11 - d01 * d01;
    if !(den.abs() > 0.0) {
        return [1.0 / 3.0; 3];
    }
    let v = (d11 * d20 - d01 * d21) / den;
    let w = (d00 * d21 - d01 * d20) / den;
    [1.0 - v - w, v, w]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Positions, triangles, corner UVs and materials of a test surface.
    type Owned = (Vec<DVec3>, Vec<[u32; 3]>, Vec<[DVec2; 3]>, Vec<u32>);

    /// A grid of `n` x `n` quads on the unit square in the z = 0 plane, UV = (x, y), two
    /// materials: the left half (x < 0.5) is material 0 and the right one material 1.
    fn grid(n: u32) -> Owned {
        let (positions, triangles) = crate::test_support::square_grid(n, |_, _| 0.0);
        let uv = |v: u32| positions[v as usize].truncate();
        let corner_uvs = triangles.iter().map(|t| t.map(uv)).collect();
        let materials = triangles
            .iter()
            .map(|t| {
                let cx: f64 = t.iter().map(|&v| positions[v as usize].x).sum::<f64>() / 3.0;
                u32::from(cx > 0.5)
            })
            .collect();
        (positions, triangles, corner_uvs, materials)
    }

    fn surface<'a>(g: &'a Owned) -> TexturedSurface<'a> {
        TexturedSurface {
            positions: &g.0,
            triangles: &g.1,
            corner_uvs: &g.2,
            materials: &g.3,
        }
    }

    const OPTIONS: MetricOptions = MetricOptions {
        samples: 4000,
        seed: 11,
        pose_seeds: false,
    };

    #[test]
    fn a_copy_has_no_error() {
        let g = grid(8);
        let e = texcoord_error(&surface(&g), &surface(&g), &OPTIONS, MOVED_THRESHOLD);
        assert_eq!(e.samples, 4000);
        assert!(e.median < 1e-12 && e.p95 < 1e-12, "{e:?}");
        assert_eq!((e.moved, e.unmatched), (0.0, 0.0));
    }

    #[test]
    fn a_coarser_mesh_with_the_same_linear_uvs_has_no_error() {
        // UVs linear in position are reproduced exactly by any triangulation of the square
        // (both split the materials at x = 0.5).
        let (a, b) = (grid(12), grid(4));
        let e = texcoord_error(&surface(&a), &surface(&b), &OPTIONS, MOVED_THRESHOLD);
        assert!(e.p95 < 1e-9, "{e:?}");
    }

    #[test]
    fn a_shifted_uv_set_moves_everything_by_the_shift() {
        let a = grid(8);
        let mut b = grid(8);
        for c in &mut b.2 {
            for u in c.iter_mut() {
                *u += DVec2::new(0.06, 0.08);
            }
        }
        let e = texcoord_error(&surface(&a), &surface(&b), &OPTIONS, MOVED_THRESHOLD);
        assert!(
            (e.median - 0.1).abs() < 1e-9 && (e.p95 - 0.1).abs() < 1e-9,
            "{e:?}"
        );
        assert_eq!(e.moved, 1.0);
        // Below the threshold, nothing counts as moved.
        let e = texcoord_error(&surface(&a), &surface(&b), &OPTIONS, 0.11);
        assert_eq!(e.moved, 0.0);
    }

    #[test]
    fn a_torn_seam_moves_the_strip_beside_it() {
        // The LOD collapsed the right material's UV island onto the left one's coordinates
        // along x = 0.5: the column of quads next to the border gets the other island's UVs
        // at its left corners (as a collapse across a seam gives), so a strip moves.
        let a = grid(10);
        let mut b = grid(10);
        for (t, c) in b.2.iter_mut().enumerate() {
            if b.3[t] == 1 {
                for (k, u) in c.iter_mut().enumerate() {
                    let p = b.0[b.1[t][k] as usize];
                    if (p.x - 0.5).abs() < 1e-12 {
                        *u = DVec2::new(0.9, u.y);
                    }
                }
            }
        }
        let e = texcoord_error(&surface(&a), &surface(&b), &OPTIONS, MOVED_THRESHOLD);
        // The strip is 0.1 wide, on a square of area 1: about 10% of the surface, minus the
        // part of it that moved by less than the threshold.
        assert!(e.moved > 0.05 && e.moved < 0.1, "{e:?}");
        assert!(e.median < 1e-9);
        assert!(e.p95 > MOVED_THRESHOLD);
    }

    #[test]
    fn a_lost_material_counts_as_moved() {
        let a = grid(8);
        let mut b = grid(8);
        let keep: Vec<usize> = (0..b.1.len()).filter(|&t| b.3[t] == 0).collect();
        b.1 = keep.iter().map(|&t| b.1[t]).collect();
        b.2 = keep.iter().map(|&t| b.2[t]).collect();
        b.3 = vec![0; keep.len()];
        let e = texcoord_error(&surface(&a), &surface(&b), &OPTIONS, MOVED_THRESHOLD);
        assert!((e.unmatched - 0.5).abs() < 0.01, "{e:?}");
        assert_eq!(e.moved, e.unmatched);
    }

    proptest! {
        /// A hinted search finds a member at the distance of the unhinted one (a loop over
        /// the members), whatever the hint, one past the members included.
        #[test]
        fn a_hint_changes_no_nearest_distance(
            lift in proptest::collection::vec(-0.3f64..0.3, 81),
            p in proptest::array::uniform3(-0.5f64..1.5),
            hint in 0u32..140,
            every in 1usize..4,
        ) {
            let (positions, triangles) =
                crate::test_support::square_grid(8, |x, y| lift[((x * 8.0) as usize * 9 + (y * 8.0) as usize) % 81]);
            let members: Vec<usize> = (0..triangles.len()).step_by(every).collect();
            let tree = MaterialTree::new(&positions, &triangles, members.clone()).unwrap();
            let p = DVec3::from(p);
            let at = |t: usize, w: [f64; 3]| {
                let [a, b, c] = triangles[t].map(|v| positions[v as usize]);
                a * w[0] + b * w[1] + c * w[2]
            };
            let brute = members
                .iter()
                .map(|&t| {
                    let [a, b, c] = triangles[t].map(|v| positions[v as usize]);
                    super::super::point_triangle_squared(p, a, b, c)
                })
                .fold(f64::INFINITY, f64::min);
            let (t, w, local) = tree.nearest_from(p, Some(hint)).unwrap();
            prop_assert_eq!(members[local as usize], t);
            let d2 = (at(t, w) - p).length_squared();
            prop_assert!((d2 - brute).abs() <= 1e-12 * brute.max(1e-12), "{} vs {}", d2, brute);
        }

        /// The closest point's barycentrics lie in the triangle and give the closest point
        /// itself, which is no farther than any other point of the triangle tried.
        #[test]
        fn closest_barycentric_matches_the_distance(
            c in proptest::array::uniform12(-2.0f64..2.0),
        ) {
            let v = |i: usize| DVec3::new(c[i], c[i + 1], c[i + 2]);
            let (p, a, b, cc) = (v(0), v(3), v(6), v(9));
            let (x, w) = closest_point(p, a, b, cc);
            prop_assert!(w.iter().all(|&x| (-1e-9..=1.0 + 1e-9).contains(&x)));
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            prop_assert!((a * w[0] + b * w[1] + cc * w[2] - x).length() <= 1e-9);
            // Brute force: no point of a fine barycentric grid on the triangle is nearer.
            let d2 = (p - x).length_squared();
            let n = 60;
            for i in 0..=n {
                for j in 0..=n - i {
                    let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                    let y = a * (1.0 - u - v) + b * u + cc * v;
                    prop_assert!(d2 <= (p - y).length_squared() + 1e-9);
                }
            }
        }
    }
}
