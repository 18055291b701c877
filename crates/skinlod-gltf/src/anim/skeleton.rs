//! The node hierarchy: rest transforms, a parents-first order and world transforms.

use crate::error::{ErrorKind, KResult};
use glam::{DMat4, DQuat, DVec3};
use gltf::json;

/// A local transform as translation, rotation and scale.
#[derive(Clone, Copy, Debug)]
pub(super) struct Trs {
    pub(super) t: DVec3,
    pub(super) r: DQuat,
    pub(super) s: DVec3,
}

impl Trs {
    fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.s, self.r, self.t)
    }
}

/// A node's local transform as the file gives it: a matrix, or TRS (which animation
/// channels replace one part of).
#[derive(Clone, Copy, Debug)]
pub(super) enum Local {
    Matrix(DMat4),
    Trs(Trs),
}

impl Local {
    fn matrix(&self) -> DMat4 {
        match self {
            Local::Matrix(m) => *m,
            Local::Trs(t) => t.matrix(),
        }
    }

    /// The transform as TRS (a matrix that does not decompose keeps its translation only).
    pub(super) fn trs(&self) -> Trs {
        match self {
            Local::Trs(t) => *t,
            Local::Matrix(m) => {
                let (s, r, t) = m.to_scale_rotation_translation();
                let ok = s.is_finite() && r.is_finite() && t.is_finite();
                if ok {
                    Trs { t, r, s }
                } else {
                    Trs {
                        t: m.w_axis.truncate(),
                        r: DQuat::IDENTITY,
                        s: DVec3::ONE,
                    }
                }
            }
        }
    }
}

/// The node hierarchy: parents, an order with parents first, and rest transforms.
#[derive(Debug)]
pub(crate) struct Hierarchy {
    pub(crate) parents: Vec<Option<usize>>,
    order: Vec<usize>,
    pub(super) rest: Vec<Local>,
    /// World matrices of the rest pose (every part starts from them).
    pub(super) rest_world: Vec<DMat4>,
}

impl Hierarchy {
    /// Reads the hierarchy, refusing a child that does not exist, a node with two parents
    /// and cycles.
    pub(crate) fn new(root: &json::Root) -> KResult<Hierarchy> {
        let n = root.nodes.len();
        let mut parents = vec![None; n];
        for (i, node) in root.nodes.iter().enumerate() {
            for c in node.children.iter().flatten() {
                let c = c.value();
                if c >= n {
                    return Err(ErrorKind::Invalid(format!(
                        "node {i} has child {c}, which does not exist"
                    )));
                }
                if let Some(p) = parents[c] {
                    return Err(ErrorKind::Invalid(format!(
                        "node {c} has two parents ({p} and {i}); glTF nodes form a forest"
                    )));
                }
                parents[c] = Some(i);
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut stack: Vec<usize> = (0..n).rev().filter(|&i| parents[i].is_none()).collect();
        while let Some(i) = stack.pop() {
            order.push(i);
            for c in root.nodes[i].children.iter().flatten().rev() {
                stack.push(c.value());
            }
        }
        if order.len() != n {
            return Err(ErrorKind::Invalid(
                "the node hierarchy has a cycle".to_string(),
            ));
        }
        let rest = root
            .nodes
            .iter()
            .map(|node| match node.matrix {
                Some(m) => Local::Matrix(DMat4::from_cols_array(&m.map(f64::from))),
                None => {
                    let t = node.translation.unwrap_or([0.0; 3]).map(f64::from);
                    let r = node.rotation.map(|q| q.0).unwrap_or([0.0, 0.0, 0.0, 1.0]);
                    let s = node.scale.unwrap_or([1.0; 3]).map(f64::from);
                    let q = DQuat::from_xyzw(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64);
                    Local::Trs(Trs {
                        t: DVec3::from_array(t),
                        r: if q.length_squared() > 0.0 {
                            q.normalize()
                        } else {
                            DQuat::IDENTITY
                        },
                        s: DVec3::from_array(s),
                    })
                }
            })
            .collect();
        let mut h = Hierarchy {
            parents,
            order,
            rest,
            rest_world: Vec::new(),
        };
        h.rest_world = h.world(&h.rest);
        Ok(h)
    }

    /// World matrices of every node with `clip` applied at time `t` (`None` = rest pose).
    pub(crate) fn world_at(&self, clip: Option<&super::Clip>, t: f64) -> Vec<DMat4> {
        let mut locals = self.rest.clone();
        if let Some(c) = clip {
            super::clips::apply_clip(c, t, &mut locals);
        }
        self.world(&locals)
    }

    /// World matrices of every node from its local transforms.
    pub(super) fn world(&self, locals: &[Local]) -> Vec<DMat4> {
        let mut world = vec![DMat4::IDENTITY; locals.len()];
        for &i in &self.order {
            let local = locals[i].matrix();
            world[i] = match self.parents[i] {
                Some(p) => world[p] * local,
                None => local,
            };
        }
        world
    }
}
