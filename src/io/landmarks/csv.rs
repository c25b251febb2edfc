//! Landmarks as plain CSV: `name,x,y,z`, or `name,surface,x,y,z` (the
//! phantom's `landmarks.csv`, surface `skull` or `face`), with a header
//! line. The coordinates are the file's, taken as they are (no frame).

use super::Landmark;
use crate::error::{Error, Result};
use nalgebra::Point3;
use std::path::Path;

/// Write landmarks as CSV (6 decimals: a micrometre), with the `surface`
/// column when any landmark has a surface.
pub fn to_csv(landmarks: &[Landmark]) -> String {
    use std::fmt::Write as _;
    let with_surface = landmarks.iter().any(|l| l.surface.is_some());
    let mut out = String::from(if with_surface {
        "name,surface,x,y,z\n"
    } else {
        "name,x,y,z\n"
    });
    for l in landmarks {
        let surface = match (with_surface, &l.surface) {
            (false, _) => String::new(),
            (true, s) => format!("{},", csv_quote(s.as_deref().unwrap_or(""))),
        };
        let p = l.point;
        let name = csv_quote(&l.name);
        let _ = writeln!(out, "{name},{surface}{:.6},{:.6},{:.6}", p.x, p.y, p.z);
    }
    out
}

/// Write a landmark CSV atomically.
pub fn write_csv(path: &Path, landmarks: &[Landmark]) -> Result<()> {
    crate::io::write_text(path, &to_csv(landmarks))
}

/// Read a landmark CSV. Errors name the file and line.
pub fn read_csv(path: &Path) -> Result<Vec<Landmark>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_csv(&text).map_err(|e| Error::input(format!("{}: {e}", path.display())))
}

/// A small CSV table's header line, its column names (trimmed, lower
/// case) and its other non-blank lines with their 1-based numbers; None
/// when there is no line. A UTF-8 byte-order mark first (spreadsheets write
/// one: invisible, not a column) is skipped.
pub fn csv_table(text: &str) -> Option<(&str, Vec<String>, Vec<(usize, &str)>)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| (k + 1, l));
    let (_, header) = lines.next()?;
    let cols = csv_fields(header)
        .iter()
        .map(|c| c.to_lowercase())
        .collect();
    Some((header, cols, lines.collect()))
}

/// A line's comma-separated fields, trimmed. A field in double quotes may
/// hold commas and doubled quotes (`"Sn, subnasale"`, `"q""x"`: RFC 4180,
/// as spreadsheets and Slicer's `.fcsv` writer quote them).
pub fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            '"' if quoted => quoted = false,
            '"' if field.trim().is_empty() => {
                field.clear();
                quoted = true;
            }
            ',' if !quoted => out.push(std::mem::take(&mut field).trim().to_string()),
            c => field.push(c),
        }
    }
    out.push(field.trim().to_string());
    out
}

/// A field as [`csv_fields`] reads it back: quoted when it holds a comma,
/// a quote or surrounding blanks.
pub fn csv_quote(field: &str) -> String {
    if field.contains([',', '"']) || field.trim() != field {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

pub fn parse_csv(text: &str) -> std::result::Result<Vec<Landmark>, String> {
    let mut out = Vec::new();
    let Some((header, cols, lines)) = csv_table(text) else {
        return Err(
            "empty landmark file (expected a header name,x,y,z or name,surface,x,y,z)".into(),
        );
    };
    let idx = |n: &str| cols.iter().position(|c| c == n);
    let (Some(name), Some(x), Some(y), Some(z)) = (idx("name"), idx("x"), idx("y"), idx("z"))
    else {
        return Err(format!(
            "line 1: the header '{header}' needs the columns name, x, y, z (and optionally surface)"
        ));
    };
    let surface = idx("surface");
    let mut line_of = Vec::new();
    for (n, line) in lines {
        line_of.push(n);
        let f = csv_fields(line);
        if f.len() > cols.len() && f[cols.len()..].iter().any(|x| !x.is_empty()) {
            return Err(format!(
                "line {}: {} fields, but the header has {} (a decimal comma? write 34.7, not 34,7)",
                n,
                f.len(),
                cols.len()
            ));
        }
        let get = |i: usize| {
            f.get(i)
                .map(String::as_str)
                .ok_or_else(|| format!("line {}: too few fields", n))
        };
        let num = |i: usize| -> std::result::Result<f64, String> {
            let s = get(i)?;
            let v: f64 = s
                .parse()
                .map_err(|_| format!("line {}: '{s}' is not a number", n))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("line {}: coordinate '{s}' is not finite", n))
            }
        };
        out.push(Landmark {
            name: get(name)?.to_string(),
            surface: surface.map(get).transpose()?.map(str::to_string),
            point: Point3::new(num(x)?, num(y)?, num(z)?),
        });
    }
    if out.is_empty() {
        return Err("the landmark file has a header but no landmarks".into());
    }
    let lines: Vec<String> = line_of.iter().map(|n| n.to_string()).collect();
    super::check_unique(
        &out,
        "line",
        &lines,
        "the file has no surface column: a skull and a face row? say which surface each row is on \
         (name,surface,x,y,z)",
    )?;
    Ok(out)
}
