//! Subcommands of the `masque` binary.

mod convert;
mod craniofacial;
mod demo;
mod features;
mod generate;
mod geometry;
mod holes;
mod info;
mod laplacian;
mod matching;
mod mls;
mod morph;
mod osteotomy;
mod phantom;
mod render;
mod solve;
mod wrap;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "masque",
    version,
    about = "Linear-elastic FEM for craniofacial soft tissue"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Counts, bounds, components, watertightness, orientation and tet quality of a mesh file.
    Info(info::Args),
    /// Convert a mesh between formats (chosen by the extensions).
    Convert(convert::Args),
    /// Solve a linear-elasticity problem described in TOML on a tet mesh.
    Solve(solve::Args),
    /// Generate a test mesh: a box or a spherical shell of tets.
    Generate(generate::Args),
    /// Signed distance (negative inside) of a surface or a mask domain, sampled on a grid (.vti).
    Sdf(geometry::SdfArgs),
    /// Distances between two surfaces: the discrepancy D, mean, Hausdorff both ways.
    Distance(geometry::DistanceArgs),
    /// Rigid or similarity alignment (point-to-plane ICP) of one surface onto another.
    Align(geometry::AlignArgs),
    /// Seed 002: a reference face carried onto tissue-depth dowels on a skull by rigid or affine moving least squares, or RBF.
    Mls(mls::MlsArgs),
    /// Seed 002 §3.2.1: fill the holes of a skull surface (implicit surface or advancing layers), report them.
    Holes(holes::HolesArgs),
    /// A tissue-depth table (landmark, mean, SD along the skull normals) from a database's subjects.
    Depths(mls::DepthsArgs),
    /// Seed 003 §2.3: the curvature feature template (29 points from the nose to below the lower lip) of a face.
    Features(features::FeaturesArgs),
    /// Seed 003 eqs. 12–26: deform a surface by handles moved to targets (Laplacian coordinates kept), a region held.
    Laplacian(laplacian::LaplacianArgs),
    /// Seed 003 §2.4: a PCA model of landmark displacements after a treatment (train), and a face predicted with it (predict).
    #[command(subcommand)]
    Pca(laplacian::PcaCommand),
    /// Thin-plate spline warp of a surface or tet mesh by named landmarks (seed 000 eqs. 1–3), smoothed by γ.
    Tps(morph::TpsArgs),
    /// The eFace-template method (seed 000): landmark spline, dense surface registration, volume spline of a template mesh onto a patient.
    Eface(morph::EfaceArgs),
    /// eFace, its baselines (LbT, M-M) and elastic matching from one template onto phantom patients, in one table.
    EfaceCompare(morph::EfaceCompareArgs),
    /// Seed 000 Fig. 6: eFace's volume spline at several sample resolutions, scored.
    EfaceResolution(morph::EfaceResolutionArgs),
    /// Element quality of a tet mesh (seed 000's metrics): scaled Jacobian, shape, inverted elements.
    Quality(morph::QualityArgs),
    /// Render a surface or a tet mesh's boundary to PNG (front, side or both), optionally coloured by a field.
    Render(render::Args),
    /// Generate a database of synthetic craniofacial subjects (skull, scanned skull, face, mask, skull volume, landmarks).
    Phantom(phantom::Args),
    /// Sphere wrapping (seed 001 §2): deflate a spherical shell onto a defective skull scan, giving a closed surface.
    Wrap(wrap::Args),
    /// Elastic shape matching (seed 001 §3): deform a template tet mesh onto a target given by its surface(s).
    Match(matching::Args),
    /// Osteotomy soft-tissue prediction: move bone segments of a mask by a plan (TOML), solve, predict the skin.
    Osteotomy(osteotomy::Args),
    /// Craniofacial templates (seed 001 §4): the reference mask matched onto every subject of a database.
    Templates(craniofacial::TemplatesArgs),
    /// A convex combination of templates: a new shape (I + Σ α_i u_i)(M0).
    Average(craniofacial::AverageArgs),
    /// Predict a face from a skull: skull matching, each template's elastic transport, their mean.
    Reconstruct(craniofacial::ReconstructArgs),
    /// Leave-one-out validation (seed 001 §5, Table 1) of the reconstruction on a database.
    Loo(craniofacial::LooArgs),
    /// The main job on embedded data: every stage of masque, with its figures.
    Demo(demo::Args),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Solve(a) => solve::run(a),
        Command::Generate(a) => generate::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Templates(a) => craniofacial::templates(a),
        Command::Average(a) => craniofacial::average_cmd(a),
        Command::Reconstruct(a) => craniofacial::reconstruct_cmd(a),
        Command::Loo(a) => craniofacial::loo_cmd(a),
        Command::Phantom(a) => phantom::run(a),
        Command::Wrap(a) => wrap::run(a),
        Command::Match(a) => matching::run(a),
        Command::Osteotomy(a) => osteotomy::run(a),
        Command::Render(a) => render::run(a),
        Command::Sdf(a) => geometry::sdf(a),
        Command::Distance(a) => geometry::distance_cmd(a),
        Command::Align(a) => geometry::align_cmd(a),
        Command::Tps(a) => morph::tps(a),
        Command::Mls(a) => mls::mls(a),
        Command::Depths(a) => mls::depths(a),
        Command::Holes(a) => holes::holes(a),
        Command::Features(a) => features::features(a),
        Command::Laplacian(a) => laplacian::laplacian(a),
        Command::Pca(c) => laplacian::pca(c),
        Command::Eface(a) => morph::eface(a),
        Command::EfaceCompare(a) => morph::eface_compare(a),
        Command::EfaceResolution(a) => morph::eface_resolution(a),
        Command::Quality(a) => morph::quality(a),
    }
}

/// 2 for bad input or usage, 1 for other failures.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    match e.downcast_ref::<masque::Error>() {
        Some(me) if me.is_input_error() => 2,
        Some(_) => 1,
        None => 1,
    }
}

/// Create the folder of `out` and give the report's path: `report`, or
/// `<out>.report.json` beside the output.
pub(crate) fn prepare_output(
    out: &std::path::Path,
    report: Option<&std::path::Path>,
) -> anyhow::Result<std::path::PathBuf> {
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| masque::Error::io(parent, e))?;
    }
    Ok(report
        .map(|r| r.to_path_buf())
        .unwrap_or_else(|| masque::io::side_file(out, "report.json")))
}

/// Print a serialisable value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(v: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

/// Say on stderr that a run replaced an earlier run's outputs in `dir`.
pub fn say_replaced(dir: &std::path::Path, replaced: bool) {
    if replaced {
        eprintln!(
            "note: {} held an earlier run's outputs: replaced",
            dir.display()
        );
    }
}
