//! Object File Format (OFF): `OFF`, counts, vertices, polygons (fan-triangulated).

use super::{parse_num, read_bytes};
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::Point3;
use std::io::Write;
use std::path::Path;

pub fn read(path: &Path) -> Result<TriMesh> {
    let bytes = read_bytes(path)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|_| Error::parse(path, None, "not a text file (OFF is text)"))?;
    // Tokens with their line numbers, comments stripped.
    let mut toks = text.lines().enumerate().flat_map(|(ln, l)| {
        l.split('#')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .map(move |t| (ln + 1, t))
    });
    let (ln, head) = toks
        .next()
        .ok_or_else(|| Error::parse(path, None, "no OFF header"))?;
    let mut first = None;
    if head != "OFF" {
        if let Some(rest) = head.strip_prefix("OFF") {
            first = Some(rest.to_string());
        } else {
            return Err(Error::parse(
                path,
                Some(ln),
                format!("expected 'OFF' header, found '{head}'"),
            ));
        }
    }
    let mut next = |what: &str| -> Result<(usize, String)> {
        if let Some(f) = first.take() {
            if !f.is_empty() {
                return Ok((ln, f));
            }
        }
        toks.next()
            .map(|(l, t)| (l, t.to_string()))
            .ok_or_else(|| Error::parse(path, None, format!("file ends before {what} (truncated)")))
    };
    let (l, t) = next("vertex count")?;
    let nv: usize = parse_num(Some(&t), path, l, "vertex count")?;
    let (l, t) = next("face count")?;
    let nf: usize = parse_num(Some(&t), path, l, "face count")?;
    let _ = next("edge count")?;
    // Counts come from the header: the memory reserved is bounded by what
    // the file can hold (a vertex takes 6 bytes at least, a face 8), so a
    // lying header is refused by the reads below, not by the allocator.
    let mut vertices = Vec::with_capacity(nv.min(text.len() / 6));
    for _ in 0..nv {
        let mut c = [0.0; 3];
        for x in &mut c {
            let (l, t) = next("vertex coordinates")?;
            *x = parse_num(Some(&t), path, l, "coordinate")?;
        }
        vertices.push(Point3::new(c[0], c[1], c[2]));
    }
    let mut triangles = Vec::with_capacity(nf.min(text.len() / 8));
    for _ in 0..nf {
        let (l, t) = next("face")?;
        let k: usize = parse_num(Some(&t), path, l, "face vertex count")?;
        if k < 3 {
            return Err(Error::parse(
                path,
                Some(l),
                "face with fewer than 3 vertices",
            ));
        }
        let mut poly = Vec::with_capacity(k.min(text.len() / 2));
        for _ in 0..k {
            let (l, t) = next("face indices")?;
            let i: usize = parse_num(Some(&t), path, l, "vertex index")?;
            if i >= nv {
                return Err(Error::parse(
                    path,
                    Some(l),
                    format!("vertex index {i} out of range ({nv} vertices)"),
                ));
            }
            poly.push(i);
        }
        for j in 1..k - 1 {
            triangles.push([poly[0], poly[j], poly[j + 1]]);
        }
    }
    Ok(TriMesh::new(vertices, triangles))
}

pub fn write(w: &mut dyn Write, mesh: &TriMesh) -> std::io::Result<()> {
    writeln!(w, "OFF")?;
    writeln!(w, "{} {} 0", mesh.vertices.len(), mesh.triangles.len())?;
    for p in &mesh.vertices {
        writeln!(w, "{:?} {:?} {:?}", p.x, p.y, p.z)?;
    }
    for t in &mesh.triangles {
        writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
    }
    Ok(())
}
