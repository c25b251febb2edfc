//! Sphere-wrapping benchmark (issue 5): seconds per iteration against the
//! size of the shell mesh, on a phantom's scanned skull (generated here) and,
//! when it is there, `../shared/realdata/skull_scan_defective.stl`.
//!
//! `cargo bench --bench wrap -- [--resolutions 3,4,5] [--json] [--no-real]`

use masque::phantom::{generate_subject, subject_params, GenOptions};
use masque::wrap::{wrap, WrapOptions};
use std::path::Path;

#[derive(serde::Serialize)]
struct Row {
    input: String,
    resolution: usize,
    gamma_vertices: usize,
    shell_nodes: usize,
    shell_tets: usize,
    dofs: usize,
    iterations: usize,
    seconds: f64,
    seconds_per_iteration: f64,
    clamped_fraction: f64,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let resolutions: Vec<usize> = value("--resolutions")
        .unwrap_or_else(|| "3,4,5".into())
        .split(',')
        .map(|s| s.trim().parse())
        .collect::<Result<_, _>>()?;
    let json = args.iter().any(|a| a == "--json");
    let mut inputs = Vec::new();
    let params = &subject_params(1, 1)[0];
    let subject = generate_subject(
        params,
        GenOptions {
            level: 5,
            layers: 3,
        },
        1000,
    );
    inputs.push(("phantom S00 scan (level 5)".to_string(), subject.skull_scan));
    let real =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/realdata/skull_scan_defective.stl");
    if real.exists() && !args.iter().any(|a| a == "--no-real") {
        inputs.push((
            "realdata skull_scan_defective.stl".into(),
            masque::io::read_surface(&real)?,
        ));
    }
    let mut rows = Vec::new();
    for (name, ts) in &inputs {
        for &resolution in &resolutions {
            let opts = WrapOptions {
                resolution,
                ..Default::default()
            };
            let w = wrap(ts, &opts, &|_, _| {})?;
            let r = &w.report;
            rows.push(Row {
                input: name.clone(),
                resolution,
                gamma_vertices: r.gamma_vertices,
                shell_nodes: w.shell.vertices.len(),
                shell_tets: r.shell_tets,
                dofs: 3 * w.shell.vertices.len(),
                iterations: r.iterations,
                seconds: r.seconds,
                seconds_per_iteration: r.seconds / r.iterations.max(1) as f64,
                clamped_fraction: r.clamped_fraction,
            });
            if !json {
                let x = rows.last().unwrap();
                println!(
                    "{:<36} level {}  Γ {:>6}  shell {:>6} nodes {:>7} tets  {:>4} it  {:>7.1} s  {:>6.3} s/it  clamped {:>5.1} %",
                    x.input, x.resolution, x.gamma_vertices, x.shell_nodes, x.shell_tets,
                    x.iterations, x.seconds, x.seconds_per_iteration, 100.0 * x.clamped_fraction
                );
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}
