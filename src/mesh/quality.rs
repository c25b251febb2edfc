//! Element quality: signed volumes, scaled Jacobians, inversion detection.

use super::TetMesh;
use nalgebra::Point3;
use rayon::prelude::*;

/// Signed volume of the tet (a, b, c, d): det(b − a, c − a, d − a) / 6.
pub fn tet_signed_volume(
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
    d: &Point3<f64>,
) -> f64 {
    (b - a).dot(&(c - a).cross(&(d - a))) / 6.0
}

/// Scaled Jacobian of a tet (the Verdict definition): the corner Jacobian
/// divided by the largest product of the three edge lengths at a corner,
/// times √2, so that a regular tet scores 1, a flat one 0 and an inverted one
/// a negative value.
pub fn tet_scaled_jacobian(p: &[Point3<f64>; 4]) -> f64 {
    let l0 = p[1] - p[0];
    let l1 = p[2] - p[1];
    let l2 = p[0] - p[2];
    let l3 = p[3] - p[0];
    let l4 = p[3] - p[1];
    let l5 = p[3] - p[2];
    let jac = l3.dot(&l2.cross(&l0));
    let (s0, s1, s2, s3, s4, s5) = (
        l0.norm_squared(),
        l1.norm_squared(),
        l2.norm_squared(),
        l3.norm_squared(),
        l4.norm_squared(),
        l5.norm_squared(),
    );
    let lambda = (s0 * s2 * s3)
        .max(s0 * s1 * s4)
        .max(s1 * s2 * s5)
        .max(s3 * s4 * s5);
    if lambda <= 0.0 {
        return 0.0;
    }
    (jac * std::f64::consts::SQRT_2 / lambda.sqrt()).clamp(-1.0, 1.0)
}

/// Shape of a tet (Verdict's, Knupp's algebraic shape metric): 3 (√2 J)^⅔
/// over half the sum of its six squared edge lengths, J = 6 × volume — 1 for
/// a regular tet, towards 0 as it flattens or becomes a needle or a cap, 0
/// for an inverted or flat one. The tet counterpart of the seed 000's
/// "shape skew" of hexes (skew = 1 − shape).
pub fn tet_shape(p: &[Point3<f64>; 4]) -> f64 {
    let jac = 6.0 * tet_signed_volume(&p[0], &p[1], &p[2], &p[3]);
    if jac <= 0.0 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..4 {
        for j in i + 1..4 {
            sum += (p[i] - p[j]).norm_squared();
        }
    }
    if sum <= 0.0 {
        return 0.0;
    }
    (3.0 * (std::f64::consts::SQRT_2 * jac).powf(2.0 / 3.0) / (0.5 * sum)).min(1.0)
}

/// Summary of the quality of a tet mesh.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TetQuality {
    pub min_scaled_jacobian: f64,
    pub mean_scaled_jacobian: f64,
    /// Mean and smallest [`tet_shape`].
    pub mean_shape: f64,
    pub min_shape: f64,
    /// Tets with volume ≤ 0 (inverted or flat), and their share of all (%).
    pub inverted: usize,
    pub inverted_percent: f64,
    pub min_volume: f64,
    pub max_volume: f64,
}

pub fn tet_quality(mesh: &TetMesh) -> TetQuality {
    let per: Vec<(f64, f64, f64)> = (0..mesh.tets.len())
        .into_par_iter()
        .map(|t| {
            let p = mesh.tet(t);
            (
                tet_scaled_jacobian(&p),
                tet_signed_volume(&p[0], &p[1], &p[2], &p[3]),
                tet_shape(&p),
            )
        })
        .collect();
    let n = per.len().max(1) as f64;
    let inverted = per.iter().filter(|x| x.1 <= 0.0).count();
    TetQuality {
        min_scaled_jacobian: per.iter().map(|x| x.0).fold(f64::INFINITY, f64::min),
        mean_scaled_jacobian: per.iter().map(|x| x.0).sum::<f64>() / n,
        mean_shape: per.iter().map(|x| x.2).sum::<f64>() / n,
        min_shape: per.iter().map(|x| x.2).fold(f64::INFINITY, f64::min),
        inverted,
        inverted_percent: 100.0 * inverted as f64 / n,
        min_volume: per.iter().map(|x| x.1).fold(f64::INFINITY, f64::min),
        max_volume: per.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Scaled Jacobian of every tet.
pub fn scaled_jacobians(mesh: &TetMesh) -> Vec<f64> {
    (0..mesh.tets.len())
        .into_par_iter()
        .map(|t| tet_scaled_jacobian(&mesh.tet(t)))
        .collect()
}

/// The smallest scaled Jacobian of the mesh (1 for an empty mesh).
pub fn min_scaled_jacobian(mesh: &TetMesh) -> f64 {
    scaled_jacobians(mesh).into_iter().fold(1.0, f64::min)
}

/// The first tet whose volume is not positive, with its volume. A tet counts
/// as degenerate when its volume is below 1e-14 of the cube of its longest
/// edge (round-off level), so that scale does not matter.
pub fn first_non_positive_tet(mesh: &TetMesh) -> Option<(usize, f64)> {
    (0..mesh.tets.len())
        .into_par_iter()
        .find_first(|&t| {
            let p = mesh.tet(t);
            let v = tet_signed_volume(&p[0], &p[1], &p[2], &p[3]);
            let h = longest_edge(&p);
            v <= 1e-14 * h * h * h
        })
        .map(|t| (t, mesh.signed_volume(t)))
}

fn longest_edge(p: &[Point3<f64>; 4]) -> f64 {
    let mut h: f64 = 0.0;
    for i in 0..4 {
        for j in i + 1..4 {
            h = h.max((p[i] - p[j]).norm());
        }
    }
    h
}

/// Reorient every tet with negative volume by swapping two vertices; returns how many were flipped.
pub fn orient_tets_positive(mesh: &mut TetMesh) -> usize {
    let mut flipped = 0;
    for t in 0..mesh.tets.len() {
        if mesh.signed_volume(t) < 0.0 {
            mesh.tets[t].swap(2, 3);
            flipped += 1;
        }
    }
    flipped
}
