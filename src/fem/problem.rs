//! The problem description read by `masque solve` (TOML):
//!
//! ```toml
//! alpha = 0.0                       # optional zero-order term α∫u·v
//! [materials.default]               # for regions not listed
//! E = 0.003                         # MPa
//! nu = 0.45
//! [materials.region.2]              # region label 2
//! E = 0.01
//! nu = 0.3
//!
//! [[dirichlet]]
//! select = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }
//! displacement = [0, 0, 0]
//! components = ["x", "y", "z"]      # optional subset
//!
//! [[pressure]]                      # ∫ p v·n on boundary faces (p > 0 pulls outward)
//! select = { box = { min = [-1, -1, 9.9], max = [11, 11, 10.1] } }
//! value = -0.001
//!
//! [[traction]]
//! select = { patch = 3 }            # labelled boundary faces
//! vector = [0, 0, 0.001]
//!
//! [[body_force]]
//! region = 2                        # optional
//! vector = [0, 0, -1e-5]
//! ```
//!
//! Selections are those of [`crate::mesh::select`] (`label`, `box`,
//! `half_space`, `planes`, `patch`, `nodes`, `weight`, `all`); a Dirichlet
//! set takes every node of the mesh that matches (whole nodes: no blend),
//! a load every boundary face whose three nodes match (or, for `patch`,
//! that is labelled so).

use super::{loads, Dirichlet, Elasticity, Material, MaterialMap};
use crate::error::{Error, Result};
use crate::mesh::select::{Context, Select};
use crate::mesh::{topology, TetMesh};
use nalgebra::Vector3;
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    #[serde(default)]
    pub alpha: f64,
    pub materials: Materials,
    #[serde(default)]
    pub dirichlet: Vec<DirichletSpec>,
    #[serde(default)]
    pub pressure: Vec<PressureSpec>,
    #[serde(default)]
    pub traction: Vec<TractionSpec>,
    #[serde(default)]
    pub body_force: Vec<BodyForceSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Materials {
    pub default: Option<Material>,
    #[serde(default)]
    pub region: BTreeMap<String, Material>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirichletSpec {
    pub select: Select,
    #[serde(default)]
    pub displacement: [f64; 3],
    pub components: Option<Vec<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureSpec {
    pub select: Select,
    /// Constant pressure, or …
    pub value: Option<f64>,
    /// … the name of a point-data array holding a P1 pressure field.
    pub field: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TractionSpec {
    pub select: Select,
    pub vector: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyForceSpec {
    pub region: Option<i32>,
    pub vector: [f64; 3],
}

impl Problem {
    /// Parse a problem; node files of `{ nodes = "file" }` selections are
    /// read relative to `base`.
    pub fn from_toml(text: &str, source: &str, base: &std::path::Path) -> Result<Self> {
        let mut p: Problem = toml::from_str(text)
            .map_err(|e| Error::input(format!("{source}: {}", e.to_string().trim_end())))?;
        let named = |kind: &'static str| move |(k, s)| (format!("{source}: {kind}[{k}]"), s);
        let selections = (p
            .dirichlet
            .iter_mut()
            .map(|d| &mut d.select)
            .enumerate()
            .map(named("dirichlet")))
        .chain(
            p.pressure
                .iter_mut()
                .map(|d| &mut d.select)
                .enumerate()
                .map(named("pressure")),
        )
        .chain(
            p.traction
                .iter_mut()
                .map(|d| &mut d.select)
                .enumerate()
                .map(named("traction")),
        );
        for (what, s) in selections {
            s.resolve_files(base, &what)?;
        }
        p.check_finite(source)?;
        Ok(p)
    }

    /// Every prescribed number finite (a NaN load gave an all-NaN
    /// solution reported as max |u| = 0).
    fn check_finite(&self, source: &str) -> Result<()> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let bad = |what: String, v: &[f64]| {
            Err(Error::input(format!(
                "{source}: {what}: {v:?} is not finite"
            )))
        };
        for (k, d) in self.dirichlet.iter().enumerate() {
            if !finite(&d.displacement) {
                return bad(format!("dirichlet[{k}]: displacement"), &d.displacement);
            }
        }
        for (k, p) in self.pressure.iter().enumerate() {
            if let Some(v) = p.value.filter(|v| !v.is_finite()) {
                return bad(format!("pressure[{k}]: value"), &[v]);
            }
        }
        for (k, t) in self.traction.iter().enumerate() {
            if !finite(&t.vector) {
                return bad(format!("traction[{k}]: vector"), &t.vector);
            }
        }
        for (k, b) in self.body_force.iter().enumerate() {
            if !finite(&b.vector) {
                return bad(format!("body_force[{k}]: vector"), &b.vector);
            }
        }
        Ok(())
    }

    pub fn read(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let base = path.parent().unwrap_or(std::path::Path::new(""));
        Self::from_toml(&text, &path.display().to_string(), base)
    }
}

impl Materials {
    /// The material map, checked against the regions present in the mesh:
    /// every listed region exists, every region present has a material.
    pub fn map(&self, mesh: &TetMesh) -> Result<MaterialMap> {
        let present = mesh.regions_present();
        let mut by_region = BTreeMap::new();
        for (k, m) in &self.region {
            let r: i32 = k.parse().map_err(|_| {
                Error::input(format!("materials.region.{k}: region labels are integers"))
            })?;
            if !present.contains(&r) {
                return Err(Error::input(format!(
                    "materials.region.{r}: the mesh has no region {r} (regions present: {present:?})"
                )));
            }
            m.check()
                .map_err(|e| Error::input(format!("materials.region.{r}: {e}")))?;
            by_region.insert(r, *m);
        }
        if let Some(m) = &self.default {
            m.check()
                .map_err(|e| Error::input(format!("materials.default: {e}")))?;
        }
        let map = MaterialMap {
            default: self.default,
            by_region,
        };
        if let Some(r) = present.iter().find(|r| map.get(**r).is_none()) {
            return Err(Error::input(format!(
                "region {r} of the mesh has no material: add [materials.region.{r}] or [materials.default]"
            )));
        }
        Ok(map)
    }
}

/// Everything assembled from a problem on a mesh: the load vector, Dirichlet set and materials.
pub struct Setup {
    pub lame: Vec<(f64, f64)>,
    pub rhs: Vec<f64>,
    pub dirichlet: Dirichlet,
    pub alpha: f64,
}

/// The materials, Dirichlet set and load vector of a problem on a mesh;
/// errors name the entry at fault.
pub fn setup(problem: &Problem, mesh: &TetMesh) -> Result<Setup> {
    let lame = problem
        .materials
        .map(mesh)?
        .lame_per_tet(&mesh.regions, mesh.tets.len())?;
    if !(problem.alpha >= 0.0 && problem.alpha.is_finite()) {
        return Err(Error::input(format!(
            "alpha = {} must be a finite number ≥ 0",
            problem.alpha
        )));
    }
    let ctx = Context::new(mesh);
    let dirichlet = problem.dirichlet_set(&ctx)?;
    let rhs = problem.load_vector(&ctx)?;
    if dirichlet.n_constrained() == 0 && problem.alpha == 0.0 {
        return Err(Error::input(
            "the problem is singular: no [[dirichlet]] set and alpha = 0 leave rigid motions free; \
             add a Dirichlet set or alpha > 0",
        ));
    }
    let free = dirichlet.free_rigid_motions(&mesh.vertices);
    if free > 0 && problem.alpha == 0.0 {
        return Err(Error::input(format!(
            "the problem is singular: the [[dirichlet]] sets leave {free} rigid motion(s) of the mesh free \
             (one fixed node leaves it free to turn about that node, nodes on a line to turn about the line); \
             fix more nodes, not all on one line, or add alpha > 0"
        )));
    }
    Ok(Setup {
        lame,
        rhs,
        dirichlet,
        alpha: problem.alpha,
    })
}

impl Problem {
    /// Every `[[dirichlet]]` entry's components on every node it selects;
    /// two entries that prescribe different values to the same dof are
    /// refused (neither may silently win).
    fn dirichlet_set(&self, ctx: &Context) -> Result<Dirichlet> {
        let mut dirichlet = Dirichlet::new(ctx.mesh.vertices.len());
        let mut by = vec![usize::MAX; 3 * ctx.mesh.vertices.len()];
        for (k, d) in self.dirichlet.iter().enumerate() {
            let what = format!("dirichlet[{k}]");
            let nodes = d.select.nodes(ctx, &what)?;
            let comps = d.components(&what)?;
            let mut count = 0;
            for (i, _) in nodes.iter().enumerate().filter(|(_, &s)| s) {
                for &c in &comps {
                    let dof = 3 * i + c;
                    if let Some(old) = dirichlet.value(dof).filter(|&v| v != d.displacement[c]) {
                        return Err(Error::input(format!(
                            "{what}: node {i} component {} is prescribed {} here and {old} by dirichlet[{}]; \
                             make the selections disjoint or the values equal",
                            ["x", "y", "z"][c],
                            d.displacement[c],
                            by[dof]
                        )));
                    }
                    dirichlet.set_dof(i, c, d.displacement[c]);
                    by[dof] = k;
                }
                count += 1;
            }
            if count == 0 {
                return Err(Error::input(format!(
                    "{what}: the selection matches no node"
                )));
            }
        }
        Ok(dirichlet)
    }

    /// The pressures, tractions and body forces, assembled (`fem::loads`).
    fn load_vector(&self, ctx: &Context) -> Result<Vec<f64>> {
        let mesh = ctx.mesh;
        let boundary = topology::boundary_triangles(mesh);
        let mut rhs = vec![0.0; 3 * mesh.vertices.len()];
        for (k, p) in self.pressure.iter().enumerate() {
            let what = format!("pressure[{k}]");
            let faces = p.select.faces(ctx, &boundary, &what)?;
            loads::add_pressure(&mesh.vertices, &faces, &p.field(mesh, &what)?, &mut rhs);
        }
        for (k, t) in self.traction.iter().enumerate() {
            let faces = t.select.faces(ctx, &boundary, &format!("traction[{k}]"))?;
            loads::add_traction(&mesh.vertices, &faces, Vector3::from(t.vector), &mut rhs);
        }
        for (k, b) in self.body_force.iter().enumerate() {
            if let Some(r) = b.region {
                if !(0..mesh.tets.len()).any(|t| mesh.region(t) == r) {
                    return Err(Error::input(format!(
                        "body_force[{k}]: the mesh has no region {r}"
                    )));
                }
            }
            loads::add_body_force(
                &mesh.vertices,
                &mesh.tets,
                |e| b.region.is_none_or(|r| mesh.region(e) == r),
                Vector3::from(b.vector),
                &mut rhs,
            );
        }
        Ok(rhs)
    }
}

impl DirichletSpec {
    /// The prescribed components (x, y, z: 0, 1, 2), all three by default.
    fn components(&self, what: &str) -> Result<Vec<usize>> {
        let Some(cs) = &self.components else {
            return Ok(vec![0, 1, 2]);
        };
        if cs.is_empty() {
            return Err(Error::input(format!(
                "{what}: components = [] prescribes nothing; list some of \"x\", \"y\", \"z\" or leave it out (all three)"
            )));
        }
        cs.iter()
            .map(|c| match c.as_str() {
                "x" => Ok(0),
                "y" => Ok(1),
                "z" => Ok(2),
                o => Err(Error::input(format!(
                    "{what}: unknown component '{o}' (use x, y, z)"
                ))),
            })
            .collect()
    }
}

impl PressureSpec {
    /// The nodal pressure: the constant `value` or the point data `field`.
    fn field(&self, mesh: &TetMesh, what: &str) -> Result<Vec<f64>> {
        let n = mesh.vertices.len();
        match (&self.value, &self.field) {
            (Some(v), None) => Ok(vec![*v; n]),
            (None, Some(name)) => {
                let a = crate::mesh::select::scalar_point_data(mesh, name, what)?;
                let f: Vec<f64> = (0..n).map(|i| a.values.get_f64(i)).collect();
                if let Some(i) = f.iter().position(|x| !x.is_finite()) {
                    return Err(Error::input(format!(
                        "{what}: field '{name}' is {} at node {i}",
                        f[i]
                    )));
                }
                Ok(f)
            }
            _ => Err(Error::input(format!(
                "{what}: give exactly one of 'value' or 'field'"
            ))),
        }
    }
}

/// Result of [`solve_problem`].
pub struct Solution {
    pub displacement: Vec<Vector3<f64>>,
    pub fields: super::post::ElementFields,
    /// The solver, with its timings and fill.
    pub elasticity: Elasticity,
    pub constrained_dofs: usize,
}

/// Set up and solve a problem on a mesh.
pub fn solve_problem(problem: &Problem, mesh: &TetMesh) -> Result<Solution> {
    let s = setup(problem, mesh)?;
    let mut el = Elasticity::new(mesh.vertices.len(), &mesh.tets)?;
    let constrained_dofs = s.dirichlet.n_constrained();
    let u = el.solve(&mesh.vertices, &s.lame, s.alpha, s.rhs, &s.dirichlet)?;
    let fields = super::post::element_fields(&mesh.vertices, &mesh.tets, &s.lame, &u);
    Ok(Solution {
        displacement: u,
        fields,
        elasticity: el,
        constrained_dofs,
    })
}
