#!/usr/bin/env python3
"""The FEM core against analytic answers (the figures of `masque demo`'s fem
stage): patch test, manufactured-solution convergence rates on the unit cube
refined 4 times, Lamé thick-walled sphere under internal pressure.

Usage:  python3 validation/fem_analytic.py
"""
import sys
from common import outdir, run_masque, table


def main():
    rep = run_masque("demo", "--out", outdir("fem_analytic"), "--json", json_out=True)["fem"]
    ok = True
    print(f"patch test: max nodal error / max displacement = {rep['patch_test_max_rel_error']:.2e} (target 1e-10)")
    ok &= rep["patch_test_max_rel_error"] < 1e-10
    rows = []
    for r in rep["manufactured"]:
        f = lambda x: "-" if x is None else f"{x:.3f}"
        rows.append([f"{r['h']:.4f}", f"{r['l2_error']:.3e}", f(r["l2_rate"]), f"{r['h1_error']:.3e}", f(r["h1_rate"])])
    print("\nmanufactured solution u = sin(pi x) sin(pi y) sin(pi z) (1, -0.5, 0.25), lambda = mu = 1:")
    table(["h", "L2 error", "L2 rate", "H1 error", "H1 rate"], rows)
    last = rep["manufactured"][-1]
    ok &= last["l2_rate"] >= 1.9 and last["h1_rate"] >= 0.9
    print(f"finest rates: L2 {last['l2_rate']:.3f} (target >= 1.9), H1 {last['h1_rate']:.3f} (target >= 0.9)")
    print("\nLame sphere a = 1, b = 2, E = 1, nu = 0.3, P = 0.01 (error relative to u_r(a)):")
    table(["level", "layers", "nodes", "tets", "inner-surface radial error", "max nodal error"],
          [[r["level"], r["layers"], r["nodes"], r["tets"], f"{r['inner_rel_error']:.3e}", f"{r['max_rel_error']:.3e}"] for r in rep["lame"]])
    errs = [r["inner_rel_error"] for r in rep["lame"]]
    ok &= errs[-1] < 0.01 and all(a > b for a, b in zip(errs, errs[1:]))
    print(f"finest radial error {errs[-1]:.2%} (target < 1 %), decreasing under refinement: {all(a > b for a, b in zip(errs, errs[1:]))}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
