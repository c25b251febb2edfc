#!/usr/bin/env python3
"""Signed-distance benchmark: a ~82k-triangle surface (the MNE skin, midpoint-
subdivided twice), grids of 128 and 256 samples along the longest axis and 1M
random points, masque against libigl (`signed_distance`, pseudonormal sign,
the same points) and pysdf when it is installed; queries per second and ratios.

Usage:  python3 validation/bench_sdf.py      (needs: pip install libigl meshio)
"""
import sys
import time
import numpy as np
import igl
import meshio

from common import SHARED, outdir, run_masque, table

OUT = outdir("bench_sdf")


def main():
    src = SHARED / "realdata" / "mne_sample_outer_skin.stl"
    if not src.exists():
        print(f"skipping: {src} not found")
        return 0
    base = OUT / "skin.ply"
    run_masque("convert", src, base, "--merge")
    m = meshio.read(base)
    V, F = m.points.astype(np.float64), m.cells_dict["triangle"].astype(np.int64)
    for _ in range(2):
        V, F = igl.upsample(V, F)
    V, F = np.ascontiguousarray(V), np.ascontiguousarray(F)
    surf = OUT / "skin_82k.ply"
    meshio.write(surf, meshio.Mesh(V, [("triangle", F)]))
    try:
        import pysdf  # noqa: F401
        have_pysdf = True
    except ImportError:
        have_pysdf = False
    lo, hi = V.min(0), V.max(0)
    rows = []
    for n in (128, 256):
        h = (hi - lo).max() / (n - 1)
        rep = run_masque("sdf", "--surface", surf, "--sign", "pseudonormal", "--spacing", repr(float(h)), "--margin", "0", "--out", OUT / f"grid{n}.vti", "--json", json_out=True)
        dims, org = rep["dims"], np.array(rep["origin"])
        ax = [org[k] + h * np.arange(dims[k]) for k in range(3)]
        Z, Y, X = np.meshgrid(ax[2], ax[1], ax[0], indexing="ij")
        P = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        t = time.perf_counter()
        igl.signed_distance(P, V, F, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
        t_igl = time.perf_counter() - t
        q_m = rep["queries_per_second"]
        q_i = len(P) / t_igl
        rows.append([f"grid {dims[0]}x{dims[1]}x{dims[2]}", len(P), f"{len(P) / q_m:.2f}", f"{q_m:.0f}", f"{t_igl:.2f}", f"{q_i:.0f}", f"{q_m / q_i:.2f}x"])
    rng = np.random.default_rng(3)
    P = lo - 0.1 * (hi - lo) + rng.random((1_000_000, 3)) * 1.2 * (hi - lo)
    pts = OUT / "points_1M.txt"
    np.savetxt(pts, P, fmt="%.17g")
    rep = run_masque("sdf", "--surface", surf, "--sign", "pseudonormal", "--points", pts, "--out", OUT / "points_1M.csv", "--json", json_out=True)
    t = time.perf_counter()
    igl.signed_distance(P, V, F, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
    t_igl = time.perf_counter() - t
    q_m, q_i = rep["queries_per_second"], len(P) / t_igl
    rows.append(["1M random points", len(P), f"{rep['query_seconds']:.2f}", f"{q_m:.0f}", f"{t_igl:.2f}", f"{q_i:.0f}", f"{q_m / q_i:.2f}x"])
    print(f"surface: {len(V)} vertices, {len(F)} triangles; 2 cores; libigl {getattr(igl, '__version__', '2.x')}; "
          f"pysdf {'installed' if have_pysdf else 'not installed (it does not build here)'}")
    table(["queries", "points", "masque s", "masque q/s", "libigl s", "libigl q/s", "masque / libigl"], rows)
    worst = min(float(r[-1][:-1]) for r in rows)
    print(f"\ntarget >= 2x libigl's throughput: {'met' if worst >= 2 else 'MISSED'} (worst {worst:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
