//! The eFace-template method (seed 000 §2.2, its algorithm's steps 1–6): a
//! template soft-tissue mesh made patient-specific by a landmark spline,
//! dense registration of its skin and bone surfaces, and a volume spline.
//!
//! - Steps 1–2: landmarks on the template's skin and skull and the
//!   patient's, paired by name and surface; one landmark spline (γ: seed
//!   0.1) of all of them moves both template surfaces — one map for both,
//!   so the tissue between them keeps its sides (the seed does not say
//!   whether it fits one or two).
//! - Steps 3–5: each surface is registered onto the patient's
//!   ([`super::dense`]), its landmarks held on the patient's.
//! - Step 6: the volume nodes follow a spline of the surfaces' vertices
//!   sampled at a resolution (seed: 3 mm), bad triangles left out
//!   ([`super::volume`]).

use super::dense::{self, Anchor, DenseOptions};
use super::tps::{fit_landmarks, Kernel, LandmarkFit};
use super::volume::{self, MovedSurface, Samples};
use crate::error::{Error, Result};
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::labels::{EARS, FACE, SKULL};
use crate::mesh::topology::{extract_boundary, SubSurface};
use crate::mesh::{TetMesh, TriMesh};
use nalgebra::Point3;
use std::time::Instant;

/// Settings (the seed's by default, but the landmark weight β of
/// [`DenseOptions`]).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct EfaceOptions {
    /// Smoothing of the landmark spline and of the volume spline (seed: 0.1).
    pub gamma: f64,
    pub kernel: Kernel,
    pub dense: DenseOptions,
    /// Side of the cells the surfaces are sampled in for the volume spline
    /// (mm; seed: 3).
    pub resolution: f64,
    /// Triangles with an angle below this (degrees) are bad (seed: 10).
    pub min_angle_deg: f64,
}

impl Default for EfaceOptions {
    fn default() -> Self {
        EfaceOptions {
            gamma: 0.1,
            kernel: Kernel::ThinPlate,
            dense: DenseOptions::default(),
            resolution: 3.0,
            min_angle_deg: 10.0,
        }
    }
}

/// The patient: skin and skull surfaces and their landmarks.
pub struct Patient<'a> {
    pub skin: &'a TriMesh,
    pub skull: &'a TriMesh,
    pub landmarks: &'a [Landmark],
}

/// How one surface's dense registration went.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SurfaceStage {
    pub vertices: usize,
    pub landmarks: usize,
    pub rounds: usize,
    pub converged: bool,
    /// Mean vertex update of the last round (mm).
    pub last_update: f64,
    /// Mean vertex update of every round (mm).
    pub updates: Vec<f64>,
}

/// Seconds each step took.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Seconds {
    pub landmark_spline: f64,
    pub surfaces: f64,
    pub volume: f64,
}

/// What [`eface`] did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EfaceReport {
    pub options: EfaceOptions,
    pub landmarks: LandmarkFit,
    pub skin: SurfaceStage,
    pub skull: SurfaceStage,
    pub samples: Samples,
    /// The template's and the patient's landmarks farther than
    /// [`OFF_SURFACE_MM`] from their own surface (the fit holds the surface
    /// there).
    pub off_surface: Vec<OffSurface>,
    pub seconds: Seconds,
}

/// A landmark away from the surface it names.
#[derive(Clone, Debug, serde::Serialize)]
pub struct OffSurface {
    /// "template" or "patient".
    pub whose: String,
    pub name: String,
    pub surface: String,
    /// Distance to that surface (mm).
    pub distance: f64,
}

/// Landmarks placed on a surface lie within about a millimetre of it; one
/// farther than this is reported.
pub const OFF_SURFACE_MM: f64 = 2.0;

impl EfaceReport {
    /// What a user should hear about the run.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = self.landmarks.warnings();
        w.extend(self.off_surface.iter().map(|o| {
            format!(
                "the {} landmark {} lies {:.1} mm from the {}'s {} surface (landmarks on a surface lie \
                 within about 1 mm): the fit holds the surface there — a landmark of another subject, or \
                 placed off the surface?",
                o.whose, o.name, o.distance, o.whose, o.surface
            )
        }));
        w
    }
}

/// The template's skin (patches `face` and `ears`) and skull boundary, and
/// its outer boundary (all but the skull: the skin with the neck's rim),
/// which its `face` landmarks lie on.
pub struct TemplateSurfaces {
    pub skin: SubSurface,
    pub skull: SubSurface,
    pub outer: SubSurface,
}

impl TemplateSurfaces {
    pub fn of(template: &TetMesh) -> Result<Self> {
        let b = extract_boundary(template);
        let skin = b.sub_surface(|t| matches!(b.surface.patches.get(t), Some(&FACE) | Some(&EARS)));
        let skull = b.patch(SKULL);
        let outer = b.sub_surface(|t| b.surface.patches.get(t) != Some(&SKULL));
        for (s, what) in [(&skin, "face"), (&skull, "skull")] {
            if s.surface.triangles.is_empty() {
                return Err(Error::input(format!(
                    "the template has no boundary faces labelled `{what}`: the eFace method moves its skin \
                     (patches face, ears) and its skull surface"
                )));
            }
        }
        Ok(TemplateSurfaces { skin, skull, outer })
    }
}

/// Make `template` (a tet mesh with `face`/`ears` and `skull` patches and
/// landmarks on them) patient-specific (module docs). The result has the
/// template's connectivity and data, its nodes moved.
pub fn eface(
    template: &TetMesh,
    template_landmarks: &[Landmark],
    patient: &Patient,
    opts: &EfaceOptions,
) -> Result<(TetMesh, EfaceReport)> {
    check_resolution(template, opts.resolution)?;
    let surfaces = TemplateSurfaces::of(template)?;
    let registered = register_surfaces(&surfaces, template_landmarks, patient, opts)?;
    let volume = volume_spline(template, &surfaces, &registered, opts.resolution, opts)?;
    Ok((
        volume.mesh,
        EfaceReport {
            options: *opts,
            landmarks: registered.landmarks,
            skin: registered.skin,
            skull: registered.skull,
            samples: volume.samples,
            off_surface: registered.off_surface,
            seconds: Seconds {
                volume: volume.seconds,
                ..registered.seconds
            },
        },
    ))
}

/// Steps 1–5: the template's surfaces on the patient's.
pub struct Registered {
    /// The skin's and the skull's vertices, moved.
    pub skin_to: Vec<Point3<f64>>,
    pub skull_to: Vec<Point3<f64>>,
    pub landmarks: LandmarkFit,
    pub skin: SurfaceStage,
    pub skull: SurfaceStage,
    pub off_surface: Vec<OffSurface>,
    /// The landmark spline's and the surfaces' (volume: 0).
    pub seconds: Seconds,
}

/// Steps 1–5 (module docs): one landmark spline of all the landmarks moves
/// both surfaces, then each is registered densely onto the patient's.
pub fn register_surfaces(
    surfaces: &TemplateSurfaces,
    template_landmarks: &[Landmark],
    patient: &Patient,
    opts: &EfaceOptions,
) -> Result<Registered> {
    check_surface_columns(template_landmarks, "template")?;
    check_surface_columns(patient.landmarks, "patient")?;
    check_skin_outside_skull(patient)?;
    let mut off = off_surface(
        &surfaces.outer.surface,
        &surfaces.skull.surface,
        template_landmarks,
        "template",
    )?;
    off.extend(off_surface(
        patient.skin,
        patient.skull,
        patient.landmarks,
        "patient",
    )?);
    if opts.dense.max_rounds == 0 {
        return Err(Error::input(
            "--max-rounds 0 would skip the dense registration (eFace is then the landmark spline alone)",
        ));
    }
    let mut seconds = Seconds::default();

    // Steps 1–2: the landmark spline, applied to both surfaces.
    let clock = Instant::now();
    let (spline, landmarks) = fit_landmarks(
        template_landmarks,
        patient.landmarks,
        opts.gamma,
        opts.kernel,
    )?;
    check_same_units(&landmarks)?;
    let warped_skin = spline.apply_all(&surfaces.skin.surface.vertices);
    let warped_skull = spline.apply_all(&surfaces.skull.surface.vertices);
    seconds.landmark_spline = clock.elapsed().as_secs_f64();

    // Steps 3–5: dense registration of each surface.
    let clock = Instant::now();
    let (skin_to, skin) = register_surface(
        &surfaces.skin.surface,
        warped_skin,
        patient.skin,
        &anchors(
            &surfaces.skin.surface,
            template_landmarks,
            patient.landmarks,
            "face",
        )?,
        &opts.dense,
    )?;
    let (skull_to, skull) = register_surface(
        &surfaces.skull.surface,
        warped_skull,
        patient.skull,
        &anchors(
            &surfaces.skull.surface,
            template_landmarks,
            patient.landmarks,
            "skull",
        )?,
        &opts.dense,
    )?;
    seconds.surfaces = clock.elapsed().as_secs_f64();
    Ok(Registered {
        skin_to,
        skull_to,
        landmarks,
        skin,
        skull,
        off_surface: off,
        seconds,
    })
}

/// The landmarks farther than [`OFF_SURFACE_MM`] (or a quarter of the
/// surface's mean edge, if longer) from the surface each names (`skin` for `face`, `skull` for `skull`); refused when they are
/// more than half of them (`whose`: "patient" or "template"): landmarks of
/// another subject, or surfaces moved away from them.
fn off_surface(
    skin: &TriMesh,
    skull: &TriMesh,
    landmarks: &[Landmark],
    whose: &str,
) -> Result<Vec<OffSurface>> {
    let mut out = Vec::new();
    for (mesh, which) in [(skin, "face"), (skull, "skull")] {
        let index = TriangleIndex::new(mesh)?;
        // A landmark placed on a finer surface than this one sits off it by
        // the sagitta of an edge h, h²/8R: under h/4 wherever the curvature
        // radius R exceeds h/2.
        let limit = OFF_SURFACE_MM.max(0.25 * mesh.mean_edge_length());
        for l in landmarks
            .iter()
            .filter(|l| l.surface.as_deref() == Some(which))
        {
            let distance = index.closest_point(&l.point).distance;
            if distance > limit {
                out.push(OffSurface {
                    whose: whose.to_string(),
                    name: l.name.clone(),
                    surface: which.to_string(),
                    distance,
                });
            }
        }
    }
    if 2 * out.len() > landmarks.len() {
        let worst = out.iter().map(|o| o.distance).fold(0.0, f64::max);
        return Err(Error::input(format!(
            "{} of the {} {whose} landmarks lie more than {OFF_SURFACE_MM} mm (or a quarter edge) from the {whose}'s \
             surface they name (up to {worst:.1} mm): landmarks of another subject, the face and skull labels swapped, or \
             surfaces moved away from their landmarks",
            out.len(),
            landmarks.len()
        )));
    }
    Ok(out)
}

/// The patient's landmarks against the template's: a ratio of their
/// spreads (RMS distance from their centroid, over the landmarks both
/// name) beyond [`MAX_SIZE_RATIO`] is another unit, not another head.
fn check_same_units(fit: &LandmarkFit) -> Result<()> {
    let ratio = fit.spread_ratio;
    if !(ratio > 1.0 / MAX_SIZE_RATIO && ratio < MAX_SIZE_RATIO) {
        return Err(Error::input(format!(
            "the patient's landmarks spread {ratio:.4} times as far as the template's: other units (metres, \
             inches?) — scale the patient's surfaces and landmarks to the template's mm"
        )));
    }
    Ok(())
}

/// Heads differ in size by well under this factor; units by 25 (inches)
/// or 1000 (metres).
pub const MAX_SIZE_RATIO: f64 = 3.0;

/// Step 6's result.
pub struct VolumeSpline {
    pub mesh: TetMesh,
    pub samples: Samples,
    pub seconds: f64,
}

/// Step 6: every node of `template` follows the spline of the registered
/// surfaces' vertices sampled in cells of side `resolution` (mm), bad
/// triangles left out. Refuses a result with more than
/// [`MAX_INVERTED_PERCENT`] inverted tets.
pub fn volume_spline(
    template: &TetMesh,
    surfaces: &TemplateSurfaces,
    registered: &Registered,
    resolution: f64,
    opts: &EfaceOptions,
) -> Result<VolumeSpline> {
    check_resolution(template, resolution)?;
    let clock = Instant::now();
    let samples = volume::samples(
        &[
            MovedSurface {
                from: &surfaces.skin.surface,
                to: &registered.skin_to,
            },
            MovedSurface {
                from: &surfaces.skull.surface,
                to: &registered.skull_to,
            },
        ],
        resolution,
        opts.min_angle_deg,
    )?;
    let nodes = volume::interpolate(&samples, &template.vertices, opts.gamma, opts.kernel)?;
    let seconds = clock.elapsed().as_secs_f64();

    let mut mesh = template.clone();
    mesh.vertices = nodes;
    let q = crate::mesh::quality::tet_quality(&mesh);
    if q.inverted_percent > MAX_INVERTED_PERCENT {
        return Err(Error::input(format!(
            "the patient-specific mesh has {} inverted tets ({:.2} %; the seed reports < 0.3 %): the inputs \
             disagree — skin and skull swapped, a left/right landmark pair swapped, landmarks on the wrong \
             surface, or a smoothing α far too large",
            q.inverted, q.inverted_percent
        )));
    }
    Ok(VolumeSpline {
        mesh,
        samples,
        seconds,
    })
}

/// More inverted tets than this (%) and the result is refused: on
/// consistent inputs eFace inverts none on the phantom (seed: < 0.3 %).
pub const MAX_INVERTED_PERCENT: f64 = 1.0;

/// Every landmark names its surface, `face` or `skull`: the two surfaces
/// are registered with their own landmarks.
fn check_surface_columns(landmarks: &[Landmark], which: &str) -> Result<()> {
    if let Some(l) = landmarks
        .iter()
        .find(|l| !matches!(l.surface.as_deref(), Some("face") | Some("skull")))
    {
        return Err(Error::input(format!(
            "the {which} landmark {} has surface {}: eFace needs each landmark's surface, `face` or `skull` \
             (a CSV name,surface,x,y,z)",
            l.name,
            l.surface.as_deref().map_or("(none)".to_string(), |s| format!("`{s}`"))
        )));
    }
    Ok(())
}

/// The patient's skin must lie outside its skull: refused when the two are
/// one surface, swapped (the skull's box holds the skin's), or the skin's
/// box is not larger than the skull's (other units or a cropped skin).
fn check_skin_outside_skull(patient: &Patient) -> Result<()> {
    let (Some((slo, shi)), Some((klo, khi))) = (patient.skin.bounds(), patient.skull.bounds())
    else {
        return Err(Error::input("an empty patient surface"));
    };
    let (skin, skull) = ((shi - slo).norm(), (khi - klo).norm());
    if !(skin > skull) {
        return Err(Error::input(format!(
            "the patient skin's extent ({skin:.4}) is not larger than the skull's ({skull:.4}): the skin must \
             enclose the skull — are --patient-skin and --patient-skull swapped, the same file, or in different units?"
        )));
    }
    Ok(())
}

/// A resolution the mesh can be sampled at: finite, > 0, and at most a
/// quarter of the template's extent (coarser leaves a handful of samples).
fn check_resolution(template: &TetMesh, h: f64) -> Result<()> {
    let diag = template.bounds().map_or(0.0, |(lo, hi)| (hi - lo).norm());
    if !(h > 0.0 && h.is_finite()) || h > 0.25 * diag {
        return Err(Error::input(format!(
            "resolution {h} mm: it must be > 0 and at most a quarter of the template's extent ({:.1} mm); \
             the seed uses 1–5 mm",
            0.25 * diag
        )));
    }
    Ok(())
}

/// Register one template surface (moved to `start`) onto the patient's.
fn register_surface(
    surface: &TriMesh,
    start: Vec<Point3<f64>>,
    target: &TriMesh,
    anchors: &[Anchor],
    opts: &DenseOptions,
) -> Result<(Vec<Point3<f64>>, SurfaceStage)> {
    let index = TriangleIndex::new(target)?;
    let mut moved = surface.clone();
    moved.vertices = start;
    let fit = dense::register(&moved, &index, anchors, opts)?;
    let stage = SurfaceStage {
        vertices: surface.vertices.len(),
        landmarks: anchors.len(),
        rounds: fit.updates.len(),
        converged: fit.converged,
        last_update: fit.updates.last().copied().unwrap_or(0.0),
        updates: fit.updates,
    };
    Ok((fit.vertices, stage))
}

/// The template landmarks on `surface` (named `which`) that the patient
/// names too, as anchors: the closest point of the
/// template surface, held on the patient's landmark.
pub fn anchors(
    surface: &TriMesh,
    template: &[Landmark],
    patient: &[Landmark],
    which: &str,
) -> Result<Vec<Anchor>> {
    let index = TriangleIndex::new(surface)?;
    let on = |l: &Landmark| l.surface.as_deref() == Some(which);
    Ok(template
        .iter()
        .filter(|l| on(l))
        .filter_map(|l| {
            let q = patient
                .iter()
                .find(|p| p.name == l.name && p.surface == l.surface)?;
            let c = index.closest_point(&l.point);
            Some(Anchor {
                triangle: c.triangle,
                barycentric: c.barycentric,
                target: q.point,
            })
        })
        .collect())
}
