//! Legacy VTK files (`.vtk`), ascii or binary (always big-endian): a header,
//! then keyword sections (POINTS, CELLS, CELL_TYPES, POINT_DATA, …), each
//! followed by its values. The classic CELLS layout (count then indices) and
//! the 5.1 one (OFFSETS then CONNECTIVITY arrays) are both read.

use super::{
    cell_types, finish_cells, line_of, parse_ascii, split_counted, split_offsets, RawGrid, Values,
    VTK_POLYGON, VTK_POLY_LINE, VTK_POLY_VERTEX, VTK_TRIANGLE_STRIP,
};
use crate::error::{Error, Result};
use crate::io::scalar::Ty;
use crate::mesh::DataArray;
use std::path::Path;

/// Which data the attribute sections read now belong to.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Target {
    Point,
    Cell,
}

/// A legacy file being read: the cursor, and what the sections read so far gave.
struct LegacyReader<'a> {
    path: &'a Path,
    b: &'a [u8],
    pos: usize,
    binary: bool,
    /// Where the current keyword line starts, for the line in error messages.
    key_pos: usize,
    unstructured: bool,
    grid: RawGrid,
    /// Cell lists by kind (0: CELLS of an unstructured grid; else the poly data kind).
    lists: Vec<(u8, Vec<Vec<usize>>)>,
    types: Vec<u8>,
    /// The data section open (after POINT_DATA n or CELL_DATA n) and its tuple count.
    target: Option<(Target, usize)>,
}

impl<'a> LegacyReader<'a> {
    /// An error at the current keyword (with its line in an ascii file: a
    /// binary file's newlines do not count lines).
    fn err(&self, msg: impl Into<String>) -> Error {
        let line = (!self.binary).then(|| line_of(self.b, self.key_pos));
        Error::parse(self.path, line, msg)
    }

    /// Bytes not read yet.
    fn rest(&self) -> &'a [u8] {
        &self.b[self.pos.min(self.b.len())..]
    }

    fn line(&mut self) -> Option<String> {
        let rest = self.rest();
        if rest.is_empty() {
            return None;
        }
        let len = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
        self.pos += len + 1;
        Some(String::from_utf8_lossy(&rest[..len]).trim().to_string())
    }

    /// Next non-empty line (keyword lines).
    fn keyword_line(&mut self) -> Option<String> {
        loop {
            self.key_pos = self.pos;
            let l = self.line()?;
            if !l.is_empty() {
                return Some(l);
            }
        }
    }

    /// The next keyword line if it starts with `key` (case-insensitive);
    /// otherwise the cursor stays where it was.
    fn optional_line(&mut self, key: &str) -> Option<String> {
        let (pos, key_pos) = (self.pos, self.key_pos);
        match self.keyword_line() {
            Some(l) if l.to_ascii_uppercase().starts_with(key) => Some(l),
            _ => {
                (self.pos, self.key_pos) = (pos, key_pos);
                None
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

    fn token(&mut self) -> Option<&'a [u8]> {
        let rest = self.rest();
        let start = rest.iter().position(|c| !c.is_ascii_whitespace())?;
        let len = rest[start..]
            .iter()
            .position(|c| c.is_ascii_whitespace())
            .unwrap_or(rest.len() - start);
        self.pos += start + len;
        Some(&rest[start..start + len])
    }

    /// `n` values of type `ty`. A count the rest of the file cannot hold (n ×
    /// the type size in binary; a character and a separator each in ascii) is
    /// refused before anything is allocated for it.
    fn values(&mut self, n: usize, ty: Ty, what: &str) -> Result<Values> {
        let left = self.rest().len();
        let fits = if self.binary {
            n.checked_mul(ty.size()).is_some_and(|k| k <= left)
        } else {
            n <= left / 2 + 1
        };
        if !fits {
            return Err(self.err(format!(
                "{what}: {n} values announced, but only {left} bytes are left (truncated)"
            )));
        }
        if self.binary {
            let bytes = &self.rest()[..n * ty.size()];
            self.pos += bytes.len();
            // The newline after the binary block.
            if self.rest().first() == Some(&b'\n') {
                self.pos += 1;
            }
            return Ok(if ty.is_float() {
                Values::Float(ty.decode(bytes, true))
            } else {
                Values::Int(ty.decode_int(bytes, true))
            });
        }
        let mut tokens = Vec::with_capacity(n);
        for _ in 0..n {
            let t = self
                .token()
                .ok_or_else(|| self.err(format!("{what}: file ends early (truncated)")))?;
            tokens.push(std::str::from_utf8(t).map_err(|_| self.err(format!("{what}: not text")))?);
        }
        // Finish the line.
        let rest = self.rest();
        self.pos += rest
            .iter()
            .position(|&c| c == b'\n')
            .map_or(rest.len(), |p| p + 1);
        parse_ascii(tokens.into_iter(), !ty.is_float())
            .map_err(|m| self.err(format!("{what}: {m}")))
    }

    /// Integer values (indices, offsets, counts, cell types).
    fn ints(&mut self, n: usize, ty: Ty, what: &str) -> Result<Vec<i64>> {
        self.values(n, ty, what)?
            .into_ints(what)
            .map_err(|m| self.err(m))
    }

    /// The keyword line's token `i` as a count.
    fn num(&self, tok: &[&str], i: usize) -> Result<usize> {
        tok.get(i)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| self.err(format!("malformed '{}'", tok.join(" "))))
    }

    /// The keyword line's token `i` as a data type.
    fn ty_at(&self, tok: &[&str], i: usize) -> Result<Ty> {
        tok.get(i)
            .and_then(|s| Ty::from_name(s))
            .ok_or_else(|| self.err(format!("unknown data type in '{}'", tok.join(" "))))
    }
}

impl<'a> LegacyReader<'a> {
    /// The four header lines: magic, title, ASCII or BINARY, DATASET kind.
    fn new(path: &'a Path, b: &'a [u8]) -> Result<Self> {
        let mut r = LegacyReader {
            path,
            b,
            pos: 0,
            binary: false,
            key_pos: 0,
            unstructured: true,
            grid: RawGrid::default(),
            lists: Vec::new(),
            types: Vec::new(),
            target: None,
        };
        let head = r.line().unwrap_or_default();
        if !head.to_ascii_lowercase().starts_with("# vtk datafile") {
            return Err(
                r.err("first line is not '# vtk DataFile Version …': not a legacy VTK file")
            );
        }
        let _title = r.line();
        let enc = r.keyword_line().unwrap_or_default().to_ascii_uppercase();
        r.binary = match enc.as_str() {
            "ASCII" => false,
            "BINARY" => true,
            o => return Err(r.err(format!("third line must be ASCII or BINARY, found '{o}'"))),
        };
        let ds = r.keyword_line().unwrap_or_default().to_ascii_uppercase();
        r.unstructured = match ds.split_whitespace().nth(1).unwrap_or("") {
            "UNSTRUCTURED_GRID" => true,
            "POLYDATA" => false,
            kind => {
                return Err(r.err(format!(
                    "DATASET {kind} is not supported (UNSTRUCTURED_GRID or POLYDATA)"
                )))
            }
        };
        Ok(r)
    }

    /// Read the section that keyword line `l` opens.
    fn keyword(&mut self, l: &str) -> Result<()> {
        let tok: Vec<&str> = l.split_whitespace().collect();
        let key = tok[0].to_ascii_uppercase();
        match key.as_str() {
            "POINTS" => self.read_points(&tok),
            "CELLS" => self.read_cells(0, &tok),
            "POLYGONS" => self.read_cells(VTK_POLYGON, &tok),
            "VERTICES" => self.read_cells(VTK_POLY_VERTEX, &tok),
            "LINES" => self.read_cells(VTK_POLY_LINE, &tok),
            "TRIANGLE_STRIPS" => self.read_cells(VTK_TRIANGLE_STRIP, &tok),
            "CELL_TYPES" => self.read_cell_types(&tok),
            "POINT_DATA" => self.open_data(Target::Point, &tok),
            "CELL_DATA" => self.open_data(Target::Cell, &tok),
            "METADATA" => {
                self.skip_block();
                Ok(())
            }
            "SCALARS"
            | "VECTORS"
            | "NORMALS"
            | "TENSORS"
            | "TEXTURE_COORDINATES"
            | "COLOR_SCALARS" => self.read_attribute(&key, &tok),
            "FIELD" => self.read_field(&tok),
            "LOOKUP_TABLE" => {
                let n = self.num(&tok, 2)?;
                let ty = if self.binary { Ty::U8 } else { Ty::F32 };
                let count = n
                    .checked_mul(4)
                    .ok_or_else(|| self.err("LOOKUP_TABLE too large"))?;
                self.values(count, ty, "LOOKUP_TABLE").map(drop)
            }
            other => Err(self.err(format!("unknown legacy VTK section '{other}'"))),
        }
    }

    /// `POINTS n type`, then 3n coordinates.
    fn read_points(&mut self, tok: &[&str]) -> Result<()> {
        let n = self.num(tok, 1)?;
        let count = n
            .checked_mul(3)
            .ok_or_else(|| self.err(format!("POINTS {n}: more than a file can hold")))?;
        self.grid.points = self
            .values(count, self.ty_at(tok, 2)?, "POINTS")?
            .into_f64();
        Ok(())
    }

    /// `CELLS n size` (or POLYGONS, LINES, …): classic, `size` integers of
    /// counts and indices; or 5.1, `n` offsets and `size` connectivity entries.
    fn read_cells(&mut self, kind: u8, tok: &[&str]) -> Result<()> {
        let (n, size) = (self.num(tok, 1)?, self.num(tok, 2)?);
        let key = tok[0].to_ascii_uppercase();
        let cells = if let Some(l) = self.optional_line("OFFSETS") {
            let offs = self.ints(n, line_type(&l), "OFFSETS")?;
            let cl = self
                .optional_line("CONNECTIVITY")
                .ok_or_else(|| self.err("OFFSETS not followed by CONNECTIVITY"))?;
            let conn = self.ints(size, line_type(&cl), "CONNECTIVITY")?;
            let (start, ends) = offs.split_first().map_or((0, &[][..]), |(s, e)| (*s, e));
            split_offsets(&conn, start, ends)
        } else {
            let flat = self.ints(size, Ty::I32, &key)?;
            split_counted(&flat, n)
        };
        let cells = cells.map_err(|m| self.err(format!("{key}: {m}")))?;
        self.lists.push((kind, cells));
        Ok(())
    }

    /// `CELL_TYPES n`, then n VTK cell type ids.
    fn read_cell_types(&mut self, tok: &[&str]) -> Result<()> {
        let v = self.ints(self.num(tok, 1)?, Ty::I32, "CELL_TYPES")?;
        self.types = cell_types(&v).map_err(|m| self.err(format!("CELL_TYPES: {m}")))?;
        Ok(())
    }

    /// `POINT_DATA n` or `CELL_DATA n`: the attributes that follow belong to
    /// the points or the cells, of which there must be n.
    fn open_data(&mut self, t: Target, tok: &[&str]) -> Result<()> {
        let n = self.num(tok, 1)?;
        let (have, what) = match t {
            Target::Point => (self.grid.points.len() / 3, "points"),
            Target::Cell => (self.lists.iter().map(|c| c.1.len()).sum(), "cells"),
        };
        if n != have {
            return Err(self.err(format!(
                "{} {n} for {have} {what}",
                tok[0].to_ascii_uppercase()
            )));
        }
        self.target = Some((t, n));
        Ok(())
    }

    /// The open data section, refused before POINT_DATA or CELL_DATA.
    fn target(&self, key: &str) -> Result<(Target, usize)> {
        self.target
            .ok_or_else(|| self.err(format!("'{key}' before POINT_DATA or CELL_DATA")))
    }

    /// `n` tuples of `components` values for the open data section.
    fn tuples(&mut self, components: usize, ty: Ty, what: &str) -> Result<Values> {
        let (_, n) = self.target(what)?;
        let count = n
            .checked_mul(components)
            .ok_or_else(|| self.err(format!("{what}: more values than a file can hold")))?;
        self.values(count, ty, what)
    }

    /// SCALARS, VECTORS, NORMALS, TENSORS, TEXTURE_COORDINATES, COLOR_SCALARS:
    /// one named array of the open data section.
    fn read_attribute(&mut self, key: &str, tok: &[&str]) -> Result<()> {
        let (target, _) = self.target(key)?;
        let name = |default: &'a str| tok.get(1).copied().unwrap_or(default).to_string();
        let (name, nc, values) = match key {
            "SCALARS" => {
                let ty = self.ty_at(tok, 2)?;
                let nc = tok.get(3).and_then(|s| s.parse().ok()).unwrap_or(1usize);
                self.optional_line("LOOKUP_TABLE");
                (name("scalars"), nc, self.tuples(nc, ty, tok[0])?)
            }
            "VECTORS" | "NORMALS" => (
                name("vectors"),
                3,
                self.tuples(3, self.ty_at(tok, 2)?, tok[0])?,
            ),
            "TENSORS" => (
                name("tensors"),
                9,
                self.tuples(9, self.ty_at(tok, 2)?, tok[0])?,
            ),
            "TEXTURE_COORDINATES" => {
                let nc = self.num(tok, 2)?;
                (
                    name("tcoords"),
                    nc,
                    self.tuples(nc, self.ty_at(tok, 3)?, tok[0])?,
                )
            }
            _ => {
                // Colours: unsigned bytes in binary, floats in [0, 1] in ascii; kept as floats.
                let nc = self.num(tok, 2)?;
                let ty = if self.binary { Ty::U8 } else { Ty::F32 };
                let v = Values::Float(self.tuples(nc, ty, "COLOR_SCALARS")?.into_f64());
                (name("colors"), nc, v)
            }
        };
        self.push(target, values.into_data(&name, nc));
        Ok(())
    }

    /// `FIELD name k`, then k arrays `name components tuples type` (METADATA
    /// blocks between them skipped). Arrays with as many tuples as the open
    /// data section are kept; a FIELD outside one (data set level) is read past.
    fn read_field(&mut self, tok: &[&str]) -> Result<()> {
        for _ in 0..self.num(tok, 2)? {
            let truncated = |r: &Self| r.err("FIELD: file ends early (truncated)");
            let mut al = self.keyword_line().ok_or_else(|| truncated(self))?;
            while al.eq_ignore_ascii_case("METADATA") {
                self.skip_block();
                al = self.keyword_line().ok_or_else(|| truncated(self))?;
            }
            let at: Vec<&str> = al.split_whitespace().collect();
            let (Some(name), Ok(nc), Ok(nt), Ok(ty)) = (
                at.first(),
                self.num(&at, 1),
                self.num(&at, 2),
                self.ty_at(&at, 3),
            ) else {
                return Err(self.err(format!("malformed FIELD array line '{al}'")));
            };
            let count = nc.checked_mul(nt).ok_or_else(|| {
                self.err(format!(
                    "FIELD array '{name}': more values than a file can hold"
                ))
            })?;
            let v = self.values(count, ty, name)?;
            match self.target {
                Some((t, n)) if nt == n => self.push(t, v.into_data(name, nc)),
                _ => {}
            }
        }
        Ok(())
    }

    fn push(&mut self, t: Target, a: DataArray) {
        match t {
            Target::Point => self.grid.point_data.push(a),
            Target::Cell => self.grid.cell_data.push(a),
        }
    }

    /// The cells from the lists and types read, checked against the points.
    fn finish(mut self) -> Result<RawGrid> {
        let lists = std::mem::take(&mut self.lists);
        self.grid.cells = finish_cells(self.unstructured, &self.types, lists)
            .map_err(|m| Error::parse(self.path, None, m))?;
        self.grid
            .check_indices()
            .map_err(|m| Error::parse(self.path, None, m))?;
        Ok(self.grid)
    }
}

/// The type named on an OFFSETS or CONNECTIVITY line (vtktypeint64 when absent).
fn line_type(l: &str) -> Ty {
    l.split_whitespace()
        .nth(1)
        .and_then(Ty::from_name)
        .unwrap_or(Ty::I64)
}

/// Read a legacy VTK unstructured grid or poly data.
pub fn read_legacy(path: &Path, b: &[u8]) -> Result<RawGrid> {
    let mut r = LegacyReader::new(path, b)?;
    while let Some(l) = r.keyword_line() {
        r.keyword(&l)?;
    }
    r.finish()
}
