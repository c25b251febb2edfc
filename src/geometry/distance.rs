//! Surface-to-surface distances: the seed's discrepancy
//! D(Γ, Γ0) = ((1/|Γ|) ∫_Γ d²(x, Γ0) dx)^{1/2} by area-weighted quadrature on
//! the triangles of Γ (not a vertex average), one-sided and symmetric
//! Hausdorff distances, mean and RMS, with exact point–surface distances.

use super::bvh::TriangleIndex;
use crate::error::Result;
use crate::mesh::TriMesh;
use nalgebra::Point3;
use rayon::prelude::*;

/// One-sided distances from the samples of a surface A to a surface B.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct OneSided {
    /// D(A, B): area-weighted RMS of d(x, B) over A.
    pub discrepancy: f64,
    /// Area-weighted mean of d(x, B) over A.
    pub mean: f64,
    /// max over the samples of A (vertices and quadrature points) of d(x, B) …
    pub hausdorff: f64,
    /// … attained at this sample of A.
    pub farthest: [f64; 3],
    pub samples: usize,
}

/// Both directions.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct SurfaceDistances {
    pub a_to_b: OneSided,
    pub b_to_a: OneSided,
    /// max of the two one-sided Hausdorff distances.
    pub hausdorff: f64,
}

/// Barycentric points and weights of a quadrature rule on a triangle: each
/// triangle is split into s² similar sub-triangles (s chosen so that their
/// edges are at most `h`), each with the degree-2 three-point rule.
fn samples(mesh: &TriMesh, t: usize, h: f64) -> Vec<(Point3<f64>, f64)> {
    let [a, b, c] = mesh.triangle(t);
    let area = 0.5 * (b - a).cross(&(c - a)).norm();
    let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
    let s = ((longest / h).ceil() as usize).clamp(1, 64);
    let n = s as f64;
    let mut out = Vec::with_capacity(3 * s * s);
    let w_sub = area / (n * n) / 3.0;
    let pt = |u: f64, v: f64| a + (b - a) * u + (c - a) * v;
    // Degree-2 rule: the three points (2/3, 1/6, 1/6) and permutations, weight 1/3 each.
    let rule = [
        [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
        [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
        [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
    ];
    for i in 0..s {
        for j in 0..s - i {
            // Upward sub-triangle with corners (i, j), (i+1, j), (i, j+1) in units of 1/s.
            let (i, j) = (i as f64, j as f64);
            for r in &rule {
                let u = (i + r[1]) / n;
                let v = (j + r[2]) / n;
                out.push((pt(u, v), w_sub));
            }
            if i + j + 1.0 < n {
                // Downward sub-triangle (i+1, j), (i, j+1), (i+1, j+1).
                for r in &rule {
                    let u = (i + 1.0 - r[1]) / n;
                    let v = (j + 1.0 - r[2]) / n;
                    out.push((pt(u, v), w_sub));
                }
            }
        }
    }
    out
}

/// Distances from A to B. `h` is the sampling resolution on A (quadrature
/// sub-triangle edge); the vertices of A are sampled too for the Hausdorff term.
pub fn one_sided(a: &TriMesh, b: &TriangleIndex, h: f64) -> OneSided {
    one_sided_where(a, b, h, &|_| true)
}

/// [`one_sided`] over the samples of A for which `keep` holds (e.g. outside
/// regions where the distance is not meaningful); `samples` counts those.
pub fn one_sided_where(
    a: &TriMesh,
    b: &TriangleIndex,
    h: f64,
    keep: &(dyn Fn(&Point3<f64>) -> bool + Sync),
) -> OneSided {
    let q = quadrature(a, b, h, keep);
    let vmax = a
        .vertices
        .par_iter()
        .filter(|p| keep(p))
        .map(|p| (b.closest_point(p).distance, *p))
        .reduce(
            || (0.0, Point3::origin()),
            |x, y| if y.0 > x.0 { y } else { x },
        );
    let mx = if vmax.0 > q.max.0 { vmax } else { q.max };
    let w = q.weight.max(f64::MIN_POSITIVE);
    OneSided {
        discrepancy: (q.squares / w).sqrt(),
        mean: q.sum / w,
        hausdorff: mx.0,
        farthest: [mx.1.x, mx.1.y, mx.1.z],
        samples: q.samples + a.vertices.iter().filter(|p| keep(p)).count(),
    }
}

/// D(A, B) alone: the `discrepancy` of [`one_sided`] (the same value),
/// without the vertices' distances that its Hausdorff term adds (a
/// seventh of the queries with three samples per triangle and twice as
/// many triangles as vertices).
pub fn discrepancy(a: &TriMesh, b: &TriangleIndex, h: f64) -> f64 {
    let q = quadrature(a, b, h, &|_| true);
    (q.squares / q.weight.max(f64::MIN_POSITIVE)).sqrt()
}

/// The quadrature's sums over the kept samples of A: Σw·d², Σw·d, Σw, the
/// largest d and where, the number of samples.
struct Quadrature {
    squares: f64,
    sum: f64,
    weight: f64,
    max: (f64, Point3<f64>),
    samples: usize,
}

/// The sums of the degree-2 rule of [`samples`] over A's triangles, with
/// exact distances to B.
fn quadrature(
    a: &TriMesh,
    b: &TriangleIndex,
    h: f64,
    keep: &(dyn Fn(&Point3<f64>) -> bool + Sync),
) -> Quadrature {
    let empty = || Quadrature {
        squares: 0.0,
        sum: 0.0,
        weight: 0.0,
        max: (0.0, Point3::origin()),
        samples: 0,
    };
    // Per triangle in parallel, summed in triangle order: the same sums for
    // any thread count.
    let per_tri: Vec<Quadrature> = (0..a.triangles.len())
        .into_par_iter()
        .map(|t| {
            let mut q = empty();
            for (p, wt) in samples(a, t, h) {
                if !keep(&p) {
                    continue;
                }
                let d = b.closest_point(&p).distance;
                q.squares += wt * d * d;
                q.sum += wt * d;
                q.weight += wt;
                if d > q.max.0 {
                    q.max = (d, p);
                }
                q.samples += 1;
            }
            q
        })
        .collect();
    per_tri.iter().fold(empty(), |acc, x| Quadrature {
        squares: acc.squares + x.squares,
        sum: acc.sum + x.sum,
        weight: acc.weight + x.weight,
        max: if x.max.0 > acc.max.0 { x.max } else { acc.max },
        samples: acc.samples + x.samples,
    })
}

/// Distances both ways between two surfaces, sampled at resolution `h`.
pub fn surface_distances(a: &TriMesh, b: &TriMesh, h: f64) -> Result<SurfaceDistances> {
    let ia = TriangleIndex::new(a)?;
    let ib = TriangleIndex::new(b)?;
    let ab = one_sided(a, &ib, h);
    let ba = one_sided(b, &ia, h);
    Ok(SurfaceDistances {
        a_to_b: ab,
        b_to_a: ba,
        hausdorff: ab.hausdorff.max(ba.hausdorff),
    })
}

/// Signed distance of each vertex of A to B (for maps written as point data);
/// the sign is that of `sign` (negative inside B).
pub fn vertex_distances(a: &TriMesh, sign: &super::sdf::SignedDistance) -> Vec<f64> {
    a.vertices.par_iter().map(|p| sign.distance(p)).collect()
}
