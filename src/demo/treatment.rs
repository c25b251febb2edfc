//! Demo stage "treatment" (seed 003): the phantom treatment study — PCA +
//! Laplacian prediction of the face after a mandibular opening, against
//! FEM prediction from the true plan — on a few patients, and the first
//! patient's predicted faces coloured by their deviation from the truth.

use crate::error::Result;
use crate::morph::features::{feature_template, picture as features_picture, TemplateOptions};
use crate::report::{render_both, Field, RenderOptions};
use crate::treatment::{treatment_study, MethodSummary, TreatmentOptions};
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
pub struct TreatmentStage {
    pub patients: usize,
    pub fem: MethodSummary,
    pub pca_mean: MethodSummary,
    pub pca_best: MethodSummary,
    pub pca_fitted: MethodSummary,
    /// The study's table (markdown).
    pub table: String,
    pub pictures: Vec<String>,
    pub seconds: f64,
}

/// `patients` phantom patients in groups of three.
pub fn treatment_stage(
    out: &Path,
    patients: usize,
    say: &(dyn Fn(String) + Sync),
) -> Result<TreatmentStage> {
    let opts = TreatmentOptions {
        patients,
        ..Default::default()
    };
    let r = treatment_study(&opts, &|l| say(format!("  {l}")))?;
    let dir = out.join("treatment");
    std::fs::create_dir_all(&dir).map_err(|e| crate::error::Error::io(&dir, e))?;
    let mut pictures = Vec::new();
    if let Some(e) = &r.example {
        for (what, face) in [("fem", &e.fem), ("pca", &e.pca)] {
            let signed: Vec<f64> = face
                .data
                .point("deviation")
                .map(|a| (0..a.values.len()).map(|i| a.values.get_f64(i)).collect())
                .unwrap_or_default();
            let vtp = dir.join(format!("{}_{what}.vtp", e.id));
            crate::io::write_surface(&vtp, face)?;
            let png = dir.join(format!("{}_{what}.png", e.id));
            render_both(
                face,
                Some(Field::Point(&signed)),
                &RenderOptions {
                    size: 400,
                    range: Some((-2.0, 2.0)),
                    ..Default::default()
                },
            )?
            .write_png(&png)?;
            pictures.push(png.display().to_string());
        }
        crate::io::write_surface(&dir.join(format!("{}_truth.vtp", e.id)), &e.truth)?;
        // Seed 003's curvature feature template on the same face (its lips
        // closed), beside the landmarks the study's model is made of.
        let closed = crate::mesh::topology::close_slits(&e.before);
        let opts = TemplateOptions::default();
        match feature_template(&closed, &opts) {
            Ok(t) => {
                let png = dir.join(format!("{}_features.png", e.id));
                features_picture(&closed, &t, &opts.frame)?.write_png(&png)?;
                crate::io::landmarks::write_csv(
                    &dir.join(format!("{}_features.csv", e.id)),
                    &t.points,
                )?;
                pictures.push(png.display().to_string());
            }
            Err(err) => say(format!("  {}: no feature template ({err})", e.id)),
        }
    }
    crate::io::write_text(&dir.join("study.md"), &r.table())?;
    Ok(TreatmentStage {
        patients: r.rows.len(),
        fem: r.fem,
        pca_mean: r.pca_mean,
        pca_best: r.pca_best,
        pca_fitted: r.pca_fitted,
        table: r.table(),
        pictures,
        seconds: r.seconds,
    })
}
