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

mod onto;
mod target;

pub use onto::{concatenate, match_onto, OntoOptions, SurfaceMatch};
pub use target::{target_grid, GridSpacing};

use crate::error::{Error, Result};
use crate::fem::{loads, Dirichlet, Elasticity, Material};
use crate::geometry::Grid;
use crate::mesh::{quality, topology, TetMesh};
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
    /// d_T is truncated below at −(this × grid spacing) (see [`match_shape`]).
    pub truncation: f64,
    /// Inner nodes are moved to raise tets whose scaled Jacobian falls below this.
    pub smooth_below: f64,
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
    pub seconds: f64,
    pub history: Vec<MatchIteration>,
}

pub struct Matched {
    /// The template's connectivity at the matched positions.
    pub mesh: TetMesh,
    /// Ω0 → Ω_k, per node.
    pub displacement: Vec<Vector3<f64>>,
    /// d_T (from the grid) at each node of the matched mesh.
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
fn measures(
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

/// Deform `template` onto the target whose signed distance is `target`.
pub fn match_shape(
    template: &TetMesh,
    target: &Grid,
    opts: &MatchOptions,
    progress: &dyn Fn(&MatchIteration),
) -> Result<Matched> {
    let t0 = Instant::now();
    let q0 = quality::tet_quality(template);
    if q0.inverted > 0 {
        return Err(Error::mesh(
            "template",
            format!(
                "{} tets are inverted or flat: the template must be a valid mesh",
                q0.inverted
            ),
        ));
    }
    let n = template.vertices.len();
    let (lo, hi) = template
        .bounds()
        .ok_or_else(|| Error::input("the template has no vertices"))?;
    let diag = (hi - lo).norm();
    // Boundary faces, outward; the load leaves out the excluded patches.
    let all_faces = topology::boundary_triangles(template);
    let loaded: Vec<[usize; 3]> = all_faces
        .iter()
        .zip(topology::face_labels(template, &all_faces))
        .filter(|(_, p)| !p.is_some_and(|p| opts.exclude_patches.contains(&p)))
        .map(|(f, _)| *f)
        .collect();
    if loaded.is_empty() {
        return Err(Error::input(
            "every boundary face is excluded: nothing drives the match",
        ));
    }
    let young = 1.0;
    let lame = vec![Material::new(young, opts.poisson)?.lame(); template.tets.len()];
    let alpha = young / (opts.smoothing * diag).powi(2);
    let mut fem = Elasticity::new(n, &template.tets)?;
    let free = Dirichlet::new(n);
    // J is evaluated with d_T truncated below at −c: J_c(Ω) = ∫_Ω max(d_T, −c)
    // has the same minimiser Ω_T and the same load on a boundary within c of
    // ∂Ω_T, but deep inside Ω (d_T ≪ 0) its integrand is constant. With the
    // plain d_T the interior terms ∫∇d·u and ∫d div u, each of the size of
    // the template, cancel only up to their O(h) quadrature errors, which
    // swamp the boundary term near convergence and stall the descent.
    // c spans a few elements, so that the kink of max(d, −c) lies well
    // inside the template, not in its boundary layer.
    let edge = all_faces
        .iter()
        .map(|f| (template.vertices[f[0]] - template.vertices[f[1]]).norm())
        .sum::<f64>()
        / all_faces.len().max(1) as f64;
    let c = (opts.truncation * target.spacing).max(1.5 * edge);
    let d_at = |x: &[Point3<f64>]| -> Vec<f64> {
        x.par_iter()
            .map(|p| target.interpolate(p).0.max(-c))
            .collect()
    };
    // The error is reported with the untruncated d_T on the boundary.
    let boundary_error = |x: &[Point3<f64>]| {
        let raw: Vec<f64> = x.par_iter().map(|p| target.interpolate(p).0).collect();
        let (_, e, m) = measures(x, &[], &loaded, &raw);
        (e, m, raw)
    };
    let inner = crate::mesh::smooth::interior_nodes(template);
    let mut x = template.vertices.clone();
    let mut d = d_at(&x);
    let (mut j, _, _) = measures(&x, &template.tets, &all_faces, &d);
    let (e0, _, _) = boundary_error(&x);
    let mut error = e0;
    let (mut polishing, mut polish_from) = (false, 0);
    let mut step = opts.step;
    let mut history = Vec::new();
    let mut stop_reason = String::from("max iterations");
    let mut factorisations = 0;
    let mut since_factor = usize::MAX;
    for _ in 0..opts.max_iterations {
        let ti = Instant::now();
        let refactor = since_factor == usize::MAX
            || (opts.refactor_every > 0 && since_factor >= opts.refactor_every);
        let mut rhs = vec![0.0; 3 * n];
        let p: Vec<f64> = d.iter().map(|v| -v).collect();
        loads::add_pressure(&x, &loaded, &p, &mut rhs);
        let u = if refactor {
            let geometry = if opts.refactor_every > 0 {
                &x
            } else {
                &template.vertices
            };
            let u = fem.solve(geometry, &lame, alpha, rhs, &free)?;
            factorisations += 1;
            since_factor = 0;
            u
        } else {
            fem.back_substitute(&mut rhs);
            crate::fem::to_vectors(&rhs)
        };
        let umax = all_faces
            .iter()
            .flatten()
            .map(|&v| u[v].norm())
            .fold(0.0, f64::max);
        if umax <= 0.0 || !umax.is_finite() {
            stop_reason = "the descent direction vanished".into();
            break;
        }
        let mut rejected = 0;
        let accepted = loop {
            let s = step * diag / umax;
            let y: Vec<Point3<f64>> = x.par_iter().zip(&u).map(|(p, v)| p + v * s).collect();
            let valid = template
                .tets
                .par_iter()
                .all(|t| quality::tet_scaled_jacobian(&t.map(|v| y[v])) > 1e-3);
            if valid {
                let dy = d_at(&y);
                let (jy, _, _) = measures(&y, &template.tets, &all_faces, &dy);
                // J decreases (the seed's test); in the polishing phase the
                // boundary error does.
                let better = if polishing {
                    boundary_error(&y).0 < error
                } else {
                    jy < j
                };
                if better {
                    break Some((y, dy, jy));
                }
            }
            rejected += 1;
            step *= 0.5;
            if step < opts.min_step {
                break None;
            }
        };
        let Some((y, dy, _)) = accepted else {
            if !polishing {
                // Near the optimum the P1 quadrature of J is noisier than its
                // decrease along u, and its line search fails while d_T on the
                // boundary is still well above the discretisation's reach:
                // go on with the same directions, accepting steps that lower
                // the boundary error (what the seed reports), until those fail.
                polishing = true;
                polish_from = history.len();
                step = opts.step;
                continue;
            }
            stop_reason = format!(
                "the step fell below {:e} of the diagonal (J decreased until iteration {polish_from}, the boundary error after)",
                opts.min_step
            );
            break;
        };
        let taken = step;
        x = y;
        // Inner nodes re-spaced where tets have degraded: the boundary, so
        // Ω_k and J, stay; the map Ω0 → Ω_k is re-parametrised inside (the
        // seed composes raw steps; without this, squeezed regions flatten
        // until no step is valid).
        let worst = template
            .tets
            .par_iter()
            .map(|t| quality::tet_scaled_jacobian(&t.map(|v| x[v])))
            .reduce(|| f64::INFINITY, f64::min);
        let dy = if worst < opts.smooth_below {
            let mut m = TetMesh::new(x, template.tets.clone());
            crate::mesh::smooth::improve_quality(&mut m, &inner, opts.smooth_below, 5);
            x = m.vertices;
            d_at(&x)
        } else {
            dy
        };
        d = dy;
        j = measures(&x, &template.tets, &all_faces, &d).0;
        since_factor += 1;
        step = (step * 1.5).min(opts.max_step);
        let (e, max_abs, _) = boundary_error(&x);
        error = e;
        let rec = MatchIteration {
            iteration: history.len() + 1,
            j,
            error,
            max_abs,
            step: taken,
            rejected,
            refactorised: refactor,
            seconds: ti.elapsed().as_secs_f64(),
        };
        progress(&rec);
        history.push(rec);
    }
    let mut mesh = template.clone();
    mesh.vertices = x;
    let q = quality::tet_quality(&mesh);
    let (final_error, final_max_abs, d) = boundary_error(&mesh.vertices);
    let displacement: Vec<Vector3<f64>> = mesh
        .vertices
        .iter()
        .zip(&template.vertices)
        .map(|(a, b)| a - b)
        .collect();
    Ok(Matched {
        report: MatchReport {
            iterations: history.len(),
            stop_reason,
            initial_error: e0,
            final_error,
            final_max_abs,
            min_scaled_jacobian: q.min_scaled_jacobian,
            inverted: q.inverted,
            factorisations,
            seconds: t0.elapsed().as_secs_f64(),
            history,
        },
        mesh,
        displacement,
        distance: d,
    })
}
