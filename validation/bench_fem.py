#!/usr/bin/env python3
"""FEM benchmark side by side: masque (cargo bench --bench fem) against
scikit-fem (assembly + solve of the same problem) and CHOLMOD (scikit-sparse:
symbolic analysis and numeric factorisation of the very same matrix), in one
run, on box meshes of about 10k, 100k and 500k tets. Prints times and ratios.

Usage:  python3 validation/bench_fem.py [--tets 10000,100000,500000] [--skfem-max 200000]
(needs: pip install scikit-fem meshio scikit-sparse==0.4.15, apt install libsuitesparse-dev libopenblas0-pthread)
"""
import argparse
import json
import os
import subprocess
import time

import numpy as np
import scipy
import scipy.sparse as sp

from common import ROOT, outdir, table

OUT = outdir("bench_fem")


def run_masque_bench(tets):
    r = subprocess.run(
        ["cargo", "bench", "--quiet", "--bench", "fem", "--", "--tets", tets, "--export", str(OUT), "--json"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )
    return json.loads(r.stdout)


def load_matrix(target):
    cp = np.fromfile(OUT / f"K_{target}.colptr", dtype=np.uint64).astype(np.int64)
    ri = np.fromfile(OUT / f"K_{target}.rowidx", dtype=np.uint64).astype(np.int64)
    v = np.fromfile(OUT / f"K_{target}.values", dtype=np.float64)
    b = np.fromfile(OUT / f"K_{target}.rhs", dtype=np.float64)
    n = len(cp) - 1
    # The full symmetric matrix with masque's pattern, explicit zeros kept:
    # scipy's sum U + triu(U, 1).T drops them, and on the box's structured
    # tets a fifth of the stiffness entries are exact zeros (axis-aligned
    # couplings), so CHOLMOD was handed a sparser matrix than faer factors
    # (at 265k dofs 2.25M of 11.5M entries). COO -> CSC sums duplicates and
    # keeps zeros; CHOLMOD's analysis reads the pattern.
    col = np.repeat(np.arange(n), np.diff(cp))
    off = ri < col
    rows = np.concatenate([ri, col[off]])
    cols = np.concatenate([col, ri[off]])
    vals = np.concatenate([v, v[off]])
    A = sp.csc_matrix((vals, (rows, cols)), shape=(n, n))
    assert A.nnz == len(ri) + off.sum(), "explicit zeros were dropped"
    return A, b


def cholmod_times(A, b):
    from sksparse.cholmod import analyze
    t = time.perf_counter()
    f = analyze(A)
    t_sym = time.perf_counter() - t
    t = time.perf_counter()
    f.cholesky_inplace(A)
    t_num = time.perf_counter() - t
    t = time.perf_counter()
    x = f(b)
    t_solve = time.perf_counter() - t
    counts = np.diff(f.L().indptr).astype(np.float64)
    return t_sym, t_num, t_solve, x, (int(counts.sum()), float((counts ** 2).sum()))


def skfem_end_to_end(target):
    import meshio
    from skfem import Basis, ElementTetP1, ElementVector, FacetBasis, LinearForm, MeshTet, asm, condense, solve
    from skfem.models.elasticity import lame_parameters, linear_elasticity
    m = meshio.read(OUT / f"box_{target}.vtu")
    pts, tets = m.points, m.cells_dict["tetra"].astype(np.int64)
    t0 = time.perf_counter()
    mesh = MeshTet(pts.T.copy(), tets.T.copy())
    basis = Basis(mesh, ElementVector(ElementTetP1()))
    lam, mu = lame_parameters(0.003, 0.45)
    K = asm(linear_elasticity(lam, mu), basis)
    top = mesh.facets_satisfying(lambda x: x[2] > 40 - 1e-9, boundaries_only=True)
    fb = FacetBasis(mesh, basis.elem, facets=top)
    f = asm(LinearForm(lambda v, w: 1e-4 * v[0] + 2e-4 * v[2]), fb)
    D = basis.get_dofs(lambda x: x[2] < 1e-9).all()
    t_asm = time.perf_counter() - t0
    t1 = time.perf_counter()
    u = solve(*condense(K, f, D=D))
    t_solve = time.perf_counter() - t1
    return t_asm, t_solve, np.abs(u).max()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tets", default="10000,100000,500000")
    ap.add_argument("--skfem-max", type=int, default=200000, help="largest size solved with scikit-fem (its SuperLU solve is slow)")
    a = ap.parse_args()
    rows_m = run_masque_bench(a.tets)
    rows, ratios = [], []
    for r in rows_m:
        A, b = load_matrix(r["target_tets"])
        c_sym, c_num, c_solve, x, (c_entries, c_flops) = cholmod_times(A, b)
        if r["target_tets"] <= a.skfem_max:
            s_asm, s_solve, s_umax = skfem_end_to_end(r["target_tets"])
            s_total = s_asm + s_solve
            e2e = s_total / r["first_total_s"]
            s_cols = [f"{s_asm:.3f}", f"{s_solve:.3f}", f"{e2e:.1f}x"]
        else:
            e2e = None
            s_cols = ["-", "-", "(skipped)"]
        fac_ratio = r["factor_s"] / c_num
        rows.append([
            r["tets"], r["dofs"], f"{r['assembly_s']:.3f}", f"{r['fenris_assembly_s']:.3f}" if r["fenris_assembly_s"] else "-",
            f"{r['symbolic_s']:.3f}", f"{r['factor_s']:.3f}", f"{r['solve_s']:.3f}", f"{r['first_total_s']:.3f}",
            f"{r['resolve_total_s']:.3f} ({r['resolve_speedup']:.2f}x)", f"{r['resolve_fixed_s']:.4f} ({r['first_total_s'] / r['resolve_fixed_s']:.0f}x)",
            f"{c_sym:.3f}", f"{c_num:.3f}", f"{fac_ratio:.2f}", f"{r['factor_entries'] / c_entries:.3f}", f"{r['factor_flops'] / c_flops:.3f}", *s_cols,
        ])
        ratios.append((r["tets"], e2e, fac_ratio, r["resolve_speedup"]))
    print(f"2 cores; numpy {np.__version__}, scipy {scipy.__version__}; OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '-')}")
    table(
        ["tets", "dofs", "asm s", "fenris asm s", "symbolic s", "factor s", "solve s", "first solve s", "re-solve s (speedup)", "same-factor solve s (speedup)",
         "CHOLMOD sym s", "CHOLMOD factor s", "factor / CHOLMOD", "fill / CHOLMOD", "flops / CHOLMOD", "skfem asm s", "skfem solve s", "end-to-end vs skfem"],
        rows,
    )
    print("\nre-solve: new coordinates, pattern and symbolic analysis reused (assembly + numeric factorisation + solve);"
          " same-factor: a new right-hand side with the factor kept (the fixed-metric step of shape matching)")
    print("fill: entries of L on and below the diagonal; flops: sum of squared column counts (both from the symbolic factor)")
    print("targets: end-to-end >= 5x scikit-fem; numeric factorisation <= 1.15x CHOLMOD (issue 17); re-solve >= 2x faster than first solve")
    for t, e2e, fr, rs in ratios:
        print(f"  {t:>7} tets: end-to-end {'-' if e2e is None else f'{e2e:.1f}x'} ({'-' if e2e is None else ('met' if e2e >= 5 else 'missed')}), "
              f"factor {fr:.2f}x CHOLMOD ({'met' if fr <= 1.15 else 'missed'}), re-solve {rs:.2f}x ({'met' if rs >= 2 else 'missed'})")


if __name__ == "__main__":
    main()
