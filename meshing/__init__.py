"""Preprocessing for masque (run as ``python -m meshing …`` from the
repository root): tetrahedral meshes of the soft tissue between a closed
skull and a closed skin surface (``mask``) and of a closed surface's inside
(``volume``), with TetGen (the Debian ``tetgen`` program, on a ``.smesh``
piecewise-linear complex with a hole point inside the skull) or fTetWild
(``pytetwild``, robust on defective input); boundary faces labelled by the
input surface they lie on (masque's label vocabulary, ``src/mesh/labels.rs``:
1 skull, 2 face, 3 ears, 4 rim — the planar cap where a cutting plane closed
an open skin —, 5 fissure walls), written as ``.vtu`` that ``masque`` reads.
"""
__version__ = "0.1.0"
# The patch numbers of src/mesh/labels.rs (tests/test_mesh.py checks they agree).
SKULL, FACE, EARS, RIM, FISSURE = 1, 2, 3, 4, 5
