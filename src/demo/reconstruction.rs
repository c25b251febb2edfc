//! Demo stage "reconstruct" (seed 001 §4–5): the leave-one-out of the
//! demo's database (each subject's face predicted from its skull with the
//! others' templates, measured as Table 1), and one left-out skull
//! reconstructed at three body-mass indices.

use crate::craniofacial::cache::Cache;
use crate::craniofacial::loo::{leave_one_out, LooOptions, LooReport};
use crate::craniofacial::predict::{reconstruct, ReconstructOptions, Weighting};
use crate::craniofacial::skull::SkullOptions;
use crate::craniofacial::templates::TemplateOptions;
use crate::craniofacial::Members;
use crate::error::Result;
use crate::geometry::surface_distances;
use crate::report::{render_both, Field, RenderOptions};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct BmiCase {
    pub bmi: f64,
    /// D(prediction → true face), mm.
    pub predicted_to_true: f64,
    pub picture: String,
}

#[derive(Serialize)]
pub struct ReconstructionStage {
    pub loo: LooReport,
    /// The subject whose skull is reconstructed at three BMIs, its own BMI,
    /// and D between the predictions at the lowest and highest BMI.
    pub bmi_subject: String,
    pub bmi_of_subject: f64,
    pub bmi: Vec<BmiCase>,
    pub bmi_extremes_apart: f64,
    pub pictures: Vec<String>,
    pub seconds: f64,
}

pub fn reconstruction_stage(
    out: &Path,
    quick: bool,
    say: &(dyn Fn(String) + Sync),
) -> Result<ReconstructionStage> {
    let t0 = Instant::now();
    let members = Members::read(&out.join("phantom_db"))?;
    // --quick: a coarser grid and shorter descents, to stay within the
    // quick demo's minute (its figures are a check of the stage, not the study's).
    let (divisions, max_iterations) = if quick { (60.0, 30) } else { (150.0, 120) };
    let templates = TemplateOptions {
        divisions,
        max_iterations,
        ..Default::default()
    };
    let skull = SkullOptions {
        divisions,
        max_iterations,
        ..Default::default()
    };
    let opts = LooOptions {
        templates: templates.clone(),
        skull: skull.clone(),
        ..Default::default()
    };
    let dir = out.join("reconstruction");
    let cache = Cache::new(&dir.join("cache"))?;
    let (loo, maps) = leave_one_out(&members, &opts, &cache, &|l| say(format!("  {l}")))?;
    loo.write(&dir, &maps)?;
    let pictures = loo
        .folds
        .iter()
        .map(|f| {
            dir.join("folds")
                .join(format!("{}.png", f.subject))
                .display()
                .to_string()
        })
        .collect();
    // The second subject's skull, left out of the database, at three BMIs.
    let k = members.list[1].clone();
    let others = members.without(&k.id)?;
    let truth = crate::craniofacial::database::face_of(&k.read_mask()?).surface;
    let mut bmi = Vec::new();
    let mut faces = Vec::new();
    for b in [18.0, 25.0, 32.0] {
        say(format!("  {} at BMI {b}", k.id));
        let r = reconstruct(
            &others,
            &k.read_skull()?,
            &ReconstructOptions {
                templates: templates.clone(),
                skull: skull.clone(),
                weighting: Weighting::Bmi(b),
                ..Default::default()
            },
            &cache,
            &|_| {},
        )?;
        if b == 25.0 {
            // The face on its skull (right half cut away from the face).
            let (both, tone) = crate::craniofacial::predict::cutaway(
                &r.skull_in_reference_frame,
                &r.face_in_reference_frame,
            );
            let opts = RenderOptions {
                size: 400,
                ..Default::default()
            };
            render_both(&both, Some(Field::Tone(&tone)), &opts)?
                .write_png(&dir.join(format!("{}_overlay.png", k.id)))?;
        }
        let face = r.prediction.face;
        let d = surface_distances(&face, &truth, crate::craniofacial::loo::quadrature_h(&face))?;
        let picture = dir.join(format!("{}_bmi{b:.0}.png", k.id));
        render_both(
            &face,
            Some(Field::Point(&r.prediction.spread)),
            &RenderOptions {
                size: 400,
                ..Default::default()
            },
        )?
        .write_png(&picture)?;
        bmi.push(BmiCase {
            bmi: b,
            predicted_to_true: d.a_to_b.discrepancy,
            picture: picture.display().to_string(),
        });
        faces.push(face);
    }
    let apart = surface_distances(
        &faces[0],
        &faces[2],
        crate::craniofacial::loo::quadrature_h(&faces[0]),
    )?
    .a_to_b
    .discrepancy;
    Ok(ReconstructionStage {
        loo,
        bmi_subject: k.id.clone(),
        bmi_of_subject: k.bmi,
        bmi,
        bmi_extremes_apart: apart,
        pictures,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
