#!/usr/bin/env python3
"""Peer check of the FEM core: the same meshes, materials, loads and Dirichlet
conditions solved by masque, by scikit-fem and by CalculiX (ccx, C3D4 tets).

Prints, per case, the max nodal displacement difference relative to the max
displacement. CalculiX prints 7 significant digits (its .dat
output format), so against ccx the check is that every displacement component
agrees to ccx's printed precision.

Usage:  python3 validation/peer_fem.py        (needs: pip install scikit-fem meshio; apt install calculix-ccx)
"""
import subprocess
import sys
import numpy as np

from common import outdir, run_masque, table, need

import meshio
import skfem
from skfem import Basis, FacetBasis, ElementTetP1, ElementVector, LinearForm, MeshTet, asm, condense, solve
from skfem.helpers import dot
from skfem.models.elasticity import lame_parameters, linear_elasticity

OUT = outdir("peer_fem")


# ---------------------------------------------------------------- cases
def case_bar():
    """20 x 10 x 10 mm bar, perturbed interior nodes, two materials; clamped at
    x = 0, pressure on top, shear traction at x = 20, body force everywhere."""
    path = OUT / "bar_base.vtu"
    run_masque("generate", "box", "--max", 20, 10, 10, "--cells", 12, 6, 6, "--out", path)
    m = meshio.read(path)
    pts = m.points.copy()
    rng = np.random.default_rng(1)
    inner = np.all((pts > 1e-9) & (pts < np.array([20, 10, 10]) - 1e-9), axis=1)
    pts[inner] += rng.uniform(-0.12, 0.12, size=(inner.sum(), 3)) * np.array([20 / 12, 10 / 6, 10 / 6])
    tets = m.cells_dict["tetra"].astype(np.int64)  # meshio reads VTK UInt64 connectivity as float
    cent = pts[tets].mean(axis=1)
    region = np.where(cent[:, 0] < 10, 1, 2).astype(np.int32)
    mesh_path = OUT / "bar.vtu"  # written by meshio (zlib-compressed VTU), read by masque
    meshio.write(mesh_path, meshio.Mesh(pts, [("tetra", tets)], cell_data={"region": [region]}))
    spec = dict(
        materials={1: (0.003, 0.45), 2: (0.01, 0.3)},
        dirichlet=[(lambda x: x[0] < 1e-9, (0.0, 0.0, 0.0))],
        pressure=[(lambda x: x[2] > 10 - 1e-9, -0.0002)],
        traction=[(lambda x: x[0] > 20 - 1e-9, (0.0, 0.0001, 0.0))],
        body=(0.0, 0.0, -1e-6),
    )
    toml = """
[materials.region.1]
E = 0.003
nu = 0.45
[materials.region.2]
E = 0.01
nu = 0.3
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [-1, 0, 0] } }
[[pressure]]
select = { half_space = { point = [0, 0, 10], normal = [0, 0, 1] } }
value = -0.0002
[[traction]]
select = { half_space = { point = [20, 0, 0], normal = [1, 0, 0] } }
vector = [0, 0.0001, 0]
[[body_force]]
vector = [0, 0, -1e-6]
"""
    return "bar (2 materials, pressure, traction, body force)", mesh_path, toml, spec, pts, tets, region


def case_shell():
    """Spherical shell r = 10, R = 20 (the sphere-wrapping geometry): deflating
    pressure on the inner sphere, outer sphere displaced by a prescribed vector."""
    path = OUT / "shell.vtu"
    run_masque("generate", "shell", "--inner", 10, "--outer", 20, "--level", 3, "--layers", 5, "--out", path)
    m = meshio.read(path)
    pts, tets = m.points, m.cells_dict["tetra"].astype(np.int64)
    region = np.zeros(len(tets), dtype=np.int32)
    r = np.linalg.norm(pts, axis=1)
    spec = dict(
        materials={0: (0.003, 0.4)},
        dirichlet=[(lambda x: np.linalg.norm(x) > 20 - 1e-6, (0.1, 0.0, -0.05))],
        pressure=[(lambda x: np.linalg.norm(x) < 10 + 1e-6, 0.0003)],
        traction=[],
        body=None,
    )
    toml = """
[materials.default]
E = 0.003
nu = 0.4
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [0, 0, 1] } }
displacement = [0.1, 0.0, -0.05]
[[pressure]]
select = { box = { min = [-10.000001, -10.000001, -10.000001], max = [10.000001, 10.000001, 10.000001] } }
value = 0.0003
"""
    # Dirichlet on the outer sphere: masque selects by a point-data label.
    outer = (r > 20 - 1e-6).astype(np.int32)
    path = OUT / "shell_labelled.vtu"
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)], point_data={"outer": outer}, cell_data={"region": [region]}))
    toml = toml.replace("select = { half_space = { point = [0, 0, 0], normal = [0, 0, 1] } }", 'select = { label = { name = "outer", value = 1 } }')
    return "spherical shell (inner pressure, prescribed outer displacement)", path, toml, spec, pts, tets, region


# ---------------------------------------------------------------- masque
def solve_masque(mesh_path, toml, name):
    prob = OUT / f"{name}.toml"
    prob.write_text(toml)
    res = OUT / f"{name}_masque.vtu"
    rep = run_masque("solve", "--mesh", mesh_path, "--problem", prob, "--out", res, "--json", json_out=True)
    u = meshio.read(res).point_data["displacement"]
    return u, rep


def boundary_faces(tets):
    """Boundary faces as (tet, local face opposite vertex k) pairs."""
    faces = {}
    opp = [(1, 2, 3), (0, 3, 2), (0, 1, 3), (0, 2, 1)]
    for t, tet in enumerate(tets):
        for k, f in enumerate(opp):
            key = tuple(sorted(tet[list(f)]))
            faces.setdefault(key, []).append((t, k))
    return [v[0] for v in faces.values() if len(v) == 1]


# ---------------------------------------------------------------- scikit-fem
def solve_skfem(pts, tets, region, spec):
    m = MeshTet(pts.T.copy(), tets.T.copy())
    e = ElementVector(ElementTetP1())
    full = Basis(m, e)
    K = None
    for r, (E, nu) in spec["materials"].items():
        idx = np.nonzero(region == r)[0]
        lam, mu = lame_parameters(E, nu)
        Kr = asm(linear_elasticity(lam, mu), Basis(m, e, elements=idx))
        K = Kr if K is None else K + Kr
    f = np.zeros(full.N)
    for sel, p in spec["pressure"]:
        facets = m.facets_satisfying(lambda x: np.array([sel(c) for c in x.T]), boundaries_only=True)
        fb = FacetBasis(m, e, facets=facets)
        f += asm(LinearForm(lambda v, w: p * dot(w.n, v)), fb)
    for sel, t in spec["traction"]:
        facets = m.facets_satisfying(lambda x: np.array([sel(c) for c in x.T]), boundaries_only=True)
        fb = FacetBasis(m, e, facets=facets)
        f += asm(LinearForm(lambda v, w: t[0] * v[0] + t[1] * v[1] + t[2] * v[2]), fb)
    if spec["body"] is not None:
        b = spec["body"]
        f += asm(LinearForm(lambda v, w: b[0] * v[0] + b[1] * v[1] + b[2] * v[2]), full)
    x = np.zeros(full.N)
    D = []
    for sel, val in spec["dirichlet"]:
        nodes = np.nonzero([sel(p) for p in pts])[0]
        for c in range(3):
            dofs = full.nodal_dofs[c, nodes]
            x[dofs] = val[c]
            D.append(dofs)
    D = np.unique(np.concatenate(D))
    x = solve(*condense(K, f, x=x, D=D))
    return np.stack([x[full.nodal_dofs[c]] for c in range(3)], axis=1)


# ---------------------------------------------------------------- CalculiX
CCX_FACE = {0: 3, 1: 4, 2: 2, 3: 1}  # our local face (opposite vertex k) -> C3D4 face S1..S4


def num(x):
    """CalculiX reads at most 20 characters per field: 14 significant digits fit."""
    return "%.13e" % float(x)


def write_inp(path, pts, tets, region, spec):
    """A CalculiX deck of the same problem: C3D4 elements, *BOUNDARY for the
    Dirichlet sets, *DLOAD P faces for pressure, GRAV for the body force, and
    the traction as nodal loads (area/3 per face node)."""
    L = ["*HEADING", "masque peer check", "*NODE, NSET=NALL"]
    L += [f"{i + 1}, {num(p[0])}, {num(p[1])}, {num(p[2])}" for i, p in enumerate(pts)]
    for r in sorted(set(region.tolist())):
        L.append(f"*ELEMENT, TYPE=C3D4, ELSET=R{r}")
        L += [f"{t + 1}, {a + 1}, {b + 1}, {c + 1}, {d + 1}" for t, (a, b, c, d) in enumerate(tets) if region[t] == r]
    L.append("*ELSET, ELSET=EALL")
    L += [f"R{r}," for r in sorted(set(region.tolist()))]
    for r, (E, nu) in spec["materials"].items():
        L += [f"*MATERIAL, NAME=M{r}", "*ELASTIC", f"{num(E)}, {num(nu)}", "*DENSITY", "1.0", f"*SOLID SECTION, ELSET=R{r}, MATERIAL=M{r}"]
    L += ["*STEP", "*STATIC", "*BOUNDARY"]
    bc = {}
    for sel, val in spec["dirichlet"]:
        for i, p in enumerate(pts):
            if sel(p):
                bc[i] = val
    for i, val in bc.items():
        for c in range(3):
            L.append(f"{i + 1}, {c + 1}, {c + 1}, {num(val[c])}")
    bf = boundary_faces(tets)
    opp = [(1, 2, 3), (0, 3, 2), (0, 1, 3), (0, 2, 1)]
    for sel, p in spec["pressure"]:
        L.append("*DLOAD")
        for t, k in bf:
            if all(sel(pts[v]) for v in tets[t][list(opp[k])]):
                L.append(f"{t + 1}, P{CCX_FACE[k]}, {num(-p)}")  # ccx: positive pressure pushes inward
    nodal = np.zeros((len(pts), 3))
    for sel, tr in spec["traction"]:
        for t, k in bf:
            f = tets[t][list(opp[k])]
            if all(sel(pts[v]) for v in f):
                a = 0.5 * np.linalg.norm(np.cross(pts[f[1]] - pts[f[0]], pts[f[2]] - pts[f[0]]))
                nodal[f] += np.array(tr) * a / 3.0
    nz = np.nonzero(np.any(nodal != 0, axis=1))[0]
    if len(nz):
        L.append("*CLOAD")
        for i in nz:
            for c in range(3):
                if nodal[i, c] != 0:
                    L.append(f"{i + 1}, {c + 1}, {num(nodal[i, c])}")
    if spec["body"] is not None:
        b = np.array(spec["body"])
        g = np.linalg.norm(b)
        L += ["*DLOAD", f"EALL, GRAV, {num(g)}, {num(b[0] / g)}, {num(b[1] / g)}, {num(b[2] / g)}"]
    L += ["*NODE PRINT, NSET=NALL", "U", "*NODE PRINT, NSET=NALL", "RF", "*END STEP"]
    path.write_text("\n".join(L) + "\n")


def run_ccx(stem, n):
    r = subprocess.run(["ccx", "-i", stem.name], cwd=stem.parent, capture_output=True, text=True)
    dat = stem.with_suffix(".dat")
    if r.returncode != 0 or not dat.exists() or "ERROR" in r.stdout:
        sys.exit(f"ccx failed on {stem}.inp:\n{r.stdout[-2000:]}")
    U = np.zeros((n, 3))
    RF = np.zeros((n, 3))
    cur = None
    for line in dat.read_text().splitlines():
        if "displacements" in line:
            cur = U
            continue
        if "forces" in line:
            cur = RF
            continue
        parts = line.split()
        if cur is not None and len(parts) == 4:
            try:
                i = int(parts[0]) - 1
                cur[i] = [float(v) for v in parts[1:]]
            except ValueError:
                pass
    return U, RF


def solve_ccx(pts, tets, region, spec, name):
    stem = OUT / f"{name}_ccx"
    write_inp(stem.with_suffix(".inp"), pts, tets, region, spec)
    u, _ = run_ccx(stem, len(pts))
    return u


def main():
    need("ccx", "install CalculiX with `apt-get install calculix-ccx`")
    rows, results = [], []
    for make in (case_bar, case_shell):
        title, mesh_path, toml, spec, pts, tets, region = make()
        name = mesh_path.stem
        u_m, rep = solve_masque(mesh_path, toml, name)
        scale = np.abs(np.linalg.norm(u_m, axis=1)).max()
        u_s = solve_skfem(pts, tets, region, spec)
        u_c = solve_ccx(pts, tets, region, spec, name)
        d = lambda a: np.linalg.norm(a - u_m, axis=1).max() / scale
        # ccx prints 7 significant digits (E13.6): each component is known to 5e-7 of itself.
        within = bool(np.all(np.abs(u_c - u_m) <= 5.5e-7 * np.abs(u_c) + 1e-15 * scale))
        rows.append([title, len(pts), len(tets), rep["dofs"], f"{scale:.4e}", f"{d(u_s):.2e}", f"{d(u_c):.2e}", "yes" if within else "NO"])
        results.append((d(u_s), within))
    print(f"scikit-fem {skfem.__version__}; CalculiX: " + subprocess.run(["ccx", "-v"], capture_output=True, text=True).stdout.strip().splitlines()[-1])
    table(["case", "nodes", "tets", "dofs", "max |u| (mm)", "max|du|/max|u| scikit-fem", "max|du|/max|u| ccx", "ccx equal to its 7 printed digits"], rows)
    worst = max(r[0] for r in results)
    ccx_ok = all(r[1] for r in results)
    print(f"\nscikit-fem: worst {worst:.2e} (target <= 1e-8: {'met' if worst <= 1e-8 else 'MISSED'})")
    print("ccx: its .dat output carries 7 significant digits, so agreement is bounded near 5e-7 relative;"
          f" every component equal within that print precision: {'yes' if ccx_ok else 'NO'}")
    return 0 if worst <= 1e-8 and ccx_ok else 1


if __name__ == "__main__":
    sys.exit(main())
