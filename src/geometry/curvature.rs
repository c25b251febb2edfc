//! Mean curvature of a triangle surface by local quadric fitting (seed 003
//! §2.2, eqs. 2–5).
//!
//! At each vertex P, with unit normal n (the area-weighted vertex normal)
//! and a tangent frame (t₁, t₂), every neighbour P_i gives
//! (u_i, v_i, h_i) = ((P_i − P)·t₁, (P_i − P)·t₂, (P_i − P)·n), and the
//! height function h(u, v) = a u² + b uv + c v² + e u + f v (eq. 2) is
//! fitted to them by least squares (eqs. 3–4). The linear terms absorb a
//! normal that is not quite the surface's. Eq. 5 as printed is garbled (a
//! ratio of dot products of scalars with n); the mean curvature of the
//! graph z = h(u, v) at the origin is the standard Monge-patch formula
//!
//!   H = [(1 + h_v²) h_uu − 2 h_u h_v h_uv + (1 + h_u²) h_vv] / (2 (1 + h_u² + h_v²)^{3/2}),
//!
//! with h_u = e, h_v = f, h_uu = 2a, h_uv = b, h_vv = 2c. The sign
//! convention here: H > 0 where the surface bends away from its outward
//! normal (a sphere of radius R has H = 1/R, a cylinder 1/(2R)), i.e. the
//! negative of the formula for h measured along the outward normal.
//!
//! The seed fits the one-ring. Five coefficients need five neighbours; a
//! vertex with fewer (a boundary corner, a valence-4 vertex) or whose
//! one-ring leaves the fit singular (neighbours on a line) takes its
//! two-ring, and failing that has no curvature (NaN).

use crate::mesh::topology::edge_neighbours;
use crate::mesh::{vertex_normals, TriMesh};
use nalgebra::{Matrix5, Point3, Vector3, Vector5};
use rayon::prelude::*;

/// The mean curvature at every vertex (module docs: sign and method); NaN
/// where no quadric could be fitted (an isolated vertex, a degenerate
/// neighbourhood).
pub fn mean_curvature(mesh: &TriMesh) -> Vec<f64> {
    let n = mesh.vertices.len();
    let normals = vertex_normals(&mesh.vertices, &mesh.triangles);
    let ring = edge_neighbours(n, &mesh.triangles);
    (0..n)
        .into_par_iter()
        .map(|i| {
            let normal = normals[i].try_normalize(0.0);
            let Some(normal) = normal else {
                return f64::NAN;
            };
            let p = mesh.vertices[i];
            let one = &ring[i];
            let fit = (one.len() >= 5)
                .then(|| fit_quadric(&p, &normal, one.iter().map(|&j| mesh.vertices[j])))
                .flatten();
            fit.or_else(|| {
                let two = two_ring(&ring, i);
                fit_quadric(&p, &normal, two.iter().map(|&j| mesh.vertices[j]))
            })
            .map_or(f64::NAN, |q| q.mean_curvature())
        })
        .collect()
}

/// The vertices within two edges of `i`, without `i`, sorted.
fn two_ring(ring: &[Vec<usize>], i: usize) -> Vec<usize> {
    let mut two: Vec<usize> = ring[i]
        .iter()
        .flat_map(|&j| std::iter::once(j).chain(ring[j].iter().copied()))
        .filter(|&j| j != i)
        .collect();
    two.sort_unstable();
    two.dedup();
    two
}

/// The coefficients of eq. 2, h = a u² + b uv + c v² + e u + f v.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quadric {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub e: f64,
    pub f: f64,
}

impl Quadric {
    /// H at the origin, positive where the surface bends away from the
    /// normal h is measured along (module docs).
    pub fn mean_curvature(&self) -> f64 {
        let (hu, hv) = (self.e, self.f);
        let (huu, huv, hvv) = (2.0 * self.a, self.b, 2.0 * self.c);
        let g = 1.0 + hu * hu + hv * hv;
        -((1.0 + hv * hv) * huu - 2.0 * hu * hv * huv + (1.0 + hu * hu) * hvv)
            / (2.0 * g * g.sqrt())
    }
}

/// The least-squares quadric (eqs. 3–4) of the points about P in the frame
/// of `normal`; None with fewer than five points or a singular fit. The
/// coordinates are scaled by the points' mean distance first, so that the
/// normal equations' conditioning does not depend on the units.
pub fn fit_quadric(
    p: &Point3<f64>,
    normal: &Vector3<f64>,
    points: impl Iterator<Item = Point3<f64>>,
) -> Option<Quadric> {
    let (t1, t2) = tangent_frame(normal);
    let local: Vec<Vector3<f64>> = points
        .map(|q| {
            let d = q - p;
            Vector3::new(d.dot(&t1), d.dot(&t2), d.dot(normal))
        })
        .collect();
    if local.len() < 5 {
        return None;
    }
    let scale = local.iter().map(|d| d.norm()).sum::<f64>() / local.len() as f64;
    if !(scale > 0.0) {
        return None;
    }
    let (mut m, mut r) = (Matrix5::zeros(), Vector5::zeros());
    for d in &local {
        let (u, v, h) = (d.x / scale, d.y / scale, d.z / scale);
        let row = Vector5::new(u * u, u * v, v * v, u, v);
        m += row * row.transpose();
        r += row * h;
    }
    // Relative to the largest diagonal: a fit whose points lie on a line
    // (or a conic through P) is not determined.
    let largest = (0..5).map(|k| m[(k, k)]).fold(0.0, f64::max);
    let chol = m.cholesky()?;
    let x = chol.solve(&r);
    let det = chol.l().diagonal().iter().map(|l| l * l).product::<f64>();
    if !(det > 1e-14 * largest.powi(5)) || !x.iter().all(|c| c.is_finite()) {
        return None;
    }
    // Back to the input's units: h/s = a (u/s)² + … ⇒ a_true = a / s, e, f unchanged.
    Some(Quadric {
        a: x[0] / scale,
        b: x[1] / scale,
        c: x[2] / scale,
        e: x[3],
        f: x[4],
    })
}

/// Two unit vectors completing a unit normal to a right-handed frame.
fn tangent_frame(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    // The axis least aligned with n, crossed with it.
    let axis = if n.x.abs() <= n.y.abs() && n.x.abs() <= n.z.abs() {
        Vector3::x()
    } else if n.y.abs() <= n.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let t1 = n.cross(&axis).normalize();
    (t1, n.cross(&t1))
}
