//! An implicit surface through points with normals: the radial-basis
//! interpolant of Carr et al. 2001 (§3), the "implicit surface in the hole"
//! of seed 002 §3.2.1.
//!
//! f(x) = Σ_i w_i φ(‖x − c_i‖) + a·x + b with the triharmonic kernel
//! φ(r) = r³ (it minimises ∫‖∇³f‖², Duchon 1977; conditionally positive
//! definite of order 2, so the linear part suffices), the same system as
//! [`super::tps`] with one value per centre. Carr et al. use the biharmonic
//! −r, which minimises the bending energy and so flattens what it spans: over
//! a 30 mm cap cut from a sphere of radius 50 mm (rim rings 2–6) it left
//! the apex 0.4–0.8 mm low; r³ continues the curvature, 0.003–0.02 mm. Every surface point p_i gives two centres: f(p_i) = 0
//! and, a distance ε along its outward normal, f(p_i + ε n_i) = ε (Carr's
//! off-surface points), so f is a signed distance to first order: negative
//! inside, as everywhere in masque.

use super::tps::{solve_null_space, Kernel};
use crate::error::{Error, Result};

const KERNEL: Kernel = Kernel::Triharmonic;
use nalgebra::{Point3, Vector3};

/// A fitted implicit surface f = 0.
#[derive(Clone, Debug)]
pub struct Implicit {
    centres: Vec<Point3<f64>>,
    weights: Vec<f64>,
    /// a: the linear part's gradient.
    linear: Vector3<f64>,
    /// b.
    offset: f64,
}

/// What [`Implicit::project`] did with a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projected {
    /// On f = 0 within the tolerance, after this many Newton steps.
    Converged(Point3<f64>, usize),
    /// No convergence within the steps or the reach: the point is kept.
    Failed,
}

impl Implicit {
    /// Fit f through `points` (f = 0) and their offsets `points + eps ·
    /// normals` (f = eps). `normals` must be unit and outward; `eps` > 0
    /// smaller than the surface's thickness (a larger offset crosses to the
    /// surface's other side and makes f fold).
    pub fn fit(points: &[Point3<f64>], normals: &[Vector3<f64>], eps: f64) -> Result<Implicit> {
        Implicit::fit_through(points, normals, eps, &[])
    }

    /// [`Implicit::fit`], and also through `zeros` (f = 0 there, no
    /// offset: points already on the surface whose normals come from f
    /// itself and would only restate it).
    pub fn fit_through(
        points: &[Point3<f64>],
        normals: &[Vector3<f64>],
        eps: f64,
        zeros: &[Point3<f64>],
    ) -> Result<Implicit> {
        if points.len() != normals.len() || points.len() < 4 {
            return Err(Error::input(format!(
                "an implicit surface needs at least 4 points with one normal each ({} points, {} normals)",
                points.len(),
                normals.len()
            )));
        }
        let mut centres = Vec::with_capacity(2 * points.len());
        let mut values = Vec::with_capacity(2 * points.len());
        for (p, n) in points.iter().zip(normals) {
            centres.push(*p);
            values.push(Point3::origin());
            centres.push(p + n * eps);
            values.push(Point3::new(eps, 0.0, 0.0));
        }
        for p in zeros {
            centres.push(*p);
            values.push(Point3::origin());
        }
        // The values ride in x; y and z are zero and cost one more column
        // each of the same factor. Centres that nearly coincide (an
        // offset point beside the surface's other side, on thin bone) make
        // the interpolation singular: then smooth, γ = 10⁻⁶ and 10⁻³ times
        // φ(ε) (a kernel's value at the offset distance).
        let scale = KERNEL.phi(eps).abs();
        let mut fitted = solve_null_space(&centres, &values, 0.0, KERNEL);
        for gamma in [1e-6 * scale, 1e-3 * scale] {
            if fitted.is_ok() {
                break;
            }
            fitted = solve_null_space(&centres, &values, gamma, KERNEL);
        }
        let (w, d) = fitted?;
        if !w.iter().chain(&d).all(|v| v.x.is_finite()) {
            return Err(Error::Numerical(format!(
                "the implicit surface through {} points is not finite (points repeated?)",
                points.len()
            )));
        }
        Ok(Implicit {
            centres,
            weights: w.iter().map(|v| v.x).collect(),
            linear: Vector3::new(d[0].x, d[1].x, d[2].x),
            offset: d[3].x,
        })
    }

    /// f(x).
    pub fn value(&self, x: &Point3<f64>) -> f64 {
        let radial: f64 = self
            .centres
            .iter()
            .zip(&self.weights)
            .map(|(c, w)| w * KERNEL.phi((x - c).norm()))
            .sum();
        radial + self.linear.dot(&x.coords) + self.offset
    }

    /// ∇f(x) = Σ w_i φ'(r_i) (x − c_i)/r_i + a.
    pub fn gradient(&self, x: &Point3<f64>) -> Vector3<f64> {
        let radial: Vector3<f64> = self
            .centres
            .iter()
            .zip(&self.weights)
            .map(|(c, w)| {
                let d = x - c;
                let r = d.norm();
                if r > 0.0 {
                    d * (*w * KERNEL.dphi(r) / r)
                } else {
                    Vector3::zeros()
                }
            })
            .sum();
        radial + self.linear
    }

    /// Move `x` onto f = 0 by Newton steps along the gradient, x ← x − f ∇f
    /// / ‖∇f‖², each step at most `reach` long and the whole path within
    /// `reach` of `x`; converged once |f| ≤ `tol`.
    pub fn project(&self, x: &Point3<f64>, reach: f64, tol: f64) -> Projected {
        let mut p = *x;
        for step in 0..20 {
            let f = self.value(&p);
            if f.abs() <= tol {
                return Projected::Converged(p, step);
            }
            let g = self.gradient(&p);
            let g2 = g.norm_squared();
            if !(g2 > 0.0) {
                return Projected::Failed;
            }
            let mut dx = -g * (f / g2);
            let len = dx.norm();
            if len > reach {
                dx *= reach / len;
            }
            p += dx;
            if (p - x).norm() > reach || !p.coords.iter().all(|c| c.is_finite()) {
                return Projected::Failed;
            }
        }
        Projected::Failed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a sphere of radius 10 with their normals: f is close to
    /// the signed distance ‖x‖ − 10 near the sphere, and projection lands
    /// on it.
    #[test]
    fn a_sphere_is_its_own_implicit_surface() {
        let s = crate::mesh::generate::icosphere(2);
        let points: Vec<Point3<f64>> = s
            .vertices
            .iter()
            .map(|p| Point3::from(p.coords * 10.0))
            .collect();
        let normals: Vec<Vector3<f64>> = s.vertices.iter().map(|p| p.coords.normalize()).collect();
        let f = Implicit::fit(&points, &normals, 0.5).unwrap();
        for x in [
            Point3::new(10.2, 0.3, -0.4),
            Point3::new(-3.0, 9.0, 2.5),
            Point3::new(0.0, 0.0, -10.7),
        ] {
            let d = x.coords.norm() - 10.0;
            assert!(
                (f.value(&x) - d).abs() < 0.02 * d.abs().max(1.0),
                "f {} d {d}",
                f.value(&x)
            );
            match f.project(&x, 5.0, 1e-9) {
                Projected::Converged(p, _) => assert!((p.coords.norm() - 10.0).abs() < 0.02),
                Projected::Failed => panic!("no projection from {x}"),
            }
        }
        // The gradient is the derivative of the value.
        let x = Point3::new(4.0, 8.0, 5.0);
        let h = 1e-6;
        let g = f.gradient(&x);
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let fd = (f.value(&(x + e)) - f.value(&(x - e))) / (2.0 * h);
            assert!((fd - g[k]).abs() < 1e-6, "{k}: {fd} vs {}", g[k]);
        }
    }
}
