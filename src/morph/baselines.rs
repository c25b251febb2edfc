//! Seed 000's two baselines (§2.3.3), on the same template and patient as
//! [`super::eface`]:
//!
//! - **LbT**, landmark-based TPS: one landmark spline moves the whole mesh;
//!   with `cells`, landmarks are added automatically — template surface
//!   vertices one per `cells`-mm cell (seed: 10 mm and 3 mm), each paired
//!   with the closest point of the patient surface to where the manual
//!   landmarks' spline puts it (the seed does not say how it pairs them).
//! - **M-M**: the skin's registration — rigid (ICP), then affine (ICP with a
//!   least-squares affine step), then a local spline (TPS of skin vertices
//!   on 10 mm cells to their closest patient points) — moves every node;
//!   the nodes on the bone (the `skull` patch) follow the skull's
//!   registration instead, built the same way.

use super::eface::{Patient, TemplateSurfaces};
use super::tps::{fit_landmarks, Kernel, Tps};
use super::volume::sample_vertices;
use crate::error::Result;
use crate::geometry::icp::{align, IcpOptions};
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::{TetMesh, TriMesh};
use nalgebra::{Matrix3, Matrix4, Point3, Vector3, Vector4};
use rayon::prelude::*;

/// LbT: the template moved by one landmark spline (smoothing γ), the
/// manual landmarks plus, with `cells`, one automatic landmark per cell of
/// both surfaces.
pub fn landmark_tps(
    template: &TetMesh,
    template_landmarks: &[Landmark],
    patient: &Patient,
    gamma: f64,
    cells: Option<f64>,
) -> Result<TetMesh> {
    let (manual, _) = fit_landmarks(
        template_landmarks,
        patient.landmarks,
        gamma,
        Kernel::ThinPlate,
    )?;
    let mut spline = manual;
    if let Some(h) = cells {
        let s = TemplateSurfaces::of(template)?;
        let (mut from, mut to) = (spline.centres.clone(), spline.apply_all(&spline.centres));
        for (surface, target) in [
            (&s.skin.surface, patient.skin),
            (&s.skull.surface, patient.skull),
        ] {
            let index = TriangleIndex::new(target)?;
            let keep = vec![true; surface.vertices.len()];
            for i in sample_vertices(&surface.vertices, &keep, h) {
                let x = surface.vertices[i];
                from.push(x);
                to.push(index.closest_point(&spline.apply(&x)).point);
            }
        }
        spline = Tps::fit(&from, &to, gamma, Kernel::ThinPlate)?;
    }
    let mut out = template.clone();
    out.vertices = spline.apply_all(&template.vertices);
    Ok(out)
}

/// A surface registration as one map: rigid, affine, then a local spline.
struct Registration {
    affine: Matrix4<f64>,
    local: Tps,
}

impl Registration {
    fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        self.local.apply(&affine(&self.affine, p))
    }
}

fn affine(m: &Matrix4<f64>, p: &Point3<f64>) -> Point3<f64> {
    let q = m * Vector4::new(p.x, p.y, p.z, 1.0);
    Point3::new(q.x, q.y, q.z)
}

/// Affine ICP steps (the comparison's figures were made with 20).
const AFFINE_STEPS: usize = 20;

/// Register `surface` onto `target`: rigid ICP, 20 affine ICP steps (each
/// the least-squares affine map of the vertices to their closest points),
/// and a spline (γ) of vertices on `cells`-mm cells to their closest points.
fn register(surface: &TriMesh, target: &TriMesh, gamma: f64, cells: f64) -> Result<Registration> {
    let rigid = align(surface, target, IcpOptions::default())?.transform;
    // The rigid map as a 4 × 4 matrix, read off the images of the origin and the axes.
    let o = rigid.apply(&Point3::origin());
    let mut m = Matrix4::identity();
    for k in 0..3 {
        let mut e = Point3::origin();
        e[k] = 1.0;
        let col: Vector3<f64> = rigid.apply(&e) - o;
        m.fixed_view_mut::<3, 1>(0, k).copy_from(&col);
    }
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&o.coords);
    let index = TriangleIndex::new(target)?;
    for _ in 0..AFFINE_STEPS {
        let moved: Vec<Point3<f64>> = surface.vertices.iter().map(|p| affine(&m, p)).collect();
        let goal: Vec<Point3<f64>> = moved
            .par_iter()
            .map(|p| index.closest_point(p).point)
            .collect();
        if let Some(next) = least_squares_affine(&surface.vertices, &goal) {
            m = next;
        }
    }
    let keep = vec![true; surface.vertices.len()];
    let picked = sample_vertices(&surface.vertices, &keep, cells);
    let from: Vec<Point3<f64>> = picked
        .iter()
        .map(|&i| affine(&m, &surface.vertices[i]))
        .collect();
    let to: Vec<Point3<f64>> = from.iter().map(|p| index.closest_point(p).point).collect();
    let local = Tps::fit(&from, &to, gamma, Kernel::ThinPlate)?;
    Ok(Registration { affine: m, local })
}

/// The affine map (4 × 4, last row 0 0 0 1) minimising Σ ‖A x_i + b − y_i‖².
fn least_squares_affine(x: &[Point3<f64>], y: &[Point3<f64>]) -> Option<Matrix4<f64>> {
    let mut xtx = Matrix4::zeros();
    let mut xty = nalgebra::Matrix4x3::zeros();
    for (p, q) in x.iter().zip(y) {
        let h = Vector4::new(p.x, p.y, p.z, 1.0);
        xtx += h * h.transpose();
        xty += h * q.coords.transpose();
    }
    let sol = xtx.lu().solve(&xty)?;
    let mut m = Matrix4::identity();
    let lin: Matrix3<f64> = sol.fixed_view::<3, 3>(0, 0).transpose();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&lin);
    for k in 0..3 {
        m[(k, 3)] = sol[(3, k)];
    }
    Some(m)
}

/// M-M (module docs): the skin's registration moves every node, the skull's
/// those on the bone.
pub fn mm(template: &TetMesh, patient: &Patient, gamma: f64) -> Result<TetMesh> {
    let s = TemplateSurfaces::of(template)?;
    let skin = register(&s.skin.surface, patient.skin, gamma, 10.0)?;
    let skull = register(&s.skull.surface, patient.skull, gamma, 10.0)?;
    let mut on_bone = vec![false; template.vertices.len()];
    for &v in &s.skull.to_volume {
        on_bone[v] = true;
    }
    let mut out = template.clone();
    out.vertices = template
        .vertices
        .par_iter()
        .zip(&on_bone)
        .map(|(p, &b)| if b { skull.apply(p) } else { skin.apply(p) })
        .collect();
    Ok(out)
}
