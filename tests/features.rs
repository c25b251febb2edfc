//! Seed 003's curvature feature template (§2.3): 29 points found on a
//! phantom face where its anatomy is, in the order the seed numbers them,
//! the same in any frame, refused where there is no face.

use masque::geometry::TriangleIndex;
use masque::mesh::TriMesh;
use masque::morph::features::{feature_template, Frame, TemplateOptions};
use nalgebra::{Point3, Rotation3, Vector3};

fn phantom_face() -> (TriMesh, Vec<masque::io::landmarks::Landmark>) {
    let params = masque::phantom::subject_params(1, 2026);
    let s = masque::phantom::generate_subject(
        &params[0],
        masque::phantom::GenOptions {
            level: 4,
            ..Default::default()
        },
        2026,
    );
    (s.face, s.landmarks)
}

/// The points lie on the face, c1 at the phantom's subnasale, the centre
/// points in the seed's order down the profile, E and F either side of the
/// nose tip, each side profile's points in order.
#[test]
fn the_template_is_where_the_anatomy_is() {
    let (face, landmarks) = phantom_face();
    let t = feature_template(&face, &TemplateOptions::default()).unwrap();
    assert_eq!(t.points.len(), 29);
    let at = |name: &str| t.points.iter().find(|l| l.name == name).unwrap().point;
    let index = TriangleIndex::new(&face).unwrap();
    for l in &t.points {
        let d = index.closest_point(&l.point).distance;
        assert!(d < 1e-6, "{} is {d} off the face", l.name);
    }
    // The phantom places these three on rays from the bone (its nose's base
    // and its lips' bumps); the template finds them as curvature extrema.
    // Measured: 4.47, 2.33 and 3.01 mm.
    for (point, name, within) in [
        ("c1", "subnasale", 6.0),
        ("c3", "labrale_superius", 4.0),
        ("c5", "labrale_inferius", 4.0),
    ] {
        let l = landmarks
            .iter()
            .find(|l| l.name == name && l.on_face())
            .unwrap();
        let miss = (at(point) - l.point).norm();
        eprintln!("{point} is {miss:.2} mm from {name}");
        assert!(miss < within, "{point} is {miss:.2} mm from {name}");
    }
    let z = |n: &str| at(n).z;
    assert!(z("c1") > z("c2") && z("c2") > z("c3") && z("c3") > z("c4"));
    assert!(z("c4") > z("c5") && z("c4") > z("c7") && z("c7") > z("c6"));
    let tip = Point3::from(t.nose_tip);
    assert!(at("E").x < tip.x - 5.0 && at("F").x > tip.x + 5.0);
    assert!(at("E").x < at("g1").x && at("g1").x < tip.x && tip.x < at("h1").x);
    for side in ["e", "g", "h", "f"] {
        for k in 1..5 {
            let (a, b) = (format!("{side}{k}"), format!("{side}{}", k + 1));
            assert!(z(&a) > z(&b), "{a} above {b}");
        }
    }
}

/// The face turned and moved, with its frame turned alike, gives the same
/// points turned and moved, inside out and in metres the same points; a
/// face in metres with σ in mm, the back of the head as its front, a frame whose axes are parallel, and a sphere
/// (no nose, no lips), are refused.
#[test]
fn the_template_follows_the_frame_and_refuses_what_is_no_face() {
    let (face, _) = phantom_face();
    let t = feature_template(&face, &TemplateOptions::default()).unwrap();
    let r = Rotation3::from_euler_angles(0.3, -0.2, 0.9);
    let shift = Vector3::new(10.0, -40.0, 7.0);
    let mut moved = face.clone();
    for p in &mut moved.vertices {
        *p = r * *p + shift;
    }
    let opts = TemplateOptions {
        frame: Frame {
            anterior: r * Vector3::y(),
            up: r * Vector3::z(),
        },
        ..Default::default()
    };
    let u = feature_template(&moved, &opts).unwrap();
    let worst = t
        .points
        .iter()
        .zip(&u.points)
        .map(|(a, b)| {
            assert_eq!(a.name, b.name);
            (r * a.point + shift - b.point).norm()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
    // Inside out (an STL wound the other way): the same points.
    let mut flipped = face.clone();
    flipped.flip();
    let f = feature_template(&flipped, &TemplateOptions::default()).unwrap();
    assert!(f.inside_out && !t.inside_out);
    let worst = t
        .points
        .iter()
        .zip(&f.points)
        .map(|(a, b)| (a.point - b.point).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "inside out: {worst}");
    // In metres with σ in metres: the same points, scaled; with σ left at
    // 1 (mm) it is refused as another unit.
    let mut metres = face.clone();
    for p in &mut metres.vertices {
        *p = Point3::from(p.coords * 0.001);
    }
    let in_m = TemplateOptions {
        smoothing: 0.001,
        ..Default::default()
    };
    let m = feature_template(&metres, &in_m).unwrap();
    let worst = t
        .points
        .iter()
        .zip(&m.points)
        .map(|(a, b)| (a.point.coords * 0.001 - b.point.coords).norm() * 1000.0)
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "in metres: {worst} mm");
    let e = feature_template(&metres, &TemplateOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("Another unit"), "{e}");
    // The back of the head taken for the front: refused.
    let back = TemplateOptions {
        frame: Frame {
            anterior: -Vector3::y(),
            up: Vector3::z(),
        },
        ..Default::default()
    };
    let e = feature_template(&face, &back).unwrap_err().to_string();
    assert!(e.contains("frame"), "{e}");
    let parallel = TemplateOptions {
        frame: Frame {
            anterior: Vector3::y(),
            up: Vector3::y() * 2.0,
        },
        ..Default::default()
    };
    let e = feature_template(&face, &parallel).unwrap_err().to_string();
    assert!(e.contains("perpendicular"), "{e}");
    let mut ball = masque::mesh::generate::icosphere(4);
    for p in &mut ball.vertices {
        *p = Point3::from(p.coords * 80.0);
    }
    let e = feature_template(&ball, &TemplateOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("curvature extrema") || e.contains("curvature minimum"),
        "{e}"
    );
}
