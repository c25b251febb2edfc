//! The VTK readers on what real VTK writes past the 12-point fixtures
//! (zlib arrays over several blocks, big-endian data, UInt64 headers,
//! appended raw and base64, legacy binary with integer data), on XML that a
//! tag scanner misreads (comments holding `>`, CDATA, entities), and on
//! damaged or lying files, which must be refused with an error naming the
//! file and the problem, never a panic and never an allocation for a count
//! the file cannot hold.
use masque::io;
use masque::mesh::DataValues;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Check a Kuhn box of n³ cubes of edge h as tests/data/make_fixtures.py
/// writes it: point data u = (0.1x, −0.2y, 0.3z) and id = point index,
/// region = t % 3 + 1.
fn check_box(name: &str, n: usize, h: f64) {
    let m = io::read_tet_mesh(&data(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(m.vertices.len(), (n + 1).pow(3), "{name}");
    assert_eq!(m.tets.len(), 6 * n.pow(3), "{name}");
    let side = n as f64 * h;
    assert!(
        (m.volume() - side.powi(3)).abs() < 1e-9,
        "{name}: volume {}",
        m.volume()
    );
    let expect: Vec<i32> = (0..m.tets.len()).map(|t| (t % 3 + 1) as i32).collect();
    assert_eq!(m.regions, expect, "{name}");
    let DataValues::F64(u) = &m.data.point("u").expect("u").values else {
        panic!("{name}: u is not float")
    };
    for (i, p) in m.vertices.iter().enumerate() {
        let e = [0.1 * p.x, -0.2 * p.y, 0.3 * p.z];
        for c in 0..3 {
            assert!((u[3 * i + c] - e[c]).abs() < 1e-12, "{name}: u[{i}]");
        }
    }
    let DataValues::I32(id) = &m.data.point("id").expect("id").values else {
        panic!("{name}: id is not an integer array")
    };
    assert!(
        id.iter().enumerate().all(|(i, &v)| v == i as i32),
        "{name}: id"
    );
}

#[test]
fn reads_multi_block_zlib_big_endian_and_uint64_files_written_by_vtk() {
    // 2197 points: Float64 points are 52728 bytes (two 32 KiB zlib blocks,
    // the last partial), Int64 connectivity 331776 bytes (eleven).
    check_box("vtk_blocks.vtu", 12, 0.5); // appended raw, little endian, UInt32
    check_box("vtk_blocks_be64.vtu", 12, 0.5); // inline base64, big endian, UInt64
    check_box("vtk_blocks_be_b64.vtu", 12, 0.5); // appended base64, big endian, UInt32
    check_box("vtk_be_binary.vtu", 3, 1.0); // inline base64, uncompressed, big endian
    check_box("vtk_be_appended.vtu", 3, 1.0); // appended raw, uncompressed, big endian, UInt64
    check_box("vtk_blocks_binary.vtk", 6, 1.0); // legacy 5.1 binary (big endian), FIELD data
}

/// One tet (and a point array) as ascii VTU, with the given pieces of markup.
fn vtu(piece: &str, points: &str, conn: &str, offsets: &str, types: &str, extra: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- written by hand -->
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
<UnstructuredGrid>
<Piece {piece}>
<PointData>
<DataArray type="Float64" Name="a&amp;b" format="ascii">1 2 3 4</DataArray>
{extra}
</PointData>
<Points>
<DataArray type="Float64" NumberOfComponents="3" format="ascii">{points}</DataArray>
</Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>
<DataArray type="Int64" Name="offsets" format="ascii">{offsets}</DataArray>
<DataArray type="UInt8" Name="types" format="ascii">{types}</DataArray>
</Cells>
</Piece>
</UnstructuredGrid>
</VTKFile>
"#
    )
}

const PIECE: &str = r#"NumberOfPoints="4" NumberOfCells="1""#;
const POINTS: &str = "0 0 0 1 0 0 0 1 0 0 0 1";

fn write(dir: &Path, name: &str, text: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The error reading `p` as a tet mesh, which must be an input error naming the file.
fn refusal(p: &Path) -> String {
    let e = match io::read_tet_mesh(p) {
        Ok(_) => panic!("{}: read without error", p.display()),
        Err(e) => e,
    };
    let msg = e.to_string();
    let name = p.file_name().unwrap().to_str().unwrap();
    assert!(e.is_input_error() && msg.contains(name), "{msg}");
    msg
}

#[test]
fn reads_comments_cdata_and_entities_as_xml_says() {
    let dir = tempfile::tempdir().unwrap();
    // A comment holding '>' (and a fake tag) inside the points' text, the
    // points in a CDATA section, a character reference as a separator, and
    // an entity in an array name.
    let points = "<!-- a > b, <DataArray> --><![CDATA[0 0 0 1 0 0]]>&#32;0 1 0 <!-- > -->0 0 1";
    let extra = r#"<DataArray type="Int32" Name="k" format="ascii"><![CDATA[7 8]]> 9 <!--x>y-->10</DataArray>"#;
    let p = write(
        dir.path(),
        "markup.vtu",
        vtu(PIECE, points, "0 1 2 3", "4", "10", extra),
    );
    let m = io::read_tet_mesh(&p).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.tets, vec![[0, 1, 2, 3]]);
    assert!((m.volume() - 1.0 / 6.0).abs() < 1e-15);
    assert_eq!(m.vertices[3].z, 1.0);
    let a = m.data.point("a&b").expect("array named a&b");
    assert!(matches!(&a.values, DataValues::F64(v) if v == &[1.0, 2.0, 3.0, 4.0]));
    let k = m.data.point("k").expect("k");
    assert!(
        matches!(&k.values, DataValues::I32(v) if v == &[7, 8, 9, 10]),
        "{k:?}"
    );
}

#[test]
fn refuses_bad_connectivity_offsets_and_types() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        ("neg.vtu", "0 1 2 -1", "4", "10", "negative point index -1"),
        ("past.vtu", "0 1 2 3", "5", "10", "invalid offset 5"),
        ("down.vtu", "0 1 2 3", "4 3", "10 10", "invalid offset 3"),
        (
            "big.vtu",
            "0 1 2 4",
            "4",
            "10",
            "references vertex 4, but the file has 4 points",
        ),
        ("type.vtu", "0 1 2 3", "4", "300", "type 300"),
        (
            "frac.vtu",
            "0 1 2 3.5",
            "4",
            "10",
            "'3.5' is not an integer",
        ),
    ];
    for (name, conn, offs, types, want) in cases {
        let piece = if offs.contains(' ') {
            r#"NumberOfPoints="4" NumberOfCells="2""#
        } else {
            PIECE
        };
        let p = write(d, name, vtu(piece, POINTS, conn, offs, types, ""));
        let msg = refusal(&p);
        assert!(msg.contains(want), "{name}: expected '{want}': {msg}");
    }
    // Legacy: a negative index and a negative point count in classic CELLS.
    let legacy = |cells: &str| {
        format!("# vtk DataFile Version 2.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n{POINTS}\n{cells}\nCELL_TYPES 1\n10\n")
    };
    let p = write(d, "neg.vtk", legacy("CELLS 1 5\n4 0 1 2 -1"));
    assert!(refusal(&p).contains("negative point index -1"));
    let p = write(d, "count.vtk", legacy("CELLS 1 5\n-4 0 1 2 3"));
    assert!(refusal(&p).contains("cell 0 has -4 points"));
}

#[test]
fn refuses_counts_the_file_cannot_hold_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let huge = r#"NumberOfPoints="1000000000000" NumberOfCells="1""#;
    let p = write(
        d,
        "huge_ascii.vtu",
        vtu(huge, POINTS, "0 1 2 3", "4", "10", ""),
    );
    let msg = refusal(&p);
    assert!(
        msg.contains("needs 3000000000000 values but its text has"),
        "{msg}"
    );
    // The same count on a binary file (VTK's own, 64 points): the binary
    // header is checked against it before anything is decoded.
    let text = std::fs::read_to_string(data("vtk_be_binary.vtu")).unwrap();
    let p = write(
        d,
        "huge_binary.vtu",
        text.replace(
            r#"NumberOfPoints="64""#,
            r#"NumberOfPoints="1000000000000""#,
        ),
    );
    let msg = refusal(&p);
    assert!(
        msg.contains("announces 1536 bytes where the element's counts need 24000000000000"),
        "{msg}"
    );
    // Legacy headers announcing 4e9 points (12e9 values) for four.
    let ascii = format!("# vtk DataFile Version 2.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4000000000 float\n{POINTS}\n");
    let p = write(d, "huge.vtk", ascii);
    let msg = refusal(&p);
    assert!(
        msg.contains("POINTS: 12000000000 values announced"),
        "{msg}"
    );
    let mut bin = b"# vtk DataFile Version 2.0\nx\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 4000000000 float\n".to_vec();
    bin.extend((0..12).flat_map(|i| (i as f32).to_be_bytes()));
    let p = write(d, "huge_binary.vtk", bin);
    let msg = refusal(&p);
    assert!(
        msg.contains("POINTS: 12000000000 values announced"),
        "{msg}"
    );
}

/// The text of the first `<DataArray …>…</DataArray>` whose start tag contains `key`.
fn array_text(doc: &str, key: &str) -> (usize, usize) {
    let start = doc.find(key).unwrap();
    let open = start + doc[start..].find('>').unwrap() + 1;
    let body_end = open + doc[open..].find('<').unwrap();
    (open, body_end)
}

#[test]
fn refuses_truncated_base64_and_zlib() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Three characters cut out of the inline base64 points: not a whole quantum.
    let text = std::fs::read_to_string(data("vtk_be_binary.vtu")).unwrap();
    let (a, b) = array_text(&text, r#"Name="Points""#);
    let body = text[a..b].trim();
    let cut = format!("{}{}{}", &text[..a], &body[..body.len() - 3], &text[b..]);
    let p = write(d, "b64.vtu", cut);
    let msg = refusal(&p);
    assert!(
        msg.contains("DataArray 'Points'") && msg.contains("invalid base64"),
        "{msg}"
    );
    // The last zlib block of the appended raw data cut short, the end tags kept.
    let bytes = std::fs::read(data("vtk_blocks.vtu")).unwrap();
    let end = bytes
        .windows(15)
        .rposition(|w| w == b"</AppendedData>")
        .unwrap();
    let mut cut = bytes[..end - 40].to_vec();
    cut.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    let p = write(d, "zlib.vtu", cut);
    let msg = refusal(&p);
    assert!(
        msg.contains("DataArray 'types'") && msg.contains("zlib block 0 truncated"),
        "{msg}"
    );
    // The connectivity's header (UInt32 words [#blocks, block size, last
    // block size, …] at its offset after the '_' marker) made to say that its
    // last block is 8 bytes shorter than it inflates to.
    let text = String::from_utf8_lossy(&bytes);
    let tag = text.find(r#"Name="connectivity""#).unwrap();
    let off: usize = text[tag..]
        .split("offset=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let start = text.find("<AppendedData").unwrap();
    let header = start + text[start..].find('_').unwrap() + 1 + off;
    let word = |i: usize| {
        u32::from_le_bytes(
            bytes[header + 4 * i..header + 4 * i + 4]
                .try_into()
                .unwrap(),
        )
    };
    assert!(word(0) > 8, "connectivity spans {} blocks", word(0));
    let mut lying = bytes.clone();
    lying[header + 8..header + 12].copy_from_slice(&(word(2) - 8).to_le_bytes());
    let p = write(d, "inflate.vtu", lying);
    let msg = refusal(&p);
    let last = word(0) - 1;
    assert!(
        msg.contains(&format!("zlib block {last} inflates to")),
        "{msg}"
    );
}

#[test]
fn damaged_files_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "vtk_blocks_be64.vtu",
        "vtk_be_appended.vtu",
        "vtk_blocks_binary.vtk",
        "vtk_blocks.vtu",
    ] {
        let bytes = std::fs::read(data(name)).unwrap();
        let p = dir.path().join(format!("damaged_{name}"));
        for k in 1..64 {
            let at = k * bytes.len() / 64;
            // A byte changed (the end kept, so that the XML still ends with </VTKFile>).
            let mut flipped = bytes.clone();
            flipped[at] ^= 0x5a;
            std::fs::write(&p, &flipped).unwrap();
            if let Err(e) = io::read_tet_mesh(&p) {
                assert!(
                    e.to_string().contains("damaged_"),
                    "{name} flipped at {at}: {e}"
                );
            }
            // A cut, with the XML end tags put back.
            let mut cut = bytes[..at].to_vec();
            if name.ends_with(".vtu") {
                cut.extend_from_slice(b"</VTKFile>\n");
            }
            std::fs::write(&p, &cut).unwrap();
            // (A legacy file has no end marker: a cut between two sections
            // leaves a valid shorter file.)
            match io::read_tet_mesh(&p) {
                Err(e) => assert!(
                    e.to_string().contains("damaged_"),
                    "{name} cut at {at}: {e}"
                ),
                Ok(_) => assert!(name.ends_with(".vtk"), "{name} cut at {at} was read"),
            }
        }
    }
}
