//! Optimisation-based smoothing of the free nodes of a tet mesh: raise the
//! worst scaled Jacobian around each node without moving any fixed node
//! (boundary nodes that must stay on their surfaces) and without inverting
//! a tet. A local pattern search in the spirit of Freitag & Ollivier-Gooch
//! (1997): deterministic, Gauss–Seidel order.

use super::quality::tet_scaled_jacobian;
use super::TetMesh;
use nalgebra::{Point3, Vector3};

/// What [`improve_quality`] did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SmoothReport {
    pub min_before: f64,
    pub min_after: f64,
    pub sweeps: usize,
    pub moves: usize,
}

fn tet_sj(mesh: &TetMesh, t: usize, node: usize, at: &Point3<f64>) -> f64 {
    let p = mesh.tets[t].map(|v| if v == node { *at } else { mesh.vertices[v] });
    tet_scaled_jacobian(&p)
}

/// Move free nodes (`free[v]`) to raise the minimum scaled Jacobian of their
/// tets. Only nodes whose worst tet scores below `target` are visited; at
/// most `sweeps` sweeps, fewer when a sweep moves nothing.
pub fn improve_quality(
    mesh: &mut TetMesh,
    free: &[bool],
    target: f64,
    sweeps: usize,
) -> SmoothReport {
    assert_eq!(free.len(), mesh.vertices.len());
    improve_quality_with(mesh, &|v| free[v], &|_, x| *x, target, sweeps)
}

/// [`improve_quality`] with constrained nodes: `movable(v)` says whether
/// node v may move at all, and every candidate position x of node v is
/// replaced by `project(v, x)` before it is tried (e.g. the closest point
/// of the surface the node must stay on; the identity for a free node).
pub fn improve_quality_with(
    mesh: &mut TetMesh,
    movable: &dyn Fn(usize) -> bool,
    project: &dyn Fn(usize, &Point3<f64>) -> Point3<f64>,
    target: f64,
    sweeps: usize,
) -> SmoothReport {
    let n = mesh.vertices.len();
    let mut node_tets: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (t, tet) in mesh.tets.iter().enumerate() {
        for &v in tet {
            node_tets[v].push(t);
        }
    }
    let sj: Vec<f64> = (0..mesh.tets.len())
        .map(|t| tet_scaled_jacobian(&mesh.tet(t)))
        .collect();
    let min_before = sj.iter().copied().fold(f64::INFINITY, f64::min);
    let worst_at = |mesh: &TetMesh, v: usize, at: &Point3<f64>| {
        node_tets[v]
            .iter()
            .map(|&t| tet_sj(mesh, t, v, at))
            .fold(f64::INFINITY, f64::min)
    };
    // A visit to node v is a function of the positions of the nodes of its
    // tets alone: once visited, v is visited again only when one of them
    // has moved since (`stale`); skipping the others changes nothing (the
    // same moves, in the same order), only the cost (the wrap's untangling
    // visited every node of a 128k-tet shell each sweep). At the start a
    // node is stale when one of its tets scores below the target.
    let mut stale: Vec<bool> = node_tets
        .iter()
        .map(|ts| ts.iter().any(|&t| sj[t] < target))
        .collect();
    let (mut done, mut moves) = (0, 0);
    for _ in 0..sweeps {
        done += 1;
        let mut moved = 0;
        for v in 0..n {
            if !stale[v] || !movable(v) {
                continue;
            }
            stale[v] = false;
            let p = mesh.vertices[v];
            let q0 = worst_at(mesh, v, &p);
            if q0 >= target {
                continue;
            }
            // Candidates: towards the centroid of the neighbours, and away
            // from the face opposite the node in its worst tet.
            let (mut c, mut k, mut len) = (Vector3::zeros(), 0.0, 0.0);
            let (mut worst_t, mut worst_q) = (node_tets[v][0], f64::INFINITY);
            for &t in &node_tets[v] {
                for &w in &mesh.tets[t] {
                    if w != v {
                        c += mesh.vertices[w].coords;
                        k += 1.0;
                        len += (mesh.vertices[w] - p).norm();
                    }
                }
                let q = tet_sj(mesh, t, v, &p);
                if q < worst_q {
                    (worst_t, worst_q) = (t, q);
                }
            }
            let (c, h) = (Point3::from(c / k), len / k);
            let others: Vec<Point3<f64>> = mesh.tets[worst_t]
                .iter()
                .filter(|&&w| w != v)
                .map(|&w| mesh.vertices[w])
                .collect();
            let mut away = (others[1] - others[0]).cross(&(others[2] - others[0]));
            if away.dot(&(p - others[0])) < 0.0 {
                away = -away;
            }
            let away = away.normalize();
            let mut best = (p, q0);
            let try_at = |x: Point3<f64>, best: &mut (Point3<f64>, f64)| {
                let x = project(v, &x);
                let q = worst_at(mesh, v, &x);
                if q > best.1 {
                    *best = (x, q);
                }
            };
            for a in [1.0, 0.5, 0.25] {
                try_at(p + (c - p) * a, &mut best);
            }
            for a in [0.3, 0.1, 0.03] {
                try_at(p + away * (a * h), &mut best);
            }
            for a in [0.1, -0.1] {
                for e in [Vector3::x(), Vector3::y(), Vector3::z()] {
                    try_at(p + e * (a * h), &mut best);
                }
            }
            if best.1 > q0 + 1e-9 {
                mesh.vertices[v] = best.0;
                moved += 1;
                for &t in &node_tets[v] {
                    for &w in &mesh.tets[t] {
                        stale[w] = true;
                    }
                }
            }
        }
        moves += moved;
        if moved == 0 {
            break;
        }
    }
    let min_after = (0..mesh.tets.len())
        .map(|t| tet_scaled_jacobian(&mesh.tet(t)))
        .fold(f64::INFINITY, f64::min);
    SmoothReport {
        min_before,
        min_after,
        sweeps: done,
        moves,
    }
}

/// Nodes that are on no boundary face of the mesh (the free nodes of a mesh
/// whose boundary must not move).
pub fn interior_nodes(mesh: &TetMesh) -> Vec<bool> {
    let mut free = vec![true; mesh.vertices.len()];
    for f in super::topology::boundary_triangles(mesh) {
        for v in f {
            free[v] = false;
        }
    }
    free
}
