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
    /// How far the landmark as given lies from the skin (mm): it is moved
    /// onto the skin's closest point (`before`); more than
    /// [`OFF_SURFACE_MM`] says it is not on this mask's skin (below the
    /// neck cut, another subject's, other units).
    pub distance_to_skin: f64,
    /// The bone's displacement at the bone landmark of the same name, when
    /// the file has one.
    pub bone_displacement: Option<[f64; 3]>,
    /// Soft-tissue / hard-tissue movement ([`soft_hard_ratio`]) against the
    /// bone's displacement at the bone landmark of the same name (None where
    /// there is none, or the bone there does not move).
    pub ratio: Option<f64>,
}

/// A landmark farther than this from its surface (mm) is reported as off it.
pub const OFF_SURFACE_MM: f64 = 1.0;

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
    /// The closest point to `p`, its distance, and the nodal `field`
    /// interpolated there.
    fn interpolate(
        &self,
        field: &[Vector3<f64>],
        p: &Point3<f64>,
    ) -> (Point3<f64>, f64, Vector3<f64>) {
        let c = self.index.closest_point(p);
        let t = self.part.surface.triangles[c.triangle];
        let mut u = Vector3::zeros();
        for k in 0..3 {
            u += field[self.part.to_volume[t[k]]] * c.barycentric[k];
        }
        (c.point, c.distance, u)
    }
}

/// Whether a landmark is a bone landmark (`surface` skull or bone).
fn is_bone(l: &Landmark) -> bool {
    l.surface
        .as_deref()
        .is_some_and(|s| s == "skull" || s == "bone")
}

/// Which surface each landmark is on must be clear: a file without a
/// `surface` column that names a landmark twice (a skull and a face row, as
/// the phantom's file has them) would put the skull row on the skin.
pub fn check_surfaces(landmarks: &[Landmark]) -> Result<()> {
    if landmarks.iter().any(|l| l.surface.is_some()) {
        if let Some(l) = landmarks.iter().find(|l| {
            !matches!(
                l.surface.as_deref(),
                Some("skull" | "bone" | "face" | "skin")
            )
        }) {
            return Err(crate::error::Error::input(format!(
                "landmark '{}': surface '{}' is not one of skull, bone, face, skin",
                l.name,
                l.surface.as_deref().unwrap_or("")
            )));
        }
        return Ok(());
    }
    for (k, l) in landmarks.iter().enumerate() {
        if landmarks[..k].iter().any(|o| o.name == l.name) {
            return Err(crate::error::Error::input(format!(
                "landmark '{}' is listed twice and the file has no surface column: say which surface each row is on \
                 (a header name,surface,x,y,z with surface skull or face)",
                l.name
            )));
        }
    }
    Ok(())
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
    check_surfaces(landmarks)?;
    let skin = Located::new(model.skin())?;
    let bone = Located::new(model.bone_surface())?;
    let mut out = Vec::new();
    for l in landmarks.iter().filter(|l| !is_bone(l)) {
        let (at, off, d) = skin.interpolate(u, &l.point);
        let g = landmarks
            .iter()
            .find(|b| is_bone(b) && b.name == l.name)
            .map(|b| bone.interpolate(bone_u, &b.point).2);
        out.push(LandmarkMotion {
            name: l.name.clone(),
            before: [at.x, at.y, at.z],
            after: [at.x + d.x, at.y + d.y, at.z + d.z],
            displacement: [d.x, d.y, d.z],
            magnitude: d.norm(),
            distance_to_skin: off,
            bone_displacement: g.map(|g| [g.x, g.y, g.z]),
            ratio: g.and_then(|g| soft_hard_ratio(&d, &g)),
        });
    }
    Ok(out)
}
