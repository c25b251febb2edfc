//! Moving least squares deformation (seed 002 §3.3; Schaefer, McPhail and
//! Warren 2006, in 3D as Zhu and Gortler 2007).
//!
//! Handles p_i ↦ q_i. At each point v the best transformation of the
//! handles, weighted by their distance to v, moves v: with the weighted
//! centroids (eq. 5) p* = Σ w_i p_i / Σ w_i, q* likewise, and p̃_i = p_i − p*,
//! q̃_i = q_i − q*,
//!
//! - affine (eqs. 7–9): A minimises Σ w_i ‖A p̃_i − q̃_i‖², the normal
//!   equations' A = (Σ w_i q̃_i p̃_iᵀ)(Σ w_i p̃_i p̃_iᵀ)⁻¹;
//! - rigid (eq. 12): R is the rotation maximising tr(Rᵀ C), C = Σ w_i q̃_i p̃_iᵀ:
//!   with C = U Σ Vᵀ, R = U diag(1, 1, det(U Vᵀ)) Vᵀ. The seed takes V Uᵀ of
//!   the transposed product, the same rotation when det(C) > 0; when the
//!   weighted handles are closer to a mirror image (det(C) < 0) that is a
//!   reflection, and the last singular pair's sign is flipped (Kabsch 1976,
//!   1978:
//!   the best proper rotation);
//!
//! and f(v) = M (v − p*) + q* (eq. 6, column vectors).
//!
//! The weights w_i = w(‖p_i − v‖ / R), R the effect radius (eq. 11). The seed
//! prints (1 − x)⁴ (1 + x), which is not smooth at the handle: its slope at
//! x = 0 is −3, so each w_i is a cone at p_i and the deformation has a kink
//! there. It resembles Wendland's C2 function ψ₃,₁ = (1 − x)⁴ (4x + 1)
//! (Wendland 1995), whose slope at 0 is 0: that is the default, the seed's
//! kept as an option. Schaefer's inverse-distance weight 1/r² is the third;
//! it is infinite at a handle, so that deformation interpolates (f(p_i) =
//! q_i); the compact weights do not, for affine or rigid alike.
//!
//! Where the weights do not determine a transformation, the point takes the
//! next one that is determined, and the result counts it: fewer than four
//! handles in range, or in range but nearly coplanar, make the affine
//! moment matrix near singular (rigid instead, blended with the affine fit
//! as it becomes determined: [`affine_share`]); one handle in range (or several
//! on a line through the centroid's frame) leaves the rotation undetermined
//! (the translation q* − p* instead); no handle in range leaves v where it
//! is.
//!
//! The effect radius is fixed (`radius`) or, by default, adaptive: at each
//! point 1.5 × its distance to its tenth-nearest handle, so every point has
//! ten handles in range wherever it is (a fixed radius that does this for a
//! head's farthest vertex, under the neck, spans the whole head; one that
//! does not tears the face where points have one or two handles in range).
//! Ten, not six: the handles around the mouth (subnasale, the philtrum, the
//! lips, prosthion) lie near the midsagittal plane, and with six an affine
//! fit there extrapolated across it in spikes (phantom S00 → S01, D 3.2 mm
//! against 0.98 mm with ten). The weights vary continuously with the point,
//! but the deformation is only C0 where the tenth-nearest handle changes.

use super::lanes::{Handles, Moments, Path, Weight, CHUNK, NEAREST};
use super::rotation::{rotation, rotations};
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

/// The transformation fitted at each point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transform {
    Affine,
    Rigid,
}

/// The weight of eq. 11's role.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WeightKind {
    /// Wendland's ψ₃,₁ = (1 − x)⁴ (4x + 1): C2, compact (the default).
    Wendland,
    /// The seed's printed (1 − x)⁴ (1 + x): compact, a kink at each handle.
    Seed,
    /// 1/r² (Schaefer et al., α = 1): global, interpolating.
    InverseDistance,
}

/// The adaptive radius at a point: its distance to this nearest handle …
pub const DEFAULT_HANDLES_IN_RANGE: usize = NEAREST;
/// … times this, so that the tenth has a weight well above zero.
pub const DEFAULT_RADIUS_FACTOR: f64 = 1.5;

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct MlsOptions {
    pub transform: Transform,
    pub weight: WeightKind,
    /// The effect radius R of the compact weights (input units); None:
    /// adaptive, at each point [`DEFAULT_RADIUS_FACTOR`] × its distance to
    /// its [`DEFAULT_HANDLES_IN_RANGE`]-th nearest handle.
    pub radius: Option<f64>,
}

impl Default for MlsOptions {
    fn default() -> Self {
        MlsOptions {
            transform: Transform::Rigid,
            weight: WeightKind::Wendland,
            radius: None,
        }
    }
}

/// The deformed points and how many took a lesser transformation.
#[derive(Clone, Debug)]
pub struct Deformed {
    pub points: Vec<Point3<f64>>,
    pub report: MlsReport,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct MlsReport {
    /// The effect radius: fixed, or the adaptive one's smallest, median
    /// and largest over the points (None for inverse-distance weights).
    pub radius: Option<Radius>,
    /// Points where the affine moment matrix was near singular: moved
    /// rigidly, or by a blend of the two fits.
    pub rigid_instead: usize,
    pub blended: usize,
    /// Points where the rotation was undetermined: translated.
    pub translated: usize,
    /// Points with no handle in range: not moved.
    pub unmoved: usize,
    /// The largest distance from a handle's image f(p_i) to q_i.
    pub max_handle_residual: f64,
    pub seconds: f64,
}

impl MlsReport {
    /// The points that took another transformation than the one asked
    /// for, in words (empty when none did).
    pub fn exceptions(&self) -> String {
        let parts: Vec<String> = [
            (
                self.rigid_instead,
                "moved rigidly (too few feature points in range for an affine fit)",
            ),
            (self.blended, "blended between the affine and the rigid fit"),
            (self.translated, "translated"),
            (self.unmoved, "not moved"),
        ]
        .iter()
        .filter(|x| x.0 > 0)
        .map(|(n, what)| format!("{n} {what}"))
        .collect();
        parts.join(", ")
    }
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Radius {
    Fixed { radius: f64 },
    Adaptive { min: f64, median: f64, max: f64 },
}

impl std::fmt::Display for Radius {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Radius::Fixed { radius } => write!(f, "radius {radius:.2}"),
            Radius::Adaptive { min, median, max } => {
                write!(
                    f,
                    "adaptive radius {min:.2} / {median:.2} / {max:.2} (min / median / max)"
                )
            }
        }
    }
}

/// What one point's transformation was.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Fit {
    Full,
    /// Affine and rigid blended (the handles in range nearly coplanar).
    Blended,
    RigidInstead,
    Translated,
    Unmoved,
}

/// A fitted moving least squares deformation: the handles and the weight.
pub struct Mls {
    from: Vec<Point3<f64>>,
    to: Vec<Point3<f64>>,
    handles: Handles,
    opts: MlsOptions,
}

impl Mls {
    /// Handles `from` ↦ `to`; refuses lists of different lengths, fewer
    /// than 3 handles, non-finite coordinates and a radius ≤ 0.
    pub fn new(from: &[Point3<f64>], to: &[Point3<f64>], opts: MlsOptions) -> Result<Mls> {
        if from.len() != to.len() {
            return Err(Error::input(format!(
                "{} source handles but {} targets: they must correspond one to one",
                from.len(),
                to.len()
            )));
        }
        if from.len() < 3 {
            return Err(Error::input(format!(
                "{} handles: moving least squares needs at least 3 (4 for an affine fit)",
                from.len()
            )));
        }
        if from
            .iter()
            .chain(to)
            .any(|p| !p.iter().all(|x| x.is_finite()))
        {
            return Err(Error::input("a handle has a non-finite coordinate"));
        }
        if let Some(r) = opts.radius {
            if !(r > 0.0 && r.is_finite()) {
                return Err(Error::input(format!("effect radius {r}: it must be > 0")));
            }
        }
        Ok(Mls {
            from: from.to_vec(),
            to: to.to_vec(),
            handles: Handles::new(from, to),
            opts,
        })
    }

    /// 1/R at each point of a chunk: fixed, adaptive, or unused (0, for
    /// inverse-distance weights). The adaptive radius with fewer than ten
    /// handles is 1.5 × the distance to the farthest.
    fn inverse_radii(&self, path: Path, c: &[Point3<f64>; CHUNK]) -> [f64; CHUNK] {
        match (self.opts.weight, self.opts.radius) {
            (WeightKind::InverseDistance, _) => [0.0; CHUNK],
            (_, Some(r)) => [1.0 / r; CHUNK],
            (_, None) => {
                let d = self.handles.kth_nearest(path, c);
                std::array::from_fn(|l| {
                    let d = match d[l].is_finite() {
                        true => d[l],
                        false => self
                            .from
                            .iter()
                            .map(|p| (p - c[l]).norm())
                            .fold(0.0, f64::max),
                    };
                    1.0 / (DEFAULT_RADIUS_FACTOR * d)
                })
            }
        }
    }

    /// f at every point, in parallel (each point's sums in one fixed order:
    /// the same bits for any thread count).
    pub fn deform(&self, points: &[Point3<f64>]) -> Result<Deformed> {
        let t = std::time::Instant::now();
        if points.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(Error::input(
                "a point to deform has a non-finite coordinate",
            ));
        }
        let weight = match self.opts.weight {
            WeightKind::Wendland => Weight::Wendland,
            WeightKind::Seed => Weight::Seed,
            WeightKind::InverseDistance => Weight::InverseSquare,
        };
        let path = Path::best();
        let one = |c: &[Point3<f64>; CHUNK]| {
            let inv = self.inverse_radii(path, c);
            let spread = self.opts.transform == Transform::Affine;
            let m = self.handles.moments(path, weight, &inv, c, spread);
            let centred = m.map(|m| Centred::of(&m, spread));
            // Rigid: the chunk's rotations together, in lanes; affine needs
            // one only where its fit is not determined, and finds it then.
            let batch = match self.opts.transform {
                Transform::Rigid => {
                    rotations(path, &centred.map(|k| k.map_or(Matrix3::zeros(), |k| k.c)))
                }
                Transform::Affine => [None; CHUNK],
            };
            std::array::from_fn::<_, CHUNK, _>(|l| {
                let rigid = |k: &Centred| match self.opts.transform {
                    Transform::Rigid => batch[l],
                    Transform::Affine => rotation(path, &k.c),
                };
                (self.at(&m[l], centred[l].as_ref(), &c[l], rigid), inv[l])
            })
        };
        let mut moved: Vec<((Point3<f64>, Fit), f64)> =
            chunked(points).par_iter().flat_map_iter(one).collect();
        moved.truncate(points.len());
        let count = |f: Fit| moved.iter().filter(|m| m.0 .1 == f).count();
        let max_handle_residual = self
            .from
            .iter()
            .zip(&self.to)
            .map(|(p, q)| (one(&[*p; CHUNK])[0].0 .0 - q).norm())
            .fold(0.0, f64::max);
        let radius = match (self.opts.weight, self.opts.radius) {
            (WeightKind::InverseDistance, _) => None,
            (_, Some(radius)) => Some(Radius::Fixed { radius }),
            (_, None) => {
                let mut r: Vec<f64> = moved.iter().map(|m| 1.0 / m.1).collect();
                let half = r.len() / 2;
                (!r.is_empty()).then(|| Radius::Adaptive {
                    min: r.iter().copied().fold(f64::INFINITY, f64::min),
                    max: r.iter().copied().fold(0.0, f64::max),
                    median: *r.select_nth_unstable_by(half, f64::total_cmp).1,
                })
            }
        };
        Ok(Deformed {
            report: MlsReport {
                radius,
                rigid_instead: count(Fit::RigidInstead),
                blended: count(Fit::Blended),
                translated: count(Fit::Translated),
                unmoved: count(Fit::Unmoved),
                max_handle_residual,
                seconds: t.elapsed().as_secs_f64(),
            },
            points: moved.into_iter().map(|m| m.0 .0).collect(),
        })
    }

    /// f(v) (eq. 6) from the moments about v (centred where W is finite
    /// and positive), and which transformation made it; `rigid` gives the
    /// rotation of eq. 12.
    fn at(
        &self,
        m: &Moments,
        centred: Option<&Centred>,
        v: &Point3<f64>,
        rigid: impl FnOnce(&Centred) -> Option<Matrix3<f64>>,
    ) -> (Point3<f64>, Fit) {
        if !m.w.is_finite() {
            // 1/r² at a handle: f(p_i) = q_i.
            let i = (0..self.from.len())
                .min_by(|&a, &b| {
                    (self.from[a] - v)
                        .norm()
                        .total_cmp(&(self.from[b] - v).norm())
                })
                .expect("three handles or more");
            return (self.to[i], Fit::Full);
        }
        let Some(k) = centred else {
            return (*v, Fit::Unmoved);
        };
        let (step, fit) = transform_step(k, self.opts.transform, rigid);
        (v + step, fit)
    }
}

/// The points in chunks of [`CHUNK`], the last padded with copies of its
/// last point.
fn chunked(points: &[Point3<f64>]) -> Vec<[Point3<f64>; CHUNK]> {
    points
        .chunks(CHUNK)
        .map(|c| std::array::from_fn(|l| c[l.min(c.len() - 1)]))
        .collect()
}

/// The weighted centroids p*, q* (eq. 5) and moment matrices about a point
/// v, v the origin of d_i and e_i.
#[derive(Clone, Copy)]
struct Centred {
    p: Vector3<f64>,
    q: Vector3<f64>,
    /// Σ w p̃ p̃ᵀ (zero where the moments were summed without the spread:
    /// the rigid fit does not use it).
    pp: Matrix3<f64>,
    /// C = Σ w q̃ p̃ᵀ.
    c: Matrix3<f64>,
}

impl Centred {
    /// From the moments (with or without their spread); None where W is
    /// not finite and positive.
    fn of(m: &Moments, spread: bool) -> Option<Centred> {
        if !(m.w > 0.0 && m.w.is_finite()) {
            return None;
        }
        let p = Vector3::from(m.p) / m.w;
        let q = Vector3::from(m.q) / m.w;
        // Σ w p̃ p̃ᵀ = Σ w d dᵀ − W p* p*ᵀ, and C likewise.
        let [xx, xy, xz, yy, yz, zz] = m.pp;
        let pp = match spread {
            true => Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz) - p * p.transpose() * m.w,
            false => Matrix3::zeros(),
        };
        let c = Matrix3::from_row_slice(&m.pq).transpose() - q * p.transpose() * m.w;
        Some(Centred { p, q, pp, c })
    }
}

/// f(v) − v: M (0 − p*) + q*, and the transformation it took; `rotation`
/// gives the rigid fit's R.
fn transform_step(
    k: &Centred,
    transform: Transform,
    rotation: impl FnOnce(&Centred) -> Option<Matrix3<f64>>,
) -> (Vector3<f64>, Fit) {
    let (p, q, pp, c) = (k.p, k.q, k.pp, k.c);
    let scale = pp.trace();
    let rigid = || match rotation(k) {
        Some(r) => (q - r * p, Fit::Full),
        None => (q - p, Fit::Translated),
    };
    if transform == Transform::Rigid {
        return rigid();
    }
    let t = affine_share(&pp, scale);
    if t == 0.0 {
        let (step, fit) = rigid();
        return (
            step,
            if fit == Fit::Full {
                Fit::RigidInstead
            } else {
                fit
            },
        );
    }
    let Some(a) = pp.try_inverse().map(|inv| c * inv) else {
        return rigid();
    };
    if t == 1.0 {
        return (q - a * p, Fit::Full);
    }
    (t * (q - a * p) + (1.0 - t) * rigid().0, Fit::Blended)
}

/// Below this conditioning of the affine fit the rigid one is used …
pub const AFFINE_NONE: f64 = 1e-3;
/// … above this the affine one, and between them a blend.
pub const AFFINE_FULL: f64 = 1e-2;

/// The affine fit's share in the step: its conditioning κ = 4 det / tr³ of
/// Σ w p̃ p̃ᵀ (λ_min / tr ≥ κ, nearly equal when the other two eigenvalues
/// are alike; isotropic handles give 4/27), 0 below [`AFFINE_NONE`]
/// (handles in range too few or nearly coplanar: A extrapolates wildly
/// across their plane), 1 above [`AFFINE_FULL`], and between them a
/// smoothstep in log κ, so that the deformation has no step where the
/// handles in range turn coplanar.
fn affine_share(pp: &Matrix3<f64>, scale: f64) -> f64 {
    if !(scale > 0.0) {
        return 0.0;
    }
    let kappa = 4.0 * pp.determinant() / scale.powi(3);
    if !(kappa > AFFINE_NONE) {
        return 0.0;
    }
    if kappa >= AFFINE_FULL {
        return 1.0;
    }
    let x = (kappa / AFFINE_NONE).ln() / (AFFINE_FULL / AFFINE_NONE).ln();
    x * x * (3.0 - 2.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn handles() -> Vec<Point3<f64>> {
        (0..36)
            .map(|i| {
                let t = i as f64;
                Point3::new(
                    60.0 * (0.7 * t).sin(),
                    50.0 * (1.3 * t).cos(),
                    40.0 * (0.37 * t).sin() + t,
                )
            })
            .collect()
    }

    fn points() -> Vec<Point3<f64>> {
        (0..500)
            .map(|i| {
                let t = i as f64 * 0.01;
                Point3::new(
                    50.0 * (3.0 * t).cos(),
                    40.0 * (5.0 * t).sin(),
                    30.0 * t.cos(),
                )
            })
            .collect()
    }

    fn rotation_about(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
        *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix()
    }

    /// The weights at a few distances against the formulas, and Wendland's
    /// slope at the handle is zero where the seed's is −3/R.
    #[test]
    fn weights_are_the_formulas() {
        let r = 10.0;
        for x in [0.0, 0.1, 0.5, 0.9, 1.0, 1.5] {
            let mut out = [0.0; 4];
            let r2 = wide::f64x4::splat((x * r) * (x * r));
            let wendland = (1.0f64 - x).max(0.0).powi(4) * (4.0 * x + 1.0);
            let seed = (1.0f64 - x).max(0.0).powi(4) * (1.0 + x);
            for (w, want) in [(Weight::Wendland, wendland), (Weight::Seed, seed)] {
                super::super::lanes::weight_on(w, 1.0 / r, r2, &mut out);
                assert!((out[0] - want).abs() < 1e-14, "x {x}: {} vs {want}", out[0]);
            }
        }
        let slope = |f: fn(f64) -> f64| (f(1e-6) - f(0.0)) / 1e-6;
        assert!(slope(|x| (1.0 - x).powi(4) * (4.0 * x + 1.0)).abs() < 1e-4);
        assert!((slope(|x| (1.0 - x).powi(4) * (1.0 + x)) + 3.0).abs() < 1e-4);
    }

    /// An affine map of the handles is reproduced exactly at every point by
    /// the affine fit, and a rigid one by the rigid fit, for each weight.
    #[test]
    fn affine_and_rigid_maps_are_reproduced() {
        let from = handles();
        let a = Matrix3::new(1.1, 0.2, -0.1, 0.05, 0.9, 0.3, -0.2, 0.1, 1.2);
        let r = rotation_about(Vector3::new(1.0, 2.0, -0.5), 0.7);
        let b = Vector3::new(3.0, -4.0, 12.0);
        for weight in [
            WeightKind::Wendland,
            WeightKind::Seed,
            WeightKind::InverseDistance,
        ] {
            for (transform, m) in [(Transform::Affine, a), (Transform::Rigid, r)] {
                let to: Vec<_> = from
                    .iter()
                    .map(|p| Point3::from(m * p.coords + b))
                    .collect();
                let opts = MlsOptions {
                    transform,
                    weight,
                    radius: None,
                };
                let d = Mls::new(&from, &to, opts)
                    .unwrap()
                    .deform(&points())
                    .unwrap();
                for (p, got) in points().iter().zip(&d.points) {
                    let want = m * p.coords + b;
                    assert!(
                        (got.coords - want).norm() < 1e-9,
                        "{weight:?} {transform:?}: {got} vs {want}"
                    );
                }
                assert_eq!((d.report.rigid_instead, d.report.translated), (0, 0));
                assert!(d.report.max_handle_residual < 1e-9);
            }
        }
    }

    /// Inverse-distance weights interpolate the handles (at and next to
    /// them); Wendland's do not, but stay within the handles' spread.
    #[test]
    fn inverse_distance_interpolates_and_the_compact_weight_smooths() {
        let from = handles();
        let to: Vec<_> = from
            .iter()
            .enumerate()
            .map(|(i, p)| p + Vector3::new((i as f64).sin(), (2.0 * i as f64).cos(), 0.5) * 3.0)
            .collect();
        for transform in [Transform::Affine, Transform::Rigid] {
            let opts = MlsOptions {
                transform,
                weight: WeightKind::InverseDistance,
                radius: None,
            };
            let mls = Mls::new(&from, &to, opts).unwrap();
            let near: Vec<_> = from
                .iter()
                .map(|p| p + Vector3::new(1e-7, 0.0, 0.0))
                .collect();
            let d = mls.deform(&near).unwrap();
            for (got, q) in d.points.iter().zip(&to) {
                assert!((got - q).norm() < 1e-4, "{transform:?}: {got} vs {q}");
            }
            assert!(d.report.max_handle_residual == 0.0);
            let w = Mls::new(
                &from,
                &to,
                MlsOptions {
                    weight: WeightKind::Wendland,
                    ..opts
                },
            )
            .unwrap()
            .deform(&from)
            .unwrap();
            assert!(
                w.report.max_handle_residual > 0.1,
                "{}",
                w.report.max_handle_residual
            );
            assert!(w.report.max_handle_residual < 6.0);
        }
    }

    /// Degenerate weights: points far from every handle stay, points with
    /// three handles in range move rigidly under an affine fit, one handle
    /// translates; the report counts them.
    #[test]
    fn too_few_handles_in_range_take_the_next_transformation() {
        let from = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(100.0, 0.0, 0.0),
        ];
        let to: Vec<_> = from
            .iter()
            .map(|p| p + Vector3::new(0.0, 0.0, 2.0))
            .collect();
        let opts = MlsOptions {
            transform: Transform::Affine,
            weight: WeightKind::Wendland,
            radius: Some(5.0),
        };
        let pts = [
            Point3::new(0.3, 0.3, 0.0),
            Point3::new(100.5, 0.0, 0.0),
            Point3::new(50.0, 0.0, 0.0),
        ];
        let d = Mls::new(&from, &to, opts).unwrap().deform(&pts).unwrap();
        assert_eq!(
            (
                d.report.rigid_instead,
                d.report.translated,
                d.report.unmoved
            ),
            (1, 1, 1)
        );
        assert!((d.points[0] - Point3::new(0.3, 0.3, 2.0)).norm() < 1e-12);
        assert!((d.points[1] - Point3::new(100.5, 0.0, 2.0)).norm() < 1e-12);
        assert_eq!(d.points[2], pts[2]);
    }

    /// Where the handles in range turn coplanar the affine deformation does
    /// not jump: a fifth handle lowered onto the plane of four others moves
    /// a point off the plane by a continuous path (every small step of the
    /// handle moves it little), through the blend into the rigid fit.
    #[test]
    fn the_affine_fit_turns_rigid_without_a_step() {
        let base = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(10.0, 0.0, 0.0),
            Point3::new(0.0, 10.0, 0.0),
            Point3::new(10.0, 10.0, 0.0),
        ];
        let v = [Point3::new(5.0, 5.0, 6.0)];
        let a = Matrix3::new(1.2, 0.1, 0.0, 0.0, 0.9, 0.2, 0.1, 0.0, 1.1);
        let at = |h: f64| {
            let mut from = base.to_vec();
            from.push(Point3::new(5.0, 4.0, h));
            // An affine map of the plane's handles, the fifth off it by 3.
            let to: Vec<_> = from
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    Point3::from(a * p.coords + Vector3::z() * if i == 4 { 3.0 } else { 0.0 })
                })
                .collect();
            let opts = MlsOptions {
                transform: Transform::Affine,
                weight: WeightKind::Wendland,
                radius: Some(40.0),
            };
            let d = Mls::new(&from, &to, opts).unwrap().deform(&v).unwrap();
            (d.points[0], d.report)
        };
        let (mut kinds, mut worst) = ([0usize; 3], 0.0f64);
        let mut last = at(2.0).0;
        for k in 1..=4000 {
            let (p, r) = at(2.0 - k as f64 * 5e-4);
            worst = worst.max((p - last).norm());
            last = p;
            kinds[0] += (r.rigid_instead == 0 && r.blended == 0) as usize;
            kinds[1] += r.blended;
            kinds[2] += r.rigid_instead;
        }
        assert!(
            kinds.iter().all(|&k| k > 0),
            "{kinds:?}: the path must pass through all three fits"
        );
        assert!(
            worst < 0.05,
            "a step of {worst} for a 5e-4 move of a handle"
        );
    }

    /// Every SIMD path gives the scalar moments and tenth-nearest distance
    /// (of a point in the middle of a chunk).
    #[test]
    fn every_path_is_the_scalar_moments() {
        let from = handles();
        let to: Vec<_> = from
            .iter()
            .map(|p| p + Vector3::new(1.0, 2.0, 3.0))
            .collect();
        let h = Handles::new(&from, &to);
        let v = Point3::new(3.0, -2.0, 5.0);
        let mut points = [Point3::new(-50.0, 7.0, 1.0); CHUNK];
        points[5] = v;
        let inv = 1.0 / 70.0;
        let mut want = Moments::default();
        for (p, q) in from.iter().zip(&to) {
            let (d, e) = (p - v, q - v);
            let x = d.norm() * inv;
            let w = if x < 1.0 {
                (1.0 - x).powi(4) * (4.0 * x + 1.0)
            } else {
                0.0
            };
            want.w += w;
            for k in 0..3 {
                want.p[k] += w * d[k];
                want.q[k] += w * e[k];
                for l in 0..3 {
                    want.pq[3 * k + l] += w * d[k] * e[l];
                }
            }
            for (m, (k, l)) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
                .into_iter()
                .enumerate()
            {
                want.pp[m] += w * d[k] * d[l];
            }
        }
        let mut r2: Vec<f64> = from.iter().map(|p| (p - v).norm_squared()).collect();
        r2.sort_by(f64::total_cmp);
        for path in Path::all() {
            let got = h.moments(path, Weight::Wendland, &[inv; CHUNK], &points, true)[5];
            let rigid = h.moments(path, Weight::Wendland, &[inv; CHUNK], &points, false)[5];
            assert_eq!(
                Moments {
                    pp: [0.0; 6],
                    ..got
                },
                rigid,
                "{path:?}"
            );
            // Alone in its chunk (handles out of its reach skipped) or beside
            // a far point (fewer skipped): the same bits.
            assert!(from
                .iter()
                .any(|p| (p - v).norm() > 70.0 && (p - points[0]).norm() < 70.0));
            let alone = h.moments(path, Weight::Wendland, &[inv; CHUNK], &[v; CHUNK], true)[5];
            assert_eq!(alone, got, "{path:?}");
            let kth = h.kth_nearest(path, &points)[5];
            assert!(
                (kth - r2[NEAREST - 1].sqrt()).abs() < 1e-12,
                "{path:?}: {kth}"
            );
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
            assert!(close(got.w, want.w), "{path:?}");
            for k in 0..9 {
                assert!(close(got.pq[k], want.pq[k]), "{path:?} pq {k}");
            }
            for k in 0..6 {
                assert!(close(got.pp[k], want.pp[k]), "{path:?} pp {k}");
            }
            for k in 0..3 {
                assert!(
                    close(got.p[k], want.p[k]) && close(got.q[k], want.q[k]),
                    "{path:?}"
                );
            }
        }
    }
}
