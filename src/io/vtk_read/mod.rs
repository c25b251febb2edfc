//! Readers for VTK files as other tools write them: XML `.vtu`/`.vtp` with
//! ascii, inline binary (base64) or appended (raw or base64) data, optionally
//! zlib-compressed (ParaView's and meshio's defaults), either byte order and
//! either header width, and legacy `.vtk` (ascii or binary, the classic CELLS
//! layout and the 5.1 OFFSETS / CONNECTIVITY layout). vtkio 0.6, used for
//! writing, cannot read several of these (meshio's ascii and compressed VTU,
//! legacy 5.1), hence this module.
//!
//! Both readers produce a [`RawGrid`]: points, cells with their VTK type, and
//! named point and cell data. Indices, offsets, cell types and counts are read
//! as checked integers: a negative index, an offset past the connectivity or a
//! count the file cannot hold is an error naming the file, found before
//! anything is allocated for that count.

mod binary;
mod legacy;
mod xml;

pub use legacy::read_legacy;
pub use xml::read_xml;
pub(crate) use xml::Attrs;

use crate::mesh::{DataArray, DataValues};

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

/// The values of one array as the file typed them. Integer arrays stay exact
/// integers: an index that went through f64 would round past 2^53, and a cast
/// back to usize would turn −1 into 0 without a word.
#[derive(Debug)]
enum Values {
    Float(Vec<f64>),
    Int(Vec<i64>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::Float(v) => v.len(),
            Values::Int(v) => v.len(),
        }
    }
    /// As coordinates or colours: every integer is exact in f64 up to 2^53.
    fn into_f64(self) -> Vec<f64> {
        match self {
            Values::Float(v) => v,
            Values::Int(v) => v.into_iter().map(|x| x as f64).collect(),
        }
    }
    /// As indices, offsets, counts or cell types, which a floating array cannot hold.
    fn into_ints(self, what: &str) -> Result<Vec<i64>, String> {
        match self {
            Values::Int(v) => Ok(v),
            Values::Float(_) => Err(format!(
                "{what} is a floating-point array: it must hold integers"
            )),
        }
    }
    /// As named mesh data: floating arrays as F64, integer arrays as I32
    /// labels (clamped to the i32 range).
    fn into_data(self, name: &str, components: usize) -> DataArray {
        let values = match self {
            Values::Float(v) => DataValues::F64(v),
            Values::Int(v) => DataValues::I32(
                v.into_iter()
                    .map(|x| x.clamp(i32::MIN as i64, i32::MAX as i64) as i32)
                    .collect(),
            ),
        };
        DataArray {
            name: name.to_string(),
            components: components.max(1),
            values,
        }
    }
}

/// 1-based line of byte position `pos`, for error messages.
fn line_of(doc: &[u8], pos: usize) -> usize {
    let before = &doc[..pos.min(doc.len())];
    before.iter().filter(|&&c| c == b'\n').count() + 1
}

/// The numbers of an ascii array. An integer array takes integers only
/// (`1e3` is accepted, being one; `2.5` is not).
fn parse_ascii<'t>(tokens: impl Iterator<Item = &'t str>, int: bool) -> Result<Values, String> {
    if int {
        tokens
            .map(|s| parse_int(s).ok_or_else(|| format!("'{s}' is not an integer")))
            .collect::<Result<_, _>>()
            .map(Values::Int)
    } else {
        tokens
            .map(|s| s.parse().map_err(|_| format!("'{s}' is not a number")))
            .collect::<Result<_, _>>()
            .map(Values::Float)
    }
}

/// An integer as ascii files spell it: digits, or a float with no fraction.
fn parse_int(s: &str) -> Option<i64> {
    s.parse().ok().or_else(|| {
        let x: f64 = s.parse().ok()?;
        (x.fract() == 0.0 && x.abs() < 9.2e18).then_some(x as i64)
    })
}

/// The point indices of cell `c`: a negative one is refused.
fn cell_points(v: &[i64], c: usize) -> Result<Vec<usize>, String> {
    v.iter()
        .map(|&i| {
            usize::try_from(i).map_err(|_| format!("cell {c} has a negative point index {i}"))
        })
        .collect()
}

/// Cells in VTK's offsets layout: cell c is `conn[ends[c-1]..ends[c]]`, the
/// first one starting at `start` (0 in XML, the first offset in legacy 5.1).
/// Offsets must not decrease nor pass the end of the connectivity.
fn split_offsets(conn: &[i64], start: i64, ends: &[i64]) -> Result<Vec<Vec<usize>>, String> {
    let n = conn.len();
    let mut a =
        usize::try_from(start).map_err(|_| format!("the first offset {start} is negative"))?;
    let mut out = Vec::with_capacity(ends.len());
    for (c, &end) in ends.iter().enumerate() {
        let b = usize::try_from(end)
            .ok()
            .filter(|&b| b >= a && b <= n)
            .ok_or_else(|| {
                format!("cell {c} has an invalid offset {end} (previous {a}, connectivity has {n})")
            })?;
        out.push(cell_points(&conn[a..b], c)?);
        a = b;
    }
    Ok(out)
}

/// Cells in the classic legacy layout: each cell is its point count followed by
/// its points, `n` cells in `flat`.
fn split_counted(flat: &[i64], n: usize) -> Result<Vec<Vec<usize>>, String> {
    let mut out = Vec::with_capacity(n.min(flat.len()));
    let mut i = 0;
    for c in 0..n {
        let k = *flat
            .get(i)
            .ok_or_else(|| format!("cell {c} missing (truncated)"))?;
        let end = usize::try_from(k)
            .ok()
            .and_then(|k| (i + 1).checked_add(k))
            .filter(|&e| e <= flat.len())
            .ok_or_else(|| format!("cell {c} has {k} points: past the declared size"))?;
        out.push(cell_points(&flat[i + 1..end], c)?);
        i = end;
    }
    Ok(out)
}

/// VTK cell type ids, each in 0..=255.
fn cell_types(v: &[i64]) -> Result<Vec<u8>, String> {
    v.iter()
        .enumerate()
        .map(|(c, &t)| {
            u8::try_from(t).map_err(|_| format!("cell {c} has type {t}, not a VTK cell type"))
        })
        .collect()
}

/// The cells of a data set from its parsed sections: for an unstructured grid
/// the one list (kind 0) with its types; for poly data the verts, lines, polys
/// and strips lists, in VTK's order (the order of the cell data).
fn finish_cells(
    unstructured: bool,
    types: &[u8],
    lists: Vec<(u8, Vec<Vec<usize>>)>,
) -> Result<Vec<(u8, Vec<usize>)>, String> {
    if unstructured {
        let cells = lists
            .into_iter()
            .find(|c| c.0 == 0)
            .map(|c| c.1)
            .unwrap_or_default();
        if types.len() != cells.len() {
            return Err(format!(
                "{} cell types for {} cells",
                types.len(),
                cells.len()
            ));
        }
        return Ok(types.iter().copied().zip(cells).collect());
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

impl RawGrid {
    /// Every cell's points exist: an index past the points is refused here,
    /// where the file is still known, rather than left to the mesh checks.
    fn check_indices(&self) -> Result<(), String> {
        let n = self.points.len() / 3;
        for (c, (_, v)) in self.cells.iter().enumerate() {
            if let Some(&bad) = v.iter().find(|&&i| i >= n) {
                return Err(format!(
                    "cell {c} references vertex {bad}, but the file has {n} points"
                ));
            }
        }
        Ok(())
    }
}
