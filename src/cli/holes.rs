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
    /// The repaired surface (any surface format).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "auto")]
    pub method: RepairArg,
    /// With --method auto: holes of at most this many rim edges are filled by the implicit method.
    #[arg(long, default_value_t = 40)]
    pub small_edges: usize,
    /// Leave holes wider than this open (input units); default: a quarter of the surface's bounding-box diagonal.
    #[arg(long)]
    pub max_diameter: Option<f64>,
    /// The true surface (a phantom's clean skull): report each patch's distance to it.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Write report.json here (default: `<out>.report.json`).
    #[arg(long)]
    pub report: Option<PathBuf>,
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
    truth: Option<Vec<Option<masque::geometry::distance::OneSided>>>,
}

pub fn holes(a: HolesArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Surface)?;
    if let Some(d) = a.max_diameter.filter(|d| !(*d > 0.0 && d.is_finite())) {
        return Err(masque::Error::input(format!("--max-diameter {d}: a positive length")).into());
    }
    for input in std::iter::once(&a.input).chain(a.truth.as_ref()) {
        if super::morph::same_file(input, &a.out) {
            return Err(masque::Error::input(format!(
                "{} is an input: write the output elsewhere",
                a.out.display()
            ))
            .into());
        }
    }
    let mesh = io::read_surface(&a.input)?;
    let truth = match &a.truth {
        Some(p) => {
            let t = io::read_surface(p)?;
            Some(masque::geometry::TriangleIndex::new(&t).map_err(|e| e.in_file(p))?)
        }
        None => None,
    };
    let options = HoleOptions {
        repair: match a.method {
            RepairArg::Auto => None,
            RepairArg::Implicit => Some(Repair::Implicit),
            RepairArg::Layers => Some(Repair::Layers),
            RepairArg::Flat => Some(Repair::Flat),
        },
        small_edges: a.small_edges,
        max_diameter: a.max_diameter,
    };
    let filled = fill_holes(&mesh, &options, &a.input.display().to_string())?;
    let errors = truth.as_ref().map(|t| patch_errors(&filled, t));
    let report_path = super::prepare_output(&a.out, a.report.as_deref())?;
    let report = Report {
        input: a.input.display().to_string(),
        filled: filled.report(&options),
        truth: errors.clone(),
    };
    io::write_surface(&a.out, &filled.mesh)?;
    let json = serde_json::to_string_pretty(&report)?;
    io::write_text(&report_path, &json)?;
    if a.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "{}: {} holes found, {} filled, {} left open ({} vertices, {} triangles; {} duplicate vertices merged), {:.2} s",
        a.out.display(),
        filled.holes.len(),
        filled.filled(),
        filled.holes.len() - filled.filled(),
        filled.mesh.vertices.len(),
        filled.mesh.triangles.len(),
        filled.merged_vertices,
        filled.seconds
    );
    for (i, h) in filled.holes.iter().enumerate() {
        let what = match (&h.repair, &h.left_open) {
            (Some(r), _) => format!(
                "{}: +{} vertices, +{} triangles{}{}",
                r.name(),
                h.vertices_added,
                h.triangles_added,
                if h.layers > 1 {
                    format!(", {} layers", h.layers)
                } else {
                    String::new()
                },
                if h.unprojected > 0 {
                    format!(", {} not projected", h.unprojected)
                } else {
                    String::new()
                }
            ),
            (None, Some(why)) => format!("left open: {why}"),
            (None, None) => "left open".into(),
        };
        let err = errors
            .as_ref()
            .and_then(|e| e[i].as_ref())
            .map_or(String::new(), |e| {
                format!("; to the truth mean {:.3}, max {:.3}", e.mean, e.hausdorff)
            });
        println!(
            "  hole {i}: {} rim edges, {:.3} wide at ({:.2}, {:.2}, {:.2}); {what}{err}",
            h.rim_edges, h.diameter, h.centre[0], h.centre[1], h.centre[2]
        );
    }
    if filled.holes.is_empty() && filled.tunnels > 0 {
        println!(
            "  the surface is closed: no boundary to fill. It has {} tunnels (handles of its genus), which hole \
             repair does not close; `masque wrap` closes a skull over them",
            filled.tunnels
        );
    }
    if filled.unclosed_edges > 0 {
        eprintln!(
            "warning: {} boundary edges close no loop (their triangles are wound inconsistently): not filled",
            filled.unclosed_edges
        );
    }
    println!("report: {}", report_path.display());
    Ok(())
}
