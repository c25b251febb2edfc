//! Template morphing by landmarks and surfaces: the methods masque measures
//! beside elastic matching (seed 000's eFace template, seed 002's MLS,
//! seed 003's Laplacian deformation).
//!
//! - [`tps`]: thin-plate spline deformation from corresponding points
//!   (seed 000 §2.2.1, eqs. 1–3), smoothed or interpolating.
//! - [`volume`]: the volume spline of sampled surface vertices, bad
//!   triangles left out (seed 000 §2.2.3).
//! - [`eface`]: the eFace-template method, steps 1–6 of seed 000 §2.2.
//! - [`score`]: RE, CE, element quality, muscle recall and precision (seed
//!   000 §2.3–2.4).
//! - [`baselines`]: seed 000's LbT and M-M.
//! - [`compare`]: eFace, its baselines and elastic matching on the same
//!   patients, in one table.
//! - [`resolution`]: seed 000 Fig. 6, the volume spline's sample
//!   resolution against RE, quality and time.
//! - [`dowel`]: reconstruction by dowels (MLS or RBF) and its leave-one-out.
//! - [`dowels`]: tissue-depth dowels along skull normals (seed 002 eq. 1).
//! - [`mls`]: moving least squares deformation, affine and rigid (seed 002
//!   §3.3).
//! - [`dense`]: smoothness-constrained dense surface registration (seed 000
//!   §2.2.2, eqs. 4–8).
//! - [`features`]: seed 003's curvature feature template, 29 points on
//!   the nose to below the lower lip (§2.3).
//! - [`pca`]: a PCA model of landmark displacements with shape
//!   parameters (seed 003 §2.4, eqs. 6–11).
//! - [`prediction`]: seed 003's face prediction, PCA then Laplacian.
//! - [`laplacian`]: Laplacian surface deformation, uniform and cotangent,
//!   plain and rotation-aware (seed 003 §2.5–2.6, eqs. 12–26).
//! - [`surface`]: the Laplacian driven by named landmark handles on a
//!   surface, set up once and deformed to many targets.

pub mod baselines;
pub mod compare;
pub mod dense;
pub mod dowel;
pub mod dowels;
pub mod eface;
pub mod features;
pub mod holes;
pub mod implicit;
mod lanes;
pub mod laplacian;
pub mod mls;
pub mod pca;
pub mod prediction;
pub mod resolution;
mod rotation;
pub mod score;
pub mod surface;
pub mod tps;
pub mod volume;

pub use tps::{far_from_surface, fit_landmarks, Kernel, LandmarkFit, Tps};
