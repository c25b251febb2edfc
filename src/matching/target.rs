//! The target of a matching as the descent reads it: the signed distance
//! d_T of the target domain sampled on a box grid (trilinear), over the
//! template and the target with a margin.

use crate::error::{Error, Result};
use crate::geometry::{Domain, Grid};
use crate::mesh::TetMesh;

/// How fine the grid of d_T is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GridSpacing {
    /// A spacing in the meshes' units.
    Absolute(f64),
    /// The target's bounding-box diagonal over this many cells.
    Divisions(f64),
}

impl Default for GridSpacing {
    /// 1/250 of the target's diagonal: the grid error stays well under the
    /// template's chord error on the phantom's meshes.
    fn default() -> Self {
        GridSpacing::Divisions(250.0)
    }
}

/// The grid of d_T over the template's and the target's bounding boxes,
/// with a margin of a tenth of the target's diagonal (so that a boundary
/// that overshoots still reads d_T). The template and the target must
/// overlap — matching deforms locally: a template whose centre is farther
/// than a quarter of the target's diagonal from the target's is refused
/// (align it first).
pub fn target_grid(target: &Domain, template: &TetMesh, spacing: GridSpacing) -> Result<Grid> {
    let (lo, hi) = target.bounds();
    let (tlo, thi) = template
        .bounds()
        .ok_or_else(|| Error::input("the template has no vertices"))?;
    let diag = (hi - lo).norm();
    let gap = (nalgebra::center(&tlo, &thi) - nalgebra::center(&lo, &hi)).norm();
    if gap > 0.25 * diag {
        return Err(Error::input(format!(
            "the template's centre is {gap:.3} from the target's ({:.0} % of its diagonal): they are not aligned; \
             align them first (similarity ICP: `--align`, OntoOptions::align) — matching deforms locally",
            100.0 * gap / diag
        )));
    }
    let h = match spacing {
        GridSpacing::Absolute(h) => h,
        GridSpacing::Divisions(k) => diag / k,
    };
    Grid::sample(
        |p| target.distance(p),
        &lo.inf(&tlo),
        &hi.sup(&thi),
        h,
        0.1 * diag,
    )
}
