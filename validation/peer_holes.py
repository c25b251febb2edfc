#!/usr/bin/env python3
"""Hole repair (seed 002 §3.2.1) against MeshLab's "Close Holes" (pymeshlab
`meshing_close_holes`, ear clipping by least dihedral weight, with its
refinement at the same edge length), on the same holes: punched at seven
sites of a level-5 phantom skull with radii 5–30 mm, the truth the skull
they were cut from. Each method's new triangles (those not in the holed
input) are measured by the same function (`masque distance`, area-weighted
mean and max to the truth, resolution 0.5 mm). Prints one table and the
time of each.

Usage:  python3 validation/peer_holes.py   (needs: pip install pymeshlab numpy pyvista)
"""
import json
import time

import numpy as np
import pymeshlab
import pyvista as pv

from common import outdir, run_masque, table

OUT = outdir("peer_holes")
SITES = ["vertex", "glabella", "zygion_l", "frontotemporale_l", "euryon_l", "opisthocranion", "pogonion"]
RADII = [5.0, 10.0, 20.0, 30.0]


def read(path):
    m = pv.read(str(path)).triangulate().clean(tolerance=0.0)
    return np.asarray(m.points, dtype=float), np.asarray(m.faces.reshape(-1, 4)[:, 1:], dtype=np.int64)


def write_stl(path, v, f):
    faces = np.hstack([np.full((len(f), 1), 3), f]).astype(np.int64).ravel()
    pv.PolyData(v, faces).save(str(path))


def keys(v, f):
    """Each triangle as the sorted tuple of its corners' coordinates."""
    return [tuple(sorted(map(tuple, np.round(v[t], 6)))) for t in f]


def new_triangles(v_in, f_in, v_out, f_out):
    old = set(keys(v_in, f_in))
    return np.array([t for t, k in zip(f_out, keys(v_out, f_out)) if k not in old], dtype=np.int64)


def patch_error(v, f, truth, name):
    path = OUT / f"{name}_patch.stl"
    write_stl(path, v, f)
    d = run_masque("distance", path, truth, "--resolution", "0.5", "--json", json_out=True)
    return d["a_to_b"]["mean"], d["a_to_b"]["hausdorff"]


def meshlab(holed, h, out):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(holed))
    t = time.perf_counter()
    ms.meshing_close_holes(maxholesize=10000, refinehole=True, refineholeedgelen=pymeshlab.PureValue(h))
    seconds = time.perf_counter() - t
    ms.save_current_mesh(str(out))
    return seconds


def main():
    db = OUT / "db"
    if not (db / "S01" / "skull.stl").exists():
        run_masque("phantom", "--subjects", 2, "--level", 5, "--out", db, "--force")
    truth = db / "S01" / "skull.stl"
    v, f = read(truth)
    marks = {}
    for line in (db / "S01" / "landmarks.csv").read_text().splitlines()[1:]:
        name, surface, x, y, z = line.split(",")
        if surface == "skull":
            marks[name] = np.array([float(x), float(y), float(z)])
    rows, sums = [], {"meshlab": [], "masque": []}
    for site in SITES:
        for r in RADII:
            name = f"{site}_r{r:g}"
            keep = np.all(np.linalg.norm(v[f] - marks[site], axis=2) >= r, axis=1)
            holed = OUT / f"{name}.stl"
            write_stl(holed, v, f[keep])
            hv, hf = read(holed)
            # masque's implicit repair.
            t = time.perf_counter()
            rep = run_masque("holes", "--input", holed, "--out", OUT / f"{name}_masque.stl", "--method", "implicit", "--json", json_out=True)
            masque_s = time.perf_counter() - t
            mv, mf = read(OUT / f"{name}_masque.stl")
            m_err = patch_error(mv, new_triangles(hv, hf, mv, mf), truth, f"{name}_masque")
            h = rep["holes"][0]["perimeter"] / rep["holes"][0]["rim_edges"]
            lab_s = meshlab(holed, h, OUT / f"{name}_meshlab.stl")
            lv, lf = read(OUT / f"{name}_meshlab.stl")
            new = new_triangles(hv, hf, lv, lf)
            l_err = patch_error(lv, new, truth, f"{name}_meshlab") if len(new) else (float("nan"), float("nan"))
            sums["masque"].append(m_err)
            sums["meshlab"].append(l_err)
            rows.append([site, r, rep["holes"][0]["rim_edges"], f"{l_err[0]:.3f} / {l_err[1]:.3f}",
                         f"{m_err[0]:.3f} / {m_err[1]:.3f}", f"{l_err[0] / max(m_err[0], 1e-12):.1f}",
                         f"{lab_s:.3f}", f"{masque_s:.3f} (CLI, reading included)"])
    table(["site", "radius mm", "rim edges", "MeshLab mean / max", "masque implicit mean / max",
           "MeshLab / masque mean", "MeshLab s", "masque s"], rows)
    for k, e in sums.items():
        e = np.array(e)
        print(f"{k}: mean of means {np.nanmean(e[:, 0]):.3f} mm, largest max {np.nanmax(e[:, 1]):.3f} mm over {len(e)} holes")
    (OUT / "results.json").write_text(json.dumps({"rows": rows}, indent=1))


if __name__ == "__main__":
    main()
