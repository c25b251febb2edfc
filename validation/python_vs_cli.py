"""The Python package against the CLI (issue 23): a match of two phantom
skull volumes (S00's skull volume onto S01's skull) from Python and from
`masque match`, each run three times alternately; the best wall time of
each, their ratio, and the errors (which must be equal).

    pip install .  &&  cargo build --release
    python3 validation/python_vs_cli.py [--level 4]

Exits 1 when the errors differ or the times differ by more than 10 %.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

import masque

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = ROOT / "target" / "release" / "masque"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--level", type=int, default=4)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        db = d / "db"
        subprocess.run([BIN, "phantom", "--subjects", "2", "--level", str(a.level), "--out", db],
                       check=True, capture_output=True)
        template, target = db / "S00" / "skull_volume.vtu", db / "S01" / "skull.stl"
        cli_t, py_t = [], []
        for k in range(a.runs):
            t0 = time.perf_counter()
            r = subprocess.run([BIN, "match", "--template", template, "--target-surface", target,
                                "--out", d / f"m{k}.vtu", "--json"], check=True, capture_output=True, text=True)
            cli_t.append(time.perf_counter() - t0)
            cli = json.loads(r.stdout)
            t0 = time.perf_counter()
            py = masque.match(template, target).report
            py_t.append(time.perf_counter() - t0)
        ratio = min(py_t) / min(cli_t)
        same = all(cli[k] == py[k] for k in ["iterations", "initial_error", "final_error", "final_max_abs",
                                              "min_scaled_jacobian"])
        print(f"match of phantom skull volumes, level {a.level} (S00 onto S01), best of {a.runs}")
        print(f"{'':10} {'wall s':>8} {'iterations':>10} {'final error':>12} {'max |d|':>10}")
        print(f"{'CLI':10} {min(cli_t):8.2f} {cli['iterations']:10d} {cli['final_error']:12.6f} {cli['final_max_abs']:10.6f}")
        print(f"{'Python':10} {min(py_t):8.2f} {py['iterations']:10d} {py['final_error']:12.6f} {py['final_max_abs']:10.6f}")
        print(f"Python / CLI wall time: {ratio:.3f}; errors {'equal' if same else 'DIFFER'}")
        print(f"  all runs: CLI {[round(t, 2) for t in cli_t]}, Python {[round(t, 2) for t in py_t]}")
        return 0 if same and abs(ratio - 1) <= 0.10 else 1


if __name__ == "__main__":
    sys.exit(main())
