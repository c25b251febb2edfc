//! Matching onto a target given by its surfaces — what `masque match` does,
//! and what a reconstruction's template and skull matchings will do: an
//! optional similarity pre-alignment, the grid of d_T, the descent, and
//! (with `measure`) the exact distances between the matched boundary and
//! the target surfaces (DESIGN.md: the nodal error hides the chord error
//! between nodes).

use super::{match_on_grid, GridMatch, GridSpacing, MatchIteration, MatchOptions, Matched, Reach};
use crate::error::Result;
use crate::geometry::icp::{align, IcpOptions, IcpReport};
use crate::geometry::{surface_distances, Domain, SurfaceDistances};
use crate::mesh::{topology, TetMesh, TriMesh};

/// How to match onto surfaces.
#[derive(Clone, Debug, Default)]
pub struct OntoOptions {
    pub matching: MatchOptions,
    pub spacing: GridSpacing,
    /// Similarity ICP (with scale) of the template's boundary onto the
    /// target's surfaces before matching.
    pub align: bool,
    /// Measure the matched boundary against the target surfaces (exact,
    /// area-sampled: a few seconds on a level-5 mask; a study that keeps
    /// only the boundary error leaves it off).
    pub measure: bool,
    /// The grid's exact band to start from ([`match_on_grid`]); `Dense`
    /// checks a banded result against the dense grid.
    pub reach: Reach,
}

/// A match onto surfaces, with what it took.
pub struct SurfaceMatch {
    pub matched: Matched,
    /// The pre-alignment (with `align`), applied before matching.
    pub alignment: Option<IcpReport>,
    /// Exact distances between the matched boundary and the target
    /// surfaces (with `measure`).
    pub boundary_to_target: Option<SurfaceDistances>,
    pub grid_spacing: f64,
    pub grid_dims: [usize; 3],
    /// Time to sample d_T on the grid (the descent's is in the report).
    pub grid_seconds: f64,
    /// How far the grid's exact values reached ([`match_on_grid`]).
    pub grid_reach: Reach,
}

/// What `masque match --json` prints (and `masque.match` returns): the
/// descent's report with the alignment, the exact distances and the grid.
#[derive(serde::Serialize)]
pub struct OntoReport<'a> {
    #[serde(flatten)]
    pub matching: &'a super::MatchReport,
    /// The pre-alignment (with `align`), applied before matching.
    pub alignment: Option<IcpReport>,
    /// Exact distances between the matched boundary and the target surface(s).
    pub boundary_to_target: Option<SurfaceDistances>,
    pub grid_spacing: f64,
    /// Seconds to sample d_T on the grid (the descent's are `seconds`, the
    /// nodes it made exact, `on_demand`, included).
    pub grid_seconds: f64,
    /// How far the grid was exact before the descent.
    pub grid_reach: Reach,
    /// Where the convergence plot was written, if it was.
    pub convergence_plot: Option<String>,
}

impl SurfaceMatch {
    /// The report, naming the convergence plot if one was written.
    pub fn report(&self, convergence_plot: Option<String>) -> OntoReport<'_> {
        OntoReport {
            matching: &self.matched.report,
            alignment: self.alignment.clone(),
            boundary_to_target: self.boundary_to_target.clone(),
            grid_spacing: self.grid_spacing,
            grid_seconds: self.grid_seconds,
            grid_reach: self.grid_reach,
            convergence_plot,
        }
    }
}

/// Match `template` onto the domain `target` whose boundary is `surfaces`
/// (one surface: the face and the skull of a mask together). `progress`
/// gets each iteration.
pub fn match_onto(
    template: &TetMesh,
    target: &Domain,
    surfaces: &TriMesh,
    opts: &OntoOptions,
    progress: &dyn Fn(&MatchIteration),
) -> Result<SurfaceMatch> {
    let mut template = template.clone();
    let alignment = if opts.align {
        let b = topology::extract_boundary(&template).surface;
        let icp = IcpOptions {
            scale: true,
            ..Default::default()
        };
        let r = align(&b, surfaces, icp)?;
        r.transform.apply_all(&mut template.vertices);
        Some(r)
    } else {
        None
    };
    let GridMatch {
        matched,
        grid,
        reach,
        grid_seconds,
    } = match_on_grid(
        &template,
        target,
        opts.spacing,
        opts.reach,
        &opts.matching,
        progress,
    )?;
    let boundary_to_target = if opts.measure {
        let boundary = topology::extract_boundary(&matched.mesh).surface;
        Some(surface_distances(&boundary, surfaces, grid.spacing / 2.0)?)
    } else {
        None
    };
    Ok(SurfaceMatch {
        matched,
        alignment,
        boundary_to_target,
        grid_spacing: grid.spacing,
        grid_dims: grid.dims,
        grid_seconds,
        grid_reach: reach,
    })
}

/// One surface made of several (their vertices and triangles side by side).
pub fn concatenate(surfaces: &[&TriMesh]) -> TriMesh {
    let mut out = TriMesh::default();
    for s in surfaces {
        let off = out.vertices.len();
        out.vertices.extend_from_slice(&s.vertices);
        out.triangles
            .extend(s.triangles.iter().map(|t| t.map(|v| v + off)));
    }
    out
}
