//! A sparse Cholesky split in two subdomains and their separator
//! (substructuring, a Schur complement on the separator), so that the two
//! subdomains are factored and solved at once on two cores.
//!
//! Rows are in three blocks: 1 and 2, never coupled to each other, and the
//! separator S coupled to both. With Mᵢ = [Aᵢᵢ Aᵢₛ; Aₛᵢ Aₛₛ] the principal
//! submatrix on block i and S (SPD, as A is), its factor
//! Lᵢ = [Lᵢᵢ 0; Lₛᵢ Tᵢ] (S ordered last) holds everything block i gives:
//! Tᵢ Tᵢᵀ = Aₛₛ − Aₛᵢ Aᵢᵢ⁻¹ Aᵢₛ. The factor of the whole matrix is then
//! [L₁₁ 0 0; 0 L₂₂ 0; Lₛ₁ Lₛ₂ Lₛ] with Lₛ Lₛᵀ = T₁T₁ᵀ + T₂T₂ᵀ − Aₛₛ, the
//! Schur complement of both blocks (dense). A x = b is solved as
//! zᵢ = Lᵢᵢ⁻¹ bᵢ, Lₛ Lₛᵀ xₛ = bₛ − Lₛ₁ z₁ − Lₛ₂ z₂,
//! xᵢ = Lᵢᵢ⁻ᵀ (zᵢ − Lₛᵢᵀ xₛ): the two blocks' halves by
//! [`forward_leading`] and [`backward_leading`], on the factor's
//! supernodes.
//!
//! Each block is ordered by faer's AMD, the separator after it; the two
//! blocks run as two fixed tasks (`rayon::join`), each on one thread, so
//! the result is the same byte for byte on any number of threads.

use super::solver::Cholesky;
use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::sparse::linalg::amd;
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Accum, Conj, Mat, MatMut, Par};
use nalgebra::Point3;

/// Which block a row of the matrix is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Block {
    /// Coupled to itself and the separator only.
    First,
    /// Coupled to itself and the separator only.
    Second,
    /// Coupled to anything.
    Separator,
}

/// The factor of a matrix split by a separator (module docs).
pub struct SplitCholesky {
    n: usize,
    domains: [Domain; 2],
    /// The separator's rows, in its order in both domains.
    separator: Vec<usize>,
    /// Aₛₛ's upper entries: (row, column) in the separator's order and the
    /// index of the value in the whole matrix's values.
    separator_entries: Vec<(usize, usize, usize)>,
    /// Lₛ (lower; the upper part zero), once factored.
    schur: Option<Mat<f64>>,
}

/// One block and the separator: Mᵢ's pattern in its own order and its factor.
struct Domain {
    /// The whole matrix's rows of Mᵢ, in Mᵢ's order: the block's (AMD), then
    /// the separator's.
    rows: Vec<usize>,
    /// How many rows are the block's.
    interior: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// For each of Mᵢ's entries, the index of its value in the whole matrix's.
    from: Vec<usize>,
    factor: Cholesky,
}

impl SplitCholesky {
    /// The analysis of the SPD matrix whose upper triangle has this pattern
    /// (CSC, rows sorted), split as `blocks` says. Refuses an entry that
    /// couples the first block to the second, and a block with no rows.
    pub fn analyse(col_ptr: &[usize], row_idx: &[usize], blocks: &[Block]) -> Result<Self> {
        let n = col_ptr.len() - 1;
        assert_eq!(blocks.len(), n);
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                let (a, b) = (blocks[i], blocks[j]);
                if a != b && a != Block::Separator && b != Block::Separator {
                    return Err(Error::Numerical(format!(
                        "rows {i} and {j} couple the two blocks: not a separator"
                    )));
                }
            }
        }
        for block in [Block::First, Block::Second] {
            if !blocks.contains(&block) {
                return Err(Error::Numerical(format!("the {block:?} block has no rows")));
            }
        }
        let separator: Vec<usize> = (0..n).filter(|&i| blocks[i] == Block::Separator).collect();
        let mut in_separator = vec![usize::MAX; n];
        separator
            .iter()
            .enumerate()
            .for_each(|(k, &i)| in_separator[i] = k);
        let separator_entries = (0..n)
            .filter(|&j| blocks[j] == Block::Separator)
            .flat_map(|j| {
                let in_separator = &in_separator;
                (col_ptr[j]..col_ptr[j + 1]).filter_map(move |e| {
                    let i = row_idx[e];
                    (in_separator[i] != usize::MAX).then(|| (in_separator[i], in_separator[j], e))
                })
            })
            .collect();
        let (first, second) = rayon::join(
            || Domain::analyse(col_ptr, row_idx, blocks, Block::First, &separator),
            || Domain::analyse(col_ptr, row_idx, blocks, Block::Second, &separator),
        );
        Ok(SplitCholesky {
            n,
            domains: [first?, second?],
            separator,
            separator_entries,
            schur: None,
        })
    }

    /// Rows in the separator.
    pub fn separator_len(&self) -> usize {
        self.separator.len()
    }

    /// Stored entries of the two blocks' factors and the separator's dense one.
    pub fn factor_nnz(&self) -> usize {
        let s = self.separator.len();
        self.domains
            .iter()
            .map(|d| d.factor.factor_nnz())
            .sum::<usize>()
            + s * (s + 1) / 2
    }

    /// Numeric factorisation of the matrix with these upper-triangle `values`
    /// (the pattern analysed).
    pub fn factorize(&mut self, values: &[f64]) -> Result<()> {
        self.schur = None;
        let [first, second] = &mut self.domains;
        let (t1, t2) = rayon::join(|| first.factorize(values), || second.factorize(values));
        let (t1, t2) = (t1?, t2?);
        // Lₛ Lₛᵀ = T₁T₁ᵀ + T₂T₂ᵀ − Aₛₛ (lower halves), every product and
        // factorisation on one thread (faer's `*` would split by the
        // machine's thread count; `+=` is element by element).
        let m = self.separator.len();
        let mut s = t1;
        s += &t2;
        for &(a, b, e) in &self.separator_entries {
            s[(b, a)] -= values[e];
        }
        let mut mem = MemBuffer::try_new(llt::factor::cholesky_in_place_scratch::<f64>(
            m,
            Par::Seq,
            Default::default(),
        ))
        .map_err(|_| Error::Numerical("out of memory for the separator's factor".into()))?;
        llt::factor::cholesky_in_place(
            s.as_mut(),
            Default::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|_| {
            Error::Numerical("the separator's Schur complement is not positive definite".into())
        })?;
        self.schur = Some(s);
        Ok(())
    }

    /// Solve A x = b in place for one or more right-hand sides (columns of
    /// length n, one after the other).
    pub fn solve_in_place(&self, rhs: &mut [f64]) {
        let schur = self.schur.as_ref().expect("solve before factorize");
        assert_eq!(rhs.len() % self.n, 0);
        let k = rhs.len() / self.n;
        let (n, m) = (self.n, self.separator.len());
        let [first, second] = &self.domains;
        let b: &[f64] = rhs;
        let (mut y1, mut y2) = rayon::join(|| first.forward(b, n, k), || second.forward(b, n, k));
        let mut xs = Mat::<f64>::from_fn(m, k, |r, j| {
            b[j * n + self.separator[r]]
                + y1[(first.interior + r, j)]
                + y2[(second.interior + r, j)]
        });
        llt::solve::solve_in_place_with_conj(
            schur.as_ref(),
            Conj::No,
            xs.as_mut(),
            Par::Seq,
            MemStack::new(&mut MemBuffer::new(StackReq::EMPTY)),
        );
        rayon::join(
            || first.backward(&mut y1, &xs),
            || second.backward(&mut y2, &xs),
        );
        for (d, y) in [(first, &y1), (second, &y2)] {
            for j in 0..k {
                for (r, &row) in d.rows.iter().enumerate() {
                    rhs[j * n + row] = y[(r, j)];
                }
            }
        }
    }
}

impl Domain {
    /// Mᵢ for this block (its rows by AMD, then the separator) and its
    /// symbolic analysis: Mᵢ's pattern is gathered once from the whole
    /// matrix in a first order (the block's rows, then the separator's),
    /// whose leading columns are the block's own principal submatrix for
    /// AMD, then renumbered by AMD's order.
    fn analyse(
        col_ptr: &[usize],
        row_idx: &[usize],
        blocks: &[Block],
        block: Block,
        separator: &[usize],
    ) -> Result<Self> {
        let n = col_ptr.len() - 1;
        let own: Vec<usize> = (0..n).filter(|&i| blocks[i] == block).collect();
        let size = own.len() + separator.len();
        let mut first = vec![usize::MAX; n];
        own.iter()
            .chain(separator)
            .enumerate()
            .for_each(|(k, &i)| first[i] = k);
        let entries = (0..n).filter(|&j| first[j] != usize::MAX).flat_map(|j| {
            let first = &first;
            (col_ptr[j]..col_ptr[j + 1])
                .filter(move |&e| first[row_idx[e]] != usize::MAX)
                .map(move |e| (first[row_idx[e]], first[j], e))
        });
        let (cp, ri, from) = upper_csc(size, entries);
        let k = own.len();
        let order = amd_order(&cp[..=k], &ri[..cp[k]])?;
        let mut renumber: Vec<usize> = (0..size).collect();
        order
            .iter()
            .enumerate()
            .for_each(|(new, &old)| renumber[old] = new);
        let renumbered = (0..size).flat_map(|c| {
            let (ri, renumber) = (&ri, &renumber);
            (cp[c]..cp[c + 1]).map(move |x| (renumber[ri[x]], renumber[c], x))
        });
        let (col, idx, at) = upper_csc(size, renumbered);
        let factor = Cholesky::analyse_upper_in_order(size, &col, &idx)?.sequential();
        Ok(Domain {
            interior: k,
            rows: order
                .iter()
                .map(|&o| own[o])
                .chain(separator.iter().copied())
                .collect(),
            col_ptr: col,
            row_idx: idx,
            from: at.iter().map(|&x| from[x]).collect(),
            factor,
        })
    }

    /// Lᵢ from the whole matrix's values; returns Tᵢ Tᵢᵀ (its lower half).
    fn factorize(&mut self, values: &[f64]) -> Result<Mat<f64>> {
        let local: Vec<f64> = self.from.iter().map(|&e| values[e]).collect();
        self.factor
            .factorize_upper(&self.col_ptr, &self.row_idx, &local)?;
        let t = trailing_block(&self.factor, self.interior);
        let mut product = Mat::<f64>::zeros(t.nrows(), t.nrows());
        triangular::matmul(
            product.as_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            t.as_ref(),
            BlockStructure::TriangularLower,
            t.transpose(),
            BlockStructure::TriangularUpper,
            1.0,
            Par::Seq,
        );
        Ok(product)
    }

    /// [zᵢ; −Lₛᵢ zᵢ] for the block's part of `b` (k columns of length n).
    fn forward(&self, b: &[f64], n: usize, k: usize) -> Mat<f64> {
        let mut y = Mat::<f64>::from_fn(self.rows.len(), k, |r, j| {
            if r < self.interior {
                b[j * n + self.rows[r]]
            } else {
                0.0
            }
        });
        forward_leading(&self.factor, self.interior, y.as_mut());
        y
    }

    /// [xᵢ; xₛ] from [zᵢ; ·] and the separator's xₛ.
    fn backward(&self, y: &mut Mat<f64>, xs: &Mat<f64>) {
        for j in 0..y.ncols() {
            for r in 0..xs.nrows() {
                y[(self.interior + r, j)] = xs[(r, j)];
            }
        }
        backward_leading(&self.factor, self.interior, y.as_mut());
    }
}

/// The upper triangle (CSC, rows sorted) of an m × m symmetric pattern
/// given as entries (i, j, tag), each once in either triangle; with each
/// stored entry's tag.
fn upper_csc(
    m: usize,
    entries: impl Iterator<Item = (usize, usize, usize)>,
) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut lists = vec![Vec::new(); m];
    for (i, j, tag) in entries {
        lists[i.max(j)].push((i.min(j), tag));
    }
    let mut col_ptr = vec![0];
    let (mut row_idx, mut tags) = (Vec::new(), Vec::new());
    for mut list in lists {
        list.sort_unstable();
        for (r, tag) in list {
            row_idx.push(r);
            tags.push(tag);
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, tags)
}

/// faer's AMD on the matrix with this upper pattern (CSC, rows sorted):
/// order[new] = old.
fn amd_order(col_ptr: &[usize], row_idx: &[usize]) -> Result<Vec<usize>> {
    let m = col_ptr.len() - 1;
    let sym = SymbolicSparseColMatRef::new_checked(m, m, col_ptr, None, row_idx);
    let (mut perm, mut inv) = (vec![0usize; m], vec![0usize; m]);
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(m, row_idx.len()))
        .map_err(|_| Error::Numerical("out of memory for the ordering".into()))?;
    amd::order(
        &mut perm,
        &mut inv,
        sym,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .map_err(|e| Error::Numerical(format!("AMD ordering failed: {e:?}")))?;
    Ok(perm)
}

/// L₂₂, the factor's trailing block from column `first` on (dense,
/// column-major, lower; the upper part zero): for L = [L₁₁ 0; L₂₁ L₂₂],
/// L₂₂ L₂₂ᵀ = A₂₂ − A₂₁ A₁₁⁻¹ A₁₂ is the Schur complement of the leading
/// block.
fn trailing_block(factor: &Cholesky, first: usize) -> Mat<f64> {
    let llt = factor.supernodal();
    let symbolic = llt.symbolic();
    let n = symbolic.nrows();
    let mut t = Mat::<f64>::zeros(n - first, n - first);
    for s in 0..symbolic.n_supernodes() {
        let node = llt.supernode(s);
        let (start, ls) = (node.start(), node.val());
        let width = ls.ncols();
        for c in start.max(first)..start + width {
            let j = c - start;
            for r in j..width {
                t[(start + r - first, c - first)] = ls[(r, j)];
            }
            for (k, &row) in node.pattern().iter().enumerate() {
                t[(row - first, c - first)] = ls[(width + k, j)];
            }
        }
    }
    t
}

/// Forward substitution with the leading columns only: for
/// L = [L₁₁ 0; L₂₁ L₂₂] (L₁₁ the first `first` columns) and y = [b₁; b₂],
/// y becomes [L₁₁⁻¹ b₁; b₂ − L₂₁ L₁₁⁻¹ b₁] (each column of `y`).
fn forward_leading(factor: &Cholesky, first: usize, mut y: MatMut<'_, f64>) {
    let llt = factor.supernodal();
    let k = y.ncols();
    let mut work = Mat::<f64>::zeros(tallest_supernode(factor), k);
    for s in 0..llt.symbolic().n_supernodes() {
        let node = llt.supernode(s);
        let (start, ls) = (node.start(), node.val());
        if start >= first {
            break;
        }
        let width = ls.ncols();
        let m = width.min(first - start);
        solve_lower_triangular_in_place(
            ls.submatrix(0, 0, m, m),
            y.as_mut().subrows_mut(start, m),
            Par::Seq,
        );
        let below = ls.submatrix(m, 0, ls.nrows() - m, m);
        let mut update = work.as_mut().subrows_mut(0, below.nrows());
        matmul(
            update.as_mut(),
            Accum::Replace,
            below,
            y.as_ref().subrows(start, m),
            1.0,
            Par::Seq,
        );
        for j in 0..k {
            for r in 0..width - m {
                y[(start + m + r, j)] -= update[(r, j)];
            }
            for (idx, &row) in node.pattern().iter().enumerate() {
                y[(row, j)] -= update[(width - m + idx, j)];
            }
        }
    }
}

/// Back substitution with the leading columns only: for
/// L = [L₁₁ 0; L₂₁ L₂₂] and y = [z₁; x₂], y becomes
/// [L₁₁⁻ᵀ (z₁ − L₂₁ᵀ x₂); x₂] (each column of `y`).
fn backward_leading(factor: &Cholesky, first: usize, mut y: MatMut<'_, f64>) {
    let llt = factor.supernodal();
    let k = y.ncols();
    let mut work = Mat::<f64>::zeros(tallest_supernode(factor), k);
    for s in (0..llt.symbolic().n_supernodes()).rev() {
        let node = llt.supernode(s);
        let (start, ls) = (node.start(), node.val());
        if start >= first {
            continue;
        }
        let width = ls.ncols();
        let m = width.min(first - start);
        let rows = ls.nrows() - m;
        let mut known = work.as_mut().subrows_mut(0, rows);
        for j in 0..k {
            for r in 0..width - m {
                known[(r, j)] = y[(start + m + r, j)];
            }
            for (idx, &row) in node.pattern().iter().enumerate() {
                known[(width - m + idx, j)] = y[(row, j)];
            }
        }
        let below = ls.submatrix(m, 0, rows, m);
        matmul(
            y.as_mut().subrows_mut(start, m),
            Accum::Add,
            below.transpose(),
            known.as_ref(),
            -1.0,
            Par::Seq,
        );
        solve_upper_triangular_in_place(
            ls.submatrix(0, 0, m, m).transpose(),
            y.as_mut().subrows_mut(start, m),
            Par::Seq,
        );
    }
}

/// The most rows of any supernode of the factor (the solves' one buffer).
fn tallest_supernode(factor: &Cholesky) -> usize {
    let llt = factor.supernodal();
    (0..llt.symbolic().n_supernodes())
        .map(|s| llt.supernode(s).val().nrows())
        .max()
        .unwrap_or(0)
}

/// Coordinate bisection: the rows whose points lie below the median along
/// the points' longest extent (ties by index) are the first block, the
/// others the second, less those of them coupled to the first (in the upper
/// pattern given), which are the separator.
pub fn bisect(points: &[Point3<f64>], col_ptr: &[usize], row_idx: &[usize]) -> Vec<Block> {
    let n = points.len();
    assert_eq!(col_ptr.len(), n + 1);
    let (lo, hi) = points.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let extent = hi - lo;
    let axis = (0..3)
        .max_by(|&a, &b| extent[a].total_cmp(&extent[b]))
        .expect("three axes");
    let mut by: Vec<usize> = (0..n).collect();
    by.sort_by(|&a, &b| points[a][axis].total_cmp(&points[b][axis]).then(a.cmp(&b)));
    let mut blocks = vec![Block::Second; n];
    by[..n / 2].iter().for_each(|&i| blocks[i] = Block::First);
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            match (blocks[i], blocks[j]) {
                (Block::First, Block::Second) => blocks[j] = Block::Separator,
                (Block::Second, Block::First) => blocks[i] = Block::Separator,
                _ => {}
            }
        }
    }
    blocks
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The upper triangle of the 9-point stencil's SPD matrix on a
    /// `side` × `side` grid (2-ring-like coupling, as a surface's LᵀL), with
    /// an irregular diagonal, and the grid's points.
    fn grid(side: usize) -> (Vec<usize>, Vec<usize>, Vec<f64>, Vec<Point3<f64>>) {
        let n = side * side;
        let (mut cp, mut ri, mut va) = (vec![0], Vec::new(), Vec::new());
        for j in 0..n {
            let (rj, cj) = (j / side, j % side);
            for i in 0..=j {
                let (r, c) = (i / side, i % side);
                if r.abs_diff(rj) <= 1 && c.abs_diff(cj) <= 1 {
                    ri.push(i);
                    va.push(if i == j {
                        8.5 + (j % 7) as f64 * 0.1
                    } else {
                        -1.0
                    });
                }
            }
            cp.push(ri.len());
        }
        let points = (0..n)
            .map(|k| Point3::new((k % side) as f64, (k / side) as f64 * 1.3, 0.0))
            .collect();
        (cp, ri, va, points)
    }

    /// The split factor solves what the whole one solves (three columns),
    /// to round-off; the separator is one grid line.
    #[test]
    fn split_solves_as_the_whole_factor() {
        let side = 40;
        let (cp, ri, va, points) = grid(side);
        let n = side * side;
        let blocks = bisect(&points, &cp, &ri);
        let mut split = SplitCholesky::analyse(&cp, &ri, &blocks).unwrap();
        assert_eq!(split.separator_len(), side);
        split.factorize(&va).unwrap();
        let mut whole = Cholesky::analyse_upper(n, &cp, &ri).unwrap();
        whole.factorize_upper(&cp, &ri, &va).unwrap();
        let b: Vec<f64> = (0..3 * n).map(|k| ((k * 37) % 101) as f64 - 50.0).collect();
        let (mut x, mut y) = (b.clone(), b.clone());
        split.solve_in_place(&mut x);
        whole.solve_in_place(&mut y);
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let off = x
            .iter()
            .zip(&y)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            off <= 1e-12 * scale,
            "split against whole: {off:e} of {scale:e}"
        );
    }

    /// The upper CSC of a dense matrix's entries that are not zero.
    fn upper(a: &nalgebra::DMatrix<f64>) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let n = a.nrows();
        let (mut cp, mut ri, mut va) = (vec![0], Vec::new(), Vec::new());
        for j in 0..n {
            for i in 0..=j {
                if a[(i, j)] != 0.0 {
                    ri.push(i);
                    va.push(a[(i, j)]);
                }
            }
            cp.push(ri.len());
        }
        (cp, ri, va)
    }

    /// The factor read by columns against dense linear algebra, for every
    /// split point of a dense matrix (one supernode: every split point
    /// inside it) and of a banded one (many supernodes): T Tᵀ is the Schur
    /// complement A₂₂ − A₂₁ A₁₁⁻¹ A₁₂, the forward pass leaves
    /// b₂ − A₂₁ A₁₁⁻¹ b₁ below, and the back pass A₁₁⁻¹ (b₁ − A₁₂ x₂) above.
    #[test]
    fn the_factor_read_by_columns_is_the_block_elimination() {
        let n = 12;
        let dense = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                n as f64 + 1.0
            } else {
                1.0 / (1.0 + (i + 2 * j) as f64 % 5.0)
            }
        });
        let dense = &dense * dense.transpose();
        let banded = nalgebra::DMatrix::from_fn(n, n, |i, j| match i.abs_diff(j) {
            0 => 4.0 + (i % 3) as f64,
            1 | 2 => -1.0 + 0.1 * ((i + j) % 4) as f64,
            _ => 0.0,
        });
        for a in [dense, banded] {
            let (cp, ri, va) = upper(&a);
            let mut f = Cholesky::analyse_upper_in_order(n, &cp, &ri)
                .unwrap()
                .sequential();
            f.factorize_upper(&cp, &ri, &va).unwrap();
            let b = nalgebra::DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
            let x2 = nalgebra::DVector::from_fn(n, |i, _| (i as f64 * 1.3).cos());
            for first in 0..=n {
                let m = n - first;
                let a11 = a.view((0, 0), (first, first)).into_owned();
                let a12 = a.view((0, first), (first, m)).into_owned();
                let a21 = a12.transpose();
                let inv = a11
                    .clone()
                    .cholesky()
                    .map(|c| c.inverse())
                    .unwrap_or(a11.clone());
                let schur = a.view((first, first), (m, m)) - &a21 * &inv * &a12;
                let t = trailing_block(&f, first);
                let tt = nalgebra::DMatrix::from_fn(m, m, |i, j| {
                    (0..m).map(|k| t[(i, k)] * t[(j, k)]).sum::<f64>()
                });
                assert!((tt - &schur).amax() < 1e-10, "first {first}: T Tᵀ");
                let (b1, b2) = (b.rows(0, first).into_owned(), b.rows(first, m).into_owned());
                let mut y = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
                forward_leading(&f, first, y.as_mut());
                let below = &b2 - &a21 * &inv * &b1;
                (0..m).for_each(|i| {
                    assert!(
                        (y[(first + i, 0)] - below[i]).abs() < 1e-10,
                        "first {first}: forward"
                    )
                });
                (0..m).for_each(|i| y[(first + i, 0)] = x2[first + i]);
                backward_leading(&f, first, y.as_mut());
                let above = &inv * (&b1 - &a12 * x2.rows(first, m));
                (0..first).for_each(|i| {
                    assert!((y[(i, 0)] - above[i]).abs() < 1e-10, "first {first}: back")
                });
            }
        }
    }

    /// A first block of one row, and a separator of no rows (two
    /// components), solve as the whole factor does; a block with no rows is
    /// refused.
    #[test]
    fn empty_separators_and_halves() {
        let (cp, ri, va, _) = grid(6);
        let n = 36;
        let mut whole = Cholesky::analyse_upper(n, &cp, &ri).unwrap();
        whole.factorize_upper(&cp, &ri, &va).unwrap();
        let b: Vec<f64> = (0..n).map(|k| (k as f64).sin()).collect();
        let mut expected = b.clone();
        whole.solve_in_place(&mut expected);
        // The corner row 0 alone, its three neighbours the separator.
        let mut blocks = vec![Block::Second; n];
        blocks[0] = Block::First;
        for i in [1, 6, 7] {
            blocks[i] = Block::Separator;
        }
        let mut split = SplitCholesky::analyse(&cp, &ri, &blocks).unwrap();
        split.factorize(&va).unwrap();
        let mut x = b.clone();
        split.solve_in_place(&mut x);
        let off = x
            .iter()
            .zip(&expected)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(off < 1e-12, "{off:e}");
        // Two components (a block-diagonal matrix), no separator.
        let two = nalgebra::DMatrix::from_fn(8, 8, |i, j| {
            if i == j {
                3.0
            } else if (i < 4) == (j < 4) && i.abs_diff(j) == 1 {
                -1.0
            } else {
                0.0
            }
        });
        let (cp, ri, va) = upper(&two);
        let blocks: Vec<Block> = (0..8)
            .map(|i| if i < 4 { Block::First } else { Block::Second })
            .collect();
        let mut split = SplitCholesky::analyse(&cp, &ri, &blocks).unwrap();
        assert_eq!(split.separator_len(), 0);
        split.factorize(&va).unwrap();
        let mut x: Vec<f64> = (0..8).map(|i| i as f64).collect();
        split.solve_in_place(&mut x);
        let back = two * nalgebra::DVector::from_vec(x);
        (0..8).for_each(|i| assert!((back[i] - i as f64).abs() < 1e-12));
        let lonely = vec![Block::Second; 8];
        let err = SplitCholesky::analyse(&cp, &ri, &lonely).err().unwrap();
        assert!(err.to_string().contains("no rows"), "{err}");
    }

    /// Blocks that touch are refused.
    #[test]
    fn blocks_that_touch_are_refused() {
        let (cp, ri, _, points) = grid(10);
        let mut blocks = bisect(&points, &cp, &ri);
        blocks
            .iter_mut()
            .filter(|b| **b == Block::Separator)
            .for_each(|b| *b = Block::Second);
        let err = SplitCholesky::analyse(&cp, &ri, &blocks).err().unwrap();
        assert!(err.to_string().contains("not a separator"), "{err}");
    }
}
