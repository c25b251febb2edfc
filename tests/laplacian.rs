//! Laplacian deformation (seed 003 eqs. 12–26): rigid motions of the
//! handles, the constraint weight, refusals.

use masque::mesh::TriMesh;
use masque::morph::laplacian::{Handle, Laplacian, Weights};
use nalgebra::{Point3, Rotation3, Vector3};

/// A face-sized bumpy sheet: `n` × `n` vertices over 150 × 150 mm.
fn sheet(n: usize) -> TriMesh {
    let step = 150.0 / (n - 1) as f64;
    let vertices = (0..n * n)
        .map(|k| {
            let (x, y) = ((k % n) as f64 * step, (k / n) as f64 * step);
            Point3::new(
                x,
                y,
                20.0 * (x / 40.0).sin() * (y / 55.0).cos() + 0.001 * x * y,
            )
        })
        .collect();
    let mut triangles = Vec::new();
    for r in 0..n - 1 {
        for c in 0..n - 1 {
            let (a, b, d, e) = (
                r * n + c,
                r * n + c + 1,
                (r + 1) * n + c,
                (r + 1) * n + c + 1,
            );
            triangles.push([a, b, e]);
            triangles.push([a, e, d]);
        }
    }
    TriMesh::new(vertices, triangles)
}

/// 30 vertices spread over the sheet.
fn handles(n: usize) -> Vec<usize> {
    (0..30).map(|k| ((k * 7919) % (n * n - 1)) + 1).collect()
}

fn at_vertices(v: &[usize]) -> Vec<Handle> {
    v.iter().map(|&v| Handle::vertex(v)).collect()
}

/// The largest distance of the result from the handles' motion applied to
/// every vertex.
fn rigid_error(
    mesh: &TriMesh,
    weights: Weights,
    motion: &dyn Fn(&Point3<f64>) -> Point3<f64>,
    rotation_aware: Option<usize>,
) -> f64 {
    let h = handles(41);
    let targets: Vec<Point3<f64>> = h.iter().map(|&i| motion(&mesh.vertices[i])).collect();
    let mut lap = Laplacian::new(mesh, weights, &at_vertices(&h), &[], 1.0).unwrap();
    let d = lap.deform(&targets, rotation_aware).unwrap();
    d.points
        .iter()
        .zip(&mesh.vertices)
        .map(|(p, v)| (p - motion(v)).norm())
        .fold(0.0, f64::max)
}

/// All handles moved by one translation: both weightings reproduce it
/// exactly (δ is translation invariant); by one rotation (20° about a
/// tilted axis): the plain solve bends the surface (δ does not turn), the
/// rotation-aware variant (eqs. 24–25) reproduces it, with or without its
/// per-vertex iterations. Measured
/// on a 41 × 41 sheet of 150 mm, 30 handles, W = 1: largest vertex error
/// (mm) printed with --nocapture.
#[test]
fn rigid_motions_of_the_handles() {
    let mesh = sheet(41);
    let t = Vector3::new(12.0, -7.0, 30.0);
    let shift = |p: &Point3<f64>| p + t;
    let r = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(0.3, 1.0, 0.5)),
        20f64.to_radians(),
    );
    let turn = move |p: &Point3<f64>| Point3::from(r * p.coords) + t;
    for weights in [Weights::Uniform, Weights::Cotangent] {
        let moved = rigid_error(&mesh, weights, &shift, None);
        assert!(moved < 1e-9, "{weights:?} translation: {moved:e}");
        let plain = rigid_error(&mesh, weights, &turn, None);
        let aware = [0, 5].map(|k| rigid_error(&mesh, weights, &turn, Some(k)));
        eprintln!("{weights:?}: rotation error plain {plain:.3} mm, rotation-aware 0/5 iterations {:.2e} / {:.2e} mm", aware[0], aware[1]);
        assert!(plain > 1.0, "{weights:?}: {plain}");
        assert!(aware[0] < 1e-9 && aware[1] < 1e-9, "{weights:?}: {aware:?}");
    }
}

/// From `SPLIT_FROM` unknowns on the factor is split in two halves of the
/// surface and their separator: the same exact reproductions (translation
/// with both weightings, rotation with the rotation-aware variant) on a
/// 160 × 160 sheet, and the whole factor's result to round-off.
#[test]
fn the_split_factor_reproduces_rigid_motions() {
    let side = 160;
    assert!(side * side >= masque::morph::laplacian::SPLIT_FROM);
    let mesh = sheet(side);
    let h: Vec<usize> = (0..30)
        .map(|k| ((k * 7919) % (side * side - 1)) + 1)
        .collect();
    let r = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(0.3, 1.0, 0.5)),
        20f64.to_radians(),
    );
    let t = Vector3::new(12.0, -7.0, 30.0);
    for weights in [Weights::Uniform, Weights::Cotangent] {
        let mut lap = Laplacian::new(&mesh, weights, &at_vertices(&h), &[], 1.0).unwrap();
        let separator = lap.separator().expect("split");
        assert!(separator < 2 * side + 10, "{separator}");
        for (motion, aware) in [
            (
                Box::new(|p: &Point3<f64>| p + t) as Box<dyn Fn(&Point3<f64>) -> Point3<f64>>,
                None,
            ),
            (
                Box::new(move |p: &Point3<f64>| Point3::from(r * p.coords) + t),
                Some(0),
            ),
        ] {
            let targets: Vec<Point3<f64>> = h.iter().map(|&i| motion(&mesh.vertices[i])).collect();
            let d = lap.deform(&targets, aware).unwrap();
            let err = d
                .points
                .iter()
                .zip(&mesh.vertices)
                .map(|(p, v)| (p - motion(v)).norm())
                .fold(0.0, f64::max);
            // 6.0e-7 mm split, 6.1e-7 mm with the whole factor (the
            // normal equations' conditioning at 25,600 unknowns).
            assert!(err < 1e-5, "{weights:?} {aware:?}: {err:e}");
        }
    }
    let bent: Vec<Point3<f64>> = h
        .iter()
        .map(|&i| mesh.vertices[i] + Vector3::new(3.0, -2.0, 5.0 * (i as f64).sin()))
        .collect();
    let solve = |split_from: usize| {
        let mut lap = Laplacian::with_split_from(
            &mesh,
            Weights::Cotangent,
            &at_vertices(&h),
            &[],
            1.0,
            split_from,
        )
        .unwrap();
        (lap.separator(), lap.deform(&bent, None).unwrap().points)
    };
    let ((split_at, split), (whole_at, whole)) = (
        solve(masque::morph::laplacian::SPLIT_FROM),
        solve(usize::MAX),
    );
    assert!(split_at.is_some() && whole_at.is_none());
    let off = split
        .iter()
        .zip(&whole)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(off < 1e-6, "split against whole: {off:e} mm");
}

/// A larger W holds the handles closer (the seed's W = 1 leaves them off
/// their targets where the deformation is large); refusals.
#[test]
fn constraint_weight_and_refusals() {
    let mesh = sheet(21);
    let h: Vec<usize> = vec![0, 20, 220, 420, 440, 110];
    let targets: Vec<Point3<f64>> = h
        .iter()
        .enumerate()
        .map(|(k, &i)| mesh.vertices[i] + Vector3::new(0.0, 0.0, if k == 2 { 15.0 } else { 0.0 }))
        .collect();
    let miss = |w: f64| {
        Laplacian::new(&mesh, Weights::Uniform, &at_vertices(&h), &[], w)
            .unwrap()
            .deform(&targets, None)
            .unwrap()
            .max_handle_miss
    };
    let (m1, m10, m100) = (miss(1.0), miss(10.0), miss(100.0));
    eprintln!("largest handle miss W = 1: {m1:.3}, 10: {m10:.3}, 100: {m100:.4} mm");
    assert!(m1 > m10 && m10 > m100 && m100 < 0.01 * m1);
    let err = |r: masque::Result<Laplacian>| r.err().expect("refused").to_string();
    let one = at_vertices(&[3]);
    assert!(err(Laplacian::new(
        &mesh,
        Weights::Uniform,
        &at_vertices(&[3, 9999]),
        &[],
        1.0
    ))
    .contains("441 vertices"));
    assert!(err(Laplacian::new(&mesh, Weights::Uniform, &one, &[], 0.0)).contains("in (0, 1e4]"));
    assert!(err(Laplacian::new(&mesh, Weights::Uniform, &one, &[], 1e8)).contains("round-off"));
    // Corner weights that are not barycentric, corners that are no triangle.
    let t = mesh.triangles[5];
    let skew = Handle {
        corners: t,
        weights: [0.7, 0.7, -0.4],
    };
    assert!(
        err(Laplacian::new(&mesh, Weights::Uniform, &[skew], &[], 1.0)).contains("not barycentric")
    );
    let apart = Handle {
        corners: [0, 200, 440],
        weights: [0.2, 0.3, 0.5],
    };
    assert!(
        err(Laplacian::new(&mesh, Weights::Uniform, &[apart], &[], 1.0))
            .contains("not joined by edges")
    );
    // A fixed vertex under a handle is left to the handle.
    let mut lap = Laplacian::new(&mesh, Weights::Uniform, &one, &[3, 4], 1e3).unwrap();
    let up = mesh.vertices[3] + Vector3::new(0.0, 0.0, 5.0);
    let d = lap.deform(&[up], None).unwrap();
    assert!(d.max_handle_miss < 0.01 && d.points[4] == mesh.vertices[4]);
    // Two sheets, handles on one only.
    let mut two = mesh.clone();
    let k = two.vertices.len();
    two.vertices.extend(
        mesh.vertices
            .iter()
            .map(|p| p + Vector3::new(500.0, 0.0, 0.0)),
    );
    two.triangles
        .extend(mesh.triangles.iter().map(|t| t.map(|v| v + k)));
    assert!(err(Laplacian::new(
        &two,
        Weights::Cotangent,
        &at_vertices(&h),
        &[],
        1.0
    ))
    .contains("1 of the surface's 2 connected parts"));
    // … or fixed vertices on the other.
    let far: Vec<usize> = (k..k + 5).collect();
    assert!(Laplacian::new(&two, Weights::Cotangent, &at_vertices(&h), &far, 1.0).is_ok());
    let mut lap = Laplacian::new(&mesh, Weights::Uniform, &at_vertices(&h), &[], 1.0).unwrap();
    assert!(lap.deform(&targets[..3], None).is_err());
}

/// The fixed region stays exactly where it is, and holding it by stiff
/// rows instead (a handle on each at the handles' large W) gives the same
/// surface: eq. 22 by elimination is eq. 23 in the limit.
#[test]
fn a_fixed_region_is_eliminated_exactly() {
    let mesh = sheet(31);
    let n = mesh.vertices.len();
    let fixed: Vec<usize> = (0..n).filter(|&v| mesh.vertices[v].y > 100.0).collect();
    let handles: Vec<usize> = vec![40, 47, 100, 200, 310];
    let targets: Vec<Point3<f64>> = handles
        .iter()
        .map(|&i| mesh.vertices[i] + Vector3::new(2.0, -3.0, 6.0))
        .collect();
    for weights in [Weights::Uniform, Weights::Cotangent] {
        let exact = Laplacian::new(&mesh, weights, &at_vertices(&handles), &fixed, 1e4)
            .unwrap()
            .deform(&targets, None)
            .unwrap();
        for &x in &fixed {
            assert_eq!(exact.points[x], mesh.vertices[x]);
        }
        // The fixed vertices as handles too, at the same stiff W.
        let all: Vec<usize> = handles.iter().chain(&fixed).copied().collect();
        let mut soft = Laplacian::new(&mesh, weights, &at_vertices(&all), &[], 1e4).unwrap();
        let u: Vec<Point3<f64>> = targets
            .iter()
            .copied()
            .chain(fixed.iter().map(|&x| mesh.vertices[x]))
            .collect();
        let stiff = soft.deform(&u, None).unwrap();
        let worst = (0..n)
            .filter(|v| !fixed.contains(v))
            .map(|v| (stiff.points[v] - exact.points[v]).norm())
            .fold(0.0, f64::max);
        let moved = (0..n)
            .map(|v| (exact.points[v] - mesh.vertices[v]).norm())
            .fold(0.0, f64::max);
        assert!(
            moved > 1.0 && worst < 1e-6 * moved,
            "{weights:?}: {worst} of {moved}"
        );
    }
}

/// A handle inside a triangle (barycentric corner weights) lands its point,
/// not a vertex, on the target: its miss is the weighted corners'.
#[test]
fn a_handle_inside_a_triangle_lands_its_point() {
    let mesh = sheet(21);
    let t = mesh.triangles[100];
    let h = Handle {
        corners: t,
        weights: [0.2, 0.5, 0.3],
    };
    let at = |v: &[Point3<f64>]| {
        Point3::from(v[t[0]].coords * 0.2 + v[t[1]].coords * 0.5 + v[t[2]].coords * 0.3)
    };
    let target = at(&mesh.vertices) + Vector3::new(1.0, 2.0, 4.0);
    let mut lap =
        Laplacian::new(&mesh, Weights::Cotangent, &[h, Handle::vertex(0)], &[], 1e3).unwrap();
    let d = lap.deform(&[target, mesh.vertices[0]], None).unwrap();
    assert!(
        (at(&d.points) - target).norm() < 1e-3,
        "{}",
        (at(&d.points) - target).norm()
    );
    assert!(d.max_handle_miss < 1e-3);
}

/// deform_surface refuses targets in another unit, frame or mirror image,
/// and counts as fixed only the vertices it holds.
#[test]
fn surface_targets_are_checked_and_fixed_vertices_counted() {
    use masque::morph::surface::{deform_surface, Move, SurfaceOptions};
    let mesh = sheet(21);
    let picks = [30usize, 50, 200, 260, 380, 110];
    // A bump on the sheet keeps the handles off one plane.
    let moves: Vec<Move> = picks
        .iter()
        .map(|&i| Move {
            name: format!("h{i}"),
            from: mesh.vertices[i],
            to: mesh.vertices[i] + Vector3::new(0.0, 0.0, 2.0),
        })
        .collect();
    let opts = SurfaceOptions::default();
    assert!(deform_surface(&mesh, &moves, &[], &opts).is_ok());
    let map = |f: &dyn Fn(Point3<f64>) -> Point3<f64>| -> Vec<Move> {
        moves
            .iter()
            .map(|m| Move {
                to: f(m.to),
                ..m.clone()
            })
            .collect()
    };
    let err = |m: Vec<Move>| {
        deform_surface(&mesh, &m, &[], &opts)
            .err()
            .expect("refused")
            .to_string()
    };
    assert!(err(map(&|p| Point3::from(p.coords * 1e-3))).contains("another unit"));
    // A mirror image needs handles that span 3D: on a sphere.
    let mut ball = masque::mesh::generate::icosphere(3);
    ball.vertices
        .iter_mut()
        .for_each(|v| *v = Point3::from(v.coords * 50.0));
    let around: Vec<Move> = [0usize, 100, 200, 300, 400, 500]
        .iter()
        .map(|&i| Move {
            name: format!("b{i}"),
            from: ball.vertices[i],
            to: Point3::new(-ball.vertices[i].x, ball.vertices[i].y, ball.vertices[i].z),
        })
        .collect();
    let e = deform_surface(&ball, &around, &[], &opts)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("mirror"), "{e}");
    assert!(err(map(&|p| p + Vector3::new(1e6, 0.0, 0.0))).contains("outside the surface's box"));
    // Fixed beyond 1 mm: every vertex but the handles' triangles' corners.
    let tight = SurfaceOptions {
        fixed_beyond: Some(1e-6),
        ..opts
    };
    let d = deform_surface(&mesh, &moves, &[], &tight).unwrap();
    let moved = d
        .mesh
        .vertices
        .iter()
        .zip(&mesh.vertices)
        .filter(|(a, b)| a != b)
        .count();
    // The count is of vertices that did not move.
    assert!(mesh.vertices.len() - moved >= d.fixed && moved > 0 && d.fixed > 0);
    assert!(
        d.warnings
            .iter()
            .any(|w| w.contains("only the handles' triangles")),
        "{:?}",
        d.warnings
    );
}

/// Coincident vertices of a connected mesh stay apart (a slit: an opened
/// oral fissure's lips); only a triangle soup is joined.
#[test]
fn a_slit_is_not_joined() {
    use masque::morph::surface::{deform_surface, Move, SurfaceOptions};
    let a = sheet(11);
    let mut two = a.clone();
    let k = two.vertices.len();
    // The second sheet is the first mirrored about x = 150: its column there
    // lies on the first's, vertex on vertex.
    two.vertices.extend(
        a.vertices
            .iter()
            .map(|p| Point3::new(300.0 - p.x, p.y, p.z)),
    );
    two.triangles
        .extend(a.triangles.iter().map(|t| [t[0] + k, t[2] + k, t[1] + k]));
    let coincident = (0..k)
        .filter(|&i| a.vertices.iter().any(|q| *q == two.vertices[k + i]))
        .count();
    assert_eq!(coincident, 11);
    let moves: Vec<Move> = [12usize, 60, k + 12, k + 60]
        .iter()
        .map(|&i| Move {
            name: format!("h{i}"),
            from: two.vertices[i],
            to: two.vertices[i] + Vector3::new(0.0, 0.0, 1.0),
        })
        .collect();
    let d = deform_surface(&two, &moves, &[], &SurfaceOptions::default()).unwrap();
    assert_eq!(d.mesh.vertices.len(), two.vertices.len());
    assert_eq!(d.merged_vertices, 0);
}
