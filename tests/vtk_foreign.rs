//! VTK files written by other tools (meshio, VTK itself) in every encoding
//! they use: ascii, inline base64 (zlib-compressed or not), appended raw with
//! zlib, legacy 5.1 ascii and binary. All hold the same 2×1×1 box of 12 tets
//! with point data `u` = (0.1x, −0.2y, 0.3z) and `region` = 1, 2, 1, 2, …
//! (regenerate with tests/data/make_fixtures.py).
use masque::io;
use masque::mesh::DataValues;
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

#[test]
fn reads_tet_meshes_from_meshio_and_vtk() {
    for name in [
        "meshio_ascii.vtu",
        "meshio_zlib.vtu",
        "meshio_raw.vtu",
        "meshio_legacy.vtk",
        "vtk_zlib.vtu",
        "vtk_ascii.vtk",
        "vtk_binary.vtk",
    ] {
        let m = io::read_tet_mesh(&data(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((m.vertices.len(), m.tets.len()), (12, 12), "{name}");
        assert!(
            (m.volume() - 2.0).abs() < 1e-12,
            "{name}: volume {}",
            m.volume()
        );
        let expect: Vec<i32> = (0..12).map(|t| t % 2 + 1).collect();
        assert_eq!(m.regions, expect, "{name}");
        let u = m.data.point("u").unwrap_or_else(|| panic!("{name}: no u"));
        assert_eq!(u.components, 3);
        let DataValues::F64(v) = &u.values else {
            panic!("{name}: u not float")
        };
        for (i, p) in m.vertices.iter().enumerate() {
            let e = [0.1 * p.x, -0.2 * p.y, 0.3 * p.z];
            for c in 0..3 {
                assert!((v[3 * i + c] - e[c]).abs() < 1e-12, "{name}: u[{i}]");
            }
        }
    }
}

#[test]
fn reads_surfaces_from_vtk() {
    for name in ["vtk_surface.vtp", "vtk_surface.vtk"] {
        let s = io::read_surface(&data(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.triangles.len(), 2 * (2 + 2 + 1 + 1 + 2 + 2), "{name}");
        assert!((s.area() - 10.0).abs() < 1e-9, "{name}: area {}", s.area());
        assert!(s.data.point("u").is_some(), "{name}");
    }
}

#[test]
fn damaged_foreign_files_are_refused_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "meshio_zlib.vtu",
        "vtk_zlib.vtu",
        "vtk_binary.vtk",
        "meshio_ascii.vtu",
    ] {
        let bytes = std::fs::read(data(name)).unwrap();
        // XML must end with </VTKFile>. A legacy file has no end marker: a cut
        // between two sections (or in its trailing METADATA) leaves a valid
        // shorter file, so legacy cuts are taken inside data blocks.
        let cuts = if name.ends_with(".vtk") {
            [bytes.len() / 3, bytes.len() / 2]
        } else {
            [bytes.len() / 3, bytes.len() - 5]
        };
        for cut in cuts {
            let p = dir.path().join(format!("cut_{cut}_{name}"));
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let e = io::read_tet_mesh(&p).expect_err(name);
            assert!(
                e.is_input_error() && e.to_string().contains("cut_"),
                "{name}: {e}"
            );
        }
    }
}
