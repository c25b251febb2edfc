//! Leave-one-out validation (seed 001 §5): each subject k in turn is the
//! unknown; its face is predicted from its skull with the other subjects'
//! templates and compared with its true face by the discrepancy
//! D(Γ, Γ0) = ((1/|Γ|) ∫_Γ d²(x, Γ0))^{1/2} (`geometry::distance`), as the
//! seed's Table 1: (1) database skulls vs the unknown skull, (2) database
//! faces vs the unknown face, (3) transported faces vs the unknown face,
//! (4) database faces vs the predicted face — min, mean, max over the
//! templates — and D between the predicted and the true face both ways.
//!
//! Cost: the N matchings of M0 are computed once and shared by every fold;
//! each template's stiffness is factorised once and every fold is a
//! back-substitution; every unit lands in the cache.

use super::cache::{file_hash, Cache, Key};
use super::database::{face_of, Members};
use super::footprint::Footprint;
use super::predict::{skull_target, transport_faces, Prediction, Reference, SkullTarget};
use super::skull::SkullOptions;
use super::templates::TemplateOptions;
use super::units;
use crate::error::{Error, Result};
use crate::geometry::{SignMethod, SignedDistance, TriangleIndex};
use crate::mesh::{labels, DataArray, TriMesh};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// The quadrature spacing of D on a surface: its longest edge, so that each
/// triangle gets the degree-2 three-point rule once (the faces' triangles
/// are a few mm, the distances between faces vary slowly over one: on two
/// level-5 phantom faces, sampling at 1 mm moved D by 3e-5 relative, at
/// 18 times the cost).
pub fn quadrature_h(s: &TriMesh) -> f64 {
    let mut h = 0.0f64;
    for t in &s.triangles {
        for k in 0..3 {
            h = h.max((s.vertices[t[k]] - s.vertices[t[(k + 1) % 3]]).norm());
        }
    }
    h.max(1e-12)
}

/// D(a → b), one-sided, area-weighted, to a surface already indexed.
fn discrepancy(a: &TriMesh, b: &TriangleIndex) -> f64 {
    crate::geometry::distance::discrepancy(a, b, quadrature_h(a))
}

/// Min, mean and max of a row of Table 1.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Stat {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

impl Stat {
    pub fn of(v: &[f64]) -> Self {
        Stat {
            min: v.iter().cloned().fold(f64::INFINITY, f64::min),
            mean: v.iter().sum::<f64>() / v.len().max(1) as f64,
            max: v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// The signed error of a predicted face over a set of its vertices.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct RegionError {
    /// Area-weighted mean of |e| and RMS of e (mm).
    pub mean_abs: f64,
    pub rms: f64,
    /// Area shares with |e| ≤ 1 mm and ≤ 2.5 mm.
    pub within_1mm: f64,
    pub within_2_5mm: f64,
}

/// One fold: subject `subject` left out.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Fold {
    pub subject: String,
    /// The skull the reference skull volume started from: the reference
    /// itself, or, for the reference's own fold, S0 carried onto another subject.
    pub reference: String,
    pub templates: usize,
    /// Table 1 rows (1)–(4).
    pub skulls: Stat,
    pub faces: Stat,
    pub transported: Stat,
    pub faces_to_prediction: Stat,
    /// D(predicted → true), D(true → predicted).
    pub predicted_to_true: f64,
    pub true_to_predicted: f64,
    /// The transport brought every template's face closer (row 3 < row 2, template by template).
    pub every_face_closer: bool,
    /// Rank of the true face among all the database's faces by D(predicted → face) (1: nearest).
    pub rank: usize,
    pub all: RegionError,
    /// Ears, eyes and the neck cut excluded.
    pub region_of_interest: RegionError,
    /// Pearson correlation of the spread and |e| over the vertices, and the
    /// area share where |e| ≤ 2 × spread.
    pub spread_correlation: f64,
    pub within_two_spreads: f64,
    pub inverted: usize,
    pub skull_matching_error: f64,
    /// The phantom's floor for this subject (`db.toml` `tissue_floor`):
    /// D from its face to the face of its skull with mean soft tissue.
    #[serde(default)]
    pub tissue_floor: Option<f64>,
}

/// Seconds of each phase of this run (units reused from the cache cost ~0).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub matchings_s: f64,
    pub skull_matchings_s: f64,
    pub transports_s: f64,
    pub measures_s: f64,
    pub total_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub folds: usize,
    pub predicted_to_true: Stat,
    pub transported: Stat,
    pub faces: Stat,
    pub rank_one: usize,
    pub every_face_closer: usize,
    /// D(predicted → true) < min of row (2) (the criterion).
    pub closer_than_every_database_face: usize,
    /// D(true → predicted) < min of row (4): the prediction is nearer the
    /// true face than to any other database face (the seed's criterion).
    pub nearer_than_every_database_face: usize,
    pub region_of_interest_mean_abs: Stat,
    pub region_of_interest_within_2_5mm: Stat,
    /// Over the folds whose subject has a floor.
    pub tissue_floor: Option<Stat>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LooReport {
    pub reference: String,
    /// The tissue's Poisson ratio in the transports.
    pub poisson: f64,
    pub subjects: usize,
    pub folds: Vec<Fold>,
    pub summary: Summary,
    /// Excluded from the region of interest: the ears patch, the vertices
    /// within `eye_radius` of each eye centre and within `neck_margin` of the neck rim.
    pub eye_radius: f64,
    pub neck_margin: f64,
    pub timings: Timings,
    pub units_reused: usize,
    pub units_computed: usize,
}

#[derive(Clone, Debug)]
pub struct LooOptions {
    pub reference: Option<String>,
    pub subjects: Option<Vec<String>>,
    pub templates: TemplateOptions,
    pub skull: SkullOptions,
    /// The tissue's Poisson ratio in the transports.
    pub poisson: f64,
}

impl Default for LooOptions {
    fn default() -> Self {
        LooOptions {
            reference: None,
            subjects: None,
            templates: TemplateOptions::default(),
            skull: SkullOptions::default(),
            poisson: super::transport::POISSON,
        }
    }
}

/// The region of interest on the reference face (shared by every
/// prediction): not the ears, not within `eye_radius` of an eye, not within
/// `neck` of the rim.
struct Roi {
    keep: Vec<bool>,
    eye_radius: f64,
    neck: f64,
}

fn region_of_interest(mask: &crate::mesh::TetMesh, landmarks: &Path) -> Result<Roi> {
    let face = &face_of(mask).surface;
    let lm = crate::io::landmarks::read(landmarks)?;
    let get = |name: &str| {
        lm.iter()
            .find(|l| l.name == name && l.surface.as_deref().is_none_or(|s| s == "face" || s == "skin"))
            .map(|l| l.point)
            .ok_or_else(|| {
                Error::input(format!(
                    "{}: no face landmark '{name}' (the eyes are placed from orbitale_l, orbitale_r, nasion)",
                    landmarks.display()
                ))
            })
    };
    let (ol, or, na) = (get("orbitale_l")?, get("orbitale_r")?, get("nasion")?);
    // They must be this face's: another subject's landmarks (a copied file)
    // lie millimetres off it and move the regions left out.
    let index = TriangleIndex::new(face)?;
    let tolerance = 0.02 * (ol - or).norm();
    for (name, p) in [("orbitale_l", ol), ("orbitale_r", or), ("nasion", na)] {
        let d = index.closest_point(&p).distance;
        if d > tolerance {
            return Err(Error::input(format!(
                "{}: face landmark '{name}' lies {d:.2} from the reference's face (more than 2 % of the \
                 orbitales' distance, {tolerance:.2}): are these another subject's landmarks?",
                landmarks.display()
            )));
        }
    }
    // The eye's centre lies about as far above orbitale (the lowest point
    // of the orbit's rim) as nasion lies above the orbitales' midpoint.
    let up = na - nalgebra::center(&ol, &or);
    let eyes = [ol + up * 0.8, or + up * 0.8];
    let eye_radius = 0.3 * (ol - or).norm();
    let neck = 0.4 * (ol - or).norm();
    let rim: Vec<Point3<f64>> = {
        let m = mask;
        let mut on = vec![false; m.vertices.len()];
        for (f, &p) in m.faces.iter().zip(&m.face_patches) {
            if p == labels::RIM {
                f.iter().for_each(|&v| on[v] = true);
            }
        }
        (0..m.vertices.len())
            .filter(|&v| on[v])
            .map(|v| m.vertices[v])
            .collect()
    };
    let mut keep = vec![true; face.vertices.len()];
    for (t, &p) in face.triangles.iter().zip(&face.patches) {
        if p == labels::EARS {
            t.iter().for_each(|&v| keep[v] = false);
        }
    }
    for (k, p) in face.vertices.iter().enumerate() {
        if eyes.iter().any(|e| (p - e).norm() < eye_radius)
            || rim.iter().any(|q| (p - q).norm() < neck)
        {
            keep[k] = false;
        }
    }
    Ok(Roi {
        keep,
        eye_radius,
        neck,
    })
}

/// Per-vertex areas (a third of each adjacent triangle's).
fn vertex_areas(s: &TriMesh) -> Vec<f64> {
    let mut a = vec![0.0; s.vertices.len()];
    for t in &s.triangles {
        let [p, q, r] = t.map(|i| s.vertices[i]);
        let area = 0.5 * (q - p).cross(&(r - p)).norm();
        t.iter().for_each(|&v| a[v] += area / 3.0);
    }
    a
}

fn region_error(e: &[f64], area: &[f64], keep: impl Fn(usize) -> bool) -> RegionError {
    let (mut w, mut abs, mut sq, mut one, mut two) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (k, (&x, &a)) in e.iter().zip(area).enumerate() {
        if !keep(k) {
            continue;
        }
        w += a;
        abs += a * x.abs();
        sq += a * x * x;
        if x.abs() <= 1.0 {
            one += a;
        }
        if x.abs() <= 2.5 {
            two += a;
        }
    }
    let w = w.max(1e-300);
    RegionError {
        mean_abs: abs / w,
        rms: (sq / w).sqrt(),
        within_1mm: one / w,
        within_2_5mm: two / w,
    }
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt().max(1e-300)
}

/// What every fold compares against: each subject's skull, face (its
/// mask's face patches) and the signed distance to its skin.
struct Truth {
    skulls: Vec<TriMesh>,
    faces: Vec<TriMesh>,
    /// The same, indexed for distance queries (built once for every fold).
    skull_index: Vec<TriangleIndex>,
    face_index: Vec<TriangleIndex>,
    hashes: Vec<String>,
    mask_hashes: Vec<String>,
}

/// Run the leave-one-out study, every unit through `cache`; the report
/// and each fold's error map (write them with [`LooReport::write`]).
/// Check its memory first with [`footprint`] (the CLI does, before it
/// replaces an earlier run's folder): the symbolic analysis it runs is not
/// repeated here.
pub fn leave_one_out(
    members: &Members,
    opts: &LooOptions,
    cache: &Cache,
    say: &(dyn Fn(&str) + Sync),
) -> Result<(LooReport, Vec<TriMesh>)> {
    let t0 = Instant::now();
    let (reference, folds) = reference_and_folds(members, opts)?;
    // Every subject's skull and face first: a bad file is found before any work.
    say("reading the subjects' skulls and faces");
    let truth = read_truth(members)?;
    // The reference's landmarks checked before any matching.
    let ref_member = members.get(&reference)?;
    let roi = region_of_interest(&ref_member.read_mask()?, &ref_member.landmarks)?;
    let mut timings = Timings::default();
    let t = Instant::now();
    let r = Reference::build(members, &reference, &opts.templates, cache, say)?;
    timings.matchings_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    // The reference's own fold after the others: it starts from another
    // subject's skull matching, then in the cache (not computed twice at once).
    let (mine, others): (Vec<usize>, Vec<usize>) =
        (0..folds.len()).partition(|&n| folds[n] == reference);
    let skull_fold = |o: usize, n: usize| {
        let k = &folds[n];
        say(&format!(
            "[{}/{}] skull matching onto {k}",
            o + 1,
            folds.len()
        ));
        Ok((n, fold_skull(&r, members, &truth, k, &opts.skull, cache)?))
    };
    let mut by_fold = units::each(others.len(), |o| skull_fold(o, others[o]))?;
    for n in mine {
        by_fold.push(skull_fold(by_fold.len(), n)?);
    }
    by_fold.sort_by_key(|x| x.0);
    let (skulls, starts): (Vec<_>, Vec<_>) = by_fold.into_iter().map(|x| x.1).unzip();
    timings.skull_matchings_s = t.elapsed().as_secs_f64();
    // Transports: every template i ≠ k onto every fold's skull k.
    let t = Instant::now();
    let jobs = transport_jobs(&r, &folds);
    let transported = transport_faces(&r, &jobs, &skulls, opts.poisson, cache, say)?;
    timings.transports_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (report_folds, maps): (Vec<_>, Vec<_>) = units::each(folds.len(), |s| {
        let k = &folds[s];
        say(&format!("[{}/{}] measuring fold {k}", s + 1, folds.len()));
        let faces: Vec<_> = jobs
            .iter()
            .zip(&transported)
            .filter(|(j, _)| j.1 == s)
            .map(|(_, t)| t.clone())
            .collect();
        measure_fold(
            members, &roi, &truth, k, &starts[s], &skulls[s], faces, cache,
        )
    })?
    .into_iter()
    .unzip();
    timings.measures_s = t.elapsed().as_secs_f64();
    timings.total_s = t0.elapsed().as_secs_f64();
    let (reused, computed) = cache.counts();
    let report = LooReport {
        poisson: opts.poisson,
        summary: summarise(&report_folds, &reference),
        reference,
        subjects: members.list.len(),
        folds: report_folds,
        eye_radius: roi.eye_radius,
        neck_margin: roi.neck,
        timings,
        units_reused: reused,
        units_computed: computed,
    };
    Ok((report, maps))
}

/// The most units a leave-one-out runs in one phase (each fold's skull
/// matching, each template's transports, each matching).
fn units_of(members: &Members, folds: &[String]) -> usize {
    folds.len().max(members.list.len() - 1)
}

/// The memory a leave-one-out of `opts` would hold at once, without running
/// it ([`Footprint`]; `masque loo --footprint`), after the same checks of
/// its options.
pub fn footprint(members: &Members, opts: &LooOptions) -> Result<Footprint> {
    let (reference, folds) = reference_and_folds(members, opts)?;
    super::footprint::of_reference(
        members,
        Some(&reference),
        units_of(members, &folds),
        opts.templates.divisions,
    )
}

/// The options checked before any work: ν, the reference, the folds (not
/// the reference's alone).
fn reference_and_folds(members: &Members, opts: &LooOptions) -> Result<(String, Vec<String>)> {
    // A ν outside (−1, ½) refused now, not after the matchings.
    crate::fem::Material::new(1.0, opts.poisson)?;
    let reference = members.reference(opts.reference.as_deref())?.id.clone();
    let folds = fold_subjects(members, opts.subjects.as_deref())?;
    if folds.iter().all(|k| *k == reference) {
        return Err(Error::input(format!(
            "the only fold asked for is the reference's own ({reference}), which the summary leaves out \
             (its templates are its own mask): add another subject to --subjects"
        )));
    }
    Ok((reference, folds))
}

/// The subjects left out in turn: `subjects` (each once, each in the
/// database) or every subject.
pub fn fold_subjects(members: &Members, subjects: Option<&[String]>) -> Result<Vec<String>> {
    let Some(s) = subjects else {
        return Ok(members.ids());
    };
    if s.is_empty() {
        return Err(Error::input("--subjects names no subject"));
    }
    for (i, id) in s.iter().enumerate() {
        members.get(id)?;
        if s[..i].contains(id) {
            return Err(Error::input(format!("--subjects names {id} twice")));
        }
    }
    Ok(s.to_vec())
}

/// The skull matching of fold `k` and what it started from: S0 onto k's
/// skull, or, for the reference's own fold (S0 is k's skull), S0 first
/// carried onto another subject's skull (R') and matched on from there.
fn fold_skull(
    r: &Reference,
    members: &Members,
    truth: &Truth,
    k: &str,
    opts: &SkullOptions,
    cache: &Cache,
) -> Result<(SkullTarget, String)> {
    let index = |id: &str| members.list.iter().position(|m| m.id == id).unwrap();
    let onto = |start: &crate::mesh::TetMesh, start_key: &str, id: &str, name: &str| {
        let i = index(id);
        skull_target(
            r,
            start,
            start_key,
            &truth.skulls[i],
            &truth.hashes[i],
            name,
            opts,
            cache,
        )
    };
    let reference = &r.templates.reference;
    if k != reference {
        let (target, _) = onto(&r.skull_volume, &r.skull_key, k, k)?;
        return Ok((target, reference.clone()));
    }
    let other = &members.list.iter().find(|m| m.id != *k).unwrap().id;
    let (_, u) = onto(&r.skull_volume, &r.skull_key, other, other)?;
    let mut start = r.skull_volume.clone();
    for (p, d) in start.vertices.iter_mut().zip(&u) {
        *p += d;
    }
    let start_key = Key::new("S0 carried")
        .with(&r.skull_key)
        .with(&truth.hashes[index(other)])
        .hex();
    let (target, _) = onto(&start, &start_key, k, &format!("{k}_from_{other}"))?;
    Ok((target, format!("{reference} carried onto {other}")))
}

/// The transport jobs (template, fold): every template i ≠ k onto every
/// fold k's skull.
fn transport_jobs(r: &Reference, folds: &[String]) -> Vec<(usize, usize)> {
    let mut jobs = Vec::new();
    for (s, k) in folds.iter().enumerate() {
        for (i, info) in r.templates.info.iter().enumerate() {
            if info.id != *k {
                jobs.push((i, s));
            }
        }
    }
    jobs
}

fn read_truth(members: &Members) -> Result<Truth> {
    let mut t = Truth {
        skulls: Vec::new(),
        faces: Vec::new(),
        skull_index: Vec::new(),
        face_index: Vec::new(),
        hashes: Vec::new(),
        mask_hashes: Vec::new(),
    };
    for m in &members.list {
        let skull = m.read_skull()?;
        let mask = m.read_mask()?;
        m.check_consistent(&mask, &skull, &m.read_face()?)?;
        let face = face_of(&mask).surface;
        t.skull_index
            .push(TriangleIndex::new(&skull).map_err(|e| e.in_file(&m.skull))?);
        t.face_index
            .push(TriangleIndex::new(&face).map_err(|e| e.in_file(&m.mask))?);
        t.skulls.push(skull);
        t.faces.push(face);
        t.hashes.push(file_hash(&m.skull)?);
        t.mask_hashes.push(file_hash(&m.mask)?);
    }
    Ok(t)
}

/// The measures of fold `k` (through the cache) and its error map: the
/// predicted face with point data `error` (signed distance to the true
/// skin, mm), `spread` and `region_of_interest`.
#[allow(clippy::too_many_arguments)]
fn measure_fold(
    members: &Members,
    roi: &Roi,
    truth: &Truth,
    k: &str,
    start_from: &str,
    skull: &SkullTarget,
    transported: Vec<super::predict::Transported>,
    cache: &Cache,
) -> Result<(Fold, TriMesh)> {
    let ki = members.list.iter().position(|m| m.id == k).unwrap();
    let ids: Vec<usize> = transported
        .iter()
        .map(|t| {
            members
                .list
                .iter()
                .position(|m| m.id == t.template)
                .unwrap()
        })
        .collect();
    let weights = vec![1.0 / transported.len() as f64; transported.len()];
    let inverted = transported.iter().map(|t| t.inverted).sum();
    let pred = Prediction::mean(transported, &weights);
    // The signed error: distance to the true skin, positive outside it.
    let skin = SignedDistance::new(&members.list[ki].read_face()?, SignMethod::Pseudonormal)?;
    let error: Vec<f64> = {
        use rayon::prelude::*;
        pred.face
            .vertices
            .par_iter()
            .map(|p| skin.distance(p))
            .collect()
    };
    let mut map = pred.face.clone();
    map.data
        .set_point(DataArray::scalars("error", error.clone()));
    map.data.set_point(DataArray::labels(
        "region_of_interest",
        roi.keep.iter().map(|&b| b as i32).collect(),
    ));
    let key = fold_key(members, roi, truth, ki, skull, &pred)?;
    let (fold, _) = cache.unit(&format!("fold_{k}"), &key, || {
        let fold = Fold {
            subject: k.to_string(),
            reference: start_from.to_string(),
            inverted,
            skull_matching_error: skull.info.final_error,
            tissue_floor: members.list[ki].tissue_floor,
            ..measure(truth, roi, ki, &ids, &pred, &error)?
        };
        Ok((fold, Vec::new()))
    })?;
    let fold = Fold {
        reference: start_from.to_string(),
        tissue_floor: members.list[ki].tissue_floor,
        ..fold
    };
    Ok((fold, map))
}

/// Everything fold `ki`'s measures read: the transported faces, every
/// subject's skull and mask, k's skin, the region of interest.
fn fold_key(
    members: &Members,
    roi: &Roi,
    truth: &Truth,
    ki: usize,
    skull: &SkullTarget,
    pred: &Prediction,
) -> Result<Key> {
    let mut key = Key::new("fold: D by one three-point rule per triangle, rank by row 4")
        .with(&skull.key)
        .with(&file_hash(&members.list[ki].face)?)
        .with(&format!("{:?}", roi.keep));
    for h in truth.hashes.iter().chain(&truth.mask_hashes) {
        key = key.with(h);
    }
    for t in &pred.transported {
        key = key
            .with(&t.template)
            .with(&super::cache::points_hash(&t.face.vertices));
    }
    Ok(key)
}

/// Table 1's rows, D both ways, the rank and the region errors of the
/// prediction `pred` of subject `ki` from the templates of subjects `ids`
/// (`error`: its signed distance to the true skin per vertex); the fold's
/// names and counts are the caller's.
fn measure(
    truth: &Truth,
    roi: &Roi,
    ki: usize,
    ids: &[usize],
    pred: &Prediction,
    error: &[f64],
) -> Result<Fold> {
    let row = |f: &dyn Fn(usize) -> f64| -> Vec<f64> { (0..ids.len()).map(f).collect() };
    let (skull_k, face_k) = (&truth.skull_index[ki], &truth.face_index[ki]);
    let skulls = row(&|j| discrepancy(&truth.skulls[ids[j]], skull_k));
    let faces = row(&|j| discrepancy(&truth.faces[ids[j]], face_k));
    let moved = row(&|j| discrepancy(&pred.transported[j].face, face_k));
    let pred_index = TriangleIndex::new(&pred.face)?;
    let to_pred = row(&|j| discrepancy(&truth.faces[ids[j]], &pred_index));
    let true_to_pred = discrepancy(&truth.faces[ki], &pred_index);
    let pred_to_true = discrepancy(&pred.face, face_k);
    // Identification: the true face's rank among all the database's
    // faces by D(face → prediction), the direction of row (4).
    let rank = 1 + to_pred.iter().filter(|&&x| x < true_to_pred).count();
    let area = vertex_areas(&pred.face);
    let abs: Vec<f64> = error.iter().map(|e| e.abs()).collect();
    let within_two = {
        let (mut w, mut a) = (0.0f64, 0.0f64);
        for ((e, s), x) in abs.iter().zip(&pred.spread).zip(&area) {
            a += x;
            if *e <= 2.0 * s {
                w += x;
            }
        }
        w / a.max(1e-300)
    };
    Ok(Fold {
        subject: String::new(),
        reference: String::new(),
        templates: ids.len(),
        skulls: Stat::of(&skulls),
        faces: Stat::of(&faces),
        transported: Stat::of(&moved),
        faces_to_prediction: Stat::of(&to_pred),
        predicted_to_true: pred_to_true,
        true_to_predicted: true_to_pred,
        every_face_closer: moved.iter().zip(&faces).all(|(m, f)| m < f),
        rank,
        all: region_error(error, &area, |_| true),
        region_of_interest: region_error(error, &area, |v| roi.keep[v]),
        spread_correlation: pearson(&pred.spread, &abs),
        within_two_spreads: within_two,
        inverted: 0,
        skull_matching_error: f64::NAN,
        tissue_floor: None,
    })
}

/// The summary over the folds whose subject is not the reference: in the
/// reference's own fold the templates are its mask matched onto the others,
/// and what the matching does not pin (the ears and the neck rim, left out
/// of the load; the nodes' places along the surfaces) is still its own.
fn summarise(all: &[Fold], reference: &str) -> Summary {
    let folds: Vec<Fold> = all
        .iter()
        .filter(|f| f.subject != reference)
        .cloned()
        .collect();
    let folds = &folds[..];
    let col = |f: &dyn Fn(&Fold) -> f64| Stat::of(&folds.iter().map(f).collect::<Vec<_>>());
    Summary {
        folds: folds.len(),
        predicted_to_true: col(&|f| f.predicted_to_true),
        transported: col(&|f| f.transported.mean),
        faces: col(&|f| f.faces.mean),
        rank_one: folds.iter().filter(|f| f.rank == 1).count(),
        every_face_closer: folds.iter().filter(|f| f.every_face_closer).count(),
        closer_than_every_database_face: folds
            .iter()
            .filter(|f| f.predicted_to_true < f.faces.min)
            .count(),
        nearer_than_every_database_face: folds
            .iter()
            .filter(|f| f.true_to_predicted < f.faces_to_prediction.min)
            .count(),
        region_of_interest_mean_abs: col(&|f| f.region_of_interest.mean_abs),
        region_of_interest_within_2_5mm: col(&|f| f.region_of_interest.within_2_5mm),
        tissue_floor: {
            let v: Vec<f64> = folds.iter().filter_map(|f| f.tissue_floor).collect();
            (!v.is_empty()).then(|| Stat::of(&v))
        },
    }
}

impl LooReport {
    /// `loo.md`: Table 1 per fold, and the summary.
    pub fn markdown(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "# Leave-one-out (seed 001 §5, Table 1)\n");
        let _ = writeln!(
            s,
            "{} subjects, reference {}, tissue ν = {}; D = ((1/|Γ|) ∫_Γ d²(x, Γ0))^½, area-weighted, mm. \
             Rows: (1) database skulls → unknown skull, (2) database faces → unknown face, \
             (3) transported faces → unknown face, (4) database faces → predicted face (min / mean / max).\n",
            self.subjects, self.reference, self.poisson
        );
        let _ = writeln!(s, "| fold | (1) skulls | (2) faces | (3) transported | (4) → predicted | D(pred→true) | D(true→pred) | rank | ROI mean \\|e\\| | ROI ≤2.5 mm | ROI ≤1 mm | spread r | ≤2 spreads |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        let st = |x: &Stat| format!("{:.2} / {:.2} / {:.2}", x.min, x.mean, x.max);
        for f in &self.folds {
            let _ = writeln!(
                s,
                "| {}{} | {} | {} | {} | {} | {:.2} | {:.2} | {} | {:.2} | {:.0} % | {:.0} % | {:.2} | {:.0} % |",
                f.subject,
                if f.reference != self.reference { format!(" (ref. {})", f.reference) } else { String::new() },
                st(&f.skulls),
                st(&f.faces),
                st(&f.transported),
                st(&f.faces_to_prediction),
                f.predicted_to_true,
                f.true_to_predicted,
                f.rank,
                f.region_of_interest.mean_abs,
                100.0 * f.region_of_interest.within_2_5mm,
                100.0 * f.region_of_interest.within_1mm,
                f.spread_correlation,
                100.0 * f.within_two_spreads,
            );
        }
        let m = &self.summary;
        let _ = writeln!(
            s,
            "\n## Summary over the {} folds other than the reference's\n\n(In the reference's own fold the templates are its mask matched onto the others: what the matching does not pin — ears, neck rim, node places — is still its own, so that fold is listed above but not counted here.)\n",
            m.folds
        );
        let _ = writeln!(s, "- D(predicted → true): {}", st(&m.predicted_to_true));
        let _ = writeln!(
            s,
            "- row (3) mean: {}; row (2) mean: {}",
            st(&m.transported),
            st(&m.faces)
        );
        let _ = writeln!(
            s,
            "- transport brought every template's face closer: {} of {} folds",
            m.every_face_closer, m.folds
        );
        let _ = writeln!(
            s,
            "- prediction closer than every database face (D(pred→true) < min row 2): {} of {}",
            m.closer_than_every_database_face, m.folds
        );
        let _ = writeln!(
            s,
            "- true face nearer the prediction than every other database face is (D(true→pred) < min row 4): {} of {}",
            m.nearer_than_every_database_face, m.folds
        );
        let _ = writeln!(
            s,
            "- identification (true face ranked first among the {} faces): {} of {}",
            self.subjects, m.rank_one, m.folds
        );
        let _ = writeln!(s, "- region of interest (ears, eyes within {:.0} mm, neck within {:.0} mm excluded): mean |e| {}; share within ±2.5 mm {}", self.eye_radius, self.neck_margin, st(&m.region_of_interest_mean_abs), st(&m.region_of_interest_within_2_5mm));
        let t = &self.timings;
        let _ = writeln!(s, "- time: matchings {:.0} s, skull matchings {:.0} s, transports {:.0} s, measures {:.0} s, total {:.0} s; cache units reused {}, computed {}", t.matchings_s, t.skull_matchings_s, t.transports_s, t.measures_s, t.total_s, self.units_reused, self.units_computed);
        s
    }
}

impl LooReport {
    /// Write per fold `folds/<k>.vtp` (the error map) and `folds/<k>.png`
    /// (its render, ±5 mm), `loo.md` and, last, `loo.json` into `dir`.
    pub fn write(&self, dir: &Path, maps: &[TriMesh]) -> Result<()> {
        for (f, map) in self.folds.iter().zip(maps) {
            crate::io::write_surface(&dir.join("folds").join(format!("{}.vtp", f.subject)), map)?;
            let e = map
                .data
                .point("error")
                .map(|a| a.magnitudes())
                .unwrap_or_default();
            let signed: Vec<f64> = match map.data.point("error").map(|a| &a.values) {
                Some(crate::mesh::DataValues::F64(v)) => v.clone(),
                _ => e,
            };
            crate::report::render_both(
                map,
                Some(crate::report::Field::Point(&signed)),
                &crate::report::RenderOptions {
                    range: Some((-5.0, 5.0)),
                    units: "mm".into(),
                    size: 400,
                    ..Default::default()
                },
            )?
            .write_png(&dir.join("folds").join(format!("{}.png", f.subject)))?;
        }
        let json =
            serde_json::to_string_pretty(self).map_err(|e| Error::Numerical(e.to_string()))?;
        // loo.json last: it says the run finished.
        crate::io::write_text(&dir.join("loo.md"), &self.markdown())?;
        crate::io::write_text(&dir.join("loo.json"), &json)
    }
}
