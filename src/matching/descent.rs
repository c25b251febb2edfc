//! The descent of seed 001 §3 as a state and its steps: the direction
//! (eq. 2.1 with the pressure p = −d_T, α-regularised), the line search on
//! J (eq. 3.1) with the move Ω_{k+1} = (I + τu)(Ω_k) (eq. 3.2), the
//! polishing phase on the boundary error, and the re-spacing of inner nodes.

use super::{measures, MatchIteration, MatchOptions, MatchReport, Matched, OnDemand};
use crate::error::{Error, Result};
use crate::fem::{loads, Dirichlet, Elasticity, Material};
use crate::geometry::Grid;
use crate::mesh::{quality, smooth, topology, TetMesh};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::time::Instant;

/// What one iteration did.
pub(super) enum Step {
    /// A step was accepted: its figures.
    Taken(MatchIteration),
    /// The line search on J failed: the polishing phase starts (same
    /// directions, steps accepted when they lower the boundary error).
    Polish,
    /// The descent is over, for this reason.
    Stop(String),
}

/// Why a descent stopped when a node left the grid's exact band.
const LEFT_BAND: &str = "a node left the exact band of the d_T grid";

/// The grid of d_T the descent reads.
pub(super) enum Target<'a> {
    /// As given: reads off its exact nodes end the descent
    /// ([`Descent::off_band`]).
    Fixed(&'a Grid),
    /// A banded grid and the field it samples: every cell a read needs
    /// exact is made exact first ([`Target::make_exact`]).
    OnDemand {
        grid: &'a mut Grid,
        field: &'a (dyn Fn(&Point3<f64>) -> f64 + Sync),
        /// Nodes evaluated and seconds spent on them.
        evaluated: usize,
        seconds: f64,
    },
}

impl Target<'_> {
    pub(super) fn grid(&self) -> &Grid {
        match self {
            Target::Fixed(g) => g,
            Target::OnDemand { grid, .. } => grid,
        }
    }

    /// Make exact the cells read at `x` where the value matters
    /// ([`reads_matter`]): then no read is off the exact nodes. Off-band
    /// reads inside the target lie beyond the band, below −c, on a cell
    /// whose corners the dense grid has below −c too: both read −c.
    fn make_exact(&mut self, x: &[Point3<f64>], inner: &[bool], c: f64) {
        let Target::OnDemand {
            grid,
            field,
            evaluated,
            seconds,
        } = self
        else {
            return;
        };
        let need: Vec<Point3<f64>> = x
            .par_iter()
            .enumerate()
            .filter(|&(i, p)| reads_matter(grid, p, inner[i], c))
            .map(|(_, p)| *p)
            .collect();
        if !need.is_empty() {
            let t = Instant::now();
            *evaluated += grid.make_exact(*field, &need);
            *seconds += t.elapsed().as_secs_f64();
        }
    }
}

/// Whether a node at `p` reads d_T off the grid's exact nodes where the
/// value matters: a boundary node anywhere, an inner one where the
/// truncated value is above −c (deeper, exact and interpolated values
/// alike are below −c: a banded grid's far values lie beyond its band,
/// which is wider than c).
fn reads_matter(grid: &Grid, p: &Point3<f64>, inner: bool, c: f64) -> bool {
    !grid.exact_at(p) && (!inner || grid.interpolate(p).0 > -c)
}

/// The template, the target, what is set up once, and the current Ω_k.
pub(super) struct Descent<'a> {
    template: &'a TetMesh,
    target: Target<'a>,
    opts: &'a MatchOptions,
    /// Boundary faces, outward, and those that carry the load (the excluded
    /// patches left out).
    all_faces: Vec<[usize; 3]>,
    loaded: Vec<[usize; 3]>,
    /// Nodes on no boundary face (moved by the re-spacing).
    inner: Vec<bool>,
    lame: Vec<(f64, f64)>,
    alpha: f64,
    diag: f64,
    /// d_T is truncated below at −c (see [`Descent::new`]).
    c: f64,
    fem: Elasticity,
    free: Dirichlet,
    /// Ω_k's nodes, the truncated d_T there, J(Ω_k), the boundary error.
    x: Vec<Point3<f64>>,
    d: Vec<f64>,
    j: f64,
    error: f64,
    initial_error: f64,
    polishing: bool,
    polish_from: usize,
    step: f64,
    factorisations: usize,
    since_factor: usize,
    /// A node read d_T off the grid's exact nodes where it matters ([`Descent::off_band`]).
    left_band: bool,
}

impl<'a> Descent<'a> {
    /// Check the template, find its loaded faces, set up the α-regularised
    /// elasticity (α = E/(smoothing·diag)²: well posed without Dirichlet
    /// conditions) and evaluate J and the boundary error on Ω0.
    pub(super) fn new(
        template: &'a TetMesh,
        target: Target<'a>,
        opts: &'a MatchOptions,
    ) -> Result<Self> {
        let spacing = target.grid().spacing;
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
        let present = template.patches_present();
        if let Some(k) = opts.exclude_patches.iter().find(|k| !present.contains(k)) {
            return Err(Error::input(format!(
                "patch {k} is to be left out of the load, but the template has no faces labelled {k} (patches present: {present:?})"
            )));
        }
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
        let fem = Elasticity::new(n, &template.tets)?;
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
        let mut s = Descent {
            template,
            target,
            opts,
            inner: smooth::interior_nodes(template),
            lame,
            alpha: young / (opts.smoothing * diag).powi(2),
            diag,
            c: (opts.truncation * spacing).max(1.5 * edge),
            fem,
            free: Dirichlet::new(n),
            x: template.vertices.clone(),
            d: Vec::new(),
            j: 0.0,
            error: 0.0,
            initial_error: 0.0,
            polishing: false,
            polish_from: 0,
            step: opts.step,
            factorisations: 0,
            since_factor: usize::MAX,
            left_band: false,
            all_faces,
            loaded,
        };
        s.target.make_exact(&s.x, &s.inner, s.c);
        s.d = s.truncated(&s.x);
        s.j = measures(&s.x, &template.tets, &s.all_faces, &s.d).0;
        s.initial_error = s.boundary_error(&s.x).0;
        s.error = s.initial_error;
        s.left_band = s.off_band(&s.x);
        Ok(s)
    }

    /// Whether a node at `x` reads d_T off the grid's exact nodes where the
    /// value matters ([`reads_matter`]). Never on demand: every such read
    /// was made exact first ([`Target::make_exact`]).
    fn off_band(&self, x: &[Point3<f64>]) -> bool {
        let grid = match &self.target {
            Target::OnDemand { .. } => return false,
            Target::Fixed(grid) => grid,
        };
        if grid.exact.is_none() {
            return false;
        }
        x.par_iter()
            .enumerate()
            .any(|(i, p)| reads_matter(grid, p, self.inner[i], self.c))
    }

    /// max(d_T, −c) at the nodes.
    fn truncated(&self, x: &[Point3<f64>]) -> Vec<f64> {
        let grid = self.target.grid();
        x.par_iter()
            .map(|p| grid.interpolate(p).0.max(-self.c))
            .collect()
    }

    /// The boundary error and max |d_T| over the loaded faces, with the
    /// untruncated d_T (what is reported), and d_T at every node.
    fn boundary_error(&self, x: &[Point3<f64>]) -> (f64, f64, Vec<f64>) {
        let grid = self.target.grid();
        let raw: Vec<f64> = x.par_iter().map(|p| grid.interpolate(p).0).collect();
        let (_, e, m) = measures(x, &[], &self.loaded, &raw);
        (e, m, raw)
    }

    /// One iteration: a direction, a line search, and the accepted step's
    /// figures (iteration number `done + 1`).
    pub(super) fn iterate(&mut self, done: usize) -> Result<Step> {
        let ti = Instant::now();
        if self.left_band {
            return Ok(Step::Stop(LEFT_BAND.into()));
        }
        let (u, refactorised) = self.direction()?;
        let umax = self
            .all_faces
            .iter()
            .flatten()
            .map(|&v| u[v].norm())
            .fold(0.0, f64::max);
        if umax <= 0.0 || !umax.is_finite() {
            return Ok(Step::Stop("the descent direction vanished".into()));
        }
        let (accepted, rejected) = self.line_search(&u, umax);
        if self.left_band {
            return Ok(Step::Stop(LEFT_BAND.into()));
        }
        let Some((y, dy)) = accepted else {
            if !self.polishing {
                // Near the optimum the P1 quadrature of J is noisier than its
                // decrease along u, and its line search fails while d_T on the
                // boundary is still well above the discretisation's reach:
                // go on with the same directions, accepting steps that lower
                // the boundary error (what the seed reports), until those fail.
                self.polishing = true;
                self.polish_from = done;
                self.step = self.opts.step;
                return Ok(Step::Polish);
            }
            return Ok(Step::Stop(format!(
                "the step fell below {:e} of the diagonal (J decreased until iteration {}, the boundary error after)",
                self.opts.min_step, self.polish_from
            )));
        };
        let taken = self.step;
        self.move_to(y, dy);
        self.since_factor += 1;
        self.step = (self.step * 1.5).min(self.opts.max_step);
        let (e, max_abs, _) = self.boundary_error(&self.x);
        self.error = e;
        Ok(Step::Taken(MatchIteration {
            iteration: done + 1,
            j: self.j,
            error: self.error,
            max_abs,
            step: taken,
            rejected,
            refactorised,
            seconds: ti.elapsed().as_secs_f64(),
        }))
    }

    /// The descent direction: (K + αM)u = f with the pressure p = −d_T on
    /// the loaded faces of Ω_k (eq. 2.1), K factorised on Ω0 (fixed metric)
    /// or refactorised on Ω_k every `refactor_every` steps (updated).
    fn direction(&mut self) -> Result<(Vec<Vector3<f64>>, bool)> {
        let n = self.x.len();
        let refactor = self.since_factor == usize::MAX
            || (self.opts.refactor_every > 0 && self.since_factor >= self.opts.refactor_every);
        let mut rhs = vec![0.0; 3 * n];
        let p: Vec<f64> = self.d.iter().map(|v| -v).collect();
        loads::add_pressure(&self.x, &self.loaded, &p, &mut rhs);
        if !refactor {
            self.fem.back_substitute(&mut rhs);
            return Ok((crate::fem::to_vectors(&rhs), false));
        }
        let geometry = if self.opts.refactor_every > 0 {
            &self.x
        } else {
            &self.template.vertices
        };
        let u = self
            .fem
            .solve(geometry, &self.lame, self.alpha, rhs, &self.free)?;
        self.factorisations += 1;
        self.since_factor = 0;
        Ok((u, true))
    }

    /// Halve the step from the current one until Ω_k + τu inverts no tet
    /// and J decreases (the seed's test; in the polishing phase: the boundary
    /// error does), or the step falls below `min_step`. The accepted
    /// positions and truncated d_T there, and the number of rejected tries.
    #[allow(clippy::type_complexity)]
    fn line_search(
        &mut self,
        u: &[Vector3<f64>],
        umax: f64,
    ) -> (Option<(Vec<Point3<f64>>, Vec<f64>)>, usize) {
        let tets = &self.template.tets;
        let mut rejected = 0;
        loop {
            let s = self.step * self.diag / umax;
            let y: Vec<Point3<f64>> = self.x.par_iter().zip(u).map(|(p, v)| p + v * s).collect();
            let valid = tets
                .par_iter()
                .all(|t| quality::tet_scaled_jacobian(&t.map(|v| y[v])) > 1e-3);
            if valid {
                self.target.make_exact(&y, &self.inner, self.c);
                if self.off_band(&y) {
                    self.left_band = true;
                    return (None, rejected);
                }
                let dy = self.truncated(&y);
                let better = if self.polishing {
                    self.boundary_error(&y).0 < self.error
                } else {
                    measures(&y, tets, &self.all_faces, &dy).0 < self.j
                };
                if better {
                    return (Some((y, dy)), rejected);
                }
            }
            rejected += 1;
            self.step *= 0.5;
            if self.step < self.opts.min_step {
                return (None, rejected);
            }
        }
    }

    /// Take the accepted positions. Inner nodes are re-spaced where tets
    /// have degraded: the boundary, so Ω_k and J, stay; the map Ω0 → Ω_k is
    /// re-parametrised inside (the seed composes raw steps; without this,
    /// squeezed regions flatten until no step is valid).
    fn move_to(&mut self, y: Vec<Point3<f64>>, dy: Vec<f64>) {
        let tets = &self.template.tets;
        let worst = tets
            .par_iter()
            .map(|t| quality::tet_scaled_jacobian(&t.map(|v| y[v])))
            .reduce(|| f64::INFINITY, f64::min);
        if worst < self.opts.smooth_below {
            let mut m = TetMesh::new(y, tets.clone());
            smooth::improve_quality(&mut m, &self.inner, self.opts.smooth_below, 5);
            self.x = m.vertices;
            self.target.make_exact(&self.x, &self.inner, self.c);
            self.left_band |= self.off_band(&self.x);
            self.d = self.truncated(&self.x);
        } else {
            self.x = y;
            self.d = dy;
        }
        self.j = measures(&self.x, tets, &self.all_faces, &self.d).0;
    }

    /// The matched mesh, the map Ω0 → Ω_k, d_T at its nodes and the report.
    pub(super) fn finish(
        self,
        history: Vec<MatchIteration>,
        stop_reason: String,
        t0: Instant,
    ) -> Matched {
        let (final_error, final_max_abs, distance) = self.boundary_error(&self.x);
        let mut mesh = self.template.clone();
        mesh.vertices = self.x;
        let q = quality::tet_quality(&mesh);
        let displacement: Vec<Vector3<f64>> = mesh
            .vertices
            .iter()
            .zip(&self.template.vertices)
            .map(|(a, b)| a - b)
            .collect();
        Matched {
            report: MatchReport {
                iterations: history.len(),
                stop_reason,
                initial_error: self.initial_error,
                final_error,
                final_max_abs,
                min_scaled_jacobian: q.min_scaled_jacobian,
                inverted: q.inverted,
                factorisations: self.factorisations,
                left_band: self.left_band,
                on_demand: match self.target {
                    Target::Fixed(_) => None,
                    Target::OnDemand {
                        evaluated, seconds, ..
                    } => Some(OnDemand {
                        nodes: evaluated,
                        seconds,
                    }),
                },
                seconds: t0.elapsed().as_secs_f64(),
                history,
            },
            mesh,
            displacement,
            distance,
        }
    }
}
