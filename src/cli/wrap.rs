//! `masque wrap`: sphere wrapping of a defective skull scan (seed 001 §2).

use masque::wrap::{self, WrapOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scanned skull: any triangle soup (STL, OBJ, PLY, OFF, VTK).
    #[arg(long)]
    pub input: PathBuf,
    /// The wrapped, closed surface (any surface format).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 200)]
    pub iterations: usize,
    /// Stop after this many iterations without a new contact (holes in the input).
    #[arg(long, default_value_t = 5)]
    pub patience: usize,
    /// Icosphere level of the shell's inner sphere (5: 10,242 nodes; 4 for quick runs).
    #[arg(long, default_value_t = 5)]
    pub resolution: usize,
    /// Experimental coarse to fine: start on an icosphere of this level and subdivide up to --resolution (from 3: 5x faster on the phantom's scans at level 5, but parts of the wrap up to 17 mm off; see the README). Default: one level.
    #[arg(long)]
    pub start_level: Option<usize>,
    /// Largest move of a node per iteration, as a fraction of the input's bounding-box diagonal.
    #[arg(long, default_value_t = 0.015)]
    pub step: f64,
    /// Refactorise eq. (2.1)'s stiffness every N iterations (and whenever 2 % of Γ's nodes have been clamped or
    /// stopped since); in between its factor is reused (a lagged metric). 1 (default): every iteration, the seed's
    /// method. 20: the real scan twice as fast with the same figures, the phantom's scans 2.4x faster but parts of the
    /// wrap up to 4 mm further off (README).
    #[arg(long, default_value_t = 1)]
    pub refactor_every: usize,
    /// Write report.json here (default: beside the output, `<out>.report.json`).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write Γ_k of every iteration (gamma_001.vtp …), the wrapped surface with a `clamped` point label and the final shell (.vtu) to this folder, for ParaView.
    #[arg(long)]
    pub series: Option<PathBuf>,
    /// Write before/after PNG renders beside the output.
    #[arg(long)]
    pub render: bool,
    #[arg(long)]
    pub json: bool,
    /// Replace what the --series folder holds even if another program or command wrote it.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::Surface)?;
    let ts = masque::io::read_surface(&a.input)?;
    wrap::check_input(&ts).map_err(|e| e.in_file(&a.input))?;
    if !a.json {
        warn_if_inward(&a, &ts);
    }
    let quiet = a.json;
    // The series is written whole or not at all (a killed run leaves the
    // earlier one), and --out last: once it is there, everything is.
    let series = a
        .series
        .as_ref()
        .map(|dir| masque::io::Staged::new(dir, "wrap --series", a.force))
        .transpose()?;
    let series_error = std::sync::Mutex::new(None);
    let w = wrap::wrap(&ts, &options(&a), &|it, gamma| {
        if let Some(staged) = &series {
            let p = staged.path().join(format!("gamma_{:03}.vtp", it.iteration));
            if let Err(e) = masque::io::write_surface(&p, gamma) {
                series_error.lock().unwrap().get_or_insert(e);
            }
        }
        if !quiet {
            eprintln!("{}", progress_line(it));
        }
    })?;
    if let Some(e) = series_error.into_inner().unwrap() {
        return Err(e.into());
    }
    let (json, report_path) = write_outputs(&a, &ts, &w, series)?;
    if a.json {
        println!("{json}");
    } else {
        print_summary(&a, &w.report, &report_path);
    }
    Ok(())
}

/// The library's options from the command line's.
fn options(a: &Args) -> WrapOptions {
    WrapOptions {
        max_iterations: a.iterations,
        patience: a.patience,
        resolution: a.resolution,
        start_level: a.start_level,
        step: a.step,
        refactor: wrap::Refactor {
            every: a.refactor_every,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// A warning on stderr when the input encloses a negative volume (wound
/// inside out); the wrap does not depend on it.
fn warn_if_inward(a: &Args, ts: &masque::mesh::TriMesh) {
    let mut merged = ts.clone();
    masque::mesh::topology::merge_duplicate_vertices(&mut merged, 0.0);
    if merged.signed_volume() < 0.0 {
        eprintln!(
            "warning: {} is oriented inward (its enclosed volume is negative: every triangle is wound the other way); \
             wrapping takes each piece's outward side whatever its winding",
            a.input.display()
        );
    }
}

/// One iteration's progress line.
fn progress_line(it: &wrap::Iteration) -> String {
    format!(
        "  iteration {:>3} (level {}): clamped {:>5.1} %  (+{:>5}, stopped {:>4.1} %)  d_H {:>9.3}  min SJ {:.3}  step {:.4}  {:.2} s",
        it.iteration,
        it.level,
        100.0 * it.clamped_fraction,
        it.new_contacts,
        100.0 * it.stopped_fraction,
        it.hausdorff,
        it.min_scaled_jacobian,
        it.step,
        it.seconds
    )
}

/// Everything made in memory first, then an earlier run's outputs removed,
/// the series folder committed, the report, renders and --out written
/// (last: once it is there, everything is). Returns the report's JSON and
/// its path.
fn write_outputs(
    a: &Args,
    ts: &masque::mesh::TriMesh,
    w: &wrap::Wrapped,
    series: Option<masque::io::Staged>,
) -> anyhow::Result<(String, PathBuf)> {
    let report_path = super::prepare_output(&a.out, a.report.as_deref())?;
    let json = serde_json::to_string_pretty(&w.report)?;
    let pictures = if a.render {
        let opts = masque::report::RenderOptions::default();
        Some([
            masque::report::render_both(ts, None, &opts)?,
            masque::report::render_both(&w.surface, None, &opts)?,
        ])
    } else {
        None
    };
    if let Some(staged) = &series {
        let s = w.labelled_surface();
        masque::io::write_surface(&staged.path().join("wrapped.vtp"), &s)?;
        masque::io::write_tet_mesh(&staged.path().join("shell.vtu"), &w.shell)?;
    }
    // Everything is made; now an earlier run's outputs go (a run killed
    // from here on leaves no --out: nothing that looks finished).
    let pngs = ["input.png", "wrapped.png"].map(|n| masque::io::side_file(&a.out, n));
    for stale in [&a.out, &report_path].into_iter().chain(&pngs) {
        if stale.is_file() {
            std::fs::remove_file(stale).map_err(|e| masque::Error::io(stale, e))?;
        }
    }
    if let Some(staged) = series {
        let dir = staged.target().to_path_buf();
        super::say_replaced(&dir, staged.commit()?);
    }
    masque::io::write_text(&report_path, &json)?;
    if let Some(images) = pictures {
        for (image, path) in images.iter().zip(&pngs) {
            image.write_png(path)?;
        }
    }
    masque::io::write_surface(&a.out, &w.surface)?;
    Ok((json, report_path))
}

/// The human-readable summary on stdout.
fn print_summary(a: &Args, r: &wrap::WrapReport, report_path: &std::path::Path) {
    println!(
        "wrapped {} in {} iterations ({}), {:.1} s",
        a.input.display(),
        r.iterations,
        r.stop_reason,
        r.seconds
    );
    if r.levels.len() > 1 {
        println!("  {}", wrap::levels_text(&r.levels));
    }
    println!(
        "  clamped {:.1} % of {} vertices (stopped off the input: {:.1} %); min scaled Jacobian of the shell {:.3}",
        100.0 * r.clamped_fraction,
        r.gamma_vertices,
        100.0 * r.stopped_fraction,
        r.min_scaled_jacobian
    );
    println!(
        "  Hausdorff wrapped→input {:.4} ({:.2} % of the diagonal {:.3}), input→wrapped {:.4} ({:.2} %); mean {:.4} / {:.4}",
        r.hausdorff_wrapped_to_input,
        100.0 * r.hausdorff_wrapped_to_input / r.bbox_diagonal,
        r.bbox_diagonal,
        r.hausdorff_input_to_wrapped,
        100.0 * r.hausdorff_input_to_wrapped / r.bbox_diagonal,
        r.mean_wrapped_to_input,
        r.mean_input_to_wrapped
    );
    println!("wrote {} and {}", a.out.display(), report_path.display());
}
