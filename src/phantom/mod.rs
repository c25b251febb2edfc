//! Synthetic craniofacial subjects: the embedded default data of masque.
//!
//! A subject's bone is an implicit surface, a smooth union of primitives
//! (neurocranium and its base, upper face plate and maxilla, dental arches,
//! nasal bones, brow ridge, zygomatic bodies and arches, mandible body, ramus
//! and chin, mastoids, the floor of the mouth) minus the orbits and the
//! nasal aperture ([`anatomy`]); the skull surface is its outermost crossing
//! along rays from the origin, sampled on an icosphere, so it is closed and
//! star-shaped. The face is the skull offset along smoothed normals by a
//! soft-tissue thickness field: a few mm at the forehead and nasion, 15–25 mm
//! over the cheeks scaled by a BMI-like factor, plus nose, lips, eyelids over
//! the orbits, chin and ears (a labelled patch). Skull and face share the
//! icosphere's connectivity, so the soft tissue between them is meshed by the
//! layered prism mesher ([`crate::mesh::generate::layered_prisms`]) and the
//! skull's inside by [`crate::mesh::generate::star_volume`].
//!
//! Subjects differ by scale, sex-like and age-like parameters, a BMI-like
//! index and 15 shape modes (cranial length, width and height, face height,
//! prognathism, zygomatic and mandibular width, chin, orbits, brow ridge,
//! nose, lips, cheeks, occiput).
//!
//! Coordinates (mm): x to the subject's left, y anterior, z superior; the
//! origin lies between the ear canals.

mod anatomy;
pub mod database;
pub mod evaluate;
mod model;

pub use anatomy::SubjectParams;
pub use database::{subject_params, write_database, write_database_layers, Database, SubjectEntry};
pub use evaluate::{evaluate_wrap, WrapEvaluation};
pub use model::{generate_subject, GenOptions, Subject};
