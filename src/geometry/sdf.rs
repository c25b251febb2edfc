//! Signed distance (negative inside, seed 001 §3) to a surface or to a domain
//! bounded by several surfaces, and its sampling on a regular grid with
//! trilinear interpolation of value and gradient.

use super::bvh::Closest;
use super::bvh::TriangleIndex;
use super::triangle::Feature;
use crate::error::{Error, Result};
use crate::mesh::{topology, DataArray, TriMesh};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::collections::HashMap;

/// How inside and outside are told apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum SignMethod {
    /// Generalized winding number > 1/2: robust to holes, gaps, several components.
    WindingNumber,
    /// Angle-weighted pseudonormal of the closest feature (Bærentzen & Aanæs
    /// 2005): exact and faster, for closed, manifold, consistently oriented surfaces.
    Pseudonormal,
}

struct Pseudonormals {
    face: Vec<Vector3<f64>>,
    edge: HashMap<(usize, usize), Vector3<f64>>,
    vertex: Vec<Vector3<f64>>,
}

impl Pseudonormals {
    fn new(mesh: &TriMesh) -> Self {
        let v = &mesh.vertices;
        let mut face = Vec::with_capacity(mesh.triangles.len());
        let mut edge: HashMap<(usize, usize), Vector3<f64>> = HashMap::new();
        let mut vertex = vec![Vector3::zeros(); v.len()];
        for t in &mesh.triangles {
            let n = (v[t[1]] - v[t[0]]).cross(&(v[t[2]] - v[t[0]]));
            let n = if n.norm() > 0.0 { n.normalize() } else { n };
            face.push(n);
            for k in 0..3 {
                let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                *edge.entry((a.min(b), a.max(b))).or_default() += n;
                let (e1, e2) = (v[b] - v[a], v[c] - v[a]);
                let angle = e1.angle(&e2);
                if angle.is_finite() {
                    vertex[a] += n * angle;
                }
            }
        }
        Pseudonormals { face, edge, vertex }
    }
}

/// Signed distance to one surface.
pub struct SignedDistance {
    pub index: TriangleIndex,
    pub method: SignMethod,
    normals: Option<Pseudonormals>,
    /// The surface was oriented inward (negative enclosed volume) and was
    /// turned outward ([`TriMesh::orient_outward`]): callers should say so.
    pub turned_outward: bool,
}

impl SignedDistance {
    /// Pseudonormal signs where the surface allows them (closed, manifold:
    /// exact and ~3× faster), else winding numbers.
    pub fn auto(mesh: &TriMesh) -> Result<Self> {
        Self::new(mesh, SignMethod::Pseudonormal)
            .or_else(|_| Self::new(mesh, SignMethod::WindingNumber))
    }

    /// `mesh` should have merged vertices (an STL soup is merged here).
    /// `Pseudonormal` requires a closed, manifold, oriented surface. An
    /// inward-oriented surface is turned outward first (`turned_outward`),
    /// so that negative is inside whatever way the file winds its triangles.
    pub fn new(mesh: &TriMesh, method: SignMethod) -> Result<Self> {
        let mut m = mesh.clone();
        topology::merge_duplicate_vertices(&mut m, 0.0);
        let turned_outward = m.orient_outward();
        let index = TriangleIndex::new(&m)?;
        let normals = match method {
            SignMethod::WindingNumber => None,
            SignMethod::Pseudonormal => {
                let t = topology::surface_topology(&m);
                if !(t.watertight && t.manifold && t.oriented) {
                    return Err(Error::mesh(
                        "surface",
                        format!(
                            "pseudonormal signs need a closed, manifold, consistently oriented surface \
                             (boundary edges {}, non-manifold edges {}, misoriented edges {}); use the winding number",
                            t.boundary_edges, t.non_manifold_edges, t.inconsistently_oriented_edges
                        ),
                    ));
                }
                Some(Pseudonormals::new(&m))
            }
        };
        Ok(SignedDistance {
            index,
            method,
            normals,
            turned_outward,
        })
    }

    /// Signed distance at p: negative inside.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.signed(p, &self.index.closest_point(p))
    }

    /// The signed distance at p if the surface lies within `r` of it (closed
    /// ball), else None — cheaper than [`distance`](Self::distance) when it
    /// does not.
    pub fn distance_within(&self, p: &Point3<f64>, r: f64) -> Option<f64> {
        let c = self.index.closest_point_within(p, r)?;
        Some(self.signed(p, &c))
    }

    /// The distance of closest point `c` to p with p's side of the surface.
    fn signed(&self, p: &Point3<f64>, c: &Closest) -> f64 {
        let inside = match &self.normals {
            Some(n) => {
                let t = self.index.triangles[c.triangle];
                let normal = match c.feature {
                    Feature::Face => n.face[c.triangle],
                    Feature::Vertex(k) => n.vertex[t[k as usize]],
                    Feature::Edge(k) => {
                        let (a, b) = (t[k as usize], t[(k as usize + 1) % 3]);
                        n.edge[&(a.min(b), a.max(b))]
                    }
                };
                (p - c.point).dot(&normal) < 0.0
            }
            None => self.index.winding_number(p) > 0.5,
        };
        if inside {
            -c.distance
        } else {
            c.distance
        }
    }

    pub fn is_inside(&self, p: &Point3<f64>) -> bool {
        self.distance(p) < 0.0
    }
}

/// A domain given by surfaces: the points inside every `inside` surface and
/// outside every `outside` surface (a soft-tissue mask: inside the face,
/// outside the skull). Its signed distance is max_i(±d_i) — exact inside and
/// near the boundary, a lower bound of the distance far outside.
pub struct Domain {
    parts: Vec<(SignedDistance, bool)>,
    /// `between` two closed surfaces: one index of both (the outer's
    /// triangles first), whose closest triangle says which surface's
    /// signed distance is the domain's ([`Domain::distance`]).
    nearest: Option<TriangleIndex>,
}

impl Domain {
    pub fn inside(surface: SignedDistance) -> Self {
        Domain {
            parts: vec![(surface, true)],
            nearest: None,
        }
    }

    /// Inside `outer` and outside `inner`; refuses surfaces that are not
    /// nested (a vertex of `inner` outside `outer`).
    pub fn between(outer: SignedDistance, inner: SignedDistance) -> Result<Self> {
        let bad = inner
            .index
            .vertices
            .par_iter()
            .filter(|p| outer.index.winding_number(p) < 0.5)
            .count();
        if bad > 0 {
            return Err(Error::input(format!(
                "the surfaces are not nested: {bad} of {} vertices of the inner surface lie outside the outer one",
                inner.index.vertices.len()
            )));
        }
        let nearest = Self::joint_index(&outer, &inner)?;
        Ok(Domain {
            parts: vec![(outer, true), (inner, false)],
            nearest,
        })
    }

    /// One index of both surfaces when both are closed (pseudonormal signs)
    /// and no vertex of the outer one lies inside the inner one (with the
    /// nesting checked above: they do not cross, at their vertices).
    fn joint_index(
        outer: &SignedDistance,
        inner: &SignedDistance,
    ) -> Result<Option<TriangleIndex>> {
        let closed = |s: &SignedDistance| s.method == SignMethod::Pseudonormal;
        if !(closed(outer) && closed(inner)) {
            return Ok(None);
        }
        if outer.index.vertices.par_iter().any(|p| inner.is_inside(p)) {
            return Ok(None);
        }
        let (o, i) = (&outer.index, &inner.index);
        let n = o.vertices.len();
        let mut both = TriMesh::new(
            o.vertices.iter().chain(&i.vertices).copied().collect(),
            o.triangles.clone(),
        );
        both.triangles
            .extend(i.triangles.iter().map(|t| t.map(|v| v + n)));
        Ok(Some(TriangleIndex::new(&both)?))
    }

    /// Signed distance at p: negative inside the domain.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        // `between` two closed surfaces that do not cross: the distance to
        // the nearer surface, with its side. If the inner surface is the
        // nearer, −d_inner is the max: a point inside it is inside the
        // outer one (d_outer < 0); one outside it is inside the outer one
        // too (else the segment to its closest inner point would cross the
        // outer surface, nearer). If the outer is the nearer, d_outer is: a
        // point inside the inner surface would reach the outer surface
        // through it, nearer; so −d_inner < 0, and |d_inner| ≥ |d_outer|.
        // One closest-point query instead of two (deep inside the inner
        // surface the outer one is far, and its query slow).
        if self.nearest.is_some() {
            return self.nearer_side(p);
        }
        // `between`: a point outside the outer surface is outside the inner
        // one it encloses, so −d_inner < 0 ≤ d_outer is never the max — the
        // same value without the inner surface's closest point (half the
        // queries of a mask's grid lie there). Inside the outer surface,
        // −d_inner is the max only if the inner surface is nearer than
        // |d_outer|: a point inside the inner surface is (the segment to its
        // closest outer point, which lies outside the inner surface, crosses
        // it), and one outside it farther than |d_outer| has −d_inner < d_outer.
        // So the inner query is bounded by |d_outer| — the same value.
        if let [(outer, true), (inner, false)] = self.parts.as_slice() {
            let d = outer.distance(p);
            return if d >= 0.0 {
                d
            } else {
                inner.distance_within(p, -d).map_or(d, |di| d.max(-di))
            };
        }
        self.parts
            .iter()
            .map(|(s, inside)| {
                if *inside {
                    s.distance(p)
                } else {
                    -s.distance(p)
                }
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Two nested closed surfaces: the signed distance of the nearer one,
    /// with the domain's sign (the comments of [`distance`](Self::distance)),
    /// from one query of their joint index.
    fn nearer_side(&self, p: &Point3<f64>) -> f64 {
        let (Some(both), [(outer, true), (inner, false)]) = (&self.nearest, self.parts.as_slice())
        else {
            unreachable!("a joint index is built for two nested surfaces only");
        };
        let mut c = both.closest_point(p);
        let n = outer.index.triangles.len();
        if c.triangle < n {
            outer.signed(p, &c)
        } else {
            c.triangle -= n;
            -inner.signed(p, &c)
        }
    }

    /// Bounds of all surfaces.
    /// Signed distance at many points, in parallel. The points are visited in
    /// Morton (Z-curve) order so that consecutive queries share tree nodes in
    /// cache; the result is in the input order.
    pub fn distances(&self, points: &[Point3<f64>]) -> Vec<f64> {
        let order = morton_order(points);
        let sorted: Vec<f64> = order
            .par_iter()
            .map(|&i| self.distance(&points[i]))
            .collect();
        let mut out = vec![0.0; points.len()];
        for (k, &i) in order.iter().enumerate() {
            out[i] = sorted[k];
        }
        out
    }

    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        self.parts.iter().fold(
            (
                Point3::from([f64::INFINITY; 3]),
                Point3::from([f64::NEG_INFINITY; 3]),
            ),
            |(lo, hi), (s, _)| {
                let (a, b) = s.index.bounding_box();
                (lo.inf(&a), hi.sup(&b))
            },
        )
    }
}

/// Indices of `points` sorted along a Z-order (Morton) curve of their bounding box.
pub fn morton_order(points: &[Point3<f64>]) -> Vec<usize> {
    let Some((lo, hi)) = crate::mesh::bounds(points) else {
        return vec![];
    };
    let ext = (hi - lo).map(|x| if x > 0.0 { x } else { 1.0 });
    let spread = |mut x: u64| {
        // Spread the low 21 bits of x to every third bit.
        x &= 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        (x | x << 2) & 0x1249249249249249
    };
    let mut keyed: Vec<(u64, usize)> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let q = |k: usize| (((p[k] - lo[k]) / ext[k]).clamp(0.0, 1.0) * 2_097_151.0) as u64;
            (spread(q(0)) | spread(q(1)) << 1 | spread(q(2)) << 2, i)
        })
        .collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// A scalar field sampled at the nodes of a regular grid (x fastest).
#[derive(Clone, Debug)]
pub struct Grid {
    pub origin: Point3<f64>,
    pub spacing: f64,
    pub dims: [usize; 3],
    pub values: Vec<f64>,
    /// Which nodes hold the exact value (a banded grid: the others are
    /// interpolated, `Grid::sample_banded`); None: all of them.
    pub exact: Option<Vec<bool>>,
}

impl Grid {
    /// Grid dimensions for the box [lo − margin, hi + margin] at spacing h.
    pub fn dims_for(
        lo: &Point3<f64>,
        hi: &Point3<f64>,
        h: f64,
        margin: f64,
    ) -> Result<([usize; 3], Point3<f64>)> {
        if !(h > 0.0 && h.is_finite()) || !(margin >= 0.0) {
            return Err(Error::input(format!(
                "grid spacing {h} must be positive and margin {margin} non-negative"
            )));
        }
        let origin = lo - Vector3::repeat(margin);
        let ext = hi - lo + Vector3::repeat(2.0 * margin);
        let dims = [0, 1, 2].map(|k| (ext[k] / h).ceil() as usize + 1);
        let n = dims.iter().map(|&d| d as u128).product::<u128>();
        let bytes = n * 8;
        crate::limits::check_memory(
            &format!("a {}×{}×{} grid", dims[0], dims[1], dims[2]),
            bytes,
            "use a larger spacing",
        )?;
        Ok((dims, origin))
    }

    /// Sample `f` on the grid covering [lo − margin, hi + margin] at spacing h, in parallel.
    pub fn sample(
        f: impl Fn(&Point3<f64>) -> f64 + Sync,
        lo: &Point3<f64>,
        hi: &Point3<f64>,
        h: f64,
        margin: f64,
    ) -> Result<Grid> {
        let (dims, origin) = Self::dims_for(lo, hi, h, margin)?;
        let [nx, ny, _] = dims;
        let n = dims[0] * dims[1] * dims[2];
        let values: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
                f(&(origin + Vector3::new(x as f64, y as f64, z as f64) * h))
            })
            .collect();
        Ok(Grid {
            origin,
            spacing: h,
            dims,
            values,
            exact: None,
        })
    }

    /// Whether the trilinear interpolation at `p` reads exact values only
    /// (the 8 nodes of its cell).
    pub fn exact_at(&self, p: &Point3<f64>) -> bool {
        let Some(exact) = &self.exact else {
            return true;
        };
        self.cell_nodes(p).iter().all(|&i| exact[i])
    }

    /// The flat indices of the 8 nodes the trilinear interpolation at `p`
    /// reads (its cell, clamped to the grid as [`interpolate`](Self::interpolate) is).
    fn cell_nodes(&self, p: &Point3<f64>) -> [usize; 8] {
        let idx = [0, 1, 2].map(|k| {
            let x = ((p[k] - self.origin[k]) / self.spacing).clamp(0.0, (self.dims[k] - 1) as f64);
            (x.floor() as usize).min(self.dims[k].saturating_sub(2))
        });
        std::array::from_fn(|c| {
            let [i, j, k] = [idx[0] + (c & 1), idx[1] + ((c >> 1) & 1), idx[2] + (c >> 2)];
            let [i, j, k] = [
                i.min(self.dims[0] - 1),
                j.min(self.dims[1] - 1),
                k.min(self.dims[2] - 1),
            ];
            i + self.dims[0] * (j + self.dims[1] * k)
        })
    }

    /// Make the cells of `points` exact: evaluate `f` (the field the grid
    /// samples) at those of their nodes that are not yet, in parallel, and
    /// mark them. A node's value is f at the node whenever it is evaluated,
    /// so the grid holds the dense grid's bits there whatever the order of
    /// the calls. Points outside the grid read the clamped boundary cell:
    /// that is the cell made exact. Returns the number of nodes evaluated
    /// (0 on a dense grid).
    pub fn make_exact(
        &mut self,
        f: &(dyn Fn(&Point3<f64>) -> f64 + Sync),
        points: &[Point3<f64>],
    ) -> usize {
        let Some(exact) = &self.exact else {
            return 0;
        };
        let mut todo: Vec<usize> = points
            .par_iter()
            .flat_map_iter(|p| self.cell_nodes(p))
            .filter(|&i| !exact[i])
            .collect();
        todo.par_sort_unstable();
        todo.dedup();
        let [nx, ny, _] = self.dims;
        let values: Vec<f64> = todo
            .par_iter()
            .map(|&i| {
                let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
                f(&(self.origin + Vector3::new(x as f64, y as f64, z as f64) * self.spacing))
            })
            .collect();
        let exact = self.exact.as_mut().expect("checked above");
        for (&i, v) in todo.iter().zip(values) {
            self.values[i] = v;
            exact[i] = true;
        }
        todo.len()
    }

    fn at(&self, i: usize, j: usize, k: usize) -> f64 {
        self.values[i + self.dims[0] * (j + self.dims[1] * k)]
    }

    /// Trilinear interpolation of the value and its gradient (the exact
    /// gradient of the trilinear interpolant). Points outside the grid are
    /// clamped to it.
    pub fn interpolate(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let mut idx = [0usize; 3];
        let mut f = [0.0; 3];
        for k in 0..3 {
            let x = ((p[k] - self.origin[k]) / self.spacing).clamp(0.0, (self.dims[k] - 1) as f64);
            let i = (x.floor() as usize).min(self.dims[k].saturating_sub(2));
            idx[k] = i;
            f[k] = x - i as f64;
        }
        let [i, j, k] = idx;
        let c = |a: usize, b: usize, d: usize| self.at(i + a, j + b, k + d);
        let (fx, fy, fz) = (f[0], f[1], f[2]);
        let c00 = c(0, 0, 0) * (1.0 - fx) + c(1, 0, 0) * fx;
        let c10 = c(0, 1, 0) * (1.0 - fx) + c(1, 1, 0) * fx;
        let c01 = c(0, 0, 1) * (1.0 - fx) + c(1, 0, 1) * fx;
        let c11 = c(0, 1, 1) * (1.0 - fx) + c(1, 1, 1) * fx;
        let c0 = c00 * (1.0 - fy) + c10 * fy;
        let c1 = c01 * (1.0 - fy) + c11 * fy;
        let value = c0 * (1.0 - fz) + c1 * fz;
        let dx0 = (c(1, 0, 0) - c(0, 0, 0)) * (1.0 - fy) + (c(1, 1, 0) - c(0, 1, 0)) * fy;
        let dx1 = (c(1, 0, 1) - c(0, 0, 1)) * (1.0 - fy) + (c(1, 1, 1) - c(0, 1, 1)) * fy;
        let gx = dx0 * (1.0 - fz) + dx1 * fz;
        let gy = (c10 - c00) * (1.0 - fz) + (c11 - c01) * fz;
        let gz = c1 - c0;
        (value, Vector3::new(gx, gy, gz) / self.spacing)
    }

    /// Write as `.vti` image data with the point array `signed_distance`.
    pub fn write_vti(&self, path: &std::path::Path) -> Result<()> {
        crate::io::write_image_data(
            path,
            [self.origin.x, self.origin.y, self.origin.z],
            [self.spacing; 3],
            self.dims,
            &[DataArray::scalars("signed_distance", self.values.clone())],
        )
    }
}
