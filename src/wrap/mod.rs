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
    /// Times the shell's resolution halves outwards (at most `resolution`).
    pub coarsenings: usize,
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
            coarsenings: 3,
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
    pub history: Vec<Iteration>,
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
/// figures and Γ_k.
pub fn wrap(
    ts: &TriMesh,
    opts: &WrapOptions,
    progress: &dyn Fn(&Iteration, &TriMesh),
) -> Result<Wrapped> {
    let t0 = Instant::now();
    check_input(ts)?;
    if opts.step <= 0.0 || !opts.step.is_finite() || opts.resolution > 7 {
        return Err(Error::input("wrap needs step > 0 and resolution ≤ 7"));
    }
    let index = TriangleIndex::new(ts)?;
    let facing = outward_normals(ts);
    let (lo, hi) = ts.bounds().expect("checked");
    let centre = nalgebra::center(&lo, &hi);
    let diag = (hi - lo).norm();
    // Γ0 encloses the bounding box (radius: half its diagonal, plus 5 %);
    // the clamped outer sphere 1.5 times as far.
    // Γ0 encloses T_S: 5 % beyond its farthest vertex from the box centre.
    let r = 1.05
        * ts.vertices
            .iter()
            .map(|p| (p - centre).norm())
            .fold(0.0, f64::max);
    let coarsenings = opts.coarsenings.min(opts.resolution);
    let big_r = r * (1.0 + generate::graded_shell_thickness(opts.resolution, coarsenings));
    let graded = generate::graded_shell(centre, r, big_r, opts.resolution, coarsenings);
    let mut shell = graded.mesh.clone();
    let sphere = generate::icosphere(opts.resolution);
    let n_gamma = sphere.vertices.len();
    let n = shell.vertices.len();
    let outer_shell = graded.radii.len() - 1;
    let layout = Layout {
        shell: graded.shell.clone(),
        column: graded.column.clone(),
        sigma: graded
            .radii
            .iter()
            .map(|&x| (x - graded.radii[1]) / (big_r - graded.radii[1]))
            .collect(),
        outer: sphere
            .vertices
            .iter()
            .map(|d| centre + d.coords * big_r)
            .collect(),
        outer_shell,
    };
    // Γ's faces as boundary faces of Ω (normals towards the centre).
    let gamma_faces: Vec<[usize; 3]> = sphere
        .triangles
        .iter()
        .map(|t| [t[0], t[2], t[1]])
        .collect();
    let mut dirichlet = Dirichlet::new(n);
    for v in graded.offsets[outer_shell]..n {
        dirichlet.set_node(v, Vector3::zeros());
    }
    let lame = Material::new(1.0, opts.poisson)?.lame();
    let lame = vec![lame; shell.tets.len()];
    let mut fem = Elasticity::new(n, &shell.tets)?;
    let nbrs = crate::mesh::topology::vertex_neighbours(n_gamma, &sphere.triangles);
    let mut clamped = vec![false; n_gamma];
    let mut stopped = vec![false; n_gamma];
    let pressure = vec![1.0; n];
    let mut distance: Vec<f64> = shell.vertices[..n_gamma]
        .par_iter()
        .map(|p| index.closest_point(p).distance)
        .collect();
    let mut history = Vec::new();
    let mut last_step = opts.step;
    let mut stale = 0;
    let mut stop_reason = String::from("max iterations");
    let mut min_sj = quality::tet_quality(&shell).min_scaled_jacobian;
    // A tet folds when it is inverted or so flat that the assembly would
    // reject it.
    let folds =
        |x: &[Point3<f64>], t: &[usize; 4]| quality::tet_scaled_jacobian(&t.map(|v| x[v])) <= 1e-3;
    for k in 1..=opts.max_iterations {
        let ti = Instant::now();
        let mut rhs = vec![0.0; 3 * n];
        loads::add_pressure(&shell.vertices, &gamma_faces, &pressure, &mut rhs);
        let u = fem.solve(&shell.vertices, &lame, 0.0, rhs, &dirichlet)?;
        let umax = (0..n_gamma)
            .filter(|&i| !clamped[i] && !stopped[i])
            .map(|i| u[i].norm())
            .fold(0.0, f64::max);
        if umax <= 0.0 || !umax.is_finite() {
            stop_reason = "no free node moves".into();
            break;
        }
        // The step that worked last time, doubled (up to the largest):
        // halving from the largest every iteration costs trials.
        let mut step = (2.0 * last_step).min(opts.step);
        let (moved, hits, stop) = loop {
            let s = step * diag / umax;
            let mut x: Vec<Point3<f64>> = shell
                .vertices
                .par_iter()
                .zip(&u)
                .map(|(p, d)| p + d * s)
                .collect();
            // Free nodes also slide in Γ's tangent planes; the whole move,
            // from the old position to the new, is what is checked for contact.
            smooth_free_gamma(&mut x, &nbrs, &sphere.triangles, |i| {
                clamped[i] || stopped[i]
            });
            let hits: Vec<(usize, crate::geometry::bvh::Hit)> = (0..n_gamma)
                .into_par_iter()
                .filter(|&i| !clamped[i] && !stopped[i])
                .filter_map(|i| index.first_hit(&shell.vertices[i], &x[i]).map(|h| (i, h)))
                .collect();
            // A node that meets T_S from behind (from inside the bone) has come
            // in through a hole or the open bottom of the scan: it stops where
            // it was instead of clamping on the inner side.
            let (hits, behind): (Vec<_>, Vec<_>) = hits
                .into_iter()
                .partition(|(i, h)| (x[*i] - shell.vertices[*i]).dot(&facing[h.triangle]) <= 0.0);
            let hits: Vec<(usize, Point3<f64>)> =
                hits.into_iter().map(|(i, h)| (i, h.point)).collect();
            for &(i, p) in &hits {
                x[i] = p;
            }
            for &(i, _) in &behind {
                x[i] = shell.vertices[i];
            }
            // A free node that moves away from T_S has gone through a hole
            // (seed: "the potential presence of holes in T_S"): it stops
            // where it was, so that Γ spans the hole instead of entering it.
            // Away: farther than its closest approach so far by a quarter of
            // the largest step (tangential sliding alone does not trigger it).
            let mut stop: Vec<usize> = behind.iter().map(|&(i, _)| i).collect();
            let mut hit = vec![false; n_gamma];
            for &i in hits.iter().map(|(i, _)| i).chain(&stop) {
                hit[i] = true;
            }
            let away: Vec<usize> = (0..n_gamma)
                .into_par_iter()
                .filter(|&i| !clamped[i] && !stopped[i] && !hit[i])
                .filter(|&i| {
                    index.closest_point(&x[i]).distance > distance[i] + 0.25 * opts.step * diag
                })
                .collect();
            for &i in &away {
                x[i] = shell.vertices[i];
            }
            stop.extend(away);
            let valid = |x: &[Point3<f64>]| !shell.tets.par_iter().any(|t| folds(x, t));
            // Remesh behind Γ where that keeps the shell valid; else keep the
            // inner nodes where the solution took them.
            let mut respaced = x.clone();
            respace_columns(&mut respaced, &nbrs, &sphere.triangles, &layout, true);
            if valid(&respaced) {
                break (respaced, hits, stop);
            }
            let mut respaced = x.clone();
            respace_columns(&mut respaced, &nbrs, &sphere.triangles, &layout, false);
            if valid(&respaced) {
                break (respaced, hits, stop);
            }
            if valid(&x) {
                break (x, hits, stop);
            }
            // The fold may lie behind Γ (an inner node carried into a clamped
            // node's column): move the shell's inner nodes to untangle it.
            let mut untangled = TetMesh::new(x.clone(), shell.tets.clone());
            let inner: Vec<bool> = (0..n)
                .map(|v| layout.shell[v] > 0 && layout.shell[v] < outer_shell)
                .collect();
            crate::mesh::smooth::improve_quality(&mut untangled, &inner, 0.05, 20);
            if valid(&untangled.vertices) {
                break (untangled.vertices, hits, stop);
            }
            if step > opts.step / 8.0 {
                step *= 0.5;
                continue;
            }
            // At the smallest step, the nodes of the tets that still fold (a
            // tent pulled too deep between clamped neighbours, a contact that
            // would flip a triangle of Γ) go back to where they were, until
            // the shell is valid; the nodes of Γ among them stop there for
            // good, frozen like a contact but not on T_S. The old shell was
            // valid, so this ends.
            let mut x = untangled.vertices;
            let mut hits = hits;
            let mut back = vec![false; n_gamma];
            loop {
                let bad: Vec<usize> = (0..shell.tets.len())
                    .into_par_iter()
                    .filter(|&t| folds(&x, &shell.tets[t]))
                    .collect();
                if bad.is_empty() {
                    break;
                }
                for t in bad {
                    for v in shell.tets[t] {
                        x[v] = shell.vertices[v];
                        if layout.shell[v] == 0 && !clamped[v] {
                            back[v] = true;
                        }
                    }
                }
            }
            hits.retain(|&(i, _)| !back[i]);
            stop.extend((0..n_gamma).filter(|&i| back[i] && !stopped[i]));
            break (x, hits, stop);
        };
        if moved == shell.vertices {
            stop_reason = "the shell cannot move further without folding".into();
            break;
        }
        shell.vertices = moved;
        last_step = step;
        for &(i, _) in &hits {
            clamped[i] = true;
            distance[i] = 0.0;
        }
        for &i in &stop {
            stopped[i] = true;
        }
        distance
            .par_iter_mut()
            .enumerate()
            .filter(|(i, _)| !clamped[*i] && !stopped[*i])
            .for_each(|(i, d)| *d = d.min(index.closest_point(&shell.vertices[i]).distance));
        for i in 0..n_gamma {
            if clamped[i] || stopped[i] {
                dirichlet.set_node(i, Vector3::zeros());
            }
        }
        let n_clamped = clamped.iter().filter(|&&c| c).count();
        let n_stopped = stopped.iter().filter(|&&c| c).count();
        min_sj = quality::tet_quality(&shell).min_scaled_jacobian;
        let gamma = gamma_surface(&shell, &sphere);
        let rec = Iteration {
            iteration: k,
            clamped_fraction: n_clamped as f64 / n_gamma as f64,
            new_contacts: hits.len(),
            hausdorff: vertex_hausdorff(&gamma, &index, ts)?,
            min_scaled_jacobian: min_sj,
            step,
            stopped_fraction: n_stopped as f64 / n_gamma as f64,
            seconds: ti.elapsed().as_secs_f64(),
        };
        progress(&rec, &gamma);
        history.push(rec);
        // Patience counts from the first contact: the shell starts away from T_S.
        // A "new contact" is one of at least 0.1 % of Γ's nodes: with 10^4
        // nodes a trickle of single contacts in the folds would go on for
        // long after the wrap has converged (seed: N iterations "without
        // registering a new intersection").
        if n_clamped > 0 {
            let significant = hits.len() >= (n_gamma / 1000).max(1);
            stale = if significant { 0 } else { stale + 1 };
        }
        if n_clamped + n_stopped == n_gamma {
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
        stopped_fraction: stopped.iter().filter(|&&c| c).count() as f64 / n_gamma as f64,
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
        stopped,
        report,
    })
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
