//! Hole repair of skull meshes (seed 002 §3.2.1).
//!
//! Every boundary loop of the surface is a hole. Each is covered by a
//! patch triangulated, refined to the rim's edge length and faired to a
//! membrane ([`crate::mesh::fill`], after Liepa 2003), and the patch is then
//! brought onto the surface the rim belongs to by one of the seed's two
//! methods:
//!
//! - [`Repair::Implicit`], the seed's method for general holes: an
//!   implicit surface ([`super::implicit`]) fitted to the rings of mesh
//!   vertices around the rim; the inserted points projected onto it; the
//!   patch smoothed (one umbrella sweep, then projected again, three times).
//! - [`Repair::Layers`], the seed's advancing layer-wise solution (ALS) for
//!   big holes: the inserted points taken a layer at a time, outermost
//!   (next to the rim) first. Each layer is projected onto the current
//!   implicit surface S (step 1), added to its constraints, and S refitted
//!   (steps 2–3); the layers not yet placed are faired again between the
//!   placed ones before the next is projected. The seed refits after every
//!   point; masque refits after every layer (a layer's points are
//!   independent of one another's projections; the fits drop from one per
//!   point to one per ring).
//! - [`Repair::Flat`]: the faired membrane alone, as a baseline.
//!
//! By default holes with at most [`HoleOptions::small_edges`] rim edges are
//! repaired with the implicit method and larger ones with layers; holes
//! wider than a quarter of the surface's bounding-box diagonal (the open
//! bottom of a cut scan, the missing half of a face) are left open and
//! reported, as are rims of more than [`crate::mesh::fill::MAX_RIM`] edges.

use super::implicit::{Implicit, Projected};
use crate::error::{Error, Result};
use crate::geometry::bvh::TriangleIndex;
use crate::geometry::distance::{one_sided, OneSided};
use crate::mesh::fill::{self, Patch, MAX_RIM};
use crate::mesh::topology::{self, boundary_loops};
use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};
use std::time::Instant;

/// How a hole's patch is brought onto the surface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Repair {
    /// The faired membrane, not projected (a baseline).
    Flat,
    /// Projected onto an implicit surface fitted to the rim's rings.
    Implicit,
    /// The advancing layer-wise solution (ALS).
    Layers,
}

impl Repair {
    pub fn name(self) -> &'static str {
        match self {
            Repair::Flat => "flat",
            Repair::Implicit => "implicit",
            Repair::Layers => "layers",
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct HoleOptions {
    /// One method for every hole; None: implicit up to `small_edges` rim
    /// edges, layers above.
    pub repair: Option<Repair>,
    pub small_edges: usize,
    /// Holes wider than this (the largest distance between two rim
    /// vertices) are left open; None: a quarter of the bounding-box diagonal.
    pub max_diameter: Option<f64>,
}

impl Default for HoleOptions {
    fn default() -> Self {
        HoleOptions {
            repair: None,
            small_edges: 40,
            max_diameter: None,
        }
    }
}

/// One hole: its rim and what was done with it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Hole {
    pub rim_edges: usize,
    /// Length of the rim.
    pub perimeter: f64,
    /// The largest distance between two rim vertices.
    pub diameter: f64,
    /// Mean of the rim's vertices.
    pub centre: [f64; 3],
    /// How it was filled; None when left open.
    pub repair: Option<Repair>,
    /// Why it was left open.
    pub left_open: Option<String>,
    pub vertices_added: usize,
    pub triangles_added: usize,
    /// ALS layers (1 for the implicit method; 0 flat or open).
    pub layers: usize,
    /// Inserted vertices whose projection onto the implicit surface did not
    /// converge within reach (kept where the membrane put them).
    pub unprojected: usize,
    pub seconds: f64,
}

/// The repaired surface and the report.
#[derive(Clone, Debug)]
pub struct Filled {
    pub mesh: TriMesh,
    pub holes: Vec<Hole>,
    /// The patch of each filled hole (for measuring it), in `holes`' order
    /// (None where left open).
    pub patches: Vec<Option<Patch>>,
    /// Duplicate vertices merged before the loops were traced (an STL soup
    /// has every vertex repeated).
    pub merged_vertices: usize,
    /// Boundary edges that close no loop (an inconsistently oriented rim).
    pub unclosed_edges: usize,
    /// The handles of the input (its genus, summed over its manifold
    /// components, from V − E + F = 2 − 2g − b): tunnels through the surface, which have no
    /// boundary — a closed scan whose thin bone was lost has these, not
    /// holes — and which boundary repair leaves as they are.
    pub tunnels: i64,
    /// The width limit used (the option's, or the default's).
    pub max_diameter: f64,
    pub warnings: Vec<String>,
    pub seconds: f64,
}

impl Filled {
    pub fn filled(&self) -> usize {
        self.holes.iter().filter(|h| h.repair.is_some()).count()
    }
}

/// The summary written beside a repaired surface.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HoleReport<'a> {
    pub holes_found: usize,
    pub holes_filled: usize,
    pub holes_left_open: usize,
    pub vertices: usize,
    pub triangles: usize,
    pub merged_vertices: usize,
    pub unclosed_edges: usize,
    pub tunnels: i64,
    /// "auto", or the one method asked for.
    pub method: &'static str,
    pub small_edges: usize,
    /// The width limit used.
    pub max_diameter: f64,
    pub warnings: &'a [String],
    pub seconds: f64,
    pub holes: &'a [Hole],
}

impl Filled {
    pub fn report<'a>(&'a self, options: &'a HoleOptions) -> HoleReport<'a> {
        HoleReport {
            holes_found: self.holes.len(),
            holes_filled: self.filled(),
            holes_left_open: self.holes.len() - self.filled(),
            vertices: self.mesh.vertices.len(),
            triangles: self.mesh.triangles.len(),
            merged_vertices: self.merged_vertices,
            unclosed_edges: self.unclosed_edges,
            tunnels: self.tunnels,
            method: options.repair.map_or("auto", Repair::name),
            small_edges: options.small_edges,
            max_diameter: self.max_diameter,
            warnings: &self.warnings,
            seconds: self.seconds,
            holes: &self.holes,
        }
    }
}

/// The largest dihedral angle a patch may make (with the mesh at its rim or
/// inside itself): beyond it the patch folds back onto the surface, as the
/// only patch of a loose fragment's rim (a lone triangle, a small disc)
/// does — its rim is not a hole.
pub const MAX_FOLD_DEGREES: f64 = 150.0;

impl HoleOptions {
    /// Refuse a width limit that is not a positive length.
    pub fn validate(&self) -> Result<()> {
        match self.max_diameter {
            Some(d) if !(d > 0.0 && d.is_finite()) => Err(Error::input(format!(
                "--max-diameter {d}: the width of the largest hole to fill, a positive length in the surface's units"
            ))),
            _ => Ok(()),
        }
    }
}

/// Repair the holes of `mesh` (`context` names it in errors). The output
/// is the input merged (duplicate vertices joined, degenerate triangles
/// and unreferenced vertices dropped) with the patches appended, and the
/// [`PATCH_ARRAY`] point array; the input's other data and patch labels
/// are dropped (they have no value on the patches).
pub fn fill_holes(mesh: &TriMesh, options: &HoleOptions, context: &str) -> Result<Filled> {
    let start = Instant::now();
    options.validate()?;
    let (mut out, merged_vertices) = merged(mesh, context)?;
    let (lo, hi) = out.bounds().expect("a surface with triangles has bounds");
    let max_diameter = options.max_diameter.unwrap_or(0.25 * (hi - lo).norm());
    let loops = boundary_loops(&out.triangles);
    let tunnels = genus(&out, &loops);
    let surface = Surroundings::of(&out);
    let mut holes = Vec::new();
    let mut patches = Vec::new();
    for (rim, across) in loops.loops.iter().zip(&loops.across) {
        let (hole, patch) = repair_hole(&surface, rim, across, options, max_diameter);
        holes.push(hole);
        patches.push(patch);
    }
    let mut label = vec![0i32; out.triangles.len()];
    for (k, patch) in patches.iter().flatten().enumerate() {
        append(&mut out, patch);
        label.resize(out.triangles.len(), k as i32 + 1);
    }
    out.data
        .set_cell(crate::mesh::DataArray::labels(PATCH_ARRAY, label));
    let warnings = warnings(&out, &loops, options, (hi - lo).norm());
    Ok(Filled {
        mesh: out,
        holes,
        patches,
        merged_vertices,
        unclosed_edges: loops.unclosed_edges,
        tunnels,
        max_diameter,
        warnings,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// What the user should know of the input and the result.
fn warnings(
    out: &TriMesh,
    loops: &crate::mesh::topology::BoundaryLoops,
    options: &HoleOptions,
    size: f64,
) -> Vec<String> {
    let mut w = Vec::new();
    if loops.unclosed_edges > 0 {
        w.push(format!(
            "{} boundary edges close no loop (triangles wound inconsistently or repeated around them): those holes \
             are not filled",
            loops.unclosed_edges
        ));
    }
    let t = topology::surface_topology(out);
    if t.inconsistently_oriented_edges > 0 {
        w.push(format!(
            "{} edges join triangles wound opposite ways: each patch follows the winding of its rim's triangles",
            t.inconsistently_oriented_edges
        ));
    }
    if t.watertight && out.signed_volume() < 0.0 {
        w.push("the repaired surface is wound inward (its enclosed volume is negative), as the input was".into());
    }
    if let Some(d) = options.max_diameter {
        let edge = out.mean_edge_length();
        if d > size {
            w.push(format!(
                "--max-diameter {d} is larger than the whole surface ({size:.4} across): no hole is left open for its width — \
                 other units?"
            ));
        } else if d < edge {
            w.push(format!(
                "--max-diameter {d} is shorter than the surface's mean edge ({edge:.4}): every hole is left open — \
                 other units?"
            ));
        }
    }
    w
}

/// The input checked and merged; the number of vertices merged.
fn merged(mesh: &TriMesh, context: &str) -> Result<(TriMesh, usize)> {
    mesh.validate(context)?;
    if mesh.triangles.is_empty() {
        return Err(Error::mesh(
            context,
            "the surface has no triangles".to_string(),
        ));
    }
    let mut out = TriMesh::new(mesh.vertices.clone(), mesh.triangles.clone());
    // Merging keeps the vertex order of a surface without duplicates (its
    // numbering, which landmarks and correspondences may use).
    let merged = topology::merge_duplicate_vertices(&mut out, 0.0);
    if out.triangles.is_empty() {
        return Err(Error::mesh(
            context,
            format!(
                "all {} triangles are degenerate (two corners the same point)",
                mesh.triangles.len()
            ),
        ));
    }
    Ok((out, merged))
}

/// What a hole's repair reads of the surface around it.
struct Surroundings<'a> {
    points: &'a [Point3<f64>],
    normals: Vec<Vector3<f64>>,
    neighbours: Vec<Vec<usize>>,
}

impl<'a> Surroundings<'a> {
    fn of(mesh: &'a TriMesh) -> Self {
        Surroundings {
            points: &mesh.vertices,
            normals: crate::mesh::vertex_normals(&mesh.vertices, &mesh.triangles)
                .into_iter()
                .map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros))
                .collect(),
            neighbours: topology::vertex_neighbours(mesh.vertices.len(), &mesh.triangles),
        }
    }

    /// Whether the mesh has an edge between vertices a and b (either way).
    fn joined(&self, a: usize, b: usize) -> bool {
        self.neighbours[a].contains(&b) || self.neighbours[b].contains(&a)
    }
}

/// One hole: measured, classified, patched and brought onto the surface,
/// or left open with the reason.
fn repair_hole(
    surface: &Surroundings,
    rim: &[usize],
    across: &[usize],
    options: &HoleOptions,
    max_diameter: f64,
) -> (Hole, Option<Patch>) {
    let t0 = Instant::now();
    let mut hole = measure(surface.points, rim);
    let open = |mut hole: Hole, why: String| {
        hole.left_open = Some(why);
        (hole, None)
    };
    if rim.len() > MAX_RIM {
        return open(
            hole,
            format!(
                "its rim has {} edges, more than the {MAX_RIM} a patch takes",
                rim.len()
            ),
        );
    }
    if hole.diameter > max_diameter {
        let why = format!(
            "{:.4} wide (the largest distance between two of its rim's vertices), more than --max-diameter \
             {max_diameter:.4}",
            hole.diameter
        );
        return open(hole, why);
    }
    let h = hole.perimeter / rim.len() as f64;
    let joined = |i: usize, k: usize| surface.joined(rim[i], rim[k]);
    let Some((mut patch, fold)) = fill::fill(surface.points, rim, across, h, &joined) else {
        return open(
            hole,
            "every triangulation of its rim repeats an edge the surface has".into(),
        );
    };
    if fold.to_degrees() > MAX_FOLD_DEGREES {
        let why = format!(
            "its patch would fold back onto the surface ({:.0}° between neighbouring triangles): the rim of a \
             loose fragment, not a hole",
            fold.to_degrees()
        );
        return open(hole, why);
    }
    let repair = options
        .repair
        .unwrap_or(if rim.len() <= options.small_edges {
            Repair::Implicit
        } else {
            Repair::Layers
        });
    let band = Band::around(
        rim,
        &surface.neighbours,
        surface.points,
        &surface.normals,
        hole.diameter,
        h,
    );
    let done = match repair {
        Repair::Flat => Ok((0, 0)),
        Repair::Implicit => implicit_repair(&mut patch, &band, h, hole.diameter),
        Repair::Layers => layered_repair(&mut patch, &band, h, hole.diameter),
    };
    let across_points: Vec<Point3<f64>> = across.iter().map(|&v| surface.points[v]).collect();
    let folded = fill::worst_dihedral(&patch, &across_points).to_degrees();
    match done {
        Ok(_) if folded > MAX_FOLD_DEGREES => open(
            hole,
            format!(
                "its patch, brought onto the surface, folds back onto it ({folded:.0}° between neighbouring \
                 triangles): the rim borders surface that is there already (an open sheet's edge, a cap's rim)"
            ),
        ),
        Ok((layers, unprojected)) => {
            hole.repair = Some(repair);
            hole.layers = layers;
            hole.unprojected = unprojected;
            hole.vertices_added = patch.inserted().len();
            hole.triangles_added = patch.triangles.len();
            hole.seconds = t0.elapsed().as_secs_f64();
            (hole, Some(patch))
        }
        Err(e) => open(hole, format!("no implicit surface could be fitted around it ({e})")),
    }
}

/// The cell array of the repaired surface numbering the patches: 0 on the
/// input's triangles, k on the k-th filled hole's (kept by VTP and VTK
/// outputs only).
pub const PATCH_ARRAY: &str = "hole_patch";

/// Σ over components of their genus g = (2 − b − χ) / 2 (b: the
/// component's boundary loops, χ = V − E + F), components with
/// non-manifold edges left out (their χ says nothing of handles).
fn genus(mesh: &TriMesh, loops: &crate::mesh::topology::BoundaryLoops) -> i64 {
    let (component, count) = topology::surface_components(mesh);
    let mut chi = vec![0i64; count];
    let mut b = vec![0i64; count];
    let mut vertex_component = vec![usize::MAX; mesh.vertices.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        chi[component[t]] += 1;
        for &v in tri {
            vertex_component[v] = component[t];
        }
    }
    for c in vertex_component.iter().filter(|&&c| c != usize::MAX) {
        chi[*c] += 1;
    }
    let mut uses: std::collections::HashMap<(usize, usize), (usize, u32)> = Default::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (tri[k], tri[(k + 1) % 3]);
            uses.entry((u.min(v), u.max(v)))
                .or_insert((component[t], 0))
                .1 += 1;
        }
    }
    // A component with an edge of three or more triangles has no genus.
    let mut counted = vec![true; count];
    for &(c, n) in uses.values() {
        chi[c] -= 1;
        if n > 2 {
            counted[c] = false;
        }
    }
    for l in &loops.loops {
        b[vertex_component[l[0]]] += 1;
    }
    (0..count)
        .filter(|&c| counted[c])
        .map(|c| ((2 - b[c] - chi[c]) / 2).max(0))
        .sum()
}

/// Perimeter, diameter and centre of a rim.
fn measure(points: &[Point3<f64>], rim: &[usize]) -> Hole {
    let n = rim.len();
    let perimeter: f64 = (0..n)
        .map(|i| (points[rim[(i + 1) % n]] - points[rim[i]]).norm())
        .sum();
    // Exact up to MAX_RIM (n² distances); above, the rim's bounding-box
    // diagonal (an upper bound: such rims are left open anyway).
    let diameter = if n <= MAX_RIM {
        let mut d = 0.0f64;
        for (i, &a) in rim.iter().enumerate() {
            for &b in &rim[i + 1..] {
                d = d.max((points[a] - points[b]).norm());
            }
        }
        d
    } else {
        let (lo, hi) =
            crate::mesh::bounds(&rim.iter().map(|&v| points[v]).collect::<Vec<_>>()).unwrap();
        (hi - lo).norm()
    };
    let centre = rim.iter().map(|&v| points[v].coords).sum::<Vector3<f64>>() / n as f64;
    Hole {
        rim_edges: n,
        perimeter,
        diameter,
        centre: [centre.x, centre.y, centre.z],
        repair: None,
        left_open: None,
        vertices_added: 0,
        triangles_added: 0,
        layers: 0,
        unprojected: 0,
        seconds: 0.0,
    }
}

/// The mesh vertices around a rim that capture its surface's local shape:
/// the rim and the rings of neighbours beyond it, as many rings as a
/// quarter of the hole's diameter spans (2 to 6), subsampled evenly to at
/// most [`BAND_POINTS`].
struct Band {
    points: Vec<Point3<f64>>,
    normals: Vec<Vector3<f64>>,
}

/// The most band points an implicit surface is fitted to (twice as many
/// centres: a dense system of 1,200).
const BAND_POINTS: usize = 600;

impl Band {
    fn around(
        rim: &[usize],
        neighbours: &[Vec<usize>],
        points: &[Point3<f64>],
        normals: &[Vector3<f64>],
        diameter: f64,
        h: f64,
    ) -> Band {
        let rings = ((0.25 * diameter / h).ceil() as usize).clamp(2, 6);
        let mut seen: std::collections::HashSet<usize> = rim.iter().copied().collect();
        let mut order: Vec<usize> = rim.to_vec();
        let mut front: Vec<usize> = rim.to_vec();
        for _ in 0..rings {
            let mut next = Vec::new();
            for &v in &front {
                for &w in &neighbours[v] {
                    if seen.insert(w) {
                        next.push(w);
                    }
                }
            }
            next.sort_unstable();
            order.extend(&next);
            front = next;
        }
        order.retain(|&v| normals[v].norm_squared() > 0.0);
        let stride = order.len().div_ceil(BAND_POINTS).max(1);
        let kept: Vec<usize> = order.into_iter().step_by(stride).collect();
        Band {
            points: kept.iter().map(|&v| points[v]).collect(),
            normals: kept.iter().map(|&v| normals[v]).collect(),
        }
    }
}

/// The off-surface distance of the implicit fit, in rim edge lengths.
const OFFSET: f64 = 0.5;

/// Project the inserted vertices for which `which` holds onto `surface`;
/// returns how many did not converge.
fn project(patch: &mut Patch, surface: &Implicit, which: &[usize], h: f64, diameter: f64) -> usize {
    use rayon::prelude::*;
    // Each point on its own: the same result for any thread count.
    let moved: Vec<Projected> = which
        .par_iter()
        .map(|&v| surface.project(&patch.points[v], 0.5 * diameter, 1e-6 * h))
        .collect();
    let mut failed = 0;
    for (&v, m) in which.iter().zip(moved) {
        match m {
            Projected::Converged(p, _) => patch.points[v] = p,
            Projected::Failed => failed += 1,
        }
    }
    failed
}

/// The seed's closing smoothing: three rounds of one umbrella sweep of the
/// inserted vertices, each projected back onto `surface`.
fn smooth(patch: &mut Patch, surface: &Implicit, h: f64, diameter: f64) -> usize {
    let free: Vec<bool> = (0..patch.points.len())
        .map(|i| i >= patch.rim.len())
        .collect();
    let inserted: Vec<usize> = patch.inserted().collect();
    let mut failed = 0;
    for _ in 0..3 {
        fill::fair(patch, &free, 1, 0.0);
        failed = project(patch, surface, &inserted, h, diameter);
    }
    failed
}

/// [`Repair::Implicit`]: fit to the band, project, smooth.
fn implicit_repair(
    patch: &mut Patch,
    band: &Band,
    h: f64,
    diameter: f64,
) -> Result<(usize, usize)> {
    let surface = Implicit::fit(&band.points, &band.normals, OFFSET * h)?;
    let inserted: Vec<usize> = patch.inserted().collect();
    project(patch, &surface, &inserted, h, diameter);
    Ok((1, smooth(patch, &surface, h, diameter)))
}

/// [`Repair::Layers`]: the ALS, one layer (ring of the patch's graph from
/// the rim) at a time.
fn layered_repair(patch: &mut Patch, band: &Band, h: f64, diameter: f64) -> Result<(usize, usize)> {
    let layer = layers(patch);
    let deepest = layer.iter().copied().max().unwrap_or(0);
    let mut surface = Implicit::fit(&band.points, &band.normals, OFFSET * h)?;
    let mut placed: Vec<Point3<f64>> = Vec::new();
    for l in 1..=deepest {
        // The layers not yet placed, faired between the placed ones.
        let free: Vec<bool> = layer.iter().map(|&k| k >= l).collect();
        fill::fair(patch, &free, 500, 1e-4 * h);
        let this: Vec<usize> = (0..layer.len()).filter(|&v| layer[v] == l).collect();
        // Step 1: project the layer onto S.
        project(patch, &surface, &this, h, diameter);
        // Steps 2–3: add it to the constraints (f = 0); refit.
        placed.extend(this.iter().map(|&v| patch.points[v]));
        let stride = placed.len().div_ceil(BAND_POINTS).max(1);
        let kept: Vec<Point3<f64>> = placed.iter().step_by(stride).copied().collect();
        surface = Implicit::fit_through(&band.points, &band.normals, OFFSET * h, &kept)?;
    }
    Ok((deepest, smooth(patch, &surface, h, diameter)))
}

/// Each patch vertex's distance in edges from the rim (0 on the rim).
fn layers(patch: &Patch) -> Vec<usize> {
    let nb = fill::neighbours(patch);
    let mut layer = vec![usize::MAX; patch.points.len()];
    let mut front: Vec<usize> = (0..patch.rim.len()).collect();
    for &v in &front {
        layer[v] = 0;
    }
    let mut l = 0;
    while !front.is_empty() {
        l += 1;
        let mut next = Vec::new();
        for &v in &front {
            for &w in &nb[v] {
                if layer[w] == usize::MAX {
                    layer[w] = l;
                    next.push(w);
                }
            }
        }
        front = next;
    }
    layer
}

/// Append a patch's inserted vertices and its triangles to the mesh.
fn append(mesh: &mut TriMesh, patch: &Patch) {
    let offset = mesh.vertices.len();
    let n_rim = patch.rim.len();
    let map = |v: usize| {
        if v < n_rim {
            patch.rim[v]
        } else {
            offset + v - n_rim
        }
    };
    mesh.vertices.extend(patch.points[n_rim..].iter().copied());
    mesh.triangles
        .extend(patch.triangles.iter().map(|t| t.map(map)));
}

/// The distances of each filled patch to a reference surface (the true
/// skull a phantom's scan was made from): area-weighted over the patch's
/// triangles, sampled at a quarter of the rim's edge length. Refuses a
/// truth the holes' rims are not on (mean distance over 1 % of the truth's
/// size: another surface, other units, the holed input itself is fine).
pub fn patch_errors(
    filled: &Filled,
    truth: &TriangleIndex,
    truth_name: &str,
) -> Result<Vec<Option<OneSided>>> {
    let rims: Vec<Point3<f64>> = filled
        .patches
        .iter()
        .flatten()
        .flat_map(|p| p.points[..p.rim.len()].iter().copied())
        .collect();
    if !rims.is_empty() {
        let (lo, hi) = truth.bounding_box();
        let size = (hi - lo).norm();
        let off = rims
            .iter()
            .map(|p| truth.closest_point(p).distance)
            .sum::<f64>()
            / rims.len() as f64;
        if off > 0.01 * size {
            return Err(Error::input(format!(
                "{truth_name} is not the surface the holes were cut from: their rims lie {off:.4} from it on \
                 average ({:.1} % of its size {size:.4}; at most 1 % — another surface, or other units?)",
                100.0 * off / size
            )));
        }
    }
    Ok(filled
        .patches
        .iter()
        .zip(&filled.holes)
        .map(|(patch, hole)| {
            patch.as_ref().map(|p| {
                let m = TriMesh::new(p.points.clone(), p.triangles.clone());
                one_sided(&m, truth, 0.25 * hole.perimeter / hole.rim_edges as f64)
            })
        })
        .collect())
}

impl Filled {
    /// The summary a user reads: a line for the surface, one per hole
    /// (with its distances to the truth when given), the tunnels of a
    /// closed surface; lengths to four significant digits of its size.
    pub fn describe(&self, errors: Option<&[Option<OneSided>]>) -> Vec<String> {
        let size = self.mesh.bounds().map_or(1.0, |(lo, hi)| (hi - lo).norm());
        let d = (4 - size.log10().floor() as i64).clamp(1, 9) as usize;
        let mut lines = vec![format!(
            "{} holes found, {} filled, {} left open ({} vertices, {} triangles; {} duplicate vertices merged), {:.2} s",
            self.holes.len(),
            self.filled(),
            self.holes.len() - self.filled(),
            self.mesh.vertices.len(),
            self.mesh.triangles.len(),
            self.merged_vertices,
            self.seconds
        )];
        for (i, h) in self.holes.iter().enumerate() {
            let what = match (&h.repair, &h.left_open) {
                (Some(r), _) => {
                    let mut w = format!(
                        "{}: +{} vertices, +{} triangles",
                        r.name(),
                        h.vertices_added,
                        h.triangles_added
                    );
                    if h.layers > 1 {
                        w += &format!(", {} layers", h.layers);
                    }
                    if h.unprojected > 0 {
                        w += &format!(", {} not projected", h.unprojected);
                    }
                    w
                }
                (None, why) => format!("left open: {}", why.as_deref().unwrap_or("")),
            };
            let err = errors
                .and_then(|e| e[i].as_ref())
                .map_or(String::new(), |e| {
                    format!(
                        "; to the truth mean {:.d$}, max {:.d$}",
                        e.mean, e.hausdorff
                    )
                });
            let c = h.centre;
            lines.push(format!(
                "  hole {i}: {} rim edges, {:.d$} wide at ({:.d$}, {:.d$}, {:.d$}); {what}{err}",
                h.rim_edges, h.diameter, c[0], c[1], c[2]
            ));
        }
        if self.holes.is_empty() && self.tunnels > 0 {
            lines.push(format!(
                "  the surface has no boundary to fill; it has {} tunnels (handles of its genus), which hole repair \
                 does not close (`masque wrap` closes a skull over them)",
                self.tunnels
            ));
        }
        lines
    }
}

/// `mesh` with a hole punched in it: every triangle with a vertex within
/// `radius` of `centre` removed (vertices kept). For measuring repairs
/// against the surface they were cut from.
pub fn punch(mesh: &TriMesh, centre: &Point3<f64>, radius: f64) -> TriMesh {
    let triangles = mesh
        .triangles
        .iter()
        .filter(|t| {
            t.iter()
                .all(|&v| (mesh.vertices[v] - centre).norm() >= radius)
        })
        .copied()
        .collect();
    TriMesh::new(mesh.vertices.clone(), triangles)
}
