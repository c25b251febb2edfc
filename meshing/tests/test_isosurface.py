"""isosurface: a synthetic CT (a sphere of bone inside a sphere of tissue,
noise, a small bone island) → surfaces within one voxel of the analytic
radii, the island removed; the real MNE T1 skin closed; bad input refused."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from meshing import isosurface  # noqa: E402
from meshing.__main__ import main  # noqa: E402
from meshing.errors import MeshingError  # noqa: E402

REAL = ROOT.parent / "shared" / "realdata"
SPACING, ORIGIN, N = 0.8, np.array([-30.0, -25.0, -28.0]), 72


def synthetic_ct(seed=3):
    rng = np.random.default_rng(seed)
    idx = np.indices((N, N, N)).reshape(3, -1).T
    x = idx * SPACING + ORIGIN
    c = ORIGIN + SPACING * (N - 1) / 2
    r = np.linalg.norm(x - c, axis=1)
    ct = np.where(r < 25.0, 40.0, -1000.0)
    ct = np.where(r < 12.0, 1000.0, ct)
    # A small bone fragment in the tissue (2 × 2 × 2 voxels) at 18 mm from the centre.
    island = np.linalg.norm(x - (c + [18.0, 0, 0]), axis=1) < 1.0 * SPACING
    ct = np.where(island, 1000.0, ct)
    ct = ct + rng.normal(0.0, 20.0, size=ct.shape)
    affine = np.diag([SPACING, SPACING, SPACING, 1.0])
    affine[:3, 3] = ORIGIN
    return ct.reshape(N, N, N), affine, c, int(island.sum())


def test_synthetic_ct_surfaces_are_within_a_voxel_and_the_island_is_gone(tmp_path, capsys):
    import nibabel

    ct, affine, c, island_voxels = synthetic_ct()
    assert island_voxels >= 1
    path = tmp_path / "ct.nii.gz"
    nibabel.save(nibabel.Nifti1Image(ct.astype(np.float32), affine), str(path))
    out = tmp_path / "surfaces"
    code = main(["isosurface", "--volume", str(path), "--threshold", "bone=500", "--threshold", "skin=-500",
                 "--min-island", "50", "--out", str(out), "--json"])
    assert code == 0
    r = json.loads(capsys.readouterr().out)
    by = {s["name"]: s for s in r["surfaces"]}
    assert by["bone"]["islands_removed"] >= 1
    from meshing.surfaces import check_closed, read

    for name, radius in (("bone", 12.0), ("skin", 25.0)):
        s = read(out / f"{name}.stl")
        check_closed(s)
        d = np.linalg.norm(s.v - c, axis=1)
        assert np.all(np.abs(d - radius) < SPACING), (name, d.min(), d.max())
        assert abs(s.volume() - 4 / 3 * np.pi * radius ** 3) < 0.03 * 4 / 3 * np.pi * radius ** 3


def test_isosurface_refuses_bad_input(tmp_path, capsys):
    ct, _, _, _ = synthetic_ct()
    p = tmp_path / "ct.npy"
    np.save(p, ct)
    assert main(["isosurface", "--volume", str(p), "--threshold", "bone=5000", "--out", str(tmp_path / "o")]) == 2
    assert "no voxel reaches the threshold" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    bad = tmp_path / "ct.xyz"
    bad.write_text("nothing")
    with pytest.raises(MeshingError, match="unknown volume format"):
        isosurface.read_volume(bad)
    assert main(["isosurface", "--volume", str(p), "--threshold", "bone", "--out", str(tmp_path / "o")]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err


@pytest.mark.skipif(not (REAL / "mne_sample_T1.mgz").exists(), reason=f"{REAL} not found")
def test_real_t1_skin_is_one_closed_surface(tmp_path, capsys):
    out = tmp_path / "t1"
    assert main(["isosurface", "--volume", str(REAL / "mne_sample_T1.mgz"), "--threshold", "skin=20", "--fill",
                 "--largest", "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["surfaces"][0]
    from meshing.surfaces import check_closed, read

    s = read(out / "skin.stl")
    check_closed(s)
    # A head: 3–6 litres enclosed.
    assert 3.0e6 < s.volume() < 6.0e6, s.volume()
    assert r["triangles"] == len(s.t)


def test_remeshing_stays_within_its_hausdorff_bound_with_fewer_triangles(tmp_path, capsys):
    """The synthetic skin sphere (0.8 mm voxels) remeshed within 0.4 mm
    (half a voxel) of its raw isosurface: the measured distance holds the
    bound, the surface stays closed and within a voxel of the analytic
    radius, with over 3× fewer triangles."""
    ct, affine, c, _ = synthetic_ct()
    p = tmp_path / "ct.npy"
    np.save(p, ct)
    from meshing.surfaces import Surface, check_closed, point_triangle_distances

    raw, _ = isosurface.surface(ct, affine, -500.0, 50, None, "skin")
    out, d = isosurface.remesh(raw, 0.4)
    check_closed(out)
    assert d <= 0.4
    assert len(out.t) * 3 < len(raw.t), (len(raw.t), len(out.t))
    # Independently: every vertex of each within 0.4 of the other (plus sampling slack).
    assert point_triangle_distances(out.v, raw).max() <= 0.4 + 1e-9
    r = np.linalg.norm(out.v - c, axis=1)
    assert np.all(np.abs(r - 25.0) < SPACING), (r.min(), r.max())
    # A bound that is not a distance is refused.
    with pytest.raises(MeshingError, match="positive distance"):
        isosurface.remesh(raw, 0.0)
    # The exact point–triangle distance against a plane's two triangles.
    sq = Surface(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    q = np.array([[0.5, 0.5, 2.0], [2.0, 0.5, 0.0], [-1.0, -1.0, 1.0]])
    assert np.allclose(point_triangle_distances(q, sq), [2.0, 1.0, np.sqrt(3.0)])


def test_a_dicom_series_reads_as_the_same_volume(tmp_path):
    """The synthetic CT written as a DICOM series (one slice per file, shuffled
    file names, rescale slope/intercept, 16-bit storage) reads back with the
    intensities and the voxel → world map of the NIfTI path."""
    pydicom = pytest.importorskip("pydicom")
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid

    ct, affine, c, _ = synthetic_ct()
    series = tmp_path / "series"
    series.mkdir()
    uid = generate_uid()
    order = np.random.default_rng(0).permutation(N)
    for k in range(N):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.SeriesInstanceUID = uid
        ds.Modality = "CT"
        ds.Rows, ds.Columns = N, N
        ds.PixelSpacing = [SPACING, SPACING]
        ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        ds.ImagePositionPatient = [float(ORIGIN[0]), float(ORIGIN[1]), float(ORIGIN[2] + k * SPACING)]
        ds.SliceThickness = SPACING
        ds.RescaleSlope, ds.RescaleIntercept = 0.5, -2048.0
        ds.BitsAllocated, ds.BitsStored, ds.HighBit = 16, 16, 15
        ds.PixelRepresentation, ds.SamplesPerPixel = 0, 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        stored = np.round((ct[:, :, k] + 2048.0) / 0.5).astype(np.uint16)
        # DICOM rows run along y (the second axis), columns along x.
        ds.PixelData = stored.T.copy().tobytes()
        ds.InstanceNumber = int(order[k]) + 1
        ds.save_as(str(series / f"IM{order[k]:04d}"), enforce_file_format=True)
    data, a = isosurface.read_volume(series)
    assert data.shape == ct.shape
    assert np.abs(data - ct).max() <= 0.25 + 1e-9  # the 0.5 rescale step, rounded
    assert np.allclose(a, affine)
    # Not a series: a folder with no DICOM file.
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(MeshingError, match="no DICOM"):
        isosurface.read_volume(empty)
