//! Synthetic craniofacial subjects: the embedded default data of masque.
//!
//! A subject is built on a star-shaped radial model about the centre of the
//! cranium: the skull is r_s(u) = s·(ellipsoid(u) + Σ features), u on the unit
//! sphere, with anatomical features as angular Gaussian bumps and dents
//! (brow ridge, orbits, nasal aperture and bones, zygomatic prominences,
//! maxilla, mandible with chin and gonial angles, occiput, cranial base);
//! the face is r_f(u) = r_s(u) + t(u), with a soft-tissue thickness field t
//! that is smooth, a few mm at the forehead and nasion, 15–25 mm over the
//! cheeks, scaled by a BMI-like factor, plus nose, lips, eyelids and ears
//! (the ears are a labelled patch). Both surfaces share the connectivity of
//! one icosphere, so the soft tissue between them is meshed by the layered
//! prism mesher ([`crate::mesh::generate::layered_prisms`]) and the skull
//! volume by layers towards the centre.
//!
//! Coordinates (mm): x to the subject's left, y anterior, z superior; the
//! origin is the centre of the cranium.

pub mod database;
mod model;

pub use database::{write_database, Database, SubjectEntry};
pub use model::{
    generate_subject, GenOptions, Landmark, Subject, SubjectParams, PATCH_EARS, PATCH_FACE,
    PATCH_RIM, PATCH_SKULL,
};
