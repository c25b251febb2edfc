//! The target of a matching as the descent reads it: the signed distance
//! d_T of the target domain sampled on a box grid (trilinear), over the
//! template and the target with a margin.

use super::{match_shape_on_demand, MatchIteration, MatchOptions, Matched};
use crate::error::{Error, Result};
use crate::geometry::banded::Band;
use crate::geometry::{Domain, Grid};
use crate::mesh::TetMesh;
use std::time::Instant;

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

/// How far a grid's exact values reach ([`target_grid`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reach {
    #[default]
    /// Within the descent's truncation depth of the target's surfaces; the
    /// other cells the descent reads where the value matters are made exact
    /// as it reads them ([`match_on_grid`]). Read as given
    /// ([`super::match_shape`]) the template's boundary starts off it and the
    /// descent stops there (`MatchReport::left_band`).
    Local,
    /// Within 1.5 × the largest |d_T| on the template's boundary + 6 cells
    /// of the target's surfaces, everywhere.
    Global,
    /// Every node.
    Dense,
}

/// The grid of d_T over the template's and the target's bounding boxes,
/// with a margin of a tenth of the target's diagonal (so that a boundary
/// that overshoots still reads d_T), exact as far as `reach` says. The
/// template and the target must overlap — matching deforms locally: a
/// template whose centre is farther than a quarter of the target's
/// diagonal from the target's is refused (align it first). `truncation`
/// is the descent's (`MatchOptions::truncation`): the band reaches past
/// the depth −c at which it truncates d_T inside the target.
pub fn target_grid(
    target: &Domain,
    template: &TetMesh,
    spacing: GridSpacing,
    reach: Reach,
    truncation: f64,
) -> Result<Grid> {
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
        &band(target, template, h, reach, truncation),
    )
}

/// A matching on a grid of d_T and what the grid took.
pub struct GridMatch {
    pub matched: Matched,
    pub grid: Grid,
    /// The reach of the grid the matching ran on.
    pub reach: Reach,
    /// Seconds spent sampling grids (every reach tried); the nodes made
    /// exact during the descent are the descent's (`MatchReport::on_demand`).
    pub grid_seconds: f64,
}

/// Match `template` onto `target` on a grid of d_T exact wherever the
/// descent reads it: the band `start` (`Local`: the default), its cells
/// made exact as the descent reads them ([`match_shape_on_demand`]), so
/// the result is the dense grid's (the same bits). Should a node still
/// read d_T off the exact nodes where it matters (`MatchReport::left_band`:
/// not expected, every such read is made exact first), the matching is run
/// again on the global band, then on the dense grid.
pub fn match_on_grid(
    template: &TetMesh,
    target: &Domain,
    spacing: GridSpacing,
    start: Reach,
    opts: &MatchOptions,
    progress: &dyn Fn(&MatchIteration),
) -> Result<GridMatch> {
    let mut grid_seconds = 0.0;
    let reaches = [Reach::Local, Reach::Global, Reach::Dense];
    for reach in reaches.into_iter().skip_while(|&r| r != start) {
        let t = Instant::now();
        let mut grid = target_grid(target, template, spacing, reach, opts.truncation)?;
        grid_seconds += t.elapsed().as_secs_f64();
        let field = |p: &nalgebra::Point3<f64>| target.distance(p);
        let mut matched = match_shape_on_demand(template, &mut grid, &field, opts, progress)?;
        if !matched.report.left_band || reach == Reach::Dense {
            // The exact d_T at the matched nodes, not the grid's interpolant
            // (far inside, a banded grid's is only "beyond the band").
            matched.distance = target.distances(&matched.mesh.vertices);
            return Ok(GridMatch {
                matched,
                grid,
                reach,
                grid_seconds,
            });
        }
    }
    unreachable!("the dense grid is always exact")
}

/// Where d_T is sampled exactly (`Grid::sample_banded`). `Local`: inside
/// the target, within the descent's truncation depth c = max(4h, 1.5 × the
/// mean boundary edge) (`Descent::new`, default `truncation`) plus a cell's
/// diagonal of the zero set — so that a node deeper inside reads −c from
/// either grid —; outside it, within a cell's diagonal (a cell holding a
/// node farther out lies wholly outside, above −c: reading it is made
/// exact). Every other cell the descent reads where the value matters — a
/// boundary node's anywhere, an inner node's above −c — is made exact as
/// it is read ([`match_shape_on_demand`]), so the far values need not
/// approximate d, only lie beyond the band (`Band::checked`). (Until
/// 2026-12-18 the band also held a ball of radius 1.5 |d_T(x_i)| + 6h about
/// each boundary node x_i, the reach of its path: observed, not
/// guaranteed, and two thirds of the exact nodes of a mask's grid.)
/// `Global`: the width 1.5 × the largest |d_T(x_i)| + 6h (and at least the
/// local width, and 8h) on both sides.
fn band(target: &Domain, template: &TetMesh, h: f64, reach: Reach, truncation: f64) -> Band {
    if reach == Reach::Dense {
        return Band::uniform(f64::INFINITY);
    }
    let boundary = crate::mesh::topology::extract_boundary(template);
    let points: Vec<_> = boundary
        .to_volume
        .iter()
        .map(|&v| template.vertices[v])
        .collect();
    let faces = &boundary.surface.triangles;
    let edge = faces
        .iter()
        .map(|f| (points[f[0]] - points[f[1]]).norm())
        .sum::<f64>()
        / faces.len().max(1) as f64;
    let c = (truncation * h).max(1.5 * edge);
    let cell = 3f64.sqrt() * h * 1.01;
    let width = c + cell;
    match reach {
        Reach::Local => Band {
            inside: width,
            outside: cell,
            balls: Vec::new(),
            checked: true,
        },
        _ => {
            let d = target.distances(&points);
            let far = d.iter().map(|d| d.abs()).fold(0.0, f64::max);
            Band {
                checked: true,
                ..Band::uniform((1.5 * far + 6.0 * h).max(width).max(8.0 * h))
            }
        }
    }
}
