//! A signed distance sampled exactly only near its zero set (an adaptively
//! sampled distance field, Frisken et al. 2000, on the dense grid's nodes):
//! a hierarchy of grids, coarse to fine, where a cell whose corners all lie
//! farther than the band (less the cell's half-diagonal r: d is
//! 1-Lipschitz) holds no point within the band, and, when it is also at
//! least 4r away, its nodes are the trilinear interpolation of its corners;
//! only the other cells are split.
//!
//! Guarantee: every node with |d| ≤ `band` holds d exactly (the same bits
//! as the dense [`Grid::sample`]). Every other node holds the trilinear
//! interpolant of exact values on a cell of side 2^ℓ h lying entirely at
//! |d| > band and ≥ twice its diagonal D away: where d is smooth (its
//! level sets have curvature ≤ 1/|d| off the medial axis) the relative
//! interpolation error is ~ D²/(8 d²) ≤ 1/32.
//! Storage stays dense (a grid of f64): the memory was never the cost, the
//! exact closest-point queries far from the surfaces were.
//!
//! d must be 1-Lipschitz: a signed distance with exact signs (pseudonormals
//! on a closed surface). With winding-number signs on an open surface the
//! sign jumps across the holes and a far cell may hold a node near them.

use super::sdf::Grid;
use crate::error::Result;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

/// The coarsest level: cells of 2^TOP nodes' spacing.
const TOP: u32 = 4;

/// One level of the hierarchy: cells of `stride` fine spacings along each
/// axis (the last one truncated at the grid's end), and which are split.
struct Level {
    stride: usize,
    cells: [usize; 3],
    /// Per cell: it may reach the band (its children are refined).
    near: Vec<bool>,
}

impl Level {
    fn new(stride: usize, dims: [usize; 3]) -> Self {
        let cells = dims.map(|n| (n - 1).div_ceil(stride).max(1));
        Level {
            stride,
            cells,
            near: vec![false; cells[0] * cells[1] * cells[2]],
        }
    }

    /// The cell holding fine node index `i` along axis `k`.
    fn cell(&self, k: usize, i: usize) -> usize {
        (i / self.stride).min(self.cells[k] - 1)
    }

    /// Fine-node bounds [lo, hi] of cell `c` along axis `k`.
    fn span(&self, k: usize, c: usize, dims: [usize; 3]) -> (usize, usize) {
        (c * self.stride, ((c + 1) * self.stride).min(dims[k] - 1))
    }

    fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.cells[0] * (c[1] + self.cells[1] * c[2])
    }
}

/// The 8 corners of a box of node indices.
fn corners(
    x: [usize; 2],
    y: [usize; 2],
    z: [usize; 2],
) -> impl Iterator<Item = (usize, usize, usize)> {
    (0..8).map(move |c| (x[c & 1], y[(c >> 1) & 1], z[c >> 2]))
}

impl Grid {
    /// Sample the signed distance `f` on the grid of [`Grid::sample`]
    /// (same box, spacing and nodes), exactly wherever |f| ≤ `band`, by
    /// trilinear interpolation of exact coarser values elsewhere (module
    /// docs). With `band` = ∞ it is the dense grid.
    pub fn sample_banded(
        f: impl Fn(&Point3<f64>) -> f64 + Sync,
        lo: &Point3<f64>,
        hi: &Point3<f64>,
        h: f64,
        margin: f64,
        band: f64,
    ) -> Result<Grid> {
        let (dims, origin) = Self::dims_for(lo, hi, h, margin)?;
        let n = dims[0] * dims[1] * dims[2];
        let flat = |i: usize, j: usize, k: usize| i + dims[0] * (j + dims[1] * k);
        let point =
            |i: usize, j: usize, k: usize| origin + Vector3::new(i as f64, j as f64, k as f64) * h;
        let mut exact = vec![f64::NAN; n];
        let evaluate = |nodes: Vec<[usize; 3]>, exact: &mut Vec<f64>| {
            let v: Vec<f64> = nodes
                .par_iter()
                .map(|&[i, j, k]| f(&point(i, j, k)))
                .collect();
            for (&[i, j, k], x) in nodes.iter().zip(v) {
                exact[flat(i, j, k)] = x;
            }
        };
        // The coarsest lattice, everywhere.
        let mut levels: Vec<Level> = (1..=TOP).rev().map(|l| Level::new(1 << l, dims)).collect();
        let lattice = |s: usize, k: usize| -> Vec<usize> {
            let mut v: Vec<usize> = (0..dims[k]).step_by(s).collect();
            if *v.last().unwrap() != dims[k] - 1 {
                v.push(dims[k] - 1);
            }
            v
        };
        let s0 = levels[0].stride;
        let (lx, ly, lz) = (lattice(s0, 0), lattice(s0, 1), lattice(s0, 2));
        let mut top = Vec::with_capacity(lx.len() * ly.len() * lz.len());
        for &k in &lz {
            for &j in &ly {
                for &i in &lx {
                    top.push([i, j, k]);
                }
            }
        }
        evaluate(top, &mut exact);
        // Level by level: mark the active cells that may reach the band and
        // evaluate the next lattice inside them.
        let mut active: Vec<[usize; 3]> = {
            let c = levels[0].cells;
            let mut v = Vec::new();
            for z in 0..c[2] {
                for y in 0..c[1] {
                    for x in 0..c[0] {
                        v.push([x, y, z]);
                    }
                }
            }
            v
        };
        for l in 0..levels.len() {
            let level = &levels[l];
            let near: Vec<bool> = active
                .par_iter()
                .map(|&c| {
                    let [(x0, x1), (y0, y1), (z0, z1)] =
                        [0, 1, 2].map(|k| level.span(k, c[k], dims));
                    let ext = Vector3::new((x1 - x0) as f64, (y1 - y0) as f64, (z1 - z0) as f64);
                    let r = 0.5 * h * ext.norm();
                    let mut m = f64::INFINITY;
                    for (i, j, k) in corners([x0, x1], [y0, y1], [z0, z1]) {
                        let v = exact[flat(i, j, k)];
                        m = m.min(if v.is_nan() {
                            f64::NEG_INFINITY
                        } else {
                            v.abs()
                        });
                    }
                    // A non-finite corner counts as near: its cell is evaluated exactly.
                    !(m - r > band.max(4.0 * r))
                })
                .collect();
            let half = level.stride / 2;
            let mut next_nodes = Vec::new();
            let mut next_active = Vec::new();
            for (&c, &is_near) in active.iter().zip(&near) {
                if !is_near {
                    continue;
                }
                let at = levels[l].index(c);
                levels[l].near[at] = true;
                let level = &levels[l];
                let spans = [0, 1, 2].map(|k| level.span(k, c[k], dims));
                let ticks = spans.map(|(a, b)| {
                    let mut t: Vec<usize> = (a..=b).step_by(half).collect();
                    if *t.last().unwrap() != b {
                        t.push(b);
                    }
                    t
                });
                for &k in &ticks[2] {
                    for &j in &ticks[1] {
                        for &i in &ticks[0] {
                            let q = flat(i, j, k);
                            // Queued: +∞ until evaluated (at the end of this level).
                            if exact[q].is_nan() {
                                exact[q] = f64::INFINITY;
                                next_nodes.push([i, j, k]);
                            }
                        }
                    }
                }
                if l + 1 < levels.len() {
                    let child = &levels[l + 1];
                    let lo_c = [0, 1, 2].map(|k| child.cell(k, spans[k].0));
                    let hi_c = [0, 1, 2]
                        .map(|k| child.cell(k, spans[k].1.saturating_sub(1).max(spans[k].0)));
                    for z in lo_c[2]..=hi_c[2] {
                        for y in lo_c[1]..=hi_c[1] {
                            for x in lo_c[0]..=hi_c[0] {
                                next_active.push([x, y, z]);
                            }
                        }
                    }
                }
            }
            next_nodes.sort_unstable_by_key(|&[i, j, k]| flat(i, j, k));
            evaluate(next_nodes, &mut exact);
            next_active.sort_unstable();
            next_active.dedup();
            active = next_active;
        }
        // Every other node: the interpolant of the far cell that holds it
        // at the coarsest level where its cell is far, written in place in
        // chunks (its corners are exact nodes, never written here).
        let interpolate = |idx: usize, exact: &[f64]| -> f64 {
            let (i, j, k) = (
                idx % dims[0],
                (idx / dims[0]) % dims[1],
                idx / (dims[0] * dims[1]),
            );
            for level in &levels {
                let c = [level.cell(0, i), level.cell(1, j), level.cell(2, k)];
                if level.near[level.index(c)] {
                    continue;
                }
                let [(x0, x1), (y0, y1), (z0, z1)] = [0, 1, 2].map(|a| level.span(a, c[a], dims));
                let t = |p: usize, a: usize, b: usize| (p - a) as f64 / (b - a).max(1) as f64;
                let (tx, ty, tz) = (t(i, x0, x1), t(j, y0, y1), t(k, z0, z1));
                let e = |a: usize, b: usize, c: usize| exact[flat(a, b, c)];
                let lerp = |a: f64, b: f64, s: f64| a * (1.0 - s) + b * s;
                let c00 = lerp(e(x0, y0, z0), e(x1, y0, z0), tx);
                let c10 = lerp(e(x0, y1, z0), e(x1, y1, z0), tx);
                let c01 = lerp(e(x0, y0, z1), e(x1, y0, z1), tx);
                let c11 = lerp(e(x0, y1, z1), e(x1, y1, z1), tx);
                return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
            }
            // Unreachable: a node in near cells at every level is exact.
            f64::NAN
        };
        let mut values = exact;
        const CHUNK: usize = 1 << 20;
        for start in (0..n).step_by(CHUNK) {
            let filled: Vec<(usize, f64)> = (start..(start + CHUNK).min(n))
                .into_par_iter()
                .filter(|&i| values[i].is_nan())
                .map(|i| (i, interpolate(i, &values)))
                .collect();
            for (i, v) in filled {
                values[i] = v;
            }
        }
        Ok(Grid {
            origin,
            spacing: h,
            dims,
            values,
        })
    }
}
