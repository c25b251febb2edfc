//! Elastic shape matching (seed 001 §3) on shapes whose answer is known.
use masque::geometry::{Domain, Grid, SignMethod, SignedDistance};
use masque::matching::{match_shape, MatchOptions};
use masque::mesh::{generate, quality, TriMesh};
use nalgebra::{Point3, Vector3};

fn ellipsoid(a: Vector3<f64>, level: usize) -> TriMesh {
    let mut s = generate::icosphere(level);
    for p in &mut s.vertices {
        *p = Point3::from(p.coords.component_mul(&a));
    }
    s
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
        let b = masque::mesh::topology::extract_boundary(&m.mesh).surface;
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
        // The displacement is Ω0 → Ω_k.
        for ((a, b), u) in m
            .mesh
            .vertices
            .iter()
            .zip(&template.vertices)
            .zip(&m.displacement)
        {
            assert!((a - (b + u)).norm() < 1e-12);
        }
        assert!(quality::tet_quality(&m.mesh).inverted == 0);
    }
}

/// Excluded patches carry no load: with every boundary face excluded there
/// is nothing to drive the match (an error); with half excluded the match
/// still runs and the loaded half reaches the target.
#[test]
fn excluded_patches_carry_no_load() {
    let level = 3;
    let ball = ellipsoid(Vector3::repeat(10.0), level);
    let mut template = generate::star_volume(&ball.vertices, level, Point3::origin());
    let faces: Vec<[usize; 3]> = masque::mesh::topology::boundary_triangles(&template);
    template.face_patches = faces
        .iter()
        .map(|f| {
            if f.iter().all(|&v| template.vertices[v].z > 0.0) {
                7
            } else {
                3
            }
        })
        .collect();
    template.faces = faces;
    let target = target_grid(&ellipsoid(Vector3::repeat(11.0), 5), 0.4);
    let all = MatchOptions {
        exclude_patches: vec![3, 7],
        ..Default::default()
    };
    assert!(match_shape(&template, &target, &all, &|_| {}).is_err());
    let upper = MatchOptions {
        exclude_patches: vec![3],
        ..Default::default()
    };
    let m = match_shape(&template, &target, &upper, &|_| {}).unwrap();
    // The error counts the loaded (upper) patch: it ends on the target.
    assert!(
        m.report.initial_error > 0.9 && m.report.final_error < 0.05,
        "{:?}",
        m.report
    );
    assert_eq!(m.report.inverted, 0);
}
