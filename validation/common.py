"""Helpers shared by the validation scripts: locating/building masque, running it."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"


def masque_bin() -> Path:
    """Build the release binary once and return its path."""
    exe = ROOT / "target" / "release" / "masque"
    subprocess.run(["cargo", "build", "--release", "--quiet", "--bin", "masque"], cwd=ROOT, check=True)
    return exe


def run_masque(*args, json_out=False):
    cmd = [str(masque_bin()), *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"masque failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    return json.loads(r.stdout) if json_out else r.stdout


def outdir(name: str) -> Path:
    d = ROOT / "validation" / "out" / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def table(headers, rows):
    """Print a plain-text table."""
    cols = [[str(h)] + [str(r[i]) for r in rows] for i, h in enumerate(headers)]
    widths = [max(len(c) for c in col) for col in cols]
    fmt = "  ".join("{:<%d}" % w for w in widths)
    print(fmt.format(*headers))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print(fmt.format(*map(str, r)))


def need(tool: str, hint: str):
    if shutil.which(tool) is None:
        sys.exit(f"{tool} not found: {hint}")


def write_legacy_vtk(path, pts, tets, cell_labels=None, point_labels=None):
    """A legacy ASCII .vtk unstructured grid of tets (version 4.2 layout),
    with integer cell labels (region) and point labels."""
    L = ["# vtk DataFile Version 4.2", "written by masque validation", "ASCII", "DATASET UNSTRUCTURED_GRID"]
    L.append(f"POINTS {len(pts)} double")
    L += [f"{float(p[0])!r} {float(p[1])!r} {float(p[2])!r}" for p in pts]
    L.append(f"CELLS {len(tets)} {5 * len(tets)}")
    L += ["4 " + " ".join(str(int(v)) for v in t) for t in tets]
    L.append(f"CELL_TYPES {len(tets)}")
    L += ["10"] * len(tets)
    if cell_labels:
        L.append(f"CELL_DATA {len(tets)}")
        for name, vals in cell_labels.items():
            L += [f"SCALARS {name} int 1", "LOOKUP_TABLE default"] + [str(int(v)) for v in vals]
    if point_labels:
        L.append(f"POINT_DATA {len(pts)}")
        for name, vals in point_labels.items():
            L += [f"SCALARS {name} int 1", "LOOKUP_TABLE default"] + [str(int(v)) for v in vals]
    Path(path).write_text("\n".join(L) + "\n")
