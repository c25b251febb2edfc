//! Template morphing by landmarks and surfaces: the methods masque measures
//! beside elastic matching (seed 000's eFace template, seed 002's MLS,
//! seed 003's Laplacian deformation).
//!
//! - [`tps`]: thin-plate spline deformation from corresponding points
//!   (seed 000 §2.2.1, eqs. 1–3), smoothed or interpolating.

pub mod tps;

pub use tps::{far_from_surface, fit_landmarks, Kernel, LandmarkFit, Tps};
