//! Named landmarks, read and written in the formats users have, chosen by
//! extension: the plain CSV of the phantom (`.csv`, [`csv`]), 3D Slicer's
//! markups (`.mrk.json`) and legacy fiducial lists (`.fcsv`) ([`slicer`]),
//! and MeshLab's picked points (`.pp`, [`meshlab`]). Every reader gives the
//! points in masque's frame (LPS where the file names a frame: `io::frame`),
//! names each one, and refuses a file with none, a point without a name or
//! a position, or a name given twice.

mod csv;
mod meshlab;
mod slicer;

pub use csv::{csv_fields, csv_quote, csv_table, parse_csv, read_csv, to_csv, write_csv};
pub use meshlab::{parse_pp, to_pp};
pub use slicer::{parse_fcsv, parse_mrk_json, to_fcsv, to_mrk_json};

use crate::error::{Error, Result};
use nalgebra::Point3;
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    pub name: String,
    /// The surface it lies on, when the file says (`skull`, `face`, …).
    pub surface: Option<String>,
    pub point: Point3<f64>,
}

impl Landmark {
    /// On the face: its surface is `face`, `skin` or not given.
    pub fn on_face(&self) -> bool {
        self.surface
            .as_deref()
            .is_none_or(|s| s.eq_ignore_ascii_case("face") || s.eq_ignore_ascii_case("skin"))
    }
}

/// The surfaces a markups description may name (anything else there is a
/// user's note, not a surface).
const SURFACES: [&str; 4] = ["skull", "face", "skin", "bone"];

/// A markups description as a surface: one of [`SURFACES`], or None.
fn surface_of(description: &str) -> Option<String> {
    let d = description.trim();
    SURFACES
        .iter()
        .any(|s| d.eq_ignore_ascii_case(s))
        .then(|| d.to_ascii_lowercase())
}

/// The landmark formats, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Csv,
    /// Slicer markups JSON (`.mrk.json`, or any `.json`).
    MrkJson,
    /// Slicer's legacy fiducial list.
    Fcsv,
    /// MeshLab picked points.
    Pp,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format> {
        match super::extension(path).as_str() {
            "csv" => Ok(Format::Csv),
            "json" => Ok(Format::MrkJson),
            "fcsv" => Ok(Format::Fcsv),
            "pp" => Ok(Format::Pp),
            other => Err(super::unknown_extension(
                path,
                other,
                "landmark",
                "csv, mrk.json, fcsv, pp",
            )),
        }
    }
}

/// Read landmarks in the format the extension names. Errors name the file
/// and the line or control point.
pub fn read(path: &Path) -> Result<Vec<Landmark>> {
    let format = Format::of(path)?;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let parsed = match format {
        Format::Csv => parse_csv(&text),
        Format::MrkJson => parse_mrk_json(&text),
        Format::Fcsv => parse_fcsv(&text),
        Format::Pp => parse_pp(&text),
    };
    parsed.map_err(|e| Error::input(format!("{}: {e}", path.display())))
}

/// Write landmarks in the format the extension names, atomically; what
/// [`read`] would refuse (no landmark, a name empty, on two lines or given
/// twice on one surface) is refused here.
pub fn write(path: &Path, landmarks: &[Landmark]) -> Result<()> {
    let format = Format::of(path)?;
    check_writable(landmarks).map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
    let text = match format {
        Format::Csv => to_csv(landmarks),
        Format::MrkJson => to_mrk_json(landmarks),
        Format::Fcsv => to_fcsv(landmarks),
        Format::Pp => {
            to_pp(landmarks).map_err(|e| Error::input(format!("{}: {e}", path.display())))?
        }
    };
    super::write_text(path, &text)
}

/// What every reader needs of a landmark list.
fn check_writable(landmarks: &[Landmark]) -> std::result::Result<(), String> {
    if landmarks.is_empty() {
        return Err("no landmarks to write".into());
    }
    for (i, l) in landmarks.iter().enumerate() {
        if l.name.trim().is_empty() {
            return Err(format!(
                "landmark {}: no name (landmarks are paired by name)",
                i + 1
            ));
        }
        if l.name.contains(['\n', '\r'])
            || l.surface
                .as_deref()
                .is_some_and(|s| s.contains(['\n', '\r']))
        {
            return Err(format!(
                "landmark {}: a line break in its name or surface",
                i + 1
            ));
        }
        if !l.point.coords.iter().all(|x| x.is_finite()) {
            return Err(format!("landmark '{}': a coordinate is not finite", l.name));
        }
    }
    let places: Vec<String> = (1..=landmarks.len()).map(|i| i.to_string()).collect();
    check_unique(landmarks, "landmark", &places, "none has a surface")
}

/// Refuse a name given twice on one surface (ambiguous to every consumer).
/// `places[i]` says where landmark i is (a line, a control point), `noun`
/// what a place is; `hint` is added when the file has no surfaces.
fn check_unique(
    landmarks: &[Landmark],
    noun: &str,
    places: &[String],
    hint: &str,
) -> std::result::Result<(), String> {
    let mut seen = std::collections::HashMap::new();
    for (l, place) in landmarks.iter().zip(places) {
        if let Some(first) = seen.insert((l.name.as_str(), l.surface.as_deref()), place) {
            return Err(match &l.surface {
                Some(s) => format!(
                    "{noun}s {first} and {place}: the landmark '{}' (surface {s}) is given twice",
                    l.name
                ),
                None => format!(
                    "{noun}s {first} and {place}: the landmark '{}' is given twice and {hint}",
                    l.name
                ),
            });
        }
    }
    Ok(())
}

/// A finite coordinate triple or the reason it is not one.
fn finite_point(xyz: [f64; 3], place: &str) -> std::result::Result<Point3<f64>, String> {
    if xyz.iter().all(|v| v.is_finite()) {
        Ok(Point3::from(xyz))
    } else {
        Err(format!("{place}: a coordinate is not finite"))
    }
}
