//! `masque templates`, `average`, `reconstruct`, `loo` (seed 001 §4–5).

use masque::craniofacial::cache::Cache;
use masque::craniofacial::loo::{leave_one_out, LooOptions};
use masque::craniofacial::predict::{reconstruct, ReconstructOptions, Units, Weighting};
use masque::craniofacial::templates::{
    mean_weights, parse_weights, shape, TemplateOptions, Templates,
};
use masque::craniofacial::Members;
use std::path::{Path, PathBuf};

fn say(line: &str) {
    eprintln!("  {line}");
}

fn list(text: &Option<String>) -> Option<Vec<String>> {
    text.as_ref().map(|s| {
        s.split(',')
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect()
    })
}

/// The template matchings' options (the same in `templates`, `loo` and
/// `reconstruct`, so that their runs share the cached matchings).
#[derive(clap::Args, Debug)]
pub struct MatchingArgs {
    /// Iterations of each template matching at most [default: 120].
    #[arg(long)]
    pub match_iterations: Option<usize>,
    /// Its signed-distance grid: the target's diagonal over this many cells, 20 to 1000 [default: 150].
    #[arg(long)]
    pub match_divisions: Option<f64>,
    /// It stops below this fraction of the grid spacing (boundary error) [default: 0.02].
    #[arg(long)]
    pub match_stop_error: Option<f64>,
    /// No similarity ICP of the reference's mask onto each subject first.
    #[arg(long)]
    pub match_no_align: bool,
}

impl MatchingArgs {
    /// The options given, the library's defaults for the others.
    fn options(&self) -> masque::Result<TemplateOptions> {
        let d = TemplateOptions::default();
        TemplateOptions::new(
            self.match_divisions.unwrap_or(d.divisions),
            self.match_iterations.unwrap_or(d.max_iterations),
            self.match_stop_error.unwrap_or(d.stop_error),
            d.align && !self.match_no_align,
        )
    }

    fn given(&self) -> bool {
        self.match_iterations.is_some()
            || self.match_divisions.is_some()
            || self.match_stop_error.is_some()
            || self.match_no_align
    }
}

#[derive(clap::Args, Debug)]
pub struct TemplatesArgs {
    /// A database folder (`db.toml`: `masque phantom`, or your subjects laid out the same way).
    #[arg(long)]
    pub db: PathBuf,
    /// The reference subject whose mask M0 is matched onto every other (default: the first).
    #[arg(long)]
    pub reference: Option<String>,
    /// Only these subjects' matchings (comma-separated), to spread the work:
    /// runs sharing one --cache reuse each other's.
    #[arg(long)]
    pub only: Option<String>,
    /// Where finished matchings are kept (default: `<out>.cache/`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// The templates: M0 with one point array `u_<id>` per subject (.vtu), and `<out>.index.json`.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub matching: MatchingArgs,
}

pub fn templates(a: TemplatesArgs) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::TetMesh)?;
    let options = a.matching.options()?;
    let members = Members::read(&a.db)?;
    // The ids first: a typo must not leave an empty cache folder behind.
    let reference = members.reference(a.reference.as_deref())?.id.clone();
    let only = list(&a.only);
    for id in only.iter().flatten() {
        members.get(id)?;
    }
    let cache_dir = a
        .cache
        .clone()
        .unwrap_or_else(|| masque::io::side_file(&a.out, "cache"));
    let cache = Cache::new(&cache_dir)?;
    let t = Templates::build(
        &members,
        &reference,
        only.as_deref(),
        &options,
        &cache,
        &say,
    )
    .inspect_err(|_| {
        // Nothing finished: leave no folder (remove_dir fails on a non-empty one).
        let _ = std::fs::remove_dir(&cache_dir);
    })?;
    t.write(&a.out)?;
    for i in &t.info {
        eprintln!(
            "  {:4}  error {:.4} → {:.4} (max {}) in {:3} iterations, min scaled Jacobian {:.3}",
            i.id,
            i.matching.initial_error,
            i.matching.final_error,
            i.matching
                .final_max_abs
                .map_or("?".into(), |m| format!("{m:.2}")),
            i.matching.iterations,
            i.matching.min_scaled_jacobian
        );
    }
    let (reused, computed) = cache.counts();
    eprintln!(
        "wrote {} ({} templates on {}'s mask; {reused} matchings reused, {computed} computed)",
        a.out.display(),
        t.info.len(),
        t.reference
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct AverageArgs {
    /// Templates written by `masque templates`.
    #[arg(long)]
    pub templates: PathBuf,
    /// Convex weights `S01=0.5,S02=0.5` (default: the mean of all).
    #[arg(long)]
    pub weights: Option<String>,
    /// The shape (I + Σ α_i u_i)(M0), with its `displacement` (.vtu).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn average_cmd(a: AverageArgs) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::TetMesh)?;
    let t = Templates::read(&a.templates)?;
    let w = match &a.weights {
        Some(text) => parse_weights(text)?,
        None => mean_weights(&t),
    };
    let m = shape(&t, &w)?;
    masque::io::write_tet_mesh(&a.out, &m)?;
    eprintln!("wrote {} (weights {:?})", a.out.display(), w);
    Ok(())
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum WeightsArg {
    /// Equal weights.
    Mean,
    /// w_i ∝ 1 / D(S_i, S_T)²: templates whose skull is nearer count more.
    Skull,
}

#[derive(clap::Args, Debug)]
pub struct ReconstructArgs {
    #[arg(long)]
    pub db: PathBuf,
    /// The unknown skull: a closed surface, or a scan with --wrap.
    #[arg(long)]
    pub skull: PathBuf,
    /// Wrap the skull first (`masque wrap`): a scan with holes.
    #[arg(long)]
    pub wrap: bool,
    /// Similarity ICP onto the reference skull first (unknown units and
    /// pose); the face is written back in the input's frame and units.
    #[arg(long)]
    pub align: bool,
    /// With --align, the skull's units: `auto` (the similarity's scale
    /// taken as mm, cm, m, in or um when within 1.25 of one: the skull keeps
    /// its own size), a unit, or `reference` (scaled to the reference's
    /// size: its own size, and so the tissue depths, not kept).
    #[arg(long, default_value = "auto", requires = "align")]
    pub units: String,
    #[arg(long)]
    pub reference: Option<String>,
    #[arg(long, value_enum, default_value = "mean", conflicts_with = "bmi")]
    pub weights: WeightsArg,
    /// Condition on a body-mass index: w_i ∝ exp(−(BMI_i − b)²/(2·3²)).
    #[arg(long)]
    pub bmi: Option<f64>,
    /// The tissue's Poisson ratio in the transports (in (−1, 0.5)).
    #[arg(long, default_value_t = masque::craniofacial::transport::POISSON, allow_negative_numbers = true)]
    pub poisson: f64,
    /// Output folder: face.vtp, face.stl, transported/, face.png, report.json (cache/ kept for reruns).
    #[arg(long)]
    pub out: PathBuf,
    /// Where finished units are kept (default: `<out>/cache`): give the
    /// folder of an earlier `loo` or `templates` to reuse its matchings.
    #[arg(long)]
    pub cache: Option<PathBuf>,
    #[arg(long)]
    pub force: bool,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub matching: MatchingArgs,
}

pub fn reconstruct_cmd(a: ReconstructArgs) -> anyhow::Result<()> {
    masque::io::check_study_folder(&a.out, "reconstruct", a.force, &[&a.db, &a.skull])?;
    let members = Members::read(&a.db)?;
    let skull = masque::io::read_surface(&a.skull)?;
    let opts = ReconstructOptions {
        reference: a.reference.clone(),
        weighting: match (a.bmi, a.weights) {
            (Some(b), _) => Weighting::Bmi(b),
            (None, WeightsArg::Skull) => Weighting::Skull,
            (None, WeightsArg::Mean) => Weighting::Mean,
        },
        wrap: a.wrap,
        align: a.align,
        units: Units::parse(&a.units)?,
        poisson: a.poisson,
        templates: a.matching.options()?,
        ..Default::default()
    };
    // The memory checked before an earlier run's outputs are replaced.
    masque::craniofacial::predict::footprint(&members, &opts)?.check("the reconstruction")?;
    let cache_dir = a.cache.clone().unwrap_or_else(|| a.out.join("cache"));
    let mut inputs = members.files();
    inputs.push(&a.skull);
    let folder = masque::io::own_study_folder(
        &a.out,
        "reconstruct",
        "report.json",
        a.force,
        &[&cache_dir],
        &inputs,
    )?;
    super::say_replaced(&a.out, folder.replaced());
    let cache = Cache::new(&cache_dir)?;
    let r = reconstruct(&members, &skull, &opts, &cache, &say).map_err(|e| match e {
        masque::Error::InvalidMesh { .. } => e.in_file(&a.skull),
        other => other,
    })?;
    r.write(&a.out)?;
    folder.done();
    let rep = r.report();
    for w in &rep.warnings {
        eprintln!("warning: {w}");
    }
    if a.json {
        return super::print_json(&rep);
    }
    if let Some(a) = rep.alignment {
        println!("units: {}", a.units);
    }
    println!(
        "predicted face from {} templates (reference {}); skull matching error {:.4} (reference units); spread (input units) mean {:.4e}, max {:.4e}; wrote {}",
        rep.templates,
        rep.reference,
        rep.skull_matching.final_error,
        rep.spread_mean,
        rep.spread_max,
        a.out.display()
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct LooArgs {
    #[arg(long)]
    pub db: PathBuf,
    /// Output folder: loo.md, loo.json, folds/ (error maps), cache/ (a rerun resumes from it).
    #[arg(long, required_unless_present = "footprint")]
    pub out: Option<PathBuf>,
    /// Where finished units are kept (default: `<out>/cache`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Only these folds (comma-separated subject ids).
    #[arg(long)]
    pub subjects: Option<String>,
    #[arg(long)]
    pub reference: Option<String>,
    /// fem (seed 001's transport, the default), or seed 002's dowel methods, comma-separated:
    /// mls-rigid, mls-affine, rbf (each fold's depth table from the other subjects; no cache).
    #[arg(long, default_value = "fem")]
    pub method: String,
    /// The tissue's Poisson ratio in the transports (in (−1, 0.5); the seed's tissue 0.45). Each ν has its own cached units.
    #[arg(long, default_value_t = masque::craniofacial::transport::POISSON, allow_negative_numbers = true)]
    pub poisson: f64,
    #[arg(long)]
    pub force: bool,
    #[arg(long)]
    pub json: bool,
    /// Print the memory the run would hold at once (JSON: the mask's Cholesky factor, units at
    /// once, bytes, whether it fits) and stop: nothing is computed or written.
    #[arg(long, conflicts_with_all = ["out", "cache", "force"])]
    pub footprint: bool,
    #[command(flatten)]
    pub matching: MatchingArgs,
}

pub fn loo_cmd(a: LooArgs) -> anyhow::Result<()> {
    let out = a.out.clone().unwrap_or_default();
    if !a.footprint {
        masque::io::check_study_folder(&out, "loo", a.force, &[&a.db])?;
    }
    let members = Members::read(&a.db)?;
    if a.method != "fem" {
        return dowel_loo_cmd(a, &out, &members);
    }
    let opts = LooOptions {
        reference: a.reference.clone(),
        subjects: list(&a.subjects),
        poisson: a.poisson,
        templates: a.matching.options()?,
        ..Default::default()
    };
    let footprint = masque::craniofacial::loo::footprint(&members, &opts)?;
    if a.footprint {
        return super::print_json(&footprint);
    }
    // The memory checked before an earlier run's outputs are replaced.
    footprint.check("the leave-one-out")?;
    let cache_dir = a.cache.clone().unwrap_or_else(|| out.join("cache"));
    let folder =
        masque::io::own_study_folder(&out, "loo", "loo.json", a.force, &[&cache_dir], &[&a.db])?;
    super::say_replaced(&out, folder.replaced());
    let cache = Cache::new(&cache_dir)?;
    let (report, maps) = leave_one_out(&members, &opts, &cache, &say)?;
    report.write(&out, &maps)?;
    folder.done();
    if a.json {
        return super::print_json(&report);
    }
    print!("{}", report.markdown());
    Ok(())
}

/// `masque loo --method mls-rigid,…`: the dowel reconstruction's
/// leave-one-out (`loo.md`, `loo.json` in `--out`).
fn dowel_loo_cmd(a: LooArgs, out: &Path, members: &Members) -> anyhow::Result<()> {
    use masque::morph::dowel::{dowel_loo, DowelOptions, Method};
    let methods = a
        .method
        .split(',')
        .map(|m| Method::parse(m.trim()))
        .collect::<masque::Result<Vec<_>>>()?;
    if a.footprint {
        return Err(masque::Error::input(
            "--footprint is for --method fem: the dowel methods hold no factor",
        )
        .into());
    }
    if a.cache.is_some() {
        return Err(masque::Error::input(
            "--cache is for --method fem: the dowel methods cache nothing (seconds for every fold)",
        )
        .into());
    }
    if a.poisson != masque::craniofacial::transport::POISSON {
        return Err(masque::Error::input(
            "--poisson is for --method fem: the dowel methods have no elastic tissue",
        )
        .into());
    }
    if a.matching.given() {
        return Err(masque::Error::input(
            "the --match-* options are for --method fem: the dowel methods match no template",
        )
        .into());
    }
    let reference = members.reference(a.reference.as_deref())?.id.clone();
    let folder = masque::io::own_study_folder(out, "loo", "loo.json", a.force, &[], &[&a.db])?;
    super::say_replaced(out, folder.replaced());
    let subjects = list(&a.subjects);
    let r = dowel_loo(
        members,
        &reference,
        subjects.as_deref(),
        &methods,
        &DowelOptions::default(),
        &say,
    )?;
    masque::io::write_text(&out.join("loo.md"), &r.markdown())?;
    masque::io::write_text(&out.join("loo.json"), &serde_json::to_string_pretty(&r)?)?;
    folder.done();
    if a.json {
        return super::print_json(&r);
    }
    print!("{}", r.markdown());
    Ok(())
}
