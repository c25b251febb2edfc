//! Demo stage "eface" (seed 000): the reference mask (S00) made specific to
//! the next subject by the eFace-template method, scored beside its
//! baselines on the same pair (the full four-way table over ten patients is
//! `masque eface-compare`), with a picture of the result's skin coloured by
//! its distance to the patient's.

use crate::error::Result;
use crate::morph::compare::{run_method, table, Method, Row, Subject};
use crate::morph::eface::{eface, EfaceOptions, TemplateSurfaces};
use crate::morph::score::{point_distances, score};
use crate::phantom::Database;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct EfaceStage {
    pub template: String,
    pub patient: String,
    pub tets: usize,
    /// Surface samples of the volume spline at 3 mm.
    pub samples: usize,
    pub rows: Vec<Row>,
    /// `rows` as a markdown table.
    pub table: String,
    pub mesh: String,
    pub picture: String,
    pub seconds: f64,
}

pub fn eface_stage(
    out: &Path,
    db: &Database,
    quick: bool,
    say: &(dyn Fn(String) + Sync),
) -> Result<EfaceStage> {
    let t0 = Instant::now();
    let (a, b) = (&db.subject[0].id, &db.subject[1].id);
    let (t, p) = (Subject::load(db, a)?, Subject::load(db, b)?);
    let patient = p.patient();
    let opts = EfaceOptions::default();
    say(format!("  {a} → {b}: eface"));
    let clock = Instant::now();
    let (moved, report) = eface(&t.mask, &t.landmarks, &patient, &opts)?;
    let mut rows = vec![Row {
        method: Method::Eface,
        patient: b.clone(),
        seconds: clock.elapsed().as_secs_f64(),
        scores: score(&t.mask, &moved, &t.landmarks, &patient, Some(&p.mask))?,
    }];
    let baselines: &[Method] = if quick {
        &[Method::Lbt]
    } else {
        &[Method::Mm, Method::Lbt, Method::Lbt10]
    };
    for &m in baselines {
        say(format!("  {a} → {b}: {}", m.name()));
        rows.push(run_method(m, &t, &p, b, &opts)?);
    }
    let methods: Vec<Method> = rows.iter().map(|r| r.method).collect();
    let mesh = out.join(format!("eface_{a}_to_{b}.vtu"));
    crate::io::write_tet_mesh(&mesh, &moved)?;
    let picture = out.join(format!("eface_{a}_to_{b}.png"));
    skin_picture(&t.mask, &moved, &p, &picture)?;
    Ok(EfaceStage {
        template: a.clone(),
        patient: b.clone(),
        tets: t.mask.tets.len(),
        samples: report.samples.count,
        table: table(&rows, &methods),
        rows,
        mesh: mesh.display().to_string(),
        picture: picture.display().to_string(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The result's skin (the template's face and ears, moved), coloured by
/// each vertex's distance to the patient's skin, 0–1 mm.
fn skin_picture(
    template: &crate::mesh::TetMesh,
    moved: &crate::mesh::TetMesh,
    patient: &Subject,
    path: &Path,
) -> Result<()> {
    let skin = TemplateSurfaces::of(template)?.skin;
    let mut surface = skin.surface.clone();
    surface.vertices = skin.to_volume.iter().map(|&v| moved.vertices[v]).collect();
    let d = point_distances(&surface.vertices, &patient.skin)?;
    crate::report::render_both(
        &surface,
        Some(crate::report::Field::Point(&d)),
        &crate::report::RenderOptions {
            size: 400,
            range: Some((0.0, 1.0)),
            ..Default::default()
        },
    )?
    .write_png(path)
}
