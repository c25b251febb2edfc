//! `masque mls` (seed 002: a reference face carried onto tissue-depth
//! dowels by MLS or RBF) and `masque depths` (a depth table from a database).

use masque::io::{self, landmarks, Output};
use masque::morph::dowel::{reconstruct, DowelOptions, Method};
use masque::morph::dowels::{depths_csv, parse_depths, read_depths, PHANTOM_DEPTHS};
use masque::morph::mls::WeightKind;
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum MethodArg {
    /// Rigid moving least squares (seed 002 eq. 12).
    #[value(alias = "mls-rigid")]
    Rigid,
    /// Affine moving least squares (eqs. 7–9).
    #[value(alias = "mls-affine")]
    Affine,
    /// The interpolating thin-plate spline (the seed's RBF baseline).
    Rbf,
}

impl MethodArg {
    pub fn method(self) -> Method {
        match self {
            MethodArg::Rigid => Method::MlsRigid,
            MethodArg::Affine => Method::MlsAffine,
            MethodArg::Rbf => Method::Rbf,
        }
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum WeightArg {
    /// Wendland's C2 (1 − x)⁴(4x + 1), x = r/R: smooth, compact.
    Wendland,
    /// The seed's printed (1 − x)⁴(1 + x): compact, a kink at each handle.
    Seed,
    /// 1/r² (Schaefer et al.): global, interpolates the dowel ends.
    InverseDistance,
}

#[derive(clap::Args, Debug)]
pub struct MlsArgs {
    /// The reference face (any surface format).
    #[arg(long)]
    pub reference: PathBuf,
    /// The reference face's feature points (CSV name,[surface,]x,y,z; rows with surface `face`, `skin` or none).
    #[arg(long)]
    pub ref_landmarks: PathBuf,
    /// The skull to reconstruct a face for (any surface format, same units as the depths).
    #[arg(long)]
    pub skull: PathBuf,
    /// Its landmarks (.csv, .mrk.json, .fcsv or .pp; points with surface `skull` or none), paired with the reference's by name.
    #[arg(long)]
    pub skull_landmarks: PathBuf,
    /// Tissue depths (CSV landmark,depth[,sd]); default: the phantom population's table.
    #[arg(long)]
    pub depths: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "rigid")]
    pub method: MethodArg,
    /// MLS weight (default wendland); not for rbf.
    #[arg(long, value_enum)]
    pub weight: Option<WeightArg>,
    /// MLS effect radius R, in the reference face's units; default adaptive: at each vertex 1.5 × its distance
    /// to its tenth-nearest feature point. Not for rbf or inverse-distance weights.
    #[arg(long)]
    pub radius: Option<f64>,
    /// The reconstructed face (any surface format).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the dowels' ends as landmarks (.csv, .mrk.json, .fcsv or .pp).
    #[arg(long)]
    pub dowels: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn mls(a: MlsArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Surface)?;
    if let Some(d) = &a.dowels {
        io::check_output(d, Output::Landmarks)?;
    }
    check_options(&a)?;
    let inputs = [
        Some(&a.reference),
        Some(&a.ref_landmarks),
        Some(&a.skull),
        Some(&a.skull_landmarks),
        a.depths.as_ref(),
    ];
    for out in std::iter::once(&a.out).chain(a.dowels.as_ref()) {
        if let Some(input) = inputs
            .iter()
            .flatten()
            .find(|i| super::morph::same_file(i, out))
        {
            return Err(masque::Error::input(format!(
                "{} is an input ({}): write the output elsewhere",
                out.display(),
                input.display()
            ))
            .into());
        }
    }
    let depths = match &a.depths {
        Some(p) => read_depths(p)?,
        None => {
            eprintln!(
                "note: no --depths: the phantom population's table (synthetic depths; give a published \
                 table for a real skull)"
            );
            parse_depths(PHANTOM_DEPTHS).map_err(masque::Error::input)?
        }
    };
    let face = io::read_surface(&a.reference)?;
    masque::geometry::TriangleIndex::new(&face).map_err(|e| e.in_file(&a.reference))?;
    let ref_landmarks = landmarks::read(&a.ref_landmarks)?;
    let skull = io::read_surface(&a.skull)?;
    masque::geometry::TriangleIndex::new(&skull).map_err(|e| e.in_file(&a.skull))?;
    let skull_landmarks = landmarks::read(&a.skull_landmarks)?;
    let opts = DowelOptions {
        method: a.method.method(),
        weight: match a.weight.unwrap_or(WeightArg::Wendland) {
            WeightArg::Wendland => WeightKind::Wendland,
            WeightArg::Seed => WeightKind::Seed,
            WeightArg::InverseDistance => WeightKind::InverseDistance,
        },
        radius: a.radius,
    };
    let r = reconstruct(
        &face,
        &ref_landmarks,
        &skull,
        &skull_landmarks,
        &depths,
        &opts,
    )?;
    if r.skull_inside_out {
        eprintln!(
            "note: {}'s triangles face inwards: its normals were turned outwards for the dowels",
            a.skull.display()
        );
    }
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    super::prepare_output(&a.out, None)?;
    io::write_surface(&a.out, &r.face)?;
    if let Some(path) = &a.dowels {
        super::prepare_output(path, None)?;
        let ends: Vec<landmarks::Landmark> = r
            .dowels
            .iter()
            .map(|d| landmarks::Landmark {
                name: d.landmark.clone(),
                surface: Some("dowel".into()),
                point: d.end,
            })
            .collect();
        landmarks::write(path, &ends)?;
    }
    if a.json {
        return super::print_json(&r);
    }
    println!("{}: {}", a.out.display(), r.summary());
    Ok(())
}

/// Options that do nothing with the method asked for are refused.
fn check_options(a: &MlsArgs) -> masque::Result<()> {
    let rbf = matches!(a.method, MethodArg::Rbf);
    if rbf && (a.weight.is_some() || a.radius.is_some()) {
        return Err(masque::Error::input(
            "--weight and --radius are MLS options: the rbf method (a thin-plate spline) has neither",
        ));
    }
    if matches!(a.weight, Some(WeightArg::InverseDistance)) && a.radius.is_some() {
        return Err(masque::Error::input(
            "--radius is the compact weights' support: inverse-distance weights (1/r²) have none",
        ));
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct DepthsArgs {
    /// A database (the folder or its db.toml) whose subjects have skull and face landmarks.
    #[arg(long)]
    pub db: PathBuf,
    /// The table (CSV landmark,depth,sd).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn depths(a: DepthsArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Csv)?;
    let members = masque::craniofacial::Members::read(&a.db)?;
    let table = masque::morph::dowel::database_depths(&members)?;
    super::prepare_output(&a.out, None)?;
    io::write_text(&a.out, &depths_csv(&table))?;
    let n = members.list.len();
    println!(
        "{}: {} landmarks, {n} subjects",
        a.out.display(),
        table.len()
    );
    for d in table.iter().filter(|d| d.n.is_some_and(|k| k < n)) {
        eprintln!(
            "warning: {} measured on {} of the {n} subjects (the others lack the skull landmark, or its normal misses the skin)",
            d.landmark,
            d.n.unwrap_or(0)
        );
    }
    Ok(())
}
