#!/usr/bin/env python3
"""Thin-plate spline fit and evaluation: masque against scipy's
RBFInterpolator(kernel='thin_plate_spline', degree=1, smoothing=γ), which
solves the same system (seed 000 eqs. 1-3), on the same points in one run:
centres on an ellipsoidal shell (a head's surfaces), nodes inside it, as in
a volume spline (issue 18: ~7,000 centres, 600,000 nodes). Prints seconds,
the ratio and the largest difference of the warped points.

Usage:  python3 validation/bench_tps.py [CENTRES NODES]   (needs numpy, scipy, meshio)
"""
import sys
import time
import numpy as np
import meshio
from scipy.interpolate import RBFInterpolator

from common import outdir, run_masque, table

OUT = outdir("bench_tps")
GAMMA = 0.1


def shell(rng, n, scale):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u * np.array([80.0, 100.0, 110.0]) * scale


def main():
    centres = int(sys.argv[1]) if len(sys.argv) > 1 else 7000
    nodes = int(sys.argv[2]) if len(sys.argv) > 2 else 600_000
    rng = np.random.default_rng(5)
    x = shell(rng, centres, 1.0)
    y = x + np.stack([np.sin(x[:, 1] / 30), np.cos(x[:, 2] / 25), 0.5 * np.sin(x[:, 0] / 20)], 1)
    q = shell(rng, nodes, 1.0) * rng.uniform(0.6, 1.0, size=(nodes, 1))
    for name, pts in (("from", x), ("to", y)):
        with open(OUT / f"{name}.csv", "w") as f:
            f.write("name,x,y,z\n")
            for i, p in enumerate(pts):
                f.write(f"c{i},{float(p[0])!r},{float(p[1])!r},{float(p[2])!r}\n")
    # The nodes as the vertices of a surface (triangles over consecutive
    # triples: masque tps warps every vertex of its --mesh).
    tri = np.arange(nodes - nodes % 3).reshape(-1, 3)
    meshio.write(OUT / "nodes.ply", meshio.Mesh(q, [("triangle", tri)]), binary=True)
    t = time.perf_counter()
    run_masque("tps", "--mesh", OUT / "nodes.ply", "--from", OUT / "from.csv", "--to", OUT / "to.csv",
               "--gamma", str(GAMMA), "--out", OUT / "warped.ply")
    t_masque = time.perf_counter() - t
    warped = meshio.read(OUT / "warped.ply").points
    t = time.perf_counter()
    f = RBFInterpolator(x, y, kernel="thin_plate_spline", degree=1, smoothing=GAMMA)
    t_fit = time.perf_counter() - t
    t = time.perf_counter()
    ref = np.concatenate([f(q[i:i + 20000]) for i in range(0, nodes, 20000)])
    t_eval = time.perf_counter() - t
    diff = np.abs(warped - ref).max()
    table(["", "centres", "nodes", "seconds", "ratio to masque"], [
        ["masque tps (fit, evaluate, files)", centres, nodes, f"{t_masque:.1f}", "1.00"],
        ["scipy RBFInterpolator (fit + evaluate)", centres, nodes, f"{t_fit + t_eval:.1f}",
         f"{(t_fit + t_eval) / t_masque:.2f}"],
    ])
    print(f"scipy fit {t_fit:.1f} s, evaluate {t_eval:.1f} s; largest difference {diff:.2e} mm")
    return 0 if diff < 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
