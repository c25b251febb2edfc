//! Seed 000 Fig. 6: how the volume spline's sample resolution (the side of
//! the cells the registered surfaces are sampled in, 1–5 mm) trades
//! registration error and element quality against time. The surfaces are
//! registered once (steps 1–5); step 6 runs at each resolution and each
//! result is scored as [`super::compare`] scores a method.

use super::eface::{register_surfaces, volume_spline, EfaceOptions, Patient, TemplateSurfaces};
use super::score::{score, Scores};
use crate::error::Result;
use crate::io::landmarks::Landmark;
use crate::mesh::TetMesh;

/// Step 6 at one resolution.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResolutionRow {
    /// Cell side (mm).
    pub resolution: f64,
    /// Surface samples the spline was fitted to (0 when refused).
    pub samples: usize,
    /// Seconds of step 6 (sampling, fit, evaluation at every node).
    pub seconds: f64,
    /// The scores of the result, or why this resolution was refused (too
    /// many samples for a dense spline, or too many inverted tets).
    pub scores: Option<Scores>,
    pub refused: Option<String>,
}

/// The rows, and the template surfaces' mean edge (mm): resolutions below
/// it sample every vertex, so their rows agree.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResolutionStudy {
    pub mean_edge: f64,
    pub rows: Vec<ResolutionRow>,
}

/// The study: the surfaces registered once, then step 6 and its scores at
/// each of `resolutions` (mm); `patient_mask`, when given, adds the muscles'
/// recall and precision. A resolution whose step 6 is refused gives a row
/// saying why; the study fails only when the registration does.
pub fn resolution_study(
    template: &TetMesh,
    template_landmarks: &[Landmark],
    patient: &Patient,
    patient_mask: Option<&TetMesh>,
    resolutions: &[f64],
    opts: &EfaceOptions,
    say: &(dyn Fn(String) + Sync),
) -> Result<ResolutionStudy> {
    let surfaces = TemplateSurfaces::of(template)?;
    let mean_edge = 0.5
        * (surfaces.skin.surface.mean_edge_length() + surfaces.skull.surface.mean_edge_length());
    say("  steps 1–5: landmark spline and dense registration".into());
    let registered = register_surfaces(&surfaces, template_landmarks, patient, opts)?;
    let mut rows = Vec::new();
    for &h in resolutions {
        say(format!("  step 6 at {h} mm"));
        rows.push(
            match volume_spline(template, &surfaces, &registered, h, opts) {
                Ok(v) => ResolutionRow {
                    resolution: h,
                    samples: v.samples.count,
                    seconds: v.seconds,
                    scores: Some(score(
                        template,
                        &v.mesh,
                        template_landmarks,
                        patient,
                        patient_mask,
                    )?),
                    refused: None,
                },
                Err(e) => ResolutionRow {
                    resolution: h,
                    samples: 0,
                    seconds: 0.0,
                    scores: None,
                    refused: Some(e.to_string()),
                },
            },
        );
    }
    Ok(ResolutionStudy { mean_edge, rows })
}

/// The study as a markdown table (refused rows say why).
pub fn table(study: &ResolutionStudy) -> String {
    let mut out = format!(
        "Template surfaces' mean edge: {:.2} mm (resolutions well below it sample nearly every vertex).\n\n",
        study.mean_edge
    );
    out += concat!(
        "| resolution (mm) | samples | RE skin (mm) | RE skull (mm) | CE (mm) | mean SJ | min SJ | shape | invalid (%) | recall | precision | seconds |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &study.rows {
        let Some(s) = &r.scores else {
            out += &format!(
                "| {} | — | refused: {} |||||||||\n",
                r.resolution,
                r.refused.as_deref().unwrap_or("").replace('|', "/")
            );
            continue;
        };
        let opt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
        out += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {} | {:.1} |\n",
            r.resolution,
            r.samples,
            s.skin.rms,
            s.skull.rms,
            s.landmarks.rms,
            s.quality.mean_scaled_jacobian,
            s.quality.min_scaled_jacobian,
            s.quality.mean_shape,
            s.quality.inverted_percent,
            opt(s.mean_recall),
            opt(s.mean_precision),
            r.seconds,
        );
    }
    out
}

/// The rows as CSV (a refused row: its resolution and why).
pub fn csv(study: &ResolutionStudy) -> String {
    let mut out = String::from(
        "resolution_mm,samples,re_skin_mm,re_skull_mm,ce_mm,mean_sj,min_sj,mean_shape,invalid_percent,recall,precision,seconds,refused\n",
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for r in &study.rows {
        let why = r.refused.as_deref().unwrap_or("").replace(['"', '\n'], " ");
        out += &match &r.scores {
            Some(s) => format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},\n",
                r.resolution,
                r.samples,
                s.skin.rms,
                s.skull.rms,
                s.landmarks.rms,
                s.quality.mean_scaled_jacobian,
                s.quality.min_scaled_jacobian,
                s.quality.mean_shape,
                s.quality.inverted_percent,
                opt(s.mean_recall),
                opt(s.mean_precision),
                r.seconds
            ),
            None => format!("{},,,,,,,,,,,,\"{why}\"\n", r.resolution),
        };
    }
    out
}
