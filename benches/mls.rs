//! Seed 002's Table 1 on the same sizes: a 2601-vertex surface (a 51 × 51
//! grid) with 100 feature points, and a 265,749-vertex face-like surface (an
//! ellipsoidal patch) with 36, deformed by RBF (the thin-plate spline,
//! `morph::Tps`), MLS affine and MLS rigid (`morph::mls`, Wendland weight,
//! default radius). Median of 5 runs each, fit and evaluation together.
//! `cargo bench --bench mls`.

use masque::morph::mls::{Mls, MlsOptions, Transform};
use masque::morph::{Kernel, Tps};
use masque::rng::SplitMix;
use nalgebra::{Point3, Vector3};
use std::time::Instant;

fn median(mut f: impl FnMut() -> f64) -> f64 {
    let mut t: Vec<f64> = (0..5).map(|_| f()).collect();
    t.sort_by(f64::total_cmp);
    t[2]
}

/// Points of the surface, distinct feature points drawn among them and their
/// targets (a smooth displacement of a few mm).
fn case(
    points: Vec<Point3<f64>>,
    features: usize,
) -> (Vec<Point3<f64>>, Vec<Point3<f64>>, Vec<Point3<f64>>) {
    // Distinct points, spread: one per stretch of the numbering, drawn in it.
    let mut r = SplitMix(7);
    let stretch = points.len() / features;
    let from: Vec<Point3<f64>> = (0..features)
        .map(|k| points[k * stretch + (r.next_f64() * stretch as f64) as usize])
        .collect();
    let to = from
        .iter()
        .map(|p| {
            p + Vector3::new(
                (p.y / 30.0).sin(),
                (p.z / 25.0).cos(),
                0.5 * (p.x / 20.0).sin(),
            ) * 3.0
        })
        .collect();
    (points, from, to)
}

fn grid(n: usize) -> Vec<Point3<f64>> {
    (0..n * n)
        .map(|k| {
            let (i, j) = ((k / n) as f64, (k % n) as f64);
            Point3::new(2.0 * i, 2.0 * j, 5.0 * ((i / 8.0).sin() + (j / 11.0).cos()))
        })
        .collect()
}

/// The front half of an ellipsoid (a face's extent), `n` points on a
/// latitude–longitude grid.
fn face(n: usize) -> Vec<Point3<f64>> {
    let side = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|k| {
            let (a, b) = (
                (k / side) as f64 / side as f64,
                (k % side) as f64 / side as f64,
            );
            let (theta, phi) = (
                std::f64::consts::PI * (a - 0.5),
                std::f64::consts::PI * (b - 0.5) * 0.9,
            );
            Point3::new(
                75.0 * theta.sin() * phi.cos(),
                95.0 * theta.cos() * phi.cos(),
                110.0 * phi.sin(),
            )
        })
        .collect()
}

fn main() {
    println!("| surface | points | features | threads | RBF (ms) | MLS affine (ms) | MLS rigid (ms) | seed (ms, 2008 laptop): RBF / affine / rigid |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, points, features, seed) in [
        ("grid", grid(51), 100, "32 / 39 / 30"),
        ("face", face(265_749), 36, "1045 / 1281 / 1211"),
    ] {
        let (points, from, to) = case(points, features);
        let rbf = median(|| {
            let t = Instant::now();
            let f = Tps::fit(&from, &to, 0.0, Kernel::ThinPlate).expect("fit");
            std::hint::black_box(f.apply_all(&points));
            t.elapsed().as_secs_f64()
        });
        let mls = |transform| {
            median(|| {
                let t = Instant::now();
                let opts = MlsOptions {
                    transform,
                    ..Default::default()
                };
                let d = Mls::new(&from, &to, opts)
                    .expect("handles")
                    .deform(&points)
                    .expect("deform");
                std::hint::black_box(d);
                t.elapsed().as_secs_f64()
            })
        };
        let (affine, rigid) = (mls(Transform::Affine), mls(Transform::Rigid));
        println!(
            "| {name} | {} | {features} | {} | {:.1} | {:.1} | {:.1} | {seed} |",
            points.len(),
            rayon::current_num_threads(),
            rbf * 1e3,
            affine * 1e3,
            rigid * 1e3
        );
    }
}
