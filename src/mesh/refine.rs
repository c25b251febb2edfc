//! Uniform refinement of a tet mesh: every tet into eight (Bey's red
//! refinement: four corner tets and the inner octahedron cut along its
//! shortest diagonal), every labelled face into four with its label, every
//! region label kept. The boundary stays the same piecewise-linear surface,
//! so a solution on the refined mesh differs from the coarse one only by
//! discretisation: the mesh-convergence studies use it.

use super::{quality, TetMesh};
use nalgebra::Point3;
use std::collections::HashMap;

/// The edge midpoints, created once per edge.
struct Midpoints<'a> {
    vertices: &'a mut Vec<Point3<f64>>,
    index: HashMap<(usize, usize), usize>,
}

impl Midpoints<'_> {
    fn get(&mut self, a: usize, b: usize) -> usize {
        let key = (a.min(b), a.max(b));
        if let Some(&m) = self.index.get(&key) {
            return m;
        }
        let p = Point3::from((self.vertices[a].coords + self.vertices[b].coords) * 0.5);
        self.vertices.push(p);
        let m = self.vertices.len() - 1;
        self.index.insert(key, m);
        m
    }
}

/// Refine `times` times ([`subdivide`]), refused before any work when the
/// result would not fit in memory ([`crate::limits::check_memory`]).
pub fn subdivide_times(mesh: &TetMesh, times: u32) -> crate::Result<TetMesh> {
    // Per tet of the result: 4 indices and a region (36 bytes); per vertex
    // (about tets / 5): 3 coordinates and each float point-data array,
    // and the midpoint table (~60 bytes an edge, ~1.2 edges a vertex) —
    // about 70 bytes a tet in all, the input mesh besides.
    let tets = 8u128
        .checked_pow(times)
        .map_or(u128::MAX, |s| s.saturating_mul(mesh.tets.len() as u128));
    let per_vertex = 24 + 8 * mesh.data.point.len() as u128 + 72;
    let bytes = tets.saturating_mul(36 + per_vertex / 5);
    crate::limits::check_memory(
        &format!(
            "{times} refinements of {} tets ({tets} tets)",
            mesh.tets.len()
        ),
        bytes,
        "refine fewer times, or only where needed (--box, --max-edge)",
    )?;
    let mut m = mesh.clone();
    for _ in 0..times {
        m = subdivide(&m);
    }
    Ok(m)
}

/// Refine once (8× the tets, about 7× the vertices). Floating-point point
/// data is carried over, a new vertex taking the mean of its edge's ends
/// (linear interpolation: a P1 field on the coarse mesh is the same field on
/// the fine one); integer point data and cell data are not (regions and face
/// patches are).
pub fn subdivide(mesh: &TetMesh) -> TetMesh {
    let mut vertices = mesh.vertices.clone();
    let mut mids = Midpoints {
        vertices: &mut vertices,
        index: HashMap::new(),
    };
    let mut tets = Vec::with_capacity(8 * mesh.tets.len());
    let mut regions = Vec::with_capacity(if mesh.regions.is_empty() {
        0
    } else {
        8 * mesh.tets.len()
    });
    for (t, &[v0, v1, v2, v3]) in mesh.tets.iter().enumerate() {
        let m01 = mids.get(v0, v1);
        let m02 = mids.get(v0, v2);
        let m03 = mids.get(v0, v3);
        let m12 = mids.get(v1, v2);
        let m13 = mids.get(v1, v3);
        let m23 = mids.get(v2, v3);
        let mut children = vec![
            [v0, m01, m02, m03],
            [m01, v1, m12, m13],
            [m02, m12, v2, m23],
            [m03, m13, m23, v3],
        ];
        // The octahedron around its shortest diagonal; the equator in cyclic order.
        let p = |i: usize| mids.vertices[i];
        let diagonals = [
            ((m01, m23), [m02, m03, m13, m12]),
            ((m02, m13), [m01, m03, m23, m12]),
            ((m03, m12), [m01, m02, m23, m13]),
        ];
        let ((a, b), eq) = diagonals
            .iter()
            .min_by(|x, y| {
                let lx = (p(x.0 .0) - p(x.0 .1)).norm_squared();
                let ly = (p(y.0 .0) - p(y.0 .1)).norm_squared();
                lx.total_cmp(&ly)
            })
            .copied()
            .expect("three diagonals");
        for k in 0..4 {
            children.push([a, b, eq[k], eq[(k + 1) % 4]]);
        }
        for mut c in children {
            let v = quality::tet_signed_volume(&p(c[0]), &p(c[1]), &p(c[2]), &p(c[3]));
            if v < 0.0 {
                c.swap(2, 3);
            }
            tets.push(c);
            if !mesh.regions.is_empty() {
                regions.push(mesh.regions[t]);
            }
        }
    }
    let mut faces = Vec::with_capacity(4 * mesh.faces.len());
    let mut face_patches = Vec::with_capacity(4 * mesh.faces.len());
    for (&[a, b, c], &label) in mesh.faces.iter().zip(&mesh.face_patches) {
        let (ab, bc, ca) = (mids.get(a, b), mids.get(b, c), mids.get(c, a));
        for f in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
            faces.push(f);
            face_patches.push(label);
        }
    }
    let n0 = mesh.vertices.len();
    let mut ends = vec![(0, 0); mids.index.len()];
    for (&(a, b), &m) in &mids.index {
        ends[m - n0] = (a, b);
    }
    let mut out = TetMesh {
        vertices,
        tets,
        regions,
        faces,
        face_patches,
        ..Default::default()
    };
    for a in &mesh.data.point {
        if let super::DataValues::F64(v) = &a.values {
            let c = a.components;
            let mut w = v.clone();
            w.reserve(c * ends.len());
            for &(p, q) in &ends {
                for k in 0..c {
                    w.push(0.5 * (v[c * p + k] + v[c * q + k]));
                }
            }
            out.data
                .set_point(super::DataArray::with_components(&a.name, c, w));
        }
    }
    out
}

/// Local refinement by edge bisection: while a tet whose centroid satisfies
/// `inside` has an edge longer than `max_edge`, its longest edge is split
/// at its midpoint, together with every tet around that edge (so the mesh
/// stays conforming; longest-edge bisection keeps the angles bounded,
/// Rivara 1984). Labelled faces on a split edge are split with their label;
/// floating-point point data are interpolated as in [`subdivide`]. The
/// geometry is unchanged. Returns the refined mesh.
pub fn bisect_region(
    mesh: &TetMesh,
    inside: impl Fn(&Point3<f64>) -> bool,
    max_edge: f64,
) -> TetMesh {
    let mut m = mesh.clone();
    let mut ends: Vec<(usize, usize)> = Vec::new(); // per new vertex, its edge
    let n0 = m.vertices.len();
    let limit = max_edge * max_edge;
    loop {
        let longest: Vec<(f64, usize, usize)> =
            m.tets.iter().map(|t| longest_edge(&m, t)).collect();
        let work = too_long(&m, &longest, &inside, limit);
        if work.is_empty() {
            break;
        }
        let (cand, around) = lepp_terminal_edges(&m, &longest, work);
        let split = split_edges(&mut m, &cand, &around, &mut ends);
        split_labelled_faces(&mut m, &split);
    }
    interpolate_point_data(&mut m, &ends);
    debug_assert_eq!(m.vertices.len(), n0 + ends.len());
    m
}

/// Squared length of edge ab.
fn len2(m: &TetMesh, a: usize, b: usize) -> f64 {
    (m.vertices[a] - m.vertices[b]).norm_squared()
}

/// A tet's longest edge (squared length, ends in increasing order); ties
/// go to the smaller pair of ends, so the choice is the same on every run.
fn longest_edge(m: &TetMesh, tet: &[usize; 4]) -> (f64, usize, usize) {
    let mut best = (0.0, 0, 0);
    for i in 0..4 {
        for j in i + 1..4 {
            let (a, b) = (tet[i].min(tet[j]), tet[i].max(tet[j]));
            let l = len2(m, a, b);
            if l > best.0 || (l == best.0 && (a, b) < (best.1, best.2)) {
                best = (l, a, b);
            }
        }
    }
    best
}

/// The longest edge of each tet inside whose longest edge is too long.
fn too_long(
    m: &TetMesh,
    longest: &[(f64, usize, usize)],
    inside: &impl Fn(&Point3<f64>) -> bool,
    limit: f64,
) -> Vec<(usize, usize)> {
    let mut work = Vec::new();
    for (t, tet) in m.tets.iter().enumerate() {
        let c = Point3::from(
            tet.iter()
                .map(|&v| m.vertices[v].coords)
                .sum::<nalgebra::Vector3<f64>>()
                / 4.0,
        );
        if inside(&c) && longest[t].0 > limit {
            work.push((longest[t].1, longest[t].2));
        }
    }
    work
}

/// Longest-edge propagation (Rivara's LEPP): an edge is split only when it
/// is the longest edge of every tet around it; otherwise the longer edges
/// of those tets are split first. The terminal edges, longest first, and
/// the tets around each.
#[allow(clippy::type_complexity)]
fn lepp_terminal_edges(
    m: &TetMesh,
    longest: &[(f64, usize, usize)],
    mut work: Vec<(usize, usize)>,
) -> (
    Vec<(f64, usize, usize)>,
    HashMap<(usize, usize), Vec<usize>>,
) {
    let mut node_tets = vec![Vec::new(); m.vertices.len()];
    for (t, tet) in m.tets.iter().enumerate() {
        for &v in tet {
            node_tets[v].push(t);
        }
    }
    let tets_around = |a: usize, b: usize| -> Vec<usize> {
        node_tets[a]
            .iter()
            .copied()
            .filter(|t| node_tets[b].contains(t))
            .collect()
    };
    let mut seen: std::collections::HashSet<(usize, usize)> = std::collections::HashSet::new();
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    let mut around: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    while let Some(e) = work.pop() {
        if !seen.insert(e) {
            continue;
        }
        let ts = tets_around(e.0, e.1);
        let mut terminal = true;
        for &t in &ts {
            let l = (longest[t].1, longest[t].2);
            if l != e {
                terminal = false;
                work.push(l);
            }
        }
        if terminal {
            cand.push((len2(m, e.0, e.1), e.0, e.1));
            around.insert(e, ts);
        }
    }
    cand.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    (cand, around)
}

/// Split the candidate edges whose tets no other split of this round
/// touched: each gets its midpoint (its ends recorded in `ends`), each tet
/// around it becomes two (regions kept). The edges split, with their
/// midpoints.
fn split_edges(
    m: &mut TetMesh,
    cand: &[(f64, usize, usize)],
    around: &HashMap<(usize, usize), Vec<usize>>,
    ends: &mut Vec<(usize, usize)>,
) -> HashMap<(usize, usize), usize> {
    let mut touched = vec![false; m.tets.len()];
    let mut split: HashMap<(usize, usize), usize> = HashMap::new();
    let mut new_tets = Vec::new();
    for &(_, a, b) in cand {
        let ts = &around[&(a, b)];
        if ts.iter().any(|&t| touched[t]) {
            continue;
        }
        let mid = Point3::from((m.vertices[a].coords + m.vertices[b].coords) * 0.5);
        m.vertices.push(mid);
        let v = m.vertices.len() - 1;
        ends.push((a, b));
        split.insert((a, b), v);
        for &t in ts {
            touched[t] = true;
            let tet = m.tets[t];
            let mut one = tet;
            let mut two = tet;
            for k in 0..4 {
                if tet[k] == b {
                    one[k] = v;
                }
                if tet[k] == a {
                    two[k] = v;
                }
            }
            m.tets[t] = one;
            new_tets.push((t, two));
        }
    }
    for (t, tet) in new_tets {
        m.tets.push(tet);
        if !m.regions.is_empty() {
            let r = m.regions[t];
            m.regions.push(r);
        }
    }
    split
}

/// Labelled faces on a split edge: in two, both with the face's label.
fn split_labelled_faces(m: &mut TetMesh, split: &HashMap<(usize, usize), usize>) {
    let mut faces = Vec::with_capacity(m.faces.len());
    let mut patches = Vec::with_capacity(m.faces.len());
    for (f, &p) in m.faces.iter().zip(&m.face_patches) {
        let mut done = false;
        for i in 0..3 {
            let (a, b) = (f[i], f[(i + 1) % 3]);
            if let Some(&v) = split.get(&(a.min(b), a.max(b))) {
                let c = f[(i + 2) % 3];
                faces.push([a, v, c]);
                faces.push([v, b, c]);
                patches.push(p);
                patches.push(p);
                done = true;
                break;
            }
        }
        if !done {
            faces.push(*f);
            patches.push(p);
        }
    }
    m.faces = faces;
    m.face_patches = patches;
}

/// Floating-point point data: each new vertex the mean of its edge's ends
/// (in creation order, so an end may itself be new); other point data are
/// dropped.
fn interpolate_point_data(m: &mut TetMesh, ends: &[(usize, usize)]) {
    let data = std::mem::take(&mut m.data.point);
    for a in data {
        if let super::DataValues::F64(v) = &a.values {
            let c = a.components;
            let mut w = v.clone();
            for &(p, q) in ends {
                for k in 0..c {
                    let x = 0.5 * (w[c * p + k] + w[c * q + k]);
                    w.push(x);
                }
            }
            m.data
                .set_point(super::DataArray::with_components(&a.name, c, w));
        }
    }
}
