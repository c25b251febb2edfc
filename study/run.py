"""Run a study's graph, on Dask distributed or one node after another."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from . import memory
from .cluster import JOBQUEUE, ClusterError, connect, masque_threads
from .graph import Node, build, output_of
from .results import Rows, results, write_results, write_timings
from .spec import Study


class TaskFailed(Exception):
    """A node's command failed: its command line and stderr."""


def fingerprint(masque: str, node: Node) -> str:
    """What a node's output depends on beyond its command: the masque
    binary and the database it reads (each file's size and modification
    time). A node done with other inputs — a database made again at the
    same path, a rebuilt masque — is run again."""
    h = hashlib.sha256()
    exe = Path(masque if Path(masque).is_file() else shutil.which(masque) or masque)
    for p in [exe, *(sorted(Path(node.db).rglob("*")) if node.db else [])]:
        try:
            st = p.stat()
        except OSError:
            continue
        if p.is_file():
            h.update(f"{p}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def stamp_of(node: Node, out: Path) -> Path:
    return out / "units" / node.key / "inputs.sha256"


def done(node: Node, out: Path, masque: str) -> bool:
    """A node's output is complete (masque writes its marker last) and was
    made from the inputs there now."""
    o = output_of(node, out)
    marker = {"phantom": o / "db.toml", "match": Path(str(o) + ".index.json")}.get(node.kind, o / "loo.json")
    stamp = stamp_of(node, out)
    return marker.is_file() and stamp.is_file() and stamp.read_text() == fingerprint(masque, node)


def execute(masque: str, node: Node, out: str, threads: int | None, *deps) -> tuple[str, float]:
    """One node: its masque command (skipped when its output is complete),
    with ``threads`` threads (RAYON_NUM_THREADS) when given. Returns the
    node's key and the seconds its command took (0 when skipped)."""
    out = Path(out)
    if done(node, out, masque):
        return node.key, 0.0
    target = output_of(node, out)
    target.parent.mkdir(parents=True, exist_ok=True)
    stamp_of(node, out).unlink(missing_ok=True)
    cmd = [masque, *node.args, "--out", str(target)]
    if node.kind != "match":
        cmd.append("--force")  # a folder left by a killed attempt
    env = dict(os.environ)
    if threads:
        env["RAYON_NUM_THREADS"] = str(threads)
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise TaskFailed(f"{' '.join(cmd)}\nexit {p.returncode}\n{p.stderr.strip()}")
    stamp_of(node, out).write_text(fingerprint(masque, node))
    return node.key, time.time() - t0


def not_run(node: Node, error: Exception, masque: str) -> bool:
    """The error is a dependency's (Dask hands a node its inputs' errors)."""
    return not str(error).startswith(" ".join([masque, *node.args]))


def on_dask(study, nodes, out, scheduler, workers, threads, per_task, say, report, job=None, pending=True):
    """Every node submitted with its dependencies' futures; finished in any
    order. A running scheduler's workers are held to their memory limits
    first (``pending``: some node is left to run)."""
    from distributed import as_completed

    client = connect(scheduler, workers, threads, per_task, job)
    if "://" in scheduler and pending:
        try:
            memory.check_workers(study, client, per_task, out)
        except memory.MemoryRefused:
            client.close()
            raise
    say(f"dashboard: {client.dashboard_link}")
    futures, by_future = {}, {}
    for n in nodes:
        deps = [futures[d] for d in n.deps]
        f = client.submit(execute, study.masque, n, str(out), per_task, *deps, key=n.key,
                          retries=2, pure=False)
        futures[n.key] = f
        by_future[f.key] = n
    try:
        for f in as_completed(list(futures.values())):
            n = by_future[f.key]
            try:
                report(n, f.result()[1], None)
            except Exception as e:  # noqa: BLE001 - reported, the others go on
                if not_run(n, e, study.masque):
                    e = TaskFailed(f"not run: a node it depends on failed ({str(e).splitlines()[0][:160]})")
                report(n, None, e)
    finally:
        client.close()


def one_after_another(study, nodes, out, per_task, report):
    """The same nodes in graph order in this process, no Dask: the serial
    baseline, and a way to debug one node."""
    failed: set[str] = set()
    for n in nodes:
        bad = [d for d in n.deps if d in failed]
        if bad:
            failed.add(n.key)
            report(n, None, TaskFailed(f"not run: it depends on {bad[0]}, which failed"))
            continue
        try:
            report(n, execute(study.masque, n, str(out), per_task)[1], None)
        except TaskFailed as e:
            failed.add(n.key)
            report(n, None, e)


def run(study: Study, out: Path, scheduler: str = "local", workers: int = 2, threads: int = 1,
        say=print, per_task: int | None = None, job: dict | None = None) -> Rows:
    """Every node, each after its dependencies; a failed node is reported
    with its command and stderr and stops only what depends on it.
    ``scheduler``: ``local`` (a LocalCluster of ``workers`` processes),
    ``serial`` (one node after another, here), ``slurm``/``pbs``/``sge``/
    ``lsf`` (``workers`` batch jobs, dask-jobqueue; ``job``: memory,
    walltime, queue, account), or a scheduler's address. Returns the
    results rows, with the failed nodes in ``.failed``."""
    out = Path(out).resolve()
    threads_each = masque_threads(scheduler, workers, threads, per_task)
    nodes = build(study, out)
    # What runs at once must fit (masque checks each command alone).
    pending = not all(done(n, out, study.masque) for n in nodes)
    if pending:
        if scheduler in ("local", "serial"):
            at_once = (workers, threads) if scheduler == "local" else (1, 1)
            memory.check_local(study, *at_once, threads_each, out)
        elif scheduler in JOBQUEUE:
            memory.check_job(study, threads, threads_each, (job or {}).get("memory"), out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        return run_nodes(study, nodes, out, scheduler, workers, threads, threads_each, say, job, pending)
    except (ClusterError, memory.MemoryRefused):
        # No cluster, nothing run: a folder made for the run goes too.
        if created and not any(out.iterdir()):
            out.rmdir()
        raise


def run_nodes(study, nodes, out, scheduler, workers, threads, threads_each, say, job, pending) -> Rows:
    """The nodes run, the results written (the second half of ``run``)."""
    t0 = time.time()
    failed, seconds = [], {}

    def report(n: Node, took: float | None, error: Exception | None) -> None:
        if error is None:
            seconds[n.key] = took
            what = f"{took:.1f} s" if took else "done before"
            say(f"[{len(seconds) + len(failed)}/{len(nodes)}] {n.kind} {n.label} ({what}; "
                f"{time.time() - t0:.0f} s)")
        else:
            failed.append((n, error))
            say(f"[{len(seconds) + len(failed)}/{len(nodes)}] FAILED {n.kind} {n.label}: {error}")

    if scheduler == "serial":
        one_after_another(study, nodes, out, threads_each, report)
    else:
        on_dask(study, nodes, out, scheduler, workers, threads, threads_each, say, report, job, pending)
    wall = time.time() - t0
    rows = Rows(results(study, nodes, out))
    rows.failed = failed
    write_results(study, rows, out, failed)
    write_timings(nodes, seconds, wall, out)
    say(f"{len(seconds)} of {len(nodes)} nodes done, {len(failed)} failed, {wall:.1f} s "
        f"(the commands' own seconds add to {sum(seconds.values()):.1f}); results in {out / 'results.md'}")
    return rows


if __name__ == "__main__":
    sys.exit("run it as: python -m study run S.toml --out DIR")
