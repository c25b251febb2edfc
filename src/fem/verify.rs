//! Verification problems with known answers, shared by the tests and by
//! `masque demo` (stage "fem"): the patch test, a manufactured solution on the unit
//! cube, and the Lamé thick-walled sphere under internal pressure.

use super::{element::p1_gradients, loads, Dirichlet, Elasticity, Material};
use crate::error::Result;
use crate::mesh::{generate, topology, DataArray, TetMesh};
use crate::rng::SplitMix;
use nalgebra::{Matrix3, Point3, Vector3};
use std::f64::consts::PI;

/// Patch test: an affine displacement imposed on the boundary of a box with
/// perturbed interior nodes must be reproduced at every interior node.
/// Returns the max nodal error relative to the max displacement.
pub fn patch_test(cells: usize, seed: u64) -> Result<f64> {
    let mut mesh = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [cells; 3]);
    let h = 1.0 / cells as f64;
    let mut rng = SplitMix(seed);
    let on_boundary = |p: &Point3<f64>| (0..3).any(|k| p[k] < 1e-12 || p[k] > 1.0 - 1e-12);
    for p in &mut mesh.vertices {
        if !on_boundary(p) {
            for k in 0..3 {
                p[k] += 0.25 * h * (2.0 * rng.next_f64() - 1.0);
            }
        }
    }
    let a = Matrix3::new(0.01, 0.02, -0.03, 0.005, -0.01, 0.02, 0.03, 0.0, 0.015);
    let c = Vector3::new(0.1, -0.2, 0.05);
    let exact = |p: &Point3<f64>| a * p.coords + c;
    let mut bc = Dirichlet::new(mesh.vertices.len());
    for (i, p) in mesh.vertices.iter().enumerate() {
        if on_boundary(p) {
            bc.set_node(i, exact(p));
        }
    }
    let lame = vec![Material::new(1.0, 0.3)?.lame(); mesh.tets.len()];
    let mut el = Elasticity::new(mesh.vertices.len(), &mesh.tets)?;
    let u = el.solve(
        &mesh.vertices,
        &lame,
        0.0,
        vec![0.0; 3 * mesh.vertices.len()],
        &bc,
    )?;
    let mut err: f64 = 0.0;
    let mut umax: f64 = 0.0;
    for (p, ui) in mesh.vertices.iter().zip(&u) {
        err = err.max((ui - exact(p)).norm());
        umax = umax.max(exact(p).norm());
    }
    Ok(err / umax)
}

/// The manufactured solution u = s(x)·c on the unit cube, s = sin πx sin πy sin πz
/// (zero on the boundary), c = (1, −0.5, 0.25), with λ = μ = 1.
pub struct Manufactured {
    pub c: Vector3<f64>,
    pub lambda: f64,
    pub mu: f64,
}

impl Default for Manufactured {
    fn default() -> Self {
        Manufactured {
            c: Vector3::new(1.0, -0.5, 0.25),
            lambda: 1.0,
            mu: 1.0,
        }
    }
}

impl Manufactured {
    fn hess_s(p: &Point3<f64>) -> (f64, Matrix3<f64>) {
        let (sx, sy, sz) = ((PI * p.x).sin(), (PI * p.y).sin(), (PI * p.z).sin());
        let (cx, cy, cz) = ((PI * p.x).cos(), (PI * p.y).cos(), (PI * p.z).cos());
        let s = sx * sy * sz;
        let p2 = PI * PI;
        let h = Matrix3::new(
            -p2 * s,
            p2 * cx * cy * sz,
            p2 * cx * sy * cz,
            p2 * cx * cy * sz,
            -p2 * s,
            p2 * sx * cy * cz,
            p2 * cx * sy * cz,
            p2 * sx * cy * cz,
            -p2 * s,
        );
        (s, h)
    }
    pub fn u(&self, p: &Point3<f64>) -> Vector3<f64> {
        self.c * Self::hess_s(p).0
    }
    pub fn grad_u(&self, p: &Point3<f64>) -> Matrix3<f64> {
        let (sx, sy, sz) = ((PI * p.x).sin(), (PI * p.y).sin(), (PI * p.z).sin());
        let (cx, cy, cz) = ((PI * p.x).cos(), (PI * p.y).cos(), (PI * p.z).cos());
        let gs = Vector3::new(cx * sy * sz, sx * cy * sz, sx * sy * cz) * PI;
        self.c * gs.transpose()
    }
    /// f = −div σ(u) = −(μ Δu + (λ + μ) ∇ div u).
    pub fn body_force(&self, p: &Point3<f64>) -> Vector3<f64> {
        let (s, h) = Self::hess_s(p);
        let lap = -3.0 * PI * PI * s;
        -(self.c * (self.mu * lap) + h * self.c * (self.lambda + self.mu))
    }
}

/// Degree-2 four-point rule on the reference tet (barycentric points, weights 1/4).
const QA: f64 = 0.585_410_196_624_968_5;
const QB: f64 = 0.138_196_601_125_010_5;

fn quad_points(p: &[Point3<f64>; 4]) -> [[f64; 4]; 4] {
    let _ = p;
    [
        [QA, QB, QB, QB],
        [QB, QA, QB, QB],
        [QB, QB, QA, QB],
        [QB, QB, QB, QA],
    ]
}

fn at(p: &[Point3<f64>; 4], l: &[f64; 4]) -> Point3<f64> {
    Point3::from(p[0].coords * l[0] + p[1].coords * l[1] + p[2].coords * l[2] + p[3].coords * l[3])
}

/// Split a tet into 8 by its edge midpoints (for a finer composite quadrature).
fn octasect(p: &[Point3<f64>; 4]) -> [[Point3<f64>; 4]; 8] {
    let m = |i: usize, j: usize| Point3::from((p[i].coords + p[j].coords) * 0.5);
    let (m01, m02, m03, m12, m13, m23) = (m(0, 1), m(0, 2), m(0, 3), m(1, 2), m(1, 3), m(2, 3));
    [
        [p[0], m01, m02, m03],
        [m01, p[1], m12, m13],
        [m02, m12, p[2], m23],
        [m03, m13, m23, p[3]],
        [m01, m02, m03, m13],
        [m01, m02, m12, m13],
        [m02, m03, m13, m23],
        [m02, m12, m13, m23],
    ]
}

/// L2 and H1-seminorm errors of the FE solution of the manufactured problem
/// on a box of `cells`³ Kuhn cubes. The load is integrated with the same
/// composite rule (8 sub-tets × 4 points).
pub fn manufactured_errors(cells: usize) -> Result<(f64, f64, f64)> {
    let ms = Manufactured::default();
    let mesh = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [cells; 3]);
    let n = mesh.vertices.len();
    let mut rhs = vec![0.0; 3 * n];
    for t in &mesh.tets {
        let p = t.map(|v| mesh.vertices[v]);
        let vol = crate::mesh::quality::tet_signed_volume(&p[0], &p[1], &p[2], &p[3]).abs();
        for sub in octasect(&p) {
            for l in quad_points(&sub) {
                let x = at(&sub, &l);
                let f = ms.body_force(&x) * (vol / 8.0 / 4.0);
                // Barycentric coordinates of x in the parent tet.
                let lam = barycentric(&p, &x);
                for a in 0..4 {
                    for r in 0..3 {
                        rhs[3 * t[a] + r] += f[r] * lam[a];
                    }
                }
            }
        }
    }
    let mut bc = Dirichlet::new(n);
    for (i, p) in mesh.vertices.iter().enumerate() {
        if (0..3).any(|k| p[k] < 1e-12 || p[k] > 1.0 - 1e-12) {
            bc.set_node(i, Vector3::zeros());
        }
    }
    let lame = vec![(ms.lambda, ms.mu); mesh.tets.len()];
    let mut el = Elasticity::new(n, &mesh.tets)?;
    let u = el.solve(&mesh.vertices, &lame, 0.0, rhs, &bc)?;
    let (mut l2, mut h1) = (0.0, 0.0);
    for t in &mesh.tets {
        let p = t.map(|v| mesh.vertices[v]);
        let (g, vol) = p1_gradients(&p).expect("valid tet");
        let mut gu = Matrix3::zeros();
        for a in 0..4 {
            gu += u[t[a]] * g[a].transpose();
        }
        for sub in octasect(&p) {
            for l in quad_points(&sub) {
                let x = at(&sub, &l);
                let lam = barycentric(&p, &x);
                let uh: Vector3<f64> = (0..4).map(|a| u[t[a]] * lam[a]).sum();
                let w = vol.abs() / 32.0;
                l2 += w * (uh - ms.u(&x)).norm_squared();
                h1 += w * (gu - ms.grad_u(&x)).norm_squared();
            }
        }
    }
    Ok((1.0 / cells as f64, l2.sqrt(), h1.sqrt()))
}

/// The manufactured problem's errors at one mesh size, with the observed
/// convergence rates from the next coarser size (P1 expects 2 in L2, 1 in H1).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Rate {
    pub h: f64,
    pub l2_error: f64,
    pub h1_error: f64,
    pub l2_rate: Option<f64>,
    pub h1_rate: Option<f64>,
}

/// [`manufactured_errors`] on each of `cells` (increasing), with the rates
/// log2(e_coarse / e_fine) between successive sizes (halvings of h).
pub fn convergence(cells: &[usize]) -> Result<Vec<Rate>> {
    let mut rates: Vec<Rate> = Vec::new();
    for &n in cells {
        let (h, l2, h1) = manufactured_errors(n)?;
        let prev = rates.last();
        rates.push(Rate {
            h,
            l2_error: l2,
            h1_error: h1,
            l2_rate: prev.map(|p| (p.l2_error / l2).log2()),
            h1_rate: prev.map(|p| (p.h1_error / h1).log2()),
        });
    }
    Ok(rates)
}

fn barycentric(p: &[Point3<f64>; 4], x: &Point3<f64>) -> [f64; 4] {
    let m = Matrix3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]]);
    let l = m.try_inverse().expect("valid tet") * (x - p[0]);
    [1.0 - l.x - l.y - l.z, l.x, l.y, l.z]
}

/// Lamé's thick-walled sphere a ≤ r ≤ b under internal pressure P:
/// u_r = A r + B / r², A = P a³ / ((3λ + 2μ)(b³ − a³)), B = P a³ b³ / (4μ (b³ − a³)).
pub fn lame_radial(r: f64, a: f64, b: f64, pressure: f64, lambda: f64, mu: f64) -> f64 {
    let d = b.powi(3) - a.powi(3);
    let big_a = pressure * a.powi(3) / ((3.0 * lambda + 2.0 * mu) * d);
    let big_b = pressure * a.powi(3) * b.powi(3) / (4.0 * mu * d);
    big_a * r + big_b / (r * r)
}

/// Result of the Lamé test on one mesh.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LameResult {
    pub level: usize,
    pub layers: usize,
    pub nodes: usize,
    pub tets: usize,
    /// max over inner-surface nodes of |u_r − u_r^exact| / u_r^exact(a)
    pub inner_rel_error: f64,
    /// max over all nodes of |u − u^exact| / u_r^exact(a)
    pub max_rel_error: f64,
}

/// Shell a = 1, b = 2, E = 1, ν = 0.3, P = 0.01: pressure −P on the inner
/// sphere (eq. 2.1 sign: traction p·n with outward n) and the exact
/// displacement prescribed on the outer sphere (which removes rigid motions).
pub fn lame_sphere(level: usize, layers: usize) -> Result<LameResult> {
    Ok(lame_sphere_solution(level, layers)?.1)
}

/// [`lame_sphere`] with the solved mesh: point data `displacement`,
/// `exact_displacement`, `error` (|u − u_exact|) and cell data `von_mises`.
pub fn lame_sphere_solution(level: usize, layers: usize) -> Result<(TetMesh, LameResult)> {
    let (a, b, pr) = (1.0, 2.0, 0.01);
    let mat = Material::new(1.0, 0.3)?;
    let (lambda, mu) = mat.lame();
    // Layers uniform in 1/r, so thickness grows like r²: the Lamé term B/r²
    // has u'' ∝ r⁻⁴, and this equidistributes the interpolation error h²|u''|.
    let radii: Vec<f64> = (0..=layers)
        .map(|l| 1.0 / (1.0 / a - (1.0 / a - 1.0 / b) * l as f64 / layers as f64))
        .collect();
    let mut mesh: TetMesh = generate::spherical_shell_with_radii(Point3::origin(), level, &radii);
    let n = mesh.vertices.len();
    let inner_faces: Vec<[usize; 3]> = topology::boundary_triangles(&mesh)
        .into_iter()
        .filter(|f| {
            f.iter()
                .all(|&v| mesh.vertices[v].coords.norm() < 0.5 * (a + b))
        })
        .collect();
    let mut rhs = vec![0.0; 3 * n];
    loads::add_pressure(&mesh.vertices, &inner_faces, &vec![-pr; n], &mut rhs);
    let mut bc = Dirichlet::new(n);
    for (i, p) in mesh.vertices.iter().enumerate() {
        let r = p.coords.norm();
        if (r - b).abs() < 1e-9 {
            bc.set_node(i, p.coords / r * lame_radial(b, a, b, pr, lambda, mu));
        }
    }
    let lame = vec![(lambda, mu); mesh.tets.len()];
    let mut el = Elasticity::new(n, &mesh.tets)?;
    let u = el.solve(&mesh.vertices, &lame, 0.0, rhs, &bc)?;
    let ua = lame_radial(a, a, b, pr, lambda, mu);
    let (mut inner, mut all) = (0.0f64, 0.0f64);
    let mut exact_u = Vec::with_capacity(n);
    for (p, ui) in mesh.vertices.iter().zip(&u) {
        let r = p.coords.norm();
        let exact = p.coords / r * lame_radial(r, a, b, pr, lambda, mu);
        all = all.max((ui - exact).norm() / ua);
        if (r - a).abs() < 1e-9 {
            inner = inner.max((ui.dot(&(p.coords / r)) - exact.norm()).abs() / ua);
        }
        exact_u.push(exact);
    }
    let fields = super::post::element_fields(&mesh.vertices, &mesh.tets, &lame, &u);
    let err: Vec<f64> = u
        .iter()
        .zip(&exact_u)
        .map(|(x, y)| (x - y).norm())
        .collect();
    mesh.data.set_point(DataArray::vectors("displacement", &u));
    mesh.data
        .set_point(DataArray::vectors("exact_displacement", &exact_u));
    mesh.data.set_point(DataArray::scalars("error", err));
    mesh.data
        .set_cell(DataArray::scalars("von_mises", fields.von_mises));
    let result = LameResult {
        level,
        layers,
        nodes: n,
        tets: mesh.tets.len(),
        inner_rel_error: inner,
        max_rel_error: all,
    };
    Ok((mesh, result))
}
