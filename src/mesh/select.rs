//! Node selections: the one vocabulary in which the TOML files of masque
//! (`masque solve` problems, `masque osteotomy` plans) pick nodes and
//! boundary faces of a tet mesh.
//!
//! ```toml
//! select = { all = true }
//! select = { box = { min = [x, y, z], max = [x, y, z] } }
//! select = { half_space = { point = [..], normal = [..] } }     # (x − point)·normal ≥ 0, to 1e-9 of the mesh size
//! select = { planes = [ { point = [..], normal = [..], blend = 5 } ] }   # on the normal's side of every plane
//! select = { patch = 1 }                                        # nodes of the faces labelled 1
//! select = { label = { name = "fixed", value = 1 } }           # integer point data
//! select = { nodes = "nodes.txt" }                              # 0-based indices of the mesh as given, relative to the TOML file
//! select = { weight = "w" }                                     # scalar point data in [0, 1]
//! ```
//!
//! A selection gives each node a weight in [0, 1] ([`Select::weights`]): 1
//! selected, 0 not, in between inside a blended plane's band or where a
//! weight array says so. Where only selected-or-not makes sense (a
//! Dirichlet set) [`Select::nodes`] refuses fractional weights. As a face
//! selection ([`Select::faces`]) `patch` takes the faces labelled so, every
//! other form the boundary faces whose three nodes it selects.

use super::{face_key, DataArray, TetMesh};
use crate::error::{Error, Result};
use nalgebra::{Point3, Vector3};
use serde::Deserialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// A selection, as the TOML files write it.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Select {
    All(bool),
    Box {
        min: [f64; 3],
        max: [f64; 3],
    },
    HalfSpace {
        point: [f64; 3],
        normal: [f64; 3],
    },
    Planes(Vec<Plane>),
    Patch(i32),
    Label {
        name: String,
        value: i32,
    },
    Nodes(NodeFile),
    /// A scalar point-data array in [0, 1]: each node's weight (a cut's
    /// transition band carried from a coarser mesh, or painted by the user).
    Weight(String),
}

/// A plane; with `blend`, the edge of a smooth band rather than a sharp cut.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    pub point: [f64; 3],
    pub normal: [f64; 3],
    /// Width (mm) of a transition band centred on the plane across which a
    /// weight fades from 1 to 0 (0: a sharp cut). A displacement that jumps
    /// across a sharp cut is not an H¹ boundary datum (an osteotomy's cut
    /// bone under the tissue that bridges it): near it the solution does not
    /// converge under mesh refinement, across a band it does.
    #[serde(default)]
    pub blend: f64,
}

impl Plane {
    /// The weight at `x`: 1 on the normal's side, 0 on the other, the C²
    /// quintic smoothstep across the band (t = d/blend + 1/2,
    /// s = 6t⁵ − 15t⁴ + 10t³).
    pub fn weight(&self, x: &Point3<f64>) -> f64 {
        let d = self.signed_distance(x);
        if self.blend <= 0.0 {
            return if d >= 0.0 { 1.0 } else { 0.0 };
        }
        let t = (d / self.blend + 0.5).clamp(0.0, 1.0);
        t * t * t * (t * (6.0 * t - 15.0) + 10.0)
    }

    /// (x − point)·n with n the unit normal.
    pub fn signed_distance(&self, x: &Point3<f64>) -> f64 {
        (x - Point3::from(self.point)).dot(&Vector3::from(self.normal).normalize())
    }

    /// Whether two planes are the same (Some(true): normals alike,
    /// Some(false): opposite), to 1e-9 in direction and offset.
    pub fn coincides(&self, other: &Plane) -> Option<bool> {
        let (na, nb) = (
            Vector3::from(self.normal).normalize(),
            Vector3::from(other.normal).normalize(),
        );
        let c = na.dot(&nb);
        let offset = (Point3::from(self.point) - Point3::from(other.point)).dot(&na);
        (c.abs() > 1.0 - 1e-9 && offset.abs() < 1e-9).then_some(c > 0.0)
    }

    /// A finite point, a non-zero normal and a blend ≥ 0.
    pub fn check(&self, what: &str) -> Result<()> {
        if !(self.blend >= 0.0 && self.blend.is_finite()) {
            return Err(Error::input(format!(
                "{what}: a plane's blend must be a width ≥ 0 mm (got {})",
                self.blend
            )));
        }
        let n = Vector3::from(self.normal);
        if !(n.norm() > 0.0 && n.norm().is_finite()) || !finite(&self.point) {
            return Err(Error::input(format!(
                "{what}: a plane needs a finite point and a non-zero normal (got {:?}, {:?})",
                self.point, self.normal
            )));
        }
        Ok(())
    }
}

/// The node indices of a `{ nodes = "file" }` selection: the path as
/// written, the indices once [`Select::resolve_files`] has read it.
#[derive(Clone, Debug, Deserialize)]
#[serde(from = "PathBuf")]
pub struct NodeFile {
    pub path: PathBuf,
    pub indices: Option<Vec<usize>>,
}

impl From<PathBuf> for NodeFile {
    fn from(path: PathBuf) -> Self {
        NodeFile {
            path,
            indices: None,
        }
    }
}

/// A record of which side of a slit each node's tissue is on (point data
/// written when the slit was opened: +1 the plane normal's side, −1 the
/// other, 0 on the slit's front or away from it). A sharp plane that is the
/// slit's plane sends each recorded node to its side, so that the two
/// copies of a node split by the slit go each with its own tissue.
#[derive(Clone, Copy, Debug)]
pub struct SideRecord<'a> {
    pub plane: &'a Plane,
    pub side: &'a DataArray,
}

/// A mesh as selections see it.
pub struct Context<'a> {
    pub mesh: &'a TetMesh,
    /// Where geometric forms (box, half-space, planes) test each node: its
    /// position, or for the two copies of a node split by a crack a point on
    /// their own side (see [`super::crack::side_points`]).
    pub points: Vec<Point3<f64>>,
    pub sides: Vec<SideRecord<'a>>,
    /// The node count of the mesh as the user gave it: node files index
    /// that mesh (nodes past it are copies a crack opened since made).
    pub given: usize,
    /// Nodes within this of a sharp plane or a half-space's boundary are on
    /// its positive side (1e-9 of the mesh's bounding-box diagonal).
    pub tolerance: f64,
}

/// 1e-9 of the mesh's bounding-box diagonal.
fn plane_tolerance(mesh: &TetMesh) -> f64 {
    1e-9 * mesh
        .bounds()
        .map(|(lo, hi)| (hi - lo).norm())
        .unwrap_or(1.0)
}

impl<'a> Context<'a> {
    /// Every node tested at its position.
    pub fn new(mesh: &'a TetMesh) -> Self {
        Context {
            mesh,
            points: mesh.vertices.clone(),
            sides: Vec::new(),
            given: mesh.vertices.len(),
            tolerance: plane_tolerance(mesh),
        }
    }

    /// The two sides of an opened crack told apart by their tets, and the
    /// side records of its slits; the user gave `given` nodes.
    pub fn with_cracks(mesh: &'a TetMesh, sides: Vec<SideRecord<'a>>, given: usize) -> Self {
        Context {
            mesh,
            points: super::crack::side_points(mesh),
            sides,
            given,
            tolerance: plane_tolerance(mesh),
        }
    }
}

impl Select {
    /// Checks that need no mesh: finite numbers, non-zero normals, ordered
    /// boxes, at least one plane. `what` names the entry in errors.
    pub fn check(&self, what: &str) -> Result<()> {
        match self {
            Select::Planes(planes) => {
                if planes.is_empty() {
                    return Err(Error::input(format!(
                        "{what}: planes = [] selects everything; give at least one plane"
                    )));
                }
                planes.iter().try_for_each(|p| p.check(what))
            }
            Select::Box { min, max } => {
                if (0..3).any(|k| !(min[k] <= max[k])) {
                    return Err(Error::input(format!(
                        "{what}: box min {min:?} must be ≤ max {max:?}"
                    )));
                }
                Ok(())
            }
            Select::HalfSpace { point, normal } => {
                let n = Vector3::from(*normal);
                if !(n.norm() > 0.0) || !finite(normal) || !finite(point) {
                    return Err(Error::input(format!(
                        "{what}: half_space needs a finite point and a non-zero normal (got {point:?}, {normal:?})"
                    )));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Read the node file of a `{ nodes = "file" }` selection (relative to
    /// `base`, the folder of the TOML file that names it), so that a bad
    /// file is refused when the plan is read, before any work. Indices are
    /// separated by white space or commas. `what` names the entry.
    pub fn resolve_files(&mut self, base: &Path, what: &str) -> Result<()> {
        let Select::Nodes(file) = self else {
            return Ok(());
        };
        let path = base.join(&file.path);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| Error::input(format!("{what}: node file {}: {e}", path.display())))?;
        let mut indices = Vec::new();
        let tokens = text
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty());
        for (k, tok) in tokens.enumerate() {
            let i: usize = tok.parse().map_err(|_| {
                Error::input(format!(
                    "{what}: node file {}: entry {} '{tok}' is not a node index (0, 1, 2, …)",
                    path.display(),
                    k + 1
                ))
            })?;
            indices.push(i);
        }
        if indices.is_empty() {
            return Err(Error::input(format!(
                "{what}: node file {} lists no node",
                path.display()
            )));
        }
        file.path = path;
        file.indices = Some(indices);
        Ok(())
    }

    /// The weight of every node in [0, 1].
    pub fn weights(&self, ctx: &Context, what: &str) -> Result<Vec<f64>> {
        self.check(what)?;
        let mesh = ctx.mesh;
        let n = mesh.vertices.len();
        let crisp = |v: Vec<bool>| v.into_iter().map(|b| if b { 1.0 } else { 0.0 }).collect();
        Ok(match self {
            Select::All(b) => vec![if *b { 1.0 } else { 0.0 }; n],
            Select::Box { min, max } => crisp(
                ctx.points
                    .iter()
                    .map(|p| (0..3).all(|k| p[k] >= min[k] && p[k] <= max[k]))
                    .collect(),
            ),
            Select::HalfSpace { point, normal } => crisp(half_space(ctx, point, normal)),
            Select::Planes(planes) => (0..n)
                .map(|i| planes.iter().map(|p| plane_weight(ctx, p, i)).product())
                .collect(),
            Select::Patch(k) => crisp(patch_nodes(mesh, *k, what)?),
            Select::Label { name, value } => crisp(label_nodes(mesh, name, *value, what)?),
            Select::Nodes(file) => crisp(listed_nodes(file, n, ctx.given, what)?),
            Select::Weight(name) => weight_array(mesh, name, what)?,
        })
    }

    /// The nodes selected; a selection with weights strictly between 0 and
    /// 1 (a blended plane's band, a weight array) is refused.
    pub fn nodes(&self, ctx: &Context, what: &str) -> Result<Vec<bool>> {
        let w = self.weights(ctx, what)?;
        if let Some(i) = w.iter().position(|&x| x > 0.0 && x < 1.0) {
            return Err(Error::input(format!(
                "{what}: node {i} has weight {} here, but this entry takes whole nodes (no blend, no fractional weights)",
                w[i]
            )));
        }
        Ok(w.into_iter().map(|x| x > 0.0).collect())
    }

    /// The faces of `boundary` (outward, volume numbering) selected: for
    /// `patch`, those labelled so; else those whose three nodes are. An
    /// empty result is refused.
    pub fn faces(
        &self,
        ctx: &Context,
        boundary: &[[usize; 3]],
        what: &str,
    ) -> Result<Vec<[usize; 3]>> {
        let faces: Vec<[usize; 3]> = match self {
            Select::Patch(k) => {
                check_patch(ctx.mesh, *k, what)?;
                let wanted: HashSet<[usize; 3]> =
                    labelled_faces(ctx.mesh, *k).map(|f| face_key(*f)).collect();
                boundary
                    .iter()
                    .filter(|f| wanted.contains(&face_key(**f)))
                    .copied()
                    .collect()
            }
            other => {
                let nodes = other.nodes(ctx, what)?;
                boundary
                    .iter()
                    .filter(|f| f.iter().all(|&v| nodes[v]))
                    .copied()
                    .collect()
            }
        };
        if faces.is_empty() {
            return Err(Error::input(format!(
                "{what}: the selection matches no boundary face"
            )));
        }
        Ok(faces)
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// (x − point)·normal ≥ 0, with a tolerance relative to the mesh size so
/// that nodes on the plane are in.
fn half_space(ctx: &Context, point: &[f64; 3], normal: &[f64; 3]) -> Vec<bool> {
    let nrm = Vector3::from(*normal);
    let p0 = Point3::from(*point);
    ctx.points
        .iter()
        .map(|p| (p - p0).dot(&nrm) / nrm.norm() >= -ctx.tolerance)
        .collect()
}

/// One plane's weight at node `i`. A blended plane is continuous (the two
/// copies of a cracked node take the same value). A sharp plane that is a
/// slit's plane sends a node the slit's record places on a side to that
/// side; elsewhere it tests the node's side point, nodes on the plane (to
/// the context's tolerance) in, as for a half-space.
fn plane_weight(ctx: &Context, p: &Plane, i: usize) -> f64 {
    if p.blend > 0.0 {
        return p.weight(&ctx.mesh.vertices[i]);
    }
    for r in &ctx.sides {
        if let Some(same) = p.coincides(r.plane) {
            let s = r.side.values.get_f64(i);
            if s.abs() > 1e-6 {
                return if (s > 0.0) == same { 1.0 } else { 0.0 };
            }
        }
    }
    if p.signed_distance(&ctx.points[i]) >= -ctx.tolerance {
        1.0
    } else {
        0.0
    }
}

fn labelled_faces(mesh: &TetMesh, patch: i32) -> impl Iterator<Item = &[usize; 3]> {
    mesh.faces
        .iter()
        .zip(&mesh.face_patches)
        .filter(move |(_, &p)| p == patch)
        .map(|(f, _)| f)
}

fn check_patch(mesh: &TetMesh, k: i32, what: &str) -> Result<()> {
    if mesh.face_patches.contains(&k) {
        return Ok(());
    }
    Err(Error::input(format!(
        "{what}: the mesh has no face patch {k} (patches present: {:?})",
        mesh.patches_present()
    )))
}

/// The nodes of the faces labelled `k`.
fn patch_nodes(mesh: &TetMesh, k: i32, what: &str) -> Result<Vec<bool>> {
    check_patch(mesh, k, what)?;
    let mut on = vec![false; mesh.vertices.len()];
    for f in labelled_faces(mesh, k) {
        for &v in f {
            on[v] = true;
        }
    }
    Ok(on)
}

/// The point data `name` (one component), named in errors with what the
/// mesh has instead.
pub(crate) fn scalar_point_data<'m>(
    mesh: &'m TetMesh,
    name: &str,
    what: &str,
) -> Result<&'m DataArray> {
    let a = mesh.data.point(name).ok_or_else(|| {
        let names: Vec<&str> = mesh.data.point.iter().map(|a| a.name.as_str()).collect();
        Error::input(format!(
            "{what}: the mesh has no point data '{name}' (point data present: {names:?})"
        ))
    })?;
    if a.components != 1 {
        return Err(Error::input(format!(
            "{what}: point data '{name}' has {} components, a selection needs 1",
            a.components
        )));
    }
    Ok(a)
}

fn label_nodes(mesh: &TetMesh, name: &str, value: i32, what: &str) -> Result<Vec<bool>> {
    let a = scalar_point_data(mesh, name, what)?;
    Ok((0..mesh.vertices.len())
        .map(|i| a.values.get_f64(i) == value as f64)
        .collect())
}

fn weight_array(mesh: &TetMesh, name: &str, what: &str) -> Result<Vec<f64>> {
    let a = scalar_point_data(mesh, name, what)?;
    let w: Vec<f64> = (0..mesh.vertices.len())
        .map(|i| a.values.get_f64(i))
        .collect();
    if let Some(i) = w.iter().position(|x| !(0.0..=1.0).contains(x)) {
        return Err(Error::input(format!(
            "{what}: weight '{name}' at node {i} is {}, outside [0, 1]",
            w[i]
        )));
    }
    Ok(w)
}

fn listed_nodes(file: &NodeFile, n: usize, given: usize, what: &str) -> Result<Vec<bool>> {
    let indices = file.indices.as_ref().ok_or_else(|| {
        Error::input(format!(
            "{}: the node file was not read (Select::resolve_files)",
            file.path.display()
        ))
    })?;
    let mut on = vec![false; n];
    for &i in indices {
        if i >= given {
            return Err(Error::input(format!(
                "{what}: node file {}: node {i} is out of range (the mesh has {given} nodes)",
                file.path.display()
            )));
        }
        on[i] = true;
    }
    Ok(on)
}
