//! Readers for VTK files as other tools write them: XML `.vtu`/`.vtp` with
//! ascii, inline binary (base64) or appended (raw or base64) data, optionally
//! zlib-compressed (ParaView's and meshio's defaults), and legacy `.vtk`
//! (ascii or binary, the classic CELLS layout and the 5.1 OFFSETS /
//! CONNECTIVITY layout). vtkio 0.6, used for writing, cannot read several of
//! these (meshio's ascii and compressed VTU, legacy 5.1), hence this module.
//!
//! Both readers produce a [`RawGrid`]: points, cells with their VTK type, and
//! named point and cell data.

use super::scalar::Ty;
use crate::error::{Error, Result};
use crate::mesh::{DataArray, DataValues};
use std::io::Read;
use std::path::Path;

/// VTK cell type ids used here.
pub const VTK_VERTEX: u8 = 1;
pub const VTK_POLY_VERTEX: u8 = 2;
pub const VTK_LINE: u8 = 3;
pub const VTK_POLY_LINE: u8 = 4;
pub const VTK_TRIANGLE: u8 = 5;
pub const VTK_TRIANGLE_STRIP: u8 = 6;
pub const VTK_POLYGON: u8 = 7;
pub const VTK_QUAD: u8 = 9;
pub const VTK_TETRA: u8 = 10;

/// A VTK data set reduced to what masque uses.
#[derive(Debug, Default)]
pub struct RawGrid {
    pub points: Vec<f64>,
    pub cells: Vec<(u8, Vec<usize>)>,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
}

fn perr(path: &Path, msg: impl Into<String>) -> Error {
    Error::parse(path, None, msg)
}

// ------------------------------------------------------------------ scalars

fn array(name: &str, components: usize, ty: Ty, v: Vec<f64>) -> DataArray {
    DataArray {
        name: name.to_string(),
        components: components.max(1),
        values: if ty.is_float() {
            DataValues::F64(v)
        } else {
            DataValues::I32(
                v.into_iter()
                    .map(|x| x.clamp(i32::MIN as f64, i32::MAX as f64) as i32)
                    .collect(),
            )
        },
    }
}

// ------------------------------------------------------------------ base64

/// Decode base64 quantum by quantum, so that several padded blocks written
/// one after the other (VTK encodes the header and the data separately)
/// decode to the concatenation of their bytes. Stops after `want` bytes when given.
fn base64_decode(text: &[u8], want: Option<usize>) -> Option<(Vec<u8>, usize)> {
    fn val(c: u8) -> Option<u8> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        })
    }
    let mut out = Vec::new();
    let mut quad = [0u8; 4];
    let mut k = 0;
    let mut pad = 0;
    let mut i = 0;
    while i < text.len() {
        if want.is_some_and(|w| out.len() >= w) {
            break;
        }
        let c = text[i];
        i += 1;
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'=' {
            quad[k] = 0;
            pad += 1;
        } else {
            quad[k] = val(c)?;
        }
        k += 1;
        if k == 4 {
            let n = (quad[0] as u32) << 18
                | (quad[1] as u32) << 12
                | (quad[2] as u32) << 6
                | quad[3] as u32;
            let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            out.extend_from_slice(&bytes[..3 - pad.min(2)]);
            k = 0;
            pad = 0;
        }
    }
    Some((out, i))
}

// ------------------------------------------------------------------ XML

struct Tag {
    name: String,
    attrs: Vec<(String, String)>,
    /// Byte range of the text content (for elements that are not self-closing).
    body: Option<(usize, usize)>,
}

impl Tag {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }
}

fn parse_attrs(s: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        while i < b.len() && (b[i].is_ascii_whitespace() || b[i] == b'/') {
            i += 1;
        }
        let k0 = i;
        while i < b.len() && b[i] != b'=' && !b[i].is_ascii_whitespace() {
            i += 1;
        }
        let key = s[k0..i].to_string();
        while i < b.len() && (b[i] == b'=' || b[i].is_ascii_whitespace()) {
            i += 1;
        }
        if i >= b.len() || (b[i] != b'"' && b[i] != b'\'') {
            break;
        }
        let q = b[i];
        i += 1;
        let v0 = i;
        while i < b.len() && b[i] != q {
            i += 1;
        }
        out.push((key, s[v0..i.min(b.len())].to_string()));
        i += 1;
    }
    out
}

/// All start tags of the document before `end` (the appended-data marker),
/// with the byte range of their text up to the next tag.
fn scan_tags(doc: &[u8], end: usize) -> Vec<Tag> {
    let mut tags = Vec::new();
    let mut i = 0;
    while i < end {
        let Some(lt) = doc[i..end].iter().position(|&c| c == b'<').map(|p| p + i) else {
            break;
        };
        let Some(gt) = doc[lt..end].iter().position(|&c| c == b'>').map(|p| p + lt) else {
            break;
        };
        let inner = String::from_utf8_lossy(&doc[lt + 1..gt]).to_string();
        i = gt + 1;
        if inner.starts_with('/') || inner.starts_with('?') || inner.starts_with('!') {
            continue;
        }
        let self_closing = inner.ends_with('/');
        let name_end = inner
            .find(|c: char| c.is_whitespace() || c == '/')
            .unwrap_or(inner.len());
        let name = inner[..name_end].to_string();
        let attrs = parse_attrs(&inner[name_end..]);
        let body = if self_closing {
            None
        } else {
            let next = doc[i..end]
                .iter()
                .position(|&c| c == b'<')
                .map(|p| p + i)
                .unwrap_or(end);
            Some((i, next))
        };
        tags.push(Tag { name, attrs, body });
    }
    tags
}

pub fn read_xml(path: &Path, doc: &[u8]) -> Result<RawGrid> {
    let end = doc
        .iter()
        .rposition(|c| !c.is_ascii_whitespace())
        .map_or(0, |p| p + 1);
    if !doc[..end].ends_with(b"</VTKFile>") {
        return Err(perr(
            path,
            "the file does not end with </VTKFile>: truncated or not a VTK XML file",
        ));
    }
    // Appended data may hold any byte: the markup ends where it starts.
    let app_tag = find(doc, b"<AppendedData");
    let markup_end = app_tag.unwrap_or(doc.len());
    let tags = scan_tags(doc, markup_end);
    let file = tags
        .iter()
        .find(|t| t.name == "VTKFile")
        .ok_or_else(|| perr(path, "no <VTKFile> element: not a VTK XML file"))?;
    let kind = file.attr("type").unwrap_or("").to_string();
    if kind != "UnstructuredGrid" && kind != "PolyData" {
        return Err(perr(
            path,
            format!("VTK XML type '{kind}' is not supported (UnstructuredGrid or PolyData)"),
        ));
    }
    let big_endian = file.attr("byte_order") == Some("BigEndian");
    let header_ty = match file.attr("header_type") {
        Some(h) => {
            Ty::from_name(h).ok_or_else(|| perr(path, format!("unknown header_type '{h}'")))?
        }
        None => Ty::U32,
    };
    let compressed = match file.attr("compressor") {
        None | Some("") => false,
        Some("vtkZLibDataCompressor") => true,
        Some(c) => {
            return Err(perr(
                path,
                format!("compressor '{c}' is not supported (use zlib or none)"),
            ))
        }
    };
    // Appended block: raw bytes (or base64 text) after the '_' marker.
    let appended: Option<(bool, usize)> = match app_tag {
        None => None,
        Some(p) => {
            let gt = doc[p..]
                .iter()
                .position(|&c| c == b'>')
                .map(|q| q + p)
                .ok_or_else(|| perr(path, "truncated <AppendedData>"))?;
            let head = String::from_utf8_lossy(&doc[p..gt]).to_string();
            let raw = !head.contains("base64");
            let us = doc[gt..]
                .iter()
                .position(|&c| c == b'_')
                .map(|q| q + gt + 1)
                .ok_or_else(|| perr(path, "no '_' marker in <AppendedData>"))?;
            Some((raw, us))
        }
    };
    let hs = header_ty.size();
    let read_uint = |b: &[u8]| -> usize {
        header_ty
            .decode(b, big_endian)
            .first()
            .copied()
            .unwrap_or(0.0) as usize
    };
    // Bytes of one binary array (after base64), given its header + payload stream.
    let unpack = |bytes: &[u8], what: &str| -> Result<Vec<u8>> {
        if !compressed {
            if bytes.len() < hs {
                return Err(perr(
                    path,
                    format!("{what}: binary block shorter than its header (truncated)"),
                ));
            }
            let n = read_uint(&bytes[..hs]);
            if bytes.len() < hs + n {
                return Err(perr(
                    path,
                    format!(
                        "{what}: binary block holds {} of {n} bytes (truncated)",
                        bytes.len() - hs
                    ),
                ));
            }
            return Ok(bytes[hs..hs + n].to_vec());
        }
        if bytes.len() < 3 * hs {
            return Err(perr(path, format!("{what}: compressed header truncated")));
        }
        let nb = read_uint(&bytes[..hs]);
        let h = (3 + nb) * hs;
        if bytes.len() < h {
            return Err(perr(path, format!("{what}: compressed header truncated")));
        }
        let mut out = Vec::new();
        let mut off = h;
        for b in 0..nb {
            let cs = read_uint(&bytes[(3 + b) * hs..(4 + b) * hs]);
            if off + cs > bytes.len() {
                return Err(perr(
                    path,
                    format!("{what}: compressed block {b} truncated"),
                ));
            }
            let mut z = flate2::read::ZlibDecoder::new(&bytes[off..off + cs]);
            z.read_to_end(&mut out)
                .map_err(|e| perr(path, format!("{what}: zlib block {b}: {e}")))?;
            off += cs;
        }
        Ok(out)
    };
    // Size in bytes of the header + payload of an appended raw array starting at `p`.
    let raw_extent = |p: usize| -> usize {
        if p + hs > doc.len() {
            return doc.len() - p.min(doc.len());
        }
        if !compressed {
            hs + read_uint(&doc[p..p + hs])
        } else {
            let nb = read_uint(&doc[p..p + hs]);
            let mut total = (3 + nb) * hs;
            for b in 0..nb {
                let q = p + (3 + b) * hs;
                if q + hs <= doc.len() {
                    total += read_uint(&doc[q..q + hs]);
                }
            }
            total
        }
    };
    let data_array = |t: &Tag| -> Result<(String, usize, Ty, Vec<f64>)> {
        let name = t.attr("Name").unwrap_or("").to_string();
        let what = format!("DataArray '{name}'");
        let ty_s = t
            .attr("type")
            .ok_or_else(|| perr(path, format!("{what} has no type")))?;
        let ty = Ty::from_name(ty_s)
            .ok_or_else(|| perr(path, format!("{what}: unsupported type '{ty_s}'")))?;
        let nc: usize = t
            .attr("NumberOfComponents")
            .and_then(|s| s.parse().ok())
            .unwrap_or(1);
        let format = t.attr("format").unwrap_or("ascii");
        let values = match format {
            "ascii" => {
                let (a, b) = t.body.unwrap_or((0, 0));
                let text = String::from_utf8_lossy(&doc[a..b]);
                text.split_whitespace()
                    .map(|s| {
                        s.parse::<f64>()
                            .map_err(|_| perr(path, format!("{what}: '{s}' is not a number")))
                    })
                    .collect::<Result<Vec<f64>>>()?
            }
            "binary" => {
                let (a, b) = t.body.unwrap_or((0, 0));
                let (bytes, _) = base64_decode(&doc[a..b], None)
                    .ok_or_else(|| perr(path, format!("{what}: invalid base64")))?;
                ty.decode(&unpack(&bytes, &what)?, big_endian)
            }
            "appended" => {
                let (raw, start) = appended.ok_or_else(|| {
                    perr(
                        path,
                        format!("{what} is appended but the file has no <AppendedData>"),
                    )
                })?;
                let off: usize = t
                    .attr("offset")
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| perr(path, format!("{what}: missing offset")))?;
                let p = start + off;
                if p > doc.len() {
                    return Err(perr(
                        path,
                        format!("{what}: offset beyond the end of the file (truncated)"),
                    ));
                }
                if raw {
                    let n = raw_extent(p);
                    let end = (p + n).min(doc.len());
                    ty.decode(&unpack(&doc[p..end], &what)?, big_endian)
                } else {
                    let (bytes, _) = base64_decode(&doc[p..], None)
                        .ok_or_else(|| perr(path, format!("{what}: invalid base64")))?;
                    ty.decode(&unpack(&bytes, &what)?, big_endian)
                }
            }
            other => return Err(perr(path, format!("{what}: unknown format '{other}'"))),
        };
        Ok((name, nc, ty, values))
    };
    // Walk the sections in document order.
    let mut g = RawGrid::default();
    let mut section = "";
    let mut poly_sets: Vec<(u8, Vec<f64>, Vec<f64>)> = Vec::new(); // (kind, connectivity, offsets) for PolyData
    let mut conn = Vec::new();
    let mut offs = Vec::new();
    let mut types = Vec::new();
    let mut pieces = 0;
    for t in &tags {
        match t.name.as_str() {
            "Piece" => {
                pieces += 1;
                if pieces > 1 {
                    return Err(perr(path, "multi-piece VTK files are not supported"));
                }
            }
            "Points" | "Cells" | "PointData" | "CellData" | "Verts" | "Lines" | "Polys"
            | "Strips" | "FieldData" => {
                section = match t.name.as_str() {
                    "Points" => "Points",
                    "Cells" => "Cells",
                    "PointData" => "PointData",
                    "CellData" => "CellData",
                    "Verts" => "Verts",
                    "Lines" => "Lines",
                    "Polys" => "Polys",
                    "Strips" => "Strips",
                    _ => "FieldData",
                }
            }
            "DataArray" => {
                let (name, nc, ty, v) = data_array(t)?;
                match section {
                    "Points" => g.points = v,
                    "Cells" => match name.as_str() {
                        "connectivity" => conn = v,
                        "offsets" => offs = v,
                        "types" => types = v,
                        _ => {}
                    },
                    "Verts" | "Lines" | "Polys" | "Strips" => {
                        let kind = match section {
                            "Verts" => VTK_POLY_VERTEX,
                            "Lines" => VTK_POLY_LINE,
                            "Polys" => VTK_POLYGON,
                            _ => VTK_TRIANGLE_STRIP,
                        };
                        match poly_sets.iter_mut().find(|s| s.0 == kind) {
                            Some(s) if name == "offsets" => s.2 = v,
                            Some(s) => s.1 = v,
                            None if name == "offsets" => poly_sets.push((kind, vec![], v)),
                            None => poly_sets.push((kind, v, vec![])),
                        }
                    }
                    "PointData" => g.point_data.push(array(&name, nc, ty, v)),
                    "CellData" => g.cell_data.push(array(&name, nc, ty, v)),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    let split = |conn: &[f64], offs: &[f64], what: &str| -> Result<Vec<Vec<usize>>> {
        let mut out = Vec::with_capacity(offs.len());
        let mut start = 0usize;
        for (c, &end) in offs.iter().enumerate() {
            let end = end as usize;
            if end < start || end > conn.len() {
                return Err(perr(
                    path,
                    format!(
                        "{what} {c} has an invalid offset {end} (connectivity has {})",
                        conn.len()
                    ),
                ));
            }
            out.push(conn[start..end].iter().map(|&x| x as usize).collect());
            start = end;
        }
        Ok(out)
    };
    let lists: Vec<(u8, Vec<Vec<usize>>)> = if kind == "UnstructuredGrid" {
        vec![(0, split(&conn, &offs, "cell")?)]
    } else {
        poly_sets
            .iter()
            .map(|(k, c, o)| Ok((*k, split(c, o, "polygon")?)))
            .collect::<Result<_>>()?
    };
    g.cells = finish_cells(path, kind == "UnstructuredGrid", &types, lists)?;
    Ok(g)
}

/// The cells of a data set from its parsed sections: for an unstructured grid
/// the one list (kind 0) with its types; for poly data the verts, lines, polys
/// and strips lists, in VTK's order (the order of the cell data).
fn finish_cells(
    path: &Path,
    unstructured: bool,
    types: &[f64],
    lists: Vec<(u8, Vec<Vec<usize>>)>,
) -> Result<Vec<(u8, Vec<usize>)>> {
    if unstructured {
        let cells = lists
            .into_iter()
            .find(|c| c.0 == 0)
            .map(|c| c.1)
            .unwrap_or_default();
        if types.len() != cells.len() {
            return Err(perr(
                path,
                format!("{} cell types for {} cells", types.len(), cells.len()),
            ));
        }
        return Ok(types.iter().map(|&t| t as u8).zip(cells).collect());
    }
    let mut out = Vec::new();
    for kind in [
        VTK_POLY_VERTEX,
        VTK_POLY_LINE,
        VTK_POLYGON,
        VTK_TRIANGLE_STRIP,
    ] {
        for (_, cells) in lists.iter().filter(|c| c.0 == kind) {
            for v in cells {
                let k = if kind == VTK_POLYGON && v.len() == 3 {
                    VTK_TRIANGLE
                } else {
                    kind
                };
                out.push((k, v.clone()));
            }
        }
    }
    Ok(out)
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

// ------------------------------------------------------------------ legacy

struct Legacy<'a> {
    b: &'a [u8],
    pos: usize,
    binary: bool,
    path: &'a Path,
}

impl<'a> Legacy<'a> {
    fn line(&mut self) -> Option<String> {
        if self.pos >= self.b.len() {
            return None;
        }
        let end = self.b[self.pos..]
            .iter()
            .position(|&c| c == b'\n')
            .map(|p| p + self.pos)
            .unwrap_or(self.b.len());
        let s = String::from_utf8_lossy(&self.b[self.pos..end])
            .trim()
            .to_string();
        self.pos = end + 1;
        Some(s)
    }
    /// Next non-empty line (keyword lines).
    fn keyword_line(&mut self) -> Option<String> {
        loop {
            let l = self.line()?;
            if !l.is_empty() {
                return Some(l);
            }
        }
    }
    /// Skip a METADATA block (up to an empty line).
    fn skip_block(&mut self) {
        while let Some(x) = self.line() {
            if x.is_empty() {
                break;
            }
        }
    }
    fn token(&mut self) -> Option<String> {
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        let s = self.pos;
        while self.pos < self.b.len() && !self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        (s < self.pos).then(|| String::from_utf8_lossy(&self.b[s..self.pos]).to_string())
    }
    fn values(&mut self, n: usize, ty: Ty, what: &str) -> Result<Vec<f64>> {
        if self.binary {
            let nbytes = n * ty.size();
            if self.pos + nbytes > self.b.len() {
                return Err(perr(
                    self.path,
                    format!("{what}: binary data ends early (truncated)"),
                ));
            }
            let v = ty.decode(&self.b[self.pos..self.pos + nbytes], true);
            self.pos += nbytes;
            // The newline after the binary block.
            if self.pos < self.b.len() && self.b[self.pos] == b'\n' {
                self.pos += 1;
            }
            Ok(v)
        } else {
            let mut v = Vec::with_capacity(n);
            for _ in 0..n {
                let t = self.token().ok_or_else(|| {
                    perr(self.path, format!("{what}: file ends early (truncated)"))
                })?;
                v.push(
                    t.parse::<f64>()
                        .map_err(|_| perr(self.path, format!("{what}: '{t}' is not a number")))?,
                );
            }
            // Finish the line.
            while self.pos < self.b.len() && self.b[self.pos] != b'\n' {
                self.pos += 1;
            }
            self.pos += 1;
            Ok(v)
        }
    }
}

pub fn read_legacy(path: &Path, b: &[u8]) -> Result<RawGrid> {
    let mut r = Legacy {
        b,
        pos: 0,
        binary: false,
        path,
    };
    let head = r.line().unwrap_or_default();
    if !head.to_ascii_lowercase().starts_with("# vtk datafile") {
        return Err(perr(
            path,
            "first line is not '# vtk DataFile Version …': not a legacy VTK file",
        ));
    }
    let _title = r.line();
    let enc = r.keyword_line().unwrap_or_default().to_ascii_uppercase();
    r.binary = match enc.as_str() {
        "ASCII" => false,
        "BINARY" => true,
        o => {
            return Err(perr(
                path,
                format!("third line must be ASCII or BINARY, found '{o}'"),
            ))
        }
    };
    let ds = r.keyword_line().unwrap_or_default().to_ascii_uppercase();
    let kind = ds.split_whitespace().nth(1).unwrap_or("").to_string();
    if kind != "UNSTRUCTURED_GRID" && kind != "POLYDATA" {
        return Err(perr(
            path,
            format!("DATASET {kind} is not supported (UNSTRUCTURED_GRID or POLYDATA)"),
        ));
    }
    let mut g = RawGrid::default();
    let mut cell_lists: Vec<(u8, Vec<Vec<usize>>)> = Vec::new();
    let mut types: Vec<f64> = Vec::new();
    let mut data_target: u8 = 0; // 1 point, 2 cell
    let mut data_n = 0usize;
    while let Some(l) = r.keyword_line() {
        let tok: Vec<&str> = l.split_whitespace().collect();
        let key = tok[0].to_ascii_uppercase();
        let num = |i: usize| -> Result<usize> {
            tok.get(i)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| perr(path, format!("malformed '{l}'")))
        };
        let ty_at = |i: usize| -> Result<Ty> {
            tok.get(i)
                .and_then(|s| Ty::from_name(s))
                .ok_or_else(|| perr(path, format!("unknown data type in '{l}'")))
        };
        match key.as_str() {
            "POINTS" => {
                let n = num(1)?;
                g.points = r.values(3 * n, ty_at(2)?, "POINTS")?;
            }
            "CELLS" | "POLYGONS" | "VERTICES" | "LINES" | "TRIANGLE_STRIPS" => {
                let kind = match key.as_str() {
                    "CELLS" => 0,
                    "POLYGONS" => VTK_POLYGON,
                    "VERTICES" => VTK_POLY_VERTEX,
                    "LINES" => VTK_POLY_LINE,
                    _ => VTK_TRIANGLE_STRIP,
                };
                let (n, size) = (num(1)?, num(2)?);
                // Version 5.1: OFFSETS and CONNECTIVITY arrays follow.
                let save = r.pos;
                let next = r.keyword_line().unwrap_or_default();
                let lists = if next.to_ascii_uppercase().starts_with("OFFSETS") {
                    let ty = next
                        .split_whitespace()
                        .nth(1)
                        .and_then(Ty::from_name)
                        .unwrap_or(Ty::I64);
                    let offs = r.values(n, ty, "OFFSETS")?;
                    let cl = r.keyword_line().unwrap_or_default();
                    if !cl.to_ascii_uppercase().starts_with("CONNECTIVITY") {
                        return Err(perr(path, "OFFSETS not followed by CONNECTIVITY"));
                    }
                    let ty = cl
                        .split_whitespace()
                        .nth(1)
                        .and_then(Ty::from_name)
                        .unwrap_or(Ty::I64);
                    let conn = r.values(size, ty, "CONNECTIVITY")?;
                    let mut out = Vec::new();
                    for w in offs.windows(2) {
                        let (a, b) = (w[0] as usize, w[1] as usize);
                        if a > b || b > conn.len() {
                            return Err(perr(path, "invalid OFFSETS"));
                        }
                        out.push(conn[a..b].iter().map(|&x| x as usize).collect());
                    }
                    out
                } else {
                    r.pos = save;
                    let flat = r.values(size, Ty::I32, &key)?;
                    let mut out = Vec::with_capacity(n);
                    let mut i = 0;
                    for c in 0..n {
                        let k = *flat.get(i).ok_or_else(|| {
                            perr(path, format!("{key}: cell {c} missing (truncated)"))
                        })? as usize;
                        if i + 1 + k > flat.len() {
                            return Err(perr(
                                path,
                                format!("{key}: cell {c} runs past the declared size"),
                            ));
                        }
                        out.push(flat[i + 1..i + 1 + k].iter().map(|&x| x as usize).collect());
                        i += 1 + k;
                    }
                    out
                };
                cell_lists.push((kind, lists));
            }
            "CELL_TYPES" => types = r.values(num(1)?, Ty::I32, "CELL_TYPES")?,
            "POINT_DATA" => {
                data_target = 1;
                data_n = num(1)?;
                if data_n != g.points.len() / 3 {
                    return Err(perr(
                        path,
                        format!("POINT_DATA {data_n} for {} points", g.points.len() / 3),
                    ));
                }
            }
            "CELL_DATA" => {
                data_target = 2;
                data_n = num(1)?;
                let ncells: usize = cell_lists.iter().map(|c| c.1.len()).sum();
                if data_n != ncells {
                    return Err(perr(path, format!("CELL_DATA {data_n} for {ncells} cells")));
                }
            }
            "METADATA" => r.skip_block(),
            "SCALARS"
            | "VECTORS"
            | "NORMALS"
            | "TENSORS"
            | "TEXTURE_COORDINATES"
            | "COLOR_SCALARS"
            | "FIELD" => {
                if data_target == 0 {
                    return Err(perr(
                        path,
                        format!("'{key}' before POINT_DATA or CELL_DATA"),
                    ));
                }
                let mut arrays = Vec::new();
                match key.as_str() {
                    "SCALARS" => {
                        let name = tok.get(1).copied().unwrap_or("scalars");
                        let ty = ty_at(2)?;
                        let nc = tok.get(3).and_then(|s| s.parse().ok()).unwrap_or(1usize);
                        let save = r.pos;
                        let lt = r.keyword_line().unwrap_or_default();
                        if !lt.to_ascii_uppercase().starts_with("LOOKUP_TABLE") {
                            r.pos = save;
                        }
                        arrays.push(array(name, nc, ty, r.values(data_n * nc, ty, name)?));
                    }
                    "VECTORS" | "NORMALS" => {
                        let name = tok.get(1).copied().unwrap_or("vectors");
                        let ty = ty_at(2)?;
                        arrays.push(array(name, 3, ty, r.values(data_n * 3, ty, name)?));
                    }
                    "TENSORS" => {
                        let name = tok.get(1).copied().unwrap_or("tensors");
                        let ty = ty_at(2)?;
                        arrays.push(array(name, 9, ty, r.values(data_n * 9, ty, name)?));
                    }
                    "TEXTURE_COORDINATES" => {
                        let name = tok.get(1).copied().unwrap_or("tcoords");
                        let nc = num(2)?;
                        let ty = ty_at(3)?;
                        arrays.push(array(name, nc, ty, r.values(data_n * nc, ty, name)?));
                    }
                    "COLOR_SCALARS" => {
                        let nc = num(2)?;
                        let ty = if r.binary { Ty::U8 } else { Ty::F32 };
                        let v = r.values(data_n * nc, ty, "COLOR_SCALARS")?;
                        arrays.push(array(
                            tok.get(1).copied().unwrap_or("colors"),
                            nc,
                            Ty::F64,
                            v,
                        ));
                    }
                    _ => {
                        let k = num(2)?;
                        for _ in 0..k {
                            let mut al = r
                                .keyword_line()
                                .ok_or_else(|| perr(path, "FIELD: file ends early (truncated)"))?;
                            while al.eq_ignore_ascii_case("METADATA") {
                                r.skip_block();
                                al = r.keyword_line().ok_or_else(|| {
                                    perr(path, "FIELD: file ends early (truncated)")
                                })?;
                            }
                            let at: Vec<&str> = al.split_whitespace().collect();
                            let (Some(name), Some(nc), Some(nt), Some(ty)) = (
                                at.first(),
                                at.get(1).and_then(|s| s.parse::<usize>().ok()),
                                at.get(2).and_then(|s| s.parse::<usize>().ok()),
                                at.get(3).and_then(|s| Ty::from_name(s)),
                            ) else {
                                return Err(perr(
                                    path,
                                    format!("malformed FIELD array line '{al}'"),
                                ));
                            };
                            let v = r.values(nc * nt, ty, name)?;
                            if nt == data_n {
                                arrays.push(array(name, nc, ty, v));
                            }
                        }
                    }
                }
                for a in arrays {
                    if data_target == 1 {
                        g.point_data.push(a)
                    } else {
                        g.cell_data.push(a)
                    }
                }
            }
            "LOOKUP_TABLE" => {
                let n = num(2)?;
                let ty = if r.binary { Ty::U8 } else { Ty::F32 };
                r.values(4 * n, ty, "LOOKUP_TABLE")?;
            }
            other => return Err(perr(path, format!("unknown legacy VTK section '{other}'"))),
        }
    }
    g.cells = finish_cells(path, kind == "UNSTRUCTURED_GRID", &types, cell_lists)?;
    Ok(g)
}
