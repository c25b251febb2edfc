//! Laplacian deformation of a surface by named handles (seed 003 §2.6):
//! landmarks paired with their targets, put on the surface as barycentric
//! [`Handle`]s, a fixed region chosen around them, the units and frame of
//! the targets checked, and the [`Laplacian`] solved; set up once, deformed
//! to as many sets of targets as a sweep needs.

use super::laplacian::{Deformed, Handle, Laplacian, Weights, DEFAULT_CONSTRAINT_WEIGHT};
use super::rotation::{best_rotations, procrustes};
use crate::error::{Error, Result};
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};

/// A handle: a named point on the surface and where it goes.
#[derive(Clone, Debug)]
pub struct Move {
    pub name: String,
    pub from: Point3<f64>,
    pub to: Point3<f64>,
}

/// The handles of `from` paired by name with their targets in `to`;
/// refuses a handle without a target, a target without a handle and a
/// name given twice.
pub fn pair_by_name(from: &[Landmark], to: &[Landmark]) -> Result<Vec<Move>> {
    let once = |list: &[Landmark], what: &str| -> Result<()> {
        for (k, l) in list.iter().enumerate() {
            if let Some(m) = list[..k].iter().find(|m| m.name == l.name) {
                let on = |l: &Landmark| l.surface.clone().unwrap_or_else(|| "none".into());
                return Err(Error::input(match on(m) != on(l) {
                    true => format!(
                        "the {what} name {} twice, on the surfaces {} and {}: give one surface's rows",
                        l.name,
                        on(m),
                        on(l)
                    ),
                    false => format!("the {what} name {} twice", l.name),
                }));
            }
        }
        Ok(())
    };
    once(from, "handles")?;
    once(to, "targets")?;
    if let Some(t) = to.iter().find(|t| !from.iter().any(|f| f.name == t.name)) {
        return Err(Error::input(format!(
            "the target {} names no handle",
            t.name
        )));
    }
    from.iter()
        .map(|f| match to.iter().find(|t| t.name == f.name) {
            Some(t) => Ok(Move {
                name: f.name.clone(),
                from: f.point,
                to: t.point,
            }),
            None => Err(Error::input(format!("the handle {} has no target", f.name))),
        })
        .collect()
}

/// A point farther than this fraction of the surface's bounding diagonal
/// from it is not on it (another frame, unit or surface).
pub const OFF_SURFACE: f64 = 0.01;

/// How a surface is deformed by named handles.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct SurfaceOptions {
    pub weights: Weights,
    /// W of eq. 23.
    pub handle_weight: f64,
    /// None: eq. 23; Some(k): eq. 24 with k per-vertex iterations.
    pub rotation_aware: Option<usize>,
    /// Vertices farther than this from every handle are fixed.
    pub fixed_beyond: Option<f64>,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        SurfaceOptions {
            weights: Weights::Uniform,
            handle_weight: DEFAULT_CONSTRAINT_WEIGHT,
            rotation_aware: None,
            fixed_beyond: None,
        }
    }
}

/// A deformed surface and its figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SurfaceDeformation {
    #[serde(skip)]
    pub mesh: TriMesh,
    pub handles: usize,
    /// The vertices held: those asked for, less the corners of the
    /// handles' triangles (which stay free).
    pub fixed: usize,
    /// What the result may suffer from.
    pub warnings: Vec<String>,
    /// Duplicate vertices joined first (an STL soup).
    pub merged_vertices: usize,
    /// The largest distance a handle point lay off the surface.
    pub max_handle_off_surface: f64,
    pub options: SurfaceOptions,
    pub result: Deformed,
    pub setup_seconds: f64,
}

impl SurfaceDeformation {
    /// One line: handles, fixed vertices, how closely the handles held, time.
    pub fn summary(&self) -> String {
        format!(
            "{} handles, {} vertices fixed, {:?} weights{}, handles off their targets by {:.3} at most ({:.3} mean), \
             {} vertices, {:.3} s",
            self.handles,
            self.fixed,
            self.options.weights,
            match self.options.rotation_aware {
                None => String::new(),
                Some(k) => format!(", rotation-aware ({k} iterations)"),
            },
            self.result.max_handle_miss,
            self.result.mean_handle_miss,
            self.mesh.vertices.len(),
            self.result.seconds
        )
    }
}

/// A surface set up for deformation by named handles: the handles'
/// points on it, the fixed region and the Laplacian factor, made once;
/// [`SurfaceDeformer::deform`] moves the handles to any targets on it (a
/// re-solve), as a sweep of predictions does.
pub struct SurfaceDeformer {
    mesh: TriMesh,
    names: Vec<String>,
    from: Vec<Point3<f64>>,
    handles: Vec<Handle>,
    lap: Laplacian,
    warnings: Vec<String>,
    merged_vertices: usize,
    off: f64,
    options: SurfaceOptions,
}

impl SurfaceDeformer {
    /// Set up (module docs of [`deform_surface`]): `handles` are named
    /// points on the surface, `fixed` points whose nearest vertices stay.
    pub fn new(
        mesh: &TriMesh,
        handles: &[(String, Point3<f64>)],
        fixed: &[Point3<f64>],
        opts: &SurfaceOptions,
    ) -> Result<SurfaceDeformer> {
        if handles.is_empty() {
            return Err(Error::input("no handles: nothing moves the surface"));
        }
        if let Some(d) = opts.fixed_beyond {
            if !(d > 0.0 && d.is_finite()) {
                return Err(Error::input(format!("fixed beyond {d}: it must be > 0")));
            }
        }
        // An STL soup's corners joined (the Laplacian needs the
        // connectivity); a connected mesh is kept as it is: coincident
        // vertices there can be a slit on purpose (an opened oral fissure).
        let mut merged = mesh.clone();
        let merged_vertices = crate::mesh::topology::merge_soup(&mut merged);
        let mesh = merged;
        let index = TriangleIndex::new(&mesh)?;
        let names: Vec<String> = handles.iter().map(|h| h.0.clone()).collect();
        let labels: Vec<String> = names.iter().map(|n| format!("handle {n}")).collect();
        let from: Vec<Point3<f64>> = handles.iter().map(|h| h.1).collect();
        let (on, off) = points_on(&mesh, &index, &from, &labels)?;
        let handles: Vec<Handle> = on
            .iter()
            .map(|c| Handle {
                corners: mesh.triangles[c.triangle],
                weights: c.barycentric,
            })
            .collect();
        let fixed_names: Vec<String> = (1..=fixed.len())
            .map(|k| format!("fixed point {k}"))
            .collect();
        let (pinned, _) = points_on(&mesh, &index, fixed, &fixed_names)?;
        let mut is_fixed = vec![false; mesh.vertices.len()];
        for c in &pinned {
            is_fixed[nearest_corner(&mesh, c)] = true;
        }
        if let Some(d) = opts.fixed_beyond {
            for (v, p) in mesh.vertices.iter().enumerate() {
                if on.iter().all(|c| (c.point - p).norm() > d) {
                    is_fixed[v] = true;
                }
            }
        }
        let fixed_vertices: Vec<usize> =
            (0..mesh.vertices.len()).filter(|&v| is_fixed[v]).collect();
        let lap = Laplacian::new(
            &mesh,
            opts.weights,
            &handles,
            &fixed_vertices,
            opts.handle_weight,
        )?;
        let warnings = setup_warnings(&mesh, &handles, &pinned, &lap, off, opts);
        Ok(SurfaceDeformer {
            mesh,
            names,
            from,
            handles,
            lap,
            warnings,
            merged_vertices,
            off,
            options: *opts,
        })
    }

    /// The surface with each handle at its target (`targets` in the order
    /// of the handles). Refuses targets that [`check_targets`] finds in
    /// another unit or frame.
    pub fn deform(&mut self, targets: &[Point3<f64>]) -> Result<SurfaceDeformation> {
        let t = std::time::Instant::now();
        if targets.len() != self.from.len() {
            return Err(Error::input(format!(
                "{} targets for {} handles",
                targets.len(),
                self.from.len()
            )));
        }
        let moves: Vec<Move> = (0..targets.len())
            .map(|k| Move {
                name: self.names[k].clone(),
                from: self.from[k],
                to: targets[k],
            })
            .collect();
        check_targets(&self.mesh, &moves)?;
        let result = self.lap.deform(targets, self.options.rotation_aware)?;
        let mut warnings = self.warnings.clone();
        if let Some(turn) = turn_degrees(&moves).filter(|&a| a > 90.0) {
            warnings.push(format!(
                "the targets are turned {turn:.0}° from the handles: another frame (LPS for RAS)?"
            ));
        }
        let mut out = self.mesh.clone();
        out.vertices = result.points.clone();
        let u: Vec<Vector3<f64>> = out
            .vertices
            .iter()
            .zip(&self.mesh.vertices)
            .map(|(a, b)| a - b)
            .collect();
        out.data
            .set_point(crate::mesh::DataArray::vectors("displacement", &u));
        Ok(SurfaceDeformation {
            mesh: out,
            handles: self.handles.len(),
            fixed: self.lap.fixed_count(),
            warnings,
            merged_vertices: self.merged_vertices,
            max_handle_off_surface: self.off,
            options: self.options,
            setup_seconds: self.lap.setup_seconds,
            result: Deformed {
                seconds: t.elapsed().as_secs_f64(),
                ..result
            },
        })
    }
}

/// What the set-up may suffer from: fixed points on a handle's triangle
/// (not held), a fixed region that leaves only the handles' triangles
/// free, handles off the surface, too few constraints for the
/// rotation-aware similarity.
fn setup_warnings(
    mesh: &TriMesh,
    handles: &[Handle],
    pinned: &[crate::geometry::Closest],
    lap: &Laplacian,
    off: f64,
    opts: &SurfaceOptions,
) -> Vec<String> {
    let mut warnings = Vec::new();
    let corner = |v: usize| handles.iter().any(|h| h.corners.contains(&v));
    let conflicts = pinned
        .iter()
        .filter(|c| corner(nearest_corner(mesh, c)))
        .count();
    if conflicts > 0 {
        warnings.push(format!(
            "{conflicts} fixed point(s) fall on a handle's triangle: those vertices follow the handle, not held"
        ));
    }
    let free = mesh.vertices.len() - lap.fixed_count();
    let corners = (0..mesh.vertices.len()).filter(|&v| corner(v)).count();
    if free <= corners {
        warnings.push(
            "the fixed region leaves only the handles' triangles free: the surface cannot follow them \
             (a larger --fixed-beyond, or fewer fixed points)"
                .into(),
        );
    }
    let diagonal = crate::mesh::bounds(&mesh.vertices).map_or(0.0, |(lo, hi)| (hi - lo).norm());
    if off > 1e-3 * diagonal {
        warnings.push(format!(
            "handles lay up to {off:.3} off the surface: each was taken at its closest point on it"
        ));
    }
    if opts.rotation_aware.is_some() && handles.len() + lap.fixed_count() < 3 {
        warnings.push("fewer than 3 handles and fixed vertices: the rotation-aware similarity is the identity".into());
    }
    warnings
}

/// The surface deformed so that each handle's point (its closest point on
/// the surface, a [`Handle`] on that triangle) goes to its target, the
/// vertices nearest `fixed` and those beyond `fixed_beyond` from every
/// handle held (a handle's corners stay free); the mesh carries the point
/// array `displacement`. Refuses a handle or fixed point off the surface
/// (more than [`OFF_SURFACE`] of its diagonal), a non-positive
/// `fixed_beyond`, and targets that [`check_targets`] finds in another unit
/// or frame. An STL soup (no vertex shared between triangles) has
/// its duplicate vertices joined first: the result has the joined vertices.
/// One [`SurfaceDeformer`], one [`SurfaceDeformer::deform`].
pub fn deform_surface(
    mesh: &TriMesh,
    moves: &[Move],
    fixed: &[Point3<f64>],
    opts: &SurfaceOptions,
) -> Result<SurfaceDeformation> {
    let t = std::time::Instant::now();
    let handles: Vec<(String, Point3<f64>)> =
        moves.iter().map(|m| (m.name.clone(), m.from)).collect();
    let mut d = SurfaceDeformer::new(mesh, &handles, fixed, opts)?;
    let targets: Vec<Point3<f64>> = moves.iter().map(|m| m.to).collect();
    let mut out = d.deform(&targets)?;
    out.result.seconds = t.elapsed().as_secs_f64();
    Ok(out)
}

/// Targets in the surface's units and frame: none farther than the
/// surface's diagonal from its bounding box, their spread about their
/// centroid within [½, 2] × the handles', and (with four handles or more,
/// not coplanar) not a mirror image of them (swapped left and right names,
/// an LPS file for RAS handles).
fn check_targets(mesh: &TriMesh, moves: &[Move]) -> Result<()> {
    let Some((lo, hi)) = crate::mesh::bounds(&mesh.vertices) else {
        return Ok(());
    };
    let diagonal = (hi - lo).norm();
    for m in moves {
        let outside = (0..3)
            .map(|k| (lo[k] - m.to[k]).max(m.to[k] - hi[k]).max(0.0))
            .fold(0.0, f64::max);
        if !(outside <= diagonal) {
            return Err(Error::input(format!(
                "the target of {} lies {:.1} outside the surface's box ({diagonal:.1} diagonal): another unit or frame?",
                m.name, outside
            )));
        }
    }
    if moves.len() < 3 {
        return Ok(());
    }
    let (from, to) = ends(moves);
    let p = procrustes(&from, &to);
    if !(p.spread > 0.0) {
        return Err(Error::input("the handles all lie at one point"));
    }
    let ratio = (procrustes(&to, &to).spread / p.spread).sqrt();
    if !(0.5..=2.0).contains(&ratio) {
        return Err(Error::input(format!(
            "the targets spread {ratio:.3} times as far as the handles: another unit (metres for millimetres)?"
        )));
    }
    // The affine fit A = Σ q̃ p̃ᵀ (Σ p̃ p̃ᵀ)⁻¹, where the handles span 3D.
    if 4.0 * p.pp.determinant() > 1e-3 * p.spread.powi(3) {
        if let Some(inv) = p.pp.try_inverse() {
            if (p.c * inv).determinant() < 0.0 {
                return Err(Error::input(
                    "the targets are a mirror image of the handles (left and right names swapped, or another \
                     frame: LPS for RAS?)",
                ));
            }
        }
    }
    Ok(())
}

/// The angle of the rotation that best maps the handles onto their
/// targets (Kabsch), None with fewer than 3.
fn turn_degrees(moves: &[Move]) -> Option<f64> {
    if moves.len() < 3 {
        return None;
    }
    let (from, to) = ends(moves);
    let r = best_rotations(&[procrustes(&from, &to).c])[0]?;
    Some(
        ((r.trace() - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees(),
    )
}

/// The handles' points and their targets.
fn ends(moves: &[Move]) -> (Vec<Point3<f64>>, Vec<Point3<f64>>) {
    moves.iter().map(|m| (m.from, m.to)).unzip()
}

/// Each point's closest point on the surface, and the largest distance;
/// refuses a point off it (`names` say which in the message).
fn points_on(
    mesh: &TriMesh,
    index: &TriangleIndex,
    points: &[Point3<f64>],
    names: &[String],
) -> Result<(Vec<crate::geometry::Closest>, f64)> {
    let diagonal = crate::mesh::bounds(&mesh.vertices).map_or(0.0, |(lo, hi)| (hi - lo).norm());
    let mut worst: f64 = 0.0;
    let closest = points
        .iter()
        .zip(names)
        .map(|(p, name)| {
            if !p.iter().all(|x| x.is_finite()) {
                return Err(Error::input(format!("{name} has a non-finite coordinate")));
            }
            let c = index.closest_point(p);
            if c.distance > OFF_SURFACE * diagonal {
                return Err(Error::input(format!(
                    "{name} is {:.3} off the surface ({} % of its {diagonal:.1} diagonal at most): \
                     another frame, unit or surface?",
                    c.distance,
                    OFF_SURFACE * 100.0
                )));
            }
            worst = worst.max(c.distance);
            Ok(c)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((closest, worst))
}

/// The corner of a closest point's triangle nearest it.
fn nearest_corner(mesh: &TriMesh, c: &crate::geometry::Closest) -> usize {
    let t = mesh.triangles[c.triangle];
    *t.iter()
        .min_by(|&&a, &&b| {
            (mesh.vertices[a] - c.point)
                .norm()
                .total_cmp(&(mesh.vertices[b] - c.point).norm())
        })
        .expect("three corners")
}
