//! Demo stage "geometry": the distance, signed-distance and ICP tools on
//! shapes with known answers (concentric spheres, a rotated lumpy copy).

use crate::error::Result;
use crate::geometry::icp::{align, IcpOptions};
use crate::geometry::{surface_distances, Domain, Grid, SignMethod, SignedDistance};
use crate::mesh::{generate, TriMesh};
use nalgebra::{Point3, Rotation3, Vector3};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct GeometryStage {
    /// D between concentric polyhedral spheres of radii 60 and 50 (exact: 10).
    pub discrepancy_outer_to_inner: f64,
    pub discrepancy_inner_to_outer: f64,
    pub hausdorff: f64,
    /// Signed distance of the mask domain (inside r = 60, outside r = 50) sampled on a grid.
    pub grid_dims: [usize; 3],
    /// At r = 52 (in the tissue, exact −2; trilinear on the grid) and at the centre (inside the skull, exact +50).
    pub sdf_mid_tissue: f64,
    pub sdf_centre: f64,
    /// ICP of a rotated and shifted copy: rotation error (Frobenius) and RMS after.
    pub icp_rotation_error: f64,
    pub icp_rms_final: f64,
    pub mask_grid: String,
    pub seconds: f64,
}

fn sphere(r: f64) -> TriMesh {
    let mut s = generate::icosphere(4);
    for p in &mut s.vertices {
        *p = Point3::from(p.coords * r);
    }
    s
}

/// A lumpy, anisotropic copy of a sphere, so that the shape has no symmetry
/// ICP could settle on.
fn lumpy(s: &TriMesh) -> TriMesh {
    let mut m = s.clone();
    for p in &mut m.vertices {
        let u = p.coords / 60.0;
        let bump = 1.0 + 0.25 * u.x + 0.15 * u.x * u.y + 0.2 * u.z * u.z - 0.1 * u.x * u.y * u.z;
        *p = Point3::from(Vector3::new(1.3 * p.x, 0.9 * p.y, 0.7 * p.z) * bump);
    }
    m
}

pub fn geometry_stage(out: &Path) -> Result<GeometryStage> {
    let t0 = Instant::now();
    let (face, skull) = (sphere(60.0), sphere(50.0));
    let d = surface_distances(&face, &skull, 1.0)?;
    let mask = Domain::between(
        SignedDistance::new(&face, SignMethod::Pseudonormal)?,
        SignedDistance::new(&skull, SignMethod::Pseudonormal)?,
    )?;
    let (lo, hi) = mask.bounds();
    let g = Grid::sample(|p| mask.distance(p), &lo, &hi, 2.0, 4.0)?;
    let path = out.join("geometry_mask_sdf.vti");
    g.write_vti(&path)?;
    let rot = Rotation3::from_euler_angles(0.3, -0.2, 0.5).into_inner();
    let fixed = lumpy(&face);
    let mut moving = fixed.clone();
    for p in &mut moving.vertices {
        *p = Point3::from(rot.transpose() * (p.coords - Vector3::new(4.0, -2.0, 3.0)));
    }
    let icp = align(&moving, &fixed, IcpOptions::default())?;
    Ok(GeometryStage {
        discrepancy_outer_to_inner: d.a_to_b.discrepancy,
        discrepancy_inner_to_outer: d.b_to_a.discrepancy,
        hausdorff: d.hausdorff,
        grid_dims: g.dims,
        sdf_mid_tissue: g.interpolate(&Point3::new(52.0, 0.0, 0.0)).0,
        sdf_centre: mask.distance(&Point3::origin()),
        icp_rotation_error: (icp.transform.matrix() - rot).norm(),
        icp_rms_final: icp.rms_final,
        mask_grid: path.display().to_string(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}
