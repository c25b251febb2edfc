//! Demo stage "phantom": the subject database, and the figures that say
//! whether its subjects are plausible and distinct (faces apart after
//! rigid alignment, mesh quality, soft-tissue thickness at landmarks).

use crate::error::Result;
use crate::geometry::icp::{align, IcpOptions};
use crate::geometry::surface_distances;
use crate::io::landmarks::{self, Landmark};
use crate::mesh::{quality, topology, TriMesh};
use crate::phantom::{Database, SubjectEntry};
use crate::report::{render_both, RenderOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct PhantomStage {
    pub database: String,
    pub subjects: usize,
    /// D between subject 0's face and each other face after rigid ICP alignment (mm).
    pub face_discrepancy_after_alignment: Vec<f64>,
    /// Mean of `face_discrepancy_after_alignment`.
    pub face_discrepancy_mean: f64,
    pub mask_min_scaled_jacobian: Vec<f64>,
    /// Fraction of each mask's tets with a scaled Jacobian below 0.2.
    pub mask_fraction_below_0_2: Vec<f64>,
    pub mask_inverted: Vec<usize>,
    pub mask_tets: Vec<usize>,
    pub skull_volume_min_scaled_jacobian: Vec<f64>,
    /// Soft-tissue thickness at landmarks (mm): name, mean and range over the subjects.
    pub tissue_thickness: Vec<(String, f64, f64, f64)>,
    /// Per subject, D (mm) from its face to the face of its skull with the
    /// population's mean soft tissue: what a reconstruction from the skull
    /// cannot know.
    pub tissue_floor: Vec<f64>,
    pub pictures: Vec<String>,
    pub seconds: f64,
}

/// The landmarks whose tissue thickness the stage reports, in this order.
const THICKNESS_AT: [&str; 9] = [
    "glabella",
    "nasion",
    "rhinion",
    "mid_philtrum",
    "pogonion",
    "menton",
    "gonion_l",
    "zygion_l",
    "vertex",
];

/// One subject's mesh figures.
struct MeshFigures {
    min_scaled_jacobian: f64,
    fraction_below_0_2: f64,
    inverted: usize,
    tets: usize,
    skull_volume_min_scaled_jacobian: f64,
}

pub fn phantom_stage(
    out: &Path,
    quick: bool,
    say: &(dyn Fn(String) + Sync),
) -> Result<PhantomStage> {
    let t0 = Instant::now();
    let dir = out.join("phantom_db");
    let n = if quick { 3 } else { 6 };
    let level = if quick { 4 } else { 5 };
    let db = crate::phantom::write_database(&dir, n, 1, level, &|k, n| {
        say(format!("  subject {k}/{n}"))
    })?;
    let f0 = read_merged(&db, &db.subject[0].face)?;
    let mut d = Vec::new();
    let mut figures = Vec::new();
    let mut thickness: BTreeMap<String, Vec<f64>> = Default::default();
    let mut pictures = Vec::new();
    for (k, s) in db.subject.iter().enumerate() {
        if k > 0 {
            d.push(face_discrepancy(&read_merged(&db, &s.face)?, &f0)?);
        }
        figures.push(mesh_figures(&db, s)?);
        for (name, t) in tissue_thickness(&landmarks::read(&db.path(&s.landmarks))?) {
            thickness.entry(name).or_default().push(t);
        }
        if k < 3 {
            pictures.extend(render_subject(&db, s, out)?);
        }
    }
    Ok(PhantomStage {
        database: dir.display().to_string(),
        subjects: n,
        face_discrepancy_mean: d.iter().sum::<f64>() / d.len().max(1) as f64,
        face_discrepancy_after_alignment: d,
        mask_min_scaled_jacobian: figures.iter().map(|f| f.min_scaled_jacobian).collect(),
        mask_fraction_below_0_2: figures.iter().map(|f| f.fraction_below_0_2).collect(),
        mask_inverted: figures.iter().map(|f| f.inverted).collect(),
        mask_tets: figures.iter().map(|f| f.tets).collect(),
        skull_volume_min_scaled_jacobian: figures
            .iter()
            .map(|f| f.skull_volume_min_scaled_jacobian)
            .collect(),
        tissue_thickness: thickness_table(&thickness),
        tissue_floor: db
            .subject
            .iter()
            .map(|s| s.tissue_floor.unwrap_or(f64::NAN))
            .collect(),
        pictures,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// A surface of the database with STL's duplicated vertices merged.
fn read_merged(db: &Database, rel: &str) -> Result<TriMesh> {
    let mut m = crate::io::read_surface(&db.path(rel))?;
    topology::merge_duplicate_vertices(&mut m, 0.0);
    Ok(m)
}

/// The mean of D both ways between `face` rigidly aligned onto `reference`
/// and `reference` (mm).
fn face_discrepancy(face: &TriMesh, reference: &TriMesh) -> Result<f64> {
    let r = align(face, reference, IcpOptions::default())?;
    let mut moved = face.clone();
    r.transform.apply_all(&mut moved.vertices);
    let dist = surface_distances(&moved, reference, 2.0)?;
    Ok(0.5 * (dist.a_to_b.discrepancy + dist.b_to_a.discrepancy))
}

fn mesh_figures(db: &Database, s: &SubjectEntry) -> Result<MeshFigures> {
    let mask = crate::io::read_tet_mesh(&db.path(&s.mask))?;
    let q = quality::tet_quality(&mask);
    let below = quality::scaled_jacobians(&mask)
        .iter()
        .filter(|&&x| x < 0.2)
        .count();
    let vol = crate::io::read_tet_mesh(&db.path(&s.skull_volume))?;
    Ok(MeshFigures {
        min_scaled_jacobian: q.min_scaled_jacobian,
        fraction_below_0_2: below as f64 / mask.tets.len() as f64,
        inverted: q.inverted,
        tets: mask.tets.len(),
        skull_volume_min_scaled_jacobian: quality::tet_quality(&vol).min_scaled_jacobian,
    })
}

/// The distance between each landmark's skull and face points (mm), by name.
fn tissue_thickness(lms: &[Landmark]) -> BTreeMap<String, f64> {
    let on = |l: &Landmark, what: &str| l.surface.as_deref() == Some(what);
    lms.iter()
        .filter(|l| on(l, "skull"))
        .filter_map(|a| {
            lms.iter()
                .find(|b| on(b, "face") && b.name == a.name)
                .map(|b| (a.name.clone(), (a.point - b.point).norm()))
        })
        .collect()
}

/// Mean, min and max over the subjects at each of [`THICKNESS_AT`].
fn thickness_table(thickness: &BTreeMap<String, Vec<f64>>) -> Vec<(String, f64, f64, f64)> {
    THICKNESS_AT
        .iter()
        .filter_map(|name| {
            thickness.get(*name).map(|v| {
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                (name.to_string(), mean, lo, hi)
            })
        })
        .collect()
}

/// Front and side renders of a subject's face and skull; their paths.
fn render_subject(db: &Database, s: &SubjectEntry, out: &Path) -> Result<Vec<String>> {
    let mut pictures = Vec::new();
    for (what, rel) in [("face", &s.face), ("skull", &s.skull)] {
        let img = render_both(
            &read_merged(db, rel)?,
            None,
            &RenderOptions {
                size: 300,
                ..Default::default()
            },
        )?;
        let p = out.join(format!("phantom_{}_{what}.png", s.id));
        img.write_png(&p)?;
        pictures.push(p.display().to_string());
    }
    Ok(pictures)
}
