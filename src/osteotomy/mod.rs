//! Osteotomy soft-tissue simulation: bone segments of a mask's skull
//! boundary move rigidly (a Le Fort I advancement, a mandibular setback, a
//! genioplasty), the rest of the bone stays, and the soft tissue follows as a
//! linear-elastic body (eq. 2.1 with Dirichlet data on the bone and zero
//! traction on the skin). Where the plan says so the tissue slides on the
//! bone: only the normal displacement is the bone's, the tangential
//! components are free (each such node's dofs are turned to its bone normal's
//! frame, and the normal one is prescribed: exact, no penalty).
//!
//! A cut may be blended (the motion fades across a band: an H¹ datum, where
//! a sharp jump is not and the solution next to it does not converge), and
//! a plan may open fissures first (the oral fissure between fused lips,
//! `mesh::crack`); a sharp cut along a fissure's plane follows the side
//! record the fissure leaves, so each lip goes with its own bone.
//!
//! [`Model`] holds the factorised system: the constrained dofs depend only
//! on the selections, so every motion of the same segments (a sweep) costs
//! one elimination of the right-hand side and one back-substitution.

mod bone;
mod fissure;
pub mod landmarks;
pub mod outcome;
pub mod plan;
mod sliding;

pub use landmarks::{landmark_motions, LandmarkMotion};
pub use outcome::{predict, Outcome, Report, SweepRow};
pub use plan::{Fissure, Plan, RigidMotion, Segment, Select, Sweep};

pub use bone::Segments;

use crate::error::{Error, Result};
use crate::fem::{self, Dirichlet, Elasticity, LocalFrames};
use crate::mesh::select::Context;
use crate::mesh::topology::{self, SubSurface};
use crate::mesh::TetMesh;
use nalgebra::Vector3;
use std::time::Instant;

/// A patient model under a plan's selections, factorised.
pub struct Model {
    /// The mask as solved (with the plan's fissures open).
    pub mesh: TetMesh,
    /// The mask's boundary (outward, compact numbering, patch per face).
    pub boundary: topology::Boundary,
    /// The boundary-face label of the bone.
    pub skull_patch: i32,
    /// Per node: on the bone (a face labelled `skull_patch`).
    pub bone: Vec<bool>,
    /// The plan's segments on the bone.
    pub segments: Segments,
    /// The nodes where the tissue slides on the bone, with their frames
    /// (first axis the bone normal).
    pub frames: LocalFrames,
    pub lame: Vec<(f64, f64)>,
    /// Per plan fissure: the faces it cut (0 where the mask had it open already).
    pub fissure_faces: Vec<usize>,
    fem: Elasticity,
    /// K with the sliding nodes' dofs turned, before elimination.
    values: Vec<f64>,
    dirichlet: Dirichlet,
    pub setup_seconds: f64,
}

/// One solved plan.
pub struct Prediction {
    /// Displacement of every node of the mask (global frame).
    pub displacement: Vec<Vector3<f64>>,
    pub seconds: f64,
}

impl Model {
    /// Open the plan's fissures, select the segments and sliding regions on
    /// the mask's bone, assemble and factorise. Errors name the plan entry at
    /// fault.
    pub fn new(mask: &TetMesh, plan: &Plan) -> Result<Self> {
        let t0 = Instant::now();
        if !mask.face_patches.contains(&plan.skull_patch) {
            return Err(no_bone_label(mask, plan));
        }
        let fissure::Opened {
            mesh,
            faces: fissure_faces,
            copies,
        } = fissure::open_all(mask, plan)?;
        let ctx = Context::with_cracks(
            &mesh,
            fissure::side_records(&mesh, plan),
            mask.vertices.len(),
        );
        let boundary = topology::extract_boundary(&mesh);
        let bone = bone::bone_nodes(&boundary, mesh.vertices.len(), plan.skull_patch);
        if !bone.iter().any(|&b| b) {
            return Err(no_bone_label(&mesh, plan));
        }
        let lame = plan
            .materials
            .map(&mesh)
            .map_err(|e| e.in_context(&plan.source))?
            .lame_per_tet(&mesh.regions, mesh.tets.len())?;
        let segments = bone::segments(&ctx, &bone, plan, &copies)?;
        let frames = sliding::frames(&ctx, &boundary, &bone, plan)?;
        let (fem, values, dirichlet) = factorise(&mesh, &lame, &bone, &frames)?;
        drop(ctx);
        Ok(Model {
            mesh,
            boundary,
            skull_patch: plan.skull_patch,
            bone,
            segments,
            frames,
            lame,
            fissure_faces,
            fem,
            values,
            dirichlet,
            setup_seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The bone's displacement at every node under these segments' motions
    /// (zero on the fixed bone and off the bone).
    pub fn bone_displacement(&self, segments: &[Segment]) -> Vec<Vector3<f64>> {
        let motions: Vec<RigidMotion> = segments.iter().map(Segment::motion).collect();
        (0..self.mesh.vertices.len())
            .map(|i| match self.segments.segment_of[i] {
                Some(k) => {
                    motions[k].displacement(&self.mesh.vertices[i]) * self.segments.weight[i]
                }
                None => Vector3::zeros(),
            })
            .collect()
    }

    /// Solve for these motions of the plan's segments (same selections,
    /// other numbers): one right-hand side, one back-substitution.
    pub fn solve(&mut self, segments: &[Segment]) -> Result<Prediction> {
        let t0 = Instant::now();
        if segments.len() != self.segments.nodes.len() {
            return Err(Error::input(
                "the plan's segments differ from the model's: build a new model",
            ));
        }
        let n = self.mesh.vertices.len();
        let g = self.bone_displacement(segments);
        let mut d = self.dirichlet.clone();
        for i in (0..n).filter(|&i| self.bone[i]) {
            match self.frames.get(i) {
                Some(q) => d.set_dof(i, 0, q.row(0).dot(&g[i].transpose())),
                None => d.set_node(i, g[i]),
            }
        }
        let mut rhs = vec![0.0; 3 * n];
        d.eliminate_rhs(&self.fem.pattern, &self.values, &mut rhs)?;
        self.fem.back_substitute(&mut rhs);
        for (j, x) in rhs.iter_mut().enumerate() {
            if let Some(v) = d.value(j) {
                *x = v;
            }
        }
        let mut u = fem::to_vectors(&rhs);
        self.frames.to_global(&mut u);
        if u.iter().any(|v| !v.iter().all(|c| c.is_finite())) {
            return Err(Error::Numerical(
                "the solution is not finite: is every part of the mask held by bone?".into(),
            ));
        }
        Ok(Prediction {
            displacement: u,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The skin: the boundary faces not on the bone, with their own
    /// numbering and the mask node of each vertex.
    pub fn skin(&self) -> SubSurface {
        let patches = &self.boundary.surface.patches;
        self.boundary
            .sub_surface(|t| patches.get(t).is_none_or(|&p| p != self.skull_patch))
    }

    /// The bone surface: the boundary faces labelled `skull_patch`.
    pub fn bone_surface(&self) -> SubSurface {
        self.boundary.patch(self.skull_patch)
    }
}

/// Assemble K, turn the sliding nodes' dofs to their frames, prescribe
/// every bone dof (only the normal one where the tissue slides) and
/// factorise the eliminated matrix once: the constrained set depends only
/// on the selections, so each motion is a right-hand side.
fn factorise(
    mesh: &TetMesh,
    lame: &[(f64, f64)],
    bone: &[bool],
    frames: &LocalFrames,
) -> Result<(Elasticity, Vec<f64>, Dirichlet)> {
    let n = mesh.vertices.len();
    let mut fem = Elasticity::new(n, &mesh.tets)?;
    let mut values = fem.assemble(&mesh.vertices, lame, 0.0)?;
    frames.rotate_matrix(&fem.pattern, &mesh.tets, &mut values);
    let mut dirichlet = Dirichlet::new(n);
    for i in (0..n).filter(|&i| bone[i]) {
        match frames.get(i) {
            Some(_) => dirichlet.set_dof(i, 0, 0.0),
            None => dirichlet.set_node(i, Vector3::zeros()),
        }
    }
    let mut eliminated = values.clone();
    let mut scratch = vec![0.0; 3 * n];
    dirichlet.apply(&fem.pattern, &mut eliminated, &mut scratch)?;
    fem.factorize(&eliminated)?;
    Ok((fem, values, dirichlet))
}

/// The error for a mask whose boundary has no face labelled `skull_patch`.
fn no_bone_label(mask: &TetMesh, plan: &Plan) -> Error {
    Error::input(format!(
        "{}: the mask has no boundary faces labelled skull_patch = {} (face patches present: {:?}); \
         the bone must be labelled to be moved or held",
        plan.source,
        plan.skull_patch,
        mask.patches_present()
    ))
}

/// A mesh's bounds as `[x, y, z]..[x, y, z]` (mm), for error messages.
fn bounds_text(mesh: &TetMesh) -> String {
    match mesh.bounds() {
        Some((a, b)) => format!(
            "[{:.1}, {:.1}, {:.1}]..[{:.1}, {:.1}, {:.1}]",
            a.x, a.y, a.z, b.x, b.y, b.z
        ),
        None => "(no vertices)".into(),
    }
}
