//! Rigid and similarity alignment of a moving surface onto a fixed one:
//! an initial guess from centroids and principal axes, then point-to-plane
//! ICP (Chen & Medioni 1992) with a linearised rotation per step.

use super::bvh::TriangleIndex;
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::{Matrix3, Point3, Rotation3, SMatrix, SVector, SymmetricEigen, Vector3};
use rayon::prelude::*;

/// x ↦ s·R·x + t.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Similarity {
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    pub scale: f64,
}

impl Similarity {
    fn new(r: &Matrix3<f64>, t: &Vector3<f64>, s: f64) -> Self {
        Similarity {
            rotation: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            translation: [t.x, t.y, t.z],
            scale: s,
        }
    }
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.rotation[i][j])
    }
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.matrix() * p.coords * self.scale + Vector3::from(self.translation))
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct IcpReport {
    pub transform: Similarity,
    pub iterations: usize,
    /// RMS of point-to-surface distances of the moving vertices, before and after.
    pub rms_initial: f64,
    pub rms_final: f64,
}

#[derive(Clone, Copy, Debug)]
pub struct IcpOptions {
    pub scale: bool,
    pub max_iterations: usize,
    /// Stop when the RMS changes by less than this fraction.
    pub tolerance: f64,
    /// At most this many moving vertices are used per iteration.
    pub max_points: usize,
    /// Ignore pairs farther than this multiple of the median distance (for
    /// partially overlapping surfaces); None uses every pair.
    pub trim: Option<f64>,
}

impl Default for IcpOptions {
    fn default() -> Self {
        IcpOptions {
            scale: false,
            max_iterations: 100,
            tolerance: 1e-6,
            max_points: 20000,
            trim: None,
        }
    }
}

fn centroid_and_axes(p: &[Point3<f64>]) -> (Point3<f64>, Matrix3<f64>, f64) {
    let n = p.len() as f64;
    let c = p.iter().fold(Vector3::zeros(), |s, x| s + x.coords) / n;
    let mut cov = Matrix3::zeros();
    for x in p {
        let d = x.coords - c;
        cov += d * d.transpose();
    }
    cov /= n;
    let e = SymmetricEigen::new(cov);
    // Axes sorted by decreasing variance.
    let mut idx = [0, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let axes = Matrix3::from_columns(&[
        e.eigenvectors.column(idx[0]).into_owned(),
        e.eigenvectors.column(idx[1]).into_owned(),
        e.eigenvectors.column(idx[2]).into_owned(),
    ]);
    (Point3::from(c), axes, cov.trace())
}

fn rms(points: &[Point3<f64>], fixed: &TriangleIndex) -> f64 {
    let s: f64 = points
        .par_iter()
        .map(|p| fixed.closest_point(p).distance.powi(2))
        .sum();
    (s / points.len() as f64).sqrt()
}

/// Align `moving` onto `fixed`.
pub fn align(moving: &TriMesh, fixed: &TriMesh, opts: IcpOptions) -> Result<IcpReport> {
    if moving.vertices.is_empty() || fixed.triangles.is_empty() {
        return Err(Error::input(
            "alignment needs a non-empty moving surface and a fixed surface with triangles",
        ));
    }
    moving.validate("moving surface")?;
    let index = TriangleIndex::new(fixed)?;
    let step = (moving.vertices.len() / opts.max_points.max(1)).max(1);
    let pts: Vec<Point3<f64>> = moving.vertices.iter().step_by(step).copied().collect();
    let rms0 = rms(&pts, &index);
    // Initial guess: centroids, principal axes (the 4 proper sign choices), scale from the spreads.
    let (cm, am, vm) = centroid_and_axes(&pts);
    let (cf, af, vf) = centroid_and_axes(&fixed.vertices);
    let s0 = if opts.scale { (vf / vm).sqrt() } else { 1.0 };
    let mut best: Option<(f64, Matrix3<f64>, Vector3<f64>, f64)> = None;
    // Also consider the identity rotation (inputs that are already roughly aligned).
    let mut candidates = vec![Matrix3::identity()];
    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let flip = Matrix3::from_diagonal(&Vector3::new(a, b, a * b));
        candidates.push(af * flip * am.transpose());
    }
    for r in candidates {
        let t = cf.coords - r * cm.coords * s0;
        let moved: Vec<Point3<f64>> = pts
            .iter()
            .map(|p| Point3::from(r * p.coords * s0 + t))
            .collect();
        let e = rms(&moved, &index);
        if best.as_ref().is_none_or(|b| e < b.0) {
            best = Some((e, r, t, s0));
        }
    }
    let (_, mut r, mut t, mut s) = best.unwrap();
    let mut prev = f64::INFINITY;
    let mut iterations = 0;
    let (mut best_e, mut best_t) = (f64::INFINITY, (r, t, s));
    for it in 0..opts.max_iterations {
        iterations = it + 1;
        let pairs: Vec<(Point3<f64>, Point3<f64>, Vector3<f64>, f64)> = pts
            .par_iter()
            .map(|p| {
                let x = Point3::from(r * p.coords * s + t);
                let c = index.closest_point(&x);
                let [a, b, cc] = index.triangles[c.triangle];
                let n = (index.vertices[b] - index.vertices[a])
                    .cross(&(index.vertices[cc] - index.vertices[a]))
                    .normalize();
                (x, c.point, n, c.distance)
            })
            .collect();
        let e = (pairs.iter().map(|x| x.3 * x.3).sum::<f64>() / pairs.len() as f64).sqrt();
        if e < best_e {
            best_e = e;
            best_t = (r, t, s);
        }
        if prev.is_finite() && (prev - e).abs() <= opts.tolerance * prev {
            break;
        }
        prev = e;
        // Optional robustness for partial overlap: drop pairs farther than trim × the median distance.
        let mut d: Vec<f64> = pairs.iter().map(|x| x.3).collect();
        d.sort_by(f64::total_cmp);
        let cut = opts
            .trim
            .map_or(f64::INFINITY, |k| k * d[d.len() / 2].max(1e-12 * (1.0 + e)));
        // Unknowns: ω (3), δt (3), σ (1): residual (x − q)·n + ω·(x̃ × n) + δt·n + σ x̃·n,
        // with x̃ = x − c about the moving centroid for conditioning.
        let c = pairs.iter().fold(Vector3::zeros(), |a, x| a + x.0.coords) / pairs.len() as f64;
        let mut ata = SMatrix::<f64, 7, 7>::zeros();
        let mut atb = SVector::<f64, 7>::zeros();
        for (x, q, n, dist) in &pairs {
            if *dist > cut {
                continue;
            }
            let xt = x.coords - c;
            let j = xt.cross(n);
            let row = SVector::<f64, 7>::from_column_slice(&[
                j.x,
                j.y,
                j.z,
                n.x,
                n.y,
                n.z,
                if opts.scale { xt.dot(n) } else { 0.0 },
            ]);
            let res = (x - q).dot(n);
            ata += row * row.transpose();
            atb -= row * res;
        }
        if !opts.scale {
            ata[(6, 6)] = 1.0;
        }
        let Some(sol) = ata.cholesky().map(|ch| ch.solve(&atb)) else {
            break;
        };
        let omega = Vector3::new(sol[0], sol[1], sol[2]);
        let dt = Vector3::new(sol[3], sol[4], sol[5]);
        let sigma = if opts.scale { sol[6] } else { 0.0 };
        let dr = Rotation3::from_scaled_axis(omega).into_inner();
        // x ↦ (1+σ)·dR·(x − c) + c + δt, composed with the current transform.
        let k = 1.0 + sigma;
        r = dr * r;
        s *= k;
        t = dr * (t - c) * k + c + dt;
    }
    // The last step is not evaluated in the loop: keep whichever is better.
    let last: Vec<Point3<f64>> = pts
        .iter()
        .map(|p| Point3::from(r * p.coords * s + t))
        .collect();
    if rms(&last, &index) > best_e {
        (r, t, s) = best_t;
    }
    let moved: Vec<Point3<f64>> = pts
        .iter()
        .map(|p| Point3::from(r * p.coords * s + t))
        .collect();
    Ok(IcpReport {
        transform: Similarity::new(&r, &t, s),
        iterations,
        rms_initial: rms0,
        rms_final: rms(&moved, &index),
    })
}
