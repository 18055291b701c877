//! Texture coordinates refitted to the original's at corresponding points: the step after
//! the position refit, which moves vertices along the surface and leaves their coordinates.
//!
//! A collapse gives a merged vertex the coordinates of the simplified surface around it, and
//! [`crate::refit`] then slides vertices along the original surface to fit its shape; after
//! both, a LOD point's coordinate is no longer the original's at the point it stands for, and
//! the texture smears (on a LOD of a few dozen triangles, over half the surface moves by more
//! than a twentieth of the texture). Here the coordinates are solved for, in the rest pose,
//! with the correspondence [`crate::metric::texcoord`] measures with: the original's surface is
//! sampled (area-weighted), each sample's corresponding point is the closest point of the
//! LOD's triangles of the same group, and the wedges' coordinates are the least-squares
//! answer to "their barycentric interpolation at every corresponding point equals the
//! original's coordinate at the sample". Positions, triangles and every other attribute are
//! left as they are.
//!
//! Three things keep the fit honest:
//! - Near a UV seam a sample's closest point may lie on the other island's triangle, whose
//!   coordinates belong to another part of the texture and can never match: each sample's
//!   weight is reweighted from its residual (a Cauchy weight, a few rounds), so such samples
//!   let go instead of dragging the island's border across the texture.
//! - A wedge no sample reaches keeps its coordinates (a small proximal term, which also
//!   makes the system definite).
//! - Each group's fit is kept only where, on samples of another seed, it lowers the mean UV
//!   distance without raising the share of the surface moved by more than
//!   [`MOVED_THRESHOLD`]; otherwise the group keeps the coordinates it had.
//!
//! Deterministic: samples and their correspondences are collected in order and the equations
//! summed sequentially, so the result does not depend on the thread count.

use crate::mesh::SkinnedMesh;
use crate::metric::texcoord::{barycentric_of, MaterialTree, MOVED_THRESHOLD};
use crate::metric::{area_samples, MetricOptions, QUERY_CHUNK};
use glam::DVec3;
use rayon::prelude::*;

/// How [`fit_texcoords`] samples and weighs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexcoordFitOptions {
    /// Reweighting rounds of the robust least squares (0 turns the fit off).
    pub rounds: usize,
    /// Area samples of the original per LOD wedge, within `min_samples..=max_samples`.
    pub samples_per_wedge: usize,
    /// The fewest samples of the original.
    pub min_samples: usize,
    /// The most samples of the original.
    pub max_samples: usize,
    /// Scale of the robust weight, in UV units: a sample whose residual is this large
    /// weighs half as much as one that fits.
    pub scale: f64,
}

impl Default for TexcoordFitOptions {
    /// Three rounds; 30 samples per wedge, 5,000 to 50,000; scale 0.02 UV units (below the
    /// 0.05 that counts as moved, so that a sample across a seam weighs under a tenth).
    fn default() -> Self {
        TexcoordFitOptions {
            rounds: 3,
            samples_per_wedge: 30,
            min_samples: 5_000,
            max_samples: 50_000,
            scale: 0.02,
        }
    }
}

/// What [`fit_texcoords`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TexcoordFit {
    /// (group, coordinate pair) fits tried: those whose coordinates were off at some check
    /// sample (a group already exact has nothing to fit).
    pub tried: usize,
    /// Of those, the fits kept (the others failed the check on independent samples).
    pub kept: usize,
}

/// Seed of the samples the coordinates are fitted to.
const FIT_SEED: u64 = 0x7E_C00D;
/// Seed of the samples that check the fit, apart from those it fitted.
const CHECK_SEED: u64 = 0xC4EC_7E0C;
/// Weight of the proximal term, relative to a sampled wedge's mean share of the fit.
const PROXIMAL: f64 = 1e-4;
/// Most conjugate-gradient iterations per solve.
const CG_ITERATIONS: usize = 200;
/// Squared residual, relative to the right-hand side's, at which a solve stops: a relative
/// residual of 1e-7, below what `f32` coordinates keep.
const TOLERANCE: f64 = 1e-14;

/// Refits `lod`'s texture coordinates to `original`'s (see the module docs). `pairs` are the
/// offsets, in both meshes' attribute rows, of the coordinate pairs to fit (`TEXCOORD_n` at
/// `offset` and `offset + 1`); pairs that do not fit in the rows are ignored. Both meshes are
/// in the same bind space and `lod`'s groups are `original`'s.
pub fn fit_texcoords(
    original: &SkinnedMesh,
    lod: &mut SkinnedMesh,
    pairs: &[usize],
    options: &TexcoordFitOptions,
) -> TexcoordFit {
    if options.rounds == 0 {
        return TexcoordFit::default();
    }
    let Some((setup, groups)) = Setup::new(original, lod, pairs, options) else {
        return TexcoordFit::default();
    };
    let (d, wedges) = (lod.attributes.dim, lod.wedge_vertex.len());
    let pairs = &setup.pairs;
    let fit = setup.correspond(FIT_SEED);
    let check = setup.correspond(CHECK_SEED);
    // The group of each wedge (wedges of different groups are different wedges).
    let mut wedge_group = vec![u32::MAX; wedges];
    for (t, tri) in lod.triangles.iter().enumerate() {
        for &w in tri {
            wedge_group[w as usize] = lod.triangle_group[t];
        }
    }
    let pattern = Pattern::of_triangles(wedges, &lod.triangles);
    let mut report = TexcoordFit::default();
    let mut solved = Vec::with_capacity(pairs.len());
    for (k, &c) in pairs.iter().enumerate() {
        let before = pair_values(lod, c);
        let after = fit_pair(
            &fit,
            &lod.triangles,
            &pattern,
            k,
            pairs.len(),
            &before,
            options,
        );
        // Per group: moved samples and summed distance, before and after.
        let mut tally: Vec<(u32, [usize; 2], [f64; 2])> =
            groups.iter().map(|&g| (g, [0; 2], [0.0; 2])).collect();
        for (n, s) in check.samples.iter().enumerate() {
            let target = check.targets[n * pairs.len() + k];
            let group = lod.triangle_group[s.triangle as usize];
            let i = groups
                .binary_search(&group)
                .expect("a sampled group of the LOD");
            for (j, x) in [&before, &after].into_iter().enumerate() {
                let r = s.residual(&lod.triangles, x, target);
                tally[i].1[j] += usize::from(r > MOVED_THRESHOLD);
                tally[i].2[j] += r;
            }
        }
        let keep: Vec<bool> = tally
            .iter()
            .map(|(_, moved, sum)| moved[1] <= moved[0] && sum[1] < sum[0])
            .collect();
        report.tried += tally.iter().filter(|(_, _, sum)| sum[0] > 0.0).count();
        report.kept += keep
            .iter()
            .zip(&tally)
            .filter(|(&k, (_, _, sum))| k && sum[0] > 0.0)
            .count();
        solved.push((c, before, after, keep));
    }
    for (c, before, after, keep) in solved {
        for w in 0..wedges {
            let kept = groups.binary_search(&wedge_group[w]).is_ok_and(|i| keep[i]);
            let x = if kept && after[w].iter().all(|v| v.is_finite()) {
                after[w]
            } else {
                before[w]
            };
            let row = &mut lod.attributes.values[w * d..(w + 1) * d];
            row[c] = x[0] as f32;
            row[c + 1] = x[1] as f32;
        }
    }
    report
}

/// The share of `original`'s surface whose texture coordinate (of any pair of `pairs`, as in
/// [`fit_texcoords`]) lies more than [`MOVED_THRESHOLD`] from `lod`'s at the corresponding
/// point, over area samples of their own (neither the fit's nor its check's, so that a fit
/// is not judged on the points it was chosen by), as many as [`fit_texcoords`] draws with
/// `options`. 0 for a mesh without such pairs or triangles.
///
/// Samples whose corresponding point cannot be found (a group the LOD lost, a value that is
/// not finite) are left out, as the fit leaves them out.
pub fn moved_share(
    original: &SkinnedMesh,
    lod: &SkinnedMesh,
    pairs: &[usize],
    options: &TexcoordFitOptions,
) -> f64 {
    let Some((setup, _)) = Setup::new(original, lod, pairs, options) else {
        return 0.0;
    };
    let pairs = &setup.pairs;
    let samples = setup.correspond(MOVED_SEED);
    if samples.samples.is_empty() {
        return 0.0;
    }
    let x: Vec<Vec<[f64; 2]>> = pairs.iter().map(|&c| pair_values(lod, c)).collect();
    let moved = samples
        .samples
        .iter()
        .enumerate()
        .filter(|(n, s)| {
            x.iter().enumerate().any(|(k, x)| {
                s.residual(&lod.triangles, x, samples.targets[n * pairs.len() + k])
                    > MOVED_THRESHOLD
            })
        })
        .count();
    moved as f64 / samples.samples.len() as f64
}

/// Seed of the samples [`moved_share`] measures with.
const MOVED_SEED: u64 = 0x3A0E_D5EE;

/// Every wedge's coordinates of the pair at offset `c` of `lod`'s attribute rows.
fn pair_values(lod: &SkinnedMesh, c: usize) -> Vec<[f64; 2]> {
    (0..lod.wedge_vertex.len())
        .map(|w| {
            let row = lod.attributes.row(w);
            [row[c] as f64, row[c + 1] as f64]
        })
        .collect()
}

/// The groups of `lod`'s triangles, in increasing order, and one tree per group over its
/// triangles with finite corners (a group without any has none).
fn group_trees(lod: &SkinnedMesh) -> (Vec<u32>, Vec<(u32, MaterialTree)>) {
    let lod_tris = lod.vertex_triangles();
    let mut groups: Vec<u32> = lod.triangle_group.clone();
    groups.sort_unstable();
    groups.dedup();
    let trees = groups
        .iter()
        .filter_map(|&g| {
            let members = (0..lod_tris.len())
                .filter(|&t| {
                    lod.triangle_group[t] == g
                        && lod_tris[t]
                            .iter()
                            .all(|&v| lod.positions[v as usize].is_finite())
                })
                .collect();
            MaterialTree::new(&lod.positions, &lod_tris, members).map(|t| (g, t))
        })
        .collect();
    (groups, trees)
}

/// What the correspondences are drawn from.
struct Setup<'a> {
    original: &'a SkinnedMesh,
    original_tris: Vec<[u32; 3]>,
    lod: &'a SkinnedMesh,
    trees: Vec<(u32, MaterialTree)>,
    /// The coordinate pairs both meshes' rows hold.
    pairs: Vec<usize>,
    /// The original's samples to draw.
    count: usize,
}

impl<'a> Setup<'a> {
    /// The correspondences of `original` and `lod` for the pairs of `pairs` both rows hold,
    /// with `options`' sample count, and the groups of `lod`'s triangles in increasing order
    /// ([`group_trees`]); `None` when there is nothing to correspond: no such pair, no
    /// triangle or no wedge.
    fn new(
        original: &'a SkinnedMesh,
        lod: &'a SkinnedMesh,
        pairs: &[usize],
        options: &TexcoordFitOptions,
    ) -> Option<(Setup<'a>, Vec<u32>)> {
        let d = lod.attributes.dim;
        let pairs: Vec<usize> = pairs
            .iter()
            .copied()
            .filter(|&c| c + 1 < d && original.attributes.dim == d)
            .collect();
        let wedges = lod.wedge_vertex.len();
        if pairs.is_empty() || lod.triangles.is_empty() || wedges == 0 {
            return None;
        }
        let (groups, trees) = group_trees(lod);
        let count =
            (options.samples_per_wedge * wedges).clamp(options.min_samples, options.max_samples);
        let setup = Setup {
            original,
            original_tris: original.vertex_triangles(),
            lod,
            trees,
            pairs,
            count,
        };
        Some((setup, groups))
    }
}

/// A sample of the original and its corresponding point on the LOD.
struct Sample {
    /// The LOD triangle of the corresponding point (of the sample's group).
    triangle: u32,
    /// Barycentric coordinates of the corresponding point in that triangle.
    w: [f64; 3],
}

impl Sample {
    /// The UV distance between the LOD's coordinates `x` at the corresponding point and
    /// `target`; `triangles` are the LOD's (of wedges).
    fn residual(&self, triangles: &[[u32; 3]], x: &[[f64; 2]], target: [f64; 2]) -> f64 {
        let wedges = triangles[self.triangle as usize];
        let mut at = [0.0; 2];
        for i in 0..3 {
            let xi = x[wedges[i] as usize];
            at[0] += self.w[i] * xi[0];
            at[1] += self.w[i] * xi[1];
        }
        (at[0] - target[0]).hypot(at[1] - target[1])
    }
}

/// Samples with the original's coordinates of every pair at each (`targets`, sample-major).
struct Correspondences {
    samples: Vec<Sample>,
    targets: Vec<[f64; 2]>,
}

impl Setup<'_> {
    /// The original's area samples of `seed` and their corresponding points on the LOD, in
    /// sample order (samples on groups the LOD lost, or with non-finite values, left out).
    fn correspond(&self, seed: u64) -> Correspondences {
        let o = self.original;
        let metric = MetricOptions {
            samples: self.count,
            seed,
            pose_seeds: false,
        };
        let (points, on) = area_samples(&o.positions, &self.original_tris, &metric);
        // In fixed chunks, each query hinted by the last answer of the same tree in its
        // chunk (samples follow the triangle order, so that triangle is near): the hint only
        // prunes, and the chunks do not depend on the thread count.
        let found: Vec<Option<(Sample, Vec<[f64; 2]>)>> = points
            .par_chunks(QUERY_CHUNK)
            .zip(on.par_chunks(QUERY_CHUNK))
            .flat_map_iter(|(points, on)| {
                let mut hint: Option<(usize, u32)> = None;
                points
                    .iter()
                    .zip(on)
                    .map(move |(&p, &t)| self.correspond_one(p, t as usize, &mut hint))
            })
            .collect();
        let mut out = Correspondences {
            samples: Vec::with_capacity(found.len()),
            targets: Vec::with_capacity(found.len() * self.pairs.len()),
        };
        for (s, t) in found.into_iter().flatten() {
            out.samples.push(s);
            out.targets.extend(t);
        }
        out
    }

    /// The correspondence of the original's area sample `p` on its triangle `t` (see
    /// [`Setup::correspond`]), `None` when the LOD lost the group or a value is not finite;
    /// the search hinted by `hint` (a tree and a triangle in the tree's own numbering) and
    /// `hint` updated to the answer.
    fn correspond_one(
        &self,
        p: DVec3,
        t: usize,
        hint: &mut Option<(usize, u32)>,
    ) -> Option<(Sample, Vec<[f64; 2]>)> {
        let (o, lod) = (self.original, self.lod);
        let group = o.triangle_group[t];
        let i = self.trees.binary_search_by_key(&group, |(g, _)| *g).ok()?;
        let from = hint.filter(|h| h.0 == i).map(|h| h.1);
        let (u, w, local) = self.trees[i].1.nearest_from(p, from)?;
        *hint = Some((i, local));
        let [a, b, c] = self.original_tris[t].map(|v| o.positions[v as usize]);
        let bary = barycentric_of(p, a, b, c);
        let corners = o.triangles[t];
        let targets: Vec<[f64; 2]> = self
            .pairs
            .iter()
            .map(|&col| {
                let mut x = [0.0; 2];
                for (k, &wc) in corners.iter().enumerate() {
                    let row = o.attributes.row(wc as usize);
                    x[0] += bary[k] * row[col] as f64;
                    x[1] += bary[k] * row[col + 1] as f64;
                }
                x
            })
            .collect();
        let wedges = lod.triangles[u];
        let finite = targets.iter().flatten().all(|v| v.is_finite())
            && wedges.iter().all(|&wc| {
                let row = lod.attributes.row(wc as usize);
                self.pairs
                    .iter()
                    .all(|&col| row[col].is_finite() && row[col + 1].is_finite())
            });
        finite.then_some((
            Sample {
                triangle: u as u32,
                w,
            },
            targets,
        ))
    }
}

/// The robust least-squares coordinates of pair `k` (of `pairs`), starting from `x0`;
/// `pattern` is the sparsity of the LOD triangles' normal equations
/// ([`Pattern::of_triangles`]).
fn fit_pair(
    fit: &Correspondences,
    triangles: &[[u32; 3]],
    pattern: &Pattern,
    k: usize,
    pairs: usize,
    x0: &[[f64; 2]],
    options: &TexcoordFitOptions,
) -> Vec<[f64; 2]> {
    let n = x0.len();
    let mut x = x0.to_vec();
    for _ in 0..options.rounds {
        // Normal equations of the weighted samples, summed in sample order.
        let mut values = vec![0.0; pattern.columns.len()];
        let mut rhs = vec![[0.0; 2]; n];
        for (i, s) in fit.samples.iter().enumerate() {
            let target = fit.targets[i * pairs + k];
            let r = s.residual(triangles, &x, target) / options.scale;
            let weight = 1.0 / (1.0 + r * r);
            let t = s.triangle as usize;
            let (wedges, slots) = (triangles[t], &pattern.slots[t * 9..t * 9 + 9]);
            for a in 0..3 {
                let wa = weight * s.w[a];
                let ra = &mut rhs[wedges[a] as usize];
                ra[0] += wa * target[0];
                ra[1] += wa * target[1];
                for b in 0..3 {
                    values[slots[3 * a + b] as usize] += wa * s.w[b];
                }
            }
        }
        let matrix = Csr::new(pattern, values);
        let sampled = matrix.diagonal.iter().filter(|&&v| v > 0.0).count().max(1);
        let proximal = PROXIMAL * matrix.diagonal.iter().sum::<f64>() / sampled as f64;
        if !(proximal > 0.0) {
            return x;
        }
        for w in 0..n {
            rhs[w][0] += proximal * x0[w][0];
            rhs[w][1] += proximal * x0[w][1];
        }
        // The two coordinates share the matrix and are independent.
        let solve = |axis: usize| {
            let b: Vec<f64> = rhs.iter().map(|r| r[axis]).collect();
            let start: Vec<f64> = x.iter().map(|v| v[axis]).collect();
            matrix.solve(proximal, &b, start, TOLERANCE)
        };
        let (u, v) = rayon::join(|| solve(0), || solve(1));
        for (x, (u, v)) in x.iter_mut().zip(u.into_iter().zip(v)) {
            *x = [u, v];
        }
    }
    x
}

/// The sparsity of a symmetric `n` x `n` matrix summed from entries: rows in compressed
/// form, and where each entry lands. Built once; every round sums new values into it.
struct Pattern {
    /// Start of each row's entries in `columns`.
    starts: Vec<usize>,
    /// Column of each stored entry, sorted within a row.
    columns: Vec<u32>,
    /// The stored entry each input entry adds to.
    slots: Vec<u32>,
    /// The stored diagonal entry of each row, if any.
    diagonal: Vec<Option<u32>>,
}

impl Pattern {
    /// The pattern of `(row, column)` entries, in input order.
    fn new(n: usize, entries: &[(u32, u32)]) -> Pattern {
        let mut order: Vec<u32> = (0..entries.len() as u32).collect();
        order.sort_unstable_by_key(|&i| {
            let (r, c) = entries[i as usize];
            (u64::from(r) << 32 | u64::from(c), i)
        });
        let mut starts = vec![0; n + 1];
        let mut columns = Vec::new();
        let mut slots = vec![0; entries.len()];
        let mut diagonal = vec![None; n];
        let mut last = None;
        for i in order {
            let (r, c) = entries[i as usize];
            if last != Some((r, c)) {
                columns.push(c);
                starts[r as usize + 1] = columns.len();
                if r == c {
                    diagonal[r as usize] = Some(columns.len() as u32 - 1);
                }
                last = Some((r, c));
            }
            slots[i as usize] = columns.len() as u32 - 1;
        }
        // Rows without entries start where the previous one ended.
        for r in 1..=n {
            starts[r] = starts[r].max(starts[r - 1]);
        }
        Pattern {
            starts,
            columns,
            slots,
            diagonal,
        }
    }

    /// The pattern of the normal equations of samples on `triangles` (of wedges): nine
    /// entries per triangle, the pairs of its wedges, in triangle order.
    fn of_triangles(n: usize, triangles: &[[u32; 3]]) -> Pattern {
        let entries: Vec<(u32, u32)> = triangles
            .iter()
            .flat_map(|t| (0..9).map(move |k| (t[k / 3], t[k % 3])))
            .collect();
        Pattern::new(n, &entries)
    }
}

/// A symmetric sparse matrix in compressed rows, plus its diagonal.
struct Csr<'a> {
    pattern: &'a Pattern,
    values: Vec<f64>,
    diagonal: Vec<f64>,
}

impl<'a> Csr<'a> {
    /// The matrix of `pattern` with its stored entries' `values`.
    fn new(pattern: &'a Pattern, values: Vec<f64>) -> Csr<'a> {
        let diagonal = pattern
            .diagonal
            .iter()
            .map(|d| d.map_or(0.0, |i| values[i as usize]))
            .collect();
        Csr {
            pattern,
            values,
            diagonal,
        }
    }

    /// `(A + shift I) y`.
    fn apply(&self, shift: f64, y: &[f64], out: &mut [f64]) {
        for r in 0..out.len() {
            let mut sum = shift * y[r];
            for i in self.pattern.starts[r]..self.pattern.starts[r + 1] {
                sum += self.values[i] * y[self.pattern.columns[i] as usize];
            }
            out[r] = sum;
        }
    }

    /// Solves `(A + shift I) y = b` by conjugate gradients with a Jacobi preconditioner,
    /// from `y`, until the squared residual is `tolerance` times `b`'s.
    fn solve(&self, shift: f64, b: &[f64], mut y: Vec<f64>, tolerance: f64) -> Vec<f64> {
        let n = b.len();
        let inverse: Vec<f64> = self.diagonal.iter().map(|d| 1.0 / (d + shift)).collect();
        let mut ay = vec![0.0; n];
        self.apply(shift, &y, &mut ay);
        let mut r: Vec<f64> = b.iter().zip(&ay).map(|(b, a)| b - a).collect();
        let mut z: Vec<f64> = r.iter().zip(&inverse).map(|(r, m)| r * m).collect();
        let mut p = z.clone();
        let mut rz: f64 = r.iter().zip(&z).map(|(r, z)| r * z).sum();
        let scale: f64 = b.iter().map(|v| v * v).sum::<f64>().max(f64::MIN_POSITIVE);
        let mut ap = vec![0.0; n];
        for _ in 0..CG_ITERATIONS {
            if r.iter().map(|v| v * v).sum::<f64>() <= tolerance * scale {
                break;
            }
            self.apply(shift, &p, &mut ap);
            let pap: f64 = p.iter().zip(&ap).map(|(p, a)| p * a).sum();
            if !(pap > 0.0) {
                break;
            }
            let alpha = rz / pap;
            for i in 0..n {
                y[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
                z[i] = r[i] * inverse[i];
            }
            let rz_next: f64 = r.iter().zip(&z).map(|(r, z)| r * z).sum();
            let beta = rz_next / rz;
            rz = rz_next;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Normal equations of random samples on random triangles of a few wedges, plus the
        /// proximal shift: the conjugate gradients give the dense answer.
        #[test]
        fn conjugate_gradients_match_a_dense_solve(
            n in 3usize..12,
            samples in proptest::collection::vec(
                (0usize..100, 0usize..100, 0usize..100, 0.0f64..1.0, 0.0f64..1.0, -2.0f64..2.0),
                1..40,
            ),
            shift in 1e-4f64..1.0,
        ) {
            let mut entries = Vec::new();
            let mut dense = vec![vec![0.0; n]; n];
            let mut b = vec![0.0; n];
            for &(i, j, k, s, t, target) in &samples {
                let wedges = [i % n, j % n, k % n];
                let (s, t) = (s.sqrt(), t);
                let w = [1.0 - s, s * (1.0 - t), s * t];
                for x in 0..3 {
                    b[wedges[x]] += w[x] * target;
                    for y in 0..3 {
                        entries.push((wedges[x] as u32, wedges[y] as u32, w[x] * w[y]));
                        dense[wedges[x]][wedges[y]] += w[x] * w[y];
                    }
                }
            }
            for (i, row) in dense.iter_mut().enumerate() {
                row[i] += shift;
            }
            let (cells, values): (Vec<(u32, u32)>, Vec<f64>) =
                entries.iter().map(|&(r, c, v)| ((r, c), v)).unzip();
            let pattern = Pattern::new(n, &cells);
            let mut stored = vec![0.0; pattern.columns.len()];
            for (slot, v) in pattern.slots.iter().zip(values) {
                stored[*slot as usize] += v;
            }
            let csr = Csr::new(&pattern, stored);
            let got = csr.solve(shift, &b, vec![0.0; n], 1e-28);
            let want = crate::test_support::dense_solve(dense, b);
            for (g, w) in got.iter().zip(&want) {
                prop_assert!((g - w).abs() <= 1e-7 * (1.0 + w.abs()), "{got:?} vs {want:?}");
            }
        }
    }
}
