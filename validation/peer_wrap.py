#!/usr/bin/env python3
"""Sphere wrapping against the peers named in DESIGN.md: CGAL 3D Alpha
Wrapping (PyPI `cgal`, CGAL_Alpha_wrap_3) and MeshFix (PyPI `pymeshfix`), on
the same defective scans, in one run. Prints one table: watertight/manifold,
vertices, seconds (and the ratio to masque), distances both ways to the scan,
and, for the phantom, the distance to its clean skull (which none of the
methods sees).

Usage:  python3 validation/peer_wrap.py [--resolution 5] [--alpha-frac 0.02]
(needs: pip install cgal pymeshfix numpy pyvista)

Inputs: the phantom S00 (seed 1, level 5: the demo's) scan and clean skull,
written by `masque phantom`; `../shared/realdata/skull_scan_defective.stl`
when it is there.
"""
import argparse
import json
import time

import numpy as np
import pyvista as pv

from common import SHARED, outdir, run_masque, table

OUT = outdir("peer_wrap")


def read_soup(path):
    m = pv.read(str(path)).triangulate().clean(tolerance=0.0)
    faces = m.faces.reshape(-1, 4)[:, 1:]
    return np.asarray(m.points, dtype=float), np.asarray(faces, dtype=np.int64)


def write_stl(path, v, f):
    faces = np.hstack([np.full((len(f), 1), 3), f]).astype(np.int64).ravel()
    pv.PolyData(v, faces).save(str(path))


def cgal_wrap(v, f, alpha, offset):
    from CGAL.CGAL_Alpha_wrap_3 import alpha_wrap_3, Point_3_Vector, Polygon_Vector, Int_Vector
    from CGAL.CGAL_Kernel import Point_3
    from CGAL.CGAL_Polyhedron_3 import Polyhedron_3

    pts = Point_3_Vector()
    for p in v:
        pts.append(Point_3(float(p[0]), float(p[1]), float(p[2])))
    polys = Polygon_Vector()
    for t in f:
        iv = Int_Vector()
        for i in t:
            iv.append(int(i))
        polys.append(iv)
    out = Polyhedron_3()
    t0 = time.perf_counter()
    alpha_wrap_3(pts, polys, alpha, offset, out)
    secs = time.perf_counter() - t0
    index, verts, tris = {}, [], []
    for facet in out.facets():
        he = facet.halfedge()
        tri = []
        for _ in range(3):
            vert = he.vertex()
            p = vert.point()
            key = (p.x(), p.y(), p.z())
            if key not in index:
                index[key] = len(verts)
                verts.append(key)
            tri.append(index[key])
            he = he.next()
        tris.append(tri)
    return np.array(verts), np.array(tris), secs


def meshfix(v, f):
    import pymeshfix

    t0 = time.perf_counter()
    mf = pymeshfix.MeshFix(v, f)
    mf.repair()
    secs = time.perf_counter() - t0
    return np.asarray(mf.points), np.asarray(mf.faces), secs


def figures(path, scan, clean):
    info = run_masque("info", "--json", path, json_out=True)
    row = {
        "watertight": info["topology"]["watertight"],
        "manifold": info["topology"]["manifold"],
        "components": info["components"],
        "vertices": info["vertices_after_merging_duplicates"],
    }
    d = run_masque("distance", "--json", path, scan, json_out=True)
    row["dH_out_to_scan"] = d["a_to_b"]["hausdorff"]
    row["dH_scan_to_out"] = d["b_to_a"]["hausdorff"]
    row["mean_out_to_scan"] = d["a_to_b"]["mean"]
    if clean is not None:
        c = run_masque("distance", "--json", path, clean, json_out=True)
        row["dH_to_clean"] = c["hausdorff"]
        row["mean_to_clean"] = 0.5 * (c["a_to_b"]["mean"] + c["b_to_a"]["mean"])
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=5)
    ap.add_argument("--alpha-frac", type=float, default=0.02,
                    help="CGAL alpha as a fraction of the bounding-box diagonal (offset: alpha/30)")
    a = ap.parse_args()
    db = OUT / "phantom"
    run_masque("phantom", "--subjects", 1, "--seed", 1, "--level", 5, "--out", db)
    cases = [("phantom S00 scan", db / "S00" / "skull_scan.stl", db / "S00" / "skull.stl")]
    real = SHARED / "realdata" / "skull_scan_defective.stl"
    if real.exists():
        cases.append(("realdata scan", real, None))
    rows, report = [], []
    for name, scan, clean in cases:
        v, f = read_soup(scan)
        diag = float(np.linalg.norm(v.max(0) - v.min(0)))
        results = {}
        out = OUT / f"{name.split()[0]}_masque.stl"
        rep = run_masque("wrap", "--input", scan, "--out", out, "--resolution", a.resolution, "--json", json_out=True)
        results["masque wrap"] = (out, rep["seconds"], f"level {a.resolution}, {100 * rep['clamped_fraction']:.1f} % clamped")
        alpha = a.alpha_frac * diag
        cv, cf, cs = cgal_wrap(v, f, alpha, alpha / 30.0)
        out = OUT / f"{name.split()[0]}_cgal.stl"
        write_stl(out, cv, cf)
        results["CGAL alpha wrap"] = (out, cs, f"alpha {alpha:.3g}, offset {alpha / 30:.3g}")
        mv, mfaces, ms = meshfix(v, f)
        out = OUT / f"{name.split()[0]}_meshfix.stl"
        write_stl(out, mv, mfaces)
        results["MeshFix"] = (out, ms, "repair()")
        t_masque = results["masque wrap"][1]
        for method, (path, secs, note) in results.items():
            fig = figures(path, scan, clean)
            fig.update(input=name, method=method, seconds=secs, note=note)
            report.append(fig)
            rows.append([
                name, method, note,
                "yes" if fig["watertight"] and fig["manifold"] else "no",
                fig["components"], fig["vertices"], f"{secs:.1f}", f"{t_masque / secs:.2f}",
                f"{fig['dH_out_to_scan']:.3g}", f"{fig['dH_scan_to_out']:.3g}", f"{fig['mean_out_to_scan']:.3g}",
                f"{fig['dH_to_clean']:.3g}" if clean else "-",
                f"{fig['mean_to_clean']:.3g}" if clean else "-",
            ])
    table(["input", "method", "settings", "closed", "comp.", "vertices", "s", "masque/peer time",
           "dH out→scan", "dH scan→out", "mean out→scan", "dH to clean", "mean to clean"], rows)
    (OUT / "peer_wrap.json").write_text(json.dumps(report, indent=2))
    print(f"\nwrote {OUT / 'peer_wrap.json'} and the surfaces in {OUT}")
    print("Distances in input units (phantom: mm). The scans hold internal fragments, so dH scan→out is")
    print("large for any single closed surface around the skull; 'to clean' compares with the phantom's")
    print("clean skull, which no method sees.")


if __name__ == "__main__":
    main()
