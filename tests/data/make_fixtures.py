#!/usr/bin/env python3
"""Regenerate the foreign-writer VTK fixtures.

For tests/vtk_foreign.rs: one small tet mesh (a 2x1x1 box of 12 tets with
point data `u` and cell data `region`) and its boundary, written by meshio and
by VTK (pyvista) in their different encodings. Needs masque built, pyvista and
meshio.

For tests/vtk_read.rs (`--large` writes only these, with VTK alone): Kuhn
boxes of n^3 cubes written by VTK's own writers with point data `u` =
(0.1x, -0.2y, 0.3z) and `id` = point index (Int32), cell data `region` =
t % 3 + 1: 2197 points (so that the zlib arrays span several 32 KiB blocks)
in both byte orders, UInt32 and UInt64 headers, inline and appended (raw and
base64) data; 64 points uncompressed big-endian; 343 points as legacy binary.
"""
import subprocess
import sys
from pathlib import Path
import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk

D = Path(__file__).resolve().parent


def kuhn_box(n, h):
    """n^3 cubes of edge h, 6 positively oriented tets each."""
    r = np.arange(n + 1)
    xs, ys, zs = np.meshgrid(r, r, r, indexing="ij")
    pts = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], 1) * h
    idx = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k
    kuhn = [(0, 1, 3, 7), (0, 1, 5, 7), (0, 2, 3, 7), (0, 2, 6, 7), (0, 4, 5, 7), (0, 4, 6, 7)]
    tets = []
    for i in range(n):
        for j in range(n):
            for k in range(n):
                c = [idx(i + (b >> 2 & 1), j + (b >> 1 & 1), k + (b & 1)) for b in range(8)]
                for t in kuhn:
                    v = [c[a] for a in t]
                    p = pts[v]
                    if np.linalg.det(np.stack([p[1] - p[0], p[2] - p[0], p[3] - p[0]])) < 0:
                        v[0], v[1] = v[1], v[0]
                    tets.append(v)
    return pts.astype(np.float64), np.array(tets, dtype=np.int64)

def vtk_box(n, h):
    pts, tets = kuhn_box(n, h)
    g = vtk.vtkUnstructuredGrid()
    p = vtk.vtkPoints(); p.SetData(numpy_to_vtk(pts, deep=True)); g.SetPoints(p)
    ca = vtk.vtkCellArray()
    ca.SetData(numpy_to_vtk(np.arange(0, 4 * len(tets) + 1, 4, dtype=np.int64), deep=True, array_type=vtk.VTK_ID_TYPE),
               numpy_to_vtk(tets.ravel(), deep=True, array_type=vtk.VTK_ID_TYPE))
    g.SetCells(vtk.VTK_TETRA, ca)
    u = numpy_to_vtk(np.stack([0.1 * pts[:, 0], -0.2 * pts[:, 1], 0.3 * pts[:, 2]], 1), deep=True); u.SetName("u")
    ids = numpy_to_vtk(np.arange(len(pts), dtype=np.int32), deep=True); ids.SetName("id")
    reg = numpy_to_vtk((np.arange(len(tets)) % 3 + 1).astype(np.int32), deep=True); reg.SetName("region")
    g.GetPointData().AddArray(u); g.GetPointData().AddArray(ids); g.GetCellData().AddArray(reg)
    return g

def xml(g, path, zlib, mode, big, u64):
    w = vtk.vtkXMLUnstructuredGridWriter()
    w.SetInputData(g); w.SetFileName(str(path))
    w.SetCompressorTypeToZLib() if zlib else w.SetCompressorTypeToNone()
    {"binary": w.SetDataModeToBinary, "raw": w.SetDataModeToAppended, "base64": w.SetDataModeToAppended}[mode]()
    w.SetEncodeAppendedData(mode == "base64")
    w.SetByteOrderToBigEndian() if big else w.SetByteOrderToLittleEndian()
    w.SetHeaderTypeToUInt64() if u64 else w.SetHeaderTypeToUInt32()
    assert w.Write() == 1


def large():
    big = vtk_box(12, 0.5)
    small = vtk_box(3, 1.0)
    xml(big, D / "vtk_blocks.vtu", True, "raw", False, False)
    xml(big, D / "vtk_blocks_be64.vtu", True, "binary", True, True)
    xml(big, D / "vtk_blocks_be_b64.vtu", True, "base64", True, False)
    xml(small, D / "vtk_be_binary.vtu", False, "binary", True, False)
    xml(small, D / "vtk_be_appended.vtu", False, "raw", True, True)
    w = vtk.vtkUnstructuredGridWriter()
    w.SetInputData(vtk_box(6, 1.0))
    w.SetFileName(str(D / "vtk_blocks_binary.vtk"))
    w.SetFileTypeToBinary()
    assert w.Write() == 1


large()
if "--large" in sys.argv:
    sys.exit(0)
import meshio  # noqa: E402
import pyvista as pv  # noqa: E402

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
