//! The section of a triangle surface by a plane: the polylines where the
//! surface crosses it (the contours of seed 003 §2.3, Fig. 5a).
//!
//! A vertex's side is the sign of its signed distance s = (p − o)·n to the
//! plane through o with normal n; a vertex exactly on the plane counts as
//! above it (a symbolic perturbation), so the section crosses only edges
//! whose ends lie on opposite sides, each crossed triangle has exactly two
//! crossed edges, and the crossings chain through the triangles that share
//! an edge into polylines: closed where the surface around them is closed,
//! open where they reach its border. An edge's crossing is computed from
//! its lower-numbered end, so the two triangles sharing it agree on it to
//! the bit.

use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};
use std::collections::HashMap;

/// Where the section crosses one mesh edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// The edge's ends, lower index first.
    pub edge: [usize; 2],
    /// The crossing's parameter along the edge: 0 at `edge[0]`, 1 at `edge[1]`.
    pub t: f64,
    pub point: Point3<f64>,
}

impl Crossing {
    /// A per-vertex value at the crossing, linear along the edge.
    pub fn interpolate(&self, values: &[f64]) -> f64 {
        (1.0 - self.t) * values[self.edge[0]] + self.t * values[self.edge[1]]
    }
}

/// One connected piece of a section, its crossings in order along it.
#[derive(Clone, Debug)]
pub struct Polyline {
    pub crossings: Vec<Crossing>,
    /// Whether the last crossing joins the first.
    pub closed: bool,
}

impl Polyline {
    pub fn points(&self) -> Vec<Point3<f64>> {
        self.crossings.iter().map(|c| c.point).collect()
    }

    /// The arc length from the first crossing to each crossing.
    pub fn arc_lengths(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.crossings.len());
        let mut acc = 0.0;
        for (i, c) in self.crossings.iter().enumerate() {
            if i > 0 {
                acc += (c.point - self.crossings[i - 1].point).norm();
            }
            s.push(acc);
        }
        s
    }

    /// The length, with the closing segment of a closed polyline.
    pub fn length(&self) -> f64 {
        let open = self.arc_lengths().last().copied().unwrap_or(0.0);
        match (self.closed, self.crossings.first(), self.crossings.last()) {
            (true, Some(a), Some(b)) => open + (a.point - b.point).norm(),
            _ => open,
        }
    }
}

/// The section of `mesh` by the plane through `origin` with normal `normal`
/// (module docs): open polylines first, each from its end with the lower
/// edge, then closed ones; empty when the plane misses the surface or the
/// normal is zero.
pub fn plane_section(mesh: &TriMesh, origin: &Point3<f64>, normal: &Vector3<f64>) -> Vec<Polyline> {
    let Some(n) = normal.try_normalize(0.0) else {
        return Vec::new();
    };
    let s: Vec<f64> = mesh.vertices.iter().map(|p| (p - origin).dot(&n)).collect();
    let above = |v: usize| s[v] >= 0.0;
    // Each crossed edge is a node; each crossed triangle links its two.
    let mut node: HashMap<[usize; 2], usize> = HashMap::new();
    let mut crossings: Vec<Crossing> = Vec::new();
    let mut links: Vec<Vec<usize>> = Vec::new();
    for tri in &mesh.triangles {
        let mut ends = Vec::with_capacity(2);
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if above(a) == above(b) {
                continue;
            }
            let edge = [a.min(b), a.max(b)];
            let id = *node.entry(edge).or_insert_with(|| {
                crossings.push(crossing(mesh, &s, edge));
                links.push(Vec::new());
                crossings.len() - 1
            });
            ends.push(id);
        }
        if let [a, b] = ends[..] {
            links[a].push(b);
            links[b].push(a);
        }
    }
    chain(&crossings, &links)
}

/// The crossing on `edge`, from its lower-numbered end.
fn crossing(mesh: &TriMesh, s: &[f64], edge: [usize; 2]) -> Crossing {
    let [a, b] = edge;
    let t = s[a] / (s[a] - s[b]);
    let (pa, pb) = (mesh.vertices[a], mesh.vertices[b]);
    Crossing {
        edge,
        t,
        point: pa + (pb - pa) * t,
    }
}

/// Walk the crossing graph into polylines: from every end (a node with
/// one link) first, then around what is left (the closed loops). A node
/// with more than two links (a non-manifold edge) ends the walks through it.
fn chain(crossings: &[Crossing], links: &[Vec<usize>]) -> Vec<Polyline> {
    let mut used = vec![false; crossings.len()];
    let mut out = Vec::new();
    let mut order: Vec<usize> = (0..crossings.len()).collect();
    order.sort_by_key(|&i| crossings[i].edge);
    let walk = |start: usize, used: &mut Vec<bool>| {
        let mut path = vec![start];
        used[start] = true;
        let mut at = start;
        while let Some(&next) = links[at].iter().find(|&&j| !used[j]) {
            if links[at].len() > 2 && at != start {
                break;
            }
            used[next] = true;
            path.push(next);
            at = next;
        }
        let closed = path.len() > 2 && links[at].contains(&start);
        Polyline {
            crossings: path.iter().map(|&i| crossings[i]).collect(),
            closed,
        }
    };
    for &i in &order {
        if !used[i] && links[i].len() == 1 {
            out.push(walk(i, &mut used));
        }
    }
    for &i in &order {
        if !used[i] {
            out.push(walk(i, &mut used));
        }
    }
    out
}

/// Join open polylines whose ends lie within `tol` of each other, end to
/// end (a section through a slit, whose two sides have coincident but
/// distinct vertices, comes in pieces); a piece whose ends meet is closed.
pub fn join_coincident(lines: Vec<Polyline>, tol: f64) -> Vec<Polyline> {
    let (mut open, mut out): (Vec<Polyline>, Vec<Polyline>) =
        lines.into_iter().partition(|l| !l.closed);
    let near = |a: &Crossing, b: &Crossing| (a.point - b.point).norm() <= tol;
    while let Some(mut line) = (!open.is_empty()).then(|| open.remove(0)) {
        loop {
            let last = *line.crossings.last().expect("a polyline has crossings");
            let first = line.crossings[0];
            let Some(j) = open.iter().position(|o| {
                let (a, b) = (o.crossings[0], *o.crossings.last().unwrap());
                near(&last, &a) || near(&last, &b) || near(&first, &a) || near(&first, &b)
            }) else {
                break;
            };
            let mut other = open.remove(j).crossings;
            let (a, b) = (other[0], *other.last().unwrap());
            if near(&last, &a) || near(&last, &b) {
                if !near(&last, &a) {
                    other.reverse();
                }
                line.crossings.extend(other);
            } else {
                if near(&first, &a) {
                    other.reverse();
                }
                other.extend(line.crossings);
                line.crossings = other;
            }
        }
        let n = line.crossings.len();
        if n > 2 && near(&line.crossings[0], &line.crossings[n - 1]) {
            line.closed = true;
        }
        out.push(line);
    }
    out
}
