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
//! is solved by LU with partial pivoting (nalgebra: sequential, so the same
//! bits for any thread count).

use crate::error::{Error, Result};
use crate::io::landmarks::Landmark;
use nalgebra::{DMatrix, Matrix3, Point3, Vector3};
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
}

impl Kernel {
    pub fn phi(self, r: f64) -> f64 {
        match self {
            Kernel::ThinPlate if r > 0.0 => r * r * r.ln(),
            Kernel::ThinPlate => 0.0,
            Kernel::Biharmonic => -r,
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
}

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
        let (a, rhs) = bordered_system(from, to, gamma, kernel);
        let sol = a.lu().solve(&rhs).ok_or_else(|| {
            Error::input(format!(
                "the thin-plate spline system of {n} landmarks is singular: \
                 landmarks repeated with smoothing 0 (use a smoothing γ > 0)"
            ))
        })?;
        if sol.iter().any(|v| !v.is_finite()) {
            return Err(Error::input(format!(
                "the thin-plate spline system of {n} landmarks is singular"
            )));
        }
        let row = |i: usize| Vector3::new(sol[(i, 0)], sol[(i, 1)], sol[(i, 2)]);
        let weights = (0..n).map(row).collect();
        // d's rows: the coefficients of x, y, z and 1 (f = dᵀ [x 1]).
        let linear = Matrix3::from_columns(&[row(n), row(n + 1), row(n + 2)]);
        let det = linear.determinant();
        if !(det > 0.0) {
            return Err(Error::input(format!(
                "the landmarks' affine part is a reflection (determinant {det:.3}): it would turn the mesh \
                 inside out — left and right are swapped between the two files, or one is mirrored"
            )));
        }
        Ok(Tps {
            kernel,
            centres: from.to_vec(),
            weights,
            linear,
            translation: row(n + 3),
        })
    }

    /// f(p) (eq. 2).
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        let radial: Vector3<f64> = self
            .centres
            .iter()
            .zip(&self.weights)
            .map(|(c, w)| w * self.kernel.phi((p - c).norm()))
            .sum();
        Point3::from(self.linear * p.coords + self.translation + radial)
    }

    /// f at every point, in parallel (each point's sum in landmark order:
    /// the same bits for any thread count).
    pub fn apply_all(&self, points: &[Point3<f64>]) -> Vec<Point3<f64>> {
        points.par_iter().map(|p| self.apply(p)).collect()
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

/// The bordered system of eq. 3's minimiser (module docs) and its right-hand
/// side [Y; 0].
fn bordered_system(
    from: &[Point3<f64>],
    to: &[Point3<f64>],
    gamma: f64,
    kernel: Kernel,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = from.len();
    let mut a = DMatrix::zeros(n + 4, n + 4);
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] = kernel.phi((from[i] - from[j]).norm());
        }
        a[(i, i)] += gamma;
        for k in 0..3 {
            a[(i, n + k)] = from[i][k];
            a[(n + k, i)] = from[i][k];
        }
        a[(i, n + 3)] = 1.0;
        a[(n + 3, i)] = 1.0;
    }
    let mut rhs = DMatrix::zeros(n + 4, 3);
    for (i, y) in to.iter().enumerate() {
        for k in 0..3 {
            rhs[(i, k)] = y[k];
        }
    }
    (a, rhs)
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
