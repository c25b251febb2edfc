//! Volume mesh generators and the quality smoother: validity by
//! construction, folds reported not hidden, boundaries kept exactly.
use masque::mesh::{generate, quality, smooth, topology};
use nalgebra::{Point3, Vector3};

/// A star-shaped blob: r(u) = 10·(1 + 0.25·u_x·u_y + 0.2·u_z²).
fn blob(level: usize) -> Vec<Point3<f64>> {
    generate::icosphere(level)
        .vertices
        .iter()
        .map(|u| Point3::from(u.coords * 10.0 * (1.0 + 0.25 * u.x * u.y + 0.2 * u.z * u.z)))
        .collect()
}

#[test]
fn star_volume_fills_a_star_shaped_surface_exactly() {
    for level in [0, 2, 4] {
        let surface = blob(level);
        let tris = generate::icosphere(level).triangles;
        let m = generate::star_volume(&surface, level, Point3::origin());
        let q = quality::tet_quality(&m);
        assert_eq!(q.inverted, 0, "level {level}");
        assert!(q.min_scaled_jacobian > 0.2, "level {level}: {q:?}");
        // Nodes 0..n are the surface's vertices, and the boundary is the surface.
        assert_eq!(&m.vertices[..surface.len()], &surface[..]);
        let b = topology::extract_boundary(&m);
        assert_eq!(b.surface.triangles.len(), tris.len());
        let t = topology::surface_topology(&b.surface);
        assert!(t.watertight && t.manifold && t.oriented);
        assert!(b.to_volume.iter().all(|&v| v < surface.len()));
        let closed = masque::mesh::TriMesh::new(surface.clone(), tris);
        let (v, s) = (m.volume(), closed.signed_volume());
        assert!((v - s).abs() < 1e-9 * s, "level {level}: {v} vs {s}");
        // 7 tets per coarse triangle per level, and the central fan.
        let cells: usize = (0..level).map(|k| 7 * 20 * 4usize.pow(k as u32)).sum();
        assert_eq!(m.tets.len(), cells + 20);
    }
}

#[test]
fn folded_prism_columns_show_up_as_inverted_tets() {
    let s = generate::icosphere(2);
    let inner: Vec<Point3<f64>> = s
        .vertices
        .iter()
        .map(|p| Point3::from(p.coords * 5.0))
        .collect();
    let mut outer: Vec<Point3<f64>> = s
        .vertices
        .iter()
        .map(|p| Point3::from(p.coords * 7.0))
        .collect();
    let m = generate::layered_prisms(&inner, &outer, &s.triangles, &[0.0, 0.5, 1.0]);
    assert_eq!(quality::tet_quality(&m).inverted, 0);
    // Triangles given the other way round: still a valid mesh.
    let flipped: Vec<[usize; 3]> = s.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect();
    let m = generate::layered_prisms(&inner, &outer, &flipped, &[0.0, 1.0]);
    assert_eq!(quality::tet_quality(&m).inverted, 0);
    assert!(m.volume() > 0.0);
    // One column pushed through the inner surface: its tets invert, and are counted.
    outer[7] = Point3::from(s.vertices[7].coords * 3.0);
    let m = generate::layered_prisms(&inner, &outer, &s.triangles, &[0.0, 1.0]);
    assert!(quality::tet_quality(&m).inverted >= 3);
}

/// A 6³ box of tets with its interior nodes jittered by up to `amplitude`/2
/// per axis (seeded), and which nodes are interior.
fn jittered_box(seed: u64, amplitude: f64) -> (masque::mesh::TetMesh, Vec<bool>) {
    let mut m = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [6, 6, 6]);
    let free = smooth::interior_nodes(&m);
    let mut rng = masque::rng::SplitMix(seed);
    for (p, &f) in m.vertices.iter_mut().zip(&free) {
        if f {
            *p += Vector3::new(
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
            ) * amplitude;
        }
    }
    (m, free)
}

#[test]
fn quality_smoothing_raises_the_minimum_and_keeps_fixed_nodes() {
    let (mut m, free) = jittered_box(3, 0.09);
    let before = m.vertices.clone();
    let q0 = quality::tet_quality(&m);
    let r = smooth::improve_quality(&mut m, &free, 0.5, 20);
    let q1 = quality::tet_quality(&m);
    assert!((r.min_before - q0.min_scaled_jacobian).abs() < 1e-12);
    assert!((r.min_after - q1.min_scaled_jacobian).abs() < 1e-12);
    assert!(
        q1.min_scaled_jacobian > q0.min_scaled_jacobian + 0.05,
        "{q0:?} → {q1:?}"
    );
    assert_eq!(q1.inverted, 0);
    for ((a, b), &f) in before.iter().zip(&m.vertices).zip(&free) {
        if !f {
            assert_eq!(a, b);
        }
    }
    assert!(r.moves > 0);
}

/// A visit to a node depends only on its tets' nodes, so skipping the nodes
/// none of whose tets' nodes moved since their last visit changes nothing:
/// one call of 20 sweeps ends on the same bits as 20 calls of one sweep
/// (each of which starts by visiting every node below the target).
#[test]
fn quality_smoothing_skips_only_visits_that_would_change_nothing() {
    let (m, free) = jittered_box(7, 0.12);
    let mut once = m.clone();
    let r = smooth::improve_quality(&mut once, &free, 0.5, 20);
    let mut each = m.clone();
    let mut moves = 0;
    for _ in 0..r.sweeps {
        moves += smooth::improve_quality(&mut each, &free, 0.5, 1).moves;
    }
    assert!(r.sweeps > 2 && r.moves > 0, "{r:?}");
    assert_eq!(moves, r.moves);
    assert!(once.vertices == each.vertices);
}

#[test]
fn graded_shell_fills_the_space_between_two_icospheres() {
    let c = Point3::new(1.0, -2.0, 0.5);
    for (level, coarsenings) in [(3, 2), (4, 3), (5, 3)] {
        let big_r = 2.0 * (1.0 + generate::graded_shell_thickness(level, coarsenings));
        let g = generate::graded_shell(c, 2.0, big_r, level, coarsenings);
        let m = &g.mesh;
        let q = quality::tet_quality(m);
        assert_eq!(q.inverted, 0, "level {level}");
        assert!(q.min_scaled_jacobian > 0.1, "level {level}: {q:?}");
        // Volume: the outer (coarse) polyhedron minus the inner (fine) one.
        let poly = |k: usize, rad: f64| {
            let s = generate::icosphere(k);
            let v = s.vertices.iter().map(|p| c + p.coords * rad).collect();
            masque::mesh::TriMesh::new(v, s.triangles).signed_volume()
        };
        let want = poly(level - coarsenings, big_r) - poly(level, 2.0);
        assert!((m.volume() - want).abs() < 1e-9 * want, "level {level}");
        // Boundary: the two spheres, closed and oriented; nodes on their rays.
        let b = topology::extract_boundary(m);
        let t = topology::surface_topology(&b.surface);
        assert!(t.watertight && t.manifold && t.oriented);
        let n_inner = generate::icosphere(level).triangles.len();
        let n_outer = generate::icosphere(level - coarsenings).triangles.len();
        assert_eq!(b.surface.triangles.len(), n_inner + n_outer);
        let dirs = generate::icosphere(level).vertices;
        for (v, p) in m.vertices.iter().enumerate() {
            let d = (p - c) / g.radii[g.shell[v]];
            assert!((d - dirs[g.column[v]].coords).norm() < 1e-12);
        }
        assert!((g.radii[g.radii.len() - 1] - big_r).abs() < 1e-12 && g.radii[0] == 2.0);
        assert_eq!(g.offsets[1], dirs.len());
        println!(
            "level {level}: {} nodes, {} tets, min SJ {:.3}",
            m.vertices.len(),
            m.tets.len(),
            q.min_scaled_jacobian
        );
    }
}

/// Red refinement: 8× the tets, the same volume and boundary area, no
/// inverted tet, the labelled faces split in four with their labels, the
/// regions inherited, quality not much below the coarse mesh's.
#[test]
fn subdivision_keeps_volume_boundary_and_labels() {
    use masque::mesh::{quality, refine, topology};
    let mut m = generate::box_tets(
        nalgebra::Point3::origin(),
        nalgebra::Point3::new(10.0, 8.0, 20.0),
        [2, 3, 4],
    );
    topology::label_boundary(&mut m, |c| if c.iter().all(|p| p.z < 1e-9) { 1 } else { 2 });
    m.regions = (0..m.tets.len() as i32).map(|t| t % 3).collect();
    // A linear point field is carried over exactly (new vertices are edge midpoints).
    let f = |p: &nalgebra::Point3<f64>| p.x + 2.0 * p.y - 0.5 * p.z;
    m.data.set_point(masque::mesh::DataArray::scalars(
        "f",
        m.vertices.iter().map(f).collect(),
    ));
    let r = refine::subdivide(&m);
    let rf = r.data.point("f").unwrap();
    for (i, p) in r.vertices.iter().enumerate() {
        assert!((rf.values.get_f64(i) - f(p)).abs() < 1e-12);
    }
    assert_eq!(r.tets.len(), 8 * m.tets.len());
    assert_eq!(r.faces.len(), 4 * m.faces.len());
    assert_eq!(quality::tet_quality(&r).inverted, 0);
    assert!((r.volume() - m.volume()).abs() < 1e-9 * m.volume());
    let area = |t: &masque::mesh::TetMesh| topology::extract_boundary(t).surface.area();
    assert!((area(&r) - area(&m)).abs() < 1e-9 * area(&m));
    for k in [1, 2] {
        let count = |t: &masque::mesh::TetMesh| t.face_patches.iter().filter(|&&p| p == k).count();
        assert_eq!(count(&r), 4 * count(&m));
    }
    for t in 0..m.tets.len() {
        for c in 0..8 {
            assert_eq!(r.regions[8 * t + c], m.regions[t]);
        }
    }
    // Every refined boundary face is a labelled face (labels cover the boundary).
    assert_eq!(topology::boundary_faces(&r).len(), r.faces.len());
    assert!(
        quality::tet_quality(&r).min_scaled_jacobian
            > 0.5 * quality::tet_quality(&m).min_scaled_jacobian
    );
}

/// Local longest-edge bisection: inside the box every tet ends with edges
/// ≤ the bound; the mesh stays conforming (watertight, manifold, oriented
/// boundary, every boundary face still labelled, labels' areas kept), the
/// volume is kept, a linear point field is carried exactly, no tet inverts
/// and the quality stays bounded.
#[test]
fn local_bisection_refines_inside_and_stays_conforming() {
    use masque::mesh::{quality, refine, topology, TetMesh};
    let mut m = generate::box_tets(Point3::origin(), Point3::new(10.0, 8.0, 20.0), [2, 3, 4]);
    topology::label_boundary(&mut m, |c| if c.iter().all(|p| p.z < 1e-9) { 1 } else { 2 });
    let f = |p: &Point3<f64>| p.x + 2.0 * p.y - 0.5 * p.z;
    m.data.set_point(masque::mesh::DataArray::scalars(
        "f",
        m.vertices.iter().map(f).collect(),
    ));
    let inside = |c: &Point3<f64>| c.z < 8.0 && c.x < 6.0;
    let r = refine::bisect_region(&m, inside, 1.5);
    let centroid = |t: &TetMesh, k: usize| {
        Point3::from(
            t.tets[k]
                .iter()
                .map(|&v| t.vertices[v].coords)
                .sum::<Vector3<f64>>()
                / 4.0,
        )
    };
    for k in 0..r.tets.len() {
        if inside(&centroid(&r, k)) {
            let tet = r.tets[k];
            for i in 0..4 {
                for j in i + 1..4 {
                    let l = (r.vertices[tet[i]] - r.vertices[tet[j]]).norm();
                    assert!(l <= 1.5 + 1e-12, "tet {k}: edge {l}");
                }
            }
        }
    }
    assert!(r.tets.len() > 4 * m.tets.len());
    let rf = r.data.point("f").unwrap();
    for (i, p) in r.vertices.iter().enumerate() {
        assert!((rf.values.get_f64(i) - f(p)).abs() < 1e-12);
    }
    assert_eq!(quality::tet_quality(&r).inverted, 0);
    assert!((r.volume() - m.volume()).abs() < 1e-9 * m.volume());
    let b = topology::extract_boundary(&r);
    let topo = topology::surface_topology(&b.surface);
    assert!(
        topo.watertight && topo.manifold && topo.oriented,
        "{topo:?}"
    );
    assert_eq!(topology::boundary_faces(&r).len(), r.faces.len());
    for k in [1, 2] {
        let area = |t: &TetMesh| -> f64 {
            t.faces
                .iter()
                .zip(&t.face_patches)
                .filter(|(_, &p)| p == k)
                .map(|(f, _)| {
                    0.5 * (t.vertices[f[1]] - t.vertices[f[0]])
                        .cross(&(t.vertices[f[2]] - t.vertices[f[0]]))
                        .norm()
                })
                .sum()
        };
        assert!((area(&r) - area(&m)).abs() < 1e-9 * area(&m), "patch {k}");
    }
    assert!(
        quality::tet_quality(&r).min_scaled_jacobian
            > 0.3 * quality::tet_quality(&m).min_scaled_jacobian,
        "{} vs {}",
        quality::tet_quality(&r).min_scaled_jacobian,
        quality::tet_quality(&m).min_scaled_jacobian
    );
}
