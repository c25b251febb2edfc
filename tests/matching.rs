//! Elastic shape matching (seed 001 §3) on shapes whose answer is known.
use masque::geometry::{Domain, Grid, SignMethod, SignedDistance, TriangleIndex};
use masque::matching::{match_shape, match_shape_on_demand, MatchOptions};
use masque::mesh::{generate, quality, topology, TetMesh, TriMesh};
use nalgebra::{Point3, Vector3};

fn ellipsoid(a: Vector3<f64>, level: usize) -> TriMesh {
    let mut s = generate::icosphere(level);
    for p in &mut s.vertices {
        *p = Point3::from(p.coords.component_mul(&a));
    }
    s
}

/// A star-shaped surface: the unit icosphere's direction u at radius r(u).
fn radial(level: usize, r: impl Fn(&Vector3<f64>) -> f64) -> TriMesh {
    let mut s = generate::icosphere(level);
    for p in &mut s.vertices {
        let u = p.coords.normalize();
        *p = Point3::from(u * r(&u));
    }
    s
}

/// Boundary nodes of `mesh` (as numbered in the template) and the exact
/// distance of each to `surface` (closest point on its triangles).
fn boundary_distances(mesh: &TetMesh, nodes: &[usize], surface: &TriMesh) -> Vec<f64> {
    let idx = TriangleIndex::new(surface).unwrap();
    nodes
        .iter()
        .map(|&i| idx.closest_point(&mesh.vertices[i]).distance)
        .collect()
}

/// The nodes of these faces, sorted, each once.
fn nodes_of(faces: impl Iterator<Item = [usize; 3]>) -> Vec<usize> {
    let mut v: Vec<usize> = faces.flatten().collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn max(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, f64::max)
}

fn target_grid(surface: &TriMesh, h: f64) -> Grid {
    let sd = SignedDistance::new(surface, SignMethod::Pseudonormal).unwrap();
    let dom = Domain::inside(sd);
    let (lo, hi) = dom.bounds();
    Grid::sample(|p| dom.distance(p), &lo, &hi, h, 4.0).unwrap()
}

/// A ball of radius 10 matched onto an ellipsoid (12, 9, 10): the boundary
/// ends on the target (error far below the mesh size), no tet inverts.
#[test]
fn a_ball_matches_an_ellipsoid() {
    let level = 4;
    let ball = ellipsoid(Vector3::repeat(10.0), level);
    let template = generate::star_volume(&ball.vertices, level, Point3::origin());
    let target = target_grid(&ellipsoid(Vector3::new(12.0, 9.0, 10.0), 6), 0.4);
    for refactor_every in [0, 10] {
        let opts = MatchOptions {
            refactor_every,
            ..Default::default()
        };
        let m = match_shape(&template, &target, &opts, &|_| {}).unwrap();
        let r = &m.report;
        println!(
            "refactor {refactor_every}: {} it, {} factorisations, error {:.4} → {:.4}, max {:.4}, min SJ {:.3}, {:.2} s ({})",
            r.iterations, r.factorisations, r.initial_error, r.final_error, r.final_max_abs,
            r.min_scaled_jacobian, r.seconds, r.stop_reason
        );
        assert_eq!(r.inverted, 0);
        assert!(r.initial_error > 0.5, "{}", r.initial_error);
        // On the grid's d_T (what is minimised): far below the mesh size
        // (edges ~1.5). The exact distance to the target surface is bounded
        // by the trilinear interpolation of d_T (spacing 0.4).
        assert!(r.final_error < 0.01, "{r:?}");
        let b = topology::extract_boundary(&m.mesh).surface;
        let target_surface = ellipsoid(Vector3::new(12.0, 9.0, 10.0), 6);
        let dist = masque::geometry::surface_distances(&b, &target_surface, 0.2).unwrap();
        println!(
            "D {:.4} / {:.4}, Hausdorff {:.4}",
            dist.a_to_b.discrepancy, dist.b_to_a.discrepancy, dist.hausdorff
        );
        assert!(
            dist.a_to_b.discrepancy < 0.05 && dist.b_to_a.discrepancy < 0.05,
            "{dist:?}"
        );
        // Every accepted step lowers J or the boundary error.
        for w in r.history.windows(2) {
            assert!(w[1].j < w[0].j || w[1].error < w[0].error, "{w:?}");
        }
        // J at the end is below its start.
        assert!(r.history[r.history.len() - 1].j < r.history[0].j);
        // Every matched boundary node lies on the target surface (exact
        // closest-point distance), not only on average.
        let nodes = nodes_of(topology::boundary_triangles(&m.mesh).into_iter());
        let far = max(boundary_distances(&m.mesh, &nodes, &target_surface));
        assert!(far < 0.05, "a boundary node lies {far} from the target");
        // The output's point data: `displacement` carries the template onto
        // the matched mesh, `signed_distance` is the target's d_T there.
        let out = m.labelled_mesh();
        let disp = out.data.point("displacement").unwrap();
        let sd = out.data.point("signed_distance").unwrap();
        assert_eq!(
            (disp.components, disp.tuples(), sd.tuples()),
            (3, template.vertices.len(), template.vertices.len())
        );
        for (i, (p0, p)) in template.vertices.iter().zip(&out.vertices).enumerate() {
            let u = Vector3::from_fn(|r, _| disp.values.get_f64(3 * i + r));
            assert!((p0 + u - p).norm() < 1e-12, "node {i}: {p0} + {u} vs {p}");
            let d = target.interpolate(p).0;
            assert!((sd.values.get_f64(i) - d).abs() < 1e-12, "node {i}");
        }
        let dmax = max(nodes.iter().map(|&i| sd.values.get_f64(i).abs()));
        assert!((dmax - r.final_max_abs).abs() < 1e-12, "{dmax} vs {r:?}");
        assert!(quality::tet_quality(&m.mesh).inverted == 0);
    }
}

/// The ball of radius 10 with its cap z > 5 labelled 7 and the rest 3.
fn ball_with_cap() -> TetMesh {
    let level = 3;
    let ball = ellipsoid(Vector3::repeat(10.0), level);
    let mut template = generate::star_volume(&ball.vertices, level, Point3::origin());
    template.faces = topology::boundary_triangles(&template);
    template.face_patches = template
        .faces
        .iter()
        .map(|f| {
            if f.iter().all(|&v| template.vertices[v].z > 5.0) {
                7
            } else {
                3
            }
        })
        .collect();
    template
}

/// Nodes of the faces with (`true`) or without (`false`) patch label 7.
fn patch_nodes(m: &TetMesh, cap: bool) -> Vec<usize> {
    nodes_of(
        m.faces
            .iter()
            .zip(&m.face_patches)
            .filter(|(_, &p)| (p == 7) == cap)
            .map(|(f, _)| *f),
    )
}

/// With every boundary face excluded nothing drives the match: an error.
#[test]
fn excluding_every_patch_is_an_error() {
    let template = ball_with_cap();
    let target = target_grid(&ellipsoid(Vector3::repeat(11.0), 4), 0.4);
    let all = MatchOptions {
        exclude_patches: vec![3, 7],
        ..Default::default()
    };
    let e = match_shape(&template, &target, &all, &|_| {})
        .err()
        .unwrap();
    assert!(e.to_string().contains("excluded"), "{e}");
    // A patch the template does not carry (`--exclude-patch rim` on a mesh
    // whose rim is labelled otherwise) was silently a no-op.
    let absent = MatchOptions {
        exclude_patches: vec![4],
        ..Default::default()
    };
    let e = match_shape(&template, &target, &absent, &|_| {})
        .err()
        .unwrap();
    assert!(e.to_string().contains("no faces labelled 4"), "{e}");
}

/// The target bulges (by up to 4 at the pole) exactly where the excluded
/// cap is, over the template ball itself or the ball grown to radius 11:
/// the loaded part reaches the target, while the cap, which carries no
/// load, stays (nearly) where it was (its inner nodes, off the loaded
/// faces), so its pole stays ~4 from the target. Were the cap loaded, it would follow
/// the bulge (moving by 4, ending on the target).
#[test]
fn an_excluded_cap_is_not_pulled_to_the_target() {
    let template = ball_with_cap();
    let loaded = patch_nodes(&template, false);
    let inner_cap: Vec<usize> = patch_nodes(&template, true)
        .into_iter()
        .filter(|i| loaded.binary_search(i).is_err())
        .collect();
    assert!(inner_cap.len() > 50, "{}", inner_cap.len());
    for radius in [10.0, 11.0] {
        let surface = radial(4, |u| radius + 4.0 * ((u.z - 0.5).max(0.0) / 0.5).powi(2));
        let target = target_grid(&surface, 0.4);
        let opts = MatchOptions {
            exclude_patches: vec![7],
            ..Default::default()
        };
        let m = match_shape(&template, &target, &opts, &|_| {}).unwrap();
        let r = &m.report;
        let on_loaded = max(boundary_distances(&m.mesh, &loaded, &surface));
        let cap_moved = max(inner_cap.iter().map(|&i| m.displacement[i].norm()));
        let cap_gap = max(boundary_distances(&m.mesh, &inner_cap, &surface));
        println!(
            "radius {radius}: error {:.4} → {:.4}, loaded nodes within {on_loaded:.4} of the target, \
             inner cap moved ≤ {cap_moved:.4}, ≤ {cap_gap:.3} from the target",
            r.initial_error, r.final_error
        );
        assert_eq!(r.inverted, 0);
        assert!(r.final_error < 0.01, "{r:?}");
        assert!(
            on_loaded < 0.05,
            "a loaded node lies {on_loaded} from the target"
        );
        if radius > 10.0 {
            assert!(r.initial_error > 0.9, "{r:?}"); // the loaded part had to move
        }
        // Next to its rim the cap is dragged by the loaded part (which
        // moves by 1 over the grown ball): 0.39 there; loaded, it would move by 4.
        assert!(cap_moved < 0.5, "the excluded cap moved by {cap_moved}");
        assert!(
            cap_gap > 3.5,
            "the excluded cap came within {cap_gap} of the target"
        );
    }
}

/// Unknown units: a template in mm matched with `align` onto a target in
/// metres gives the error of the match onto the target in mm, in the
/// target's units (×0.001) (the alignment's initial scale once came out
/// squared, and the template collapsed to volume 0).
#[test]
fn matching_onto_a_target_in_metres_is_the_match_in_mm_scaled() {
    use masque::matching::{match_onto, OntoOptions};
    let ball = generate::star_volume(&generate::icosphere(2).vertices, 2, Point3::origin());
    let mut template = ball.clone();
    for p in &mut template.vertices {
        *p = Point3::from(p.coords * 10.0);
    }
    let lumpy = |s: f64| {
        radial(3, |u| {
            s * 11.0 * (1.0 + 0.2 * u.x * u.x - 0.1 * u.z + 0.15 * u.x * u.y)
        })
    };
    let opts = OntoOptions {
        matching: MatchOptions {
            max_iterations: 60,
            ..Default::default()
        },
        align: true,
        ..Default::default()
    };
    let run = |s: f64| {
        let target = lumpy(s);
        let dom = Domain::inside(SignedDistance::new(&target, SignMethod::Pseudonormal).unwrap());
        match_onto(&template, &dom, &target, &opts, &|_| {}).unwrap()
    };
    let (mm, m) = (run(1.0), run(0.001));
    let scale = m.alignment.as_ref().unwrap().transform.scale
        / mm.alignment.as_ref().unwrap().transform.scale;
    // ICP stops on a relative tolerance, so the two poses agree to about it.
    assert!(
        (scale / 0.001 - 1.0).abs() < 1e-3,
        "alignment scale ratio {scale}"
    );
    // Both descents reach the same error (the last polishing steps, at
    // 1e-4 of the start, may differ by an iteration or two).
    let ratio = m.matched.report.final_error / mm.matched.report.final_error;
    assert!((ratio / 0.001 - 1.0).abs() < 0.1, "error ratio {ratio}");
    let initial = m.matched.report.initial_error / mm.matched.report.initial_error;
    assert!(
        (initial / 0.001 - 1.0).abs() < 1e-3,
        "initial error ratio {initial}"
    );
    assert!(mm.matched.report.final_error < 0.05 * mm.matched.report.initial_error);
    assert_eq!(m.matched.report.inverted, 0);
}

/// The local band of `match_on_grid` (exact near the target, and every
/// cell the descent reads where it matters made exact as it is read) gives
/// the dense grid's matching to the bit; on a grid taken as given, a band
/// too thin for the descent is caught (`left_band`) instead of silently read.
#[test]
fn the_local_band_matches_as_the_dense_grid_and_a_thin_one_is_caught() {
    use masque::geometry::banded::Band;
    use masque::matching::{match_on_grid, target_grid, GridSpacing, Reach};
    let level = 3;
    let ball = ellipsoid(Vector3::repeat(10.0), level);
    let template = generate::star_volume(&ball.vertices, level, Point3::origin());
    let surface = ellipsoid(Vector3::new(12.0, 9.0, 10.0), 5);
    let dom = Domain::inside(SignedDistance::new(&surface, SignMethod::Pseudonormal).unwrap());
    let spacing = GridSpacing::Absolute(0.4);
    let opts = MatchOptions::default();
    let local = match_on_grid(&template, &dom, spacing, Reach::Local, &opts, &|_| {}).unwrap();
    assert_eq!(
        local.reach,
        Reach::Local,
        "{}",
        local.matched.report.stop_reason
    );
    let dense_grid = target_grid(&dom, &template, spacing, Reach::Dense, opts.truncation).unwrap();
    let dense = match_shape(&template, &dense_grid, &opts, &|_| {}).unwrap();
    let (a, b) = (&local.matched.report, &dense.report);
    assert_eq!(
        (a.iterations, a.final_error.to_bits()),
        (b.iterations, b.final_error.to_bits())
    );
    assert_eq!(local.matched.mesh.vertices, dense.mesh.vertices);
    let exact = local.grid.exact.as_ref().unwrap();
    let share = exact.iter().filter(|&&e| e).count() as f64 / exact.len() as f64;
    println!(
        "local band: {:.1} % of the nodes exact, {} iterations",
        100.0 * share,
        a.iterations
    );
    assert!(share < 0.6, "{share}");

    // A band of one cell about a sphere of radius 15: the template's
    // boundary starts 5 units inside, where the grid is interpolated (it is
    // exact to ~3.5 units: cells within 4 half-diagonals of the band are
    // refined), and the descent says so rather than read it.
    let big = Domain::inside(
        SignedDistance::new(
            &ellipsoid(Vector3::repeat(15.0), 4),
            SignMethod::Pseudonormal,
        )
        .unwrap(),
    );
    let (lo, hi) = big.bounds();
    let thin =
        Grid::sample_banded(|p| big.distance(p), &lo, &hi, 0.4, 2.0, &Band::uniform(0.4)).unwrap();
    let m = match_shape(&template, &thin, &opts, &|_| {}).unwrap();
    assert!(
        m.report.left_band && m.report.stop_reason.contains("exact band"),
        "{}",
        m.report.stop_reason
    );
    // On demand, a band as thin about a sphere of radius 7 — the template's
    // boundary starts 3 units outside, where every read matters (d_T is
    // truncated only inside) — gives the dense grid's matching: every cell
    // a read needs is made exact first, with the dense grid's bits.
    let small = Domain::inside(
        SignedDistance::new(
            &ellipsoid(Vector3::repeat(7.0), 4),
            SignMethod::Pseudonormal,
        )
        .unwrap(),
    );
    let (lo, hi) = template.bounds().unwrap();
    let field = |p: &Point3<f64>| small.distance(p);
    let checked = Band {
        checked: true,
        ..Band::uniform(0.4)
    };
    let mut grid = Grid::sample_banded(field, &lo, &hi, 0.4, 2.0, &checked).unwrap();
    let od = match_shape_on_demand(&template, &mut grid, &field, &opts, &|_| {}).unwrap();
    let dense = Grid::sample(field, &lo, &hi, 0.4, 2.0).unwrap();
    let d = match_shape(&template, &dense, &opts, &|_| {}).unwrap();
    assert!(!od.report.left_band, "{}", od.report.stop_reason);
    assert_eq!(od.mesh.vertices, d.mesh.vertices);
    assert_eq!(od.report.iterations, d.report.iterations);
    let made = od.report.on_demand.expect("on demand");
    println!("thin band on demand: {} nodes made exact", made.nodes);
    assert!(made.nodes > 0, "the boundary starts off the band");
    // Every boundary node reads where it matters (inner ones only above −c).
    let on_boundary: Vec<Point3<f64>> = topology::boundary_triangles(&od.mesh)
        .into_iter()
        .flatten()
        .map(|v| od.mesh.vertices[v])
        .collect();
    for p in &on_boundary {
        assert!(grid.exact_at(p));
        assert_eq!(
            grid.interpolate(p).0.to_bits(),
            dense.interpolate(p).0.to_bits()
        );
    }
    // A second request evaluates nothing.
    assert_eq!(grid.make_exact(&field, &on_boundary), 0);
}

/// On a d_T that is not convex — a shell, inside one surface and outside
/// another, where −d_inner is concave and a coarse trilinear value lies
/// below the fine one — the local band with its cells made exact on demand
/// gives the dense grid's matching to the bit, with the default truncation
/// and with a deeper one (the band is sized with the descent's c; here one
/// sized with the default c passes too, its inner reads above −c being
/// made exact on demand). Fails when `make_exact` writes nothing.
#[test]
fn on_demand_matches_the_dense_grid_on_a_shell() {
    use masque::matching::{match_on_grid, target_grid, GridSpacing, Reach};
    // Inner nodes as deep as 5 units, deeper than either truncation's c;
    // the outer boundary starts up to 3.5 units off the target, beyond the
    // one-cell band outside.
    let template = generate::spherical_shell(Point3::origin(), 3.0, 14.0, 3, 4);
    let closed = |m: &TriMesh| SignedDistance::new(m, SignMethod::Pseudonormal).unwrap();
    let dom = Domain::between(
        closed(&ellipsoid(Vector3::new(17.5, 12.0, 16.5), 4)),
        closed(&ellipsoid(Vector3::new(2.5, 2.2, 2.4), 4)),
    )
    .unwrap();
    let spacing = GridSpacing::Absolute(0.4);
    for truncation in [MatchOptions::default().truncation, 12.0] {
        let opts = MatchOptions {
            truncation,
            max_iterations: 30,
            ..Default::default()
        };
        let local = match_on_grid(&template, &dom, spacing, Reach::Local, &opts, &|_| {}).unwrap();
        let dense_grid = target_grid(&dom, &template, spacing, Reach::Dense, truncation).unwrap();
        let dense = match_shape(&template, &dense_grid, &opts, &|_| {}).unwrap();
        let (a, b) = (&local.matched.report, &dense.report);
        println!(
            "truncation {truncation}: {} iterations, error {:.4} -> {:.5}, {} nodes on demand",
            b.iterations,
            b.initial_error,
            b.final_error,
            a.on_demand.map_or(0, |o| o.nodes)
        );
        assert_eq!(a.iterations, b.iterations, "truncation {truncation}");
        assert_eq!(
            local.matched.mesh.vertices, dense.mesh.vertices,
            "truncation {truncation}"
        );
        assert!(b.final_error < 0.05 * b.initial_error, "{}", b.stop_reason);
    }
}
