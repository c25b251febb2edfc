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
    r.add_argument("--scheduler", default="local",
                   help="local (a LocalCluster of worker processes), serial (one node after another, "
                        "no Dask), or a scheduler address tcp://HOST:8786")
    r.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    r.add_argument("--threads-per-worker", type=int, default=1, help="concurrent tasks per worker")
    for name, what in [("memory", "memory per batch job, e.g. 16GB"), ("walltime", "e.g. 04:00:00"),
                       ("queue", "the batch queue or partition"), ("account", "the account to charge")]:
        r.add_argument(f"--job-{name}", default=None, help=f"--scheduler slurm|pbs|sge|lsf: {what}")
    r.add_argument("--print-job-script", action="store_true",
                   help="--scheduler slurm|pbs|sge|lsf: print the batch script of one worker job and stop")
    r.add_argument("--masque-threads", type=int, default=None,
                   help="threads of each masque command (default: local, the cores shared among "
                        "the concurrent tasks; serial and a cluster, masque's own choice)")
    a = p.parse_args(argv)
    try:
        study = spec.load(a.study)
    except spec.StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.command == "run":
        for name in ("workers", "threads_per_worker", "masque_threads"):
            v = getattr(a, name)
            if v is not None and v < 1:
                print(f"error: --{name.replace('_', '-')} must be at least 1 (got {v})", file=sys.stderr)
                return 2
        from .run import JOBQUEUE
        if not (a.scheduler in ("local", "serial", *JOBQUEUE) or "://" in a.scheduler):
            print(f"error: --scheduler {a.scheduler}: give local, serial, {', '.join(JOBQUEUE)} "
                  "or an address such as tcp://HOST:8786", file=sys.stderr)
            return 2
    if a.command == "plan":
        print(graph.plan(study, a.out.resolve()))
        return 0
    from .run import JOBQUEUE, TaskFailed, batch_cluster, masque_threads, run
    job = {"memory": a.job_memory, "walltime": a.job_walltime, "queue": a.job_queue, "account": a.job_account}
    try:
        if a.print_job_script:
            if a.scheduler not in JOBQUEUE:
                raise TaskFailed(f"--print-job-script is for --scheduler {'|'.join(JOBQUEUE)}")
            per = masque_threads(a.scheduler, a.workers, a.threads_per_worker, a.masque_threads)
            cluster = batch_cluster(a.scheduler, a.threads_per_worker, per, job)
            print(cluster.job_script())
            cluster.close()
            return 0
        rows = run(study, a.out, a.scheduler, a.workers, a.threads_per_worker, per_task=a.masque_threads,
                   job=job)
    except TaskFailed as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
