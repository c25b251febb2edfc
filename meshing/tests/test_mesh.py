"""meshing: masks and volumes on analytic spheres and on the real MNE
surfaces, labels, volumes, quality, and the errors for bad input."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from meshing import FACE, SKULL, mesh, surfaces, tetgen, tetwild  # noqa: E402
from meshing.__main__ import main  # noqa: E402
from meshing.errors import MeshingError  # noqa: E402

REAL = ROOT.parent / "shared" / "realdata"


def icosphere(level, r=1.0, centre=(0, 0, 0)):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    v = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(level):
        mid, nf = {}, []

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = v[a] + v[b]
                v.append(p / np.linalg.norm(p))
                mid[k] = len(v) - 1
            return mid[k]

        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return surfaces.Surface(np.array(v) * r + np.array(centre), np.array(f), f"sphere r={r}")


def write_stl(path, s):
    import meshio
    meshio.write(str(path), meshio.Mesh(s.v, [("triangle", s.t)]))
    return path


needs_tetgen = pytest.mark.skipif(not tetgen.available(), reason="tetgen not installed (apt-get install tetgen)")
needs_tetwild = pytest.mark.skipif(not tetwild.available(), reason="pytetwild not installed")


def check_mask(p, t, f, lab, skull, skin, rel_volume):
    q = mesh.quality(p, t)
    assert q["inverted"] == 0
    expected = skin.outward().volume() - skull.outward().volume()
    assert abs(q["volume"] - expected) <= rel_volume * expected, (q["volume"], expected)
    # Every boundary face labelled, and by the surface it lies on.
    assert set(lab.tolist()) == {SKULL, FACE}
    assert len(f) == len(mesh.boundary_faces(t))
    r = np.linalg.norm(p[f].mean(axis=1), axis=1)
    split = 0.5 * (np.linalg.norm(skull.v, axis=1).max() + np.linalg.norm(skin.v, axis=1).min())
    assert np.all((r < split) == (lab == SKULL))
    return q


@needs_tetgen
def test_tetgen_mask_between_spheres_keeps_the_volume_exactly():
    skull, skin = icosphere(2, 10.0), icosphere(2, 20.0)
    p, t, f, lab, _ = mesh.mask(skull, skin, "tetgen", max_volume=20.0)
    check_mask(p, t, f, lab, skull, skin, 1e-9)  # TetGen keeps the input facets: the polyhedra's volumes


@needs_tetwild
def test_tetwild_mask_between_spheres_is_within_its_envelope():
    skull, skin = icosphere(3, 10.0), icosphere(3, 20.0)
    p, t, f, lab, _ = mesh.mask(skull, skin, "tetwild", edge_length=2.5)
    check_mask(p, t, f, lab, skull, skin, 0.01)


@needs_tetgen
def test_volume_of_a_sphere():
    s = icosphere(3, 15.0)
    p, t, f, lab, _ = mesh.volume(s, "tetgen")
    q = mesh.quality(p, t)
    assert q["inverted"] == 0 and abs(q["volume"] - s.volume()) < 1e-9 * s.volume()
    assert np.all(lab == SKULL)


def test_bad_input_is_refused_with_its_reason(tmp_path, capsys):
    skull, skin = icosphere(1, 10.0), icosphere(1, 20.0)
    open_skin = surfaces.Surface(skin.v, skin.t[:-3], "open skin")
    with pytest.raises(MeshingError, match="open"):
        mesh.mask(skull, open_skin)
    with pytest.raises(MeshingError, match="not inside"):
        mesh.mask(icosphere(1, 10.0, centre=(50, 0, 0)), skin)
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    with pytest.raises(MeshingError, match="empty"):
        surfaces.read(empty)
    bad = skull.v.copy()
    bad[0, 0] = np.nan
    nan = write_stl(tmp_path / "nan.stl", surfaces.Surface(bad, skull.t))
    with pytest.raises(MeshingError, match="non-finite"):
        surfaces.read(nan)
    # The CLI: exit 2, the message, no output.
    s = write_stl(tmp_path / "skull.stl", skull)
    o = write_stl(tmp_path / "open.stl", open_skin)
    out = tmp_path / "m.vtu"
    assert main(["mask", "--skull", str(s), "--skin", str(o), "--out", str(out)]) == 2
    assert "open" in capsys.readouterr().err and not out.exists()


def test_missing_tetgen_says_how_to_install(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(MeshingError, match="apt-get install tetgen"):
        mesh.mask(icosphere(1, 10.0), icosphere(1, 20.0), "tetgen")


@pytest.mark.skipif(not REAL.exists(), reason=f"{REAL} not found (the development data is beside the project)")
@pytest.mark.parametrize("engine", ["tetgen", "tetwild"])
def test_real_mne_mask(engine, tmp_path, capsys):
    if not (tetgen.available() if engine == "tetgen" else tetwild.available()):
        pytest.skip(f"{engine} not installed")
    out = tmp_path / f"mask_{engine}.vtu"
    code = main(["mask", "--skull", str(REAL / "mne_sample_outer_skull.stl"), "--skin",
                 str(REAL / "mne_sample_outer_skin.stl"), "--engine", engine, "--out", str(out), "--json"])
    assert code == 0
    r = json.loads(capsys.readouterr().out)
    assert r["inverted"] == 0 and abs(r["volume_error"]) < 0.01, r
    assert set(r["labelled"]) == {"1", "2"} and sum(r["labelled"].values()) == r["boundary_faces"]
    exe = ROOT / "target" / "release" / "masque"
    if exe.exists():
        info = json.loads(subprocess.run([str(exe), "info", str(out), "--json"], capture_output=True, text=True,
                                         check=True).stdout)
        assert info["tets"] == r["tets"] and info["quality"]["inverted"] == 0
        assert info["boundary"]["watertight"] and info["labelled_faces"] == r["boundary_faces"]


def test_convert_keeps_the_mesh_and_refuses_bad_files(tmp_path, capsys):
    """STL → OBJ → PLY → VTU: the same points and triangles (the enclosed
    volume equal); an empty file, NaN coordinates and an unknown format exit 2
    and write nothing."""
    import meshio
    import numpy as np

    from meshing.__main__ import main
    from meshing.surfaces import read

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    src = tmp_path / "tet.stl"
    meshio.write(str(src), meshio.Mesh(v, [("triangle", t)]))
    prev = src
    for ext in ("obj", "ply", "vtu"):
        out = tmp_path / f"tet.{ext}"
        assert main(["convert", str(prev), str(out)]) == 0
        s = read(out)
        assert len(s.v) == 4 and len(s.t) == 4
        assert abs(s.volume() - 1 / 6) < 1e-12
        prev = out
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    assert main(["convert", str(empty), str(tmp_path / "x.obj")]) == 2
    assert "empty" in capsys.readouterr().err
    bad = tmp_path / "nan.obj"
    bad.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    assert main(["convert", str(bad), str(tmp_path / "y.stl")]) == 2
    assert "non-finite" in capsys.readouterr().err
    assert main(["convert", str(src), str(tmp_path / "z.unknownext")]) == 2
    assert not (tmp_path / "x.obj").exists() and not (tmp_path / "y.stl").exists()
    assert not (tmp_path / "z.unknownext").exists()


@needs_tetgen
@pytest.mark.parametrize("skull_r", [30.0, 15.0])
def test_a_cut_plane_closes_an_open_skin_with_a_rim(tmp_path, capsys, skull_r):
    """A skin sphere (r 50) opened below z = −35 (a scan ending at the neck),
    a skull sphere crossing the cutting plane z = −20 (r 30: the rim is an
    annulus, the skull's section its hole) or wholly above it (r 15: a disc,
    the skull a cavity): the mask on the kept side, its rim on the plane,
    every face labelled, the volume the clipped spheres' (analytic: ≤ 1.5 %
    for the faceted spheres), no inverted tet."""
    from meshing import RIM

    skin = icosphere(4, 50.0)
    keep = (skin.v[skin.t][:, :, 2] > -35).all(axis=1)
    open_skin = surfaces.Surface(skin.v, skin.t[keep], "open skin")
    skull = icosphere(3, skull_r)
    sp, kp = write_stl(tmp_path / "skin.stl", open_skin), write_stl(tmp_path / "skull.stl", skull)
    out = tmp_path / "mask.vtu"
    assert main(["mask", "--skull", str(kp), "--skin", str(sp), "--cut-plane", "0", "0", "-20", "0", "0", "-1",
                 "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["inverted"] == 0
    assert abs(r["volume_error"]) < 1e-6  # TetGen keeps the facets: the clipped polyhedra's volume
    import meshio

    m = meshio.read(str(out))
    p, tris = m.points, m.cells_dict["triangle"]
    lab = np.concatenate([np.asarray(d).ravel() for b, d in zip(m.cells, m.cell_data["patch"]) if b.type == "triangle"])
    assert set(lab.tolist()) == {SKULL, FACE, RIM}
    assert np.allclose(p[tris[lab == RIM]][:, :, 2], -20.0, atol=1e-6)
    assert np.all(p[:, 2] >= -20.0 - 1e-6)

    def above(R):  # volume of a sphere of radius R above z = −20
        h = R + min(20.0, R)
        return np.pi * h * h * (3 * R - h) / 3

    exact = above(50.0) - above(skull_r)
    assert abs(r["volume"] - exact) < 0.015 * exact, (r["volume"], exact)
    # An opening on the kept side cannot be closed by the plane.
    assert main(["mask", "--skull", str(kp), "--skin", str(sp), "--cut-plane", "0", "0", "-40", "0", "0", "-1",
                 "--out", str(tmp_path / "bad.vtu")]) == 2
    assert "opening off the cutting plane" in capsys.readouterr().err
    assert not (tmp_path / "bad.vtu").exists()
    assert main(["mask", "--skull", str(kp), "--skin", str(sp), "--cut-plane", "0", "0", "-20", "0", "0", "-1",
                 "--engine", "tetwild", "--out", str(tmp_path / "bad.vtu")]) == 2
    assert "needs --engine tetgen" in capsys.readouterr().err


def test_labels_are_masques():
    """One label vocabulary: meshing writes the patch numbers masque reads
    (src/mesh/labels.rs), so `masque match --exclude-patch rim` means the
    same faces on a meshing mask as on a phantom one."""
    import re
    from pathlib import Path
    import meshing

    rust = (Path(__file__).resolve().parents[2] / "src" / "mesh" / "labels.rs").read_text()
    table = {k: int(v) for k, v in re.findall(r"pub const (\w+): i32 = (\d+);", rust)}
    assert table, "no label constants found in src/mesh/labels.rs"
    for name in ("SKULL", "FACE", "EARS", "RIM", "FISSURE"):
        assert getattr(meshing, name) == table[name], name


def test_scaled_jacobian_is_vtks():
    """A regular tet scores 1, as in VTK and `masque info` (it scored 0.707);
    a flattened one its known value √2·det/(largest corner edge product)."""
    s = np.sqrt(2.0)
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) / s
    t = np.array([[0, 1, 2, 3]])
    if mesh.signed_volumes(p, t)[0] < 0:
        t = t[:, [0, 2, 1, 3]]
    assert abs(mesh.quality(p, t)["min_scaled_jacobian"] - 1.0) < 1e-12
    q = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0.1]], dtype=float)
    # Corner 0: det 0.1, edges 1·1·0.1 → 1; the largest product is at corner 1 or 2: |1|·√2·√1.01.
    expect = s * 0.1 / (1.0 * s * np.sqrt(1.01))
    assert abs(mesh.quality(q, np.array([[0, 1, 2, 3]]))["min_scaled_jacobian"] - expect) < 1e-12


@needs_tetgen
def test_meshing_errors_say_what_to_do(tmp_path, capsys):
    """Issue 24 item 11: advice that fits the engine, a message (not a
    traceback) for an unwritable output, a convert into a new folder, and a
    warning for a skull and a skin of different units."""
    sphere = icosphere(2, 10.0)
    open_s = surfaces.Surface(sphere.v, sphere.t[1:], "open sphere")
    with pytest.raises(MeshingError) as e:
        mesh.volume(open_s, "tetwild")
    assert "open" in str(e.value) and "--engine tetwild" not in str(e.value)
    with pytest.raises(MeshingError) as e:
        mesh.volume(open_s, "tetgen")
    assert "--engine tetwild" in str(e.value)
    skull, skin = write_stl(tmp_path / "skull.stl", icosphere(2, 10.0)), write_stl(tmp_path / "skin.stl", icosphere(2, 20.0))
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert main(["mask", "--skull", str(skull), "--skin", str(skin), "--out", str(blocker / "m.vtu")]) == 2
    assert "cannot write it" in capsys.readouterr().err
    out = tmp_path / "new" / "deeper" / "skin.vtk"
    assert main(["convert", str(skin), str(out)]) == 0 and out.exists()
    tiny = write_stl(tmp_path / "tiny.stl", icosphere(2, 0.01))
    main(["mask", "--skull", str(tiny), "--skin", str(skin), "--out", str(tmp_path / "units.vtu")])
    assert "same units" in capsys.readouterr().err
