//! Craniofacial templates (seed 001 §4): the reference mask M0 matched onto
//! every other subject's mask, M_i = (I + u_i)(M0) — the matching of §3
//! onto the domain between the subject's skin and skull, ears and neck rim
//! left out of the load (remark 3.1) — kept as displacement fields on M0's
//! connectivity, and their convex combinations W = (I + Σ α_i u_i)(M0).

use super::cache::{file_hash, Cache, Key};
use super::database::{Member, Members};
use super::matched::{cached_match, is_cached, MatchInfo};
use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::matching::{concatenate, GridSpacing, MatchOptions, OntoOptions};
use crate::mesh::{labels, quality, DataArray, TetMesh};
use nalgebra::Vector3;
use std::path::Path;

/// How the templates are matched.
#[derive(Clone, Debug, PartialEq)]
pub struct TemplateOptions {
    /// The signed-distance grid: the mask's target diagonal over this many
    /// cells (the descent's chord error is larger than the grid's below ~150).
    pub divisions: f64,
    pub max_iterations: usize,
    /// Stop below this fraction of the grid spacing (`MatchOptions::stop_error`).
    pub stop_error: f64,
    /// Similarity ICP of M0's boundary onto the subject's surfaces first (its
    /// displacement is part of u_i): subjects of other sizes. Without it the
    /// 26-subject phantom's S04 (15 % larger than S00, 9.5 mm apart) stopped
    /// at a 1.36 mm boundary error with flattened tets; with it, 0.009 mm.
    pub align: bool,
}

impl Default for TemplateOptions {
    fn default() -> Self {
        TemplateOptions {
            divisions: 150.0,
            max_iterations: 120,
            stop_error: 0.02,
            align: true,
        }
    }
}

impl TemplateOptions {
    /// Options a study sweeps, checked: `divisions` in [20, 1000] (beyond,
    /// the grid is too coarse to follow a face or too large to hold),
    /// `max_iterations` ≥ 1, `stop_error` in (0, 1).
    pub fn new(
        divisions: f64,
        max_iterations: usize,
        stop_error: f64,
        align: bool,
    ) -> Result<Self> {
        if !(20.0..=1000.0).contains(&divisions) {
            return Err(Error::input(format!(
                "matching grid divisions {divisions}: give 20 to 1000 (the default 150)"
            )));
        }
        if max_iterations == 0 {
            return Err(Error::input(
                "matching iterations must be at least 1 (the default 120)",
            ));
        }
        if !(stop_error > 0.0 && stop_error < 1.0) {
            return Err(Error::input(format!(
                "matching stop error {stop_error}: give a fraction of the grid spacing in (0, 1) (the default 0.02)"
            )));
        }
        Ok(TemplateOptions {
            divisions,
            max_iterations,
            stop_error,
            align,
        })
    }
}

/// One template: the matching of M0 onto subject `id`'s mask.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TemplateInfo {
    pub id: String,
    pub bmi: f64,
    #[serde(flatten)]
    pub matching: MatchInfo,
}

/// The reference mask and every subject's displacement on it (the
/// reference's own is zero).
#[derive(Clone, Debug)]
pub struct Templates {
    pub reference: String,
    pub mesh: TetMesh,
    pub info: Vec<TemplateInfo>,
    pub displacement: Vec<Vec<Vector3<f64>>>,
}

/// The JSON index written beside the templates' `.vtu`.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Index {
    pub format: String,
    pub reference: String,
    pub templates: Vec<TemplateInfo>,
}

const FORMAT: &str = "masque-templates 1";

impl Templates {
    /// The reference's mask and the matchings of it onto each subject in
    /// `only` (None: every subject), reused from `cache` when they are
    /// there. `say` gets a line per matching.
    pub fn build(
        members: &Members,
        reference: &str,
        only: Option<&[String]>,
        opts: &TemplateOptions,
        cache: &Cache,
        say: &(dyn Fn(&str) + Sync),
    ) -> Result<Self> {
        let r = members.get(reference)?;
        let mesh = r.read_mask()?;
        let ref_hash = file_hash(&r.mask)?;
        if let Some(only) = only {
            for id in only {
                members.get(id)?;
            }
        }
        let mut t = Templates {
            reference: reference.to_string(),
            mesh,
            info: Vec::new(),
            displacement: Vec::new(),
        };
        let chosen: Vec<&Member> = members
            .list
            .iter()
            .filter(|m| only.is_none_or(|o| o.contains(&m.id)))
            .collect();
        let uncached = check_uncached(&chosen, reference, &ref_hash, opts, cache)?;
        if uncached > 0 {
            super::footprint::Footprint::of(&t.mesh, uncached, opts.divisions)?
                .check("the template matchings")?;
        }
        // The matchings a few at a time (`units`); the reference's own is the identity.
        let done = super::units::each(chosen.len(), |n| {
            let m = chosen[n];
            if m.id == reference {
                let info = TemplateInfo {
                    id: m.id.clone(),
                    bmi: m.bmi,
                    matching: MatchInfo::identity(quality::min_scaled_jacobian(&t.mesh)),
                };
                return Ok((info, vec![Vector3::zeros(); t.mesh.vertices.len()]));
            }
            say(&format!("matching {reference} onto {}", m.id));
            let (info, u, computed) = template_matching(&t.mesh, &ref_hash, m, opts, cache)?;
            let g = &info.matching;
            say(&format!(
                "  {reference} onto {}: boundary error {:.4} (max {}) after {} iterations, min scaled Jacobian {:.3}{}",
                m.id,
                g.final_error,
                g.final_max_abs.map_or("?".into(), |m| format!("{m:.2}")),
                g.iterations,
                g.min_scaled_jacobian,
                if computed { format!(", {:.0} s", g.seconds) } else { " (from the cache)".to_string() }
            ));
            Ok((info, u))
        })?;
        for (info, u) in done {
            t.info.push(info);
            t.displacement.push(u);
        }
        Ok(t)
    }

    /// The index of subject `id` (an error lists the templates).
    pub fn position(&self, id: &str) -> Result<usize> {
        self.info.iter().position(|i| i.id == id).ok_or_else(|| {
            Error::input(format!(
                "no template '{id}' (templates: {})",
                self.info
                    .iter()
                    .map(|i| i.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    }

    /// M0 with one point array `u_<id>` per template, and the index.
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut m = self.mesh.clone();
        for (i, u) in self.info.iter().zip(&self.displacement) {
            m.data
                .set_point(DataArray::vectors(&format!("u_{}", i.id), u));
        }
        let index = Index {
            format: FORMAT.into(),
            reference: self.reference.clone(),
            templates: self.info.clone(),
        };
        let text =
            serde_json::to_string_pretty(&index).map_err(|e| Error::Numerical(e.to_string()))?;
        crate::io::write_tet_mesh(path, &m)?;
        crate::io::write_text(&crate::io::side_file(path, "index.json"), &text)
    }

    /// Read what [`write`](Self::write) wrote.
    pub fn read(path: &Path) -> Result<Self> {
        let index_path = crate::io::side_file(path, "index.json");
        if path.is_file() && !index_path.exists() {
            return Err(Error::input(format!(
                "{}: not a templates file — `masque templates` writes one with its index {} beside it",
                path.display(),
                index_path.display()
            )));
        }
        let text = std::fs::read_to_string(&index_path).map_err(|e| Error::io(&index_path, e))?;
        let index: Index = serde_json::from_str(&text)
            .map_err(|e| Error::input(format!("{}: {e}", index_path.display())))?;
        if index.format != FORMAT {
            return Err(Error::input(format!(
                "{}: format '{}', expected '{FORMAT}'",
                index_path.display(),
                index.format
            )));
        }
        let mut mesh = crate::io::read_tet_mesh(path)?;
        let mut displacement = Vec::new();
        for i in &index.templates {
            let name = format!("u_{}", i.id);
            let u = mesh
                .data
                .point(&name)
                .and_then(|a| a.to_vectors())
                .ok_or_else(|| {
                    Error::input(format!(
                        "{}: the index names template {} but the mesh has no vector point data '{name}'",
                        path.display(),
                        i.id
                    ))
                })?;
            displacement.push(u);
        }
        mesh.data.point.retain(|a| !a.name.starts_with("u_"));
        Ok(Templates {
            reference: index.reference,
            mesh,
            info: index.templates,
            displacement,
        })
    }
}

/// Check every subject whose matching is not in the cache before any is
/// computed ([`Member::check_consistent`]): a bad file stops the run before
/// it starts, not after the matchings before it. Returns how many are
/// not in the cache.
fn check_uncached(
    chosen: &[&Member],
    reference: &str,
    ref_hash: &str,
    opts: &TemplateOptions,
    cache: &Cache,
) -> Result<usize> {
    let mut uncached = 0;
    for m in chosen.iter().filter(|m| m.id != reference) {
        let (name, key, onto) = template_unit(ref_hash, m, opts)?;
        if !is_cached(&name, key, &onto, cache) {
            m.check_consistent(&m.read_mask()?, &m.read_skull()?, &m.read_face()?)?;
            uncached += 1;
        }
    }
    Ok(uncached)
}

/// The cache unit of the matching of the reference (mask file hash
/// `ref_hash`) onto member `m`: its name, key and options.
fn template_unit(
    ref_hash: &str,
    m: &Member,
    opts: &TemplateOptions,
) -> Result<(String, Key, OntoOptions)> {
    let onto = OntoOptions {
        matching: MatchOptions {
            exclude_patches: vec![labels::EARS, labels::RIM],
            max_iterations: opts.max_iterations,
            stop_error: opts.stop_error,
            ..Default::default()
        },
        spacing: GridSpacing::Divisions(opts.divisions),
        align: opts.align,
        measure: false,
        reach: Default::default(),
    };
    let key = Key::new("template matching")
        .with(ref_hash)
        .with(&m.target_hash()?);
    Ok((format!("template_{}", m.id), key, onto))
}

/// The matching of `reference` onto member `m`'s mask domain, through the
/// cache, and whether it was computed (not read back).
fn template_matching(
    reference: &TetMesh,
    ref_hash: &str,
    m: &Member,
    opts: &TemplateOptions,
    cache: &Cache,
) -> Result<(TemplateInfo, Vec<Vector3<f64>>, bool)> {
    let computed = std::sync::atomic::AtomicBool::new(false);
    let (name, key, onto) = template_unit(ref_hash, m, opts)?;
    let (matching, u) = cached_match(&name, key, reference, &onto, cache, || {
        computed.store(true, std::sync::atomic::Ordering::Relaxed);
        // (`check_uncached` has checked the subject's files.)
        let (face, skull) = (m.read_face()?, m.read_skull()?);
        let domain = Domain::between(m.face_distance()?, m.skull_distance()?)
            .map_err(|e| e.in_file(&m.face))?;
        Ok((domain, concatenate(&[&face, &skull])))
    })?;
    let info = TemplateInfo {
        id: m.id.clone(),
        bmi: m.bmi,
        matching,
    };
    Ok((info, u, computed.into_inner()))
}

/// How far from 1 the weights of [`average`] may sum (rounded thirds).
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-3 * (1.0 + 1e-9);

/// The convex combination Σ α_i u_i of the templates (seed §4: α_i ∈ [0, 1],
/// Σ α_i = 1): refused otherwise, naming the weights. A sum within
/// [`WEIGHT_SUM_TOLERANCE`] of 1 (0.333 three times) is taken as meant and
/// the weights divided by it.
pub fn average(t: &Templates, weights: &[(String, f64)]) -> Result<Vec<Vector3<f64>>> {
    let sum: f64 = weights.iter().map(|w| w.1).sum();
    if let Some((id, a)) = weights.iter().find(|w| !(w.1 >= 0.0 && w.1 <= 1.0)) {
        return Err(Error::input(format!(
            "weight {id}={a}: a convex combination needs weights in [0, 1]"
        )));
    }
    for (i, (id, _)) in weights.iter().enumerate() {
        if weights[..i].iter().any(|w| &w.0 == id) {
            return Err(Error::input(format!("weight {id} is given twice")));
        }
    }
    if !((sum - 1.0).abs() <= WEIGHT_SUM_TOLERANCE) {
        return Err(Error::input(format!(
            "the weights sum to {sum}, not 1 within 0.001 (a convex combination)"
        )));
    }
    let mut w = vec![Vector3::zeros(); t.mesh.vertices.len()];
    for (id, a) in weights {
        let u = &t.displacement[t.position(id)?];
        for (x, d) in w.iter_mut().zip(u) {
            *x += d * (*a / sum);
        }
    }
    Ok(w)
}

/// The shape (I + Σ α_i u_i)(M0) of the convex combination `weights`
/// ([`average`]) with its `displacement`; refused when it inverts a tet
/// (templates that are not compatible).
pub fn shape(t: &Templates, weights: &[(String, f64)]) -> Result<TetMesh> {
    let u = average(t, weights)?;
    let mut m = t.mesh.clone();
    for (p, d) in m.vertices.iter_mut().zip(&u) {
        *p += d;
    }
    m.data.set_point(DataArray::vectors("displacement", &u));
    if let Some((tet, v)) = quality::first_non_positive_tet(&m) {
        return Err(Error::input(format!(
            "the combination inverts tet {tet} (volume {v:.3e}); the templates are not compatible"
        )));
    }
    Ok(m)
}

/// Equal weights over every template.
pub fn mean_weights(t: &Templates) -> Vec<(String, f64)> {
    let n = t.info.len() as f64;
    t.info.iter().map(|i| (i.id.clone(), 1.0 / n)).collect()
}

/// Parse `S01=0.5,S02=0.5`.
pub fn parse_weights(text: &str) -> Result<Vec<(String, f64)>> {
    text.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|part| {
            let (id, v) = part.split_once('=').ok_or_else(|| {
                Error::input(format!("weight '{part}': write ID=VALUE (S01=0.5)"))
            })?;
            let v: f64 = v.trim().parse().map_err(|_| {
                Error::input(format!("weight '{part}': '{}' is not a number", v.trim()))
            })?;
            Ok((id.trim().to_string(), v))
        })
        .collect()
}
