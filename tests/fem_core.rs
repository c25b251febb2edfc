//! Loads, the α term, Dirichlet elimination, factorisation reuse, determinism.
use masque::fem::{assembly, loads, Dirichlet, DofPattern, Elasticity, Material, Ordering};
use masque::mesh::{generate, topology, TetMesh};
use nalgebra::{Point3, Vector3};

#[test]
fn pressure_load_integrates_p_n_exactly() {
    let m = generate::spherical_shell(Point3::new(1.0, -2.0, 0.5), 3.0, 5.0, 2, 2);
    let faces: Vec<[usize; 3]> = topology::boundary_triangles(&m);
    let n = m.vertices.len();
    // Linear p(x) = 2 + 0.3 x − 0.1 z; Σ_a f_a·v(x_a) = ∫ p v·n for P1 v.
    let p: Vec<f64> = m
        .vertices
        .iter()
        .map(|x| 2.0 + 0.3 * x.x - 0.1 * x.z)
        .collect();
    let mut f = vec![0.0; 3 * n];
    loads::add_pressure(&m.vertices, &faces, &p, &mut f);
    // v = e_x: ∫_∂Ω p n_x = ∫_Ω ∂p/∂x = 0.3·|Ω| (divergence theorem on the discrete domain).
    let vol = m.volume();
    let fx: f64 = (0..n).map(|i| f[3 * i]).sum();
    assert!(
        (fx - 0.3 * vol).abs() < 1e-10 * vol,
        "{fx} vs {}",
        0.3 * vol
    );
    let fz: f64 = (0..n).map(|i| f[3 * i + 2]).sum();
    assert!((fz + 0.1 * vol).abs() < 1e-10 * vol);
    // v = x: ∫ p x·n = ∫_Ω div(p x) = ∫ (3p + x·∇p).
    let work: f64 = (0..n)
        .map(|i| {
            f[3 * i] * m.vertices[i].x
                + f[3 * i + 1] * m.vertices[i].y
                + f[3 * i + 2] * m.vertices[i].z
        })
        .sum();
    let mut exact = 0.0;
    for t in 0..m.tets.len() {
        let pts = m.tet(t);
        let c = Point3::from((pts[0].coords + pts[1].coords + pts[2].coords + pts[3].coords) / 4.0);
        // integrand is linear in x: exact with the centroid rule.
        exact += m.signed_volume(t) * (3.0 * (2.0 + 0.3 * c.x - 0.1 * c.z) + 0.3 * c.x - 0.1 * c.z);
    }
    assert!(
        (work - exact).abs() < 1e-10 * exact.abs(),
        "{work} vs {exact}"
    );
}

#[test]
fn traction_and_body_force_totals() {
    let m = generate::box_tets(Point3::origin(), Point3::new(2.0, 3.0, 4.0), [2, 3, 4]);
    let n = m.vertices.len();
    let top: Vec<[usize; 3]> = topology::boundary_triangles(&m)
        .into_iter()
        .filter(|f| f.iter().all(|&v| m.vertices[v].z > 4.0 - 1e-12))
        .collect();
    let mut f = vec![0.0; 3 * n];
    loads::add_traction(&m.vertices, &top, Vector3::new(0.0, 1.0, 2.0), &mut f);
    loads::add_body_force(
        &m.vertices,
        &m.tets,
        |_| true,
        Vector3::new(0.5, 0.0, 0.0),
        &mut f,
    );
    let total = (0..n).fold(Vector3::zeros(), |s, i| {
        s + Vector3::new(f[3 * i], f[3 * i + 1], f[3 * i + 2])
    });
    assert!((total - Vector3::new(0.5 * 24.0, 6.0, 12.0)).norm() < 1e-12);
}

#[test]
fn alpha_term_makes_pure_neumann_well_posed() {
    // With only α∫u·v and a uniform body force b, u = b/α exactly (K kills constants).
    let m = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [3, 3, 3]);
    let n = m.vertices.len();
    let b = Vector3::new(1.0, -2.0, 0.5);
    let alpha = 4.0;
    let mut f = vec![0.0; 3 * n];
    loads::add_body_force(&m.vertices, &m.tets, |_| true, b, &mut f);
    let lame = vec![Material::SOFT_TISSUE.lame(); m.tets.len()];
    let mut el = Elasticity::new(n, &m.tets).unwrap();
    let u = el
        .solve(&m.vertices, &lame, alpha, f.clone(), &Dirichlet::new(n))
        .unwrap();
    for ui in &u {
        assert!((ui - b / alpha).norm() < 1e-10, "{ui:?}");
    }
    // Without α or Dirichlet the problem is refused.
    let err = el
        .solve(&m.vertices, &lame, 0.0, f, &Dirichlet::new(n))
        .unwrap_err();
    assert!(err.to_string().contains("singular"));
}

#[test]
fn refactorisation_reuses_symbolic_analysis_and_matches_fresh_solves() {
    let mut m = generate::spherical_shell(Point3::origin(), 1.0, 2.0, 2, 3);
    let n = m.vertices.len();
    let faces: Vec<[usize; 3]> = topology::boundary_triangles(&m)
        .into_iter()
        .filter(|f| m.vertices[f[0]].coords.norm() < 1.5)
        .collect();
    let lame = vec![Material::new(1.0, 0.3).unwrap().lame(); m.tets.len()];
    let mut reused = Elasticity::new(n, &m.tets).unwrap();
    for step in 0..3 {
        let mut bc = Dirichlet::new(n);
        for (i, p) in m.vertices.iter().enumerate() {
            // A growing clamped set, as in sphere wrapping.
            if p.coords.norm() > 1.9 || (step > 0 && p.z > 1.5 - 0.4 * step as f64) {
                bc.set_node(i, Vector3::zeros());
            }
        }
        let mut f = vec![0.0; 3 * n];
        loads::add_pressure(&m.vertices, &faces, &vec![0.05; n], &mut f);
        let u1 = reused
            .solve(&m.vertices, &lame, 0.0, f.clone(), &bc)
            .unwrap();
        let mut fresh = Elasticity::with_ordering(n, &m.tets, Ordering::Amd).unwrap();
        let u2 = fresh.solve(&m.vertices, &lame, 0.0, f, &bc).unwrap();
        let umax = u2.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let diff = u1
            .iter()
            .zip(&u2)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(
            umax > 0.0 && diff < 1e-10 * umax,
            "step {step}: {diff} vs {umax}"
        );
        for (p, ui) in m.vertices.iter_mut().zip(&u1) {
            *p += ui; // move the mesh: the next solve refactorises on new coordinates
        }
    }
}

#[test]
fn assembly_does_not_depend_on_thread_count() {
    let m = generate::spherical_shell(Point3::origin(), 1.0, 2.0, 3, 3);
    let pattern = DofPattern::new(m.vertices.len(), &m.tets);
    let lame = vec![(1.0, 0.5); m.tets.len()];
    let with = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| assembly::assemble(&pattern, &m.vertices, &m.tets, &lame, 0.1).unwrap())
    };
    let a = with(1);
    let b = with(2);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
}

/// The bar [0, L] × [0, 1]² of the uniaxial tests.
const BAR_LENGTH: f64 = 3.0;

/// The bar's end conditions: u_x = 0 on x = 0 and u_x = δ on x = L, single
/// dofs (the ends slide in y and z), and the rigid motions the ends leave
/// stopped by three dofs on which the uniaxial field is zero too: u_y, u_z
/// at the origin, u_z at (0, 1, 0), u_y at (0, 0, 1).
fn bar_ends(m: &TetMesh, delta: f64) -> Dirichlet {
    let mut bc = Dirichlet::new(m.vertices.len());
    let at = |p: &Point3<f64>, x: f64, y: f64, z: f64| (p - Point3::new(x, y, z)).norm() < 1e-12;
    for (i, p) in m.vertices.iter().enumerate() {
        if p.x < 1e-12 {
            bc.set_dof(i, 0, 0.0);
        } else if p.x > BAR_LENGTH - 1e-12 {
            bc.set_dof(i, 0, delta);
        }
        if at(p, 0.0, 0.0, 0.0) {
            bc.set_dof(i, 1, 0.0);
            bc.set_dof(i, 2, 0.0);
        } else if at(p, 0.0, 1.0, 0.0) {
            bc.set_dof(i, 2, 0.0);
        } else if at(p, 0.0, 0.0, 1.0) {
            bc.set_dof(i, 1, 0.0);
        }
    }
    bc
}

/// The exact solution: uniaxial stress σ_xx = E δ/L, so
/// u = (δ/L) (x, −ν y, −ν z); linear, hence the P1 solution at every node.
fn uniaxial(p: &Point3<f64>, delta: f64, poisson: f64) -> Vector3<f64> {
    let e = delta / BAR_LENGTH;
    Vector3::new(e * p.x, -poisson * e * p.y, -poisson * e * p.z)
}

fn max_error_to_uniaxial(m: &TetMesh, u: &[Vector3<f64>], delta: f64, poisson: f64) -> f64 {
    m.vertices
        .iter()
        .zip(u)
        .map(|(p, ui)| (ui - uniaxial(p, delta, poisson)).norm())
        .fold(0.0, f64::max)
}

/// Only the ends are prescribed, so every inner and lateral node is free:
/// its value is right only if the coupling K_fc ū_c to the prescribed dofs
/// is moved to the right-hand side (with its sign), and the lateral
/// contraction −ν ε only if the partly constrained end nodes keep their
/// free components.
#[test]
fn a_bar_with_prescribed_end_displacements_is_exactly_uniaxial() {
    let m = generate::box_tets(
        Point3::origin(),
        Point3::new(BAR_LENGTH, 1.0, 1.0),
        [6, 2, 2],
    );
    let n = m.vertices.len();
    let poisson = 0.3;
    let lame = vec![Material::new(2.0, poisson).unwrap().lame(); m.tets.len()];
    let mut el = Elasticity::new(n, &m.tets).unwrap();
    let delta = 0.3;
    let bc = bar_ends(&m, delta);
    assert!(bc.n_constrained() < n); // most dofs are free
    let u = el
        .solve(&m.vertices, &lame, 0.0, vec![0.0; 3 * n], &bc)
        .unwrap();
    let err = max_error_to_uniaxial(&m, &u, delta, poisson);
    assert!(err < 1e-12, "max |u − uniaxial| = {err:e}");
    // The same factor, another stretch: `eliminate_rhs` on the matrix
    // before elimination (the osteotomy's repeated solves) and a
    // back-substitution give that stretch's field.
    let values = el.assemble(&m.vertices, &lame, 0.0).unwrap();
    let delta = -0.7;
    let bc = bar_ends(&m, delta);
    let mut rhs = vec![0.0; 3 * n];
    bc.eliminate_rhs(&el.pattern, &values, &mut rhs).unwrap();
    el.back_substitute(&mut rhs);
    let u = masque::fem::to_vectors(&rhs);
    let err = max_error_to_uniaxial(&m, &u, delta, poisson);
    assert!(
        err < 1e-12,
        "back-substituted: max |u − uniaxial| = {err:e}"
    );
}

/// A load and prescribed values together, solved through the steps that
/// `Elasticity::solve` takes (whose last step overwrites the prescribed
/// dofs): the eliminated system itself returns the prescribed values on
/// its constrained rows, and the free equations of the system before
/// elimination, K u = f, hold.
#[test]
fn dirichlet_elimination_solves_the_free_equations_and_keeps_the_constrained_rows() {
    let m = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [2, 2, 2]);
    let n = m.vertices.len();
    let lame = vec![(1.0, 1.0); m.tets.len()];
    let mut bc = Dirichlet::new(n);
    bc.set_node(0, Vector3::new(0.1, 0.2, 0.3));
    bc.set_dof(5, 2, -0.4);
    for (i, p) in m.vertices.iter().enumerate() {
        if p.z > 1.0 - 1e-12 {
            bc.set_node(i, Vector3::new(0.05, 0.0, -0.1));
        }
    }
    let mut f = vec![0.0; 3 * n];
    loads::add_body_force(
        &m.vertices,
        &m.tets,
        |_| true,
        Vector3::new(0.3, -0.2, 1.0),
        &mut f,
    );
    let mut el = Elasticity::new(n, &m.tets).unwrap();
    let k = el.assemble(&m.vertices, &lame, 0.0).unwrap();
    let mut values = k.clone();
    let mut x = f.clone();
    bc.apply(&el.pattern, &mut values, &mut x).unwrap();
    el.factorize(&values).unwrap();
    el.back_substitute(&mut x);
    for d in 0..3 * n {
        if let Some(v) = bc.value(d) {
            assert!(
                (x[d] - v).abs() < 1e-14,
                "constrained dof {d}: {} vs {v}",
                x[d]
            );
        }
    }
    let r = el.pattern.sym_matvec(&k, &x);
    let fmax = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for d in (0..3 * n).filter(|&d| !bc.is_constrained(d)) {
        assert!(
            (r[d] - f[d]).abs() < 1e-12 * fmax,
            "residual {d}: {} vs {}",
            r[d],
            f[d]
        );
    }
    // `solve` gives the same field.
    let u = el.solve(&m.vertices, &lame, 0.0, f, &bc).unwrap();
    let diff = masque::fem::to_dofs(&u)
        .iter()
        .zip(&x)
        .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
    assert!(diff < 1e-14, "{diff:e}");
}
