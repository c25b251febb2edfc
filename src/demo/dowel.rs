//! Demo stage "dowels" (seed 002): the leave-one-out of the dowel
//! reconstruction (MLS rigid, MLS affine, RBF) on the demo's database,
//! beside the FEM reconstruction's from the "reconstruct" stage on the same
//! folds and metric, and the first fold's faces coloured by their distance
//! to the true face.

use crate::craniofacial::loo::{LooReport, Stat};
use crate::craniofacial::Members;
use crate::error::Result;
use crate::geometry::TriangleIndex;
use crate::morph::dowel::{dowel_loo, DowelLoo, DowelOptions, Method};
use crate::report::{render_both, Field, RenderOptions};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct DowelStage {
    pub loo: DowelLoo,
    /// The FEM reconstruction's D(predicted → true) on the same folds.
    pub fem: Vec<f64>,
    /// Mean and max of each method's D, FEM first, as a markdown table.
    pub table: String,
    pub pictures: Vec<String>,
    /// The first fold's scanned skull repaired (seed 002 §3.2.1).
    pub holes: HoleStage,
    pub seconds: f64,
}

/// The holes of a phantom's scanned skull filled by the implicit method,
/// each patch measured against the clean skull.
#[derive(Serialize)]
pub struct HoleStage {
    pub subject: String,
    pub found: usize,
    pub filled: usize,
    /// Per filled hole: rim edges, mean and max distance to the clean skull (mm).
    pub patches: Vec<(usize, f64, f64)>,
    pub picture: String,
}

pub fn dowel_stage(
    out: &Path,
    fem: &LooReport,
    say: &(dyn Fn(String) + Sync),
) -> Result<DowelStage> {
    let t0 = Instant::now();
    let members = Members::read(&out.join("phantom_db"))?;
    let reference = &fem.reference;
    let loo = dowel_loo(
        &members,
        reference,
        None,
        &Method::ALL,
        &DowelOptions::default(),
        &|l| say(format!("  {l}")),
    )?;
    let fem_d: Vec<f64> = loo
        .folds
        .iter()
        .map(|f| {
            fem.folds
                .iter()
                .find(|x| x.subject == f.subject)
                .map_or(f64::NAN, |x| x.predicted_to_true)
        })
        .collect();
    if let Some(f) = loo.folds.iter().zip(&fem_d).find(|x| x.1.is_nan()) {
        return Err(crate::error::Error::Numerical(format!(
            "the FEM leave-one-out has no fold {}: the two studies must share their folds",
            f.0.subject
        )));
    }
    let dir = out.join("dowels");
    std::fs::create_dir_all(&dir).map_err(|e| crate::error::Error::io(&dir, e))?;
    let first = &loo.folds[0].subject;
    let truth = TriangleIndex::new(
        &crate::craniofacial::database::face_of(&members.get(first)?.read_mask()?).surface,
    )?;
    let mut pictures = Vec::new();
    for (m, face) in loo.methods.iter().zip(&loo.first_fold_faces) {
        let d: Vec<f64> = face
            .vertices
            .iter()
            .map(|p| truth.closest_point(p).distance)
            .collect();
        let picture = dir.join(format!("{first}_{}.png", m.name()));
        render_both(
            face,
            Some(Field::Point(&d)),
            &RenderOptions {
                size: 400,
                range: Some((0.0, 3.0)),
                ..Default::default()
            },
        )?
        .write_png(&picture)?;
        pictures.push(picture.display().to_string());
    }
    let holes = hole_stage(members.get(first)?, &dir)?;
    Ok(DowelStage {
        holes,
        table: table(&loo, &fem_d),
        fem: fem_d,
        loo,
        pictures,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn hole_stage(member: &crate::craniofacial::database::Member, dir: &Path) -> Result<HoleStage> {
    use crate::morph::holes::{fill_holes, patch_errors, HoleOptions, PATCH_ARRAY};
    let scan_path = member.skull.with_file_name("skull_scan.stl");
    let scan = crate::io::read_surface(&scan_path)?;
    let filled = fill_holes(
        &scan,
        &HoleOptions::default(),
        &scan_path.display().to_string(),
    )?;
    let truth = TriangleIndex::new(&member.read_skull()?)?;
    let patches = patch_errors(&filled, &truth, "the clean skull")?
        .iter()
        .zip(&filled.holes)
        .filter_map(|(e, h)| e.map(|e| (h.rim_edges, e.mean, e.hausdorff)))
        .collect();
    let labels: Vec<f64> = match filled.mesh.data.cell(PATCH_ARRAY) {
        Some(a) => a.magnitudes(),
        None => vec![0.0; filled.mesh.triangles.len()],
    };
    let picture = dir.join(format!("{}_skull_holes.png", member.id));
    render_both(
        &filled.mesh,
        Some(Field::Cell(&labels)),
        &RenderOptions {
            size: 400,
            units: "patch".into(),
            ..Default::default()
        },
    )?
    .write_png(&picture)?;
    crate::io::write_surface(
        &dir.join(format!("{}_skull_filled.vtp", member.id)),
        &filled.mesh,
    )?;
    Ok(HoleStage {
        subject: member.id.clone(),
        found: filled.holes.len(),
        filled: filled.filled(),
        patches,
        picture: picture.display().to_string(),
    })
}

/// Mean and max of D(predicted → true) per method over the folds, FEM first.
fn table(loo: &DowelLoo, fem: &[f64]) -> String {
    let mut s = String::from("| D(predicted → true), mm | FEM transport |");
    for m in &loo.methods {
        s += &format!(" {} |", m.name());
    }
    s += &format!("\n|---|---|{}\n", "---|".repeat(loo.methods.len()));
    let cols: Vec<Stat> = std::iter::once(Stat::of(fem))
        .chain(loo.summary.iter().copied())
        .collect();
    for (label, get) in [
        ("mean", (|x: &Stat| x.mean) as fn(&Stat) -> f64),
        ("max", |x: &Stat| x.max),
    ] {
        s += &format!("| {label} over {} folds |", loo.folds.len());
        for c in &cols {
            s += &format!(" {:.3} |", get(c));
        }
        s += "\n";
    }
    s
}
