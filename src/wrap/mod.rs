//! Sphere wrapping of a defective skull scan (seed 001 §2).
//!
//! Ω0 is the shell between two concentric spheres Γ0 (radius r) and Γ̄0
//! (radius R > r) that encloses the input triangulation T_S. Γ̄0 is clamped;
//! Γ0 is deflated by a pressure p (eq. 2.1: ∫σ(u):ε(v) = ∫ p v·n over Γ0,
//! n the outward normal of Ω, which points to the centre on Γ0, so p > 0
//! shrinks it). Each iteration solves eq. (2.1) on the current shell Ω_k,
//! advects every node by the solution (scaled so that no free node of Γ_k
//! moves more than one step), and checks the segment swept by each free node
//! of Γ_k against T_S: on a hit the node stops at the closest intersection
//! and is clamped (u = 0) from then on. The iteration stops when every node
//! of Γ_k is clamped, or when `patience` iterations pass without a new
//! contact (which copes with holes in T_S), or after `max_iterations`.
//!
//! What the seed leaves open, and how it is done here:
//! - The shell is [`generate::graded_shell`]: fine on Γ, coarser outwards
//!   (near-isotropic tets, about twice Γ's node count in all).
//! - The stiffness is reassembled and refactorised on Ω_k at every
//!   iteration (updated metric); the sparsity pattern and the symbolic
//!   factorisation are computed once (the growing clamped set is eliminated
//!   symmetrically, keeping the pattern).
//! - Free nodes of Γ also slide in its tangent planes towards their
//!   neighbours' centroid, so that triangles next to clamped nodes do not
//!   shear; the shell behind Γ is put back on its columns (first layer along
//!   Γ's smoothed normals) when that keeps it valid, else left where the
//!   solution took it, else untangled by local optimisation.
//! - A step that would invert (or flatten) a tet is halved, down to 1/8;
//!   at the smallest step the nodes of the tets that still fold go back and
//!   their Γ nodes stop for good ("stopped": frozen off T_S).
//! - Holes: a free node that moves away from T_S, or meets it from behind
//!   (from inside the bone), has gone in through a hole or an open bottom:
//!   it stops where it was, and Γ spans the hole.
//! - A "new contact" for the patience rule is one of at least 0.1 % of Γ's
//!   nodes (with 10^4 nodes, single contacts trickle in long after the wrap
//!   has converged).
//!
//! The result Γ_k is a closed, 2-manifold, consistently oriented surface by
//! construction (the connectivity of the icosphere it started as).
//!
//! The code follows these steps: `WrapState::new` builds Ω0, and each
//! iteration is `solve_deflation` (eq. 2.1 on Ω_k), `advance` (per trial
//! step: `trial_move`, `contacts`, `hole_rules`, `make_valid`; halvings,
//! then `fold_back`), `commit` (Ω_{k+1}), `record` and `stopping_rule`.
//! Coarse to fine (`start_level`, experimental): each level's iterations
//! are `iterate`; `refine` subdivides Γ and carries the shell to the next
//! level (`carry`), made valid by `settle`.

use crate::error::{Error, Result};
use crate::fem::{loads, Dirichlet, Elasticity, Material};
use crate::geometry::{surface_distances, TriangleIndex};
use crate::mesh::{generate, quality, TetMesh, TriMesh};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::time::Instant;

/// Options of [`wrap`].
#[derive(Clone, Debug)]
pub struct WrapOptions {
    pub max_iterations: usize,
    /// Stop after this many iterations without a new contact (seed: N = 5).
    pub patience: usize,
    /// Icosphere level of the wrapped surface (level 5: 10,242 nodes).
    pub resolution: usize,
    /// Coarse to fine: the wrap starts on an icosphere of this level, and
    /// each time it stops (after two idle iterations at a coarser level) Γ
    /// is subdivided and the wrap goes on one level finer, up to
    /// `resolution`. None (or `resolution`): one level; 2 ≤ level ≤
    /// `resolution` (below 2 the first sphere's faces can cut through the
    /// input). Each level runs up to `max_iterations`.
    /// Experimental, not the default: on the phantom's scans from level 3
    /// it is 5× faster at level 5 but parts of the wrap end up to 17 mm
    /// off the skull (one level: ≤ 2.3 mm); on the real scan it is no
    /// faster and clamps 93.7 % (README, "Coarse to fine").
    pub start_level: Option<usize>,
    /// Times the shell's resolution halves outwards (at most `resolution`).
    pub coarsenings: usize,
    /// Largest move of a free node per iteration, as a fraction of the
    /// input's bounding-box diagonal.
    pub step: f64,
    /// Poisson ratio of the (very soft, compressible) shell material.
    pub poisson: f64,
    /// When eq. (2.1)'s stiffness is refactorised (a lagged metric).
    pub refactor: Refactor,
}

/// The stiffness of Ω_j is factorised and its factor solves the following
/// iterations' eq. (2.1) (pressure on Γ_k, the nodes fixed since then set
/// to zero: [`Elasticity::solve_lagged`]) until `every` iterations have
/// passed or the clamped and stopped nodes of Γ have grown by more than
/// `contacts` of Γ's nodes since Ω_j: contacts are what change the solution
/// most (free nodes beside a new contact move as if it were free). The
/// default, `every` = 1, is the seed's method (a factorisation per
/// iteration). Measured at level 5 (README, "Cost"): every 20 / 2 % took the
/// real scan's wrap from 178 to 90 s with the same figures, and the
/// phantom's from 145 to 60 s (S00) but with parts up to 4.1 mm off the
/// clean skull outside the pockets where one factorisation per iteration
/// stays within 0.6–2.3 mm; refactorising on any new contact kept the
/// figures and saved nothing.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Refactor {
    pub every: usize,
    pub contacts: f64,
}

impl Default for Refactor {
    fn default() -> Self {
        Refactor {
            every: 1,
            contacts: 0.02,
        }
    }
}

impl Default for WrapOptions {
    fn default() -> Self {
        WrapOptions {
            max_iterations: 200,
            patience: 5,
            resolution: 5,
            start_level: None,
            coarsenings: 3,
            step: 0.015,
            poisson: 0.1,
            refactor: Refactor::default(),
        }
    }
}

impl WrapOptions {
    /// The level the wrap starts at.
    pub fn first_level(&self) -> usize {
        self.start_level
            .map_or(self.resolution, |l| l.min(self.resolution))
    }

    /// Values within their meaning: a step (a fraction of the input's
    /// diagonal per iteration) in (0, 0.1] — the shell starts 5 % beyond
    /// the input, so a larger step jumps through it —, at least one
    /// iteration and one of patience, a resolution ≤ 7. (`--step 5` and
    /// `--iterations 0` wrote the starting sphere, 0 % clamped, exit 0.)
    pub fn check(&self) -> Result<()> {
        if !(self.step > 0.0 && self.step <= 0.1) {
            return Err(Error::input(format!(
                "step {} is outside (0, 0.1]: it is the largest move of a node per iteration as a fraction of the input's diagonal (default 0.015)",
                self.step
            )));
        }
        if self.max_iterations == 0 || self.patience == 0 {
            return Err(Error::input(
                "iterations and patience must be at least 1 (with 0 the starting sphere is returned unwrapped)",
            ));
        }
        if self.resolution == 0 {
            return Err(Error::input(
                "resolution 0 (an icosahedron) is too coarse for the shell: use 1 or more (default 5)",
            ));
        }
        if let Some(l) = self.start_level {
            if l < 2 || l > self.resolution {
                return Err(Error::input(format!(
                    "start level {l} is outside [2, resolution {}]: below level 2 the first sphere's \
                     faces can cut through the input",
                    self.resolution
                )));
            }
        }
        if self.refactor.every == 0 || !(self.refactor.contacts >= 0.0) {
            return Err(Error::input(format!(
                "refactor every {} (contacts {}): refactorise at least every iteration (1: the seed's method), \
                 on a contact fraction ≥ 0",
                self.refactor.every, self.refactor.contacts
            )));
        }
        if self.resolution > 7 {
            return Err(Error::input(format!(
                "resolution {} is above 7 (level 7 already has 163,842 vertices on Γ)",
                self.resolution
            )));
        }
        Ok(())
    }
}

/// One iteration's figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Iteration {
    /// Counted over all levels.
    pub iteration: usize,
    /// The icosphere level of Γ_k.
    pub level: usize,
    pub clamped_fraction: f64,
    pub new_contacts: usize,
    /// Symmetric Hausdorff distance between Γ_k and T_S, over vertices (input units).
    pub hausdorff: f64,
    pub min_scaled_jacobian: f64,
    /// The step actually taken (fraction of the diagonal), after halvings.
    pub step: f64,
    /// Fraction of Γ's vertices stopped off T_S (over a hole, or where
    /// going on would fold the shell).
    pub stopped_fraction: f64,
    pub seconds: f64,
}

/// The result of [`wrap`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct WrapReport {
    pub iterations: usize,
    pub stop_reason: String,
    pub gamma_vertices: usize,
    pub shell_tets: usize,
    pub clamped_fraction: f64,
    /// Fraction of Γ's vertices stopped off T_S (see [`Iteration`]).
    pub stopped_fraction: f64,
    pub bbox_diagonal: f64,
    /// Surface distances, area-sampled (input units): Γ → T_S and T_S → Γ.
    pub hausdorff_wrapped_to_input: f64,
    pub hausdorff_input_to_wrapped: f64,
    pub mean_wrapped_to_input: f64,
    pub mean_input_to_wrapped: f64,
    pub min_scaled_jacobian: f64,
    pub seconds: f64,
    /// Where the seconds went, summed over the iterations.
    pub phases: Phases,
    /// Each level of the coarse-to-fine wrap, coarsest first.
    pub levels: Vec<LevelReport>,
    pub history: Vec<Iteration>,
}

/// "levels 3 → 4 → 5: 26 + 8 + 10 iterations (12.3 s, 4.1 s, 33.2 s)".
pub fn levels_text(levels: &[LevelReport]) -> String {
    let join = |f: &dyn Fn(&LevelReport) -> String, sep: &str| {
        levels.iter().map(f).collect::<Vec<_>>().join(sep)
    };
    format!(
        "levels {}: {} iterations ({})",
        join(&|l| l.level.to_string(), " → "),
        join(&|l| l.iterations.to_string(), " + "),
        join(&|l| format!("{:.1} s", l.seconds), ", ")
    )
}

/// One level of a coarse-to-fine wrap: where it stopped, and why.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LevelReport {
    pub level: usize,
    pub gamma_vertices: usize,
    pub shell_tets: usize,
    pub iterations: usize,
    pub stop_reason: String,
    pub clamped_fraction: f64,
    pub stopped_fraction: f64,
    /// Its iterations (the refinement that started it is in
    /// [`Phases::setup_s`]).
    pub seconds: f64,
}

/// Seconds per phase (see the module's steps): each level's set-up, the
/// iterations' phases summed over every level, and the final distances; and the
/// trial moves `advance` made (one per halving of the step, and one more
/// when the step is doubled back up).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Phases {
    /// The input's index, each level's shell and its symbolic analysis
    /// (and the subdivision of the coarser Γ).
    pub setup_s: f64,
    /// Assembly, factorisation and back-substitution of eq. (2.1).
    pub solve_s: f64,
    /// Of which assembly and numeric factorisation.
    pub assembly_s: f64,
    pub factor_s: f64,
    /// Numeric factorisations (one per iteration unless `WrapOptions::refactor` lags them).
    pub factorisations: usize,
    /// Trial moves, contacts, hole rules and validity (`advance`).
    pub advance_s: f64,
    pub trials: usize,
    /// Ω_{k+1} and the closest approaches (`commit`).
    pub commit_s: f64,
    /// Γ_k, its Hausdorff distance and the shell's quality (`record`).
    pub record_s: f64,
    /// The final surface distances (`finish`).
    pub finish_s: f64,
}

/// The wrapped surface, the final shell, and the report.
pub struct Wrapped {
    pub surface: TriMesh,
    pub shell: TetMesh,
    pub clamped: Vec<bool>,
    /// Γ's vertices stopped off T_S (over a hole, or where going on would
    /// fold the shell).
    pub stopped: Vec<bool>,
    pub report: WrapReport,
}

impl Wrapped {
    /// The wrapped surface with a point label `clamped`: 1 on T_S, −1
    /// stopped off it (over a hole, or where going on would fold the shell),
    /// 0 free (still moving when the iteration stopped).
    pub fn labelled_surface(&self) -> TriMesh {
        let mut s = self.surface.clone();
        s.data.set_point(crate::mesh::DataArray::labels(
            "clamped",
            self.clamped
                .iter()
                .zip(&self.stopped)
                .map(|(&c, &st)| {
                    if c {
                        1
                    } else if st {
                        -1
                    } else {
                        0
                    }
                })
                .collect(),
        ));
        s
    }
}

/// Check that a triangle soup can be wrapped: triangles with finite
/// coordinates spanning a volume (not all on a line or in a plane).
pub fn check_input(ts: &TriMesh) -> Result<()> {
    if ts.triangles.is_empty() {
        return Err(Error::input(
            "the input has no triangles (a point cloud or an empty surface): nothing to wrap",
        ));
    }
    ts.validate("input")?;
    let (lo, hi) = ts
        .bounds()
        .ok_or_else(|| Error::input("the input has no vertices"))?;
    let d = hi - lo;
    let diag = d.norm();
    if diag <= 0.0 || !diag.is_finite() {
        return Err(Error::input(
            "all the input's vertices coincide: nothing to wrap",
        ));
    }
    // Flat inputs (a line, a plane, a single triangle) enclose nothing.
    let c = nalgebra::center(&lo, &hi);
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in &ts.vertices {
        let q = (p - c) / diag;
        cov += q * q.transpose();
    }
    cov /= ts.vertices.len() as f64;
    let ev = cov.symmetric_eigenvalues();
    let (min, max) = (ev.min(), ev.max());
    if max <= 0.0 || min < 1e-8 * max {
        return Err(Error::input(
            "the input is flat (all its vertices lie on a line or in a plane): it encloses no volume to wrap",
        ));
    }
    Ok(())
}

/// Wrap `ts` (any triangle soup: holes, several components, duplicated
/// vertices are fine). `progress` is called after each iteration with its
/// figures and Γ_k. Coarse to fine: the wrap runs at `start_level` until a
/// stopping rule holds, then Γ is subdivided and the wrap goes on one level
/// finer, up to `resolution`; most iterations are then cheap, and the fine
/// levels start next to T_S.
pub fn wrap(
    ts: &TriMesh,
    opts: &WrapOptions,
    progress: &dyn Fn(&Iteration, &TriMesh),
) -> Result<Wrapped> {
    let t0 = Instant::now();
    check_input(ts)?;
    opts.check()?;
    let target = Target::new(ts, opts)?;
    let mut w = WrapState::new(&target, opts, target.graded(opts.first_level()), None)?;
    w.phases.setup_s += t0.elapsed().as_secs_f64();
    let mut levels = Vec::new();
    loop {
        let tl = Instant::now();
        let stop_reason = w.iterate(progress)?;
        levels.push(w.level_report(stop_reason, tl));
        if w.level >= opts.resolution {
            break;
        }
        let t = Instant::now();
        w = w.refine()?;
        w.phases.setup_s += t.elapsed().as_secs_f64();
    }
    w.finish(levels, t0)
}

/// What every level wraps: T_S, for contacts and distances, its outward
/// normals, the sphere Γ0 that encloses it (5 % beyond its farthest vertex
/// from the box centre), and the outer sphere Γ̄0 with the level of its
/// triangles: the same for every level, so that each level's shell lies
/// in the coarser one's.
struct Target<'a> {
    ts: &'a TriMesh,
    index: TriangleIndex,
    facing: Vec<Vector3<f64>>,
    diag: f64,
    centre: Point3<f64>,
    r: f64,
    big_r: f64,
    outer_level: usize,
}

impl<'a> Target<'a> {
    /// The graded shell of `level` between Γ0 and Γ̄0.
    fn graded(&self, level: usize) -> generate::GradedShell {
        let coarsenings = level - self.outer_level;
        generate::graded_shell(self.centre, self.r, self.big_r, level, coarsenings)
    }

    fn new(ts: &'a TriMesh, opts: &WrapOptions) -> Result<Self> {
        let (lo, hi) = ts.bounds().expect("checked");
        let centre = nalgebra::center(&lo, &hi);
        let r = 1.05
            * ts.vertices
                .iter()
                .map(|p| (p - centre).norm())
                .fold(0.0, f64::max);
        let first = opts.first_level();
        let coarsenings = opts.coarsenings.min(first);
        Ok(Target {
            ts,
            big_r: r * (1.0 + generate::graded_shell_thickness(first, coarsenings)),
            outer_level: first - coarsenings,
            index: TriangleIndex::new(ts)?,
            facing: outward_normals(ts),
            diag: (hi - lo).norm(),
            centre,
            r,
        })
    }
}

/// Where a finer level starts: its shell's nodes (Γ subdivided first), and
/// which nodes of Γ are clamped or stopped.
struct Start {
    x: Vec<Point3<f64>>,
    /// Γ's nodes from here on are new (the middles of the coarser edges) …
    new_from: usize,
    /// … and these of them were put on T_S from inside it, from their middle.
    lifted: Vec<(usize, Point3<f64>)>,
    clamped: Vec<bool>,
    stopped: Vec<bool>,
}

/// The wrap between two iterations: Ω_k (the shell; its first nodes are
/// Γ_k, in the icosphere's numbering), what is fixed on Γ_k, and the
/// elastic problem on Ω_k.
struct WrapState<'a> {
    target: &'a Target<'a>,
    ts: &'a TriMesh,
    opts: &'a WrapOptions,
    /// T_S, for contacts and distances, and its outward normals.
    index: &'a TriangleIndex,
    facing: &'a [Vector3<f64>],
    diag: f64,
    /// The icosphere level of Γ.
    level: usize,
    /// The shell's nodes in Ω0 (before any move).
    reference: Vec<Point3<f64>>,
    /// Γ's connectivity (outward triangles) and vertex neighbours.
    sphere: TriMesh,
    nbrs: Vec<Vec<usize>>,
    /// Γ's faces as boundary faces of Ω (normals towards the centre).
    gamma_faces: Vec<[usize; 3]>,
    layout: Layout,
    shell: TetMesh,
    fem: Elasticity,
    lame: Vec<(f64, f64)>,
    pressure: Vec<f64>,
    /// The outer sphere Γ̄0, and every clamped or stopped node of Γ.
    dirichlet: Dirichlet,
    clamped: Vec<bool>,
    stopped: Vec<bool>,
    /// Each free node's closest approach to T_S so far.
    distance: Vec<f64>,
    /// The step taken by the last iteration (fraction of the diagonal).
    last_step: f64,
    /// Iterations since the last new contact (from the first contact on).
    stale: usize,
    min_sj: f64,
    history: Vec<Iteration>,
    phases: Phases,
    /// Iterations since the last factorisation, and the clamped and stopped
    /// nodes of Γ then (None: nothing factorised yet at this level).
    factored: Option<(usize, usize)>,
}

/// The free nodes of Γ whose segment hits T_S in a trial move: from the
/// front (put on the hit) and from behind.
struct Contacts {
    front: Vec<usize>,
    behind: Vec<usize>,
}

/// A valid move of the shell, Ω_k → Ω_{k+1}: the new positions, the nodes
/// of Γ that clamp on T_S and those that stop off it, and the step taken.
struct Step {
    x: Vec<Point3<f64>>,
    clamp: Vec<usize>,
    stop: Vec<usize>,
    step: f64,
    /// Trial moves it took.
    trials: usize,
}

/// A tet folds when it is inverted or so flat that the assembly would
/// reject it.
fn folds(x: &[Point3<f64>], t: &[usize; 4]) -> bool {
    quality::tet_scaled_jacobian(&t.map(|v| x[v])) <= 1e-3
}

fn count(flags: &[bool]) -> usize {
    flags.iter().filter(|&&c| c).count()
}

impl<'a> WrapState<'a> {
    /// Ω at `level`: the graded shell between Γ and the clamped outer
    /// sphere Γ̄0 (seed 001 §2). Without a start, Γ is the sphere Γ0 and
    /// every node is free; from a start (a subdivided coarser Γ), the shell
    /// behind Γ is put on its columns and made valid.
    fn new(
        target: &'a Target<'a>,
        opts: &'a WrapOptions,
        graded: generate::GradedShell,
        start: Option<Start>,
    ) -> Result<Self> {
        let (big_r, level) = (target.big_r, graded.levels[0]);
        let shell = graded.mesh.clone();
        let sphere = generate::icosphere(level);
        let (n_gamma, n) = (sphere.vertices.len(), shell.vertices.len());
        let layout = Layout::new(&graded, &sphere, target.centre, big_r);
        let lame = Material::new(1.0, opts.poisson)?.lame();
        let mut w = WrapState {
            target,
            ts: target.ts,
            opts,
            index: &target.index,
            facing: &target.facing,
            diag: target.diag,
            level,
            reference: graded.mesh.vertices.clone(),
            nbrs: crate::mesh::topology::vertex_neighbours(n_gamma, &sphere.triangles),
            gamma_faces: sphere
                .triangles
                .iter()
                .map(|t| [t[0], t[2], t[1]])
                .collect(),
            sphere,
            fem: Elasticity::new(n, &shell.tets)?,
            lame: vec![lame; shell.tets.len()],
            pressure: vec![1.0; n],
            dirichlet: Dirichlet::new(n),
            clamped: vec![false; n_gamma],
            stopped: vec![false; n_gamma],
            distance: vec![0.0; n_gamma],
            last_step: opts.step,
            stale: 0,
            min_sj: 0.0,
            history: Vec::new(),
            phases: Phases::default(),
            factored: None,
            shell,
            layout,
        };
        if let Some(mut start) = start {
            w.shell.vertices = w.settle(&mut start)?;
            w.clamped = start.clamped;
            w.stopped = start.stopped;
        }
        for v in graded.offsets[w.layout.outer_shell]..n {
            w.dirichlet.set_node(v, Vector3::zeros());
        }
        for i in 0..n_gamma {
            if !w.is_free(i) {
                w.dirichlet.set_node(i, Vector3::zeros());
            }
        }
        let (index, x) = (w.index, &w.shell.vertices);
        let (clamped, stopped) = (&w.clamped, &w.stopped);
        w.distance = (0..n_gamma)
            .into_par_iter()
            .map(|i| match clamped[i] || stopped[i] {
                true => 0.0,
                false => index.closest_point(&x[i]).distance,
            })
            .collect();
        w.min_sj = quality::tet_quality(&w.shell).min_scaled_jacobian;
        Ok(w)
    }

    /// The next level. Its shell's nodes are carried by the coarser
    /// level's deformation (Ω0 → Ω_k, linear on each tet: every node of the
    /// finer Ω0 lies in the coarser one); Γ is subdivided (each new node at
    /// the middle of its edge of the coarser Γ), its clamped nodes kept
    /// clamped and its stopped ones stopped (a new node is stopped when both
    /// ends of its edge are: it spans the same hole). A chord between two
    /// contacts on convex bone passes inside it (by its sagitta), so a new
    /// node whose outward normal leaves T_S within half its edge is inside:
    /// it is put where the normal leaves T_S and clamped there.
    fn refine(mut self) -> Result<WrapState<'a>> {
        self.smooth_behind_gamma();
        let level = self.level + 1;
        let (_, tris) = generate::icosphere_levels(level);
        let old = &self.shell.vertices[..self.n_gamma()];
        let edges = subdivided_edges(&tris[level - 1], &tris[level], old.len());
        let mut gamma = old.to_vec();
        gamma.extend(
            edges
                .iter()
                .map(|&[a, b]| nalgebra::center(&old[a], &old[b])),
        );
        let normal = crate::mesh::vertex_normals(&gamma, &tris[level]);
        let (index, facing) = (self.index, self.facing);
        let inside: Vec<Option<Point3<f64>>> = edges
            .par_iter()
            .enumerate()
            .map(|(k, &[a, b])| {
                let p = gamma[old.len() + k];
                let n = normal[old.len() + k].try_normalize(0.0)?;
                let reach = 0.5 * (old[a] - old[b]).norm();
                let h = index.first_hit(&p, &(p + n * reach))?;
                (n.dot(&facing[h.triangle]) > 0.0).then_some(h.point)
            })
            .collect();
        let mut clamped = self.clamped.clone();
        let mut stopped = self.stopped.clone();
        let mut lifted = Vec::new();
        for (k, &[a, b]) in edges.iter().enumerate() {
            let stop = self.stopped[a] && self.stopped[b];
            let hit = inside[k].filter(|_| !stop);
            if let Some(p) = hit {
                lifted.push((old.len() + k, gamma[old.len() + k]));
                gamma[old.len() + k] = p;
            }
            clamped.push(hit.is_some());
            stopped.push(stop);
        }
        let fine = self.target.graded(level);
        let mut x = self.carry(&fine.mesh.vertices)?;
        x[..gamma.len()].copy_from_slice(&gamma);
        let start = Start {
            x,
            new_from: old.len(),
            lifted,
            clamped,
            stopped,
        };
        let mut next = WrapState::new(self.target, self.opts, fine, Some(start))?;
        next.history = self.history;
        next.phases = self.phases;
        Ok(next)
    }

    /// This shell with the nodes behind Γ moved to raise its worst tets'
    /// quality: the deformation it carries to the finer level is then
    /// smoother (they are not on Γ, so only the stiffness, not the
    /// configuration, depends on where they are).
    fn smooth_behind_gamma(&mut self) {
        let inner = self.layout.behind_gamma();
        crate::mesh::smooth::improve_quality(&mut self.shell, &inner, 0.3, 30);
    }

    /// Points of Ω0 where the shell's deformation Ω0 → Ω_k (linear on each
    /// tet) takes them.
    fn carry(&self, points: &[Point3<f64>]) -> Result<Vec<Point3<f64>>> {
        let reference = TetMesh::new(self.reference.clone(), self.shell.tets.clone());
        let locator = crate::mesh::locate::TetLocator::new(&reference);
        let x = &self.shell.vertices;
        points
            .par_iter()
            .map(|p| {
                let (t, l) = locator.locate(p).ok_or_else(|| {
                    Error::Numerical(format!(
                        "a node of the level-{} shell lies outside the level-{} one",
                        self.level + 1,
                        self.level
                    ))
                })?;
                let t = &self.shell.tets[t];
                Ok(Point3::from(
                    (0..4).map(|k| x[t[k]].coords * l[k]).sum::<Vector3<f64>>(),
                ))
            })
            .collect()
    }

    /// Iterations at this level until a stopping rule holds; the reason.
    fn iterate(&mut self, progress: &dyn Fn(&Iteration, &TriMesh)) -> Result<String> {
        let lap = |t: &mut Instant| {
            let s = t.elapsed().as_secs_f64();
            *t = Instant::now();
            s
        };
        for _ in 0..self.opts.max_iterations {
            let ti = Instant::now();
            let mut t = Instant::now();
            let u = self.solve_deflation()?;
            let umax = self.largest_free_move(&u);
            self.phases.solve_s += lap(&mut t);
            self.phases.assembly_s += self.fem.timings.assembly_s;
            self.phases.factor_s += self.fem.timings.factor_s;
            if umax <= 0.0 || !umax.is_finite() {
                return Ok("no free node moves".into());
            }
            let step = self.advance(&u, umax);
            self.phases.advance_s += lap(&mut t);
            self.phases.trials += step.trials;
            if step.x == self.shell.vertices {
                return Ok("the shell cannot move further without folding".into());
            }
            let new_contacts = self.commit(step);
            self.phases.commit_s += lap(&mut t);
            let (rec, gamma) = self.record(self.history.len() + 1, new_contacts, ti)?;
            self.phases.record_s += lap(&mut t);
            progress(&rec, &gamma);
            self.history.push(rec);
            if let Some(reason) = self.stopping_rule(new_contacts) {
                return Ok(reason);
            }
        }
        Ok("max iterations".into())
    }

    /// This level's figures, from `since` (its start).
    fn level_report(&self, stop_reason: String, since: Instant) -> LevelReport {
        let n_gamma = self.n_gamma() as f64;
        LevelReport {
            level: self.level,
            gamma_vertices: self.n_gamma(),
            shell_tets: self.shell.tets.len(),
            iterations: self
                .history
                .iter()
                .filter(|h| h.level == self.level)
                .count(),
            stop_reason,
            clamped_fraction: count(&self.clamped) as f64 / n_gamma,
            stopped_fraction: count(&self.stopped) as f64 / n_gamma,
            seconds: since.elapsed().as_secs_f64(),
        }
    }

    fn n_gamma(&self) -> usize {
        self.sphere.vertices.len()
    }

    fn is_free(&self, i: usize) -> bool {
        !self.clamped[i] && !self.stopped[i]
    }

    /// Eq. (2.1) on Ω_k: unit pressure on Γ_k, Γ̄0 and the clamped and
    /// stopped nodes fixed.
    fn solve_deflation(&mut self) -> Result<Vec<Vector3<f64>>> {
        let x = &self.shell.vertices;
        let mut rhs = vec![0.0; 3 * x.len()];
        loads::add_pressure(x, &self.gamma_faces, &self.pressure, &mut rhs);
        let fixed = count(&self.clamped) + count(&self.stopped);
        let r = &self.opts.refactor;
        let allowed = r.contacts * self.n_gamma() as f64;
        match &mut self.factored {
            Some((since, at))
                if *since + 1 < r.every && fixed.saturating_sub(*at) as f64 <= allowed =>
            {
                *since += 1;
                self.fem.solve_lagged(rhs, &self.dirichlet)
            }
            _ => {
                self.factored = Some((0, fixed));
                self.phases.factorisations += 1;
                self.fem.solve(x, &self.lame, 0.0, rhs, &self.dirichlet)
            }
        }
    }

    /// The largest displacement of a free node of Γ_k.
    fn largest_free_move(&self, u: &[Vector3<f64>]) -> f64 {
        (0..self.n_gamma())
            .filter(|&i| self.is_free(i))
            .map(|i| u[i].norm())
            .fold(0.0, f64::max)
    }

    /// The next shell: trial moves scaled so that no free node of Γ_k goes
    /// further than the step, halved while the shell would fold (down to
    /// 1/8 of the largest step); at the smallest step the folds go back
    /// ([`fold_back`](Self::fold_back)).
    fn advance(&self, u: &[Vector3<f64>], umax: f64) -> Step {
        // The step that worked last time, doubled (up to the largest):
        // halving from the largest every iteration costs trials.
        let mut step = (2.0 * self.last_step).min(self.opts.step);
        let mut trials = 0;
        loop {
            trials += 1;
            let mut x = self.trial_move(u, step * self.diag / umax);
            let contacts = self.contacts(&mut x);
            let stop = self.hole_rules(&mut x, &contacts);
            let clamp = contacts.front;
            match self.make_valid(x) {
                Ok(x) => {
                    return Step {
                        x,
                        clamp,
                        stop,
                        step,
                        trials,
                    }
                }
                Err(_) if step > self.opts.step / 8.0 => step *= 0.5,
                Err(x) => {
                    return Step {
                        trials,
                        ..self.fold_back(x, clamp, stop, step)
                    }
                }
            }
        }
    }

    /// Every node advected by s·u (seed 001 §2); the free nodes of Γ also
    /// slide in its tangent planes. The whole move, from the old position to
    /// the new, is what is checked for contact.
    fn trial_move(&self, u: &[Vector3<f64>], s: f64) -> Vec<Point3<f64>> {
        let mut x: Vec<Point3<f64>> = self
            .shell
            .vertices
            .par_iter()
            .zip(u)
            .map(|(p, d)| p + d * s)
            .collect();
        smooth_free_gamma(&mut x, &self.nbrs, &self.sphere.triangles, |i| {
            !self.is_free(i)
        });
        x
    }

    /// The first intersection with T_S of each free node's segment (seed 001
    /// §2: the closest one). A front hit puts the node on it; a hit from
    /// behind (from inside the bone) is left to the hole rules.
    fn contacts(&self, x: &mut [Point3<f64>]) -> Contacts {
        let old = &self.shell.vertices;
        let hits: Vec<(usize, crate::geometry::bvh::Hit)> = (0..self.n_gamma())
            .into_par_iter()
            .filter(|&i| self.is_free(i))
            .filter_map(|i| self.index.first_hit(&old[i], &x[i]).map(|h| (i, h)))
            .collect();
        let (front, behind): (Vec<_>, Vec<_>) = hits
            .into_iter()
            .partition(|(i, h)| (x[*i] - old[*i]).dot(&self.facing[h.triangle]) <= 0.0);
        for (i, h) in &front {
            x[*i] = h.point;
        }
        Contacts {
            front: front.into_iter().map(|(i, _)| i).collect(),
            behind: behind.into_iter().map(|(i, _)| i).collect(),
        }
    }

    /// The nodes that stop where they were, so that Γ spans a hole of T_S
    /// instead of entering it (seed: "the potential presence of holes in
    /// T_S"): those that meet T_S from behind, having come in through a hole
    /// or the open bottom of the scan, and the free ones that move away from
    /// T_S, farther than their closest approach so far by a quarter of the
    /// largest step (tangential sliding alone does not trigger it).
    fn hole_rules(&self, x: &mut [Point3<f64>], contacts: &Contacts) -> Vec<usize> {
        let old = &self.shell.vertices;
        for &i in &contacts.behind {
            x[i] = old[i];
        }
        let mut hit = vec![false; self.n_gamma()];
        for &i in contacts.front.iter().chain(&contacts.behind) {
            hit[i] = true;
        }
        let slack = 0.25 * self.opts.step * self.diag;
        let away: Vec<usize> = (0..self.n_gamma())
            .into_par_iter()
            .filter(|&i| self.is_free(i) && !hit[i])
            .filter(|&i| self.index.closest_point(&x[i]).distance > self.distance[i] + slack)
            .collect();
        for &i in &away {
            x[i] = old[i];
        }
        contacts.behind.iter().copied().chain(away).collect()
    }

    /// A valid shell for a finer level's start: the carried shell, its
    /// folding tets untangled by moving the nodes behind Γ and Γ's new
    /// nodes off T_S; where tets still fold, the first layer is stood on Γ
    /// along its normals (as every iteration does) and untangled again, a
    /// few rounds. A lifted node (put on T_S from inside it) whose tets
    /// still fold then goes back to its middle, free, and it starts again.
    fn settle(&self, start: &mut Start) -> Result<Vec<Point3<f64>>> {
        let (n_gamma, l) = (self.n_gamma(), &self.layout);
        loop {
            let movable: Vec<bool> = (0..l.shell.len())
                .map(|v| match v < n_gamma {
                    true => v >= start.new_from && !start.clamped[v],
                    false => l.shell[v] < l.outer_shell,
                })
                .collect();
            let mut stood = start.x.clone();
            respace_columns(&mut stood, &self.nbrs, &self.sphere.triangles, l, false);
            let (mut x, mut bad) = self.untangle(start.x.clone(), &movable);
            for round in 0..=4 {
                if bad.is_empty() {
                    return Ok(x);
                }
                if round == 4 {
                    break;
                }
                for &t in &bad {
                    for v in self.shell.tets[t] {
                        if l.shell[v] == 1 {
                            x[v] = stood[v];
                        }
                    }
                }
                (x, bad) = self.untangle(x, &movable);
            }
            let mut folding = vec![false; n_gamma];
            for &v in bad.iter().flat_map(|&t| &self.shell.tets[t]) {
                if v < n_gamma {
                    folding[v] = true;
                }
            }
            let before = start.lifted.len();
            start.lifted.retain(|&(v, middle)| {
                if folding[v] {
                    start.x[v] = middle;
                    start.clamped[v] = false;
                }
                !folding[v]
            });
            if start.lifted.len() == before {
                return Err(Error::Numerical(format!(
                    "the wrap's shell folds when Γ is subdivided to level {} ({} tets); \
                     start the wrap at a finer level (--start-level)",
                    self.level,
                    bad.len()
                )));
            }
        }
    }

    /// `x` with the movable nodes near its folding tets (two rings of
    /// tets about them) moved to unfold them (local optimisation of the
    /// scaled Jacobian); the tets that still fold.
    fn untangle(&self, x: Vec<Point3<f64>>, movable: &[bool]) -> (Vec<Point3<f64>>, Vec<usize>) {
        let tets = &self.shell.tets;
        let folding = |x: &[Point3<f64>]| -> Vec<usize> {
            (0..tets.len())
                .into_par_iter()
                .filter(|&t| folds(x, &tets[t]))
                .collect()
        };
        let bad = folding(&x);
        if bad.is_empty() {
            return (x, bad);
        }
        let mut near = vec![false; x.len()];
        for &t in &bad {
            for v in tets[t] {
                near[v] = true;
            }
        }
        for _ in 0..2 {
            let ring: Vec<usize> = tets
                .iter()
                .filter(|t| t.iter().any(|&v| near[v]))
                .flatten()
                .copied()
                .collect();
            for v in ring {
                near[v] = true;
            }
        }
        let free: Vec<bool> = near.iter().zip(movable).map(|(&a, &b)| a && b).collect();
        let mut m = TetMesh::new(x, tets.clone());
        crate::mesh::smooth::improve_quality(&mut m, &free, 0.05, 100);
        let bad = folding(&m.vertices);
        (m.vertices, bad)
    }

    /// The shell behind Γ for the moved Γ: put back on its columns where
    /// that keeps the shell valid; else the first layer alone; else left
    /// where the solution took it; else untangled by moving its inner nodes
    /// (the fold may lie behind Γ: an inner node carried into a clamped
    /// node's column). Err: the untangled shell, still folding.
    fn make_valid(
        &self,
        x: Vec<Point3<f64>>,
    ) -> std::result::Result<Vec<Point3<f64>>, Vec<Point3<f64>>> {
        let tets = &self.shell.tets;
        let valid = |x: &[Point3<f64>]| !tets.par_iter().any(|t| folds(x, t));
        for all in [true, false] {
            let mut respaced = x.clone();
            respace_columns(
                &mut respaced,
                &self.nbrs,
                &self.sphere.triangles,
                &self.layout,
                all,
            );
            if valid(&respaced) {
                return Ok(respaced);
            }
        }
        if valid(&x) {
            return Ok(x);
        }
        let mut untangled = TetMesh::new(x, tets.clone());
        let inner = self.layout.behind_gamma();
        crate::mesh::smooth::improve_quality(&mut untangled, &inner, 0.05, 20);
        if valid(&untangled.vertices) {
            Ok(untangled.vertices)
        } else {
            Err(untangled.vertices)
        }
    }

    /// At the smallest step, the nodes of the tets that still fold (a tent
    /// pulled too deep between clamped neighbours, a contact that would flip
    /// a triangle of Γ) go back to where they were, until the shell is
    /// valid; the nodes of Γ among them stop there for good, frozen like a
    /// contact but not on T_S. The old shell was valid, so this ends.
    fn fold_back(
        &self,
        mut x: Vec<Point3<f64>>,
        mut clamp: Vec<usize>,
        mut stop: Vec<usize>,
        step: f64,
    ) -> Step {
        let (old, tets) = (&self.shell.vertices, &self.shell.tets);
        let mut back = vec![false; self.n_gamma()];
        loop {
            let bad: Vec<usize> = (0..tets.len())
                .into_par_iter()
                .filter(|&t| folds(&x, &tets[t]))
                .collect();
            if bad.is_empty() {
                break;
            }
            for t in bad {
                for v in tets[t] {
                    x[v] = old[v];
                    if self.layout.shell[v] == 0 && !self.clamped[v] {
                        back[v] = true;
                    }
                }
            }
        }
        clamp.retain(|&i| !back[i]);
        stop.extend((0..self.n_gamma()).filter(|&i| back[i] && !self.stopped[i]));
        Step {
            x,
            clamp,
            stop,
            step,
            trials: 0,
        }
    }

    /// Ω_{k+1}: the move taken, its contacts clamped (u = 0 from then on)
    /// and its stopped nodes frozen, the closest approaches updated.
    /// Returns the number of new contacts.
    fn commit(&mut self, step: Step) -> usize {
        self.shell.vertices = step.x;
        self.last_step = step.step;
        for &i in &step.clamp {
            self.clamped[i] = true;
            self.distance[i] = 0.0;
        }
        for &i in &step.stop {
            self.stopped[i] = true;
        }
        let (index, x) = (&self.index, &self.shell.vertices);
        let (clamped, stopped) = (&self.clamped, &self.stopped);
        self.distance
            .par_iter_mut()
            .enumerate()
            .filter(|(i, _)| !clamped[*i] && !stopped[*i])
            .for_each(|(i, d)| *d = d.min(index.closest_point(&x[i]).distance));
        for i in 0..self.n_gamma() {
            if !self.is_free(i) {
                self.dirichlet.set_node(i, Vector3::zeros());
            }
        }
        step.clamp.len()
    }

    /// Iteration k's figures, and Γ_k.
    fn record(
        &mut self,
        k: usize,
        new_contacts: usize,
        ti: Instant,
    ) -> Result<(Iteration, TriMesh)> {
        let n_gamma = self.n_gamma() as f64;
        self.min_sj = quality::tet_quality(&self.shell).min_scaled_jacobian;
        let gamma = gamma_surface(&self.shell, &self.sphere);
        let rec = Iteration {
            iteration: k,
            level: self.level,
            clamped_fraction: count(&self.clamped) as f64 / n_gamma,
            new_contacts,
            hausdorff: vertex_hausdorff(&gamma, &self.index, self.ts)?,
            min_scaled_jacobian: self.min_sj,
            step: self.last_step,
            stopped_fraction: count(&self.stopped) as f64 / n_gamma,
            seconds: ti.elapsed().as_secs_f64(),
        };
        Ok((rec, gamma))
    }

    /// Seed 001 §2: stop when every node of Γ_k has reached T_S (here: is
    /// clamped or stopped), or after N iterations "without registering a new
    /// intersection". Patience counts from the first contact (the shell
    /// starts away from T_S), and a new contact is one of at least 0.1 % of
    /// Γ's nodes: with 10^4 nodes a trickle of single contacts in the folds
    /// would go on long after the wrap has converged.
    fn stopping_rule(&mut self, new_contacts: usize) -> Option<String> {
        let n_gamma = self.n_gamma();
        let n_clamped = count(&self.clamped);
        if n_clamped > 0 {
            let significant = new_contacts >= (n_gamma / 1000).max(1);
            self.stale = if significant { 0 } else { self.stale + 1 };
        }
        if n_clamped + count(&self.stopped) == n_gamma {
            return Some("every node of Γ is clamped or stopped".into());
        }
        // A coarser level only starts the finer one: two idle iterations do.
        let patience = match self.level < self.opts.resolution {
            true => self.opts.patience.min(2),
            false => self.opts.patience,
        };
        if self.stale >= patience {
            return Some(format!("{patience} iterations without a new contact"));
        }
        None
    }

    /// Γ_k as the wrapped surface, with the report.
    fn finish(mut self, levels: Vec<LevelReport>, t0: Instant) -> Result<Wrapped> {
        let t = Instant::now();
        let surface = gamma_surface(&self.shell, &self.sphere);
        let d = surface_distances(&surface, self.ts, self.diag / 400.0)?;
        self.phases.finish_s = t.elapsed().as_secs_f64();
        let n_gamma = self.n_gamma();
        let report = WrapReport {
            iterations: self.history.len(),
            stop_reason: levels
                .last()
                .map_or(String::new(), |l| l.stop_reason.clone()),
            gamma_vertices: n_gamma,
            shell_tets: self.shell.tets.len(),
            clamped_fraction: count(&self.clamped) as f64 / n_gamma as f64,
            stopped_fraction: count(&self.stopped) as f64 / n_gamma as f64,
            bbox_diagonal: self.diag,
            hausdorff_wrapped_to_input: d.a_to_b.hausdorff,
            hausdorff_input_to_wrapped: d.b_to_a.hausdorff,
            mean_wrapped_to_input: d.a_to_b.mean,
            mean_input_to_wrapped: d.b_to_a.mean,
            min_scaled_jacobian: self.min_sj,
            seconds: t0.elapsed().as_secs_f64(),
            phases: self.phases,
            levels,
            history: self.history,
        };
        Ok(Wrapped {
            surface,
            shell: self.shell,
            clamped: self.clamped,
            stopped: self.stopped,
            report,
        })
    }
}

/// Per triangle of `ts`, its normal turned outwards: each connected piece
/// (triangles sharing a vertex position) is taken as oriented consistently,
/// and turned so that it encloses a positive volume (a scan's pieces are
/// nearly closed; a soup's orientation is arbitrary).
fn outward_normals(ts: &TriMesh) -> Vec<Vector3<f64>> {
    let mut id = std::collections::HashMap::new();
    let mut vertices = Vec::new();
    let triangles: Vec<[usize; 3]> = ts
        .triangles
        .iter()
        .map(|t| {
            t.map(|v| {
                let p = ts.vertices[v];
                let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
                *id.entry(key).or_insert_with(|| {
                    vertices.push(p);
                    vertices.len() - 1
                })
            })
        })
        .collect();
    let merged = TriMesh::new(vertices, triangles);
    let (comp, count) = crate::mesh::topology::surface_components(&merged);
    let mut volume = vec![0.0; count];
    let normals: Vec<Vector3<f64>> = merged
        .triangles
        .iter()
        .zip(&comp)
        .map(|(t, &c)| {
            let [a, b, d] = t.map(|v| merged.vertices[v].coords);
            volume[c] += a.dot(&b.cross(&d)) / 6.0;
            (b - a).cross(&(d - a))
        })
        .collect();
    normals
        .into_iter()
        .zip(&comp)
        .map(|(n, &c)| if volume[c] < 0.0 { -n } else { n })
        .collect()
}

/// Keep Γ_k's free part regular: move each free node half-way to the
/// centroid of its neighbours within its tangent plane (the normal
/// component, which carries the deflation, is left alone). Clamped nodes
/// hold their neighbours back; without this their neighbours' triangles
/// shear until the shell's first layer folds.
fn smooth_free_gamma(
    x: &mut [Point3<f64>],
    nbrs: &[Vec<usize>],
    triangles: &[[usize; 3]],
    fixed: impl Fn(usize) -> bool + Sync,
) {
    let n = nbrs.len();
    let normal = crate::mesh::vertex_normals(&x[..n], triangles);
    let next: Vec<Point3<f64>> = (0..n)
        .into_par_iter()
        .map(|i| {
            if fixed(i) || nbrs[i].is_empty() {
                return x[i];
            }
            let c: Vector3<f64> =
                nbrs[i].iter().map(|&j| x[j].coords).sum::<Vector3<f64>>() / nbrs[i].len() as f64;
            let d = c - x[i].coords;
            let m = normal[i].norm();
            let t = if m > 0.0 {
                let nn = normal[i] / m;
                d - nn * d.dot(&nn)
            } else {
                d
            };
            x[i] + t * 0.5
        })
        .collect();
    x[..n].copy_from_slice(&next);
}

/// Where each node of the graded shell sits: its shell and column (see
/// [`generate::GradedShell`]), the fraction σ of the way from the first
/// layer to the outer sphere of each shell, and the outer sphere's point on
/// every column.
struct Layout {
    shell: Vec<usize>,
    column: Vec<usize>,
    sigma: Vec<f64>,
    outer: Vec<Point3<f64>>,
    outer_shell: usize,
}

impl Layout {
    /// The nodes behind Γ: neither on Γ nor on the clamped outer sphere.
    fn behind_gamma(&self) -> Vec<bool> {
        self.shell
            .iter()
            .map(|&j| j > 0 && j < self.outer_shell)
            .collect()
    }

    fn new(
        graded: &generate::GradedShell,
        sphere: &TriMesh,
        centre: Point3<f64>,
        big_r: f64,
    ) -> Self {
        let first = graded.radii[1];
        Layout {
            shell: graded.shell.clone(),
            column: graded.column.clone(),
            sigma: graded
                .radii
                .iter()
                .map(|&x| (x - first) / (big_r - first))
                .collect(),
            outer: sphere
                .vertices
                .iter()
                .map(|d| centre + d.coords * big_r)
                .collect(),
            outer_shell: graded.radii.len() - 1,
        }
    }
}

/// Remesh the shell behind Γ_k. The first layer stands on Γ_k along its
/// outward normals, about half an edge high (as Γ wraps into concavities
/// its walls become steep, and a radial column would lie in the wall's
/// triangles and flatten the first layer); with `all`, the further shells
/// are put back on their columns, at their fraction σ of the way from the
/// first layer to the fixed outer sphere. The elastic problem is solved
/// afresh on Ω_k at every iteration, so moving inner nodes changes only the
/// stiffness, not the configuration.
fn respace_columns(
    x: &mut [Point3<f64>],
    nbrs: &[Vec<usize>],
    triangles: &[[usize; 3]],
    layout: &Layout,
    all: bool,
) {
    let n = nbrs.len();
    // The icosphere's triangles face away from the centre: outwards, into the
    // shell. Smoothed: raw normals cross over creases of Γ and fold the first layer.
    let normal = crate::mesh::smoothed_vertex_normals(&x[..n], triangles, 3);
    let first: Vec<Point3<f64>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let h = nbrs[i].iter().map(|&j| (x[j] - x[i]).norm()).sum::<f64>()
                / nbrs[i].len().max(1) as f64;
            let column = (layout.outer[i] - x[i]).norm();
            let m = normal[i].norm();
            let dir = if m > 0.0 {
                normal[i] / m
            } else {
                (layout.outer[i] - x[i]) / column.max(1e-300)
            };
            x[i] + dir * (0.5 * h).min(column / 7.0)
        })
        .collect();
    x[n..].par_iter_mut().enumerate().for_each(|(k, p)| {
        let v = n + k;
        let (j, i) = (layout.shell[v], layout.column[v]);
        if j == 1 {
            *p = first[i];
        } else if all && j < layout.outer_shell {
            *p = first[i] + (layout.outer[i] - first[i]) * layout.sigma[j];
        }
    });
}

/// The edge of the coarser icosphere whose middle each new vertex of the
/// finer one is (`n_coarse` onwards): triangle i = [a, b, c] of the coarser
/// level has children 4i = [a, ab, ca] and 4i+1 = [b, bc, ab]
/// ([`generate::icosphere_levels`]).
fn subdivided_edges(
    coarse: &[[usize; 3]],
    fine: &[[usize; 3]],
    n_coarse: usize,
) -> Vec<[usize; 2]> {
    let mut edges = vec![[0, 0]; fine.len() / 2 + 2 - n_coarse];
    for (i, &[a, b, c]) in coarse.iter().enumerate() {
        let (c0, c1) = (fine[4 * i], fine[4 * i + 1]);
        edges[c0[1] - n_coarse] = [a, b];
        edges[c0[2] - n_coarse] = [c, a];
        edges[c1[1] - n_coarse] = [b, c];
    }
    edges
}

/// Γ_k: the shell's inner nodes with the icosphere's (outward) triangles.
fn gamma_surface(shell: &TetMesh, sphere: &TriMesh) -> TriMesh {
    TriMesh::new(
        shell.vertices[..sphere.vertices.len()].to_vec(),
        sphere.triangles.clone(),
    )
}

/// max(max over Γ's vertices of their distance to T_S, max over T_S's
/// vertices of their distance to Γ): the symmetric Hausdorff distance at
/// the vertices, cheap enough for every iteration.
fn vertex_hausdorff(gamma: &TriMesh, ts_index: &TriangleIndex, ts: &TriMesh) -> Result<f64> {
    let a = ts_index.farthest_distance(&gamma.vertices);
    let b = TriangleIndex::new(gamma)?.farthest_distance(&ts.vertices);
    Ok(a.max(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each new vertex of the finer icosphere is the middle of the edge
    /// `subdivided_edges` names (its direction: the normalised sum).
    #[test]
    fn subdivided_edges_name_the_edge_each_new_vertex_halves() {
        let (v, tris) = generate::icosphere_levels(3);
        for level in 1..=3 {
            let n_coarse = 10 * (1 << (2 * (level - 1))) + 2;
            let edges = subdivided_edges(&tris[level - 1], &tris[level], n_coarse);
            assert_eq!(n_coarse + edges.len(), 10 * (1 << (2 * level)) + 2);
            for (k, [a, b]) in edges.iter().enumerate() {
                let m = (v[*a].coords + v[*b].coords).normalize();
                assert!((v[n_coarse + k].coords - m).norm() < 1e-12, "{level} {k}");
            }
        }
    }
}
