//! `masque solve`: a linear-elasticity problem (TOML) on a tet mesh.

use masque::fem::problem;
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
    masque::io::check_output(&a.out, masque::io::Output::TetMesh)?;
    let mut mesh = masque::io::read_tet_mesh(&a.mesh)?;
    let prob = problem::Problem::read(&a.problem)?;
    let read_s = t0.elapsed().as_secs_f64();
    // Input errors come from the problem file; mesh errors (an inverted tet) from the mesh.
    let s = problem::solve_problem(&prob, &mesh).map_err(|e| match e {
        masque::Error::InvalidMesh { .. } => e.in_file(&a.mesh),
        other => other.in_file(&a.problem),
    })?;
    let u = &s.displacement;
    mesh.data.set_point(DataArray::vectors("displacement", u));
    s.fields.attach(&mut mesh.data);
    masque::io::write_tet_mesh(&a.out, &mesh)?;
    let el = &s.elasticity;
    let t = el.timings;
    let r = Report {
        nodes: mesh.vertices.len(),
        tets: mesh.tets.len(),
        dofs: el.n_dofs(),
        constrained_dofs: s.constrained_dofs,
        factor_nnz: el.factor_nnz(),
        read_s,
        pattern_s: t.pattern_s,
        symbolic_s: t.symbolic_s,
        assembly_s: t.assembly_s,
        factor_s: t.factor_s,
        solve_s: t.solve_s,
        total_s: t0.elapsed().as_secs_f64(),
        max_displacement: u.iter().map(|v| v.norm()).fold(0.0, f64::max),
        max_von_mises: s.fields.von_mises.iter().copied().fold(0.0, f64::max),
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
