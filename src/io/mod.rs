//! Reading and writing meshes, chosen by file extension, in masque's frame
//! (`frame`: a file whose header says `SPACE=RAS` is converted to LPS).
//!
//! Surfaces: `.stl` (ascii/binary), `.obj`, `.ply` (ascii/binary), `.off`,
//! `.vtp`, `.vtk` (legacy POLYDATA or UNSTRUCTURED_GRID of triangles).
//! Volumes: `.vtu`, `.vtk` (legacy UNSTRUCTURED_GRID). Every writer is atomic:
//! it writes a temporary file beside the target and renames it, so a crash
//! never leaves a half-written result that looks complete.

pub mod frame;
pub mod landmarks;
mod obj;
mod off;
mod ply;
pub mod points;
mod scalar;
mod stl;
mod vtk;
pub mod vtk_read;

pub use ply::PlyFormat;
pub use stl::StlFormat;
pub use vtk::{read_vtk, write_image_data, VtkMesh};

use crate::error::{Error, Result};
use crate::mesh::{TetMesh, TriMesh};
use std::io::Write;
use std::path::{Path, PathBuf};

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

/// Read the whole file, refusing an empty one.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.is_empty() {
        return Err(Error::parse(path, None, "the file is empty"));
    }
    Ok(bytes)
}

/// Read a triangle surface. Vertices are used as stored (STL soups keep their
/// duplicated vertices: call `mesh::topology::merge_duplicate_vertices`).
/// The result is validated (indices, finite coordinates).
pub fn read_surface(path: &Path) -> Result<TriMesh> {
    let mut mesh = match extension(path).as_str() {
        "stl" => stl::read(path)?,
        "obj" => obj::read(path)?,
        "ply" => ply::read(path)?,
        "off" => off::read(path)?,
        "vtk" | "vtp" | "vtu" => match read_vtk(path)? {
            VtkMesh::Surface(s) => s,
            VtkMesh::Volume(_) => {
                return Err(Error::parse(
                    path,
                    None,
                    "holds tetrahedra, not a triangle surface (use it as a volume mesh)",
                ))
            }
        },
        other => {
            return Err(unknown_extension(
                path,
                other,
                "surface",
                "stl, obj, ply, off, vtp, vtk",
            ))
        }
    };
    if mesh.triangles.is_empty() {
        return Err(Error::parse(path, None, "contains no triangles"));
    }
    mesh.validate(&path.display().to_string())?;
    into_lps(declared_frame(path)?, &mut mesh.vertices, &mut mesh.data);
    Ok(mesh)
}

/// Read a tetrahedral mesh (`.vtu` or legacy `.vtk`), validated: indices in
/// range, finite coordinates, no inverted or zero-volume tet.
pub fn read_tet_mesh(path: &Path) -> Result<TetMesh> {
    let mesh = read_tet_mesh_unchecked(path)?;
    mesh.validate(&path.display().to_string())?;
    Ok(mesh)
}

/// Read a tet mesh checking only topology (indices, finiteness), not volume signs.
pub fn read_tet_mesh_unchecked(path: &Path) -> Result<TetMesh> {
    let mut mesh = match extension(path).as_str() {
        "vtu" | "vtk" => match read_vtk(path)? {
            VtkMesh::Volume(m) => m,
            VtkMesh::Surface(_) => {
                return Err(Error::parse(
                    path,
                    None,
                    "holds no tetrahedra (a surface mesh was found)",
                ))
            }
        },
        other => {
            return Err(unknown_extension(
                path,
                other,
                "tetrahedral mesh",
                "vtu, vtk",
            ))
        }
    };
    if mesh.tets.is_empty() {
        return Err(Error::parse(path, None, "contains no tetrahedra"));
    }
    mesh.validate_topology(&path.display().to_string())?;
    into_lps(declared_frame(path)?, &mut mesh.vertices, &mut mesh.data);
    Ok(mesh)
}

/// Write a surface, format by extension (`.stl` is written binary).
pub fn write_surface(path: &Path, mesh: &TriMesh) -> Result<()> {
    match extension(path).as_str() {
        "stl" => atomic_write(path, |w| stl::write(w, mesh, StlFormat::Binary)),
        "obj" => atomic_write(path, |w| obj::write(w, mesh)),
        "ply" => atomic_write(path, |w| ply::write(w, mesh, PlyFormat::BinaryLittleEndian)),
        "off" => atomic_write(path, |w| off::write(w, mesh)),
        "vtp" | "vtk" => vtk::write_surface(path, mesh),
        other => Err(unknown_extension(
            path,
            other,
            "surface",
            "stl, obj, ply, off, vtp, vtk",
        )),
    }
}

/// Write a tet mesh (`.vtu` XML or legacy `.vtk`).
pub fn write_tet_mesh(path: &Path, mesh: &TetMesh) -> Result<()> {
    match extension(path).as_str() {
        "vtu" | "vtk" => vtk::write_volume(path, mesh),
        other => Err(unknown_extension(
            path,
            other,
            "tetrahedral mesh",
            "vtu, vtk",
        )),
    }
}

/// Write a surface in an explicit STL or PLY encoding.
pub fn write_stl(path: &Path, mesh: &TriMesh, format: StlFormat) -> Result<()> {
    atomic_write(path, |w| stl::write(w, mesh, format))
}
pub fn write_ply(path: &Path, mesh: &TriMesh, format: PlyFormat) -> Result<()> {
    atomic_write(path, |w| ply::write(w, mesh, format))
}

fn unknown_extension(path: &Path, ext: &str, what: &str, known: &str) -> Error {
    Error::input(format!(
        "{}: cannot tell the {what} format from the extension '{ext}' (known: {known})",
        path.display()
    ))
}

/// What an output path is for: each kind is written in the formats its
/// extensions name, and a command checks its outputs with
/// [`check_output`] before any work (a wrong extension used to be found
/// after minutes of it, or ignored: `sdf --out g.csv` wrote VTI XML).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// A triangle surface: stl, obj, ply, off, vtp, vtk.
    Surface,
    /// A surface that carries point data (fields): vtp, vtk.
    SurfaceWithData,
    /// A tet mesh: vtu, vtk.
    TetMesh,
    /// A picture: png.
    Png,
    /// A signed-distance grid: vti.
    Grid,
    /// A table: csv.
    Csv,
    /// A table a person reads or a spreadsheet opens: md, txt, csv.
    Table,
    /// A model or report: json.
    Json,
    /// Landmarks: csv, mrk.json (Slicer markups), fcsv, pp (MeshLab).
    Landmarks,
}

impl Output {
    fn extensions(self) -> &'static [&'static str] {
        match self {
            Output::Surface => &["stl", "obj", "ply", "off", "vtp", "vtk"],
            Output::SurfaceWithData => &["vtp", "vtk"],
            Output::TetMesh => &["vtu", "vtk"],
            Output::Png => &["png"],
            Output::Grid => &["vti"],
            Output::Csv => &["csv"],
            Output::Table => &["md", "txt", "csv"],
            Output::Json => &["json"],
            Output::Landmarks => &["csv", "json", "fcsv", "pp"],
        }
    }
}

/// Refuse an output path whose extension is not one of `kind`'s.
pub fn check_output(path: &Path, kind: Output) -> Result<()> {
    if path.is_dir() {
        return Err(Error::input(format!(
            "{}: a folder, not a file: give the output file's name",
            path.display()
        )));
    }
    let ext = extension(path);
    let known = kind.extensions();
    if known.contains(&ext.as_str()) {
        return Ok(());
    }
    Err(Error::input(format!(
        "{}: the output must end in .{} (got '{}')",
        path.display(),
        known.join(", ."),
        if ext.is_empty() { "no extension" } else { &ext }
    )))
}

/// A file that goes with the output `out`, named `<out>.<what>` — one
/// convention for every side file: `m.vtu.report.json`,
/// `m.vtu.convergence.png`, `w.vtp.input.png`.
pub fn side_file(out: &Path, what: &str) -> PathBuf {
    let mut name = out.as_os_str().to_os_string();
    name.push(".");
    name.push(what);
    PathBuf::from(name)
}

/// Write through a temporary file in the target's directory, then rename.
/// A missing folder is created (every command the same way), and an error
/// names the path.
pub fn atomic_write(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    // Unique per process and per call: two threads of one study may write
    // the same unit (the same bytes) at once, each through its own file.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.{}.{call}.tmp", std::process::id()));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        f(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// The file a command leaves in an output folder it owns, naming itself.
pub const FOLDER_MARKER: &str = ".masque";

/// Make `dir` the output folder of `masque COMMAND`, empty: a folder that
/// command wrote before (its [`FOLDER_MARKER`] names it) is emptied, so
/// that no file of an earlier run (a sweep, a series step, a subject)
/// stays beside the new ones and looks current; any other folder that is
/// not empty is refused unless `force`. A path that is a file is refused.
/// [`check_folder`] makes the same checks without touching anything, for
/// before the work. Returns whether it replaced what was there (the CLI
/// says so).
pub fn own_folder(dir: &Path, command: &str, force: bool) -> Result<bool> {
    let existing = check_folder(dir, command, force)?;
    if existing {
        std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    write_text(&dir.join(FOLDER_MARKER), &format!("{command}\n"))?;
    Ok(existing)
}

/// An output folder written whole or not at all: the files go into a
/// hidden sibling (`.<name>.partial-<pid>`), swapped in for the folder by
/// [`Staged::commit`] once the last is written. A run killed before leaves
/// the earlier output as it was (its sibling is removed by the next run);
/// one that fails removes its sibling. The folder must be one
/// [`own_folder`] would accept.
pub struct Staged {
    dir: PathBuf,
    tmp: PathBuf,
    existing: bool,
    committed: bool,
}

impl Staged {
    /// Check `dir` as [`own_folder`] does and make the staging sibling.
    /// A missing parent folder is created. Refused: a `dir` that is a file,
    /// or a non-empty folder another command wrote (unless `force`).
    pub fn new(dir: &Path, command: &str, force: bool) -> Result<Staged> {
        let (parent, name) = Self::parent_and_name(dir)?;
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        Self::recover(dir, &parent, &name)?;
        let existing = check_folder(dir, command, force)?;
        let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        }
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        write_text(&tmp.join(FOLDER_MARKER), &format!("{command}\n"))?;
        Ok(Staged {
            dir: dir.to_path_buf(),
            tmp,
            existing,
            committed: false,
        })
    }

    fn parent_and_name(dir: &Path) -> Result<(PathBuf, String)> {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .ok_or_else(|| Error::input(format!("{}: not a folder name", dir.display())))?;
        let parent = match dir.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Ok((parent, name))
    }

    /// What a killed run left: a folder moved aside by a commit that did
    /// not finish goes back (when the folder is missing), and the staging
    /// siblings of runs no longer alive are removed.
    fn recover(dir: &Path, parent: &Path, name: &str) -> Result<()> {
        let aside = parent.join(format!(".{name}.old"));
        if aside.exists() {
            if dir.exists() {
                std::fs::remove_dir_all(&aside).map_err(|e| Error::io(&aside, e))?;
            } else {
                std::fs::rename(&aside, dir).map_err(|e| Error::io(dir, e))?;
            }
        }
        let prefix = format!(".{name}.partial-");
        for e in std::fs::read_dir(parent).map_err(|e| Error::io(parent, e))? {
            let Ok(e) = e else { continue };
            let file = e.file_name().to_string_lossy().to_string();
            let Some(pid) = file.strip_prefix(&prefix) else {
                continue;
            };
            let alive = Path::new("/proc").join(pid).exists() && pid != "self";
            if !alive {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        Ok(())
    }

    /// Where to write the files now.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The folder the files will have once committed.
    pub fn target(&self) -> &Path {
        &self.dir
    }

    /// Put the staged folder in place of the earlier output: the earlier
    /// one renamed aside, the staged one renamed in, the earlier one
    /// removed — at every moment one whole folder is at the target or
    /// aside (restored by the next run). Whether there was an earlier one.
    pub fn commit(mut self) -> Result<bool> {
        let (parent, name) = Self::parent_and_name(&self.dir)?;
        let aside = parent.join(format!(".{name}.old"));
        let had = self.dir.exists();
        if had {
            std::fs::rename(&self.dir, &aside).map_err(|e| Error::io(&self.dir, e))?;
        }
        if let Err(e) = std::fs::rename(&self.tmp, &self.dir) {
            if had {
                let _ = std::fs::rename(&aside, &self.dir);
            }
            return Err(Error::io(&self.dir, e));
        }
        self.committed = true;
        if had {
            std::fs::remove_dir_all(&aside).map_err(|e| Error::io(&aside, e))?;
        }
        Ok(self.existing)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// A study's output folder, owned for one run ([`own_study_folder`]).
/// Dropped before [`StudyFolder::done`] (the run failed), a folder this run
/// created is removed again — but a kept path that holds something (a cache
/// with finished units) stays, with the marker, so that the same command
/// resumes. A killed run drops nothing: its folder resumes as it is.
pub struct StudyFolder {
    dir: PathBuf,
    /// The folder was absent or empty: everything in it is this run's.
    fresh: bool,
    /// It was absent.
    created: bool,
    keep: Vec<PathBuf>,
    done: bool,
}

impl StudyFolder {
    /// The folder held an earlier run's outputs, now removed (but the kept paths).
    pub fn replaced(&self) -> bool {
        !self.fresh
    }
    /// The run finished: its outputs stay.
    pub fn done(mut self) {
        self.done = true;
    }
}

impl Drop for StudyFolder {
    fn drop(&mut self) {
        if self.done || !self.fresh {
            return;
        }
        let kept = remove_all_but(&self.dir, &self.keep, true).unwrap_or(true);
        if !kept {
            let _ = std::fs::remove_file(self.dir.join(FOLDER_MARKER));
            if self.created {
                let _ = std::fs::remove_dir(&self.dir);
            }
        }
    }
}

/// The path as the file system resolves it, for comparisons: absolute,
/// its deepest existing ancestor canonical (symbolic links and `..`
/// resolved), the rest appended.
fn absolute(p: &Path) -> PathBuf {
    let a = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut base = a.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = base.canonicalize() {
            return rest.iter().rev().fold(c, |acc, part| acc.join(part));
        }
        match (base.parent(), base.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                base = parent;
            }
            _ => return a,
        }
    }
}

/// Remove the entries of `dir` except those that are or hold a path of
/// `keep` (with `only_full`: only when that path holds something) and the
/// marker; whether anything was kept.
fn remove_all_but(dir: &Path, keep: &[PathBuf], only_full: bool) -> Result<bool> {
    let mut kept = false;
    let ad = absolute(dir);
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let p = e.path();
        if p.file_name().is_some_and(|n| n == FOLDER_MARKER) {
            continue;
        }
        // The entry itself (a link is not followed).
        let ap = ad.join(e.file_name());
        let full =
            |k: &PathBuf| !only_full || std::fs::read_dir(k).is_ok_and(|mut d| d.next().is_some());
        // An entry that holds a kept path, or lies inside one (a cache that is
        // `dir` itself or holds it keeps everything).
        if keep
            .iter()
            .any(|k| (k.starts_with(&ap) || ap.starts_with(k)) && full(k))
        {
            kept = true;
            continue;
        }
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|e| Error::io(&p, e))?;
    }
    Ok(kept)
}

/// [`own_folder`] for a study that keeps the paths in `keep` (its cache, so
/// that a rerun resumes; a cache outside `dir` is not touched): everything
/// else an earlier run of `command` wrote is removed — first `report`, the
/// file the study writes last to say it finished (`loo.json`), so that a
/// rerun killed half-way through leaves no report beside a part of the
/// files it describes. An input (`inputs`: a database folder, a skull)
/// inside `dir` is refused: the run would delete it.
pub fn own_study_folder(
    dir: &Path,
    command: &str,
    report: &str,
    force: bool,
    keep: &[&Path],
    inputs: &[&Path],
) -> Result<StudyFolder> {
    let existing = check_study_folder(dir, command, force, inputs)?;
    let keep: Vec<PathBuf> = keep.iter().map(|k| absolute(k)).collect();
    if existing {
        let p = dir.join(report);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
        remove_all_but(dir, &keep, false)?;
    }
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    write_text(&dir.join(FOLDER_MARKER), &format!("{command}\n"))?;
    Ok(StudyFolder {
        dir: dir.to_path_buf(),
        fresh: !existing,
        created,
        keep,
        done: false,
    })
}

/// The checks of [`own_study_folder`], changing nothing: [`check_folder`]'s,
/// and no input inside `dir`.
pub fn check_study_folder(
    dir: &Path,
    command: &str,
    force: bool,
    inputs: &[&Path],
) -> Result<bool> {
    let ad = absolute(dir);
    for i in inputs {
        if absolute(i).starts_with(&ad) {
            return Err(Error::input(format!(
                "{}: the input {} is inside the output folder, which a run replaces; \
                 give an output folder that does not hold the inputs",
                dir.display(),
                i.display()
            )));
        }
    }
    check_folder(dir, command, force)
}

/// The checks of [`own_folder`], changing nothing; whether the folder holds
/// files to remove.
pub fn check_folder(dir: &Path, command: &str, force: bool) -> Result<bool> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(Error::input(format!(
                "{}: exists and is not a folder; give a folder for the outputs",
                dir.display()
            )));
        }
        let empty = std::fs::read_dir(dir)
            .map_err(|e| Error::io(dir, e))?
            .next()
            .is_none();
        let ours =
            std::fs::read_to_string(dir.join(FOLDER_MARKER)).is_ok_and(|s| s.trim() == command);
        if !empty {
            if !(ours || force) {
                return Err(Error::input(format!(
                    "{}: the folder is not empty and was not written by `masque {command}`; \
                     give a new or empty folder, or --force to replace what it holds",
                    dir.display()
                )));
            }
            return Ok(true);
        }
    }
    Ok(false)
}

/// Write a text (JSON, CSV, TOML, Markdown) to `path` atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    atomic_write(path, |w| w.write_all(text.as_bytes()))
}

/// Parse helper for text formats: the next whitespace token as a number.
pub(crate) fn parse_num<T: std::str::FromStr>(
    tok: Option<&str>,
    path: &Path,
    line: usize,
    what: &str,
) -> Result<T> {
    let tok = tok.ok_or_else(|| Error::parse(path, Some(line), format!("missing {what}")))?;
    tok.parse()
        .map_err(|_| Error::parse(path, Some(line), format!("'{tok}' is not a valid {what}")))
}

/// The patient frame a mesh file's header names (`io::frame`): the first
/// line or 80 bytes of an STL, the leading comments of an OBJ or OFF, the
/// header comments of a PLY, the title of a legacy VTK file; None for XML
/// VTK and for a header that names none.
fn declared_frame(path: &Path) -> Result<Option<frame::Frame>> {
    use std::io::Read;
    let mut head = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(4096).read_to_end(&mut head))
        .map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8_lossy(&head);
    let header: String = match extension(path).as_str() {
        "stl" if text.trim_start().starts_with("solid") => {
            text.lines().next().unwrap_or("").to_string()
        }
        "stl" => String::from_utf8_lossy(&head[..head.len().min(80)]).into_owned(),
        "obj" | "off" => text
            .lines()
            .map(str::trim)
            .take_while(|l| l.is_empty() || l.starts_with('#') || *l == "OFF")
            .collect::<Vec<_>>()
            .join("\n"),
        "ply" => text
            .lines()
            .take_while(|l| l.trim() != "end_header")
            .filter(|l| l.starts_with("comment"))
            .collect::<Vec<_>>()
            .join("\n"),
        "vtk" => text.lines().nth(1).unwrap_or("").to_string(),
        _ => String::new(),
    };
    Ok(frame::Frame::from_header(&header))
}

/// Points and three-component fields given in `frame`, in LPS.
fn into_lps(
    frame: Option<frame::Frame>,
    vertices: &mut [nalgebra::Point3<f64>],
    data: &mut crate::mesh::Attributes,
) {
    let Some(f @ frame::Frame::Ras) = frame else {
        return;
    };
    vertices.iter_mut().for_each(|p| *p = f.to_lps(*p));
    for a in data.point.iter_mut().chain(data.cell.iter_mut()) {
        if a.components == 3 {
            if let crate::mesh::DataValues::F64(v) = &mut a.values {
                v.chunks_mut(3).for_each(|c| {
                    c[0] = -c[0];
                    c[1] = -c[1];
                });
            }
        }
    }
}
