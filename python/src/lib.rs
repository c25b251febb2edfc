//! `masque._masque`: the library's entry points for Python. Each function
//! converts its arguments (numpy arrays, paths), calls the one library
//! function the CLI command calls, with the GIL released, and returns arrays
//! and the report as the JSON text `--json` prints (the Python package
//! `masque` parses it, checks arguments and converts mesh objects).

use masque::io::landmarks::Landmark;
use masque::mesh::{topology, TetMesh, TriMesh};
use nalgebra::Point3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// masque's errors as Python's: bad input `ValueError`, a file the system
/// refused `OSError`, a numerical failure `RuntimeError`; the CLI's message.
fn py_err(e: masque::Error) -> PyErr {
    match e {
        masque::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        masque::Error::Numerical(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// An `(n, 3)` float array as points, or why not.
fn points(a: &PyReadonlyArray2<f64>, what: &str) -> PyResult<Vec<Point3<f64>>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: points must have shape (n, 3), not {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| Point3::new(r[0], r[1], r[2]))
        .collect())
}

/// An `(m, K)` integer array as cells, each index checked against `n`.
fn cells<const K: usize>(
    a: &PyReadonlyArray2<i64>,
    n: usize,
    what: &str,
) -> PyResult<Vec<[usize; K]>> {
    let v = a.as_array();
    if v.ncols() != K {
        return Err(PyValueError::new_err(format!(
            "{what}: cells must have shape (m, {K}), not {:?}",
            v.shape()
        )));
    }
    v.rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            let mut c = [0usize; K];
            for (k, &x) in r.iter().enumerate() {
                if x < 0 || x as usize >= n {
                    return Err(PyValueError::new_err(format!(
                        "{what}: cell {i} has the vertex index {x}, out of range ({n} points)"
                    )));
                }
                c[k] = x as usize;
            }
            Ok(c)
        })
        .collect()
}

/// A mesh argument: a path (a tet mesh's labels and fields kept), or a
/// `(points, cells)` pair — triangles for a surface, tets for a volume.
#[derive(FromPyObject)]
enum MeshArg<'py> {
    Path(PathBuf),
    Arrays(PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, i64>),
}

impl MeshArg<'_> {
    /// As a surface, validated (finite coordinates, indices), vertices
    /// merged as the CLI merges them.
    fn surface(&self, what: &str) -> PyResult<TriMesh> {
        let mut m = match self {
            MeshArg::Path(p) => masque::io::read_surface(p).map_err(py_err)?,
            MeshArg::Arrays(p, t) => {
                let v = points(p, what)?;
                let t = cells::<3>(t, v.len(), what)?;
                if t.is_empty() {
                    return Err(PyValueError::new_err(format!("{what}: no triangles")));
                }
                let m = TriMesh::new(v, t);
                m.validate(what).map_err(py_err)?;
                m
            }
        };
        topology::merge_duplicate_vertices(&mut m, 0.0);
        Ok(m)
    }

    /// As a tet mesh, validated (indices, no inverted tet).
    fn tets(&self, what: &str) -> PyResult<TetMesh> {
        match self {
            MeshArg::Path(p) => masque::io::read_tet_mesh(p).map_err(py_err),
            MeshArg::Arrays(p, t) => {
                let v = points(p, what)?;
                let t = cells::<4>(t, v.len(), what)?;
                if t.is_empty() {
                    return Err(PyValueError::new_err(format!("{what}: no tetrahedra")));
                }
                let m = TetMesh::new(v, t);
                m.validate(what).map_err(py_err)?;
                Ok(m)
            }
        }
    }
}

type Points<'py> = Bound<'py, PyArray2<f64>>;
type Cells<'py> = Bound<'py, PyArray2<i64>>;

fn to_points<'py>(py: Python<'py>, v: &[Point3<f64>]) -> Points<'py> {
    let flat: Vec<f64> = v.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    Array2::from_shape_vec((v.len(), 3), flat)
        .expect("n × 3")
        .into_pyarray(py)
}

fn to_cells<'py, const K: usize>(py: Python<'py>, c: &[[usize; K]]) -> Cells<'py> {
    let flat: Vec<i64> = c.iter().flat_map(|t| t.map(|i| i as i64)).collect();
    Array2::from_shape_vec((c.len(), K), flat)
        .expect("m × K")
        .into_pyarray(py)
}

/// The point data of a mesh as a dict of arrays (n × components).
fn point_data<'py>(
    py: Python<'py>,
    data: &masque::mesh::Attributes,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for a in &data.point {
        let n = a.values.len() / a.components.max(1);
        let v: Vec<f64> = (0..a.values.len()).map(|i| a.values.get_f64(i)).collect();
        if a.components == 1 {
            d.set_item(&a.name, PyArray1::from_vec(py, v))?;
        } else {
            let arr = Array2::from_shape_vec((n, a.components), v).expect("n × c");
            d.set_item(&a.name, arr.into_pyarray(py))?;
        }
    }
    Ok(d)
}

/// A Python progress callback, called with the GIL; the first exception it
/// raises stops the calls and is raised when the work is done.
struct Progress {
    callback: Option<PyObject>,
    error: std::sync::Mutex<Option<PyErr>>,
}

impl Progress {
    fn new(callback: Option<PyObject>) -> Self {
        Progress {
            callback,
            error: std::sync::Mutex::new(None),
        }
    }

    fn tell(&self, args: (usize, usize, f64)) {
        let Some(cb) = &self.callback else { return };
        let mut error = self.error.lock().unwrap();
        if error.is_none() {
            Python::with_gil(|py| {
                if let Err(e) = cb.call1(py, args) {
                    *error = Some(e);
                }
            });
        }
    }

    fn finish(self) -> PyResult<()> {
        match self.error.into_inner().unwrap() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[pyfunction]
fn read_surface(py: Python<'_>, path: PathBuf) -> PyResult<(Points<'_>, Cells<'_>)> {
    // Merged, as every command takes a surface (an STL is a triangle soup).
    let mut m = masque::io::read_surface(&path).map_err(py_err)?;
    topology::merge_duplicate_vertices(&mut m, 0.0);
    Ok((to_points(py, &m.vertices), to_cells(py, &m.triangles)))
}

#[pyfunction]
fn read_tet_mesh(
    py: Python<'_>,
    path: PathBuf,
) -> PyResult<(Points<'_>, Cells<'_>, Bound<'_, PyDict>)> {
    let m = masque::io::read_tet_mesh(&path).map_err(py_err)?;
    Ok((
        to_points(py, &m.vertices),
        to_cells(py, &m.tets),
        point_data(py, &m.data)?,
    ))
}

#[pyfunction]
fn write_surface(path: PathBuf, surface: MeshArg<'_>) -> PyResult<()> {
    let m = surface.surface("surface")?;
    masque::io::check_output(&path, masque::io::Output::Surface).map_err(py_err)?;
    masque::io::write_surface(&path, &m).map_err(py_err)
}

#[pyfunction]
fn write_tet_mesh(path: PathBuf, mesh: MeshArg<'_>) -> PyResult<()> {
    let m = mesh.tets("mesh")?;
    masque::io::check_output(&path, masque::io::Output::TetMesh).map_err(py_err)?;
    masque::io::write_tet_mesh(&path, &m).map_err(py_err)
}

/// Signed distance to `surface` at `queries` (negative inside).
#[pyfunction]
#[pyo3(signature = (surface, queries, sign = "auto"))]
fn signed_distance<'py>(
    py: Python<'py>,
    surface: MeshArg<'py>,
    queries: PyReadonlyArray2<'py, f64>,
    sign: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    use masque::geometry::{SignMethod, SignedDistance};
    let s = surface.surface("surface")?;
    let q = points(&queries, "queries")?;
    if q.iter().any(|p| !p.coords.iter().all(|x| x.is_finite())) {
        return Err(PyValueError::new_err("queries: a coordinate is not finite"));
    }
    let sign = match sign {
        "auto" => None,
        "winding" => Some(SignMethod::WindingNumber),
        "pseudonormal" => Some(SignMethod::Pseudonormal),
        other => {
            return Err(PyValueError::new_err(format!(
                "sign '{other}': give auto, winding or pseudonormal"
            )))
        }
    };
    let d = py
        .allow_threads(|| {
            let sd = match sign {
                None => SignedDistance::auto(&s),
                Some(m) => SignedDistance::new(&s, m),
            }?;
            Ok::<_, masque::Error>(masque::geometry::Domain::inside(sd).distances(&q))
        })
        .map_err(py_err)?;
    Ok(PyArray1::from_vec(py, d))
}

/// Distances between two surfaces (`masque distance --json`).
#[pyfunction]
#[pyo3(signature = (a, b, resolution = None))]
fn distance(
    py: Python<'_>,
    a: MeshArg<'_>,
    b: MeshArg<'_>,
    resolution: Option<f64>,
) -> PyResult<String> {
    let ma = a.surface("a")?;
    let mb = b.surface("b")?;
    let diag = ma.bounds().map(|(l, h)| (h - l).norm()).unwrap_or(1.0);
    let h = resolution.unwrap_or(diag / 200.0);
    if !(h > 0.0) {
        return Err(PyValueError::new_err("resolution must be positive"));
    }
    let d = py
        .allow_threads(|| masque::geometry::surface_distances(&ma, &mb, h))
        .map_err(py_err)?;
    json(&d)
}

/// Sphere wrapping (`masque wrap`): the wrapped surface and the report.
#[pyfunction]
#[pyo3(signature = (surface, *, iterations = 200, patience = 5, resolution = 5, start_level = None,
                    step = 0.015, refactor_every = 1, progress = None))]
#[allow(clippy::too_many_arguments)]
fn wrap<'py>(
    py: Python<'py>,
    surface: MeshArg<'py>,
    iterations: usize,
    patience: usize,
    resolution: usize,
    start_level: Option<usize>,
    step: f64,
    refactor_every: usize,
    progress: Option<PyObject>,
) -> PyResult<(Points<'py>, Cells<'py>, String)> {
    use masque::wrap::{self, WrapOptions};
    // As read from a file: the wrap takes the soup, unmerged, as the CLI.
    let ts = match &surface {
        MeshArg::Path(p) => masque::io::read_surface(p).map_err(py_err)?,
        MeshArg::Arrays(..) => surface.surface("surface")?,
    };
    wrap::check_input(&ts).map_err(py_err)?;
    let opts = WrapOptions {
        max_iterations: iterations,
        patience,
        resolution,
        start_level,
        step,
        refactor: wrap::Refactor {
            every: refactor_every,
            ..Default::default()
        },
        ..Default::default()
    };
    let progress = Progress::new(progress);
    let w = py
        .allow_threads(|| {
            wrap::wrap(&ts, &opts, &|it, _| {
                progress.tell((it.iteration, opts.max_iterations, it.clamped_fraction));
            })
        })
        .map_err(py_err)?;
    progress.finish()?;
    let report = json(&w.report)?;
    Ok((
        to_points(py, &w.surface.vertices),
        to_cells(py, &w.surface.triangles),
        report,
    ))
}

/// Elastic shape matching (`masque match`): the matched mesh, its point
/// data (`displacement`, `signed_distance`) and the report.
#[pyfunction]
#[pyo3(signature = (template, target, *, outside_of = None, max_iter = 400, spacing = None,
                    metric = "fixed", refactor_every = 10, grid_reach = "local", align = false,
                    exclude_patch = Vec::new(), progress = None))]
#[allow(clippy::too_many_arguments)]
fn match_<'py>(
    py: Python<'py>,
    template: MeshArg<'py>,
    target: MeshArg<'py>,
    outside_of: Option<MeshArg<'py>>,
    max_iter: usize,
    spacing: Option<f64>,
    metric: &str,
    refactor_every: usize,
    grid_reach: &str,
    align: bool,
    exclude_patch: Vec<String>,
    progress: Option<PyObject>,
) -> PyResult<(Points<'py>, Cells<'py>, Bound<'py, PyDict>, String)> {
    use masque::geometry::{Domain, SignedDistance};
    use masque::matching::{match_onto, GridSpacing, MatchOptions, OntoOptions, Reach};
    let template = template.tets("template")?;
    let outer = target.surface("target")?;
    let inner = outside_of.map(|s| s.surface("outside_of")).transpose()?;
    let exclude = exclude_patch
        .iter()
        .map(|s| {
            masque::mesh::labels::patch_number(s).ok_or_else(|| {
                PyValueError::new_err(format!("exclude_patch '{s}': not a patch number nor name"))
            })
        })
        .collect::<PyResult<Vec<i32>>>()?;
    let refactor = match metric {
        "fixed" => 0,
        "updated" => refactor_every.max(1),
        m => {
            return Err(PyValueError::new_err(format!(
                "metric '{m}': give fixed or updated"
            )))
        }
    };
    let reach = match grid_reach {
        "local" => Reach::Local,
        "global" => Reach::Global,
        "dense" => Reach::Dense,
        r => {
            return Err(PyValueError::new_err(format!(
                "grid_reach '{r}': give local, global or dense"
            )))
        }
    };
    if spacing.is_some_and(|h| !(h > 0.0)) {
        return Err(PyValueError::new_err("spacing must be positive"));
    }
    let opts = OntoOptions {
        matching: MatchOptions {
            max_iterations: max_iter,
            refactor_every: refactor,
            exclude_patches: exclude,
            ..Default::default()
        },
        spacing: spacing.map_or(GridSpacing::default(), GridSpacing::Absolute),
        align,
        measure: true,
        reach,
    };
    let progress = Progress::new(progress);
    let sm = py
        .allow_threads(|| {
            let o = SignedDistance::auto(&outer)?;
            let (dom, surfaces) = match &inner {
                None => (Domain::inside(o), outer.clone()),
                Some(t) => (
                    Domain::between(o, SignedDistance::auto(t)?)?,
                    masque::matching::concatenate(&[&outer, t]),
                ),
            };
            match_onto(&template, &dom, &surfaces, &opts, &|it| {
                progress.tell((it.iteration, max_iter, it.error));
            })
        })
        .map_err(py_err)?;
    progress.finish()?;
    let report = json(&sm.report(None))?;
    let m = sm.matched.labelled_mesh();
    Ok((
        to_points(py, &m.vertices),
        to_cells(py, &m.tets),
        point_data(py, &m.data)?,
        report,
    ))
}

/// The osteotomy prediction (`masque osteotomy`): the report, and the
/// output folder written when `out` is given.
#[pyfunction]
#[pyo3(signature = (mask, *, plan_path = None, plan_json = None, landmarks_path = None,
                    landmarks = None, sweep = None, out = None, render = false, force = false))]
#[allow(clippy::too_many_arguments)]
fn osteotomy(
    py: Python<'_>,
    mask: MeshArg<'_>,
    plan_path: Option<PathBuf>,
    plan_json: Option<String>,
    landmarks_path: Option<PathBuf>,
    landmarks: Option<Vec<(String, Option<String>, [f64; 3])>>,
    sweep: Option<String>,
    out: Option<PathBuf>,
    render: bool,
    force: bool,
) -> PyResult<(String, Vec<String>)> {
    use masque::osteotomy::{predict, Plan, Sweep};
    let mesh = mask.tets("mask")?;
    let mask_source = match &mask {
        MeshArg::Path(p) => p.display().to_string(),
        MeshArg::Arrays(..) => "(arrays)".to_string(),
    };
    let plan = match (plan_path, plan_json) {
        (Some(p), None) => Plan::read(&p),
        (None, Some(j)) => {
            // A dict is the plan file's tables: JSON → TOML, then read as a file is.
            let v: serde_json::Value = serde_json::from_str(&j)
                .map_err(|e| PyValueError::new_err(format!("the plan: {e}")))?;
            let t = toml::Value::try_from(v)
                .and_then(|v| toml::to_string(&v))
                .map_err(|e| PyValueError::new_err(format!("the plan is not a TOML table: {e}")))?;
            Plan::from_toml(&t, "the plan", &std::env::current_dir()?)
        }
        _ => {
            return Err(PyValueError::new_err(
                "give the plan as a path or as a dict",
            ))
        }
    }
    .map_err(py_err)?;
    let lms = match (landmarks_path, landmarks) {
        (Some(p), _) => masque::io::landmarks::read(&p).map_err(py_err)?,
        (None, Some(l)) => to_landmarks(l)?,
        (None, None) => match &plan.landmarks {
            Some(l) => masque::io::landmarks::read(&plan.base.join(&l.file)).map_err(py_err)?,
            None => Vec::new(),
        },
    };
    let sweep = sweep
        .as_deref()
        .map(Sweep::parse)
        .transpose()
        .map_err(py_err)?;
    if let Some(o) = &out {
        masque::io::check_folder(o, "osteotomy", force).map_err(py_err)?;
    }
    // What the command says on stderr: its warnings go to Python's.
    let said = std::sync::Mutex::new(Vec::new());
    let text = py
        .allow_threads(|| {
            let say = |s: String| {
                if s.trim_start().starts_with("warning") {
                    said.lock().unwrap().push(s.trim().to_string());
                }
            };
            let mut outcome = predict(&mesh, &mask_source, &plan, &lms, sweep.as_ref(), &say)?;
            if let Some(o) = &out {
                let staged = masque::io::Staged::new(o, "osteotomy", force)?;
                outcome.write_as(staged.path(), o, render)?;
                staged.commit()?;
            }
            outcome.report_json()
        })
        .map_err(py_err)?;
    Ok((text, said.into_inner().unwrap()))
}

fn to_landmarks(l: Vec<(String, Option<String>, [f64; 3])>) -> PyResult<Vec<Landmark>> {
    l.into_iter()
        .map(|(name, surface, p)| {
            if !p.iter().all(|x| x.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "landmark '{name}': a coordinate is not finite"
                )));
            }
            Ok(Landmark {
                name,
                surface,
                point: p.into(),
            })
        })
        .collect()
}

/// A phantom database (`masque phantom`) written to `out`; its subjects.
#[pyfunction]
#[pyo3(signature = (out, *, subjects = 26, seed = 1, level = 5, layers = None, force = false))]
fn phantom(
    py: Python<'_>,
    out: PathBuf,
    subjects: usize,
    seed: u64,
    level: usize,
    layers: Option<usize>,
    force: bool,
) -> PyResult<String> {
    if !(2..=6).contains(&level) {
        return Err(PyValueError::new_err("level must be between 2 and 6"));
    }
    if layers.is_some_and(|l| !(1..=12).contains(&l)) {
        return Err(PyValueError::new_err("layers must be between 1 and 12"));
    }
    if subjects == 0 {
        return Err(PyValueError::new_err("subjects must be at least 1"));
    }
    let db = py
        .allow_threads(|| {
            masque::io::own_folder(&out, "phantom", force)?;
            masque::phantom::write_database_layers(&out, subjects, seed, level, layers, &|_, _| {})
        })
        .map_err(py_err)?;
    json(&db.subject)
}

/// A face predicted for an unknown skull (`masque reconstruct`), written to
/// `out`: the face and the report.
#[pyfunction]
#[pyo3(signature = (db, skull, out, *, reference = None, weights = "mean", bmi = None, wrap = false,
                    align = false, units = "auto", poisson = masque::craniofacial::transport::POISSON,
                    cache = None, force = false))]
#[allow(clippy::too_many_arguments)]
fn reconstruct<'py>(
    py: Python<'py>,
    db: PathBuf,
    skull: PathBuf,
    out: PathBuf,
    reference: Option<String>,
    weights: &str,
    bmi: Option<f64>,
    wrap: bool,
    align: bool,
    units: &str,
    poisson: f64,
    cache: Option<PathBuf>,
    force: bool,
) -> PyResult<(Points<'py>, Cells<'py>, String)> {
    use masque::craniofacial::predict::{reconstruct, ReconstructOptions, Units, Weighting};
    use masque::craniofacial::{cache::Cache, Members};
    let weighting = match (bmi, weights) {
        (Some(b), _) => Weighting::Bmi(b),
        (None, "skull") => Weighting::Skull,
        (None, "mean") => Weighting::Mean,
        (None, w) => {
            return Err(PyValueError::new_err(format!(
                "weights '{w}': give mean or skull"
            )))
        }
    };
    let opts = ReconstructOptions {
        reference,
        weighting,
        wrap,
        align,
        units: Units::parse(units).map_err(py_err)?,
        poisson,
        ..Default::default()
    };
    let (face, report) = py
        .allow_threads(|| {
            masque::io::check_study_folder(&out, "reconstruct", force, &[&db, &skull])?;
            let members = Members::read(&db)?;
            let s = masque::io::read_surface(&skull)?;
            // The memory checked before an earlier run's outputs are replaced.
            masque::craniofacial::predict::footprint(&members, &opts)?
                .check("the reconstruction")?;
            let cache_dir = cache.clone().unwrap_or_else(|| out.join("cache"));
            let mut inputs = members.files();
            inputs.push(&skull);
            let folder =
                masque::io::own_study_folder(
                    &out,
                    "reconstruct",
                    "report.json",
                    force,
                    &[&cache_dir],
                    &inputs,
                )?;
            let c = Cache::new(&cache_dir)?;
            let r = reconstruct(&members, &s, &opts, &c, &|_| {}).map_err(|e| match e {
                masque::Error::InvalidMesh { .. } => e.in_file(&skull),
                other => other,
            })?;
            r.write(&out)?;
            folder.done();
            let report = serde_json::to_string(&r.report()).expect("report serialises");
            Ok::<_, masque::Error>((r.prediction.face, report))
        })
        .map_err(py_err)?;
    Ok((
        to_points(py, &face.vertices),
        to_cells(py, &face.triangles),
        report,
    ))
}

/// Landmarks from any format masque reads: (name, surface, (x, y, z)) each.
#[pyfunction]
fn read_landmarks(path: PathBuf) -> PyResult<Vec<(String, Option<String>, [f64; 3])>> {
    Ok(masque::io::landmarks::read(&path)
        .map_err(py_err)?
        .into_iter()
        .map(|l| (l.name, l.surface, l.point.coords.into()))
        .collect())
}

/// Write landmarks in the format the extension names.
#[pyfunction]
fn write_landmarks(
    path: PathBuf,
    landmarks: Vec<(String, Option<String>, [f64; 3])>,
) -> PyResult<()> {
    let l = to_landmarks(landmarks)?;
    masque::io::check_output(&path, masque::io::Output::Landmarks).map_err(py_err)?;
    masque::io::landmarks::write(&path, &l).map_err(py_err)
}

#[pymodule]
fn _masque(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_surface, m)?)?;
    m.add_function(wrap_pyfunction!(read_tet_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(write_surface, m)?)?;
    m.add_function(wrap_pyfunction!(write_tet_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(signed_distance, m)?)?;
    m.add_function(wrap_pyfunction!(distance, m)?)?;
    m.add_function(wrap_pyfunction!(wrap, m)?)?;
    m.add_function(wrap_pyfunction!(match_, m)?)?;
    m.add_function(wrap_pyfunction!(osteotomy, m)?)?;
    m.add_function(wrap_pyfunction!(phantom, m)?)?;
    m.add_function(wrap_pyfunction!(reconstruct, m)?)?;
    m.add_function(wrap_pyfunction!(read_landmarks, m)?)?;
    m.add_function(wrap_pyfunction!(write_landmarks, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
