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
//! and grid, and each thread's allocator arena. Measured (peak resident
//! set, MiB): `masque templates --only S` on one thread at phantom levels
//! 3, 4, 5 — factors of 8, 42 and 374 MiB — 58, 114 and 662 (two units at
//! once at level 5: 1233); `masque loo` (matchings, skull matchings,
//! transports, whose unit also holds two stiffness copies) on one thread
//! 62–76, 128–133 and 718 at levels 3, 4 (2 subjects) and 5 (`--subjects
//! S01`), on two threads 89–106 at level 3 and 210 at level 4; one
//! `reconstruct` at level 3 peaked at 103. So [`PROCESS_BYTES`] plus, per
//! unit at once, [`UNIT_PER_FACTOR_BYTE`] times its factor's bytes and
//! [`UNIT_BYTES`], and its matching's grid ([`grid_bytes`]: the
//! measurements include the default's, 14 MB, in their slack; a finer one,
//! `--match-divisions`, adds its own): every figure above under the
//! estimate. Up to
//! [`super::units::MAX_WORKERS`] units run at once (one per thread).

use crate::error::Result;
use crate::fem::Elasticity;
use crate::mesh::TetMesh;

/// A unit's peak over its factor's bytes (see the module's measurements).
pub const UNIT_PER_FACTOR_BYTE: f64 = 1.8;

/// What a unit holds besides its factor (a thread's arena, its meshes):
/// bytes.
pub const UNIT_BYTES: u128 = 16 << 20;

/// What the process holds besides its units (the binary, the database's
/// surfaces and their indices): bytes.
pub const PROCESS_BYTES: u128 = 80 << 20;

/// The estimate of one unit on `mesh`, and the figures it rests on.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Footprint {
    pub tets: usize,
    pub dofs: usize,
    /// Stored entries of the Cholesky factor.
    pub factor_entries: usize,
    /// One unit's estimated peak, bytes.
    pub unit_bytes: u128,
    /// Units at once (the worker count of [`super::units::each`]: one per
    /// thread, at most `units_cap` and at most the units).
    pub units_at_once: usize,
    pub units_cap: usize,
    /// The study's estimated peak, bytes.
    pub peak_bytes: u128,
    /// What this machine (or job) can give now, if known
    /// ([`crate::limits::available_memory`]).
    pub available_bytes: Option<u64>,
    /// Whether the peak is within half of that (the rule of
    /// [`crate::limits`]); None when unknown.
    pub fits: Option<bool>,
}

/// The estimate for `units` units on the mask of `reference` (default:
/// the database's first subject), matched on grids of `divisions`.
pub fn of_reference(
    members: &super::Members,
    reference: Option<&str>,
    units: usize,
    divisions: f64,
) -> Result<Footprint> {
    let r = members.reference(reference)?;
    Footprint::of(&r.read_mask()?, units, divisions)
}

/// An upper bound on a matching grid's bytes at `divisions` cells over the
/// target's diagonal d (`matching::target`: spacing d / divisions, a margin
/// of d / 10 each side; 8 bytes a value and a byte of `exact` a node). The
/// product of the box's sides at a given diagonal is largest for a cube,
/// sides d/√3: (divisions (1/√3 + 0.2) + 1)³ nodes at most.
pub fn grid_bytes(divisions: f64) -> u128 {
    let side = divisions * (1.0 / 3f64.sqrt() + 0.2) + 1.0;
    (9.0 * side.powi(3)) as u128
}

impl Footprint {
    /// The estimate for units on `mesh` (the mask: the largest of a
    /// study's meshes), `units` of them to run, matched on grids of
    /// `divisions`.
    pub fn of(mesh: &TetMesh, units: usize, divisions: f64) -> Result<Self> {
        let e = Elasticity::new(mesh.vertices.len(), &mesh.tets)?;
        let factor_entries = e.factor_nnz();
        let unit_bytes = (UNIT_PER_FACTOR_BYTE * 8.0 * factor_entries as f64) as u128
            + UNIT_BYTES
            + grid_bytes(divisions);
        let units_at_once = super::units::workers(units);
        let peak_bytes = PROCESS_BYTES + unit_bytes * units_at_once as u128;
        let available_bytes = crate::limits::available_memory()?;
        Ok(Footprint {
            tets: mesh.tets.len(),
            dofs: e.n_dofs(),
            factor_entries,
            unit_bytes,
            units_at_once,
            units_cap: super::units::MAX_WORKERS,
            peak_bytes,
            available_bytes,
            fits: available_bytes.map(|a| crate::limits::within(peak_bytes, a)),
        })
    }

    /// Refuse `what` when its peak is more than half the memory available;
    /// the advice names one thread when one unit at a time would fit.
    pub fn check(&self, what: &str) -> Result<()> {
        let one = PROCESS_BYTES + self.unit_bytes;
        let advice = if self.units_at_once > 1
            && self
                .available_bytes
                .is_none_or(|a| crate::limits::within(one, a))
        {
            format!(
                "RAYON_NUM_THREADS=1 runs one unit at a time ({}); or use a machine \
                 (or job) with more memory, or a coarser mask",
                crate::limits::human(one)
            )
        } else {
            "use a machine (or job) with more memory, or a coarser mask".to_string()
        };
        crate::limits::check_memory(
            &format!(
                "{what} ({} unit(s) at once, each about {}: the Cholesky factor of a \
                 {}-tet mask, {} entries)",
                self.units_at_once,
                crate::limits::human(self.unit_bytes),
                self.tets,
                self.factor_entries
            ),
            self.peak_bytes,
            &advice,
        )
    }
}
