//! Small tet meshes built from the input (`arbitrary`): validation, then on
//! what it accepts boundary extraction, quality and one elasticity solve
//! (bottom fixed, top pulled). A mesh is refused or solved, never a panic,
//! and a solve that succeeds is finite. How many inputs reach validation's
//! acceptance and a finished solve is printed at every power of two of the
//! inputs (`tet_solve reached: …`; `fuzz/run.sh` reports the last).
#![no_main]
use libfuzzer_sys::{arbitrary, fuzz_target};
use masque::mesh::TetMesh;
use nalgebra::Point3;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// Inputs, meshes validation accepted, solves that succeeded.
static REACHED: [AtomicU64; 3] = [AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)];

/// Count one input at stage `k` (0 input, 1 valid, 2 solved); print the
/// counts when the inputs reach a power of two (libFuzzer ends by `exit`,
/// which runs no destructor).
fn reached(k: usize) {
    let n = REACHED[k].fetch_add(1, Relaxed) + 1;
    if k == 0 && n.is_power_of_two() {
        eprintln!(
            "tet_solve reached: {n} inputs, {} valid meshes, {} solved",
            REACHED[1].load(Relaxed),
            REACHED[2].load(Relaxed)
        );
    }
}

#[derive(Debug, arbitrary::Arbitrary)]
struct Mesh {
    /// Coordinates on a coarse lattice (exact duplicates and coplanar
    /// points are likely) plus an optional raw float to reach NaN and inf.
    points: Vec<([i8; 3], Option<f64>)>,
    tets: Vec<[u8; 4]>,
}

const PROBLEM: &str = r#"
[materials.default]
E = 1.0
nu = 0.3
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }
[[traction]]
select = { half_space = { point = [0, 0, 3], normal = [0, 0, 1] } }
vector = [0, 0, 0.01]
"#;

fuzz_target!(|m: Mesh| {
    reached(0);
    if m.points.len() > 64 || m.tets.len() > 128 || m.points.is_empty() {
        return;
    }
    let n = m.points.len();
    let vertices: Vec<Point3<f64>> = m
        .points
        .iter()
        .map(|(p, raw)| {
            let c = |k: usize| p[k] as f64 / 8.0;
            Point3::new(raw.unwrap_or(c(0)), c(1), c(2))
        })
        .collect();
    // Indices in range here; the readers' own range checks are their targets'.
    let tets: Vec<[usize; 4]> = m.tets.iter().map(|t| t.map(|i| i as usize % n)).collect();
    let mesh = TetMesh::new(vertices, tets);
    if masque_fuzz::refused(mesh.validate("fuzz")).is_none() {
        return;
    }
    reached(1);
    let _ = masque::mesh::topology::extract_boundary(&mesh);
    let _ = masque::mesh::quality::tet_quality(&mesh);
    let problem =
        masque::fem::problem::Problem::from_toml(PROBLEM, "fuzz", std::path::Path::new("."))
            .unwrap();
    if let Some(s) = masque_fuzz::refused(masque::fem::problem::solve_problem(&problem, &mesh)) {
        assert!(s
            .displacement
            .iter()
            .all(|u| u.iter().all(|x| x.is_finite())));
        reached(2);
    }
});
