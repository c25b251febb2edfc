//! `masque holes` (seed 002 §3.2.1): fill the holes of a skull surface.

use masque::io::{self, Output};
use masque::morph::holes::{fill_holes, patch_errors, HoleOptions, Repair};
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum RepairArg {
    /// Implicit up to --small-edges rim edges, layers above.
    Auto,
    /// Projected onto an implicit surface fitted around the rim (the seed's general method).
    Implicit,
    /// The seed's advancing layer-wise solution (ALS): a layer at a time, the implicit surface refitted.
    #[value(alias = "als")]
    Layers,
    /// The faired membrane, not projected (a baseline).
    Flat,
}

#[derive(clap::Args, Debug)]
pub struct HolesArgs {
    /// The surface with holes (any surface format; an STL soup is merged first).
    #[arg(long)]
    pub input: PathBuf,
    /// The repaired surface (any surface format; .vtp and .vtk keep the `hole_patch` cell array).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "auto")]
    pub method: RepairArg,
    /// With --method auto: holes of at most this many rim edges are filled by the implicit method,
    /// larger ones by layers [default: 40].
    #[arg(long)]
    pub small_edges: Option<usize>,
    /// Leave holes wider than this open (the largest distance between two rim vertices, input units);
    /// default: a quarter of the surface's bounding-box diagonal.
    #[arg(long)]
    pub max_diameter: Option<f64>,
    /// The true surface (a phantom's clean skull): report each patch's distance to it.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Write report.json here (default: `<out>.report.json`).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Print the report (JSON) instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Report<'a> {
    input: String,
    #[serde(flatten)]
    filled: masque::morph::holes::HoleReport<'a>,
    /// Per hole, the patch's distances to --truth (null where left open).
    #[serde(skip_serializing_if = "Option::is_none")]
    truth: Option<&'a [Option<masque::geometry::distance::OneSided>]>,
}

pub fn holes(a: HolesArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Surface)?;
    let options = HoleOptions {
        repair: match a.method {
            RepairArg::Auto => None,
            RepairArg::Implicit => Some(Repair::Implicit),
            RepairArg::Layers => Some(Repair::Layers),
            RepairArg::Flat => Some(Repair::Flat),
        },
        small_edges: a.small_edges.unwrap_or(HoleOptions::default().small_edges),
        max_diameter: a.max_diameter,
    };
    options.validate()?;
    if a.small_edges.is_some() && options.repair.is_some() {
        return Err(masque::Error::input(format!(
            "--small-edges chooses between the implicit and layered methods for --method auto; with --method {} \
             it would do nothing",
            options.repair.map_or("auto", Repair::name)
        ))
        .into());
    }
    let report_path = super::prepare_output(&a.out, a.report.as_deref())?;
    check_paths(&a, &report_path)?;
    let mesh = io::read_surface(&a.input)?;
    let truth = match &a.truth {
        Some(p) => Some((
            io::read_surface(p)
                .and_then(|t| masque::geometry::TriangleIndex::new(&t))
                .map_err(|e| e.in_file(p))?,
            p,
        )),
        None => None,
    };
    let filled = fill_holes(&mesh, &options, &a.input.display().to_string())?;
    let errors = match &truth {
        Some((t, p)) => Some(patch_errors(&filled, t, &p.display().to_string())?),
        None => None,
    };
    let report = Report {
        input: a.input.display().to_string(),
        filled: filled.report(&options),
        truth: errors.as_deref(),
    };
    let json = serde_json::to_string_pretty(&report)?;
    io::write_surface(&a.out, &filled.mesh)?;
    io::write_text(&report_path, &json)?;
    for w in &filled.warnings {
        eprintln!("warning: {w}");
    }
    if a.json {
        println!("{json}");
        return Ok(());
    }
    let lines = filled.describe(errors.as_deref());
    println!("{}: {}", a.out.display(), lines.join("\n"));
    println!("report: {}", report_path.display());
    Ok(())
}

/// The outputs are neither inputs nor each other, and the report is a file.
fn check_paths(a: &HolesArgs, report: &std::path::Path) -> masque::Result<()> {
    let inputs = std::iter::once(&a.input).chain(a.truth.as_ref());
    for input in inputs {
        for out in [a.out.as_path(), report] {
            if super::morph::same_file(input, out) {
                return Err(masque::Error::input(format!(
                    "{} is an input ({}): write the output elsewhere",
                    out.display(),
                    input.display()
                )));
            }
        }
    }
    if super::morph::same_file(&a.out, report) || a.out == report {
        return Err(masque::Error::input(format!(
            "--report {} is the --out surface",
            report.display()
        )));
    }
    if report.is_dir() {
        return Err(masque::Error::input(format!(
            "--report {} is a folder: name a file",
            report.display()
        )));
    }
    Ok(())
}
