//! The coordinate frame, stated once.
//!
//! masque computes in a file's own coordinates (millimetres). Where a file
//! names a patient frame, masque's is **LPS** (x to the patient's left, y
//! posterior, z superior: DICOM's, and what 3D Slicer ≥ 4.11 writes and
//! assumes for a file that says nothing). A file that says RAS (x right,
//! y anterior) — a Slicer markups file or fiducial list, an STL, OBJ, PLY or
//! legacy VTK mesh whose header says `SPACE=RAS` — is converted on reading:
//! x and y negated, with the three-component fields (a half-turn about z: a
//! rotation, so orientation is kept). Every file masque writes names LPS
//! where its format has a header: `SPACE=LPS` in an STL header, an OBJ or PLY
//! comment, a legacy VTK title; `"coordinateSystem": "LPS"` in markups. XML
//! VTK (`.vtp`, `.vtu`) says nothing (Slicer would read a `SPACE` string in
//! field data, which meshio cannot read): Slicer takes such a file as LPS.
//!
//! The phantom's frame is x left, y anterior, z superior (`phantom/mod.rs`):
//! not a patient frame Slicer knows (it is LPS with y reversed), so in Slicer
//! a phantom subject faces posterior.

use nalgebra::Point3;

/// A patient coordinate frame a file may name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    /// Left, posterior, superior: masque's, and Slicer's files'.
    Lps,
    /// Right, anterior, superior: Slicer's internal (and its GUI's) frame.
    Ras,
}

/// The tag masque writes in mesh headers and comments.
pub const SPACE_TAG: &str = "SPACE=LPS";

impl Frame {
    /// `LPS` or `RAS` (any case); None for anything else.
    pub fn parse(s: &str) -> Option<Frame> {
        match s.trim().to_ascii_uppercase().as_str() {
            "LPS" => Some(Frame::Lps),
            "RAS" => Some(Frame::Ras),
            _ => None,
        }
    }

    /// The frame a header or comment names with `SPACE=LPS` / `SPACE=RAS`
    /// (Slicer's `vtkMRMLModelStorageNode` convention), if any.
    pub fn from_header(text: &str) -> Option<Frame> {
        if text.contains("SPACE=RAS") {
            Some(Frame::Ras)
        } else if text.contains("SPACE=LPS") {
            Some(Frame::Lps)
        } else {
            None
        }
    }

    /// A point given in this frame, in LPS (RAS ↔ LPS: x and y negated; the
    /// conversion is its own inverse, so it also takes LPS to this frame).
    pub fn to_lps(self, p: Point3<f64>) -> Point3<f64> {
        match self {
            Frame::Lps => p,
            Frame::Ras => Point3::new(-p.x, -p.y, p.z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ras_and_lps_differ_by_the_sign_of_x_and_y() {
        let p = Point3::new(1.0, -2.0, 3.0);
        assert_eq!(Frame::Ras.to_lps(p), Point3::new(-1.0, 2.0, 3.0));
        assert_eq!(Frame::Lps.to_lps(p), p);
        assert_eq!(Frame::Ras.to_lps(Frame::Ras.to_lps(p)), p);
        assert_eq!(
            Frame::from_header("solid 3D Slicer output. SPACE=RAS"),
            Some(Frame::Ras)
        );
        assert_eq!(Frame::from_header("vtk output"), None);
        assert_eq!(Frame::parse("ras"), Some(Frame::Ras));
        assert_eq!(Frame::parse("IJK"), None);
    }
}
