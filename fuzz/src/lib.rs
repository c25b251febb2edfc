//! What the fuzz targets share: the input written to a file with the
//! extension its reader expects (the readers take paths, as the CLI does),
//! and the check every target makes — a refusal is an `Err` with a message,
//! never a panic.

use std::path::PathBuf;

/// `data` as a file named `input.<ext>` in this process's own scratch
/// folder (in memory where the system has /dev/shm), then `f` on its path.
pub fn with_file<R>(ext: &str, data: &[u8], f: impl FnOnce(&std::path::Path) -> R) -> R {
    let root = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let dir = root.join(format!("masque-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("input.{ext}"));
    std::fs::write(&path, data).unwrap();
    f(&path)
}

/// An error message must say something (the CLI prints it as the reason).
pub fn refused<T>(r: masque::Result<T>) -> Option<T> {
    match r {
        Ok(v) => Some(v),
        Err(e) => {
            assert!(!e.to_string().trim().is_empty(), "an empty error message");
            None
        }
    }
}

/// What a reader accepted: every index in range, every coordinate finite.
fn check_mesh(vertices: &[nalgebra::Point3<f64>], cells: &mut dyn Iterator<Item = &[usize]>) {
    for c in cells {
        assert!(
            c.iter().all(|&i| i < vertices.len()),
            "index out of range accepted"
        );
    }
    assert!(vertices
        .iter()
        .all(|p| p.coords.iter().all(|x| x.is_finite())));
}

/// A surface a reader accepted ([`check_mesh`]).
pub fn check_surface(m: &masque::mesh::TriMesh) {
    check_mesh(&m.vertices, &mut m.triangles.iter().map(|t| &t[..]));
}

/// A tet mesh a reader accepted ([`check_mesh`]).
pub fn check_tets(m: &masque::mesh::TetMesh) {
    check_mesh(&m.vertices, &mut m.tets.iter().map(|t| &t[..]));
}
