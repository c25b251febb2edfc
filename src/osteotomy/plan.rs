//! The surgical plan (TOML) of `masque osteotomy`:
//!
//! ```toml
//! skull_patch = 1                   # boundary-face label of the bone (the phantom's: 1)
//!
//! [materials.default]               # E in MPa; regions not listed take the default
//! E = 0.003
//! nu = 0.45
//! [materials.region.2]
//! E = 0.01
//! nu = 0.45
//!
//! [[segment]]                       # a bone segment and its rigid motion
//! name = "maxilla"
//! select = { planes = [ { point = [0, 0, -25], normal = [0, 0, -1], blend = 5 } ] }
//! translate = [0, 5, 0]             # mm; blend (mm, optional): a smooth band across the cut
//! rotate = { angle = 0, axis = [1, 0, 0], pivot = [0, 0, 0] }   # degrees, optional
//!
//! [[sliding]]                       # tissue slides on the bone here: normal
//! select = { box = { min = [..], max = [..] } }   # displacement is the bone's, tangential free
//!
//! [[fissure]]                       # optional: open a slit (the oral fissure) before solving
//! name = "oral"
//! plane = { point = [0, 0, -47], normal = [0, 0, 1] }
//! box = { min = [-24, 40, -70], max = [24, 200, -25] }
//! patch = 5                         # label of its walls (free boundary)
//!
//! [landmarks]                       # optional: name,surface,x,y,z (the phantom's landmarks.csv)
//! file = "landmarks.csv"
//! ```
//!
//! Bone selections are those of [`crate::mesh::select`], taken on the
//! skull boundary (nodes of faces labelled `skull_patch`): `{ planes = [...] }`
//! (on the positive side of every plane, (x − point)·normal ≥ 0: a Le Fort I
//! cut and the midline), `{ box = { min, max } }`, `{ patch = k }` (nodes of
//! faces labelled k), `{ label = { name, value } }` (point data),
//! `{ nodes = "file.txt" }` (0-based node indices, one per line or
//! whitespace-separated, relative to the plan file), `{ weight = "name" }`
//! (a scalar point-data array in [0, 1]: each node follows that fraction of
//! the segment's motion, e.g. a cut's transition band carried from a coarser
//! mesh by `masque generate refine`). All bone not in a segment stays fixed.

use crate::error::{Error, Result};
use crate::fem::problem::Materials;
use crate::mesh::labels;
pub use crate::mesh::select::{Plane, Select};
use nalgebra::{Point3, Rotation3, Unit, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rotate {
    /// Degrees.
    pub angle: f64,
    pub axis: [f64; 3],
    #[serde(default)]
    pub pivot: [f64; 3],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub name: String,
    pub select: Select,
    #[serde(default)]
    pub translate: [f64; 3],
    pub rotate: Option<Rotate>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sliding {
    pub select: Select,
}

/// A slit to open in the mask before solving (the oral fissure between
/// lips that a scan or segmentation fused): the tissue inside `box` is cut
/// where its tets change side of `plane`, and both walls become boundary
/// faces labelled `patch` (free: zero traction). A mask that already has
/// faces labelled `patch` is taken as opened and is not cut again.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fissure {
    pub name: String,
    pub plane: Plane,
    #[serde(rename = "box")]
    pub region: Region,
    #[serde(default = "default_fissure_patch")]
    pub patch: i32,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

fn default_fissure_patch() -> i32 {
    labels::FISSURE
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkFile {
    pub file: PathBuf,
}

fn default_skull_patch() -> i32 {
    labels::SKULL
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    #[serde(default = "default_skull_patch")]
    pub skull_patch: i32,
    pub materials: Materials,
    #[serde(default)]
    pub segment: Vec<Segment>,
    #[serde(default)]
    pub sliding: Vec<Sliding>,
    #[serde(default)]
    pub fissure: Vec<Fissure>,
    pub landmarks: Option<LandmarkFile>,
    /// The folder relative paths are taken from (the plan file's).
    #[serde(skip)]
    pub base: PathBuf,
    /// Where the plan came from, for error messages.
    #[serde(skip)]
    pub source: String,
}

impl Plan {
    /// Parse and check a plan; node files are read here, relative to `base`
    /// (the plan file's folder), so that a bad one is refused before any work.
    pub fn from_toml(text: &str, source: &str, base: &Path) -> Result<Self> {
        let mut p: Plan = toml::from_str(text)
            .map_err(|e| Error::input(format!("{source}: {}", e.to_string().trim_end())))?;
        p.base = base.to_path_buf();
        p.source = source.to_string();
        p.check()?;
        for (k, s) in p.segment.iter_mut().enumerate() {
            let what = format!("{source}: segment[{k}] '{}'", s.name);
            s.select.resolve_files(base, &what)?;
        }
        for (k, s) in p.sliding.iter_mut().enumerate() {
            s.select
                .resolve_files(base, &format!("{source}: sliding[{k}]"))?;
        }
        Ok(p)
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let base = path.parent().map_or_else(PathBuf::new, Path::to_path_buf);
        Self::from_toml(&text, &path.display().to_string(), &base)
    }

    /// Checks that need no mesh: names, finite numbers, non-zero axes and normals.
    fn check(&self) -> Result<()> {
        let src = &self.source;
        if self.segment.is_empty() {
            return Err(Error::input(format!(
                "{src}: the plan has no [[segment]]: nothing moves"
            )));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        for (k, s) in self.segment.iter().enumerate() {
            let what = format!("{src}: segment[{k}] '{}'", s.name);
            if self.segment[..k].iter().any(|o| o.name == s.name) {
                return Err(Error::input(format!(
                    "{what}: two segments share this name"
                )));
            }
            if !finite(&s.translate) {
                return Err(Error::input(format!("{what}: translate must be finite")));
            }
            if let Some(r) = &s.rotate {
                let axis = Vector3::from(r.axis);
                if !(axis.norm() > 0.0) || !finite(&r.axis) {
                    return Err(Error::input(format!(
                        "{what}: the rotation axis {:?} has zero length (give a direction, e.g. [1, 0, 0])",
                        r.axis
                    )));
                }
                if !r.angle.is_finite() || !finite(&r.pivot) {
                    return Err(Error::input(format!(
                        "{what}: rotation angle and pivot must be finite"
                    )));
                }
            }
            s.select.check(&what)?;
        }
        for (k, s) in self.sliding.iter().enumerate() {
            s.select.check(&format!("{src}: sliding[{k}]"))?;
        }
        for (k, f) in self.fissure.iter().enumerate() {
            let what = format!("{src}: fissure[{k}] '{}'", f.name);
            Select::Planes(vec![f.plane.clone()]).check(&what)?;
            Select::Box {
                min: f.region.min,
                max: f.region.max,
            }
            .check(&what)?;
            if f.plane.blend != 0.0 {
                return Err(Error::input(format!(
                    "{what}: a fissure's plane has no blend (it is where the tissue is cut)"
                )));
            }
            if f.patch == self.skull_patch {
                return Err(Error::input(format!(
                    "{what}: patch {} is the skull patch; a fissure's walls are soft tissue, give another label",
                    f.patch
                )));
            }
            // A mask that has faces labelled `patch` is taken as opened, so the
            // walls' label must not be one that means something else.
            if let Some(name) = labels::PATCHES
                .iter()
                .find(|&&(_, k)| k == f.patch && k != labels::FISSURE)
                .map(|p| p.0)
            {
                return Err(Error::input(format!(
                    "{what}: patch {} is the '{name}' label; a fissure's walls need their own (default {}, 'fissure'): \
                     a mask that has the walls' label is taken as opened already, so this fissure would never be cut",
                    f.patch,
                    labels::FISSURE
                )));
            }
        }
        Ok(())
    }
}

impl Segment {
    /// The rigid motion x ↦ R(x − pivot) + pivot + t.
    pub fn motion(&self) -> RigidMotion {
        let (r, pivot) = match &self.rotate {
            Some(r) => (
                Rotation3::from_axis_angle(
                    &Unit::new_normalize(Vector3::from(r.axis)),
                    r.angle.to_radians(),
                ),
                Point3::from(r.pivot),
            ),
            None => (Rotation3::identity(), Point3::origin()),
        };
        RigidMotion {
            rotation: r,
            pivot,
            translation: Vector3::from(self.translate),
        }
    }
}

/// x ↦ R(x − pivot) + pivot + t.
#[derive(Clone, Copy, Debug)]
pub struct RigidMotion {
    pub rotation: Rotation3<f64>,
    pub pivot: Point3<f64>,
    pub translation: Vector3<f64>,
}

impl RigidMotion {
    /// The displacement of the point x.
    pub fn displacement(&self, x: &Point3<f64>) -> Vector3<f64> {
        self.rotation * (x - self.pivot) + self.pivot.coords + self.translation - x.coords
    }
}

/// A sweep over one plan parameter: `[SEGMENT.]translate.{x,y,z}` or
/// `[SEGMENT.]rotate.angle`, from `start` to `stop` (inclusive) by `step`,
/// written `"translate.y=0:10:1"`.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub segment: Option<String>,
    pub parameter: SweepParameter,
    pub values: Vec<f64>,
    pub text: String,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SweepParameter {
    Translate(usize),
    RotateAngle,
}

impl Sweep {
    pub fn parse(text: &str) -> Result<Self> {
        let bad = |why: &str| {
            Error::input(format!(
                "--sweep '{text}': {why} (expected e.g. \"translate.y=0:10:1\" or \"maxilla.rotate.angle=0:6:2\")"
            ))
        };
        let (lhs, rhs) = text.split_once('=').ok_or_else(|| bad("no '='"))?;
        let parts: Vec<&str> = lhs.trim().split('.').collect();
        let (segment, param) = match parts.as_slice() {
            [a, b] => (None, (*a, *b)),
            [s, a, b] => (Some(s.to_string()), (*a, *b)),
            _ => {
                return Err(bad(
                    "the parameter is [SEGMENT.]translate.x|y|z or [SEGMENT.]rotate.angle",
                ))
            }
        };
        let parameter = match param {
            ("translate", "x") => SweepParameter::Translate(0),
            ("translate", "y") => SweepParameter::Translate(1),
            ("translate", "z") => SweepParameter::Translate(2),
            ("rotate", "angle") => SweepParameter::RotateAngle,
            _ => return Err(bad("unknown parameter")),
        };
        let nums: Vec<f64> = rhs
            .split(':')
            .map(|s| s.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad("the range is START:STOP:STEP, three numbers"))?;
        let [start, stop, step] = nums[..] else {
            return Err(bad("the range is START:STOP:STEP, three numbers"));
        };
        if !(start.is_finite() && stop.is_finite() && step.is_finite()) || step == 0.0 {
            return Err(bad("the step must be a non-zero finite number"));
        }
        let n = ((stop - start) / step + 1e-9).floor();
        if n < 0.0 || n > 10_000.0 {
            return Err(bad(
                "the step does not lead from START to STOP (or gives over 10,000 values)",
            ));
        }
        let values = (0..=n as usize).map(|k| start + k as f64 * step).collect();
        Ok(Sweep {
            segment,
            parameter,
            values,
            text: text.to_string(),
        })
    }

    /// The plan's segments with the swept parameter set to `value`.
    pub fn apply(&self, segments: &[Segment], value: f64) -> Result<Vec<Segment>> {
        let mut out = segments.to_vec();
        let mut hit = false;
        for s in &mut out {
            if self.segment.as_deref().is_some_and(|n| n != s.name) {
                continue;
            }
            hit = true;
            match self.parameter {
                SweepParameter::Translate(k) => s.translate[k] = value,
                SweepParameter::RotateAngle => match &mut s.rotate {
                    Some(r) => r.angle = value,
                    None => {
                        return Err(Error::input(format!(
                            "--sweep '{}': segment '{}' has no rotate = {{ axis, pivot }} to sweep the angle of",
                            self.text, s.name
                        )))
                    }
                },
            }
        }
        if !hit {
            let names: Vec<&str> = segments.iter().map(|s| s.name.as_str()).collect();
            return Err(Error::input(format!(
                "--sweep '{}': no segment named '{}' (segments: {names:?})",
                self.text,
                self.segment.as_deref().unwrap_or("")
            )));
        }
        Ok(out)
    }
}
