"""The study's task graph: masque commands and the order they need.

Per database (given, or one per phantom level):

- ``phantom``: ``masque phantom --level L``, when the study makes its
  database;
- ``match``: one template matching, ``masque templates --only S`` (the
  reference's mask onto subject S), per (reference, subject);
- ``fold``: ``folds_per_node`` folds (default 5), ``masque loo --subjects
  S,T,... --poisson NU``: their skull matchings, transports and measures; after every ``match`` of
  its reference (the templates it transports), and after the same fold at
  the study's first ν (whose skull matching it reads from the cache);
- ``table``: ``masque loo`` over every fold of a (reference, NU): nothing
  left to compute, it writes the loo.json a results row is read from;
- ``dowel``: ``masque loo --method mls-affine,rbf --subjects FOLDS``: seed
  002's dowel methods over every fold of a reference (seconds; nothing
  cached), when the study names them.

The edges are files: the database, and the shared unit cache (``DIR/cache``)
where a node finds its inputs' units. Each node's own output folder is keyed
by the hash of its command, so a rerun with other parameters adds beside it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

from .spec import Database, Study, matching_args, matching_label

# Core-seconds per node at phantom level 4: the means of the 26-subject
# sweep (2 references x 3 Poisson ratios, one thread per command; AMD EPYC,
# 2026-12-22; each node's seconds are in a run's timings.csv). A fold node
# reads the database and factorises each template's stiffness once (FOLD_BASE)
# and then costs FOLD_EACH per fold; a level has 4x the vertices of the one
# below, and costs are scaled by that.
SECONDS = {"phantom": 33.0, "match": 3.0, "fold": 0.0, "table": 7.0, "dowel": 4.0}
FOLD_BASE, FOLD_EACH = 10.0, 4.0
KINDS = tuple(SECONDS)


@dataclasses.dataclass(frozen=True)
class Node:
    kind: str
    label: str
    args: tuple[str, ...]
    deps: tuple[str, ...]
    database: str
    reference: str | None = None
    poisson: float | None = None
    subject: str | None = None
    level: int | None = None
    # The template matchings' options of a match, fold or table node.
    matching: tuple[tuple[str, int], ...] = ()

    @property
    def key(self) -> str:
        digest = hashlib.sha256("\0".join((self.kind,) + self.args).encode()).hexdigest()
        return f"{self.kind}_{self.label}_{digest[:12]}"

    @property
    def cost(self) -> float:
        """Estimated core-seconds (level 4 measured, 4x per level)."""
        base = SECONDS[self.kind]
        if self.kind == "fold":
            base = FOLD_BASE + FOLD_EACH * self.folds
        return base * 4.0 ** ((self.level or 4) - 4)

    @property
    def db(self) -> str | None:
        """The database folder the node reads (its --db)."""
        return self.args[self.args.index("--db") + 1] if "--db" in self.args else None

    @property
    def folds(self) -> int:
        """The folds a fold or table node runs (its --subjects)."""
        i = self.args.index("--subjects") if "--subjects" in self.args else -1
        return len(self.args[i + 1].split(",")) if i >= 0 else 0


def phantom_node(db: Database) -> Node:
    args = ("phantom", "--subjects", str(len(db.subjects)), "--level", str(db.level),
            "--seed", str(db.seed))
    return Node("phantom", db.label, args, (), db.label, level=db.level)


def output_of(node: Node, out: Path) -> Path:
    """Where a node writes: a database, a templates file, or a loo folder."""
    folder = out / "units" / node.key
    return {"phantom": folder / "db", "match": folder / "templates.vtu"}.get(node.kind, folder / "loo")


def build(study: Study, out: Path) -> list[Node]:
    """The nodes in an order where every node follows its dependencies."""
    cache = str(out / "cache")
    dowels = [m for m in study.methods if m != "fem"]
    nodes: list[Node] = []
    for d in study.databases:
        common = {"database": d.label, "level": d.level}
        start: tuple[str, ...] = ()
        if d.path is None:
            p = phantom_node(d)
            nodes.append(p)
            start, db = (p.key,), str(output_of(p, out))
        else:
            db = str(d.path)
        label = f"{d.label}_" if len(study.databases) > 1 else ""
        for r in study.references:
            folds_r = study.folds_for(r)
            if "fem" in study.methods:
                for m in study.matchings:
                    nodes += fem_nodes(study, db, cache, start, f"{label}{r}", r, folds_r, m, common)
            if dowels:
                nodes.append(Node("dowel", f"{label}{r}",
                                  ("loo", "--db", db, "--reference", r, "--subjects", ",".join(folds_r),
                                   "--method", ",".join(dowels)),
                                  start, reference=r, **common))
    return nodes


def fem_nodes(study: Study, db: str, cache: str, start: tuple[str, ...], label: str, r: str,
              folds_r: tuple[str, ...], m, common: dict) -> list[Node]:
    """The FEM leave-one-out of reference ``r`` with matching set ``m``: its
    template matchings, fold nodes per ν and a table per ν."""
    nodes: list[Node] = []
    opts = matching_args(m)
    if m:
        label = f"{label}_{matching_label(m)}"
    common = {**common, "reference": r, "matching": m}
    matches = []
    for s in study.subjects:
        if s == r:
            continue
        n = Node("match", f"{label}_onto_{s}",
                 ("templates", "--db", db, "--reference", r, "--only", s, "--cache", cache) + opts,
                 start, subject=s, **common)
        matches.append(n.key)
        nodes.append(n)
    k = study.folds_per_node
    chunks = [folds_r[i:i + k] for i in range(0, len(folds_r), k)]
    first_fold: dict[int, str] = {}
    for nu in study.poisson:
        folds = []
        for c, chunk in enumerate(chunks):
            # A fold's skull matching does not depend on ν: the other ν's
            # folds follow the first's and read it.
            after = (first_fold[c],) if c in first_fold else ()
            name = chunk[0] if len(chunk) == 1 else f"{chunk[0]}-{chunk[-1]}"
            n = Node("fold", f"{label}_nu{nu}_{name}",
                     ("loo", "--db", db, "--reference", r, "--subjects", ",".join(chunk),
                      "--poisson", repr(nu), "--cache", cache) + opts,
                     tuple(matches) + after, poisson=nu, subject=name, **common)
            first_fold.setdefault(c, n.key)
            folds.append(n.key)
            nodes.append(n)
        nodes.append(Node("table", f"{label}_nu{nu}",
                          ("loo", "--db", db, "--reference", r, "--subjects", ",".join(folds_r),
                           "--poisson", repr(nu), "--cache", cache) + opts,
                          tuple(folds), poisson=nu, **common))
    return nodes


def plan(study: Study, out: Path) -> str:
    """The graph's size: nodes of each kind and estimated core-seconds."""
    nodes = build(study, out)
    dbs = ", ".join(str(d.path) if d.path else f"phantom level {d.level}" for d in study.databases)
    lines = [f"study {study.path}: {dbs} ({len(study.subjects)} subjects)",
             f"references {', '.join(study.references)}; Poisson ratios "
             f"{', '.join(map(repr, study.poisson))}; methods {', '.join(study.methods)}"]
    total = 0.0
    for kind in KINDS:
        mine = [x for x in nodes if x.kind == kind]
        if mine:
            cost = sum(x.cost for x in mine)
            total += cost
            lines.append(f"  {kind:7} {len(mine):5} nodes, ~{cost:.0f} core-s")
    lines.append(f"  total   {len(nodes):5} nodes, ~{total:.0f} core-s "
                 "(per-node costs of the level-4 phantom, x4 per level)")
    return "\n".join(lines)
