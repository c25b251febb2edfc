"""The study's task graph: masque commands and the order they need.

- ``match``: one template matching, ``masque templates --only S`` (the
  reference's mask onto subject S), per (reference, subject);
- ``fold``: one fold, ``masque loo --subjects S --poisson NU``: the fold's
  skull matching, its transports and its measures; after every ``match`` of
  its reference (the templates it transports);
- ``table``: ``masque loo`` over every fold of a (reference, NU): nothing
  left to compute, it writes the loo.json a results row is read from.

The edges are files in the shared cache (``DIR/cache``): a node finds its
inputs' units there. Each node's own output folder is keyed by the hash of
its command, so a rerun with other parameters adds beside it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

from .spec import Study

# Core-seconds per node, measured on the quick demo's 3-subject level-4
# phantom (masque loo --subjects S01: matchings 5 s for 2, fold 2 s; AMD EPYC,
# 2026-12-22). A level-5 26-subject study costs more per node.
SECONDS = {"match": 2.5, "fold": 2.0, "table": 0.5}


@dataclasses.dataclass(frozen=True)
class Node:
    kind: str
    label: str
    args: tuple[str, ...]
    deps: tuple[str, ...]
    reference: str
    poisson: float | None = None
    subject: str | None = None

    @property
    def key(self) -> str:
        digest = hashlib.sha256("\0".join((self.kind,) + self.args).encode()).hexdigest()
        return f"{self.kind}_{self.label}_{digest[:12]}"


def build(study: Study, out: Path) -> list[Node]:
    """The nodes in an order where every node follows its dependencies."""
    db, cache = str(study.database), str(out / "cache")
    nodes: list[Node] = []
    for r in study.references:
        matches = []
        for s in study.subjects:
            if s == r:
                continue
            n = Node(
                "match", f"{r}_onto_{s}",
                ("templates", "--db", db, "--reference", r, "--only", s, "--cache", cache),
                (), r, subject=s,
            )
            matches.append(n.key)
            nodes.append(n)
        for nu in study.poisson:
            folds = []
            for s in study.folds_for(r):
                n = Node(
                    "fold", f"{r}_nu{nu}_{s}",
                    ("loo", "--db", db, "--reference", r, "--subjects", s, "--poisson", repr(nu),
                     "--cache", cache),
                    tuple(matches), r, nu, s,
                )
                folds.append(n.key)
                nodes.append(n)
            subjects = ",".join(study.folds_for(r))
            nodes.append(Node(
                "table", f"{r}_nu{nu}",
                ("loo", "--db", db, "--reference", r, "--subjects", subjects, "--poisson", repr(nu),
                 "--cache", cache),
                tuple(folds), r, nu,
            ))
    return nodes


def plan(study: Study, out: Path) -> str:
    """The graph's size: nodes of each kind and estimated core-seconds."""
    nodes = build(study, out)
    lines = [f"study {study.path}: database {study.database} ({len(study.subjects)} subjects)",
             f"references {', '.join(study.references)}; Poisson ratios {', '.join(map(repr, study.poisson))}"]
    total = 0.0
    for kind in ("match", "fold", "table"):
        n = sum(1 for x in nodes if x.kind == kind)
        total += n * SECONDS[kind]
        lines.append(f"  {kind:6} {n:5} nodes, ~{n * SECONDS[kind]:.0f} core-s")
    lines.append(f"  total  {len(nodes):5} nodes, ~{total:.0f} core-s (per-node costs of the quick phantom)")
    return "\n".join(lines)
