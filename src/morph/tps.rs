//! Thin-plate spline deformation from corresponding points (seed 000
//! §2.2.1; Bookstein 1989, with the smoothing of Wahba 1990 and Rohr et al.
//! 2001).
//!
//! Given landmarks x_i ↦ y_i, f minimises (eq. 1)
//!
//!   E(f) = Σ_i ‖y_i − f(x_i)‖² + γ ‖∇²f‖²,
//!
//! and has the form (eq. 2) f(x) = A x + b + Σ_i w_i φ(‖x − x_i‖): an affine
//! part and radial kernels at the landmarks. Substituted into eq. 1 (eq. 3:
//! ‖Y − Xd − ΦW‖² + γ tr(WᵀΦW)), the minimiser solves the bordered system
//!
//!   [Φ + γI  P] [W]   [Y]
//!   [Pᵀ      0] [d] = [0],      P = [x_i 1] (N × 4),
//!
//! whose last rows (PᵀW = 0) keep the affine part out of the kernels'
//! span. γ = 0 interpolates; γ > 0 trades landmark residuals for
//! smoothness (seed: γ = 0.1 mm, landmark residuals ≤ 0.02 mm). The system
//! is solved on the null space of Pᵀ by a dense Cholesky (`solve_null_space`),
//! so the same code fits 40 landmarks and the ~7,000 surface samples of a
//! volumetric interpolation (seed §2.2.3).

use super::lanes::{Coordinates, Path, Soa};
use crate::error::{Error, Result};
use crate::fem::solver::FACTOR_TASKS;
use crate::io::landmarks::Landmark;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{Conj, Mat};
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

/// The radial kernel φ of eq. 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kernel {
    /// φ(r) = r² log r: the kernel the seed prints (the bending-energy
    /// minimiser in the plane; conditionally positive definite in 3D too).
    ThinPlate,
    /// φ(r) = −r: the bending-energy minimiser of eq. 1 in 3D (the
    /// fundamental solution of Δ² in R³, up to a positive factor).
    Biharmonic,
    /// φ(r) = r³: the triharmonic kernel (minimises ∫‖∇³f‖² in R³:
    /// continues curvature across a gap where −r flattens it; Turk &
    /// O'Brien 1999 use it for implicit surfaces).
    Triharmonic,
}

impl Kernel {
    pub fn phi(self, r: f64) -> f64 {
        match self {
            Kernel::ThinPlate if r > 0.0 => r * r * r.ln(),
            Kernel::ThinPlate => 0.0,
            Kernel::Biharmonic => -r,
            Kernel::Triharmonic => r * r * r,
        }
    }

    /// φ'(r).
    pub fn dphi(self, r: f64) -> f64 {
        match self {
            Kernel::ThinPlate if r > 0.0 => r * (2.0 * r.ln() + 1.0),
            Kernel::ThinPlate => 0.0,
            Kernel::Biharmonic => -1.0,
            Kernel::Triharmonic => 3.0 * r * r,
        }
    }
}

/// A fitted thin-plate spline f(x) = A x + b + Σ w_i φ(‖x − x_i‖).
#[derive(Clone, Debug)]
pub struct Tps {
    pub kernel: Kernel,
    pub centres: Vec<Point3<f64>>,
    pub weights: Vec<Vector3<f64>>,
    pub linear: Matrix3<f64>,
    pub translation: Vector3<f64>,
    /// The centres and weights as padded columns, for [`Tps::apply_all`].
    soa: Soa,
}

/// The most centres [`Tps::fit`] takes: its dense system of 20,000 centres
/// holds 3.2 GB.
pub const MAX_CENTRES: usize = 20_000;

impl Tps {
    /// Fit f to landmarks `from` ↦ `to` with smoothing `gamma` (≥ 0; 0:
    /// interpolation). Refuses fewer than 4 landmarks, lists of different
    /// lengths, non-finite coordinates, and landmarks in a plane or on a line
    /// (the affine part is then undetermined), or repeated with γ = 0.
    pub fn fit(
        from: &[Point3<f64>],
        to: &[Point3<f64>],
        gamma: f64,
        kernel: Kernel,
    ) -> Result<Tps> {
        check_landmarks(from, to, gamma)?;
        let n = from.len();
        if n > MAX_CENTRES {
            return Err(Error::input(format!(
                "{n} centres: a thin-plate spline holds a dense {n} × {n} system ({:.1} GB); \
                 at most {MAX_CENTRES} (sample the surface more coarsely)",
                (n * n * 8) as f64 / 1e9
            )));
        }
        let (weights, d) = solve_null_space(from, to, gamma, kernel)?;
        if weights
            .iter()
            .chain(&d)
            .any(|v| !v.iter().all(|x| x.is_finite()))
        {
            return Err(Error::input(format!(
                "the thin-plate spline system of {n} landmarks is singular"
            )));
        }
        // d's rows: the coefficients of x, y, z and 1 (f = dᵀ [x 1]).
        let linear = Matrix3::from_columns(&[d[0], d[1], d[2]]);
        let det = linear.determinant();
        if !(det > 0.0) {
            return Err(Error::input(format!(
                "the landmarks' affine part is a reflection (determinant {det:.3}): it would turn the mesh \
                 inside out — left and right are swapped between the two files, or one is mirrored"
            )));
        }
        let mut tps = Tps {
            kernel,
            centres: from.to_vec(),
            weights,
            linear,
            translation: d[3],
            soa: Soa::default(),
        };
        tps.soa = Soa::new(&tps.centres, &tps.weights);
        Ok(tps)
    }

    /// f(p) (eq. 2).
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        self.apply_on(Path::best(), p)
    }

    /// f at every point, in parallel (each point's sum in the same order
    /// whatever the thread count: the same bits for any).
    pub fn apply_all(&self, points: &[Point3<f64>]) -> Vec<Point3<f64>> {
        let path = Path::best();
        points.par_iter().map(|p| self.apply_on(path, p)).collect()
    }

    /// f(p), the kernels on `path`.
    fn apply_on(&self, path: Path, p: &Point3<f64>) -> Point3<f64> {
        let radial = self.soa.radial(path, self.kernel, p);
        Point3::from(self.linear * p.coords + self.translation + radial)
    }

    /// The bending term tr(WᵀΦW) of eq. 3 (≥ 0 for both kernels, since
    /// PᵀW = 0; 0 for an affine map).
    pub fn bending_energy(&self) -> f64 {
        let mut e = 0.0;
        for (ci, wi) in self.centres.iter().zip(&self.weights) {
            for (cj, wj) in self.centres.iter().zip(&self.weights) {
                e += wi.dot(wj) * self.kernel.phi((ci - cj).norm());
            }
        }
        e
    }
}

fn check_landmarks(from: &[Point3<f64>], to: &[Point3<f64>], gamma: f64) -> Result<()> {
    if from.len() != to.len() {
        return Err(Error::input(format!(
            "{} source landmarks but {} target landmarks: they must correspond one to one",
            from.len(),
            to.len()
        )));
    }
    if from.len() < 4 {
        return Err(Error::input(format!(
            "{} landmarks: a 3D thin-plate spline needs at least 4, not all in a plane",
            from.len()
        )));
    }
    if let Some(i) = from
        .iter()
        .chain(to)
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(Error::input(format!(
            "landmark {} has a non-finite coordinate",
            i % from.len() + 1
        )));
    }
    if !(gamma >= 0.0 && gamma.is_finite()) {
        return Err(Error::input(format!(
            "smoothing γ = {gamma} must be finite and ≥ 0"
        )));
    }
    // The affine part needs the landmarks to span 3D: the smallest singular
    // value of their centred coordinates, relative to the largest.
    let n = from.len() as f64;
    let c = from.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let cov: Matrix3<f64> = from
        .iter()
        .map(|p| (p.coords - c) * (p.coords - c).transpose())
        .sum();
    // Thinner than 1/1000 of their spread, the affine part is fitted to
    // round-off and the spline throws the mesh far off (13 midline landmarks
    // 1 µm off the plane stretched a skull to ±100 m).
    let s = cov.symmetric_eigenvalues();
    let (lo, hi) = (s.min().max(0.0).sqrt(), s.max().sqrt());
    if !(lo > 1e-3 * hi) {
        return Err(Error::input(format!(
            "the source landmarks lie in a plane or on a line (their thinnest extent is {:.1e} of their widest): \
             the affine part of the thin-plate spline is undetermined; add landmarks off that plane",
            lo / hi
        )));
    }
    if gamma == 0.0 {
        let spread = (s.iter().sum::<f64>()).sqrt();
        for i in 0..from.len() {
            for j in 0..i {
                if (from[i] - from[j]).norm() <= 1e-6 * spread {
                    return Err(Error::input(format!(
                        "source landmarks {} and {} coincide (within 1e-6 of their spread): with smoothing 0 \
                         the spline must pass through both targets; use a smoothing γ > 0",
                        j + 1,
                        i + 1
                    )));
                }
            }
        }
    }
    Ok(())
}

/// Solve eq. 3's bordered system (module docs) on the null space of Pᵀ:
/// with P = H [R; 0] (Householder QR, four reflectors) and Q the last
/// N − 4 columns of H, W = Q z where (Qᵀ(Φ + γI)Q) z = QᵀY, and R d =
/// [Hᵀ(Y − (Φ + γI)W)]_{1..4}. Qᵀ(Φ + γI)Q is positive definite for
/// distinct centres (both kernels are conditionally positive definite of an
/// order the affine part covers: Wahba 1990, ch. 2), so it takes a dense
/// Cholesky (faer, the fixed split of [`FACTOR_TASKS`]: the same bits for
/// any thread count) — half the work of an LU of the bordered system.
/// Returns W and the rows of d (coefficients of x, y, z, 1).
pub(super) fn solve_null_space(
    from: &[Point3<f64>],
    to: &[Point3<f64>],
    gamma: f64,
    kernel: Kernel,
) -> Result<(Vec<Vector3<f64>>, Affine)> {
    let n = from.len();
    let (reflectors, r) = householder_qr(from);
    // Φ + γI, a column at a time (the kernels by `morph::lanes`).
    let path = Path::best();
    let coordinates = Coordinates::new(from);
    let mut a = Mat::<f64>::zeros(n, n);
    a.par_col_chunks_mut(64)
        .enumerate()
        .for_each(|(c, mut cols)| {
            for jj in 0..cols.ncols() {
                let j = c * 64 + jj;
                let out = cols.as_mut().col_mut(jj).try_as_col_major_mut().unwrap();
                let out = out.as_slice_mut();
                coordinates.column(path, kernel, &from[j], out);
                out[j] += gamma;
            }
        });
    for h in &reflectors {
        h.apply_two_sided(&mut a);
    }
    let singular = || {
        Error::input(format!(
            "the thin-plate spline system of {n} points is singular: points repeated or \
             nearly so (use a smoothing γ > 0, or fewer points)"
        ))
    };
    let par = faer::Par::rayon(FACTOR_TASKS);
    let mut block = a.as_mut().submatrix_mut(4, 4, n - 4, n - 4);
    let mut mem = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
        n - 4,
        par,
        Default::default(),
    ));
    llt::factor::cholesky_in_place(
        block.as_mut(),
        Default::default(),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|_| singular())?;
    // z = (QᵀΦ̃Q)⁻¹ QᵀY, W = H [0; z].
    let mut c = Mat::<f64>::from_fn(n, 3, |i, k| to[i][k]);
    for h in &reflectors {
        h.apply_left(&mut c);
    }
    let mut z = c.as_mut().submatrix_mut(4, 0, n - 4, 3);
    llt::solve::solve_in_place_with_conj(
        block.as_ref(),
        Conj::No,
        z.as_mut(),
        par,
        MemStack::new(&mut MemBuffer::new(StackReq::EMPTY)),
    );
    for i in 0..4 {
        for k in 0..3 {
            c[(i, k)] = 0.0;
        }
    }
    for h in reflectors.iter().rev() {
        h.apply_left(&mut c);
    }
    let weights: Vec<Vector3<f64>> = (0..n)
        .map(|i| Vector3::new(c[(i, 0)], c[(i, 1)], c[(i, 2)]))
        .collect();
    // The affine part from the residual Y − (Φ + γI)W (Φ again, not stored).
    let soa = Soa::new(from, &weights);
    let residual: Vec<Vector3<f64>> = (0..n)
        .into_par_iter()
        .map(|i| to[i].coords - soa.radial(path, kernel, &from[i]) - weights[i] * gamma)
        .collect();
    let mut top = Mat::<f64>::from_fn(n, 3, |i, k| residual[i][k]);
    for h in &reflectors {
        h.apply_left(&mut top);
    }
    let mut d = [Vector3::zeros(); 4];
    for row in (0..4).rev() {
        let mut v = Vector3::new(top[(row, 0)], top[(row, 1)], top[(row, 2)]);
        for col in row + 1..4 {
            v -= d[col] * r[row][col];
        }
        if r[row][row].abs() < 1e-300 {
            return Err(singular());
        }
        d[row] = v / r[row][row];
    }
    Ok((weights, d))
}

/// The rows of d: the coefficients of x, y, z and 1.
pub(super) type Affine = [Vector3<f64>; 4];

/// A Householder reflector H = I − τ v vᵀ, v zero above `start`.
struct Reflector {
    start: usize,
    v: Vec<f64>,
    tau: f64,
}

impl Reflector {
    /// M ← H M.
    fn apply_left(&self, m: &mut Mat<f64>) {
        for k in 0..m.ncols() {
            let s: f64 = (self.start..m.nrows()).map(|i| self.v[i] * m[(i, k)]).sum();
            for i in self.start..m.nrows() {
                m[(i, k)] -= self.tau * s * self.v[i];
            }
        }
    }

    /// A ← H A H for a symmetric A: A − v wᵀ − w vᵀ with u = τ A v and
    /// w = u − (τ vᵀu / 2) v (Golub & Van Loan §5.1.4), column by column
    /// in parallel.
    fn apply_two_sided(&self, a: &mut Mat<f64>) {
        let (n, s) = (a.nrows(), self.start);
        // u_i = τ Σ_j A_ij v_j, read down column i (A is symmetric).
        let u: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                let column = &a.col_as_slice(i)[s..];
                self.tau
                    * column
                        .iter()
                        .zip(&self.v[s..])
                        .map(|(a, v)| a * v)
                        .sum::<f64>()
            })
            .collect();
        let vu: f64 = (s..n).map(|i| self.v[i] * u[i]).sum();
        let w: Vec<f64> = (0..n)
            .map(|i| u[i] - 0.5 * self.tau * vu * self.v[i])
            .collect();
        let v = &self.v;
        a.par_col_chunks_mut(64)
            .enumerate()
            .for_each(|(c, mut cols)| {
                for jj in 0..cols.ncols() {
                    let j = c * 64 + jj;
                    let column = cols.as_mut().col_mut(jj).try_as_col_major_mut().unwrap();
                    for ((a, vi), wi) in column.as_slice_mut().iter_mut().zip(v).zip(&w) {
                        *a -= vi * w[j] + wi * v[j];
                    }
                }
            });
    }
}

/// Householder QR of P = [x_i 1] (N × 4): the four reflectors and R (4 × 4,
/// upper triangular), P = H₁H₂H₃H₄ [R; 0].
fn householder_qr(from: &[Point3<f64>]) -> (Vec<Reflector>, [[f64; 4]; 4]) {
    let n = from.len();
    let mut p: Vec<[f64; 4]> = from.iter().map(|x| [x.x, x.y, x.z, 1.0]).collect();
    let mut reflectors = Vec::with_capacity(4);
    let mut r = [[0.0; 4]; 4];
    for k in 0..4 {
        let norm = (k..n).map(|i| p[i][k] * p[i][k]).sum::<f64>().sqrt();
        let alpha = if p[k][k] > 0.0 { -norm } else { norm };
        let mut v = vec![0.0; n];
        for i in k..n {
            v[i] = p[i][k];
        }
        v[k] -= alpha;
        let vv: f64 = v[k..].iter().map(|x| x * x).sum();
        let tau = if vv > 0.0 { 2.0 / vv } else { 0.0 };
        for col in k..4 {
            let s: f64 = (k..n).map(|i| v[i] * p[i][col]).sum();
            for i in k..n {
                p[i][col] -= tau * s * v[i];
            }
        }
        r[k][k..4].copy_from_slice(&p[k][k..4]);
        reflectors.push(Reflector { start: k, v, tau });
    }
    (reflectors, r)
}

/// How a spline fitted to named landmarks meets them.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LandmarkFit {
    pub kernel: Kernel,
    pub gamma: f64,
    /// The landmarks both files name, in the source file's order.
    pub names: Vec<String>,
    /// |f(x_i) − y_i| per landmark (0 when γ = 0, up to round-off).
    pub residuals: Vec<f64>,
    pub rms_residual: f64,
    pub max_residual: f64,
    /// tr(WᵀΦW) (eq. 3's bending term).
    pub bending_energy: f64,
    /// Source landmarks the target file does not name (left out).
    pub unmatched: Vec<String>,
    /// Target landmarks the source file does not name (left out: a typo?).
    pub unmatched_target: Vec<String>,
    /// The target landmarks' RMS spread about their centroid over the
    /// source's: far from 1, the files are in different units.
    pub spread_ratio: f64,
}

impl LandmarkFit {
    /// What a user should hear: landmarks left out, units that differ.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        for (list, only, other) in [
            (&self.unmatched, "source", "target"),
            (&self.unmatched_target, "target", "source"),
        ] {
            if !list.is_empty() {
                w.push(format!(
                    "{} {only} landmarks have no namesake among the {other} ones and were left out: {}",
                    list.len(),
                    list.join(", ")
                ));
            }
        }
        if !(1.0 / 3.0..=3.0).contains(&self.spread_ratio) {
            w.push(format!(
                "the target landmarks spread {:.3}× as wide as the source ones: are the two files in the same units?",
                self.spread_ratio
            ));
        }
        w
    }
}

/// The first landmark farther from `surface` than a tenth of its bounding
/// box's diagonal, with its distance and the diagonal: landmarks in another
/// frame or unit than the mesh they should warp (skull landmarks a tissue
/// depth under a face are well within).
pub fn far_from_surface(
    surface: &crate::mesh::TriMesh,
    landmarks: &[Landmark],
) -> Result<Option<(String, f64, f64)>> {
    let index = crate::geometry::TriangleIndex::new(surface)?;
    let (lo, hi) = index.bounding_box();
    let diag = (hi - lo).norm();
    Ok(landmarks.iter().find_map(|l| {
        let d = index.closest_point(&l.point).distance;
        (d > 0.1 * diag).then(|| (l.name.clone(), d, diag))
    }))
}

/// Fit a spline from the landmarks of `from` to those of `to` with the same
/// name and surface (`vertex` on the skull and on the face are two; each at
/// most once per file; those only in `from` are left out and listed, fewer
/// than 4 in common is refused).
pub fn fit_landmarks(
    from: &[Landmark],
    to: &[Landmark],
    gamma: f64,
    kernel: Kernel,
) -> Result<(Tps, LandmarkFit)> {
    let (names, x, y, unmatched, unmatched_target) = pair_by_name(from, to)?;
    let f = Tps::fit(&x, &y, gamma, kernel)?;
    let spread = |p: &[Point3<f64>]| {
        let c = p.iter().map(|q| q.coords).sum::<Vector3<f64>>() / p.len() as f64;
        (p.iter().map(|q| (q.coords - c).norm_squared()).sum::<f64>() / p.len() as f64).sqrt()
    };
    let residuals: Vec<f64> = x
        .iter()
        .zip(&y)
        .map(|(p, q)| (f.apply(p) - q).norm())
        .collect();
    let n = residuals.len() as f64;
    let fit = LandmarkFit {
        kernel,
        gamma,
        names,
        rms_residual: (residuals.iter().map(|r| r * r).sum::<f64>() / n).sqrt(),
        max_residual: residuals.iter().copied().fold(0.0, f64::max),
        residuals,
        bending_energy: f.bending_energy().max(0.0),
        unmatched,
        unmatched_target,
        spread_ratio: spread(&y) / spread(&x),
    };
    Ok((f, fit))
}

type Pairs = (
    Vec<String>,
    Vec<Point3<f64>>,
    Vec<Point3<f64>>,
    Vec<String>,
    Vec<String>,
);

/// Corresponding positions of the names both lists hold; the names only
/// `from` holds.
fn pair_by_name(from: &[Landmark], to: &[Landmark]) -> Result<Pairs> {
    use std::collections::HashMap;
    let key = |l: &Landmark| match &l.surface {
        Some(s) => format!("{} ({s})", l.name),
        None => l.name.clone(),
    };
    let index = |l: &[Landmark], which: &str| -> Result<HashMap<String, Point3<f64>>> {
        let mut m = HashMap::new();
        for k in l {
            if m.insert(key(k), k.point).is_some() {
                return Err(Error::input(format!(
                    "the {which} landmarks name {} twice",
                    key(k)
                )));
            }
        }
        Ok(m)
    };
    let target = index(to, "target")?;
    let source = index(from, "source")?;
    let (mut names, mut x, mut y, mut unmatched) = (vec![], vec![], vec![], vec![]);
    for l in from {
        match target.get(&key(l)) {
            Some(q) => {
                names.push(key(l));
                x.push(l.point);
                y.push(*q);
            }
            None => unmatched.push(key(l)),
        }
    }
    if names.len() < 4 {
        return Err(Error::input(format!(
            "the source and target landmarks have {} names in common: a thin-plate spline needs at least 4 \
             (names are matched with their surface column, when a file has one){}{}",
            names.len(),
            if unmatched.is_empty() { String::new() } else { format!("; only in the source: {}", unmatched.join(", ")) },
            {
                let t: Vec<String> = to.iter().map(key).filter(|k| !source.contains_key(k)).collect();
                if t.is_empty() { String::new() } else { format!("; only in the target: {}", t.join(", ")) }
            }
        )));
    }
    let unmatched_target = to
        .iter()
        .map(key)
        .filter(|k| !source.contains_key(k))
        .collect();
    Ok((names, x, y, unmatched, unmatched_target))
}
