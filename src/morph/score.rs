//! How well a template mesh was made patient-specific, in seed 000's terms
//! (§2.3–2.4): the registration error RE (RMS over the moved surface's
//! vertices of the distance to the patient's surface), the correspondence
//! error CE (the template's landmarks, carried by the mesh, against the
//! patient's), the element quality (scaled Jacobian, shape, invalid
//! elements) and, where both meshes carry muscle labels, each muscle's
//! recall |A ∩ B| / |B| and precision |A ∩ B| / |A| (A the mapped muscle, B
//! the patient's), on voxels.

use super::eface::{anchors, Patient, TemplateSurfaces};
use crate::error::Result;
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::labels::{MUSCLES, MUSCLE_ARRAY};
use crate::mesh::locate::TetLocator;
use crate::mesh::quality::{tet_quality, TetQuality};
use crate::mesh::topology::SubSurface;
use crate::mesh::{TetMesh, TriMesh};
use nalgebra::Point3;
use rayon::prelude::*;

/// Distances of points to a surface (mm).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Distances {
    pub rms: f64,
    pub mean: f64,
    pub max: f64,
}

impl Distances {
    pub fn of(d: &[f64]) -> Self {
        let n = d.len().max(1) as f64;
        Distances {
            rms: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
            mean: d.iter().sum::<f64>() / n,
            max: d.iter().copied().fold(0.0, f64::max),
        }
    }
}

/// RE: the distance of each point to the target surface (seed §2.3.1).
pub fn registration_error(points: &[Point3<f64>], target: &TriMesh) -> Result<Distances> {
    Ok(Distances::of(&point_distances(points, target)?))
}

/// Each point's distance to the target surface (mm).
pub fn point_distances(points: &[Point3<f64>], target: &TriMesh) -> Result<Vec<f64>> {
    let index = TriangleIndex::new(target)?;
    Ok(points
        .par_iter()
        .map(|p| index.closest_point(p).distance)
        .collect())
}

/// One muscle's overlap with the patient's.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Overlap {
    pub muscle: String,
    pub label: i32,
    pub recall: f64,
    pub precision: f64,
    /// Voxels of the mapped muscle (A) and of the patient's (B).
    pub mapped_voxels: usize,
    pub patient_voxels: usize,
}

/// Each muscle's recall and precision on voxels of side `voxel` (centres
/// inside a tet of the label), over the box of both meshes' labelled tets.
/// Empty when either mesh has no `muscle` cell array.
pub fn muscle_overlap(mapped: &TetMesh, patient: &TetMesh, voxel: f64) -> Vec<Overlap> {
    let (Some(a), Some(b)) = (labelled(mapped), labelled(patient)) else {
        return Vec::new();
    };
    let bounds = [&a, &b]
        .iter()
        .filter_map(|m| m.bounds())
        .reduce(|x, y| (x.0.inf(&y.0), x.1.sup(&y.1)));
    let Some((lo, hi)) = bounds else {
        return Vec::new();
    };
    let dims = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / voxel).ceil().max(1.0) as usize);
    let (la, lb) = (TetLocator::new(&a), TetLocator::new(&b));
    let label_at = |m: &TetMesh, loc: &TetLocator, p: &Point3<f64>| -> i32 {
        match loc.locate(p) {
            Some((t, l)) if l.iter().all(|&x| x >= -1e-9) => m.regions[t],
            _ => 0,
        }
    };
    // counts[label] = (A, B, A ∩ B), summed over z slices in order.
    let slices: Vec<Vec<[usize; 3]>> = (0..dims[2])
        .into_par_iter()
        .map(|k| {
            let mut c = vec![[0usize; 3]; MUSCLES.len() + 1];
            let slot = |l: i32| (l > 0 && (l as usize) <= MUSCLES.len()).then_some(l as usize);
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let p = Point3::new(
                        lo.x + (i as f64 + 0.5) * voxel,
                        lo.y + (j as f64 + 0.5) * voxel,
                        lo.z + (k as f64 + 0.5) * voxel,
                    );
                    let (x, y) = (label_at(&a, &la, &p), label_at(&b, &lb, &p));
                    if let Some(s) = slot(x) {
                        c[s][0] += 1;
                    }
                    if let Some(s) = slot(y) {
                        c[s][1] += 1;
                        if x == y {
                            c[s][2] += 1;
                        }
                    }
                }
            }
            c
        })
        .collect();
    MUSCLES
        .iter()
        .filter_map(|&(name, label)| {
            let s = label as usize;
            let [na, nb, both] = slices.iter().fold([0; 3], |acc, c| {
                [acc[0] + c[s][0], acc[1] + c[s][1], acc[2] + c[s][2]]
            });
            (na + nb > 0).then(|| Overlap {
                muscle: name.to_string(),
                label,
                recall: both as f64 / nb.max(1) as f64,
                precision: both as f64 / na.max(1) as f64,
                mapped_voxels: na,
                patient_voxels: nb,
            })
        })
        .collect()
}

/// The tets with a muscle label, the label as their region.
fn labelled(mesh: &TetMesh) -> Option<TetMesh> {
    let labels = mesh.data.cell(MUSCLE_ARRAY)?;
    let values: Vec<i32> = (0..labels.values.len())
        .map(|i| labels.values.get_f64(i).round() as i32)
        .collect();
    let keep: Vec<usize> = (0..mesh.tets.len().min(values.len()))
        .filter(|&t| values[t] > 0)
        .collect();
    Some(TetMesh {
        vertices: mesh.vertices.clone(),
        tets: keep.iter().map(|&t| mesh.tets[t]).collect(),
        regions: keep.iter().map(|&t| values[t]).collect(),
        ..Default::default()
    })
}

/// Everything seed 000 scores.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Scores {
    /// RE of the skin and of the skull boundary.
    pub skin: Distances,
    pub skull: Distances,
    /// CE over the landmarks both sides name.
    pub landmarks: Distances,
    pub quality: TetQuality,
    /// Per muscle, when both meshes carry labels.
    pub muscles: Vec<Overlap>,
    pub mean_recall: Option<f64>,
    pub mean_precision: Option<f64>,
}

/// Score `moved` (the template with its nodes moved) against the patient.
pub fn score(
    template: &TetMesh,
    moved: &TetMesh,
    template_landmarks: &[Landmark],
    patient: &Patient,
    patient_mask: Option<&TetMesh>,
) -> Result<Scores> {
    let surfaces = TemplateSurfaces::of(template)?;
    let at = |s: &SubSurface| -> Vec<Point3<f64>> {
        s.to_volume.iter().map(|&v| moved.vertices[v]).collect()
    };
    let mut ce = Vec::new();
    for (s, which) in [(&surfaces.skin, "face"), (&surfaces.skull, "skull")] {
        for a in anchors(&s.surface, template_landmarks, patient.landmarks, which)? {
            let t = s.surface.triangles[a.triangle];
            let p: nalgebra::Vector3<f64> = (0..3)
                .map(|k| moved.vertices[s.to_volume[t[k]]].coords * a.barycentric[k])
                .sum();
            ce.push((p - a.target.coords).norm());
        }
    }
    let muscles = patient_mask.map_or(Vec::new(), |p| muscle_overlap(moved, p, 1.0));
    let mean = |f: fn(&Overlap) -> f64| {
        (!muscles.is_empty()).then(|| muscles.iter().map(f).sum::<f64>() / muscles.len() as f64)
    };
    Ok(Scores {
        skin: registration_error(&at(&surfaces.skin), patient.skin)?,
        skull: registration_error(&at(&surfaces.skull), patient.skull)?,
        landmarks: Distances::of(&ce),
        quality: tet_quality(moved),
        mean_recall: mean(|o| o.recall),
        mean_precision: mean(|o| o.precision),
        muscles,
    })
}
