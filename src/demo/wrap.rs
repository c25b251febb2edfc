//! Demo stage "wrap" (seed 001 §2): wrap the scanned phantom skulls and
//! compare each wrap with the subject's clean skull.

use crate::error::Result;
use crate::phantom::{Database, SubjectParams, WrapEvaluation};
use crate::wrap::{self, WrapOptions};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct WrapCase {
    pub subject: String,
    pub resolution: usize,
    pub gamma_vertices: usize,
    pub shell_tets: usize,
    pub iterations: usize,
    pub stop_reason: String,
    pub clamped_fraction: f64,
    pub stopped_fraction: f64,
    /// d_H(Γ_k, T_S) (vertex-based, symmetric) never rose from one iteration to the next …
    pub hausdorff_non_increasing: bool,
    /// … the largest rise if it did (input units, mm).
    pub hausdorff_largest_rise: f64,
    pub hausdorff_first: f64,
    pub hausdorff_last: f64,
    /// Against the clean skull (mm).
    pub clean: WrapEvaluation,
    pub seconds: f64,
    pub surface: String,
    pub picture: String,
}

impl WrapCase {
    /// "yes", or "no (largest rise …)".
    pub fn monotone_text(&self) -> String {
        if self.hausdorff_non_increasing {
            "yes".to_string()
        } else {
            format!("no (largest rise {:.3})", self.hausdorff_largest_rise)
        }
    }

    /// Each pocket with its own Hausdorff distance (mm).
    pub fn regions_text(&self) -> String {
        self.clean
            .regions
            .iter()
            .map(|g| format!("{}: {:.1} mm", g.region, g.hausdorff))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

#[derive(Serialize)]
pub struct WrapStage {
    pub cases: Vec<WrapCase>,
    pub seconds: f64,
}

pub fn wrap_stage(
    out: &Path,
    db: &Database,
    quick: bool,
    say: &(dyn Fn(String) + Sync),
) -> Result<WrapStage> {
    use crate::report::{render_both, RenderOptions};
    let t0 = Instant::now();
    let (count, resolution) = if quick { (1, 3) } else { (3, 5) };
    let params: Vec<SubjectParams> = crate::phantom::subject_params(db.subject.len(), db.seed);
    let mut cases = Vec::new();
    for (s, p) in db.subject.iter().zip(&params).take(count) {
        let ts = crate::io::read_surface(&db.path(&s.skull_scan))?;
        let clean = crate::io::read_surface(&db.path(&s.skull))?;
        let opts = WrapOptions {
            resolution,
            ..Default::default()
        };
        let w = wrap::wrap(&ts, &opts, &|it, _| {
            if it.iteration % 10 == 0 {
                say(format!(
                    "  {}: iteration {}, {:.1} % clamped",
                    s.id,
                    it.iteration,
                    100.0 * it.clamped_fraction
                ))
            }
        })?;
        let r = &w.report;
        let eval = crate::phantom::evaluate_wrap(p, &w.surface, &w.clamped, &clean, 1.0)?;
        let rises = r
            .history
            .windows(2)
            .map(|h| h[1].hausdorff - h[0].hausdorff)
            .fold(0.0, f64::max);
        let surface = out.join(format!("wrap_{}.vtp", s.id));
        let mut labelled = w.labelled_surface();
        // Distance to the clean skull at each vertex of the wrap, for the picture.
        let index = crate::geometry::TriangleIndex::new(&clean)?;
        let err: Vec<f64> = w
            .surface
            .vertices
            .iter()
            .map(|v| index.closest_point(v).distance)
            .collect();
        labelled.data.set_point(crate::mesh::DataArray::scalars(
            "distance_to_clean_mm",
            err.clone(),
        ));
        crate::io::write_surface(&surface, &labelled)?;
        let picture = out.join(format!("wrap_{}.png", s.id));
        render_both(
            &w.surface,
            Some(crate::report::Field::Point(&err)),
            &RenderOptions {
                size: 400,
                range: Some((0.0, 4.0)),
                units: "mm".into(),
                ..Default::default()
            },
        )?
        .write_png(&picture)?;
        cases.push(WrapCase {
            subject: s.id.clone(),
            resolution,
            gamma_vertices: r.gamma_vertices,
            shell_tets: r.shell_tets,
            iterations: r.iterations,
            stop_reason: r.stop_reason.clone(),
            clamped_fraction: r.clamped_fraction,
            stopped_fraction: r.stopped_fraction,
            hausdorff_non_increasing: rises <= 0.0,
            hausdorff_largest_rise: rises,
            hausdorff_first: r.history.first().map_or(f64::NAN, |h| h.hausdorff),
            hausdorff_last: r.history.last().map_or(f64::NAN, |h| h.hausdorff),
            clean: eval,
            seconds: r.seconds,
            surface: surface.display().to_string(),
            picture: picture.display().to_string(),
        });
    }
    Ok(WrapStage {
        cases,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
