"""python -m meshing mask|volume|isosurface|convert … (see the package docs)."""
import argparse
import json
import sys
from pathlib import Path

from . import mesh, surfaces
from .errors import MeshingError


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m meshing")
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("mask", help="tets of the soft tissue between a closed skull and a closed skin surface")
    m.add_argument("--skull", type=Path, required=True)
    m.add_argument("--skin", type=Path, required=True)
    m.add_argument("--cut-plane", type=float, nargs=6, metavar=("PX", "PY", "PZ", "NX", "NY", "NZ"),
                   help="keep the side opposite the normal and close the cut with a planar rim (patch 4, 'rim'); "
                        "the skin may be an open scan whose opening lies beyond the plane (TetGen)")
    v = sub.add_parser("volume", help="tets of a closed surface's inside (e.g. a skull volume for skull matching)")
    v.add_argument("--surface", type=Path, required=True)
    iso = sub.add_parser("isosurface", help="CT/MR volume → one closed surface per threshold (marching cubes)")
    iso.add_argument("--volume", type=Path, required=True)
    iso.add_argument("--threshold", action="append", required=True, metavar="NAME=VALUE",
                     help="e.g. bone=300 or skin=-300 (CT, HU); repeat for several tissues")
    iso.add_argument("--min-island", type=int, default=1000, help="drop components of fewer voxels")
    iso.add_argument("--artefact", type=Path, help="a volume of the same grid, nonzero where voxels are ignored")
    iso.add_argument("--fill", action="store_true", help="fill inner cavities (a skin: the head is solid)")
    iso.add_argument("--largest", action="store_true", help="keep only the largest connected surface")
    iso.add_argument("--hausdorff", type=float, help="decimate (pymeshlab quadric edge collapse) to as few triangles as keep the measured "
                          "Hausdorff distance to the raw isosurface within H (world units)")
    iso.add_argument("--out", type=Path, required=True, help="folder: NAME.stl per threshold")
    iso.add_argument("--json", action="store_true")
    cv = sub.add_parser("convert", help="a mesh from one format to another (meshio: STL, OBJ, PLY, OFF, VTK, VTU, VTP, …)")
    cv.add_argument("input", type=Path)
    cv.add_argument("output", type=Path)
    for p in (m, v):
        p.add_argument("--engine", choices=["tetgen", "tetwild"], default="tetgen")
        p.add_argument("--max-volume", type=float, help="TetGen: largest tet volume (mm³)")
        p.add_argument("--edge-length", type=float, help="fTetWild: target edge length (mm)")
        p.add_argument("--out", type=Path, required=True)
        p.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.cmd == "isosurface":
        return _isosurface(a)
    if a.cmd == "convert":
        return _convert(a)
    try:
        if a.out.suffix.lower() != ".vtu":
            raise MeshingError(f"{a.out}: the output must be a .vtu")
        if a.cmd == "mask" and a.cut_plane:
            if a.engine != "tetgen":
                raise MeshingError("--cut-plane needs --engine tetgen (the rim is a TetGen facet with a hole)")
            skull, skin = surfaces.read(a.skull), surfaces.read(a.skin)
            p, t, f, lab, secs, expected = mesh.mask_cut(skull, skin, a.cut_plane[:3], a.cut_plane[3:],
                                                         a.max_volume)
        elif a.cmd == "mask":
            skull, skin = surfaces.read(a.skull), surfaces.read(a.skin)
            p, t, f, lab, secs = mesh.mask(skull, skin, a.engine, a.max_volume, a.edge_length)
            expected = skin.outward().volume() - skull.outward().volume()
        else:
            s = surfaces.read(a.surface)
            p, t, f, lab, secs = mesh.volume(s, a.engine, a.max_volume, a.edge_length)
            expected = s.outward().volume()
        q = mesh.quality(p, t)
        if q["inverted"]:
            raise MeshingError(f"the {a.engine} mesh has {q['inverted']} inverted tets")
        try:
            a.out.parent.mkdir(parents=True, exist_ok=True)
            mesh.write_vtu(a.out, p, t, f, lab)
        except OSError as e:  # a read-only folder: a message, not a traceback
            raise MeshingError(f"{a.out}: cannot write it ({e.strerror or e})") from None
    except MeshingError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    report = {"engine": a.engine, "seconds": secs, **q, "expected_volume": expected,
              "volume_error": (q["volume"] - expected) / expected, "boundary_faces": int(len(f)),
              "labelled": {str(k): int((lab == k).sum()) for k in sorted(set(lab.tolist()))}, "out": str(a.out)}
    if a.json:
        print(json.dumps(report, indent=1))
    else:
        print(f"wrote {a.out}: {q['nodes']} nodes, {q['tets']} tets ({a.engine}, {secs:.1f} s); volume {q['volume']:.1f} "
              f"(expected {expected:.1f}, {100 * report['volume_error']:+.2f} %); min scaled Jacobian "
              f"{q['min_scaled_jacobian']:.3f}, min dihedral {q['min_dihedral_deg']:.1f}°, inverted {q['inverted']}; "
              f"boundary faces by patch {report['labelled']}")
    return 0


def _convert(a):
    """Read any meshio format, check it (points finite, cells in range, not
    empty), write the other; nothing is written on error."""
    import meshio
    import numpy as np

    try:
        if not a.input.exists():
            raise MeshingError(f"{a.input}: no such file")
        if a.input.stat().st_size == 0:
            raise MeshingError(f"{a.input}: the file is empty")
        try:
            m = meshio.read(str(a.input))
        except Exception as e:
            raise MeshingError(f"{a.input}: not a readable mesh ({e})") from None
        if len(m.points) == 0 or not m.cells:
            raise MeshingError(f"{a.input}: holds no points or no cells")
        if not np.all(np.isfinite(m.points)):
            raise MeshingError(f"{a.input}: has non-finite (NaN or infinite) coordinates")
        for c in m.cells:
            if c.data.size and (c.data.min() < 0 or c.data.max() >= len(m.points)):
                raise MeshingError(f"{a.input}: a {c.type} cell refers to a point that does not exist")
        try:
            a.output.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise MeshingError(f"{a.output.parent}: cannot create the folder ({e.strerror or e})") from None
        try:
            meshio.write(str(a.output), m)
        except OSError as e:
            raise MeshingError(f"{a.output}: cannot write it ({e.strerror or e})") from None
        except Exception as e:
            if a.output.exists():
                a.output.unlink()
            raise MeshingError(f"{a.output}: cannot write this mesh in this format ({e})") from None
    except MeshingError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    counts = ", ".join(f"{len(c.data)} {c.type}" for c in m.cells)
    print(f"{a.input} → {a.output}: {len(m.points)} points, {counts}")
    return 0


def _isosurface(a):
    from . import isosurface

    try:
        data, affine = isosurface.read_volume(a.volume)
        art = None
        if a.artefact:
            art_data, _ = isosurface.read_volume(a.artefact)
            if art_data.shape != data.shape:
                raise MeshingError(f"{a.artefact}: grid {art_data.shape} differs from the volume's {data.shape}")
            art = art_data != 0
        results, surfaces_out = [], []
        for spec in a.threshold:
            name, _, value = spec.partition("=")
            try:
                t = float(value)
            except ValueError:
                raise MeshingError(f"--threshold {spec}: expected NAME=VALUE, e.g. bone=300") from None
            s, removed = isosurface.surface(data, affine, t, a.min_island, art, name, a.fill, a.largest)
            raw, raw_volume = len(s.t), s.volume()
            measured = None
            if a.hausdorff:
                s, measured = isosurface.remesh(s, a.hausdorff)
                from .surfaces import check_closed

                check_closed(s)
            surfaces_out.append((name, s))
            results.append({"name": name, "threshold": t, "islands_removed": removed, "triangles_raw": raw,
                            "triangles": int(len(s.t)), "remeshed": measured is not None,
                            "hausdorff_bound": a.hausdorff, "hausdorff_measured": measured,
                            "volume_raw": raw_volume, "volume": s.volume(),
                            "out": str(a.out / f"{name}.stl")})
        a.out.mkdir(parents=True, exist_ok=True)
        import meshio

        for name, s in surfaces_out:
            meshio.write(str(a.out / f"{name}.stl"), meshio.Mesh(s.v, [("triangle", s.t)]))
    except MeshingError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps({"volume": str(a.volume), "grid": list(data.shape), "surfaces": results}, indent=1))
    else:
        for r in results:
            print(f"{r['name']} (≥ {r['threshold']:g}): {r['triangles_raw']} triangles"
                  + (f" → {r['triangles']} after remeshing (Hausdorff distance to the raw isosurface "
                     f"{r['hausdorff_measured']:.3g} ≤ {r['hausdorff_bound']:g})" if r["remeshed"] else "")
                  + f", {r['islands_removed']} islands removed, enclosed volume {r['volume']:.1f}; wrote {r['out']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
