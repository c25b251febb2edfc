//! A phantom treatment study (issue 20): seed 003's PCA + Laplacian
//! prediction against FEM prediction, on patients whose outcome is physics.
//!
//! Each patient is a phantom subject. Its treatment is a vertical-dimension
//! restoration: the mandible (the bone below the occlusal plane, z < −47 mm,
//! its motion fading over 5 mm across that cut) rotated open about the
//! left–right axis through a point between the condyles, by an angle drawn
//! uniformly from [`TreatmentOptions::angle_degrees`] (a restoration opening
//! the bite 2–6 mm at the incisors, about 1.5°–4.5° about the condyles), the
//! oral fissure opened between the lips. The true outcome is the osteotomy
//! FEM ([`crate::osteotomy`]) with the patient's own Poisson ratio, drawn
//! from [`TreatmentOptions::nu`]; with only displacements prescribed the
//! solution depends on ν alone, not E.
//!
//! Two predictions of each patient's face after the treatment:
//! - FEM from the true plan, with the population's ν (0.45): what a planner
//!   who knows the plan but not the tissue would predict;
//! - seed 003: a PCA model of the face landmarks' displacements trained on
//!   the other patients (the seed's protocol: groups of three predicted by a
//!   model of all the rest, 45 of 48), its prediction carried to the face by
//!   Laplacian deformation with the landmarks as handles. The shape
//!   parameter t is swept ([`TreatmentOptions::t`]): t = 0 (the mean
//!   displacement, what one predicts without the outcome) and the best t
//!   for each patient, chosen against the truth as the seed chose its five
//!   best-matching cases; and with each mode's parameter fitted to the true
//!   displacement (its projection, clamped to ±3): the model's best.
//!
//! The deviation is measured on the lower third of the face (the face
//! patch below subnasale, in front of the gonia): at each vertex of the
//! predicted face, its signed distance to the true face (positive outside).
//! Seed 003's Table 1 gives the range of the deviation over that region;
//! its summary figure is the average over the five best-matching cases.

use crate::error::{Error, Result};
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::{labels, TriMesh};
use crate::morph::features::{feature_template, TemplateOptions};
use crate::morph::laplacian::Weights;
use crate::morph::pca::{Model, Pair, Shape, DEFAULT_EXPLAINED, MAX_T};
use crate::morph::prediction::Predictor;
use crate::morph::surface::SurfaceOptions;
use crate::osteotomy::outcome::predict;
use crate::osteotomy::plan::Plan;
use crate::phantom::{generate_subject, subject_params, GenOptions};
use crate::rng::SplitMix;
use rayon::prelude::*;

/// The study's settings.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TreatmentOptions {
    pub patients: usize,
    /// Patients predicted together by a model of all the others.
    pub group: usize,
    /// Icosphere level of the phantom subjects.
    pub level: usize,
    pub seed: u64,
    /// The mandible's opening rotation (degrees), drawn uniformly.
    pub angle_degrees: (f64, f64),
    /// The patients' Poisson ratios, drawn uniformly.
    pub nu: (f64, f64),
    /// The population's ν, the FEM prediction's.
    pub nu_model: f64,
    /// The shape parameters swept.
    pub t: Vec<f64>,
    /// The Laplacian deformation's settings.
    pub deformation: SurfaceOptions,
    /// The points the model is made of and the face is deformed by.
    pub features: Features,
}

/// The points of seed 003's model: its curvature feature template, or the
/// phantom's anatomical face landmarks (the default: the template is found
/// on 26 of the 48 default patients, whose thin lips leave too few
/// curvature extrema on the others, and covers the lips but not the chin).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
pub enum Features {
    /// Seed 003 §2.3's 29 points from the nose to below the lower lip
    /// ([`crate::morph::features`]), found on the face before the treatment
    /// and carried by the true displacement (the same material point after).
    Template,
    /// The phantom's 23 face landmarks, before and after.
    Landmarks,
}

impl Default for TreatmentOptions {
    fn default() -> Self {
        TreatmentOptions {
            patients: 48,
            group: 3,
            level: 4,
            seed: 2026,
            angle_degrees: (1.5, 4.5),
            nu: (0.42, 0.49),
            nu_model: 0.45,
            t: (-6..=6).map(|k| k as f64 * 0.5).collect(),
            deformation: SurfaceOptions {
                weights: Weights::Uniform,
                handle_weight: 1.0,
                rotation_aware: None,
                fixed_beyond: Some(40.0),
            },
            features: Features::Landmarks,
        }
    }
}

/// The signed deviation of a predicted face from the true one over the
/// lower third (mm).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Deviation {
    pub min: f64,
    pub max: f64,
    pub mean_abs: f64,
    pub p95_abs: f64,
}

impl Deviation {
    /// The largest |deviation|: the half-width of the seed's range.
    pub fn range(&self) -> f64 {
        self.max.max(-self.min)
    }
}

/// One patient's figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PatientRow {
    pub id: String,
    pub angle_degrees: f64,
    pub nu: f64,
    /// How far the true lower face moved (largest vertex displacement, mm).
    pub max_motion: f64,
    pub fem: Deviation,
    pub pca_mean: Deviation,
    pub pca_best: Deviation,
    pub best_t: f64,
    /// With each mode's parameter the projection of the true displacement
    /// (clamped to ±3): the best the model can do for this patient.
    pub pca_fitted: Deviation,
    pub fem_seconds: f64,
    pub pca_seconds: f64,
}

/// A method's figures over the patients.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct MethodSummary {
    /// Seed 003's Table 1 figure: the mean, over the five patients it
    /// matches best, of the largest |deviation| in the lower third.
    pub best_five_range: f64,
    pub mean_abs: f64,
    pub p95_abs: f64,
    pub worst_range: f64,
    pub seconds_per_prediction: f64,
}

/// The first patient's faces, each prediction carrying its signed
/// deviation from the truth (point array `deviation`, zero outside the
/// lower third).
#[derive(Clone, Debug)]
pub struct Example {
    pub id: String,
    pub before: TriMesh,
    pub truth: TriMesh,
    pub fem: TriMesh,
    pub pca: TriMesh,
}

/// The study's table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TreatmentReport {
    pub options: TreatmentOptions,
    #[serde(skip)]
    pub example: Option<Example>,
    pub rows: Vec<PatientRow>,
    /// Patients whose feature template was not found ([`Features::Template`]).
    pub left_out: Vec<LeftOut>,
    pub fem: MethodSummary,
    pub pca_mean: MethodSummary,
    pub pca_best: MethodSummary,
    pub pca_fitted: MethodSummary,
    pub seconds: f64,
}

impl TreatmentReport {
    /// The table: one row per method, then one per patient.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| method | seed's figure: mean of the 5 best ranges (mm) | mean |dev| (mm) | mean 95th pct (mm) | worst range (mm) | s per prediction |\n|---|---|---|---|---|---|\n",
        );
        for (name, m) in [
            ("FEM, true plan, population ν", &self.fem),
            ("PCA + Laplacian, t = 0 (mean)", &self.pca_mean),
            ("PCA + Laplacian, best t per patient", &self.pca_best),
            ("PCA + Laplacian, β fitted to the outcome", &self.pca_fitted),
        ] {
            s += &format!(
                "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
                m.best_five_range, m.mean_abs, m.p95_abs, m.worst_range, m.seconds_per_prediction
            );
        }
        s += &format!(
            "\nModel points: {}. {} patients predicted",
            match self.options.features {
                Features::Template => "seed 003's curvature feature template (29)",
                Features::Landmarks => "the phantom's face landmarks (23)",
            },
            self.rows.len()
        );
        if self.left_out.is_empty() {
            s += ".\n";
        } else {
            s += &format!(
                "; {} left out, their template not found: {}.\n",
                self.left_out.len(),
                self.left_out
                    .iter()
                    .map(|l| l.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        s += "\n| patient | angle (°) | ν | lower-face motion (mm) | FEM range / mean | PCA t = 0 range / mean | best t | PCA best range / mean |\n|---|---|---|---|---|---|---|---|\n";
        for r in &self.rows {
            s += &format!(
                "| {} | {:.2} | {:.3} | {:.2} | {:.2} / {:.3} | {:.2} / {:.3} | {:.1} | {:.2} / {:.3} |\n",
                r.id,
                r.angle_degrees,
                r.nu,
                r.max_motion,
                r.fem.range(),
                r.fem.mean_abs,
                r.pca_mean.range(),
                r.pca_mean.mean_abs,
                r.best_t,
                r.pca_best.range(),
                r.pca_best.mean_abs
            );
        }
        s
    }
}

/// A patient the study could not use, and why.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LeftOut {
    pub id: String,
    pub reason: String,
}

/// One patient's faces and landmarks, before and after.
struct Patient {
    id: String,
    angle: f64,
    nu: f64,
    before: TriMesh,
    truth: TriMesh,
    fem: TriMesh,
    fem_seconds: f64,
    pair: Pair,
    /// The lower third's vertices.
    region: Vec<usize>,
}

/// The study (module docs); `say` gets progress lines.
pub fn treatment_study(opts: &TreatmentOptions, say: &dyn Fn(String)) -> Result<TreatmentReport> {
    let t0 = std::time::Instant::now();
    if opts.patients < opts.group + 2 || opts.group == 0 {
        return Err(Error::input(format!(
            "{} patients in groups of {}: a model needs at least two patients besides a group",
            opts.patients, opts.group
        )));
    }
    say(format!(
        "treatment study: {} phantom patients (level {}), FEM truth and prediction …",
        opts.patients, opts.level
    ));
    let params = subject_params(opts.patients, opts.seed);
    let mut draw = SplitMix(opts.seed ^ 0x7e47_3e47);
    let plans: Vec<(f64, f64)> = (0..opts.patients)
        .map(|_| {
            let a = opts.angle_degrees.0
                + draw.next_f64() * (opts.angle_degrees.1 - opts.angle_degrees.0);
            let nu = opts.nu.0 + draw.next_f64() * (opts.nu.1 - opts.nu.0);
            (a, nu)
        })
        .collect();
    // Each patient on its own (the same bits in any order).
    let found: Vec<_> = params
        .par_iter()
        .zip(&plans)
        .map(|(p, &(angle, nu))| patient(p, angle, nu, opts))
        .collect::<Result<_>>()?;
    let (patients, left_out): (Vec<_>, Vec<_>) = found.into_iter().partition(|p| p.is_ok());
    let patients: Vec<Patient> = patients.into_iter().flatten().collect();
    let left_out: Vec<LeftOut> = left_out.into_iter().filter_map(|p| p.err()).collect();
    for l in &left_out {
        say(format!("  {} left out: {}", l.id, l.reason));
    }
    if patients.len() < opts.group + 2 {
        return Err(Error::input(format!(
            "{} of {} patients left (the others' feature templates were not found): a model \
             needs at least two patients besides a group of {}",
            patients.len(),
            opts.patients,
            opts.group
        )));
    }
    say(format!(
        "  {} patients ready ({:.1} s); PCA + Laplacian in groups of {} …",
        patients.len(),
        t0.elapsed().as_secs_f64(),
        opts.group
    ));
    let groups: Vec<Vec<usize>> = (0..patients.len())
        .collect::<Vec<_>>()
        .chunks(opts.group)
        .map(<[usize]>::to_vec)
        .collect();
    let mut rows = Vec::new();
    let mut example = None;
    for g in &groups {
        let training: Vec<Pair> = (0..patients.len())
            .filter(|k| !g.contains(k))
            .map(|k| patients[k].pair.clone())
            .collect();
        let model = Model::train(&training, DEFAULT_EXPLAINED)?;
        for &k in g {
            let (row, mean_face) = evaluate(&patients[k], &model, opts)?;
            rows.push(row);
            if k == 0 {
                example = Some(example_faces(&patients[0], &mean_face)?);
            }
        }
    }
    let summary = |f: &dyn Fn(&PatientRow) -> (Deviation, f64)| summarise(&rows, f);
    Ok(TreatmentReport {
        fem: summary(&|r| (r.fem, r.fem_seconds)),
        pca_mean: summary(&|r| (r.pca_mean, r.pca_seconds)),
        pca_best: summary(&|r| (r.pca_best, r.pca_seconds)),
        pca_fitted: summary(&|r| (r.pca_fitted, r.pca_seconds)),
        rows,
        left_out,
        example,
        options: opts.clone(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The plan of one patient's treatment.
fn plan(angle: f64, nu: f64) -> Result<Plan> {
    let text = format!(
        r#"skull_patch = 1
[materials.default]
E = 0.003
nu = {nu}
[[segment]]
name = "mandible"
select = {{ planes = [ {{ point = [0, 0, -47], normal = [0, 0, -1], blend = 5 }} ] }}
rotate = {{ angle = {a}, axis = [1, 0, 0], pivot = [0, 5, -12] }}
[[fissure]]
name = "oral"
plane = {{ point = [0, 0, -47], normal = [0, 0, 1] }}
box = {{ min = [-24, 40, -70], max = [24, 200, -25] }}
patch = 5
"#,
        a = -angle
    );
    Plan::from_toml(&text, "treatment plan", std::path::Path::new("."))
}

/// Generate a patient, solve its true outcome and the FEM prediction.
fn patient(
    p: &crate::phantom::SubjectParams,
    angle: f64,
    nu: f64,
    opts: &TreatmentOptions,
) -> Result<std::result::Result<Patient, LeftOut>> {
    let subject = generate_subject(
        p,
        GenOptions {
            level: opts.level,
            ..Default::default()
        },
        opts.seed,
    );
    let face: Vec<Landmark> = subject
        .landmarks
        .iter()
        .filter(|l| l.on_face())
        .cloned()
        .collect();
    let quiet = |_: String| {};
    let truth = predict(&subject.mask, &p.id, &plan(angle, nu)?, &face, None, &quiet)?;
    let t = std::time::Instant::now();
    let fem = predict(
        &subject.mask,
        &p.id,
        &plan(angle, opts.nu_model)?,
        &[],
        None,
        &quiet,
    )?;
    let fem_seconds = t.elapsed().as_secs_f64();
    let at = |l: &crate::osteotomy::landmarks::LandmarkMotion, after: bool| Landmark {
        name: l.name.clone(),
        surface: None,
        point: nalgebra::Point3::from(if after { l.after } else { l.before }),
    };
    let before = truth.skin_before.clone();
    let pair = match opts.features {
        Features::Landmarks => Pair {
            name: p.id.clone(),
            pre: truth
                .report
                .landmarks
                .iter()
                .map(|l| at(l, false))
                .collect(),
            post: truth.report.landmarks.iter().map(|l| at(l, true)).collect(),
        },
        Features::Template => match template_pair(&p.id, &before, &truth.skin_after)? {
            Ok(pair) => pair,
            Err(reason) => {
                return Ok(Err(LeftOut {
                    id: p.id.clone(),
                    reason,
                }))
            }
        },
    };
    let subnasale = face
        .iter()
        .find(|l| l.name == "subnasale")
        .map(|l| l.point.z);
    let gonion_y = subject
        .landmarks
        .iter()
        .filter(|l| l.name.starts_with("gonion"))
        .map(|l| l.point.y)
        .fold(f64::MIN, f64::max);
    let region = lower_third(
        &before,
        subnasale.ok_or_else(|| Error::input("the phantom has no subnasale"))?,
        gonion_y,
    );
    Ok(Ok(Patient {
        id: p.id.clone(),
        angle,
        nu,
        pair,
        truth: truth.skin_after,
        fem: fem.skin_after,
        fem_seconds,
        before,
        region,
    }))
}

/// The template is found on the face as a scan of the closed lips sees it
/// (the plan's opened fissure is a slit in `before`): Ok(Err(why)) where it
/// is not. A point on the closed lip line moves by the mean of its two
/// lips' displacements (the slit's coincident vertices).
fn template_pair(
    id: &str,
    before: &TriMesh,
    after: &TriMesh,
) -> Result<std::result::Result<Pair, String>> {
    let closed = crate::mesh::topology::close_slits(before);
    let template = match feature_template(&closed, &TemplateOptions::default()) {
        Ok(t) => t,
        Err(e) => return Ok(Err(e.to_string())),
    };
    let key = |p: &nalgebra::Point3<f64>| [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
    let mut coincident: std::collections::HashMap<[u64; 3], Vec<usize>> = Default::default();
    for (v, p) in before.vertices.iter().enumerate() {
        coincident.entry(key(p)).or_default().push(v);
    }
    let moved = |v: usize| {
        let group = &coincident[&key(&before.vertices[v])];
        group
            .iter()
            .map(|&w| after.vertices[w] - before.vertices[w])
            .sum::<nalgebra::Vector3<f64>>()
            / group.len() as f64
    };
    let index = TriangleIndex::new(before)?;
    let carried = template
        .points
        .iter()
        .map(|l| {
            let c = index.closest_point(&l.point);
            let tri = before.triangles[c.triangle];
            let d: nalgebra::Vector3<f64> = (0..3).map(|k| moved(tri[k]) * c.barycentric[k]).sum();
            Landmark {
                point: l.point + d,
                ..l.clone()
            }
        })
        .collect();
    Ok(Ok(Pair {
        name: id.to_string(),
        pre: template.points,
        post: carried,
    }))
}

/// The vertices of the face patch below `subnasale_z` and in front of
/// `gonion_y`.
fn lower_third(skin: &TriMesh, subnasale_z: f64, gonion_y: f64) -> Vec<usize> {
    let mut inside = vec![false; skin.vertices.len()];
    for (t, tri) in skin.triangles.iter().enumerate() {
        if skin.patches.get(t) == Some(&labels::FACE) {
            for &v in tri {
                let p = skin.vertices[v];
                if p.z < subnasale_z && p.y > gonion_y {
                    inside[v] = true;
                }
            }
        }
    }
    (0..inside.len()).filter(|&v| inside[v]).collect()
}

/// One patient's deviations: FEM, PCA at t = 0, at its best t and with β
/// fitted to its outcome; and its face predicted at t = 0.
fn evaluate(p: &Patient, model: &Model, opts: &TreatmentOptions) -> Result<(PatientRow, TriMesh)> {
    let truth = TriangleIndex::new(&p.truth)?;
    let fem = deviation(&p.fem, &p.region, &p.truth, &truth);
    // One set-up (the landmarks' handles, the factor) for every prediction
    // of this patient: the sweep re-solves. The time is a single
    // prediction's, set-up included.
    let t = std::time::Instant::now();
    let mut predictor = Predictor::new(model, &p.before, &p.pair.pre, &opts.deformation)?;
    let mean = predictor.predict(&Shape::T(0.0))?;
    let pca_seconds = t.elapsed().as_secs_f64();
    let pca_mean = deviation(&mean.deformation.mesh, &p.region, &p.truth, &truth);
    let faces: Vec<(f64, Option<TriMesh>)> = opts
        .t
        .iter()
        .map(|&t| match t == 0.0 {
            true => Ok((t, None)), // solved above
            false => Ok((t, Some(predictor.predict(&Shape::T(t))?.deformation.mesh))),
        })
        .collect::<Result<_>>()?;
    let swept: Vec<(f64, Deviation)> = faces
        .par_iter()
        .map(|(t, face)| match face {
            None => (*t, pca_mean),
            Some(f) => (*t, deviation(f, &p.region, &p.truth, &truth)),
        })
        .collect();
    let (best_t, pca_best) = swept
        .into_iter()
        .min_by(|a, b| a.1.range().total_cmp(&b.1.range()))
        .unwrap_or((0.0, pca_mean));
    let fitted = model
        .fit(&p.pair)?
        .iter()
        .map(|b| b.clamp(-MAX_T, MAX_T))
        .collect();
    let f = predictor.predict(&Shape::PerMode(fitted))?;
    let pca_fitted = deviation(&f.deformation.mesh, &p.region, &p.truth, &truth);
    let max_motion = p
        .region
        .iter()
        .map(|&v| (p.truth.vertices[v] - p.before.vertices[v]).norm())
        .fold(0.0, f64::max);
    let row = PatientRow {
        id: p.id.clone(),
        angle_degrees: p.angle,
        nu: p.nu,
        max_motion,
        fem,
        pca_mean,
        pca_best,
        best_t,
        pca_fitted,
        fem_seconds: p.fem_seconds,
        pca_seconds,
    };
    Ok((row, mean.deformation.mesh))
}

/// The first patient's faces with their deviations (the PCA one at t = 0).
fn example_faces(p: &Patient, pca: &TriMesh) -> Result<Example> {
    let truth = TriangleIndex::new(&p.truth)?;
    let with_deviation = |face: &TriMesh| {
        let mut d = vec![0.0; face.vertices.len()];
        for (&v, x) in p
            .region
            .iter()
            .zip(signed_distances(face, &p.region, &p.truth, &truth))
        {
            d[v] = x;
        }
        let mut m = face.clone();
        m.data
            .set_point(crate::mesh::DataArray::scalars("deviation", d));
        m
    };
    Ok(Example {
        id: p.id.clone(),
        before: p.before.clone(),
        truth: p.truth.clone(),
        fem: with_deviation(&p.fem),
        pca: with_deviation(pca),
    })
}

/// The signed distance of each region vertex of `face` to the true face
/// (positive on the side the closest triangle's normal faces: at an edge or
/// a vertex of the truth the sign can be either; |d| is exact).
fn signed_distances(
    face: &TriMesh,
    region: &[usize],
    truth: &TriMesh,
    index: &TriangleIndex,
) -> Vec<f64> {
    region
        .iter()
        .map(|&v| {
            let p = face.vertices[v];
            let c = index.closest_point(&p);
            let t = truth.triangles[c.triangle];
            let [a, b, e] = t.map(|k| truth.vertices[k]);
            let n = (b - a).cross(&(e - a));
            c.distance * (p - c.point).dot(&n).signum()
        })
        .collect()
}

/// [`signed_distances`] summarised.
fn deviation(
    face: &TriMesh,
    region: &[usize],
    truth: &TriMesh,
    index: &TriangleIndex,
) -> Deviation {
    let d = signed_distances(face, region, truth, index);
    let mut abs: Vec<f64> = d.iter().map(|x| x.abs()).collect();
    abs.sort_by(f64::total_cmp);
    Deviation {
        min: d.iter().copied().reduce(f64::min).unwrap_or(0.0),
        max: d.iter().copied().reduce(f64::max).unwrap_or(0.0),
        mean_abs: abs.iter().sum::<f64>() / abs.len().max(1) as f64,
        p95_abs: abs
            .get((abs.len() * 95 / 100).min(abs.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0),
    }
}

/// A method's summary from each row's deviation and time.
fn summarise(rows: &[PatientRow], f: &dyn Fn(&PatientRow) -> (Deviation, f64)) -> MethodSummary {
    let d: Vec<(Deviation, f64)> = rows.iter().map(f).collect();
    let mut ranges: Vec<f64> = d.iter().map(|x| x.0.range()).collect();
    ranges.sort_by(f64::total_cmp);
    let n = d.len().max(1) as f64;
    let five = ranges.len().min(5).max(1);
    MethodSummary {
        best_five_range: ranges.iter().take(five).sum::<f64>() / five as f64,
        mean_abs: d.iter().map(|x| x.0.mean_abs).sum::<f64>() / n,
        p95_abs: d.iter().map(|x| x.0.p95_abs).sum::<f64>() / n,
        worst_range: ranges.last().copied().unwrap_or(0.0),
        seconds_per_prediction: d.iter().map(|x| x.1).sum::<f64>() / n,
    }
}
