//! 3D Slicer's landmark files: markups JSON (`.mrk.json`, Slicer ≥ 4.11;
//! the layout of its published schema, `markups-schema-v1.0.3.json`) and
//! the legacy fiducial list (`.fcsv`). Control point labels are the names,
//! a description naming a surface (`skull`, `face`, …) is the surface.
//! Both are read in LPS or RAS and written in LPS, as Slicer writes them.

use super::{check_unique, finite_point, surface_of, Landmark};
use crate::io::frame::Frame;
use serde::Serialize;
use serde_json::Value;

const SCHEMA: &str = "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#";

/// The frame a markups `coordinateSystem` names (LPS when absent, as the
/// schema says).
fn markups_frame(node: &Value, k: usize) -> Result<Frame, String> {
    match node.get("coordinateSystem") {
        None => Ok(Frame::Lps),
        Some(Value::String(s)) => Frame::parse(s).ok_or_else(|| {
            format!("markups {k}: unknown coordinateSystem '{s}' (known: LPS, RAS)")
        }),
        Some(v) => Err(format!(
            "markups {k}: coordinateSystem is {v}, not a string (LPS or RAS)"
        )),
    }
}

/// Refuse units other than millimetres (masque's).
fn check_units(node: &Value, k: usize) -> Result<(), String> {
    match node.get("coordinateUnits").and_then(|u| match u {
        Value::String(s) => Some(s.as_str()),
        Value::Array(a) => a.first().and_then(Value::as_str),
        _ => None,
    }) {
        None | Some("mm") => Ok(()),
        Some(u) => Err(format!(
            "markups {k}: coordinateUnits '{u}': masque reads millimetres only"
        )),
    }
}

/// One control point: its label, description and position (in `frame`).
fn control_point(p: &Value, k: usize, i: usize, frame: Frame) -> Result<Landmark, String> {
    let place = format!("markups {k}, control point {}", i + 1);
    let label = p.get("label").and_then(Value::as_str).unwrap_or("").trim();
    if label.is_empty() {
        return Err(format!(
            "{place}: no label (masque pairs landmarks by name: name it in Slicer)"
        ));
    }
    let status = p
        .get("positionStatus")
        .and_then(Value::as_str)
        .unwrap_or("defined");
    if status != "defined" {
        return Err(format!(
            "{place} ('{label}'): its position is '{status}', not placed (place it in Slicer or delete it)"
        ));
    }
    let xyz = p
        .get("position")
        .and_then(Value::as_array)
        .filter(|a| a.len() == 3)
        .and_then(|a| {
            let v: Vec<f64> = a.iter().filter_map(Value::as_f64).collect();
            (v.len() == 3).then(|| [v[0], v[1], v[2]])
        })
        .ok_or_else(|| format!("{place} ('{label}'): position is not three numbers"))?;
    let description = p.get("description").and_then(Value::as_str).unwrap_or("");
    Ok(Landmark {
        name: label.to_string(),
        surface: surface_of(description),
        point: frame.to_lps(finite_point(xyz, &place)?),
    })
}

/// Parse a markups JSON file: the control points of its point lists
/// (`"type": "Fiducial"`), in LPS.
pub fn parse_mrk_json(text: &str) -> Result<Vec<Landmark>, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let doc: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let nodes = doc
        .get("markups")
        .and_then(Value::as_array)
        .ok_or("no \"markups\" list: not a Slicer markups file")?;
    let mut out = Vec::new();
    let mut places = Vec::new();
    let mut other_types = Vec::new();
    for (k, node) in nodes.iter().enumerate() {
        let kind = node.get("type").and_then(Value::as_str).unwrap_or("");
        if kind != "Fiducial" {
            other_types.push(kind.to_string());
            continue;
        }
        let frame = markups_frame(node, k + 1)?;
        check_units(node, k + 1)?;
        let points = node
            .get("controlPoints")
            .and_then(Value::as_array)
            .map_or(&[][..], Vec::as_slice);
        for (i, p) in points.iter().enumerate() {
            out.push(control_point(p, k + 1, i, frame)?);
            places.push(format!("{}", places.len() + 1));
        }
    }
    if out.is_empty() {
        return Err(if other_types.is_empty() {
            "no control points (an empty point list)".into()
        } else {
            format!(
                "no point list (type Fiducial) with control points; the file holds: {}",
                other_types.join(", ")
            )
        });
    }
    check_unique(
        &out,
        "control point",
        &places,
        "no description names its surface (skull, face)",
    )?;
    Ok(out)
}

/// A control point as Slicer 5 writes it.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ControlPoint<'a> {
    id: String,
    label: &'a str,
    description: &'a str,
    #[serde(rename = "associatedNodeID")]
    associated_node_id: &'a str,
    position: [f64; 3],
    orientation: [f64; 9],
    selected: bool,
    locked: bool,
    visibility: bool,
    position_status: &'a str,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Markups<'a> {
    #[serde(rename = "type")]
    kind: &'a str,
    coordinate_system: &'a str,
    coordinate_units: &'a str,
    locked: bool,
    fixed_number_of_control_points: bool,
    label_format: &'a str,
    last_used_control_point_number: usize,
    control_points: Vec<ControlPoint<'a>>,
    measurements: [(); 0],
}

#[derive(Serialize)]
struct MarkupsFile<'a> {
    #[serde(rename = "@schema")]
    schema: &'a str,
    markups: [Markups<'a>; 1],
}

/// Landmarks as a Slicer markups point list (LPS; the surface, if any, as
/// each control point's description).
pub fn to_mrk_json(landmarks: &[Landmark]) -> String {
    let control_points = landmarks
        .iter()
        .enumerate()
        .map(|(i, l)| ControlPoint {
            id: (i + 1).to_string(),
            label: &l.name,
            description: l.surface.as_deref().unwrap_or(""),
            associated_node_id: "",
            position: l.point.coords.into(),
            orientation: [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
            selected: true,
            locked: false,
            visibility: true,
            position_status: "defined",
        })
        .collect();
    let file = MarkupsFile {
        schema: SCHEMA,
        markups: [Markups {
            kind: "Fiducial",
            coordinate_system: "LPS",
            coordinate_units: "mm",
            locked: false,
            fixed_number_of_control_points: false,
            label_format: "%N-%d",
            last_used_control_point_number: landmarks.len(),
            control_points,
            measurements: [],
        }],
    };
    let mut s = serde_json::to_string_pretty(&file).expect("markups serialise");
    s.push('\n');
    s
}

/// The columns of an `.fcsv` written by Slicer 4.x and 5.
const FCSV_COLUMNS: &str = "id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID";

/// The frame an fcsv `# CoordinateSystem = …` line names: LPS/RAS, or the
/// numbers of Slicer 4.x's enum (0 RAS, 1 LPS).
fn fcsv_frame(value: &str) -> Result<Frame, String> {
    match value.trim() {
        "0" => Ok(Frame::Ras),
        "1" => Ok(Frame::Lps),
        v => Frame::parse(v)
            .ok_or_else(|| format!("unknown CoordinateSystem '{v}' (known: LPS, RAS, 0, 1)")),
    }
}

/// Parse a legacy Slicer fiducial list. A file without a CoordinateSystem
/// line is RAS (Slicer before 4.11 wrote no such line and stored RAS).
pub fn parse_fcsv(text: &str) -> Result<Vec<Landmark>, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut frame = Frame::Ras;
    let mut columns: Vec<String> = FCSV_COLUMNS.split(',').map(str::to_string).collect();
    let mut out = Vec::new();
    let mut places = Vec::new();
    let mut seen_header = false;
    for (n, line) in text.lines().enumerate().map(|(k, l)| (k + 1, l.trim())) {
        if let Some(comment) = line.strip_prefix('#') {
            let Some((key, value)) = comment.split_once('=') else {
                continue;
            };
            match key.trim().to_ascii_lowercase().as_str() {
                "coordinatesystem" => {
                    frame = fcsv_frame(value).map_err(|e| format!("line {n}: {e}"))?
                }
                "columns" => columns = value.split(',').map(|c| c.trim().to_string()).collect(),
                "markups fiducial file version" => seen_header = true,
                _ => {}
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let col = |name: &str| columns.iter().position(|c| c == name);
        let (Some(x), Some(y), Some(z)) = (col("x"), col("y"), col("z")) else {
            return Err(format!("line {n}: the columns line names no x, y, z"));
        };
        let f = super::csv_fields(line);
        let num = |i: usize| -> Result<f64, String> {
            let s = f.get(i).ok_or(format!("line {n}: too few fields"))?;
            s.parse()
                .map_err(|_| format!("line {n}: '{s}' is not a number"))
        };
        let xyz = [num(x)?, num(y)?, num(z)?];
        let field = |name: &str| col(name).and_then(|i| f.get(i)).map_or("", String::as_str);
        let name = field("label").trim();
        if name.is_empty() {
            return Err(format!(
                "line {n}: no label (masque pairs landmarks by name)"
            ));
        }
        out.push(Landmark {
            name: name.to_string(),
            surface: surface_of(field("desc")),
            point: frame.to_lps(finite_point(xyz, &format!("line {n}"))?),
        });
        places.push(n.to_string());
    }
    if out.is_empty() {
        return Err(if seen_header {
            "a fiducial list with no points".into()
        } else {
            "no points (and no '# Markups fiducial file version' line: not a Slicer .fcsv?)".into()
        });
    }
    check_unique(
        &out,
        "line",
        &places,
        "no desc column names its surface (skull, face)",
    )?;
    Ok(out)
}

/// Landmarks as a Slicer fiducial list (LPS; the surface as `desc`).
pub fn to_fcsv(landmarks: &[Landmark]) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n# columns = {FCSV_COLUMNS}\n"
    );
    for (i, l) in landmarks.iter().enumerate() {
        let p = l.point;
        let _ = writeln!(
            s,
            "{},{:.6},{:.6},{:.6},0,0,0,1,1,1,0,{},{},",
            i + 1,
            p.x,
            p.y,
            p.z,
            super::csv_quote(&l.name),
            super::csv_quote(l.surface.as_deref().unwrap_or(""))
        );
    }
    s
}
