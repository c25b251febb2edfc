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

/// A node a fissure split in this run has a copy on each side of the slit;
/// geometric selections (planes, a box, a half-space) and patches tell the
/// copies apart, but a node list, a label or a weight array names the node
/// the user had, and both copies inherit its label and weight: the lower
/// lip would follow the maxilla. Refused, with what to do instead.
fn check_split(sel: &Select, w: &[f64], copies: &[(usize, usize)], what: &str) -> Result<()> {
    if !matches!(
        sel,
        Select::Nodes(_) | Select::Label { .. } | Select::Weight(_)
    ) {
        return Ok(());
    }
    match copies.iter().find(|&&(c, o)| w[c] > 0.0 || w[o] > 0.0) {
        Some(&(_, o)) => Err(Error::input(format!(
            "{what}: node {o} is in the selection, but a fissure of the plan splits it into a copy on each side of the slit, \
             and a node list, label or weight cannot say which side goes with the segment; \
             leave the slit's nodes out of it, select the bone with planes or a box (they follow the fissure's sides), \
             or give a mask whose fissure is open already"
        ))),
        None => Ok(()),
    }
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
/// two may share a node, and some bone must stay fixed. `copies`: the
/// nodes the plan's fissures split in this run, (copy, original).
pub fn segments(
    ctx: &Context,
    bone: &[bool],
    plan: &Plan,
    copies: &[(usize, usize)],
) -> Result<Segments> {
    let n = bone.len();
    let mut out = Segments {
        segment_of: vec![None; n],
        weight: vec![0.0; n],
        nodes: Vec::new(),
    };
    for (k, s) in plan.segment.iter().enumerate() {
        let what = format!("{}: segment[{k}] '{}'", plan.source, s.name);
        let w = on_bone(&s.select, ctx, bone, &what)?;
        check_split(&s.select, &w, copies, &what)?;
        let nodes: Vec<usize> = (0..n).filter(|&i| w[i] > 0.0).collect();
        if nodes.is_empty() {
            let hint = match s.select {
                Select::Planes(_) | Select::Box { .. } | Select::HalfSpace { .. } => format!(
                    "; check it against the mask's bounds {}",
                    super::bounds_text(ctx.mesh)
                ),
                _ => String::new(),
            };
            return Err(Error::input(format!(
                "{what}: the selection contains no bone node (nodes of faces labelled {}){hint}",
                plan.skull_patch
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
