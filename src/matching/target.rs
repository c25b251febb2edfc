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
    Grid::sample_banded(
        |p| target.distance(p),
        &lo.inf(&tlo),
        &hi.sup(&thi),
        h,
        0.1 * diag,
        band(target, template, h),
    )
}

/// How far from the target's surfaces d_T is sampled exactly
/// (`Grid::sample_banded`): 1.5 × the largest |d_T| on the template's
/// boundary plus 6 grid cells (a line-search trial steps ≤ 0.02 of the
/// diagonal past an accepted position: a few cells), and at least the
/// descent's truncation depth c = max(4h, 1.5 × an edge) (`Descent::new`,
/// default `truncation`) plus a cell's diagonal, so that a node deeper
/// inside reads −c from either grid. The descent moves the boundary towards
/// the zero set, so its positions stay within this band, where the grid
/// holds the dense grid's values (the same bits); beyond it, interpolated
/// coarser exact values beyond the band on the same side. This is a bound
/// by construction for the boundary's start and observed (not proven) for
/// its path: on the demo's and the level-5 phantom's matchings the results
/// equal the dense grid's to the last bit.
fn band(target: &Domain, template: &TetMesh, h: f64) -> f64 {
    let boundary = crate::mesh::topology::extract_boundary(template);
    let points: Vec<_> = boundary
        .to_volume
        .iter()
        .map(|&v| template.vertices[v])
        .collect();
    let far = target
        .distances(&points)
        .into_iter()
        .map(f64::abs)
        .fold(0.0, f64::max);
    // The longest tet edge bounds the descent's edge (a mean of boundary edges).
    let edge = template
        .tets
        .iter()
        .flat_map(|t| {
            [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
                .map(|(a, b)| (template.vertices[t[a]] - template.vertices[t[b]]).norm())
        })
        .fold(0.0, f64::max);
    (1.5 * far + 6.0 * h).max(1.5 * edge + 2.0 * h).max(8.0 * h)
}
