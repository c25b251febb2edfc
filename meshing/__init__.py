"""Preprocessing for masque (run as ``python -m meshing …`` from the
repository root): tetrahedral meshes of the soft tissue between a closed
skull and a closed skin surface (``mask``) and of a closed surface's inside
(``volume``), with TetGen (the Debian ``tetgen`` program, on a ``.smesh``
piecewise-linear complex with a hole point inside the skull) or fTetWild
(``pytetwild``, robust on defective input); boundary faces labelled by the
input surface they lie on (patch 1 skull, 2 face, 3 rim: the planar cap
where a cutting plane closed an open skin), written as ``.vtu`` that
``masque`` reads.
"""
__version__ = "0.1.0"
SKULL, FACE, RIM = 1, 2, 3
