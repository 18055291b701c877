//! The triangle budget of a mesh made of parts (see [`super::simplify_parts_chain`]): each
//! part's share of a level, the goal of the level, the parts' cost caps, and the parts that
//! are finished. The engine asks the [`Budget`] whether to go on, and whether to pass over a
//! collapse; the two-pass policy that sets goals and caps lives here too.

use super::{Simplifier, SimplifyOptions, Target};
use crate::{Error, Pose, SkinnedMesh};
use std::ops::Range;

/// How far one level goes: a triangle count for the whole mesh, or one for each part.
pub(super) enum Goal {
    Total(usize),
    PerPart(Vec<usize>),
}

/// Live triangles per part against the current level's goal and caps.
pub(super) struct Budget {
    /// The part of every input triangle.
    part_of_triangle: Vec<u32>,
    /// Live input triangles of each part.
    input: Vec<usize>,
    /// Live triangles of each part now.
    live: Vec<usize>,
    /// The triangle group (a glTF primitive: one material) of every input triangle.
    group_of_triangle: Vec<u32>,
    /// Live triangles of each group now.
    group_live: Vec<usize>,
    goal: Goal,
    /// The current level's cost cap of each part, if any: collapses that remove a triangle
    /// of a part and cost more than its cap are passed over.
    caps: Option<Vec<f64>>,
}

impl Budget {
    /// The budget of a mesh whose triangles are in `triangle_group`, with `part_of_group`
    /// (from [`part_of_group`]) and `parts` parts; only `tri_alive` triangles count.
    pub(super) fn new(
        triangle_group: &[u32],
        part_of_group: &[u32],
        parts: usize,
        tri_alive: &[bool],
    ) -> Self {
        let part_of_triangle: Vec<u32> = triangle_group
            .iter()
            .map(|&g| part_of_group[g as usize])
            .collect();
        let mut live = vec![0usize; parts];
        for (t, &alive) in tri_alive.iter().enumerate() {
            if alive {
                live[part_of_triangle[t] as usize] += 1;
            }
        }
        let groups = triangle_group.iter().max().map_or(0, |&g| g as usize + 1);
        let mut group_live = vec![0usize; groups];
        for (t, &alive) in tri_alive.iter().enumerate() {
            if alive {
                group_live[triangle_group[t] as usize] += 1;
            }
        }
        let total = live.iter().sum();
        Budget {
            part_of_triangle,
            input: live.clone(),
            live,
            group_of_triangle: triangle_group.to_vec(),
            group_live,
            goal: Goal::Total(total),
            caps: None,
        }
    }

    /// The part of triangle `t`.
    pub(super) fn part(&self, t: u32) -> usize {
        self.part_of_triangle[t as usize] as usize
    }

    /// Live triangles of the whole mesh.
    pub(super) fn live_triangles(&self) -> usize {
        self.live.iter().sum()
    }

    /// Live triangles of each part.
    pub(super) fn part_live(&self) -> &[usize] {
        &self.live
    }

    /// Counts the removal of triangle `t`.
    pub(super) fn remove(&mut self, t: u32) {
        let p = self.part(t);
        self.live[p] -= 1;
        self.group_live[self.group_of_triangle[t as usize] as usize] -= 1;
    }

    /// Sets the goal of the next level.
    pub(super) fn set_goal(&mut self, goal: Goal) {
        self.goal = goal;
    }

    /// Sets (or clears) the cost caps of the next level.
    pub(super) fn set_caps(&mut self, caps: Option<Vec<f64>>) {
        self.caps = caps;
    }

    /// The triangle count `target` asks of each part: a ratio of each part's input
    /// triangles, or a count spread in proportion to them (largest remainders first, so the
    /// shares add up to the count).
    pub(super) fn shares(&self, target: Target) -> Vec<usize> {
        let inputs = &self.input;
        match target {
            Target::Ratio(_) => inputs.iter().map(|&n| target.triangles(n)).collect(),
            Target::Triangles(n) => {
                let total: usize = inputs.iter().sum();
                if inputs.len() == 1 || total == 0 {
                    return inputs.iter().map(|_| n).collect();
                }
                let exact: Vec<f64> = inputs
                    .iter()
                    .map(|&m| n as f64 * m as f64 / total as f64)
                    .collect();
                let mut goals: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
                let mut order: Vec<usize> = (0..goals.len()).collect();
                order.sort_by(|&a, &b| {
                    let (ra, rb) = (exact[a] - exact[a].floor(), exact[b] - exact[b].floor());
                    rb.total_cmp(&ra).then(a.cmp(&b))
                });
                let short = n.saturating_sub(goals.iter().sum());
                for &p in order.iter().take(short) {
                    goals[p] += 1;
                }
                goals
            }
        }
    }

    /// Whether the mesh, or some part, has more triangles than its goal.
    pub(super) fn above_goal(&self) -> bool {
        match &self.goal {
            Goal::Total(n) => self.live_triangles() > *n,
            Goal::PerPart(goals) => self.live.iter().zip(goals).any(|(l, g)| l > g),
        }
    }

    /// Whether to pass over, for this level, a collapse of this cost that removes the
    /// triangles `shared`: it would only remove triangles of parts that met their goals
    /// (with several per-part goals), or it removes a triangle of a part whose cap it exceeds.
    pub(super) fn passes_over(&self, shared: &[u32], cost: f64) -> bool {
        let several = matches!(&self.goal, Goal::PerPart(g) if g.len() > 1);
        (several && self.removes_from_finished_part(shared)) || self.over_cap(shared, cost)
    }

    /// Whether a collapse removing the triangles `shared` would remove triangles of parts
    /// that have met their goals only.
    fn removes_from_finished_part(&self, shared: &[u32]) -> bool {
        let Goal::PerPart(goals) = &self.goal else {
            return false;
        };
        shared.iter().all(|&t| {
            let p = self.part(t);
            self.live[p] <= goals[p]
        })
    }

    /// Whether a collapse of this cost, removing the triangles `shared`, removes a triangle of
    /// a part whose cost cap it exceeds.
    fn over_cap(&self, shared: &[u32], cost: f64) -> bool {
        let Some(caps) = &self.caps else {
            return false;
        };
        shared.iter().any(|&t| cost > caps[self.part(t)])
    }

    /// Whether removing the triangles `shared` would leave some part without triangles.
    pub(super) fn empties_a_part(&self, shared: &[u32]) -> bool {
        shared.iter().any(|&t| {
            let p = self.part(t);
            let removed = shared.iter().filter(|&&u| self.part(u) == p).count();
            removed >= self.live[p]
        })
    }

    /// Whether removing the triangles `shared` would leave a triangle group (a primitive,
    /// one material) with none: a LOD must keep every part of the character it shows
    /// (BrainStem at 5% used to lose two of its ~60 primitives whole while others kept
    /// hundreds of triangles).
    pub(super) fn empties_a_group(&self, shared: &[u32]) -> bool {
        let group = |t: u32| self.group_of_triangle[t as usize];
        shared.iter().any(|&t| {
            let g = group(t);
            let removed = shared.iter().filter(|&&u| group(u) == g).count();
            removed >= self.group_live[g as usize]
        })
    }
}

/// The part of each triangle group (all 0 without parts), checking that the ranges are
/// disjoint and cover every group the mesh uses.
pub(super) fn part_of_group(mesh: &SkinnedMesh, parts: &[Range<u32>]) -> Result<Vec<u32>, Error> {
    let groups = mesh
        .triangle_group
        .iter()
        .max()
        .map_or(0, |&g| g as usize + 1);
    if parts.is_empty() {
        return Ok(vec![0; groups]);
    }
    let mut part = vec![u32::MAX; groups];
    for (p, r) in parts.iter().enumerate() {
        for g in r.clone() {
            if let Some(slot) = part.get_mut(g as usize) {
                if *slot != u32::MAX {
                    return Err(Error::InvalidOptions(format!(
                        "parts {} and {p} both claim triangle group {g}",
                        *slot
                    )));
                }
                *slot = p as u32;
            }
        }
    }
    if let Some(t) = mesh
        .triangle_group
        .iter()
        .position(|&g| part[g as usize] == u32::MAX)
    {
        return Err(Error::InvalidOptions(format!(
            "triangle {t} is in group {}, which no part claims",
            mesh.triangle_group[t]
        )));
    }
    Ok(part)
}

/// What the first pass of [`super::simplify_parts_chain`] found for each level: the triangle
/// count the shared pass aims at, and each part's cost cap where some part is held up.
pub(super) struct Levels {
    /// Per level: the sum over parts of the larger of each part's share and what it kept.
    pub(super) counts: Vec<usize>,
    /// Per level: the parts' cost caps, where some part is held up above its share.
    pub(super) caps: Vec<Option<Vec<f64>>>,
}

/// The first pass of [`super::simplify_parts_chain`]: simplifies every part of
/// `simplifier` to its own share of each target (levels in `order`, coarsening) to find out
/// how far each part can go, and, when some part is held up, each part's costliest collapse
/// alone. `progress` receives the live triangle count now and then.
pub(super) fn plan_levels(
    simplifier: &mut Simplifier,
    mesh: &SkinnedMesh,
    parts: &[Range<u32>],
    targets: &[Target],
    order: &[usize],
    options: &SimplifyOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<Levels, Error> {
    let goals: Vec<Vec<usize>> = targets.iter().map(|&t| simplifier.goals(t)).collect();
    let mut counts = vec![0; targets.len()];
    let mut held_up = vec![false; targets.len()];
    for &i in order {
        simplifier.simplify_each_to(targets[i], progress);
        let live = simplifier.part_triangle_counts();
        // A collapse removes one or two triangles: that far above its goal, a part is
        // on target, not held up.
        held_up[i] = live.iter().zip(&goals[i]).any(|(&l, &g)| l > g + 2);
        counts[i] = live.iter().zip(&goals[i]).map(|(&l, &g)| l.max(g)).sum();
    }
    let mut caps: Vec<Option<Vec<f64>>> = vec![None; targets.len()];
    if held_up.iter().any(|&h| h) {
        let fit = simplifier.fit_poses();
        caps = alone_costs(mesh, fit, parts, &goals, order, options)?
            .into_iter()
            .zip(&held_up)
            .map(|(c, &h)| h.then_some(c))
            .collect();
    }
    Ok(Levels { counts, caps })
}

/// For every level (indexed as `goals`, each part's share of it), the costliest collapse each
/// part needs to reach its share when simplified alone: the part's triangles cut from the
/// mesh, so that its borders with the other parts are open borders, with the poses `fit` the
/// whole mesh's simplifier uses (the same cost units, even where a part alone would be rigid
/// and the whole not). Levels run in `order`, coarsening.
fn alone_costs(
    mesh: &SkinnedMesh,
    fit: &[Pose],
    parts: &[Range<u32>],
    goals: &[Vec<usize>],
    order: &[usize],
    options: &SimplifyOptions,
) -> Result<Vec<Vec<f64>>, Error> {
    let alone_options = SimplifyOptions {
        include_bind_pose: false,
        reduce_rigid: false,
        ..options.clone()
    };
    let mut costs = vec![vec![0.0; parts.len()]; goals.len()];
    for (p, range) in parts.iter().enumerate() {
        let mut alone = Simplifier::new(&mesh.groups(range.clone()), fit, &alone_options)?;
        for &i in order {
            alone.simplify_to(Target::Triangles(goals[i][p]), &mut |_| {});
            costs[i][p] = alone.costliest_applied();
        }
    }
    Ok(costs)
}
