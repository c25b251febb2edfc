"""TetGen (the `tetgen` program, Debian package `tetgen`) on a piecewise-linear
complex (a `.poly`): the input surfaces as facets with their markers,
planar polygon facets with holes (a cut's rim), hole points for the
cavities; `-p` keeps the facets, `-q` bounds the radius-edge ratio, `-a`
the volume; the output faces keep the facet markers."""
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .errors import MeshingError


def available():
    return shutil.which("tetgen") is not None


def tetrahedralize(surfaces, markers, holes, quality=1.4, max_volume=None, keep=None, polygons=()):
    """`surfaces`: Surface list; `markers`: one facet marker per surface;
    `holes`: points inside removed cavities; `polygons`: extra planar facets
    as (loops, facet holes, marker), each loop a list of (surface index,
    vertex index) pairs, the facet holes points of the facet's plane inside
    the loops that bound holes in it (TetGen triangulates such a facet
    itself). Returns (points, tets, faces, face_markers)."""
    if not available():
        raise MeshingError("tetgen is not installed: `apt-get install tetgen` (Debian/Ubuntu), "
                           "or use --engine tetwild (pip install pytetwild)")
    with tempfile.TemporaryDirectory(dir=keep) as d:
        stem = Path(d) / "plc"
        pts, facets, offsets, off = [], [], [], 0
        for s, m in zip(surfaces, markers):
            pts.append(s.v)
            offsets.append(off)
            facets += [(t + off, m) for t in s.t]
            off += len(s.v)
        pts = np.vstack(pts)
        L = [f"{len(pts)} 3 0 0"]
        L += [f"{i} {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}" for i, p in enumerate(pts)]
        L.append(f"{len(facets) + len(polygons)} 1")
        for t, m in facets:
            L += [f"1 0 {m}", f"3 {t[0]} {t[1]} {t[2]}"]
        for loops, fholes, m in polygons:
            L.append(f"{len(loops)} {len(fholes)} {m}")
            for loop in loops:
                L.append(f"{len(loop)} " + " ".join(str(offsets[k] + v) for k, v in loop))
            L += [f"{i} {h[0]:.17g} {h[1]:.17g} {h[2]:.17g}" for i, h in enumerate(fholes)]
        L.append(f"{len(holes)}")
        L += [f"{i} {h[0]:.17g} {h[1]:.17g} {h[2]:.17g}" for i, h in enumerate(holes)]
        L.append("0")
        stem.with_suffix(".poly").write_text("\n".join(L) + "\n")
        switches = f"-pq{quality}" + (f"a{max_volume:g}" if max_volume else "") + "zQ"
        r = subprocess.run(["tetgen", switches, str(stem.with_suffix(".poly"))], capture_output=True, text=True)
        out = (r.stdout or "") + (r.stderr or "")
        if r.returncode != 0 or not stem.with_suffix(".1.ele").exists():
            hint = ""
            if "intersect" in out.lower():
                hint = " The input surfaces intersect (themselves or each other): try --engine tetwild."
            raise MeshingError(f"tetgen failed (exit {r.returncode}).{hint}\n{out.strip()[-1500:]}")
        node = _table(stem.with_suffix(".1.node"))
        ele = _table(stem.with_suffix(".1.ele"))
        face = _table(stem.with_suffix(".1.face"))
    points = node[:, 1:4].astype(float)
    tets = ele[:, 1:5].astype(np.int64)
    faces = face[:, 1:4].astype(np.int64)
    fmark = face[:, 4].astype(np.int64) if face.shape[1] > 4 else np.zeros(len(faces), dtype=np.int64)
    return points, tets, faces, fmark


def _table(path):
    rows = []
    with open(path) as f:
        lines = [l.split("#")[0].split() for l in f]
    lines = [l for l in lines if l]
    for l in lines[1:]:
        rows.append([float(x) for x in l])
    return np.array(rows)
