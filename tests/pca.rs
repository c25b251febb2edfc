//! The PCA model of landmark displacements (seed 003 eqs. 6–11).

use masque::io::landmarks::Landmark;
use masque::morph::pca::{Model, Pair, Shape};
use masque::rng::SplitMix;
use nalgebra::{Point3, Vector3};

fn landmark(name: String, point: Point3<f64>) -> Landmark {
    Landmark {
        name,
        surface: None,
        point,
    }
}

/// 30 patients, 10 landmarks: displacement = mean + a u + b w (two fixed
/// unit directions in R³⁰, a and b drawn with sd 4 and 1.5 mm) + noise of
/// 0.01 mm; the pre landmarks scattered.
fn study() -> (Vec<Pair>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut r = SplitMix(11);
    let dim = 30;
    let unit = |f: &dyn Fn(usize) -> f64| {
        let v: Vec<f64> = (0..dim).map(f).collect();
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.into_iter().map(|x| x / n).collect::<Vec<f64>>()
    };
    let u = unit(&|k| (k as f64 * 0.7).sin());
    let w0 = unit(&|k| (k as f64 * 1.9).cos() + 0.3);
    // w ⟂ u.
    let d: f64 = u.iter().zip(&w0).map(|(a, b)| a * b).sum();
    let w = unit(&|k| w0[k] - d * u[k]);
    let mean: Vec<f64> = (0..dim).map(|k| 2.0 * (k as f64 * 0.3).cos()).collect();
    let mut normal = || {
        // Box–Muller.
        let (a, b) = (r.next_f64().max(1e-12), r.next_f64());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let pairs = (0..30)
        .map(|j| {
            let (a, b) = (4.0 * normal(), 1.5 * normal());
            let pre: Vec<Landmark> = (0..10)
                .map(|i| {
                    landmark(
                        format!("L{i}"),
                        Point3::new(10.0 * i as f64, 5.0 * normal(), 3.0 * normal()),
                    )
                })
                .collect();
            let post = pre
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    let mut s = |c: usize| {
                        let k = 3 * i + c;
                        mean[k] + a * u[k] + b * w[k] + 0.01 * normal()
                    };
                    landmark(l.name.clone(), l.point + Vector3::new(s(0), s(1), s(2)))
                })
                .collect();
            Pair {
                name: format!("P{j}"),
                pre,
                post,
            }
        })
        .collect();
    (pairs, mean, u, w)
}

/// Two true modes: the model keeps two for 95 % of the variance, they span
/// the true directions, and the mean is the sample mean; t = 0 predicts
/// the mean displacement; a training patient's own fitted parameters
/// reproduce its post landmarks to the noise.
#[test]
fn the_model_finds_the_modes_and_predicts() {
    let (pairs, _, u, w) = study();
    let model = Model::train(&pairs, 0.95).unwrap();
    assert_eq!(model.modes.len(), 2, "{:?}", model.variances);
    assert!(model.explained > 0.95);
    // Each true direction lies in the span of the two modes.
    for truth in [&u, &w] {
        let inside: f64 = model
            .modes
            .iter()
            .map(|v| v.iter().zip(truth).map(|(a, b)| a * b).sum::<f64>().powi(2))
            .sum();
        assert!(inside > 0.999, "{inside}");
    }
    assert!(
        model.variances[0] > 4.0 && model.variances[0] < 40.0,
        "{:?}",
        model.variances
    );
    let mean = model.predict(&pairs[0].pre, &Shape::T(0.0)).unwrap();
    for (k, (p, pre)) in mean.iter().zip(&pairs[0].pre).enumerate() {
        let want = pairs
            .iter()
            .map(|q| q.post[k].point - q.pre[k].point)
            .sum::<Vector3<f64>>()
            / 30.0;
        assert!((p.point - pre.point - want).norm() < 1e-9);
    }
    let b = model.fit(&pairs[3]).unwrap();
    let own = model.predict(&pairs[3].pre, &Shape::PerMode(b)).unwrap();
    let worst = own
        .iter()
        .zip(&pairs[3].post)
        .map(|(a, b)| (a.point - b.point).norm())
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "{worst}");
    // All modes kept at 100 %.
    assert!(Model::train(&pairs, 1.0).unwrap().modes.len() > 2);
}

/// Save and load give the same model; bad models, shapes and landmark sets
/// are refused with the reason.
#[test]
fn save_load_and_refusals() {
    let (pairs, ..) = study();
    let model = Model::train(&pairs, 0.95).unwrap();
    let dir = std::env::temp_dir().join(format!("masque_pca_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.json");
    model.save(&path).unwrap();
    assert_eq!(Model::load(&path).unwrap(), model);
    let text = std::fs::read_to_string(&path).unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, text.replacen("masque-pca-1", "other", 1)).unwrap();
    assert!(Model::load(&bad)
        .unwrap_err()
        .to_string()
        .contains("format"));
    std::fs::write(&bad, &text[..text.len() / 2]).unwrap();
    assert!(Model::load(&bad)
        .unwrap_err()
        .to_string()
        .contains("bad.json"));
    let mut skew = model.clone();
    skew.modes[1] = skew.modes[0].clone();
    std::fs::write(&bad, serde_json::to_string(&skew).unwrap()).unwrap();
    assert!(Model::load(&bad)
        .unwrap_err()
        .to_string()
        .contains("orthonormal"));
    let err = |r: masque::Result<Vec<Landmark>>| r.unwrap_err().to_string();
    assert!(err(model.predict(&pairs[0].pre, &Shape::T(3.5))).contains("[−3, 3]"));
    assert!(err(model.predict(&pairs[0].pre, &Shape::PerMode(vec![1.0]))).contains("2 modes"));
    let mut other = pairs[0].pre.clone();
    other[4].name = "pogonion".into();
    let e = err(model.predict(&other, &Shape::T(0.0)));
    assert!(
        e.contains("pogonion") && e.contains("not trained on"),
        "{e}"
    );
    other.pop();
    assert!(err(model.predict(&pairs[0].pre[..9], &Shape::T(0.0))).contains("lack the landmark L9"));
    // A face in metres, a patient in metres, no variation at all.
    let metres: Vec<Landmark> = pairs[0]
        .pre
        .iter()
        .map(|l| landmark(l.name.clone(), Point3::from(l.point.coords * 1e-3)))
        .collect();
    assert!(err(model.predict(&metres, &Shape::T(0.0))).contains("another unit"));
    let mut mixed = pairs.clone();
    mixed[7].post = metres.clone();
    assert!(Model::train(&mixed, 0.95)
        .unwrap_err()
        .to_string()
        .contains("P7"));
    let still: Vec<Pair> = pairs
        .iter()
        .map(|p| Pair {
            post: p.pre.clone(),
            ..p.clone()
        })
        .collect();
    assert!(Model::train(&still, 0.95)
        .unwrap_err()
        .to_string()
        .contains("do not vary"));
    let same: Vec<Pair> = (0..5).map(|_| pairs[0].clone()).collect();
    assert!(Model::train(&same, 0.95)
        .unwrap_err()
        .to_string()
        .contains("do not vary"));
    let mut short = pairs.clone();
    short[5].post.pop();
    assert!(Model::train(&short, 0.95)
        .unwrap_err()
        .to_string()
        .contains("P5"));
    assert!(Model::train(&pairs[..1], 0.95).is_err());
    std::fs::remove_dir_all(&dir).ok();
}
