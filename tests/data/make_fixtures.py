#!/usr/bin/env python3
"""Regenerate the foreign-writer VTK fixtures read by tests/vtk_foreign.rs:
one small tet mesh (a 2x1x1 box of 12 tets with point data `u` and cell data
`region`) and its boundary, written by meshio and by VTK (pyvista) in their
different encodings. Needs masque built, pyvista and meshio."""
import subprocess
from pathlib import Path
import numpy as np
import meshio
import pyvista as pv

D = Path(__file__).resolve().parent
ROOT = D.parent.parent
base = D / "_base.vtu"
subprocess.run([str(ROOT / "target/release/masque"), "generate", "box", "--max", "2", "1", "1", "--cells", "2", "1", "1", "--out", str(base)], check=True)
g = pv.read(base)
pts = np.asarray(g.points)
tets = np.asarray(g.cells_dict[10] if hasattr(g, "cells_dict") else g.cells.reshape(-1, 5)[:, 1:])
u = np.stack([pts[:, 0] * 0.1, -pts[:, 1] * 0.2, pts[:, 2] * 0.3], axis=1)
region = (np.arange(len(tets)) % 2 + 1).astype(np.int32)
m = meshio.Mesh(pts, [("tetra", tets.astype(np.int64))], point_data={"u": u}, cell_data={"region": [region]})
meshio.write(D / "meshio_ascii.vtu", m, binary=False)
meshio.write(D / "meshio_zlib.vtu", m)  # inline base64, zlib
meshio.write(D / "meshio_raw.vtu", m, compression=None)  # inline base64, no compression
meshio.write(D / "meshio_legacy.vtk", m, binary=True)  # legacy 5.1 binary
grid = pv.UnstructuredGrid({10: tets}, pts)
grid.point_data["u"] = u
grid.cell_data["region"] = region
grid.save(D / "vtk_zlib.vtu")  # VTK default: appended raw, zlib
grid.save(D / "vtk_ascii.vtk", binary=False)  # legacy 5.1 ascii with METADATA
grid.save(D / "vtk_binary.vtk")
surf = grid.extract_surface()
surf.save(D / "vtk_surface.vtp")
surf.save(D / "vtk_surface.vtk")
base.unlink()
print("fixtures written:", sorted(p.name for p in D.glob("*.vt*")))
