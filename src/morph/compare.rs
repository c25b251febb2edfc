//! Issue 18's comparison: one template mask made patient-specific by eFace
//! (seed 000), its baselines LbT and M-M, and seed 001's elastic matching
//! (mask → mask, landmarks unused), each scored the same way
//! ([`super::score`]) on the same patients of a phantom database — a
//! comparison neither paper made.

use super::baselines::{landmark_tps, mm};
use super::eface::{eface, EfaceOptions, Patient};
use super::score::{score, Scores};
use crate::error::{Error, Result};
use crate::geometry::{Domain, SignMethod, SignedDistance};
use crate::io::landmarks::Landmark;
use crate::mesh::{labels, topology, TetMesh, TriMesh};
use crate::phantom::Database;
use std::time::Instant;

/// The methods compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Method {
    Eface,
    /// LbT with the manual landmarks only, then with automatic ones on 10
    /// mm and 3 mm cells.
    Lbt,
    Lbt10,
    Lbt3,
    Mm,
    /// Seed 001's elastic matching of the template onto the patient's mask
    /// domain (ears and rim out of the load).
    Elastic,
}

impl Method {
    pub const ALL: [Method; 6] = [
        Method::Eface,
        Method::Mm,
        Method::Lbt,
        Method::Lbt10,
        Method::Lbt3,
        Method::Elastic,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Eface => "eface",
            Method::Lbt => "lbt",
            Method::Lbt10 => "lbt10",
            Method::Lbt3 => "lbt3",
            Method::Mm => "mm",
            Method::Elastic => "elastic",
        }
    }

    pub fn parse(s: &str) -> Result<Method> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                Error::input(format!(
                    "unknown method `{s}`: one of {}",
                    Method::ALL.map(|m| m.name()).join(", ")
                ))
            })
    }
}

/// A subject of a phantom database, read: its mask (the template, or the
/// truth a patient's result is scored against), surfaces and landmarks.
pub struct Subject {
    pub mask: TetMesh,
    pub skin: TriMesh,
    pub skull: TriMesh,
    pub landmarks: Vec<Landmark>,
}

impl Subject {
    pub fn load(db: &Database, id: &str) -> Result<Subject> {
        let s = db.subject.iter().find(|s| s.id == id).ok_or_else(|| {
            Error::input(format!(
                "the database {} has no subject {id}",
                db.root.display()
            ))
        })?;
        Ok(Subject {
            mask: crate::io::read_tet_mesh(&db.path(&s.mask))?,
            skin: crate::io::read_surface(&db.path(&s.face))?,
            skull: crate::io::read_surface(&db.path(&s.skull))?,
            landmarks: crate::io::landmarks::read(&db.path(&s.landmarks))?,
        })
    }

    /// The subject as a patient: its skin, skull and landmarks.
    pub fn patient(&self) -> Patient<'_> {
        Patient {
            skin: &self.skin,
            skull: &self.skull,
            landmarks: &self.landmarks,
        }
    }
}

/// The template (`template`, or the database's first subject) and the `n`
/// subjects after it in database order (wrapping round).
pub fn patients_after(
    db: &Database,
    template: Option<&str>,
    n: usize,
) -> Result<(String, Vec<String>)> {
    let template = template.map_or_else(|| db.subject[0].id.clone(), str::to_string);
    let at = db
        .subject
        .iter()
        .position(|s| s.id == template)
        .ok_or_else(|| Error::input(format!("{}: no subject {template}", db.root.display())))?;
    let others = db.subject.len() - 1;
    if others == 0 {
        return Err(Error::input(format!(
            "{} has one subject, the template {template}: a patient needs another",
            db.root.display()
        )));
    }
    if n == 0 || n > others {
        return Err(Error::input(format!(
            "--patients {n}: {} has {others} subjects besides the template {template}; give 1 to {others}",
            db.root.display()
        )));
    }
    let patients = (1..=n)
        .map(|k| db.subject[(at + k) % db.subject.len()].id.clone())
        .collect();
    Ok((template, patients))
}

/// One method on one patient.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub method: Method,
    pub patient: String,
    pub scores: Scores,
    pub seconds: f64,
}

/// Run `methods` from subject `template` onto each of `patients` (ids of
/// `db`); `say` hears each step.
pub fn compare(
    db: &Database,
    template: &str,
    patients: &[String],
    methods: &[Method],
    opts: &EfaceOptions,
    say: &(dyn Fn(String) + Sync),
) -> Result<Vec<Row>> {
    let t = Subject::load(db, template)?;
    let mut rows = Vec::new();
    for id in patients {
        let p = Subject::load(db, id)?;
        for &m in methods {
            say(format!("  {template} → {id}: {}", m.name()));
            rows.push(run_method(m, &t, &p, id, opts)?);
        }
    }
    Ok(rows)
}

/// One method from `template` onto `patient` (named `id`), timed and scored
/// against the patient's mask.
pub fn run_method(
    m: Method,
    template: &Subject,
    patient: &Subject,
    id: &str,
    opts: &EfaceOptions,
) -> Result<Row> {
    let (mask, tl) = (&template.mask, &template.landmarks);
    let clock = Instant::now();
    let moved = run(m, mask, tl, &patient.patient(), opts)?;
    let seconds = clock.elapsed().as_secs_f64();
    Ok(Row {
        method: m,
        patient: id.to_string(),
        scores: score(mask, &moved, tl, &patient.patient(), Some(&patient.mask))?,
        seconds,
    })
}

fn run(
    m: Method,
    mask: &TetMesh,
    tl: &[Landmark],
    patient: &Patient,
    opts: &EfaceOptions,
) -> Result<TetMesh> {
    Ok(match m {
        Method::Eface => eface(mask, tl, patient, opts)?.0,
        Method::Lbt => landmark_tps(mask, tl, patient, opts.gamma, None)?,
        Method::Lbt10 => landmark_tps(mask, tl, patient, opts.gamma, Some(10.0))?,
        Method::Lbt3 => landmark_tps(mask, tl, patient, opts.gamma, Some(3.0))?,
        Method::Mm => mm(mask, patient, opts.gamma)?,
        Method::Elastic => elastic(mask, patient)?,
    })
}

/// Seed 001's matching of the mask onto the domain between the patient's
/// skin and skull.
fn elastic(mask: &TetMesh, patient: &Patient) -> Result<TetMesh> {
    use crate::matching::{match_on_grid, GridSpacing, MatchOptions, Reach};
    let sd = |s: &crate::mesh::TriMesh| {
        let mut s = s.clone();
        topology::merge_duplicate_vertices(&mut s, 0.0);
        SignedDistance::new(&s, SignMethod::Pseudonormal)
    };
    let domain = Domain::between(sd(patient.skin)?, sd(patient.skull)?)?;
    let opts = MatchOptions {
        exclude_patches: vec![labels::EARS, labels::RIM],
        ..Default::default()
    };
    let m = match_on_grid(
        mask,
        &domain,
        GridSpacing::Divisions(250.0),
        Reach::Local,
        &opts,
        &|_| {},
    )?;
    Ok(m.matched.mesh)
}

/// The rows' means per method (in the order of `methods`), as a markdown
/// table.
pub fn table(rows: &[Row], methods: &[Method]) -> String {
    let mut out = String::from(
        "| method | patients | RE skin (mm) | RE skull (mm) | CE (mm) | mean SJ | min SJ | shape | invalid (%) | recall | precision | seconds |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for &m in methods {
        let r: Vec<&Row> = rows.iter().filter(|r| r.method == m).collect();
        if r.is_empty() {
            continue;
        }
        let mean = |f: &dyn Fn(&Row) -> f64| r.iter().map(|x| f(x)).sum::<f64>() / r.len() as f64;
        let min_sj = r
            .iter()
            .map(|x| x.scores.quality.min_scaled_jacobian)
            .fold(f64::INFINITY, f64::min);
        out += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.1} |\n",
            m.name(),
            r.len(),
            mean(&|x| x.scores.skin.rms),
            mean(&|x| x.scores.skull.rms),
            mean(&|x| x.scores.landmarks.rms),
            mean(&|x| x.scores.quality.mean_scaled_jacobian),
            min_sj,
            mean(&|x| x.scores.quality.mean_shape),
            mean(&|x| x.scores.quality.inverted_percent),
            mean(&|x| x.scores.mean_recall.unwrap_or(f64::NAN)),
            mean(&|x| x.scores.mean_precision.unwrap_or(f64::NAN)),
            mean(&|x| x.seconds),
        );
    }
    out
}

/// Every row (one method on one patient) as CSV.
pub fn csv(rows: &[Row]) -> String {
    let mut out = String::from(
        "method,patient,re_skin_mm,re_skull_mm,ce_mm,mean_sj,min_sj,mean_shape,invalid_percent,recall,precision,seconds\n",
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for r in rows {
        let (s, q) = (&r.scores, &r.scores.quality);
        out += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.method.name(),
            r.patient,
            s.skin.rms,
            s.skull.rms,
            s.landmarks.rms,
            q.mean_scaled_jacobian,
            q.min_scaled_jacobian,
            q.mean_shape,
            q.inverted_percent,
            opt(s.mean_recall),
            opt(s.mean_precision),
            r.seconds
        );
    }
    out
}
