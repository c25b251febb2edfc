//! The eFace-template method (seed 000 §2.2–2.4): dense surface
//! registration, the volume spline, element shape and the scores, each
//! against a value it must reach.

use masque::geometry::TriangleIndex;
use masque::mesh::generate::{box_tets, icosphere};
use masque::mesh::quality::{tet_quality, tet_shape};
use masque::mesh::topology::extract_boundary;
use masque::mesh::{DataArray, TriMesh};
use masque::morph::dense::{register, Anchor, DenseOptions};
use masque::morph::eface::{eface, EfaceOptions, Patient};
use masque::morph::resolution::resolution_study;
use masque::morph::score::{muscle_overlap, score};
use masque::morph::volume::{bad_triangles, interpolate, samples, MovedSurface};
use masque::morph::{Kernel, Tps};
use nalgebra::{Matrix3, Point3, Vector3};

fn sphere(level: usize, r: f64) -> TriMesh {
    let mut s = icosphere(level);
    for p in &mut s.vertices {
        *p = Point3::from(p.coords * r);
    }
    s
}

/// A radius-10 sphere registered onto a radius-12 one lands on it to the
/// umbrella's shrinkage (≈ h²/4R), and a landmark held on a point of the
/// target is carried there, not left where projection would put it.
#[test]
fn dense_registration_lands_on_the_target_and_holds_its_landmarks() {
    let template = sphere(3, 10.0);
    let target = sphere(5, 12.0);
    let index = TriangleIndex::new(&target).unwrap();
    // Landmark: the centroid of triangle 0, held 1.5 mm sideways of its radial image.
    let t = template.triangles[0];
    let c = template
        .triangle(0)
        .iter()
        .map(|p| p.coords)
        .sum::<Vector3<f64>>()
        / 3.0;
    let side = (template.vertices[t[1]] - template.vertices[t[0]]).normalize();
    let goal = index
        .closest_point(&Point3::from(c.normalize() * 12.0 + side * 1.5))
        .point;
    let anchors = [Anchor {
        triangle: 0,
        barycentric: [1.0 / 3.0; 3],
        target: goal,
    }];
    let opts = DenseOptions {
        max_rounds: 60,
        ..Default::default()
    };
    let fit = register(&template, &index, &anchors, &opts).unwrap();
    let radial: Vec<f64> = fit
        .vertices
        .iter()
        .map(|p| (p.coords.norm() - 12.0).abs())
        .collect();
    let mean = radial.iter().sum::<f64>() / radial.len() as f64;
    assert!(mean < 0.1, "mean |r − 12| {mean}");
    // The landmark point itself: within a fraction of the 1.5 mm it was asked to move.
    let p: Vector3<f64> = (0..3).map(|k| fit.vertices[t[k]].coords / 3.0).sum();
    assert!(
        (p - goal.coords).norm() < 0.5,
        "landmark {} mm off",
        (p - goal.coords).norm()
    );
    assert!(fit.converged, "{:?}", fit.updates);
    // Monotone after the first round: the same system each round, a contraction.
    assert!(
        fit.updates
            .windows(2)
            .skip(1)
            .all(|w| w[1] <= w[0] * 1.0001),
        "{:?}",
        fit.updates
    );
}

/// A spline reproduces affine maps: the boundary of a box moved by one,
/// sampled at 3 mm, carries every interior node by the same map.
#[test]
fn the_volume_spline_carries_an_affine_motion_into_the_volume() {
    let mesh = box_tets(Point3::origin(), Point3::new(20.0, 16.0, 12.0), [10, 8, 6]);
    let a = Matrix3::new(1.1, 0.05, 0.0, -0.03, 0.95, 0.02, 0.01, 0.0, 1.05);
    let map = |p: &Point3<f64>| Point3::from(a * p.coords + Vector3::new(2.0, -1.0, 0.5));
    let b = extract_boundary(&mesh).surface;
    let to: Vec<Point3<f64>> = b.vertices.iter().map(map).collect();
    let s = samples(&[MovedSurface { from: &b, to: &to }], 3.0, 10.0).unwrap();
    assert!(
        s.count > 100 && s.count < b.vertices.len(),
        "{} samples",
        s.count
    );
    for kernel in [Kernel::ThinPlate, Kernel::Biharmonic] {
        let nodes = interpolate(&s, &mesh.vertices, 0.0, kernel).unwrap();
        let worst = nodes
            .iter()
            .zip(&mesh.vertices)
            .map(|(q, p)| (q - map(p)).norm())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{kernel:?}: {worst}");
    }
}

/// Many centres through the null-space Cholesky agree with the dense
/// interpolation conditions: f(x_i) = y_i at 1500 scattered centres.
#[test]
fn a_large_spline_interpolates_its_centres() {
    let mut r = masque::rng::SplitMix(3);
    let x: Vec<Point3<f64>> = (0..1500)
        .map(|_| {
            Point3::new(
                90.0 * r.next_f64(),
                70.0 * r.next_f64(),
                60.0 * r.next_f64(),
            )
        })
        .collect();
    let y: Vec<Point3<f64>> = x
        .iter()
        .map(|p| {
            p + Vector3::new(
                (p.y / 9.0).sin(),
                (p.z / 7.0).cos(),
                0.5 * (p.x / 11.0).sin(),
            )
        })
        .collect();
    let f = Tps::fit(&x, &y, 0.0, Kernel::ThinPlate).unwrap();
    let worst = x
        .iter()
        .zip(&y)
        .map(|(p, q)| (f.apply(p) - q).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-7, "{worst}");
}

/// Bad triangles: a sliver (an angle below 10°) and two triangles crossing
/// each other are bad; a fair triangle elsewhere is not.
#[test]
fn bad_triangles_are_slivers_and_crossings() {
    let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
    let m = TriMesh::new(
        vec![
            // 0: a fair triangle far away.
            p(100.0, 0.0, 0.0),
            p(110.0, 0.0, 0.0),
            p(105.0, 8.0, 0.0),
            // 1: a sliver.
            p(0.0, 50.0, 0.0),
            p(10.0, 50.0, 0.0),
            p(5.0, 50.5, 0.0),
            // 2 and 3 cross each other.
            p(0.0, 0.0, 0.0),
            p(10.0, 0.0, 0.0),
            p(5.0, 8.0, 0.0),
            p(5.0, 3.0, -4.0),
            p(5.0, 3.0, 4.0),
            p(12.0, 3.0, 0.0),
        ],
        vec![[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]],
    );
    assert_eq!(
        bad_triangles(&m, 10.0).unwrap(),
        vec![false, true, true, true]
    );
}

/// Shape is 1 for a regular tet at any size, 0 flat or inverted, in between
/// for a needle.
#[test]
fn tet_shape_is_one_for_a_regular_tet_and_zero_when_flat() {
    let regular = [
        Point3::new(1.0, -1.0, -1.0),
        Point3::new(1.0, 1.0, 1.0),
        Point3::new(-1.0, 1.0, -1.0),
        Point3::new(-1.0, -1.0, 1.0),
    ];
    for s in [1e-3, 1.0, 1e3] {
        let t = regular.map(|p| Point3::from(p.coords * s));
        assert!((tet_shape(&t) - 1.0).abs() < 1e-12, "{}", tet_shape(&t));
    }
    let mut flat = regular;
    let plane =
        regular[0].coords + (regular[1] - regular[0]) * 0.3 + (regular[2] - regular[0]) * 0.3;
    flat[3] = Point3::from(plane);
    assert!(tet_shape(&flat).abs() < 1e-12);
    let inverted = [regular[1], regular[0], regular[2], regular[3]];
    assert_eq!(tet_shape(&inverted), 0.0);
    let mut needle = regular;
    needle[3] = Point3::from(regular[3].coords * 6.0);
    let s = tet_shape(&needle);
    assert!(s > 0.05 && s < 0.7, "{s}");
}

/// A mesh overlaps itself fully; shifted by a third of a muscle's width it
/// keeps part of it, recall and precision alike.
#[test]
fn a_muscle_overlaps_itself_fully_and_a_shifted_copy_in_part() {
    let mut m = box_tets(Point3::origin(), Point3::new(30.0, 10.0, 10.0), [15, 5, 5]);
    let labels: Vec<i32> = (0..m.tets.len())
        .map(|t| {
            let c: Vector3<f64> = (0..4)
                .map(|k| m.vertices[m.tets[t][k]].coords)
                .sum::<Vector3<f64>>()
                / 4.0;
            if c.x > 6.0 && c.x < 18.0 {
                1
            } else {
                0
            }
        })
        .collect();
    m.data.set_cell(DataArray::labels("muscle", labels));
    let same = muscle_overlap(&m, &m, 0.5);
    assert_eq!(same.len(), 1);
    assert!((same[0].recall - 1.0).abs() < 1e-12 && (same[0].precision - 1.0).abs() < 1e-12);
    let mut shifted = m.clone();
    for p in &mut shifted.vertices {
        p.x += 4.0;
    }
    let o = &muscle_overlap(&shifted, &m, 0.5)[0];
    // 12 mm wide, shifted 4: 8/12 of each.
    assert!(
        (o.recall - 2.0 / 3.0).abs() < 0.03 && (o.precision - 2.0 / 3.0).abs() < 0.03,
        "{o:?}"
    );
}

/// On the phantom (level 3): eFace brings the template mask onto another
/// subject closer than its landmark spline alone (LbT with the manual
/// landmarks), inverts no tet, and maps the muscles onto theirs.
#[test]
fn eface_fits_a_phantom_subject_better_than_its_landmarks_alone() {
    let params = masque::phantom::subject_params(2, 11);
    let opts = masque::phantom::GenOptions {
        level: 3,
        layers: 2,
    };
    let s: Vec<_> = params
        .iter()
        .map(|p| masque::phantom::generate_subject(p, opts, 1))
        .collect();
    let patient = Patient {
        skin: &s[1].face,
        skull: &s[1].skull,
        landmarks: &s[1].landmarks,
    };
    let (moved, report) = eface(
        &s[0].mask,
        &s[0].landmarks,
        &patient,
        &EfaceOptions::default(),
    )
    .unwrap();
    let e = score(
        &s[0].mask,
        &moved,
        &s[0].landmarks,
        &patient,
        Some(&s[1].mask),
    )
    .unwrap();
    let (lbt, _) =
        masque::morph::fit_landmarks(&s[0].landmarks, &s[1].landmarks, 0.1, Kernel::ThinPlate)
            .unwrap();
    let mut landmarks_only = s[0].mask.clone();
    landmarks_only.vertices = lbt.apply_all(&landmarks_only.vertices);
    let l = score(
        &s[0].mask,
        &landmarks_only,
        &s[0].landmarks,
        &patient,
        Some(&s[1].mask),
    )
    .unwrap();
    assert!(
        e.skin.rms < 0.5 * l.skin.rms,
        "RE skin {} vs LbT {}",
        e.skin.rms,
        l.skin.rms
    );
    assert!(
        e.skull.rms < 0.5 * l.skull.rms,
        "RE skull {} vs LbT {}",
        e.skull.rms,
        l.skull.rms
    );
    assert_eq!(tet_quality(&moved).inverted, 0);
    assert!(e.landmarks.rms < 3.0, "CE {}", e.landmarks.rms);
    assert!(report.samples.count > 100, "{}", report.samples.count);
    assert!(!e.muscles.is_empty());
    let (r, p) = (e.mean_recall.unwrap(), e.mean_precision.unwrap());
    assert!(r > 0.5 && p > 0.5, "recall {r} precision {p}");

    // Seed 000 Fig. 6's study on the same pair: at 3 mm it is the run above
    // to the bit; coarser cells keep fewer samples and land the surfaces
    // less closely; a resolution past a quarter of the template is refused
    // in its row, the others still scored.
    let study = resolution_study(
        &s[0].mask,
        &s[0].landmarks,
        &patient,
        Some(&s[1].mask),
        &[3.0, 20.0, 1e6],
        &EfaceOptions::default(),
        &|_| {},
    )
    .unwrap();
    let rows = &study.rows;
    let at3 = rows[0].scores.as_ref().unwrap();
    assert_eq!(rows[0].samples, report.samples.count);
    assert_eq!(at3.skin.rms.to_bits(), e.skin.rms.to_bits());
    assert_eq!(at3.skull.rms.to_bits(), e.skull.rms.to_bits());
    let at20 = rows[1].scores.as_ref().unwrap();
    assert!(
        rows[1].samples < rows[0].samples * 3 / 4,
        "{} vs {}",
        rows[1].samples,
        rows[0].samples
    );
    assert!(
        at20.skin.rms > at3.skin.rms,
        "{} vs {}",
        at20.skin.rms,
        at3.skin.rms
    );
    assert!(rows[2].scores.is_none());
    assert!(
        rows[2].refused.as_deref().unwrap().contains("quarter"),
        "{:?}",
        rows[2].refused
    );
    assert!(
        study.mean_edge > 1.0 && study.mean_edge < 20.0,
        "{}",
        study.mean_edge
    );
}

/// Both baselines recover an affine motion of the template itself: the
/// patient is the template's own skin, skull and landmarks moved by one
/// affine map, so LbT's spline lands on it exactly and M-M's registrations
/// on its surfaces (sliding along them: it has no landmarks).
#[test]
fn the_baselines_recover_an_affine_motion_of_the_template() {
    let params = masque::phantom::subject_params(1, 5);
    let s = masque::phantom::generate_subject(
        &params[0],
        masque::phantom::GenOptions {
            level: 3,
            layers: 2,
        },
        1,
    );
    let a = Matrix3::new(1.06, 0.03, 0.0, -0.02, 0.97, 0.04, 0.0, 0.02, 1.03);
    let map = |p: &Point3<f64>| Point3::from(a * p.coords + Vector3::new(3.0, -2.0, 1.0));
    let moved = |m: &TriMesh| {
        let mut m = m.clone();
        m.vertices = m.vertices.iter().map(map).collect();
        m
    };
    let (skin, skull) = (moved(&s.face), moved(&s.skull));
    let landmarks: Vec<_> = s
        .landmarks
        .iter()
        .map(|l| masque::io::landmarks::Landmark {
            point: map(&l.point),
            ..l.clone()
        })
        .collect();
    let patient = Patient {
        skin: &skin,
        skull: &skull,
        landmarks: &landmarks,
    };
    let want: Vec<Point3<f64>> = s.mask.vertices.iter().map(map).collect();
    let worst = |m: &masque::mesh::TetMesh| {
        m.vertices
            .iter()
            .zip(&want)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max)
    };
    let mm = masque::morph::baselines::mm(&s.mask, &patient, 0.1).unwrap();
    let sc = score(&s.mask, &mm, &s.landmarks, &patient, None).unwrap();
    assert!(
        sc.skin.rms < 0.05 && sc.skull.rms < 0.05,
        "M-M RE {} {}",
        sc.skin.rms,
        sc.skull.rms
    );
    // Surfaces only, no landmarks: on a near-ellipsoidal head M-M's nodes
    // slide along the surfaces (3.4 mm on average here), while LbT's
    // landmarks pin them.
    let mean = mm
        .vertices
        .iter()
        .zip(&want)
        .map(|(p, q)| (p - q).norm())
        .sum::<f64>()
        / want.len() as f64;
    assert!(
        mean < 6.0,
        "M-M nodes {mean} mm off on average, {} at worst",
        worst(&mm)
    );
    let lbt =
        masque::morph::baselines::landmark_tps(&s.mask, &s.landmarks, &patient, 0.0, None).unwrap();
    assert!(worst(&lbt) < 1e-6, "LbT nodes {} mm off", worst(&lbt));
}
