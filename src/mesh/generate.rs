//! Mesh generators needing no external tool: structured boxes, icospheres,
//! and layered prism meshes between two corresponding surfaces (spherical
//! shells for the Lamé test and sphere wrapping; soft-tissue masks between a
//! skull and its normal offset).

use super::{quality, TetMesh, TriMesh};
use nalgebra::{Point3, Vector3};
use std::collections::HashMap;

/// A box [lo, hi] split into n[0] × n[1] × n[2] cubes, each cut into six tets
/// sharing the main diagonal (Kuhn triangulation, conforming across cubes).
pub fn box_tets(lo: Point3<f64>, hi: Point3<f64>, n: [usize; 3]) -> TetMesh {
    let [nx, ny, nz] = n.map(|k| k.max(1));
    let id = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
    let mut vertices = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                vertices.push(Point3::new(
                    lo.x + (hi.x - lo.x) * i as f64 / nx as f64,
                    lo.y + (hi.y - lo.y) * j as f64 / ny as f64,
                    lo.z + (hi.z - lo.z) * k as f64 / nz as f64,
                ));
            }
        }
    }
    // The six monotone paths from corner 000 to 111 (each a permutation of axes).
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut tets = Vec::with_capacity(6 * nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                for p in PERMS {
                    let mut c = [i, j, k];
                    let mut tet = [id(c[0], c[1], c[2]); 4];
                    for (s, &axis) in p.iter().enumerate() {
                        c[axis] += 1;
                        tet[s + 1] = id(c[0], c[1], c[2]);
                    }
                    tets.push(tet);
                }
            }
        }
    }
    let mut mesh = TetMesh::new(vertices, tets);
    quality::orient_tets_positive(&mut mesh);
    mesh
}

/// Unit icosphere: an icosahedron subdivided `level` times, projected on the
/// unit sphere; outward oriented. 10·4^level + 2 vertices.
pub fn icosphere(level: usize) -> TriMesh {
    let (v, levels) = icosphere_levels(level);
    let f = levels.into_iter().next_back().expect("level 0 exists");
    let mut m = TriMesh::new(v, f);
    if m.signed_volume() < 0.0 {
        m.flip();
    }
    m
}

/// The icosphere hierarchy: the vertices of the finest level (those of level
/// k are the first ones, so every level shares the numbering) and the
/// outward-oriented triangles of levels 0..=level. Triangle i = [a, b, c] of
/// level k has children 4i..4i+4 of level k+1: [a, ab, ca], [b, bc, ab],
/// [c, ca, bc], [ab, bc, ca] (ab the vertex at the middle of edge ab).
pub fn icosphere_levels(level: usize) -> (Vec<Point3<f64>>, Vec<Vec<[usize; 3]>>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Point3<f64>> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|c| Point3::from(Vector3::from(*c).normalize()))
    .collect();
    let f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut levels = vec![f];
    for _ in 0..level {
        let mut mid: HashMap<(usize, usize), usize> = HashMap::new();
        let mut midpoint = |a: usize, b: usize, v: &mut Vec<Point3<f64>>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let m = (v[a].coords + v[b].coords).normalize();
                v.push(Point3::from(m));
                v.len() - 1
            })
        };
        let f = levels.last().expect("level 0");
        let mut nf = Vec::with_capacity(f.len() * 4);
        for &[a, b, c] in f {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            nf.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        levels.push(nf);
    }
    (v, levels)
}

/// A tet mesh of the inside of a surface that is star-shaped about `center`
/// and has the connectivity of `icosphere(level)` (`surface[i]` lies near
/// the direction of icosphere vertex i; the inner shells follow the
/// directions of the surface's own vertices). Its boundary is that surface, node for
/// node (nodes 0..surface.len() are the surface's vertices).
///
/// Going inwards, each shell halves the resolution: the cell between a
/// triangle of level k−1 and its four children of level k is cut into 7 tets
/// (a corner tet at each corner and an octahedron in the middle), and the
/// side faces, a quad with a vertex at the middle of its top edge, are cut
/// the same way from both sides, so the cells conform. Shell k sits at
/// λ_k·(w_k·S(u) + (1 − w_k)·ρ·u), λ falling by about one edge length per
/// shell and w from 1 (the surface) to 0 (a sphere of radius λ_0·ρ, ρ the
/// smallest radius of the surface), so the deep shells are round; the
/// icosahedron at the centre is a fan of 20 near-regular tets.
pub fn star_volume(surface: &[Point3<f64>], level: usize, center: Point3<f64>) -> TetMesh {
    let (dirs, levels) = icosphere_levels(level);
    assert_eq!(
        surface.len(),
        dirs.len(),
        "surface must have the icosphere's vertices"
    );
    let rho = surface
        .iter()
        .map(|p| (p - center).norm())
        .fold(f64::INFINITY, f64::min);
    // λ per shell (index = level), from the surface inwards.
    let mut lambda = vec![1.0; level + 1];
    for k in (1..=level).rev() {
        let edge = 1.05 / (1u64 << k) as f64;
        lambda[k - 1] = lambda[k] * (1.0 - 0.9 * edge).max(0.3);
    }
    let l0 = lambda[0];
    let mut vertices: Vec<Point3<f64>> = surface.to_vec();
    // node[k][i]: the node of icosphere vertex i (< its count at level k) on shell k.
    let count = |k: usize| 10 * (1usize << (2 * k)) + 2;
    let mut node: Vec<Vec<usize>> = vec![Vec::new(); level + 1];
    node[level] = (0..surface.len()).collect();
    for k in (0..level).rev() {
        let w = if level == 0 {
            1.0
        } else {
            ((lambda[k] - l0) / (1.0 - l0)).powi(2)
        };
        node[k] = (0..count(k))
            .map(|i| {
                let s = surface[i] - center;
                let p = center + (s * w + s.normalize() * rho * (1.0 - w)) * lambda[k];
                vertices.push(p);
                vertices.len() - 1
            })
            .collect();
    }
    let mut tets = Vec::new();
    for k in 1..=level {
        let (bottom, top) = (&node[k - 1], &node[k]);
        let children = &levels[k];
        for (i, tri) in levels[k - 1].iter().enumerate() {
            let mids = child_midpoints(children, i);
            tets.extend_from_slice(&transition_tets(
                tri.map(|v| bottom[v]),
                tri.map(|v| top[v]),
                mids.map(|v| top[v]),
            ));
        }
    }
    let centre = vertices.len();
    vertices.push(center);
    for &[a, b, c] in &levels[0] {
        tets.push([centre, node[0][a], node[0][b], node[0][c]]);
    }
    // Orient by construction: each tet as it is on the unit sphere's shells
    // (where the construction is sound), so that a fold in the real geometry
    // shows up as an inverted tet instead of being hidden.
    let mut reference: Vec<Point3<f64>> = dirs.clone();
    for k in (0..level).rev() {
        reference.extend(
            dirs[..count(k)]
                .iter()
                .map(|d| Point3::from(d.coords * lambda[k])),
        );
    }
    reference.push(Point3::origin());
    for t in &mut tets {
        let [a, b, c, d] = t.map(|v| reference[v]);
        if quality::tet_signed_volume(&a, &b, &c, &d) < 0.0 {
            t.swap(0, 1);
        }
    }
    TetMesh::new(vertices, tets)
}

/// Tets filling the space between two surfaces with the same connectivity
/// (`inner.vertices[i]` corresponds to `outer.vertices[i]`), in `layers`
/// layers; vertex `i` of layer `l` is at `inner + (outer − inner)·s_l`, with
/// `s` given by `spacing` (len layers + 1, from 0 to 1). Each prism is cut
/// into three tets by the rule "diagonal from the lower-numbered vertex", which
/// makes neighbouring prisms conform. Vertex numbering: layer-major, so node
/// `l·n + i` is vertex i on layer l (layer 0 = inner).
pub fn layered_prisms(
    inner: &[Point3<f64>],
    outer: &[Point3<f64>],
    triangles: &[[usize; 3]],
    spacing: &[f64],
) -> TetMesh {
    layered_prisms_ordered(inner, outer, triangles, spacing, None)
}

/// [`layered_prisms`] with the split rule taken from a vertex order: each quad
/// side's diagonal runs from the bottom of the vertex that comes first to the
/// top of the other. Any strict order gives a conforming mesh; ordering by a
/// `key` (ties by index) lets the caller pick short diagonals: where the
/// prisms are sheared along the surface gradient of the key, ordering by
/// decreasing key makes every diagonal the shorter one (to first order). For
/// radial prisms the shear follows the surface gradient of |x|, so the key is |x|.
pub fn layered_prisms_ordered(
    inner: &[Point3<f64>],
    outer: &[Point3<f64>],
    triangles: &[[usize; 3]],
    spacing: &[f64],
    key: Option<&[f64]>,
) -> TetMesh {
    assert_eq!(inner.len(), outer.len());
    let n = inner.len();
    let mut vertices = Vec::with_capacity(n * spacing.len());
    for &s in spacing {
        for i in 0..n {
            vertices.push(inner[i] + (outer[i] - inner[i]) * s);
        }
    }
    prisms_on_layers(vertices, n, triangles, key)
}

/// The prism columns over `triangles` through given layers of nodes:
/// `vertices` holds `layers + 1` layers of `n` nodes each, layer-major
/// (node `l·n + i` is vertex i on layer l, layer 0 the bottom). The split
/// rule is that of [`layered_prisms_ordered`]. Tets are oriented by
/// construction, not one by one: with the triangles oriented towards the
/// top layer every tet of a sound mesh is positive, and a folded column
/// shows up as inverted tets instead of being hidden (triangles oriented the
/// other way are handled: the whole mesh is flipped when its volume is
/// negative).
pub fn prisms_on_layers(
    vertices: Vec<Point3<f64>>,
    n: usize,
    triangles: &[[usize; 3]],
    key: Option<&[f64]>,
) -> TetMesh {
    assert!(n > 0 && vertices.len().is_multiple_of(n) && vertices.len() >= 2 * n);
    let layers = vertices.len() / n - 1;
    let mut tets = Vec::with_capacity(3 * layers * triangles.len());
    for l in 0..layers {
        let (lo, hi) = (l * n, (l + 1) * n);
        for tri in triangles {
            let mut s = *tri;
            match key {
                None => s.sort_unstable(),
                Some(k) => s.sort_unstable_by(|&x, &y| k[y].total_cmp(&k[x]).then(x.cmp(&y))),
            }
            // A cyclic shift keeps the orientation, a swap reverses it.
            let even = s == *tri || s == [tri[1], tri[2], tri[0]] || s == [tri[2], tri[0], tri[1]];
            let mut cell = prism_tets(s.map(|v| lo + v), s.map(|v| hi + v));
            if !even {
                for t in &mut cell {
                    t.swap(0, 1);
                }
            }
            tets.extend_from_slice(&cell);
        }
    }
    let mut mesh = TetMesh::new(vertices, tets);
    if mesh.volume() < 0.0 {
        for t in &mut mesh.tets {
            t.swap(0, 1);
        }
    }
    mesh
}

/// The three tets of the prism between the bottom triangle `[v0, v1, v2]`
/// and the top `[w0, w1, w2]` above it, every diagonal of its quad sides
/// from the bottom of the vertex that comes first: positive for a right
/// prism over a counter-clockwise base.
fn prism_tets([v0, v1, v2]: [usize; 3], [w0, w1, w2]: [usize; 3]) -> [[usize; 4]; 3] {
    [[v0, v1, v2, w2], [v0, w1, v1, w2], [v0, w0, w1, w2]]
}

/// The midpoints `[ab, bc, ca]` of icosphere triangle `i` of one level,
/// read off its children on the next (`children`: that level's triangles;
/// see [`icosphere_levels`]).
fn child_midpoints(children: &[[usize; 3]], i: usize) -> [usize; 3] {
    [
        children[4 * i][1],
        children[4 * i + 1][1],
        children[4 * i][2],
    ]
}

/// The seven tets of the cell between a coarse triangle `[a, b, c]` and its
/// four children on a finer shell (corners `fine`, edge midpoints `mid` =
/// `[ab, bc, ca]`): a corner tet at each corner and the octahedron in the
/// middle cut along the diagonal from coarse `a` to fine `bc`. The quad side
/// faces, with a vertex at the middle of their fine edge, are cut the same
/// way from both sides, so neighbouring cells conform.
fn transition_tets(coarse: [usize; 3], fine: [usize; 3], mid: [usize; 3]) -> [[usize; 4]; 7] {
    let ([ba, bb, bc], [ta, tb, tc], [mab, mbc, mca]) = (coarse, fine, mid);
    [
        [ba, ta, mab, mca],
        [bb, tb, mbc, mab],
        [bc, tc, mca, mbc],
        [ba, mbc, bb, mab],
        [ba, mbc, mab, mca],
        [ba, mbc, mca, bc],
        [ba, mbc, bc, bb],
    ]
}

/// A spherical shell r ≤ |x − c| ≤ R: an icosphere of the given level,
/// `layers` radial layers graded geometrically (radii r·q^l) so that
/// elements stay close to isotropic.
pub fn spherical_shell(
    center: Point3<f64>,
    r: f64,
    big_r: f64,
    level: usize,
    layers: usize,
) -> TetMesh {
    let q = (big_r / r).powf(1.0 / layers as f64);
    let radii: Vec<f64> = (0..=layers).map(|l| r * q.powi(l as i32)).collect();
    spherical_shell_with_radii(center, level, &radii)
}

/// A spherical shell whose layer boundaries are the given increasing radii.
pub fn spherical_shell_with_radii(center: Point3<f64>, level: usize, radii: &[f64]) -> TetMesh {
    let s = icosphere(level);
    let (r, big_r) = (radii[0], radii[radii.len() - 1]);
    let inner: Vec<_> = s.vertices.iter().map(|p| center + p.coords * r).collect();
    let outer: Vec<_> = s
        .vertices
        .iter()
        .map(|p| center + p.coords * big_r)
        .collect();
    let spacing: Vec<f64> = radii.iter().map(|&x| (x - r) / (big_r - r)).collect();
    layered_prisms(&inner, &outer, &s.triangles, &spacing)
}

/// A [`graded_shell`]: its tets and where each node sits.
pub struct GradedShell {
    pub mesh: TetMesh,
    /// For node v: the shell it lies on (0 = the inner sphere) …
    pub shell: Vec<usize>,
    /// … and its icosphere vertex (its column: the nodes of every shell with
    /// the same vertex lie on one ray from the centre).
    pub column: Vec<usize>,
    /// Radius of each shell.
    pub radii: Vec<f64>,
    /// Icosphere level of each shell.
    pub levels: Vec<usize>,
    /// First node of each shell (shell j holds vertices 0..count of its level).
    pub offsets: Vec<usize>,
}

/// The natural thickness of a [`graded_shell`], relative to its inner
/// radius: every layer as thick as its triangles are wide (half that for
/// the first); `big_r = r·(1 + this)` gives the best elements.
pub fn graded_shell_thickness(level: usize, coarsenings: usize) -> f64 {
    (2.0f64.powi(coarsenings as i32 + 1) - 2.5) * 1.05 / (1u64 << level) as f64
}

/// A spherical shell graded outwards: fine (icosphere `level`) on its inner
/// sphere, coarser outwards. From the inner sphere: one prism layer at
/// `level`, half an edge thick; then `coarsenings` times a transition layer
/// halving the resolution (7 tets per coarse triangle and its 4 children,
/// as in [`star_volume`]) followed, except after the last, by a prism layer
/// at the coarser level, each layer about as thick as its triangles are wide;
/// the thicknesses are scaled so that the outer radius is `big_r`. Elements
/// stay near isotropic, and the node count is about twice the inner
/// sphere's (the outer layers are coarse).
pub fn graded_shell(
    center: Point3<f64>,
    r: f64,
    big_r: f64,
    level: usize,
    coarsenings: usize,
) -> GradedShell {
    assert!(big_r > r && r > 0.0 && coarsenings <= level);
    let (dirs, tri_levels) = icosphere_levels(level);
    let edge = |k: usize| 1.05 / (1u64 << k) as f64;
    // Shells: (level, thickness of the layer below it).
    let mut shells = vec![(level, 0.0), (level, 0.5 * edge(level))];
    for m in 1..=coarsenings {
        shells.push((level - m, edge(level - m + 1)));
        if m < coarsenings {
            shells.push((level - m, edge(level - m)));
        }
    }
    let total: f64 = shells.iter().map(|s| s.1).sum();
    let mut radii = Vec::with_capacity(shells.len());
    let mut acc = r;
    for s in &shells {
        acc += s.1 / total * (big_r - r);
        radii.push(acc);
    }
    let count = |k: usize| 10 * (1usize << (2 * k)) + 2;
    let (mut vertices, mut shell, mut column, mut offsets) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut reference = Vec::new();
    for (j, &(k, _)) in shells.iter().enumerate() {
        offsets.push(vertices.len());
        for (i, d) in dirs[..count(k)].iter().enumerate() {
            vertices.push(center + d.coords * radii[j]);
            reference.push(Point3::from(d.coords * radii[j] / r));
            shell.push(j);
            column.push(i);
        }
    }
    let mut tets = Vec::new();
    for j in 1..shells.len() {
        let (lo, hi) = (offsets[j - 1], offsets[j]);
        let (k_lo, k_hi) = (shells[j - 1].0, shells[j].0);
        if k_lo == k_hi {
            for tri in &tri_levels[k_lo] {
                let s = super::face_key(*tri);
                tets.extend_from_slice(&prism_tets(s.map(|v| lo + v), s.map(|v| hi + v)));
            }
        } else {
            // Fine shell `lo` (level k_lo), coarse shell `hi` (k_lo − 1).
            let children = &tri_levels[k_lo];
            for (i, tri) in tri_levels[k_hi].iter().enumerate() {
                let mids = child_midpoints(children, i);
                tets.extend_from_slice(&transition_tets(
                    tri.map(|v| hi + v),
                    tri.map(|v| lo + v),
                    mids.map(|v| lo + v),
                ));
            }
        }
    }
    // Oriented by construction (on the unit-scaled reference shells).
    for t in &mut tets {
        let [a, b, c, d] = t.map(|v| reference[v]);
        if quality::tet_signed_volume(&a, &b, &c, &d) < 0.0 {
            t.swap(0, 1);
        }
    }
    GradedShell {
        mesh: TetMesh::new(vertices, tets),
        shell,
        column,
        radii,
        levels: shells.iter().map(|s| s.0).collect(),
        offsets,
    }
}
