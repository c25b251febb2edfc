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
//! The stiffness is reassembled on Ω_k at every iteration; its sparsity
//! pattern and symbolic factorisation are computed once (the growing
//! clamped set is eliminated symmetrically, keeping the pattern). A step
//! that would invert a tet is halved until it does not. The result Γ_k is
//! a closed, 2-manifold, consistently oriented surface by construction (the
//! connectivity of the icosphere it started as).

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
    /// Icosphere level of Γ0 (level 5: 10,242 nodes).
    pub resolution: usize,
    /// Prism layers through the shell.
    pub layers: usize,
    /// Largest move of a free node per iteration, as a fraction of the
    /// input's bounding-box diagonal.
    pub step: f64,
    /// Poisson ratio of the (very soft, compressible) shell material.
    pub poisson: f64,
}

impl Default for WrapOptions {
    fn default() -> Self {
        WrapOptions {
            max_iterations: 200,
            patience: 5,
            resolution: 5,
            layers: 3,
            step: 0.015,
            poisson: 0.1,
        }
    }
}

/// One iteration's figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Iteration {
    pub iteration: usize,
    pub clamped_fraction: f64,
    pub new_contacts: usize,
    /// Symmetric Hausdorff distance between Γ_k and T_S, over vertices (input units).
    pub hausdorff: f64,
    pub min_scaled_jacobian: f64,
    /// The step actually taken (fraction of the diagonal), after halvings.
    pub step: f64,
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
    pub bbox_diagonal: f64,
    /// Surface distances, area-sampled (input units): Γ → T_S and T_S → Γ.
    pub hausdorff_wrapped_to_input: f64,
    pub hausdorff_input_to_wrapped: f64,
    pub mean_wrapped_to_input: f64,
    pub mean_input_to_wrapped: f64,
    pub min_scaled_jacobian: f64,
    pub seconds: f64,
    pub history: Vec<Iteration>,
}

/// The wrapped surface, the final shell, and the report.
pub struct Wrapped {
    pub surface: TriMesh,
    pub shell: TetMesh,
    pub clamped: Vec<bool>,
    pub report: WrapReport,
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
/// figures and Γ_k.
pub fn wrap(
    ts: &TriMesh,
    opts: &WrapOptions,
    progress: &dyn Fn(&Iteration, &TriMesh),
) -> Result<Wrapped> {
    let t0 = Instant::now();
    check_input(ts)?;
    if opts.layers == 0 || opts.step <= 0.0 || opts.resolution > 7 {
        return Err(Error::input(
            "wrap needs layers ≥ 1, step > 0 and resolution ≤ 7",
        ));
    }
    let index = TriangleIndex::new(ts)?;
    let (lo, hi) = ts.bounds().expect("checked");
    let centre = nalgebra::center(&lo, &hi);
    let diag = (hi - lo).norm();
    // Γ0 encloses the bounding box (radius: half its diagonal, plus 5 %);
    // the clamped outer sphere 1.5 times as far.
    let r = 0.525 * diag;
    let mut shell = generate::spherical_shell(centre, r, 1.5 * r, opts.resolution, opts.layers);
    let sphere = generate::icosphere(opts.resolution);
    let n_gamma = sphere.vertices.len();
    let n = shell.vertices.len();
    // Γ's faces as boundary faces of Ω (normals towards the centre).
    let gamma_faces: Vec<[usize; 3]> = sphere
        .triangles
        .iter()
        .map(|t| [t[0], t[2], t[1]])
        .collect();
    let mut dirichlet = Dirichlet::new(n);
    for v in opts.layers * n_gamma..n {
        dirichlet.set_node(v, Vector3::zeros());
    }
    let lame = Material::new(1.0, opts.poisson)?.lame();
    let lame = vec![lame; shell.tets.len()];
    let mut fem = Elasticity::new(n, &shell.tets)?;
    let nbrs = crate::mesh::topology::vertex_neighbours(n_gamma, &sphere.triangles);
    let mut clamped = vec![false; n_gamma];
    let mut stuck = vec![false; n_gamma];
    let pressure = vec![1.0; n];
    let mut history = Vec::new();
    let mut stale = 0;
    let mut stop_reason = String::from("max iterations");
    let mut min_sj = quality::tet_quality(&shell).min_scaled_jacobian;
    for k in 1..=opts.max_iterations {
        let ti = Instant::now();
        let mut rhs = vec![0.0; 3 * n];
        loads::add_pressure(&shell.vertices, &gamma_faces, &pressure, &mut rhs);
        let mut u = fem.solve(&shell.vertices, &lame, 0.0, rhs, &dirichlet)?;
        let umax = (0..n_gamma)
            .filter(|&i| !clamped[i] && !stuck[i])
            .map(|i| u[i].norm())
            .fold(0.0, f64::max);
        if umax <= 0.0 || !umax.is_finite() {
            stop_reason = "no free node moves".into();
            break;
        }
        let mut step = opts.step;
        let (moved, hits) = loop {
            let s = step * diag / umax;
            let mut x: Vec<Point3<f64>> = shell
                .vertices
                .par_iter()
                .zip(&u)
                .map(|(p, d)| p + d * s)
                .collect();
            // Free nodes also slide in Γ's tangent planes; the whole move,
            // from the old position to the new, is what is checked for contact.
            smooth_free_gamma(&mut x, &nbrs, &sphere.triangles, |i| clamped[i] || stuck[i]);
            let hits: Vec<(usize, Point3<f64>)> = (0..n_gamma)
                .into_par_iter()
                .filter(|&i| !clamped[i] && !stuck[i])
                .filter_map(|i| {
                    index
                        .first_hit(&shell.vertices[i], &x[i])
                        .map(|h| (i, h.point))
                })
                .collect();
            for &(i, p) in &hits {
                x[i] = p;
            }
            let valid = |x: &[Point3<f64>]| {
                shell.tets.par_iter().all(|t| {
                    quality::tet_signed_volume(&x[t[0]], &x[t[1]], &x[t[2]], &x[t[3]]) > 0.0
                })
            };
            // Remesh behind Γ where that keeps the shell valid; else keep the
            // inner nodes where the solution took them.
            let mut respaced = x.clone();
            respace_columns(&mut respaced, &nbrs, &sphere.triangles, opts.layers);
            if valid(&respaced) {
                break (respaced, hits);
            }
            if valid(&x) {
                break (x, hits);
            }
            if step > opts.step / 8.0 {
                step *= 0.5;
                continue;
            }
            // Nodes of Γ that cannot move on without folding the shell (a
            // tent pulled too deep between clamped neighbours) stop where
            // they are: frozen like a contact, but not on T_S.
            let mut newly = 0;
            for t in &shell.tets {
                if quality::tet_signed_volume(&x[t[0]], &x[t[1]], &x[t[2]], &x[t[3]]) <= 0.0 {
                    for &v in t {
                        let i = v % n_gamma;
                        if v < (opts.layers) * n_gamma && !clamped[i] && !stuck[i] {
                            stuck[i] = true;
                            u[i] = Vector3::zeros();
                            newly += 1;
                        }
                    }
                }
            }
            if newly == 0 {
                break (shell.vertices.clone(), Vec::new());
            }
        };
        if moved == shell.vertices {
            stop_reason = "the shell cannot move further without folding".into();
            break;
        }
        shell.vertices = moved;
        for &(i, _) in &hits {
            clamped[i] = true;
        }
        for i in 0..n_gamma {
            if clamped[i] || stuck[i] {
                dirichlet.set_node(i, Vector3::zeros());
            }
        }
        let n_clamped = clamped.iter().filter(|&&c| c).count();
        let n_stuck = stuck.iter().filter(|&&c| c).count();
        min_sj = quality::tet_quality(&shell).min_scaled_jacobian;
        let gamma = gamma_surface(&shell, &sphere);
        let rec = Iteration {
            iteration: k,
            clamped_fraction: n_clamped as f64 / n_gamma as f64,
            new_contacts: hits.len(),
            hausdorff: vertex_hausdorff(&gamma, &index, ts)?,
            min_scaled_jacobian: min_sj,
            step,
            seconds: ti.elapsed().as_secs_f64(),
        };
        progress(&rec, &gamma);
        history.push(rec);
        // Patience counts from the first contact: the shell starts away from T_S.
        if n_clamped > 0 {
            stale = if hits.is_empty() { stale + 1 } else { 0 };
        }
        if n_clamped + n_stuck == n_gamma {
            stop_reason = "every node of Γ is clamped or stopped".into();
            break;
        }
        if stale >= opts.patience {
            stop_reason = format!("{} iterations without a new contact", opts.patience);
            break;
        }
    }
    let surface = gamma_surface(&shell, &sphere);
    let d = surface_distances(&surface, ts, diag / 400.0)?;
    let report = WrapReport {
        iterations: history.len(),
        stop_reason,
        gamma_vertices: n_gamma,
        shell_tets: shell.tets.len(),
        clamped_fraction: clamped.iter().filter(|&&c| c).count() as f64 / n_gamma as f64,
        bbox_diagonal: diag,
        hausdorff_wrapped_to_input: d.a_to_b.hausdorff,
        hausdorff_input_to_wrapped: d.b_to_a.hausdorff,
        mean_wrapped_to_input: d.a_to_b.mean,
        mean_input_to_wrapped: d.b_to_a.mean,
        min_scaled_jacobian: min_sj,
        seconds: t0.elapsed().as_secs_f64(),
        history,
    };
    Ok(Wrapped {
        surface,
        shell,
        clamped,
        report,
    })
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

/// Remesh the shell behind Γ_k. The first layer stands on Γ_k along its
/// outward normals, about half an edge high (as Γ wraps into concavities
/// its walls become steep, and a radial column would lie in the wall's
/// triangles and flatten the first layer); the further layers are spaced
/// geometrically (ratio 2) from there to the fixed outer node. The elastic
/// problem is solved afresh on Ω_k at every iteration, so moving inner
/// nodes changes only the stiffness, not the configuration.
fn respace_columns(
    x: &mut [Point3<f64>],
    nbrs: &[Vec<usize>],
    triangles: &[[usize; 3]],
    layers: usize,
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
            let column = (x[layers * n + i] - x[i]).norm();
            let m = normal[i].norm();
            let dir = if m > 0.0 {
                normal[i] / m
            } else {
                (x[layers * n + i] - x[i]) / column.max(1e-300)
            };
            x[i] + dir * (0.5 * h).min(column / 7.0)
        })
        .collect();
    if layers < 2 {
        return;
    }
    let total = (1u64 << (layers - 1)) as f64 - 1.0;
    for i in 0..n {
        let (a, b) = (first[i], x[layers * n + i]);
        x[n + i] = a;
        for l in 2..layers {
            let s = ((1u64 << (l - 1)) as f64 - 1.0) / total;
            x[l * n + i] = a + (b - a) * s;
        }
    }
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
    let a = gamma
        .vertices
        .par_iter()
        .map(|p| ts_index.closest_point(p).distance)
        .reduce(|| 0.0, f64::max);
    let gi = TriangleIndex::new(gamma)?;
    let b = ts
        .vertices
        .par_iter()
        .map(|p| gi.closest_point(p).distance)
        .reduce(|| 0.0, f64::max);
    Ok(a.max(b))
}
