//! The plan's fissures: slits opened in the mask before solving (the oral
//! fissure between lips that a scan or a segmentation fused), with a record
//! of the side each node's tissue is on, so that selections can send the
//! two lips each with its own bone (see [`crate::mesh::select::SideRecord`]).

use super::plan::{Fissure, Plan};
use crate::error::{Error, Result};
use crate::mesh::select::SideRecord;
use crate::mesh::{crack, DataArray, TetMesh};
use nalgebra::{Point3, Vector3};

/// The point data recording which side of fissure `f` each node's tissue is on.
pub fn side_name(f: &Fissure) -> String {
    format!("fissure_side_{}", f.name)
}

/// The side records of the plan's fissures present in `mesh` (written when
/// they were opened, here or by an earlier run, and carried by refinement).
pub fn side_records<'a>(mesh: &'a TetMesh, plan: &'a Plan) -> Vec<SideRecord<'a>> {
    plan.fissure
        .iter()
        .filter_map(|f| {
            mesh.data
                .point(&side_name(f))
                .filter(|a| a.components == 1)
                .map(|side| SideRecord {
                    plane: &f.plane,
                    side,
                })
        })
        .collect()
}

/// The plan's fissures opened in a mask.
pub struct Opened {
    pub mesh: TetMesh,
    /// Per fissure: the faces it cut (0 where the mask has the fissure's
    /// wall patch already: a mask written by an earlier run is not cut again).
    pub faces: Vec<usize>,
    /// The copies made of the mask's nodes: (copy, the mask's node it copies).
    pub copies: Vec<(usize, usize)>,
}

/// The mask with the plan's fissures opened.
pub fn open_all(mask: &TetMesh, plan: &Plan) -> Result<Opened> {
    let mut mesh = mask.clone();
    let mut faces = Vec::new();
    let mut parent: Vec<usize> = (0..mask.vertices.len()).collect();
    for (k, f) in plan.fissure.iter().enumerate() {
        if mesh.face_patches.contains(&f.patch) {
            faces.push(0);
            continue;
        }
        let what = format!("{}: fissure[{k}] '{}'", plan.source, f.name);
        let opened = open(&mesh, f, &what)?;
        faces.push(opened.faces);
        parent = opened.parent.iter().map(|&p| parent[p]).collect();
        mesh = opened.mesh;
    }
    let copies = (mask.vertices.len()..mesh.vertices.len())
        .map(|c| (c, parent[c]))
        .collect();
    Ok(Opened {
        mesh,
        faces,
        copies,
    })
}

/// Open one fissure: cut the interior faces inside its box between tets on
/// the two sides of its plane, and record each node's side.
fn open(mesh: &TetMesh, f: &Fissure, what: &str) -> Result<crack::Opened> {
    let side = tet_sides(mesh, f);
    let cut = crack::faces_between(mesh, |t| side[t]);
    if cut.is_empty() {
        let (lo, hi) = (f.region.min, f.region.max);
        return Err(Error::input(format!(
            "{what}: no interior face of the mask inside box {lo:?}..{hi:?} separates tets on the two sides of the plane; \
             check the plane and box against the mask's bounds {}",
            super::bounds_text(mesh)
        )));
    }
    let mut opened =
        crack::open(mesh, &cut, f.patch).map_err(|e| Error::input(format!("{what}: {e}")))?;
    let record = node_sides(&opened.mesh, &side);
    opened
        .mesh
        .data
        .set_point(DataArray::scalars(&side_name(f), record));
    Ok(opened)
}

/// Per tet whose centroid is inside the fissure's box: on the plane
/// normal's side or not; None outside the box.
fn tet_sides(mesh: &TetMesh, f: &Fissure) -> Vec<Option<bool>> {
    let nrm = Vector3::from(f.plane.normal).normalize();
    let p0 = Point3::from(f.plane.point);
    let (lo, hi) = (f.region.min, f.region.max);
    (0..mesh.tets.len())
        .map(|t| {
            let c = Point3::from(
                mesh.tets[t]
                    .iter()
                    .map(|&v| mesh.vertices[v].coords)
                    .sum::<Vector3<f64>>()
                    / 4.0,
            );
            (0..3)
                .all(|i| c[i] >= lo[i] && c[i] <= hi[i])
                .then(|| (c - p0).dot(&nrm) > 0.0)
        })
        .collect()
}

/// The side each node's tissue is on (+1 the normal's, −1 the other, 0 on
/// the slit's front or away from it), from its tets' sides.
fn node_sides(mesh: &TetMesh, side: &[Option<bool>]) -> Vec<f64> {
    let n = mesh.vertices.len();
    let (mut up, mut down) = (vec![false; n], vec![false; n]);
    for (t, tet) in mesh.tets.iter().enumerate() {
        for &v in tet {
            match side[t] {
                Some(true) => up[v] = true,
                Some(false) => down[v] = true,
                None => {}
            }
        }
    }
    (0..n)
        .map(|v| match (up[v], down[v]) {
            (true, false) => 1.0,
            (false, true) => -1.0,
            _ => 0.0,
        })
        .collect()
}
