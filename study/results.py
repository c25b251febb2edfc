"""A study's results: the table of its loo.json summaries, a plot per swept
parameter, and each node's seconds."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .graph import Node, output_of
from .spec import MATCHING, Study

COLUMNS = ["database", "reference", "method", "poisson", *MATCHING, "folds", "D_pred_true_mean",
           "D_pred_true_max", "transported_mean", "rank_one"]
PLOTS = ("D_vs_poisson.png", "D_vs_level.png", "D_by_method.png",
         *(f"D_vs_{k}.png" for k in MATCHING))


class Rows(list):
    """The results rows, and the nodes that failed (``failed``: pairs of a
    node and its error)."""

    failed: list = []


def results(study: Study, nodes: list[Node], out: Path) -> list[dict]:
    """One row per (database, reference, method, Poisson ratio): the
    summary of its loo.json."""
    rows = []
    for n in nodes:
        report = output_of(n, out) / "loo.json"
        if n.kind not in ("table", "dowel") or not report.is_file():
            continue
        r = json.loads(report.read_text())
        common = {"database": n.database, "reference": r["reference"],
                  **{k: dict(n.matching).get(k, "") for k in MATCHING}}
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
    """results.csv, results.md, and a plot per swept parameter (an earlier
    run's plots removed first: a plot not made now must not stay)."""
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    names = {"poisson": "ν", "match_iterations": "matching iterations",
             "match_divisions": "matching grid divisions", "D_pred_true_mean": "D(pred→true) mean (mm)",
             "D_pred_true_max": "max (mm)", "transported_mean": "transported mean (mm)",
             "rank_one": "rank one"}
    md = ["| " + " | ".join(names.get(c, c) for c in COLUMNS) + " |",
          "|" + "---|" * len(COLUMNS)]

    def cell(c, v):
        return f"{v:.4f}" if isinstance(v, float) and c != "poisson" else str(v)
    for r in rows:
        md.append("| " + " | ".join(cell(c, r[c]) for c in COLUMNS) + " |")
    for n, e in failed:
        md.append(f"\nFAILED {n.kind} {n.label}:\n```\n{e}\n```")
    (out / "results.md").write_text("\n".join(md) + "\n")
    for name in PLOTS:
        (out / name).unlink(missing_ok=True)
    if rows:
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

    def line_plot(name, xlabel, x_of, group_of, mine, xticks=None):
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for g in sorted({group_of(r) for r in mine}):
            pts = sorted((x_of(r), r["D_pred_true_mean"]) for r in mine if group_of(r) == g)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=g)
        if xticks:
            ax.set_xticks(xticks)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean D(predicted → true) (mm)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)

    def matching(r):
        return "".join(f" {k[6:]} {r[k]}" for k in MATCHING if r[k] != "")

    if len(study.poisson) > 1 and fem:
        line_plot("D_vs_poisson.png", "Poisson ratio ν", lambda r: r["poisson"],
                  lambda r: f"{r['database']} reference {r['reference']}{matching(r)}", fem)
    for k in MATCHING:
        if len({r[k] for r in fem}) > 1:
            line_plot(f"D_vs_{k}.png", f"template matching {k[6:]}", lambda r, k=k: r[k],
                      lambda r, k=k: f"{r['database']} reference {r['reference']} ν = {r['poisson']}"
                      + "".join(f" {j[6:]} {r[j]}" for j in MATCHING if j != k and r[j] != ""), fem)
    if len(study.databases) > 1 and all(levels.values()):
        line_plot("D_vs_level.png", "phantom icosphere level", lambda r: levels[r["database"]],
                  lambda r: f"reference {r['reference']} {r['method']}"
                  + (f" ν = {r['poisson']}{matching(r)}" if r["method"] == "fem" else ""),
                  rows, xticks=sorted(levels.values()))
    if len(study.methods) > 1:
        by_method(study, rows, out, plt)


def by_method(study: Study, rows: list[dict], out: Path, plt) -> None:
    """A bar per method and (database, reference); FEM at the study's first
    ν and first matching set."""
    groups = sorted({(r["database"], r["reference"]) for r in rows})
    nu0 = study.poisson[0]
    first_set = dict(study.matchings[0])
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    width = 0.8 / max(1, len(groups))
    for i, g in enumerate(groups):
        ys = []
        for m in study.methods:
            mine = [r for r in rows if (r["database"], r["reference"]) == g and r["method"] == m
                    and (m != "fem" or (r["poisson"] == nu0
                                        and all(r[k] == first_set.get(k, "") for k in MATCHING)))]
            ys.append(mine[0]["D_pred_true_mean"] if mine else float("nan"))
        ax.bar([k + i * width for k in range(len(study.methods))], ys, width, label=f"{g[0]} {g[1]}")
    first = f" (ν = {nu0})" if len(study.poisson) > 1 else ""
    ax.set_xticks([k + 0.4 - width / 2 for k in range(len(study.methods))],
                  [m + first if m == "fem" else m for m in study.methods])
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
