//! Shape-matching benchmark (issue 6): seconds per iteration and in total
//! for templates of about 12k, 48k and 191k tets (a ball, `star_volume` of
//! levels 4–6, radius 50 mm) matched onto an ellipsoid (60, 45, 50) mm, with
//! the fixed and the updated metric.
//!
//! `cargo bench --bench matching -- [--levels 4,5,6] [--json]`

use masque::geometry::{Domain, Grid, SignMethod, SignedDistance};
use masque::matching::{match_shape, MatchOptions};
use masque::mesh::generate;
use nalgebra::{Point3, Vector3};
use std::time::Instant;

#[derive(serde::Serialize)]
struct Row {
    level: usize,
    tets: usize,
    metric: &'static str,
    iterations: usize,
    factorisations: usize,
    seconds: f64,
    seconds_per_iteration: f64,
    grid_seconds: f64,
    final_error_mm: f64,
    inverted: usize,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let levels: Vec<usize> = args
        .iter()
        .position(|a| a == "--levels")
        .and_then(|i| args.get(i + 1))
        .map_or("4,5,6", |s| s.as_str())
        .split(',')
        .map(|s| s.trim().parse())
        .collect::<Result<_, _>>()?;
    let json = args.iter().any(|a| a == "--json");
    let mut target = generate::icosphere(6);
    for p in &mut target.vertices {
        *p = Point3::from(p.coords.component_mul(&Vector3::new(60.0, 45.0, 50.0)));
    }
    let t = Instant::now();
    let dom = Domain::inside(SignedDistance::new(&target, SignMethod::Pseudonormal)?);
    let (lo, hi) = dom.bounds();
    let grid = Grid::sample(|p| dom.distance(p), &lo, &hi, 0.75, 15.0)?;
    let grid_seconds = t.elapsed().as_secs_f64();
    let mut rows = Vec::new();
    for &level in &levels {
        let ball: Vec<Point3<f64>> = generate::icosphere(level)
            .vertices
            .iter()
            .map(|p| Point3::from(p.coords * 50.0))
            .collect();
        let template = generate::star_volume(&ball, level, Point3::origin());
        for (metric, refactor_every) in [("fixed", 0), ("updated", 10)] {
            let opts = MatchOptions {
                refactor_every,
                ..Default::default()
            };
            let m = match_shape(&template, &grid, &opts, &|_| {})?;
            let r = &m.report;
            rows.push(Row {
                level,
                tets: template.tets.len(),
                metric,
                iterations: r.iterations,
                factorisations: r.factorisations,
                seconds: r.seconds,
                seconds_per_iteration: r.seconds / r.iterations.max(1) as f64,
                grid_seconds,
                final_error_mm: r.final_error,
                inverted: r.inverted,
            });
            if !json {
                let x = rows.last().unwrap();
                println!(
                    "level {}  {:>7} tets  {:<7}  {:>4} it  {:>3} factorisations  {:>7.2} s  {:>7.4} s/it  error {:.4} mm  inverted {}  (grid {:.1} s, once)",
                    x.level, x.tets, x.metric, x.iterations, x.factorisations, x.seconds,
                    x.seconds_per_iteration, x.final_error_mm, x.inverted, x.grid_seconds
                );
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}
