//! Seed 003's prediction of a face after a treatment: the PCA model's
//! landmark displacements ([`super::pca`]) added to the patient's
//! landmarks, carried to the whole face by Laplacian deformation
//! ([`super::laplacian`], eq. 26) with the landmarks as handles.

use super::pca::{Model, Shape};
use super::surface::{SurfaceDeformation, SurfaceDeformer, SurfaceOptions};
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

/// A patient's face set up for prediction: its face landmarks (those the
/// model knows) as the Laplacian's handles, factored once; each
/// [`Predictor::predict`] is a re-solve.
pub struct Predictor<'a> {
    model: &'a Model,
    landmarks: Vec<Landmark>,
    deformer: SurfaceDeformer,
}

impl<'a> Predictor<'a> {
    /// Landmarks on another surface (`skull`) are left out; the model
    /// refuses a set that is not its own.
    pub fn new(
        model: &'a Model,
        face: &TriMesh,
        landmarks: &[Landmark],
        opts: &SurfaceOptions,
    ) -> Result<Predictor<'a>> {
        // A file of skull and face landmarks (a database's) gives its face ones.
        let landmarks: Vec<Landmark> = landmarks.iter().filter(|l| l.on_face()).cloned().collect();
        let order = model.predict(&landmarks, &Shape::T(0.0))?;
        let handles: Vec<(String, nalgebra::Point3<f64>)> = order
            .iter()
            .map(|p| {
                let from = landmarks
                    .iter()
                    .find(|l| l.name == p.name)
                    .expect("predict checked the names")
                    .point;
                (p.name.clone(), from)
            })
            .collect();
        let deformer = SurfaceDeformer::new(face, &handles, &[], opts)?;
        Ok(Predictor {
            model,
            landmarks,
            deformer,
        })
    }

    /// The face after the treatment the model learned, with these shape
    /// parameters: each landmark moved by its predicted displacement and
    /// the face deformed onto them.
    pub fn predict(&mut self, shape: &Shape) -> Result<Prediction> {
        let predicted = self.model.predict(&self.landmarks, shape)?;
        let targets: Vec<nalgebra::Point3<f64>> = predicted.iter().map(|p| p.point).collect();
        let deformation = self.deformer.deform(&targets)?;
        Ok(Prediction {
            shape: shape.clone(),
            landmarks: predicted,
            deformation,
        })
    }
}

/// The face after the treatment the model learned, with these shape
/// parameters: one [`Predictor`], one prediction.
pub fn predict_face(
    model: &Model,
    face: &TriMesh,
    landmarks: &[Landmark],
    shape: &Shape,
    opts: &SurfaceOptions,
) -> Result<Prediction> {
    Predictor::new(model, face, landmarks, opts)?.predict(shape)
}
