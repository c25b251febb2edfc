//! Smoothness-constrained dense surface registration (seed 000 §2.2.2,
//! eqs. 4–8): a template surface already brought near the patient's by a
//! landmark spline is pulled onto it vertex by vertex, kept smooth, with its
//! landmarks held on the patient's.
//!
//! Each round projects every vertex v_p (p ∈ B) to its closest point v′_p
//! on the patient surface, then minimises (eq. 5)
//!
//!   E = Σ_{p∈B} ‖v_p − v′_p‖² + β Σ_{k∈C} ‖v_k − v^t_k‖²
//!       + α Σ_i ‖v_i − (1/n_i) Σ_{j∈i^C} v_j‖²,
//!
//! the last term the uniform umbrella of eq. 4, by the normal equations of
//! A V = b (eq. 6: A = [F_B; √β F_C; √α L], eqs. 7–8), one sparse Cholesky for
//! all rounds since A does not change, three right-hand sides (x, y, z).
//! Rounds repeat until the mean vertex update is below a tolerance (seed:
//! 10⁻³, 10–15 rounds) or 15 rounds have run. On the phantom's open face
//! the update falls to ~0.03 mm by round 15 and ~0.009 mm by round 100
//! without reaching 10⁻³: the umbrella pulls the open rim inward and
//! the vertices slide along the patient surface round after round, and RE
//! grows with them (0.20 mm at 15 rounds, 0.30 mm at 100, level 4) while
//! the landmarks close in (CE 1.5 → 1.0 mm). Hence the seed's round count
//! as the default limit.
//!
//! Three readings of the seed to state:
//! - Eq. 5 weighs a landmark row like a projected vertex (β = 1). On the
//!   phantom that leaves the landmarks sliding: CE 1.5 mm (level 4, S00 →
//!   S01), against the seed's reported 0.3 mm; β = 10 gives 0.39 mm and
//!   β = 100 0.27 mm with RE unchanged (0.20 mm). The seed's figure needs
//!   its landmarks held, so masque's default is β = 100
//!   (`--landmark-weight 1` is the literal eq. 5). The cost: over ten
//!   level-4 patients CE falls from 1.69 to 0.70 mm but 1–2 of 28,308 tets
//!   invert on three of them (none with β = 1).
//! - Eq. 5 weights the smoothing sum by α, eq. 6 puts α L in A (α² in the
//!   normal equations). They agree at the seed's α = 1; masque follows the
//!   energy, eq. 5 (rows √α L).
//! - The seed's landmarks are template vertices. A landmark here is any point
//!   of a triangle (as the phantom's and Slicer's are): its row of F_C carries
//!   its three barycentric weights, so that the landmark point itself, not
//!   the nearest vertex, lands on its target; a vertex landmark is the seed's
//!   row. The vertex that carries most of a landmark's weight leaves B (the
//!   seed's B is every vertex but the landmark vertices).

use crate::error::{Error, Result};
use crate::fem::solver::Cholesky;
use crate::geometry::TriangleIndex;
use crate::mesh::TriMesh;
use nalgebra::Point3;
use rayon::prelude::*;

/// A point of a template triangle held on a target point (a row of F_C).
#[derive(Clone, Copy, Debug)]
pub struct Anchor {
    pub triangle: usize,
    pub barycentric: [f64; 3],
    pub target: Point3<f64>,
}

/// Settings of the registration (the seed's values by default, but β:
/// module docs).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct DenseOptions {
    /// Weight α of the smoothing term (seed: 1).
    pub alpha: f64,
    /// Stop when the mean vertex update of a round is below this (mm;
    /// seed: 10⁻³).
    pub tolerance: f64,
    pub max_rounds: usize,
    /// Weight β of the landmark rows F_C (module docs: 100; the seed's
    /// equal weights are 1).
    pub landmark_weight: f64,
}

impl Default for DenseOptions {
    fn default() -> Self {
        DenseOptions {
            alpha: 1.0,
            tolerance: 1e-3,
            max_rounds: 15,
            landmark_weight: 100.0,
        }
    }
}

/// The registered surface and how it got there.
#[derive(Clone, Debug)]
pub struct DenseFit {
    pub vertices: Vec<Point3<f64>>,
    /// Mean vertex update of each round (mm).
    pub updates: Vec<f64>,
    pub converged: bool,
}

/// Register `surface` (its current vertices the starting point) onto
/// `target`, its `anchors` held on their targets (module docs).
pub fn register(
    surface: &TriMesh,
    target: &TriangleIndex,
    anchors: &[Anchor],
    opts: &DenseOptions,
) -> Result<DenseFit> {
    if !(opts.alpha > 0.0 && opts.alpha.is_finite()) {
        return Err(Error::input(format!(
            "smoothing weight α = {} must be finite and > 0",
            opts.alpha
        )));
    }
    if !(opts.landmark_weight > 0.0 && opts.landmark_weight.is_finite()) {
        return Err(Error::input(format!(
            "landmark weight β = {} must be finite and > 0",
            opts.landmark_weight
        )));
    }
    let n = surface.vertices.len();
    let in_b = projected_vertices(n, surface, anchors)?;
    let mut system =
        NormalEquations::new(surface, &in_b, anchors, opts.alpha, opts.landmark_weight)?;
    let mut v = surface.vertices.clone();
    let mut updates = Vec::new();
    for _ in 0..opts.max_rounds {
        // Step 3: the closest points of the patient surface.
        let projected: Vec<Point3<f64>> = v
            .par_iter()
            .zip(&in_b)
            .map(|(p, &b)| if b { target.closest_point(p).point } else { *p })
            .collect();
        // Step 4: the least-squares compromise of eq. 5.
        let next = system.solve(&projected, &in_b, anchors);
        let update = next
            .iter()
            .zip(&v)
            .map(|(a, b)| (a - b).norm())
            .sum::<f64>()
            / n as f64;
        v = next;
        updates.push(update);
        if update < opts.tolerance {
            return Ok(DenseFit {
                vertices: v,
                updates,
                converged: true,
            });
        }
    }
    Ok(DenseFit {
        vertices: v,
        updates,
        converged: false,
    })
}

/// B: every vertex on a triangle but those carrying most of an anchor's
/// weight.
fn projected_vertices(n: usize, surface: &TriMesh, anchors: &[Anchor]) -> Result<Vec<bool>> {
    let mut used = vec![false; n];
    for t in &surface.triangles {
        for &v in t {
            used[v] = true;
        }
    }
    for (k, a) in anchors.iter().enumerate() {
        let Some(t) = surface.triangles.get(a.triangle) else {
            return Err(Error::input(format!(
                "landmark {} lies on triangle {} of a surface with {}",
                k + 1,
                a.triangle,
                surface.triangles.len()
            )));
        };
        let main = (0..3)
            .max_by(|&i, &j| a.barycentric[i].total_cmp(&a.barycentric[j]))
            .unwrap_or(0);
        used[t[main]] = false;
    }
    Ok(used)
}

/// AᵀA of eq. 6, factored once, and what its right-hand side needs.
struct NormalEquations {
    factor: Cholesky,
    /// Each anchor's triangle vertices and weights (its row of F_C).
    anchor_rows: Vec<[(usize, f64); 3]>,
    /// Vertices on no triangle: held where they are (a row of their own).
    loose: Vec<(usize, Point3<f64>)>,
    /// β, the anchor rows' weight.
    beta: f64,
}

impl NormalEquations {
    /// Σ_B e_p e_pᵀ + β Σ_C b_k b_kᵀ + α Σ_i l_i l_iᵀ, with b_k the
    /// barycentric row of anchor k and l_i = e_i − (1/n_i) Σ_{j∈i^C} e_j
    /// (eq. 4).
    fn new(
        surface: &TriMesh,
        in_b: &[bool],
        anchors: &[Anchor],
        alpha: f64,
        beta: f64,
    ) -> Result<Self> {
        let n = surface.vertices.len();
        let nbrs = crate::mesh::topology::vertex_neighbours(n, &surface.triangles);
        let anchor_rows: Vec<[(usize, f64); 3]> = anchors
            .iter()
            .map(|a| {
                let t = surface.triangles[a.triangle];
                [0, 1, 2].map(|k| (t[k], a.barycentric[k]))
            })
            .collect();
        let loose: Vec<(usize, Point3<f64>)> = (0..n)
            .filter(|&i| nbrs[i].is_empty())
            .map(|i| (i, surface.vertices[i]))
            .collect();
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        let mut outer = |row: &[(usize, f64)], w: f64| {
            for &(a, ca) in row {
                for &(b, cb) in row {
                    if a <= b {
                        entries.push((b, a, w * ca * cb));
                    }
                }
            }
        };
        for (i, &b) in in_b.iter().enumerate() {
            if b {
                outer(&[(i, 1.0)], 1.0);
            }
        }
        for row in &anchor_rows {
            outer(row, beta);
        }
        for &(i, _) in &loose {
            outer(&[(i, 1.0)], 1.0);
        }
        for (i, ni) in nbrs.iter().enumerate() {
            if !ni.is_empty() {
                let mut row = vec![(i, 1.0)];
                row.extend(ni.iter().map(|&j| (j, -1.0 / ni.len() as f64)));
                outer(&row, alpha);
            }
        }
        let (col_ptr, row_idx, values) = upper_csc(n, entries);
        let mut factor = Cholesky::analyse_upper(n, &col_ptr, &row_idx)?;
        factor
            .factorize_upper(&col_ptr, &row_idx, &values)
            .map_err(|_| {
                Error::input("the surface registration's normal equations are singular".to_string())
            })?;
        Ok(NormalEquations {
            factor,
            anchor_rows,
            loose,
            beta,
        })
    }

    /// V′ = (AᵀA)⁻¹ Aᵀ b for the projected points and the anchors' targets.
    fn solve(
        &mut self,
        projected: &[Point3<f64>],
        in_b: &[bool],
        anchors: &[Anchor],
    ) -> Vec<Point3<f64>> {
        let n = projected.len();
        let mut rhs = vec![0.0; 3 * n];
        let mut add = |i: usize, w: f64, p: &Point3<f64>| {
            for k in 0..3 {
                rhs[k * n + i] += w * p[k];
            }
        };
        for (i, (p, &b)) in projected.iter().zip(in_b).enumerate() {
            if b {
                add(i, 1.0, p);
            }
        }
        for (row, a) in self.anchor_rows.iter().zip(anchors) {
            for &(i, w) in row {
                add(i, self.beta * w, &a.target);
            }
        }
        for (i, p) in &self.loose {
            add(*i, 1.0, p);
        }
        self.factor.solve_in_place(&mut rhs);
        (0..n)
            .map(|i| Point3::new(rhs[i], rhs[n + i], rhs[2 * n + i]))
            .collect()
    }
}

/// The upper triangle of a symmetric matrix from (column, row, value)
/// entries with row ≤ column, duplicates summed: CSC, rows sorted.
fn upper_csc(
    n: usize,
    mut entries: Vec<(usize, usize, f64)>,
) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    entries.sort_by_key(|x| (x.0, x.1));
    let mut col_ptr = vec![0usize; n + 1];
    let (mut row_idx, mut values): (Vec<usize>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut last = None;
    for (col, row, v) in entries {
        if last == Some((col, row)) {
            *values.last_mut().expect("an entry") += v;
        } else {
            row_idx.push(row);
            values.push(v);
            col_ptr[col + 1] += 1;
            last = Some((col, row));
        }
    }
    for c in 0..n {
        col_ptr[c + 1] += col_ptr[c];
    }
    (col_ptr, row_idx, values)
}
