//! Geometry queries on triangle surfaces: a BVH for exact closest points and
//! segment intersections, generalized winding numbers, signed distance to a
//! surface or a multi-surface domain sampled on grids, and surface-to-surface
//! distances (the discrepancy D of seed 001 §5, Hausdorff, RMS), and mean
//! curvature by quadric fitting (seed 003 §2.2), and plane sections (the
//! contours of seed 003 §2.3).

pub mod banded;
pub mod bvh;
pub mod curvature;
pub mod distance;
pub mod icp;
pub mod sdf;
pub mod section;
pub mod triangle;

pub use bvh::{Closest, Hit, TriangleIndex};
pub use distance::{surface_distances, OneSided, SurfaceDistances};
pub use sdf::{Domain, Grid, SignMethod, SignedDistance};
pub use triangle::Feature;
