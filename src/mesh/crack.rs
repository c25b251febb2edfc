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

/// Open the crack along `cut` (interior faces, any vertex order); the new
/// boundary faces on both sides are labelled `patch`, outward. Point data
/// are copied to the new nodes; regions, cell data and the other labelled
/// faces are kept (on the copies their tets now use).
pub fn open(mesh: &TetMesh, cut: &[[usize; 3]], patch: i32) -> Result<Opened> {
    let n = mesh.vertices.len();
    // Face → its tets (one or two).
    let mut face_tets: HashMap<[usize; 3], Vec<(usize, usize)>> = HashMap::new();
    for (t, tet) in mesh.tets.iter().enumerate() {
        for (f, lf) in TET_FACES.iter().enumerate() {
            face_tets
                .entry(face_key(lf.map(|i| tet[i])))
                .or_default()
                .push((t, f));
        }
    }
    let cut: HashSet<[usize; 3]> = cut.iter().map(|&f| face_key(f)).collect();
    for f in &cut {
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
    let mut on_cut = vec![false; n];
    for f in &cut {
        for &v in f {
            on_cut[v] = true;
        }
    }
    // Tets around each cut node.
    let mut around: HashMap<usize, Vec<usize>> = HashMap::new();
    for (t, tet) in mesh.tets.iter().enumerate() {
        for &v in tet {
            if on_cut[v] {
                around.entry(v).or_default().push(t);
            }
        }
    }
    let mut tets = mesh.tets.clone();
    let mut parent: Vec<usize> = (0..n).collect();
    let mut vertices = mesh.vertices.clone();
    let mut nodes: Vec<usize> = around.keys().copied().collect();
    nodes.sort_unstable();
    for v in nodes {
        let ts = &around[&v];
        let local: HashMap<usize, usize> = ts.iter().enumerate().map(|(i, &t)| (t, i)).collect();
        // Union the tets of v joined through a face holding v that is not cut.
        let mut root: Vec<usize> = (0..ts.len()).collect();
        fn find(r: &mut [usize], mut x: usize) -> usize {
            while r[x] != x {
                r[x] = r[r[x]];
                x = r[x];
            }
            x
        }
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
        // The first group keeps v, each other group gets a copy.
        let mut group_node: HashMap<usize, usize> = HashMap::new();
        for (i, &t) in ts.iter().enumerate() {
            let g = find(&mut root, i);
            let id = match group_node.get(&g) {
                Some(&id) => id,
                None => {
                    let id = if group_node.is_empty() {
                        v
                    } else {
                        vertices.push(mesh.vertices[v]);
                        parent.push(v);
                        vertices.len() - 1
                    };
                    group_node.insert(g, id);
                    id
                }
            };
            for slot in tets[t].iter_mut() {
                if *slot == v {
                    *slot = id;
                }
            }
        }
    }
    // Labelled faces follow their tet's copies; the cut's two sides are new faces.
    let renumber = |t: usize, f: [usize; 3]| -> [usize; 3] {
        f.map(|v| {
            let k = mesh.tets[t]
                .iter()
                .position(|&w| w == v)
                .expect("face of its tet");
            tets[t][k]
        })
    };
    let mut faces = Vec::with_capacity(mesh.faces.len() + 2 * cut.len());
    let mut face_patches = Vec::with_capacity(faces.capacity());
    for (f, &p) in mesh.faces.iter().zip(&mesh.face_patches) {
        let owner = face_tets
            .get(&face_key(*f))
            .and_then(|o| (o.len() == 1).then(|| o[0].0));
        faces.push(match owner {
            Some(t) => renumber(t, *f),
            None => *f, // not a boundary face: left as it was
        });
        face_patches.push(p);
    }
    let mut sorted: Vec<&[usize; 3]> = cut.iter().collect();
    sorted.sort_unstable();
    let mut opened = 0;
    for f in sorted {
        let sides: Vec<[usize; 3]> = face_tets[f]
            .iter()
            .map(|&(t, lf)| TET_FACES[lf].map(|k| tets[t][k]))
            .collect();
        // A cut face whose three nodes all stayed single (each on the
        // slit's front) is not opened: its two tets still share it.
        if face_key(sides[0]) == face_key(sides[1]) {
            continue;
        }
        opened += 1;
        for w in sides {
            faces.push(w);
            face_patches.push(patch);
        }
    }
    let mut data = mesh.data.clone();
    data.point = mesh
        .data
        .point
        .iter()
        .map(|a: &DataArray| a.gather(&parent))
        .collect();
    Ok(Opened {
        mesh: TetMesh {
            vertices,
            tets,
            regions: mesh.regions.clone(),
            faces,
            face_patches,
            data,
        },
        parent,
        faces: opened,
    })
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
