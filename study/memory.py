"""The study's memory, checked before any node runs (issue 22).

masque knows what one of its commands holds at once (``masque loo
--footprint``: the reference mask's Cholesky factor, from its symbolic
analysis, times the measured overhead, per unit at once; see
``src/craniofacial/footprint.rs``), and each command refuses work beyond
half the memory it sees. But a study runs several commands at once on one
machine, each of which sees the whole machine: so the driver adds them up.
A study is refused (exit 2, with the figure) when the commands that run at
once on one machine — or in one Dask worker — would need more than half of
what it has:

- ``local`` (and ``serial``, one at a time): tasks at once (workers × threads per worker) × one command's
  peak, against half the memory masque sees available here now (the
  least of MemAvailable, the job's cgroup and ``MASQUE_MEMORY``);
- a batch system (``--scheduler slurm`` …): threads per job × one command's
  peak, against the job's ``--job-memory`` (when given);
- a scheduler's address: each worker's threads × one command's peak,
  against the worker's ``memory_limit`` (when it has one).

The figure is masque's own, for each (database, reference) of the study,
with one unit per thread of the command (at most 4, at most the study's
subjects less one); a database the study makes (``phantom``) is measured on
a two-subject phantom of its level made for the purpose in a temporary
folder (its S00, plus 10 % for the other subjects' masks). A study whose nodes are all done is not checked.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

from .spec import Study


class MemoryRefused(Exception):
    """The study would not fit: the message gives the figures."""


def _masque(masque: str, args: list[str], threads: int | None) -> str:
    env = dict(os.environ)
    if threads:
        env["RAYON_NUM_THREADS"] = str(threads)
    r = subprocess.run([masque, *args], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise MemoryRefused(f"`masque {' '.join(args)}` failed: {r.stderr.strip()[-400:]}")
    return r.stdout


def footprint(masque: str, db: Path, reference: str, threads: int | None,
              extra: tuple[str, ...] = ()) -> dict:
    """masque's estimate for one leave-one-out command on ``db`` (``extra``:
    its matching options, whose grid it counts)."""
    return json.loads(_masque(masque, ["loo", "--db", str(db), "--reference", reference,
                                       "--footprint", *extra], threads))


def cores() -> int:
    """The cores this process may run on (what rayon's default counts)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def one_command(f: dict, threads: int | None, units: int) -> int:
    """One command's peak from masque's figures: the process, and one unit
    per thread (at most masque's cap, at most ``units``: the study's own
    database size, not the one measured)."""
    process = f["peak_bytes"] - f["units_at_once"] * f["unit_bytes"]
    at_once = max(1, min(threads or cores(), f["units_cap"], units))
    return process + at_once * f["unit_bytes"]


def command_peak(study: Study, threads: int | None, out: Path | None = None) -> tuple[int, str, int | None]:
    """The largest peak of one of the study's commands, bytes; what it is;
    and the memory masque sees available here (MemAvailable, the job's
    cgroup, MASQUE_MEMORY), bytes or None. A phantom the study has made
    already (under ``out``) is measured itself."""
    from .graph import output_of, phantom_node

    best, what, have = 0, "", None
    if "fem" not in study.methods:
        return best, what, have
    units = max(len(study.subjects) - 1, 1)
    # The finest grid the study asks for (the others are smaller).
    divisions = max((v for m in study.matchings for k, v in m if k == "match_divisions"), default=None)
    extra = ("--match-divisions", str(divisions)) if divisions else ()
    with tempfile.TemporaryDirectory(prefix="study-footprint-") as tmp:
        for d in study.databases:
            made = out and d.path is None and output_of(phantom_node(d), out)
            if d.path is not None:
                db, refs, margin = d.path, list(study.references), 1.0
            elif made and (made / "db.toml").is_file():
                db, refs, margin = made, list(study.references), 1.0
            else:
                # Two subjects of the study's level (a leave-one-out needs
                # two), S00 measured for every reference: the phantom's masks
                # of one level differ by a few per cent (level 5, S00-S03:
                # factors of 47.3M-50.3M entries), so 10 % is added.
                db, refs, margin = Path(tmp) / f"level{d.level}", ["S00"], 1.1
                _masque(study.masque, ["phantom", "--subjects", "2", "--level", str(d.level),
                                       "--seed", str(d.seed), "--out", str(db)], threads)
            for r in refs:
                f = footprint(study.masque, db, r, threads, extra)
                have = f["available_bytes"]
                peak = int(margin * one_command(f, threads, units))
                if peak > best:
                    best = peak
                    what = f"{d.label}, reference {r}: the Cholesky factor of a {f['tets']}-tet mask"
    return best, what, have


def human(b: float) -> str:
    """Bytes for a message: GiB from 1 GiB up, MiB below (as masque writes them)."""
    return f"{b / 2**30:.1f} GiB" if b >= 2**30 else f"{b / 2**20:.0f} MiB"


def refuse_beyond(need_each: int, what: str, at_once: int, where: str, have: int | None, advice: str):
    """Raise when ``at_once`` commands of ``need_each`` bytes need more than
    half of ``have``; the advice (fewer at once) only where one would fit."""
    if have and at_once * need_each > have / 2:
        fewer = f"{advice}; or " if at_once > 1 and need_each <= have / 2 else ""
        raise MemoryRefused(
            f"{at_once} masque command(s) at once {where}, each up to {human(need_each)} ({what}), "
            f"need {human(at_once * need_each)}, more than half of the {human(have)} there: {fewer}use a "
            "machine (or job) with more memory, or a coarser phantom level")


def check_local(study: Study, workers: int, threads: int, per_task: int | None,
                out: Path | None = None) -> None:
    need, what, have = command_peak(study, per_task, out)
    refuse_beyond(need, what, workers * threads, "on this machine", have,
                  "give fewer --workers or --threads-per-worker")


def check_job(study: Study, threads: int, per_task: int | None, job_memory: str | None,
              out: Path | None = None) -> None:
    if not job_memory:
        return
    from dask.utils import parse_bytes

    need, what, _ = command_peak(study, per_task, out)
    refuse_beyond(need, what, threads, "in each batch job", parse_bytes(job_memory),
                  "give a larger --job-memory or fewer --threads-per-worker")


def check_workers(study: Study, client, per_task: int | None, out: Path | None = None) -> None:
    """Each worker of a running scheduler against its own memory_limit."""
    workers = client.scheduler_info().get("workers", {})
    limited = [(w, i["nthreads"], i.get("memory_limit")) for w, i in workers.items() if i.get("memory_limit")]
    if not limited:
        return
    need, what, _ = command_peak(study, per_task, out)
    for w, nthreads, limit in limited:
        refuse_beyond(need, what, nthreads, f"in worker {w}", limit,
                      "start the workers with a larger --memory-limit or fewer --nthreads")
