//! The best rotation between two point sets (Kabsch 1976, 1978): R
//! maximising tr(Rᵀ C) for a cross-covariance C, C's orthogonal polar
//! factor where det C > 0 (Higham's scaled Newton iteration, in lanes:
//! [`super::lanes::polar_factors`]), from C's SVD with the last singular
//! pair's sign flipped otherwise. Used by rigid MLS (seed 002 eq. 12) and the
//! rotation-aware Laplacian (seed 003 eq. 25); and the Procrustes sums both
//! take it from.

use super::lanes::{polar_factors, Path, CHUNK};
use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

/// The rotation maximising tr(Rᵀ C) (eq. 12 with Kabsch's sign) for each
/// of a chunk's C, or None where C has rank below 2 (the rotation is then
/// not determined). Where det C > 0 it is C's orthogonal polar factor, by
/// Higham's scaled Newton iteration, the chunk's together in lanes
/// ([`polar_factors`]: 4–7 steps for condition numbers up to 1e6);
/// otherwise (a mirror image, a rank-2 C) or if that does not converge,
/// from C's SVD ([`svd_rotation`]).
pub(super) fn rotations(path: Path, c: &[Matrix3<f64>; CHUNK]) -> [Option<Matrix3<f64>>; CHUNK] {
    let polar = c.map(|c| has_polar_factor(&c));
    let start = std::array::from_fn(|l| {
        // Row-major, scaled to ‖X‖_F = 1; a lane without is the identity
        // (one step).
        let x = if polar[l] {
            c[l] / c[l].norm()
        } else {
            Matrix3::identity()
        };
        std::array::from_fn(|k| x[(k / 3, k % 3)])
    });
    let (x, converged) = polar_factors(path, &start);
    std::array::from_fn(|l| match polar[l] && converged[l] {
        true => Some(Matrix3::from_row_slice(&x[l])),
        false => svd_rotation(&c[l]),
    })
}

/// [`rotations`] of any number of C, a chunk at a time on the fastest path.
pub(super) fn best_rotations(c: &[Matrix3<f64>]) -> Vec<Option<Matrix3<f64>>> {
    let path = Path::best();
    c.par_chunks(CHUNK)
        .flat_map_iter(|chunk| {
            let full =
                std::array::from_fn(|l| chunk.get(l).copied().unwrap_or_else(Matrix3::zeros));
            rotations(path, &full).into_iter().take(chunk.len())
        })
        .collect()
}

/// [`rotations`] of one C.
pub(super) fn rotation(path: Path, c: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let one = std::array::from_fn(|l| if l == 0 { *c } else { Matrix3::zeros() });
    rotations(path, &one)[0]
}

/// det C > 0, not round-off: the polar iteration applies.
fn has_polar_factor(c: &Matrix3<f64>) -> bool {
    let n2 = c.norm_squared();
    c.determinant() > 1e-9 * n2 * n2.sqrt()
}

/// [`rotations`] from C's SVD, flipping the last singular pair's sign for a
/// mirror image; None when C has rank below 2.
fn svd_rotation(c: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if c.norm_squared() == 0.0 {
        return None;
    }
    let svd = c.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let s = svd.singular_values;
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    if !(s[order[1]] > 1e-9 * s[order[0]]) {
        return None;
    }
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(order[2], order[2])] = -1.0;
    }
    Some(u * d * vt)
}

/// The sums of an orthogonal Procrustes problem p_i ↦ q_i about their
/// centroids: C = Σ (q_i − q̄)(p_i − p̄)ᵀ, Σ (p_i − p̄)(p_i − p̄)ᵀ and its
/// trace (the spread Σ ‖p_i − p̄‖²).
pub(super) struct Procrustes {
    pub c: Matrix3<f64>,
    pub pp: Matrix3<f64>,
    pub spread: f64,
}

pub(super) fn procrustes(p: &[Point3<f64>], q: &[Point3<f64>]) -> Procrustes {
    let centroid = |x: &[Point3<f64>]| {
        Point3::from(x.iter().map(|p| p.coords).sum::<Vector3<f64>>() / x.len().max(1) as f64)
    };
    let (p0, q0) = (centroid(p), centroid(q));
    let (mut c, mut pp) = (Matrix3::zeros(), Matrix3::zeros());
    for (a, b) in p.iter().zip(q) {
        let (x, y) = (a - p0, b - q0);
        c += y * x.transpose();
        pp += x * x.transpose();
    }
    Procrustes {
        c,
        spread: pp.trace(),
        pp,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotation_about(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
        *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix()
    }

    /// A mirrored target: the rigid fit is still a rotation (det +1), the
    /// best one (no rotation does better than it on the handles' energy).
    #[test]
    fn a_mirror_image_gives_a_proper_rotation() {
        let c = Matrix3::new(-2.0, 0.1, 0.0, 0.2, 1.0, 0.1, 0.0, -0.1, 0.5);
        let r = rotation(Path::best(), &c).unwrap();
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        let best = (r.transpose() * c).trace();
        for k in 0..200 {
            let t = k as f64 * 0.1;
            let q = rotation_about(Vector3::new(t.sin(), t.cos(), 0.3 * t), 0.05 * k as f64);
            assert!((q.transpose() * c).trace() <= best + 1e-12);
        }
        // Without the sign, V Uᵀ is the reflection.
        let svd = c.svd(true, true);
        assert!((svd.u.unwrap() * svd.v_t.unwrap()).determinant() < 0.0);
    }

    /// The polar iteration in lanes, on every path, gives the SVD's rotation
    /// for condition numbers from 1 to 1e8 (a rotation times a diagonal of
    /// spread singular values, mixed in a chunk with mirror images, rank-2
    /// and zero matrices, which go to the SVD), and a lane's rotation does
    /// not depend on the matrices beside it.
    #[test]
    fn the_lanes_polar_factor_is_the_svd_rotation() {
        let mut c = [Matrix3::zeros(); CHUNK];
        for (k, condition) in [1.0f64, 1e2, 1e4, 1e6, 1e8, 3.0].into_iter().enumerate() {
            let t = k as f64;
            let r = rotation_about(Vector3::new(t.sin(), 1.0, t.cos()), 0.4 + 0.7 * t);
            let v = rotation_about(Vector3::new(1.0, t, 0.5), 1.3 - 0.2 * t);
            let s = Matrix3::from_diagonal(&Vector3::new(1.0, condition, 0.5 * condition));
            c[k] = r * s * v.transpose() * (1.0 + t);
        }
        c[6] = -c[5]; // det < 0: a mirror image
        c[7] = Matrix3::new(1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0); // rank 2
        for path in Path::all() {
            let got = rotations(path, &c);
            for l in 0..CHUNK {
                let want = svd_rotation(&c[l]).unwrap();
                let r = got[l].unwrap();
                assert!(
                    (r - want).norm() < 1e-9,
                    "{path:?} lane {l}: {}",
                    (r - want).norm()
                );
                assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
                assert!((r.determinant() - 1.0).abs() < 1e-12);
            }
            // The six with det > 0 by the iteration itself, not the SVD.
            let start = c.map(|c| {
                let x = c / c.norm();
                std::array::from_fn(|k| x[(k / 3, k % 3)])
            });
            let (x, converged) = polar_factors(path, &start);
            for l in 0..6 {
                assert!(has_polar_factor(&c[l]) && converged[l], "{path:?} lane {l}");
                assert_eq!(
                    Matrix3::from_row_slice(&x[l]),
                    got[l].unwrap(),
                    "{path:?} lane {l}"
                );
            }
            // The same matrix among others: the same bits.
            let alone = rotation(path, &c[3]).unwrap();
            assert_eq!(alone, got[3].unwrap(), "{path:?}");
        }
        assert_eq!(rotation(Path::best(), &Matrix3::zeros()), None);
    }
}
