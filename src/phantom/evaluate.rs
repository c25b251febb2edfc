//! How close a wrap of a phantom's scanned skull comes to its clean skull
//! (issue 5's acceptance): symmetric Hausdorff distance over everything and
//! outside the regions an enclosing surface cannot follow
//! ([`Anatomy::wrap_concavity`](super::anatomy::Anatomy::wrap_concavity)),
//! and the largest distance inside each of those regions.

use super::anatomy::Anatomy;
use super::SubjectParams;
use crate::error::Result;
use crate::geometry::distance::one_sided_where;
use crate::geometry::{OneSided, TriangleIndex};
use crate::mesh::TriMesh;

#[derive(Clone, Debug, serde::Serialize)]
pub struct RegionError {
    pub region: String,
    /// Symmetric Hausdorff distance restricted to the region (mm).
    pub hausdorff: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct WrapEvaluation {
    /// Symmetric Hausdorff distance over both whole surfaces (mm).
    pub hausdorff: f64,
    /// … outside the excluded regions (mm).
    pub hausdorff_outside: f64,
    pub wrapped_to_clean: OneSided,
    pub clean_to_wrapped: OneSided,
    /// Every excluded region with its own Hausdorff distance.
    pub regions: Vec<RegionError>,
    /// Fraction of the wrap's vertices outside the excluded regions that
    /// lie on the scan (clamped), and how many vertices are outside.
    pub clamped_fraction_outside: f64,
    pub vertices_outside: usize,
}

/// Compare `wrapped` (with its vertices' `clamped` flags) with the
/// subject's clean skull, sampled at `h` (mm).
pub fn evaluate_wrap(
    params: &SubjectParams,
    wrapped: &TriMesh,
    clamped: &[bool],
    clean: &TriMesh,
    h: f64,
) -> Result<WrapEvaluation> {
    let anatomy = Anatomy::new(params);
    let outside: Vec<bool> = wrapped
        .vertices
        .iter()
        .map(|p| anatomy.wrap_concavity(p).is_none())
        .collect();
    let vertices_outside = outside.iter().filter(|&&o| o).count();
    let clamped_outside = outside
        .iter()
        .zip(clamped)
        .filter(|(&o, &c)| o && c)
        .count();
    let (iw, ic) = (TriangleIndex::new(wrapped)?, TriangleIndex::new(clean)?);
    let both = |keep: &(dyn Fn(&nalgebra::Point3<f64>) -> bool + Sync)| {
        (
            one_sided_where(wrapped, &ic, h, keep),
            one_sided_where(clean, &iw, h, keep),
        )
    };
    let (aw, ac) = both(&|_| true);
    let (ow, oc) = both(&|p| anatomy.wrap_concavity(p).is_none());
    let names = [
        "orbits",
        "skull base within 20 mm of the scan's open bottom",
        "between the mandibular rami, under the skull base",
        "scan holes (foramen magnum, mental foramina)",
    ];
    let regions = names
        .iter()
        .map(|&name| {
            let (a, b) = both(&|p| anatomy.wrap_concavity(p) == Some(name));
            RegionError {
                region: name.to_string(),
                hausdorff: a.hausdorff.max(b.hausdorff),
            }
        })
        .collect();
    Ok(WrapEvaluation {
        hausdorff: aw.hausdorff.max(ac.hausdorff),
        hausdorff_outside: ow.hausdorff.max(oc.hausdorff),
        wrapped_to_clean: ow,
        clean_to_wrapped: oc,
        regions,
        clamped_fraction_outside: clamped_outside as f64 / vertices_outside.max(1) as f64,
        vertices_outside,
    })
}
