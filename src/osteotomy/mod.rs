//! Osteotomy soft-tissue simulation: bone segments of a mask's skull
//! boundary move rigidly (a Le Fort I advancement, a mandibular setback, a
//! genioplasty), the rest of the bone stays, and the soft tissue follows as a
//! linear-elastic body (eq. 2.1 with Dirichlet data on the bone and zero
//! traction on the skin). Where the plan says so the tissue slides on the
//! bone: only the normal displacement is the bone's, the tangential
//! components are free (each such node's dofs are turned to its bone normal's
//! frame, and the normal one is prescribed: exact, no penalty).
//!
//! A cut may be blended (the motion fades across a band: an H¹ datum, where
//! a sharp jump is not and the solution next to it does not converge), and
//! a plan may open fissures first (the oral fissure between fused lips,
//! `mesh::crack`); a sharp cut along a fissure's plane follows the side
//! record the fissure leaves, so each lip goes with its own bone.
//!
//! [`Model`] holds the factorised system: the constrained dofs depend only
//! on the selections, so every motion of the same segments (a sweep) costs
//! one elimination of the right-hand side and one back-substitution.

pub mod plan;

pub use plan::{BoneSelect, Fissure, Plan, RigidMotion, Segment, Sweep};

use crate::error::{Error, Result};
use crate::fem::{self, Dirichlet, Elasticity};
use crate::io::landmarks::Landmark;
use crate::mesh::{crack, topology, DataArray, TetMesh, TriMesh};
use nalgebra::{Matrix3, Point3, Vector3};
use std::time::Instant;

/// A patient model under a plan's selections, factorised.
pub struct Model {
    pub mesh: TetMesh,
    /// The mask's boundary (outward, compact numbering, patch per face).
    pub boundary: topology::Boundary,
    /// Per node: on the bone (a face labelled `skull_patch`).
    pub bone: Vec<bool>,
    /// Per node: the segment that moves it (index into the plan's segments).
    pub segment_of: Vec<Option<usize>>,
    /// Per segment: its bone nodes.
    pub segment_nodes: Vec<Vec<usize>>,
    /// Per node: the fraction of its segment's motion it follows (1 except
    /// in a weighted selection's transition band).
    pub weight: Vec<f64>,
    /// Per node: the tissue slides on the bone there; the rows of the frame
    /// are the bone normal and two tangents.
    pub frames: Vec<Option<Matrix3<f64>>>,
    pub lame: Vec<(f64, f64)>,
    /// Per plan fissure: the faces it cut (0 where the mask had it open already).
    pub fissure_faces: Vec<usize>,
    fem: Elasticity,
    /// K with the sliding nodes' dofs turned, before elimination.
    values: Vec<f64>,
    dirichlet: Dirichlet,
    pub setup_seconds: f64,
}

/// One solved plan.
pub struct Prediction {
    /// Displacement of every node of the mask (global frame).
    pub displacement: Vec<Vector3<f64>>,
    pub seconds: f64,
}

impl Model {
    /// Open the plan's fissures, select the segments and sliding regions on
    /// the mask's bone, assemble and factorise. Errors name the plan entry at
    /// fault. `self.mesh` is the mask as solved (with its fissures open).
    pub fn new(mask: &TetMesh, plan: &Plan) -> Result<Self> {
        let t0 = Instant::now();
        let src = &plan.source;
        if !mask.face_patches.contains(&plan.skull_patch) {
            return Err(no_bone_label(mask, plan));
        }
        let (opened, fissure_faces) = open_fissures(mask, plan)?;
        let mask = &opened;
        let n = mask.vertices.len();
        // Where the selections test each node: a crack's two sides share
        // positions, so they are told apart by their tets (see crack::side_points).
        let points = crack::side_points(mask);
        let boundary = topology::extract_boundary(mask);
        let patches = &boundary.surface.patches;
        let mut bone = vec![false; n];
        if patches.len() == boundary.surface.triangles.len() {
            for (t, &p) in boundary.surface.triangles.iter().zip(patches) {
                if p == plan.skull_patch {
                    for &v in t {
                        bone[boundary.to_volume[v]] = true;
                    }
                }
            }
        }
        if !bone.iter().any(|&b| b) {
            return Err(no_bone_label(mask, plan));
        }
        let materials = plan.materials.map(mask).map_err(|e| match e {
            Error::InvalidInput(m) => Error::input(format!("{src}: {m}")),
            other => other,
        })?;
        let lame = materials.lame_per_tet(&mask.regions, mask.tets.len())?;
        let mut segment_of = vec![None; n];
        let mut weight = vec![0.0; n];
        let mut segment_nodes = Vec::new();
        for (k, s) in plan.segment.iter().enumerate() {
            let what = format!("{src}: segment[{k}] '{}'", s.name);
            let sel = select_bone(mask, &points, &boundary, &bone, &s.select, plan, &what)?;
            let nodes: Vec<usize> = (0..n).filter(|&i| sel[i] > 0.0).collect();
            if nodes.is_empty() {
                return Err(Error::input(format!(
                    "{what}: the selection contains no bone node (nodes of faces labelled {}); check its planes/box against the mask's bounds {:?}",
                    plan.skull_patch,
                    mask.bounds().map(|(a, b)| ([a.x, a.y, a.z], [b.x, b.y, b.z]))
                )));
            }
            for &i in &nodes {
                if let Some(o) = segment_of[i] {
                    let other: &Segment = &plan.segment[o];
                    return Err(Error::input(format!(
                        "{what}: it overlaps segment '{}' (node {i} at {:?} is in both); segments must be disjoint",
                        other.name,
                        mask.vertices[i].coords.as_slice()
                    )));
                }
                segment_of[i] = Some(k);
                weight[i] = sel[i];
            }
            segment_nodes.push(nodes);
        }
        let bone_count = bone.iter().filter(|&&b| b).count();
        let moving = segment_nodes.iter().map(Vec::len).sum::<usize>();
        if moving == bone_count {
            return Err(Error::input(format!(
                "{src}: the segments cover all {bone_count} bone nodes, so no bone stays fixed: the plan moves the whole skull, \
                 which is a rigid motion of the head, not an osteotomy; narrow a segment's selection"
            )));
        }
        // Sliding: bone normals (area-weighted over the bone faces), frames.
        let mut normal = vec![Vector3::zeros(); n];
        for (t, &p) in boundary.surface.triangles.iter().zip(patches) {
            if p != plan.skull_patch {
                continue;
            }
            let [a, b, c] = t.map(|v| boundary.to_volume[v]);
            let w =
                (mask.vertices[b] - mask.vertices[a]).cross(&(mask.vertices[c] - mask.vertices[a]));
            for v in [a, b, c] {
                normal[v] += w;
            }
        }
        let mut frames = vec![None; n];
        for (k, s) in plan.sliding.iter().enumerate() {
            let what = format!("{src}: sliding[{k}]");
            let sel = select_bone(mask, &points, &boundary, &bone, &s.select, plan, &what)?;
            if !sel.iter().any(|&b| b > 0.0) {
                return Err(Error::input(format!(
                    "{what}: the selection contains no bone node"
                )));
            }
            for i in (0..n).filter(|&i| sel[i] > 0.0) {
                frames[i] = Some(frame(&normal[i]));
            }
        }
        let mut fem = Elasticity::new(n, &mask.tets)?;
        let mut values = fem.assemble(&mask.vertices, &lame, 0.0)?;
        let neighbours = node_neighbours(n, &mask.tets, &frames);
        for i in 0..n {
            if let Some(q) = frames[i] {
                turn_node(&fem.pattern, &mut values, i, &q, &neighbours[i]);
            }
        }
        // The constrained set: every bone dof, but only the normal one where the tissue slides.
        let mut dirichlet = Dirichlet::new(n);
        for i in (0..n).filter(|&i| bone[i]) {
            match frames[i] {
                Some(_) => dirichlet.set_dof(i, 0, 0.0),
                None => dirichlet.set_node(i, Vector3::zeros()),
            }
        }
        let mut eliminated = values.clone();
        let mut scratch = vec![0.0; 3 * n];
        dirichlet.apply(&fem.pattern, &mut eliminated, &mut scratch)?;
        fem.factorize(&eliminated)?;
        Ok(Model {
            mesh: mask.clone(),
            boundary,
            bone,
            segment_of,
            segment_nodes,
            weight,
            frames,
            lame,
            fissure_faces,
            fem,
            values,
            dirichlet,
            setup_seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The bone's displacement at every node under these segments' motions
    /// (zero on the fixed bone and off the bone).
    pub fn bone_displacement(&self, segments: &[Segment]) -> Vec<Vector3<f64>> {
        let motions: Vec<RigidMotion> = segments.iter().map(Segment::motion).collect();
        (0..self.mesh.vertices.len())
            .map(|i| match self.segment_of[i] {
                Some(k) => motions[k].displacement(&self.mesh.vertices[i]) * self.weight[i],
                None => Vector3::zeros(),
            })
            .collect()
    }

    /// Solve for these motions of the plan's segments (same selections,
    /// other numbers): one right-hand side, one back-substitution.
    pub fn solve(&mut self, segments: &[Segment]) -> Result<Prediction> {
        let t0 = Instant::now();
        if segments.len() != self.segment_nodes.len() {
            return Err(Error::input(
                "the plan's segments differ from the model's: build a new model",
            ));
        }
        let n = self.mesh.vertices.len();
        let g = self.bone_displacement(segments);
        let mut d = self.dirichlet.clone();
        for i in (0..n).filter(|&i| self.bone[i]) {
            match &self.frames[i] {
                Some(q) => d.set_dof(i, 0, q.row(0).dot(&g[i].transpose())),
                None => d.set_node(i, g[i]),
            }
        }
        let mut rhs = vec![0.0; 3 * n];
        d.eliminate_rhs(&self.fem.pattern, &self.values, &mut rhs)?;
        self.fem.back_substitute(&mut rhs);
        for j in 0..3 * n {
            if let Some(v) = d.value(j) {
                rhs[j] = v;
            }
        }
        let mut u = fem::to_vectors(&rhs);
        for i in 0..n {
            if let Some(q) = &self.frames[i] {
                u[i] = q.transpose() * u[i];
            }
        }
        if u.iter().any(|v| !v.iter().all(|c| c.is_finite())) {
            return Err(Error::Numerical(
                "the solution is not finite: is every part of the mask held by bone?".into(),
            ));
        }
        Ok(Prediction {
            displacement: u,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The skin: the boundary faces not on the bone, as a surface with its
    /// own numbering, and the mask node of each of its vertices.
    pub fn skin(&self, skull_patch: i32) -> (TriMesh, Vec<usize>) {
        let s = &self.boundary.surface;
        let keep: Vec<usize> = (0..s.triangles.len())
            .filter(|&t| s.patches.get(t).is_none_or(|&p| p != skull_patch))
            .collect();
        let mut local = vec![usize::MAX; s.vertices.len()];
        let mut to_mask = Vec::new();
        let mut tris = Vec::with_capacity(keep.len());
        for &t in &keep {
            tris.push(s.triangles[t].map(|v| {
                if local[v] == usize::MAX {
                    local[v] = to_mask.len();
                    to_mask.push(self.boundary.to_volume[v]);
                }
                local[v]
            }));
        }
        let mut m = TriMesh::new(
            to_mask.iter().map(|&i| self.mesh.vertices[i]).collect(),
            tris,
        );
        if s.patches.len() == s.triangles.len() {
            m.patches = keep.iter().map(|&t| s.patches[t]).collect();
        }
        (m, to_mask)
    }
}

/// The error for a mask whose boundary has no face labelled `skull_patch`.
fn no_bone_label(mask: &TetMesh, plan: &Plan) -> Error {
    let mut present: Vec<i32> = mask.face_patches.clone();
    present.sort_unstable();
    present.dedup();
    Error::input(format!(
        "{}: the mask has no boundary faces labelled skull_patch = {} (face patches present: {present:?}); \
         the bone must be labelled to be moved or held",
        plan.source, plan.skull_patch
    ))
}

/// The point data recording which side of fissure `f` each node's tissue is on.
pub fn fissure_side_name(f: &Fissure) -> String {
    format!("fissure_side_{}", f.name)
}

/// The mask with the plan's fissures opened, and the faces each cut.
fn open_fissures(mask: &TetMesh, plan: &Plan) -> Result<(TetMesh, Vec<usize>)> {
    let mut mesh = mask.clone();
    let mut counts = Vec::new();
    for (k, f) in plan.fissure.iter().enumerate() {
        let what = format!("{}: fissure[{k}] '{}'", plan.source, f.name);
        if mesh.face_patches.contains(&f.patch) {
            counts.push(0); // opened already (a mask written by an earlier run)
            continue;
        }
        let nrm = Vector3::from(f.plane.normal).normalize();
        let p0 = Point3::from(f.plane.point);
        let (lo, hi) = (f.region.min, f.region.max);
        let centroid = |t: usize| {
            Point3::from(
                mesh.tets[t]
                    .iter()
                    .map(|&v| mesh.vertices[v].coords)
                    .sum::<Vector3<f64>>()
                    / 4.0,
            )
        };
        let side: Vec<Option<bool>> = (0..mesh.tets.len())
            .map(|t| {
                let c = centroid(t);
                (0..3)
                    .all(|i| c[i] >= lo[i] && c[i] <= hi[i])
                    .then(|| (c - p0).dot(&nrm) > 0.0)
            })
            .collect();
        let cut = crack::faces_between(&mesh, |t| side[t]);
        if cut.is_empty() {
            return Err(Error::input(format!(
                "{what}: no interior face of the mask inside box {lo:?}..{hi:?} separates tets on the two sides of the plane; \
                 check the plane and box against the mask's bounds {:?}",
                mesh.bounds().map(|(a, b)| ([a.x, a.y, a.z], [b.x, b.y, b.z]))
            )));
        }
        let mut opened =
            crack::open(&mesh, &cut, f.patch).map_err(|e| Error::input(format!("{what}: {e}")))?;
        // The side each node's tissue is on (+1 the normal's, −1 the other, 0
        // on the slit's front or away from it), kept as point data so that a
        // refined mesh (which interpolates it) knows it too: a sharp cut along
        // this plane follows it (see `select_bone`).
        let mut up = vec![false; opened.mesh.vertices.len()];
        let mut down = vec![false; opened.mesh.vertices.len()];
        for (t, tet) in opened.mesh.tets.iter().enumerate() {
            for &v in tet {
                match side[t] {
                    Some(true) => up[v] = true,
                    Some(false) => down[v] = true,
                    None => {}
                }
            }
        }
        let record: Vec<f64> = (0..up.len())
            .map(|v| match (up[v], down[v]) {
                (true, false) => 1.0,
                (false, true) => -1.0,
                _ => 0.0,
            })
            .collect();
        opened
            .mesh
            .data
            .set_point(DataArray::scalars(&fissure_side_name(f), record));
        counts.push(opened.faces);
        mesh = opened.mesh;
    }
    Ok((mesh, counts))
}

/// The weight of each node in the selection `sel`: 0 off the bone and off
/// the selection, 1 on it, or the point-data weight in [0, 1] for
/// `{ weight = "name" }` (a transition band carried from a coarser mesh, or
/// painted by the user).
fn select_bone(
    mask: &TetMesh,
    points: &[Point3<f64>],
    boundary: &topology::Boundary,
    bone: &[bool],
    sel: &BoneSelect,
    plan: &Plan,
    what: &str,
) -> Result<Vec<f64>> {
    let n = mask.vertices.len();
    if let BoneSelect::Weight(name) = sel {
        let a = mask
            .data
            .point(name)
            .filter(|a| a.components == 1)
            .ok_or_else(|| {
                let names: Vec<&str> = mask.data.point.iter().map(|a| a.name.as_str()).collect();
                Error::input(format!(
                "{what}: the mask has no scalar point data '{name}' (point data present: {names:?})"
            ))
            })?;
        let w: Vec<f64> = (0..n).map(|i| a.values.get_f64(i)).collect();
        if let Some(i) = w.iter().position(|x| !(0.0..=1.0).contains(x)) {
            return Err(Error::input(format!(
                "{what}: weight '{name}' at node {i} is {}, outside [0, 1]",
                w[i]
            )));
        }
        return Ok(w
            .iter()
            .zip(bone)
            .map(|(&x, &b)| if b { x } else { 0.0 })
            .collect());
    }
    if let BoneSelect::Planes(planes) = sel {
        let records: Vec<(&Fissure, &DataArray)> = plan
            .fissure
            .iter()
            .filter_map(|f| {
                mask.data
                    .point(&fissure_side_name(f))
                    .filter(|a| a.components == 1)
                    .map(|a| (f, a))
            })
            .collect();
        return Ok((0..n)
            .map(|i| {
                if bone[i] {
                    planes
                        .iter()
                        .map(|p| {
                            if p.blend > 0.0 {
                                // Continuous: a crack's twins take the same value.
                                return p.weight(&mask.vertices[i]);
                            }
                            // A sharp cut along a fissure's plane: next to the
                            // slit each node goes with its tissue's side.
                            for (f, rec) in &records {
                                if let Some(same) = same_plane(p, &f.plane) {
                                    let s = rec.values.get_f64(i);
                                    if s.abs() > 1e-6 {
                                        return if (s > 0.0) == same { 1.0 } else { 0.0 };
                                    }
                                }
                            }
                            // Elsewhere the plane, a crack's twins tested on their own side.
                            p.weight(&points[i])
                        })
                        .product()
                } else {
                    0.0
                }
            })
            .collect());
    }
    let picked: Vec<bool> = match sel {
        BoneSelect::Weight(_) | BoneSelect::Planes(_) => unreachable!("handled above"),
        BoneSelect::Box { min, max } => points
            .iter()
            .map(|p| (0..3).all(|k| p[k] >= min[k] && p[k] <= max[k]))
            .collect(),
        BoneSelect::Patch(k) => {
            let s = &boundary.surface;
            if !s.patches.contains(k) {
                return Err(Error::input(format!(
                    "{what}: the mask has no face patch {k}"
                )));
            }
            let mut v = vec![false; n];
            for (t, &p) in s.triangles.iter().zip(&s.patches) {
                if p == *k {
                    for &a in t {
                        v[boundary.to_volume[a]] = true;
                    }
                }
            }
            v
        }
        BoneSelect::Label { name, value } => {
            let sel = fem::problem::Select::Label {
                name: name.clone(),
                value: *value,
            };
            fem::problem::select_nodes(mask, &sel, what)?
        }
        BoneSelect::Nodes(file) => {
            let path = plan.base.join(file);
            let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
            let mut v = vec![false; n];
            for (k, tok) in text.split_whitespace().enumerate() {
                let i: usize = tok.trim_end_matches(',').parse().map_err(|_| {
                    Error::input(format!(
                        "{}: entry {} '{tok}' is not a node index",
                        path.display(),
                        k + 1
                    ))
                })?;
                if i >= n {
                    return Err(Error::input(format!(
                        "{}: node {i} is out of range (the mask has {n} nodes)",
                        path.display()
                    )));
                }
                v[i] = true;
            }
            v
        }
    };
    Ok(picked
        .iter()
        .zip(bone)
        .map(|(&a, &b)| if a && b { 1.0 } else { 0.0 })
        .collect())
}

/// Whether two planes are the same (Some(true): normals alike, Some(false):
/// opposite), to 1e-9 in direction and offset.
fn same_plane(a: &plan::Plane, b: &plan::Plane) -> Option<bool> {
    let (na, nb) = (
        Vector3::from(a.normal).normalize(),
        Vector3::from(b.normal).normalize(),
    );
    let c = na.dot(&nb);
    let offset = (Point3::from(a.point) - Point3::from(b.point)).dot(&na);
    (c.abs() > 1.0 - 1e-9 && offset.abs() < 1e-9).then_some(c > 0.0)
}

/// An orthonormal frame whose first row is the unit normal `n`.
fn frame(n: &Vector3<f64>) -> Matrix3<f64> {
    let n = n.normalize();
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&helper).normalize();
    let t2 = n.cross(&t1);
    Matrix3::from_rows(&[n.transpose(), t1.transpose(), t2.transpose()])
}

/// For the nodes with a frame: every other node they share a tet with.
fn node_neighbours(
    n: usize,
    tets: &[[usize; 4]],
    frames: &[Option<Matrix3<f64>>],
) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); n];
    for t in tets {
        for &a in t {
            if frames[a].is_some() {
                out[a].extend(t.iter().copied().filter(|&b| b != a));
            }
        }
    }
    for l in &mut out {
        l.sort_unstable();
        l.dedup();
    }
    out
}

/// K ← T K Tᵀ with T = Q on node i's dofs and the identity elsewhere, on
/// the upper-triangular values: the blocks of row i become Q·K_ij, the
/// diagonal block Q·K_ii·Qᵀ. Applied node after node, it turns every sliding
/// node's dofs (the transforms act on different dofs, so their order does
/// not matter).
fn turn_node(
    pattern: &fem::DofPattern,
    values: &mut [f64],
    i: usize,
    q: &Matrix3<f64>,
    nbrs: &[usize],
) {
    for &j in nbrs {
        // B = K_ij (rows of i, columns of j).
        let mut b = Matrix3::zeros();
        for r in 0..3 {
            for c in 0..3 {
                b[(r, c)] = if i < j {
                    values[pattern.position(i, r, j, c)]
                } else {
                    values[pattern.position(j, c, i, r)]
                };
            }
        }
        let b = q * b;
        for r in 0..3 {
            for c in 0..3 {
                if i < j {
                    values[pattern.position(i, r, j, c)] = b[(r, c)];
                } else {
                    values[pattern.position(j, c, i, r)] = b[(r, c)];
                }
            }
        }
    }
    let mut d = Matrix3::zeros();
    for r in 0..3 {
        for c in r..3 {
            let v = values[pattern.position(i, r, i, c)];
            d[(r, c)] = v;
            d[(c, r)] = v;
        }
    }
    let d = q * d * q.transpose();
    for r in 0..3 {
        for c in r..3 {
            values[pattern.position(i, r, i, c)] = d[(r, c)];
        }
    }
}

/// A skin landmark's predicted motion.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LandmarkMotion {
    pub name: String,
    pub before: [f64; 3],
    pub after: [f64; 3],
    pub displacement: [f64; 3],
    pub magnitude: f64,
    /// The bone's displacement at the bone landmark of the same name, when
    /// the file has one.
    pub bone_displacement: Option<[f64; 3]>,
    /// Soft-tissue / hard-tissue movement: the skin displacement along the
    /// bone's direction of motion over the bone's displacement (None where
    /// the bone there does not move).
    pub ratio: Option<f64>,
}

/// Interpolate a nodal field at each landmark's closest point on a surface
/// (`to_mask`: the mask node of each surface vertex).
fn interpolate(
    index: &crate::geometry::TriangleIndex,
    surface: &TriMesh,
    to_mask: &[usize],
    field: &[Vector3<f64>],
    p: &Point3<f64>,
) -> (Point3<f64>, Vector3<f64>) {
    let c = index.closest_point(p);
    let t = surface.triangles[c.triangle];
    let mut u = Vector3::zeros();
    for k in 0..3 {
        u += field[to_mask[t[k]]] * c.barycentric[k];
    }
    (c.point, u)
}

/// The motion of the skin landmarks (surface `face`/`skin`, or none given)
/// and the soft/hard ratio against the bone landmarks of the same name.
pub fn landmark_motions(
    model: &Model,
    skull_patch: i32,
    landmarks: &[Landmark],
    u: &[Vector3<f64>],
    bone_u: &[Vector3<f64>],
) -> Result<Vec<LandmarkMotion>> {
    let (skin, skin_nodes) = model.skin(skull_patch);
    let skin_index = crate::geometry::TriangleIndex::new(&skin)?;
    // The bone surface with its own numbering.
    let s = &model.boundary.surface;
    let bone_tris: Vec<[usize; 3]> = s
        .triangles
        .iter()
        .zip(&s.patches)
        .filter(|(_, &p)| p == skull_patch)
        .map(|(t, _)| *t)
        .collect();
    let bone_surface = TriMesh::new(s.vertices.clone(), bone_tris);
    let bone_index = crate::geometry::TriangleIndex::new(&bone_surface)?;
    let is_bone = |l: &Landmark| {
        l.surface
            .as_deref()
            .is_some_and(|s| s == "skull" || s == "bone")
    };
    let mut out = Vec::new();
    for l in landmarks.iter().filter(|l| !is_bone(l)) {
        let (at, d) = interpolate(&skin_index, &skin, &skin_nodes, u, &l.point);
        let bone = landmarks
            .iter()
            .find(|b| is_bone(b) && b.name == l.name)
            .map(|b| {
                interpolate(
                    &bone_index,
                    &bone_surface,
                    &model.boundary.to_volume,
                    bone_u,
                    &b.point,
                )
                .1
            });
        let ratio = bone.and_then(|g| (g.norm() > 1e-9).then(|| d.dot(&g) / g.norm_squared()));
        out.push(LandmarkMotion {
            name: l.name.clone(),
            before: [at.x, at.y, at.z],
            after: [at.x + d.x, at.y + d.y, at.z + d.z],
            displacement: [d.x, d.y, d.z],
            magnitude: d.norm(),
            bone_displacement: bone.map(|g| [g.x, g.y, g.z]),
            ratio,
        });
    }
    Ok(out)
}
