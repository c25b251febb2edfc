//! `masque match`: elastic shape matching of a template tet mesh onto a
//! target given by its surfaces (seed 001 §3).

use super::geometry::{target, Sign};
use masque::matching::{match_onto, GridSpacing, MatchOptions, OntoOptions, Reach};
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Metric {
    /// K(Ω0) factorised once, one back-substitution per step.
    Fixed,
    /// K(Ω_k) refactorised every `--refactor-every` accepted steps.
    Updated,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum GridReach {
    Local,
    Global,
    Dense,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The template: a tet mesh (.vtu or .vtk), e.g. a mask or a skull volume.
    #[arg(long)]
    pub template: PathBuf,
    /// The target's boundary: the surface whose inside is the target (e.g. a skull, or the face of a mask).
    #[arg(long = "target-surface")]
    pub target_surface: PathBuf,
    /// A surface whose inside is removed from the target (the skull, for a mask target).
    #[arg(long = "outside-of")]
    pub outside_of: Option<PathBuf>,
    /// The matched mesh (template connectivity, with `displacement` and `signed_distance` point data).
    #[arg(long)]
    pub out: PathBuf,
    /// Boundary patch labels left out of the load: numbers, or the names skull (1), face (2), ears (3), rim (4), fissure (5); each must be on the template.
    #[arg(long = "exclude-patch")]
    pub exclude_patch: Vec<String>,
    #[arg(long = "max-iter", default_value_t = 400)]
    pub max_iter: usize,
    /// Spacing of the signed-distance grid (default: 1/250 of the target's bounding-box diagonal).
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Fixed is the default: on the phantom pairs it reaches the same error
    /// as the updated metric in 60 % of the time (skull 2.9 s vs 4.3 s, mask
    /// 20.5 s vs 34.7 s on 2 cores).
    #[arg(long, value_enum, default_value = "fixed")]
    pub metric: Metric,
    #[arg(long = "refactor-every", default_value_t = 10)]
    pub refactor_every: usize,
    #[arg(long, value_enum, default_value = "auto")]
    pub sign: Sign,
    /// Where the d_T grid is exact before the descent: `local` (near the target's surfaces; every
    /// other cell the descent reads where it matters is made exact as it reads it), `global` (one
    /// band wide enough for the farthest node, likewise), `dense` (every node: a check).
    #[arg(long = "grid-reach", value_enum, default_value = "local")]
    pub grid_reach: GridReach,
    /// Similarity pre-alignment (ICP with scale) of the template's boundary onto the target surface.
    #[arg(long)]
    pub align: bool,
    /// Write report.json here (default: `<out>.report.json`).
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

fn patch_label(s: &str) -> anyhow::Result<i32> {
    use masque::mesh::labels;
    Ok(labels::patch_number(s).ok_or_else(|| {
        let names: Vec<&str> = labels::PATCHES.iter().map(|p| p.0).collect();
        masque::Error::input(format!(
            "--exclude-patch {s}: not a patch number nor one of {}",
            names.join(", ")
        ))
    })?)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::TetMesh)?;
    let template = masque::io::read_tet_mesh(&a.template)?;
    let exclude = a
        .exclude_patch
        .iter()
        .map(|s| patch_label(s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (dom, target) = target(&a.target_surface, a.outside_of.as_deref(), a.sign)?;
    if !masque::mesh::topology::surface_topology(&target).watertight && !a.json {
        eprintln!(
            "warning: {} is not closed: inside and outside come from the winding number, which \
             bridges small holes; check the signed distance (`masque sdf`) if the match looks wrong",
            a.target_surface.display()
        );
    }
    let opts = OntoOptions {
        matching: MatchOptions {
            max_iterations: a.max_iter,
            refactor_every: match a.metric {
                Metric::Fixed => 0,
                Metric::Updated => a.refactor_every.max(1),
            },
            exclude_patches: exclude,
            ..Default::default()
        },
        spacing: a
            .spacing
            .map_or(GridSpacing::default(), GridSpacing::Absolute),
        align: a.align,
        measure: true,
        reach: match a.grid_reach {
            GridReach::Local => Reach::Local,
            GridReach::Global => Reach::Global,
            GridReach::Dense => Reach::Dense,
        },
    };
    let quiet = a.json;
    let sm = match_onto(&template, &dom, &target, &opts, &|it| {
        if !quiet && (it.iteration % 10 == 0 || it.iteration < 5) {
            eprintln!(
                "  iteration {:>4}: J {:>14.6e}  error {:.4}  max |d| {:.4}  step {:.2e}{}",
                it.iteration,
                it.j,
                it.error,
                it.max_abs,
                it.step,
                if it.refactorised {
                    "  (refactorised)"
                } else {
                    ""
                }
            );
        }
    })
    .map_err(|e| match e {
        masque::Error::InvalidMesh { .. } => e.in_file(&a.template),
        other => other,
    })?;
    let dist = (sm.boundary_to_target.as_ref()).expect("measure: true");
    let (m, spacing) = (&sm.matched, sm.grid_spacing);
    // Everything is computed before anything is written.
    let report_path = super::prepare_output(&a.out, a.report.as_deref())?;
    masque::io::write_tet_mesh(&a.out, &m.labelled_mesh())?;
    let plot = masque::io::side_file(&a.out, "convergence.png");
    m.report.convergence_plot().write_png(&plot)?;
    let report = sm.report(Some(plot.display().to_string()));
    let json = serde_json::to_string_pretty(&report)?;
    masque::io::write_text(&report_path, &json)?;
    if a.json {
        println!("{json}");
        return Ok(());
    }
    let r = &m.report;
    println!(
        "matched {} in {} iterations ({}), {:.1} s (+ {:.1} s for the grid {}×{}×{} at spacing {:.4}, exact {:?}{})",
        a.template.display(),
        r.iterations,
        r.stop_reason,
        r.seconds,
        sm.grid_seconds,
        sm.grid_dims[0],
        sm.grid_dims[1],
        sm.grid_dims[2],
        spacing,
        sm.grid_reach,
        r.on_demand
            .filter(|o| o.nodes > 0)
            .map_or(String::new(), |o| format!(
                " and {} nodes made exact as the descent read them",
                o.nodes
            ))
    );
    println!(
        "  boundary error (L2 of d_T over the boundary / area) {:.4} → {:.4}; max |d_T| {:.4}; min scaled Jacobian {:.3}, inverted {}; {} factorisations",
        r.initial_error, r.final_error, r.final_max_abs, r.min_scaled_jacobian, r.inverted, r.factorisations
    );
    println!(
        "  discrepancy D to the target surface(s): {:.4} (matched → target) / {:.4} (target → matched); Hausdorff {:.4}",
        dist.a_to_b.discrepancy, dist.b_to_a.discrepancy, dist.hausdorff
    );
    println!(
        "wrote {}, {} and {} (boundary error, blue, and max |d_T|, red, per iteration, log scale)",
        a.out.display(),
        report_path.display(),
        plot.display()
    );
    Ok(())
}
