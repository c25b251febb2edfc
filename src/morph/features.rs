//! Seed 003's curvature feature template (§2.3, Fig. 5): 29 points from
//! the nose to below the lower lip found from the mean curvature along profiles of the
//! face, the points seed 003's PCA model and Laplacian handles are made of.
//!
//! The face is in a frame (seed Fig. 4: pre and post aligned) with an
//! anterior and an up axis; lateral = anterior × up. The steps, numbered
//! as the seed's:
//! 1. A, the nose tip: the seed's most anterior vertex, taken as the most
//!    anterior point of the vertical section through the centroid of the
//!    vertices within σ ([`TemplateOptions::smoothing`]) of the front. On a
//!    single tip that is the tip (to within an edge crossing); on a broad or
//!    bilobed one (two vertices equally far forward on either side) it is
//!    the midline's front.
//! 2. The vertical profile through A (the section by the plane through A
//!    normal to lateral, [`crate::geometry::section`]) is walked down from
//!    A. Along it the mean curvature ([`crate::geometry::curvature`],
//!    interpolated along the crossed edges, resampled at a fixed arc step
//!    and smoothed by a Gaussian of [`TemplateOptions::smoothing`]) falls
//!    and rises: its extrema, less those whose rise to a neighbour is below
//!    [`PROMINENCE`] of the walk's range, give point 1 (the first concave
//!    minimum, H < 0: subnasale), 3 (the next maximum: the upper lip), 4 (the next
//!    minimum: stomion) and 5 (the next maximum: the lower lip). In the
//!    frontal plane (lateral, up), 2 is the midpoint of 1 and 3 and 6, 7
//!    the mirror images of 1 and 2 about 4; each is the profile's point at
//!    that height.
//! 3. The horizontal profile through A (normal to up), walked to each side,
//!    gives E (−lateral) and F (+lateral) at the first concave curvature
//!    minimum: the alar crease where the nose meets the cheek. G and H are the
//!    profile's points midway (laterally) between A and E, A and F.
//! 4. The vertical profiles through E, G, H and F are walked down as in 2;
//!    their points 1, 3, 4, 5 are the extrema of the same kind nearest to
//!    the centre's at its height, within [`WINDOW`] of the centre's 1–5
//!    span, and 2 their midpoint. A profile without such an extremum takes
//!    its point at the centre's height ([`FeatureTemplate::fallbacks`]
//!    names them).
//!
//! That is 7 + 2 + 4 × 5 = 29 points, the seed's count. Names: `c1`–`c7`
//! (centre), `E`, `F`, and `e1`–`e5`, `g1`–`g5`, `h1`–`h5`, `f1`–`f5`. The
//! smoothing σ is a length in the face's units (1 for mm); each profile is
//! walked [`REACH`] σ. Refused: a face whose size is not a face's in σ
//! ([`SIZE_IN_SIGMAS`]: another unit), a nose tip that does not stand out
//! between E and F ([`PROTRUSION`], [`ASYMMETRY`]) and centre points that
//! are not one below the other under it (the frame's axes wrong: an ear,
//! a cheek or the back of a head taken for a nose).

use crate::error::{Error, Result};
use crate::geometry::curvature::mean_curvature;
use crate::geometry::section::{join_coincident, plane_section, Polyline};
use crate::io::landmarks::Landmark;
use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};

/// An extremum's rise to its neighbours, as a fraction of the walk's
/// curvature range, below which it is noise.
pub const PROMINENCE: f64 = 0.02;
/// How far a side profile's feature may be from the centre's height, as a
/// fraction of the centre's span from point 1 to point 5.
pub const WINDOW: f64 = 0.25;
/// How far each profile is walked, in smoothing lengths σ (120 mm at the
/// default 1 mm).
pub const REACH: f64 = 120.0;
/// The face's bounding diagonal, in σ, outside which its units and σ's
/// disagree (a face is 200–300 mm across; σ = 1 mm for mm).
pub const SIZE_IN_SIGMAS: (f64, f64) = (40.0, 5000.0);
/// A nose stands out of the face: A at least this fraction of its distance
/// to E and F (laterally) in front of them, and E and F no more than
/// [`ASYMMETRY`] times as far from A as each other.
pub const PROTRUSION: f64 = 0.25;
pub const ASYMMETRY: f64 = 2.5;

/// The face's axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub anterior: Vector3<f64>,
    pub up: Vector3<f64>,
}

impl Default for Frame {
    /// masque's phantom frame (and RAS): anterior +y, up +z.
    fn default() -> Self {
        Frame {
            anterior: Vector3::y(),
            up: Vector3::z(),
        }
    }
}

impl Frame {
    /// Unit axes, refused when either is zero or they are not perpendicular.
    fn checked(&self) -> Result<Frame> {
        let (Some(a), Some(u)) = (self.anterior.try_normalize(0.0), self.up.try_normalize(0.0))
        else {
            return Err(Error::input(
                "the frame's anterior and up axes must be non-zero",
            ));
        };
        if a.dot(&u).abs() > 1e-6 {
            return Err(Error::input(
                "the frame's anterior and up axes must be perpendicular",
            ));
        }
        Ok(Frame { anterior: a, up: u })
    }

    pub fn lateral(&self) -> Vector3<f64> {
        self.anterior.cross(&self.up)
    }
}

/// How the template is found.
#[derive(Clone, Copy, Debug)]
pub struct TemplateOptions {
    pub frame: Frame,
    /// The Gaussian's σ along a profile.
    pub smoothing: f64,
}

impl Default for TemplateOptions {
    fn default() -> Self {
        TemplateOptions {
            frame: Frame::default(),
            smoothing: 1.0,
        }
    }
}

/// The template found on one face.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FeatureTemplate {
    /// The 29 points, in the order of the module docs.
    #[serde(skip)]
    pub points: Vec<Landmark>,
    /// A (module docs, step 1).
    pub nose_tip: [f64; 3],
    /// Points not at a curvature extremum: side-profile points taken at the
    /// centre's height (no extremum of their kind near it), a point 2 where
    /// its profile has no point midway, G or H where the horizontal profile
    /// has no point midway (its profile then starts at E or F).
    pub fallbacks: Vec<String>,
    /// Whether the surface was inside out (its normal at the nose tip facing
    /// back): its curvature's sign was turned.
    pub inside_out: bool,
    /// The prominence the centre profile's extrema were found at (a
    /// fraction of its curvature range; [`PROMINENCE`] unless its lips were
    /// too faint for it).
    pub prominence: f64,
}

/// The curvature extrema points 1, 3, 4, 5 are: minimum, maximum, minimum,
/// maximum.
const KINDS: [Kind; 4] = [Kind::Min, Kind::Max, Kind::Min, Kind::Max];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Min,
    Max,
}

/// A profile resampled from its start: points every step of arc length,
/// and the smoothed curvature at each.
struct Walk {
    points: Vec<Point3<f64>>,
    curvature: Vec<f64>,
}

/// Seed 003 §2.3 on `face` (module docs). A soup is joined first.
pub fn feature_template(face: &TriMesh, opts: &TemplateOptions) -> Result<FeatureTemplate> {
    let s = Face::prepare(face, opts)?;
    let a = nose_tip(&s.mesh, &s.frame, s.sigma, s.tol);
    let inside_out = s.inside_out_at(&a);
    let s = Face {
        curvature: match inside_out {
            true => s.curvature.iter().map(|x| -x).collect(),
            false => s.curvature,
        },
        ..s
    };
    let (centre, heights, prominence) = s.centre_points(&a)?;
    let mut points: Vec<Landmark> = centre
        .iter()
        .enumerate()
        .map(|(k, &p)| face_point(format!("c{}", k + 1), p))
        .collect();
    let (creases, sides, mut fallbacks) = s.alar_points(&a, prominence)?;
    points.extend(
        creases
            .iter()
            .map(|(name, p)| face_point(name.to_string(), *p)),
    );
    check_face(&a, &points, &s.frame)?;
    let span = (heights[0] - heights[3]).abs();
    for (name, start) in &sides {
        let w = s.profile(start, s.frame.lateral(), -s.frame.up, &name.to_uppercase())?;
        let (five, missed) = side_points(&w, name, &heights, span, prominence, &|p| s.up(p))?;
        fallbacks.extend(missed);
        for (k, p) in five.into_iter().enumerate() {
            points.push(face_point(format!("{name}{}", k + 1), p));
        }
    }
    // Points between two resampled samples are on their chord: put them on
    // the surface.
    for l in &mut points {
        l.point = s.index.closest_point(&l.point).point;
    }
    Ok(FeatureTemplate {
        points,
        nose_tip: a.coords.into(),
        fallbacks,
        prominence,
        inside_out,
    })
}

/// The face as the steps read it: joined, checked, its curvature.
struct Face {
    mesh: TriMesh,
    index: crate::geometry::TriangleIndex,
    curvature: Vec<f64>,
    frame: Frame,
    sigma: f64,
    tol: f64,
}

impl Face {
    /// Checks (frame, σ, size in σ), the soup joined, the mean curvature.
    fn prepare(face: &TriMesh, opts: &TemplateOptions) -> Result<Face> {
        let frame = opts.frame.checked()?;
        let sigma = opts.smoothing;
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(Error::input(format!(
                "smoothing {sigma}: it must be a finite length > 0 (1 for a face in mm)"
            )));
        }
        let mut mesh = face.clone();
        crate::mesh::topology::merge_soup(&mut mesh);
        if mesh.triangles.is_empty() {
            return Err(Error::input("the face has no triangles"));
        }
        let diagonal = crate::mesh::bounds(&mesh.vertices).map_or(0.0, |(lo, hi)| (hi - lo).norm());
        if !(SIZE_IN_SIGMAS.0 * sigma..=SIZE_IN_SIGMAS.1 * sigma).contains(&diagonal) {
            return Err(Error::input(format!(
                "the face is {diagonal:.4} across, {:.0} × the smoothing {sigma}: a face is \
                 {}–{} × (200–300 mm at the default 1 mm). Another unit (metres)? Give \
                 --smoothing in the face's units.",
                diagonal / sigma,
                SIZE_IN_SIGMAS.0,
                SIZE_IN_SIGMAS.1
            )));
        }
        Ok(Face {
            index: crate::geometry::TriangleIndex::new(&mesh)?,
            curvature: mean_curvature(&mesh),
            mesh,
            frame,
            sigma,
            tol: 1e-9 * diagonal,
        })
    }

    fn up(&self, p: &Point3<f64>) -> f64 {
        p.coords.dot(&self.frame.up)
    }

    /// Concave and convex are the outward normal's: a surface whose normal
    /// at the nose tip faces back is inside out (wound the other way).
    fn inside_out_at(&self, a: &Point3<f64>) -> bool {
        let t = self.mesh.triangles[self.index.closest_point(a).triangle];
        let [p, q, r] = t.map(|v| self.mesh.vertices[v]);
        (q - p).cross(&(r - p)).dot(&self.frame.anterior) < 0.0
    }

    /// The section through `start` normal to `normal`, walked toward
    /// `toward` for [`REACH`] σ.
    fn profile(
        &self,
        start: &Point3<f64>,
        normal: Vector3<f64>,
        toward: Vector3<f64>,
        what: &str,
    ) -> Result<Walk> {
        let lines = join_coincident(plane_section(&self.mesh, start, &normal), self.tol);
        walk(
            &lines,
            &self.curvature,
            start,
            &toward,
            REACH * self.sigma,
            self.sigma / 8.0,
            self.sigma,
            self.tol,
        )
        .ok_or_else(|| {
            Error::input(format!(
                "the {what} profile has no surface to walk: is the frame right (anterior, up)?"
            ))
        })
    }

    /// Step 2: c1–c7 on the centre profile, the heights of 1, 3, 4, 5, and
    /// the prominence they were found at.
    fn centre_points(&self, a: &Point3<f64>) -> Result<([Point3<f64>; 7], [f64; 4], f64)> {
        let centre = self.profile(a, self.frame.lateral(), -self.frame.up, "centre")?;
        let mut prominence = PROMINENCE;
        let found = sequence(&centre, &mut prominence).ok_or_else(|| {
            Error::input(format!(
                "the vertical profile through the nose tip {a:.1?} has fewer than four curvature \
                 extrema below it (subnasale, the lips): is it a face, meshed finely enough \
                 (edges of 2–3 mm at most), and the frame right (anterior, up)? Thin lips can \
                 leave too few."
            ))
        })?;
        let up = |p: &Point3<f64>| self.up(p);
        let [p1, p3, p4, p5] = found.map(|i| centre.points[i]);
        let heights = [up(&p1), up(&p3), up(&p4), up(&p5)];
        let p2 = centre.crossing(&up, 0.5 * (heights[0] + heights[1]), found[0]);
        let p6 = centre.crossing(&up, 2.0 * heights[2] - heights[0], found[2]);
        let p7 = centre.crossing(&up, 2.0 * heights[2] - up(&p2.unwrap_or(p1)), found[2]);
        let (Some(p2), Some(p6), Some(p7)) = (p2, p6, p7) else {
            return Err(Error::input(format!(
                "the vertical profile through the nose tip ends above points 6 and 7 (the mirror \
                 images of 1 and 2 about 4; 1, 3, 4, 5 found at heights {:.1}, {:.1}, {:.1}, {:.1})",
                heights[0], heights[1], heights[2], heights[3]
            )));
        };
        Ok(([p1, p2, p3, p4, p5, p6, p7], heights, prominence))
    }

    /// Step 3: E and F, the first concave minima either side of A on the
    /// horizontal profile; the side profiles' starts in the order e, g, h, f
    /// (G and H midway); the names of G or H taken at E or F.
    #[allow(clippy::type_complexity)]
    fn alar_points(
        &self,
        a: &Point3<f64>,
        prominence: f64,
    ) -> Result<(
        [(&'static str, Point3<f64>); 2],
        Vec<(String, Point3<f64>)>,
        Vec<String>,
    )> {
        let lat = |p: &Point3<f64>| p.coords.dot(&self.frame.lateral());
        let mut creases = Vec::with_capacity(2);
        let mut mids = Vec::with_capacity(2);
        let mut fallbacks = Vec::new();
        for (side, mid, sign) in [("E", "g", -1.0), ("F", "h", 1.0)] {
            let w = self.profile(a, self.frame.up, self.frame.lateral() * sign, "horizontal")?;
            let crease = extrema(&w.curvature, prominence)
                .into_iter()
                .find(|&(i, k)| k == Kind::Min && w.curvature[i] < 0.0)
                .map(|(i, _)| i)
                .ok_or_else(|| {
                    Error::input(format!(
                        "the horizontal profile through the nose tip has no curvature minimum on \
                         side {side} (the alar crease)"
                    ))
                })?;
            let e = w.points[crease];
            let g = w.crossing(&lat, 0.5 * (lat(a) + lat(&e)), 0);
            if g.is_none() {
                fallbacks.push(mid.to_uppercase()); // G or H at E or F
            }
            creases.push((side, e));
            mids.push((mid.to_string(), g.unwrap_or(e)));
        }
        let sides = vec![
            ("e".to_string(), creases[0].1),
            mids[0].clone(),
            mids[1].clone(),
            ("f".to_string(), creases[1].1),
        ];
        Ok(([creases[0], creases[1]], sides, fallbacks))
    }
}

/// A template point named `name` at `p`, on the face.
fn face_point(name: String, p: Point3<f64>) -> Landmark {
    Landmark {
        name,
        surface: Some("face".into()),
        point: p,
    }
}

/// Refuse what is not a nose and lips under it (module docs): the centre
/// points 1, 3, 4, 5 one below the other under A, A standing out in front
/// of E and F, E and F about as far from it on either side.
fn check_face(a: &Point3<f64>, points: &[Landmark], frame: &Frame) -> Result<()> {
    let at = |name: &str| points.iter().find(|l| l.name == name).map(|l| l.point);
    let (Some(e), Some(f)) = (at("E"), at("F")) else {
        return Ok(());
    };
    let up = |p: &Point3<f64>| p.coords.dot(&frame.up);
    let ant = |p: &Point3<f64>| p.coords.dot(&frame.anterior);
    let lat = |p: &Point3<f64>| (p - a).dot(&frame.lateral()).abs();
    let centre: Vec<f64> = ["c1", "c3", "c4", "c5"]
        .iter()
        .filter_map(|n| at(n))
        .map(|p| up(&p))
        .collect();
    let descending = centre.windows(2).all(|w| w[1] < w[0]) && centre[0] < up(a);
    let stands_out = ant(a) - ant(&e).max(ant(&f)) >= PROTRUSION * lat(&e).min(lat(&f));
    let symmetric = lat(&e).max(lat(&f)) <= ASYMMETRY * lat(&e).min(lat(&f));
    if descending && stands_out && symmetric {
        return Ok(());
    }
    Err(Error::input(format!(
        "the \"nose tip\" found at {:.1?} is no nose with lips under it ({}): is the frame \
         right (--anterior, --up; a skull or the back of a head has no face)?",
        a.coords.as_slice(),
        if !descending {
            "the lips' points are not one below the other under it"
        } else if !stands_out {
            "it does not stand out in front of the alar creases E and F"
        } else {
            "the alar creases E and F are not either side of it"
        }
    )))
}

/// Step 4 on one side profile `w` (module docs): its points 1–5, and the
/// names of those taken at the centre's height. Each of 1, 3, 4, 5 is the
/// extremum of its kind nearest the centre's `heights`, within [`WINDOW`] of
/// `span`, below the one before it; 2 is the profile's point midway
/// between 1 and 3.
fn side_points(
    w: &Walk,
    name: &str,
    heights: &[f64; 4],
    span: f64,
    prominence: f64,
    up: &dyn Fn(&Point3<f64>) -> f64,
) -> Result<([Point3<f64>; 5], Vec<String>)> {
    let ext = extrema(&w.curvature, prominence);
    let mut missed = Vec::new();
    let mut chosen = [0usize; 4];
    let mut from = 0;
    for (k, (&kind, &height)) in KINDS.iter().zip(heights).enumerate() {
        let below = |i: usize| k == 0 || up(&w.points[i]) < up(&w.points[from]);
        let near = ext
            .iter()
            .filter(|&&(i, kd)| kd == kind && i > from && below(i))
            .map(|&(i, _)| i)
            .filter(|&i| (up(&w.points[i]) - height).abs() <= WINDOW * span)
            .min_by(|&i, &j| {
                let d = |i: usize| (up(&w.points[i]) - height).abs();
                d(i).total_cmp(&d(j))
            });
        let i = match near {
            Some(i) => i,
            None => {
                missed.push(format!("{name}{}", [1, 3, 4, 5][k]));
                let level = if k == 0 {
                    height
                } else {
                    height.min(up(&w.points[from]))
                };
                w.crossing_index(up, level, from)
                    .map(|i| i.max(if k == 0 { 0 } else { from + 1 }))
                    .filter(|&i| i < w.points.len())
                    .ok_or_else(|| {
                        Error::input(format!(
                            "the vertical profile through {} ends (the surface's edge, a hole?) \
                             before the height of the centre's point {} ({height:.1}): a face \
                             cropped or open there, or the frame wrong (--anterior, --up)?",
                            name.to_uppercase(),
                            [1, 3, 4, 5][k]
                        ))
                    })?
            }
        };
        chosen[k] = i;
        from = i;
    }
    let [p1, p3, p4, p5] = chosen.map(|i| w.points[i]);
    let p2 = w.crossing(up, 0.5 * (up(&p1) + up(&p3)), chosen[0]);
    if p2.is_none() {
        missed.push(format!("{name}2"));
    }
    Ok(([p1, p2.unwrap_or(p1), p3, p4, p5], missed))
}

/// The centre profile's points 1, 3, 4, 5 (module docs, step 2): the first
/// concave minimum, then alternately the next maximum and minimum; at the
/// least `prominence` (halved from [`PROMINENCE`] down to [`PROMINENCE`]/8,
/// then none) that leaves four, which it is set to.
fn sequence(w: &Walk, prominence: &mut f64) -> Option<[usize; 4]> {
    for p in [1.0, 0.5, 0.25, 0.125, 0.0].map(|f| f * PROMINENCE) {
        let ext = extrema(&w.curvature, p);
        let Some(first) = ext
            .iter()
            .position(|&(i, k)| k == Kind::Min && w.curvature[i] < 0.0)
        else {
            continue;
        };
        let four = ext.get(first..first + 4);
        if let Some(four) = four.filter(|f| f.iter().map(|e| e.1).eq(KINDS)) {
            *prominence = p;
            return Some([four[0].0, four[1].0, four[2].0, four[3].0]);
        }
    }
    None
}

/// A (step 1): the most anterior point of the vertical section through
/// the centroid of the used vertices within `cap` of the front (the most
/// anterior vertex where the section is empty).
fn nose_tip(mesh: &TriMesh, frame: &Frame, cap: f64, tol: f64) -> Point3<f64> {
    let ant = |p: &Point3<f64>| p.coords.dot(&frame.anterior);
    let mut used = vec![false; mesh.vertices.len()];
    for &v in mesh.triangles.iter().flatten() {
        used[v] = true;
    }
    let front = mesh
        .vertices
        .iter()
        .zip(&used)
        .filter(|(_, &u)| u)
        .map(|(p, _)| ant(p))
        .fold(f64::MIN, f64::max);
    let tip: Vec<&Point3<f64>> = mesh
        .vertices
        .iter()
        .zip(&used)
        .filter(|(p, &u)| u && ant(p) >= front - cap)
        .map(|(p, _)| p)
        .collect();
    let centroid =
        Point3::from(tip.iter().map(|p| p.coords).sum::<Vector3<f64>>() / tip.len() as f64);
    let first = tip
        .iter()
        .copied()
        .max_by(|p, q| ant(p).total_cmp(&ant(q)))
        .copied();
    let section = join_coincident(plane_section(mesh, &centroid, &frame.lateral()), tol);
    section
        .iter()
        .flat_map(|l| l.points())
        .max_by(|p, q| ant(p).total_cmp(&ant(q)))
        .or(first)
        .expect("a mesh with triangles has a front")
}

/// The interior extrema of `g` (alternating minima and maxima), less the
/// pairs whose difference is below [`PROMINENCE`] of its range, the
/// smallest first (a persistence simplification).
fn extrema(g: &[f64], prominence: f64) -> Vec<(usize, Kind)> {
    let mut ext: Vec<(usize, Kind)> = Vec::new();
    for i in 1..g.len().saturating_sub(1) {
        // A flat run is one extremum, at its start, judged by the next
        // different value.
        let Some(&next) = g[i + 1..].iter().find(|&&x| x != g[i]) else {
            break;
        };
        let kind = if g[i] > g[i - 1] && g[i] > next {
            Kind::Max
        } else if g[i] < g[i - 1] && g[i] < next {
            Kind::Min
        } else {
            continue;
        };
        if ext.last().is_some_and(|e| e.1 == kind) {
            continue; // across a NaN gap: keep the first
        }
        ext.push((i, kind));
    }
    let finite = g.iter().copied().filter(|x| x.is_finite());
    let range = finite.clone().fold(f64::MIN, f64::max) - finite.fold(f64::MAX, f64::min);
    let threshold = prominence * range;
    loop {
        let weakest = (0..ext.len().saturating_sub(1))
            .map(|k| (k, (g[ext[k].0] - g[ext[k + 1].0]).abs()))
            .min_by(|x, y| x.1.total_cmp(&y.1));
        match weakest {
            Some((k, d)) if d < threshold => {
                ext.drain(k..k + 2);
            }
            _ => break,
        }
    }
    ext
}

impl Walk {
    /// The first sample i at or after `from` where the coordinate `f` takes
    /// `value` between samples i and i + 1.
    fn crossing_index(
        &self,
        f: &dyn Fn(&Point3<f64>) -> f64,
        value: f64,
        from: usize,
    ) -> Option<usize> {
        (from..self.points.len().saturating_sub(1)).find(|&i| {
            let (a, b) = (f(&self.points[i]) - value, f(&self.points[i + 1]) - value);
            a == 0.0 || (a > 0.0) != (b > 0.0)
        })
    }

    /// Where the coordinate `f` first takes `value` at or after sample
    /// `from`, interpolated between samples.
    fn crossing(
        &self,
        f: &dyn Fn(&Point3<f64>) -> f64,
        value: f64,
        from: usize,
    ) -> Option<Point3<f64>> {
        let i = self.crossing_index(f, value, from)?;
        let (p, q) = (self.points[i], self.points[i + 1]);
        let (a, b) = (f(&p) - value, f(&q) - value);
        Some(if a == 0.0 {
            p
        } else {
            p + (q - p) * (a / (a - b))
        })
    }
}

/// The profile among `lines` nearest `start`, walked from there toward
/// `toward` for `reach`, resampled every `step` with its curvature
/// interpolated from `h` and smoothed by a Gaussian of σ = `sigma`. None
/// when there is no line or the walk is one sample.
#[allow(clippy::too_many_arguments)]
fn walk(
    lines: &[Polyline],
    h: &[f64],
    start: &Point3<f64>,
    toward: &Vector3<f64>,
    reach: f64,
    step: f64,
    sigma: f64,
    tol: f64,
) -> Option<Walk> {
    let (line, k, t) = nearest_segment(lines, start)?;
    let pts = line.points();
    let vals: Vec<f64> = line.crossings.iter().map(|c| c.interpolate(h)).collect();
    let n = pts.len();
    let s = pts[k] + (pts[(k + 1) % n] - pts[k]) * t;
    let sh = lerp_nan(vals[k], vals[(k + 1) % n], t);
    // The polyline's vertices from the start, one way or the other.
    let forward: Vec<usize> = match line.closed {
        true => (1..=n).map(|j| (k + j) % n).collect(),
        false => (k + 1..n).collect(),
    };
    let backward: Vec<usize> = match line.closed {
        true => (0..n).map(|j| (k + n - j) % n).collect(),
        false => (0..=k).rev().collect(),
    };
    let heads = |order: &[usize]| {
        order
            .iter()
            .map(|&i| pts[i] - s)
            .find(|d| d.norm() > 1e-12)
            .map_or(f64::MIN, |d| d.normalize().dot(toward))
    };
    let order = if heads(&forward) >= heads(&backward) {
        forward
    } else {
        backward
    };
    let mut ordered = vec![(s, sh)];
    ordered.extend(order.iter().map(|&i| (pts[i], vals[i])));
    let ordered = without_folds(&ordered, tol);
    let (points, raw) = resample(&ordered, step, reach);
    if points.len() < 2 {
        return None;
    }
    Some(Walk {
        curvature: gaussian(&raw, sigma / step),
        points,
    })
}

/// `ordered` without the detours that come back to where they left (within
/// `tol`): a slit's two coincident sheets (an opened oral fissure between
/// the lips), which a section walks in along one and out along the other.
/// Returns to the start (a closed profile's end) are not detours.
fn without_folds(ordered: &[(Point3<f64>, f64)], tol: f64) -> Vec<(Point3<f64>, f64)> {
    let mut out = Vec::with_capacity(ordered.len());
    let mut i = 0;
    while i < ordered.len() {
        out.push(ordered[i]);
        // A closed profile comes back to its start: not a detour.
        if (ordered[i].0 - ordered[0].0).norm() <= tol {
            i += 1;
            continue;
        }
        let back = (i + 2..ordered.len())
            .rev()
            .find(|&j| (ordered[j].0 - ordered[i].0).norm() <= tol);
        i = back.map_or(i + 1, |j| j + 1);
    }
    out
}

/// The segment (line, index, parameter) of `lines` nearest `p` (None when
/// there are no lines).
fn nearest_segment<'a>(
    lines: &'a [Polyline],
    p: &Point3<f64>,
) -> Option<(&'a Polyline, usize, f64)> {
    let mut best: Option<(&Polyline, usize, f64, f64)> = None;
    for line in lines {
        let pts = line.points();
        let segs = if line.closed {
            pts.len()
        } else {
            pts.len().saturating_sub(1)
        };
        for k in 0..segs {
            let (a, b) = (pts[k], pts[(k + 1) % pts.len()]);
            let ab = b - a;
            let t = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + ab * t - p).norm();
            if best.is_none_or(|b| d < b.3) {
                best = Some((line, k, t, d));
            }
        }
    }
    best.map(|(l, k, t, _)| (l, k, t))
}

fn lerp_nan(a: f64, b: f64, t: f64) -> f64 {
    match (a.is_finite(), b.is_finite()) {
        (true, true) => a + (b - a) * t,
        (true, false) => a,
        (false, true) => b,
        _ => f64::NAN,
    }
}

/// Points every `step` of arc length along `ordered`, up to `reach`.
fn resample(ordered: &[(Point3<f64>, f64)], step: f64, reach: f64) -> (Vec<Point3<f64>>, Vec<f64>) {
    let mut points = vec![ordered[0].0];
    let mut values = vec![ordered[0].1];
    let mut next = step;
    let mut walked = 0.0;
    for w in ordered.windows(2) {
        let ((p, hp), (q, hq)) = (w[0], w[1]);
        let len = (q - p).norm();
        while len > 0.0 && next <= walked + len && next <= reach {
            let t = (next - walked) / len;
            points.push(p + (q - p) * t);
            values.push(lerp_nan(hp, hq, t));
            next += step;
        }
        walked += len;
        if walked > reach {
            break;
        }
    }
    (points, values)
}

/// A Gaussian smoothing of σ = `sigma` samples, NaN samples left out and
/// the weights renormalised at the ends.
fn gaussian(x: &[f64], sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as isize;
    let w: Vec<f64> = (-r..=r)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    (0..x.len() as isize)
        .map(|i| {
            let (mut s, mut ws) = (0.0, 0.0);
            for k in -r..=r {
                let j = i + k;
                if j >= 0 && (j as usize) < x.len() && x[j as usize].is_finite() {
                    s += w[(k + r) as usize] * x[j as usize];
                    ws += w[(k + r) as usize];
                }
            }
            if ws > 0.0 {
                s / ws
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// The face from the front and the side with the template's points as
/// dots: the centre profile red, the side profiles blue, their points at
/// the centre's height (fallbacks) yellow.
pub fn picture(
    face: &TriMesh,
    template: &FeatureTemplate,
    frame: &Frame,
) -> Result<crate::report::render::Image> {
    use crate::report::render::{render_both, with_markers, Field, RenderOptions};
    let diagonal = crate::mesh::bounds(&face.vertices).map_or(1.0, |(lo, hi)| (hi - lo).norm());
    let dots: Vec<(Point3<f64>, [u8; 3])> = template
        .points
        .iter()
        .map(|l| {
            let colour = if l.name.starts_with('c') {
                [215, 40, 40]
            } else if template.fallbacks.contains(&l.name) {
                [235, 190, 0]
            } else {
                [40, 70, 215]
            };
            (l.point, colour)
        })
        .collect();
    let mut joined = face.clone();
    crate::mesh::topology::merge_soup(&mut joined);
    let (mesh, tones) = with_markers(&joined, [205, 200, 190], &dots, 0.004 * diagonal);
    let frame = frame.checked()?;
    render_both(
        &mesh,
        Some(Field::Tone(&tones)),
        &RenderOptions {
            frame: crate::report::render::Frame::Axes {
                front: frame.anterior,
                up: frame.up,
            },
            ..Default::default()
        },
    )
}
