"""Run a study's graph on Dask distributed and gather its results table."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

from .graph import Node, build
from .spec import Study


class TaskFailed(Exception):
    """A node's command failed: its command line and stderr."""


def output_of(node: Node, out: Path) -> Path:
    """Where a node writes: a templates file, or a loo folder."""
    folder = out / "units" / node.key
    return folder / "templates.vtu" if node.kind == "match" else folder / "loo"


def done(node: Node, out: Path) -> bool:
    """A node's output is complete (masque writes its marker last)."""
    o = output_of(node, out)
    marker = Path(str(o) + ".index.json") if node.kind == "match" else o / "loo.json"
    return marker.is_file()


def execute(masque: str, node: Node, out: str, *deps) -> str:
    """One node: its masque command (skipped when its output is complete)."""
    out = Path(out)
    if done(node, out):
        return node.key
    target = output_of(node, out)
    target.parent.mkdir(parents=True, exist_ok=True)
    cmd = [masque, *node.args, "--out", str(target)]
    if node.kind != "match":
        cmd.append("--force")  # a folder left by a killed attempt
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise TaskFailed(f"{' '.join(cmd)}\nexit {p.returncode}\n{p.stderr.strip()}")
    return node.key


def connect(scheduler: str, workers: int, threads: int):
    """A Dask client: a LocalCluster of worker processes, or a scheduler's address."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                               dashboard_address=":0")
        return Client(cluster)
    return Client(scheduler)


def run(study: Study, out: Path, scheduler: str = "local", workers: int = 2, threads: int = 1,
        say=print) -> list[dict]:
    """Every node, each after its dependencies; a failed node is reported
    with its command and stderr and stops only what depends on it. Returns
    the results rows."""
    from distributed import as_completed

    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    nodes = build(study, out)
    client = connect(scheduler, workers, threads)
    say(f"dashboard: {client.dashboard_link}")
    t0 = time.time()
    futures, by_future = {}, {}
    for n in nodes:
        deps = [futures[d] for d in n.deps]
        f = client.submit(execute, study.masque, n, str(out), *deps, key=n.key, retries=2, pure=False)
        futures[n.key] = f
        by_future[f.key] = n
    failed = []
    finished = 0
    for f in as_completed(list(futures.values())):
        n = by_future[f.key]
        try:
            f.result()
            finished += 1
            say(f"[{finished + len(failed)}/{len(nodes)}] {n.kind} {n.label} ({time.time() - t0:.0f} s)")
        except Exception as e:  # noqa: BLE001 - reported, the others go on
            failed.append((n, e))
            say(f"[{finished + len(failed)}/{len(nodes)}] FAILED {n.kind} {n.label}: {e}")
    client.close()
    rows = results(study, nodes, out)
    write_results(rows, out, failed)
    say(f"{finished} of {len(nodes)} nodes done, {len(failed)} failed, {time.time() - t0:.1f} s; "
        f"results in {out / 'results.md'}")
    return rows


def results(study: Study, nodes: list[Node], out: Path) -> list[dict]:
    """One row per (reference, Poisson ratio): its loo.json's summary."""
    rows = []
    for n in nodes:
        report = output_of(n, out) / "loo.json"
        if n.kind != "table" or not report.is_file():
            continue
        r = json.loads(report.read_text())
        s = r["summary"]
        rows.append({
            "reference": r["reference"],
            "poisson": r["poisson"],
            "folds": s["folds"],
            "D_pred_true_mean": s["predicted_to_true"]["mean"],
            "D_pred_true_max": s["predicted_to_true"]["max"],
            "transported_mean": s["transported"]["mean"],
            "rank_one": s["rank_one"],
        })
    return rows


def write_results(rows: list[dict], out: Path, failed) -> None:
    """results.csv, results.md and a plot of D against ν per reference."""
    cols = ["reference", "poisson", "folds", "D_pred_true_mean", "D_pred_true_max",
            "transported_mean", "rank_one"]
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    md = ["| reference | ν | folds | D(pred→true) mean (mm) | max (mm) | transported mean (mm) | rank one |",
          "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['reference']} | {r['poisson']} | {r['folds']} | {r['D_pred_true_mean']:.4f} | "
                  f"{r['D_pred_true_max']:.4f} | {r['transported_mean']:.4f} | {r['rank_one']} |")
    for n, e in failed:
        md.append(f"\nFAILED {n.kind} {n.label}:\n```\n{e}\n```")
    (out / "results.md").write_text("\n".join(md) + "\n")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for ref in sorted({r["reference"] for r in rows}):
        mine = sorted((r["poisson"], r["D_pred_true_mean"]) for r in rows if r["reference"] == ref)
        ax.plot([m[0] for m in mine], [m[1] for m in mine], "o-", label=f"reference {ref}")
    ax.set_xlabel("Poisson ratio ν")
    ax.set_ylabel("mean D(predicted → true) (mm)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "D_vs_poisson.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit("run it as: python -m study run S.toml --out DIR")
