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
    /// Move every point.
    pub fn apply_all(&self, points: &mut [Point3<f64>]) {
        for p in points {
            *p = self.apply(p);
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct IcpReport {
    pub transform: Similarity,
    /// ICP iterations of the pose kept (0 when the identity was best).
    pub iterations: usize,
    /// The symmetric RMS distance (moving samples → fixed surface and fixed
    /// samples → moved surface, combined) at the identity and at the pose
    /// kept: never larger than at the identity, which is a candidate.
    pub rms_initial: f64,
    pub rms_final: f64,
    /// The fixed surface's size: the RMS distance of its points to their
    /// centroid (area-weighted).
    pub fixed_size: f64,
}

impl IcpReport {
    /// `rms_final` over the fixed surface's size: a few per cent for the
    /// same shape well aligned; much more says the shapes, or their units,
    /// differ.
    pub fn relative_rms(&self) -> f64 {
        self.rms_final / self.fixed_size.max(f64::MIN_POSITIVE)
    }
}

#[derive(Clone, Copy, Debug)]
pub struct IcpOptions {
    pub scale: bool,
    pub max_iterations: usize,
    /// Stop when the RMS changes by less than this fraction.
    pub tolerance: f64,
    /// At most this many moving vertices are used per iteration.
    pub max_points: usize,
    /// The initial guesses are screened with at most this many points (each
    /// side) and only the best is refined with `max_points`.
    pub screen_points: usize,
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
            screen_points: 2000,
            trim: None,
        }
    }
}

/// Area-weighted centroid, principal axes (a right-handed frame, by
/// decreasing variance) and total variance (the mean squared distance to
/// the centroid) of a surface's vertices, each weighted by a third of its
/// triangles' area, so that the result does not depend on how densely the
/// surface is sampled (uniform weights where it has no triangles). The
/// variance is per unit weight: it scales as s² under a similarity of
/// scale s (the weighted sum, which the initial scale once used, scales as
/// s⁴ and gave s² as the scale: 10⁻⁶ for a skull in metres).
fn centroid_and_axes(m: &TriMesh) -> (Point3<f64>, Matrix3<f64>, f64) {
    let p = &m.vertices;
    let mut w = vec![0.0; p.len()];
    for t in &m.triangles {
        let a = (p[t[1]] - p[t[0]]).cross(&(p[t[2]] - p[t[0]])).norm() / 6.0;
        for &v in t {
            w[v] += a;
        }
    }
    let total: f64 = w.iter().sum();
    if !(total > 0.0) {
        w.iter_mut().for_each(|x| *x = 1.0);
    }
    let n: f64 = w.iter().sum();
    let c = p
        .iter()
        .zip(&w)
        .fold(Vector3::zeros(), |s, (x, wi)| s + x.coords * *wi)
        / n;
    let mut cov = Matrix3::zeros();
    for (x, wi) in p.iter().zip(&w) {
        let d = x.coords - c;
        cov += d * d.transpose() * *wi;
    }
    let e = SymmetricEigen::new(cov);
    // Axes sorted by decreasing variance.
    let mut idx = [0, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let mut axes = Matrix3::from_columns(&[
        e.eigenvectors.column(idx[0]).into_owned(),
        e.eigenvectors.column(idx[1]).into_owned(),
        e.eigenvectors.column(idx[2]).into_owned(),
    ]);
    // A right-handed frame, so that the candidate rotations built from two
    // frames are proper (no reflection).
    if axes.determinant() < 0.0 {
        axes.set_column(2, &(-axes.column(2)));
    }
    (Point3::from(c), axes, cov.trace() / n)
}

fn rms(points: &[Point3<f64>], fixed: &TriangleIndex) -> f64 {
    // Squares in parallel, summed in order: the same RMS for any thread count.
    let sq: Vec<f64> = points
        .par_iter()
        .map(|p| fixed.closest_point(p).distance.powi(2))
        .collect();
    let s: f64 = sq.iter().sum();
    (s / points.len() as f64).sqrt()
}

/// RMS of the distances both ways between the moving samples (under
/// x ↦ s·R·x + t) and the fixed surface: moving samples → fixed surface,
/// and fixed samples → the moved surface.
fn symmetric_rms(
    moving: &TriMesh,
    pts: &[Point3<f64>],
    fixed_pts: &[Point3<f64>],
    index: &TriangleIndex,
    (r, t, s): (Matrix3<f64>, Vector3<f64>, f64),
) -> f64 {
    let apply = |p: &Point3<f64>| Point3::from(r * p.coords * s + t);
    let moved: Vec<Point3<f64>> = pts.iter().map(apply).collect();
    let there = rms(&moved, index);
    let mut m = moving.clone();
    m.vertices.iter_mut().for_each(|p| *p = apply(p));
    let back = TriangleIndex::new(&m).map_or(there, |i| rms(fixed_pts, &i));
    (0.5 * (there * there + back * back)).sqrt()
}

/// Point-to-plane ICP from one initial pose; returns the best pose seen and
/// the iterations run.
fn refine(
    pts: &[Point3<f64>],
    index: &TriangleIndex,
    opts: &IcpOptions,
    (mut r, mut t, mut s): (Matrix3<f64>, Vector3<f64>, f64),
) -> ((Matrix3<f64>, Vector3<f64>, f64), usize) {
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
    if rms(&last, index) > best_e {
        (r, t, s) = best_t;
    }
    ((r, t, s), iterations)
}

/// Every `len / max`-th point (all of them when there are at most `max`).
fn subsample(points: &[Point3<f64>], max: usize) -> Vec<Point3<f64>> {
    let step = (points.len() / max.max(1)).max(1);
    points.iter().step_by(step).copied().collect()
}

/// Align `moving` onto `fixed`: ICP from each initial guess (the identity
/// and the four proper principal-axis frames, centroids matched, and with
/// `scale` the ratio of the surfaces' RMS radii, so that unknown units are
/// found from the shapes), keeping the result with the smallest symmetric
/// RMS (one-sided, a pose that tucks a part of one surface inside the other
/// can win over the right one). The guesses are screened by the same ICP on
/// `screen_points` samples, and the best one is refined again from its
/// start with `max_points` (multi-start ICP: the full cost is paid once).
/// The identity itself is a candidate, so the result is never worse than
/// no alignment.
pub fn align(moving: &TriMesh, fixed: &TriMesh, opts: IcpOptions) -> Result<IcpReport> {
    if moving.vertices.is_empty() || fixed.triangles.is_empty() {
        return Err(Error::input(
            "alignment needs a non-empty moving surface and a fixed surface with triangles",
        ));
    }
    moving.validate("moving surface")?;
    let index = TriangleIndex::new(fixed)?;
    let pts = subsample(&moving.vertices, opts.max_points);
    let fixed_pts = subsample(&fixed.vertices, opts.max_points);
    let identity = (Matrix3::identity(), Vector3::zeros(), 1.0);
    let rms0 = symmetric_rms(moving, &pts, &fixed_pts, &index, identity);
    let (cm, am, vm) = centroid_and_axes(moving);
    let (cf, af, vf) = centroid_and_axes(fixed);
    let s0 = if opts.scale { (vf / vm).sqrt() } else { 1.0 };
    let mut candidates = vec![Matrix3::identity()];
    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let flip = Matrix3::from_diagonal(&Vector3::new(a, b, a * b));
        candidates.push(af * flip * am.transpose());
    }
    let starts: Vec<_> = candidates
        .into_iter()
        .map(|r| (r, cf.coords - r * cm.coords * s0, s0))
        .collect();
    let screen = opts.screen_points.min(opts.max_points);
    let chosen = if pts.len().max(fixed_pts.len()) > screen {
        let (few, fixed_few) = (subsample(&pts, screen), subsample(&fixed_pts, screen));
        let screened = starts.iter().map(|&start| {
            let (pose, _) = refine(&few, &index, &opts, start);
            symmetric_rms(moving, &few, &fixed_few, &index, pose)
        });
        let first_best = screened
            .enumerate()
            .fold(
                (f64::INFINITY, 0),
                |b, (i, e)| if e < b.0 { (e, i) } else { b },
            )
            .1;
        vec![starts[first_best]]
    } else {
        starts
    };
    let mut best = (rms0, identity, 0);
    for start in chosen {
        let (pose, it) = refine(&pts, &index, &opts, start);
        let e = symmetric_rms(moving, &pts, &fixed_pts, &index, pose);
        if e < best.0 {
            best = (e, pose, it);
        }
    }
    let (e, (r, t, s), iterations) = best;
    Ok(IcpReport {
        transform: Similarity::new(&r, &t, s),
        iterations,
        rms_initial: rms0,
        rms_final: e,
        fixed_size: vf.sqrt(),
    })
}
