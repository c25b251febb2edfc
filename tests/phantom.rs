//! The phantom database: structure, mesh validity, reproducibility.
use masque::geometry::TriangleIndex;
use masque::mesh::{quality, topology};
use masque::phantom::{self, Database};
use nalgebra::Point3;

#[test]
fn database_is_reproducible_and_its_meshes_are_valid() {
    let d1 = tempfile::tempdir().unwrap();
    let d2 = tempfile::tempdir().unwrap();
    let db = phantom::write_database(d1.path(), 2, 5, 4, &|_, _| {}).unwrap();
    phantom::write_database(d2.path(), 2, 5, 4, &|_, _| {}).unwrap();
    // Same seed: byte-identical files.
    let files = db.files();
    assert_eq!(files.len(), 1 + 8 * db.subject.len());
    for f in files {
        let rel = f.strip_prefix(d1.path()).unwrap();
        assert_eq!(
            std::fs::read(&f).unwrap(),
            std::fs::read(d2.path().join(rel)).unwrap(),
            "{}",
            rel.display()
        );
    }
    let db = Database::read(d1.path()).unwrap();
    assert_eq!(db.subject.len(), 2);
    for s in &db.subject {
        let mut skull = masque::io::read_surface(&db.path(&s.skull)).unwrap();
        topology::merge_duplicate_vertices(&mut skull, 0.0);
        let t = topology::surface_topology(&skull);
        assert!(t.watertight && t.manifold && t.oriented, "{}: {t:?}", s.id);
        let mut scan = masque::io::read_surface(&db.path(&s.skull_scan)).unwrap();
        assert!(
            scan.vertices.len() == 3 * scan.triangles.len(),
            "the scan is an STL soup"
        );
        topology::merge_duplicate_vertices(&mut scan, 0.0);
        assert!(!topology::surface_topology(&scan).watertight);
        assert!(topology::surface_components(&scan).1 >= 3);
        let mut face = masque::io::read_surface(&db.path(&s.face)).unwrap();
        topology::merge_duplicate_vertices(&mut face, 0.0);
        let mask = masque::io::read_tet_mesh(&db.path(&s.mask)).unwrap();
        let q = quality::tet_quality(&mask);
        assert_eq!(q.inverted, 0);
        assert!(q.min_scaled_jacobian >= 0.2, "{}: {q:?}", s.id);
        let mut labels = mask.face_patches.clone();
        labels.sort_unstable();
        labels.dedup();
        assert_eq!(labels, vec![1, 2, 3, 4]);
        // Skull and face boundary vertices lie on the input surfaces (STL stores f32: 1e-4 mm).
        let (ks, kf) = (
            TriangleIndex::new(&skull).unwrap(),
            TriangleIndex::new(&face).unwrap(),
        );
        for (f, &p) in mask.faces.iter().zip(&mask.face_patches) {
            for &v in f {
                let x = mask.vertices[v];
                match p {
                    1 => assert!(ks.closest_point(&x).distance < 1e-4),
                    2 | 3 => assert!(kf.closest_point(&x).distance < 1e-4),
                    _ => {}
                }
            }
        }
        let vol = masque::io::read_tet_mesh(&db.path(&s.skull_volume)).unwrap();
        let vb = topology::extract_boundary(&vol);
        // In double precision (face.vtp and skull_volume.vtu store f64) the
        // mask's skull and face nodes are the surfaces' vertices.
        let fine_face = masque::io::read_surface(&db.path(&s.face_patches)).unwrap();
        let (ks64, kf64) = (
            TriangleIndex::new(&vb.surface).unwrap(),
            TriangleIndex::new(&fine_face).unwrap(),
        );
        for (f, &p) in mask.faces.iter().zip(&mask.face_patches) {
            for &v in f {
                let x = mask.vertices[v];
                match p {
                    1 => assert!(ks64.closest_point(&x).distance <= 1e-9),
                    2 | 3 => assert!(kf64.closest_point(&x).distance <= 1e-9),
                    _ => {}
                }
            }
        }
        assert!(topology::surface_topology(&vb.surface).oriented);
        assert_eq!(quality::tet_quality(&vol).inverted, 0);
        assert!((vb.surface.signed_volume() - vol.volume()).abs() < 1e-6 * vol.volume());
        assert!((vol.volume() - skull.signed_volume()).abs() < 1e-3 * vol.volume());
        // The cranium: a valid closed volume inside the skull's star (its
        // braincase is the skull's vault; it has no face or mandible).
        let cran = masque::io::read_tet_mesh(&db.path(&s.cranium_volume)).unwrap();
        let cq = quality::tet_quality(&cran);
        assert_eq!(cq.inverted, 0, "{}", s.id);
        assert!(cq.min_scaled_jacobian > 0.05, "{}: {cq:?}", s.id);
        let cb = topology::extract_boundary(&cran).surface;
        let ct = topology::surface_topology(&cb);
        assert!(
            ct.watertight && ct.manifold && ct.oriented,
            "{}: {ct:?}",
            s.id
        );
        assert!(
            cran.volume() > 0.6 * vol.volume() && cran.volume() < vol.volume(),
            "{}: cranium {} skull {}",
            s.id,
            cran.volume(),
            vol.volume()
        );
        let below = quality::scaled_jacobians(&mask)
            .iter()
            .filter(|&&q| q < 0.2)
            .count();
        assert!(
            below * 200 < mask.tets.len(),
            "{}: {below} tets below 0.2",
            s.id
        );
        let csv = std::fs::read_to_string(db.path(&s.landmarks)).unwrap();
        assert_eq!(csv.lines().count(), 1 + 46);
        // Landmarks lie on their surfaces (the CSV has 6 decimals).
        for line in csv.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let p = Point3::new(
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
                f[4].parse().unwrap(),
            );
            let d = if f[1] == "skull" { &ks } else { &kf }
                .closest_point(&p)
                .distance;
            assert!(d < 1e-4, "{}: {line}: {d}", s.id);
        }
    }
}

/// The wrap evaluation against the clean skull: zero for the clean skull
/// itself, the pockets found where they are, and a displaced copy measured
/// by its displacement.
#[test]
fn wrap_evaluation_measures_known_offsets() {
    let params = &phantom::subject_params(2, 7)[1];
    let s = phantom::generate_subject(
        params,
        phantom::GenOptions {
            level: 3,
            layers: 2,
        },
        1,
    );
    let clean = &s.skull;
    let all = vec![true; clean.vertices.len()];
    let e = phantom::evaluate_wrap(params, clean, &all, clean, 1.0).unwrap();
    assert!(e.hausdorff < 1e-9 && e.hausdorff_outside < 1e-9, "{e:?}");
    assert_eq!(e.clamped_fraction_outside, 1.0);
    // The pockets hold some vertices, not most.
    let n = clean.vertices.len();
    assert!(
        e.vertices_outside < n && e.vertices_outside > n / 2,
        "{} of {n}",
        e.vertices_outside
    );
    // Every vertex pushed out 1.5 mm along its normal: about 1.5 both ways.
    let normals = masque::mesh::vertex_normals(&clean.vertices, &clean.triangles);
    let mut moved = clean.clone();
    for (p, nn) in moved.vertices.iter_mut().zip(&normals) {
        *p += nn.normalize() * 1.5;
    }
    let e = phantom::evaluate_wrap(params, &moved, &all, clean, 1.0).unwrap();
    assert!((e.wrapped_to_clean.mean - 1.5).abs() < 0.1, "{e:?}");
    assert!(
        e.hausdorff_outside > 1.4 && e.hausdorff_outside < 2.5,
        "{e:?}"
    );
    // Half the vertices not clamped: half the fraction.
    let half: Vec<bool> = (0..n).map(|i| i % 2 == 0).collect();
    let e = phantom::evaluate_wrap(params, clean, &half, clean, 1.0).unwrap();
    assert!((e.clamped_fraction_outside - 0.5).abs() < 0.05, "{e:?}");
}

/// Two subjects' crania, one turned by 25° and moved: the similarity ICP
/// (multi-start, symmetric score, area-weighted frames) brings it back to
/// within a few degrees of the other, not to one of the poses in which an
/// egg-like shape fits nearly as well.
#[test]
fn crania_of_two_subjects_align_to_their_anatomical_pose() {
    use masque::geometry::icp::{align, IcpOptions};
    let opts = phantom::GenOptions {
        level: 3,
        layers: 2,
    };
    let params = phantom::subject_params(2, 3);
    let fixed =
        topology::extract_boundary(&phantom::generate_subject(&params[0], opts, 1).cranium_volume)
            .surface;
    let mut moving =
        topology::extract_boundary(&phantom::generate_subject(&params[1], opts, 2).cranium_volume)
            .surface;
    let turn = nalgebra::Rotation3::from_euler_angles(0.3, -0.25, 0.2).into_inner();
    for p in &mut moving.vertices {
        *p = Point3::from(turn * p.coords * 0.9 + nalgebra::Vector3::new(8.0, -5.0, 12.0));
    }
    let r = align(
        &moving,
        &fixed,
        IcpOptions {
            scale: true,
            ..Default::default()
        },
    )
    .unwrap();
    let m = r.transform.matrix();
    assert!((m.determinant() - 1.0).abs() < 1e-9, "{r:?}");
    // The residual rotation, after undoing the turn: the subjects differ, so not exactly zero.
    let residual = m * turn;
    let angle = ((residual.trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!(angle < 5.0, "residual rotation {angle:.1}°: {r:?}");
    assert!((r.transform.scale * 0.9 - 1.0).abs() < 0.1, "{r:?}");
    assert!(r.rms_final < 3.0, "{r:?}");
}
