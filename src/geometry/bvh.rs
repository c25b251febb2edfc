//! A bounding-volume hierarchy over the triangles of a surface: exact closest
//! point (with the closest feature), first and all intersections of a segment,
//! and the generalized winding number with the hierarchical dipole
//! approximation of Barill et al. (2018, "Fast winding numbers").
//!
//! Degenerate triangles (zero area or non-finite) are kept out of the index:
//! they cannot be a unique closest feature and contribute nothing to the
//! winding number, and queries stay well defined.

use super::triangle::{closest_point_on_triangle, segment_triangle, solid_angle, Feature};
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};
use std::f64::consts::PI;

const LEAF: usize = 12;

#[derive(Clone, Debug)]
struct Node {
    lo: Point3<f64>,
    hi: Point3<f64>,
    /// Leaf: first index into `order` and count; inner: children `start`, `start + 1`… (left = start, right = count).
    start: u32,
    count: u32,
    leaf: bool,
}

/// Per node: Σ area·n over its triangles, their area-weighted centre and the
/// radius of a ball about it holding them (for the dipole term).
#[derive(Clone, Debug)]
struct Dipole {
    dipole: Vector3<f64>,
    center: Point3<f64>,
    radius: f64,
}

/// The closest point of a surface to a query.
#[derive(Clone, Copy, Debug)]
pub struct Closest {
    pub point: Point3<f64>,
    pub distance: f64,
    pub triangle: usize,
    pub feature: Feature,
    pub barycentric: [f64; 3],
}

/// An intersection of a segment with the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Parameter along the segment, 0 at its start, 1 at its end.
    pub t: f64,
    pub triangle: usize,
    pub point: Point3<f64>,
}

/// A spatial index over a triangle surface.
#[derive(Clone, Debug)]
pub struct TriangleIndex {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[usize; 3]>,
    nodes: Vec<Node>,
    dipoles: Vec<Dipole>,
    order: Vec<u32>,
    /// Corner coordinates of the indexed triangles, in leaf order (cache-friendly queries).
    corners: Vec<[Point3<f64>; 3]>,
    /// Unit normal and offset (n·x = c) of each triangle's plane, in leaf order:
    /// the plane distance bounds the triangle distance from below.
    planes: Vec<(Vector3<f64>, f64)>,
    /// Triangles left out of the index as degenerate.
    pub degenerate: usize,
}

fn area2(v: &[Point3<f64>], t: &[usize; 3]) -> Vector3<f64> {
    (v[t[1]] - v[t[0]]).cross(&(v[t[2]] - v[t[0]]))
}

impl TriangleIndex {
    /// Build the index. Errors on an empty mesh, NaN/inf vertices, bad
    /// indices, or a mesh whose every triangle is degenerate.
    pub fn new(mesh: &TriMesh) -> Result<Self> {
        if mesh.triangles.is_empty() {
            return Err(Error::mesh("surface", "the surface has no triangles"));
        }
        mesh.validate("surface")?;
        let v = &mesh.vertices;
        let mut ids: Vec<u32> = (0..mesh.triangles.len() as u32)
            .filter(|&t| {
                let n = area2(v, &mesh.triangles[t as usize]).norm();
                n.is_finite() && n > 0.0
            })
            .collect();
        let degenerate = mesh.triangles.len() - ids.len();
        if ids.is_empty() {
            return Err(Error::mesh(
                "surface",
                "every triangle is degenerate (zero area)",
            ));
        }
        let centroids: Vec<Point3<f64>> = mesh
            .triangles
            .iter()
            .map(|t| Point3::from((v[t[0]].coords + v[t[1]].coords + v[t[2]].coords) / 3.0))
            .collect();
        let mut idx = TriangleIndex {
            vertices: v.clone(),
            triangles: mesh.triangles.clone(),
            nodes: Vec::with_capacity(2 * ids.len() / LEAF + 1),
            dipoles: Vec::with_capacity(2 * ids.len() / LEAF + 1),
            order: Vec::new(),
            corners: Vec::new(),
            planes: Vec::new(),
            degenerate,
        };
        idx.build(&mut ids, 0, &centroids);
        idx.corners = ids
            .iter()
            .map(|&t| {
                let [a, b, c] = idx.triangles[t as usize];
                [idx.vertices[a], idx.vertices[b], idx.vertices[c]]
            })
            .collect();
        idx.planes = idx
            .corners
            .iter()
            .map(|[a, b, c]| {
                let n = (b - a).cross(&(c - a)).normalize();
                (n, n.dot(&a.coords))
            })
            .collect();
        idx.order = ids;
        Ok(idx)
    }

    /// Recursive median split on the longest axis of the centroid bounds; returns the node index.
    fn build(&mut self, ids: &mut [u32], offset: usize, centroids: &[Point3<f64>]) -> usize {
        let me = self.nodes.len();
        let (lo, hi) = self.bounds(ids);
        let mut dipole = Vector3::zeros();
        let mut asum = 0.0;
        let mut c = Vector3::zeros();
        for &t in ids.iter() {
            let a2 = area2(&self.vertices, &self.triangles[t as usize]);
            let a = 0.5 * a2.norm();
            dipole += a2 * 0.5;
            asum += a;
            c += centroids[t as usize].coords * a;
        }
        let center = Point3::from(c / asum);
        let mut radius: f64 = 0.0;
        for &t in ids.iter() {
            for &k in &self.triangles[t as usize] {
                radius = radius.max((self.vertices[k] - center).norm());
            }
        }
        self.nodes.push(Node {
            lo,
            hi,
            start: offset as u32,
            count: ids.len() as u32,
            leaf: true,
        });
        self.dipoles.push(Dipole {
            dipole,
            center,
            radius,
        });
        if ids.len() <= LEAF {
            return me;
        }
        let (clo, chi) = ids.iter().fold(
            (
                Point3::from([f64::INFINITY; 3]),
                Point3::from([f64::NEG_INFINITY; 3]),
            ),
            |(l, h), &t| (l.inf(&centroids[t as usize]), h.sup(&centroids[t as usize])),
        );
        let ext = chi - clo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = ids.len() / 2;
        ids.select_nth_unstable_by(mid, |&a, &b| {
            centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
        });
        let (left_ids, right_ids) = ids.split_at_mut(mid);
        let l = self.build(left_ids, offset, centroids);
        let r = self.build(right_ids, offset + mid, centroids);
        let node = &mut self.nodes[me];
        node.leaf = false;
        node.start = l as u32;
        node.count = r as u32;
        me
    }

    fn bounds(&self, ids: &[u32]) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::from([f64::INFINITY; 3]);
        let mut hi = Point3::from([f64::NEG_INFINITY; 3]);
        for &t in ids {
            for &k in &self.triangles[t as usize] {
                lo = lo.inf(&self.vertices[k]);
                hi = hi.sup(&self.vertices[k]);
            }
        }
        (lo, hi)
    }

    fn box_dist2(n: &Node, p: &Point3<f64>) -> f64 {
        let mut d = 0.0;
        for k in 0..3 {
            let e = (n.lo[k] - p[k]).max(0.0).max(p[k] - n.hi[k]);
            d += e * e;
        }
        d
    }

    /// An inner node's children, nearer box first, each with its squared
    /// box distance to `p` (ties: the right child first, as before).
    fn children_by_distance(&self, n: &Node, p: &Point3<f64>) -> ((u32, f64), (u32, f64)) {
        let (l, r) = (n.start, n.count);
        let (dl, dr) = (
            Self::box_dist2(&self.nodes[l as usize], p),
            Self::box_dist2(&self.nodes[r as usize], p),
        );
        if dl < dr {
            ((l, dl), (r, dr))
        } else {
            ((r, dr), (l, dl))
        }
    }

    fn tri(&self, t: usize) -> (Point3<f64>, Point3<f64>, Point3<f64>) {
        let [a, b, c] = self.triangles[t];
        (self.vertices[a], self.vertices[b], self.vertices[c])
    }

    /// Axis-aligned bounds of the indexed triangles.
    pub fn bounding_box(&self) -> (Point3<f64>, Point3<f64>) {
        (self.nodes[0].lo, self.nodes[0].hi)
    }

    /// Exact closest point of the surface to `p`.
    pub fn closest_point(&self, p: &Point3<f64>) -> Closest {
        self.closest_within2(p, f64::INFINITY)
    }

    /// The closest point of the surface to `p` if it lies within distance
    /// `r` (closed ball), else None: the descent of
    /// [`closest_point`](Self::closest_point) with every box farther than
    /// `r` pruned from the start — the same answer when there is one, and
    /// far cheaper when there is none. The radius is widened by 10⁻⁹ (relative)
    /// so that a triangle at r is found whatever the rounding of the
    /// plane-distance test; a surface within that hair beyond r may be
    /// returned too.
    pub fn closest_point_within(&self, p: &Point3<f64>, r: f64) -> Option<Closest> {
        let r = r * (1.0 + 1e-9);
        let c = self.closest_within2(p, r * r);
        (c.triangle != usize::MAX).then_some(c)
    }

    /// The closest triangle nearer than sqrt(bound2) (`triangle` usize::MAX
    /// and `distance` its bound's root when there is none — or when `p` is
    /// not finite).
    fn closest_within2(&self, p: &Point3<f64>, bound2: f64) -> Closest {
        let mut best = Closest {
            point: *p,
            distance: f64::INFINITY,
            triangle: usize::MAX,
            feature: Feature::Face,
            barycentric: [0.0; 3],
        };
        let mut best2 = bound2;
        // Depth-first, nearer child first; entries carry their box distance.
        let mut stack = [(0u32, 0.0f64); 96];
        let mut top = 1usize;
        stack[0] = (0, Self::box_dist2(&self.nodes[0], p));
        while top > 0 {
            top -= 1;
            let (i, d) = stack[top];
            if d >= best2 {
                continue;
            }
            let n = &self.nodes[i as usize];
            if n.leaf {
                let (s0, s1) = (n.start as usize, (n.start + n.count) as usize);
                for k in s0..s1 {
                    let (nrm, off) = &self.planes[k];
                    let h = nrm.dot(&p.coords) - off;
                    if h * h > best2 {
                        continue;
                    }
                    let [a, b, c] = &self.corners[k];
                    let (q, f, bc) = closest_point_on_triangle(p, a, b, c);
                    let d2 = (q - p).norm_squared();
                    let t = self.order[k] as usize;
                    // Ties: the lower triangle id, so the answer does not depend on the tree.
                    if d2 < best2 || (d2 == best2 && t < best.triangle) {
                        best2 = d2;
                        best = Closest {
                            point: q,
                            distance: 0.0,
                            triangle: t,
                            feature: f,
                            barycentric: bc,
                        };
                    }
                }
            } else {
                let (near, far) = self.children_by_distance(n, p);
                if far.1 < best2 {
                    stack[top] = far;
                    top += 1;
                }
                if near.1 < best2 {
                    stack[top] = near;
                    top += 1;
                }
            }
        }
        best.distance = best2.sqrt();
        best
    }

    /// Whether some triangle lies within distance `r` of `p` (closed ball):
    /// the nearest-first descent of [`closest_point`](Self::closest_point)
    /// that stops at the first triangle found inside the ball, and prunes
    /// every box farther than `r` — far cheaper than the closest point when
    /// the answer is yes.
    pub fn any_within(&self, p: &Point3<f64>, r: f64) -> bool {
        let r2 = r * r;
        let mut stack = [0u32; 96];
        let mut top = 0usize;
        if Self::box_dist2(&self.nodes[0], p) <= r2 {
            top = 1;
        }
        while top > 0 {
            top -= 1;
            let n = &self.nodes[stack[top] as usize];
            if n.leaf {
                for k in n.start as usize..(n.start + n.count) as usize {
                    let (nrm, off) = &self.planes[k];
                    let h = nrm.dot(&p.coords) - off;
                    if h * h > r2 {
                        continue;
                    }
                    let [a, b, c] = &self.corners[k];
                    let (q, _, _) = closest_point_on_triangle(p, a, b, c);
                    if (q - p).norm_squared() <= r2 {
                        return true;
                    }
                }
            } else {
                // The nearer child on top, so that it is searched first.
                let (near, far) = self.children_by_distance(n, p);
                for (c, d) in [far, near] {
                    if d <= r2 {
                        stack[top] = c;
                        top += 1;
                    }
                }
            }
        }
        false
    }

    /// max over `points` of their distance to the surface (the directed
    /// Hausdorff distance at those points), by branch and bound (Taha and
    /// Hanbury, 2015, "An efficient algorithm for calculating the exact
    /// Hausdorff distance"): a point within the running maximum of the
    /// surface cannot raise it, and [`any_within`](Self::any_within) says so
    /// without its closest point. Exact, and the same value for any thread
    /// count (each chunk's maximum is exact; so is the maximum of those).
    pub fn farthest_distance(&self, points: &[Point3<f64>]) -> f64 {
        use rayon::prelude::*;
        points
            .par_chunks(1024)
            .map(|chunk| {
                let mut m = 0.0f64;
                for p in chunk {
                    if !self.any_within(p, m) {
                        m = m.max(self.closest_point(p).distance);
                    }
                }
                m
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Every intersection of the segment a → b with the surface, sorted by t.
    pub fn segment_hits(&self, a: &Point3<f64>, b: &Point3<f64>) -> Vec<Hit> {
        let mut out = Vec::new();
        self.visit_segment(a, b, |h| {
            out.push(h);
            true
        });
        out.sort_by(|x, y| x.t.total_cmp(&y.t).then(x.triangle.cmp(&y.triangle)));
        out
    }

    /// The first intersection of the segment a → b with the surface.
    pub fn first_hit(&self, a: &Point3<f64>, b: &Point3<f64>) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        self.visit_segment(a, b, |h| {
            if best.is_none_or(|x| h.t < x.t || (h.t == x.t && h.triangle < x.triangle)) {
                best = Some(h);
            }
            true
        });
        best
    }

    /// First intersection of the ray origin + s·dir, s ≥ 0 (dir need not be unit; t is in units of dir).
    pub fn ray_first_hit(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        max_t: f64,
    ) -> Option<Hit> {
        self.first_hit(origin, &(origin + dir * max_t))
            .map(|h| Hit {
                t: h.t * max_t,
                ..h
            })
    }

    fn visit_segment(&self, a: &Point3<f64>, b: &Point3<f64>, mut f: impl FnMut(Hit) -> bool) {
        let d = b - a;
        let inv = d.map(|x| 1.0 / x);
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i];
            // Slab test of the segment against the box (t in [0, 1]).
            let (mut t0, mut t1) = (0.0f64, 1.0f64);
            let mut miss = false;
            for k in 0..3 {
                if d[k] == 0.0 {
                    if a[k] < n.lo[k] || a[k] > n.hi[k] {
                        miss = true;
                        break;
                    }
                } else {
                    let (mut u, mut w) = ((n.lo[k] - a[k]) * inv[k], (n.hi[k] - a[k]) * inv[k]);
                    if u > w {
                        std::mem::swap(&mut u, &mut w);
                    }
                    t0 = t0.max(u);
                    t1 = t1.min(w);
                    if t0 > t1 * (1.0 + 1e-12) + 1e-300 {
                        miss = true;
                        break;
                    }
                }
            }
            if miss {
                continue;
            }
            if n.leaf {
                for &t in &self.order[n.start as usize..(n.start + n.count) as usize] {
                    let (p, q, r) = self.tri(t as usize);
                    if let Some(s) = segment_triangle(a, &d, 1.0, &p, &q, &r) {
                        if !f(Hit {
                            t: s,
                            triangle: t as usize,
                            point: a + d * s,
                        }) {
                            return;
                        }
                    }
                }
            } else {
                stack.push(n.start as usize);
                stack.push(n.count as usize);
            }
        }
    }

    /// Generalized winding number at p (Jacobson et al. 2013): 1 inside a
    /// closed outward-oriented surface, 0 outside, and a smooth, robust
    /// inside/outside indicator for open or multi-component surfaces. Nodes
    /// farther than β = 2 radii use their dipole term (Barill et al. 2018).
    pub fn winding_number(&self, p: &Point3<f64>) -> f64 {
        self.winding(p, 2.0)
    }

    /// The winding number summed exactly over every triangle (for checks).
    pub fn winding_number_exact(&self, p: &Point3<f64>) -> f64 {
        self.winding(p, f64::INFINITY)
    }

    fn winding(&self, p: &Point3<f64>, beta: f64) -> f64 {
        let mut w = 0.0;
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i];
            let dp = &self.dipoles[i];
            let r = dp.center - p;
            let dist = r.norm();
            if dist > beta * dp.radius {
                // Dipole: Ω ≈ N·(c − p)/|c − p|³.
                w += dp.dipole.dot(&r) / (dist * dist * dist);
            } else if n.leaf {
                for [a, b, c] in &self.corners[n.start as usize..(n.start + n.count) as usize] {
                    w += solid_angle(p, a, b, c);
                }
            } else {
                stack.push(n.start as usize);
                stack.push(n.count as usize);
            }
        }
        w / (4.0 * PI)
    }
}
