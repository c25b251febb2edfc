//! Sliding: where the plan says so, the tissue slides on the bone — only
//! the normal displacement is the bone's, the tangential components are
//! free. Each such node gets a local frame whose first axis is its bone
//! normal ([`crate::fem::LocalFrames`]), and the normal component alone is
//! prescribed: exact, no penalty.

use super::plan::Plan;
use crate::error::{Error, Result};
use crate::fem::LocalFrames;
use crate::mesh::select::Context;
use crate::mesh::topology::Boundary;
use nalgebra::Vector3;

/// The local frames of the nodes of the plan's `[[sliding]]` regions.
pub fn frames(
    ctx: &Context,
    boundary: &Boundary,
    bone: &[bool],
    plan: &Plan,
) -> Result<LocalFrames> {
    let n = bone.len();
    let mut frames = LocalFrames::new(n);
    if plan.sliding.is_empty() {
        return Ok(frames);
    }
    let normal = bone_normals(ctx, boundary, plan.skull_patch);
    for (k, s) in plan.sliding.iter().enumerate() {
        let what = format!("{}: sliding[{k}]", plan.source);
        // Sliding or not: whole nodes (a blend or a fractional weight would
        // widen the region to every node it touches).
        let nodes = s.select.nodes(ctx, &what)?;
        let w: Vec<bool> = nodes.iter().zip(bone).map(|(&a, &b)| a && b).collect();
        if !w.iter().any(|&b| b) {
            return Err(Error::input(format!(
                "{what}: the selection contains no bone node"
            )));
        }
        for i in (0..n).filter(|&i| w[i]) {
            frames.set_normal(i, &normal[i]);
        }
    }
    Ok(frames)
}

/// Area-weighted normals of the bone faces (outward from the tissue, into
/// the bone) at every node (zero off the bone).
fn bone_normals(ctx: &Context, boundary: &Boundary, skull_patch: i32) -> Vec<Vector3<f64>> {
    let x = &ctx.mesh.vertices;
    let mut normal = vec![Vector3::zeros(); x.len()];
    let bone = boundary.patch(skull_patch);
    for t in &bone.surface.triangles {
        let [a, b, c] = t.map(|v| bone.to_volume[v]);
        let w = (x[b] - x[a]).cross(&(x[c] - x[a]));
        for v in [a, b, c] {
            normal[v] += w;
        }
    }
    normal
}
