//! Harmonic extension of nodal vectors over a tet mesh's edge graph: values
//! given on some nodes, the others solve the graph Laplace equation
//!
//!   Σ_{j ~ i} (x_j − x_i) = 0   for every free node i,
//!
//! (uniform weights: each free value is the mean of its neighbours'). It is
//! the discrete Dirichlet problem with zero Neumann data on the free
//! boundary: on a layer whose bottom is given and whose top is free, the
//! top takes the value of the bottom beneath it. The weights depend only on
//! the connectivity, so meshes that share it share the extension.
//!
//! Solved by conjugate gradients preconditioned by the diagonal (the
//! reduced Laplacian L_ff is symmetric positive definite when every free
//! node reaches a given one), with sums in node order: the result does not
//! depend on the thread count.

use crate::error::{Error, Result};
use nalgebra::Vector3;

/// The nodes' neighbour lists (each edge of each tet once per side, sorted).
fn edge_graph(n: usize, tets: &[[usize; 4]]) -> Vec<Vec<usize>> {
    let mut nb = vec![Vec::new(); n];
    for t in tets {
        for a in 0..4 {
            for b in 0..4 {
                if a != b {
                    nb[t[a]].push(t[b]);
                }
            }
        }
    }
    for l in &mut nb {
        l.sort_unstable();
        l.dedup();
    }
    nb
}

/// The harmonic extension of `values` given on the nodes `fixed` (one per
/// node) to all `n` nodes of `tets`. Refused when a node is not connected
/// to a fixed one (its value would be undetermined) or a fixed node is
/// listed twice with different values.
pub fn extend(
    n: usize,
    tets: &[[usize; 4]],
    fixed: &[usize],
    values: &[Vector3<f64>],
) -> Result<Vec<Vector3<f64>>> {
    assert_eq!(fixed.len(), values.len());
    let nb = edge_graph(n, tets);
    let mut x = vec![Vector3::zeros(); n];
    let mut given = vec![false; n];
    for (&v, &u) in fixed.iter().zip(values) {
        if given[v] && x[v] != u {
            return Err(Error::input(format!(
                "node {v} is given two values in a harmonic extension"
            )));
        }
        given[v] = true;
        x[v] = u;
    }
    let free: Vec<usize> = (0..n).filter(|&i| !given[i]).collect();
    let cut_off = unreached(&nb, &given);
    if cut_off > 0 {
        return Err(Error::input(format!(
            "{cut_off} of {n} nodes are not connected by tet edges to a node of given value: \
             their harmonic extension is undetermined"
        )));
    }
    // L_ff y = b, b_i = Σ_{j given} x_j (the given neighbours moved right).
    let b: Vec<Vector3<f64>> = free
        .iter()
        .map(|&i| nb[i].iter().filter(|&&j| given[j]).map(|&j| x[j]).sum())
        .collect();
    let y = conjugate_gradients(&nb, &given, &free, &b)?;
    for (&i, v) in free.iter().zip(y) {
        x[i] = v;
    }
    Ok(x)
}

/// How many nodes no path of edges joins to a given node (breadth first
/// from the given ones).
fn unreached(nb: &[Vec<usize>], given: &[bool]) -> usize {
    let mut seen = given.to_vec();
    let mut queue: std::collections::VecDeque<usize> =
        (0..nb.len()).filter(|&i| given[i]).collect();
    while let Some(i) = queue.pop_front() {
        for &j in &nb[i] {
            if !seen[j] {
                seen[j] = true;
                queue.push_back(j);
            }
        }
    }
    seen.iter().filter(|&&s| !s).count()
}

/// (L_ff y)_i = deg_i y_i − Σ_{j free} y_j, with y stored on all nodes.
fn apply(
    nb: &[Vec<usize>],
    given: &[bool],
    free: &[usize],
    y: &[Vector3<f64>],
) -> Vec<Vector3<f64>> {
    free.iter()
        .map(|&i| {
            let off: Vector3<f64> = nb[i].iter().filter(|&&j| !given[j]).map(|&j| y[j]).sum();
            y[i] * nb[i].len() as f64 - off
        })
        .collect()
}

/// Σ a_k · b_k over the three components at once (one CG per component).
fn dot(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Vector3<f64> {
    a.iter().zip(b).map(|(p, q)| p.component_mul(q)).sum()
}

/// Jacobi-preconditioned CG on L_ff, the three components independently
/// (each has its own step lengths), to a relative residual of 1e-10.
fn conjugate_gradients(
    nb: &[Vec<usize>],
    given: &[bool],
    free: &[usize],
    b: &[Vector3<f64>],
) -> Result<Vec<Vector3<f64>>> {
    let n_all = nb.len();
    let m = free.len();
    let inv_diag: Vec<f64> = free.iter().map(|&i| 1.0 / nb[i].len() as f64).collect();
    let scatter = |v: &[Vector3<f64>]| {
        let mut all = vec![Vector3::zeros(); n_all];
        for (&i, x) in free.iter().zip(v) {
            all[i] = *x;
        }
        all
    };
    let mut y = vec![Vector3::zeros(); m];
    let mut r = b.to_vec();
    let mut z: Vec<Vector3<f64>> = r.iter().zip(&inv_diag).map(|(r, d)| r * *d).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let target = dot(b, b).map(|s| 1e-20 * s.max(1e-300));
    for _ in 0..10 * m.max(10) {
        let rr = dot(&r, &r);
        if (0..3).all(|c| rr[c] <= target[c]) {
            return Ok(y);
        }
        let ap = apply(nb, given, free, &scatter(&p));
        let pap = dot(&p, &ap);
        let alpha = Vector3::from_fn(|c, _| if pap[c] > 0.0 { rz[c] / pap[c] } else { 0.0 });
        for k in 0..m {
            y[k] += p[k].component_mul(&alpha);
            r[k] -= ap[k].component_mul(&alpha);
            z[k] = r[k] * inv_diag[k];
        }
        let rz_new = dot(&r, &z);
        let beta = Vector3::from_fn(|c, _| if rz[c] > 0.0 { rz_new[c] / rz[c] } else { 0.0 });
        rz = rz_new;
        for k in 0..m {
            p[k] = z[k] + p[k].component_mul(&beta);
        }
    }
    Err(Error::Numerical(
        "the harmonic extension did not converge".into(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;
    use nalgebra::Point3;

    /// A box of tets with its bottom given: a constant stays a constant, a
    /// field obeys the maximum principle, and every free node is the mean of
    /// its neighbours.
    #[test]
    fn a_layer_copies_its_bottom_upwards() {
        let m = generate::box_tets(Point3::origin(), Point3::new(4.0, 4.0, 1.0), [4, 4, 2]);
        let bottom: Vec<usize> = (0..m.vertices.len())
            .filter(|&i| m.vertices[i].z.abs() < 1e-12)
            .collect();
        // A constant on the bottom is a constant everywhere.
        let c = Vector3::new(1.0, -2.0, 0.5);
        let x = extend(m.vertices.len(), &m.tets, &bottom, &vec![c; bottom.len()]).unwrap();
        for v in &x {
            assert!((v - c).norm() < 1e-8, "{v} vs {c}");
        }
        // A field varying in x only: each value stays between the bottom's
        // extremes (the discrete maximum principle of the mean-value property).
        let vals: Vec<Vector3<f64>> = bottom
            .iter()
            .map(|&i| Vector3::new(m.vertices[i].x, 0.0, 0.0))
            .collect();
        let x = extend(m.vertices.len(), &m.tets, &bottom, &vals).unwrap();
        for (i, v) in x.iter().enumerate() {
            assert!(v.x >= -1e-9 && v.x <= 4.0 + 1e-9, "node {i}: {v}");
            assert!(v.y.abs() < 1e-9 && v.z.abs() < 1e-9);
        }
        // The residual of the mean-value equation at every free node.
        let nb = edge_graph(m.vertices.len(), &m.tets);
        for i in 0..m.vertices.len() {
            if !bottom.contains(&i) {
                let mean: Vector3<f64> =
                    nb[i].iter().map(|&j| x[j]).sum::<Vector3<f64>>() / nb[i].len() as f64;
                assert!((mean - x[i]).norm() < 1e-8, "node {i}");
            }
        }
    }

    #[test]
    fn nodes_cut_off_from_the_given_ones_are_refused() {
        let m = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [1, 1, 1]);
        let n = m.vertices.len();
        assert!(extend(n + 1, &m.tets, &[0], &[Vector3::zeros()]).is_err());
        assert!(extend(n, &m.tets, &[], &[]).is_err());
        // A second box beside the first, no node of it given: refused (CG
        // alone would return zeros there).
        let mut tets = m.tets.clone();
        tets.extend(m.tets.iter().map(|t| t.map(|v| v + n)));
        let e = extend(2 * n, &tets, &[0], &[Vector3::x()]).unwrap_err();
        assert!(
            e.to_string().contains(&format!("{n} of {} nodes", 2 * n)),
            "{e}"
        );
    }
}
