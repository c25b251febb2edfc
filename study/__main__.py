"""python -m study plan S.toml | run S.toml --out DIR [...]"""

import argparse
import sys
from pathlib import Path

from . import graph, spec


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m study", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    pl = sub.add_parser("plan", help="the task graph's size, nothing run")
    pl.add_argument("study", type=Path)
    pl.add_argument("--out", type=Path, default=Path("study_out"))
    r = sub.add_parser("run", help="run the graph on Dask")
    r.add_argument("study", type=Path)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--scheduler", default="local", help="local, or a scheduler address tcp://HOST:8786")
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--threads-per-worker", type=int, default=1)
    a = p.parse_args(argv)
    try:
        study = spec.load(a.study)
    except spec.StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.command == "plan":
        print(graph.plan(study, a.out.resolve()))
        return 0
    from .run import run
    rows = run(study, a.out, a.scheduler, a.workers, a.threads_per_worker)
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
