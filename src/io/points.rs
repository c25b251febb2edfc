//! Point lists as text: one point per line, `x y z` separated by white
//! space or commas (the `--points` of `masque sdf`); `#` comments, blank
//! lines and one header line (`x,y,z`) are skipped.

use crate::error::{Error, Result};
use nalgebra::Point3;
use std::path::Path;

/// Read a point list; errors name the file and line.
pub fn read_points(path: &Path) -> Result<Vec<Point3<f64>>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    let mut first = true;
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        let header = fields.iter().all(|f| f.parse::<f64>().is_err());
        if std::mem::take(&mut first) && header {
            continue;
        }
        let v: Vec<f64> = fields
            .iter()
            .map(|s| s.parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| Error::parse(path, Some(ln + 1), "expected three numbers x y z"))?;
        if v.len() != 3 || !v.iter().all(|x| x.is_finite()) {
            return Err(Error::parse(
                path,
                Some(ln + 1),
                "expected three finite numbers x y z",
            ));
        }
        out.push(Point3::new(v[0], v[1], v[2]));
    }
    if out.is_empty() {
        return Err(Error::parse(path, None, "no points"));
    }
    Ok(out)
}
