"""Run a study's graph, on Dask distributed or one node after another, and
gather its results table."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from .graph import Node, build, output_of
from .spec import Study


class TaskFailed(Exception):
    """A node's command failed: its command line and stderr."""


def done(node: Node, out: Path) -> bool:
    """A node's output is complete (masque writes its marker last)."""
    o = output_of(node, out)
    marker = {"phantom": o / "db.toml", "match": Path(str(o) + ".index.json")}.get(node.kind, o / "loo.json")
    return marker.is_file()


def execute(masque: str, node: Node, out: str, threads: int | None, *deps) -> tuple[str, float]:
    """One node: its masque command (skipped when its output is complete),
    with ``threads`` threads (RAYON_NUM_THREADS) when given. Returns the
    node's key and the seconds its command took (0 when skipped)."""
    out = Path(out)
    if done(node, out):
        return node.key, 0.0
    target = output_of(node, out)
    target.parent.mkdir(parents=True, exist_ok=True)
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
    return node.key, time.time() - t0


JOBQUEUE = {"slurm": "SLURMCluster", "pbs": "PBSCluster", "sge": "SGECluster", "lsf": "LSFCluster"}


def batch_cluster(scheduler: str, threads: int, per_task: int | None, job: dict):
    """A dask-jobqueue cluster (SLURM, PBS, SGE, LSF): each batch job one
    worker running ``threads`` tasks of ``per_task`` cores. What ``job``
    does not give (memory, walltime, queue, account) comes from dask's
    jobqueue configuration (~/.config/dask/jobqueue.yaml)."""
    try:
        import dask_jobqueue
    except ImportError:
        raise TaskFailed(f"--scheduler {scheduler} needs dask-jobqueue: "
                         "pip install -r study/requirements-cluster.txt") from None
    kind = getattr(dask_jobqueue, JOBQUEUE[scheduler])
    given = {k: v for k, v in job.items() if v is not None}
    try:
        return kind(cores=threads * (per_task or 1), processes=1, **given)
    except ValueError as e:  # e.g. no memory given or configured
        raise TaskFailed(f"--scheduler {scheduler}: {e} (give --job-memory, or set it in "
                         "~/.config/dask/jobqueue.yaml)") from None


def connect(scheduler: str, workers: int, threads: int, per_task: int | None = None, job=None):
    """A Dask client: a LocalCluster of worker processes, a batch system's
    jobs (dask-jobqueue, ``workers`` jobs), or a scheduler's address."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                               dashboard_address=":0")
        return Client(cluster)
    if scheduler in JOBQUEUE:
        cluster = batch_cluster(scheduler, threads, per_task, job or {})
        cluster.scale(jobs=workers)
        return Client(cluster)
    return Client(scheduler)


def masque_threads(scheduler: str, workers: int, threads: int, given: int | None) -> int | None:
    """Threads per masque command: the given number; on a LocalCluster the
    machine's cores shared among its concurrent tasks; else masque's own
    choice (every core of the node it runs on)."""
    if given:
        return given
    if scheduler == "local":
        return max(1, (os.cpu_count() or 1) // (workers * threads))
    if scheduler in JOBQUEUE:
        return 1
    return None


def on_dask(study, nodes, out, scheduler, workers, threads, per_task, say, report, job=None):
    """Every node submitted with its dependencies' futures; finished in any order."""
    from distributed import as_completed

    client = connect(scheduler, workers, threads, per_task, job)
    say(f"dashboard: {client.dashboard_link}")
    futures, by_future = {}, {}
    for n in nodes:
        deps = [futures[d] for d in n.deps]
        f = client.submit(execute, study.masque, n, str(out), per_task, *deps, key=n.key,
                          retries=2, pure=False)
        futures[n.key] = f
        by_future[f.key] = n
    for f in as_completed(list(futures.values())):
        n = by_future[f.key]
        try:
            report(n, f.result()[1], None)
        except Exception as e:  # noqa: BLE001 - reported, the others go on
            report(n, None, e)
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
        say=print, per_task: int | None = None, job: dict | None = None) -> list[dict]:
    """Every node, each after its dependencies; a failed node is reported
    with its command and stderr and stops only what depends on it.
    ``scheduler``: ``local`` (a LocalCluster of ``workers`` processes),
    ``serial`` (one node after another, here), ``slurm``/``pbs``/``sge``/
    ``lsf`` (``workers`` batch jobs, dask-jobqueue; ``job``: memory,
    walltime, queue, account), or a scheduler's address.
    Returns the results rows."""
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    nodes = build(study, out)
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

    threads_each = masque_threads(scheduler, workers, threads, per_task)
    if scheduler == "serial":
        one_after_another(study, nodes, out, threads_each, report)
    else:
        on_dask(study, nodes, out, scheduler, workers, threads, threads_each, say, report, job)
    wall = time.time() - t0
    rows = results(study, nodes, out)
    write_results(study, rows, out, failed)
    write_timings(nodes, seconds, wall, out)
    say(f"{len(seconds)} of {len(nodes)} nodes done, {len(failed)} failed, {wall:.1f} s "
        f"(the commands' own seconds add to {sum(seconds.values()):.1f}); results in {out / 'results.md'}")
    return rows


COLUMNS = ["database", "reference", "method", "poisson", "folds", "D_pred_true_mean",
           "D_pred_true_max", "transported_mean", "rank_one"]


def results(study: Study, nodes: list[Node], out: Path) -> list[dict]:
    """One row per (database, reference, method, Poisson ratio): the
    summary of its loo.json."""
    rows = []
    for n in nodes:
        report = output_of(n, out) / "loo.json"
        if n.kind not in ("table", "dowel") or not report.is_file():
            continue
        r = json.loads(report.read_text())
        common = {"database": n.database, "reference": r["reference"]}
        if n.kind == "table":
            s = r["summary"]
            rows.append({**common, "method": "fem", "poisson": r["poisson"], "folds": s["folds"],
                         "D_pred_true_mean": s["predicted_to_true"]["mean"],
                         "D_pred_true_max": s["predicted_to_true"]["max"],
                         "transported_mean": s["transported"]["mean"], "rank_one": s["rank_one"]})
            continue
        for m, s in zip(r["methods"], r["summary"]):
            rows.append({**common, "method": m, "poisson": "", "folds": len(r["folds"]),
                         "D_pred_true_mean": s["mean"], "D_pred_true_max": s["max"],
                         "transported_mean": "", "rank_one": ""})
    return rows


def write_results(study: Study, rows: list[dict], out: Path, failed) -> None:
    """results.csv, results.md, and a plot per swept parameter."""
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    md = ["| database | reference | method | ν | folds | D(pred→true) mean (mm) | max (mm) "
          "| transported mean (mm) | rank one |",
          "|---|---|---|---|---|---|---|---|---|"]
    def cell(c, v):
        return f"{v:.4f}" if isinstance(v, float) and c != "poisson" else str(v)
    for r in rows:
        md.append("| " + " | ".join(cell(c, r[c]) for c in COLUMNS) + " |")
    for n, e in failed:
        md.append(f"\nFAILED {n.kind} {n.label}:\n```\n{e}\n```")
    (out / "results.md").write_text("\n".join(md) + "\n")
    plots(study, rows, out)


def plots(study: Study, rows: list[dict], out: Path) -> None:
    """D against each parameter the study sweeps: ν, the phantom level, the method."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fem = [r for r in rows if r["method"] == "fem"]
    levels = {d.label: d.level for d in study.databases}

    def line_plot(name, xlabel, x_of, group_of, mine):
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for g in sorted({group_of(r) for r in mine}):
            pts = sorted((x_of(r), r["D_pred_true_mean"]) for r in mine if group_of(r) == g)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=g)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean D(predicted → true) (mm)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)

    if len(study.poisson) > 1 and fem:
        line_plot("D_vs_poisson.png", "Poisson ratio ν", lambda r: r["poisson"],
                  lambda r: f"{r['database']} reference {r['reference']}", fem)
    if len(study.databases) > 1 and all(levels.values()) and fem:
        line_plot("D_vs_level.png", "phantom icosphere level", lambda r: levels[r["database"]],
                  lambda r: f"reference {r['reference']} ν = {r['poisson']}", fem)
    if len(study.methods) > 1:
        groups = sorted({(r["database"], r["reference"]) for r in rows})
        names = list(study.methods)
        fig, ax = plt.subplots(figsize=(5.5, 3.5))
        width = 0.8 / max(1, len(groups))
        for i, g in enumerate(groups):
            ys = []
            for m in names:
                mine = [r for r in rows if (r["database"], r["reference"]) == g and r["method"] == m]
                # fem: the study's first ν
                ys.append(mine[0]["D_pred_true_mean"] if mine else float("nan"))
            ax.bar([k + i * width for k in range(len(names))], ys, width, label=f"{g[0]} {g[1]}")
        first = f" (ν = {study.poisson[0]})" if len(study.poisson) > 1 else ""
        ax.set_xticks([k + 0.4 - width / 2 for k in range(len(names))],
                      [m + first if m == "fem" else m for m in names])
        ax.set_ylabel("mean D(predicted → true) (mm)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "D_by_method.png", dpi=120)
        plt.close(fig)


def write_timings(nodes: list[Node], seconds: dict, wall: float, out: Path) -> None:
    """timings.csv: each node's command seconds (0: done before; empty: failed)."""
    with open(out / "timings.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["kind", "label", "seconds", "estimate_core_s"])
        for n in nodes:
            s = seconds.get(n.key)
            w.writerow([n.kind, n.label, "" if s is None else f"{s:.2f}", f"{n.cost:.1f}"])
        w.writerow(["wall", "", f"{wall:.2f}", ""])


if __name__ == "__main__":
    sys.exit("run it as: python -m study run S.toml --out DIR")
