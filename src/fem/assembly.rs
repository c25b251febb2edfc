//! Assembly of the P1 elasticity stiffness into the upper triangle of a
//! compressed-sparse-column matrix with three dofs per node (dof 3·i + r).
//!
//! The sparsity pattern depends only on the connectivity: it is built once
//! ([`DofPattern::new`]) and reused while coordinates or materials change.
//! Assembly gathers per node (each node owns its three columns), so it runs
//! in parallel without atomics and its result does not depend on the number
//! of threads: every entry is summed over the node's incident tets in a fixed
//! order.

use super::element::{p1_gradients, P1Element};
use crate::error::{Error, Result};
use nalgebra::Point3;
use rayon::prelude::*;

/// Upper-triangular CSC pattern of the 3n × 3n stiffness matrix.
#[derive(Clone, Debug)]
pub struct DofPattern {
    pub n_nodes: usize,
    /// Column pointers (len 3n + 1).
    pub col_ptr: Vec<usize>,
    /// Row index of each stored entry, sorted within each column.
    pub row_idx: Vec<usize>,
    /// For node j, the sorted nodes i ≤ j it couples to (itself last).
    lower_ptr: Vec<usize>,
    lower: Vec<u32>,
    /// Node → incident (tet, local vertex), CSR.
    inc_ptr: Vec<usize>,
    inc: Vec<(u32, u8)>,
}

impl DofPattern {
    /// Build the pattern of a mesh with `n_nodes` nodes and these tets.
    pub fn new(n_nodes: usize, tets: &[[usize; 4]]) -> Self {
        // Node → tet incidence.
        let mut count = vec![0usize; n_nodes + 1];
        for t in tets {
            for &v in t {
                count[v + 1] += 1;
            }
        }
        for i in 0..n_nodes {
            count[i + 1] += count[i];
        }
        let inc_ptr = count.clone();
        let mut fill = count;
        let mut inc = vec![(0u32, 0u8); inc_ptr[n_nodes]];
        for (e, t) in tets.iter().enumerate() {
            for (a, &v) in t.iter().enumerate() {
                inc[fill[v]] = (e as u32, a as u8);
                fill[v] += 1;
            }
        }
        // Lower neighbour lists (nodes i ≤ j sharing a tet with j).
        let lists: Vec<Vec<u32>> = (0..n_nodes)
            .into_par_iter()
            .map(|j| {
                let mut l: Vec<u32> = inc[inc_ptr[j]..inc_ptr[j + 1]]
                    .iter()
                    .flat_map(|&(e, _)| tets[e as usize].iter().copied())
                    .filter(|&i| i <= j)
                    .map(|i| i as u32)
                    .collect();
                l.push(j as u32); // an unused node still owns its diagonal
                l.sort_unstable();
                l.dedup();
                l
            })
            .collect();
        let mut lower_ptr = Vec::with_capacity(n_nodes + 1);
        lower_ptr.push(0);
        for l in &lists {
            lower_ptr.push(lower_ptr.last().unwrap() + l.len());
        }
        let lower: Vec<u32> = lists.into_iter().flatten().collect();
        // Dof columns.
        let mut col_ptr = Vec::with_capacity(3 * n_nodes + 1);
        col_ptr.push(0);
        for j in 0..n_nodes {
            let len = lower_ptr[j + 1] - lower_ptr[j];
            for c in 0..3 {
                col_ptr.push(col_ptr.last().unwrap() + 3 * (len - 1) + c + 1);
            }
        }
        let mut row_idx = Vec::with_capacity(*col_ptr.last().unwrap());
        for j in 0..n_nodes {
            let l = &lower[lower_ptr[j]..lower_ptr[j + 1]];
            for c in 0..3 {
                for &i in &l[..l.len() - 1] {
                    let i = i as usize;
                    row_idx.extend_from_slice(&[3 * i, 3 * i + 1, 3 * i + 2]);
                }
                row_idx.extend((0..=c).map(|r| 3 * j + r));
            }
        }
        DofPattern {
            n_nodes,
            col_ptr,
            row_idx,
            lower_ptr,
            lower,
            inc_ptr,
            inc,
        }
    }

    pub fn n_dofs(&self) -> usize {
        3 * self.n_nodes
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Whether node j belongs to at least one tet.
    pub fn node_is_used(&self, j: usize) -> bool {
        self.inc_ptr[j + 1] > self.inc_ptr[j]
    }

    /// Lower neighbours of node j (sorted, j last).
    pub fn lower_neighbours(&self, j: usize) -> &[u32] {
        &self.lower[self.lower_ptr[j]..self.lower_ptr[j + 1]]
    }

    /// Position in the values array of entry (3i + r, 3j + c), i ≤ j (and r ≤ c when i = j).
    #[inline]
    pub fn position(&self, i: usize, r: usize, j: usize, c: usize) -> usize {
        let l = self.lower_neighbours(j);
        let k = l
            .binary_search(&(i as u32))
            .expect("node pair not in pattern");
        self.col_ptr[3 * j + c] + 3 * k + r
    }

    /// Split a values array into the per-node column blocks (columns 3j..3j+3).
    fn node_blocks<'a>(&self, values: &'a mut [f64]) -> Vec<&'a mut [f64]> {
        let mut out = Vec::with_capacity(self.n_nodes);
        let mut rest = values;
        for j in 0..self.n_nodes {
            let len = self.col_ptr[3 * j + 3] - self.col_ptr[3 * j];
            let (head, tail) = rest.split_at_mut(len);
            out.push(head);
            rest = tail;
        }
        out
    }

    /// y = A x for the symmetric matrix whose upper triangle is `values`.
    pub fn sym_matvec(&self, values: &[f64], x: &[f64]) -> Vec<f64> {
        let n = self.n_dofs();
        let mut y = vec![0.0; n];
        for j in 0..n {
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[p];
                let v = values[p];
                y[i] += v * x[j];
                if i != j {
                    y[j] += v * x[i];
                }
            }
        }
        y
    }
}

/// Per-tet element data (gradients, volume, Lamé pair), in parallel. An error
/// names the first tet that is degenerate or inverted.
pub fn element_data(
    vertices: &[Point3<f64>],
    tets: &[[usize; 4]],
    lame: &[(f64, f64)],
) -> Result<Vec<P1Element>> {
    let mut out = Vec::new();
    element_data_into(vertices, tets, lame, &mut out)?;
    Ok(out)
}

/// [`element_data`] into `out` (its memory reused). A degenerate or
/// inverted tet is written with volume 0 and reported.
pub fn element_data_into(
    vertices: &[Point3<f64>],
    tets: &[[usize; 4]],
    lame: &[(f64, f64)],
    out: &mut Vec<P1Element>,
) -> Result<()> {
    out.clear();
    out.par_extend(tets.par_iter().zip(lame.par_iter()).map(
        |(t, &(lambda, mu))| match p1_gradients(&t.map(|v| vertices[v])) {
            Some((grad, volume)) if volume > 0.0 => P1Element {
                grad,
                volume,
                lambda,
                mu,
            },
            _ => P1Element {
                grad: [nalgebra::Vector3::zeros(); 4],
                volume: 0.0,
                lambda,
                mu,
            },
        },
    ));
    if let Some(t) = out.iter().position(|e| e.volume <= 0.0) {
        return Err(Error::mesh(
            "assembly",
            format!(
                "tet {t} {:?} is degenerate or inverted (volume ≤ 0)",
                tets[t]
            ),
        ));
    }
    Ok(())
}

/// Assemble the stiffness K (plus α·M, the P1 mass matrix times the identity,
/// when `alpha > 0`) into `values` (len = pattern.nnz()), overwriting it.
/// Nodes that belong to no tet get a unit diagonal so the matrix stays SPD.
pub fn assemble_into(
    pattern: &DofPattern,
    tets: &[[usize; 4]],
    elements: &[P1Element],
    alpha: f64,
    values: &mut [f64],
) {
    assert_eq!(values.len(), pattern.nnz());
    let blocks = pattern.node_blocks(values);
    blocks.into_par_iter().enumerate().for_each(|(j, block)| {
        block.fill(0.0);
        let base = pattern.col_ptr[3 * j];
        let col_off = [
            0,
            pattern.col_ptr[3 * j + 1] - base,
            pattern.col_ptr[3 * j + 2] - base,
        ];
        let lower = pattern.lower_neighbours(j);
        if !pattern.node_is_used(j) {
            for c in 0..3 {
                block[col_off[c] + 3 * (lower.len() - 1) + c] = 1.0;
            }
            return;
        }
        for &(e, b) in &pattern.inc[pattern.inc_ptr[j]..pattern.inc_ptr[j + 1]] {
            let (e, b) = (e as usize, b as usize);
            let el = &elements[e];
            let tet = tets[e];
            for a in 0..4 {
                let i = tet[a];
                if i > j {
                    continue;
                }
                let k = lower.binary_search(&(i as u32)).expect("pattern mismatch");
                let kab = el.block(a, b);
                let m = if alpha > 0.0 {
                    alpha * el.volume / 20.0 * if a == b { 2.0 } else { 1.0 }
                } else {
                    0.0
                };
                for c in 0..3 {
                    let rmax = if i == j { c + 1 } else { 3 };
                    for r in 0..rmax {
                        let mut v = kab[(r, c)];
                        if r == c {
                            v += m;
                        }
                        block[col_off[c] + 3 * k + r] += v;
                    }
                }
            }
        }
    });
}

/// Convenience: element data + assembly into a fresh values vector.
pub fn assemble(
    pattern: &DofPattern,
    vertices: &[Point3<f64>],
    tets: &[[usize; 4]],
    lame: &[(f64, f64)],
    alpha: f64,
) -> Result<Vec<f64>> {
    let elements = element_data(vertices, tets, lame)?;
    let mut values = vec![0.0; pattern.nnz()];
    assemble_into(pattern, tets, &elements, alpha, &mut values);
    Ok(values)
}
