//! Demo stage "osteotomy": a 5 mm Le Fort I advancement of the reference
//! subject's maxilla (`plans/lefort1_advance5.toml`), with the tissue stuck
//! to the bone and with the lips and cheeks sliding on it; the
//! skin's response at the profile landmarks as soft/hard ratios, and a sweep
//! of the advancement from 0 to 10 mm on one factorisation.

use crate::error::Result;
use crate::io::landmarks::{self, Landmark};
use crate::mesh::{DataArray, TetMesh};
use crate::osteotomy::landmarks::soft_hard_ratio;
use crate::osteotomy::{landmark_motions, Model, Plan, Sweep};
use crate::phantom::Database;
use nalgebra::Vector3;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// The Le Fort I plan, the same file users read.
pub const LEFORT1: &str = include_str!("../../plans/lefort1_advance5.toml");
/// The lips slide on the moved alveolar bone and the cheeks on the fixed
/// zygomatic bone (seed 000's discussion: lips and cheeks are not bound to
/// the bone).
const SLIDING: &str = "
[[sliding]]
select = { box = { min = [-30, 55, -52], max = [30, 120, -20] } }
[[sliding]]
select = { box = { min = [35, 20, -30], max = [75, 80, 5] } }
[[sliding]]
select = { box = { min = [-75, 20, -30], max = [-35, 80, 5] } }
";

/// The profile landmarks reported (the phantom's names, and the usual ones).
const PROFILE: [(&str, &str); 5] = [
    ("subnasale", "Sn"),
    ("subspinale", "A′"),
    ("labrale_superius", "Ls"),
    ("labrale_inferius", "Li"),
    ("pogonion", "Pg′"),
];

#[derive(Serialize)]
pub struct Ratio {
    pub landmark: String,
    pub meaning: String,
    pub skin_displacement: f64,
    /// The skin landmark's displacement along the advancement over the
    /// advancement (the soft/hard ratio quoted for Le Fort I: horizontal
    /// soft-tissue change over the maxilla's horizontal movement).
    pub soft_hard_ratio: f64,
}

#[derive(Serialize)]
pub struct OsteotomyCase {
    pub what: String,
    pub sliding_nodes: usize,
    pub max_skin_displacement: f64,
    pub ratios: Vec<Ratio>,
    pub setup_seconds: f64,
    pub solve_seconds: f64,
}

#[derive(Serialize)]
pub struct OsteotomyStage {
    pub subject: String,
    pub tets: usize,
    pub bone_nodes_moved: usize,
    pub cases: Vec<OsteotomyCase>,
    /// Advancement (mm) → labrale superius skin displacement along y (mm).
    pub sweep: Vec<(f64, f64)>,
    pub sweep_seconds: f64,
    pub mesh: String,
    pub picture: String,
    pub seconds: f64,
}

pub fn osteotomy_stage(
    out: &Path,
    db: &Database,
    say: &(dyn Fn(String) + Sync),
) -> Result<OsteotomyStage> {
    let t0 = Instant::now();
    let s = &db.subject[0];
    let mask = crate::io::read_tet_mesh(&db.path(&s.mask))?;
    let lms = landmarks::read(&db.path(&s.landmarks))?;
    let mut cases = Vec::new();
    let mut stuck = None;
    for (what, text) in [
        ("tissue stuck to the bone", LEFORT1.to_string()),
        (
            "lips and cheeks sliding on the bone",
            format!("{LEFORT1}{SLIDING}"),
        ),
    ] {
        say(format!("  Le Fort I, 5 mm advancement, {what}"));
        let plan = Plan::from_toml(&text, "plans/lefort1_advance5.toml", Path::new("plans"))?;
        let (case, model, u) = run_case(&mask, &plan, &lms, what)?;
        cases.push(case);
        stuck.get_or_insert((model, plan, u));
    }
    let (mut model, plan, u) = stuck.expect("two cases ran");
    // Sweep the advancement on the stuck model's factorisation.
    let sweep = Sweep::parse("maxilla.translate.y=0:10:1")?;
    let ts = Instant::now();
    let rows = model.sweep(&plan, &sweep, &lms, &|_, _, _| {})?;
    let sweep_seconds = ts.elapsed().as_secs_f64();
    let table = rows
        .iter()
        .map(|r| {
            let ls = r
                .landmarks
                .iter()
                .find(|l| l.name == "labrale_superius")
                .map_or(f64::NAN, |l| l.displacement[1]);
            (r.value, ls)
        })
        .collect();
    let (mesh_path, picture) = write_stuck_case(out, &s.id, &model, &u)?;
    Ok(OsteotomyStage {
        subject: s.id.clone(),
        tets: model.mesh.tets.len(),
        bone_nodes_moved: model.segments.nodes.iter().map(Vec::len).sum(),
        cases,
        sweep: table,
        sweep_seconds,
        mesh: mesh_path.display().to_string(),
        picture: picture.display().to_string(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One plan on the mask: the skin's largest displacement and the profile
/// landmarks' soft/hard ratios along the advancement (the horizontal
/// soft-tissue change over the maxilla's horizontal movement); the model
/// and the displacement, for the sweep and the files.
fn run_case(
    mask: &TetMesh,
    plan: &Plan,
    lms: &[Landmark],
    what: &str,
) -> Result<(OsteotomyCase, Model, Vec<Vector3<f64>>)> {
    let mut model = Model::new(mask, plan)?;
    let pred = model.solve(&plan.segment)?;
    let g = model.bone_displacement(&plan.segment);
    let motions = landmark_motions(&model, lms, &pred.displacement, &g)?;
    let t = Vector3::from(plan.segment[0].translate);
    let ratios = PROFILE
        .iter()
        .filter_map(|(name, meaning)| {
            motions.iter().find(|m| m.name == *name).map(|m| Ratio {
                landmark: name.to_string(),
                meaning: meaning.to_string(),
                skin_displacement: m.magnitude,
                soft_hard_ratio: soft_hard_ratio(&Vector3::from(m.displacement), &t)
                    .unwrap_or(f64::NAN),
            })
        })
        .collect();
    let nodes = model.skin().to_volume;
    let case = OsteotomyCase {
        what: what.to_string(),
        sliding_nodes: model.frames.count(),
        max_skin_displacement: nodes
            .iter()
            .map(|&i| pred.displacement[i].norm())
            .fold(0.0, f64::max),
        ratios,
        setup_seconds: model.setup_seconds,
        solve_seconds: pred.seconds,
    };
    Ok((case, model, pred.displacement))
}

/// The solved mask (fissure open, `displacement`) and a picture of the skin
/// after, coloured by |u|; their paths.
fn write_stuck_case(
    out: &Path,
    id: &str,
    model: &Model,
    u: &[Vector3<f64>],
) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let mut tissue = model.mesh.clone();
    tissue.data.set_point(DataArray::vectors("displacement", u));
    let mesh_path = out.join(format!("osteotomy_lefort1_{id}.vtu"));
    crate::io::write_tet_mesh(&mesh_path, &tissue)?;
    let (after, mags) = model.skin_after(u);
    let picture = out.join(format!("osteotomy_lefort1_{id}.png"));
    crate::report::render_both(
        &after,
        Some(crate::report::Field::Point(&mags)),
        &crate::report::RenderOptions {
            size: 400,
            ..Default::default()
        },
    )?
    .write_png(&picture)?;
    Ok((mesh_path, picture))
}
