#!/usr/bin/env python3
"""Mesh convergence of the osteotomy prediction: the 5 mm Le Fort I
advancement (`plans/lefort1_advance5.toml`) on the phantom S00 mask (seed 1,
icosphere level 3 or 4) and on its uniform refinements (`masque generate
refine`, each tet into 8: the same piecewise-linear geometry, only the
discretisation changes). The skin landmarks' predicted displacement vectors
are compared between consecutive levels.

The plan opens the oral fissure on the base mesh (its tissue.vtu, opened, is
what is refined, so every level has the same slit) and fades the bone's
motion across each cut over a 5 mm band (`blend`): the boundary datum is a
fixed smooth function of position, so every level discretises the same
boundary-value problem — the convergence study proper. For contrast the same
plan with sharp cuts (blend removed, the plane tested on each mesh anew): a
jump in the bone's displacement is not an H¹ datum, the solution next to it
does not converge, and the jump's position moves with h.

A graded finest level follows: the finest uniform mesh bisected (longest
edge, conforming: `masque generate refine --box … --max-edge …`) inside a box
around subnasale, where the uniform levels converge slowest (the corner
between the nose and the upper lip over the Le Fort cut).

Target (issue 7): every skin landmark's displacement changes by < 0.1 mm
between its two finest levels (the local level for the landmarks in the
box, the two finest uniform levels for the others). Exit code 1 when
missed.

Usage:  python3 validation/osteotomy_convergence.py [--levels 3] [--base-level 3] [--layers L] [--no-sharp]
            [--local-box XMIN YMIN ZMIN XMAX YMAX ZMAX] [--local-edge 0.8] [--no-local] [--plan P.toml]
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

from common import ROOT, outdir, run_masque, table

PLAN = ROOT / "plans" / "lefort1_advance5.toml"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--levels", type=int, default=3, help="meshes: the base and levels-1 refinements")
    ap.add_argument("--base-level", type=int, default=3, help="icosphere level of the phantom")
    ap.add_argument("--layers", type=int, help="prism layers of the base mask (default: the level's)")
    ap.add_argument("--local-box", type=float, nargs=6, metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
                    help="add a level: the finest mesh bisected inside this box (default: around subnasale)")
    ap.add_argument("--local-edge", type=float, default=0.8, help="longest edge (mm) in the local box")
    ap.add_argument("--no-local", action="store_true", help="skip the local level")
    ap.add_argument("--no-sharp", action="store_true", help="skip the sharp-cut contrast")
    ap.add_argument("--plan", type=Path, default=PLAN, help="a one-segment plan named 'maxilla'")
    a = ap.parse_args()
    tag = f"base{a.base_level}" + (f"x{a.layers}" if a.layers else "")
    OUT = outdir(f"osteotomy_convergence/{tag}_{a.plan.stem}")
    db = OUT / "db"
    if not (db / "db.toml").exists():
        run_masque("phantom", "--subjects", 1, "--seed", 1, "--level", a.base_level,
                   *(["--layers", a.layers] if a.layers else []), "--out", db)
    lms = db / "S00" / "landmarks.csv"

    def solve(mesh, plan, tag):
        r = run_masque("osteotomy", "--mask", mesh, "--plan", plan, "--landmarks", lms,
                       "--out", OUT / tag, "--no-render", "--json", json_out=True)
        print(f"{tag}: {r['tets']} tets, set-up {r['setup_seconds']:.2f} s, solve {r['solve_seconds']:.3f} s",
              file=sys.stderr)
        return r

    import re
    sharp_plan = OUT / "lefort1_sharp.toml"
    sharp_plan.write_text(re.sub(r",\s*blend\s*=\s*[0-9.]+", "", a.plan.read_text()))
    # Level 0 opens the fissure; its tissue.vtu (opened) is refined.
    base = solve(db / "S00" / "mask.vtu", a.plan, "blend_0")
    meshes = [OUT / "blend_0" / "tissue.vtu"]
    for k in range(1, a.levels):
        m = OUT / f"mask_refined_{k}.vtu"
        run_masque("generate", "refine", "--mesh", meshes[-1], "--out", m)
        meshes.append(m)
    blended = [base] + [solve(m, a.plan, f"blend_{k}") for k, m in enumerate(meshes) if k > 0]
    sharp = [] if a.no_sharp else [solve(m, sharp_plan, f"sharp_{k}") for k, m in enumerate(meshes)]
    target = report("blended cuts (the plan: the same boundary-value problem on every level)", blended)
    local = None
    if not a.no_local:
        # A graded finest level: the finest uniform mesh bisected (longest-edge, conforming)
        # inside a box around subnasale, where the uniform levels converge slowest.
        sn = next(l for l in blended[-1]["landmarks"] if l["name"] == "subnasale")["before"]
        box = a.local_box or [sn[0] - 10, sn[1] - 12, sn[2] - 10, sn[0] + 10, sn[1] + 12, sn[2] + 10]
        m = OUT / "mask_local.vtu"
        run_masque("generate", "refine", "--mesh", meshes[-1], "--box", *box, "--max-edge", a.local_edge, "--out", m)
        local = solve(m, a.plan, "blend_local")
        report(f"finest uniform level → bisected to edges ≤ {a.local_edge} mm in the box {box}", [blended[-1], local])
        inside = {l["name"] for l in local["landmarks"]
                  if all(box[k] <= l["before"][k] <= box[k + 3] for k in range(3))}
        change = lambda r0, r1, n: float(np.linalg.norm(
            np.array(next(l for l in r1["landmarks"] if l["name"] == n)["displacement"])
            - np.array(next(l for l in r0["landmarks"] if l["name"] == n)["displacement"])))
        names = [l["name"] for l in local["landmarks"]]
        per = {n: change(blended[-1], local, n) if n in inside else change(blended[-2], blended[-1], n) for n in names}
        worst = max(per, key=per.get)
        print(f"\neach landmark between its two finest levels (the local level for {sorted(inside)}, the two finest "
              f"uniform levels for the others): worst {worst} {per[worst]:.3f} mm")
        target = per[worst]
    if sharp:
        report("sharp cuts (blend removed; the jump tested on each mesh anew)", sharp)
    print(f"\nlargest change between the two finest (blended plan{', graded finest level' if local else ''}): "
          f"{target:.3f} mm (target < 0.1 mm): "
          f"{'met' if target < 0.1 else 'MISSED'}")
    (OUT / "convergence.json").write_text(json.dumps(
        {"tets": [r["tets"] for r in blended],
         "blended": [{l["name"]: l["displacement"] for l in r["landmarks"]} for r in blended],
         "sharp": [{l["name"]: l["displacement"] for l in r["landmarks"]} for r in sharp],
         "local": local and {l["name"]: l["displacement"] for l in local["landmarks"]},
         "worst_change_finest": target}, indent=1))
    return 0 if target < 0.1 else 1


def report(title, results):
    names = [l["name"] for l in results[0]["landmarks"]]
    disp = [{l["name"]: np.array(l["displacement"]) for l in r["landmarks"]} for r in results]
    rows, worst = [], 0.0
    for n in names:
        row = [n] + [f"{np.linalg.norm(d[n]):.3f}" for d in disp]
        for k in range(1, len(disp)):
            row.append(f"{np.linalg.norm(disp[k][n] - disp[k - 1][n]):.3f}")
        worst = max(worst, float(np.linalg.norm(disp[-1][n] - disp[-2][n])))
        rows.append(row)
    head = ["landmark"] + [f"|u| ref {k} (mm)" for k in range(len(disp))] + \
           [f"|Δu| {k - 1}→{k} (mm)" for k in range(1, len(disp))]
    print(f"\n{title}: meshes of " + ", ".join(f"{r['tets']} tets" for r in results))
    table(head, rows)
    print(f"largest change between the two finest: {worst:.3f} mm")
    return worst


if __name__ == "__main__":
    sys.exit(main())
