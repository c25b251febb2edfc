//! Issue 18's speed figure: a volume spline of ~7,000 surface samples fitted
//! and evaluated at 600,000 nodes (seed 000: 3.5 minutes in MATLAB for
//! 678k nodes). Prints one table; `cargo bench --bench morph`.

use masque::morph::{Kernel, Tps};
use masque::rng::SplitMix;
use nalgebra::{Point3, Vector3};
use std::time::Instant;

fn main() {
    let centres: usize = std::env::var("CENTRES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7000);
    let nodes: usize = std::env::var("NODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600_000);
    let mut r = SplitMix(5);
    // Centres on an ellipsoidal shell (a head's surfaces), nodes inside it.
    let mut on_shell = |scale: f64| {
        let u =
            Vector3::new(r.next_f64() - 0.5, r.next_f64() - 0.5, r.next_f64() - 0.5).normalize();
        Point3::new(80.0 * u.x, 100.0 * u.y, 110.0 * u.z) * scale
    };
    let x: Vec<Point3<f64>> = (0..centres).map(|_| on_shell(1.0)).collect();
    let y: Vec<Point3<f64>> = x
        .iter()
        .map(|p| {
            p + Vector3::new(
                (p.y / 30.0).sin(),
                (p.z / 25.0).cos(),
                0.5 * (p.x / 20.0).sin(),
            )
        })
        .collect();
    let mut r2 = SplitMix(6);
    let q: Vec<Point3<f64>> = (0..nodes)
        .map(|_| {
            let s = 0.6 + 0.4 * r2.next_f64();
            let u = Vector3::new(
                r2.next_f64() - 0.5,
                r2.next_f64() - 0.5,
                r2.next_f64() - 0.5,
            )
            .normalize();
            Point3::new(80.0 * u.x * s, 100.0 * u.y * s, 110.0 * u.z * s)
        })
        .collect();
    let t = Instant::now();
    let kernel = if std::env::var("KERNEL").as_deref() == Ok("biharmonic") {
        Kernel::Biharmonic
    } else {
        Kernel::ThinPlate
    };
    let f = Tps::fit(&x, &y, 0.1, kernel).expect("fit");
    let fit = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let out = f.apply_all(&q);
    let eval = t.elapsed().as_secs_f64();
    std::hint::black_box(&out);
    println!("| centres | nodes | threads | fit (s) | evaluate (s) | total (s) | ns per kernel |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| {centres} | {nodes} | {} | {fit:.2} | {eval:.2} | {:.2} | {:.2} |",
        rayon::current_num_threads(),
        fit + eval,
        eval * 1e9 * rayon::current_num_threads() as f64 / (centres as f64 * nodes as f64)
    );
}
