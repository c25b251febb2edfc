//! Elastic shape matching by signed-distance gradient descent (seed 001 §3).
//!
//! A template Ω0 (a tet mesh) is deformed onto a target Ω_T given only by its
//! signed distance d_T (negative inside), sampled on a box grid. The
//! functional is J(Ω) = ∫_Ω d_T dx (eq. 3.1): Ω must grow where d_T < 0 and
//! shrink where d_T > 0. A descent direction is the elasticity solution u
//! with the boundary pressure p = −d_T (eq. 2.1 with that load: the
//! traction p·n pushes the boundary out where it lies inside the target),
//! J′(Ω)(u) ≤ 0. With no Dirichlet condition the problem is made well posed
//! by the term α∫u·v (so that (K + αM)u = f). Each step is
//! Ω_{k+1} = (I + τu)(Ω_k) (eq. 3.2), τ adaptive: a step is accepted only
//! when J decreases and no tet inverts; τ grows after a success and halves
//! after a failure; the descent stops when τ falls below a tolerance.
//!
//! The map Ω0 → Ω_k is kept as one nodal displacement on Ω0's connectivity.
//! Two metrics: `fixed` factorises K(Ω0) + αM once and back-substitutes at
//! every step; `updated` refactorises on Ω_k every `refactor_every` accepted
//! steps (symbolic analysis reused). Loads are always assembled on Ω_k.

mod descent;
mod onto;
mod target;

use descent::{Descent, Step, Target};

pub use onto::{concatenate, match_onto, OntoOptions, OntoReport, SurfaceMatch};
pub use target::{match_on_grid, target_grid, GridMatch, GridSpacing, Reach};

use crate::error::{Error, Result};
use crate::geometry::Grid;
use crate::mesh::{quality, TetMesh};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct MatchOptions {
    pub max_iterations: usize,
    /// Initial and largest step: the largest boundary move of one step, as
    /// a fraction of the template's bounding-box diagonal.
    pub step: f64,
    pub max_step: f64,
    /// The descent stops when the step falls below this fraction.
    pub min_step: f64,
    pub poisson: f64,
    /// Length over which the elastic solution smooths the load, as a
    /// fraction of the diagonal: α = E / (that length)².
    pub smoothing: f64,
    /// 0: fixed metric (K(Ω0) factorised once); m > 0: refactorise on Ω_k
    /// every m accepted steps.
    pub refactor_every: usize,
    /// Boundary patch labels left out of the load (seed remark 3.1: ears).
    pub exclude_patches: Vec<i32>,
    /// d_T is truncated below at −(this × grid spacing) (see `Descent::new`).
    pub truncation: f64,
    /// Inner nodes are moved to raise tets whose scaled Jacobian falls below this.
    pub smooth_below: f64,
    /// Stop once the boundary error falls below this fraction of the grid
    /// spacing (0: go on until the step vanishes). The grid's own error is a
    /// fraction of its spacing: a template matched much closer gains nothing.
    pub stop_error: f64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            max_iterations: 400,
            step: 0.01,
            max_step: 0.02,
            min_step: 1e-5,
            poisson: 0.3,
            smoothing: 0.05,
            refactor_every: 0,
            exclude_patches: Vec::new(),
            truncation: 4.0,
            smooth_below: 0.1,
            stop_error: 0.0,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct MatchIteration {
    pub iteration: usize,
    /// J(Ω_k) = ∫ d_T (volume units × length).
    pub j: f64,
    /// Area-weighted L2 norm of d_T over the loaded boundary (the excluded
    /// patches left out), over its area (length units).
    pub error: f64,
    pub max_abs: f64,
    /// Step taken (fraction of the diagonal); failed tries before it.
    pub step: f64,
    pub rejected: usize,
    pub refactorised: bool,
    pub seconds: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct MatchReport {
    pub iterations: usize,
    pub stop_reason: String,
    pub initial_error: f64,
    pub final_error: f64,
    pub final_max_abs: f64,
    pub min_scaled_jacobian: f64,
    pub inverted: usize,
    pub factorisations: usize,
    /// The descent read d_T off a banded grid's exact nodes where it
    /// mattered and stopped there: on a grid taken as given
    /// ([`match_shape`]); on demand every such read is made exact first.
    pub left_band: bool,
    /// The grid's nodes made exact during the descent, where a read needed
    /// them ([`match_shape_on_demand`]); None on a grid taken as given.
    pub on_demand: Option<OnDemand>,
    pub seconds: f64,
    pub history: Vec<MatchIteration>,
}

/// Nodes of a banded grid evaluated during a descent, and the seconds it took.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct OnDemand {
    pub nodes: usize,
    pub seconds: f64,
}

impl MatchReport {
    /// The boundary error (blue) and max |d_T| (red) per iteration, on a
    /// log scale (640 × 400).
    pub fn convergence_plot(&self) -> crate::report::Image {
        use crate::report::plot::{log_plot, Series};
        let errors: Vec<f64> = self.history.iter().map(|h| h.error).collect();
        let maxima: Vec<f64> = self.history.iter().map(|h| h.max_abs).collect();
        log_plot(
            &[
                Series {
                    values: &errors,
                    colour: [31, 119, 180],
                },
                Series {
                    values: &maxima,
                    colour: [214, 39, 40],
                },
            ],
            640,
            400,
        )
    }
}

pub struct Matched {
    /// The template's connectivity at the matched positions.
    pub mesh: TetMesh,
    /// Ω0 → Ω_k, per node.
    pub displacement: Vec<Vector3<f64>>,
    /// d_T at each node of the matched mesh: the grid's interpolant from
    /// [`match_shape`] and [`match_shape_on_demand`] (on a banded grid, deep
    /// inside the target only a value beyond the band), the exact value
    /// from [`match_on_grid`].
    pub distance: Vec<f64>,
    pub report: MatchReport,
}

impl Matched {
    /// The matched mesh with point data `displacement` (Ω0 → Ω_k) and
    /// `signed_distance` (d_T), for ParaView.
    pub fn labelled_mesh(&self) -> TetMesh {
        let mut m = self.mesh.clone();
        m.data.set_point(crate::mesh::DataArray::vectors(
            "displacement",
            &self.displacement,
        ));
        m.data.set_point(crate::mesh::DataArray::scalars(
            "signed_distance",
            self.distance.clone(),
        ));
        m
    }
}

/// J(Ω) (eq. 3.1, P1 quadrature of the nodal d_T), the boundary error
/// sqrt(∫_∂Ω d² / |∂Ω|) and max |d_T| over the boundary nodes.
pub(crate) fn measures(
    x: &[Point3<f64>],
    tets: &[[usize; 4]],
    faces: &[[usize; 3]],
    d: &[f64],
) -> (f64, f64, f64) {
    // Terms in parallel, summed in order: the same J for any thread count.
    let terms: Vec<f64> = tets
        .par_iter()
        .map(|t| {
            let v = quality::tet_signed_volume(&x[t[0]], &x[t[1]], &x[t[2]], &x[t[3]]);
            v * (d[t[0]] + d[t[1]] + d[t[2]] + d[t[3]]) / 4.0
        })
        .collect();
    let j: f64 = terms.iter().sum();
    let (mut s2, mut area, mut mx) = (0.0, 0.0, 0.0f64);
    for f in faces {
        let a = 0.5 * (x[f[1]] - x[f[0]]).cross(&(x[f[2]] - x[f[0]])).norm();
        // Exact ∫ of the square of the P1 interpolant over the triangle.
        let (p, q, r) = (d[f[0]], d[f[1]], d[f[2]]);
        s2 += a * (p * p + q * q + r * r + p * q + q * r + r * p) / 6.0;
        area += a;
        mx = mx.max(p.abs()).max(q.abs()).max(r.abs());
    }
    (j, (s2 / area.max(f64::MIN_POSITIVE)).sqrt(), mx)
}

/// Deform `template` onto the target whose signed distance is `target`:
/// the descent of seed 001 §3 (see the module doc), one [`Descent`] step
/// per iteration. A banded grid is read where it is exact; a read off its
/// exact nodes ends the descent (`MatchReport::left_band`).
pub fn match_shape(
    template: &TetMesh,
    target: &Grid,
    opts: &MatchOptions,
    progress: &dyn Fn(&MatchIteration),
) -> Result<Matched> {
    descend(template, Target::Fixed(target), opts, progress)
}

/// [`match_shape`] on a banded grid of `field` (`Grid::sample_banded`)
/// whose cells are made exact where the descent reads them, just before it
/// does (`Grid::make_exact`): every read that matters is the dense grid's,
/// so the matching is the dense grid's, and the band need only certify the
/// reads that do not matter (inside the target, below the truncation −c).
/// `grid` keeps the nodes evaluated.
pub fn match_shape_on_demand(
    template: &TetMesh,
    grid: &mut Grid,
    field: &(dyn Fn(&Point3<f64>) -> f64 + Sync),
    opts: &MatchOptions,
    progress: &dyn Fn(&MatchIteration),
) -> Result<Matched> {
    let target = Target::OnDemand {
        grid,
        field,
        evaluated: 0,
        seconds: 0.0,
    };
    descend(template, target, opts, progress)
}

/// The descent's loop and the refusal of a template that never moved.
fn descend(
    template: &TetMesh,
    target: Target,
    opts: &MatchOptions,
    progress: &dyn Fn(&MatchIteration),
) -> Result<Matched> {
    let t0 = Instant::now();
    let spacing = target.grid().spacing;
    let mut descent = Descent::new(template, target, opts)?;
    let mut history = Vec::new();
    let mut stop_reason = String::from("max iterations");
    for _ in 0..opts.max_iterations {
        match descent.iterate(history.len())? {
            Step::Taken(rec) => {
                progress(&rec);
                let close = rec.error < opts.stop_error * spacing;
                history.push(rec);
                if close {
                    stop_reason = format!(
                        "the boundary error fell below {} of the grid spacing",
                        opts.stop_error
                    );
                    break;
                }
            }
            Step::Polish => continue,
            Step::Stop(why) => {
                stop_reason = why;
                break;
            }
        }
    }
    let matched = descent.finish(history, stop_reason, t0);
    // A descent that could take no step from a template that is not on the
    // target returned it unchanged as "matched" (a mask with its skull left
    // out of the load: the face's pull alone lowers no J). (One that left a
    // banded grid's exact nodes says so in its report instead.)
    let r = &matched.report;
    if r.iterations == 0 && r.initial_error > spacing && !r.left_band {
        return Err(Error::input(format!(
            "no step lowered J from the start ({}); the template's boundary error stays {:.4}: \
             the load does not move it towards the target — are the faces that must reach the target \
             among the excluded patches {:?}?",
            r.stop_reason, r.initial_error, opts.exclude_patches
        )));
    }
    Ok(matched)
}
