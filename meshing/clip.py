"""Cutting surfaces by a plane: a face scan that ends at the neck (or a
skull whose base reaches below it) is clipped to the side opposite the
plane's normal; the opening it leaves lies on the plane and is closed by a
planar facet (the `rim`) that TetGen triangulates, the skull's section a
hole in it. The kept side is (x − point)·normal ≤ 0."""
import numpy as np

from .errors import MeshingError
from .surfaces import Surface


def clip(s, point, normal, eps=1e-9):
    """The part of `s` on the kept side, triangles crossing the plane cut
    (Sutherland–Hodgman on each triangle, one new vertex per cut edge)."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    scale = max(float(np.ptp(s.v, axis=0).max()), 1.0)
    d = (s.v - np.asarray(point, float)) @ n
    d[np.abs(d) < eps * scale] = 0.0
    verts = [p for p in s.v]
    cut = {}

    def on_edge(a, b):
        k = (min(a, b), max(a, b))
        if k not in cut:
            t = d[a] / (d[a] - d[b])
            p = s.v[a] + t * (s.v[b] - s.v[a])
            p = p - ((p - point) @ n) * n  # exactly on the plane
            verts.append(p)
            cut[k] = len(verts) - 1
        return cut[k]

    tris = []
    for tri in s.t:
        if np.all(d[tri] <= 0):
            tris.append(tri)
            continue
        if np.all(d[tri] >= 0):
            continue
        poly = []
        for i in range(3):
            a, b = tri[i], tri[(i + 1) % 3]
            if d[a] <= 0:
                poly.append(a)
            if (d[a] < 0 < d[b]) or (d[b] < 0 < d[a]):
                poly.append(on_edge(a, b))
        for j in range(1, len(poly) - 1):
            tris.append([poly[0], poly[j], poly[j + 1]])
    v = np.asarray(verts)
    t = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    used = np.unique(t)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    return Surface(v[used], remap[t], s.name)


def boundary_loops(s):
    """The open boundary as closed vertex loops, each in the direction its
    triangles run along it (so that, for an outward surface, the cap that
    closes it runs the other way)."""
    e = np.vstack([s.t[:, [0, 1]], s.t[:, [1, 2]], s.t[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    border = e[counts[inv.reshape(-1)] == 1]
    nxt = {}
    for a, b in border:
        if a in nxt:
            raise MeshingError(f"{s.name}: its open boundary touches itself at a vertex; move the cutting plane")
        nxt[int(a)] = int(b)
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            if v not in nxt:
                raise MeshingError(f"{s.name}: its open boundary is not a closed loop")
            v = nxt[v]
        loops.append(loop)
    return loops


def cut(s, point, normal, eps=1e-6):
    """Clip `s` and check that every opening left lies on the plane (a scan's
    own holes on the kept side are refused). Returns (clipped, loops)."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    c = clip(s.outward() if _is_closed(s) else s, point, n)
    if len(c.t) == 0:
        raise MeshingError(f"{s.name}: nothing of it is on the kept side of the cutting plane "
                           "(the side opposite the normal)")
    loops = boundary_loops(c)
    scale = max(float(np.ptp(s.v, axis=0).max()), 1.0)
    for loop in loops:
        off = np.abs((c.v[loop] - point) @ n)
        if off.max() > eps * scale:
            worst = c.v[loop][np.argmax(off)]
            raise MeshingError(f"{s.name}: it has an opening off the cutting plane (a vertex of it at "
                               f"{np.round(worst, 2).tolist()}, {off.max():.3g} from the plane): only a plane "
                               "through the opening can close it; move the plane or close the hole")
    return c, loops


def _is_closed(s):
    e = np.sort(np.vstack([s.t[:, [0, 1]], s.t[:, [1, 2]], s.t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def cap_volume(s, loops):
    """Enclosed volume of an open surface closed by flat fans over its loops."""
    v = s.volume()
    for loop in loops:
        p = s.v[loop]
        c = p.mean(axis=0)
        for i in range(len(p)):
            a, b = p[(i + 1) % len(p)], p[i]  # against the loop's direction
            v += float(np.dot(c, np.cross(a, b))) / 6.0
    return v


def point_inside_loop(p, normal):
    """A point of the plane strictly inside the planar polygon p (k × 3)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    q = np.c_[(p - p[0]) @ u, (p - p[0]) @ w]

    def inside(x):
        c = False
        for i in range(len(q)):
            a, b = q[i], q[(i + 1) % len(q)]
            if (a[1] > x[1]) != (b[1] > x[1]):
                t = (x[1] - a[1]) / (b[1] - a[1])
                if x[0] < a[0] + t * (b[0] - a[0]):
                    c = not c
        return c

    cands = [q.mean(axis=0)]
    lo, hi = q.min(axis=0), q.max(axis=0)
    cands += [lo + (hi - lo) * np.array([i, j]) / 8 for i in range(1, 8) for j in range(1, 8)]
    for x in cands:
        if inside(x):
            return p[0] + x[0] * u + x[1] * w
    raise MeshingError("found no point inside a section of the cutting plane")
