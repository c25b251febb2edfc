//! Osteotomy benchmark (issue 7): a 5 mm Le Fort I advancement
//! (`plans/lefort1_advance5.toml`) on phantom masks of about 7k, 28k, 114k
//! and 170k tets (subject S00, seed 1; icosphere levels 3–5, two prism
//! layers, and level 5 with three): seconds to set up (pattern, ordering and
//! symbolic analysis, assembly, numeric factorisation), for one plan (set-up
//! and solve), and for a 10-step sweep of the advancement on the same
//! factorisation.
//!
//! `cargo bench --bench osteotomy -- [--json]`

use masque::osteotomy::{Model, Plan, Sweep};
use masque::phantom::{self, GenOptions};
use std::path::Path;
use std::time::Instant;

#[derive(serde::Serialize)]
struct Row {
    level: usize,
    layers: usize,
    tets: usize,
    nodes: usize,
    setup_seconds: f64,
    solve_seconds: f64,
    plan_seconds: f64,
    sweep_steps: usize,
    sweep_seconds: f64,
}

fn main() -> anyhow::Result<()> {
    let json = std::env::args().any(|a| a == "--json");
    let text = include_str!("../plans/lefort1_advance5.toml");
    let plan = Plan::from_toml(text, "plans/lefort1_advance5.toml", Path::new("plans"))?;
    let sweep = Sweep::parse("maxilla.translate.y=1:10:1")?;
    let params = phantom::subject_params(1, 1);
    let mut rows = Vec::new();
    for (level, layers) in [(3, 2), (4, 2), (5, 2), (5, 3)] {
        let s = phantom::generate_subject(&params[0], GenOptions { level, layers }, 1);
        let t = Instant::now();
        let mut model = Model::new(&s.mask, &plan)?;
        let setup = t.elapsed().as_secs_f64();
        let p = model.solve(&plan.segment)?;
        let plan_seconds = t.elapsed().as_secs_f64();
        let ts = Instant::now();
        for &x in &sweep.values {
            model.solve(&sweep.apply(&plan.segment, x)?)?;
        }
        let row = Row {
            level,
            layers,
            tets: s.mask.tets.len(),
            nodes: model.mesh.vertices.len(), // with the oral fissure open
            setup_seconds: setup,
            solve_seconds: p.seconds,
            plan_seconds,
            sweep_steps: sweep.values.len(),
            sweep_seconds: ts.elapsed().as_secs_f64(),
        };
        if !json {
            println!(
                "level {} layers {}  {:>7} tets {:>6} nodes  set-up {:>6.2} s  solve {:>6.3} s  one plan {:>6.2} s  sweep of {} {:>6.2} s",
                row.level, row.layers, row.tets, row.nodes, row.setup_seconds, row.solve_seconds,
                row.plan_seconds, row.sweep_steps, row.sweep_seconds
            );
        }
        rows.push(row);
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}
