//! Load vectors: boundary pressure (seed 001 eq. 2.1, ∫_ΓN p v·n ds),
//! surface traction and body force, added into a right-hand side of length 3n.
//!
//! Sign convention of eq. 2.1: the traction is p·n with n the *outward*
//! normal of the domain, so p > 0 pulls the boundary outward. A physical
//! gauge pressure P pressing on a wall is p = −P.

use nalgebra::{Point3, Vector3};

/// Add ∫_F p φ_a n ds for each face F (outward oriented, volume numbering)
/// with p a P1 field given at the nodes (`p_nodal[i]` at node i). With exact
/// P1×P1 integration: f_a = (A/12)(2p_a + p_b + p_c) n.
pub fn add_pressure(
    vertices: &[Point3<f64>],
    faces: &[[usize; 3]],
    p_nodal: &[f64],
    rhs: &mut [f64],
) {
    for &[a, b, c] in faces {
        let n2 = (vertices[b] - vertices[a]).cross(&(vertices[c] - vertices[a])); // 2A·n
        let (pa, pb, pc) = (p_nodal[a], p_nodal[b], p_nodal[c]);
        for (v, w) in [
            (a, 2.0 * pa + pb + pc),
            (b, pa + 2.0 * pb + pc),
            (c, pa + pb + 2.0 * pc),
        ] {
            let f = n2 * (w / 24.0);
            for r in 0..3 {
                rhs[3 * v + r] += f[r];
            }
        }
    }
}

/// Add a uniform traction vector t on the faces: f_a = t·A/3.
pub fn add_traction(
    vertices: &[Point3<f64>],
    faces: &[[usize; 3]],
    t: Vector3<f64>,
    rhs: &mut [f64],
) {
    for &[a, b, c] in faces {
        let area = 0.5
            * (vertices[b] - vertices[a])
                .cross(&(vertices[c] - vertices[a]))
                .norm();
        let f = t * (area / 3.0);
        for v in [a, b, c] {
            for r in 0..3 {
                rhs[3 * v + r] += f[r];
            }
        }
    }
}

/// Add a body force density b (N/mm³) on the given tets: f_a = b·vol/4.
pub fn add_body_force(
    vertices: &[Point3<f64>],
    tets: &[[usize; 4]],
    which: impl Fn(usize) -> bool,
    b: Vector3<f64>,
    rhs: &mut [f64],
) {
    for (e, t) in tets.iter().enumerate() {
        if !which(e) {
            continue;
        }
        let p = t.map(|v| vertices[v]);
        let vol = crate::mesh::quality::tet_signed_volume(&p[0], &p[1], &p[2], &p[3]).abs();
        let f = b * (vol / 4.0);
        for &v in t {
            for r in 0..3 {
                rhs[3 * v + r] += f[r];
            }
        }
    }
}
