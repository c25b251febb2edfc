//! Issue 20's speed target for Laplacian deformation (seed 003 eq. 26): a
//! 100k-vertex face-sized surface with 30 handles and a fixed region (the
//! upper third, as a prediction of the lower face holds the eyes and
//! forehead), setup (L, LᵀL, the Cholesky factor) with the first solve,
//! then a re-solve with new handle positions on the same factor; uniform
//! and cotangent weights, plain and rotation-aware (the constraints'
//! similarity, no per-vertex iterations); and without a fixed region (every
//! vertex an unknown). Each case with the factor split in two halves and a
//! separator (the default from `SPLIT_FROM` unknowns) and whole, alternately
//! in the same run. Median of 5.
//! `cargo bench --bench laplacian`.

use masque::mesh::TriMesh;
use masque::morph::laplacian::{Handle, Laplacian, Weights};
use nalgebra::{Point3, Vector3};
use std::time::Instant;

/// The front half of an ellipsoid (a face's extent), side × side vertices.
fn face(side: usize) -> TriMesh {
    let vertices = (0..side * side)
        .map(|k| {
            let (a, b) = (
                (k / side) as f64 / (side - 1) as f64,
                (k % side) as f64 / (side - 1) as f64,
            );
            let (theta, phi) = (
                std::f64::consts::PI * (a - 0.5) * 0.9,
                std::f64::consts::PI * (b - 0.5) * 0.9,
            );
            Point3::new(
                75.0 * phi.sin() * theta.cos(),
                110.0 * theta.sin(),
                95.0 * phi.cos() * theta.cos(),
            )
        })
        .collect();
    let mut triangles = Vec::new();
    for r in 0..side - 1 {
        for c in 0..side - 1 {
            let (a, b, d, e) = (
                r * side + c,
                r * side + c + 1,
                (r + 1) * side + c,
                (r + 1) * side + c + 1,
            );
            triangles.push([a, b, e]);
            triangles.push([a, e, d]);
        }
    }
    TriMesh::new(vertices, triangles)
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    let side = 317;
    let mesh = face(side);
    let n = mesh.vertices.len();
    // 30 handles over the lower two thirds, the upper third's rows fixed.
    let upper = side * side * 2 / 3;
    let handles: Vec<usize> = (0..30).map(|k| (k * 2_654_435_761usize) % upper).collect();
    let fixed: Vec<usize> = (upper..n).collect();
    let at: Vec<Handle> = handles.iter().map(|&v| Handle::vertex(v)).collect();
    let targets = |s: f64| -> Vec<Point3<f64>> {
        handles
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                mesh.vertices[i] + s * Vector3::new((k as f64).sin(), 2.0, (k as f64).cos())
            })
            .collect()
    };
    println!("| weights | variant | vertices | handles | fixed | threads | factor | setup + solve (s) | re-solve (ms) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let cases = [
        (Weights::Uniform, None, &fixed[..]),
        (Weights::Uniform, Some(0), &fixed[..]),
        (Weights::Cotangent, None, &fixed[..]),
        (Weights::Cotangent, Some(0), &fixed[..]),
        (Weights::Uniform, None, &[][..]),
        (Weights::Cotangent, None, &[][..]),
    ];
    {
        for ((weights, aware, fixed), split_from) in cases
            .iter()
            .flat_map(|&c| [(c, masque::morph::laplacian::SPLIT_FROM), (c, usize::MAX)])
        {
            let (mut first, mut again) = (Vec::new(), Vec::new());
            let mut separator = None;
            for _ in 0..5 {
                let t = Instant::now();
                let mut lap =
                    Laplacian::with_split_from(&mesh, weights, &at, fixed, 1.0, split_from)
                        .expect("factor");
                separator = lap.separator();
                std::hint::black_box(lap.deform(&targets(3.0), aware).expect("solve"));
                first.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                std::hint::black_box(lap.deform(&targets(5.0), aware).expect("solve"));
                again.push(t.elapsed().as_secs_f64());
            }
            println!(
                "| {weights:?} | {} | {n} | {} | {} | {} | {} | {:.3} | {:.1} |",
                if aware.is_some() {
                    "rotation-aware"
                } else {
                    "plain"
                },
                handles.len(),
                fixed.len(),
                rayon::current_num_threads(),
                separator.map_or("whole".to_string(), |s| format!("split, separator {s}")),
                median(first),
                median(again) * 1e3
            );
        }
    }
}
