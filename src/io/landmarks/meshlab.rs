//! MeshLab's picked points (`.pp`, its PickPoints filter): an XML list of
//! `<point x= y= z= active= name=/>` in the mesh's own coordinates (no
//! frame). A point MeshLab marks inactive (`active="0"`) was not placed.

use super::{check_unique, finite_point, Landmark};
use crate::io::vtk_read::Attrs;
use quick_xml::events::Event;
use quick_xml::Reader;

/// One picked point, the `i`th (1-based) of the file.
fn point(attrs: &Attrs, i: usize) -> Result<Landmark, String> {
    let get = |k: &str| attrs.get(k).map(str::trim);
    let place = format!("point {i}");
    let name = get("name").unwrap_or("");
    if name.is_empty() {
        return Err(format!("{place}: no name (masque pairs landmarks by name)"));
    }
    if get("active") == Some("0") {
        return Err(format!(
            "{place} ('{name}'): inactive (not placed in MeshLab): place it or delete it"
        ));
    }
    let num = |k: &str| -> Result<f64, String> {
        let s = get(k).ok_or(format!("{place} ('{name}'): no {k}"))?;
        s.parse()
            .map_err(|_| format!("{place} ('{name}'): {k}='{s}' is not a number"))
    };
    Ok(Landmark {
        name: name.to_string(),
        surface: None,
        point: finite_point([num("x")?, num("y")?, num("z")?], &place)?,
    })
}

/// Parse a MeshLab picked-points file.
pub fn parse_pp(text: &str) -> Result<Vec<Landmark>, String> {
    let mut r = Reader::from_str(text);
    let mut out = Vec::new();
    let mut root_seen = false;
    loop {
        match r.read_event().map_err(|e| format!("malformed XML: {e}"))? {
            Event::Start(e) | Event::Empty(e) => match e.name().as_ref() {
                b"PickedPoints" => root_seen = true,
                b"point" if root_seen => out.push(point(&Attrs::of(&e)?, out.len() + 1)?),
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    if !root_seen {
        return Err("no <PickedPoints> element: not a MeshLab picked points file".into());
    }
    if out.is_empty() {
        return Err("no points".into());
    }
    let places: Vec<String> = (1..=out.len()).map(|i| i.to_string()).collect();
    check_unique(
        &out,
        "point",
        &places,
        "a .pp file has no surfaces: one file per surface",
    )?;
    Ok(out)
}

/// XML-escape an attribute value.
fn escape(s: &str) -> String {
    quick_xml::escape::escape(s).into_owned()
}

/// Landmarks as MeshLab picked points. A .pp file has no surfaces: a name
/// on two surfaces (a skull and a face row) is refused.
pub fn to_pp(landmarks: &[Landmark]) -> Result<String, String> {
    use std::fmt::Write as _;
    if let Some(l) = landmarks.iter().find(|l| !l.on_face()) {
        return Err(format!(
            "the landmark '{}' is on the {}, and a .pp file has no surfaces: read back, it would be a \
             face landmark; write .mrk.json, .fcsv or .csv (or one .pp of face landmarks)",
            l.name,
            l.surface.as_deref().unwrap_or("")
        ));
    }
    for (k, l) in landmarks.iter().enumerate() {
        if landmarks[..k].iter().any(|o| o.name == l.name) {
            return Err(format!(
                "the landmark '{}' is on two surfaces and a .pp file cannot say which: \
                 write .mrk.json, .fcsv or .csv, or one .pp per surface",
                l.name
            ));
        }
    }
    let mut s = String::from(
        "<!DOCTYPE PickedPoints>\n<PickedPoints>\n <DocumentData>\n  <DataFileName name=\"\"/>\n  <templateName name=\"\"/>\n </DocumentData>\n",
    );
    for l in landmarks {
        let p = l.point;
        let _ = writeln!(
            s,
            " <point x=\"{:.6}\" y=\"{:.6}\" z=\"{:.6}\" active=\"1\" name=\"{}\"/>",
            p.x,
            p.y,
            p.z,
            escape(&l.name)
        );
    }
    s.push_str("</PickedPoints>\n");
    Ok(s)
}
