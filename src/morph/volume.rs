//! Volumetric interpolation (seed 000 §2.2.3): the template's volume nodes
//! follow its registered surfaces through a thin-plate spline fitted to
//! surface vertices sampled at a chosen resolution (seed Fig. 6: 1–5 mm, 3 mm
//! chosen), leaving out the vertices of bad triangles — an angle below 10° or
//! crossing another triangle — which otherwise make invalid elements.

use super::tps::{Kernel, Tps, MAX_CENTRES};
use crate::error::{Error, Result};
use crate::geometry::TriangleIndex;
use crate::mesh::TriMesh;
use nalgebra::Point3;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// The smallest angle of a triangle (radians; 0 for a degenerate one).
pub fn min_angle(p: &[Point3<f64>; 3]) -> f64 {
    let mut worst = std::f64::consts::PI;
    for k in 0..3 {
        let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
        let (la, lb) = (a.norm(), b.norm());
        if la == 0.0 || lb == 0.0 {
            return 0.0;
        }
        worst = worst.min((a.dot(&b) / (la * lb)).clamp(-1.0, 1.0).acos());
    }
    worst
}

/// The seed's bad triangles: an angle below `min_angle_deg`, or an edge
/// crossing a triangle it shares no vertex with.
pub fn bad_triangles(surface: &TriMesh, min_angle_deg: f64) -> Result<Vec<bool>> {
    let index = TriangleIndex::new(surface)?;
    let limit = min_angle_deg.to_radians();
    Ok((0..surface.triangles.len())
        .into_par_iter()
        .map(|t| {
            let tri = surface.triangles[t];
            if min_angle(&surface.triangle(t)) < limit {
                return true;
            }
            (0..3).any(|k| {
                let (a, b) = (surface.vertices[tri[k]], surface.vertices[tri[(k + 1) % 3]]);
                index.segment_hits(&a, &b).iter().any(|h| {
                    let other = surface.triangles[h.triangle];
                    !other.iter().any(|v| tri.contains(v))
                })
            })
        })
        .collect())
}

/// One vertex per occupied cell of a grid of side `h` (the vertex nearest the
/// cell's centre; the lowest index on a tie), among those `keep` accepts; in
/// increasing vertex order.
pub fn sample_vertices(points: &[Point3<f64>], keep: &[bool], h: f64) -> Vec<usize> {
    let mut best: BTreeMap<[i64; 3], (f64, usize)> = BTreeMap::new();
    for (i, p) in points.iter().enumerate() {
        if !keep[i] {
            continue;
        }
        let cell = [0, 1, 2].map(|k| (p[k] / h).floor() as i64);
        let centre = Point3::new(
            (cell[0] as f64 + 0.5) * h,
            (cell[1] as f64 + 0.5) * h,
            (cell[2] as f64 + 0.5) * h,
        );
        let d = (p - centre).norm_squared();
        let e = best.entry(cell).or_insert((d, i));
        if d < e.0 {
            *e = (d, i);
        }
    }
    let mut picked: Vec<usize> = best.values().map(|&(_, i)| i).collect();
    picked.sort_unstable();
    picked
}

/// A surface moved from `from` to `to` (same vertices), to be sampled.
pub struct MovedSurface<'a> {
    pub from: &'a TriMesh,
    pub to: &'a [Point3<f64>],
}

/// The samples the volume spline is fitted to, and what was left out.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Samples {
    #[serde(skip)]
    pub from: Vec<Point3<f64>>,
    #[serde(skip)]
    pub to: Vec<Point3<f64>>,
    pub count: usize,
    /// Bad triangles of the moved surfaces, and the vertices they exclude.
    pub bad_triangles: usize,
    pub excluded_vertices: usize,
}

/// Sample the moved surfaces at resolution `h`, leaving out the vertices of
/// their bad triangles (judged where they were moved to).
pub fn samples(surfaces: &[MovedSurface], h: f64, min_angle_deg: f64) -> Result<Samples> {
    if !(h > 0.0 && h.is_finite()) {
        return Err(Error::input(format!(
            "resolution {h} mm must be a finite length > 0"
        )));
    }
    let mut out = Samples {
        from: Vec::new(),
        to: Vec::new(),
        count: 0,
        bad_triangles: 0,
        excluded_vertices: 0,
    };
    for s in surfaces {
        let mut moved = s.from.clone();
        moved.vertices = s.to.to_vec();
        let bad = bad_triangles(&moved, min_angle_deg)?;
        let mut keep = vec![true; moved.vertices.len()];
        for (t, _) in bad.iter().enumerate().filter(|(_, &b)| b) {
            for &v in &moved.triangles[t] {
                keep[v] = false;
            }
        }
        out.bad_triangles += bad.iter().filter(|&&b| b).count();
        out.excluded_vertices += keep.iter().filter(|&&k| !k).count();
        for i in sample_vertices(&s.from.vertices, &keep, h) {
            out.from.push(s.from.vertices[i]);
            out.to.push(s.to[i]);
        }
    }
    out.count = out.from.len();
    if out.count > MAX_CENTRES {
        return Err(Error::input(format!(
            "resolution {h} mm gives {} surface samples, more than the {MAX_CENTRES} a volume spline takes: \
             use a coarser resolution",
            out.count
        )));
    }
    Ok(out)
}

/// The volume spline of the samples (smoothing γ), applied to `nodes`.
pub fn interpolate(
    samples: &Samples,
    nodes: &[Point3<f64>],
    gamma: f64,
    kernel: Kernel,
) -> Result<Vec<Point3<f64>>> {
    let tps = Tps::fit(&samples.from, &samples.to, gamma, kernel).map_err(|e| {
        Error::input(format!(
            "the volume spline of the registered surfaces failed ({e}): the registration folded the \
             surfaces (a smoothing α far too large, or a patient surface cut short?)"
        ))
    })?;
    Ok(tps.apply_all(nodes))
}
