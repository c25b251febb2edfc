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
    pub fn parse(s: &str) -> Option<Repair> {
        match s.to_ascii_lowercase().as_str() {
            "flat" => Some(Repair::Flat),
            "implicit" | "fhra" => Some(Repair::Implicit),
            "layers" | "als" => Some(Repair::Layers),
            _ => None,
        }
    }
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
    /// The handles of the input (its genus, summed over components, from
    /// V − E + F = 2 − 2g − b): tunnels through the surface, which have no
    /// boundary — a closed scan whose thin bone was lost has these, not
    /// holes — and which boundary repair leaves as they are.
    pub tunnels: i64,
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
    pub options: &'a HoleOptions,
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
            options,
            seconds: self.seconds,
            holes: &self.holes,
        }
    }
}

/// Repair the holes of `mesh` (`context` names it in errors). The output
/// keeps every vertex and triangle of the input (duplicates merged) and
/// appends the patches; per-vertex data and patch labels are dropped (they
/// have no value on the patches).
pub fn fill_holes(mesh: &TriMesh, options: &HoleOptions, context: &str) -> Result<Filled> {
    let start = Instant::now();
    mesh.validate(context)?;
    if mesh.triangles.is_empty() {
        return Err(Error::mesh(
            context,
            "the surface has no triangles".to_string(),
        ));
    }
    let mut out = TriMesh::new(mesh.vertices.clone(), mesh.triangles.clone());
    let merged_vertices = topology::merge_duplicate_vertices(&mut out, 0.0);
    topology::remove_unreferenced_vertices(&mut out);
    let (lo, hi) = out.bounds().expect("a surface with triangles has bounds");
    let max_diameter = options.max_diameter.unwrap_or(0.25 * (hi - lo).norm());
    let loops = boundary_loops(&out.triangles);
    let tunnels = genus(&out, &loops);
    let normals: Vec<Vector3<f64>> = crate::mesh::vertex_normals(&out.vertices, &out.triangles)
        .into_iter()
        .map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros))
        .collect();
    let neighbours = topology::vertex_neighbours(out.vertices.len(), &out.triangles);
    let mut holes = Vec::new();
    let mut patches = Vec::new();
    let mut added: Vec<Patch> = Vec::new();
    for (rim, across) in loops.loops.iter().zip(&loops.across) {
        let t0 = Instant::now();
        let mut hole = measure(&out.vertices, rim);
        let repair = options
            .repair
            .unwrap_or(if rim.len() <= options.small_edges {
                Repair::Implicit
            } else {
                Repair::Layers
            });
        if rim.len() > MAX_RIM {
            hole.left_open = Some(format!(
                "its rim has {} edges, more than the {MAX_RIM} a patch takes",
                rim.len()
            ));
        } else if hole.diameter > max_diameter {
            hole.left_open = Some(format!(
                "{:.4} wide, more than the largest hole filled ({max_diameter:.4}: --max-diameter)",
                hole.diameter
            ));
        }
        if hole.left_open.is_some() {
            holes.push(hole);
            patches.push(None);
            continue;
        }
        let h = hole.perimeter / rim.len() as f64;
        let mut patch = fill::fill(&out.vertices, rim, across, h);
        let band = Band::around(rim, &neighbours, &out.vertices, &normals, hole.diameter, h);
        let done = match repair {
            Repair::Flat => Ok((0, 0)),
            Repair::Implicit => implicit_repair(&mut patch, &band, h, hole.diameter),
            Repair::Layers => layered_repair(&mut patch, &band, h, hole.diameter),
        };
        let (layers, unprojected) = match done {
            Ok(x) => x,
            Err(e) => {
                hole.left_open = Some(format!(
                    "no implicit surface could be fitted around it ({e})"
                ));
                holes.push(hole);
                patches.push(None);
                continue;
            }
        };
        hole.repair = Some(repair);
        hole.layers = layers;
        hole.unprojected = unprojected;
        hole.vertices_added = patch.inserted().len();
        hole.triangles_added = patch.triangles.len();
        hole.seconds = t0.elapsed().as_secs_f64();
        holes.push(hole);
        patches.push(Some(patch.clone()));
        added.push(patch);
    }
    let mut label = vec![0i32; out.vertices.len()];
    for (k, patch) in added.iter().enumerate() {
        append(&mut out, patch);
        label.resize(out.vertices.len(), k as i32 + 1);
    }
    out.data
        .set_point(crate::mesh::DataArray::labels(PATCH_ARRAY, label));
    Ok(Filled {
        mesh: out,
        holes,
        patches,
        merged_vertices,
        unclosed_edges: loops.unclosed_edges,
        tunnels,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The point array of the repaired surface numbering the patches: 0 on
/// the input's vertices, k on the vertices the k-th filled hole added.
pub const PATCH_ARRAY: &str = "hole_patch";

/// Σ over components of their genus g = (2 − b − χ) / 2 (b: the
/// component's boundary loops, χ = V − E + F).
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
    let mut edges = std::collections::HashSet::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (tri[k], tri[(k + 1) % 3]);
            if edges.insert((u.min(v), u.max(v))) {
                chi[component[t]] -= 1;
            }
        }
    }
    for l in &loops.loops {
        b[vertex_component[l[0]]] += 1;
    }
    (0..count).map(|c| ((2 - b[c] - chi[c]) / 2).max(0)).sum()
}

/// Perimeter, diameter and centre of a rim.
fn measure(points: &[Point3<f64>], rim: &[usize]) -> Hole {
    let n = rim.len();
    let perimeter: f64 = (0..n)
        .map(|i| (points[rim[(i + 1) % n]] - points[rim[i]]).norm())
        .sum();
    let mut diameter = 0.0f64;
    for (i, &a) in rim.iter().enumerate() {
        for &b in &rim[i + 1..] {
            diameter = diameter.max((points[a] - points[b]).norm());
        }
    }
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
    let mut failed = 0;
    for &v in which {
        match surface.project(&patch.points[v], 0.5 * diameter, 1e-6 * h) {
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
/// triangles, sampled at a quarter of the rim's edge length.
pub fn patch_errors(
    filled: &Filled,
    truth: &crate::geometry::bvh::TriangleIndex,
) -> Vec<Option<crate::geometry::distance::OneSided>> {
    filled
        .patches
        .iter()
        .zip(&filled.holes)
        .map(|(patch, hole)| {
            patch.as_ref().map(|p| {
                let m = TriMesh::new(p.points.clone(), p.triangles.clone());
                crate::geometry::distance::one_sided(
                    &m,
                    truth,
                    0.25 * hole.perimeter / hole.rim_edges as f64,
                )
            })
        })
        .collect()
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
