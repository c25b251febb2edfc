//! Topology: boundary extraction, connected components, duplicate-vertex
//! merging and the watertight / manifold / orientation checks of surfaces.

use super::{face_key, TetMesh, TriMesh, TET_FACES};
use nalgebra::Point3;
use std::collections::HashMap;

/// The boundary of a tet mesh as a surface, with the maps back to the volume.
#[derive(Clone, Debug)]
pub struct Boundary {
    /// The boundary surface, outward oriented, with its own compact vertex numbering.
    pub surface: TriMesh,
    /// Volume node of each surface vertex.
    pub to_volume: Vec<usize>,
    /// The tet each surface triangle is a face of.
    pub to_tet: Vec<usize>,
}

impl Boundary {
    /// Boundary faces in volume numbering.
    pub fn volume_faces(&self) -> Vec<[usize; 3]> {
        self.surface
            .triangles
            .iter()
            .map(|t| t.map(|v| self.to_volume[v]))
            .collect()
    }

    /// The surface carrying the volume's data: each point array at the
    /// surface's vertices, each cell array at its triangles (the value of
    /// the tet each is a face of).
    pub fn surface_with_data(&self, mesh: &TetMesh) -> TriMesh {
        let mut s = self.surface.clone();
        for a in &mesh.data.point {
            s.data.set_point(a.gather(&self.to_volume));
        }
        for a in &mesh.data.cell {
            s.data.set_cell(a.gather(&self.to_tet));
        }
        s
    }
}

impl Boundary {
    /// The part of the boundary made of the faces `keep` accepts (by
    /// boundary face index), with its own compact numbering (vertices in
    /// order of first use) and the volume node of each vertex; the patch
    /// labels come along.
    pub fn sub_surface(&self, keep: impl Fn(usize) -> bool) -> SubSurface {
        let s = &self.surface;
        let kept: Vec<usize> = (0..s.triangles.len()).filter(|&t| keep(t)).collect();
        let mut local = vec![usize::MAX; s.vertices.len()];
        let mut to_volume = Vec::new();
        let triangles = kept
            .iter()
            .map(|&t| {
                s.triangles[t].map(|v| {
                    if local[v] == usize::MAX {
                        local[v] = to_volume.len();
                        to_volume.push(v);
                    }
                    local[v]
                })
            })
            .collect();
        let mut surface = TriMesh::new(
            to_volume.iter().map(|&v| s.vertices[v]).collect(),
            triangles,
        );
        if s.patches.len() == s.triangles.len() {
            surface.patches = kept.iter().map(|&t| s.patches[t]).collect();
        }
        let to_volume = to_volume.iter().map(|&v| self.to_volume[v]).collect();
        SubSurface {
            surface,
            to_volume,
            to_tet: kept.iter().map(|&t| self.to_tet[t]).collect(),
        }
    }

    /// The boundary faces labelled `patch`, as a [`SubSurface`].
    pub fn patch(&self, patch: i32) -> SubSurface {
        self.sub_surface(|t| self.surface.patches.get(t) == Some(&patch))
    }
}

/// A part of a tet mesh's boundary as a surface of its own.
#[derive(Clone, Debug)]
pub struct SubSurface {
    /// Outward, compact numbering, patch labels of the faces kept.
    pub surface: TriMesh,
    /// Volume node of each surface vertex.
    pub to_volume: Vec<usize>,
    /// The tet each surface triangle is a face of.
    pub to_tet: Vec<usize>,
}

/// Label every boundary face (outward, as [`boundary_faces`] gives them)
/// with `label(corners)`, replacing the mesh's labelled faces.
pub fn label_boundary(mesh: &mut TetMesh, label: impl Fn(&[Point3<f64>; 3]) -> i32) {
    let faces = boundary_triangles(mesh);
    mesh.face_patches = faces
        .iter()
        .map(|f| label(&f.map(|v| mesh.vertices[v])))
        .collect();
    mesh.faces = faces;
}

/// A face that belongs to exactly one tet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundaryFace {
    /// Its nodes in volume numbering, oriented outward (for a positively
    /// oriented tet).
    pub nodes: [usize; 3],
    /// The tet it belongs to …
    pub tet: usize,
    /// … and its local face index there (0..4, see [`TET_FACES`]).
    pub local: usize,
}

/// The faces that belong to exactly one tet, ordered by their tet and
/// local face (so the order does not depend on the sort of keys).
pub fn boundary_faces(mesh: &TetMesh) -> Vec<BoundaryFace> {
    let mut keys: Vec<([usize; 3], u32, u8)> = Vec::with_capacity(mesh.tets.len() * 4);
    for (t, tet) in mesh.tets.iter().enumerate() {
        for (f, lf) in TET_FACES.iter().enumerate() {
            keys.push((face_key(lf.map(|i| tet[i])), t as u32, f as u8));
        }
    }
    keys.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < keys.len() {
        let mut j = i + 1;
        while j < keys.len() && keys[j].0 == keys[i].0 {
            j += 1;
        }
        if j - i == 1 {
            let (_, t, f) = keys[i];
            let (tet, local) = (t as usize, f as usize);
            out.push(BoundaryFace {
                nodes: TET_FACES[local].map(|k| mesh.tets[tet][k]),
                tet,
                local,
            });
        }
        i = j;
    }
    out.sort_unstable_by_key(|b| (b.tet, b.local));
    out
}

/// The nodes of every boundary face (outward, volume numbering), in the
/// order of [`boundary_faces`].
pub fn boundary_triangles(mesh: &TetMesh) -> Vec<[usize; 3]> {
    boundary_faces(mesh).into_iter().map(|f| f.nodes).collect()
}

/// The patch label of each of `faces` (any vertex order) among the mesh's
/// labelled faces; None where a face is not labelled.
pub fn face_labels(mesh: &TetMesh, faces: &[[usize; 3]]) -> Vec<Option<i32>> {
    if mesh.faces.is_empty() {
        return vec![None; faces.len()];
    }
    let label: HashMap<[usize; 3], i32> = mesh
        .faces
        .iter()
        .zip(&mesh.face_patches)
        .map(|(f, &p)| (face_key(*f), p))
        .collect();
    faces
        .iter()
        .map(|f| label.get(&face_key(*f)).copied())
        .collect()
}

/// Extract the boundary surface of a tet mesh. Labelled faces of the mesh
/// (`mesh.faces`) give the patch of each boundary face they coincide with;
/// other boundary faces get patch -1.
pub fn extract_boundary(mesh: &TetMesh) -> Boundary {
    let faces = boundary_faces(mesh);
    let mut local = vec![usize::MAX; mesh.vertices.len()];
    let mut to_volume = Vec::new();
    let mut triangles = Vec::with_capacity(faces.len());
    for f in &faces {
        triangles.push(f.nodes.map(|v| {
            if local[v] == usize::MAX {
                local[v] = to_volume.len();
                to_volume.push(v);
            }
            local[v]
        }));
    }
    let vertices = to_volume.iter().map(|&v| mesh.vertices[v]).collect();
    let mut surface = TriMesh::new(vertices, triangles);
    if !mesh.faces.is_empty() {
        let nodes: Vec<[usize; 3]> = faces.iter().map(|f| f.nodes).collect();
        surface.patches = face_labels(mesh, &nodes)
            .into_iter()
            .map(|p| p.unwrap_or(-1))
            .collect();
    }
    let to_tet = faces.iter().map(|f| f.tet).collect();
    Boundary {
        surface,
        to_volume,
        to_tet,
    }
}

/// Union–find with path halving.
struct UnionFind(Vec<usize>);

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind((0..n).collect())
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[ra.max(rb)] = ra.min(rb);
        }
    }
}

/// Connected components of cells sharing vertices: returns (component of each
/// cell, number of components). Components are numbered by their first cell.
fn cell_components<const N: usize>(cells: &[[usize; N]], nverts: usize) -> (Vec<usize>, usize) {
    let mut uf = UnionFind::new(nverts);
    for c in cells {
        for k in 1..N {
            uf.union(c[0], c[k]);
        }
    }
    let mut id = HashMap::new();
    let comp: Vec<usize> = cells
        .iter()
        .map(|c| {
            let r = uf.find(c[0]);
            let next = id.len();
            *id.entry(r).or_insert(next)
        })
        .collect();
    (comp, id.len())
}

/// Connected components of a surface (triangles sharing a vertex).
pub fn surface_components(mesh: &TriMesh) -> (Vec<usize>, usize) {
    cell_components(&mesh.triangles, mesh.vertices.len())
}

/// Connected components of a tet mesh (tets sharing a vertex).
pub fn tet_components(mesh: &TetMesh) -> (Vec<usize>, usize) {
    cell_components(&mesh.tets, mesh.vertices.len())
}

/// No vertex is shared by two triangle corners: an STL triangle soup.
pub fn is_soup(mesh: &TriMesh) -> bool {
    let mut used = vec![false; mesh.vertices.len()];
    mesh.triangles
        .iter()
        .flatten()
        .all(|&v| !std::mem::replace(&mut used[v], true))
}

/// Join a triangle soup's equal corners (what connectivity needs: a
/// Laplacian, a curvature, a section); a mesh whose triangles already
/// share vertices is kept as it is, since coincident vertices there can be
/// a slit on purpose (an opened oral fissure's two lips). Returns the
/// number of vertices removed.
pub fn merge_soup(mesh: &mut TriMesh) -> usize {
    match is_soup(mesh) {
        true => merge_duplicate_vertices(mesh, 0.0),
        false => 0,
    }
}

/// The surface with its slits closed: coincident vertices merged, then the
/// triangles that come in pairs on the same three vertices (a slit's two
/// sheets, an opened fissure's lips at rest) left out, so the surface is
/// what a scan of it closed would see. Patches and data are dropped; the
/// vertices keep their indices' order (merged ones removed).
pub fn close_slits(mesh: &TriMesh) -> TriMesh {
    let mut m = TriMesh::new(mesh.vertices.clone(), mesh.triangles.clone());
    merge_duplicate_vertices(&mut m, 0.0);
    let key = |t: &[usize; 3]| {
        let mut k = *t;
        k.sort_unstable();
        k
    };
    let mut count: HashMap<[usize; 3], usize> = HashMap::with_capacity(m.triangles.len());
    for t in &m.triangles {
        *count.entry(key(t)).or_default() += 1;
    }
    m.triangles.retain(|t| count[&key(t)] == 1);
    m
}

/// Merge vertices closer than `tol` (exactly equal ones when `tol == 0`), as
/// needed for STL triangle soups. Triangles that collapse are dropped.
/// Returns the number of vertices removed.
pub fn merge_duplicate_vertices(mesh: &mut TriMesh, tol: f64) -> usize {
    let n = mesh.vertices.len();
    let mut remap = vec![0usize; n];
    let mut kept: Vec<Point3<f64>> = Vec::with_capacity(n);
    if tol <= 0.0 {
        let mut seen: HashMap<[u64; 3], usize> = HashMap::with_capacity(n);
        for (i, p) in mesh.vertices.iter().enumerate() {
            // +0.0 and -0.0 are the same point.
            let key = [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
            remap[i] = *seen.entry(key).or_insert_with(|| {
                kept.push(*p);
                kept.len() - 1
            });
        }
    } else {
        let cell = |p: &Point3<f64>| [p.x, p.y, p.z].map(|c| (c / tol).floor() as i64);
        let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (i, p) in mesh.vertices.iter().enumerate() {
            let c = cell(p);
            let mut found = None;
            'search: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                            for &k in list {
                                if (kept[k] - p).norm() <= tol {
                                    found = Some(k);
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            remap[i] = match found {
                Some(k) => k,
                None => {
                    kept.push(*p);
                    grid.entry(c).or_default().push(kept.len() - 1);
                    kept.len() - 1
                }
            };
        }
    }
    let removed = n - kept.len();
    let mut patches = Vec::new();
    let mut tris = Vec::with_capacity(mesh.triangles.len());
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let m = tri.map(|v| remap[v]);
        if m[0] != m[1] && m[1] != m[2] && m[0] != m[2] {
            tris.push(m);
            if let Some(&p) = mesh.patches.get(t) {
                patches.push(p);
            }
        }
    }
    mesh.vertices = kept;
    mesh.triangles = tris;
    mesh.patches = patches;
    // Per-vertex and per-cell data no longer match the new numbering.
    mesh.data = Default::default();
    removed
}

/// Edge-based surface checks.
#[derive(Clone, Debug, serde::Serialize, PartialEq)]
pub struct SurfaceTopology {
    /// Edges used by one triangle only (holes).
    pub boundary_edges: usize,
    /// Edges used by three or more triangles.
    pub non_manifold_edges: usize,
    /// Manifold edges whose two triangles traverse them in the same direction.
    pub inconsistently_oriented_edges: usize,
    /// Vertices whose incident triangles do not form a single fan.
    pub non_manifold_vertices: usize,
    /// Every edge shared by exactly two triangles.
    pub watertight: bool,
    /// No non-manifold edge or vertex.
    pub manifold: bool,
    /// All manifold edges consistently oriented.
    pub oriented: bool,
    /// Euler characteristic V − E + F (over referenced vertices).
    pub euler_characteristic: i64,
}

pub fn surface_topology(mesh: &TriMesh) -> SurfaceTopology {
    // directed edge (min,max) -> (count forward, count backward)
    let mut edges: HashMap<(usize, usize), (u32, u32)> =
        HashMap::with_capacity(mesh.triangles.len() * 2);
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let e = edges.entry((a.min(b), a.max(b))).or_default();
            if a < b {
                e.0 += 1
            } else {
                e.1 += 1
            }
        }
    }
    let mut boundary = 0;
    let mut nonman = 0;
    let mut bad_orient = 0;
    for &(f, b) in edges.values() {
        match f + b {
            1 => boundary += 1,
            2 => {
                if f != 1 {
                    bad_orient += 1
                }
            }
            _ => nonman += 1,
        }
    }
    let nm_vertices = non_manifold_vertices(mesh);
    let mut used = vec![false; mesh.vertices.len()];
    for t in &mesh.triangles {
        for &v in t {
            used[v] = true;
        }
    }
    let v = used.iter().filter(|&&u| u).count() as i64;
    SurfaceTopology {
        boundary_edges: boundary,
        non_manifold_edges: nonman,
        inconsistently_oriented_edges: bad_orient,
        non_manifold_vertices: nm_vertices,
        watertight: boundary == 0 && nonman == 0,
        manifold: nonman == 0 && nm_vertices == 0,
        oriented: bad_orient == 0,
        euler_characteristic: v - edges.len() as i64 + mesh.triangles.len() as i64,
    }
}

/// Count vertices whose incident triangles split into more than one fan
/// (connected through shared edges around the vertex).
fn non_manifold_vertices(mesh: &TriMesh) -> usize {
    let mut incident: Vec<Vec<usize>> = vec![Vec::new(); mesh.vertices.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &v in tri {
            incident[v].push(t);
        }
    }
    let mut count = 0;
    for (v, tris) in incident.iter().enumerate() {
        if tris.len() < 2 {
            continue;
        }
        // Union the incident triangles that share an edge through v.
        let m = tris.len();
        let mut uf = UnionFind::new(m);
        let others = |t: usize| {
            let tri = mesh.triangles[t];
            let mut o = [0; 2];
            let mut k = 0;
            for &w in &tri {
                if w != v && k < 2 {
                    o[k] = w;
                    k += 1;
                }
            }
            o
        };
        for i in 0..m {
            let oi = others(tris[i]);
            for j in i + 1..m {
                let oj = others(tris[j]);
                if oi.iter().any(|w| oj.contains(w)) {
                    uf.union(i, j);
                }
            }
        }
        let r0 = uf.find(0);
        if (1..m).any(|i| uf.find(i) != r0) {
            count += 1;
        }
    }
    count
}

/// Renumber the vertices of `cells` in order of first use; returns the
/// old→new map (usize::MAX for unused vertices) and the new→old list.
fn renumber_by_first_use<const N: usize>(
    cells: &mut [[usize; N]],
    n_vertices: usize,
) -> (Vec<usize>, Vec<usize>) {
    let mut map = vec![usize::MAX; n_vertices];
    let mut old = Vec::new();
    for c in cells.iter_mut() {
        for v in c.iter_mut() {
            if map[*v] == usize::MAX {
                map[*v] = old.len();
                old.push(*v);
            }
            *v = map[*v];
        }
    }
    (map, old)
}

/// Drop vertices no triangle references, carrying the point data along;
/// returns the old→new map (usize::MAX for dropped vertices).
pub fn remove_unreferenced_vertices(mesh: &mut TriMesh) -> Vec<usize> {
    let (map, old) = renumber_by_first_use(&mut mesh.triangles, mesh.vertices.len());
    mesh.vertices = old.iter().map(|&i| mesh.vertices[i]).collect();
    for a in &mut mesh.data.point {
        *a = a.gather(&old);
    }
    map
}

/// Drop vertices no tet references, renumbering tets, labelled faces and
/// point data; returns the old→new map (usize::MAX for dropped vertices).
pub fn remove_unreferenced_tet_vertices(mesh: &mut TetMesh) -> Vec<usize> {
    let (map, old) = renumber_by_first_use(&mut mesh.tets, mesh.vertices.len());
    for f in &mut mesh.faces {
        for v in f.iter_mut() {
            *v = map[*v];
        }
    }
    mesh.vertices = old.iter().map(|&i| mesh.vertices[i]).collect();
    for a in &mut mesh.data.point {
        *a = a.gather(&old);
    }
    map
}

/// The neighbours of each vertex of a triangle surface: for every triangle
/// corner, the next vertex of that triangle (on a closed manifold surface,
/// each neighbour once).
pub fn vertex_neighbours(n: usize, triangles: &[[usize; 3]]) -> Vec<Vec<usize>> {
    let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in triangles {
        for k in 0..3 {
            nbrs[t[k]].push(t[(k + 1) % 3]);
        }
    }
    nbrs
}

/// The neighbours of each vertex through the surface's edges, in either
/// direction (a boundary vertex's too), sorted, each once.
pub fn edge_neighbours(n: usize, triangles: &[[usize; 3]]) -> Vec<Vec<usize>> {
    let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            nbrs[a].push(b);
            nbrs[b].push(a);
        }
    }
    for v in &mut nbrs {
        v.sort_unstable();
        v.dedup();
    }
    nbrs
}

/// The boundary loops of a triangle surface (its holes), each a cycle of
/// vertices in the direction opposite to the edges' triangles, so that a
/// triangle (loop[i], loop[i + 1], x) continues the surface's orientation.
/// A vertex where several loops meet starts one loop per pair of its
/// boundary edges. Also returns, per loop, the triangle's third vertex
/// across each rim edge (loop[i], loop[i + 1]); and the boundary edges that
/// close no loop (where the orientation is inconsistent).
#[derive(Clone, Debug, Default)]
pub struct BoundaryLoops {
    pub loops: Vec<Vec<usize>>,
    pub across: Vec<Vec<usize>>,
    pub unclosed_edges: usize,
}

pub fn boundary_loops(triangles: &[[usize; 3]]) -> BoundaryLoops {
    // Directed edge → third vertex of its triangle; an edge is on the
    // boundary when its reverse is used by no triangle and it is used once.
    let mut directed: HashMap<(usize, usize), (usize, u32)> =
        HashMap::with_capacity(triangles.len() * 3);
    for t in triangles {
        for k in 0..3 {
            let e = directed
                .entry((t[k], t[(k + 1) % 3]))
                .or_insert((t[(k + 2) % 3], 0));
            e.1 += 1;
        }
    }
    // Hole direction: b → a for a triangle's boundary edge a → b.
    let mut out: std::collections::BTreeMap<usize, Vec<(usize, usize)>> = Default::default();
    for (&(a, b), &(c, count)) in &directed {
        if count == 1 && !directed.contains_key(&(b, a)) {
            out.entry(b).or_default().push((a, c));
        }
    }
    for v in out.values_mut() {
        v.sort_unstable();
    }
    let mut result = BoundaryLoops::default();
    let starts: Vec<usize> = out.keys().copied().collect();
    for start in starts {
        while out.get(&start).is_some_and(|v| !v.is_empty()) {
            // Walk from `start`, cutting off a loop whenever the walk comes
            // back to a vertex already on it.
            let mut path = vec![start];
            let mut across: Vec<usize> = Vec::new();
            let mut at: HashMap<usize, usize> = HashMap::from([(start, 0)]);
            loop {
                let cur = *path.last().unwrap();
                let Some((next, c)) = out
                    .get_mut(&cur)
                    .and_then(|v| (!v.is_empty()).then(|| v.remove(0)))
                else {
                    result.unclosed_edges += path.len() - 1;
                    break;
                };
                across.push(c);
                if let Some(&i) = at.get(&next) {
                    let cycle: Vec<usize> = path.drain(i..).collect();
                    let cycle_across: Vec<usize> = across.drain(i..).collect();
                    for v in &cycle[1..] {
                        at.remove(v);
                    }
                    path.push(next);
                    result.loops.push(cycle);
                    result.across.push(cycle_across);
                    if path.len() == 1 {
                        break;
                    }
                } else {
                    at.insert(next, path.len());
                    path.push(next);
                }
            }
        }
    }
    result
}
