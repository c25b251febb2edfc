//! # masque
//!
//! A linear-elastic tetrahedral finite-element simulator for craniofacial soft
//! tissue. One P1 elasticity core ([`fem`]) drives the algorithms of numerical
//! facial reconstruction: sphere wrapping of defective skull scans, elastic
//! shape matching by signed-distance gradient descent, and the transport of
//! template faces onto an unknown skull.
//!
//! Modules, bottom-up (a module depends only on those above it):
//! - [`mesh`]: triangle surfaces and tet meshes, boundary extraction, topology and quality checks, generators;
//! - [`io`]: VTK (legacy and XML), STL, OBJ, PLY, OFF, chosen by extension, written atomically;
//! - [`fem`]: P1 linear elasticity — materials, parallel assembly, loads, Dirichlet elimination, sparse Cholesky with nested-dissection ordering, stresses;
//! - [`geometry`]: BVH closest point and ray queries, winding numbers, signed distance and grids, surface distances, ICP;
//! - [`wrap`]: sphere wrapping of defective skull scans (seed 001 §2);
//! - [`matching`]: elastic shape matching by signed-distance gradient descent (seed 001 §3);
//! - [`morph`]: landmark and surface morphing (thin-plate splines, seed 000 §2.2) for the methods measured beside matching;
//! - [`osteotomy`]: surgical plans (bone segments, rigid motions, sliding regions) and the soft-tissue prediction;
//! - [`phantom`]: synthetic craniofacial subjects, the embedded default data; [`report`]: PNG renders and plots;
//! - [`demo`]: `masque demo`'s stages, each returning its figures;
//! - [`limits`]: work needing more memory than the machine has is refused before it starts;
//! - [`rng`]: the deterministic generator the phantom and the tests draw from (no dependency).

pub mod craniofacial;
pub mod demo;
pub mod error;
pub mod fem;
pub mod geometry;
pub mod io;
pub mod limits;
pub mod matching;
pub mod mesh;
pub mod morph;
pub mod osteotomy;
pub mod phantom;
pub mod report;
pub mod rng;
pub mod treatment;
pub mod wrap;

pub use error::{Error, Result};
