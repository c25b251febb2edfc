//! `masque laplacian` (seed 003 eqs. 12–26: a surface deformed by handles)
//! and `masque pca` (seed 003 §2.4: train a displacement model, predict a
//! face after the treatment).

use masque::io::{self, landmarks, Output};
use masque::morph::laplacian::Weights;
use masque::morph::pca::{read_pairs, Model, Shape, DEFAULT_EXPLAINED};
use masque::morph::prediction::predict_face;
use masque::morph::surface::{deform_surface, pair_by_name, SurfaceOptions};
use masque::treatment::Features;
use std::path::{Path, PathBuf};

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum WeightsArg {
    /// 1/d_i over the edge neighbours (eq. 12; the seed's choice).
    Uniform,
    /// ½ (cot α + cot β), normalised per row (eq. 21).
    Cotangent,
}

/// The deformation's settings, shared by `laplacian` and `pca predict`.
#[derive(clap::Args, Debug)]
pub struct DeformArgs {
    #[arg(long, value_enum, default_value = "uniform")]
    pub weights: WeightsArg,
    /// W of eq. 23: how strongly the handles hold their targets (the seed's 1; larger holds them closer).
    #[arg(long, default_value_t = 1.0)]
    pub handle_weight: f64,
    /// The rotation-aware variant (eqs. 24–25): δ turned by the handles' similarity, then this many per-vertex iterations (0: the similarity only).
    #[arg(long)]
    pub rotation_aware: Option<usize>,
    /// Hold every vertex farther than this from all handles where it is (input units).
    #[arg(long, allow_hyphen_values = true)]
    pub fixed_beyond: Option<f64>,
}

impl DeformArgs {
    fn options(&self) -> SurfaceOptions {
        SurfaceOptions {
            weights: match self.weights {
                WeightsArg::Uniform => Weights::Uniform,
                WeightsArg::Cotangent => Weights::Cotangent,
            },
            handle_weight: self.handle_weight,
            rotation_aware: self.rotation_aware,
            fixed_beyond: self.fixed_beyond,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct LaplacianArgs {
    /// The surface to deform (any surface format).
    #[arg(long)]
    pub mesh: PathBuf,
    /// The handles: points on the surface (landmarks: .csv name,x,y,z, .mrk.json, .fcsv or .pp); each is held at its closest point on the surface (its triangle's corners by their barycentric weights).
    #[arg(long)]
    pub handles: PathBuf,
    /// Where each handle goes (landmarks, the same names).
    #[arg(long)]
    pub targets: PathBuf,
    /// Points of a region to hold (landmarks): the vertex nearest each stays where it is (unless it is a corner of a handle's triangle).
    #[arg(long)]
    pub fixed: Option<PathBuf>,
    #[command(flatten)]
    pub deform: DeformArgs,
    /// The deformed surface (any surface format; .vtp and .vtk carry `displacement`).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

pub fn laplacian(a: LaplacianArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Surface)?;
    refuse_inputs(
        &a.out,
        &[
            Some(&a.mesh),
            Some(&a.handles),
            Some(&a.targets),
            a.fixed.as_ref(),
        ],
    )?;
    let mesh = io::read_surface(&a.mesh)?;
    let moves = pair_by_name(&landmarks::read(&a.handles)?, &landmarks::read(&a.targets)?)
        .map_err(|e| {
            e.in_context(&format!(
                "{} and {}",
                a.handles.display(),
                a.targets.display()
            ))
        })?;
    let fixed: Vec<_> = match &a.fixed {
        Some(f) => landmarks::read(f)?.into_iter().map(|l| l.point).collect(),
        None => Vec::new(),
    };
    let r = deform_surface(&mesh, &moves, &fixed, &a.deform.options()).map_err(|e| {
        e.in_context(&format!(
            "{} with {}",
            a.mesh.display(),
            a.handles.display()
        ))
    })?;
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    super::prepare_output(&a.out, None)?;
    io::write_surface(&a.out, &r.mesh)?;
    if a.json {
        return super::print_json(&r);
    }
    println!("{}: {}", a.out.display(), r.summary());
    Ok(())
}

#[derive(clap::Subcommand, Debug)]
pub enum PcaCommand {
    /// Train a model of landmark displacements from patients before and after a treatment.
    Train(PcaTrainArgs),
    /// Predict a patient's face after the treatment: the model's displacements, then Laplacian deformation.
    Predict(PcaPredictArgs),
    /// The phantom treatment study: PCA + Laplacian against FEM on patients whose outcome is the osteotomy FEM.
    Study(PcaStudyArgs),
}

#[derive(clap::Args, Debug)]
pub struct PcaStudyArgs {
    #[arg(long, default_value_t = 48)]
    pub patients: usize,
    /// Icosphere level of the phantom patients.
    #[arg(long, default_value_t = 4)]
    pub level: usize,
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// The model's points: the phantom's 23 face landmarks, or seed 003's curvature feature template (29 points on nose and lips; patients where it is not found are left out).
    #[arg(long, value_enum, default_value_t = Features::Landmarks)]
    pub features: Features,
    /// The table (.md) and beside it report.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct PcaTrainArgs {
    /// A CSV with the columns pre,post: each row one patient's landmark files before and after (paths relative to it).
    #[arg(long)]
    pub pairs: PathBuf,
    /// Keep the fewest modes that explain this fraction of the variance.
    #[arg(long, default_value_t = DEFAULT_EXPLAINED)]
    pub explained: f64,
    /// The model (.json).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct PcaPredictArgs {
    /// The model (`masque pca train`).
    #[arg(long)]
    pub model: PathBuf,
    /// The patient's face before the treatment (any surface format).
    #[arg(long)]
    pub face: PathBuf,
    /// Its landmarks (.csv, .mrk.json, .fcsv, .pp), the model's set.
    #[arg(long)]
    pub landmarks: PathBuf,
    /// One shape parameter for every mode: β_i = t √λ_i, t in [−3, 3] (0: the mean displacement).
    #[arg(long, conflicts_with = "beta", allow_negative_numbers = true)]
    pub t: Option<f64>,
    /// One shape parameter per mode, in standard deviations (comma-separated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub beta: Option<Vec<f64>>,
    #[command(flatten)]
    pub deform: DeformArgs,
    /// The predicted face (any surface format).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the predicted landmarks (.csv, .mrk.json, .fcsv or .pp).
    #[arg(long)]
    pub landmarks_out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn pca(c: PcaCommand) -> anyhow::Result<()> {
    match c {
        PcaCommand::Train(a) => train(a),
        PcaCommand::Predict(a) => predict(a),
        PcaCommand::Study(a) => study(a),
    }
}

fn study(a: PcaStudyArgs) -> anyhow::Result<()> {
    use masque::treatment::{treatment_study, TreatmentOptions};
    if let Some(o) = &a.out {
        io::check_output(o, Output::Table)?;
    }
    let opts = TreatmentOptions {
        patients: a.patients,
        level: a.level,
        seed: a.seed,
        features: a.features,
        ..Default::default()
    };
    let quiet = a.json;
    let r = treatment_study(&opts, &|line| {
        if !quiet {
            eprintln!("{line}")
        }
    })?;
    if let Some(o) = &a.out {
        let report = super::prepare_output(o, None)?;
        io::write_text(o, &r.table())?;
        io::write_text(&report, &serde_json::to_string_pretty(&r)?)?;
    }
    if a.json {
        return super::print_json(&r);
    }
    print!("{}", r.table());
    println!("({} patients, {:.1} s)", r.rows.len(), r.seconds);
    Ok(())
}

fn train(a: PcaTrainArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Json)?;
    refuse_inputs(&a.out, &[Some(&a.pairs)])?;
    let pairs = read_pairs(&a.pairs)?;
    let model = Model::train(&pairs, a.explained).map_err(|e| e.in_file(&a.pairs))?;
    super::prepare_output(&a.out, None)?;
    model.save(&a.out)?;
    println!("{}: {}", a.out.display(), model.summary());
    Ok(())
}

fn predict(a: PcaPredictArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Surface)?;
    if let Some(l) = &a.landmarks_out {
        io::check_output(l, Output::Landmarks)?;
    }
    let inputs = [Some(&a.model), Some(&a.face), Some(&a.landmarks)];
    for out in std::iter::once(&a.out).chain(a.landmarks_out.as_ref()) {
        refuse_inputs(out, &inputs)?;
    }
    let shape = match (a.t, &a.beta) {
        (_, Some(b)) => Shape::PerMode(b.clone()),
        (t, None) => Shape::T(t.unwrap_or(0.0)),
    };
    let model = Model::load(&a.model)?;
    model.check_shape(&shape).map_err(|e| e.in_file(&a.model))?;
    let face = io::read_surface(&a.face)?;
    let landmarks = landmarks::read(&a.landmarks)?;
    let p = predict_face(&model, &face, &landmarks, &shape, &a.deform.options()).map_err(|e| {
        e.in_context(&format!(
            "{} with {}",
            a.face.display(),
            a.landmarks.display()
        ))
    })?;
    for w in &p.deformation.warnings {
        eprintln!("warning: {w}");
    }
    super::prepare_output(&a.out, None)?;
    io::write_surface(&a.out, &p.deformation.mesh)?;
    if let Some(l) = &a.landmarks_out {
        super::prepare_output(l, None)?;
        landmarks::write(l, &p.landmarks)?;
    }
    if a.json {
        return super::print_json(&p);
    }
    println!("{}: {}", a.out.display(), p.deformation.summary());
    Ok(())
}

/// An output that is one of the inputs is refused.
fn refuse_inputs(out: &Path, inputs: &[Option<&PathBuf>]) -> masque::Result<()> {
    match inputs
        .iter()
        .flatten()
        .find(|i| super::morph::same_file(i, out))
    {
        Some(input) => Err(masque::Error::input(format!(
            "{} is an input ({}): write the output elsewhere",
            out.display(),
            input.display()
        ))),
        None => Ok(()),
    }
}
