//! Filling one hole of a triangle surface, after Liepa 2003 ("Filling holes
//! in meshes", SGP): the rim polygon triangulated by dynamic programming
//! (§3: least worst dihedral angle, then least area), the patch refined to
//! the rim's edge length (§4: splits and Delaunay flips), and its inserted
//! vertices faired to a membrane (the umbrella operator, rim fixed). What
//! the patch then becomes — projected onto an implicit surface, grown in
//! layers — is `morph::holes`' business.

use nalgebra::{Point3, Vector3};
use std::collections::HashMap;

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

/// The angle between the normals of two triangles (0: coplanar, same
/// orientation; π: folded back).
fn dihedral(n1: &Vector3<f64>, n2: &Vector3<f64>) -> f64 {
    let d = n1.norm() * n2.norm();
    if d > 0.0 {
        (n1.dot(n2) / d).clamp(-1.0, 1.0).acos()
    } else {
        std::f64::consts::PI
    }
}

/// The most rim edges [`triangulate`] takes: its tables hold n² entries and
/// its work is n³/6 triangle weights (1,500: 0.6 billion, a few seconds).
pub const MAX_RIM: usize = 1500;

/// Liepa §3: the triangulation of the polygon `rim` (positions; `across`
/// the position of the mesh triangle's third vertex across each rim edge
/// (rim[i], rim[i + 1])) whose worst dihedral angle — between neighbouring
/// patch triangles and between the patch and the mesh at the rim — is
/// least, ties broken by least area. Triangles by rim position.
pub fn triangulate(rim: &[Point3<f64>], across: &[Point3<f64>]) -> Vec<[usize; 3]> {
    let n = rim.len();
    assert!(n >= 3 && across.len() == n && n <= MAX_RIM);
    // The mesh triangle across rim edge (i, i + 1) is (rim[i+1], rim[i], across[i]).
    let outside = |i: usize| normal(&rim[(i + 1) % n], &rim[i], &across[i]);
    // w[i][k]: (worst angle, area) of the best triangulation of rim i..=k;
    // apex[i][k]: its triangle's third vertex m.
    let idx = |i: usize, k: usize| i * n + k;
    let mut angle = vec![0.0f64; n * n];
    let mut area = vec![0.0f64; n * n];
    let mut apex = vec![u32::MAX; n * n];
    // The normal of the triangle on the far side of edge (i, k) inside the
    // sub-polygon i..=k: the mesh's for a rim edge, else the chosen one's.
    let inner = |apex: &[u32], i: usize, k: usize| {
        if k == i + 1 {
            outside(i)
        } else {
            let m = apex[idx(i, k)] as usize;
            normal(&rim[i], &rim[m], &rim[k])
        }
    };
    for len in 2..n {
        for i in 0..n - len {
            let k = i + len;
            let mut best = (f64::INFINITY, f64::INFINITY, u32::MAX);
            for m in i + 1..k {
                let t = normal(&rim[i], &rim[m], &rim[k]);
                let mut worst = angle[idx(i, m)].max(angle[idx(m, k)]);
                worst = worst.max(dihedral(&t, &inner(&apex, i, m)));
                worst = worst.max(dihedral(&t, &inner(&apex, m, k)));
                if i == 0 && k == n - 1 {
                    worst = worst.max(dihedral(&t, &outside(n - 1)));
                }
                let a = area[idx(i, m)] + area[idx(m, k)] + 0.5 * t.norm();
                // Angles within 1e-9 rad are a tie.
                if worst < best.0 - 1e-9 || (worst <= best.0 + 1e-9 && a < best.1) {
                    best = (worst, a, m as u32);
                }
            }
            angle[idx(i, k)] = best.0;
            area[idx(i, k)] = best.1;
            apex[idx(i, k)] = best.2;
        }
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
    triangles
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
            if c == d || map.contains_key(&(c.min(d), c.max(d))) {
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
    let mut nb = vec![Vec::new(); patch.points.len()];
    for t in &patch.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            nb[a].push(b);
            nb[b].push(a);
        }
    }
    for v in &mut nb {
        v.sort_unstable();
        v.dedup();
    }
    nb
}

/// Fair the vertices `free` says to a membrane: Jacobi sweeps of the
/// umbrella operator x_i ← mean of its neighbours, the others fixed, until
/// no vertex moves more than `tol` or after `sweeps` sweeps. Returns the
/// sweeps taken.
pub fn fair(patch: &mut Patch, free: &[bool], sweeps: usize, tol: f64) -> usize {
    let nb = neighbours(patch);
    for sweep in 0..sweeps {
        let mut moved = 0.0f64;
        let next: Vec<Point3<f64>> = (0..patch.points.len())
            .map(|i| {
                if !free[i] || nb[i].is_empty() {
                    return patch.points[i];
                }
                let mean: Vector3<f64> = nb[i]
                    .iter()
                    .map(|&j| patch.points[j].coords)
                    .sum::<Vector3<f64>>()
                    / nb[i].len() as f64;
                moved = moved.max((mean - patch.points[i].coords).norm());
                Point3::from(mean)
            })
            .collect();
        patch.points = next;
        if moved <= tol {
            return sweep + 1;
        }
    }
    sweeps
}

/// A triangulated, refined and faired patch over the loop `rim` of mesh
/// vertices (`across`: the third vertex of the mesh triangle across each
/// rim edge), its edges near `h` long.
pub fn fill(points: &[Point3<f64>], rim: &[usize], across: &[usize], h: f64) -> Patch {
    let rim_points: Vec<Point3<f64>> = rim.iter().map(|&v| points[v]).collect();
    let across_points: Vec<Point3<f64>> = across.iter().map(|&v| points[v]).collect();
    let triangles = triangulate(&rim_points, &across_points);
    let mut patch = Patch {
        rim: rim.to_vec(),
        points: rim_points,
        triangles,
    };
    refine(&mut patch, h, std::f64::consts::SQRT_2);
    let free: Vec<bool> = (0..patch.points.len()).map(|i| i >= rim.len()).collect();
    fair(&mut patch, &free, 500, 1e-4 * h);
    patch
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let tris = triangulate(&rim, &across);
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
        let patch = fill(&points, &rim_idx, &across_idx, h);
        assert_eq!(patch.points.len(), refined.points.len());
        for t in &patch.triangles {
            let p = &patch.points;
            assert!(normal(&p[t[0]], &p[t[1]], &p[t[2]]).z > 0.0);
        }
        assert!(patch.points.iter().all(|p| p.z.abs() < 1e-12));
    }

    /// A saddle-shaped rim (z = 3 cos 2θ): the triangulation's worst
    /// dihedral angle — between neighbouring patch triangles and with the
    /// mesh across the rim — is below a fan's from vertex 0 (the DP is
    /// optimal for it: any triangulation is at least as bad).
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
        let best = triangulate(&rim, &across);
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
}
