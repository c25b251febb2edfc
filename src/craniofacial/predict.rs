//! The prediction of a face from a skull: the skull matching u0 of the
//! reference skull onto it, each template's transport (U_i = u0 − u_i on
//! its skull), and the mean of the transported faces (they share M0's
//! connectivity: a vertex average, optionally weighted), with the spread of
//! the transported faces about it per vertex.

use super::cache::{file_hash, points_hash, surface_hash, triples, Cache, Key};
use super::database::{face_of, Members};
use super::matched::MatchInfo;
use super::skull::{match_skull, skull_nodes, SkullNodes, SkullOptions};
use super::templates::{TemplateOptions, Templates};
use super::transport::{Transport, POISSON};
use crate::error::{Error, Result};
use crate::geometry::icp::{align, IcpOptions, Similarity};
use crate::mesh::topology::SubSurface;
use crate::mesh::{DataArray, TetMesh, TriMesh};
use nalgebra::{Point3, Vector3};

/// The reference subject's pieces: its templates, its skull volume S0, the
/// pairing of its mask's skull nodes with S0's, and its face.
pub struct Reference {
    pub templates: Templates,
    pub skull_volume: TetMesh,
    /// The SHA-256 of the reference's mask file and of its skull-volume file.
    pub mask_key: String,
    pub skull_key: String,
    pub skull: SkullNodes,
    pub face: SubSurface,
}

impl Reference {
    /// Build (or reuse from `cache`) the templates of `reference` onto the
    /// subjects of `members`, and read its skull volume.
    pub fn build(
        members: &Members,
        reference: &str,
        opts: &TemplateOptions,
        cache: &Cache,
        say: &(dyn Fn(&str) + Sync),
    ) -> Result<Self> {
        let templates = Templates::build(members, reference, None, opts, cache, say)?;
        let r = members.get(reference)?;
        let skull_volume = crate::io::read_tet_mesh(&r.skull_volume)?;
        let skull = skull_nodes(
            &templates.mesh,
            &skull_volume,
            &format!("subject {} ({})", r.id, r.mask.display()),
        )?;
        let face = face_of(&templates.mesh);
        Ok(Reference {
            templates,
            skull_volume,
            mask_key: file_hash(&r.mask)?,
            skull_key: file_hash(&r.skull_volume)?,
            skull,
            face,
        })
    }

    /// Where the mask's skull nodes go under a skull matching `u0` of S0
    /// (from S0's positions `start`).
    pub fn skull_targets(&self, start: &[Point3<f64>], u0: &[Vector3<f64>]) -> Vec<Point3<f64>> {
        self.skull
            .volume
            .iter()
            .map(|&j| start[j] + u0[j])
            .collect()
    }

    /// The face of template `i` at mask node positions `x`.
    pub fn face_at(&self, x: &[Point3<f64>]) -> TriMesh {
        let mut s = self.face.surface.clone();
        s.vertices = self.face.to_volume.iter().map(|&v| x[v]).collect();
        s
    }

    /// Template `i`'s mask node positions, (I + u_i)(M0).
    pub fn template_positions(&self, i: usize) -> Vec<Point3<f64>> {
        self.templates
            .mesh
            .vertices
            .iter()
            .zip(&self.templates.displacement[i])
            .map(|(p, u)| p + u)
            .collect()
    }
}

/// An unknown skull as the transports see it: where each of the mask's
/// skull nodes must go, and a key naming it in the cache.
pub struct SkullTarget {
    pub name: String,
    pub key: String,
    pub targets: Vec<Point3<f64>>,
    pub info: MatchInfo,
}

/// Match the reference skull (from `start`, S0's positions or S0 already
/// carried onto another subject: `start_key` says which) onto `skull`.
pub fn skull_target(
    r: &Reference,
    start: &TetMesh,
    start_key: &str,
    skull: &TriMesh,
    skull_hash: &str,
    name: &str,
    opts: &SkullOptions,
    cache: &Cache,
) -> Result<(SkullTarget, Vec<Vector3<f64>>)> {
    let (info, u0) = match_skull(
        start,
        start_key,
        skull,
        skull_hash,
        opts,
        cache,
        &format!("skull_{name}"),
    )?;
    let targets = r.skull_targets(&start.vertices, &u0);
    let key = Key::new("skull target").with(&points_hash(&targets)).hex();
    Ok((
        SkullTarget {
            name: name.to_string(),
            key,
            targets,
            info,
        },
        u0,
    ))
}

/// A transported face and what the transport did to its template.
#[derive(Clone, Debug)]
pub struct Transported {
    pub template: String,
    pub face: TriMesh,
    pub inverted: usize,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct TransportMeta {
    inverted: usize,
}

/// The transports of the pairs `jobs` = (template index, skull index),
/// grouped by template so that each template's stiffness is factorised once
/// (and not at all when all its transports are cached). `say` gets a line
/// per factorised template. `poisson` is the tissue's ratio (part of each
/// unit's key).
pub fn transport_faces(
    r: &Reference,
    jobs: &[(usize, usize)],
    skulls: &[SkullTarget],
    poisson: f64,
    cache: &Cache,
    say: &(dyn Fn(&str) + Sync),
) -> Result<Vec<Transported>> {
    let n_templates = r.templates.info.len();
    // One template's transports per unit (its factor is the unit's memory).
    let per_template = super::units::each(n_templates, |i| {
        let mine: Vec<usize> = (0..jobs.len()).filter(|&j| jobs[j].0 == i).collect();
        let id = &r.templates.info[i].id;
        let tkey = points_hash(&r.template_positions(i));
        let mut transport: Option<Transport> = None;
        let mut faces = Vec::with_capacity(mine.len());
        for j in mine {
            let s = &skulls[jobs[j].1];
            let key = Key::new("transport")
                .with(&r.mask_key)
                .with(&tkey)
                .with(&s.key)
                .with(&format!("nu {poisson}"));
            let name = format!("transport_{id}_onto_{}", s.name);
            let (meta, values) = cache.unit(&name, &key, || {
                if transport.is_none() {
                    say(&format!("factorising template {id}"));
                    transport = Some(Transport::new(
                        r.template_positions(i),
                        &r.templates.mesh.tets,
                        &r.skull.mask,
                        poisson,
                    )?);
                }
                let (moved, inverted) = transport.as_mut().unwrap().solve(&s.targets)?;
                let face = r.face_at(&moved);
                let values = face.vertices.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
                Ok((TransportMeta { inverted }, values))
            })?;
            let mut face = r.face.surface.clone();
            face.vertices = triples(&name, &values, face.vertices.len())?
                .into_iter()
                .map(Point3::from)
                .collect();
            let t = Transported {
                template: id.clone(),
                face,
                inverted: meta.inverted,
            };
            faces.push((j, t));
        }
        Ok(faces)
    })?;
    let mut out: Vec<Option<Transported>> = vec![None; jobs.len()];
    for (j, t) in per_template.into_iter().flatten() {
        out[j] = Some(t);
    }
    Ok(out.into_iter().map(|t| t.unwrap()).collect())
}

/// A predicted face: the weighted mean of the transported faces, with per
/// vertex the RMS distance of the transported faces from it (`spread`).
pub struct Prediction {
    pub face: TriMesh,
    pub spread: Vec<f64>,
    pub weights: Vec<(String, f64)>,
    pub transported: Vec<Transported>,
}

impl Prediction {
    /// The mean of `transported` with `weights` (one per face, summing to 1).
    /// `transported` must not be empty (every caller has a template).
    pub fn mean(transported: Vec<Transported>, weights: &[f64]) -> Self {
        assert!(
            !transported.is_empty(),
            "a prediction needs a transported face"
        );
        let mut face = transported[0].face.clone();
        let n = face.vertices.len();
        let mut mean = vec![Vector3::zeros(); n];
        for (t, w) in transported.iter().zip(weights) {
            for (m, p) in mean.iter_mut().zip(&t.face.vertices) {
                *m += p.coords * *w;
            }
        }
        let mut var = vec![0.0; n];
        for (t, w) in transported.iter().zip(weights) {
            for ((v, m), p) in var.iter_mut().zip(&mean).zip(&t.face.vertices) {
                *v += w * (p.coords - m).norm_squared();
            }
        }
        face.vertices = mean.into_iter().map(Point3::from).collect();
        let spread: Vec<f64> = var.into_iter().map(f64::sqrt).collect();
        face.data
            .set_point(DataArray::scalars("spread", spread.clone()));
        Prediction {
            face,
            spread,
            weights: transported
                .iter()
                .zip(weights)
                .map(|(t, w)| (t.template.clone(), *w))
                .collect(),
            transported,
        }
    }
}

/// How the transported faces are weighted in the mean.
#[derive(Clone, Debug, PartialEq)]
pub enum Weighting {
    /// Equal weights.
    Mean,
    /// w_i ∝ 1 / D(S_i, S_T)²: the templates whose skull is nearer the
    /// unknown skull count more.
    Skull,
    /// w_i ∝ exp(−(BMI_i − b)² / (2 σ²)), σ = [`BMI_SIGMA`]: conditioned on
    /// the body-mass index the investigator gives.
    Bmi(f64),
}

/// The width of the BMI weighting, kg/m².
pub const BMI_SIGMA: f64 = 3.0;

impl Weighting {
    /// Normalised weights for templates with these skull discrepancies and BMIs.
    pub fn weights(&self, skull_d: &[f64], bmi: &[f64]) -> Result<Vec<f64>> {
        let raw: Vec<f64> = match self {
            Weighting::Mean => vec![1.0; bmi.len()],
            Weighting::Skull => skull_d.iter().map(|d| 1.0 / d.max(1e-12).powi(2)).collect(),
            Weighting::Bmi(b) => {
                if !(b.is_finite() && *b > 0.0) {
                    return Err(Error::input(format!(
                        "--bmi {b}: give a positive body-mass index"
                    )));
                }
                bmi.iter()
                    .map(|x| (-(x - b).powi(2) / (2.0 * BMI_SIGMA * BMI_SIGMA)).exp())
                    .collect()
            }
        };
        let sum: f64 = raw.iter().sum();
        if !(sum > 1e-12) {
            return Err(Error::input(format!(
                "no template has a weight for {} (the database's BMIs are {:.1}…{:.1})",
                match self {
                    Weighting::Bmi(b) => format!("BMI {b}: it is more than 3 standard deviations (3 × {BMI_SIGMA}) from every subject's"),
                    other => format!("{other:?}"),
                },
                bmi.iter().cloned().fold(f64::INFINITY, f64::min),
                bmi.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            )));
        }
        Ok(raw.into_iter().map(|w| w / sum).collect())
    }
}

/// Options of [`reconstruct`].
#[derive(Clone, Debug)]
pub struct ReconstructOptions {
    pub reference: Option<String>,
    pub templates: TemplateOptions,
    pub skull: SkullOptions,
    pub weighting: Weighting,
    /// Wrap the unknown skull first (`wrap`, default options): a scan with
    /// holes, not a closed surface.
    pub wrap: bool,
    /// Similarity ICP of the unknown skull onto the reference skull first
    /// (unknown units and pose); the face is mapped back.
    pub align: bool,
    /// With `align`: how the skull's units are found (its size is its own,
    /// not the reference's: a larger skull carries thicker-looking tissue
    /// when scaled down and back).
    pub units: Units,
    /// The tissue's Poisson ratio in the transports.
    pub poisson: f64,
}

/// The units of an unknown skull under `--align`: a factor to the
/// database's millimetres, found from the similarity's scale (`Auto`),
/// given, or none (`Reference`: the skull scaled to the reference's size,
/// its own size lost).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Units {
    Auto,
    MmPer(f64),
    Reference,
}

impl Units {
    /// `auto`, `reference`, or one of [`UNITS`] (`--units` of `reconstruct`).
    pub fn parse(s: &str) -> Result<Units> {
        match s {
            "auto" => Ok(Units::Auto),
            "reference" => Ok(Units::Reference),
            _ => UNITS
                .iter()
                .find(|(n, _)| *n == s)
                .map(|(_, f)| Units::MmPer(*f))
                .ok_or_else(|| {
                    Error::input(format!(
                        "--units {s}: give auto, reference or one of {}",
                        UNITS.map(|u| u.0).join(", ")
                    ))
                }),
        }
    }
}

/// Length units a scan may come in, in millimetres per unit.
pub const UNITS: [(&str, f64); 5] = [
    ("mm", 1.0),
    ("cm", 10.0),
    ("m", 1000.0),
    ("in", 25.4),
    ("um", 0.001),
];

/// Adult skulls are within this factor of each other's size (the phantom's
/// database: 0.87–1.15 of its reference): a similarity scale within it of a
/// unit is that unit.
pub const SIZE_RANGE: f64 = 1.25;

impl Units {
    /// Millimetres per unit of a skull that the similarity ICP scaled by
    /// `s` onto the reference, and how the units were decided.
    pub fn resolve(self, s: f64) -> (f64, String) {
        match self {
            Units::MmPer(f) => (f, format!("{f} mm per unit (given)")),
            Units::Reference => (s, "scaled to the reference's size (its own size not kept)".into()),
            Units::Auto => match UNITS.iter().find(|(_, f)| (s / f).ln().abs() < SIZE_RANGE.ln()) {
                Some((name, f)) => (
                    *f,
                    format!("{name} (the similarity's scale {s:.4} is within {SIZE_RANGE} of it; the skull keeps its size, {:.3} of the reference's)", f / s),
                ),
                None => (
                    s,
                    format!("unknown (the similarity's scale {s:.4} is no length unit within {SIZE_RANGE}): scaled to the reference's size — give --units"),
                ),
            },
        }
    }
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        ReconstructOptions {
            reference: None,
            templates: TemplateOptions::default(),
            skull: SkullOptions::default(),
            weighting: Weighting::Mean,
            wrap: false,
            align: false,
            units: Units::Auto,
            poisson: POISSON,
        }
    }
}

/// A reconstruction: the prediction in the input skull's frame and units,
/// and what it took.
pub struct Reconstruction {
    pub prediction: Prediction,
    /// The predicted face in the reference's frame (the phantom's RAS; with
    /// `align`, at the skull's own size about `Alignment::centre`): what is rendered.
    pub face_in_reference_frame: TriMesh,
    /// The unknown skull in the same frame (wrapped and aligned as asked).
    pub skull_in_reference_frame: TriMesh,
    pub reference: String,
    pub skull: MatchInfo,
    /// How the input skull was brought to the reference's frame (with `align`).
    pub alignment: Option<Alignment>,
    pub skull_discrepancy: Vec<(String, f64)>,
    /// With `--bmi`: the BMI given and the database's least and greatest.
    pub bmi: Option<(f64, f64, f64)>,
    /// Without `align`: how far the skull is from the reference skull's pose.
    pub pose: Option<PoseOffset>,
}

/// The memory a reconstruction would hold at once ([`super::footprint`]):
/// the matchings, then the templates' transports, a few at once; after the
/// same checks of its options as [`reconstruct`].
pub fn footprint(
    members: &Members,
    opts: &ReconstructOptions,
) -> Result<super::footprint::Footprint> {
    let reference = checked_reference(members, opts)?;
    super::footprint::of_reference(
        members,
        Some(&reference),
        members.list.len(),
        opts.templates.divisions,
    )
}

/// The options checked before any work: ν, the reference, a BMI that some
/// subject is near (its weights need only the BMIs). The reference's id.
fn checked_reference(members: &Members, opts: &ReconstructOptions) -> Result<String> {
    // A ν outside (−1, ½) refused now, not after the matchings.
    crate::fem::Material::new(1.0, opts.poisson)?;
    let reference = members.reference(opts.reference.as_deref())?.id.clone();
    if let Weighting::Bmi(_) = opts.weighting {
        let bmi: Vec<f64> = members.list.iter().map(|m| m.bmi).collect();
        opts.weighting.weights(&vec![1.0; bmi.len()], &bmi)?;
    }
    Ok(reference)
}

/// Predict the face of `skull` (a closed surface, or a scan with
/// `opts.wrap`) from the database `members`. Check its memory first with
/// [`footprint`] (the CLI and Python do, before they replace an earlier
/// run's folder).
pub fn reconstruct(
    members: &Members,
    skull: &TriMesh,
    opts: &ReconstructOptions,
    cache: &Cache,
    say: &(dyn Fn(&str) + Sync),
) -> Result<Reconstruction> {
    let reference = checked_reference(members, opts)?;
    let ref_skull = members.get(&reference)?.read_skull()?;
    let (skull, alignment, pose) = prepare_skull(skull, &ref_skull, opts, say)?;
    let r = Reference::build(members, &reference, &opts.templates, cache, say)?;
    say("matching the reference skull onto the unknown skull");
    // The skull's vertices and triangles (a scan's holes filled by new
    // triangles alone is another skull).
    let skull_hash = surface_hash(&skull);
    let (target, _) = skull_target(
        &r,
        &r.skull_volume,
        &r.skull_key,
        &skull,
        &skull_hash,
        "unknown",
        &opts.skull,
        cache,
    )?;
    let n = r.templates.info.len();
    let jobs: Vec<(usize, usize)> = (0..n).map(|i| (i, 0)).collect();
    let mut transported = transport_faces(
        &r,
        &jobs,
        std::slice::from_ref(&target),
        opts.poisson,
        cache,
        say,
    )?;
    // The skull's own size: its tissue depths kept in millimetres.
    let own_size = match &alignment {
        Some(a) if a.size != 1.0 => Some(OwnSize::new(&r, a, &target.targets)?),
        _ => None,
    };
    if let Some(o) = &own_size {
        for t in &mut transported {
            o.keep_depths(&mut t.face);
        }
    }
    // What is rendered, and what the database's skulls are measured
    // against: the skull in the reference's pose, in millimetres, at its own
    // size (at the reference's size every skull but the reference's would
    // differ from it by their sizes too).
    let mut own = skull;
    if let Some(o) = &own_size {
        o.to_own_size(&mut own.vertices);
    }
    let skull_d = skull_discrepancies(members, &own)?;
    let bmi: Vec<f64> = r.templates.info.iter().map(|i| i.bmi).collect();
    let d: Vec<f64> = skull_d.iter().map(|x| x.1).collect();
    let w = opts.weighting.weights(&d, &bmi)?;
    let mut prediction = Prediction::mean(transported, &w);
    let mut face_in_reference_frame = prediction.face.clone();
    if let Some(o) = &own_size {
        o.to_own_size(&mut face_in_reference_frame.vertices);
        let spread: Vec<f64> = prediction.spread.iter().map(|s| s * o.size).collect();
        face_in_reference_frame
            .data
            .set_point(DataArray::scalars("spread", spread));
    }
    if let Some(a) = &alignment {
        to_input_frame(&mut prediction, a);
    }
    Ok(Reconstruction {
        prediction,
        face_in_reference_frame,
        skull_in_reference_frame: own,
        reference,
        skull: target.info,
        alignment,
        skull_discrepancy: skull_d,
        bmi: match opts.weighting {
            Weighting::Bmi(b) => Some((
                b,
                bmi.iter().cloned().fold(f64::INFINITY, f64::min),
                bmi.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            )),
            _ => None,
        },
        pose,
    })
}

/// The unknown skull as it is matched: duplicate vertices merged, wrapped
/// (`opts.wrap`), brought to the reference's size and pose (`opts.align`),
/// and near the reference skull (else refused).
fn prepare_skull(
    skull: &TriMesh,
    ref_skull: &TriMesh,
    opts: &ReconstructOptions,
    say: &(dyn Fn(&str) + Sync),
) -> Result<(TriMesh, Option<Alignment>, Option<PoseOffset>)> {
    let mut skull = skull.clone();
    crate::mesh::topology::merge_duplicate_vertices(&mut skull, 0.0);
    if opts.wrap {
        say("wrapping the unknown skull");
        skull = crate::wrap::wrap(&skull, &Default::default(), &|_, _| {})
            .map_err(|e| match e {
                Error::InvalidInput(m) => Error::InvalidInput(format!("the unknown skull: {m}")),
                e => e,
            })?
            .surface;
    }
    let alignment = if opts.align {
        let a = align_skull(&skull, ref_skull, opts.units)?;
        a.to_reference.apply_all(&mut skull.vertices);
        Some(a)
    } else {
        None
    };
    check_near(&skull, ref_skull)?;
    let pose = match alignment {
        None => Some(PoseOffset::measure(&skull, ref_skull)?),
        Some(_) => None,
    };
    Ok((skull, alignment, pose))
}

/// How far an unknown skull given without `--align` is from the reference
/// skull's pose: the rigid ICP of it onto the reference skull, as the angle
/// of its rotation and the distance it moves the skull's centroid. The
/// transports take the skull as it lies, in the database's frame; a skull a
/// little turned is matched (the skull matching bridges it) but its face is
/// predicted worse (the phantom, 15°: D 1.39 mm against 0.56 in place).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct PoseOffset {
    pub degrees: f64,
    pub shift: f64,
}

impl PoseOffset {
    /// Beyond these the skull is warned about. The phantom's 26 skulls, each
    /// aligned rigidly onto S00's, turn by ≤ 1.3°; their centroids move a few mm
    /// (shapes differ: ICP slides one along the other).
    const DEGREES: f64 = 5.0;
    const SHIFT: f64 = 10.0;

    fn measure(skull: &TriMesh, reference: &TriMesh) -> Result<Self> {
        let opts = IcpOptions {
            max_points: 5000,
            ..Default::default()
        };
        let a = align(skull, reference, opts)?.transform;
        let r = a.matrix();
        let cos = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
        let n = skull.vertices.len().max(1) as f64;
        let c = Point3::from(
            skull
                .vertices
                .iter()
                .map(|p| p.coords)
                .sum::<Vector3<f64>>()
                / n,
        );
        Ok(PoseOffset {
            degrees: cos.acos().to_degrees(),
            shift: (a.apply(&c) - c).norm(),
        })
    }

    fn is_far(&self) -> bool {
        self.degrees > Self::DEGREES || self.shift > Self::SHIFT
    }
}

/// D(S_i → `skull`) for every database skull S_i.
fn skull_discrepancies(members: &Members, skull: &TriMesh) -> Result<Vec<(String, f64)>> {
    let index = crate::geometry::TriangleIndex::new(skull)?;
    members
        .list
        .iter()
        .map(|m| {
            let s = m.read_skull()?;
            let d =
                crate::geometry::distance::discrepancy(&s, &index, super::loo::quadrature_h(&s));
            Ok((m.id.clone(), d))
        })
        .collect()
}

/// The prediction and its transported faces mapped back to the input
/// skull's frame and units by the inverse of the alignment, the spread in
/// input units.
fn to_input_frame(prediction: &mut Prediction, a: &Alignment) {
    let inv = inverse(&a.to_reference);
    for f in std::iter::once(&mut prediction.face)
        .chain(prediction.transported.iter_mut().map(|t| &mut t.face))
    {
        inv.apply_all(&mut f.vertices);
    }
    for s in &mut prediction.spread {
        *s /= a.to_reference.scale;
    }
    prediction
        .face
        .data
        .set_point(DataArray::scalars("spread", prediction.spread.clone()));
}

/// How an unknown skull was brought into the reference's frame (`--align`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Alignment {
    /// The similarity ICP onto the reference skull: the skull at the
    /// reference's size and pose, where it is matched and the templates are
    /// transported (a transport is equivariant under similarities, and the
    /// skull matching then bridges shape, not size).
    pub to_reference: Similarity,
    /// The skull's own size over the reference's, from its units ([`Units`]; 1
    /// with `Units::Reference`). The prediction keeps the templates' tissue
    /// depths in millimetres on a skull of this size ([`OwnSize`]).
    pub size: f64,
    /// Millimetres per unit of the input skull (`to_reference.scale × size`).
    pub mm_per_unit: f64,
    /// The centroid of the skull in the reference's frame: the pictures show
    /// it scaled by `size` about this point (x ↦ c + size (x − c) after
    /// `to_reference`).
    pub centre: [f64; 3],
    /// How the units were decided.
    pub units: String,
}

/// The similarity ICP of `skull` onto the reference skull, and the skull's
/// own size from its units ([`Units::resolve`]). (The ICP the other way,
/// the reference onto the skull, inverted, was tried on the real scan: it
/// pitched the skull 14° further, the skull matching from there came 0.56 mm
/// close instead of 2.07, but by moving the reference's chin ~30 mm, which
/// the linear transports could not follow: 18,398 inverted tets against 58,
/// and a crumpled lower face.)
fn align_skull(skull: &TriMesh, reference: &TriMesh, units: Units) -> Result<Alignment> {
    let to_reference = align(
        skull,
        reference,
        IcpOptions {
            scale: true,
            ..Default::default()
        },
    )?
    .transform;
    let (mm, how) = units.resolve(to_reference.scale);
    let size = mm / to_reference.scale;
    if (size.ln()).abs() > 2f64.ln() {
        return Err(Error::input(format!(
            "the units {how} make the skull {size:.3} times the reference's (the similarity's scale is {:.4}): \
             adult skulls are within {SIZE_RANGE} of each other — check --units (auto finds them)",
            to_reference.scale
        )));
    }
    let mut moved = skull.vertices.clone();
    to_reference.apply_all(&mut moved);
    let c = moved.iter().map(|p| p.coords).sum::<Vector3<f64>>() / moved.len().max(1) as f64;
    Ok(Alignment {
        size,
        mm_per_unit: mm,
        centre: [c.x, c.y, c.z],
        to_reference,
        units: how,
    })
}

/// A skull of its own size k (× the reference's) seen at the reference's
/// size: its bone scaled by 1/k, but its tissue as deep in millimetres as
/// the templates'. In that frame a transported face p over the bone is
/// mapped to the face on the skull scaled by 1/k with depths kept:
///
///   T(p) = c + (p + δ(p) − c) / k,
///
/// where δ is the dilation (k − 1)(y − c) of the skull nodes y, carried to
/// the face by the harmonic extension over the mask ([`crate::mesh::harmonic`]:
/// each face vertex moves as the bone beneath it). On the bone T(p) = p; a
/// vertex d above it ends d/k above it, which is d at the skull's own size.
/// The centre c (the skull's centroid) drops out.
pub struct OwnSize {
    size: f64,
    centre: Point3<f64>,
    /// δ at each face vertex.
    delta: Vec<Vector3<f64>>,
}

impl OwnSize {
    /// From the reference's mask, the alignment (size and centre) and the
    /// mask's skull nodes' targets on the unknown skull at the reference's size.
    pub fn new(r: &Reference, a: &Alignment, targets: &[Point3<f64>]) -> Result<Self> {
        let (size, centre) = (a.size, Point3::from(a.centre));
        let dilation: Vec<Vector3<f64>> = targets
            .iter()
            .map(|y| (y - centre) * (size - 1.0))
            .collect();
        let mesh = &r.templates.mesh;
        let all = crate::mesh::harmonic::extend(
            mesh.vertices.len(),
            &mesh.tets,
            &r.skull.mask,
            &dilation,
        )
        .map_err(|e| {
            Error::input(format!(
                "the reference mask of {}: {e}",
                r.templates.reference
            ))
        })?;
        Ok(OwnSize {
            size,
            centre,
            delta: r.face.to_volume.iter().map(|&v| all[v]).collect(),
        })
    }

    /// T on a face of the reference's face connectivity.
    pub fn keep_depths(&self, face: &mut TriMesh) {
        for (p, d) in face.vertices.iter_mut().zip(&self.delta) {
            *p = self.centre + (*p + d - self.centre) / self.size;
        }
    }

    /// The scaling x ↦ c + k (x − c) from the reference's size to the skull's
    /// own (lengths, the spread among them, scale by k).
    pub fn to_own_size(&self, points: &mut [Point3<f64>]) {
        for p in points {
            *p = self.centre + (*p - self.centre) * self.size;
        }
    }
}

/// x ↦ s R x + t inverted: x ↦ (1/s) Rᵀ (x − t).
pub fn inverse(a: &Similarity) -> Similarity {
    let r = a.matrix().transpose();
    let t = -(r * Vector3::from(a.translation)) / a.scale;
    Similarity {
        rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
        translation: [t.x, t.y, t.z],
        scale: 1.0 / a.scale,
    }
}

/// Refuse an unknown skull that does not overlap the reference skull's
/// box by half (other units or pose: `--align`).
fn check_near(skull: &TriMesh, reference: &TriMesh) -> Result<()> {
    let (a0, a1) = skull
        .bounds()
        .ok_or_else(|| Error::input("the unknown skull is empty"))?;
    let (b0, b1) = reference
        .bounds()
        .ok_or_else(|| Error::input("the reference skull is empty"))?;
    let size = |a: Point3<f64>, b: Point3<f64>| (b - a).norm();
    let (sa, sb) = (size(a0, a1), size(b0, b1));
    let centre = (nalgebra::center(&a0, &a1) - nalgebra::center(&b0, &b1)).norm();
    if !(sa < 2.0 * sb && sb < 2.0 * sa && centre < 0.25 * sb) {
        return Err(Error::input(format!(
            "the unknown skull (size {sa:.4}, centre {centre:.4} from the reference's) is not where \
             the database's skulls are (size {sb:.4}): other units or another pose — add --align"
        )));
    }
    Ok(())
}

/// `report.json` of `masque reconstruct`.
#[derive(serde::Serialize)]
pub struct ReconstructReport<'a> {
    pub reference: &'a str,
    pub templates: usize,
    pub weights: &'a [(String, f64)],
    pub skull_matching: &'a MatchInfo,
    /// D(S_i → unknown skull) per database skull (with `align`: the skull at the reference's size).
    pub skull_discrepancy: &'a [(String, f64)],
    pub alignment: Option<&'a Alignment>,
    /// Without `align`: the skull's rigid offset from the reference skull's pose.
    pub pose: Option<&'a PoseOffset>,
    pub inverted_tets: usize,
    /// What makes this prediction doubtful (see [`Reconstruction::warnings`]).
    pub warnings: Vec<String>,
    /// Spread of the transported faces about the prediction: mean and max over the vertices.
    pub spread_mean: f64,
    pub spread_max: f64,
}

impl Reconstruction {
    /// Signs that the unknown skull is not a skull like the database's (a
    /// face given as the skull, a scan far from every subject): the skull
    /// matching stopped far from it (> 1 mm in the reference's frame; the
    /// phantom's folds: 0.02–0.05) or flattened its tets (min scaled
    /// Jacobian < 0.01), or the transports inverted more than 10 tets each;
    /// and a BMI outside the database's.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let m = &self.skull;
        if m.final_error > 1.0 {
            w.push(format!(
                "the skull matching stopped {:.2} mm (reference frame) from the unknown skull after {} iterations: \
                 it is far from the reference skull's shape — is it a skull, and whole?",
                m.final_error, m.iterations
            ));
        }
        if m.min_scaled_jacobian < 0.01 {
            w.push(format!(
                "the skull matching flattened tets (min scaled Jacobian {:.4}): the prediction leans on a strained map",
                m.min_scaled_jacobian
            ));
        }
        // The phantom's level-5 folds invert ~5 tets per transport (of ~170k):
        // many more says the skull is unlike the database's.
        let inverted: usize = self.prediction.transported.iter().map(|t| t.inverted).sum();
        if inverted > 10 * self.prediction.transported.len() {
            w.push(format!(
                "{inverted} tets inverted over the {} transports: the skull displacement is large for linear elasticity there",
                self.prediction.transported.len()
            ));
        }
        if let Some(a) = self
            .alignment
            .as_ref()
            .filter(|a| a.size.ln().abs() > SIZE_RANGE.ln())
        {
            w.push(format!(
                "the units ({}) make the skull {:.3} times the reference's, beyond the {SIZE_RANGE} adult skulls \
                 differ by: are they right?",
                a.units, a.size
            ));
        }
        if let Some(p) = self.pose.filter(PoseOffset::is_far) {
            w.push(format!(
                "the skull lies {:.1}° and {:.1} mm from the reference skull's pose (rigid ICP; warned beyond \
                 {}° or {} mm): the prediction takes it as it lies — if its pose is its own, add --align",
                p.degrees,
                p.shift,
                PoseOffset::DEGREES,
                PoseOffset::SHIFT
            ));
        }
        if let Some((b, lo, hi)) = self.bmi {
            if b < lo || b > hi {
                w.push(format!(
                    "BMI {b} is outside the database's BMIs ({lo:.1}…{hi:.1}): the weights favour the nearest \
                     subjects, the prediction does not extrapolate to {b}"
                ));
            }
        }
        w
    }

    pub fn report(&self) -> ReconstructReport<'_> {
        let s = &self.prediction.spread;
        ReconstructReport {
            reference: &self.reference,
            templates: self.prediction.transported.len(),
            weights: &self.prediction.weights,
            skull_matching: &self.skull,
            skull_discrepancy: &self.skull_discrepancy,
            alignment: self.alignment.as_ref(),
            pose: self.pose.as_ref(),
            warnings: self.warnings(),
            inverted_tets: self.prediction.transported.iter().map(|t| t.inverted).sum(),
            spread_mean: s.iter().sum::<f64>() / s.len().max(1) as f64,
            spread_max: s.iter().cloned().fold(0.0, f64::max),
        }
    }

    /// Write `face.vtp` (with `spread`), `face.stl`, `transported/<id>.vtp`,
    /// `face.png` (front and side, in the reference's frame, coloured by the
    /// spread), `overlay.png` (the face on its skull: [`cutaway`]) and
    /// `report.json` into `dir`.
    pub fn write(&self, dir: &std::path::Path) -> Result<()> {
        let face = &self.prediction.face;
        crate::io::write_surface(&dir.join("face.vtp"), face)?;
        let mut plain = face.clone();
        plain.data = Default::default();
        plain.patches.clear();
        crate::io::write_surface(&dir.join("face.stl"), &plain)?;
        for t in &self.prediction.transported {
            crate::io::write_surface(
                &dir.join("transported").join(format!("{}.vtp", t.template)),
                &t.face,
            )?;
        }
        let opts = crate::report::RenderOptions {
            units: "mm".into(),
            ..Default::default()
        };
        let spread = self
            .face_in_reference_frame
            .data
            .point("spread")
            .map(|a| a.magnitudes())
            .unwrap_or_default();
        crate::report::render_both(
            &self.face_in_reference_frame,
            Some(crate::report::Field::Point(&spread)),
            &opts,
        )?
        .write_png(&dir.join("face.png"))?;
        let (both, tone) = cutaway(
            &self.skull_in_reference_frame,
            &self.face_in_reference_frame,
        );
        crate::report::render_both(&both, Some(crate::report::Field::Tone(&tone)), &opts)?
            .write_png(&dir.join("overlay.png"))?;
        let text = serde_json::to_string_pretty(&self.report())
            .map_err(|e| Error::Numerical(e.to_string()))?;
        crate::io::write_text(&dir.join("report.json"), &text)
    }
}

/// The skull whole and the half of the face on the subject's right (x below
/// the skull's mid-sagittal plane, RAS), one colour each: the front view
/// shows the face beside its bone, the side view (from the left) the
/// face's profile against the skull — where the tissue depths can be read.
pub fn cutaway(skull: &TriMesh, face: &TriMesh) -> (TriMesh, Vec<[u8; 3]>) {
    const BONE: [u8; 3] = [236, 228, 205];
    const SKIN: [u8; 3] = [214, 150, 120];
    let mid = skull
        .bounds()
        .map(|(lo, hi)| 0.5 * (lo.x + hi.x))
        .unwrap_or(0.0);
    let mut both = TriMesh {
        vertices: skull.vertices.clone(),
        triangles: skull.triangles.clone(),
        ..Default::default()
    };
    let mut tone = vec![BONE; skull.triangles.len()];
    let off = both.vertices.len();
    both.vertices.extend_from_slice(&face.vertices);
    for t in &face.triangles {
        if t.iter().map(|&v| face.vertices[v].x).sum::<f64>() < 3.0 * mid {
            both.triangles.push(t.map(|v| v + off));
            tone.push(SKIN);
        }
    }
    (both, tone)
}
