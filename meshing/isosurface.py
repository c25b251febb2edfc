"""CT/MR volume → surfaces: thresholds (one per tissue), removal of small
connected components (islands), an optional artefact mask, marching cubes
on the masked intensities (sub-voxel), world coordinates from the volume's
affine, and optional remeshing (pymeshlab, when installed) to a target
Hausdorff distance from the raw isosurface."""
from pathlib import Path

import numpy as np
from scipy import ndimage

from .errors import MeshingError
from .surfaces import Surface


def read_volume(path):
    """(intensities as float array, 4 × 4 voxel → world affine). NIfTI and
    FreeSurfer MGH/MGZ (nibabel), NRRD (pynrrd), MetaImage .mha/.mhd, .npy
    (voxel units), a folder holding one DICOM series (pydicom; patient LPS
    coordinates)."""
    path = Path(path)
    if not path.exists():
        raise MeshingError(f"{path}: no such file")
    name = path.name.lower()
    try:
        if name.endswith((".nii", ".nii.gz", ".mgz", ".mgh")):
            import nibabel

            img = nibabel.load(str(path))
            return np.asarray(img.get_fdata(), dtype=float), np.asarray(img.affine, dtype=float)
        if name.endswith(".nrrd"):
            import nrrd

            data, h = nrrd.read(str(path))
            a = np.eye(4)
            if "space directions" in h:
                a[:3, :3] = np.asarray(h["space directions"], dtype=float).T
            if "space origin" in h:
                a[:3, 3] = np.asarray(h["space origin"], dtype=float)
            return np.asarray(data, dtype=float), a
        if name.endswith((".mha", ".mhd")):
            return _read_metaimage(path)
        if name.endswith(".npy"):
            return np.asarray(np.load(path), dtype=float), np.eye(4)
    except MeshingError:
        raise
    except ImportError as e:
        raise MeshingError(f"{path}: reading this format needs {e.name} (pip install -r meshing/requirements.txt)") from None
    except Exception as e:
        raise MeshingError(f"{path}: not a readable volume ({e})") from None
    if path.is_dir():
        try:
            return read_dicom_series(path)
        except ImportError:
            raise MeshingError(f"{path}: reading a DICOM series needs pydicom "
                               "(pip install -r meshing/requirements.txt)") from None
    raise MeshingError(f"{path}: unknown volume format (NIfTI .nii/.nii.gz, MGH .mgz, NRRD, MetaImage .mha/.mhd, .npy)")


def read_dicom_series(folder):
    """A folder of DICOM slices (one series) → (intensities, affine), in
    DICOM patient coordinates (LPS, mm): slices ordered along the slice
    normal by ImagePositionPatient, RescaleSlope/Intercept applied, the
    voxel (column, row, slice) → world map from ImageOrientationPatient,
    PixelSpacing and the slice step. Files that are not DICOM are skipped;
    several series, a missing tag, or uneven slice spacing (missing slices,
    gantry tilt) are refused."""
    import pydicom
    from pydicom.errors import InvalidDicomError

    slices = []
    for f in sorted(p for p in folder.iterdir() if p.is_file()):
        try:
            ds = pydicom.dcmread(str(f))
        except (InvalidDicomError, OSError):
            continue
        if "PixelData" in ds:
            slices.append((f, ds))
    if not slices:
        raise MeshingError(f"{folder}: no DICOM slice with pixel data in this folder")
    series = {}
    for f, ds in slices:
        series.setdefault(str(getattr(ds, "SeriesInstanceUID", "?")), []).append((f, ds))
    if len(series) > 1:
        sizes = ", ".join(f"{k} ({len(v)} slices)" for k, v in series.items())
        raise MeshingError(f"{folder}: holds {len(series)} DICOM series ({sizes}); put one series per folder")
    try:
        iop = np.asarray(slices[0][1].ImageOrientationPatient, dtype=float)
        dr, dc = (float(x) for x in slices[0][1].PixelSpacing)
        x_dir, y_dir = iop[:3], iop[3:]
        normal = np.cross(x_dir, y_dir)
        pos = [(float(np.dot(np.asarray(ds.ImagePositionPatient, dtype=float), normal)), f, ds) for f, ds in slices]
    except AttributeError as e:
        raise MeshingError(f"{folder}: a slice lacks a geometry tag ({e})") from None
    pos.sort(key=lambda t: t[0])
    z = np.array([p[0] for p in pos])
    if len(z) > 1:
        steps = np.diff(z)
        if np.any(steps <= 1e-6 * max(abs(steps).max(), 1.0)) or np.ptp(steps) > 0.01 * abs(steps.mean()):
            raise MeshingError(f"{folder}: uneven slice spacing (steps {steps.min():.4g} to {steps.max():.4g} mm: "
                               "missing or duplicated slices, or a tilted gantry); resample it first")
    first = np.asarray(pos[0][2].ImagePositionPatient, dtype=float)
    step = (np.asarray(pos[-1][2].ImagePositionPatient, dtype=float) - first) / max(len(pos) - 1, 1) \
        if len(pos) > 1 else normal * float(getattr(pos[0][2], "SliceThickness", 1.0))
    vol = []
    for _, f, ds in pos:
        img = ds.pixel_array.astype(float) * float(getattr(ds, "RescaleSlope", 1.0)) \
            + float(getattr(ds, "RescaleIntercept", 0.0))
        if vol and img.shape != vol[0].shape:
            raise MeshingError(f"{f}: slice of {img.shape[::-1]} pixels in a series of {vol[0].shape[::-1]}")
        vol.append(img.T)  # rows run along y: (column, row)
    a = np.eye(4)
    a[:3, 0], a[:3, 1], a[:3, 2], a[:3, 3] = x_dir * dc, y_dir * dr, step, first
    return np.stack(vol, axis=2), a


def _read_metaimage(path):
    head, raw = {}, None
    with open(path, "rb") as f:
        while True:
            line = f.readline()
            if not line:
                break
            k, _, v = line.decode("latin-1").partition("=")
            head[k.strip()] = v.strip()
            if k.strip() == "ElementDataFile":
                raw = f.read() if v.strip() == "LOCAL" else (path.parent / v.strip()).read_bytes()
                break
    dims = [int(x) for x in head["DimSize"].split()]
    types = {"MET_UCHAR": np.uint8, "MET_CHAR": np.int8, "MET_SHORT": np.int16, "MET_USHORT": np.uint16,
             "MET_INT": np.int32, "MET_FLOAT": np.float32, "MET_DOUBLE": np.float64}
    data = np.frombuffer(raw, dtype=types[head["ElementType"]], count=int(np.prod(dims))).reshape(dims[::-1]).T
    a = np.eye(4)
    sp = [float(x) for x in head.get("ElementSpacing", "1 1 1").split()]
    a[:3, :3] = np.diag(sp)
    a[:3, 3] = [float(x) for x in head.get("Offset", "0 0 0").split()]
    return data.astype(float), a


def segment(data, threshold, min_island=0, artefact=None, fill=False):
    """Voxels ≥ threshold, artefact voxels removed, components of fewer than
    `min_island` voxels dropped (26-connectivity), inner cavities filled
    when `fill` (a skin: the head is solid). Returns (mask, removed count)."""
    m = data >= threshold
    if artefact is not None:
        m &= ~artefact
    lab, n = ndimage.label(m, structure=np.ones((3, 3, 3)))
    if n == 0:
        raise MeshingError(f"no voxel reaches the threshold {threshold} (intensities {data.min():g} … {data.max():g})")
    sizes = ndimage.sum(m, lab, index=np.arange(1, n + 1))
    keep = np.zeros(n + 1, dtype=bool)
    keep[1:] = sizes >= max(min_island, 1)
    if not keep.any():
        raise MeshingError(f"every component at threshold {threshold} is smaller than {min_island} voxels")
    kept = keep[lab]
    if fill:
        kept = ndimage.binary_fill_holes(kept)
    return kept, int((~keep[1:]).sum())


def largest_component(s):
    """The connected piece of a surface with the most triangles."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(s.v)
    e = np.vstack([s.t[:, [0, 1]], s.t[:, [1, 2]]])
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, lab = connected_components(g, directed=False)
    tl = lab[s.t[:, 0]]
    big = np.bincount(tl).argmax()
    t = s.t[tl == big]
    used = np.unique(t)
    remap = np.full(n, -1)
    remap[used] = np.arange(len(used))
    return Surface(s.v[used], remap[t], s.name)


def surface(data, affine, threshold, min_island=0, artefact=None, name="isosurface", fill=False, largest=False):
    """The threshold isosurface of the kept components, in world coordinates,
    outward. Marching cubes runs on the intensities within one voxel of the
    kept voxels (sub-voxel placement), below the threshold elsewhere; filled
    cavities count as inside."""
    from skimage.measure import marching_cubes

    keep, removed = segment(data, threshold, min_island, artefact, fill)
    # No voxel may sit exactly on the level (integer images do): kept voxels
    # are ≥ threshold, the others at most threshold − δ, the level between.
    delta = 1e-3 * max(float(data.max() - data.min()), 1e-12)
    low = min(float(data.min()), threshold - delta) - delta
    band = ndimage.binary_dilation(keep, structure=np.ones((3, 3, 3)))
    masked = np.where(keep, np.maximum(data, threshold), np.where(band, np.minimum(data, threshold - delta), low))
    masked = np.pad(masked, 1, constant_values=low)  # closed surfaces at the volume's faces
    v, f, _, _ = marching_cubes(masked, level=threshold - 0.5 * delta)
    v -= 1.0
    world = v @ affine[:3, :3].T + affine[:3, 3]
    s = Surface(world, f.astype(np.int64), name)
    if largest:
        s = largest_component(s)
    return s.outward(), removed


def hausdorff_distance(a, b, samples=200_000, seed=0):
    """Symmetric Hausdorff distance between two surfaces, estimated on
    area-uniform samples of each against the other's triangles (exact
    point–triangle distances; sampling can only underestimate, by about
    the sample spacing × the surfaces' angle)."""
    from .surfaces import point_triangle_distances

    rng = np.random.default_rng(seed)

    def one_way(x, y):
        pts = np.vstack([x.v, x.sample(samples, rng)])
        return float(point_triangle_distances(pts, y).max())

    return max(one_way(a, b), one_way(b, a))


def remesh(s, hausdorff, steps=7):
    """A computational mesh within `hausdorff` (world units) of a raw
    isosurface, with as few triangles as a bisection finds: quadric edge
    collapse (pymeshlab; topology, boundary and normals preserved) to a
    target count, the symmetric Hausdorff distance to the input measured
    after each try, the count bisected (on a log scale) between the largest
    that fails and the smallest that holds. Returns (surface, measured)."""
    try:
        import pymeshlab
    except ImportError:
        raise MeshingError("--hausdorff needs pymeshlab (pip install -r meshing/requirements.txt)") from None
    if not hausdorff > 0:
        raise MeshingError(f"--hausdorff must be a positive distance (got {hausdorff})")

    def decimate(n):
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(np.asarray(s.v, dtype=float), np.asarray(s.t, dtype=np.int32)))
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(n), qualitythr=0.3, preserveboundary=True,
                                                    preservenormal=True, preservetopology=True,
                                                    optimalplacement=True, planarquadric=True)
        m = ms.current_mesh()
        out = Surface(m.vertex_matrix(), m.face_matrix().astype(np.int64), s.name).outward()
        return out, hausdorff_distance(s, out, samples=100_000)

    lo, hi = 100.0, float(len(s.t))  # counts: lo fails (or is the floor), hi holds (the input itself)
    best = (s, 0.0)
    for _ in range(steps):
        n = np.sqrt(lo * hi)
        if hi / lo < 1.1:
            break
        out, d = decimate(n)
        if d <= hausdorff:
            hi, best = n, (out, d)
        else:
            lo = n
    return best
