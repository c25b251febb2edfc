use masque::fem::{post, problem};
use masque::mesh::DataArray;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Tetrahedral mesh (.vtu or .vtk).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Problem description (TOML: materials, dirichlet, pressure, traction, body_force, alpha).
    #[arg(long)]
    pub problem: PathBuf,
    /// Output mesh with displacement (point data), strain, stress and von Mises (cell data).
    #[arg(long)]
    pub out: PathBuf,
    /// Print dofs, timings and max displacement as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    nodes: usize,
    tets: usize,
    dofs: usize,
    constrained_dofs: usize,
    factor_nnz: usize,
    read_s: f64,
    pattern_s: f64,
    symbolic_s: f64,
    assembly_s: f64,
    factor_s: f64,
    solve_s: f64,
    total_s: f64,
    max_displacement: f64,
    max_von_mises: f64,
    output: String,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let mut mesh = masque::io::read_tet_mesh(&a.mesh)?;
    let prob = problem::Problem::read(&a.problem)?;
    let read_s = t0.elapsed().as_secs_f64();
    let s = problem::setup(&prob, &mesh)
        .map_err(|e| masque::Error::input(format!("{}: {e}", a.problem.display())))?;
    let constrained = s.dirichlet.n_constrained();
    let mut el = masque::fem::Elasticity::new(mesh.vertices.len(), &mesh.tets)?;
    let u = el.solve(&mesh.vertices, &s.lame, s.alpha, s.rhs, &s.dirichlet)?;
    let f = post::element_fields(&mesh.vertices, &mesh.tets, &s.lame, &u);
    let max_u = u.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let max_vm = f.von_mises.iter().copied().fold(0.0, f64::max);
    mesh.data.set_point(DataArray::vectors("displacement", &u));
    mesh.data.set_cell(DataArray::with_components(
        "strain",
        6,
        post::voigt(&f.strain),
    ));
    mesh.data.set_cell(DataArray::with_components(
        "stress",
        6,
        post::voigt(&f.stress),
    ));
    mesh.data
        .set_cell(DataArray::scalars("von_mises", f.von_mises.clone()));
    masque::io::write_tet_mesh(&a.out, &mesh)?;
    let t = el.timings;
    let r = Report {
        nodes: mesh.vertices.len(),
        tets: mesh.tets.len(),
        dofs: el.n_dofs(),
        constrained_dofs: constrained,
        factor_nnz: el.factor_nnz(),
        read_s,
        pattern_s: t.pattern_s,
        symbolic_s: t.symbolic_s,
        assembly_s: t.assembly_s,
        factor_s: t.factor_s,
        solve_s: t.solve_s,
        total_s: t0.elapsed().as_secs_f64(),
        max_displacement: max_u,
        max_von_mises: max_vm,
        output: a.out.display().to_string(),
    };
    if a.json {
        super::print_json(&r)?;
    } else {
        println!(
            "{} dofs ({} constrained), assembly {:.3} s, symbolic {:.3} s, factor {:.3} s, solve {:.3} s; max |u| = {:.6e}, max von Mises = {:.6e}; wrote {}",
            r.dofs, r.constrained_dofs, r.assembly_s, r.symbolic_s, r.factor_s, r.solve_s, r.max_displacement, r.max_von_mises, r.output
        );
    }
    Ok(())
}
