//! Craniofacial reconstruction by tissue-depth dowels (seed 002 §3): a
//! reference face is deformed so that its feature points p_i go to the
//! dowel ends q_i = s_i + h_i n_i on the unknown skull ([`super::dowels`]),
//! by rigid or affine moving least squares ([`super::mls`]) or by the
//! seed's RBF baseline (an interpolating thin-plate spline, [`super::tps`]);
//! and its leave-one-out on a database, scored as the FEM reconstruction's
//! (seed 001's D, [`crate::craniofacial::loo`]).

use super::dowels::{depth_table, dowels, measure_depths, Depth, Dowel, Measured, Skull};
use super::mls::{Mls, MlsOptions, MlsReport, Transform, WeightKind};
use super::tps::{Kernel, Tps};
use crate::craniofacial::database::{face_of, Members};
use crate::craniofacial::loo::{quadrature_h, Stat};
use crate::error::{Error, Result};
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::TriMesh;
use nalgebra::Point3;
use std::time::Instant;

/// How the reference face is carried onto the dowels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    MlsRigid,
    MlsAffine,
    Rbf,
}

impl Method {
    pub const ALL: [Method; 3] = [Method::MlsRigid, Method::MlsAffine, Method::Rbf];

    pub fn name(self) -> &'static str {
        match self {
            Method::MlsRigid => "mls-rigid",
            Method::MlsAffine => "mls-affine",
            Method::Rbf => "rbf",
        }
    }

    /// A method by its name (`rigid` and `affine` too, as `masque mls`
    /// spells them).
    pub fn parse(s: &str) -> Result<Method> {
        let s = match s {
            "rigid" => "mls-rigid",
            "affine" => "mls-affine",
            s => s,
        };
        Method::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            Error::input(match s {
                "fem" => "method `fem` runs alone (`masque loo` without --method): it cannot be listed with the \
                          dowel methods mls-rigid, mls-affine, rbf"
                    .to_string(),
                s => format!("method `{s}`: one of mls-rigid, mls-affine, rbf (or fem alone)"),
            })
        })
    }
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub struct DowelOptions {
    pub method: Method,
    pub weight: WeightKind,
    /// MLS effect radius (None: [`super::mls`]'s default).
    pub radius: Option<f64>,
}

impl Default for DowelOptions {
    fn default() -> Self {
        DowelOptions {
            method: Method::MlsRigid,
            weight: WeightKind::Wendland,
            radius: None,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Reconstruction {
    #[serde(skip)]
    pub face: TriMesh,
    pub dowels: Vec<Dowel>,
    /// The skull file's triangles faced inwards (its normals were flipped).
    pub skull_inside_out: bool,
    /// The MLS figures (None for RBF).
    pub mls: Option<MlsReport>,
    /// The largest distance from a moved feature point to its dowel's end.
    pub max_handle_residual: f64,
    /// What the result may suffer from (landmarks over holes, a skull not
    /// consistently oriented, a radius that tears the face).
    pub warnings: Vec<String>,
    pub options: DowelOptions,
    pub seconds: f64,
}

impl Reconstruction {
    /// One line: the dowels, the method, the radius, the largest
    /// feature-point miss, the vertices and the points that took another
    /// transformation.
    pub fn summary(&self) -> String {
        let m = self.mls.as_ref();
        let exceptions = m.map_or(String::new(), MlsReport::exceptions);
        format!(
            "{} dowels, {} ({}), largest feature-point miss {:.3}, {} vertices{}, {:.3} s",
            self.dowels.len(),
            self.options.method.name(),
            m.and_then(|m| m.radius)
                .map_or("no radius".to_string(), |x| x.to_string()),
            self.max_handle_residual,
            self.face.vertices.len(),
            match exceptions.is_empty() {
                true => String::new(),
                false => format!(" ({exceptions})"),
            },
            self.seconds
        )
    }
}

/// A landmark farther than this fraction of its surface's diagonal from
/// it is refused (another unit, frame or subject) …
pub const FAR_OFF: f64 = 0.05;
/// … and one farther than this is warned of (a skull landmark over a hole
/// starts its dowel at the hole's edge).
pub const OFF: f64 = 0.01;

/// The reference's feature points (its face landmarks, surface `face`,
/// `skin` or none) in the order of `dowels`.
fn feature_points(reference: &[Landmark], dowels: &[Dowel]) -> Result<Vec<Point3<f64>>> {
    let on_face = |l: &&Landmark| l.on_face();
    dowels
        .iter()
        .map(|d| {
            reference
                .iter()
                .filter(on_face)
                .find(|l| l.name == d.landmark)
                .map(|l| l.point)
                .ok_or_else(|| {
                    Error::input(format!(
                        "the reference's face landmarks have no {} (the depth table and the skull landmarks do)",
                        d.landmark
                    ))
                })
        })
        .collect()
}

/// The reference face carried onto the dowels of `skull`. Refused: a
/// reference feature point or a skull landmark more than [`FAR_OFF`] of its
/// surface's size off it, and dowel ends spread unlike the reference's
/// feature points (by more than 1.6× either way: not the same units).
pub fn reconstruct(
    reference_face: &TriMesh,
    reference_landmarks: &[Landmark],
    skull: &TriMesh,
    skull_landmarks: &[Landmark],
    depths: &[Depth],
    opts: &DowelOptions,
) -> Result<Reconstruction> {
    let t = Instant::now();
    let skull_surface = Skull::new(skull)?;
    let dowels = dowels(&skull_surface, skull_landmarks, depths)?;
    let from = feature_points(reference_landmarks, &dowels)?;
    let mut warnings = check_placement(reference_face, &from, skull, &dowels)?;
    let to: Vec<Point3<f64>> = dowels.iter().map(|d| d.end).collect();
    check_units(&from, &to)?;
    if skull_surface.misoriented_edges > 0 {
        warnings.push(format!(
            "the skull's triangles are not consistently oriented ({} edges between triangles that face \
             opposite ways): its normals, and so the dowels, may point into the bone in places; re-orient \
             the file (or wrap it: masque wrap)",
            skull_surface.misoriented_edges
        ));
    }
    let mut face = reference_face.clone();
    let mut rbf_residual = 0.0f64;
    let (points, mls) = match opts.method {
        Method::Rbf => {
            let spline = Tps::fit(&from, &to, 0.0, Kernel::ThinPlate)?;
            for (p, q) in from.iter().zip(&to) {
                rbf_residual = rbf_residual.max((spline.apply(p) - q).norm());
            }
            (spline.apply_all(&face.vertices), None)
        }
        m => {
            let transform = match m {
                Method::MlsAffine => Transform::Affine,
                _ => Transform::Rigid,
            };
            let mls = Mls::new(
                &from,
                &to,
                MlsOptions {
                    transform,
                    weight: opts.weight,
                    radius: opts.radius,
                },
            )?;
            let d = mls.deform(&face.vertices)?;
            (d.points, Some(d.report))
        }
    };
    if let Some(r) = &mls {
        let torn = r.translated + r.unmoved;
        if torn > 0 {
            warnings.push(format!(
                "{torn} of {} vertices had fewer than two feature points within the radius ({} translated, {} \
                 not moved): the face tears there; leave --radius out (adaptive) or make it larger",
                face.vertices.len(),
                r.translated,
                r.unmoved
            ));
        }
    }
    face.vertices = points;
    Ok(Reconstruction {
        face,
        skull_inside_out: skull_surface.inside_out(),
        max_handle_residual: mls.as_ref().map_or(rbf_residual, |r| r.max_handle_residual),
        mls,
        dowels,
        warnings,
        options: *opts,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// The reference's feature points on its face and the skull landmarks on
/// the skull: refused beyond [`FAR_OFF`] of the surface's diagonal, warned
/// of beyond [`OFF`].
fn check_placement(
    reference_face: &TriMesh,
    from: &[Point3<f64>],
    skull: &TriMesh,
    dowels: &[Dowel],
) -> Result<Vec<String>> {
    let face = TriangleIndex::new(reference_face)?;
    let (lo, hi) = face.bounding_box();
    let face_size = (hi - lo).norm();
    for (p, d) in from.iter().zip(dowels) {
        let off = face.closest_point(p).distance;
        if off > FAR_OFF * face_size {
            return Err(Error::input(format!(
                "the reference's feature point {} lies {off:.3} from the reference face (whose size is \
                 {face_size:.3}): are the landmarks another subject's, or in other units?",
                d.landmark
            )));
        }
    }
    let (lo, hi) = skull.bounds().expect("indexed");
    let skull_size = (hi - lo).norm();
    let mut warnings = Vec::new();
    for d in dowels {
        if d.off_skull > FAR_OFF * skull_size {
            return Err(Error::input(format!(
                "skull landmark {} lies {:.3} from the skull (whose size is {skull_size:.3}): are the \
                 landmarks another skull's, or in other units?",
                d.landmark, d.off_skull
            )));
        }
        if d.off_skull > OFF * skull_size {
            warnings.push(format!(
                "skull landmark {} lies {:.3} from the skull (over a hole?): its dowel starts at the closest \
                 point of the skull",
                d.landmark, d.off_skull
            ));
        }
    }
    Ok(warnings)
}

/// The dowel ends and the reference's feature points spread alike (RMS
/// distance to their centroid within a factor 1.6: heads differ by ±15 %).
fn check_units(from: &[Point3<f64>], to: &[Point3<f64>]) -> Result<()> {
    let spread = |p: &[Point3<f64>]| {
        let c = p
            .iter()
            .fold(nalgebra::Vector3::zeros(), |a, x| a + x.coords)
            / p.len() as f64;
        (p.iter().map(|x| (x.coords - c).norm_squared()).sum::<f64>() / p.len() as f64).sqrt()
    };
    let ratio = spread(to) / spread(from);
    if !(ratio > 1.0 / 1.6 && ratio < 1.6) {
        return Err(Error::input(format!(
            "the dowel ends spread {ratio:.3} times as far as the reference's feature points: the skull and the \
             reference face are not in the same units"
        )));
    }
    Ok(())
}

/// One fold of the dowel leave-one-out: subject k's face predicted from its
/// skull by each method.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DowelFold {
    pub subject: String,
    /// Per method (in [`DowelLoo::methods`]' order): D(predicted → true),
    /// D(true → predicted) and the seconds of the reconstruction.
    pub predicted_to_true: Vec<f64>,
    pub true_to_predicted: Vec<f64>,
    pub seconds: Vec<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct DowelLoo {
    pub reference: String,
    pub methods: Vec<Method>,
    pub folds: Vec<DowelFold>,
    /// Per method: D(predicted → true) over the folds.
    pub summary: Vec<Stat>,
    pub dowels: usize,
    /// The first fold's predicted face by each method.
    #[serde(skip)]
    pub first_fold_faces: Vec<TriMesh>,
}

/// Every subject's measured depths: along its skull normals to its skin
/// (the database's face surface), within a quarter of the skin's size.
fn all_depths(members: &Members, skulls: &[TriMesh]) -> Result<Vec<Measured>> {
    members
        .list
        .iter()
        .zip(skulls)
        .map(|(m, skull)| {
            let lm = crate::io::landmarks::read(&m.landmarks)?;
            let s = Skull::new(skull).map_err(|e| e.in_file(&m.skull))?;
            let skin = TriangleIndex::new(&m.read_face()?).map_err(|e| e.in_file(&m.face))?;
            let (lo, hi) = skin.bounding_box();
            measure_depths(&s, &skin, &lm, (hi - lo).norm() * 0.25)
                .map_err(|e| e.in_file(&m.landmarks))
        })
        .collect()
}

/// Each subject's skull and face (its mask's face patches), the face indexed.
fn read_subjects(members: &Members) -> Result<(Vec<TriMesh>, Vec<TriMesh>, Vec<TriangleIndex>)> {
    let (mut skulls, mut faces, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for m in &members.list {
        skulls.push(m.read_skull()?);
        let face = face_of(&m.read_mask()?).surface;
        indices.push(TriangleIndex::new(&face).map_err(|e| e.in_file(&m.mask))?);
        faces.push(face);
    }
    Ok((skulls, faces, indices))
}

/// The depth table of a database: per skull landmark, the mean and SD
/// over its subjects of the distance along the skull's normal to the face.
pub fn database_depths(members: &Members) -> Result<Vec<Depth>> {
    let skulls: Vec<TriMesh> = members
        .list
        .iter()
        .map(|m| m.read_skull())
        .collect::<Result<_>>()?;
    Ok(depth_table(&all_depths(members, &skulls)?))
}

/// The leave-one-out of the dowel reconstruction: for each subject k but
/// the reference, the depth table of the other subjects (k's own depths are
/// not used), the dowels on k's skull from its skull landmarks, and the
/// reference's face (its mask's face, M0's connectivity, as the FEM
/// reconstruction's) carried onto them by each method; D both ways against
/// k's face, as `masque loo` measures it. `subjects`: only these folds
/// (each once, each in the database), or every subject but the reference.
pub fn dowel_loo(
    members: &Members,
    reference: &str,
    subjects: Option<&[String]>,
    methods: &[Method],
    opts: &DowelOptions,
    say: &(dyn Fn(&str) + Sync),
) -> Result<DowelLoo> {
    let r = members.get(reference)?;
    let chosen = crate::craniofacial::loo::fold_subjects(members, subjects)?;
    let left_out: Vec<usize> = (0..members.list.len())
        .filter(|&k| members.list[k].id != reference && chosen.contains(&members.list[k].id))
        .collect();
    if left_out.is_empty() {
        return Err(Error::input(format!(
            "no fold to run: --subjects names only the reference {reference}"
        )));
    }
    let reference_face = face_of(&r.read_mask()?).surface;
    let reference_landmarks = crate::io::landmarks::read(&r.landmarks)?;
    say("reading the subjects' skulls and faces");
    let (skulls, faces, indices) = read_subjects(members)?;
    let measured = all_depths(members, &skulls)?;
    let mut folds = Vec::new();
    let mut first_fold_faces = Vec::new();
    let mut count = 0;
    for &k in &left_out {
        let m = &members.list[k];
        say(&format!(
            "[{}/{}] dowels onto {}",
            folds.len() + 1,
            left_out.len(),
            m.id
        ));
        let training: Vec<_> = (0..members.list.len())
            .filter(|&j| j != k)
            .map(|j| measured[j].clone())
            .collect();
        let table = depth_table(&training);
        let lm = crate::io::landmarks::read(&m.landmarks)?;
        let mut fold = DowelFold {
            subject: m.id.clone(),
            predicted_to_true: Vec::new(),
            true_to_predicted: Vec::new(),
            seconds: Vec::new(),
        };
        for &method in methods {
            let o = DowelOptions { method, ..*opts };
            let rec = reconstruct(
                &reference_face,
                &reference_landmarks,
                &skulls[k],
                &lm,
                &table,
                &o,
            )
            .map_err(|e| e.in_file(&m.landmarks))?;
            count = rec.dowels.len();
            let pred_index = TriangleIndex::new(&rec.face)?;
            let d = |a: &TriMesh, b: &TriangleIndex| {
                crate::geometry::distance::discrepancy(a, b, quadrature_h(a))
            };
            fold.predicted_to_true.push(d(&rec.face, &indices[k]));
            fold.true_to_predicted.push(d(&faces[k], &pred_index));
            fold.seconds.push(rec.seconds);
            if folds.is_empty() {
                first_fold_faces.push(rec.face);
            }
        }
        folds.push(fold);
    }
    let summary = (0..methods.len())
        .map(|i| {
            Stat::of(
                &folds
                    .iter()
                    .map(|f| f.predicted_to_true[i])
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    Ok(DowelLoo {
        reference: reference.to_string(),
        methods: methods.to_vec(),
        folds,
        summary,
        dowels: count,
        first_fold_faces,
    })
}

impl DowelLoo {
    /// The per-fold table and the summary, in Markdown.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "Dowel reconstruction leave-one-out, reference {}, {} dowels: D(predicted → true), mm\n\n| subject |",
            self.reference, self.dowels
        );
        for m in &self.methods {
            s += &format!(" {} |", m.name());
        }
        s += "\n|---|";
        s += &"---|".repeat(self.methods.len());
        s += "\n";
        for f in &self.folds {
            s += &format!("| {} |", f.subject);
            for d in &f.predicted_to_true {
                s += &format!(" {d:.3} |");
            }
            s += "\n";
        }
        for (label, get) in [
            ("mean", (|x: &Stat| x.mean) as fn(&Stat) -> f64),
            ("max", |x: &Stat| x.max),
        ] {
            s += &format!("| **{label}** |");
            for st in &self.summary {
                s += &format!(" {:.3} |", get(st));
            }
            s += "\n";
        }
        s
    }
}
