//! Face transport (seed 001 §4): a template M_i deformed as a linear
//! elastic body (eq. 2.1) with the displacement U_i = u0 − u_i prescribed
//! on its skull boundary — which puts that boundary on the unknown skull —
//! and zero traction on the rest (the face, ears, neck rim). The stiffness
//! of M_i with its skull dofs eliminated does not depend on the unknown
//! skull: it is factorised once and every skull costs an elimination of
//! the right-hand side and a back-substitution.

use crate::error::Result;
use crate::fem::{to_vectors, Dirichlet, Elasticity, Material};
use crate::mesh::quality::tet_signed_volume;
use nalgebra::Point3;

/// Poisson's ratio of the soft tissue in the transport, by default (`--poisson`
/// sets another). With displacement data only, the solution does not depend
/// on Young's modulus.
pub const POISSON: f64 = 0.45;

/// One template's factorised transport.
pub struct Transport {
    elasticity: Elasticity,
    /// K(M_i) before elimination: the right-hand side of each skull.
    stiffness: Vec<f64>,
    positions: Vec<Point3<f64>>,
    tets: Vec<[usize; 4]>,
    skull: Vec<usize>,
}

impl Transport {
    /// Assemble K on the template's `positions` with Poisson's ratio
    /// `poisson`, eliminate the `skull` nodes' dofs and factorise.
    pub fn new(
        positions: Vec<Point3<f64>>,
        tets: &[[usize; 4]],
        skull: &[usize],
        poisson: f64,
    ) -> Result<Self> {
        let mut elasticity = Elasticity::new(positions.len(), tets)?;
        let lame = vec![Material::new(1.0, poisson)?.lame(); tets.len()];
        let stiffness = elasticity.assemble(&positions, &lame, 0.0)?;
        let mut eliminated = stiffness.clone();
        let mut rhs = vec![0.0; elasticity.n_dofs()];
        let mut d = Dirichlet::new(positions.len());
        for &v in skull {
            d.set_node(v, nalgebra::Vector3::zeros());
        }
        d.apply(&elasticity.pattern, &mut eliminated, &mut rhs)?;
        elasticity.factorize(&eliminated)?;
        Ok(Transport {
            elasticity,
            stiffness,
            positions,
            tets: tets.to_vec(),
            skull: skull.to_vec(),
        })
    }

    /// The template's nodes after the transport that puts each skull node
    /// `skull[k]` at `targets[k]`, and the number of tets it inverts.
    pub fn solve(&mut self, targets: &[Point3<f64>]) -> Result<(Vec<Point3<f64>>, usize)> {
        if targets.len() != self.skull.len() {
            return Err(crate::error::Error::input(format!(
                "{} skull targets for {} skull nodes",
                targets.len(),
                self.skull.len()
            )));
        }
        let mut d = Dirichlet::new(self.positions.len());
        for (&v, t) in self.skull.iter().zip(targets) {
            d.set_node(v, t - self.positions[v]);
        }
        let mut rhs = vec![0.0; self.elasticity.n_dofs()];
        d.eliminate_rhs(&self.elasticity.pattern, &self.stiffness, &mut rhs)?;
        self.elasticity.back_substitute(&mut rhs);
        for (j, x) in rhs.iter_mut().enumerate() {
            if let Some(v) = d.value(j) {
                *x = v;
            }
        }
        let moved: Vec<Point3<f64>> = self
            .positions
            .iter()
            .zip(to_vectors(&rhs))
            .map(|(p, u)| p + u)
            .collect();
        let inverted = self
            .tets
            .iter()
            .filter(|t| {
                tet_signed_volume(&moved[t[0]], &moved[t[1]], &moved[t[2]], &moved[t[3]]) <= 0.0
            })
            .count();
        Ok((moved, inverted))
    }
}
