"""Leave-one-out face reconstruction on the phantom database (seed 001 §5,
Table 1), at one or more mesh levels: writes the database(s) with
`masque phantom`, runs `masque loo` (resuming from its cache when rerun),
and prints the summary table per level and the seed's Table 1 inequalities.

    python3 validation/loo_phantom.py                    # 26 subjects, level 5
    python3 validation/loo_phantom.py --levels 4 5       # the level 4 vs 5 table
    python3 validation/loo_phantom.py --subjects 6 --levels 4   # a quick look

Exit 1 when a target is missed: every fold's transported faces closer than
the database faces (row 3 < row 2 on average), D(pred, true) below every
database face's (row 2 min) in ≥ 90 % of the folds, rank 1 in ≥ 80 %.
Outputs under validation/out/loo_phantom/.
"""
import argparse
import json
import sys
import time

from common import outdir, run_masque


def level_run(n, level, base):
    db = base / f"db{n}_l{level}"
    out = base / f"loo{n}_l{level}"
    if not (db / "db.toml").exists():
        t = time.time()
        run_masque("phantom", "--subjects", n, "--level", level, "--out", db, "--force")
        print(f"  level {level}: database of {n} written in {time.time() - t:.0f} s", file=sys.stderr)
    t = time.time()
    rep = run_masque("loo", "--db", db, "--out", out, "--json", json_out=True)
    rep["wall_s"] = time.time() - t
    return rep


def row(name, *cells):
    return "| " + name + " | " + " | ".join(cells) + " |"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=26)
    ap.add_argument("--levels", type=int, nargs="+", default=[5])
    a = ap.parse_args()
    base = outdir("loo_phantom")
    reps = {lv: level_run(a.subjects, lv, base) for lv in a.levels}
    hdr = row("", *[f"level {lv}" for lv in a.levels])
    lines = [hdr, "|" + "---|" * (len(a.levels) + 1)]
    f = lambda x: f"{x:.2f}"
    def stat(s):
        return f"{s['mean']:.2f} ({s['min']:.2f}–{s['max']:.2f})"
    S = {lv: r["summary"] for lv, r in reps.items()}
    k = lambda lv: S[lv]["folds"]
    lines += [
        row("folds (reference excluded)", *[str(k(lv)) for lv in a.levels]),
        row("row 2: D(F_i, F_k) mean", *[f(S[lv]["faces"]["mean"]) for lv in a.levels]),
        row("row 3: D(transported, F_k) mean", *[f(S[lv]["transported"]["mean"]) for lv in a.levels]),
        row("D(pred → true) mean (min–max)", *[stat(S[lv]["predicted_to_true"]) for lv in a.levels]),
        row("D(pred, true) < min row 2", *[f"{S[lv]['closer_than_every_database_face']}/{k(lv)}" for lv in a.levels]),
        row("seed criterion (row 4)", *[f"{S[lv]['nearer_than_every_database_face']}/{k(lv)}" for lv in a.levels]),
        row("rank 1", *[f"{S[lv]['rank_one']}/{k(lv)}" for lv in a.levels]),
        row("every face closer", *[f"{S[lv]['every_face_closer']}/{k(lv)}" for lv in a.levels]),
        row("ROI mean |e| (mm)", *[stat(S[lv]["region_of_interest_mean_abs"]) for lv in a.levels]),
        row("ROI within 2.5 mm", *[f"{100 * S[lv]['region_of_interest_within_2_5mm']['mean']:.1f} %" for lv in a.levels]),
        row("tissue floor (mm)", *[stat(S[lv]["tissue_floor"]) if S[lv].get("tissue_floor") else "–" for lv in a.levels]),
        row("inverted tets (all transports)", *[str(sum(fo["inverted"] for fo in reps[lv]["folds"])) for lv in a.levels]),
        row("time (s): total", *[f"{reps[lv]['timings']['total_s']:.0f}" for lv in a.levels]),
        row("  matchings / skulls / transports / measures", *[
            "{matchings_s:.0f} / {skull_matchings_s:.0f} / {transports_s:.0f} / {measures_s:.0f}".format(**reps[lv]["timings"])
            for lv in a.levels]),
        row("units reused / computed", *[f"{reps[lv]['units_reused']} / {reps[lv]['units_computed']}" for lv in a.levels]),
    ]
    print("\n".join(lines))
    (base / "table.md").write_text("\n".join(lines) + "\n")
    missed = []
    for lv in a.levels:
        s = S[lv]
        if not s["transported"]["mean"] < s["faces"]["mean"]:
            missed.append(f"level {lv}: row 3 ≥ row 2")
        if s["closer_than_every_database_face"] < 0.9 * k(lv):
            missed.append(f"level {lv}: D(pred, true) < min row 2 in {s['closer_than_every_database_face']}/{k(lv)}")
        if s["rank_one"] < 0.8 * k(lv):
            missed.append(f"level {lv}: rank 1 in {s['rank_one']}/{k(lv)}")
    if missed:
        print("MISSED: " + "; ".join(missed))
        sys.exit(1)
    print("targets met")


if __name__ == "__main__":
    main()
