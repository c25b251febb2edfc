//! How much memory a study holds at once (issue 22), estimated before any
//! work so that a leave-one-out or a template set that would not fit is
//! refused with the figure ([`crate::limits::check_memory`]).
//!
//! Every unit of a study (a template matching, a skull matching, one
//! template's transports) solves elasticity on the reference's mask or its
//! skull volume, and one Cholesky factor of that mesh sets its peak: the
//! factor's values (8 bytes an entry, [`Elasticity::factor_nnz`] from the
//! symbolic analysis, which allocates nothing it touches) and about as much
//! again in faer's scratch, the stiffness copies and the matching's state
//! and grid. Measured (peak resident set, MiB, on one thread): `masque
//! templates --only S` at phantom levels 3, 4, 5 — factors of 8, 42 and
//! 374 MiB — 58, 114 and 662 (two units at once at level 5: 1233); `masque
//! loo` (matchings, skull matchings, transports, whose unit also holds two
//! stiffness copies) 76, 128 and 718 at levels 3, 4 (2 subjects) and 5
//! (`--subjects S01`). So [`PROCESS_BYTES`] plus, per unit at once,
//! [`UNIT_PER_FACTOR_BYTE`] times its factor's bytes: 1.8 puts the three
//! loo figures 4 %, 9 % and 2.5 % under the estimate. Up to
//! [`super::units::MAX_WORKERS`] units run at once (one per thread).

use crate::error::Result;
use crate::fem::Elasticity;
use crate::mesh::TetMesh;

/// A unit's peak over its factor's bytes (see the module's measurements).
pub const UNIT_PER_FACTOR_BYTE: f64 = 1.8;

/// What the process holds besides its units (the binary, the database's
/// surfaces and their indices): bytes.
pub const PROCESS_BYTES: u128 = 64 << 20;

/// The estimate of one unit on `mesh`, and the figures it rests on.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Footprint {
    pub tets: usize,
    pub dofs: usize,
    /// Stored entries of the Cholesky factor.
    pub factor_entries: usize,
    /// One unit's estimated peak, bytes.
    pub unit_bytes: u128,
    /// Units at once (the worker count of [`super::units::each`]).
    pub units_at_once: usize,
    /// The study's estimated peak, bytes.
    pub peak_bytes: u128,
    /// What this machine (or job) can give now, if known
    /// ([`crate::limits::available_memory`]).
    pub available_bytes: Option<u64>,
}

impl Footprint {
    /// The estimate for units on `mesh` (the mask: the largest of a
    /// study's meshes), `units` of them to run.
    pub fn of(mesh: &TetMesh, units: usize) -> Result<Self> {
        let e = Elasticity::new(mesh.vertices.len(), &mesh.tets)?;
        let factor_entries = e.factor_nnz();
        let unit_bytes = (UNIT_PER_FACTOR_BYTE * 8.0 * factor_entries as f64) as u128;
        let units_at_once = super::units::workers(units);
        Ok(Footprint {
            tets: mesh.tets.len(),
            dofs: e.n_dofs(),
            factor_entries,
            unit_bytes,
            units_at_once,
            peak_bytes: PROCESS_BYTES + unit_bytes * units_at_once as u128,
            available_bytes: crate::limits::available_memory()?,
        })
    }

    /// Refuse `what` when its peak is more than half the memory available.
    pub fn check(&self, what: &str) -> Result<()> {
        let advice = if self.units_at_once > 1 {
            format!(
                "RAYON_NUM_THREADS=1 runs one unit at a time ({:.1} GiB); or use a machine \
                 (or job) with more memory, or a coarser mask",
                gib(self.unit_bytes)
            )
        } else {
            "use a machine (or job) with more memory, or a coarser mask".to_string()
        };
        crate::limits::check_memory(
            &format!(
                "{what} ({} unit(s) at once, each about {:.1} GiB: the Cholesky factor of a \
                 {}-tet mask, {} entries)",
                self.units_at_once,
                gib(self.unit_bytes),
                self.tets,
                self.factor_entries
            ),
            self.peak_bytes,
            &advice,
        )
    }
}

fn gib(bytes: u128) -> f64 {
    bytes as f64 / (1u64 << 30) as f64
}
