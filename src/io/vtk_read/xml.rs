//! VTK XML files (`.vtu` unstructured grids, `.vtp` poly data): the markup is
//! read with quick-xml (comments, CDATA, entities and declarations as XML
//! says), the arrays are decoded by [`super::binary`], and every count the
//! `<Piece>` announces is checked against what the arrays hold.

use super::binary::{decode_base64, Layout};
use super::{
    cell_types, finish_cells, line_of, parse_ascii, split_offsets, RawGrid, Values, VTK_POLYGON,
    VTK_POLY_LINE, VTK_POLY_VERTEX, VTK_TRIANGLE_STRIP,
};
use crate::error::{Error, Result};
use crate::io::scalar::Ty;
use quick_xml::events::{BytesRef, BytesStart, Event};
use quick_xml::Reader;
use std::borrow::Cow;
use std::path::Path;

/// Where a DataArray stands, which tells what it holds and how many tuples
/// it must have.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Section {
    Points,
    Cells,
    PointData,
    CellData,
    /// Verts, Lines, Polys or Strips of poly data, by the VTK cell type of its cells.
    Poly(u8),
    /// Anywhere else (FieldData, or outside any section): not read.
    Other,
}

impl Section {
    fn of(element: &[u8]) -> Option<Section> {
        Some(match element {
            b"Points" => Section::Points,
            b"Cells" => Section::Cells,
            b"PointData" => Section::PointData,
            b"CellData" => Section::CellData,
            b"Verts" => Section::Poly(VTK_POLY_VERTEX),
            b"Lines" => Section::Poly(VTK_POLY_LINE),
            b"Polys" => Section::Poly(VTK_POLYGON),
            b"Strips" => Section::Poly(VTK_TRIANGLE_STRIP),
            b"FieldData" => Section::Other,
            _ => return None,
        })
    }
}

/// An element's attributes, values unescaped (`Name="a&amp;b"` is `a&b`).
#[derive(Debug, Default)]
pub(crate) struct Attrs(Vec<(String, String)>);

impl Attrs {
    pub(crate) fn of(e: &BytesStart) -> std::result::Result<Attrs, String> {
        let mut out = Vec::new();
        for a in e.attributes() {
            let a = a.map_err(|e| format!("malformed attribute: {e}"))?;
            let value = a
                .unescape_value()
                .map_err(|e| format!("malformed attribute value: {e}"))?;
            out.push((
                String::from_utf8_lossy(a.key.as_ref()).into_owned(),
                value.into_owned(),
            ));
        }
        Ok(Attrs(out))
    }
    pub(crate) fn get(&self, k: &str) -> Option<&str> {
        self.0.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Format {
    Ascii,
    Binary,
    /// In `<AppendedData>`, at this offset after its `_` marker.
    Appended(usize),
}

/// One `<DataArray>`: its attributes and its text.
#[derive(Debug)]
struct DataArrayTag {
    name: String,
    ty: Ty,
    components: usize,
    format: Format,
    section: Section,
    /// Its own text, CDATA and references, without those of nested elements
    /// (VTK writes `<InformationKey>` elements inside arrays).
    text: Vec<u8>,
    /// Byte position of its start tag, for the line in error messages.
    pos: usize,
}

impl DataArrayTag {
    fn new(
        a: &Attrs,
        section: Section,
        text: Vec<u8>,
        pos: usize,
    ) -> std::result::Result<Self, String> {
        let name = a.get("Name").unwrap_or("").to_string();
        let what = format!("DataArray '{name}'");
        let ty_s = a.get("type").ok_or_else(|| format!("{what} has no type"))?;
        let ty = Ty::from_name(ty_s).ok_or_else(|| format!("{what}: unsupported type '{ty_s}'"))?;
        let components = match a.get("NumberOfComponents") {
            None => 1,
            Some(s) => count(s)
                .ok_or_else(|| format!("{what}: NumberOfComponents '{s}' is not a count"))?,
        };
        let format = match a.get("format").unwrap_or("ascii") {
            "ascii" => Format::Ascii,
            "binary" => Format::Binary,
            "appended" => {
                let off = a
                    .get("offset")
                    .ok_or_else(|| format!("{what}: missing offset"))?;
                Format::Appended(
                    count(off).ok_or_else(|| format!("{what}: offset '{off}' is not a count"))?,
                )
            }
            other => return Err(format!("{what}: unknown format '{other}'")),
        };
        Ok(DataArrayTag {
            name,
            ty,
            components: components.max(1),
            format,
            section,
            text,
            pos,
        })
    }
}

/// A non-negative integer attribute.
fn count(s: &str) -> Option<usize> {
    s.trim().parse().ok()
}

/// The markup of a file, read once: what `<VTKFile>` and the one `<Piece>`
/// say, every DataArray, and where `<AppendedData>` begins.
#[derive(Debug, Default)]
struct Markup {
    file: Option<Attrs>,
    piece: Attrs,
    has_piece: bool,
    arrays: Vec<DataArrayTag>,
    /// The attributes of `<AppendedData>` and the byte position after its start tag.
    appended: Option<(Attrs, usize)>,
}

/// The text that a general reference stands for: a character reference or one
/// of XML's five predefined entities (a DTD's own entities are refused).
fn resolve_ref(r: &BytesRef) -> std::result::Result<String, String> {
    if let Some(c) = r.resolve_char_ref().map_err(|e| e.to_string())? {
        return Ok(c.to_string());
    }
    let name = String::from_utf8_lossy(r);
    quick_xml::escape::resolve_predefined_entity(&name)
        .map(str::to_string)
        .ok_or_else(|| format!("unknown entity '&{name};'"))
}

/// The content of the element just opened, up to its end tag: its text,
/// CDATA and references; nested elements and their text are skipped.
fn read_body(r: &mut Reader<&[u8]>) -> std::result::Result<Vec<u8>, String> {
    let mut text = Vec::new();
    let mut depth = 0usize;
    loop {
        match r.read_event().map_err(|e| format!("malformed XML: {e}"))? {
            Event::Start(_) => depth += 1,
            Event::End(_) if depth == 0 => return Ok(text),
            Event::End(_) => depth -= 1,
            Event::Text(t) if depth == 0 => text.extend_from_slice(&t),
            Event::CData(t) if depth == 0 => text.extend_from_slice(&t),
            Event::GeneralRef(g) if depth == 0 => {
                text.extend_from_slice(resolve_ref(&g)?.as_bytes())
            }
            Event::Eof => return Err("the file ends inside a DataArray (truncated)".into()),
            _ => {}
        }
    }
}

impl Markup {
    /// Walk the elements with quick-xml, keeping for each open element the
    /// section it is in. The walk stops at `<AppendedData>`: what follows its
    /// start tag is raw bytes, not XML, and is never handed to the parser.
    fn parse(path: &Path, doc: &[u8]) -> Result<Markup> {
        let mut r = Reader::from_reader(doc);
        let mut m = Markup::default();
        let mut sections = vec![Section::Other];
        loop {
            let pos = r.buffer_position() as usize;
            let at = |p: usize, msg: String| Error::parse(path, Some(line_of(doc, p)), msg);
            let ev = r
                .read_event()
                .map_err(|e| at(r.error_position() as usize, format!("malformed XML: {e}")))?;
            let (e, empty) = match ev {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(_) => {
                    sections.pop();
                    continue;
                }
                Event::Eof => return Ok(m),
                _ => continue,
            };
            let attrs = Attrs::of(&e).map_err(|msg| at(pos, msg))?;
            let here = *sections.last().unwrap_or(&Section::Other);
            match e.name().as_ref() {
                b"VTKFile" => m.file = Some(attrs),
                b"Piece" if m.has_piece => {
                    return Err(at(pos, "multi-piece VTK files are not supported".into()))
                }
                b"Piece" => {
                    m.has_piece = true;
                    m.piece = attrs;
                }
                b"AppendedData" => {
                    m.appended = Some((attrs, r.buffer_position() as usize));
                    return Ok(m);
                }
                b"DataArray" => {
                    let text = if empty {
                        Vec::new()
                    } else {
                        read_body(&mut r).map_err(|msg| at(pos, msg))?
                    };
                    let a =
                        DataArrayTag::new(&attrs, here, text, pos).map_err(|msg| at(pos, msg))?;
                    m.arrays.push(a);
                    continue;
                }
                _ => {}
            }
            if !empty {
                sections.push(Section::of(e.name().as_ref()).unwrap_or(here));
            }
        }
    }
}

/// The appended section: the bytes after its `_` marker up to
/// `</AppendedData>`, and the offsets at which arrays start there (sorted),
/// which tell where each one ends.
struct Appended<'a> {
    data: &'a [u8],
    base64: bool,
    starts: Vec<usize>,
}

impl<'a> Appended<'a> {
    fn new(
        doc: &'a [u8],
        attrs: &Attrs,
        after_tag: usize,
        arrays: &[DataArrayTag],
    ) -> std::result::Result<Self, String> {
        let base64 = match attrs.get("encoding").unwrap_or("raw") {
            "raw" => false,
            "base64" => true,
            other => {
                return Err(format!(
                    "<AppendedData> encoding '{other}' is not raw or base64"
                ))
            }
        };
        let rest = &doc[after_tag..];
        let marker = rest
            .iter()
            .position(|c| !c.is_ascii_whitespace())
            .filter(|&p| rest[p] == b'_')
            .ok_or("no '_' marker at the start of <AppendedData>")?;
        let end = rest
            .windows(b"</AppendedData>".len())
            .rposition(|w| w == b"</AppendedData>")
            .filter(|&e| e > marker)
            .ok_or("no </AppendedData> after the appended data (truncated)")?;
        let mut starts: Vec<usize> = arrays
            .iter()
            .filter_map(|a| match a.format {
                Format::Appended(off) => Some(off),
                _ => None,
            })
            .collect();
        starts.sort_unstable();
        Ok(Appended {
            data: &rest[marker + 1..end],
            base64,
            starts,
        })
    }

    /// The bytes of the array at `offset`: up to the next array's offset.
    fn array(&self, offset: usize) -> std::result::Result<&'a [u8], String> {
        if offset > self.data.len() {
            return Err(format!(
                "offset {offset} is past the end of the appended data (truncated)"
            ));
        }
        let end = self
            .starts
            .iter()
            .find(|&&s| s > offset)
            .map_or(self.data.len(), |&s| s.min(self.data.len()));
        Ok(&self.data[offset..end])
    }
}

/// A count that an array must match: tuples, and the attribute that said so.
#[derive(Clone, Copy, Debug)]
struct Expect {
    tuples: usize,
    attr: &'static str,
}

/// What a `<Piece>` announces (each None when the attribute is absent).
#[derive(Debug, Default)]
struct Counts {
    points: Option<usize>,
    cells: Option<usize>,
    /// NumberOfVerts, NumberOfLines, NumberOfPolys, NumberOfStrips.
    poly: [Option<usize>; 4],
}

const POLY_COUNTS: [(u8, &str); 4] = [
    (VTK_POLY_VERTEX, "NumberOfVerts"),
    (VTK_POLY_LINE, "NumberOfLines"),
    (VTK_POLYGON, "NumberOfPolys"),
    (VTK_TRIANGLE_STRIP, "NumberOfStrips"),
];

/// A parsed VTK XML file and how its arrays are stored: the context of every
/// step of reading.
struct XmlDoc<'a> {
    path: &'a Path,
    doc: &'a [u8],
    unstructured: bool,
    layout: Layout,
    counts: Counts,
    appended: Option<Appended<'a>>,
    arrays: Vec<DataArrayTag>,
}

impl<'a> XmlDoc<'a> {
    fn err(&self, pos: Option<usize>, msg: impl Into<String>) -> Error {
        Error::parse(self.path, pos.map(|p| line_of(self.doc, p)), msg)
    }

    /// The file's kind, binary layout and counts, from `<VTKFile>` and `<Piece>`.
    fn new(path: &'a Path, doc: &'a [u8], m: Markup) -> Result<Self> {
        let perr = |msg: String| Error::parse(path, None, msg);
        let file = m
            .file
            .ok_or_else(|| perr("no <VTKFile> element: not a VTK XML file".into()))?;
        let unstructured = match file.get("type").unwrap_or("") {
            "UnstructuredGrid" => true,
            "PolyData" => false,
            kind => {
                return Err(perr(format!(
                    "VTK XML type '{kind}' is not supported (UnstructuredGrid or PolyData)"
                )))
            }
        };
        let layout = layout(&file).map_err(perr)?;
        let counts = counts(&m.piece).map_err(perr)?;
        let appended = match &m.appended {
            None => None,
            Some((a, after)) => Some(Appended::new(doc, a, *after, &m.arrays).map_err(perr)?),
        };
        Ok(XmlDoc {
            path,
            doc,
            unstructured,
            layout,
            counts,
            appended,
            arrays: m.arrays,
        })
    }
}

/// Byte order, header word and compressor of the binary arrays.
fn layout(file: &Attrs) -> std::result::Result<Layout, String> {
    let big_endian = match file.get("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => false,
        "BigEndian" => true,
        o => return Err(format!("unknown byte_order '{o}'")),
    };
    let header = match file.get("header_type").unwrap_or("UInt32") {
        "UInt32" => Ty::U32,
        "UInt64" => Ty::U64,
        h => return Err(format!("unknown header_type '{h}' (UInt32 or UInt64)")),
    };
    let zlib = match file.get("compressor").unwrap_or("") {
        "" => false,
        "vtkZLibDataCompressor" => true,
        c => {
            return Err(format!(
                "compressor '{c}' is not supported (use zlib or none)"
            ))
        }
    };
    Ok(Layout {
        big_endian,
        header,
        zlib,
    })
}

/// The counts a `<Piece>` announces.
fn counts(piece: &Attrs) -> std::result::Result<Counts, String> {
    let get = |k: &str| -> std::result::Result<Option<usize>, String> {
        piece
            .get(k)
            .map(|s| count(s).ok_or_else(|| format!("{k}='{s}' is not a count")))
            .transpose()
    };
    let mut poly = [None; 4];
    for (p, (_, k)) in poly.iter_mut().zip(POLY_COUNTS) {
        *p = get(k)?;
    }
    Ok(Counts {
        points: get("NumberOfPoints")?,
        cells: get("NumberOfCells")?,
        poly,
    })
}

impl XmlDoc<'_> {
    /// The values of one array, as its type says (integers exact). When
    /// `expect` is known, the count is checked before the values are decoded
    /// (against the binary header, or the size of the text).
    fn decode(&self, a: &DataArrayTag, expect: Option<Expect>) -> Result<Values> {
        let fail = |msg: String| self.err(Some(a.pos), format!("DataArray '{}': {msg}", a.name));
        let want = expect
            .map(|e| {
                let n = e.tuples.checked_mul(a.components);
                n.ok_or_else(|| {
                    fail(format!(
                        "{}={} is more than a file can hold",
                        e.attr, e.tuples
                    ))
                })
            })
            .transpose()?;
        let values = match a.format {
            Format::Ascii => self.ascii(a, want),
            Format::Binary => {
                let bytes = decode_base64(&a.text).map_err(&fail)?;
                self.binary(a, &bytes, want)
            }
            Format::Appended(off) => self.appended(a, off, want),
        }
        .map_err(&fail)?;
        match (expect, want) {
            (Some(e), Some(n)) if values.len() != n => Err(fail(format!(
                "holds {} values where {}={} × {} components needs {n}",
                values.len(),
                e.attr,
                e.tuples,
                a.components
            ))),
            _ => Ok(values),
        }
    }

    /// Ascii numbers. A count the text is too short to hold (each number takes
    /// a character and a separator) is refused before parsing.
    fn ascii(&self, a: &DataArrayTag, want: Option<usize>) -> std::result::Result<Values, String> {
        if let Some(n) = want.filter(|&n| n > a.text.len() / 2 + 1) {
            return Err(format!(
                "needs {n} values but its text has {} bytes",
                a.text.len()
            ));
        }
        let text =
            std::str::from_utf8(&a.text).map_err(|_| "ascii data is not text".to_string())?;
        parse_ascii(text.split_whitespace(), !a.ty.is_float())
    }

    /// Values from the header and payload bytes of a binary array.
    fn binary(
        &self,
        a: &DataArrayTag,
        bytes: &[u8],
        want: Option<usize>,
    ) -> std::result::Result<Values, String> {
        let size = a.ty.size();
        let want = want
            .map(|n| {
                n.checked_mul(size)
                    .ok_or(format!("{n} values are more than a file can hold"))
            })
            .transpose()?;
        let payload = self.layout.unpack(bytes, want)?;
        if payload.len() % size != 0 {
            return Err(format!(
                "{} bytes are not a whole number of {}-byte values",
                payload.len(),
                size
            ));
        }
        let be = self.layout.big_endian;
        Ok(if a.ty.is_float() {
            Values::Float(a.ty.decode(&payload, be))
        } else {
            Values::Int(a.ty.decode_int(&payload, be))
        })
    }

    /// An array in `<AppendedData>`, raw or base64.
    fn appended(
        &self,
        a: &DataArrayTag,
        off: usize,
        want: Option<usize>,
    ) -> std::result::Result<Values, String> {
        let app = self
            .appended
            .as_ref()
            .ok_or("is appended but the file has no <AppendedData>")?;
        let bytes = app.array(off)?;
        let bytes = if app.base64 {
            Cow::Owned(decode_base64(bytes)?)
        } else {
            Cow::Borrowed(bytes)
        };
        self.binary(a, &bytes, want)
    }

    /// The arrays of one section, in document order.
    fn section(&self, s: Section) -> impl Iterator<Item = &DataArrayTag> {
        self.arrays.iter().filter(move |a| a.section == s)
    }

    /// Point coordinates: the (last) array of `<Points>`, three components.
    fn read_points(&self) -> Result<Vec<f64>> {
        let Some(a) = self.section(Section::Points).last() else {
            return Ok(Vec::new());
        };
        if a.components != 3 {
            return Err(self.err(
                Some(a.pos),
                format!("Points have {} components, not 3", a.components),
            ));
        }
        let expect = self.counts.points.map(|tuples| Expect {
            tuples,
            attr: "NumberOfPoints",
        });
        Ok(self.decode(a, expect)?.into_f64())
    }

    /// An integer array of a cell section (connectivity, offsets, types).
    fn ints(&self, a: &DataArrayTag, expect: Option<Expect>) -> Result<Vec<i64>> {
        self.decode(a, expect)?
            .into_ints(&a.name)
            .map_err(|m| self.err(Some(a.pos), m))
    }

    /// One cell list from its connectivity and offsets arrays (either may be missing: no cells).
    fn split(
        &self,
        conn: Option<&DataArrayTag>,
        offs: Option<&DataArrayTag>,
        expect: Option<Expect>,
    ) -> Result<Vec<Vec<usize>>> {
        let (Some(conn), Some(offs)) = (conn, offs) else {
            return Ok(Vec::new());
        };
        let ends = self.ints(offs, expect)?;
        let conn_v = self.ints(conn, None)?;
        split_offsets(&conn_v, 0, &ends).map_err(|m| self.err(Some(offs.pos), m))
    }

    /// The cells: for an unstructured grid `<Cells>` (connectivity, offsets,
    /// types); for poly data each of Verts, Lines, Polys and Strips.
    fn read_cells(&self) -> Result<Vec<(u8, Vec<usize>)>> {
        let named = |s: Section, n: &str| self.section(s).filter(|a| a.name == n).last();
        let mut lists = Vec::new();
        let mut types = Vec::new();
        if self.unstructured {
            let expect = self.counts.cells.map(|tuples| Expect {
                tuples,
                attr: "NumberOfCells",
            });
            lists.push((
                0,
                self.split(
                    named(Section::Cells, "connectivity"),
                    named(Section::Cells, "offsets"),
                    expect,
                )?,
            ));
            if let Some(t) = named(Section::Cells, "types") {
                types = cell_types(&self.ints(t, expect)?).map_err(|m| self.err(Some(t.pos), m))?;
            }
        } else {
            for (i, (kind, attr)) in POLY_COUNTS.into_iter().enumerate() {
                let s = Section::Poly(kind);
                let conn = self.section(s).filter(|a| a.name != "offsets").last();
                let expect = self.counts.poly[i].map(|tuples| Expect { tuples, attr });
                lists.push((kind, self.split(conn, named(s, "offsets"), expect)?));
            }
        }
        finish_cells(self.unstructured, &types, lists).map_err(|m| self.err(None, m))
    }

    /// Named point or cell data: every array of `<PointData>` or `<CellData>`.
    fn read_data_section(
        &self,
        s: Section,
        expect: Option<Expect>,
    ) -> Result<Vec<crate::mesh::DataArray>> {
        self.section(s)
            .map(|a| Ok(self.decode(a, expect)?.into_data(&a.name, a.components)))
            .collect()
    }

    /// How many tuples cell data must have: NumberOfCells, or for poly data
    /// the sum of the four cell counts that are given.
    fn cell_count(&self) -> Option<Expect> {
        if self.unstructured {
            return self.counts.cells.map(|tuples| Expect {
                tuples,
                attr: "NumberOfCells",
            });
        }
        let given: Vec<usize> = self.counts.poly.iter().flatten().copied().collect();
        let tuples = given.iter().try_fold(0usize, |s, &n| s.checked_add(n))?;
        (!given.is_empty()).then_some(Expect {
            tuples,
            attr: "NumberOfVerts+Lines+Polys+Strips",
        })
    }
}

/// Read a VTK XML unstructured grid or poly data.
pub fn read_xml(path: &Path, doc: &[u8]) -> Result<RawGrid> {
    let end = doc
        .iter()
        .rposition(|c| !c.is_ascii_whitespace())
        .map_or(0, |p| p + 1);
    if !doc[..end].ends_with(b"</VTKFile>") {
        return Err(Error::parse(
            path,
            None,
            "the file does not end with </VTKFile>: truncated or not a VTK XML file",
        ));
    }
    let x = XmlDoc::new(path, doc, Markup::parse(path, doc)?)?;
    let points_expect = x.counts.points.map(|tuples| Expect {
        tuples,
        attr: "NumberOfPoints",
    });
    let g = RawGrid {
        points: x.read_points()?,
        cells: x.read_cells()?,
        point_data: x.read_data_section(Section::PointData, points_expect)?,
        cell_data: x.read_data_section(Section::CellData, x.cell_count())?,
    };
    g.check_indices().map_err(|m| x.err(None, m))?;
    Ok(g)
}
