//! Seed 003's prediction of a face after a treatment: the PCA model's
//! landmark displacements ([`super::pca`]) added to the patient's
//! landmarks, carried to the whole face by Laplacian deformation
//! ([`super::laplacian`], eq. 26) with the landmarks as handles.

use super::laplacian::{deform_surface, Move, SurfaceDeformation, SurfaceOptions};
use super::pca::{Model, Shape};
use crate::error::Result;
use crate::io::landmarks::Landmark;
use crate::mesh::TriMesh;

/// A predicted face: its landmarks and the deformation that made it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Prediction {
    /// The shape parameters it was made with.
    pub shape: Shape,
    #[serde(skip)]
    pub landmarks: Vec<Landmark>,
    pub deformation: SurfaceDeformation,
}

/// The face after the treatment the model learned, with these shape
/// parameters: each landmark moved by its predicted displacement and the
/// face deformed onto them. Landmarks on another surface (`skull`) are
/// left out.
pub fn predict_face(
    model: &Model,
    face: &TriMesh,
    landmarks: &[Landmark],
    shape: &Shape,
    opts: &SurfaceOptions,
) -> Result<Prediction> {
    // A file of skull and face landmarks (a database's) gives its face ones.
    let landmarks: Vec<Landmark> = landmarks.iter().filter(|l| l.on_face()).cloned().collect();
    let landmarks = &landmarks[..];
    let predicted = model.predict(landmarks, shape)?;
    let moves: Vec<Move> = predicted
        .iter()
        .map(|p| {
            let from = landmarks
                .iter()
                .find(|l| l.name == p.name)
                .expect("predict checked the names")
                .point;
            Move {
                name: p.name.clone(),
                from,
                to: p.point,
            }
        })
        .collect();
    let deformation = deform_surface(face, &moves, &[], opts)?;
    Ok(Prediction {
        shape: shape.clone(),
        landmarks: predicted,
        deformation,
    })
}
