//! Dirichlet conditions by symmetric elimination: the constrained rows and
//! columns are replaced by their diagonal and the coupling moves to the
//! right-hand side, so the matrix keeps its pattern (the symbolic
//! factorisation stays valid when the constrained set changes, as in sphere
//! wrapping) and stays symmetric positive definite. [`LocalFrames`] turn a
//! node's dofs to a frame of its own, so that one component alone (the
//! normal one of a sliding contact) can be prescribed.

use super::assembly::DofPattern;
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Point3, Vector3};

/// Prescribed values per dof (None = free).
#[derive(Clone, Debug)]
pub struct Dirichlet {
    values: Vec<Option<f64>>,
}

impl Dirichlet {
    pub fn new(n_nodes: usize) -> Self {
        Dirichlet {
            values: vec![None; 3 * n_nodes],
        }
    }

    /// Prescribe the displacement vector of a node (all three components).
    pub fn set_node(&mut self, node: usize, u: Vector3<f64>) {
        for r in 0..3 {
            self.values[3 * node + r] = Some(u[r]);
        }
    }

    /// Prescribe one component of a node.
    pub fn set_dof(&mut self, node: usize, component: usize, value: f64) {
        self.values[3 * node + component] = Some(value);
    }

    pub fn release_node(&mut self, node: usize) {
        for r in 0..3 {
            self.values[3 * node + r] = None;
        }
    }

    pub fn is_constrained(&self, dof: usize) -> bool {
        self.values[dof].is_some()
    }

    pub fn node_is_clamped(&self, node: usize) -> bool {
        (0..3).all(|r| self.values[3 * node + r].is_some())
    }

    pub fn n_constrained(&self) -> usize {
        self.values.iter().filter(|v| v.is_some()).count()
    }

    pub fn value(&self, dof: usize) -> Option<f64> {
        self.values[dof]
    }

    /// How many rigid motions of a body with nodes `x` these constraints
    /// leave free (0 to 6): with none left free and no α term the stiffness
    /// is positive definite. The six rigid modes (three translations, three
    /// rotations about the centroid, scaled by the body's size) restricted
    /// to the constrained dofs form a matrix C; the modes it does not see are
    /// the null space of CᵀC (eigenvalues below 1e-10 of the largest
    /// possible, one per constrained dof). One fixed node leaves the three
    /// rotations about it free (the solve then gave |u| ~ 1e13).
    pub fn free_rigid_motions(&self, x: &[Point3<f64>]) -> usize {
        let n = x.len().max(1) as f64;
        let c = x.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
        let size = x
            .iter()
            .map(|p| (p.coords - c).norm())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let mut ctc = nalgebra::Matrix6::<f64>::zeros();
        let mut count: f64 = 0.0;
        for (dof, v) in self.values.iter().enumerate() {
            if v.is_none() {
                continue;
            }
            let (i, r) = (dof / 3, dof % 3);
            let d = (x[i].coords - c) / size;
            let e = Vector3::ith(r, 1.0);
            // Component r of each mode at node i: translations e_k, rotations e_k × d.
            let row = nalgebra::Vector6::from_fn(|k, _| {
                if k < 3 {
                    e[k]
                } else {
                    Vector3::ith(k - 3, 1.0).cross(&d)[r]
                }
            });
            ctc += row * row.transpose();
            count += 1.0;
        }
        let ev = ctc.symmetric_eigenvalues();
        ev.iter().filter(|&&l| l <= 1e-10 * count.max(1.0)).count()
    }

    /// Apply to the upper-triangular `values` and the `rhs` in place.
    /// `rhs_j ← rhs_j − Σ K_jc u_c` for free j; for constrained j the row
    /// becomes K_jj·u_j = K_jj·ū_j (K_jj kept to preserve the conditioning).
    pub fn apply(&self, pattern: &DofPattern, values: &mut [f64], rhs: &mut [f64]) -> Result<()> {
        // The right-hand side from the matrix as it is, then the constrained
        // rows and columns cleared (their diagonal kept, 1 where it is not positive).
        self.eliminate_rhs(pattern, values, rhs)?;
        for j in 0..pattern.n_dofs() {
            let cj = self.values[j].is_some();
            for p in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                let i = pattern.row_idx[p];
                if i != j && (cj || self.values[i].is_some()) {
                    values[p] = 0.0;
                }
            }
            if cj {
                let d = &mut values[pattern.col_ptr[j + 1] - 1]; // diagonal is last in its column
                if !(*d > 0.0) {
                    *d = 1.0;
                }
            }
        }
        Ok(())
    }

    /// The right-hand side `apply` would give, from the matrix before
    /// elimination (`values` unchanged): for a series of problems with the
    /// same constrained dofs and other values, the eliminated matrix is
    /// factorised once and each problem costs this and a back-substitution.
    pub fn eliminate_rhs(
        &self,
        pattern: &DofPattern,
        values: &[f64],
        rhs: &mut [f64],
    ) -> Result<()> {
        let n = pattern.n_dofs();
        if self.values.len() != n || rhs.len() != n || values.len() != pattern.nnz() {
            return Err(Error::input("Dirichlet set and system sizes differ"));
        }
        for j in 0..n {
            let cj = self.values[j];
            for p in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                let i = pattern.row_idx[p];
                if i == j {
                    continue;
                }
                match (self.values[i], cj) {
                    (None, Some(uj)) => rhs[i] -= values[p] * uj,
                    (Some(ui), None) => rhs[j] -= values[p] * ui,
                    _ => {}
                }
            }
        }
        for j in 0..n {
            if let Some(uj) = self.values[j] {
                let d = values[pattern.col_ptr[j + 1] - 1];
                rhs[j] = if d > 0.0 { d } else { 1.0 } * uj;
            }
        }
        Ok(())
    }
}

/// Nodes whose three dofs are expressed in a local orthonormal frame, so
/// that one component can be prescribed and the others left free: the
/// exact normal-only (sliding) constraint, u·n = ḡ·n with the tangential
/// components free, without a penalty. With T = Q on a framed node's dofs
/// (the rows of Q its axes, the first the normal) and the identity
/// elsewhere, the system K u = f becomes (T K Tᵀ)(T u) = T f; the framed
/// node's first local dof is the normal component, prescribed like any
/// other dof by [`Dirichlet`], and u = Tᵀ(T u) recovers the global field.
#[derive(Clone, Debug)]
pub struct LocalFrames {
    frames: Vec<Option<Matrix3<f64>>>,
}

impl LocalFrames {
    pub fn new(n_nodes: usize) -> Self {
        LocalFrames {
            frames: vec![None; n_nodes],
        }
    }

    /// Give node `i` the frame whose first axis is the unit `normal`.
    pub fn set_normal(&mut self, i: usize, normal: &Vector3<f64>) {
        self.frames[i] = Some(frame(normal));
    }

    /// The frame of node `i` (rows: normal, two tangents), if it has one.
    pub fn get(&self, i: usize) -> Option<&Matrix3<f64>> {
        self.frames[i].as_ref()
    }

    /// Number of framed nodes.
    pub fn count(&self) -> usize {
        self.frames.iter().filter(|f| f.is_some()).count()
    }

    /// K ← T K Tᵀ on the upper-triangular `values` of a matrix with this
    /// pattern (`tets`: its connectivity): node after node, the blocks of a
    /// framed node's row become Q·K_ij and its diagonal block Q·K_ii·Qᵀ (the
    /// transforms act on different dofs, so their order does not matter).
    pub fn rotate_matrix(&self, pattern: &DofPattern, tets: &[[usize; 4]], values: &mut [f64]) {
        let neighbours = self.framed_neighbours(tets);
        for (i, q) in self.frames.iter().enumerate() {
            if let Some(q) = q {
                rotate_row(pattern, values, i, q, &neighbours[i]);
            }
        }
    }

    /// Local components to global ones: u_i ← Qᵀ u_i on the framed nodes.
    pub fn to_global(&self, u: &mut [Vector3<f64>]) {
        for (ui, q) in u.iter_mut().zip(&self.frames) {
            if let Some(q) = q {
                *ui = q.transpose() * *ui;
            }
        }
    }

    /// For each framed node: every other node it shares a tet with.
    fn framed_neighbours(&self, tets: &[[usize; 4]]) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.frames.len()];
        for t in tets {
            for &a in t {
                if self.frames[a].is_some() {
                    out[a].extend(t.iter().copied().filter(|&b| b != a));
                }
            }
        }
        for l in &mut out {
            l.sort_unstable();
            l.dedup();
        }
        out
    }
}

/// An orthonormal frame whose first row is the unit normal `n`.
fn frame(n: &Vector3<f64>) -> Matrix3<f64> {
    let n = n.normalize();
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&helper).normalize();
    let t2 = n.cross(&t1);
    Matrix3::from_rows(&[n.transpose(), t1.transpose(), t2.transpose()])
}

/// The 3×3 block K_ij (rows of node i, columns of node j) of the upper
/// triangle, and where each of its entries is stored.
fn block_positions(pattern: &DofPattern, i: usize, j: usize) -> [[usize; 3]; 3] {
    let mut at = [[0; 3]; 3];
    for (r, row) in at.iter_mut().enumerate() {
        for (c, p) in row.iter_mut().enumerate() {
            *p = if i < j {
                pattern.position(i, r, j, c)
            } else {
                pattern.position(j, c, i, r)
            };
        }
    }
    at
}

/// K ← T K Tᵀ for T = Q on node i's dofs only.
fn rotate_row(
    pattern: &DofPattern,
    values: &mut [f64],
    i: usize,
    q: &Matrix3<f64>,
    nbrs: &[usize],
) {
    for &j in nbrs {
        let at = block_positions(pattern, i, j);
        let b = q * Matrix3::from_fn(|r, c| values[at[r][c]]);
        for r in 0..3 {
            for c in 0..3 {
                values[at[r][c]] = b[(r, c)];
            }
        }
    }
    let mut d = Matrix3::zeros();
    for r in 0..3 {
        for c in r..3 {
            let v = values[pattern.position(i, r, i, c)];
            d[(r, c)] = v;
            d[(c, r)] = v;
        }
    }
    let d = q * d * q.transpose();
    for r in 0..3 {
        for c in r..3 {
            values[pattern.position(i, r, i, c)] = d[(r, c)];
        }
    }
}
