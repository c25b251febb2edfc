//! Laplacian surface deformation (seed 003 §2.5–2.6, eqs. 12–26).
//!
//! The Laplacian coordinates of the rest surface, δ = L V (eq. 12–13), are
//! kept while the vertices of a fixed region X stay where they are (eq. 22,
//! v′_x = v_x) and handles c go to targets u_c: V′ minimises
//!
//!   E(V′) = Σ_i ‖(L V′)_i − δ_i‖² + W² Σ_c ‖v′_c − u_c‖²        (eq. 23)
//!
//! over the free vertices F, i.e. the least-squares solution of
//! [L; W I_c] V′ = [δ; W u] (eq. 26) with the fixed columns moved to the
//! right: (L_Fᵀ L_F + W² Σ_c e_c e_cᵀ) V′_F = L_Fᵀ (δ − L_X V_X) + W² Σ_c u_c e_c,
//! one sparse Cholesky factor for x, y and z and for every new set of
//! targets on the same handles: from [`SPLIT_FROM`] unknowns on, split in
//! two halves of the surface by coordinate bisection and their separator,
//! factored and solved at once on two cores ([`SplitCholesky`]); below it,
//! or when the separator would be large, one factor (faer, AMD ordering, on
//! one thread: [`Cholesky::sequential`]). Fixing X exactly (not by
//! weighted rows) keeps its vertices out of the factor: a prediction of the
//! lower face holds the upper two thirds. The seed's W is 1 (eq. 23); it is
//! an option here, and the result reports how far the handles stayed from
//! their targets.
//!
//! L's rows (row i: v_i − Σ_j w_ij v_j with Σ_j w_ij = 1):
//! - uniform (eq. 12): w_ij = 1/d_i over the d_i edge neighbours;
//! - cotangent (eq. 21): w_ij ∝ ½ (cot α_ij + cot β_ij), the angles opposite
//!   edge ij (one on a boundary edge), each at least [`MIN_COTANGENT`] (an
//!   obtuse pair gives a negative sum, which would pull i away from j).
//!   Eq. 21 divides the row by the area |A_i| around i; here it is divided
//!   by Σ_j w_ij instead, so that every row is dimensionless like the
//!   uniform one and the least squares does not weigh small triangles'
//!   rows by 1/area² against the constraint rows.
//!
//! δ is not invariant under rotation or scaling (the seed, after eq. 23):
//! a rigid motion of every handle is reproduced exactly by translation
//! only. The rotation-aware variant (eqs. 24–25) solves with T_i δ_i for a
//! transformation T_i per vertex, in two stages:
//! - eq. 25 as the seed computes it, from the control points: the
//!   similarity s R that best maps the handles' rest positions onto their
//!   targets (Procrustes: R the polar factor of
//!   Σ (u_c − ū)(v_c − v̄)ᵀ, s = tr(Rᵀ Σ …) / Σ ‖v_c − v̄‖²), the same for
//!   every vertex: a rigid motion or uniform scaling of every handle is then
//!   reproduced exactly;
//! - then, for a number of iterations, each vertex's own similarity: the one
//!   that best maps its rest one-ring edges e_ij = v_j − v_i onto those of
//!   the current solution (Sorkine et al. 2004), each a re-solve with the
//!   same factor. Alone (from T = I) these converge slowly: on a 150 mm
//!   sheet with 30 handles turned by 20°, 20 iterations take the largest
//!   error from 7.4 to 4.9 mm; they refine the first stage where the
//!   handles do not move as one.

use super::rotation::{best_rotations, procrustes};
use crate::error::{Error, Result};
use crate::fem::solver::Cholesky;
use crate::fem::substructure::{bisect, Block, SplitCholesky};
use crate::mesh::topology::edge_neighbours;
use crate::mesh::TriMesh;
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

/// From this many unknowns on, the normal equations are factored in two
/// halves and a separator (module docs): below it one core factors them
/// faster than two halves cost to set up.
pub const SPLIT_FROM: usize = 20_000;

/// The refusal of normal equations that are not positive definite.
fn singular() -> Error {
    Error::input("the Laplacian's normal equations are singular")
}

/// The normal matrix's factor: whole, or split by a separator (one per
/// Laplacian: the variants' sizes do not matter).
#[allow(clippy::large_enum_variant)]
enum Factor {
    Whole(Cholesky),
    Split(SplitCholesky),
}

impl Factor {
    /// The factor of the matrix with this upper triangle, the unknowns at
    /// these points: split in two by coordinate bisection from `split_from`
    /// unknowns on, when both halves have rows and the separator is at most
    /// 4 √n (its Schur complement is dense, its cost the separator's cube: a
    /// surface's separator grows as √n, 636 ≈ 2 √n on the 100k-vertex
    /// bench face). Only the numeric factorisation's failure is "singular".
    fn new(
        points: &[Point3<f64>],
        col_ptr: &[usize],
        row_idx: &[usize],
        values: &[f64],
        split_from: usize,
    ) -> Result<Self> {
        let n = points.len();
        if n >= split_from {
            let blocks = bisect(points, col_ptr, row_idx);
            let count = |b: Block| blocks.iter().filter(|&&x| x == b).count();
            let halves = count(Block::First) > 0 && count(Block::Second) > 0;
            if halves && count(Block::Separator) as f64 <= 4.0 * (n as f64).sqrt() {
                let mut split = SplitCholesky::analyse(col_ptr, row_idx, &blocks)?;
                split.factorize(values).map_err(|_| singular())?;
                return Ok(Factor::Split(split));
            }
        }
        let mut whole = Cholesky::analyse_upper(n, col_ptr, row_idx)?.sequential();
        whole
            .factorize_upper(col_ptr, row_idx, values)
            .map_err(|_| singular())?;
        Ok(Factor::Whole(whole))
    }

    /// Solve in place for the columns of `rhs`.
    fn solve_in_place(&mut self, rhs: &mut [f64]) {
        match self {
            Factor::Whole(f) => f.solve_in_place(rhs),
            Factor::Split(f) => f.solve_in_place(rhs),
        }
    }
}

/// Which weights L has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Weights {
    Uniform,
    Cotangent,
}

/// The smallest half-cotangent sum of an edge (module docs).
pub const MIN_COTANGENT: f64 = 1e-3;

/// The seed's constraint weight W (eq. 23).
pub const DEFAULT_CONSTRAINT_WEIGHT: f64 = 1.0;

/// W at most this: W² is added to LᵀL's diagonal, whose entries are about
/// 1, and beyond ~1e6 the handle rows drown the Laplacian's in round-off
/// (at W = 1e8 a face was wrecked, vertices 400 mm off, with the handles
/// on their targets). 1e4 already holds a handle to 1e-8 of its motion.
pub const MAX_HANDLE_WEIGHT: f64 = 1e4;

/// A deformed surface's vertices and how closely the handles held.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Deformed {
    #[serde(skip)]
    pub points: Vec<Point3<f64>>,
    /// The largest and the mean distance of a handle from its target.
    pub max_handle_miss: f64,
    pub mean_handle_miss: f64,
    /// Whether the rotation-aware variant ran, and its per-vertex iterations.
    pub rotation_aware: Option<usize>,
    pub seconds: f64,
}

/// A handle: a point of the surface, Σ_k w_k v_k over a triangle's
/// corners (as the landmark lies on it), or a vertex. Its row of eq. 26 is
/// W Σ_k w_k v′_k = W u.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Handle {
    pub corners: [usize; 3],
    pub weights: [f64; 3],
}

impl Handle {
    /// A vertex as a handle.
    pub fn vertex(v: usize) -> Handle {
        Handle {
            corners: [v; 3],
            weights: [1.0, 0.0, 0.0],
        }
    }

    /// Its distinct corners with their summed weights.
    fn distinct(&self) -> Vec<(usize, f64)> {
        let mut d: Vec<(usize, f64)> = Vec::with_capacity(3);
        for (&c, &w) in self.corners.iter().zip(&self.weights) {
            match d.iter_mut().find(|e| e.0 == c) {
                Some(e) => e.1 += w,
                None => d.push((c, w)),
            }
        }
        d
    }

    /// The point on a surface with these vertices.
    fn at(&self, v: &[Point3<f64>]) -> Point3<f64> {
        Point3::from(
            self.corners
                .iter()
                .zip(&self.weights)
                .map(|(&c, &w)| v[c].coords * w)
                .sum::<Vector3<f64>>(),
        )
    }
}

/// The normal equations of eq. 26 for one surface, one set of handles, one
/// fixed region and one weight, factored.
pub struct Laplacian {
    /// L's columns of the free vertices, (row, value), sorted: L_Fᵀ x.
    columns: Vec<Vec<(usize, f64)>>,
    /// The free vertices, in order (the factor's unknowns).
    free: Vec<usize>,
    /// Each vertex's unknown, None where fixed.
    unknown: Vec<Option<usize>>,
    rest: Vec<Point3<f64>>,
    /// δ = L V of the rest surface.
    delta: Vec<Vector3<f64>>,
    /// −L_X V_X, row by row (the fixed vertices' part of L V′).
    held: Vec<Vector3<f64>>,
    ring: Vec<Vec<usize>>,
    handles: Vec<Handle>,
    fixed: Vec<usize>,
    weight: f64,
    factor: Factor,
    /// Seconds to build and factor.
    pub setup_seconds: f64,
}

impl Laplacian {
    /// L of `mesh` with these weights, and the factor of
    /// L_FᵀL_F + W² Σ_h b_h b_hᵀ (b_h a handle's corner weights) for these
    /// `handles` and `fixed` vertices; a fixed vertex that is a handle's
    /// corner is left free. Refuses a vertex out of range, a handle whose
    /// corners are not a triangle's (or one vertex) or whose weights are not
    /// barycentric (each ≥ 0, summing to 1), W outside (0,
    /// [`MAX_HANDLE_WEIGHT`]], and a connected part of the surface with
    /// neither handles nor fixed vertices (its position would be
    /// undetermined).
    pub fn new(
        mesh: &TriMesh,
        weights: Weights,
        handles: &[Handle],
        fixed: &[usize],
        weight: f64,
    ) -> Result<Self> {
        Self::with_split_from(mesh, weights, handles, fixed, weight, SPLIT_FROM)
    }

    /// [`Laplacian::new`] with the factor split from `split_from` unknowns
    /// on ([`SPLIT_FROM`] there; `usize::MAX`: always whole), for
    /// benchmarks and tests that compare the two.
    pub fn with_split_from(
        mesh: &TriMesh,
        weights: Weights,
        handles: &[Handle],
        fixed: &[usize],
        weight: f64,
        split_from: usize,
    ) -> Result<Self> {
        let t = std::time::Instant::now();
        let n = mesh.vertices.len();
        if !(weight > 0.0 && weight <= MAX_HANDLE_WEIGHT) {
            return Err(Error::input(format!(
                "handle weight {weight}: it must be in (0, {MAX_HANDLE_WEIGHT:e}] (a larger one drowns the \
                 Laplacian in round-off)"
            )));
        }
        let corners: Vec<usize> = handles.iter().flat_map(|h| h.corners).collect();
        check_in_range(n, corners.iter().chain(fixed))?;
        if let Some(h) = handles.iter().find(|h| {
            let sum: f64 = h.weights.iter().sum();
            !(h.weights.iter().all(|&w| w >= -1e-9) && (sum - 1.0).abs() <= 1e-6)
        }) {
            return Err(Error::input(format!(
                "a handle's corner weights {:?} are not barycentric (each ≥ 0, summing to 1)",
                h.weights
            )));
        }
        let mut is_fixed = vec![false; n];
        fixed.iter().for_each(|&x| is_fixed[x] = true);
        corners.iter().for_each(|&c| is_fixed[c] = false);
        let fixed: Vec<usize> = (0..n).filter(|&v| is_fixed[v]).collect();
        let constrained: Vec<usize> = corners.iter().chain(&fixed).copied().collect();
        let ring = edge_neighbours(n, &mesh.triangles);
        for h in handles {
            let d = h.distinct();
            let joined = |a: usize, b: usize| ring[a].binary_search(&b).is_ok();
            if d.iter()
                .any(|&(a, _)| d.iter().any(|&(b, _)| a != b && !joined(a, b)))
            {
                return Err(Error::input(format!(
                    "a handle's corners {:?} are not joined by edges: not a triangle of the surface",
                    h.corners
                )));
            }
        }
        check_every_part_held(&ring, &constrained)?;
        let rows = match weights {
            Weights::Uniform => uniform_rows(&ring),
            Weights::Cotangent => cotangent_rows(mesh, &ring),
        };
        let mut unknown = vec![Some(0); n];
        for &x in &fixed {
            unknown[x] = None;
        }
        let free: Vec<usize> = (0..n).filter(|&v| unknown[v].is_some()).collect();
        for (k, &v) in free.iter().enumerate() {
            unknown[v] = Some(k);
        }
        let columns = free_columns(&rows, &free, n);
        let delta = apply(&rows, &mesh.vertices, |_| true);
        let held = apply(&rows, &mesh.vertices, |j| unknown[j].is_none())
            .into_iter()
            .map(|h| -h)
            .collect();
        let (col_ptr, row_idx, mut values) = normal_matrix(&rows, &columns, &unknown);
        for h in handles {
            // W² b bᵀ: the corners are edge neighbours, in LᵀL's pattern.
            let d = h.distinct();
            for &(a, wa) in &d {
                for &(b, wb) in &d {
                    let (ka, kb) = (unknown[a].expect("free"), unknown[b].expect("free"));
                    if ka <= kb {
                        let column = &row_idx[col_ptr[kb]..col_ptr[kb + 1]];
                        // In the pattern: the corners are edge neighbours (checked).
                        let at = column
                            .binary_search(&ka)
                            .expect("corners are edge neighbours");
                        values[col_ptr[kb] + at] += weight * weight * wa * wb;
                    }
                }
            }
        }
        let points: Vec<Point3<f64>> = free.iter().map(|&v| mesh.vertices[v]).collect();
        let factor = Factor::new(&points, &col_ptr, &row_idx, &values, split_from)?;
        Ok(Laplacian {
            columns,
            free,
            unknown,
            rest: mesh.vertices.clone(),
            delta,
            held,
            ring,
            handles: handles.to_vec(),
            fixed,
            weight,
            factor,
            setup_seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The separator's size when the factor is split in two halves of the
    /// surface ([`SPLIT_FROM`]), None when it is whole.
    pub fn separator(&self) -> Option<usize> {
        match &self.factor {
            Factor::Whole(_) => None,
            Factor::Split(f) => Some(f.separator_len()),
        }
    }

    /// How many vertices are fixed (those asked for, less the handles'
    /// corners).
    pub fn fixed_count(&self) -> usize {
        self.fixed.len()
    }

    /// V′ of eq. 23 (`rotation_aware` None) or of the rotation-aware eq. 24
    /// with the constraints' similarity and then that many per-vertex
    /// iterations (module docs), for one target per handle (in the order
    /// given to [`Laplacian::new`]).
    pub fn deform(
        &mut self,
        targets: &[Point3<f64>],
        rotation_aware: Option<usize>,
    ) -> Result<Deformed> {
        let t = std::time::Instant::now();
        if targets.len() != self.handles.len() {
            return Err(Error::input(format!(
                "{} targets for {} handles",
                targets.len(),
                self.handles.len()
            )));
        }
        if targets.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(Error::input("a target has a non-finite coordinate"));
        }
        let delta = match rotation_aware {
            None => self.delta.clone(),
            Some(_) => {
                let t = self.constraints_similarity(targets);
                self.delta.iter().map(|d| t * d).collect()
            }
        };
        let mut points = self.solve(&delta, targets);
        let iterations = rotation_aware.unwrap_or(0);
        for _ in 0..iterations {
            let delta = self.transformed_delta(&points);
            points = self.solve(&delta, targets);
        }
        let miss: Vec<f64> = self
            .handles
            .iter()
            .zip(targets)
            .map(|(h, u)| (h.at(&points) - u).norm())
            .collect();
        Ok(Deformed {
            max_handle_miss: miss.iter().copied().fold(0.0, f64::max),
            mean_handle_miss: miss.iter().sum::<f64>() / miss.len().max(1) as f64,
            points,
            rotation_aware,
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// V′: the fixed vertices where they are, the free ones
    /// (L_FᵀL_F + W² Σ e eᵀ)⁻¹ (L_Fᵀ (δ − L_X V_X) + W² Σ u_c e_c).
    fn solve(&mut self, delta: &[Vector3<f64>], targets: &[Point3<f64>]) -> Vec<Point3<f64>> {
        let m = self.free.len();
        let mut rhs = vec![0.0; 3 * m];
        let lt: Vec<Vector3<f64>> = self
            .columns
            .par_iter()
            .map(|col| {
                col.iter()
                    .map(|&(i, l)| (delta[i] + self.held[i]) * l)
                    .sum()
            })
            .collect();
        for (k, v) in lt.iter().enumerate() {
            for d in 0..3 {
                rhs[d * m + k] = v[d];
            }
        }
        let w2 = self.weight * self.weight;
        for (h, u) in self.handles.iter().zip(targets) {
            for (c, w) in h.distinct() {
                let k = self.unknown[c].expect("a handle's corners are free");
                for d in 0..3 {
                    rhs[d * m + k] += w2 * w * u[d];
                }
            }
        }
        self.factor.solve_in_place(&mut rhs);
        let mut points = self.rest.clone();
        for (k, &v) in self.free.iter().enumerate() {
            points[v] = Point3::new(rhs[k], rhs[m + k], rhs[2 * m + k]);
        }
        points
    }

    /// The similarity s R that best maps the handles' rest positions onto
    /// their targets (eq. 25 from the control points; module docs); the
    /// identity with fewer than 3 handles or when they do not determine a
    /// rotation.
    fn constraints_similarity(&self, targets: &[Point3<f64>]) -> Matrix3<f64> {
        let rest: Vec<Point3<f64>> = self.handles.iter().map(|h| h.at(&self.rest)).collect();
        if rest.len() < 3 {
            return Matrix3::identity();
        }
        let p = procrustes(&rest, targets);
        match (best_rotations(&[p.c])[0], p.spread > 0.0) {
            (Some(r), true) => r * ((r.transpose() * p.c).trace() / p.spread),
            _ => Matrix3::identity(),
        }
    }

    /// T_i δ_i for the similarities T_i that map each rest one-ring onto
    /// `current`'s (eq. 25; module docs).
    fn transformed_delta(&self, current: &[Point3<f64>]) -> Vec<Vector3<f64>> {
        let cov: Vec<(Matrix3<f64>, f64)> = (0..self.rest.len())
            .into_par_iter()
            .map(|i| {
                let mut c = Matrix3::zeros();
                let mut rest2 = 0.0;
                for &j in &self.ring[i] {
                    let e = self.rest[j] - self.rest[i];
                    c += (current[j] - current[i]) * e.transpose();
                    rest2 += e.norm_squared();
                }
                (c, rest2)
            })
            .collect();
        let covariances: Vec<Matrix3<f64>> = cov.iter().map(|c| c.0).collect();
        let rotations = best_rotations(&covariances);
        (0..self.rest.len())
            .into_par_iter()
            .map(|i| match (rotations[i], cov[i].1 > 0.0) {
                (Some(r), true) => {
                    let s = (r.transpose() * cov[i].0).trace() / cov[i].1;
                    r * self.delta[i] * s
                }
                _ => self.delta[i],
            })
            .collect()
    }
}

/// Each handle corner and fixed vertex in range.
fn check_in_range<'a>(n: usize, vertices: impl Iterator<Item = &'a usize>) -> Result<()> {
    for &c in vertices {
        if c >= n {
            return Err(Error::input(format!(
                "constrained vertex {c}: the surface has {n} vertices"
            )));
        }
    }
    Ok(())
}

/// Every connected part of the surface (isolated vertices included) holds
/// a constrained vertex.
fn check_every_part_held(ring: &[Vec<usize>], constrained: &[usize]) -> Result<()> {
    let n = ring.len();
    let mut part = vec![usize::MAX; n];
    let mut held = Vec::new();
    for start in 0..n {
        // A vertex on no edge is held by its own row (v′ = δ = v).
        if part[start] != usize::MAX || ring[start].is_empty() {
            continue;
        }
        let id = held.len();
        held.push(false);
        let mut stack = vec![start];
        part[start] = id;
        while let Some(v) = stack.pop() {
            for &w in &ring[v] {
                if part[w] == usize::MAX {
                    part[w] = id;
                    stack.push(w);
                }
            }
        }
    }
    for &c in constrained {
        if part[c] != usize::MAX {
            held[part[c]] = true;
        }
    }
    let free = held.iter().filter(|h| !**h).count();
    if free > 0 {
        return Err(Error::input(format!(
            "{free} of the surface's {} connected parts hold no handle or fixed vertex: \
             their position is undetermined (constrain a vertex of each, or remove them)",
            held.len()
        )));
    }
    Ok(())
}

/// Eq. 12's rows: v_i − (1/d_i) Σ_j v_j.
fn uniform_rows(ring: &[Vec<usize>]) -> Vec<Vec<(usize, f64)>> {
    ring.iter()
        .enumerate()
        .map(|(i, nb)| {
            let w = 1.0 / nb.len().max(1) as f64;
            row(i, nb.iter().map(|&j| (j, w)))
        })
        .collect()
}

/// Eq. 21's rows, normalised to weights that sum to 1 (module docs).
fn cotangent_rows(mesh: &TriMesh, ring: &[Vec<usize>]) -> Vec<Vec<(usize, f64)>> {
    // ½ cot of each triangle's angle, added to the edge opposite it.
    let mut half_cot: Vec<Vec<f64>> = ring.iter().map(|nb| vec![0.0; nb.len()]).collect();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (o, a, b) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let (u, v) = (
                mesh.vertices[a] - mesh.vertices[o],
                mesh.vertices[b] - mesh.vertices[o],
            );
            let cross = u.cross(&v).norm();
            let cot = if cross > 0.0 { u.dot(&v) / cross } else { 0.0 };
            for (x, y) in [(a, b), (b, a)] {
                if let Ok(slot) = ring[x].binary_search(&y) {
                    half_cot[x][slot] += 0.5 * cot;
                }
            }
        }
    }
    ring.iter()
        .enumerate()
        .map(|(i, nb)| {
            let w: Vec<f64> = half_cot[i].iter().map(|&c| c.max(MIN_COTANGENT)).collect();
            let sum: f64 = w.iter().sum();
            row(i, nb.iter().zip(&w).map(|(&j, &w)| (j, w / sum)))
        })
        .collect()
}

/// The row v_i − Σ w_j v_j, sorted by column (an isolated vertex's row is
/// v_i alone: its δ is its position).
fn row(i: usize, weights: impl Iterator<Item = (usize, f64)>) -> Vec<(usize, f64)> {
    let mut r: Vec<(usize, f64)> = weights.map(|(j, w)| (j, -w)).collect();
    r.push((i, 1.0));
    r.sort_by_key(|e| e.0);
    r
}

/// The columns of a sparse matrix given by rows, for the `free` columns
/// (in that order), each (row, value) sorted by row.
fn free_columns(rows: &[Vec<(usize, f64)>], free: &[usize], n: usize) -> Vec<Vec<(usize, f64)>> {
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for (i, r) in rows.iter().enumerate() {
        for &(j, v) in r {
            cols[j].push((i, v));
        }
    }
    free.iter().map(|&j| std::mem::take(&mut cols[j])).collect()
}

/// L V over the columns `used` says.
fn apply(
    rows: &[Vec<(usize, f64)>],
    v: &[Point3<f64>],
    used: impl Fn(usize) -> bool + Sync,
) -> Vec<Vector3<f64>> {
    rows.par_iter()
        .map(|r| {
            r.iter()
                .filter(|e| used(e.0))
                .map(|&(j, l)| v[j].coords * l)
                .sum()
        })
        .collect()
}

/// The upper triangle of L_FᵀL_F over the unknowns, CSC with rows sorted:
/// column k holds (L_FᵀL_F)_jk = Σ_i L_ij L_ik for unknowns j ≤ k, summed
/// over i in column k's order (the same bits for any thread count).
fn normal_matrix(
    rows: &[Vec<(usize, f64)>],
    columns: &[Vec<(usize, f64)>],
    unknown: &[Option<usize>],
) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let m = columns.len();
    let per_column: Vec<Vec<(usize, f64)>> = columns
        .par_iter()
        .enumerate()
        .map_init(
            || (vec![0.0; m], Vec::<usize>::new()),
            |(acc, touched), (k, col)| {
                for &(i, lik) in col {
                    for &(v, lij) in &rows[i] {
                        let Some(j) = unknown[v] else { continue };
                        // Unknowns are numbered in vertex order: past k, done.
                        if j > k {
                            break;
                        }
                        if acc[j] == 0.0 && !touched.contains(&j) {
                            touched.push(j);
                        }
                        acc[j] += lij * lik;
                    }
                }
                touched.sort_unstable();
                let out = touched
                    .iter()
                    .map(|&j| (j, std::mem::take(&mut acc[j])))
                    .collect();
                touched.clear();
                out
            },
        )
        .collect();
    let mut col_ptr = Vec::with_capacity(m + 1);
    col_ptr.push(0);
    let (mut row_idx, mut values) = (Vec::new(), Vec::new());
    for c in per_column {
        for (j, v) in c {
            row_idx.push(j);
            values.push(v);
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, values)
}
