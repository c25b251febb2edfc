//! P1 linear elasticity on tetrahedra (seed 001 eq. 2.1):
//! find u with ∫_Ω σ(u):ε(v) dx + α∫_Ω u·v dx = ∫_ΓN p v·n ds + ∫ t·v ds + ∫ b·v dx
//! for all v vanishing on Γ_D, σ(u) = 2με(u) + λ tr(ε(u)) I.
//!
//! - [`material`]: E, ν → λ, μ, one material per region label;
//! - [`element`]: P1 gradients and the element stiffness (hand-written kernel);
//! - [`assembly`]: sparsity pattern built once, parallel deterministic assembly;
//! - [`loads`]: pressure (P1 field), traction, body force;
//! - [`dirichlet`]: prescribed displacements by symmetric elimination, and
//!   local frames for normal-only (sliding) constraints;
//! - [`solver`]: faer supernodal Cholesky with METIS nested dissection, symbolic analysis reused;
//! - [`substructure`]: the same Cholesky split by a separator in two blocks
//!   factored at once (a Schur complement on the separator);
//! - [`post`]: strain, stress, von Mises;
//! - [`problem`]: the TOML problem description of `masque solve`;
//! - [`verify`]: problems with known answers (patch test, manufactured solution, Lamé sphere).

pub mod assembly;
pub mod dirichlet;
pub mod element;
pub mod loads;
pub mod material;
pub mod post;
pub mod problem;
pub mod solver;
pub mod substructure;
pub mod verify;

pub use assembly::DofPattern;
pub use dirichlet::{Dirichlet, LocalFrames};
pub use material::{Material, MaterialMap};
pub use solver::{Cholesky, Ordering};

use crate::error::{Error, Result};
use nalgebra::{Point3, Vector3};
use std::time::Instant;

/// Seconds spent in each phase of the last solve.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Timings {
    pub pattern_s: f64,
    pub symbolic_s: f64,
    pub assembly_s: f64,
    pub factor_s: f64,
    pub solve_s: f64,
}

/// A linear-elasticity solver bound to one connectivity: the pattern and the
/// symbolic factorisation are computed once; [`solve`](Self::solve) may be
/// called again and again as coordinates, materials, loads or Dirichlet sets
/// change, and reuses the memory of the element data, the matrix values and
/// the factorisation.
pub struct Elasticity {
    pub pattern: DofPattern,
    chol: Cholesky,
    tets: Vec<[usize; 4]>,
    pub timings: Timings,
    elements: Vec<element::P1Element>,
    values: Vec<f64>,
}

impl Elasticity {
    pub fn new(n_nodes: usize, tets: &[[usize; 4]]) -> Result<Self> {
        Self::with_ordering(n_nodes, tets, Ordering::NestedDissection)
    }

    pub fn with_ordering(n_nodes: usize, tets: &[[usize; 4]], ordering: Ordering) -> Result<Self> {
        let t0 = Instant::now();
        let pattern = DofPattern::new(n_nodes, tets);
        let t1 = Instant::now();
        let chol = Cholesky::analyse(&pattern, ordering)?;
        let timings = Timings {
            pattern_s: (t1 - t0).as_secs_f64(),
            symbolic_s: t1.elapsed().as_secs_f64(),
            ..Default::default()
        };
        Ok(Elasticity {
            pattern,
            chol,
            tets: tets.to_vec(),
            timings,
            elements: Vec::new(),
            values: Vec::new(),
        })
    }

    pub fn n_dofs(&self) -> usize {
        self.pattern.n_dofs()
    }

    pub fn factor_nnz(&self) -> usize {
        self.chol.factor_nnz()
    }

    /// The factor's entries on and below the diagonal and its flops
    /// ([`solver::Cholesky::column_counts`]).
    pub fn factor_counts(&self) -> solver::ColumnCounts {
        self.chol.column_counts()
    }

    /// Assemble K + αM at the given coordinates (upper-triangle values).
    pub fn assemble(
        &mut self,
        vertices: &[Point3<f64>],
        lame: &[(f64, f64)],
        alpha: f64,
    ) -> Result<Vec<f64>> {
        self.assemble_values(vertices, lame, alpha)?;
        Ok(std::mem::take(&mut self.values))
    }

    /// [`assemble`](Self::assemble) into `self.values`.
    fn assemble_values(
        &mut self,
        vertices: &[Point3<f64>],
        lame: &[(f64, f64)],
        alpha: f64,
    ) -> Result<()> {
        if vertices.len() != self.pattern.n_nodes || lame.len() != self.tets.len() {
            return Err(Error::input("mesh size differs from the solver's pattern"));
        }
        let t = Instant::now();
        assembly::element_data_into(vertices, &self.tets, lame, &mut self.elements)?;
        self.values.resize(self.pattern.nnz(), 0.0);
        assembly::assemble_into(
            &self.pattern,
            &self.tets,
            &self.elements,
            alpha,
            &mut self.values,
        );
        self.timings.assembly_s = t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Numeric factorisation (symbolic analysis reused).
    pub fn factorize(&mut self, values: &[f64]) -> Result<()> {
        let t = Instant::now();
        self.chol.factorize(&self.pattern, values)?;
        self.timings.factor_s = t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Back-substitution with the current factor.
    pub fn back_substitute(&mut self, rhs: &mut [f64]) {
        let t = Instant::now();
        self.chol.solve_in_place(rhs);
        self.timings.solve_s = t.elapsed().as_secs_f64();
    }

    /// Assemble, eliminate the Dirichlet dofs, factorise and solve.
    /// `rhs` holds the load vector (length 3n). Refuses a singular problem
    /// (no Dirichlet condition and α = 0).
    pub fn solve(
        &mut self,
        vertices: &[Point3<f64>],
        lame: &[(f64, f64)],
        alpha: f64,
        mut rhs: Vec<f64>,
        dirichlet: &Dirichlet,
    ) -> Result<Vec<Vector3<f64>>> {
        if dirichlet.n_constrained() == 0 && alpha <= 0.0 {
            return Err(Error::input(
                "the problem is singular: no Dirichlet condition and no alpha term, so rigid motions are free; \
                 add a Dirichlet set or alpha > 0",
            ));
        }
        self.assemble_values(vertices, lame, alpha)?;
        dirichlet.apply(&self.pattern, &mut self.values, &mut rhs)?;
        let values = std::mem::take(&mut self.values);
        let factored = self.factorize(&values);
        self.values = values;
        factored?;
        self.back_substitute(&mut rhs);
        // Prescribed values exactly (the solve returns them up to round-off).
        for (j, x) in rhs.iter_mut().enumerate() {
            if let Some(v) = dirichlet.value(j) {
                *x = v;
            }
        }
        Ok(to_vectors(&rhs))
    }

    /// A solve with the factor of an earlier matrix (a lagged metric: the
    /// geometry and the constrained set of that factorisation, the loads of
    /// now), for a Dirichlet set whose values are all zero: the loads on the
    /// constrained dofs are dropped and their displacements set to zero.
    /// Dofs constrained since that factorisation are free in it: they are
    /// zeroed after the back-substitution (the free dofs about them move as
    /// if they had not been fixed; the caller refactorises when too many
    /// have been). Refuses nonzero prescribed values, and a solver with no
    /// factor yet.
    pub fn solve_lagged(
        &mut self,
        mut rhs: Vec<f64>,
        dirichlet: &Dirichlet,
    ) -> Result<Vec<Vector3<f64>>> {
        if !self.chol.is_factored() {
            return Err(Error::Numerical(
                "a lagged solve before any factorisation".into(),
            ));
        }
        let constrained: Vec<usize> = (0..rhs.len())
            .filter(|&j| dirichlet.is_constrained(j))
            .collect();
        if constrained.iter().any(|&j| dirichlet.value(j) != Some(0.0)) {
            return Err(Error::Numerical(
                "a lagged solve needs zero prescribed values".into(),
            ));
        }
        for &j in &constrained {
            rhs[j] = 0.0;
        }
        self.back_substitute(&mut rhs);
        for &j in &constrained {
            rhs[j] = 0.0;
        }
        self.timings.assembly_s = 0.0;
        self.timings.factor_s = 0.0;
        Ok(to_vectors(&rhs))
    }
}

/// Dof vector (3n) → node vectors.
pub fn to_vectors(x: &[f64]) -> Vec<Vector3<f64>> {
    x.chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect()
}

/// Node vectors → dof vector.
pub fn to_dofs(u: &[Vector3<f64>]) -> Vec<f64> {
    u.iter().flat_map(|v| [v.x, v.y, v.z]).collect()
}
