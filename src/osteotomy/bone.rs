//! The bone of a mask (its boundary faces labelled `skull_patch`) and the
//! plan's segments on it.

use super::plan::{Plan, Segment};
use crate::error::{Error, Result};
use crate::mesh::select::{Context, Select};
use crate::mesh::topology::Boundary;

/// Per node of a mask of `n` nodes: on the bone, the boundary faces
/// labelled `skull_patch`.
pub fn bone_nodes(boundary: &Boundary, n: usize, skull_patch: i32) -> Vec<bool> {
    let mut bone = vec![false; n];
    for v in boundary.patch(skull_patch).to_volume {
        bone[v] = true;
    }
    bone
}

/// The weight of each node in a selection taken on the bone: the
/// selection's weight on bone nodes, 0 elsewhere.
pub fn on_bone(sel: &Select, ctx: &Context, bone: &[bool], what: &str) -> Result<Vec<f64>> {
    let w = sel.weights(ctx, what)?;
    Ok(w.iter()
        .zip(bone)
        .map(|(&x, &b)| if b { x } else { 0.0 })
        .collect())
}

/// The plan's segments on the bone.
pub struct Segments {
    /// Per node: the segment that moves it (index into the plan's segments).
    pub segment_of: Vec<Option<usize>>,
    /// Per node: the fraction of its segment's motion it follows (1 except
    /// in a blended cut's band or a weighted selection).
    pub weight: Vec<f64>,
    /// Per segment: its bone nodes.
    pub nodes: Vec<Vec<usize>>,
}

/// Select every segment of the plan on the bone: each must hold bone, no
/// two may share a node, and some bone must stay fixed.
pub fn segments(ctx: &Context, bone: &[bool], plan: &Plan) -> Result<Segments> {
    let n = bone.len();
    let mut out = Segments {
        segment_of: vec![None; n],
        weight: vec![0.0; n],
        nodes: Vec::new(),
    };
    for (k, s) in plan.segment.iter().enumerate() {
        let what = format!("{}: segment[{k}] '{}'", plan.source, s.name);
        let w = on_bone(&s.select, ctx, bone, &what)?;
        let nodes: Vec<usize> = (0..n).filter(|&i| w[i] > 0.0).collect();
        if nodes.is_empty() {
            return Err(Error::input(format!(
                "{what}: the selection contains no bone node (nodes of faces labelled {}); check its planes/box against the mask's bounds {}",
                plan.skull_patch,
                super::bounds_text(ctx.mesh)
            )));
        }
        for &i in &nodes {
            if let Some(o) = out.segment_of[i] {
                let other: &Segment = &plan.segment[o];
                return Err(Error::input(format!(
                    "{what}: it overlaps segment '{}' (node {i} at {:?} is in both); segments must be disjoint",
                    other.name,
                    ctx.mesh.vertices[i].coords.as_slice()
                )));
            }
            out.segment_of[i] = Some(k);
            out.weight[i] = w[i];
        }
        out.nodes.push(nodes);
    }
    let bone_count = bone.iter().filter(|&&b| b).count();
    if out.nodes.iter().map(Vec::len).sum::<usize>() == bone_count {
        return Err(Error::input(format!(
            "{}: the segments cover all {bone_count} bone nodes, so no bone stays fixed: the plan moves the whole skull, \
             which is a rigid motion of the head, not an osteotomy; narrow a segment's selection",
            plan.source
        )));
    }
    Ok(out)
}
