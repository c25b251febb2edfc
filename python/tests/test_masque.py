"""The Python package against the command line on the same inputs: equal
numbers, numpy round trips, landmark files of Slicer and MeshLab, and the
exceptions bad input raises. Needs `masque` installed (`pip install .`) and
the CLI built (`cargo build --release`; or MASQUE_BIN naming it)."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import masque

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("MASQUE_BIN", str(ROOT / "target" / "release" / "masque"))
LANDMARKS = ROOT / "tests" / "data" / "landmarks"


def cli(*args):
    """Run the CLI with --json; its parsed output."""
    r = subprocess.run([BIN, *map(str, args), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def without_timings(x):
    """A report without its seconds (and rates), which differ run to run."""
    if isinstance(x, dict):
        return {
            k: without_timings(v)
            for k, v in x.items()
            if "seconds" not in k and "per_second" not in k and not k.endswith("_s")
            and k not in ("phases", "convergence_plot", "files")
        }
    if isinstance(x, list):
        return [without_timings(v) for v in x]
    return x


@pytest.fixture(scope="session")
def db(tmp_path_factory):
    d = tmp_path_factory.mktemp("phantom") / "db"
    r = subprocess.run([BIN, "phantom", "--subjects", "3", "--level", "3", "--out", str(d)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return d


# ------------------------------------------------------------ arrays and files


def test_a_surface_round_trips_through_numpy_and_every_format(db, tmp_path):
    p, t = masque.read_surface(db / "S00" / "face.vtp")
    assert p.dtype == np.float64 and p.shape[1] == 3
    assert t.dtype == np.int64 and t.shape[1] == 3
    for ext in ["obj", "ply", "vtp", "vtk", "off"]:
        f = tmp_path / f"face.{ext}"
        masque.write_surface(f, (p, t))
        p2, t2 = masque.read_surface(f)
        np.testing.assert_array_equal(t2, t)
        np.testing.assert_allclose(p2, p, rtol=0, atol=1e-12)
    # int32 triangles and float32 points are accepted (converted).
    masque.write_surface(tmp_path / "c.obj", (p.astype(np.float32), t.astype(np.int32)))


def test_a_tet_mesh_round_trips_with_its_fields(db, tmp_path):
    p, t, data = masque.read_tet_mesh(db / "S00" / "mask.vtu")
    assert t.shape[1] == 4
    masque.write_tet_mesh(tmp_path / "m.vtu", (p, t))
    p2, t2, _ = masque.read_tet_mesh(tmp_path / "m.vtu")
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(p2, p)


def test_meshio_objects_are_surfaces():
    meshio = pytest.importorskip("meshio")
    p = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], float)
    t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    m = meshio.Mesh(p, [("triangle", t)])
    q = np.array([[1.0, 1.0, 1.0], [20.0, 0.0, 0.0]])
    np.testing.assert_array_equal(masque.signed_distance(m, q), masque.signed_distance((p, t), q))
    back = masque.to_meshio(p, t)
    assert back.cells[0].type == "triangle"


def test_pyvista_objects_are_surfaces_and_tet_meshes(db, tmp_path):
    pytest.importorskip("pyvista")
    p, t = masque.read_surface(db / "S00" / "face.vtp")
    q = np.array([[0.0, 0.0, 0.0], [0.0, 200.0, 0.0]])
    poly = masque.to_pyvista(p, t)
    np.testing.assert_array_equal(masque.signed_distance(poly, q), masque.signed_distance((p, t), q))
    P, T, _ = masque.read_tet_mesh(db / "S00" / "mask.vtu")
    grid = masque.to_pyvista(P, T)
    masque.write_tet_mesh(tmp_path / "g.vtu", grid)
    np.testing.assert_array_equal(masque.read_tet_mesh(tmp_path / "g.vtu")[1], T)


# ------------------------------------------------------------ against the CLI


def test_distance_equals_the_cli(db):
    a, b = db / "S00" / "skull.stl", db / "S01" / "skull.stl"
    assert without_timings(masque.distance(a, b)) == without_timings(cli("distance", a, b))
    # The same from arrays as from the file.
    assert masque.distance(masque.read_surface(a), b) == masque.distance(a, b)


def test_signed_distance_equals_the_cli(db, tmp_path):
    s = db / "S00" / "face.vtp"
    rng = np.random.default_rng(3)
    q = rng.uniform(-120, 120, size=(200, 3))
    np.savetxt(tmp_path / "q.txt", q, fmt="%.17g")
    r = subprocess.run([BIN, "sdf", "--surface", s, "--points", tmp_path / "q.txt", "--out", tmp_path / "d.csv"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    want = np.loadtxt(tmp_path / "d.csv", delimiter=",", skiprows=1)[:, 3]
    np.testing.assert_array_equal(masque.signed_distance(s, q), want)


def test_match_of_two_skull_volumes_equals_the_cli(db, tmp_path):
    template, target = db / "S00" / "skull_volume.vtu", db / "S01" / "skull.stl"
    want = cli("match", "--template", template, "--target-surface", target, "--out", tmp_path / "m.vtu")
    got = masque.match(template, target)
    assert without_timings(got.report) == without_timings(want)
    p, t, _ = masque.read_tet_mesh(tmp_path / "m.vtu")
    np.testing.assert_array_equal(got.points, p)
    np.testing.assert_array_equal(got.tets, t)
    assert got.point_data["displacement"].shape == (len(p), 3)
    # A progress callback sees every iteration.
    seen = []
    masque.match(template, target, max_iter=5, progress=lambda i, n, e: seen.append(i))
    assert seen and seen[-1] <= 5 and increasing(seen)


def increasing(seen):
    return all(b > a for a, b in zip(seen, seen[1:]))


def test_wrap_equals_the_cli(db, tmp_path):
    scan = db / "S00" / "skull_scan.stl"
    want = cli("wrap", "--input", scan, "--resolution", "3", "--out", tmp_path / "w.vtp")
    got = masque.wrap(scan, resolution=3)
    assert without_timings(got.report) == without_timings(want)
    p, t = masque.read_surface(tmp_path / "w.vtp")
    np.testing.assert_array_equal(got.points, p)
    np.testing.assert_array_equal(got.triangles, t)


def test_osteotomy_equals_the_cli(db, tmp_path):
    plan = ROOT / "plans" / "lefort1_advance5.toml"
    mask, lms = db / "S00" / "mask.vtu", db / "S00" / "landmarks.csv"
    want = cli("osteotomy", "--mask", mask, "--plan", plan, "--landmarks", lms, "--out", tmp_path / "o",
               "--no-render")
    got = masque.osteotomy(mask, plan, landmarks=lms, out=tmp_path / "p")
    assert without_timings(got) == without_timings(want)
    for f in ["tissue.vtu", "skin_after.vtp", "landmarks.csv", "landmarks_after.mrk.json", "report.json"]:
        assert (tmp_path / "p" / f).exists(), f
    # The plan as a dict and the landmarks as objects: the same prediction.
    import tomllib

    d = tomllib.loads(plan.read_text())
    again = masque.osteotomy(mask, d, landmarks=masque.read_landmarks(lms))
    assert again["landmarks"] == got["landmarks"]


def test_phantom_equals_the_cli(tmp_path):
    want = cli("phantom", "--subjects", "2", "--level", "2", "--out", tmp_path / "a")
    got = masque.phantom(tmp_path / "b", subjects=2, level=2)
    assert got == want
    for f in ["S00/skull.stl", "S01/mask.vtu", "S01/landmarks.csv"]:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


# ------------------------------------------------------------ landmarks


def test_every_landmark_format_reads_the_same_points_in_lps():
    want = np.array([[1.5, -95.25, 30.125], [0.0, -110.5, 0.75], [-0.25, -98.0, -55.5]])
    for f in ["three.csv", "slicer5_lps.mrk.json", "slicer_ras.mrk.json", "slicer5_lps.fcsv",
              "slicer46_ras.fcsv", "meshlab.pp"]:
        l = masque.read_landmarks(LANDMARKS / f)
        assert [x.name for x in l] == ["nasion", "pronasale", "pogonion"], f
        np.testing.assert_allclose(np.array([x.point for x in l]), want, rtol=0, atol=1e-12, err_msg=f)


def test_written_landmarks_read_back_and_ras_is_lps_mirrored(tmp_path):
    pts = {"a": [1.0, 2.0, 3.0], "b": [-4.0, 5.5, 6.25]}
    for ext in ["csv", "mrk.json", "fcsv", "pp"]:
        masque.write_landmarks(tmp_path / f"l.{ext}", pts)
        back = masque.read_landmarks(tmp_path / f"l.{ext}")
        np.testing.assert_allclose([x.point for x in back], list(pts.values()), atol=1e-6)
    doc = json.loads((tmp_path / "l.mrk.json").read_text())
    assert doc["markups"][0]["coordinateSystem"] == "LPS"
    doc["markups"][0]["coordinateSystem"] = "RAS"
    (tmp_path / "r.mrk.json").write_text(json.dumps(doc))
    ras = masque.read_landmarks(tmp_path / "r.mrk.json")
    np.testing.assert_array_equal([x.point for x in ras], [[-1.0, -2.0, 3.0], [4.0, -5.5, 6.25]])


# ------------------------------------------------------------ bad input


def test_bad_input_raises_value_error_with_the_cli_message(db, tmp_path):
    p, t = masque.read_surface(db / "S00" / "skull.stl")
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        masque.signed_distance((p[:, :2], t), p)
    with pytest.raises(ValueError, match="integer indices"):
        masque.write_surface(tmp_path / "x.obj", (p, t.astype(float)))
    with pytest.raises(ValueError, match="real numbers"):
        masque.distance((p.astype(complex), t), (p, t))
    with pytest.raises(ValueError, match="out of range"):
        masque.distance((p, t + len(p)), (p, t))
    with pytest.raises(ValueError, match="no control points"):
        masque.read_landmarks(LANDMARKS / "empty.mrk.json")
    with pytest.raises(ValueError, match="unknown coordinateSystem 'IJK'"):
        masque.read_landmarks(LANDMARKS / "ijk.mrk.json")
    with pytest.raises(ValueError, match="the output must end in"):
        masque.write_surface(tmp_path / "x.txt", (p, t))
    with pytest.raises(ValueError, match="metric 'fast'"):
        masque.match(db / "S00" / "skull_volume.vtu", db / "S01" / "skull.stl", metric="fast")
    with pytest.raises(TypeError):
        masque.wrap(db / "S00" / "skull_scan.stl", iteratons=3)  # a typo in a keyword
    with pytest.raises(OSError):
        masque.read_surface(tmp_path / "nowhere.stl")
    with pytest.raises(ValueError):
        masque.osteotomy(db / "S00" / "mask.vtu", {"materials": {"default": {"E": -1, "nu": 0.3}}})
    bad = tmp_path / "nan.csv"
    bad.write_text("name,x,y,z\nnasion,nan,0,0\n")
    with pytest.raises(ValueError, match="not finite"):
        masque.read_landmarks(bad)


def test_reconstruct_equals_the_cli(db, tmp_path):
    skull = db / "S00" / "skull.stl"
    want = cli("reconstruct", "--db", db, "--skull", skull, "--out", tmp_path / "cli")
    got = masque.reconstruct(db, skull, tmp_path / "py")
    assert without_timings(got.report) == without_timings(want)
    p, t = masque.read_surface(tmp_path / "py" / "face.vtp")
    np.testing.assert_array_equal(got.points, p)
    np.testing.assert_array_equal(got.triangles, t)
    assert (tmp_path / "py" / "face.vtp").read_bytes() == (tmp_path / "cli" / "face.vtp").read_bytes()


def test_mesh_objects_and_options_users_pass(db, tmp_path):
    meshio = pytest.importorskip("meshio")
    p, t = masque.read_surface(db / "S00" / "face.stl")
    assert len(p) == 642, "read_surface merges an STL soup, as every command does"
    # A Gmsh-style mesh: the triangles in two blocks, joined; meshio's float connectivity accepted.
    h = len(t) // 2
    two = meshio.Mesh(p, [("triangle", t[:h]), ("triangle", t[h:].astype(float))])
    assert masque.distance(two, (p, t))["hausdorff"] < 1e-9
    quads = meshio.Mesh(p, [("triangle", t), ("quad", np.array([[0, 1, 2, 3]]))])
    with pytest.raises(ValueError, match="quad cells"):
        masque.distance(quads, (p, t))
    vol = meshio.read(db / "S00" / "skull_volume.vtu")
    r = masque.match(vol, db / "S01" / "skull.stl", max_iter=2)
    assert r.report["iterations"] <= 2
    with pytest.raises(ValueError, match="max_iter must be at least 1"):
        masque.match(vol, db / "S01" / "skull.stl", max_iter=-1)
    with pytest.raises(ValueError, match="subjects must be at least 1"):
        masque.phantom(tmp_path / "x", subjects=-1)
    # One patch name, not its letters (the skull volume has no boundary labels: refused).
    with pytest.raises(ValueError, match="patch 1 is to be left out"):
        masque.match(db / "S00" / "skull_volume.vtu", db / "S01" / "skull.stl", max_iter=2, exclude_patch="skull")
    # A progress callback that raises: its exception, once the work is done.
    def bad(*_):
        raise RuntimeError("my callback")
    with pytest.raises(RuntimeError, match="my callback"):
        masque.match(db / "S00" / "skull_volume.vtu", db / "S01" / "skull.stl", max_iter=2, progress=bad)
    with pytest.raises(ValueError, match="progress"):
        masque.match(db / "S00" / "skull_volume.vtu", db / "S01" / "skull.stl", max_iter=2, progress="yes")


def test_osteotomy_warns_as_the_cli_of_landmarks_off_the_skin(db):
    plan = ROOT / "plans" / "lefort1_advance5.toml"
    lms = masque.read_landmarks(db / "S00" / "landmarks.csv")
    # Copied off Slicer's GUI (RAS) into an LPS computation: 10 mm and more off the skin.
    wrong = {l.name: l.point * [-1, -1, 1] for l in lms if l.surface == "face"}
    with pytest.warns(UserWarning, match="from the mask's skin"):
        masque.osteotomy(db / "S00" / "mask.vtu", plan, landmarks=wrong, render=False)
    # The plan as the text of its file, and a numpy value in a dict.
    import tomllib

    d = tomllib.loads(plan.read_text())
    d["materials"]["default"]["E"] = np.float64(d["materials"]["default"]["E"])
    a = masque.osteotomy(db / "S00" / "mask.vtu", d, render=False)
    b = masque.osteotomy(db / "S00" / "mask.vtu", plan.read_text(), render=False)
    assert a["max_skin_displacement"] == b["max_skin_displacement"]
    d["materials"]["default"]["E"] = float("nan")
    with pytest.raises(ValueError, match="not finite"):
        masque.osteotomy(db / "S00" / "mask.vtu", d)
    P, T, _ = masque.read_tet_mesh(db / "S00" / "mask.vtu")
    with pytest.raises(ValueError, match="pass the path"):
        masque.osteotomy((P, T), plan)
