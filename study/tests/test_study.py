"""The study runner on a real multi-process Dask cluster (issue 21).

A 3-subject level-4 phantom; the ν = 0.45 row equals `masque loo`'s summary;
a worker process killed while a task runs leaves the same results; a rerun
computes nothing; a bad study file exits 2 naming the problem.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from study import graph, spec
from study.__main__ import main
from study.run import run

ROOT = Path(__file__).resolve().parents[2]
MASQUE = os.environ.get("MASQUE", str(ROOT / "target" / "release" / "masque"))


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    if not Path(MASQUE).is_file():
        pytest.skip(f"no masque binary at {MASQUE} (cargo build --release)")
    d = tmp_path_factory.mktemp("db") / "db"
    subprocess.run([MASQUE, "phantom", "--subjects", "3", "--level", "4", "--out", str(d)],
                   check=True, capture_output=True)
    return d


def study_file(tmp, db, **extra):
    lines = [f'database = "{db}"', f'masque = "{MASQUE}"', "poisson = [0.3, 0.45]"]
    lines += [f"{k} = {v}" for k, v in extra.items()]
    p = tmp / "s.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_plan_counts_and_bad_files(tmp_path, db, capsys):
    s = spec.load(study_file(tmp_path, db))
    nodes = graph.build(s, tmp_path / "out")
    kinds = [n.kind for n in nodes]
    # 2 matchings (S00 onto S01, S02), a fold node of both folds per ν
    # (folds_per_node 5), a table per ν; one fold a node: 2 × 2 fold nodes,
    # each ν's after the first ν's (its skull matching).
    assert (kinds.count("match"), kinds.count("fold"), kinds.count("table")) == (2, 2, 2)
    one = graph.build(spec.load(study_file(tmp_path, db, folds_per_node=1)), tmp_path / "out")
    folds = [n for n in one if n.kind == "fold"]
    assert [n.label for n in folds] == ["S00_nu0.3_S01", "S00_nu0.3_S02", "S00_nu0.45_S01", "S00_nu0.45_S02"]
    assert folds[0].key in folds[2].deps and folds[1].key in folds[3].deps
    assert main(["plan", str(study_file(tmp_path, db))]) == 0
    assert "6 nodes" in capsys.readouterr().out
    (tmp_path / "typo.toml").write_text(f'database = "{db}"\npoison = [0.3]\n')
    assert main(["plan", str(tmp_path / "typo.toml")]) == 2
    assert "unknown key(s) poison" in capsys.readouterr().err
    bad = study_file(tmp_path, db).read_text().replace("[0.3, 0.45]", "[0.3, 0.5]")
    (tmp_path / "nu.toml").write_text(bad)
    assert main(["plan", str(tmp_path / "nu.toml")]) == 2
    assert "outside (-1, 0.5)" in capsys.readouterr().err


def test_a_killed_worker_changes_nothing(tmp_path, db):
    from distributed import Client, LocalCluster

    s = spec.load(study_file(tmp_path, db))
    clean = run(s, tmp_path / "clean", say=lambda _: None)
    direct = json.loads(subprocess.run(
        [MASQUE, "loo", "--db", str(db), "--out", str(tmp_path / "loo"), "--json"],
        check=True, capture_output=True, text=True).stdout)
    row = next(r for r in clean if r["poisson"] == 0.45)
    assert f"{row['D_pred_true_mean']:.4f}" == f"{direct['summary']['predicted_to_true']['mean']:.4f}"
    assert len(clean) == 2

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(cluster)
    pids = list(client.run(os.getpid).values())
    killed = []

    def kill_one():
        # Once a masque command runs under a worker, end that worker.
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            for pid in pids:
                children = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
                if children.strip():
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
            time.sleep(0.05)

    t = threading.Thread(target=kill_one)
    t.start()
    again = run(s, tmp_path / "killed", scheduler=cluster.scheduler_address, say=lambda _: None)
    t.join()
    client.close()
    cluster.close()
    assert killed, "no worker was running a task"
    assert again == clean
    # A rerun into the same folder: every node complete, nothing run.
    t0 = time.time()
    assert run(s, tmp_path / "killed", say=lambda _: None) == clean
    assert time.time() - t0 < 30


def test_a_failing_node_stops_only_what_depends_on_it(tmp_path, db):
    # A masque that fails on one fold at the second ν (bad data there):
    # that fold and its table fail, reported with the command and its
    # stderr; the first ν's row is still made. (A fold failing at the first
    # ν would also stop its later ν's: they read its skull matching.)
    fake = tmp_path / "masque"
    fake.write_text(
        "#!/bin/sh\n"
        'case "$*" in *"--subjects S02 --poisson 0.45 "*) '
        'echo "error: S02/face.stl: truncated" >&2; exit 2;; esac\n'
        f'exec "{MASQUE}" "$@"\n'
    )
    fake.chmod(0o755)
    p = study_file(tmp_path, db, folds_per_node=1).read_text().replace(f'masque = "{MASQUE}"', f'masque = "{fake}"')
    (tmp_path / "s.toml").write_text(p)
    s = spec.load(tmp_path / "s.toml")
    lines = []
    rows = run(s, tmp_path / "out", say=lines.append)
    assert [r["poisson"] for r in rows] == [0.3]
    md = (tmp_path / "out" / "results.md").read_text()
    assert "FAILED fold S00_nu0.45_S02" in md and "S02/face.stl: truncated" in md, md
    assert "--subjects S02 --poisson 0.45" in md and "FAILED table S00_nu0.45" in md
    assert any("2 failed" in line for line in lines), lines
    # From the command line: the same failures, exit 1 (the finished nodes reused).
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--scheduler", "serial"]) == 1
    assert "not run: it depends on fold_S00_nu0.45_S02" in (tmp_path / "out" / "results.md").read_text()


def test_a_phantom_study_serial_with_the_dowel_methods(tmp_path):
    # The study makes its database (masque phantom), runs one node after
    # another (the serial baseline), and its rows equal masque loo's, FEM
    # and RBF; a rerun computes nothing.
    if not Path(MASQUE).is_file():
        pytest.skip(f"no masque binary at {MASQUE} (cargo build --release)")
    p = tmp_path / "s.toml"
    p.write_text(f'masque = "{MASQUE}"\nmethods = ["fem", "rbf"]\n'
                 "[phantom]\nsubjects = 3\nlevels = [3]\n")
    s = spec.load(p)
    assert [n.kind for n in graph.build(s, tmp_path / "out")].count("phantom") == 1
    rows = run(s, tmp_path / "out", scheduler="serial", say=lambda _: None)
    assert [(r["method"], r["folds"]) for r in rows] == [("fem", 2), ("rbf", 2)]
    (db,) = (tmp_path / "out" / "units").glob("phantom_*/db")
    loo = lambda *extra: json.loads(subprocess.run(  # noqa: E731
        [MASQUE, "loo", "--db", str(db), "--out", str(tmp_path / f"loo{len(extra)}"), "--json", *extra],
        check=True, capture_output=True, text=True).stdout)
    fem, rbf = loo(), loo("--method", "rbf")
    assert rows[0]["D_pred_true_mean"] == fem["summary"]["predicted_to_true"]["mean"]
    assert rows[1]["D_pred_true_mean"] == rbf["summary"][0]["mean"]
    lines = []
    assert run(s, tmp_path / "out", scheduler="serial", say=lines.append) == rows
    assert sum("done before" in line for line in lines) == 6, lines
    timings = (tmp_path / "out" / "timings.csv").read_text()
    assert timings.startswith("kind,label,seconds") and "phantom,level3,0.00" in timings


def test_bad_phantom_and_method_keys(tmp_path, capsys):
    for body, said in [
        ("[phantom]\nsubjects = 3\nlevels = [9]\n", "outside 3..6"),
        ("[phantom]\nsubjects = 3\nlevels = [2, 3]\n", "too coarse"),
        ("folds_per_node = 0\n[phantom]\nsubjects = 3\n", "`folds_per_node` 0 outside 1..10000"),
        ('[phantom]\nsubjects = 3\nmethods = ["rbf"]\n', "put the study's keys above"),
        ('methods = ["tps"]\n[phantom]\nsubjects = 3\n', "unknown method(s) tps"),
        ('database = "x"\n[phantom]\nsubjects = 3\n', "not both or neither"),
        ('references = ["S07"]\n[phantom]\nsubjects = 3\n', "names S07"),
    ]:
        (tmp_path / "s.toml").write_text(f'masque = "{sys.executable}"\n' + body)
        assert main(["plan", str(tmp_path / "s.toml")]) == 2, body
        assert said in capsys.readouterr().err, body


def test_a_batch_job_script(tmp_path, capsys):
    # --scheduler slurm: each batch job one worker of --threads-per-worker
    # tasks; the script is printed, nothing submitted. Without memory the
    # refusal says where to give it.
    pytest.importorskip("dask_jobqueue")
    (tmp_path / "s.toml").write_text(f'masque = "{sys.executable}"\n[phantom]\nsubjects = 3\n')
    args = ["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--scheduler", "slurm",
            "--threads-per-worker", "2", "--print-job-script"]
    assert main(args + ["--job-memory", "8GB", "--job-walltime", "02:00:00"]) == 0
    script = capsys.readouterr().out
    assert "#SBATCH --cpus-per-task=2" in script and "#SBATCH -t 02:00:00" in script, script
    assert "--nthreads 2" in script
    # Two tasks of 4 threads: 8 cores asked, 2 task slots.
    assert main(args + ["--job-memory", "8GB", "--masque-threads", "4"]) == 0
    script = capsys.readouterr().out
    assert "#SBATCH --cpus-per-task=8" in script and "--nthreads 2" in script, script
    assert main(args) == 2
    assert "--job-memory" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_database_made_again_at_the_same_path_is_run_again(tmp_path):
    # A node done on the old database is not reused for the new one (the
    # study's output keys are paths; its stamps hold the inputs' sizes and
    # times), and the new rows equal masque loo's on the new database.
    if not Path(MASQUE).is_file():
        pytest.skip(f"no masque binary at {MASQUE} (cargo build --release)")
    db = tmp_path / "db"
    make = lambda seed: subprocess.run(  # noqa: E731
        [MASQUE, "phantom", "--subjects", "3", "--level", "3", "--seed", str(seed), "--out", str(db)],
        check=True, capture_output=True)
    make(1)
    p = tmp_path / "s.toml"
    p.write_text(f'database = "db"\nmasque = "{MASQUE}"\n')
    s = spec.load(p)
    first = run(s, tmp_path / "out", scheduler="serial", say=lambda _: None)
    make(5)
    lines = []
    again = run(s, tmp_path / "out", scheduler="serial", say=lines.append)
    assert not any("done before" in line for line in lines), lines
    direct = json.loads(subprocess.run(
        [MASQUE, "loo", "--db", str(db), "--out", str(tmp_path / "loo"), "--json"],
        check=True, capture_output=True, text=True).stdout)
    assert again[0]["D_pred_true_mean"] == direct["summary"]["predicted_to_true"]["mean"]
    assert again[0]["D_pred_true_mean"] != first[0]["D_pred_true_mean"]


def test_a_study_beyond_the_memory_is_refused_before_it_starts(tmp_path, db, capsys, monkeypatch):
    from study import memory

    s = study_file(tmp_path, db)
    # masque's own figure for one command (on the level-4 mask, 186 MiB:
    # its factor's 42 MiB x 1.8, the grid, the process): two at once need
    # more than half of 500 MiB, one does not.
    monkeypatch.setenv("MASQUE_MEMORY", "500M")
    out = tmp_path / "out"
    assert main(["run", str(s), "--out", str(out), "--workers", "2", "--masque-threads", "1"]) == 2
    err = capsys.readouterr().err
    assert "2 masque command(s) at once on this machine" in err and "28308-tet mask" in err, err
    assert "more than half of the 500 MiB there: give fewer --workers" in err, err
    assert not out.exists()
    # One at a time fits; a worker of a running scheduler is held to its own limit.
    need, what, have = memory.command_peak(spec.load(s), 1)
    assert 0.1 * 2**30 < need < 0.2 * 2**30 and have == 500 * 2**20
    memory.check_local(spec.load(s), 1, 1, 1)

    class Client:
        def __init__(self, limit):
            self.limit = limit

        def scheduler_info(self):
            return {"workers": {"tcp://w:1": {"nthreads": 2, "memory_limit": self.limit}}}

    memory.check_workers(spec.load(s), Client(2**30), 1)
    with pytest.raises(memory.MemoryRefused, match="in worker tcp://w:1"):
        memory.check_workers(spec.load(s), Client(400 * 2**20), 1)
    # serial: one command at a time, checked too (a limit below one command).
    monkeypatch.setenv("MASQUE_MEMORY", "200M")
    assert main(["run", str(s), "--out", str(out), "--scheduler", "serial"]) == 2
    err = capsys.readouterr().err
    assert "1 masque command(s) at once" in err and "give fewer" not in err, err
    assert not out.exists()
    # A phantom the study makes is measured on a two-subject one of its level.
    ph = tmp_path / "ph.toml"
    ph.write_text(f'masque = "{MASQUE}"\nreferences = ["S01"]\n[phantom]\nsubjects = 4\nlevels = [3]\n')
    monkeypatch.delenv("MASQUE_MEMORY")
    need3, what3, _ = memory.command_peak(spec.load(ph), 2)
    assert "reference S00" in what3 and "6990-tet mask" in what3 and 80 * 2**20 < need3 < need, what3


def test_a_matching_options_sweep_shares_masques_cache(tmp_path, db):
    # Two template-matching iteration limits: their own match nodes and rows;
    # `masque loo` with the same option finds every unit in the study's cache
    # and prints the same figures; a typo'd value is refused.
    p = study_file(tmp_path, db).read_text().replace("poisson = [0.3, 0.45]", "poisson = [0.45]")
    (tmp_path / "m.toml").write_text(p + "match_iterations = [4, 30]\n")
    s = spec.load(tmp_path / "m.toml")
    nodes = graph.build(s, tmp_path / "out")
    assert [n.label for n in nodes if n.kind == "table"] == ["S00_it4_nu0.45", "S00_it30_nu0.45"]
    rows = run(s, tmp_path / "out", scheduler="serial", say=lambda _: None)
    assert [(r["match_iterations"], r["match_divisions"]) for r in rows] == [(4, ""), (30, "")]
    assert rows[0]["D_pred_true_mean"] != rows[1]["D_pred_true_mean"]
    r = json.loads(subprocess.run(
        [MASQUE, "loo", "--db", str(db), "--out", str(tmp_path / "loo"), "--json", "--match-iterations",
         "30", "--subjects", "S01,S02", "--cache", str(tmp_path / "out" / "cache")], check=True, capture_output=True, text=True).stdout)
    assert r["units_computed"] == 0 and r["summary"]["predicted_to_true"]["mean"] == rows[1]["D_pred_true_mean"]
    md = (tmp_path / "out" / "results.md").read_text()
    assert "| matching iterations |" in md and (tmp_path / "out" / "D_vs_match_iterations.png").is_file()
    (tmp_path / "bad.toml").write_text(p + "match_iterations = [0]\n")
    with pytest.raises(spec.StudyError, match="`match_iterations` .0. outside 1..100000"):
        spec.load(tmp_path / "bad.toml")


def test_a_scheduler_that_cannot_be_reached(tmp_path, db, capsys):
    # Exit 2 within 30 s naming the address; the folder made for the run removed.
    t0 = time.time()
    out = tmp_path / "out"
    assert main(["run", str(study_file(tmp_path, db)), "--out", str(out), "--scheduler",
                 "tcp://127.0.0.1:8799"]) == 2
    assert time.time() - t0 < 30
    assert "tcp://127.0.0.1:8799: no Dask scheduler answers there" in capsys.readouterr().err
    assert not out.exists()
