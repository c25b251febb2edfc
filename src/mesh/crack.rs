//! Opening a crack (a slit) in a tet mesh along a set of interior faces:
//! the oral fissure between fused lips, a cut through the tissue. Each node
//! of the cut is split into one copy per group of its tets that stay joined
//! through faces not in the cut; so nodes inside the cut get two copies (one
//! per side), and nodes on the cut's front (where it ends inside the
//! tissue) keep one, since their tets stay joined around the front. Both
//! sides of every cut face become labelled boundary faces.

use super::{face_key, DataArray, TetMesh, TET_FACES};
use crate::error::{Error, Result};
use std::collections::{HashMap, HashSet};

/// A mesh with a crack opened.
#[derive(Clone, Debug)]
pub struct Opened {
    pub mesh: TetMesh,
    /// The node of the input mesh each node copies (the identity on the old nodes).
    pub parent: Vec<usize>,
    /// Number of faces of the cut that opened (each became two boundary
    /// faces; a cut face with all three nodes on the slit's front stays shut).
    pub faces: usize,
}

/// Interior faces between two tets of `side` Some(true) and Some(false)
/// (tets with `None` are not cut from anything): the faces that separate
/// the tets on one side of a surface from those on the other.
pub fn faces_between(mesh: &TetMesh, side: impl Fn(usize) -> Option<bool>) -> Vec<[usize; 3]> {
    let sides: Vec<Option<bool>> = (0..mesh.tets.len()).map(side).collect();
    let mut owner: HashMap<[usize; 3], usize> = HashMap::new();
    let mut out = Vec::new();
    for (t, tet) in mesh.tets.iter().enumerate() {
        for lf in TET_FACES {
            let k = face_key(lf.map(|i| tet[i]));
            match owner.remove(&k) {
                Some(o) => {
                    if let (Some(a), Some(b)) = (sides[o], sides[t]) {
                        if a != b {
                            out.push(k);
                        }
                    }
                }
                None => {
                    owner.insert(k, t);
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// Face → its tets, each with the face's local index there (one or two).
type FaceTets = HashMap<[usize; 3], Vec<(usize, usize)>>;

/// Open the crack along `cut` (interior faces, any vertex order); the new
/// boundary faces on both sides are labelled `patch`, outward. Point data
/// are copied to the new nodes; regions, cell data and the other labelled
/// faces are kept (on the copies their tets now use).
pub fn open(mesh: &TetMesh, cut: &[[usize; 3]], patch: i32) -> Result<Opened> {
    let face_tets = face_tets(mesh);
    let cut: HashSet<[usize; 3]> = cut.iter().map(|&f| face_key(f)).collect();
    check_interior(&cut, &face_tets)?;
    let mut split = Split {
        tets: mesh.tets.clone(),
        parent: (0..mesh.vertices.len()).collect(),
        vertices: mesh.vertices.clone(),
    };
    for (v, ts) in tets_around_cut(mesh, &cut) {
        split.node(mesh, v, &ts, &cut, &face_tets);
    }
    let (mut faces, mut face_patches) = split.relabel(mesh, &face_tets);
    let opened = split.walls(&cut, &face_tets, patch, &mut faces, &mut face_patches);
    let mut data = mesh.data.clone();
    data.point = mesh
        .data
        .point
        .iter()
        .map(|a: &DataArray| a.gather(&split.parent))
        .collect();
    Ok(Opened {
        mesh: TetMesh {
            vertices: split.vertices,
            tets: split.tets,
            regions: mesh.regions.clone(),
            faces,
            face_patches,
            data,
        },
        parent: split.parent,
        faces: opened,
    })
}

fn face_tets(mesh: &TetMesh) -> FaceTets {
    let mut face_tets: FaceTets = HashMap::new();
    for (t, tet) in mesh.tets.iter().enumerate() {
        for (f, lf) in TET_FACES.iter().enumerate() {
            face_tets
                .entry(face_key(lf.map(|i| tet[i])))
                .or_default()
                .push((t, f));
        }
    }
    face_tets
}

/// Every face of the cut is shared by two tets.
fn check_interior(cut: &HashSet<[usize; 3]>, face_tets: &FaceTets) -> Result<()> {
    for f in cut {
        match face_tets.get(f).map(Vec::len) {
            Some(2) => {}
            Some(_) => {
                return Err(Error::input(format!(
                    "cannot open a crack along face {f:?}: it is on the boundary already"
                )))
            }
            None => {
                return Err(Error::input(format!(
                    "cannot open a crack along face {f:?}: no tet has it"
                )))
            }
        }
    }
    Ok(())
}

/// The tets around each node of the cut, by increasing node.
fn tets_around_cut(mesh: &TetMesh, cut: &HashSet<[usize; 3]>) -> Vec<(usize, Vec<usize>)> {
    let mut on_cut = vec![false; mesh.vertices.len()];
    for f in cut {
        for &v in f {
            on_cut[v] = true;
        }
    }
    let mut around: HashMap<usize, Vec<usize>> = HashMap::new();
    for (t, tet) in mesh.tets.iter().enumerate() {
        for &v in tet {
            if on_cut[v] {
                around.entry(v).or_default().push(t);
            }
        }
    }
    let mut nodes: Vec<(usize, Vec<usize>)> = around.into_iter().collect();
    nodes.sort_unstable_by_key(|x| x.0);
    nodes
}

/// Union–find root with path halving.
fn find(r: &mut [usize], mut x: usize) -> usize {
    while r[x] != x {
        r[x] = r[r[x]];
        x = r[x];
    }
    x
}

/// The mesh being split: its tets (renumbered as nodes are copied), the
/// node each node copies, the positions.
struct Split {
    tets: Vec<[usize; 4]>,
    parent: Vec<usize>,
    vertices: Vec<nalgebra::Point3<f64>>,
}

impl Split {
    /// Split node `v` (tets `ts` around it): its tets are grouped by the
    /// faces holding v that are not cut; the first group keeps v, each
    /// other group gets a copy.
    fn node(
        &mut self,
        mesh: &TetMesh,
        v: usize,
        ts: &[usize],
        cut: &HashSet<[usize; 3]>,
        face_tets: &FaceTets,
    ) {
        let local: HashMap<usize, usize> = ts.iter().enumerate().map(|(i, &t)| (t, i)).collect();
        let mut root: Vec<usize> = (0..ts.len()).collect();
        for (i, &t) in ts.iter().enumerate() {
            for lf in TET_FACES {
                let f = lf.map(|k| mesh.tets[t][k]);
                if !f.contains(&v) {
                    continue;
                }
                let k = face_key(f);
                if cut.contains(&k) {
                    continue;
                }
                for &(o, _) in &face_tets[&k] {
                    if o != t {
                        let (a, b) = (find(&mut root, i), find(&mut root, local[&o]));
                        root[a] = b;
                    }
                }
            }
        }
        let mut group_node: HashMap<usize, usize> = HashMap::new();
        for (i, &t) in ts.iter().enumerate() {
            let g = find(&mut root, i);
            let id = match group_node.get(&g) {
                Some(&id) => id,
                None => {
                    let id = if group_node.is_empty() {
                        v
                    } else {
                        self.vertices.push(mesh.vertices[v]);
                        self.parent.push(v);
                        self.vertices.len() - 1
                    };
                    group_node.insert(g, id);
                    id
                }
            };
            for slot in self.tets[t].iter_mut() {
                if *slot == v {
                    *slot = id;
                }
            }
        }
    }

    /// The mesh's labelled faces on the copies their tet now uses (a face
    /// that is not a boundary face is left as it was).
    fn relabel(&self, mesh: &TetMesh, face_tets: &FaceTets) -> (Vec<[usize; 3]>, Vec<i32>) {
        let renumber = |t: usize, f: [usize; 3]| -> [usize; 3] {
            f.map(|v| {
                let k = mesh.tets[t]
                    .iter()
                    .position(|&w| w == v)
                    .expect("face of its tet");
                self.tets[t][k]
            })
        };
        let mut faces = Vec::with_capacity(mesh.faces.len());
        let mut face_patches = Vec::with_capacity(mesh.faces.len());
        for (f, &p) in mesh.faces.iter().zip(&mesh.face_patches) {
            let owner = face_tets
                .get(&face_key(*f))
                .and_then(|o| (o.len() == 1).then(|| o[0].0));
            faces.push(match owner {
                Some(t) => renumber(t, *f),
                None => *f,
            });
            face_patches.push(p);
        }
        (faces, face_patches)
    }

    /// Both walls of every cut face that opened, labelled `patch`; the
    /// number of faces opened. A cut face whose three nodes all stayed
    /// single (each on the slit's front) is not opened: its two tets still
    /// share it.
    fn walls(
        &self,
        cut: &HashSet<[usize; 3]>,
        face_tets: &FaceTets,
        patch: i32,
        faces: &mut Vec<[usize; 3]>,
        face_patches: &mut Vec<i32>,
    ) -> usize {
        let mut sorted: Vec<&[usize; 3]> = cut.iter().collect();
        sorted.sort_unstable();
        let mut opened = 0;
        for f in sorted {
            let sides: Vec<[usize; 3]> = face_tets[f]
                .iter()
                .map(|&(t, lf)| TET_FACES[lf].map(|k| self.tets[t][k]))
                .collect();
            if face_key(sides[0]) == face_key(sides[1]) {
                continue;
            }
            opened += 1;
            for w in sides {
                faces.push(w);
                face_patches.push(patch);
            }
        }
        opened
    }
}

/// For the nodes that share their position with another (the two sides of
/// an opened crack): the mean of their tets' centroids, which lies on their
/// side; every other node: its position. Geometric selections (planes,
/// boxes) tested on these points put each side of a crack where its tissue is.
pub fn side_points(mesh: &TetMesh) -> Vec<nalgebra::Point3<f64>> {
    let mut seen: HashMap<[u64; 3], usize> = HashMap::new();
    let mut twin = vec![false; mesh.vertices.len()];
    for (i, p) in mesh.vertices.iter().enumerate() {
        let k = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        if let Some(&j) = seen.get(&k) {
            twin[i] = true;
            twin[j] = true;
        } else {
            seen.insert(k, i);
        }
    }
    let mut out = mesh.vertices.clone();
    if !twin.iter().any(|&t| t) {
        return out;
    }
    let mut sum = vec![nalgebra::Vector3::zeros(); out.len()];
    let mut count = vec![0usize; out.len()];
    for tet in &mesh.tets {
        let c = tet
            .iter()
            .map(|&v| mesh.vertices[v].coords)
            .sum::<nalgebra::Vector3<f64>>()
            / 4.0;
        for &v in tet {
            if twin[v] {
                sum[v] += c;
                count[v] += 1;
            }
        }
    }
    for i in 0..out.len() {
        if twin[i] && count[i] > 0 {
            out[i] = nalgebra::Point3::from(sum[i] / count[i] as f64);
        }
    }
    out
}
