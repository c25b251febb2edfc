//! The skin landmarks' predicted motion and the soft/hard-tissue ratios
//! that the orthognathic literature reports.

use super::Model;
use crate::error::Result;
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::topology::SubSurface;
use nalgebra::{Point3, Vector3};

/// A skin landmark's predicted motion.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LandmarkMotion {
    pub name: String,
    pub before: [f64; 3],
    pub after: [f64; 3],
    pub displacement: [f64; 3],
    pub magnitude: f64,
    /// The bone's displacement at the bone landmark of the same name, when
    /// the file has one.
    pub bone_displacement: Option<[f64; 3]>,
    /// Soft-tissue / hard-tissue movement ([`soft_hard_ratio`]) against the
    /// bone's displacement at the bone landmark of the same name (None where
    /// there is none, or the bone there does not move).
    pub ratio: Option<f64>,
}

/// The soft/hard ratio: the skin displacement along the bone's direction
/// of motion over the bone's displacement, d·g/|g|² (None where the bone
/// does not move).
pub fn soft_hard_ratio(skin: &Vector3<f64>, bone: &Vector3<f64>) -> Option<f64> {
    (bone.norm() > 1e-9).then(|| skin.dot(bone) / bone.norm_squared())
}

/// A surface part of the mask with its closest-point index.
struct Located {
    part: SubSurface,
    index: TriangleIndex,
}

impl Located {
    fn new(part: SubSurface) -> Result<Self> {
        let index = TriangleIndex::new(&part.surface)?;
        Ok(Located { part, index })
    }

    /// The closest point to `p` and the nodal `field` interpolated there.
    fn interpolate(&self, field: &[Vector3<f64>], p: &Point3<f64>) -> (Point3<f64>, Vector3<f64>) {
        let c = self.index.closest_point(p);
        let t = self.part.surface.triangles[c.triangle];
        let mut u = Vector3::zeros();
        for k in 0..3 {
            u += field[self.part.to_volume[t[k]]] * c.barycentric[k];
        }
        (c.point, u)
    }
}

/// Whether a landmark is a bone landmark (`surface` skull or bone).
fn is_bone(l: &Landmark) -> bool {
    l.surface
        .as_deref()
        .is_some_and(|s| s == "skull" || s == "bone")
}

/// The motion of the skin landmarks (surface `face`/`skin`, or none given)
/// under the tissue displacement `u`, and the soft/hard ratio against the
/// bone displacement `bone_u` at the bone landmarks of the same name.
pub fn landmark_motions(
    model: &Model,
    landmarks: &[Landmark],
    u: &[Vector3<f64>],
    bone_u: &[Vector3<f64>],
) -> Result<Vec<LandmarkMotion>> {
    let skin = Located::new(model.skin())?;
    let bone = Located::new(model.bone_surface())?;
    let mut out = Vec::new();
    for l in landmarks.iter().filter(|l| !is_bone(l)) {
        let (at, d) = skin.interpolate(u, &l.point);
        let g = landmarks
            .iter()
            .find(|b| is_bone(b) && b.name == l.name)
            .map(|b| bone.interpolate(bone_u, &b.point).1);
        out.push(LandmarkMotion {
            name: l.name.clone(),
            before: [at.x, at.y, at.z],
            after: [at.x + d.x, at.y + d.y, at.z + d.z],
            displacement: [d.x, d.y, d.z],
            magnitude: d.norm(),
            bone_displacement: g.map(|g| [g.x, g.y, g.z]),
            ratio: g.and_then(|g| soft_hard_ratio(&d, &g)),
        });
    }
    Ok(out)
}
