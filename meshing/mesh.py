"""Tet meshes of a mask (between a closed skull and a closed skin) or of a
closed surface's inside, by TetGen or fTetWild; boundary faces labelled
(1 skull, 2 face); quality measured; written as masque's `.vtu`."""
import sys
import time

import meshio
import numpy as np

from . import FACE, RIM, SKULL, clip, tetgen, tetwild
from .errors import MeshingError
from .surfaces import check_closed, nearest_label

FACES_OF_TET = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])


def signed_volumes(p, t):
    a, b, c, d = (p[t[:, k]] for k in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0


def boundary_faces(t):
    """Faces used by one tet, oriented outward for positive tets."""
    f = t[:, FACES_OF_TET].reshape(-1, 3)
    key = np.sort(f, axis=1)
    _, idx, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    return f[idx[counts == 1]]


def quality(p, t):
    """Min/mean scaled Jacobian, min dihedral angle (degrees), inverted count.

    The scaled Jacobian is VTK's (and ``masque info``'s): √2 · det / (the
    largest product of a corner's three edge lengths), so that a regular tet
    scores 1 (without the √2 it scored 1/√2 = 0.707)."""
    vol = signed_volumes(p, t)
    sj = np.full(len(t), np.inf)
    for k in range(4):
        o = p[t[:, k]]
        e = [p[t[:, (k + j) % 4]] - o for j in (1, 2, 3)]
        det = np.einsum("ij,ij->i", e[0], np.cross(e[1], e[2]))
        if k % 2 == 1:
            det = -det
        n = np.linalg.norm(e[0], axis=1) * np.linalg.norm(e[1], axis=1) * np.linalg.norm(e[2], axis=1)
        sj = np.minimum(sj, det / np.maximum(n, 1e-300))
    sj = np.clip(np.sqrt(2.0) * sj, -1.0, 1.0)
    normals = []
    for f in FACES_OF_TET:
        a, b, c = (p[t[:, f[j]]] for j in range(3))
        n = np.cross(b - a, c - a)
        normals.append(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300))
    dmin = np.full(len(t), 180.0)
    for i in range(4):
        for j in range(i + 1, 4):
            cosang = -np.einsum("ij,ij->i", normals[i], normals[j])
            dmin = np.minimum(dmin, np.degrees(np.arccos(np.clip(cosang, -1, 1))))
    return {"tets": int(len(t)), "nodes": int(len(p)), "inverted": int((vol <= 0).sum()),
            "min_scaled_jacobian": float(sj.min()), "mean_scaled_jacobian": float(sj.mean()),
            "min_dihedral_deg": float(dmin.min()), "volume": float(vol.sum())}


def _finish(points, tets):
    """Positive orientation and no unused points."""
    vol = signed_volumes(points, tets)
    tets = tets.copy()
    neg = vol < 0
    tets[neg] = tets[neg][:, [0, 2, 1, 3]]
    used = np.unique(tets)
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    return points[used], remap[tets]


def warn_if_sizes_differ(skull, skin):
    """A skull in metres inside a skin in mm is nested, and would be meshed
    without a word: say so when the two differ in size by more than 10×."""
    def size(s):
        return float(np.linalg.norm(s.v.max(axis=0) - s.v.min(axis=0)))

    a, b = size(skull), size(skin)
    if min(a, b) > 0 and max(a, b) / min(a, b) > 10:
        print(f"warning: {skull.name} is {a:.4g} across and {skin.name} {b:.4g}: "
              f"their sizes differ {max(a, b) / min(a, b):.0f}×; are they in the same units (mm)?", file=sys.stderr)


def mask(skull, skin, engine="tetgen", max_volume=None, edge_length=None):
    """The tissue between `skull` and `skin` (Surface objects)."""
    for s in (skull, skin):
        check_closed(s, engine)
    warn_if_sizes_differ(skull, skin)
    skull, skin = skull.outward(), skin.outward()
    w = skin.winding(skull.v[:: max(1, len(skull.v) // 200)])
    if np.any(w < 0.5):
        raise MeshingError(f"{skull.name} is not inside {skin.name}: a mask needs the skull nested in the skin")
    t0 = time.perf_counter()
    if engine == "tetgen":
        p, t, f, fm = tetgen.tetrahedralize([skin, skull], [FACE, SKULL], [skull.inside_point()], max_volume=max_volume)
        p, t = _finish(p, t) if np.any(signed_volumes(p, t) < 0) else (p, t)
        faces = boundary_faces(t)
        label, _ = nearest_label(faces_centroids(p, faces), [(skin, FACE), (skull, SKULL)])
    elif engine == "tetwild":
        p, t = tetwild.tetrahedralize([skin, skull.flipped()], edge_length=edge_length)
        p, t = _finish(p, t)
        faces = boundary_faces(t)
        label, _ = nearest_label(faces_centroids(p, faces), [(skin, FACE), (skull, SKULL)])
    else:
        raise MeshingError(f"unknown engine '{engine}' (tetgen or tetwild)")
    return p, t, faces, label, time.perf_counter() - t0


def mask_cut(skull, skin, point, normal, max_volume=None):
    """The tissue between `skull` and `skin` on the side of the plane
    opposite its normal: both clipped by the plane (the skin may be an open
    scan whose opening lies beyond it), the section between them closed by
    a planar facet (patch RIM = 4) with the skull's section as its hole.
    TetGen only. Returns (points, tets, faces, labels, seconds, expected
    volume)."""
    t0 = time.perf_counter()
    point, normal = np.asarray(point, float), np.asarray(normal, float)
    if not np.linalg.norm(normal) > 0:
        raise MeshingError("--cut-plane: the normal has zero length")
    normal = normal / np.linalg.norm(normal)
    skin_c, skin_loops = clip.cut(skin, point, normal)
    if not skin_loops:
        raise MeshingError(f"{skin.name}: the cutting plane does not cut it (nothing to close); drop --cut-plane")
    check_closed(skull)
    skull = skull.outward()
    d = (skull.v - point) @ normal
    if np.all(d < 0):
        skull_c, skull_loops = skull, []
    elif np.all(d > 0):
        raise MeshingError(f"{skull.name}: it lies wholly beyond the cutting plane")
    else:
        skull_c, skull_loops = clip.cut(skull, point, normal)
    # Orientation: the clipped skin's enclosed volume (with its cap) must be positive.
    if clip.cap_volume(skin_c, skin_loops) < 0:
        skin_c = skin_c.flipped()
        skin_loops = [loop[::-1] for loop in skin_loops]
    # The rim facet: the skin's sections and the skull's (as holes), each loop reversed
    # (the facet runs against the surfaces' boundary direction).
    loops = [[(0, v) for v in loop[::-1]] for loop in skin_loops]
    loops += [[(1, v) for v in loop[::-1]] for loop in skull_loops]
    fholes = [clip.point_inside_loop(skull_c.v[loop], normal) for loop in skull_loops]
    holes = [] if skull_loops else [skull.inside_point()]
    p, t, f, fm = tetgen.tetrahedralize([skin_c, skull_c], [FACE, SKULL], holes, max_volume=max_volume,
                                        polygons=[(loops, fholes, RIM)])
    p, t = _finish(p, t) if np.any(signed_volumes(p, t) < 0) else (p, t)
    faces = boundary_faces(t)
    # Labels from TetGen's facet markers (the rim's faces are the plane's).
    key = {tuple(sorted(x)): int(m) for x, m in zip(f.tolist(), fm.tolist())}
    labels = np.array([key.get(tuple(sorted(x)), 0) for x in faces.tolist()])
    if np.any(labels == 0):
        lab, _ = nearest_label(faces_centroids(p, faces), [(skin_c, FACE), (skull_c, SKULL)])
        labels = np.where(labels == 0, lab, labels)
    expected = clip.cap_volume(skin_c, skin_loops) - clip.cap_volume(skull_c, skull_loops)
    return p, t, faces, labels, time.perf_counter() - t0, expected


def volume(surface, engine="tetgen", max_volume=None, edge_length=None, label=SKULL):
    """The inside of a closed surface."""
    check_closed(surface, engine)
    surface = surface.outward()
    t0 = time.perf_counter()
    if engine == "tetgen":
        p, t, _, _ = tetgen.tetrahedralize([surface], [label], [], max_volume=max_volume)
    elif engine == "tetwild":
        p, t = tetwild.tetrahedralize([surface], edge_length=edge_length)
    else:
        raise MeshingError(f"unknown engine '{engine}' (tetgen or tetwild)")
    p, t = _finish(p, t)
    faces = boundary_faces(t)
    return p, t, faces, np.full(len(faces), label), time.perf_counter() - t0


def faces_centroids(p, f):
    return p[f].mean(axis=1)


def write_vtu(path, p, t, faces, labels):
    """masque's layout: tets (region 0) and the labelled boundary triangles (patch)."""
    cells = [("tetra", t.astype(np.int64)), ("triangle", faces.astype(np.int64))]
    cd = {"region": [np.zeros(len(t), dtype=np.int32), np.zeros(len(faces), dtype=np.int32)],
          "patch": [np.zeros(len(t), dtype=np.int32), labels.astype(np.int32)]}
    tmp = path.with_name(path.name + ".tmp.vtu")
    meshio.write(str(tmp), meshio.Mesh(p, cells, cell_data=cd))
    tmp.replace(path)
