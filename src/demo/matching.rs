//! Demo stage "match" (seed 001 §3): the reference skull volume (S00) onto
//! the next subject's skull, and the reference mask onto the next mask
//! (ears and neck rim left out of the load, seed remark 3.1).

use crate::error::Result;
use crate::geometry::{Domain, SignMethod, SignedDistance};
use crate::matching::{match_on_grid, GridMatch, GridSpacing, MatchOptions, Reach};
use crate::mesh::labels;
use crate::phantom::Database;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct MatchCase {
    pub what: String,
    pub tets: usize,
    pub iterations: usize,
    pub initial_error: f64,
    pub final_error: f64,
    pub final_max_abs: f64,
    pub min_scaled_jacobian: f64,
    pub inverted: usize,
    pub seconds: f64,
    pub grid_seconds: f64,
    pub mesh: String,
}

#[derive(Serialize)]
pub struct MatchStage {
    pub cases: Vec<MatchCase>,
    pub seconds: f64,
}

pub fn match_stage(
    out: &Path,
    db: &Database,
    quick: bool,
    say: &(dyn Fn(String) + Sync),
) -> Result<MatchStage> {
    let t0 = Instant::now();
    let (a, b) = (&db.subject[0], &db.subject[1]);
    let surface = |rel: &str| -> Result<SignedDistance> {
        let mut m = crate::io::read_surface(&db.path(rel))?;
        crate::mesh::topology::merge_duplicate_vertices(&mut m, 0.0);
        Ok(SignedDistance::new(&m, SignMethod::Pseudonormal)?)
    };
    let jobs = [
        (
            format!("skull volume {} → skull {}", a.id, b.id),
            &a.skull_volume,
            Domain::inside(surface(&b.skull)?),
            vec![],
            "skull",
        ),
        (
            format!("mask {} → mask {} (ears, rim excluded)", a.id, b.id),
            &a.mask,
            Domain::between(surface(&b.face)?, surface(&b.skull)?)?,
            vec![labels::EARS, labels::RIM],
            "mask",
        ),
    ];
    let mut cases = Vec::new();
    for (what, template, dom, exclude, tag) in jobs {
        say(format!("  {what}"));
        let template = crate::io::read_tet_mesh(&db.path(template))?;
        // The grid is the larger cost: coarser for --quick (the skull's
        // coarser still: its descent is short at any spacing; the mask's
        // takes longer below 150).
        let divisions = match (quick, tag) {
            (true, "skull") => 100.0,
            (true, _) => 150.0,
            _ => 250.0,
        };
        let opts = MatchOptions {
            exclude_patches: exclude,
            ..Default::default()
        };
        let GridMatch {
            matched: m,
            grid_seconds,
            ..
        } = match_on_grid(
            &template,
            &dom,
            GridSpacing::Divisions(divisions),
            Reach::Local,
            &opts,
            &|_| {},
        )?;
        let mesh = m.labelled_mesh();
        let path = out.join(format!("match_{tag}_{}_to_{}.vtu", a.id, b.id));
        crate::io::write_tet_mesh(&path, &mesh)?;
        let r = &m.report;
        cases.push(MatchCase {
            what,
            tets: template.tets.len(),
            iterations: r.iterations,
            initial_error: r.initial_error,
            final_error: r.final_error,
            final_max_abs: r.final_max_abs,
            min_scaled_jacobian: r.min_scaled_jacobian,
            inverted: r.inverted,
            seconds: r.seconds,
            grid_seconds,
            mesh: path.display().to_string(),
        });
    }
    Ok(MatchStage {
        cases,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
