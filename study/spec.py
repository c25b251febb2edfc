"""The study file (TOML): what to sweep, checked before anything runs."""

from __future__ import annotations

import dataclasses
import os
import shutil
import tomllib
from pathlib import Path

KEYS = {"database", "phantom", "references", "poisson", "methods", "folds", "folds_per_node", "masque",
        "match_iterations", "match_divisions"}

# The template matchings' options a study sweeps: study key -> masque option
# (`masque templates`, `loo` and `reconstruct` take the same), and its range.
MATCHING = {"match_iterations": ("--match-iterations", 1, 100_000),
            "match_divisions": ("--match-divisions", 20, 1000)}
PHANTOM_KEYS = {"subjects", "levels", "seed"}
# masque loo --method: seed 001's transport and seed 002's dowel methods.
METHODS = ("fem", "mls-rigid", "mls-affine", "rbf")


class StudyError(Exception):
    """A bad study file: the message names the file and the problem."""


@dataclasses.dataclass(frozen=True)
class Database:
    """One database of the study: a folder given, or one `masque phantom`
    makes (``level`` set; ``path`` is None until the graph places it)."""

    label: str
    subjects: tuple[str, ...]
    path: Path | None = None
    level: int | None = None
    seed: int = 1


@dataclasses.dataclass(frozen=True)
class Study:
    path: Path
    databases: tuple[Database, ...]
    references: tuple[str, ...]
    poisson: tuple[float, ...]
    methods: tuple[str, ...]
    folds: tuple[str, ...] | None
    masque: str
    # Folds per `fold` node: one process factorises each template's
    # stiffness once for all its folds, so fewer, larger nodes cost less in
    # all and more, smaller ones spread wider.
    folds_per_node: int = 5
    # Things the study file says that do nothing (printed, not refused).
    warnings: tuple[str, ...] = ()
    # The template matchings' option sets swept (every combination of the
    # study's match_* lists; one empty set: masque's defaults).
    matchings: tuple[tuple[tuple[str, int], ...], ...] = ((),)

    @property
    def subjects(self) -> tuple[str, ...]:
        """The subject ids (every database of a study has the same)."""
        return self.databases[0].subjects

    def folds_for(self, reference: str) -> tuple[str, ...]:
        """The folds of one reference: the given ones, or every other subject."""
        folds = self.folds if self.folds is not None else self.subjects
        return tuple(s for s in folds if s != reference)


def subjects_of(database: Path) -> tuple[str, ...]:
    """The subject ids of a masque database (its db.toml)."""
    with open(database / "db.toml", "rb") as f:
        db = tomllib.load(f)
    return tuple(s["id"] for s in db.get("subject", []))


def find_masque(given: str | None) -> str:
    """The masque binary: the study's `masque` (a path, relative to the
    study file, or a name on PATH), $MASQUE, or `masque` on PATH."""
    exe = given or os.environ.get("MASQUE") or shutil.which("masque")
    if not exe or not (shutil.which(exe) or Path(exe).is_file()):
        raise StudyError(
            f"no masque binary ({exe or 'not on PATH'}): set `masque = \"path\"` in the study, "
            "or $MASQUE, or build it (cargo build --release)"
        )
    return str(Path(exe).resolve()) if Path(exe).is_file() else exe


def _int_list(path: Path, key: str, value, low: int, high: int, one: bool = False) -> tuple[int, ...]:
    """Integers in low..high: a non-empty list, or with ``one`` a single one."""
    values = [value] if one else value
    if not isinstance(values, list) or not values or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in values
    ):
        raise StudyError(f"{path}: `{key}` must be " + ("an integer" if one else "a non-empty list of integers"))
    bad = [v for v in values if not low <= v <= high]
    if bad:
        shown = bad[0] if one else bad
        raise StudyError(f"{path}: `{key}` {shown} outside {low}..{high}")
    if len(set(values)) != len(values):
        raise StudyError(f"{path}: `{key}` lists a value twice")
    return tuple(values)


def databases(path: Path, raw: dict) -> tuple[Database, ...]:
    """The given database, or the phantom databases the study makes (one
    per level)."""
    if ("database" in raw) == ("phantom" in raw):
        raise StudyError(f"{path}: give either `database` (a masque database folder) or a "
                         "[phantom] table (subjects, levels, seed), not both or neither")
    if "database" in raw:
        database = (path.parent / raw["database"]).resolve()
        if not (database / "db.toml").is_file():
            raise StudyError(f"{path}: database {database} has no db.toml")
        return (Database(label=database.name, subjects=subjects_of(database), path=database,
                         level=level_of(database)),)
    p = raw["phantom"]
    if not isinstance(p, dict):
        raise StudyError(f"{path}: `phantom` must be a table: [phantom] subjects = 26, levels = [4]")
    unknown = sorted(set(p) - PHANTOM_KEYS)
    if unknown:
        hint = ""
        if set(unknown) & KEYS:
            hint = ("; in TOML every key after [phantom] belongs to it: put the study's keys "
                    "above the [phantom] table")
        raise StudyError(f"{path}: unknown key(s) phantom.{', phantom.'.join(unknown)} "
                         f"(known: {', '.join(sorted(PHANTOM_KEYS))}){hint}")
    (n,) = _int_list(path, "phantom.subjects", p.get("subjects", 26), 3, 999, one=True)
    levels = p.get("levels", [4])
    if isinstance(levels, list) and 2 in levels:
        raise StudyError(f"{path}: `phantom.levels` 2 is too coarse for the transport (its faces come "
                         "out 14 mm off, the folds' FEM figures mean nothing): use 3 to 6")
    levels = _int_list(path, "phantom.levels", levels, 3, 6)
    (seed,) = _int_list(path, "phantom.seed", p.get("seed", 1), 0, 2**63 - 1, one=True)
    ids = tuple(f"S{k:02}" for k in range(n))
    return tuple(Database(label=f"level{lv}", subjects=ids, level=lv, seed=seed) for lv in levels)


def level_of(database: Path) -> int | None:
    """The icosphere level a `masque phantom` database says it was made at."""
    with open(database / "db.toml", "rb") as f:
        generator = str(tomllib.load(f).get("generator", ""))
    tail = generator.rsplit("icosphere level", 1)
    return int(tail[1]) if len(tail) == 2 and tail[1].strip().isdigit() else None


def load(path: Path, need_masque: bool = True) -> Study:
    """Read and check a study file; paths in it are relative to it. Without
    ``need_masque`` (a plan) a missing masque binary is not an error."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise StudyError(f"{path}: no such study file") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path}: not TOML ({e})") from None
    unknown = sorted(set(raw) - KEYS)
    if unknown:
        raise StudyError(f"{path}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(KEYS))})")
    dbs = databases(path, raw)
    subjects = dbs[0].subjects
    where = f"database {dbs[0].path}" if dbs[0].path else "[phantom]"
    if len(subjects) < 3:
        raise StudyError(f"{path}: {where} has {len(subjects)} subjects; a leave-one-out needs 3")

    def ids(key: str, default):
        value = raw.get(key, default)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or not value:
            raise StudyError(f"{path}: `{key}` must be a non-empty list of subject ids")
        missing = [v for v in value if v not in subjects]
        if missing:
            raise StudyError(f"{path}: `{key}` names {', '.join(missing)}, not in {where} "
                             f"(subjects {subjects[0]}..{subjects[-1]})")
        if len(set(value)) != len(value):
            raise StudyError(f"{path}: `{key}` lists a subject twice")
        return tuple(value)

    references = ids("references", [subjects[0]])
    folds = ids("folds", None)
    for r in references:
        left = [s for s in (folds or subjects) if s != r]
        if not left:
            raise StudyError(f"{path}: reference {r} has no fold (the folds name only it)")
    poisson = raw.get("poisson", [0.45])
    if not isinstance(poisson, list) or not poisson or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in poisson
    ):
        raise StudyError(f"{path}: `poisson` must be a non-empty list of numbers")
    bad = [v for v in poisson if not -1.0 < v < 0.5]
    if bad:
        raise StudyError(f"{path}: Poisson ratio(s) {bad} outside (-1, 0.5)")
    if len(set(poisson)) != len(poisson):
        raise StudyError(f"{path}: `poisson` lists a value twice")
    methods = raw.get("methods", ["fem"])
    if not isinstance(methods, list) or not methods or not all(isinstance(m, str) for m in methods):
        raise StudyError(f"{path}: `methods` must be a non-empty list of {', '.join(METHODS)}")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise StudyError(f"{path}: unknown method(s) {', '.join(bad)} (known: {', '.join(METHODS)})")
    if len(set(methods)) != len(methods):
        raise StudyError(f"{path}: `methods` lists a method twice")
    (per_node,) = _int_list(path, "folds_per_node", raw.get("folds_per_node", 5), 1, 10_000, one=True)
    matchings = matching_sets(path, raw)
    warnings = []
    if "fem" not in methods and len(matchings[0]):
        warnings.append(f"{path}: the match_* options are for the fem method, which `methods` does not list")
    if "fem" not in methods and "poisson" in raw:
        warnings.append(f"{path}: `poisson` is for the fem method, which `methods` does not list")
    masque = None
    if "masque" in raw:
        given = str(raw["masque"])
        masque = str((path.parent / given).resolve()) if ("/" in given or given.startswith(".")) else given
    try:
        masque = find_masque(masque)
    except StudyError:
        if need_masque:
            raise
        masque = "masque"
    return Study(
        folds_per_node=per_node,
        path=path,
        databases=dbs,
        references=references,
        poisson=tuple(float(v) for v in poisson),
        methods=tuple(methods),
        folds=folds,
        masque=masque,
        warnings=tuple(warnings),
        matchings=matchings,
    )


def matching_sets(path: Path, raw: dict) -> tuple[tuple[tuple[str, int], ...], ...]:
    """Every combination of the study's match_* lists (key, value pairs in
    MATCHING's order); ``((),)`` when it gives none."""
    sets: list[tuple[tuple[str, int], ...]] = [()]
    for key, (_, low, high) in MATCHING.items():
        if key in raw:
            values = _int_list(path, key, raw[key], low, high)
            sets = [s + ((key, v),) for s in sets for v in values]
    return tuple(sets)


def matching_args(m: tuple[tuple[str, int], ...]) -> tuple[str, ...]:
    """The masque options of one matching set."""
    return tuple(a for key, v in m for a in (MATCHING[key][0], str(v)))


def matching_label(m: tuple[tuple[str, int], ...]) -> str:
    """A short name of one matching set: ``it60-div150``; empty for the defaults."""
    short = {"match_iterations": "it", "match_divisions": "div"}
    return "-".join(f"{short[key]}{v}" for key, v in m)
