//! FEM benchmark: assembly, symbolic analysis, numeric factorisation, solve
//! and re-solve after a coordinate update, on box meshes of about 10k, 100k
//! and 500k tets; plus fenris' generic (serial) assembler on the same mesh
//! for the choice of kernel.
//!
//! `cargo bench --bench fem -- [--tets 10000,100000,500000] [--repeat N] [--export DIR] [--json] [--no-fenris]`
//!
//! `--repeat N` re-solves N times (as wrapping does, up to 200 times on one
//! solver) and reports the median of each re-solve figure.
//!
//! `--export DIR` writes, per size, the mesh (`box_N.vtu`) and the assembled
//! matrix (upper CSC: `K_N.colptr/.rowidx` as u64, `K_N.values` as f64) so
//! that `validation/bench_fem.py` times scikit-fem and CHOLMOD on the very
//! same problem.

use masque::fem::{assembly, loads, Dirichlet, DofPattern, Elasticity, Material};
use masque::mesh::{generate, topology, TetMesh};
use nalgebra::{DVector, Point3, Vector3};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(serde::Serialize)]
struct Row {
    target_tets: usize,
    tets: usize,
    dofs: usize,
    nnz_upper: usize,
    factor_nnz: usize,
    /// Entries of L on and below the diagonal (CHOLMOD's count) and Σ c_j².
    factor_entries: usize,
    factor_flops: f64,
    pattern_s: f64,
    symbolic_s: f64,
    assembly_s: f64,
    factor_s: f64,
    solve_s: f64,
    first_total_s: f64,
    /// Re-solve after a coordinate update: in all, and its phases
    /// (medians over `repeats`).
    resolve_total_s: f64,
    resolve_assembly_s: f64,
    resolve_factor_s: f64,
    resolve_solve_s: f64,
    repeats: usize,
    resolve_speedup: f64,
    /// A new right-hand side with the factor kept (fixed metric): back-substitution only.
    resolve_fixed_s: f64,
    fenris_assembly_s: Option<f64>,
    max_displacement: f64,
}

/// A box 60 × 40 × 40 mm, clamped at z = 0, pulled by a traction on z = 40: the bench problem.
pub fn bench_mesh(target: usize) -> TetMesh {
    // 6·n³·(3/2·1·1) ≈ target with cells (1.5n, n, n).
    let n = ((target as f64 / 9.0).cbrt()).round().max(2.0) as usize;
    generate::box_tets(
        Point3::origin(),
        Point3::new(60.0, 40.0, 40.0),
        [(3 * n + 1) / 2, n, n],
    )
}

fn problem(m: &TetMesh) -> (Vec<f64>, Dirichlet) {
    let n = m.vertices.len();
    let top: Vec<[usize; 3]> = topology::boundary_triangles(m)
        .into_iter()
        .filter(|f| f.iter().all(|&v| m.vertices[v].z > 40.0 - 1e-9))
        .collect();
    let mut rhs = vec![0.0; 3 * n];
    loads::add_traction(&m.vertices, &top, Vector3::new(1e-4, 0.0, 2e-4), &mut rhs);
    let mut bc = Dirichlet::new(n);
    for (i, p) in m.vertices.iter().enumerate() {
        if p.z < 1e-9 {
            bc.set_node(i, Vector3::zeros());
        }
    }
    (rhs, bc)
}

fn fenris_assembly(m: &TetMesh, lame: (f64, f64)) -> f64 {
    use fenris::assembly::global::CsrAssembler;
    use fenris::assembly::local::{ElementEllipticAssemblerBuilder, UniformQuadratureTable};
    use fenris::connectivity::Tet4Connectivity;
    use fenris::mesh::Tet4Mesh;
    use fenris_solid::materials::{LameParameters, LinearElasticMaterial};
    use fenris_solid::MaterialEllipticOperator;
    let fmesh = Tet4Mesh::from_vertices_and_connectivity(
        m.vertices.clone(),
        m.tets.iter().map(|t| Tet4Connectivity(*t)).collect(),
    );
    let (w, p) = fenris::quadrature::total_order::tetrahedron(1).unwrap();
    let data = vec![
        LameParameters {
            mu: lame.1,
            lambda: lame.0
        };
        w.len()
    ];
    let qtable = UniformQuadratureTable::from_points_weights_and_data(p, w, data);
    let op = MaterialEllipticOperator::new(&LinearElasticMaterial);
    let u = DVector::<f64>::zeros(3 * m.vertices.len());
    let t = Instant::now();
    let asm = ElementEllipticAssemblerBuilder::new()
        .with_finite_element_space(&fmesh)
        .with_operator(&op)
        .with_quadrature_table(&qtable)
        .with_u(&u)
        .build();
    let k = CsrAssembler::default().assemble(&asm).unwrap();
    let s = t.elapsed().as_secs_f64();
    assert!(k.nnz() > 0);
    s
}

fn write_raw<T: Copy>(path: &std::path::Path, data: &[T]) {
    let bytes = unsafe {
        std::slice::from_raw_parts(data.as_ptr() as *const u8, std::mem::size_of_val(data))
    };
    std::fs::File::create(path)
        .unwrap()
        .write_all(bytes)
        .unwrap();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let targets: Vec<usize> = get("--tets")
        .unwrap_or_else(|| "10000,100000,500000".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .expect("--tets takes a comma-separated list of integers")
        })
        .collect();
    let repeat: usize = get("--repeat")
        .map(|s| s.parse().expect("--repeat takes an integer"))
        .unwrap_or(1)
        .max(1);
    let export = get("--export").map(PathBuf::from);
    let json = args.iter().any(|a| a == "--json");
    let with_fenris = !args.iter().any(|a| a == "--no-fenris");
    if let Some(d) = &export {
        std::fs::create_dir_all(d).unwrap();
    }
    let lame = Material::SOFT_TISSUE.lame();
    let mut rows = Vec::new();
    for &target in &targets {
        let m = bench_mesh(target);
        let n = m.vertices.len();
        let lam = vec![lame; m.tets.len()];
        let (rhs, bc) = problem(&m);
        // First solve: pattern + symbolic + assembly + factor + solve.
        let t0 = Instant::now();
        let mut el = Elasticity::new(n, &m.tets).unwrap();
        let u = el.solve(&m.vertices, &lam, 0.0, rhs.clone(), &bc).unwrap();
        let first = t0.elapsed().as_secs_f64();
        let timings = el.timings;
        // Re-solve after a coordinate update (the mesh moved by the solution, as in wrapping).
        let moved: Vec<Point3<f64>> = m
            .vertices
            .iter()
            .zip(&u)
            .map(|(p, d)| p + d * 0.1)
            .collect();
        let mut resolves = Vec::new();
        for _ in 0..repeat {
            let t1 = Instant::now();
            let _ = el.solve(&moved, &lam, 0.0, rhs.clone(), &bc).unwrap();
            let t = el.timings;
            resolves.push([
                t1.elapsed().as_secs_f64(),
                t.assembly_s,
                t.factor_s,
                t.solve_s,
            ]);
        }
        let median = |k: usize| {
            let mut v: Vec<f64> = resolves.iter().map(|r| r[k]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let resolve = median(0);
        let mut b2: Vec<f64> = rhs.iter().map(|x| -0.5 * x).collect();
        let t2 = Instant::now();
        el.back_substitute(&mut b2);
        let resolve_fixed = t2.elapsed().as_secs_f64();
        let fen = with_fenris.then(|| fenris_assembly(&m, lame));
        if let Some(d) = &export {
            masque::io::write_tet_mesh(&d.join(format!("box_{target}.vtu")), &m).unwrap();
            let pattern = DofPattern::new(n, &m.tets);
            let mut vals = assembly::assemble(&pattern, &m.vertices, &m.tets, &lam, 0.0).unwrap();
            let mut r = rhs.clone();
            bc.apply(&pattern, &mut vals, &mut r).unwrap();
            let cp: Vec<u64> = pattern.col_ptr.iter().map(|&x| x as u64).collect();
            let ri: Vec<u64> = pattern.row_idx.iter().map(|&x| x as u64).collect();
            write_raw(&d.join(format!("K_{target}.colptr")), &cp);
            write_raw(&d.join(format!("K_{target}.rowidx")), &ri);
            write_raw(&d.join(format!("K_{target}.values")), &vals);
            write_raw(&d.join(format!("K_{target}.rhs")), &r);
        }
        let row = Row {
            target_tets: target,
            tets: m.tets.len(),
            dofs: 3 * n,
            nnz_upper: el.pattern.nnz(),
            factor_nnz: el.factor_nnz(),
            factor_entries: el.factor_counts().entries,
            factor_flops: el.factor_counts().flops,
            pattern_s: timings.pattern_s,
            symbolic_s: timings.symbolic_s,
            assembly_s: timings.assembly_s,
            factor_s: timings.factor_s,
            solve_s: timings.solve_s,
            first_total_s: first,
            resolve_total_s: resolve,
            resolve_assembly_s: median(1),
            resolve_factor_s: median(2),
            resolve_solve_s: median(3),
            repeats: repeat,
            resolve_speedup: first / resolve,
            resolve_fixed_s: resolve_fixed,
            fenris_assembly_s: fen,
            max_displacement: u.iter().map(|v| v.norm()).fold(0.0, f64::max),
        };
        if !json {
            eprintln!(
                "{:>7} tets {:>7} dofs: pattern {:.3}s symbolic {:.3}s assembly {:.3}s (fenris {}) factor {:.3}s solve {:.3}s | first {:.3}s re-solve {:.3}s ({:.2}x; assembly {:.4}s factor {:.4}s solve {:.4}s, median of {}), factor kept {:.4}s",
                row.tets,
                row.dofs,
                row.pattern_s,
                row.symbolic_s,
                row.assembly_s,
                fen.map(|f| format!("{f:.3}s")).unwrap_or("-".into()),
                row.factor_s,
                row.solve_s,
                row.first_total_s,
                row.resolve_total_s,
                row.resolve_speedup,
                row.resolve_assembly_s,
                row.resolve_factor_s,
                row.resolve_solve_s,
                row.repeats,
                row.resolve_fixed_s
            );
        }
        rows.push(row);
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows).unwrap());
    }
}
