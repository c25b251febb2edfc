//! Shape-matching benchmark (issue 6): seconds per iteration and in total
//! for templates of about 12k, 48k and 191k tets (a ball, `star_volume` of
//! levels 4–6, radius 50 mm) matched onto an ellipsoid (60, 45, 50) mm, with
//! the fixed and the updated metric; then phantom masks of about 7k, 28k
//! and 113k tets (subject S00 onto S01, seed 1, icosphere levels 3–5 with
//! two prism layers; ears and neck rim excluded, as in the demo) with the
//! fixed metric (the default), each on the dense grid of d_T and on the
//! local band with its cells made exact as the descent reads them (what
//! `masque match` runs: `match_on_grid`), whose matching must be the same
//! to the bit.
//!
//! `cargo bench --bench matching -- [--levels 4,5,6] [--mask-levels 3,4,5] [--json]`

use masque::geometry::{Domain, Grid, SignMethod, SignedDistance};
use masque::matching::{match_on_grid, match_shape, target_grid, GridSpacing, MatchOptions, Reach};
use masque::mesh::generate;
use masque::mesh::labels;
use masque::phantom::{self, GenOptions};
use nalgebra::{Point3, Vector3};
use std::time::Instant;

#[derive(serde::Serialize)]
struct Row {
    template: &'static str,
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
    /// Masks: the local band's grid seconds (its nodes made exact during
    /// the descent included) and nodes made exact on demand, and whether
    /// its matched mesh is the dense grid's to the bit.
    local_grid_seconds: Option<f64>,
    on_demand_nodes: Option<usize>,
    same_as_dense: Option<bool>,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let list = |flag: &str, default: &'static str| -> anyhow::Result<Vec<usize>> {
        Ok(args
            .iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .map_or(default, |s| s.as_str())
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| s.trim().parse())
            .collect::<Result<_, _>>()?)
    };
    let levels = list("--levels", "4,5,6")?;
    let mask_levels = list("--mask-levels", "3,4,5")?;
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
            rows.push(row(
                "ball",
                level,
                template.tets.len(),
                metric,
                &m.report,
                grid_seconds,
            ));
            if !json {
                print_row(rows.last().unwrap());
            }
        }
    }
    let params = phantom::subject_params(2, 1);
    for &level in &mask_levels {
        let opts = GenOptions { level, layers: 2 };
        let a = phantom::generate_subject(&params[0], opts, 1);
        let b = phantom::generate_subject(&params[1], opts, 2);
        let dom = Domain::between(
            SignedDistance::new(&b.face, SignMethod::Pseudonormal)?,
            SignedDistance::new(&b.skull, SignMethod::Pseudonormal)?,
        )?;
        let spacing = GridSpacing::Divisions(250.0);
        let t = Instant::now();
        let truncation = MatchOptions::default().truncation;
        let grid = target_grid(&dom, &a.mask, spacing, Reach::Dense, truncation)?;
        let grid_seconds = t.elapsed().as_secs_f64();
        let opts = MatchOptions {
            exclude_patches: vec![labels::EARS, labels::RIM],
            ..Default::default()
        };
        let m = match_shape(&a.mask, &grid, &opts, &|_| {})?;
        let mut r = row(
            "mask",
            level,
            a.mask.tets.len(),
            "fixed",
            &m.report,
            grid_seconds,
        );
        let local = match_on_grid(&a.mask, &dom, spacing, Reach::Local, &opts, &|_| {})?;
        let made = local.matched.report.on_demand;
        r.local_grid_seconds = Some(local.grid_seconds + made.map_or(0.0, |o| o.seconds));
        r.on_demand_nodes = made.map(|o| o.nodes);
        let bits = |v: &[Point3<f64>]| -> Vec<u64> {
            v.iter()
                .flat_map(|p| p.coords.iter().map(|x| x.to_bits()))
                .collect()
        };
        r.same_as_dense = Some(bits(&local.matched.mesh.vertices) == bits(&m.mesh.vertices));
        rows.push(r);
        if !json {
            print_row(rows.last().unwrap());
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}

fn row(
    template: &'static str,
    level: usize,
    tets: usize,
    metric: &'static str,
    r: &masque::matching::MatchReport,
    grid_seconds: f64,
) -> Row {
    Row {
        template,
        level,
        tets,
        metric,
        iterations: r.iterations,
        factorisations: r.factorisations,
        seconds: r.seconds,
        seconds_per_iteration: r.seconds / r.iterations.max(1) as f64,
        grid_seconds,
        final_error_mm: r.final_error,
        inverted: r.inverted,
        local_grid_seconds: None,
        on_demand_nodes: None,
        same_as_dense: None,
    }
}

fn print_row(x: &Row) {
    println!(
        "{:<4} level {}  {:>7} tets  {:<7}  {:>4} it  {:>3} factorisations  {:>7.2} s  {:>7.4} s/it  error {:.4} mm  inverted {}  (grid {:.1} s)",
        x.template, x.level, x.tets, x.metric, x.iterations, x.factorisations, x.seconds,
        x.seconds_per_iteration, x.final_error_mm, x.inverted, x.grid_seconds
    );
    if let (Some(s), Some(n), Some(same)) =
        (x.local_grid_seconds, x.on_demand_nodes, x.same_as_dense)
    {
        println!(
            "     local band: grid {s:.2} s ({:.1}x faster), {n} nodes made exact on demand, matched mesh {}",
            x.grid_seconds / s,
            if same { "the dense grid's to the bit" } else { "DIFFERS from the dense grid's" }
        );
    }
}
