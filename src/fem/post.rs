//! Post-processing per element: strain, stress (Hooke's law of eq. 2.1) and von Mises.

use super::element::p1_gradients;
use crate::mesh::{Attributes, DataArray};
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

/// Per-tet strain and stress tensors (constant on P1 tets) and von Mises stress.
#[derive(Clone, Debug)]
pub struct ElementFields {
    pub strain: Vec<Matrix3<f64>>,
    pub stress: Vec<Matrix3<f64>>,
    pub von_mises: Vec<f64>,
}

/// ε = sym(∇u) with ∇u = Σ_a u_a ⊗ ∇φ_a; σ = 2με + λ tr(ε) I; von Mises = √(3/2 s:s), s = dev σ.
pub fn element_fields(
    vertices: &[Point3<f64>],
    tets: &[[usize; 4]],
    lame: &[(f64, f64)],
    u: &[Vector3<f64>],
) -> ElementFields {
    let per: Vec<(Matrix3<f64>, Matrix3<f64>, f64)> = tets
        .par_iter()
        .zip(lame.par_iter())
        .map(|(t, &(lambda, mu))| {
            let p = t.map(|v| vertices[v]);
            let Some((g, _)) = p1_gradients(&p) else {
                return (
                    Matrix3::from_element(f64::NAN),
                    Matrix3::from_element(f64::NAN),
                    f64::NAN,
                );
            };
            let mut grad_u = Matrix3::zeros();
            for a in 0..4 {
                grad_u += u[t[a]] * g[a].transpose();
            }
            let eps = (grad_u + grad_u.transpose()) * 0.5;
            let sigma = eps * (2.0 * mu) + Matrix3::identity() * (lambda * eps.trace());
            (eps, sigma, von_mises(&sigma))
        })
        .collect();
    ElementFields {
        strain: per.iter().map(|x| x.0).collect(),
        stress: per.iter().map(|x| x.1).collect(),
        von_mises: per.iter().map(|x| x.2).collect(),
    }
}

impl ElementFields {
    /// Write the fields as cell data `strain` and `stress` (6 Voigt
    /// components each, see [`voigt`]) and `von_mises`, the names ParaView
    /// shows.
    pub fn attach(&self, data: &mut Attributes) {
        data.set_cell(DataArray::with_components("strain", 6, voigt(&self.strain)));
        data.set_cell(DataArray::with_components("stress", 6, voigt(&self.stress)));
        data.set_cell(DataArray::scalars("von_mises", self.von_mises.clone()));
    }
}

pub fn von_mises(sigma: &Matrix3<f64>) -> f64 {
    let s = sigma - Matrix3::identity() * (sigma.trace() / 3.0);
    (1.5 * s.component_mul(&s).sum()).sqrt()
}

/// Voigt-ordered components (xx, yy, zz, xy, yz, xz) of symmetric tensors, flattened.
pub fn voigt(ts: &[Matrix3<f64>]) -> Vec<f64> {
    ts.iter()
        .flat_map(|t| {
            [
                t[(0, 0)],
                t[(1, 1)],
                t[(2, 2)],
                t[(0, 1)],
                t[(1, 2)],
                t[(0, 2)],
            ]
        })
        .collect()
}
