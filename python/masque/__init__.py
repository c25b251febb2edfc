"""masque: linear-elastic tetrahedral FEM for craniofacial soft tissue.

The functions of the ``masque`` command line, from Python, on numpy arrays:

- ``wrap``: sphere wrapping of a skull scan into a closed surface;
- ``match``: elastic shape matching of a template tet mesh onto a target;
- ``signed_distance``, ``distance``: distances to and between surfaces;
- ``osteotomy``: the skin after moving bone segments by a surgical plan;
- ``reconstruct``: a face predicted for an unknown skull from a database;
- ``phantom``: a database of synthetic subjects;
- ``read_landmarks``, ``write_landmarks``: CSV, 3D Slicer ``.mrk.json`` and
  ``.fcsv``, MeshLab ``.pp``;
- ``read_surface``, ``write_surface``, ``read_tet_mesh``, ``write_tet_mesh``.

A *surface* argument is a ``(points, triangles)`` pair (points ``(n, 3)``
float, triangles ``(m, 3)`` integer), a ``meshio.Mesh``, a ``pyvista``
``PolyData``, or a path to a file masque reads. A *tet mesh* argument is a
``(points, tets)`` pair, a ``meshio.Mesh`` or ``pyvista.UnstructuredGrid``
with tetrahedra, or a path (a path keeps the file's labels and fields).

Reports are the dictionaries ``--json`` prints. Bad input raises
``ValueError`` with the command line's message; a file the system refuses,
``OSError``. Long work releases the GIL; ``progress=True`` shows a ``tqdm``
bar (when tqdm is installed), a callable is called with
``(iteration, max_iterations, value)``.

Coordinates are millimetres in the files' frame, LPS where a file names one
(3D Slicer's convention; a RAS file is converted on reading).
"""

from __future__ import annotations

import json as _json
import math as _math
import os as _os
import tempfile as _tempfile
import warnings as _warnings
from typing import NamedTuple as _NamedTuple

import numpy as _np

from . import _masque

__version__ = _masque.__version__

__all__ = [
    "Landmark",
    "WrapResult",
    "MatchResult",
    "Reconstruction",
    "wrap",
    "match",
    "signed_distance",
    "distance",
    "osteotomy",
    "reconstruct",
    "phantom",
    "read_landmarks",
    "write_landmarks",
    "read_surface",
    "write_surface",
    "read_tet_mesh",
    "write_tet_mesh",
    "to_meshio",
    "to_pyvista",
]


# ---------------------------------------------------------------- arguments


def _points(a, what):
    a = _np.asarray(a)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{what}: points must be real numbers, not dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what}: points must have shape (n, 3), not {a.shape}")
    return _np.ascontiguousarray(a, dtype=_np.float64)


def _cells(a, k, what, integral_floats=False):
    a = _np.asarray(a)
    if integral_floats and a.dtype.kind == "f" and a.size and _np.all(a == _np.round(a)):
        a = a.astype(_np.int64)  # (meshio reads some files' connectivity as floats)
    if a.dtype.kind not in "iu":
        raise ValueError(
            f"{what}: {'triangles' if k == 3 else 'tets'} must be integer indices, not dtype {a.dtype}"
        )
    if a.ndim != 2 or a.shape[1] != k:
        raise ValueError(f"{what}: cells must have shape (m, {k}), not {a.shape}")
    return _np.ascontiguousarray(a, dtype=_np.int64)


def _is_path(x):
    return isinstance(x, (str, bytes, _os.PathLike))


#: meshio cell types a surface or a tet mesh cannot silently leave out
_OTHER_CELLS = {
    "triangle": ("quad", "polygon", "triangle6", "triangle7", "quad8", "quad9"),
    "tetra": ("hexahedron", "wedge", "pyramid", "tetra10", "hexahedron20", "hexahedron27"),
}


def _meshio_cells(mesh, kind, what):
    """All of a meshio mesh's cell blocks of `kind`, joined (a Gmsh mesh has
    one per physical group); other cells of the same dimension refused."""
    other = sorted({b.type for b in mesh.cells if b.type in _OTHER_CELLS[kind]})
    if other:
        raise ValueError(f"{what}: the meshio mesh has {', '.join(other)} cells: masque takes only "
                         f"{'triangles' if kind == 'triangle' else 'tetrahedra'} (triangulate it first)")
    blocks = [_np.asarray(b.data) for b in mesh.cells if b.type == kind]
    return _np.concatenate(blocks) if blocks else None


def _pyvista_cells(mesh, k):
    if k == 3 and hasattr(mesh, "faces") and hasattr(mesh, "is_all_triangles"):
        tri = mesh.triangulate() if not mesh.is_all_triangles else mesh
        return _np.asarray(tri.faces).reshape(-1, 4)[:, 1:]
    cells = getattr(mesh, "cells_dict", None)
    if cells is not None:
        return cells.get(10)  # VTK_TETRA
    return None


def _mesh_arg(x, k, what):
    """A path (as str) or a (points, cells) pair of the right dtypes."""
    if _is_path(x):
        return _os.fsdecode(x)
    if type(x).__module__.startswith("meshio"):
        cells = _meshio_cells(x, "triangle" if k == 3 else "tetra", what)
        if cells is None:
            raise ValueError(f"{what}: the meshio mesh has no {'triangle' if k == 3 else 'tetra'} cells")
        return (_points(x.points, what), _cells(cells, k, what, integral_floats=True))
    if type(x).__module__.startswith("pyvista"):
        cells = _pyvista_cells(x, k)
        if cells is None:
            raise ValueError(f"{what}: the pyvista mesh has no {'triangles' if k == 3 else 'tetrahedra'}")
        return (_points(x.points, what), _cells(cells, k, what, integral_floats=True))
    if isinstance(x, (tuple, list)) and len(x) == 2:
        return (_points(x[0], what), _cells(x[1], k, what))
    raise ValueError(
        f"{what}: give a (points, {'triangles' if k == 3 else 'tets'}) pair, a meshio or pyvista mesh, "
        f"or a path (got {type(x).__name__})"
    )


def _count(name, v, least=0):
    """An integer option, refused below `least` (a ValueError naming it)."""
    if isinstance(v, bool) or not isinstance(v, (int, _np.integer)):
        raise ValueError(f"{name} must be an integer, not {v!r}")
    if v < least:
        raise ValueError(f"{name} must be at least {least}, not {v}")
    return int(v)


def _surface(x, what="surface"):
    return _mesh_arg(x, 3, what)


def _tets(x, what="mesh"):
    return _mesh_arg(x, 4, what)


def _progress(progress, total, desc):
    """A callback for the Rust side, and a function that closes it."""
    if progress is None or progress is False:
        return None, lambda: None
    if callable(progress):
        return progress, lambda: None
    if progress is not True:
        raise ValueError(f"progress: give True, False, None or a callable (iteration, max, value), not {progress!r}")
    try:
        from tqdm.auto import tqdm
    except ImportError:
        _warnings.warn("progress=True draws a bar with tqdm, which is not installed (pip install tqdm)",
                       stacklevel=3)
        return None, lambda: None
    bar = tqdm(total=total, desc=desc)

    def tick(iteration, _total, _value):
        bar.update(max(0, iteration - bar.n))

    return tick, bar.close


# ---------------------------------------------------------------- results


class Landmark(_NamedTuple):
    """A named point; ``surface`` is ``"skull"``, ``"face"`` … or None."""

    name: str
    surface: "str | None"
    point: _np.ndarray


class WrapResult(_NamedTuple):
    points: _np.ndarray
    triangles: _np.ndarray
    report: dict


class MatchResult(_NamedTuple):
    points: _np.ndarray
    tets: _np.ndarray
    point_data: dict
    report: dict


class Reconstruction(_NamedTuple):
    points: _np.ndarray
    triangles: _np.ndarray
    report: dict


# ---------------------------------------------------------------- functions


def read_surface(path):
    """A triangle surface from a file: ``(points, triangles)``."""
    return _masque.read_surface(_os.fsdecode(path))


def write_surface(path, surface):
    """Write a surface; the format by extension (stl, obj, ply, off, vtp, vtk)."""
    _masque.write_surface(_os.fsdecode(path), _surface(surface))


def read_tet_mesh(path):
    """A tet mesh from ``.vtu``/``.vtk``: ``(points, tets, point_data)``."""
    return _masque.read_tet_mesh(_os.fsdecode(path))


def write_tet_mesh(path, mesh):
    """Write a tet mesh (``.vtu`` or legacy ``.vtk``)."""
    _masque.write_tet_mesh(_os.fsdecode(path), _tets(mesh))


def signed_distance(surface, queries, sign="auto"):
    """The signed distance from ``surface`` at each query point (negative
    inside): ``(k,)`` floats. ``sign``: ``auto`` (pseudonormals on a closed
    manifold surface, else winding numbers), ``winding``, ``pseudonormal``."""
    return _masque.signed_distance(_surface(surface), _points(queries, "queries"), sign)


def distance(a, b, resolution=None):
    """Distances between surfaces ``a`` and ``b`` both ways (``masque distance
    --json``): discrepancy D (RMS), mean, Hausdorff."""
    return _json.loads(_masque.distance(_surface(a, "a"), _surface(b, "b"), resolution))


def wrap(surface, *, iterations=200, patience=5, resolution=5, start_level=None, step=0.015,
         refactor_every=1, progress=None):
    """Sphere wrapping (``masque wrap``): a closed surface around a skull scan.
    Returns ``WrapResult(points, triangles, report)``."""
    iterations, patience = _count("iterations", iterations, 1), _count("patience", patience, 1)
    resolution, refactor_every = _count("resolution", resolution, 1), _count("refactor_every", refactor_every, 1)
    if start_level is not None:
        start_level = _count("start_level", start_level, 1)
    cb, close = _progress(progress, iterations, "wrap")
    try:
        p, t, r = _masque.wrap(
            _surface(surface), iterations=iterations, patience=patience, resolution=resolution,
            start_level=start_level, step=step, refactor_every=refactor_every, progress=cb,
        )
    finally:
        close()
    return WrapResult(p, t, _json.loads(r))


def match(template, target, *, outside_of=None, max_iter=400, spacing=None, metric="fixed",
          refactor_every=10, grid_reach="local", align=False, exclude_patch=(), progress=None):
    """Elastic shape matching (``masque match``) of the tet mesh ``template``
    onto the inside of the surface ``target`` (and outside ``outside_of``).
    Returns ``MatchResult(points, tets, point_data, report)``; ``point_data``
    holds ``displacement`` and ``signed_distance``."""
    max_iter, refactor_every = _count("max_iter", max_iter, 1), _count("refactor_every", refactor_every, 1)
    if isinstance(exclude_patch, (str, int)):
        exclude_patch = [exclude_patch]
    cb, close = _progress(progress, max_iter, "match")
    try:
        p, t, d, r = _masque.match_(
            _tets(template, "template"), _surface(target, "target"),
            outside_of=None if outside_of is None else _surface(outside_of, "outside_of"),
            max_iter=max_iter, spacing=spacing, metric=metric, refactor_every=refactor_every,
            grid_reach=grid_reach, align=align, exclude_patch=[str(x) for x in exclude_patch],
            progress=cb,
        )
    finally:
        close()
    return MatchResult(p, t, d, _json.loads(r))


def _landmark_tuples(landmarks):
    out = []
    for l in landmarks:
        if isinstance(l, Landmark) or (isinstance(l, tuple) and len(l) == 3):
            name, surface, point = l
        elif isinstance(l, tuple) and len(l) == 2:
            (name, point), surface = l, None
        else:
            raise ValueError(f"a landmark is (name, point) or (name, surface, point), not {l!r}")
        p = _np.asarray(point, dtype=_np.float64).reshape(-1)
        if p.shape != (3,):
            raise ValueError(f"landmark {name!r}: a point has three coordinates, not {p.shape}")
        out.append((str(name), None if surface is None else str(surface), tuple(float(x) for x in p)))
    return out


def _landmark_list(landmarks):
    if isinstance(landmarks, dict):
        return _landmark_tuples([(k, v) for k, v in landmarks.items()])
    return _landmark_tuples(landmarks)


def _plain(x, key="the plan"):
    """A plan dict as JSON-able values: numpy values as Python's, a NaN or a
    None (TOML has neither) refused naming its key."""
    if isinstance(x, dict):
        return {str(k): _plain(v, f"{key}.{k}" if key != "the plan" else str(k)) for k, v in x.items()}
    if isinstance(x, (list, tuple, _np.ndarray)):
        return [_plain(v, key) for v in (x.tolist() if isinstance(x, _np.ndarray) else x)]
    if isinstance(x, _np.generic):
        x = x.item()
    if x is None:
        raise ValueError(f"plan: {key} is None (a plan has no empty values: leave the key out)")
    if isinstance(x, float) and not _math.isfinite(x):
        raise ValueError(f"plan: {key} = {x} is not finite")
    return x


def osteotomy(mask, plan, *, landmarks=None, sweep=None, out=None, render=True, force=False):
    """The soft-tissue prediction of a surgical plan (``masque osteotomy``).
    ``plan`` is a path to a plan TOML or a dict of its tables; ``landmarks``
    a path, a list of ``Landmark``/``(name, point)``, or a dict name → point.
    With ``out``, the folder the command writes. Returns the report."""
    if isinstance(plan, str) and "\n" in plan:  # the text of a plan file
        import tomllib

        try:
            plan = tomllib.loads(plan)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"plan: the TOML text does not parse: {e}") from None
    if _is_path(plan):
        plan_path, plan_json = _os.fsdecode(plan), None
    elif isinstance(plan, dict):
        plan_path, plan_json = None, _json.dumps(_plain(plan))
    else:
        raise ValueError(f"plan: give a path or a dict, not {type(plan).__name__}")
    kw = {}
    if landmarks is None:
        pass
    elif _is_path(landmarks):
        kw["landmarks_path"] = _os.fsdecode(landmarks)
    else:
        kw["landmarks"] = _landmark_list(landmarks)
    try:
        r, said = _masque.osteotomy(
            _tets(mask, "mask"), plan_path=plan_path, plan_json=plan_json, sweep=sweep,
            out=None if out is None else _os.fsdecode(out), render=render, force=force, **kw,
        )
    except ValueError as e:
        if "face patches present: []" in str(e) and not _is_path(mask):
            raise ValueError(f"{e} (a mask given as arrays or a mesh object has no boundary labels: "
                             "pass the path of its .vtu)") from None
        raise
    for w in said:
        _warnings.warn(w.removeprefix("warning: "), stacklevel=2)
    return _json.loads(r)


def reconstruct(db, skull, out, *, reference=None, weights="mean", bmi=None, wrap=False, align=False,
                units="auto", poisson=None, cache=None, force=False):
    """The face predicted for an unknown skull (``masque reconstruct``), the
    folder ``out`` written as the command writes it. Returns
    ``Reconstruction(points, triangles, report)``."""
    kw = {} if poisson is None else {"poisson": poisson}
    with _tempfile.TemporaryDirectory() as tmp:
        if not _is_path(skull):  # arrays or a mesh object: through a file, as the command reads it
            path = _os.path.join(tmp, "skull.vtp")
            write_surface(path, skull)
            skull = path
        p, t, r = _masque.reconstruct(
            _os.fsdecode(db), _os.fsdecode(skull), _os.fsdecode(out), reference=reference, weights=weights,
            bmi=bmi, wrap=wrap, align=align, units=units, cache=None if cache is None else _os.fsdecode(cache),
            force=force, **kw,
        )
    return Reconstruction(p, t, _json.loads(r))


def phantom(out, *, subjects=26, seed=1, level=5, layers=None, force=False):
    """Write a phantom database (``masque phantom``) to ``out``; its subjects."""
    subjects, seed, level = _count("subjects", subjects, 1), _count("seed", seed), _count("level", level, 2)
    if layers is not None:
        layers = _count("layers", layers, 1)
    return _json.loads(
        _masque.phantom(_os.fsdecode(out), subjects=subjects, seed=seed, level=level, layers=layers, force=force)
    )


def read_landmarks(path):
    """Landmarks from ``.csv``, Slicer ``.mrk.json``/``.fcsv`` or MeshLab
    ``.pp`` (in LPS): a list of ``Landmark(name, surface, point)``."""
    return [Landmark(n, s, _np.array(p)) for n, s, p in _masque.read_landmarks(_os.fsdecode(path))]


def write_landmarks(path, landmarks):
    """Write landmarks in the format the extension names (``.csv``,
    ``.mrk.json``, ``.fcsv``, ``.pp``). ``landmarks``: a list of ``Landmark``
    or ``(name, point)``, or a dict name → point."""
    _masque.write_landmarks(_os.fsdecode(path), _landmark_list(landmarks))


def to_meshio(points, cells, point_data=None):
    """A ``meshio.Mesh`` of triangles (m × 3 cells) or tetrahedra (m × 4)."""
    import meshio

    cells = _cells(cells, 3 if _np.ndim(cells) == 2 and _np.shape(cells)[1] == 3 else 4, "to_meshio")
    kind = {3: "triangle", 4: "tetra"}[cells.shape[1]]
    return meshio.Mesh(_np.asarray(points), [(kind, cells)], point_data=dict(point_data or {}))


def to_pyvista(points, cells, point_data=None):
    """A ``pyvista.PolyData`` (triangles) or ``UnstructuredGrid`` (tetrahedra)."""
    import pyvista as pv

    cells = _cells(cells, 3 if _np.ndim(cells) == 2 and _np.shape(cells)[1] == 3 else 4, "to_pyvista")
    k = cells.shape[1]
    flat = _np.hstack([_np.full((len(cells), 1), k), cells]).ravel()
    if k == 3:
        m = pv.PolyData(_np.asarray(points), flat)
    else:
        m = pv.UnstructuredGrid(flat, _np.full(len(cells), 10, dtype=_np.uint8), _np.asarray(points))
    for name, v in (point_data or {}).items():
        m.point_data[name] = v
    return m
