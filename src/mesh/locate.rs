//! Point location in a tetrahedral mesh: the tet that holds a point, and the
//! point's barycentric coordinates in it.
//!
//! The tets are binned in a hierarchy of uniform grids (cell sizes h, 2h,
//! 4h …), each tet in the finest grid whose cell is at least as wide as its
//! bounding box, so that it touches at most 8 cells: a graded mesh, tiny
//! tets beside large ones, costs no more than a uniform one. A query looks
//! at one cell per grid. Boxes are padded by 10⁻⁹ of their cell, so that a
//! point on a face or vertex, up to round-off, is found.

use super::TetMesh;
use nalgebra::{Matrix3, Point3};
use std::collections::HashMap;

/// The barycentric coordinates of `p` in the tet `x` (they sum to 1; all
/// ≥ 0 inside). A flat tet gives NaN.
pub fn barycentric(x: &[Point3<f64>; 4], p: &Point3<f64>) -> [f64; 4] {
    let m = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
    let l = m
        .try_inverse()
        .map_or(nalgebra::Vector3::repeat(f64::NAN), |inv| inv * (p - x[0]));
    [1.0 - l.x - l.y - l.z, l.x, l.y, l.z]
}

/// A point-location index over a tet mesh's tets (see the module).
pub struct TetLocator<'a> {
    mesh: &'a TetMesh,
    lo: Point3<f64>,
    /// The finest grid's cell size.
    cell: f64,
    grids: usize,
    bins: HashMap<(usize, [i64; 3]), Vec<u32>>,
}

impl<'a> TetLocator<'a> {
    pub fn new(mesh: &'a TetMesh) -> Self {
        let boxes: Vec<(Point3<f64>, Point3<f64>)> = mesh
            .tets
            .iter()
            .map(|t| {
                let mut lo = mesh.vertices[t[0]];
                let mut hi = lo;
                for &v in &t[1..] {
                    lo = lo.inf(&mesh.vertices[v]);
                    hi = hi.sup(&mesh.vertices[v]);
                }
                (lo, hi)
            })
            .collect();
        let extent = |b: &(Point3<f64>, Point3<f64>)| (b.1 - b.0).max();
        let mut sizes: Vec<f64> = boxes.iter().map(extent).filter(|e| *e > 0.0).collect();
        sizes.sort_by(f64::total_cmp);
        let cell = sizes.get(sizes.len() / 2).copied().unwrap_or(1.0);
        let lo = boxes.iter().fold(Point3::origin(), |a, b| a.inf(&b.0));
        let mut bins: HashMap<(usize, [i64; 3]), Vec<u32>> = HashMap::new();
        let mut grids = 0;
        for (t, b) in boxes.iter().enumerate() {
            let mut g = 0;
            while cell * ((1u64 << g) as f64) < extent(b) {
                g += 1;
            }
            grids = grids.max(g + 1);
            let h = cell * (1u64 << g) as f64;
            let pad = nalgebra::Vector3::repeat(1e-9 * h);
            let (a, z) = (key(&lo, h, &(b.0 - pad)), key(&lo, h, &(b.1 + pad)));
            for i in a[0]..=z[0] {
                for j in a[1]..=z[1] {
                    for k in a[2]..=z[2] {
                        bins.entry((g, [i, j, k])).or_default().push(t as u32);
                    }
                }
            }
        }
        TetLocator {
            mesh,
            lo,
            cell,
            grids,
            bins,
        }
    }

    /// The tet holding `p` (the one whose smallest barycentric coordinate
    /// of `p` is largest, among the tets binned where `p` is: on a shared
    /// face either side), with the coordinates; None when no tet is near.
    pub fn locate(&self, p: &Point3<f64>) -> Option<(usize, [f64; 4])> {
        let mut best: Option<(usize, [f64; 4], f64)> = None;
        for g in 0..self.grids {
            let h = self.cell * (1u64 << g) as f64;
            let Some(tets) = self.bins.get(&(g, key(&self.lo, h, p))) else {
                continue;
            };
            for &t in tets {
                let x = self.mesh.tets[t as usize].map(|v| self.mesh.vertices[v]);
                let l = barycentric(&x, p);
                let m = l.iter().copied().fold(f64::INFINITY, f64::min);
                if m.is_finite() && best.is_none_or(|b| m > b.2) {
                    best = Some((t as usize, l, m));
                }
            }
        }
        best.map(|(t, l, _)| (t, l))
    }
}

fn key(lo: &Point3<f64>, h: f64, p: &Point3<f64>) -> [i64; 3] {
    let q = (p - lo) / h;
    [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_of_a_cube_is_found_in_its_tet() {
        let m = crate::mesh::generate::box_tets(
            Point3::origin(),
            Point3::new(1.0, 2.0, 1.5),
            [3, 5, 4],
        );
        let loc = TetLocator::new(&m);
        for k in 0..200 {
            let s = k as f64;
            let p = Point3::new(
                (s * 0.618).fract(),
                2.0 * (s * 0.414).fract(),
                1.5 * (s * 0.732).fract(),
            );
            let (t, l) = loc.locate(&p).expect("inside");
            assert!(l.iter().all(|&c| c >= -1e-12), "{l:?}");
            let x = m.tets[t].map(|v| m.vertices[v]);
            let q = x
                .iter()
                .zip(l)
                .fold(nalgebra::Vector3::zeros(), |a, (v, c)| a + v.coords * c);
            assert!((q - p.coords).norm() < 1e-12);
        }
        assert!(loc.locate(&Point3::new(5.0, 5.0, 5.0)).is_none());
    }
}
