"""Closed triangle surfaces: reading (any format meshio reads, STL soups
merged), checks (closed, manifold, consistently oriented, finite), enclosed
volume, orientation, a point inside, and an approximate distance to them."""
from pathlib import Path

import meshio
import numpy as np
from scipy.spatial import cKDTree

from .errors import MeshingError


class Surface:
    def __init__(self, vertices, triangles, name="surface"):
        self.v = np.asarray(vertices, dtype=float)
        self.t = np.asarray(triangles, dtype=np.int64)
        self.name = name

    def volume(self):
        a, b, c = (self.v[self.t[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def area(self):
        a, b, c = (self.v[self.t[:, k]] for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def flipped(self):
        return Surface(self.v, self.t[:, ::-1], self.name)

    def outward(self):
        """The same surface with outward normals (positive enclosed volume)."""
        return self if self.volume() > 0 else self.flipped()

    def winding(self, p):
        """Generalised winding number at the points p (n × 3): 1 inside, 0 outside."""
        p = np.atleast_2d(p)
        out = np.zeros(len(p))
        for i, x in enumerate(p):
            a, b, c = (self.v[self.t[:, k]] - x for k in range(3))
            la, lb, lc = (np.linalg.norm(q, axis=1) for q in (a, b, c))
            num = np.einsum("ij,ij->i", a, np.cross(b, c))
            den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la \
                + np.einsum("ij,ij->i", c, a) * lb
            out[i] = 2.0 * np.arctan2(num, den).sum() / (4.0 * np.pi)
        return out

    def inside_point(self):
        """A point strictly inside (the centroid if it is, else searched along the axes)."""
        c = self.v.mean(axis=0)
        lo, hi = self.v.min(axis=0), self.v.max(axis=0)
        cands = [c] + [c + s * f * (hi - lo)[k] * np.eye(3)[k] for f in (0.1, 0.2, 0.3) for k in range(3) for s in (1, -1)]
        w = self.winding(np.array(cands))
        ok = np.nonzero(np.abs(w - 1.0) < 1e-3)[0] if self.volume() > 0 else np.nonzero(np.abs(w + 1.0) < 1e-3)[0]
        if len(ok) == 0:
            raise MeshingError(f"{self.name}: found no point inside the surface (is it closed?)")
        return np.asarray(cands[ok[0]])

    def sample(self, n, rng):
        """n points uniformly distributed over the area."""
        a, b, c = (self.v[self.t[:, k]] for k in range(3))
        w = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        tri = rng.choice(len(w), size=n, p=w / w.sum())
        r1, r2 = rng.random(n), rng.random(n)
        s1 = np.sqrt(r1)
        u, v = 1 - s1, s1 * (1 - r2)
        return u[:, None] * a[tri] + v[:, None] * b[tri] + (1 - u - v)[:, None] * c[tri]

    def samples(self, per_edge=4):
        """Points spread over the triangles (barycentric grid), for nearest-surface queries."""
        k = per_edge
        bary = np.array([(i / k, j / k, 1 - (i + j) / k) for i in range(k + 1) for j in range(k + 1 - i)])
        tri = self.v[self.t]  # m × 3 × 3
        return np.einsum("bk,mkd->mbd", bary, tri).reshape(-1, 3)


def read(path, name=None):
    path = Path(path)
    name = name or str(path)
    if not path.exists():
        raise MeshingError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise MeshingError(f"{path}: the file is empty")
    try:
        m = meshio.read(str(path))
    except Exception as e:  # meshio raises many kinds
        raise MeshingError(f"{path}: not a readable mesh ({e})") from None
    tris = [c.data for c in m.cells if c.type == "triangle"]
    if not tris:
        raise MeshingError(f"{path}: has no triangles")
    v = np.asarray(m.points, dtype=float)[:, :3]
    if not np.all(np.isfinite(v)):
        raise MeshingError(f"{path}: has non-finite (NaN or infinite) coordinates")
    t = np.vstack(tris).astype(np.int64)
    # Merge duplicated vertices (STL soups).
    uniq, inv = np.unique(v, axis=0, return_inverse=True)
    t = inv.reshape(-1)[t]
    keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    return Surface(uniq, t[keep], name)


def check_closed(s, engine="tetgen"):
    """Raise unless every edge has exactly two triangles, used once in each
    direction. The advice depends on the engine: fTetWild is the remedy for
    TetGen's failures, not for its own (it answered "try --engine tetwild"
    to a tetwild run)."""
    e = np.vstack([s.t[:, [0, 1]], s.t[:, [1, 2]], s.t[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, counts = np.unique(key, axis=0, return_counts=True)
    other = "" if engine == "tetwild" else ", or use --engine tetwild"
    if np.any(counts == 1):
        raise MeshingError(f"{s.name}: the surface is open ({int((counts == 1).sum())} boundary edges); "
                           f"a closed surface is needed (close it, e.g. with `masque wrap`{other})")
    if np.any(counts > 2):
        raise MeshingError(f"{s.name}: the surface is non-manifold ({int((counts > 2).sum())} edges with more than "
                           f"two triangles); repair it (e.g. `masque wrap` gives a closed manifold surface){other}")
    _, dcounts = np.unique(e, axis=0, return_counts=True)
    if np.any(dcounts > 1):
        raise MeshingError(f"{s.name}: the triangles are not consistently oriented")


def nearest_label(points, surfaces_and_labels, per_edge=4):
    """For each point, the label of the surface it is closest to (sampled distances)."""
    best = np.full(len(points), np.inf)
    label = np.zeros(len(points), dtype=np.int64)
    for s, lab in surfaces_and_labels:
        d, _ = cKDTree(s.samples(per_edge)).query(points)
        closer = d < best
        best[closer] = d[closer]
        label[closer] = lab
    return label, best


def _closest_on_triangles(p, a, b, c):
    """Closest points on triangles (a, b, c) to points p (all n × 3), by the
    Voronoi regions of the triangle (Ericson, Real-Time Collision Detection §5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    denom = np.where(np.abs(denom) > 1e-300, denom, 1e-300)
    v = vb / denom
    w = vc / denom
    out = a + ab * v[:, None] + ac * w[:, None]  # interior
    eps = 1e-300
    # Edges.
    m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    t = d1 / np.where(np.abs(d1 - d3) > eps, d1 - d3, eps)
    out[m] = (a + ab * t[:, None])[m]
    m2 = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    t = d2 / np.where(np.abs(d2 - d6) > eps, d2 - d6, eps)
    out[m2] = (a + ac * t[:, None])[m2]
    m3 = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    t = (d4 - d3) / np.where(np.abs((d4 - d3) + (d5 - d6)) > eps, (d4 - d3) + (d5 - d6), eps)
    out[m3] = (b + (c - b) * t[:, None])[m3]
    # Vertices.
    out[(d1 <= 0) & (d2 <= 0)] = a[(d1 <= 0) & (d2 <= 0)]
    out[(d3 >= 0) & (d4 <= d3)] = b[(d3 >= 0) & (d4 <= d3)]
    out[(d6 >= 0) & (d5 <= d6)] = c[(d6 >= 0) & (d5 <= d6)]
    return out


def point_triangle_distances(points, s, k=16, chunk=50_000):
    """Distance from each point to the surface: exact point–triangle
    distances to the k triangles with the nearest centroids (exact whenever
    the nearest triangle is among them, which holds for meshes without
    slivers much longer than k neighbours)."""
    cen = s.v[s.t].mean(axis=1)
    tree = cKDTree(cen)
    k = min(k, len(s.t))
    out = np.empty(len(points))
    for i in range(0, len(points), chunk):
        p = points[i:i + chunk]
        _, idx = tree.query(p, k=k)
        idx = idx.reshape(len(p), -1)
        best = np.full(len(p), np.inf)
        for j in range(idx.shape[1]):
            tri = s.t[idx[:, j]]
            q = _closest_on_triangles(p, s.v[tri[:, 0]], s.v[tri[:, 1]], s.v[tri[:, 2]])
            best = np.minimum(best, np.linalg.norm(p - q, axis=1))
        out[i:i + chunk] = best
    return out
