//! Sparse Cholesky (faer, supernodal LLᵀ) with a nested-dissection ordering
//! from METIS computed once per mesh on the node graph and expanded to the
//! three dofs of each node. faer's built-in AMD gives about 2.7× more fill on
//! 3D tet meshes (DESIGN.md), so the ordering is passed as
//! `SymmetricOrdering::Custom`.
//!
//! The symbolic analysis depends only on the [`DofPattern`]; numeric
//! refactorisation reuses it whenever coordinates, materials or Dirichlet
//! sets change, and reuses the factor's values and one scratch buffer (for
//! factorisations and solves alike) too.

use super::assembly::DofPattern;
use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// Fill-reducing ordering used for the factorisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Ordering {
    /// METIS nested dissection on the node graph (default).
    NestedDissection,
    /// faer's approximate minimum degree on the dof graph.
    Amd,
}

/// Nested-dissection permutation of the nodes (METIS_NodeND); returns
/// `perm` with perm[new] = old.
pub fn metis_node_nd(pattern: &DofPattern) -> Result<Vec<usize>> {
    let n = pattern.n_nodes;
    // Symmetric adjacency without self loops, from the lower lists.
    let mut deg = vec![0usize; n];
    for j in 0..n {
        for &i in pattern.lower_neighbours(j) {
            let i = i as usize;
            if i != j {
                deg[i] += 1;
                deg[j] += 1;
            }
        }
    }
    let mut xadj = vec![0i32; n + 1];
    for j in 0..n {
        xadj[j + 1] = xadj[j] + deg[j] as i32;
    }
    let mut fill: Vec<usize> = xadj[..n].iter().map(|&x| x as usize).collect();
    let mut adjncy = vec![0i32; xadj[n] as usize];
    for j in 0..n {
        for &i in pattern.lower_neighbours(j) {
            let i = i as usize;
            if i != j {
                adjncy[fill[i]] = j as i32;
                fill[i] += 1;
                adjncy[fill[j]] = i as i32;
                fill[j] += 1;
            }
        }
    }
    if adjncy.is_empty() {
        return Ok((0..n).collect());
    }
    let mut nv = n as i32;
    let mut options = [0i32; metis_sys::METIS_NOPTIONS as usize];
    let mut perm = vec![0i32; n];
    let mut iperm = vec![0i32; n];
    // METIS seeds one random state shared by the whole process (GKlib's
    // generator is a global): two orderings at once interleave its draws,
    // and each gets another permutation — another factor, other last bits
    // downstream (tests/determinism.rs). One ordering at a time.
    static METIS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = METIS.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: arrays sized as METIS documents (xadj n+1, adjncy 2|E|, perm/iperm n).
    let status = unsafe {
        metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
        // Deterministic: fixed seed (METIS default is also fixed, but be explicit).
        options[metis_sys::moptions_et_METIS_OPTION_SEED as usize] = 7;
        metis_sys::METIS_NodeND(
            &mut nv,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(Error::Numerical(format!(
            "METIS_NodeND failed with status {status}"
        )));
    }
    // METIS: row i of the permuted matrix is row perm[i] of the original.
    Ok(perm.into_iter().map(|p| p as usize).collect())
}

/// The parallel split of faer's factorisation and solves: fixed, not the
/// machine's thread count, because the split decides the order of the
/// floating-point sums in the dense kernels — with `Par::rayon(threads)`
/// the factor (and every result downstream: osteotomy, wrap, matching)
/// differed in the last bits between 1 and 2 threads. With a fixed split
/// rayon runs the same tasks on however many threads there are, and the
/// result is the same byte for byte (`tests/determinism.rs`).
pub const FACTOR_TASKS: usize = 4;

/// The size of a factor by its columns ([`Cholesky::column_counts`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ColumnCounts {
    /// Entries of L on and below the diagonal.
    pub entries: usize,
    /// Σ_j c_j² over the columns of L.
    pub flops: f64,
}

/// Symbolic + numeric Cholesky factorisation of an SPD matrix with the
/// pattern of a [`DofPattern`].
pub struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    factored: bool,
    par: Par,
    scratch: Scratch,
}

/// faer's scratch memory, kept between calls and grown to the largest
/// requirement seen (wrapping refactorises up to 200 times on one pattern).
struct Scratch {
    req: StackReq,
    buffer: MemBuffer,
}

impl Scratch {
    fn new() -> Self {
        Scratch {
            req: StackReq::EMPTY,
            buffer: MemBuffer::new(StackReq::EMPTY),
        }
    }

    /// Room for `req`; None when it cannot be allocated.
    fn stack(&mut self, req: StackReq) -> Option<&mut MemStack> {
        let need = self.req.or(req);
        if need != self.req {
            self.buffer = MemBuffer::try_new(need).ok()?;
            self.req = need;
        }
        Some(MemStack::new(&mut self.buffer))
    }
}

impl Cholesky {
    /// Symbolic analysis (ordering + elimination tree + supernodes).
    pub fn analyse(pattern: &DofPattern, ordering: Ordering) -> Result<Self> {
        let n = pattern.n_dofs();
        let (fwd, inv);
        let ord = match ordering {
            Ordering::Amd => SymmetricOrdering::Amd,
            Ordering::NestedDissection => {
                let node_perm = metis_node_nd(pattern)?;
                let mut f = Vec::with_capacity(n);
                for &p in &node_perm {
                    f.extend_from_slice(&[3 * p, 3 * p + 1, 3 * p + 2]);
                }
                let mut iv = vec![0usize; n];
                for (new, &old) in f.iter().enumerate() {
                    iv[old] = new;
                }
                fwd = f;
                inv = iv;
                SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n))
            }
        };
        Self::analyse_upper_with(
            n,
            &pattern.col_ptr,
            &pattern.row_idx,
            ord,
            CholeskySymbolicParams::default(),
        )
    }

    /// A factorisation of this analysis, not yet computed.
    fn with_symbolic(symbolic: SymbolicCholesky<usize>) -> Self {
        Cholesky {
            l_values: vec![0.0; symbolic.len_val()],
            symbolic,
            factored: false,
            par: Par::rayon(FACTOR_TASKS),
            scratch: Scratch::new(),
        }
    }

    /// This factorisation and its solves on one thread, not split in
    /// [`FACTOR_TASKS`]: for a surface's scalar system the supernodes are
    /// small and the split only adds waiting (a 100k-vertex surface's LᵀL
    /// on 2 cores: the solve of 3 columns 140 ms split, 50 ms on one thread;
    /// the factor of its 67k free vertices about 80 ms faster). The result
    /// is as deterministic as the split one.
    pub fn sequential(mut self) -> Self {
        self.par = Par::Seq;
        self
    }

    /// Whether a factor is there to solve with.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Number of stored entries of the factor L (fill).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// The factor's column counts, as CHOLMOD and the literature count them:
    /// entries of L on and below the diagonal (faer's supernodal
    /// [`factor_nnz`](Self::factor_nnz) also stores the upper half of each
    /// supernode's dense diagonal block) and the factorisation's flops,
    /// Σ_j c_j² over the columns (c_j the entries of column j) — the work of
    /// the outer-product updates that dominate the numeric factorisation.
    pub fn column_counts(&self) -> ColumnCounts {
        let mut counts = ColumnCounts {
            entries: 0,
            flops: 0.0,
        };
        let mut add = |c: usize| {
            counts.entries += c;
            counts.flops += (c * c) as f64;
        };
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                s.col_ptr().windows(2).for_each(|w| add(w[1] - w[0]));
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                let below = s.col_ptr_for_row_idx();
                for k in 0..s.n_supernodes() {
                    let width = end[k] - begin[k];
                    let rows = width + (below[k + 1] - below[k]);
                    (0..width).for_each(|j| add(rows - j));
                }
            }
        }
        counts
    }

    /// Symbolic analysis of any sparse SPD matrix given by the pattern of its
    /// upper triangle (CSC, rows sorted in each column), with faer's AMD
    /// ordering: for the scalar systems beside elasticity (a surface's
    /// normal equations).
    pub fn analyse_upper(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Result<Self> {
        Self::analyse_upper_with(
            n,
            col_ptr,
            row_idx,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
    }

    /// Symbolic analysis of a sparse SPD matrix (upper triangle, CSC, rows
    /// sorted) in the order given: no fill-reducing permutation, always
    /// supernodal. For a caller that ordered the matrix itself and reads the
    /// factor by columns (`fem::substructure`).
    pub fn analyse_upper_in_order(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Result<Self> {
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        Self::analyse_upper_with(n, col_ptr, row_idx, SymmetricOrdering::Identity, params)
    }

    /// faer's symbolic analysis of the upper pattern with this ordering.
    fn analyse_upper_with(
        n: usize,
        col_ptr: &[usize],
        row_idx: &[usize],
        ordering: SymmetricOrdering<'_, usize>,
        params: CholeskySymbolicParams<'_>,
    ) -> Result<Self> {
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(sym, Side::Upper, ordering, params)
            .map_err(|e| Error::Numerical(format!("symbolic Cholesky failed: {e:?}")))?;
        Ok(Self::with_symbolic(symbolic))
    }

    /// The factor's supernodes, for an analysis in the given order
    /// ([`analyse_upper_in_order`](Self::analyse_upper_in_order)): for
    /// `fem::substructure`, which reads the factor by columns.
    pub(crate) fn supernodal(&self) -> SupernodalLltRef<'_, usize, f64> {
        assert!(self.factored, "read before factorize");
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) if self.symbolic.perm().is_none() => {
                SupernodalLltRef::new(s, &self.l_values)
            }
            _ => panic!("the factor is read by columns only when analysed in order"),
        }
    }

    /// Numeric factorisation of the matrix with upper-triangle `values`.
    pub fn factorize(&mut self, pattern: &DofPattern, values: &[f64]) -> Result<()> {
        self.factorize_upper(&pattern.col_ptr, &pattern.row_idx, values)
    }

    /// Numeric factorisation of the matrix whose upper triangle has this
    /// pattern (the one analysed) and `values`.
    pub fn factorize_upper(
        &mut self,
        col_ptr: &[usize],
        row_idx: &[usize],
        values: &[f64],
    ) -> Result<()> {
        let n = col_ptr.len() - 1;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let a = SparseColMatRef::new(sym, values);
        // Room for a one-column solve too, so that it allocates nothing.
        let req = self
            .symbolic
            .factorize_numeric_llt_scratch::<f64>(self.par, Default::default())
            .or(self.symbolic.solve_in_place_scratch::<f64>(1, self.par));
        let stack = self
            .scratch
            .stack(req)
            .ok_or_else(|| Error::Numerical("out of memory for the Cholesky factor".into()))?;
        self.factored = false;
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.l_values,
                a,
                Side::Upper,
                Default::default(),
                self.par,
                stack,
                Default::default(),
            )
            .map_err(|_| {
                Error::Numerical(
                    "the stiffness matrix is not positive definite: the problem is singular \
                     (add Dirichlet conditions that stop rigid motions, or an alpha term)"
                        .into(),
                )
            })?;
        self.factored = true;
        Ok(())
    }

    /// Solve A x = b in place for one or more right-hand sides (columns of length n).
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        assert!(self.factored, "solve before factorize");
        let n = self.symbolic.nrows();
        assert_eq!(rhs.len() % n, 0);
        let k = rhs.len() / n;
        let llt = LltRef::new(&self.symbolic, &self.l_values);
        let stack = self
            .scratch
            .stack(self.symbolic.solve_in_place_scratch::<f64>(k, self.par))
            .expect("out of memory for the Cholesky solve");
        let mat = MatMut::from_column_major_slice_mut(rhs, n, k);
        llt.solve_in_place_with_conj(Conj::No, mat, self.par, stack);
    }
}
