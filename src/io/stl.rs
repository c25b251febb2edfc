//! STL, ascii and binary. Each facet becomes a triangle with its own three
//! vertices (a soup); merging is left to the caller.

use super::read_bytes;
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::Point3;
use std::io::Write;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StlFormat {
    Ascii,
    Binary,
}

pub fn read(path: &Path) -> Result<TriMesh> {
    let bytes = read_bytes(path)?;
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if 84 + 50 * n == bytes.len() {
            return read_binary(&bytes, n);
        }
    }
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(512)]).to_ascii_lowercase();
    if head.trim_start().starts_with("solid") && std::str::from_utf8(&bytes).is_ok() {
        return read_ascii(path, std::str::from_utf8(&bytes).unwrap());
    }
    if bytes.len() < 84 {
        return Err(Error::parse(
            path,
            None,
            format!(
                "{} bytes: too short for a binary STL (84-byte header) and not ascii STL",
                bytes.len()
            ),
        ));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    Err(Error::parse(
        path,
        None,
        format!(
            "binary STL header announces {n} triangles ({} bytes) but the file has {} bytes: truncated or not an STL file",
            84 + 50 * n,
            bytes.len()
        ),
    ))
}

fn read_binary(bytes: &[u8], n: usize) -> Result<TriMesh> {
    let mut vertices = Vec::with_capacity(3 * n);
    let f =
        |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64;
    for t in 0..n {
        let base = 84 + 50 * t + 12;
        for k in 0..3 {
            let o = base + 12 * k;
            vertices.push(Point3::new(f(o), f(o + 4), f(o + 8)));
        }
    }
    let triangles = (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
    Ok(TriMesh::new(vertices, triangles))
}

fn read_ascii(path: &Path, text: &str) -> Result<TriMesh> {
    let mut vertices = Vec::new();
    let mut in_facet = 0usize;
    let mut facet_start_line = 0;
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let mut tok = line.split_whitespace();
        match tok.next().map(|s| s.to_ascii_lowercase()).as_deref() {
            Some("facet") => {
                if in_facet != 0 {
                    return Err(Error::parse(
                        path,
                        Some(ln),
                        "'facet' inside an unfinished facet",
                    ));
                }
                in_facet = 1;
                facet_start_line = ln;
            }
            Some("vertex") => {
                if in_facet == 0 {
                    return Err(Error::parse(path, Some(ln), "'vertex' outside a facet"));
                }
                let x: f64 = super::parse_num(tok.next(), path, ln, "x coordinate")?;
                let y: f64 = super::parse_num(tok.next(), path, ln, "y coordinate")?;
                let z: f64 = super::parse_num(tok.next(), path, ln, "z coordinate")?;
                vertices.push(Point3::new(x, y, z));
                in_facet += 1;
            }
            Some("endfacet") => {
                if in_facet != 4 {
                    return Err(Error::parse(
                        path,
                        Some(facet_start_line),
                        format!(
                            "facet has {} vertices, expected 3",
                            in_facet.saturating_sub(1)
                        ),
                    ));
                }
                in_facet = 0;
            }
            _ => {}
        }
    }
    if in_facet != 0 {
        return Err(Error::parse(
            path,
            Some(facet_start_line),
            "file ends inside a facet (truncated)",
        ));
    }
    let n = vertices.len() / 3;
    Ok(TriMesh::new(
        vertices,
        (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect(),
    ))
}

pub fn write(w: &mut dyn Write, mesh: &TriMesh, format: StlFormat) -> std::io::Result<()> {
    match format {
        StlFormat::Binary => {
            let mut header = [0u8; 80];
            let msg = b"binary STL written by masque. SPACE=LPS";
            header[..msg.len()].copy_from_slice(msg);
            w.write_all(&header)?;
            w.write_all(&(mesh.triangles.len() as u32).to_le_bytes())?;
            for t in 0..mesh.triangles.len() {
                let n = unit_normal(mesh, t);
                let mut rec = Vec::with_capacity(50);
                for c in n {
                    rec.extend_from_slice(&(c as f32).to_le_bytes());
                }
                for p in mesh.triangle(t) {
                    for c in [p.x, p.y, p.z] {
                        rec.extend_from_slice(&(c as f32).to_le_bytes());
                    }
                }
                rec.extend_from_slice(&[0, 0]);
                w.write_all(&rec)?;
            }
        }
        StlFormat::Ascii => {
            writeln!(w, "solid masque SPACE=LPS")?;
            for t in 0..mesh.triangles.len() {
                let n = unit_normal(mesh, t);
                writeln!(w, "  facet normal {:e} {:e} {:e}", n[0], n[1], n[2])?;
                writeln!(w, "    outer loop")?;
                for p in mesh.triangle(t) {
                    writeln!(w, "      vertex {:e} {:e} {:e}", p.x, p.y, p.z)?;
                }
                writeln!(w, "    endloop")?;
                writeln!(w, "  endfacet")?;
            }
            writeln!(w, "endsolid masque")?;
        }
    }
    Ok(())
}

fn unit_normal(mesh: &TriMesh, t: usize) -> [f64; 3] {
    let n = mesh.face_normal_area2(t);
    let l = n.norm();
    if l > 0.0 {
        [n.x / l, n.y / l, n.z / l]
    } else {
        [0.0; 3]
    }
}
