"""python -m study plan S.toml | run S.toml --out DIR [...]"""

import argparse
import sys
from pathlib import Path

from . import graph, spec


def parser() -> argparse.ArgumentParser:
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
                        "no Dask), slurm|pbs|sge|lsf (batch jobs, dask-jobqueue), or the address of a "
                        "running scheduler tcp://HOST:8786")
    r.add_argument("--workers", type=int, default=None,
                   help="local: worker processes (default 2); slurm|pbs|sge|lsf: batch jobs (default 2)")
    r.add_argument("--threads-per-worker", type=int, default=None,
                   help="local and batch jobs: tasks at once per worker (default 1)")
    for name, what in [("memory", "memory per batch job, e.g. 16GB"), ("walltime", "e.g. 04:00:00"),
                       ("queue", "the batch queue or partition"), ("account", "the account to charge")]:
        r.add_argument(f"--job-{name}", default=None, help=f"--scheduler slurm|pbs|sge|lsf: {what}")
    r.add_argument("--print-job-script", action="store_true",
                   help="--scheduler slurm|pbs|sge|lsf: print the batch script of one worker job and stop")
    r.add_argument("--masque-threads", type=int, default=None,
                   help="threads of each masque command (default: local, the cores shared among the "
                        "tasks at once; batch jobs 1; serial and an address, masque's own choice)")
    return p


def check_run_options(a) -> str | None:
    """A refusal for options that cannot hold, else None; warnings for
    options the scheduler ignores."""
    from .cluster import JOBQUEUE

    for name in ("workers", "threads_per_worker", "masque_threads"):
        v = getattr(a, name)
        if v is not None and v < 1:
            return f"--{name.replace('_', '-')} must be at least 1 (got {v})"
    batch = a.scheduler in JOBQUEUE
    if not (a.scheduler in ("local", "serial") or batch or "://" in a.scheduler):
        return (f"--scheduler {a.scheduler}: give local, serial, {', '.join(JOBQUEUE)} or an address "
                "such as tcp://HOST:8786")
    if a.print_job_script and not batch:
        return f"--print-job-script is for --scheduler {'|'.join(JOBQUEUE)}"
    ignored = []
    if a.scheduler == "serial" or "://" in a.scheduler:
        ignored += [f"--{n.replace('_', '-')}" for n in ("workers", "threads_per_worker")
                    if getattr(a, n) is not None]
    if not batch:
        ignored += [f"--job-{n}" for n in ("memory", "walltime", "queue", "account")
                    if getattr(a, f"job_{n}") is not None]
    if ignored:
        print(f"warning: --scheduler {a.scheduler} ignores {', '.join(ignored)}", file=sys.stderr)
    return None


def main(argv=None) -> int:
    a = parser().parse_args(argv)
    try:
        study = spec.load(a.study, need_masque=a.command == "run")
    except spec.StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for w in study.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if a.command == "plan":
        print(graph.plan(study, a.out.resolve()))
        return 0
    refusal = check_run_options(a)
    if refusal:
        print(f"error: {refusal}", file=sys.stderr)
        return 2
    from .cluster import ClusterError, batch_cluster, masque_threads
    from .memory import MemoryRefused
    from .run import run

    workers, threads = a.workers or 2, a.threads_per_worker or 1
    job = {"memory": a.job_memory, "walltime": a.job_walltime, "queue": a.job_queue, "account": a.job_account}
    try:
        if a.print_job_script:
            per = masque_threads(a.scheduler, workers, threads, a.masque_threads)
            cluster = batch_cluster(a.scheduler, threads, per, job, submit=False)
            print(cluster.job_script())
            cluster.close()
            return 0
        rows = run(study, a.out, a.scheduler, workers, threads, per_task=a.masque_threads, job=job)
    except (ClusterError, MemoryRefused) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished nodes are kept in {a.out}; the same command resumes",
              file=sys.stderr)
        return 130
    if rows.failed:
        print(f"error: {len(rows.failed)} node(s) failed (their commands and stderr are in "
              f"{a.out / 'results.md'})", file=sys.stderr)
        return 1
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
