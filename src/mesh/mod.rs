//! Mesh types: triangle surfaces and tetrahedral volumes, with named data.
//!
//! Connectivity is `[usize; 3]` for triangles and `[usize; 4]` for tetrahedra
//! throughout the crate. A tetrahedron `[a, b, c, d]` is positively oriented
//! when `det(b - a, c - a, d - a) > 0`; its outward faces are then
//! `[b, c, d]`, `[a, d, c]`, `[a, b, d]`, `[a, c, b]` (see [`TET_FACES`]).

pub mod crack;
mod data;
pub mod fill;
pub mod generate;
pub mod harmonic;
pub mod labels;
pub mod locate;
pub mod quality;
pub mod refine;
pub mod select;
pub mod smooth;
pub mod topology;

pub use data::{Attributes, DataArray, DataValues};

use crate::error::{Error, Result};
use nalgebra::{Point3, Vector3};

/// Area-weighted vertex normals (not normalised: each is the sum of twice
/// the areas times the unit normals of the triangles around the vertex).
pub fn vertex_normals(points: &[Point3<f64>], triangles: &[[usize; 3]]) -> Vec<Vector3<f64>> {
    let mut normal = vec![Vector3::zeros(); points.len()];
    for t in triangles {
        let a = (points[t[1]] - points[t[0]]).cross(&(points[t[2]] - points[t[0]]));
        for &v in t {
            normal[v] += a;
        }
    }
    normal
}

/// Unit vertex normals smoothed by `iterations` rounds of averaging: each
/// round replaces a normal by itself plus the mean of its neighbours' (all
/// normalised). Offset directions that do not cross over creases.
pub fn smoothed_vertex_normals(
    points: &[Point3<f64>],
    triangles: &[[usize; 3]],
    iterations: usize,
) -> Vec<Vector3<f64>> {
    let n = points.len();
    let mut normal = vertex_normals(points, triangles);
    let nbrs = topology::vertex_neighbours(n, triangles);
    for _ in 0..iterations {
        let next: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                let s: Vector3<f64> = nbrs[i].iter().map(|&j| normal[j].normalize()).sum();
                normal[i].normalize() + s / nbrs[i].len().max(1) as f64
            })
            .collect();
        normal = next;
    }
    normal.into_iter().map(|v| v.normalize()).collect()
}

/// A face's vertices in increasing order: the key under which the faces of
/// neighbouring tets (which list them in opposite orders) meet.
pub fn face_key(mut f: [usize; 3]) -> [usize; 3] {
    f.sort_unstable();
    f
}

/// Local vertex indices of the four faces of a tet, each oriented outward
/// for a positively oriented tet. Face `i` is opposite vertex `i`.
pub const TET_FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// A triangle surface mesh.
#[derive(Clone, Debug, Default)]
pub struct TriMesh {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[usize; 3]>,
    /// One patch label per triangle (empty when the surface has no patches).
    pub patches: Vec<i32>,
    /// Named per-vertex and per-triangle data.
    pub data: Attributes,
}

/// A tetrahedral volume mesh.
#[derive(Clone, Debug, Default)]
pub struct TetMesh {
    pub vertices: Vec<Point3<f64>>,
    pub tets: Vec<[usize; 4]>,
    /// One region (material) label per tet (empty means region 0 everywhere).
    pub regions: Vec<i32>,
    /// Labelled boundary faces (e.g. `skull`, `face`, `rim` patches): each
    /// face is a triangle of mesh vertices with a patch label. Faces that are
    /// not listed have no patch.
    pub faces: Vec<[usize; 3]>,
    pub face_patches: Vec<i32>,
    /// Named per-vertex and per-tet data.
    pub data: Attributes,
}

impl TriMesh {
    pub fn new(vertices: Vec<Point3<f64>>, triangles: Vec<[usize; 3]>) -> Self {
        TriMesh {
            vertices,
            triangles,
            ..Default::default()
        }
    }

    pub fn triangle(&self, t: usize) -> [Point3<f64>; 3] {
        let [a, b, c] = self.triangles[t];
        [self.vertices[a], self.vertices[b], self.vertices[c]]
    }

    /// Area-weighted (unnormalised: length = 2·area) normal of triangle `t`.
    pub fn face_normal_area2(&self, t: usize) -> Vector3<f64> {
        let [a, b, c] = self.triangle(t);
        (b - a).cross(&(c - a))
    }

    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| 0.5 * self.face_normal_area2(t).norm())
            .sum()
    }

    /// The mean length of the triangles' edges (each interior edge counted
    /// twice); 0 for a surface without triangles.
    pub fn mean_edge_length(&self) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for t in &self.triangles {
            for k in 0..3 {
                sum += (self.vertices[t[k]] - self.vertices[t[(k + 1) % 3]]).norm();
                n += 1;
            }
        }
        sum / n.max(1) as f64
    }

    /// Signed enclosed volume by the divergence theorem (positive for a closed
    /// surface whose normals point outward).
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|&[a, b, c]| {
                let (p, q, r) = (self.vertices[a], self.vertices[b], self.vertices[c]);
                p.coords.dot(&q.coords.cross(&r.coords)) / 6.0
            })
            .sum()
    }

    pub fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        bounds(&self.vertices)
    }

    /// Check indices, finiteness and array lengths; `context` names the source (a file) in errors.
    pub fn validate(&self, context: &str) -> Result<()> {
        check_points(&self.vertices, context)?;
        let n = self.vertices.len();
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&v| v >= n) {
                return Err(Error::mesh(
                    context,
                    format!(
                        "triangle {t} references vertex {bad}, but there are only {n} vertices"
                    ),
                ));
            }
        }
        if !self.patches.is_empty() && self.patches.len() != self.triangles.len() {
            return Err(Error::mesh(
                context,
                format!(
                    "{} patch labels for {} triangles",
                    self.patches.len(),
                    self.triangles.len()
                ),
            ));
        }
        self.data
            .check_lengths(n, self.triangles.len())
            .map_err(|m| Error::mesh(context, m))
    }

    /// Reverse the orientation of every triangle.
    pub fn flip(&mut self) {
        for t in &mut self.triangles {
            t.swap(1, 2);
        }
    }

    /// A surface whose enclosed (signed) volume is negative is oriented
    /// inward — every triangle wound the other way, as some exporters
    /// write them — and sides taken from it (inside, outside, a normal)
    /// are all reversed. Turn it outward; whether it was inward.
    pub fn orient_outward(&mut self) -> bool {
        let inward = self.signed_volume() < 0.0;
        if inward {
            self.flip();
        }
        inward
    }
}

impl TetMesh {
    pub fn new(vertices: Vec<Point3<f64>>, tets: Vec<[usize; 4]>) -> Self {
        TetMesh {
            vertices,
            tets,
            ..Default::default()
        }
    }

    pub fn tet(&self, t: usize) -> [Point3<f64>; 4] {
        let [a, b, c, d] = self.tets[t];
        [
            self.vertices[a],
            self.vertices[b],
            self.vertices[c],
            self.vertices[d],
        ]
    }

    /// Region label of tet `t` (0 when the mesh carries no regions).
    pub fn region(&self, t: usize) -> i32 {
        self.regions.get(t).copied().unwrap_or(0)
    }

    pub fn signed_volume(&self, t: usize) -> f64 {
        let [a, b, c, d] = self.tet(t);
        quality::tet_signed_volume(&a, &b, &c, &d)
    }

    pub fn volume(&self) -> f64 {
        (0..self.tets.len()).map(|t| self.signed_volume(t)).sum()
    }

    pub fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        bounds(&self.vertices)
    }

    /// Check indices, finiteness, array lengths and that no tet is inverted
    /// or degenerate (zero volume). `context` names the source in errors.
    pub fn validate(&self, context: &str) -> Result<()> {
        self.validate_topology(context)?;
        if let Some((t, v)) = quality::first_non_positive_tet(self) {
            return Err(Error::mesh(
                context,
                format!(
                    "tet {t} {:?} has non-positive volume {v:.3e} (inverted or degenerate element); \
                     fix the mesh or reorient its tets",
                    self.tets[t]
                ),
            ));
        }
        Ok(())
    }

    /// Everything of [`validate`](Self::validate) except the volume sign check.
    pub fn validate_topology(&self, context: &str) -> Result<()> {
        check_points(&self.vertices, context)?;
        let n = self.vertices.len();
        for (t, tet) in self.tets.iter().enumerate() {
            if let Some(&bad) = tet.iter().find(|&&v| v >= n) {
                return Err(Error::mesh(
                    context,
                    format!("tet {t} references vertex {bad}, but there are only {n} vertices"),
                ));
            }
        }
        for (f, tri) in self.faces.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&v| v >= n) {
                return Err(Error::mesh(
                    context,
                    format!("labelled face {f} references vertex {bad}, but there are only {n} vertices"),
                ));
            }
        }
        if !self.regions.is_empty() && self.regions.len() != self.tets.len() {
            return Err(Error::mesh(
                context,
                format!(
                    "{} region labels for {} tets",
                    self.regions.len(),
                    self.tets.len()
                ),
            ));
        }
        if self.face_patches.len() != self.faces.len() {
            return Err(Error::mesh(
                context,
                format!(
                    "{} patch labels for {} labelled faces",
                    self.face_patches.len(),
                    self.faces.len()
                ),
            ));
        }
        self.data
            .check_lengths(n, self.tets.len())
            .map_err(|m| Error::mesh(context, m))
    }
}

/// Axis-aligned bounds of a point set (None when empty).
pub fn bounds(points: &[Point3<f64>]) -> Option<(Point3<f64>, Point3<f64>)> {
    let first = *points.first()?;
    Some(
        points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
    )
}

fn check_points(points: &[Point3<f64>], context: &str) -> Result<()> {
    if let Some(i) = points
        .iter()
        .position(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        return Err(Error::mesh(
            context,
            format!(
                "vertex {i} has a non-finite coordinate ({}, {}, {})",
                points[i].x, points[i].y, points[i].z
            ),
        ));
    }
    Ok(())
}
