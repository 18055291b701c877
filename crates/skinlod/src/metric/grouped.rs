//! A LOD measured as a whole and, in the same pass, each of its triangle groups (a glTF
//! mesh's primitives) as a LOD of that group of the original.
//!
//! Measured from scratch, every group's own two-sided distance repeats the whole mesh's
//! queries on the same surfaces, and doubles the cost of a report. It need not: if the
//! triangle of the whole LOD nearest to a sample of group `g` belongs to group `g`, its
//! distance is also the nearest distance within group `g` (a minimum over a set, attained in
//! a subset of it, is the minimum over the subset). Only the samples whose nearest triangle lies
//! in another group, near a border between materials, need a query restricted to the group. So
//! the groups' figures cost little beyond the whole mesh's, and are exact for their samples.
//!
//! The samples of group `g` in a pose are the whole surface's area samples that fall on `g`'s
//! triangles (the whole surface's are area-weighted, so these are area-weighted over `g`),
//! topped up with samples drawn on `g` alone up to a minimum per group, so that a small
//! primitive is not measured with a handful; its vertex samples are the vertices its
//! triangles use. Its distances are divided by `g`'s own posed bounding-box diagonal, as
//! if it were a mesh of its own. The whole mesh's figures are exactly [`Reference`]'s.

use super::{
    nan_max, posed_positions, safe_vertex_triangles, seeded_over_poses, two_sided_stats,
    vertex_ranks, Answer, DistanceStats, ErrorReport, MetricOptions, Reference, Seeds, Summary,
    Surface, NAN_STATS,
};
use crate::mesh::SkinnedMesh;
use crate::pose::PoseSet;
use glam::DVec3;

/// The original posed at every pose, as a whole and per triangle group, prepared once for
/// measuring any number of LODs with [`GroupedReference::evaluate`]. As [`Reference`], it
/// keeps the first pose's surfaces (the whole and each group's) and refits copies of their
/// trees to the other poses as it measures them.
pub struct GroupedReference {
    whole: Reference,
    layout: Layout,
    min_samples: usize,
    /// The first pose's surface of each group: its triangles alone (for queries restricted
    /// to the group, its own diagonal and its top-up samples); `None` for a group without
    /// triangles.
    first_parts: Vec<Option<Surface>>,
}

/// [`GroupedReference::evaluate`]'s answer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GroupedReport {
    /// The whole mesh, exactly as [`Reference::evaluate`] measures it.
    pub whole: ErrorReport,
    /// Per group: the LOD's triangles of the group against the original's; `None` when either
    /// has none (a group simplified away has no distance of its own; the whole mesh's figures
    /// see its loss).
    pub groups: Vec<Option<ErrorReport>>,
}

impl GroupedReference {
    /// Prepares `original` at every pose of `poses`, measured with `options` as a whole,
    /// and its groups `0..groups` (of [`SkinnedMesh::triangle_group`]; triangles of other
    /// groups count in the whole only) with at least `min_samples` area samples each.
    pub fn new(
        original: &SkinnedMesh,
        poses: &PoseSet,
        options: &MetricOptions,
        groups: usize,
        min_samples: usize,
    ) -> GroupedReference {
        let whole = Reference::new(original, poses, options);
        let layout = Layout::new(original, groups);
        let first_parts = match (&whole.first, whole.posed.first()) {
            (Some(first), Some(posed)) => layout.parts(posed, first, options, min_samples, None),
            _ => Vec::new(),
        };
        GroupedReference {
            whole,
            layout,
            min_samples,
            first_parts,
        }
    }

    /// `f` of the original's whole surface and group surfaces in pose `k`: the first pose's,
    /// or their trees refitted.
    fn with_pose<R>(&self, k: usize, f: impl FnOnce(&Surface, &[Option<Surface>]) -> R) -> R {
        self.whole.with_surface(k, |whole| {
            if k == 0 {
                return f(whole, &self.first_parts);
            }
            let options = &self.whole.options.for_pose(k);
            let posed = &self.whole.posed[k];
            let template = Some(&self.first_parts[..]);
            let parts = self
                .layout
                .parts(posed, whole, options, self.min_samples, template);
            f(whole, &parts)
        })
    }

    /// Measures `simplified` (its groups numbered as the original's) as a whole and group by
    /// group, at every pose, each mesh posed with its own weights.
    pub fn evaluate(&self, simplified: &SkinnedMesh) -> GroupedReport {
        self.evaluate_many(&[simplified])
            .pop()
            .expect("one report per mesh")
    }

    /// [`GroupedReference::evaluate`] of each of `simplified` (e.g. the levels of a LOD
    /// chain), with each pose's original posed once for all of them.
    pub fn evaluate_many(&self, simplified: &[&SkinnedMesh]) -> Vec<GroupedReport> {
        let groups = self.layout.members.len();
        let layouts: Vec<Layout> = simplified.iter().map(|m| Layout::new(m, groups)).collect();
        // Per LOD: pose 0's seeds, and its trees to refit in the others.
        type First = Vec<(Option<PoseSeeds>, Surface, Vec<Option<Surface>>)>;
        let measure = |k: usize, first: Option<&First>| {
            let options = &self.whole.options.for_pose(k);
            self.with_pose(k, |original, original_parts| {
                let mut stats = Vec::with_capacity(simplified.len());
                let mut next: First = Vec::with_capacity(simplified.len());
                for (m, mesh) in simplified.iter().enumerate() {
                    let lod_layout = &layouts[m];
                    let triangles = &lod_layout.triangles;
                    let posed = posed_positions(&self.whole.poses[k], mesh);
                    let template = first.map(|f| &f[m]);
                    let lod = match template {
                        Some((_, t, _)) => t.reposed(&posed, triangles, options),
                        None => Surface::new(&posed, triangles, options),
                    };
                    let parts_template = template.map(|(_, _, p)| &p[..]);
                    let lod_parts =
                        lod_layout.parts(&posed, &lod, options, self.min_samples, parts_template);
                    let a = (original, original_parts, &self.layout);
                    let b = (&lod, lod_parts.as_slice(), lod_layout);
                    let seeds = template.and_then(|(s, _, _)| s.as_ref());
                    let (st, seeds) = measure_pose(a, b, seeds);
                    stats.push(st);
                    next.push((seeds, lod, lod_parts));
                }
                (stats, Some(next))
            })
        };
        let per_pose = seeded_over_poses(self.whole.poses.len(), measure);
        let fit_count = self.whole.fit_count;
        (0..simplified.len())
            .map(|m| {
                let summarise = |pick: &dyn Fn(&PoseStats) -> Option<DistanceStats>| {
                    let over = |poses: &[Vec<PoseStats>]| -> Option<Vec<DistanceStats>> {
                        poses.iter().map(|p| pick(&p[m])).collect()
                    };
                    Some(ErrorReport {
                        fit: Summary::from_poses(over(&per_pose[..fit_count])?),
                        heldout: Summary::from_poses(over(&per_pose[fit_count..])?),
                    })
                };
                let whole = summarise(&|p| Some(p.0)).unwrap_or_default();
                let lod_layout = &layouts[m];
                let groups = (0..groups)
                    .map(|g| {
                        let present =
                            self.layout.members[g].is_some() && lod_layout.members[g].is_some();
                        present.then(|| summarise(&|p| p.1[g])).flatten()
                    })
                    .collect();
                GroupedReport { whole, groups }
            })
            .collect()
    }
}

/// One pose's figures: the whole mesh's, and each group's (`None` for a group either mesh
/// lacks).
type PoseStats = (DistanceStats, Vec<Option<DistanceStats>>);

/// A group of a mesh: its triangles in the numbering of its own vertices, and those
/// vertices' indices in the whole mesh (in increasing order).
type Member = (Vec<[u32; 3]>, Vec<u32>);

/// One side of a comparison in one pose: the whole posed surface, its groups' own surfaces,
/// and how its samples map onto groups.
type Side<'a> = (&'a Surface, &'a [Option<Surface>], &'a Layout);

/// The whole mesh's two-sided distance in one pose, and each group's, from one query per
/// sample of the whole surfaces plus the restricted queries near group borders; the queries
/// of the whole surfaces and of the top-ups seeded by another pose's `seeds` ([`Seeds`]),
/// which change no figure, and this pose's seeds for others.
fn measure_pose(a: Side, b: Side, seeds: Option<&PoseSeeds>) -> (PoseStats, Option<PoseSeeds>) {
    let (a_whole, a_parts, a_layout) = a;
    let (b_whole, b_parts, b_layout) = b;
    let ab = b_whole.sample_distances(a_whole, seeds.map(|s| &s.ab));
    let ba = a_whole.sample_distances(b_whole, seeds.map(|s| &s.ba));
    let plain = |v: &[Answer]| v.iter().map(|x| x.d).collect::<Vec<f64>>();
    let whole = two_sided_stats(
        (&plain(&ab), a_whole.area_count),
        (&plain(&ba), b_whole.area_count),
        a_whole.diagonal(),
    );
    let groups = a_layout.members.len();
    if !a_whole.is_valid() || !b_whole.is_valid() {
        return ((whole, vec![Some(NAN_STATS); groups]), None);
    }
    let (a_side, a_top, a_within) = group_distances(
        (a_whole, a_parts, a_layout),
        &ab,
        (b_layout, b_parts),
        seeds.map(|s| (&s.a_top[..], &s.a_within)),
    );
    let (b_side, b_top, b_within) = group_distances(
        (b_whole, b_parts, b_layout),
        &ba,
        (a_layout, a_parts),
        seeds.map(|s| (&s.b_top[..], &s.b_within)),
    );
    let next = PoseSeeds {
        ab: Seeds::new(a_whole, &ab),
        ba: Seeds::new(b_whole, &ba),
        a_top,
        b_top,
        a_within,
        b_within,
    };
    let stats = a_side
        .into_iter()
        .zip(b_side)
        .enumerate()
        .map(|(g, (a, b))| {
            let (a, b, part) = (a?, b?, a_parts[g].as_ref()?);
            Some(two_sided_stats((&a.0, a.1), (&b.0, b.1), part.diagonal()))
        })
        .collect();
    ((whole, stats), Some(next))
}

/// Where one pose's queries found their triangles ([`Seeds`]), to start another pose's: the
/// whole surfaces' samples both ways, each group's top-up samples both ways, and the
/// queries restricted to a group both ways.
struct PoseSeeds {
    ab: Seeds,
    ba: Seeds,
    a_top: Vec<Option<Seeds>>,
    b_top: Vec<Option<Seeds>>,
    a_within: WithinSeeds,
    b_within: WithinSeeds,
}

/// Where one side's queries restricted to a group ([`group_distances`]) found their
/// triangles (of that group's own surface), for the same queries in another pose: a sample
/// near a border between groups is near it in every pose, and its nearest triangle of its
/// own group rarely changes. Area samples are drawn anew in each pose, so theirs are kept
/// per triangle of the sampled surface (the last sample's), the vertices' per group and
/// vertex of the group; `u32::MAX` where none was made.
struct WithinSeeds {
    by_triangle: Vec<u32>,
    by_vertex: Vec<Vec<u32>>,
}

/// The distances of each group's samples of one side, the seeds of its top-up queries, and
/// those of its restricted queries.
type GroupDistances = (
    Vec<Option<(Vec<f64>, usize)>>,
    Vec<Option<Seeds>>,
    WithinSeeds,
);

/// Per group of `from`: the distances of its samples to the same group of the other mesh
/// (area samples first, then vertices) and how many are area samples; `None` for a group
/// either mesh lacks. `nearest` holds the whole surfaces' answers for `from`'s samples.
///
/// The top-up queries are seeded by `seeds` (another pose's, per group), the restricted
/// ones by its [`WithinSeeds`]; the seeds of this pose's come back with the distances.
fn group_distances(
    (from, from_parts, from_layout): Side,
    nearest: &[Answer],
    (to_layout, to_parts): (&Layout, &[Option<Surface>]),
    seeds: Option<(&[Option<Seeds>], &WithinSeeds)>,
) -> GroupDistances {
    let groups = from_layout.members.len();
    let (top_in, within_in) = match seeds {
        Some((top, within)) => (Some(top), Some(within)),
        None => (None, None),
    };
    let mut within_out = WithinSeeds {
        by_triangle: vec![u32::MAX; from_layout.group_of.len()],
        by_vertex: from_layout
            .members
            .iter()
            .map(|m| {
                m.as_ref()
                    .map_or(Vec::new(), |(_, v)| vec![u32::MAX; v.len()])
            })
            .collect(),
    };
    // The nearest distance within group `g` of the other mesh: the whole one when its
    // triangle is in `g` (a bound of the whole distance on a vertex only where it is not
    // above `cap`, the group's own largest area-sample distance: then it cannot change the
    // group's maximum either), else a query of the group alone, hinted by the group's last
    // answer (samples come in surface order, so that triangle is near) and by `seed`, where
    // another pose's same query ended, and capped likewise. With the triangle it found (of
    // the group's surface; `u32::MAX` for none or no query), as the seed of other poses.
    let mut hints: Vec<Option<u32>> = vec![None; groups];
    let mut within = |g: usize, a: Answer, p: DVec3, cap: Option<f64>, seed: u32| -> (f64, u32) {
        let in_group =
            a.triangle != u32::MAX && to_layout.group_of[a.triangle as usize] == g as u32;
        if in_group && (a.exact || cap.is_some_and(|c| a.d <= c)) {
            return (a.d, u32::MAX);
        }
        match (&to_parts[g], a.d.is_nan()) {
            (_, true) => (a.d, u32::MAX),
            (None, false) => (f64::INFINITY, u32::MAX),
            (Some(s), false) => {
                let a = s.answer(p, hints[g], seed, cap);
                if a.triangle != u32::MAX {
                    hints[g] = Some(a.triangle);
                }
                (a.d, a.triangle)
            }
        }
    };
    let mut out: Vec<Option<(Vec<f64>, usize)>> = (0..groups)
        .map(|g| (from_parts[g].is_some() && to_parts[g].is_some()).then(|| (Vec::new(), 0)))
        .collect();
    // Area samples of the whole surface, each in its triangle's group.
    for i in 0..from.area_count {
        let t = from.area_triangles[i] as usize;
        let g = from_layout.group_of[t] as usize;
        if let Some(Some((d, _))) = out.get_mut(g) {
            let seed = within_in.map_or(u32::MAX, |w| w.by_triangle[t]);
            let (x, found) = within(g, nearest[i], from.samples[i], None, seed);
            d.push(x);
            if found != u32::MAX {
                within_out.by_triangle[t] = found;
            }
        }
    }
    let mut top_seeds: Vec<Option<Seeds>> = (0..groups).map(|_| None).collect();
    for (g, slot) in out.iter_mut().enumerate() {
        let Some((d, area)) = slot else { continue };
        let (Some(own), Some(to)) = (&from_parts[g], &to_parts[g]) else {
            continue;
        };
        // The group's top-up samples, measured against the group alone directly.
        let seed = top_in.and_then(|s| s.get(g)).and_then(|s| s.as_ref());
        let top = to.area_distances(own, seed);
        d.extend(top.iter().map(|a| a.d));
        *area = d.len();
        let cap = d.iter().fold(0.0, |m, &x| nan_max(m, x));
        let cap = cap.is_finite().then_some(cap);
        let (_, vertices) = from_layout.members[g].as_ref().expect("group present");
        // Each vertex's triangle of the other mesh's group (its own surface's numbering),
        // to seed the top-ups of other poses on the triangles around it: the restricted
        // query's, else the whole query's where that lies in the group.
        let mut vertex_seeds = Vec::with_capacity(vertices.len());
        for (k, &v) in vertices.iter().enumerate() {
            let i = from.area_count + from_layout.rank[v as usize] as usize;
            let seed = within_in.map_or(u32::MAX, |w| w.by_vertex[g][k]);
            let (x, found) = within(g, nearest[i], from.samples[i], cap, seed);
            d.push(x);
            within_out.by_vertex[g][k] = found;
            let t = nearest[i].triangle;
            vertex_seeds.push(if found != u32::MAX {
                found
            } else if t != u32::MAX && to_layout.group_of[t as usize] == g as u32 {
                to_layout.local[t as usize]
            } else {
                u32::MAX
            });
        }
        top_seeds[g] = Some(Seeds::with_vertices(own, &top, vertex_seeds));
    }
    (out, top_seeds, within_out)
}

/// How a mesh's triangles and vertex samples fall into groups (fixed for all poses).
struct Layout {
    /// The mesh's triangles as vertex indices (as [`Surface`]s are built from them).
    triangles: Vec<[u32; 3]>,
    /// The group of each triangle (`u32::MAX` for groups past the ones measured).
    group_of: Vec<u32>,
    /// Each triangle's index among its group's (in its group's own surface).
    local: Vec<u32>,
    /// Per group, `None` for a group without triangles.
    members: Vec<Option<Member>>,
    /// Per vertex of the mesh: its place among the vertices any triangle uses (the order of
    /// a [`Surface`]'s vertex samples), `u32::MAX` for an unused one.
    rank: Vec<u32>,
}

impl Layout {
    fn new(mesh: &SkinnedMesh, groups: usize) -> Layout {
        let triangles = safe_vertex_triangles(mesh);
        let group_of: Vec<u32> = (0..triangles.len())
            .map(|t| {
                let g = mesh.triangle_group.get(t).copied().unwrap_or(u32::MAX);
                if (g as usize) < groups {
                    g
                } else {
                    u32::MAX
                }
            })
            .collect();
        let rank = vertex_ranks(mesh.positions.len(), &triangles);
        let mut by_group: Vec<Vec<[u32; 3]>> = vec![Vec::new(); groups];
        let mut local = vec![u32::MAX; triangles.len()];
        for ((tri, &g), l) in triangles.iter().zip(&group_of).zip(&mut local) {
            if let Some(list) = by_group.get_mut(g as usize) {
                *l = list.len() as u32;
                list.push(*tri);
            }
        }
        let members = by_group
            .into_iter()
            .map(|tris| {
                if tris.is_empty() {
                    return None;
                }
                let mut vertices: Vec<u32> = tris.iter().flatten().copied().collect();
                vertices.sort_unstable();
                vertices.dedup();
                let local = |v: u32| {
                    // Indices past the vertex list stay past the local one, so the group's
                    // surface is invalid exactly when the whole one is.
                    vertices.binary_search(&v).map_or(u32::MAX, |i| i as u32)
                };
                let tris = tris.iter().map(|t| t.map(local)).collect();
                Some((tris, vertices))
            })
            .collect();
        Layout {
            triangles,
            group_of,
            local,
            members,
            rank,
        }
    }

    /// Each group's own surface in the pose whose positions are `posed` and whose whole
    /// surface is `whole`: refitted from `template` where given, with top-up samples so
    /// that the whole surface's samples on the group and its own make `min_samples`.
    fn parts(
        &self,
        posed: &[DVec3],
        whole: &Surface,
        options: &MetricOptions,
        min_samples: usize,
        template: Option<&[Option<Surface>]>,
    ) -> Vec<Option<Surface>> {
        let mut on_group = vec![0usize; self.members.len()];
        for &t in &whole.area_triangles {
            if let Some(c) = on_group.get_mut(self.group_of[t as usize] as usize) {
                *c += 1;
            }
        }
        self.members
            .iter()
            .enumerate()
            .map(|(g, member)| {
                let (tris, vertices) = member.as_ref()?;
                let positions: Vec<DVec3> = vertices
                    .iter()
                    .map(|&v| posed.get(v as usize).copied().unwrap_or(DVec3::NAN))
                    .collect();
                let own = MetricOptions {
                    samples: min_samples.saturating_sub(on_group[g]),
                    // A stream of its own per group, so that top-ups are not the whole
                    // surface's first samples again.
                    seed: options.seed ^ (g as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    ..options.clone()
                };
                Some(match template.and_then(|t| t[g].as_ref()) {
                    Some(t) => t.reposed(&positions, tris, &own),
                    None => Surface::new(&positions, tris, &own),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models;
    use proptest::prelude::*;

    /// The brute-force answer: each group of the original and of the LOD as a mesh of its
    /// own, its samples being the ones the grouped measure uses, every distance by a loop
    /// over all triangles of the group.
    fn brute_force(
        a: (&[DVec3], &[[u32; 3]], &[u32]),
        b: (&[DVec3], &[[u32; 3]], &[u32]),
        a_samples: (&[DVec3], usize),
        b_samples: (&[DVec3], usize),
        g: u32,
        diagonal: f64,
    ) -> DistanceStats {
        let nearest = |(pos, tris, groups): (&[DVec3], &[[u32; 3]], &[u32]), p: DVec3| {
            tris.iter()
                .zip(groups)
                .filter(|(_, &h)| h == g)
                .map(|(t, _)| {
                    let [x, y, z] = t.map(|i| pos[i as usize]);
                    super::super::point_triangle_squared(p, x, y, z).sqrt()
                })
                .fold(f64::INFINITY, f64::min)
        };
        let ab: Vec<f64> = a_samples.0.iter().map(|&p| nearest(b, p)).collect();
        let ba: Vec<f64> = b_samples.0.iter().map(|&p| nearest(a, p)).collect();
        two_sided_stats((&ab, a_samples.1), (&ba, b_samples.1), diagonal)
    }

    /// The samples of group `g` of a side, in the order the grouped measure uses them.
    fn group_samples(
        whole: &Surface,
        layout: &Layout,
        part: &Surface,
        g: u32,
    ) -> (Vec<DVec3>, usize) {
        let mut out: Vec<DVec3> = (0..whole.area_count)
            .filter(|&i| layout.group_of[whole.area_triangles[i] as usize] == g)
            .map(|i| whole.samples[i])
            .collect();
        out.extend_from_slice(part.area_samples());
        let area = out.len();
        let (_, vertices) = layout.members[g as usize].as_ref().unwrap();
        out.extend(
            vertices
                .iter()
                .map(|&v| whole.samples[whole.area_count + layout.rank[v as usize] as usize]),
        );
        (out, area)
    }

    fn check_against_brute_force(
        seed: u64,
        keep_every: usize,
        min_samples: usize,
        pose_seeds: bool,
    ) {
        let mut model = models::column(0.05, 2);
        let groups = 3u32;
        let n = model.mesh.triangles.len();
        model.mesh.triangle_group = (0..n)
            .map(|t| ((t as u64).wrapping_mul(seed | 1) >> 3) as u32 % groups)
            .collect();
        // A "LOD": a subset of the triangles, moved off the surface a little.
        let mut lod = model.mesh.arrays().compact(|t| t % keep_every != 0);
        for (i, p) in lod.positions.iter_mut().enumerate() {
            *p += DVec3::splat(((i as u64 ^ seed) % 7) as f64 * 1e-3);
        }
        let options = MetricOptions {
            samples: 600,
            seed,
            pose_seeds,
        };
        let reference = GroupedReference::new(
            &model.mesh,
            &model.poses,
            &options,
            groups as usize,
            min_samples,
        );
        let report = reference.evaluate(&lod);
        // The whole mesh is measured exactly as Reference does.
        let plain = Reference::new(&model.mesh, &model.poses, &options).evaluate(&lod);
        assert_eq!(report.whole, plain);
        let lod_layout = Layout::new(&lod, groups as usize);
        let all: Vec<_> = model.poses.fit.iter().chain(&model.poses.heldout).collect();
        for g in 0..groups {
            let got = report.groups[g as usize]
                .as_ref()
                .expect("every group present");
            let per_pose: Vec<&DistanceStats> = got
                .fit
                .per_pose
                .iter()
                .chain(&got.heldout.per_pose)
                .collect();
            for (k, pose) in all.iter().enumerate() {
                let a_pos = posed_positions(pose, &model.mesh);
                let b_pos = posed_positions(pose, &lod);
                let (a_whole, a_parts) = reference.with_pose(k, |w, p| (w.clone(), p.to_vec()));
                let (a_whole, a_part) = (&a_whole, a_parts[g as usize].as_ref().unwrap());
                // The LOD's samples of pose k, drawn as the measure draws them.
                let pose_options = options.for_pose(k);
                let b_whole = Surface::new(&b_pos, &lod_layout.triangles, &pose_options);
                let b_parts = lod_layout.parts(&b_pos, &b_whole, &pose_options, min_samples, None);
                let b_part = b_parts[g as usize].as_ref().unwrap();
                let a_s = group_samples(a_whole, &reference.layout, a_part, g);
                let b_s = group_samples(&b_whole, &lod_layout, b_part, g);
                let want = brute_force(
                    (
                        &a_pos,
                        &reference.layout.triangles,
                        &reference.layout.group_of,
                    ),
                    (&b_pos, &lod_layout.triangles, &lod_layout.group_of),
                    (&a_s.0, a_s.1),
                    (&b_s.0, b_s.1),
                    g,
                    a_part.diagonal(),
                );
                let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs().max(1e-12);
                assert!(
                    close(per_pose[k].rms, want.rms) && close(per_pose[k].max, want.max),
                    "group {g} pose {k}: {:?} vs brute force {:?}",
                    per_pose[k],
                    want
                );
            }
        }
    }

    #[test]
    fn groups_match_brute_force_with_top_ups() {
        // 600 samples over 3 groups leave about 200 each: the minimum of 300 tops them up.
        check_against_brute_force(7, 5, 300, false);
    }

    #[test]
    fn groups_match_brute_force_with_a_seed_per_pose() {
        check_against_brute_force(7, 5, 300, true);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(6))]
        #[test]
        fn groups_match_brute_force(
            seed in 1u64..1000,
            keep in 2usize..6,
            min in 0usize..400,
            pose_seeds in any::<bool>(),
        ) {
            check_against_brute_force(seed, keep, min, pose_seeds);
        }
    }

    /// One pose of [`group_distances`] from a column of 3 interleaved groups to a LOD of
    /// it (every fifth triangle gone; with `shift`, its vertices moved off the surface by up
    /// to 6e-3), and what went into it.
    struct ThreeGroups {
        b_pos: Vec<DVec3>,
        a_layout: Layout,
        b_layout: Layout,
        a_whole: Surface,
        ab: Vec<Answer>,
        top: Vec<Option<Seeds>>,
        within: WithinSeeds,
    }

    fn three_groups(shift: bool) -> ThreeGroups {
        let mut model = models::column(0.05, 2);
        let groups = 3u32;
        let n = model.mesh.triangles.len();
        model.mesh.triangle_group = (0..n)
            .map(|t| ((t as u64).wrapping_mul(7) >> 3) as u32 % groups)
            .collect();
        let mut lod = model.mesh.arrays().compact(|t| t % 5 != 0);
        if shift {
            for (i, p) in lod.positions.iter_mut().enumerate() {
                *p += DVec3::splat((i % 7) as f64 * 1e-3);
            }
        }
        let options = MetricOptions {
            samples: 600,
            seed: 7,
            pose_seeds: true,
        };
        let pose = &model.poses.fit[1];
        let (a_pos, b_pos) = (
            posed_positions(pose, &model.mesh),
            posed_positions(pose, &lod),
        );
        let (a_layout, b_layout) = (
            Layout::new(&model.mesh, groups as usize),
            Layout::new(&lod, groups as usize),
        );
        let a_whole = Surface::new(&a_pos, &a_layout.triangles, &options);
        let b_whole = Surface::new(&b_pos, &b_layout.triangles, &options);
        let a_parts = a_layout.parts(&a_pos, &a_whole, &options, 300, None);
        let b_parts = b_layout.parts(&b_pos, &b_whole, &options, 300, None);
        let ab = b_whole.sample_distances(&a_whole, None);
        let (_, top, within) = group_distances(
            (&a_whole, &a_parts, &a_layout),
            &ab,
            (&b_layout, &b_parts),
            None,
        );
        ThreeGroups {
            b_pos,
            a_layout,
            b_layout,
            a_whole,
            ab,
            top,
            within,
        }
    }

    /// A restricted query leaves, as the seed of its sample's triangle for other poses, the
    /// triangle where it ended: one of the sample's own group nearest to it (by a loop over
    /// the group's triangles). Without that, the seeds would only prune less, so the figure
    /// tests above could not tell.
    #[test]
    fn restricted_queries_leave_their_nearest_triangles_as_seeds() {
        let ThreeGroups {
            b_pos,
            a_layout,
            b_layout,
            a_whole,
            ab,
            within,
            ..
        } = three_groups(true);
        // The last area sample of each triangle whose whole answer lay in another group.
        let mut last = vec![None; a_layout.group_of.len()];
        for i in 0..a_whole.area_count {
            let t = a_whole.area_triangles[i] as usize;
            let g = a_layout.group_of[t];
            if b_layout.group_of[ab[i].triangle as usize] != g {
                last[t] = Some(i);
            }
        }
        let mut checked = 0;
        for (t, i) in last.iter().enumerate() {
            let Some(i) = *i else {
                assert_eq!(
                    within.by_triangle[t],
                    u32::MAX,
                    "triangle {t}: no query, no seed"
                );
                continue;
            };
            let g = a_layout.group_of[t] as usize;
            let (tris, vertices) = b_layout.members[g].as_ref().expect("group in the LOD");
            let p = a_whole.samples[i];
            let distance = |local: &[u32; 3]| {
                let [x, y, z] = local.map(|v| b_pos[vertices[v as usize] as usize]);
                super::super::point_triangle_squared(p, x, y, z)
            };
            let best = tris.iter().map(distance).fold(f64::INFINITY, f64::min);
            let seed = within.by_triangle[t];
            assert!((seed as usize) < tris.len(), "triangle {t}: seed {seed}");
            assert!(
                distance(&tris[seed as usize]) <= best * (1.0 + 1e-12),
                "triangle {t}: the seed is not the nearest of its group"
            );
            checked += 1;
        }
        assert!(checked > 10, "only {checked} restricted queries");
    }

    /// A group's top-up seeds for its vertices are, in the numbering of the other mesh's
    /// group surface, the triangle the vertex's query found: its restricted query's, or
    /// the whole query's translated to the group (`Layout::local`). A wrong translation
    /// would still be a triangle of the group, only a worse seed, which figures cannot show.
    #[test]
    fn top_up_seeds_are_the_vertices_triangles_in_their_group() {
        let ThreeGroups {
            a_layout,
            b_layout,
            a_whole,
            ab,
            top,
            within,
            ..
        } = three_groups(false);
        let groups = a_layout.members.len();
        let (mut whole, mut restricted) = (0, 0);
        for g in 0..groups {
            let seeds = top[g].as_ref().expect("group in both");
            let (_, vertices) = a_layout.members[g].as_ref().expect("group");
            let (b_tris, b_vertices) = b_layout.members[g].as_ref().expect("group");
            assert_eq!(seeds.by_vertex.len(), vertices.len());
            for (k, &v) in vertices.iter().enumerate() {
                let seed = seeds.by_vertex[k];
                let found = within.by_vertex[g][k];
                if found != u32::MAX {
                    assert_eq!(seed, found, "group {g} vertex {v}");
                    restricted += 1;
                    continue;
                }
                let a = ab[a_whole.area_count + a_layout.rank[v as usize] as usize];
                assert_eq!(b_layout.group_of[a.triangle as usize], g as u32);
                let global = b_tris[seed as usize].map(|l| b_vertices[l as usize]);
                assert_eq!(
                    global, b_layout.triangles[a.triangle as usize],
                    "group {g} vertex {v}"
                );
                whole += 1;
            }
        }
        assert!(
            whole > 100 && restricted > 10,
            "{whole} whole, {restricted} restricted"
        );
    }

    #[test]
    fn a_group_simplified_away_has_no_figures() {
        let mut model = models::column(0.05, 2);
        let n = model.mesh.triangles.len();
        model.mesh.triangle_group = (0..n as u32).map(|t| t % 2).collect();
        let lod = model.mesh.arrays().compact(|t| t % 2 == 0);
        let reference = GroupedReference::new(
            &model.mesh,
            &model.poses,
            &MetricOptions {
                samples: 300,
                seed: 3,
                pose_seeds: false,
            },
            2,
            100,
        );
        let report = reference.evaluate(&lod);
        assert!(report.groups[0].is_some());
        assert!(report.groups[1].is_none());
        assert!(report.whole.heldout.rms > 0.0);
    }
}
