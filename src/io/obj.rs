//! Wavefront OBJ: `v` and `f` records (polygons are fan-triangulated;
//! `v/vt/vn` and negative indices accepted; other records ignored).

use super::{parse_num, read_bytes};
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::Point3;
use std::io::Write;
use std::path::Path;

pub fn read(path: &Path) -> Result<TriMesh> {
    let bytes = read_bytes(path)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|_| Error::parse(path, None, "not a text file (OBJ is text)"))?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => {
                let x: f64 = parse_num(tok.next(), path, ln, "x coordinate")?;
                let y: f64 = parse_num(tok.next(), path, ln, "y coordinate")?;
                let z: f64 = parse_num(tok.next(), path, ln, "z coordinate")?;
                vertices.push(Point3::new(x, y, z));
            }
            Some("f") => {
                let mut poly = Vec::new();
                for t in tok {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| {
                        Error::parse(path, Some(ln), format!("'{t}' is not a vertex index"))
                    })?;
                    let n = vertices.len() as i64;
                    let idx = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || idx < 0 || idx >= n {
                        return Err(Error::parse(
                            path,
                            Some(ln),
                            format!("face index {i} out of range ({n} vertices defined so far)"),
                        ));
                    }
                    poly.push(idx as usize);
                }
                if poly.len() < 3 {
                    return Err(Error::parse(
                        path,
                        Some(ln),
                        "face with fewer than 3 vertices",
                    ));
                }
                for k in 1..poly.len() - 1 {
                    triangles.push([poly[0], poly[k], poly[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(TriMesh::new(vertices, triangles))
}

pub fn write(w: &mut dyn Write, mesh: &TriMesh) -> std::io::Result<()> {
    writeln!(
        w,
        "# written by masque: {} vertices, {} triangles\n# {}",
        mesh.vertices.len(),
        mesh.triangles.len(),
        super::frame::SPACE_TAG
    )?;
    for p in &mesh.vertices {
        writeln!(w, "v {:?} {:?} {:?}", p.x, p.y, p.z)?;
    }
    for t in &mesh.triangles {
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}
