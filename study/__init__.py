"""masque studies as a Dask task graph (issue 21).

Every node is one masque command; masque is the only place numerics happen.
The nodes share masque's unit cache (``--cache``), so a node whose units are
already there -- from this run, an earlier one, or ``masque loo`` itself --
costs a read.

    python -m study plan S.toml
    python -m study run S.toml --out DIR [--scheduler local|tcp://HOST:8786]
                                         [--workers N] [--threads-per-worker T]
"""
