"""Type stubs of masque (see the module's docstring)."""

import os
from typing import Callable, Iterable, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, bytes, os.PathLike]
Arrays = Tuple[npt.ArrayLike, npt.ArrayLike]
#: a (points, triangles) pair, a meshio.Mesh, a pyvista.PolyData or a path
Surface = Union[Arrays, PathLike, object]
#: a (points, tets) pair, a meshio.Mesh, a pyvista.UnstructuredGrid or a path
TetMesh = Union[Arrays, PathLike, object]
#: None, True (a tqdm bar), or a callable (iteration, max_iterations, value)
Progress = Union[None, bool, Callable[[int, int, float], object]]

class Landmark(NamedTuple):
    name: str
    surface: Optional[str]
    point: np.ndarray

LandmarksArg = Union[
    Iterable[Union[Landmark, Tuple[str, npt.ArrayLike], Tuple[str, Optional[str], npt.ArrayLike]]],
    Mapping[str, npt.ArrayLike],
]

class WrapResult(NamedTuple):
    points: np.ndarray
    triangles: np.ndarray
    report: dict

class MatchResult(NamedTuple):
    points: np.ndarray
    tets: np.ndarray
    point_data: dict
    report: dict

class Reconstruction(NamedTuple):
    points: np.ndarray
    triangles: np.ndarray
    report: dict

def read_surface(path: PathLike) -> Tuple[np.ndarray, np.ndarray]:
    """A triangle surface from a file: (points (n, 3) float64, triangles (m, 3) int64)."""

def write_surface(path: PathLike, surface: Surface) -> None:
    """Write a surface; the format by extension (stl, obj, ply, off, vtp, vtk)."""

def read_tet_mesh(path: PathLike) -> Tuple[np.ndarray, np.ndarray, dict]:
    """A tet mesh from .vtu/.vtk: (points, tets (m, 4) int64, point_data)."""

def write_tet_mesh(path: PathLike, mesh: TetMesh) -> None:
    """Write a tet mesh (.vtu or legacy .vtk)."""

def signed_distance(surface: Surface, queries: npt.ArrayLike, sign: str = "auto") -> np.ndarray:
    """Signed distance (negative inside) at each query point; sign: auto, winding, pseudonormal."""

def distance(a: Surface, b: Surface, resolution: Optional[float] = None) -> dict:
    """Distances between two surfaces both ways (masque distance --json)."""

def wrap(
    surface: Surface,
    *,
    iterations: int = 200,
    patience: int = 5,
    resolution: int = 5,
    start_level: Optional[int] = None,
    step: float = 0.015,
    refactor_every: int = 1,
    progress: Progress = None,
) -> WrapResult:
    """Sphere wrapping (masque wrap) of a skull scan into a closed surface."""

def match(
    template: TetMesh,
    target: Surface,
    *,
    outside_of: Optional[Surface] = None,
    max_iter: int = 400,
    spacing: Optional[float] = None,
    metric: str = "fixed",
    refactor_every: int = 10,
    grid_reach: str = "local",
    align: bool = False,
    exclude_patch: Sequence[Union[int, str]] = (),
    progress: Progress = None,
) -> MatchResult:
    """Elastic shape matching (masque match) of a template tet mesh onto a target."""

def osteotomy(
    mask: TetMesh,
    plan: Union[PathLike, dict, str],
    *,
    landmarks: Union[None, PathLike, LandmarksArg] = None,
    sweep: Optional[str] = None,
    out: Optional[PathLike] = None,
    render: bool = True,
    force: bool = False,
) -> dict:
    """The skin after a surgical plan (masque osteotomy --json); the folder written with out."""

def reconstruct(
    db: PathLike,
    skull: PathLike,
    out: PathLike,
    *,
    reference: Optional[str] = None,
    weights: str = "mean",
    bmi: Optional[float] = None,
    wrap: bool = False,
    align: bool = False,
    units: str = "auto",
    poisson: Optional[float] = None,
    cache: Optional[PathLike] = None,
    force: bool = False,
) -> Reconstruction:
    """The face predicted for an unknown skull (masque reconstruct), out written."""

def phantom(
    out: PathLike,
    *,
    subjects: int = 26,
    seed: int = 1,
    level: int = 5,
    layers: Optional[int] = None,
    force: bool = False,
) -> list:
    """Write a phantom database (masque phantom) to out; its subjects."""

def read_landmarks(path: PathLike) -> list[Landmark]:
    """Landmarks from .csv, Slicer .mrk.json/.fcsv or MeshLab .pp, in LPS."""

def write_landmarks(path: PathLike, landmarks: LandmarksArg) -> None:
    """Write landmarks in the format the extension names."""

def to_meshio(points: npt.ArrayLike, cells: npt.ArrayLike, point_data: Optional[dict] = None) -> object: ...
def to_pyvista(points: npt.ArrayLike, cells: npt.ArrayLike, point_data: Optional[dict] = None) -> object: ...
