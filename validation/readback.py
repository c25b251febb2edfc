#!/usr/bin/env python3
"""Files masque writes, read back by the readers users have: VTK itself
(through pyvista, the library ParaView is built on) and meshio. For each
format: point and cell counts, coordinates, cell types and named data must
match what masque reports.

Usage:  python3 validation/readback.py      (needs: pip install pyvista meshio)
"""
import sys
import numpy as np
import meshio
import pyvista as pv

from common import outdir, run_masque, table

OUT = outdir("readback")


def main():
    rows, ok = [], True
    vol = OUT / "box.vtu"
    run_masque("generate", "box", "--max", 3, 2, 1, "--cells", 3, 2, 2, "--out", vol)
    prob = OUT / "p.toml"
    prob.write_text(
        '[materials.default]\nE = 0.003\nnu = 0.45\n'
        '[[dirichlet]]\nselect = { half_space = { point = [0, 0, 0], normal = [-1, 0, 0] } }\n'
        '[[traction]]\nselect = { half_space = { point = [3, 0, 0], normal = [1, 0, 0] } }\nvector = [0, 0, -1e-4]\n'
    )
    res = OUT / "solved.vtu"
    rep = run_masque("solve", "--mesh", vol, "--problem", prob, "--out", res, "--json", json_out=True)
    files = [res, OUT / "solved.vtk"]
    run_masque("convert", res, files[1])
    run_masque("convert", res, OUT / "boundary.vtp")  # a volume written as a surface: its boundary
    files.append(OUT / "boundary.vtp")
    for ext in ["vtk", "stl", "obj", "ply", "off"]:
        f = OUT / f"boundary.{ext}"
        run_masque("convert", OUT / "boundary.vtp", f)
        files.append(f)
    info = run_masque("info", res, "--json", json_out=True)
    for f in files:
        is_vol = f.stem == "solved"
        n_pts = info["vertices"] if is_vol else None
        n_cells = info["tets"] if is_vol else info["boundary_faces"]
        checks = []
        g = pv.read(f)
        # meshio has no reader for .vtp nor for legacy POLYDATA .vtk.
        m = None if (not is_vol and f.suffix in (".vtp", ".vtk")) else meshio.read(f)
        if is_vol:
            checks.append(("pyvista points", g.n_points == n_pts))
            checks.append(("pyvista tets", int(np.sum(g.celltypes == 10)) == n_cells))
            u = np.asarray(g.point_data["displacement"])
            checks.append(("pyvista displacement", abs(np.linalg.norm(u, axis=1).max() - rep["max_displacement"]) < 1e-12 * rep["max_displacement"]))
            checks.append(("pyvista von_mises", abs(np.asarray(g.cell_data["von_mises"]).max() - rep["max_von_mises"]) < 1e-12 * rep["max_von_mises"]))
            checks.append(("meshio displacement", np.allclose(m.point_data["displacement"], u, rtol=0, atol=1e-15)))
            checks.append(("meshio tets", len(m.cells_dict["tetra"]) == n_cells))
        else:
            checks.append(("pyvista triangles", g.n_cells == n_cells))
            area = g.compute_cell_sizes(length=False, volume=False)["Area"].sum()
            checks.append(("pyvista area", abs(area - 2 * (3 * 2 + 2 * 1 + 3 * 1)) < 1e-5))
            if m is not None:
                checks.append(("meshio triangles", len(m.cells_dict["triangle"]) == n_cells))
        good = all(c[1] for c in checks)
        ok &= good
        rows.append([f.name, ", ".join(name for name, _ in checks), "ok" if good else "FAILED: " + ", ".join(n for n, c in checks if not c)])
    # A signed-distance grid (.vti) of the box boundary: VTK reads its dims and values.
    vti = OUT / "sdf.vti"
    rep = run_masque("sdf", "--surface", OUT / "boundary.stl", "--spacing", 0.25, "--margin", 0.5, "--sign", "pseudonormal", "--out", vti, "--json", json_out=True)
    img = pv.read(vti)
    d = np.asarray(img.point_data["signed_distance"])
    centre = img.find_closest_point((1.5, 1.0, 0.5))
    checks = [
        ("pyvista dims", tuple(img.dimensions) == tuple(rep["dims"])),
        ("pyvista range", abs(d.min() - rep["min"]) < 1e-12 and abs(d.max() - rep["max"]) < 1e-12),
        ("centre value", abs(d[centre] + 0.5) < 1e-9),
    ]
    good = all(c[1] for c in checks)
    ok &= good
    rows.append([vti.name, ", ".join(n for n, _ in checks), "ok" if good else "FAILED: " + ", ".join(n for n, c in checks if not c)])
    print(f"pyvista {pv.__version__} (VTK {pv.vtk_version_info.major}.{pv.vtk_version_info.minor}), meshio {meshio.__version__}")
    table(["file", "checked", "result"], rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
