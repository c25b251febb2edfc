"""Where a study's nodes run: a LocalCluster, a batch system's jobs
(dask-jobqueue), or a scheduler already running; and how many threads each
masque command gets there."""

from __future__ import annotations

import logging
import os
import shutil


class ClusterError(Exception):
    """The cluster cannot be had as asked: the message says why and what to do."""


# --scheduler NAME: the dask-jobqueue class, the command it submits with,
# and the --job-* options it has.
JOBQUEUE = {
    "slurm": ("SLURMCluster", "sbatch", {"memory", "walltime", "queue", "account"}),
    "pbs": ("PBSCluster", "qsub", {"memory", "walltime", "queue", "account"}),
    "sge": ("SGECluster", "qsub", {"memory", "walltime", "queue"}),
    "lsf": ("LSFCluster", "bsub", {"memory", "walltime", "queue"}),
}


def masque_threads(scheduler: str, workers: int, threads: int, given: int | None) -> int | None:
    """Threads per masque command: the given number; on a LocalCluster the
    machine's cores shared among its concurrent tasks; in a batch job 1 (a
    job asks for one core per task); on a scheduler already running masque's
    own choice (every core of the machine it runs on)."""
    if given:
        return given
    if scheduler == "local":
        return max(1, (os.cpu_count() or 1) // (workers * threads))
    if scheduler in JOBQUEUE:
        return 1
    return None


def batch_cluster(scheduler: str, threads: int, per_task: int, job: dict, submit: bool = True):
    """A dask-jobqueue cluster: each batch job one worker running
    ``threads`` tasks at once, asking for ``threads × per_task`` cores. What
    ``job`` does not give (memory, walltime, queue, account) comes from
    dask's jobqueue configuration (~/.config/dask/jobqueue.yaml). With
    ``submit``, the batch system's submit command must be on PATH."""
    try:
        import dask_jobqueue
    except ImportError:
        raise ClusterError(f"--scheduler {scheduler} needs dask-jobqueue: "
                           "pip install -r study/requirements-cluster.txt") from None
    name, command, known = JOBQUEUE[scheduler]
    given = {k: v for k, v in job.items() if v is not None}
    unknown = sorted(set(given) - known)
    if unknown:
        raise ClusterError(f"--scheduler {scheduler} has no --job-{', --job-'.join(unknown)}")
    if submit and not shutil.which(command):
        raise ClusterError(f"--scheduler {scheduler}: `{command}` is not on PATH: run the study on a "
                           f"machine of the {scheduler.upper()} cluster (a login node)")
    cores = threads * per_task
    extra = {}
    if per_task > 1:
        # The job's cores beyond the worker's task slots.
        if scheduler == "slurm":
            extra["job_cpu"] = cores
        elif scheduler == "lsf":
            extra["ncpus"] = cores
        else:
            raise ClusterError(f"--masque-threads above 1 needs --scheduler slurm or lsf; on "
                               f"{scheduler} give each job its cores in ~/.config/dask/jobqueue.yaml "
                               "(resource_spec) and leave --masque-threads at 1")
    try:
        return getattr(dask_jobqueue, name)(cores=threads, processes=1, **extra, **given)
    except ValueError as e:  # e.g. no memory given or configured
        raise ClusterError(f"--scheduler {scheduler}: {e} (give --job-memory, or set it in "
                           "~/.config/dask/jobqueue.yaml)") from None


def _study_importable() -> bool:
    import study  # noqa: F401 - the workers must find the package

    return True


def connect(scheduler: str, workers: int, threads: int, per_task: int | None = None, job=None):
    """A Dask client: a LocalCluster of worker processes, a batch system's
    jobs (``workers`` jobs), or a scheduler's address; checked to reach
    workers that can import this package."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL)
        return Client(cluster)
    if scheduler in JOBQUEUE:
        cluster = batch_cluster(scheduler, threads, per_task or 1, job or {})
        cluster.scale(jobs=workers)
        return Client(cluster)
    try:
        client = Client(scheduler, timeout="20s")
    except OSError as e:
        raise ClusterError(f"--scheduler {scheduler}: no Dask scheduler answers there ({e})") from None
    try:
        client.submit(_study_importable, pure=False).result(timeout=120)
    except Exception as e:  # noqa: BLE001 - deserialisation, timeout, import
        client.close()
        raise ClusterError(
            f"--scheduler {scheduler}: its workers cannot run the study's tasks ({type(e).__name__}: "
            f"{str(e)[:200]}). Start the scheduler and workers where `import study` works (PYTHONPATH="
            "this repository), with the same masque path and a filesystem shared with --out") from None
    return client
