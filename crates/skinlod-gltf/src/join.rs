//! glTF meshes that share a border, simplified as one ([`skinlod::join`]).
//!
//! Exporters often write one surface as several meshes, one per material (RobotExpressive's
//! hands, head and torso are each two meshes welded along their material border). Each mesh
//! is still written back as itself; only the simplification sees them together, so that the
//! border they share stays shared instead of cracking open.

use crate::anim::skin_joints;
use crate::error::{ErrorKind, GltfError};
use crate::import::{AttributeColumn, AttributeLayout, Part, PartKind};
use crate::Asset;
use gltf::json::animation::Property;
use gltf::json::validation::Checked;
use skinlod::join::{weld_groups, JoinedMesh};
use skinlod::SkinnedMesh;

/// The coordinate frame a part's rest positions live in. Parts share a frame when the same
/// rest positions mean the same point in every pose: skinned parts of skins with the same
/// joints and inverse bind matrices (exporters often write one copy of the skin per mesh), or
/// rigid parts whose nodes are siblings with equal transforms that no animation moves.
#[derive(PartialEq)]
enum Frame {
    Skin {
        joints: Vec<usize>,
        inverse_binds: Vec<[u64; 16]>,
    },
    Node {
        parent: Option<usize>,
        transform: String,
    },
}

fn frame(asset: &Asset, part: &Part) -> Option<Frame> {
    let root = asset.document();
    match part.kind {
        PartKind::Skinned { skin, .. } => {
            // A skin that does not read is reported where poses are sampled; here it only
            // keeps its mesh on its own.
            let (joints, ibm) = skin_joints(&asset.doc, skin, "").ok()?;
            let inverse_binds = ibm
                .iter()
                .map(|m| m.to_cols_array().map(f64::to_bits))
                .collect();
            Some(Frame::Skin {
                joints,
                inverse_binds,
            })
        }
        PartKind::Rigid { node: None } => None,
        PartKind::Rigid { node: Some(node) } => {
            let animated = root.animations.iter().flat_map(|a| &a.channels).any(|c| {
                c.target.node.value() == node
                    && c.target.path != Checked::Valid(Property::MorphTargetWeights)
            });
            if animated {
                return None;
            }
            let parent = root
                .nodes
                .iter()
                .position(|n| n.children.iter().flatten().any(|c| c.value() == node));
            let n = &root.nodes[node];
            // Equal JSON is equal transforms; equal transforms written differently (a matrix
            // against TRS) are conservatively kept apart.
            let transform =
                serde_json::to_string(&(&n.matrix, &n.translation, &n.rotation, &n.scale))
                    .unwrap_or_default();
            Some(Frame::Node { parent, transform })
        }
    }
}

/// The asset's parts in groups to simplify together: parts in one coordinate frame (one
/// skin or identical copies of it, or rigid sibling nodes with equal transforms that no
/// animation moves) that meet, transitively, as long as the welded group stays a manifold
/// ([`skinlod::join::weld_groups`]). Every part is in exactly one group;
/// groups list their parts in increasing order and are ordered by their first part, so a file
/// without welded meshes gives `[[0], [1], ...]`.
pub fn welded_groups(asset: &Asset) -> Vec<Vec<usize>> {
    let frames: Vec<Option<Frame>> = asset.parts.iter().map(|p| frame(asset, p)).collect();
    let meshes: Vec<&SkinnedMesh> = asset.parts.iter().map(|p| &p.mesh).collect();
    weld_groups(&meshes, |i, j| {
        frames[i].is_some()
            && frames[i] == frames[j]
            && asset.parts[i].mesh.bone_count == asset.parts[j].mesh.bone_count
    })
}

/// Parts welded into one for simplification, and the way back to each part.
#[derive(Clone, Debug)]
pub struct JoinedParts {
    /// The parts joined, indices into [`Asset::parts`], increasing.
    pub members: Vec<usize>,
    /// A part standing for all of them, to sample poses for ([`crate::sample_poses_of`]) and
    /// simplify: the first member's kind and mesh index, the members' meshes welded (each
    /// member's primitives are consecutive triangle groups), the union of their attribute
    /// layouts, their primitives in member order. For a single member, that part itself.
    pub part: Part,
    /// The welding, for splitting a LOD back; `None` for a single member (nothing welded).
    joined: Option<JoinedMesh>,
    /// Each member's layout, to write its share of a LOD back in its own columns.
    layouts: Vec<AttributeLayout>,
}

impl JoinedParts {
    /// Joins the parts `members` (a group of [`welded_groups`], or any parts of one frame).
    pub fn new(asset: &Asset, members: &[usize]) -> Result<JoinedParts, GltfError> {
        let error = |m: String| GltfError::new(&asset.path, ErrorKind::Invalid(m));
        let parts: Vec<&Part> = members
            .iter()
            .map(|&i| {
                asset.parts.get(i).ok_or_else(|| {
                    error(format!(
                        "part {i} does not exist (the asset has {})",
                        asset.parts.len()
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
        let Some(first) = parts.first() else {
            return Err(error("no parts to join".into()));
        };
        if parts.len() == 1 {
            return Ok(JoinedParts {
                members: members.to_vec(),
                part: (*first).clone(),
                joined: None,
                layouts: vec![first.layout.clone()],
            });
        }
        let layout = union_layout(parts.iter().map(|p| &p.layout));
        let meshes: Vec<SkinnedMesh> = parts
            .iter()
            .map(|p| relayout(&p.mesh, &p.layout, &layout))
            .collect();
        let joined = JoinedMesh::new(&meshes.iter().collect::<Vec<_>>())
            .map_err(|e| error(format!("joining meshes {members:?}: {e}")))?;
        let primitives = parts
            .iter()
            .flat_map(|p| {
                p.primitives.iter().map(|info| {
                    let mut info = info.clone();
                    let (mut present, mut components) = (Vec::new(), Vec::new());
                    for c in &layout.columns {
                        let own = p.layout.columns.iter().position(|o| o.kind == c.kind);
                        present.push(own.is_some_and(|k| info.present[k]));
                        components.push(own.map_or(0, |k| info.components[k]));
                    }
                    info.present = present;
                    info.components = components;
                    info
                })
            })
            .collect();
        let part = Part {
            mesh_index: first.mesh_index,
            name: parts
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(" + "),
            kind: first.kind.clone(),
            mesh: joined.mesh.clone(),
            layout,
            primitives,
        };
        Ok(JoinedParts {
            members: members.to_vec(),
            part,
            joined: Some(joined),
            layouts: parts.iter().map(|p| p.layout.clone()).collect(),
        })
    }

    /// The triangle groups of each member in [`JoinedParts::part`]'s mesh, for
    /// [`skinlod::simplify_parts_chain`], so that each member keeps its own share of a target;
    /// empty for a single member (the whole mesh is its part).
    pub fn parts(&self) -> &[std::ops::Range<u32>] {
        self.joined.as_ref().map_or(&[], |j| &j.groups)
    }

    /// Each member's share of `lod` (a simplification of [`JoinedParts::part`]'s mesh), in the
    /// member's own primitives and attribute layout, in member order.
    pub fn split(&self, lod: &SkinnedMesh) -> Vec<SkinnedMesh> {
        let Some(joined) = &self.joined else {
            return vec![lod.clone()];
        };
        joined
            .split(lod)
            .iter()
            .zip(&self.layouts)
            .map(|(m, own)| relayout(m, &self.part.layout, own))
            .collect()
    }
}

/// Every kind of the layouts, sorted as the importer sorts a mesh's columns, each as wide as
/// its widest occurrence.
fn union_layout<'a>(layouts: impl Iterator<Item = &'a AttributeLayout>) -> AttributeLayout {
    let mut kinds: Vec<(crate::AttributeKind, usize)> = Vec::new();
    for c in layouts.flat_map(|l| &l.columns) {
        match kinds.iter_mut().find(|(k, _)| *k == c.kind) {
            Some(e) => e.1 = e.1.max(c.width),
            None => kinds.push((c.kind.clone(), c.width)),
        }
    }
    kinds.sort();
    let mut out = AttributeLayout::default();
    for (kind, width) in kinds {
        out.columns.push(AttributeColumn {
            kind,
            offset: out.dim,
            width,
        });
        out.dim += width;
    }
    out
}

/// `mesh` with its attribute rows moved from layout `from` to layout `to`: columns matched by
/// kind, values beyond the narrower width dropped or zero, columns `from` lacks zero. (A
/// member's rows only ever meet its own wedges, so the zeros are never interpolated with.)
fn relayout(mesh: &SkinnedMesh, from: &AttributeLayout, to: &AttributeLayout) -> SkinnedMesh {
    if from == to {
        return mesh.clone();
    }
    let wedges = mesh.wedge_vertex.len();
    let mut values = vec![0f32; wedges * to.dim];
    for c in &from.columns {
        let Some(t) = to.find(&c.kind) else {
            continue;
        };
        let width = c.width.min(t.width);
        for w in 0..wedges {
            let src = w * from.dim + c.offset;
            let dst = w * to.dim + t.offset;
            values[dst..dst + width].copy_from_slice(&mesh.attributes.values[src..src + width]);
        }
    }
    let mut out = mesh.clone();
    out.attributes.dim = to.dim;
    out.attributes.values = values;
    out
}
