//! Stanford PLY: ascii, binary little and big endian. Reads the `vertex`
//! element's x, y, z and the `face` element's index list; other properties
//! and elements are skipped by their declared types.

use super::read_bytes;
use super::scalar::Ty;
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::Point3;
use std::io::Write;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyFormat {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

#[derive(Clone, Debug)]
enum Property {
    One(String, Ty),
    List(String, Ty, Ty),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

/// A cursor over the body, ascii tokens or binary values.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    format: PlyFormat,
    line: usize,
}

impl Body<'_> {
    fn value(&mut self, t: Ty, path: &Path) -> Result<f64> {
        match self.format {
            PlyFormat::Ascii => {
                while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
                    if self.bytes[self.pos] == b'\n' {
                        self.line += 1;
                    }
                    self.pos += 1;
                }
                let start = self.pos;
                while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
                    self.pos += 1;
                }
                if start == self.pos {
                    return Err(Error::parse(
                        path,
                        Some(self.line),
                        "file ends early (truncated)",
                    ));
                }
                let tok = std::str::from_utf8(&self.bytes[start..self.pos]).unwrap_or("?");
                tok.parse::<f64>().map_err(|_| {
                    Error::parse(path, Some(self.line), format!("'{tok}' is not a number"))
                })
            }
            _ => {
                let n = t.size();
                if self.pos + n > self.bytes.len() {
                    return Err(Error::parse(
                        path,
                        None,
                        "binary body ends early (truncated)",
                    ));
                }
                let v = t.decode(
                    &self.bytes[self.pos..self.pos + n],
                    self.format == PlyFormat::BinaryBigEndian,
                )[0];
                self.pos += n;
                Ok(v)
            }
        }
    }
}

/// The header: the body's format, its elements, where the body starts and
/// the line it starts on.
struct Header {
    format: PlyFormat,
    elements: Vec<Element>,
    body_start: usize,
    body_line: usize,
}

pub fn read(path: &Path) -> Result<TriMesh> {
    let bytes = read_bytes(path)?;
    let header = read_header(&bytes, path)?;
    let mut body = Body {
        bytes: &bytes[header.body_start.min(bytes.len())..],
        pos: 0,
        format: header.format,
        line: header.body_line,
    };
    if !header.elements.iter().any(|e| e.name == "vertex") {
        return Err(Error::parse(path, None, "PLY file has no vertex element"));
    }
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for el in &header.elements {
        read_element(el, &mut body, path, &mut vertices, &mut triangles)?;
    }
    let nv = vertices.len();
    if let Some(t) = triangles.iter().position(|t| t.iter().any(|&v| v >= nv)) {
        return Err(Error::parse(
            path,
            None,
            format!("face {t} has a vertex index out of range ({nv} vertices)"),
        ));
    }
    Ok(TriMesh::new(vertices, triangles))
}

/// Parse the header up to `end_header`.
fn read_header(bytes: &[u8], path: &Path) -> Result<Header> {
    let end = find(bytes, b"end_header").ok_or_else(|| {
        Error::parse(
            path,
            None,
            "no 'end_header': not a PLY file or truncated header",
        )
    })?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| Error::parse(path, None, "PLY header is not text"))?;
    let mut body_start = end + b"end_header".len();
    // Skip the rest of the end_header line (\n or \r\n).
    while body_start < bytes.len() && bytes[body_start] != b'\n' {
        body_start += 1;
    }
    body_start += 1;
    let mut lines = header.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim() == "ply" => {}
        _ => return Err(Error::parse(path, Some(1), "first line is not 'ply'")),
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (ln, line) in lines {
        let ln = ln + 1;
        let tok: Vec<&str> = line.split_whitespace().collect();
        match tok.first().copied() {
            Some("format") => format = Some(parse_format(tok.get(1).copied(), path, ln)?),
            Some("element") => {
                let (Some(name), Some(count)) =
                    (tok.get(1), tok.get(2).and_then(|c| c.parse().ok()))
                else {
                    return Err(Error::parse(path, Some(ln), "malformed 'element' line"));
                };
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements.last_mut().ok_or_else(|| {
                    Error::parse(path, Some(ln), "'property' before any 'element'")
                })?;
                el.props.push(parse_property(&tok, line, path, ln)?);
            }
            _ => {}
        }
    }
    let format =
        format.ok_or_else(|| Error::parse(path, None, "PLY header has no 'format' line"))?;
    Ok(Header {
        format,
        elements,
        body_start,
        body_line: header.lines().count() + 1,
    })
}

fn parse_format(name: Option<&str>, path: &Path, ln: usize) -> Result<PlyFormat> {
    Ok(match name {
        Some("ascii") => PlyFormat::Ascii,
        Some("binary_little_endian") => PlyFormat::BinaryLittleEndian,
        Some("binary_big_endian") => PlyFormat::BinaryBigEndian,
        other => {
            return Err(Error::parse(
                path,
                Some(ln),
                format!("unknown PLY format {other:?}"),
            ))
        }
    })
}

/// `property TYPE NAME` or `property list COUNT_TYPE VALUE_TYPE NAME`.
fn parse_property(tok: &[&str], line: &str, path: &Path, ln: usize) -> Result<Property> {
    let bad = || Error::parse(path, Some(ln), format!("malformed property line '{line}'"));
    let ty = |k: usize| tok.get(k).and_then(|s| Ty::from_name(s)).ok_or_else(bad);
    let name = |k: usize| tok.get(k).map(|s| s.to_string()).ok_or_else(bad);
    Ok(if tok.get(1) == Some(&"list") {
        Property::List(name(4)?, ty(2)?, ty(3)?)
    } else {
        Property::One(name(2)?, ty(1)?)
    })
}

/// Read every item of one element: the vertices' x, y, z and the faces'
/// index lists (fanned into triangles); other properties are skipped by
/// their types.
fn read_element(
    el: &Element,
    body: &mut Body,
    path: &Path,
    vertices: &mut Vec<Point3<f64>>,
    triangles: &mut Vec<[usize; 3]>,
) -> Result<()> {
    let is_vertex = el.name == "vertex";
    let is_face = el.name == "face";
    let xyz: Vec<Option<usize>> = el
        .props
        .iter()
        .map(|p| match p {
            Property::One(n, _) if is_vertex => ["x", "y", "z"].iter().position(|c| c == n),
            _ => None,
        })
        .collect();
    if is_vertex && (0..3).any(|c| !xyz.contains(&Some(c))) {
        return Err(Error::parse(path, None, "vertex element lacks x, y or z"));
    }
    if el.props.is_empty() {
        // Nothing to read however many items it announces (a loop over a
        // count of 10^15 would hang).
        return Ok(());
    }
    for _ in 0..el.count {
        let mut p = [0.0; 3];
        for (k, prop) in el.props.iter().enumerate() {
            match prop {
                Property::One(_, t) => {
                    let v = body.value(*t, path)?;
                    if let Some(c) = xyz[k] {
                        p[c] = v;
                    }
                }
                Property::List(name, ct, vt) => {
                    let idx = read_list(body, *ct, *vt, path)?;
                    if is_face && (name == "vertex_indices" || name == "vertex_index") {
                        fan(&idx, triangles, path)?;
                    }
                }
            }
        }
        if is_vertex {
            vertices.push(Point3::new(p[0], p[1], p[2]));
        }
    }
    Ok(())
}

/// A list property's values, its length checked against what is left of
/// the body before anything is allocated for it.
fn read_list(body: &mut Body, ct: Ty, vt: Ty, path: &Path) -> Result<Vec<f64>> {
    let n = index(body.value(ct, path)?, "list length", path, body.line)?;
    let left = body.bytes.len() - body.pos.min(body.bytes.len());
    let least = if body.format == PlyFormat::Ascii {
        2
    } else {
        vt.size()
    };
    if n > left / least.max(1) + 1 {
        return Err(Error::parse(
            path,
            Some(body.line),
            format!("a list announces {n} values, more than the {left} bytes left can hold (truncated or damaged)"),
        ));
    }
    (0..n).map(|_| body.value(vt, path)).collect()
}

/// A face's vertex indices as a fan of triangles (checked integers).
fn fan(idx: &[f64], triangles: &mut Vec<[usize; 3]>, path: &Path) -> Result<()> {
    let n = idx.len();
    if n < 3 {
        return Err(Error::parse(
            path,
            None,
            format!("face {} has {n} vertices", triangles.len()),
        ));
    }
    let idx: Vec<usize> = idx
        .iter()
        .map(|&x| index(x, "vertex index", path, 0))
        .collect::<Result<_>>()?;
    for j in 1..n - 1 {
        triangles.push([idx[0], idx[j], idx[j + 1]]);
    }
    Ok(())
}

/// A non-negative whole number read as a value (a PLY index or count):
/// −1 or 2.5 are refused, not truncated.
fn index(v: f64, what: &str, path: &Path, line: usize) -> Result<usize> {
    if v >= 0.0 && v.fract() == 0.0 && v < usize::MAX as f64 {
        return Ok(v as usize);
    }
    Err(Error::parse(
        path,
        (line > 0).then_some(line),
        format!("{what} {v} is not a non-negative whole number"),
    ))
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

pub fn write(w: &mut dyn Write, mesh: &TriMesh, format: PlyFormat) -> std::io::Result<()> {
    let fmt = match format {
        PlyFormat::Ascii => "ascii",
        PlyFormat::BinaryLittleEndian => "binary_little_endian",
        PlyFormat::BinaryBigEndian => "binary_big_endian",
    };
    write!(
        w,
        "ply\nformat {fmt} 1.0\ncomment written by masque\ncomment SPACE=LPS\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.triangles.len()
    )?;
    match format {
        PlyFormat::Ascii => {
            for p in &mesh.vertices {
                writeln!(w, "{:?} {:?} {:?}", p.x, p.y, p.z)?;
            }
            for t in &mesh.triangles {
                writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
            }
        }
        _ => {
            let be = format == PlyFormat::BinaryBigEndian;
            for p in &mesh.vertices {
                for c in [p.x, p.y, p.z] {
                    w.write_all(&if be { c.to_be_bytes() } else { c.to_le_bytes() })?;
                }
            }
            for t in &mesh.triangles {
                w.write_all(&[3u8])?;
                for &v in t {
                    let v = v as i32;
                    w.write_all(&if be { v.to_be_bytes() } else { v.to_le_bytes() })?;
                }
            }
        }
    }
    Ok(())
}
