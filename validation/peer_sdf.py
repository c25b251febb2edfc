#!/usr/bin/env python3
"""Signed distance against libigl on the real surfaces of ../shared/realdata:
the same merged meshes (written by masque as double-precision PLY), the same
10k random query points in the bounding box grown by 10 %.

- closed surfaces (MNE skin, outer skull): masque pseudonormal sign vs
  libigl pseudonormal; |difference| relative to the bounding-box diagonal
  (target 1e-9) and sign agreement;
- the defective skull scan (open, 33 components): masque winding-number sign
  vs libigl's winding number, agreement for points farther than 1 % of the
  diagonal from the surface (target: all); magnitudes against libigl's
  unsigned distance (its winding-number mode returns (1 − 2w)·d).

Usage:  python3 validation/peer_sdf.py     (needs: pip install libigl)
"""
import sys
import numpy as np
import igl
import meshio

from common import SHARED, outdir, run_masque, table

OUT = outdir("peer_sdf")


def main():
    real = SHARED / "realdata"
    if not real.exists():
        print(f"skipping: {real} not found")
        return 0
    cases = [
        ("mne_sample_outer_skin.stl", "pseudonormal", igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL),
        ("mne_sample_outer_skull.stl", "pseudonormal", igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL),
        ("skull_scan_defective.stl", "winding", igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER),
    ]
    rows, ok = [], True
    rng = np.random.default_rng(7)
    for name, sign, igl_sign in cases:
        ply = OUT / (name.rsplit(".", 1)[0] + ".ply")
        run_masque("convert", real / name, ply, "--merge")
        m = meshio.read(ply)
        V = np.ascontiguousarray(m.points, dtype=np.float64)
        F = np.ascontiguousarray(m.cells_dict["triangle"], dtype=np.int64)
        lo, hi = V.min(0), V.max(0)
        diag = np.linalg.norm(hi - lo)
        P = lo - 0.1 * (hi - lo) + rng.random((10000, 3)) * 1.2 * (hi - lo)
        pts = OUT / (name + ".points.txt")
        np.savetxt(pts, P, fmt="%.17g")
        res = OUT / (name + ".sdf.csv")
        rep = run_masque("sdf", "--surface", ply, "--sign", sign, "--points", pts, "--out", res, "--json", json_out=True)
        d_m = np.loadtxt(res, delimiter=",", skiprows=1)[:, 3]
        s_i, _, _, _ = igl.signed_distance(P, V, F, sign_type=igl_sign)
        # libigl's winding-number mode returns (1 − 2w)·d, not a distance, where w ∉ {0, 1}
        # (open or overlapping components): compare magnitudes with its unsigned distance.
        u_i, _, _, _ = igl.signed_distance(P, V, F, sign_type=igl.SIGNED_DISTANCE_TYPE_UNSIGNED)
        d_i = np.sign(s_i) * u_i
        abs_diff = np.abs(np.abs(d_m) - u_i).max() / diag
        far = np.abs(d_i) > 0.01 * diag
        sign_agree = np.mean(np.sign(d_m[far]) == np.sign(d_i[far]))
        all_agree = np.mean(np.sign(d_m) == np.sign(d_i))
        good = abs_diff <= 1e-9 and sign_agree == 1.0
        ok &= good
        rows.append([name, len(V), len(F), sign, f"{abs_diff:.2e}", f"{100 * sign_agree:.3f} %", f"{100 * all_agree:.3f} %", f"{rep['queries_per_second']:.0f}", "ok" if good else "MISSED"])
    table(["surface", "vertices", "triangles", "masque sign", "max ||d|-|d_igl|| / diag", "sign agrees (>1% diag)", "sign agrees (all)", "masque queries/s", "target"], rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
