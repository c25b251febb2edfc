//! Craniofacial templates, face transport and leave-one-out validation
//! (seed 001 §4–5).
//!
//! A database of subjects, each with a skull S_i, a face F_i and the mask
//! M_i between them. A reference mask M0 (subject R) is matched onto every
//! other mask: M_i = (I + u_i)(M0), so that all templates share M0's
//! vertices and connectivity ([`templates`]); any convex combination
//! w = Σ α_i u_i is a new shape (I + w)(M0) ([`templates::average`]).
//! An unknown skull S_T is reached from the reference skull volume S0 by a
//! skull matching u0 ([`skull`]); each template M_i is then deformed as an
//! elastic body with U_i = u0 − u_i prescribed on its skull boundary and
//! zero traction elsewhere ([`transport`]): N faces on the unknown skull,
//! whose mean is the prediction ([`predict`]). [`loo`] leaves each subject
//! out in turn and measures the prediction against its true face with the
//! discrepancy D of §5 (`geometry::distance`), as the seed's Table 1.
//! Every finished unit is kept in a [`cache`] so a killed run resumes.

pub mod cache;
pub mod database;
pub mod footprint;
pub mod loo;
pub mod matched;
pub mod predict;
pub mod skull;
pub mod templates;
pub mod transport;
pub mod units;

pub use database::{Member, Members};
pub use predict::{reconstruct, Prediction, ReconstructOptions};
pub use templates::{average, Templates};
