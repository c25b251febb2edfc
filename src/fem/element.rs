//! The P1 tetrahedron: shape-function gradients and the element stiffness.

use nalgebra::{Matrix3, Point3, Vector3};

/// Gradients of the four barycentric shape functions and the volume of a tet.
/// Returns None for a degenerate tet.
#[inline]
pub fn p1_gradients(p: &[Point3<f64>; 4]) -> Option<([Vector3<f64>; 4], f64)> {
    // J = [p1−p0, p2−p0, p3−p0] (columns); ∇φ_{1..3} are the rows of J⁻¹.
    let j = Matrix3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]]);
    let det = j.determinant();
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = j.try_inverse()?;
    let g1 = inv.row(0).transpose();
    let g2 = inv.row(1).transpose();
    let g3 = inv.row(2).transpose();
    Some(([-(g1 + g2 + g3), g1, g2, g3], det / 6.0))
}

/// Element data computed once per assembly: gradients, |volume|, Lamé pair.
#[derive(Clone, Copy, Debug)]
pub struct P1Element {
    pub grad: [Vector3<f64>; 4],
    pub volume: f64,
    pub lambda: f64,
    pub mu: f64,
}

impl P1Element {
    /// The 3×3 block K_ab of the element stiffness (seed 001 eq. 2.1,
    /// ∫ σ(φ_b e_c) : ε(φ_a e_r)): rows r (test function at a), columns c
    /// (trial at b): vol · (λ g_a g_bᵀ + μ g_b g_aᵀ + μ (g_a·g_b) I).
    #[inline]
    pub fn block(&self, a: usize, b: usize) -> Matrix3<f64> {
        let (ga, gb) = (self.grad[a], self.grad[b]);
        let v = self.volume;
        (ga * gb.transpose()) * (self.lambda * v)
            + (gb * ga.transpose()) * (self.mu * v)
            + Matrix3::identity() * (self.mu * v * ga.dot(&gb))
    }

    /// The full 12×12 element stiffness (dof order 3·a + r), for tests and peers.
    pub fn stiffness(&self) -> nalgebra::SMatrix<f64, 12, 12> {
        let mut k = nalgebra::SMatrix::<f64, 12, 12>::zeros();
        for a in 0..4 {
            for b in 0..4 {
                k.fixed_view_mut::<3, 3>(3 * a, 3 * b)
                    .copy_from(&self.block(a, b));
            }
        }
        k
    }
}
