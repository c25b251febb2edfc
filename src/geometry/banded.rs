//! A signed distance sampled exactly only near its zero set (an adaptively
//! sampled distance field, Frisken et al. 2000, on the dense grid's nodes):
//! a hierarchy of grids, coarse to fine, where a cell whose corners all lie
//! farther than the band (less the cell's half-diagonal r: d is
//! 1-Lipschitz) holds no point within the band, and, when it is also at
//! least 4r away, its nodes are the trilinear interpolation of its corners;
//! only the other cells are split.
//!
//! The band is a width on each side of the zero set and, optionally, balls
//! (centres with radii): every cell that meets a ball is refined to the
//! end. A reader that takes d only where it is exact and, elsewhere, at
//! most whether it lies beyond the band (a descent on max(d, −c) that makes
//! the cells it reads exact first, `Grid::make_exact`, or checks its reads;
//! `Band::checked`) needs no accurate far values: its far cells are only
//! beyond the band, not 4r.
//!
//! Guarantee: every node with −`band.inside` ≤ d ≤ `band.outside` or inside
//! a ball holds d exactly (the same bits as the dense [`Grid::sample`]), and
//! `Grid::exact` says which nodes do. Every other node holds the trilinear
//! interpolant of exact values on a cell of side 2^ℓ h lying entirely
//! beyond the band on one side, so beyond it too. Unless `checked`, that
//! cell is also ≥ twice its diagonal D away: where d is smooth (its level
//! sets have curvature ≤ 1/|d| off the medial axis) the relative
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

/// Where a banded grid holds exact values: from −`inside` to `outside`
/// about the zero set, and inside every ball (centre, radius).
#[derive(Clone, Debug, Default)]
pub struct Band {
    pub inside: f64,
    pub outside: f64,
    pub balls: Vec<(Point3<f64>, f64)>,
    /// The grid is read only where it is exact (or made exact first,
    /// `Grid::make_exact`), or where it is beyond the band, and every read
    /// is checked (`Grid::exact_at`): far values need only lie beyond the
    /// band, not approximate d (module docs).
    pub checked: bool,
}

impl Band {
    /// A width on both sides of the zero set alone (∞: the dense grid).
    pub fn uniform(width: f64) -> Self {
        Band {
            inside: width,
            outside: width,
            balls: Vec::new(),
            checked: false,
        }
    }
}

/// One level of the hierarchy: cells of `stride` fine spacings along each
/// axis (the last one truncated at the grid's end), and which are split.
struct Level {
    stride: usize,
    cells: [usize; 3],
    /// Per cell: it may reach the band (its children are refined).
    near: Vec<bool>,
    /// Per cell: it meets a ball of the band.
    in_ball: Vec<bool>,
}

impl Level {
    fn new(stride: usize, dims: [usize; 3]) -> Self {
        let cells = dims.map(|n| (n - 1).div_ceil(stride).max(1));
        Level {
            stride,
            cells,
            near: vec![false; cells[0] * cells[1] * cells[2]],
            in_ball: Vec::new(),
        }
    }

    /// Mark the cells that meet one of `balls` (grid `origin`, spacing `h`),
    /// row by row: in a row of cells along x, the ball's chord at the row's
    /// nearest (y, z) to its centre spans the cells it meets (widened by
    /// 10⁻⁶ h against rounding: an extra cell only costs exact values).
    fn mark_balls(
        &mut self,
        balls: &[(Point3<f64>, f64)],
        origin: &Point3<f64>,
        h: f64,
        dims: [usize; 3],
    ) {
        use std::sync::atomic::{AtomicBool, Ordering};
        let marks: Vec<AtomicBool> = (0..self.near.len())
            .map(|_| AtomicBool::new(false))
            .collect();
        let this = &*self;
        let cell_at = |k: usize, x: f64| {
            let i = ((x - origin[k]) / h)
                .floor()
                .clamp(0.0, (dims[k] - 1) as f64) as usize;
            this.cell(k, i)
        };
        // The gap from centre coordinate q to cell c's span along axis k.
        let gap = |k: usize, c: usize, q: f64| {
            let (a, b) = this.span(k, c, dims);
            let (a, b) = (origin[k] + a as f64 * h, origin[k] + b as f64 * h);
            (a - q).max(q - b).max(0.0)
        };
        balls.par_iter().for_each(|(q, rho)| {
            for cz in cell_at(2, q[2] - rho)..=cell_at(2, q[2] + rho) {
                let gz = gap(2, cz, q[2]);
                for cy in cell_at(1, q[1] - rho)..=cell_at(1, q[1] + rho) {
                    let gy = gap(1, cy, q[1]);
                    let rest = rho * rho - gy * gy - gz * gz;
                    if rest < 0.0 {
                        continue;
                    }
                    let w = rest.sqrt() + 1e-6 * h;
                    let (x0, x1) = (cell_at(0, q[0] - w), cell_at(0, q[0] + w));
                    for cx in x0..=x1 {
                        marks[this.index([cx, cy, cz])].store(true, Ordering::Relaxed);
                    }
                }
            }
        });
        self.in_ball = marks.into_iter().map(|m| m.into_inner()).collect();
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

/// a, a + step, … up to b, and b itself.
fn ticks(a: usize, b: usize, step: usize) -> Vec<usize> {
    let mut t: Vec<usize> = (a..=b).step_by(step).collect();
    if *t.last().unwrap() != b {
        t.push(b);
    }
    t
}

/// Every (x, y, z) of three index lists, x fastest.
fn product(x: &[usize], y: &[usize], z: &[usize]) -> Vec<[usize; 3]> {
    let mut v = Vec::with_capacity(x.len() * y.len() * z.len());
    for &k in z {
        for &j in y {
            for &i in x {
                v.push([i, j, k]);
            }
        }
    }
    v
}

/// The dense grid's node numbering and the exact values found so far
/// (NaN: not evaluated; +∞: queued for evaluation).
struct Nodes {
    dims: [usize; 3],
    exact: Vec<f64>,
}

impl Nodes {
    fn flat(&self, [i, j, k]: [usize; 3]) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Cell `c` of `level` may hold a point within `band` of the zero set,
    /// or (unless the band is `checked`) is closer to it than twice its
    /// diagonal. A non-finite corner, or corners on both sides, count as
    /// near: the cell is evaluated exactly.
    fn near(&self, level: &Level, c: [usize; 3], h: f64, band: &Band) -> bool {
        if level.in_ball.get(level.index(c)) == Some(&true) {
            return true;
        }
        let [(x0, x1), (y0, y1), (z0, z1)] = [0, 1, 2].map(|k| level.span(k, c[k], self.dims));
        let ext = Vector3::new((x1 - x0) as f64, (y1 - y0) as f64, (z1 - z0) as f64);
        let r = 0.5 * h * ext.norm();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, j, k) in corners([x0, x1], [y0, y1], [z0, z1]) {
            let v = self.exact[self.flat([i, j, k])];
            if !v.is_finite() {
                return true;
            }
            (lo, hi) = (lo.min(v), hi.max(v));
        }
        let far = if band.checked { 0.0 } else { 4.0 * r };
        let beyond_outside = lo - r > band.outside.max(far);
        let beyond_inside = -hi - r > band.inside.max(far);
        !(beyond_outside || beyond_inside)
    }

    /// The interpolant at node `idx` of the far cell that holds it at the
    /// coarsest level where its cell is far (its corners are exact).
    fn interpolate(&self, levels: &[Level], idx: usize) -> f64 {
        let dims = self.dims;
        let (i, j, k) = (
            idx % dims[0],
            (idx / dims[0]) % dims[1],
            idx / (dims[0] * dims[1]),
        );
        for level in levels {
            let c = [level.cell(0, i), level.cell(1, j), level.cell(2, k)];
            if level.near[level.index(c)] {
                continue;
            }
            let [(x0, x1), (y0, y1), (z0, z1)] = [0, 1, 2].map(|a| level.span(a, c[a], dims));
            let t = |p: usize, a: usize, b: usize| (p - a) as f64 / (b - a).max(1) as f64;
            let (tx, ty, tz) = (t(i, x0, x1), t(j, y0, y1), t(k, z0, z1));
            let e = |a: usize, b: usize, c: usize| self.exact[self.flat([a, b, c])];
            let lerp = |a: f64, b: f64, s: f64| a * (1.0 - s) + b * s;
            let c00 = lerp(e(x0, y0, z0), e(x1, y0, z0), tx);
            let c10 = lerp(e(x0, y1, z0), e(x1, y1, z0), tx);
            let c01 = lerp(e(x0, y0, z1), e(x1, y0, z1), tx);
            let c11 = lerp(e(x0, y1, z1), e(x1, y1, z1), tx);
            return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
        }
        // Unreachable: a node in near cells at every level is exact.
        f64::NAN
    }
}

impl Grid {
    /// Sample the signed distance `f` on the grid of [`Grid::sample`]
    /// (same box, spacing and nodes), exactly wherever −`band.inside` ≤ f ≤
    /// `band.outside` or inside one of its balls, by trilinear interpolation of exact
    /// coarser values elsewhere (module docs). With a width of ∞ it is the
    /// dense grid.
    pub fn sample_banded(
        f: impl Fn(&Point3<f64>) -> f64 + Sync,
        lo: &Point3<f64>,
        hi: &Point3<f64>,
        h: f64,
        margin: f64,
        band: &Band,
    ) -> Result<Grid> {
        let balls = &band.balls;
        let (dims, origin) = Self::dims_for(lo, hi, h, margin)?;
        let n = dims[0] * dims[1] * dims[2];
        let mut nodes = Nodes {
            dims,
            exact: vec![f64::NAN; n],
        };
        let evaluate = |list: Vec<[usize; 3]>, nodes: &mut Nodes| {
            let v: Vec<f64> = list
                .par_iter()
                .map(|&[i, j, k]| f(&(origin + Vector3::new(i as f64, j as f64, k as f64) * h)))
                .collect();
            for (&q, x) in list.iter().zip(v) {
                let at = nodes.flat(q);
                nodes.exact[at] = x;
            }
        };
        // The coarsest lattice, everywhere.
        let mut levels: Vec<Level> = (1..=TOP).rev().map(|l| Level::new(1 << l, dims)).collect();
        if !balls.is_empty() {
            for level in &mut levels {
                level.mark_balls(balls, &origin, h, dims);
            }
        }
        let s0 = levels[0].stride;
        let top = [0, 1, 2].map(|k| ticks(0, dims[k] - 1, s0));
        evaluate(product(&top[0], &top[1], &top[2]), &mut nodes);
        let c = levels[0].cells;
        let all = |k: usize| (0..c[k]).collect::<Vec<_>>();
        let mut active = product(&all(0), &all(1), &all(2));
        // Level by level: mark the active cells that may reach the band and
        // evaluate the next lattice inside them.
        for l in 0..levels.len() {
            let near: Vec<bool> = active
                .par_iter()
                .map(|&c| nodes.near(&levels[l], c, h, band))
                .collect();
            let half = levels[l].stride / 2;
            let mut next_nodes = Vec::new();
            let mut next_active = Vec::new();
            for (&c, _) in active.iter().zip(&near).filter(|(_, &is)| is) {
                let at = levels[l].index(c);
                levels[l].near[at] = true;
                let spans = [0, 1, 2].map(|k| levels[l].span(k, c[k], dims));
                let t = spans.map(|(a, b)| ticks(a, b, half));
                for q in product(&t[0], &t[1], &t[2]) {
                    let at = nodes.flat(q);
                    if nodes.exact[at].is_nan() {
                        nodes.exact[at] = f64::INFINITY; // queued
                        next_nodes.push(q);
                    }
                }
                if let Some(child) = levels.get(l + 1) {
                    let range = |k: usize| -> Vec<usize> {
                        let (a, b) = spans[k];
                        (child.cell(k, a)..=child.cell(k, b.saturating_sub(1).max(a))).collect()
                    };
                    next_active.extend(product(&range(0), &range(1), &range(2)));
                }
            }
            next_nodes.sort_unstable_by_key(|&q| nodes.flat(q));
            evaluate(next_nodes, &mut nodes);
            next_active.sort_unstable();
            next_active.dedup();
            active = next_active;
        }
        let exact: Vec<bool> = nodes.exact.iter().map(|v| !v.is_nan()).collect();
        // Every other node, written in place in chunks (its corners are
        // exact nodes, never written here).
        const CHUNK: usize = 1 << 20;
        for start in (0..n).step_by(CHUNK) {
            let filled: Vec<(usize, f64)> = (start..(start + CHUNK).min(n))
                .into_par_iter()
                .filter(|&i| nodes.exact[i].is_nan())
                .map(|i| (i, nodes.interpolate(&levels, i)))
                .collect();
            for (i, v) in filled {
                nodes.exact[i] = v;
            }
        }
        Ok(Grid {
            origin,
            spacing: h,
            dims,
            values: nodes.exact,
            exact: Some(exact),
        })
    }
}
