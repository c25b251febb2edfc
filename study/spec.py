"""The study file (TOML): what to sweep, checked before anything runs."""

from __future__ import annotations

import dataclasses
import os
import shutil
import tomllib
from pathlib import Path

KEYS = {"database", "references", "poisson", "folds", "masque"}


class StudyError(Exception):
    """A bad study file: the message names the file and the problem."""


@dataclasses.dataclass(frozen=True)
class Study:
    path: Path
    database: Path
    subjects: tuple[str, ...]
    references: tuple[str, ...]
    poisson: tuple[float, ...]
    folds: tuple[str, ...] | None
    masque: str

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
    """The masque binary: the study's `masque`, $MASQUE, or `masque` on PATH."""
    exe = given or os.environ.get("MASQUE") or shutil.which("masque")
    if not exe or not (shutil.which(exe) or Path(exe).is_file()):
        raise StudyError(
            f"no masque binary ({exe or 'not on PATH'}): set `masque = \"path\"` in the study, "
            "or $MASQUE, or build it (cargo build --release)"
        )
    return str(Path(exe).resolve()) if Path(exe).is_file() else exe


def load(path: Path) -> Study:
    """Read and check a study file; paths in it are relative to it."""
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
    if "database" not in raw:
        raise StudyError(f"{path}: `database` (a masque database folder) is missing")
    database = (path.parent / raw["database"]).resolve()
    if not (database / "db.toml").is_file():
        raise StudyError(f"{path}: database {database} has no db.toml")
    subjects = subjects_of(database)
    if len(subjects) < 3:
        raise StudyError(f"{path}: database {database} has {len(subjects)} subjects; a leave-one-out needs 3")

    def ids(key: str, default):
        value = raw.get(key, default)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or not value:
            raise StudyError(f"{path}: `{key}` must be a non-empty list of subject ids")
        missing = [v for v in value if v not in subjects]
        if missing:
            raise StudyError(f"{path}: `{key}` names {', '.join(missing)}, not in {database}")
        return tuple(value)

    references = ids("references", [subjects[0]])
    folds = ids("folds", None)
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
    return Study(
        path=path,
        database=database,
        subjects=subjects,
        references=references,
        poisson=tuple(float(v) for v in poisson),
        folds=folds,
        masque=find_masque(str((path.parent / raw["masque"]).resolve()) if "masque" in raw else None),
    )
