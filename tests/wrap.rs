//! Sphere wrapping: on inputs whose answer is known.
use masque::mesh::{generate, topology};
use masque::wrap::{wrap, WrapOptions};
use nalgebra::{Point3, Vector3};

fn sphere(r: f64, c: Vector3<f64>, level: usize) -> masque::mesh::TriMesh {
    let mut s = generate::icosphere(level);
    for p in &mut s.vertices {
        *p = Point3::from(p.coords * r + c);
    }
    s
}

fn wrap_at_level_3(ts: &masque::mesh::TriMesh) -> (WrapOptions, masque::wrap::Wrapped) {
    let opts = WrapOptions {
        resolution: 3,
        ..Default::default()
    };
    let w = wrap(ts, &opts, &|_, _| {}).unwrap();
    (opts, w)
}

#[test]
fn wrapping_a_sphere_clamps_every_node_onto_it() {
    let c = Vector3::new(3.0, -2.0, 1.0);
    let ts = sphere(10.0, c, 4);
    let (_, w) = wrap_at_level_3(&ts);
    let r = &w.report;
    // Every node (issue 5).
    assert_eq!(r.clamped_fraction, 1.0, "{r:?}");
    assert_eq!(r.stopped_fraction, 0.0, "{r:?}");
    // Clamped nodes lie on the input (a polyhedral sphere: radius between its
    // inradius and 10), the others outside it, near it.
    for (p, &cl) in w.surface.vertices.iter().zip(&w.clamped) {
        let d = (p.coords - c).norm();
        if cl {
            assert!(d <= 10.0 + 1e-9 && d > 9.9, "{d}");
        } else {
            assert!(d > 9.9 && d < 11.0, "{d}");
        }
    }
    let t = topology::surface_topology(&w.surface);
    assert!(t.watertight && t.manifold && t.oriented);
    assert!(w.surface.signed_volume() > 0.0);
    assert!(r.hausdorff_wrapped_to_input < 0.2, "{r:?}");
    assert!(r.hausdorff_input_to_wrapped < 0.5, "{r:?}");
    // The history's Hausdorff distance never grows.
    for pair in r.history.windows(2) {
        assert!(pair[1].hausdorff <= pair[0].hausdorff + 1e-9);
    }
}

/// A sphere with a polar cap cut away (a hole of half-angle 30°): the shell
/// must span the hole, not go in through it.
#[test]
fn wrapping_a_sphere_with_a_hole_spans_the_hole() {
    let c = Vector3::new(0.0, 0.0, 0.0);
    let full = sphere(10.0, c, 4);
    let cos_cap = (30f64).to_radians().cos();
    let keep: Vec<[usize; 3]> = full
        .triangles
        .iter()
        .filter(|t| t.iter().any(|&v| full.vertices[v].z < 10.0 * cos_cap))
        .copied()
        .collect();
    let mut ts = masque::mesh::TriMesh::new(full.vertices.clone(), keep);
    topology::remove_unreferenced_vertices(&mut ts);
    assert!(!topology::surface_topology(&ts).watertight);
    let (opts, w) = wrap_at_level_3(&ts);
    let r = &w.report;
    // No node went in through the hole: the span sags at most 1.5 (under a
    // third of the hole's radius, 5) below the plane of its rim (z = 8.66):
    // a node stops once its distance to T_S grows by a quarter of its move.
    // The rest is on or outside the sphere.
    for p in &w.surface.vertices {
        let d = (p.coords - c).norm();
        if p.z > d * cos_cap {
            assert!(p.z > 10.0 * cos_cap - 1.5, "{p}");
        } else {
            assert!(d > 9.9, "{p}");
        }
    }
    // Clamped: the nodes away from the hole (the cap is 6.7 % of the area;
    // the span sags a little into it, so nodes near its rim stop too).
    let outside_cap: Vec<bool> = w
        .surface
        .vertices
        .iter()
        .map(|p| (p.coords - c).normalize().z < (40f64).to_radians().cos())
        .collect();
    let clamped_away = outside_cap
        .iter()
        .zip(&w.clamped)
        .filter(|(&o, &cl)| o && cl)
        .count() as f64
        / outside_cap.iter().filter(|&&o| o).count() as f64;
    assert!(clamped_away >= 0.98, "{clamped_away} {r:?}");
    assert!(r.clamped_fraction < 0.97, "{r:?}");
    // Γ ends watertight and its d_H history never grows.
    let t = topology::surface_topology(&w.surface);
    assert!(t.watertight && t.manifold && t.oriented);
    // d_H(Γ_k, T_S) is the distance from the middle of the span to the rim:
    // it rises as the span sags below the rim's plane (the seed says strictly
    // decreasing, which holds without holes), by at most the tolerance of
    // the hole rule (a quarter of the largest step) in all.
    let tol = 0.25 * opts.step * r.bbox_diagonal;
    let lowest = r
        .history
        .iter()
        .map(|h| h.hausdorff)
        .fold(f64::INFINITY, f64::min);
    for h in &r.history {
        assert!(h.hausdorff <= lowest + tol + 1e-9, "{r:?}");
    }
    assert!(r.history[r.history.len() - 1].hausdorff < r.history[0].hausdorff);
}

/// A cube (convex, with sharp edges): every node ends on it.
#[test]
fn wrapping_a_cube_clamps_onto_its_faces() {
    let m = generate::box_tets(
        Point3::new(-5.0, -4.0, -3.0),
        Point3::new(5.0, 4.0, 3.0),
        [5, 4, 3],
    );
    let ts = topology::extract_boundary(&m).surface;
    let (_, w) = wrap_at_level_3(&ts);
    let r = &w.report;
    assert_eq!(r.clamped_fraction, 1.0, "{r:?}");
    // On the box: the largest coordinate ratio is 1 for a clamped node.
    for (p, &cl) in w.surface.vertices.iter().zip(&w.clamped) {
        let s = (p.x / 5.0)
            .abs()
            .max((p.y / 4.0).abs())
            .max((p.z / 3.0).abs());
        if cl {
            assert!((s - 1.0).abs() < 1e-9, "{p}");
        } else {
            assert!(s > 1.0 - 1e-9 && s < 1.2, "{p}");
        }
    }
    assert!(r.hausdorff_wrapped_to_input < 0.5, "{r:?}");
}

/// Coarse to fine (level 2, then 3) on a sphere and a cube: each level
/// runs, every node ends clamped, and none is left inside the input — the
/// new nodes at the middles of chords between contacts lie inside convex
/// input (by the chord's sagitta) and must be put back on it.
#[test]
fn coarse_to_fine_ends_on_the_input_and_never_inside_it() {
    let opts = WrapOptions {
        resolution: 3,
        start_level: Some(2),
        ..Default::default()
    };
    let c = Vector3::new(1.0, 2.0, -1.0);
    let ts = sphere(10.0, c, 4);
    let w = wrap(&ts, &opts, &|_, _| {}).unwrap();
    let r = &w.report;
    let levels: Vec<usize> = r.levels.iter().map(|l| l.level).collect();
    assert_eq!(levels, [2, 3], "{:?}", r.levels);
    assert_eq!(r.gamma_vertices, 642);
    assert!(r.clamped_fraction >= 0.99, "{:?}", r.levels);
    // The level-4 polyhedron's faces lie beyond 9.99 from the centre (the
    // middle of a level-2 chord on it: 9.92).
    for p in &w.surface.vertices {
        let d = (p.coords - c).norm();
        assert!(d > 9.99 && d < 10.5, "{d}");
    }
    let t = topology::surface_topology(&w.surface);
    assert!(t.watertight && t.manifold && t.oriented);

    let m = generate::box_tets(
        Point3::new(-5.0, -4.0, -3.0),
        Point3::new(5.0, 4.0, 3.0),
        [5, 4, 3],
    );
    let ts = topology::extract_boundary(&m).surface;
    let w = wrap(&ts, &opts, &|_, _| {}).unwrap();
    assert!(w.report.clamped_fraction >= 0.99, "{:?}", w.report.levels);
    for p in &w.surface.vertices {
        let s = (p.x / 5.0)
            .abs()
            .max((p.y / 4.0).abs())
            .max((p.z / 3.0).abs());
        assert!(s > 1.0 - 1e-9 && s < 1.2, "{p}");
    }
}

/// Two spheres side by side (the shell wraps the waist between them over
/// many iterations): a lagged factor (refreshed every 20 iterations or
/// when 2 % of Γ's nodes have been fixed since) factorises
/// far less than once per iteration, and the wrap is the same as with a
/// factorisation every iteration (the seed's method, the default) to a small fraction
/// of the spheres' radius.
#[test]
fn a_lagged_factor_wraps_as_a_factor_per_iteration() {
    let mut ts = sphere(6.0, Vector3::new(-7.0, 0.0, 0.0), 3);
    let b = sphere(6.0, Vector3::new(7.0, 0.0, 0.0), 3);
    let n = ts.vertices.len();
    ts.vertices.extend(b.vertices);
    ts.triangles
        .extend(b.triangles.iter().map(|t| t.map(|v| v + n)));
    let lagged = WrapOptions {
        resolution: 3,
        refactor: masque::wrap::Refactor {
            every: 20,
            contacts: 0.02,
        },
        ..Default::default()
    };
    let w = wrap(&ts, &lagged, &|_, _| {}).unwrap();
    let r = &w.report;
    // The lagged factor (default: refreshed every 20 iterations or on 2 % of
    // Γ newly fixed) factorises less than once per iteration; factorised
    // every iteration (the seed's method) the wrap is the same to within a
    // small fraction of the sphere's radius.
    let seed = wrap(
        &ts,
        &WrapOptions {
            resolution: 3,
            ..Default::default()
        },
        &|_, _| {},
    )
    .unwrap();
    let s = &seed.report;
    println!(
        "lagged: {} iterations, {} factorisations, d_H {:.4}/{:.4}; seed's: {} iterations, {} factorisations, d_H {:.4}/{:.4}",
        r.iterations,
        r.phases.factorisations,
        r.hausdorff_wrapped_to_input,
        r.hausdorff_input_to_wrapped,
        s.iterations,
        s.phases.factorisations,
        s.hausdorff_wrapped_to_input,
        s.hausdorff_input_to_wrapped
    );
    println!(
        "clamped {:.4} / {:.4}",
        r.clamped_fraction, s.clamped_fraction
    );
    assert_eq!(s.phases.factorisations, s.iterations);
    assert!(
        (r.phases.factorisations as f64) < 0.6 * s.phases.factorisations as f64,
        "{} factorisations",
        r.phases.factorisations
    );
    assert!((r.clamped_fraction - s.clamped_fraction).abs() < 0.02);
    assert!(
        (r.hausdorff_wrapped_to_input - s.hausdorff_wrapped_to_input).abs() < 0.1
            && r.hausdorff_input_to_wrapped < s.hausdorff_input_to_wrapped + 0.1,
        "d_H lagged {:.4}/{:.4}, seed's {:.4}/{:.4}",
        r.hausdorff_wrapped_to_input,
        r.hausdorff_input_to_wrapped,
        s.hausdorff_wrapped_to_input,
        s.hausdorff_input_to_wrapped
    );
}
