//! Thin-plate splines (seed 000 §2.2.1): invariants that fix the solution.

use masque::morph::{Kernel, Tps};
use masque::rng::SplitMix;
use nalgebra::{Matrix3, Point3, Vector3};

fn landmarks(n: usize, seed: u64) -> Vec<Point3<f64>> {
    let mut r = SplitMix(seed);
    (0..n)
        .map(|_| {
            Point3::new(
                80.0 * r.next_f64(),
                60.0 * r.next_f64(),
                50.0 * r.next_f64(),
            )
        })
        .collect()
}

/// A smooth nonlinear warp of a few mm.
fn warp(p: &Point3<f64>) -> Point3<f64> {
    p + Vector3::new(
        3.0 * (p.y / 20.0).sin(),
        2.0 * (p.z / 15.0).cos(),
        1.5 * (p.x / 25.0).sin() * (p.y / 30.0).cos(),
    )
}

const KERNELS: [Kernel; 2] = [Kernel::ThinPlate, Kernel::Biharmonic];

/// An affine map is reproduced exactly, at the landmarks and everywhere,
/// for any smoothing: it has no bending (W = 0).
#[test]
fn an_affine_map_is_reproduced_for_any_smoothing() {
    let x = landmarks(23, 1);
    let a = Matrix3::new(1.1, 0.05, -0.02, 0.03, 0.95, 0.04, -0.01, 0.02, 1.05);
    let b = Vector3::new(4.0, -7.0, 2.5);
    let y: Vec<_> = x.iter().map(|p| Point3::from(a * p.coords + b)).collect();
    for kernel in KERNELS {
        for gamma in [0.0, 0.1, 10.0] {
            let f = Tps::fit(&x, &y, gamma, kernel).unwrap();
            assert!(
                f.weights.iter().all(|w| w.norm() < 1e-9),
                "{kernel:?} γ {gamma}"
            );
            for p in landmarks(50, 2) {
                let want = a * p.coords + b;
                assert!(
                    (f.apply(&p).coords - want).norm() < 1e-9,
                    "{kernel:?} γ {gamma}"
                );
            }
        }
    }
}

/// γ = 0 interpolates the landmarks, the weights satisfy the side
/// conditions PᵀW = 0 (eq. 3's border), and between landmarks the spline
/// follows a smooth warp it never saw.
#[test]
fn without_smoothing_the_spline_interpolates_and_follows_the_warp() {
    let x = landmarks(200, 3);
    let y: Vec<_> = x.iter().map(warp).collect();
    for kernel in KERNELS {
        let f = Tps::fit(&x, &y, 0.0, kernel).unwrap();
        for (p, q) in x.iter().zip(&y) {
            assert!(
                (f.apply(p) - q).norm() < 1e-8,
                "{kernel:?}: {} off",
                (f.apply(p) - q).norm()
            );
        }
        let sum: Vector3<f64> = f.weights.iter().sum();
        let moment: Matrix3<f64> = f
            .weights
            .iter()
            .zip(&x)
            .map(|(w, p)| w * p.coords.transpose())
            .sum();
        assert!(sum.norm() < 1e-9 && moment.norm() < 1e-7, "{sum} {moment}");
        // Inside the landmarks' hull, well away from its faces.
        let probes: Vec<_> = landmarks(300, 4)
            .into_iter()
            .map(|p| Point3::new(20.0 + 0.5 * p.x, 15.0 + 0.5 * p.y, 12.5 + 0.5 * p.z))
            .collect();
        let worst = probes
            .iter()
            .map(|p| (f.apply(p) - warp(p)).norm())
            .fold(0.0, f64::max);
        assert!(worst < 0.5, "{kernel:?}: {worst} mm from the warp");
        assert!(f.bending_energy() > 0.0);
    }
}

/// Smoothing trades residuals for bending, monotonically, and a very large
/// γ leaves the least-squares affine fit of the landmarks.
#[test]
fn smoothing_trades_residuals_for_bending_down_to_the_affine_fit() {
    let x = landmarks(40, 5);
    let y: Vec<_> = x.iter().map(warp).collect();
    for kernel in KERNELS {
        let mut last = (0.0f64, f64::INFINITY);
        for gamma in [0.0, 0.1, 1.0, 10.0, 100.0] {
            let f = Tps::fit(&x, &y, gamma, kernel).unwrap();
            let res: f64 = x
                .iter()
                .zip(&y)
                .map(|(p, q)| (f.apply(p) - q).norm_squared())
                .sum();
            let bend = f.bending_energy();
            assert!(
                res >= last.0 - 1e-9 && bend <= last.1 + 1e-9,
                "{kernel:?} γ {gamma}: {res} {bend} after {last:?}"
            );
            last = (res, bend);
        }
        // γ → ∞: the affine least-squares fit (normal equations on [x 1]).
        let f = Tps::fit(&x, &y, 1e12, kernel).unwrap();
        let mut ata = nalgebra::Matrix4::<f64>::zeros();
        let mut aty = nalgebra::Matrix4x3::<f64>::zeros();
        for (p, q) in x.iter().zip(&y) {
            let r = nalgebra::Vector4::new(p.x, p.y, p.z, 1.0);
            ata += r * r.transpose();
            aty += r * q.coords.transpose();
        }
        let d = ata.try_inverse().unwrap() * aty;
        for p in &x {
            let r = nalgebra::Vector4::new(p.x, p.y, p.z, 1.0);
            let want = (r.transpose() * d).transpose();
            assert!((f.apply(p).coords - want).norm() < 1e-4, "{kernel:?}");
        }
    }
}

#[test]
fn bad_landmarks_are_refused() {
    let x = landmarks(10, 6);
    let y: Vec<_> = x.iter().map(warp).collect();
    let msg = |r: masque::Result<Tps>| r.err().map(|e| e.to_string()).unwrap_or_default();
    let k = Kernel::ThinPlate;
    assert!(msg(Tps::fit(&x[..3], &y[..3], 0.0, k)).contains("at least 4"));
    assert!(msg(Tps::fit(&x, &y[..9], 0.0, k)).contains("correspond"));
    let flat: Vec<_> = x.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    assert!(msg(Tps::fit(&flat, &y, 0.0, k)).contains("plane"));
    let mut nan = x.clone();
    nan[4].y = f64::NAN;
    assert!(msg(Tps::fit(&nan, &y, 0.0, k)).contains("landmark 5"));
    let mut twice = x.clone();
    twice[7] = twice[2];
    let mut y2 = y.clone();
    y2[7] = y2[2] + Vector3::new(1.0, 0.0, 0.0);
    assert!(msg(Tps::fit(&twice, &y2, 0.0, k)).contains("coincide"));
    assert!(
        Tps::fit(&twice, &y2, 0.1, k).is_ok(),
        "smoothing resolves repeated landmarks"
    );
    assert!(msg(Tps::fit(&x, &y, -1.0, k)).contains("≥ 0"));
    // A micrometre off a plane is still a plane (the affine part is round-off).
    let thin: Vec<_> = x
        .iter()
        .enumerate()
        .map(|(i, p)| Point3::new(p.x, p.y, 1e-3 * (i % 2) as f64))
        .collect();
    assert!(msg(Tps::fit(&thin, &y, 0.1, k)).contains("plane"));
    // Nearly repeated landmarks with γ = 0: the spline cannot pass through both.
    let mut near = x.clone();
    near[7] = near[2] + Vector3::new(1e-9, 0.0, 0.0);
    assert!(msg(Tps::fit(&near, &y2, 0.0, k)).contains("coincide"));
    // Left and right swapped: a reflection, refused (it turns the mesh inside out).
    let mirror: Vec<_> = y.iter().map(|p| Point3::new(-p.x, p.y, p.z)).collect();
    assert!(msg(Tps::fit(&x, &mirror, 0.1, k)).contains("reflection"));
}

/// Named landmarks: pairs by name and surface, says what was left out on
/// either side and when the target spreads at another scale (units), and
/// finds a source landmark far from the mesh it should warp.
#[test]
fn named_landmarks_say_what_was_left_out_and_when_units_differ() {
    use masque::io::landmarks::Landmark;
    use masque::morph::{far_from_surface, fit_landmarks};
    let x = landmarks(8, 8);
    let named = |pts: &[Point3<f64>], names: &[&str], surface: Option<&str>| -> Vec<Landmark> {
        pts.iter()
            .zip(names)
            .map(|(p, n)| Landmark {
                name: n.to_string(),
                surface: surface.map(String::from),
                point: *p,
            })
            .collect()
    };
    let names = ["a", "b", "c", "d", "e", "f", "g", "h"];
    let mut typo = names;
    typo[3] = "dd";
    let y: Vec<_> = x.iter().map(warp).collect();
    let (_, fit) = fit_landmarks(
        &named(&x, &names, Some("face")),
        &named(&y, &typo, Some("face")),
        0.1,
        Kernel::ThinPlate,
    )
    .unwrap();
    assert_eq!(
        (
            fit.names.len(),
            fit.unmatched.clone(),
            fit.unmatched_target.clone()
        ),
        (
            7,
            vec!["d (face)".to_string()],
            vec!["dd (face)".to_string()]
        )
    );
    assert_eq!(fit.warnings().len(), 2, "{:?}", fit.warnings());
    // The same names on another surface are other landmarks.
    assert!(fit_landmarks(
        &named(&x, &names, Some("face")),
        &named(&y, &names, Some("skull")),
        0.1,
        Kernel::ThinPlate
    )
    .is_err());
    // Targets in metres for sources in mm.
    let metres: Vec<_> = y.iter().map(|p| Point3::from(p.coords * 1e-3)).collect();
    let (_, fit) = fit_landmarks(
        &named(&x, &names, None),
        &named(&metres, &names, None),
        0.1,
        Kernel::ThinPlate,
    )
    .unwrap();
    assert!(
        (fit.spread_ratio - 1e-3).abs() < 2e-4 && fit.warnings()[0].contains("units"),
        "{:?}",
        fit.warnings()
    );
    // A landmark 500 mm off a 20 mm sphere.
    let mut ball = masque::mesh::generate::icosphere(3);
    ball.vertices
        .iter_mut()
        .for_each(|p| *p = Point3::from(p.coords * 10.0));
    let on = named(
        &[Point3::new(10.0, 0.0, 0.0), Point3::new(0.0, 9.0, 0.0)],
        &names[..2],
        None,
    );
    assert!(far_from_surface(&ball, &on).unwrap().is_none());
    let off = named(
        &[Point3::new(10.0, 0.0, 0.0), Point3::new(500.0, 0.0, 0.0)],
        &names[..2],
        None,
    );
    let (name, d, _) = far_from_surface(&ball, &off).unwrap().unwrap();
    assert!(name == "b" && (d - 490.0).abs() < 1.0, "{name} {d}");
}

/// A peer's answer: scipy 1.17's `RBFInterpolator(x, y, kernel, degree=1,
/// smoothing=γ)` (kernel "thin_plate_spline" = r² log r, "linear" = −r,
/// smoothing added to the kernel matrix's diagonal: the same system) at
/// two probes, printed to 8 decimals (script in the comment below).
#[test]
fn the_spline_equals_scipys_rbf_interpolator() {
    // x = [[0,0,0],[40,0,5],[0,30,8],[5,4,35],[30,25,20],[12,35,30],[25,5,28]]
    // y = x + [[1,0,-1],[.5,2,0],[-1,1,.5],[0,0,2],[1.5,-1,1],[.3,.7,-.4],[-.8,.2,.9]]
    // RBFInterpolator(x, y, kernel=k, degree=1, smoothing=s)([[10,20,30],[20,10,5]])
    let x: Vec<Point3<f64>> = [
        [0., 0., 0.],
        [40., 0., 5.],
        [0., 30., 8.],
        [5., 4., 35.],
        [30., 25., 20.],
        [12., 35., 30.],
        [25., 5., 28.],
    ]
    .map(Point3::from)
    .to_vec();
    let shift = [
        [1., 0., -1.],
        [0.5, 2., 0.],
        [-1., 1., 0.5],
        [0., 0., 2.],
        [1.5, -1., 1.],
        [0.3, 0.7, -0.4],
        [-0.8, 0.2, 0.9],
    ];
    let y: Vec<_> = x
        .iter()
        .zip(shift)
        .map(|(p, s)| p + Vector3::from(s))
        .collect();
    let probes = [Point3::new(10., 20., 30.), Point3::new(20., 10., 5.)];
    let scipy = [
        (
            Kernel::ThinPlate,
            0.0,
            [
                [9.99699545, 20.20174136, 30.76230357],
                [20.54898805, 10.38549088, 5.0482895],
            ],
        ),
        (
            Kernel::ThinPlate,
            0.1,
            [
                [9.99698936, 20.20171676, 30.76233461],
                [20.54897304, 10.3855507, 5.04824854],
            ],
        ),
        (
            Kernel::Biharmonic,
            0.0,
            [
                [9.99685477, 20.17168007, 30.7984751],
                [20.5133903, 10.571586, 4.93018675],
            ],
        ),
        (
            Kernel::Biharmonic,
            0.1,
            [
                [9.99657086, 20.17098793, 30.79929158],
                [20.51314364, 10.57272117, 4.92962693],
            ],
        ),
    ];
    for (kernel, gamma, want) in scipy {
        let f = Tps::fit(&x, &y, gamma, kernel).unwrap();
        for (p, w) in probes.iter().zip(want) {
            let got = f.apply(p);
            assert!(
                (got - Point3::from(w)).norm() < 2e-8,
                "{kernel:?} γ {gamma}: {got} vs {w:?}"
            );
        }
    }
}
