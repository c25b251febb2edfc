//! Mesh topology and file I/O: round trips through every format, and the
//! errors that bad files must give.
use masque::io::{self, PlyFormat, StlFormat};
use masque::mesh::{generate, quality, topology, DataArray, TetMesh, TriMesh};
use nalgebra::Point3;
use std::path::Path;

fn sphere() -> TriMesh {
    let mut s = generate::icosphere(2);
    for p in &mut s.vertices {
        *p = Point3::from(p.coords * 10.0 + nalgebra::Vector3::new(1.0, 2.0, 3.0));
    }
    s
}

fn same_surface(a: &TriMesh, b: &TriMesh, tol: f64) {
    let mut b = b.clone();
    topology::merge_duplicate_vertices(&mut b, 0.0);
    assert_eq!(a.triangles.len(), b.triangles.len());
    assert_eq!(a.vertices.len(), b.vertices.len());
    // Same triangles, as point triples (vertex order may differ after merging).
    for t in 0..a.triangles.len() {
        let pa = a.triangle(t);
        let pb = b.triangle(t);
        for k in 0..3 {
            assert!(
                (pa[k] - pb[k]).norm() <= tol,
                "triangle {t} differs: {pa:?} vs {pb:?}"
            );
        }
    }
}

#[test]
fn surface_round_trips_through_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let s = sphere();
    let cases: Vec<(&str, f64)> = vec![
        ("a.obj", 0.0),
        ("a.off", 0.0),
        ("a.ply", 0.0),
        ("a.vtp", 0.0),
        ("a.vtk", 0.0),
        ("a.stl", 1e-5),
    ];
    for (name, tol) in cases {
        let p = dir.path().join(name);
        io::write_surface(&p, &s).unwrap();
        let r = io::read_surface(&p).unwrap();
        same_surface(&s, &r, tol);
    }
    for (name, f) in [
        ("asc.stl", StlFormat::Ascii),
        ("bin.stl", StlFormat::Binary),
    ] {
        let p = dir.path().join(name);
        io::write_stl(&p, &s, f).unwrap();
        same_surface(&s, &io::read_surface(&p).unwrap(), 1e-5);
    }
    for (name, f) in [
        ("a1.ply", PlyFormat::Ascii),
        ("a2.ply", PlyFormat::BinaryLittleEndian),
        ("a3.ply", PlyFormat::BinaryBigEndian),
    ] {
        let p = dir.path().join(name);
        io::write_ply(&p, &s, f).unwrap();
        same_surface(&s, &io::read_surface(&p).unwrap(), 0.0);
    }
}

#[test]
fn surface_data_and_patches_round_trip_through_vtp() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = sphere();
    s.patches = (0..s.triangles.len() as i32).map(|t| t % 3).collect();
    let d: Vec<f64> = s.vertices.iter().map(|p| p.x * 0.5).collect();
    s.data
        .set_point(DataArray::scalars("signed_distance", d.clone()));
    let p = dir.path().join("s.vtp");
    io::write_surface(&p, &s).unwrap();
    let r = io::read_surface(&p).unwrap();
    assert_eq!(r.patches, s.patches);
    assert_eq!(
        r.data.point("signed_distance").unwrap().values,
        masque::mesh::DataValues::F64(d)
    );
}

fn labelled_box() -> TetMesh {
    let mut m = generate::box_tets(Point3::origin(), Point3::new(2.0, 1.0, 1.0), [4, 2, 2]);
    m.regions = (0..m.tets.len() as i32)
        .map(|t| if t % 2 == 0 { 1 } else { 2 })
        .collect();
    m.faces = topology::boundary_triangles(&m);
    m.face_patches = m
        .faces
        .iter()
        .map(|f| {
            if f.iter().all(|&v| m.vertices[v].z < 1e-12) {
                7
            } else {
                3
            }
        })
        .collect();
    let u: Vec<_> = m.vertices.iter().map(|p| p.coords * 0.1).collect();
    m.data.set_point(DataArray::vectors("displacement", &u));
    m.data.set_point(DataArray::labels(
        "fixed",
        m.vertices.iter().map(|p| (p.x < 1e-9) as i32).collect(),
    ));
    m.data.set_cell(DataArray::scalars(
        "von_mises",
        (0..m.tets.len()).map(|t| t as f64 * 0.5).collect(),
    ));
    m
}

#[test]
fn tet_mesh_round_trips_through_vtu_and_legacy_vtk() {
    let dir = tempfile::tempdir().unwrap();
    let m = labelled_box();
    for name in ["m.vtu", "m.vtk"] {
        let p = dir.path().join(name);
        io::write_tet_mesh(&p, &m).unwrap();
        let r = io::read_tet_mesh(&p).unwrap();
        assert_eq!(r.vertices, m.vertices, "{name}");
        assert_eq!(r.tets, m.tets, "{name}");
        assert_eq!(r.regions, m.regions, "{name}");
        assert_eq!(r.faces, m.faces, "{name}");
        assert_eq!(r.face_patches, m.face_patches, "{name}");
        for a in &m.data.point {
            assert_eq!(
                r.data.point(&a.name),
                Some(a),
                "{name}: point data {}",
                a.name
            );
        }
        assert_eq!(r.data.cell("von_mises"), m.data.cell("von_mises"), "{name}");
        // The boundary of the read mesh gets its patches from the labelled faces.
        let b = topology::extract_boundary(&r);
        assert_eq!(
            b.surface.patches.iter().filter(|&&p| p == 7).count(),
            2 * 4 * 2
        );
    }
}

#[test]
fn boundary_is_closed_outward_and_maps_to_volume_nodes() {
    let m = generate::box_tets(Point3::origin(), Point3::new(3.0, 2.0, 1.0), [3, 4, 5]);
    let b = topology::extract_boundary(&m);
    // 2·(3·4 + 4·5 + 3·5) squares, two triangles each.
    assert_eq!(b.surface.triangles.len(), 2 * 2 * (12 + 20 + 15));
    let t = topology::surface_topology(&b.surface);
    assert!(t.watertight && t.manifold && t.oriented, "{t:?}");
    assert_eq!(t.euler_characteristic, 2);
    // Outward: the enclosed volume equals the mesh volume (positive).
    assert!((b.surface.signed_volume() - 6.0).abs() < 1e-12);
    assert!((m.volume() - 6.0).abs() < 1e-12);
    for (i, &v) in b.to_volume.iter().enumerate() {
        assert_eq!(b.surface.vertices[i], m.vertices[v]);
    }
    // Shell: two boundary components, inner one oriented towards the centre.
    let shell = generate::spherical_shell(Point3::origin(), 1.0, 2.0, 2, 3);
    let sb = topology::extract_boundary(&shell);
    assert_eq!(topology::surface_components(&sb.surface).1, 2);
    let q = quality::tet_quality(&shell);
    assert_eq!(q.inverted, 0);
    assert!(q.min_scaled_jacobian > 0.2, "{q:?}");
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 7.0;
    assert!((sb.surface.signed_volume() - shell.volume()).abs() < 1e-9 * exact);
}

#[test]
fn merging_an_stl_soup_restores_the_closed_surface() {
    let dir = tempfile::tempdir().unwrap();
    let s = sphere();
    let p = dir.path().join("soup.stl");
    io::write_surface(&p, &s).unwrap();
    let mut soup = io::read_surface(&p).unwrap();
    assert_eq!(soup.vertices.len(), 3 * s.triangles.len());
    assert!(!topology::surface_topology(&soup).watertight);
    let removed = topology::merge_duplicate_vertices(&mut soup, 0.0);
    assert_eq!(removed, 3 * s.triangles.len() - s.vertices.len());
    let t = topology::surface_topology(&soup);
    assert!(t.watertight && t.manifold && t.oriented);
    assert_eq!(t.euler_characteristic, 2);
}

#[test]
fn topology_checks_detect_defects() {
    let s = sphere();
    // A hole: drop one triangle.
    let mut holed = s.clone();
    holed.triangles.pop();
    let t = topology::surface_topology(&holed);
    assert!(!t.watertight && t.boundary_edges == 3);
    // A flipped triangle.
    let mut flipped = s.clone();
    flipped.triangles[0].swap(1, 2);
    let t = topology::surface_topology(&flipped);
    assert!(t.watertight && !t.oriented && t.inconsistently_oriented_edges == 3);
    // Two spheres sharing one vertex: a non-manifold vertex, two components otherwise.
    let mut two = s.clone();
    let n = two.vertices.len();
    let shift = s.vertices[0] - s.vertices[s.vertices.len() - 1];
    two.vertices.extend(
        s.vertices
            .iter()
            .map(|p| p + shift * 0.0 + nalgebra::Vector3::new(30.0, 0.0, 0.0)),
    );
    two.triangles
        .extend(s.triangles.iter().map(|t| t.map(|v| v + n)));
    assert_eq!(topology::surface_components(&two).1, 2);
    // Glue: make vertex n (first of copy) the same index as vertex 0.
    let mut glued = two.clone();
    for t in glued.triangles.iter_mut() {
        for v in t.iter_mut() {
            if *v == n {
                *v = 0;
            }
        }
    }
    let t = topology::surface_topology(&glued);
    assert_eq!(t.non_manifold_vertices, 1);
    assert!(!t.manifold);
    // Three triangles on one edge.
    let fin = TriMesh::new(
        vec![
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, -1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        ],
        vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]],
    );
    assert_eq!(topology::surface_topology(&fin).non_manifold_edges, 1);
}

#[test]
fn scaled_jacobian_is_one_for_regular_and_negative_for_inverted() {
    let s = (8.0f64 / 9.0).sqrt();
    let reg = [
        Point3::new(0.0, 0.0, 1.0),
        Point3::new(s, 0.0, -1.0 / 3.0),
        Point3::new(-s / 2.0, (2.0f64 / 3.0).sqrt(), -1.0 / 3.0),
        Point3::new(-s / 2.0, -(2.0f64 / 3.0).sqrt(), -1.0 / 3.0),
    ];
    let q = quality::tet_scaled_jacobian(&reg);
    let inv = [reg[0], reg[2], reg[1], reg[3]];
    let qi = quality::tet_scaled_jacobian(&inv);
    assert!((q.abs() - 1.0).abs() < 1e-12 && (qi + q).abs() < 1e-12);
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

fn err_text(r: masque::Result<impl std::fmt::Debug>) -> (String, bool) {
    let e = r.expect_err("expected an error");
    (e.to_string(), e.is_input_error())
}

#[test]
fn bad_files_give_clear_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = sphere();
    // Empty files of every format.
    for name in [
        "e.stl", "e.obj", "e.ply", "e.off", "e.vtp", "e.vtu", "e.vtk",
    ] {
        let p = d.join(name);
        write(&p, b"");
        let (msg, input) = if name.ends_with(".vtu") {
            err_text(io::read_tet_mesh(&p))
        } else {
            err_text(io::read_surface(&p))
        };
        assert!(
            input && msg.contains(name) && msg.contains("empty"),
            "{name}: {msg}"
        );
    }
    // Truncated binary STL.
    let p = d.join("t.stl");
    io::write_stl(&p, &s, StlFormat::Binary).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    write(&p, &bytes[..bytes.len() - 17]);
    let (msg, input) = err_text(io::read_surface(&p));
    assert!(input && msg.contains("truncated"), "{msg}");
    // Binary garbage.
    let garbage: Vec<u8> = (0..5000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    for name in ["g.stl", "g.obj", "g.ply", "g.off", "g.vtp", "g.vtk"] {
        let p = d.join(name);
        write(&p, &garbage);
        let (msg, input) = err_text(io::read_surface(&p));
        assert!(input && msg.contains(name), "{name}: {msg}");
    }
    let p = d.join("g.vtu");
    write(&p, &garbage);
    assert!(err_text(io::read_tet_mesh(&p)).1);
    // NaN coordinates.
    let p = d.join("nan.obj");
    write(&p, b"v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n");
    let (msg, input) = err_text(io::read_surface(&p));
    assert!(
        input && msg.contains("vertex 1") && msg.contains("non-finite"),
        "{msg}"
    );
    let p = d.join("inf.off");
    write(&p, b"OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n");
    assert!(err_text(io::read_surface(&p)).0.contains("non-finite"));
    // Out-of-range indices.
    let p = d.join("oor.obj");
    write(&p, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
    let (msg, _) = err_text(io::read_surface(&p));
    assert!(msg.contains(":4:") && msg.contains("out of range"), "{msg}");
    let p = d.join("oor.off");
    write(&p, b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
    assert!(err_text(io::read_surface(&p)).0.contains("out of range"));
    let p = d.join("trunc.off");
    write(&p, b"OFF\n3 1 0\n0 0 0\n1 0 0\n");
    assert!(err_text(io::read_surface(&p)).0.contains("truncated"));
    // PLY indices and list lengths are whole numbers ≥ 0 (−1 was read as 0),
    // and a list longer than the file is refused before allocating for it.
    let head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
    for (name, face, want) in [
        ("neg.ply", "3 0 1 -1\n", "vertex index -1"),
        ("frac.ply", "3 0 1 1.5\n", "vertex index 1.5"),
        ("long.ply", "4000000000 0 1 2\n", "more than the"),
    ] {
        let p = d.join(name);
        write(&p, format!("{head}{face}").as_bytes());
        let (msg, input) = err_text(io::read_surface(&p));
        assert!(input && msg.contains(want), "{name}: {msg}");
    }
    // A tet mesh with an inverted tet.
    let mut m = labelled_box();
    m.tets[5].swap(0, 1);
    let p = d.join("inv.vtu");
    io::write_tet_mesh(&p, &m).unwrap();
    let (msg, input) = err_text(io::read_tet_mesh(&p));
    assert!(
        input && msg.contains("tet 5") && msg.contains("inv.vtu"),
        "{msg}"
    );
    // A zero-volume tet.
    let mut m = labelled_box();
    let t = m.tets[3];
    m.vertices[t[3]] = m.vertices[t[0]];
    let p = d.join("flat.vtu");
    io::write_tet_mesh(&p, &m).unwrap();
    assert!(err_text(io::read_tet_mesh(&p))
        .0
        .contains("non-positive volume"));
    // A tet index out of range (written by hand as legacy ascii).
    let p = d.join("idx.vtk");
    write(
        &p,
        b"# vtk DataFile Version 2.0\nbad\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 0 1 2 9\nCELL_TYPES 1\n10\n",
    );
    let (msg, input) = err_text(io::read_tet_mesh(&p));
    assert!(input && msg.contains("vertex 9"), "{msg}");
    // A surface file where a volume is needed, and an unknown extension.
    let p = d.join("s.vtp");
    io::write_surface(&p, &s).unwrap();
    assert!(err_text(io::read_tet_mesh(&p)).1);
    assert!(err_text(io::read_surface(&d.join("x.xyz")))
        .0
        .contains("extension"));
}

#[test]
fn writes_are_atomic_and_leave_no_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.vtu");
    io::write_tet_mesh(&p, &labelled_box()).unwrap();
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    // A missing folder is created (every command the same way) …
    let deep = dir.path().join("no/such/dir.vtu");
    io::write_tet_mesh(&deep, &labelled_box()).unwrap();
    assert_eq!(
        std::fs::read_dir(deep.parent().unwrap()).unwrap().count(),
        1
    );
    // … and a write that cannot happen (a folder where a file stands) fails,
    // naming the path, and leaves nothing behind.
    let blocked = p.join("x.vtu");
    let e = io::write_tet_mesh(&blocked, &labelled_box()).unwrap_err();
    assert!(e.to_string().contains("a.vtu"), "{e}");
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[test]
fn ordered_prism_splits_conform_for_any_key() {
    // A sheared, bumpy shell; any vertex order must give a conforming mesh
    // whose boundary is just the two surfaces (no internal cracks).
    let s = generate::icosphere(2);
    let inner: Vec<Point3<f64>> = s
        .vertices
        .iter()
        .map(|p| Point3::from(p.coords * (5.0 + p.x)))
        .collect();
    let outer: Vec<Point3<f64>> = s
        .vertices
        .iter()
        .map(|p| Point3::from(p.coords * (7.0 + p.x + 0.5 * p.y * p.z)))
        .collect();
    let key: Vec<f64> = outer.iter().map(|p| p.coords.norm()).collect();
    for k in [None, Some(&key[..])] {
        let m = generate::layered_prisms_ordered(&inner, &outer, &s.triangles, &[0.0, 0.5, 1.0], k);
        assert_eq!(quality::tet_quality(&m).inverted, 0);
        let b = topology::extract_boundary(&m);
        assert_eq!(b.surface.triangles.len(), 2 * s.triangles.len());
        assert!(topology::surface_topology(&b.surface).watertight);
    }
}

/// Every mesh format with a header says SPACE=LPS (Slicer's convention:
/// `io::frame`), reads back unchanged, and a file whose header says
/// SPACE=RAS is read in LPS: x and y negated, orientation kept.
#[test]
fn mesh_headers_name_lps_and_a_ras_file_is_read_in_lps() {
    use masque::mesh::TriMesh;
    use nalgebra::Point3;
    let dir = tempfile::tempdir().unwrap();
    let tri = TriMesh::new(
        vec![
            Point3::new(1.0, 2.0, 3.0),
            Point3::new(4.0, 2.0, 3.0),
            Point3::new(1.0, 6.0, 3.0),
            Point3::new(1.0, 2.0, 7.0),
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    for ext in ["stl", "obj", "ply", "vtk"] {
        let p = dir.path().join(format!("t.{ext}"));
        masque::io::write_surface(&p, &tri).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(400)]).into_owned();
        assert!(head.contains("SPACE=LPS"), "{ext}: {head}");
        let back = masque::io::read_surface(&p).unwrap();
        if ext != "stl" {
            // (an STL is a triangle soup: its vertices come per triangle)
            for (a, b) in tri.vertices.iter().zip(&back.vertices) {
                assert!((a - b).norm() < 1e-6, "{ext}: {a} read back as {b}");
            }
        }
        // The same file saying RAS: each point with x and y negated.
        let ras = dir.path().join(format!("r.{ext}"));
        let mut b2 = bytes.clone();
        let at = head.find("SPACE=LPS").unwrap() + 6;
        b2[at..at + 3].copy_from_slice(b"RAS");
        std::fs::write(&ras, &b2).unwrap();
        let r = masque::io::read_surface(&ras).unwrap();
        let vol = |m: &TriMesh| m.signed_volume();
        for (a, b) in back.vertices.iter().zip(&r.vertices) {
            assert_eq!(*b, Point3::new(-a.x, -a.y, a.z), "{ext}");
        }
        assert!(
            (vol(&r) - vol(&back)).abs() < 1e-9,
            "{ext}: orientation kept"
        );
    }
}
