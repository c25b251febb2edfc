"""Helpers shared by the validation scripts: locating/building masque, running it."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"


_BUILT = []


def masque_bin() -> Path:
    """The release binary: $MASQUE_BIN, or target/release/masque, (re)built
    when missing or older than the sources (the one `cargo test --release`
    leaves is reused as is)."""
    if os.environ.get("MASQUE_BIN"):
        return Path(os.environ["MASQUE_BIN"])
    exe = ROOT / "target" / "release" / "masque"
    if not _BUILT:
        newest = max(p.stat().st_mtime for p in list((ROOT / "src").rglob("*.rs")) + [ROOT / "Cargo.toml"])
        if not exe.exists() or exe.stat().st_mtime < newest:
            subprocess.run(["cargo", "build", "--release", "--quiet", "--bin", "masque"], cwd=ROOT, check=True)
        _BUILT.append(True)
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

