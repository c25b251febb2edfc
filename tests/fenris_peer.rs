//! The hand-written P1 kernel against fenris (fenris-solid's linear elastic
//! material through fenris' generic elliptic assembler): same global matrix.
use fenris::assembly::global::CsrAssembler;
use fenris::assembly::local::{ElementEllipticAssemblerBuilder, UniformQuadratureTable};
use fenris::connectivity::Tet4Connectivity;
use fenris::mesh::Tet4Mesh;
use fenris::quadrature;
use fenris_solid::materials::{LameParameters, LinearElasticMaterial};
use fenris_solid::MaterialEllipticOperator;
use masque::fem::{assembly, DofPattern, Material};
use masque::mesh::generate;
use nalgebra::{DVector, Point3};

#[test]
fn stiffness_matches_fenris_entry_by_entry() {
    let mut m = generate::box_tets(Point3::origin(), Point3::new(1.0, 2.0, 1.5), [3, 4, 3]);
    let mut rng = masque::rng::SplitMix(3);
    for p in &mut m.vertices {
        if p.x > 1e-9
            && p.x < 1.0 - 1e-9
            && p.y > 1e-9
            && p.y < 2.0 - 1e-9
            && p.z > 1e-9
            && p.z < 1.5 - 1e-9
        {
            for k in 0..3 {
                p[k] += 0.05 * (rng.next_f64() - 0.5);
            }
        }
    }
    let mat = Material::new(0.003, 0.45).unwrap();
    let (lambda, mu) = mat.lame();
    let pattern = DofPattern::new(m.vertices.len(), &m.tets);
    let ours = assembly::assemble(
        &pattern,
        &m.vertices,
        &m.tets,
        &vec![(lambda, mu); m.tets.len()],
        0.0,
    )
    .unwrap();

    let fmesh = Tet4Mesh::from_vertices_and_connectivity(
        m.vertices.clone(),
        m.tets.iter().map(|t| Tet4Connectivity(*t)).collect(),
    );
    let (w, p) = quadrature::total_order::tetrahedron(1).unwrap();
    let data = vec![LameParameters { mu, lambda }; w.len()];
    let qtable = UniformQuadratureTable::from_points_weights_and_data(p, w, data);
    let op = MaterialEllipticOperator::new(&LinearElasticMaterial);
    let u = DVector::<f64>::zeros(3 * m.vertices.len());
    let asm = ElementEllipticAssemblerBuilder::new()
        .with_finite_element_space(&fmesh)
        .with_operator(&op)
        .with_quadrature_table(&qtable)
        .with_u(&u)
        .build();
    let k = CsrAssembler::default().assemble(&asm).unwrap();

    let scale = ours.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let mut checked = 0;
    for j in 0..pattern.n_dofs() {
        for q in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
            let i = pattern.row_idx[q];
            let theirs = k.get_entry(i, j).map(|e| e.into_value()).unwrap_or(0.0);
            assert!(
                (ours[q] - theirs).abs() <= 1e-12 * scale,
                "K[{i},{j}]: {} vs fenris {}",
                ours[q],
                theirs
            );
            checked += 1;
        }
    }
    // Every fenris entry in the upper triangle is in our pattern (nothing missing).
    let upper_nnz = k
        .triplet_iter()
        .filter(|(i, j, v)| i <= j && **v != 0.0)
        .count();
    assert!(upper_nnz <= checked);
    let ours_nonzero = ours.iter().filter(|v| **v != 0.0).count();
    assert_eq!(upper_nnz, ours_nonzero);
}
