//! `masque demo`: the main job on embedded data (no input files needed).
//! Every stage of masque on the phantom database it generates, each a
//! function that computes its figures and returns them as a report struct;
//! [`run`] runs them all and writes `report.json` and `report.md`.
//!
//! Stages: [`phantom`] (the database), [`wrap`] (seed 001 §2),
//! [`matching`] (seed 001 §3), [`reconstruction`] (seed 001 §4–5: the
//! leave-one-out and a face at three BMIs), [`osteotomy`] (Le Fort I),
//! [`eface`] (seed 000's template morphing and its baselines), [`dowel`]
//! (seed 002's dowel reconstruction against the FEM one),
//! [`fem`] (analytic answers), [`geometry`] (distances, signed distance, ICP).

pub mod dowel;
pub mod eface;
pub mod fem;
pub mod geometry;
pub mod markdown;
pub mod matching;
pub mod osteotomy;
pub mod phantom;
pub mod reconstruction;
pub mod treatment;
pub mod wrap;

use crate::error::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// Patients of the treatment stage (quick, full).
pub const TREATMENT_QUICK: usize = 6;
pub const TREATMENT_FULL: usize = 12;

/// Every stage's figures (`report.json`).
#[derive(Serialize)]
pub struct Report {
    pub phantom: phantom::PhantomStage,
    pub wrap: wrap::WrapStage,
    pub matching: matching::MatchStage,
    pub reconstruction: reconstruction::ReconstructionStage,
    pub osteotomy: osteotomy::OsteotomyStage,
    pub eface: eface::EfaceStage,
    pub dowel: dowel::DowelStage,
    pub treatment: treatment::TreatmentStage,
    pub fem: fem::FemStage,
    pub geometry: geometry::GeometryStage,
}

/// Run every stage into `out` (created): `quick` for the smaller, faster
/// run (3 coarser subjects). `say` gets a line as each stage starts and
/// progress within it. Writes `report.json` and `report.md` there.
pub fn run(out: &Path, quick: bool, say: &(dyn Fn(String) + Sync)) -> Result<Report> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    say("[phantom] generating the subject database".into());
    let phantom = phantom::phantom_stage(out, quick, say)?;
    let db = crate::phantom::Database::read(&out.join("phantom_db"))?;
    say("[wrap] sphere wrapping of the scanned phantom skulls".into());
    let wrap = wrap::wrap_stage(out, &db, quick, say)?;
    say(
        "[match] elastic shape matching of the reference skull and mask onto the next subject"
            .into(),
    );
    let matching = matching::match_stage(out, &db, quick, say)?;
    say(
        "[reconstruct] leave-one-out face reconstruction (templates, skull matching, transport)"
            .into(),
    );
    let reconstruction = reconstruction::reconstruction_stage(out, quick, say)?;
    say("[osteotomy] Le Fort I advancement of the reference subject's maxilla".into());
    let osteotomy = osteotomy::osteotomy_stage(out, &db, say)?;
    say("[eface] the eFace-template method (seed 000) and its baselines, S00 onto S01".into());
    let eface = eface::eface_stage(out, &db, quick, say)?;
    say(
        "[dowels] seed 002: the leave-one-out by tissue-depth dowels (MLS, RBF) beside the FEM one"
            .into(),
    );
    let dowel = dowel::dowel_stage(out, &reconstruction.loo, say)?;
    say(
        "[treatment] seed 003: PCA + Laplacian against FEM on phantom patients after a mandibular opening"
            .into(),
    );
    let treatment = treatment::treatment_stage(
        out,
        if quick {
            TREATMENT_QUICK
        } else {
            TREATMENT_FULL
        },
        say,
    )?;
    say("[fem] patch test, manufactured solution, Lamé thick sphere".into());
    let fem = fem::fem_stage(out, quick)?;
    say("[geometry] sphere distances, mask signed distance grid, ICP".into());
    let geometry = geometry::geometry_stage(out)?;
    let report = Report {
        phantom,
        wrap,
        matching,
        reconstruction,
        osteotomy,
        eface,
        dowel,
        treatment,
        fem,
        geometry,
    };
    crate::io::write_text(&out.join("report.json"), &report.json()?)?;
    crate::io::write_text(&out.join("report.md"), &markdown::report(&report, out))?;
    Ok(report)
}

impl Report {
    /// The report as pretty JSON.
    pub fn json(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::Numerical(e.to_string()))
    }
}
