//! Filling one hole of a triangle surface, after Liepa 2003 ("Filling holes
//! in meshes", SGP): the rim polygon triangulated by dynamic programming
//! (§3: least worst dihedral angle, then least area), the patch refined to
//! the rim's edge length (§4: splits and Delaunay flips), and its inserted
//! vertices faired to a membrane (the umbrella operator, rim fixed). What
//! the patch then becomes — projected onto an implicit surface, grown in
//! layers — is `morph::holes`' business.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};

/// A patch over one hole: the rim's vertices (mesh numbering) first, then
/// the inserted ones; triangles in patch numbering, oriented as the mesh.
#[derive(Clone, Debug)]
pub struct Patch {
    /// Mesh vertex of each rim position (the loop's order).
    pub rim: Vec<usize>,
    /// Positions of all patch vertices: rim, then inserted.
    pub points: Vec<Point3<f64>>,
    pub triangles: Vec<[usize; 3]>,
}

impl Patch {
    /// Inserted vertices: patch numbers rim.len()...
    pub fn inserted(&self) -> std::ops::Range<usize> {
        self.rim.len()..self.points.len()
    }
}

fn normal(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Vector3<f64> {
    (b - a).cross(&(c - a))
}

/// The unit normal of a triangle; zero for a degenerate one.
fn unit_normal(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Vector3<f64> {
    normal(a, b, c)
        .try_normalize(0.0)
        .unwrap_or_else(Vector3::zeros)
}

/// The cosine of the dihedral angle between two triangles' unit normals
/// (1: coplanar, same orientation; −1: folded back, or a degenerate one).
fn cos_dihedral(n1: &Vector3<f64>, n2: &Vector3<f64>) -> f64 {
    if n1.norm_squared() == 0.0 || n2.norm_squared() == 0.0 {
        -1.0
    } else {
        n1.dot(n2).clamp(-1.0, 1.0)
    }
}

/// The most rim edges [`triangulate`] takes: its tables hold n² entries
/// (1,500: 100 MB) and its work is n³/6 triangle weights (0.6 billion).
pub const MAX_RIM: usize = 1500;

/// A triangulation of a rim polygon.
#[derive(Clone, Debug)]
pub struct Triangulation {
    /// Triangles by rim position.
    pub triangles: Vec<[usize; 3]>,
    /// Its worst dihedral angle (radians), between neighbouring patch
    /// triangles or between the patch and the mesh at the rim: near π, the
    /// patch folds back onto the surface (the rim of a loose fragment, not
    /// a hole).
    pub worst_dihedral: f64,
}

/// Liepa §3: a triangulation of the polygon `rim` (positions; `across` the
/// position of the mesh triangle's third vertex across each rim edge
/// (rim[i], rim[i + 1])) minimising, by dynamic programming over its
/// sub-polygons, the worst dihedral angle and then the area. The DP is
/// Liepa's: each sub-polygon's choice is made without its parent triangle
/// (a heuristic for the worst angle, exact for the area). Chords between rim
/// positions `joined` says the mesh already links are never used (the edge
/// would have three triangles). None when every triangulation needs one, or
/// the rim has fewer than 3 or more than [`MAX_RIM`] edges. Each diagonal of
/// the table in parallel (the same result for any thread count).
pub fn triangulate(
    rim: &[Point3<f64>],
    across: &[Point3<f64>],
    joined: &(dyn Fn(usize, usize) -> bool + Sync),
) -> Option<Triangulation> {
    let n = rim.len();
    if n < 3 || across.len() != n || n > MAX_RIM {
        return None;
    }
    // The mesh triangle across rim edge (i, i + 1) is (rim[i+1], rim[i], across[i]).
    let outside: Vec<Vector3<f64>> = (0..n)
        .map(|i| unit_normal(&rim[(i + 1) % n], &rim[i], &across[i]))
        .collect();
    // For rim i..=k (i < k): the best triangulation's worst cosine (least
    // is worst), area, the apex m of its triangle on edge (i, k), and that
    // triangle's unit normal. Rim edges (k = i + 1): no triangle, the mesh's.
    let idx = |i: usize, k: usize| i * n + k;
    let mut cos = vec![1.0f64; n * n];
    let mut area = vec![0.0f64; n * n];
    let mut apex = vec![u32::MAX; n * n];
    let mut facing = vec![Vector3::zeros(); n * n];
    for i in 0..n - 1 {
        facing[idx(i, i + 1)] = outside[i];
    }
    for len in 2..n {
        let row: Vec<(f64, f64, u32, Vector3<f64>)> = (0..n - len)
            .into_par_iter()
            .map(|i| {
                let k = i + len;
                let mut best = (f64::NEG_INFINITY, f64::INFINITY, u32::MAX, Vector3::zeros());
                if joined(i, k) && !(i == 0 && k == n - 1) {
                    return best;
                }
                for m in i + 1..k {
                    if apex_missing(&apex, idx(i, m), m == i + 1)
                        || apex_missing(&apex, idx(m, k), k == m + 1)
                    {
                        continue;
                    }
                    let t = unit_normal(&rim[i], &rim[m], &rim[k]);
                    let mut worst = cos[idx(i, m)].min(cos[idx(m, k)]);
                    worst = worst.min(cos_dihedral(&t, &facing[idx(i, m)]));
                    worst = worst.min(cos_dihedral(&t, &facing[idx(m, k)]));
                    if i == 0 && k == n - 1 {
                        worst = worst.min(cos_dihedral(&t, &outside[n - 1]));
                    }
                    let a = area[idx(i, m)]
                        + area[idx(m, k)]
                        + 0.5 * normal(&rim[i], &rim[m], &rim[k]).norm();
                    // Cosines within 1e-12 are a tie.
                    if worst > best.0 + 1e-12 || (worst >= best.0 - 1e-12 && a < best.1) {
                        best = (worst, a, m as u32, t);
                    }
                }
                best
            })
            .collect();
        for (i, (c, a, m, t)) in row.into_iter().enumerate() {
            let k = i + len;
            cos[idx(i, k)] = c;
            area[idx(i, k)] = a;
            apex[idx(i, k)] = m;
            facing[idx(i, k)] = t;
        }
    }
    if apex[idx(0, n - 1)] == u32::MAX {
        return None;
    }
    let mut triangles = Vec::with_capacity(n - 2);
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, k)) = stack.pop() {
        if k <= i + 1 {
            continue;
        }
        let m = apex[idx(i, k)] as usize;
        triangles.push([i, m, k]);
        stack.push((i, m));
        stack.push((m, k));
    }
    Some(Triangulation {
        triangles,
        worst_dihedral: cos[idx(0, n - 1)].clamp(-1.0, 1.0).acos(),
    })
}

/// The worst dihedral angle of a patch as it stands (radians): between
/// patch triangles sharing an edge, and between each patch triangle on a
/// rim edge and the mesh triangle across it (`across`: its third vertex's
/// position, per rim edge).
pub fn worst_dihedral(patch: &Patch, across: &[Point3<f64>]) -> f64 {
    let p = &patch.points;
    let n_rim = patch.rim.len();
    let unit = |t: &[usize; 3]| unit_normal(&p[t[0]], &p[t[1]], &p[t[2]]);
    let mut worst = 1.0f64;
    for (&(a, b), ts) in &edge_triangles(&patch.triangles) {
        if ts.len() == 2 {
            worst = worst.min(cos_dihedral(
                &unit(&patch.triangles[ts[0]]),
                &unit(&patch.triangles[ts[1]]),
            ));
        } else if a < n_rim && b < n_rim {
            // A rim edge (i, i + 1): the mesh triangle (rim[i+1], rim[i], across[i]).
            let i = if (a + 1) % n_rim == b { a } else { b };
            let outside = unit_normal(&p[(i + 1) % n_rim], &p[i], &across[i]);
            worst = worst.min(cos_dihedral(&unit(&patch.triangles[ts[0]]), &outside));
        }
    }
    worst.acos()
}

/// Whether the sub-polygon at `at` has no triangulation (a rim edge always
/// has one: itself).
fn apex_missing(apex: &[u32], at: usize, rim_edge: bool) -> bool {
    !rim_edge && apex[at] == u32::MAX
}

/// Interior edges → their (one or two) triangles.
fn edge_triangles(triangles: &[[usize; 3]]) -> HashMap<(usize, usize), Vec<usize>> {
    let mut map: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            map.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    map
}

/// The vertex of `tri` that is neither a nor b.
fn third(tri: &[usize; 3], a: usize, b: usize) -> usize {
    *tri.iter().find(|&&v| v != a && v != b).unwrap()
}

/// Liepa §4, in the form of edge splits: split every patch edge longer than
/// `density` × `h` at its midpoint (longest first, each triangle once per
/// round), relax by Delaunay flips, until none is longer (at most 30
/// rounds). Rim edges are never split: they are shared with the mesh.
pub fn refine(patch: &mut Patch, h: f64, density: f64) {
    let n_rim = patch.rim.len();
    let is_rim_edge = |a: usize, b: usize| {
        a < n_rim && b < n_rim && ((a + 1) % n_rim == b || (b + 1) % n_rim == a)
    };
    for _ in 0..30 {
        let map = edge_triangles(&patch.triangles);
        let mut long: Vec<((usize, usize), f64)> = map
            .iter()
            .filter(|(&(a, b), ts)| ts.len() == 2 && !is_rim_edge(a, b))
            .map(|(&e, _)| (e, (patch.points[e.0] - patch.points[e.1]).norm()))
            .filter(|&(_, l)| l > density * h)
            .collect();
        if long.is_empty() {
            break;
        }
        long.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
        let mut touched = vec![false; patch.triangles.len()];
        for ((a, b), _) in long {
            let ts = &map[&(a, b)];
            if ts.iter().any(|&t| touched[t]) {
                continue;
            }
            let m = patch.points.len();
            patch.points.push(Point3::from(
                (patch.points[a].coords + patch.points[b].coords) / 2.0,
            ));
            for &t in ts {
                touched[t] = true;
                let tri = patch.triangles[t];
                // Replace edge (u → v) of the triangle by u → m → v.
                let k = (0..3).find(|&k| tri[k] != a && tri[k] != b).unwrap();
                let (c, u, v) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                patch.triangles[t] = [c, u, m];
                patch.triangles.push([c, m, v]);
                touched.push(true);
            }
        }
        delaunay_flips(patch, &is_rim_edge);
    }
}

/// Flip interior edges whose opposite angles sum past π (the Delaunay
/// criterion on the patch), when the flip keeps both triangles facing as
/// before. At most 20 sweeps.
fn delaunay_flips(patch: &mut Patch, is_rim_edge: &dyn Fn(usize, usize) -> bool) {
    let angle_at = |p: &[Point3<f64>], c: usize, a: usize, b: usize| {
        let (u, v) = (p[a] - p[c], p[b] - p[c]);
        u.angle(&v)
    };
    for _ in 0..20 {
        let map = edge_triangles(&patch.triangles);
        let mut edges: Vec<(usize, usize)> = map
            .iter()
            .filter(|(&(a, b), ts)| ts.len() == 2 && !is_rim_edge(a, b))
            .map(|(&e, _)| e)
            .collect();
        edges.sort_unstable();
        // The edges as they are now (the map is the sweep's start).
        let mut live: HashSet<(usize, usize)> = map.keys().copied().collect();
        let mut touched = vec![false; patch.triangles.len()];
        let mut flipped = 0;
        for (a, b) in edges {
            let ts = &map[&(a, b)];
            let (t1, t2) = (ts[0], ts[1]);
            if touched[t1] || touched[t2] {
                continue;
            }
            let (c, d) = (
                third(&patch.triangles[t1], a, b),
                third(&patch.triangles[t2], a, b),
            );
            if c == d || live.contains(&(c.min(d), c.max(d))) {
                continue;
            }
            let p = &patch.points;
            if angle_at(p, c, a, b) + angle_at(p, d, a, b) <= std::f64::consts::PI + 1e-9 {
                continue;
            }
            // Orient: t1 traverses a → b or b → a.
            let tri = patch.triangles[t1];
            let k = tri.iter().position(|&v| v == a).unwrap();
            let (u, v) = if tri[(k + 1) % 3] == b {
                (a, b)
            } else {
                (b, a)
            };
            // t1 = (u, v, c), t2 = (v, u, d) → (c, u, d) and (d, v, c).
            let (old1, old2) = (normal(&p[u], &p[v], &p[c]), normal(&p[v], &p[u], &p[d]));
            let (new1, new2) = (normal(&p[c], &p[u], &p[d]), normal(&p[d], &p[v], &p[c]));
            let facing = old1 + old2;
            if new1.dot(&facing) <= 0.0 || new2.dot(&facing) <= 0.0 {
                continue;
            }
            patch.triangles[t1] = [c, u, d];
            patch.triangles[t2] = [d, v, c];
            live.remove(&(a, b));
            live.insert((c.min(d), c.max(d)));
            touched[t1] = true;
            touched[t2] = true;
            flipped += 1;
        }
        if flipped == 0 {
            break;
        }
    }
}

/// The neighbours of each patch vertex through the patch's edges, sorted.
pub fn neighbours(patch: &Patch) -> Vec<Vec<usize>> {
    super::topology::edge_neighbours(patch.points.len(), &patch.triangles)
}

/// Fair the vertices `free` says to a membrane: Jacobi sweeps of the
/// umbrella operator x_i ← mean of its neighbours, the others fixed, until
/// no vertex moves more than `tol` or after `sweeps` sweeps. Returns the
/// sweeps taken.
pub fn fair(patch: &mut Patch, free: &[bool], sweeps: usize, tol: f64) -> usize {
    let nb = neighbours(patch);
    for sweep in 0..sweeps {
        // Jacobi: each vertex from the previous sweep's positions (the same
        // result for any thread count).
        let next: Vec<Point3<f64>> = (0..patch.points.len())
            .into_par_iter()
            .map(|i| {
                if !free[i] || nb[i].is_empty() {
                    return patch.points[i];
                }
                let mean: Vector3<f64> = nb[i]
                    .iter()
                    .map(|&j| patch.points[j].coords)
                    .sum::<Vector3<f64>>()
                    / nb[i].len() as f64;
                Point3::from(mean)
            })
            .collect();
        let moved = next
            .iter()
            .zip(&patch.points)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0f64, f64::max);
        patch.points = next;
        if moved <= tol {
            return sweep + 1;
        }
    }
    sweeps
}

/// A triangulated, refined and faired patch over the loop `rim` of mesh
/// vertices (`across`: the third vertex of the mesh triangle across each
/// rim edge; `joined`: whether the mesh links two rim positions), its edges
/// near `h` long, and its triangulation's worst dihedral angle. None where
/// [`triangulate`] finds no triangulation.
pub fn fill(
    points: &[Point3<f64>],
    rim: &[usize],
    across: &[usize],
    h: f64,
    joined: &(dyn Fn(usize, usize) -> bool + Sync),
) -> Option<(Patch, f64)> {
    let rim_points: Vec<Point3<f64>> = rim.iter().map(|&v| points[v]).collect();
    let across_points: Vec<Point3<f64>> = across.iter().map(|&v| points[v]).collect();
    let t = triangulate(&rim_points, &across_points, joined)?;
    let mut patch = Patch {
        rim: rim.to_vec(),
        points: rim_points,
        triangles: t.triangles,
    };
    refine(&mut patch, h, std::f64::consts::SQRT_2);
    let free: Vec<bool> = (0..patch.points.len()).map(|i| i >= rim.len()).collect();
    fair(&mut patch, &free, 500, 1e-4 * h);
    Some((patch, t.worst_dihedral))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dihedral(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        cos_dihedral(&a.normalize(), &b.normalize()).acos()
    }

    const NONE: &(dyn Fn(usize, usize) -> bool + Sync) = &|_, _| false;

    fn circle(n: usize, r: f64, z: impl Fn(f64) -> f64) -> Vec<Point3<f64>> {
        (0..n)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                Point3::new(r * t.cos(), r * t.sin(), z(t))
            })
            .collect()
    }

    /// A planar circular hole: n − 2 triangles, all facing +z (the rim runs
    /// counter-clockwise seen from +z), their areas summing to the
    /// polygon's; refined, every edge within √2 h and the patch still flat
    /// and facing +z.
    #[test]
    fn a_planar_hole_is_triangulated_refined_and_flat() {
        let n = 24;
        let rim = circle(n, 10.0, |_| 0.0);
        // The mesh outside: triangles (rim[i+1], rim[i], outer) facing +z
        // (outer points further out, rim clockwise from outside).
        let across = circle(n, 14.0, |_| 0.0)
            .iter()
            .enumerate()
            .map(|(i, _)| {
                let t = 2.0 * std::f64::consts::PI * (i as f64 + 0.5) / n as f64;
                Point3::new(14.0 * t.cos(), 14.0 * t.sin(), 0.0)
            })
            .collect::<Vec<_>>();
        let tris = triangulate(&rim, &across, NONE).unwrap().triangles;
        assert_eq!(tris.len(), n - 2);
        let area: f64 = tris
            .iter()
            .map(|t| {
                let nn = normal(&rim[t[0]], &rim[t[1]], &rim[t[2]]);
                assert!(nn.z > 0.0);
                0.5 * nn.norm()
            })
            .sum();
        let polygon = 0.5 * n as f64 * 100.0 * (2.0 * std::f64::consts::PI / n as f64).sin();
        assert!((area - polygon).abs() < 1e-9 * polygon);
        let h = (rim[1] - rim[0]).norm();
        let mut refined = Patch {
            rim: (0..n).collect(),
            points: rim.clone(),
            triangles: tris,
        };
        refine(&mut refined, h, std::f64::consts::SQRT_2);
        assert!(
            refined.points.len() > n + 10,
            "{} points",
            refined.points.len()
        );
        for t in &refined.triangles {
            let p = &refined.points;
            for k in 0..3 {
                assert!(
                    (p[t[k]] - p[t[(k + 1) % 3]]).norm() <= std::f64::consts::SQRT_2 * h + 1e-9
                );
            }
        }
        let points: Vec<Point3<f64>> = rim.iter().chain(&across).copied().collect();
        let rim_idx: Vec<usize> = (0..n).collect();
        let across_idx: Vec<usize> = (n..2 * n).collect();
        let (patch, _) = fill(&points, &rim_idx, &across_idx, h, NONE).unwrap();
        assert_eq!(patch.points.len(), refined.points.len());
        for t in &patch.triangles {
            let p = &patch.points;
            assert!(normal(&p[t[0]], &p[t[1]], &p[t[2]]).z > 0.0);
        }
        assert!(patch.points.iter().all(|p| p.z.abs() < 1e-12));
    }

    /// A saddle-shaped rim (z = 3 cos 2θ): the triangulation's worst
    /// dihedral angle — between neighbouring patch triangles and with the
    /// mesh across the rim — is below a fan's from vertex 0, and no fan
    /// from any apex does better.
    #[test]
    fn the_triangulation_avoids_folds_of_a_fan() {
        let n = 16;
        let rim = circle(n, 10.0, |t| 3.0 * (2.0 * t).cos());
        let across: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let (a, b) = (rim[i], rim[(i + 1) % n]);
                Point3::new((a.x + b.x) * 0.7, (a.y + b.y) * 0.7, (a.z + b.z) * 0.5)
            })
            .collect();
        let best = triangulate(&rim, &across, NONE).unwrap().triangles;
        let fan: Vec<[usize; 3]> = (1..n - 1).map(|m| [0, m, m + 1]).collect();
        let worst = |tris: &[[usize; 3]]| {
            let nt = |t: &[usize; 3]| normal(&rim[t[0]], &rim[t[1]], &rim[t[2]]);
            let mut w = 0.0f64;
            for (i, a) in tris.iter().enumerate() {
                for b in &tris[i + 1..] {
                    if a.iter().filter(|v| b.contains(v)).count() == 2 {
                        w = w.max(dihedral(&nt(a), &nt(b)));
                    }
                }
                for k in 0..n {
                    let e = [k, (k + 1) % n];
                    if e.iter().all(|v| a.contains(v)) {
                        let outside = normal(&rim[e[1]], &rim[e[0]], &across[k]);
                        w = w.max(dihedral(&nt(a), &outside));
                    }
                }
            }
            w
        };
        assert!(
            worst(&best) < worst(&fan) - 0.1,
            "{} vs fan {}",
            worst(&best),
            worst(&fan)
        );
        // No fan, from any apex, does better.
        for a in 0..n {
            let fan: Vec<[usize; 3]> = (1..n - 1)
                .map(|m| [a, (a + m) % n, (a + m + 1) % n])
                .collect();
            assert!(
                worst(&best) <= worst(&fan) + 1e-12,
                "apex {a}: {} vs {}",
                worst(&best),
                worst(&fan)
            );
        }
    }

    /// A square rim whose diagonal (0, 2) the mesh already has: the only
    /// other triangulation uses (1, 3); with both joined there is none.
    #[test]
    fn chords_the_mesh_has_are_not_used() {
        let rim = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(1.0, 1.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        let across: Vec<Point3<f64>> = (0..4)
            .map(|i| {
                let m = (rim[i].coords + rim[(i + 1) % 4].coords) / 2.0;
                Point3::from(m * 3.0 - Vector3::new(1.0, 1.0, 0.0))
            })
            .collect();
        let joined = |a: usize, b: usize| (a.min(b), a.max(b)) == (0, 2);
        let t = triangulate(&rim, &across, &joined).unwrap();
        assert!(
            t.triangles
                .iter()
                .all(|tri| !(tri.contains(&0) && tri.contains(&2))),
            "{:?}",
            t.triangles
        );
        let both = |a: usize, b: usize| matches!((a.min(b), a.max(b)), (0, 2) | (1, 3));
        assert!(triangulate(&rim, &across, &both).is_none());
    }

    /// A lone triangle's rim (a loose fragment): its only patch is itself
    /// reversed, folded back by π.
    #[test]
    fn a_fragments_patch_folds_back() {
        let rim = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        let t = triangulate(&rim, &[rim[2], rim[0], rim[1]], &|_, _| false).unwrap();
        assert!(t.worst_dihedral > 3.0, "{}", t.worst_dihedral);
    }
}
