//! Tissue-depth dowels (seed 002 §3.2.2, eq. 1): at each skull landmark s_i,
//! the unit outward normal n_i of the skull surface and the tabulated soft
//! tissue depth h_i give the dowel's end q_i = s_i + h_i n_i, where the face
//! should pass.
//!
//! - The landmark is first put on the skull (its closest point): a
//!   landmark placed by hand lies a little off the surface.
//! - The normal is the area-weighted mean of the triangle normals over the
//!   patch of surface around that point: the triangles within
//!   [`NORMAL_RADIUS`] of it (a fraction of the skull's size, so it does not
//!   depend on units) that are connected to its triangle within that ball.
//!   So scan noise averages out, and the other side of thin bone (the
//!   orbit's floor, the nasal bones) does not enter, being in the ball but
//!   not connected to the patch within it — except within the radius of
//!   the bone's edge (an orbital rim, the nasal aperture), where the patch
//!   runs round the edge and takes in some of the other side.
//! - Outward: the skull's triangles are taken as oriented outwards when
//!   Σ_t A_t n_t · (c_t − c) > 0 (3 × the enclosed volume for a closed
//!   surface, by the divergence theorem; mostly positive on an open scan
//!   too), else every normal is flipped and the result says so (an
//!   inside-out file).
//!
//! A depth table is read from CSV: `landmark,depth[,sd[,n]]` (a header
//! line first; depth and sd in the skull's units, n the subjects measured).

use crate::error::{Error, Result};
use crate::geometry::TriangleIndex;
use crate::io::landmarks::Landmark;
use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};
use std::path::Path;

/// The normal's patch radius, as a fraction of the skull's bounding-box
/// diagonal (about 5 mm on an adult skull).
pub const NORMAL_RADIUS: f64 = 0.02;

/// One row of a depth table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Depth {
    pub landmark: String,
    pub mean: f64,
    pub sd: Option<f64>,
    /// The subjects it was measured on, where the table says.
    pub n: Option<usize>,
}

/// The depth table of the phantom population (`masque phantom`'s
/// subjects): the mean and SD over 26 subjects of the distance from each
/// skull landmark along its normal to the face (`dowel::dowel_loo` recomputes it from
/// the training subjects of each fold).
pub const PHANTOM_DEPTHS: &str = include_str!("phantom_depths.csv");

/// Whether a landmark row lies on the skull: surface `skull` (any case),
/// or no surface given.
pub fn on_skull(l: &Landmark) -> bool {
    l.surface
        .as_deref()
        .is_none_or(|s| s.eq_ignore_ascii_case("skull"))
}

/// Parse a depth table; errors name the line.
pub fn parse_depths(text: &str) -> std::result::Result<Vec<Depth>, String> {
    let mut rows = Vec::new();
    let Some((_, header, lines)) = crate::io::landmarks::csv_table(text) else {
        return Err(
            "empty: a depth table has a header `landmark,depth,sd` and one row per landmark".into(),
        );
    };
    let names = ["landmark", "depth", "sd", "n"];
    if header.len() < 2 || header.len() > 4 || header.iter().zip(names).any(|(h, n)| h != n) {
        return Err(format!(
            "line 1: the header is `{}`, not `landmark,depth[,sd[,n]]`",
            header.join(",")
        ));
    }
    for (n, line) in lines {
        let f = crate::io::landmarks::csv_fields(line);
        if f.len() < 2 || f.len() > 4 {
            return Err(format!(
                "line {}: {} fields, not 2 to 4 (landmark,depth[,sd[,n]]; a decimal comma? write 4.5, not 4,5)",
                n,
                f.len()
            ));
        }
        let number = |s: &str, what: &str| -> std::result::Result<f64, String> {
            match s.parse::<f64>() {
                Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
                _ => Err(format!("line {}: {what} `{s}` is not a number ≥ 0", n)),
            }
        };
        let row = Depth {
            landmark: f[0].to_string(),
            mean: number(&f[1], "depth")?,
            sd: match f.get(2) {
                Some(s) if !s.is_empty() => Some(number(s, "sd")?),
                _ => None,
            },
            n: match f.get(3) {
                Some(s) if !s.is_empty() => Some(
                    s.parse::<usize>()
                        .map_err(|_| format!("line {}: n `{s}` is not a count", n))?,
                ),
                _ => None,
            },
        };
        if row.landmark.is_empty() {
            return Err(format!("line {}: no landmark name", n));
        }
        if rows.iter().any(|r: &Depth| r.landmark == row.landmark) {
            return Err(format!("line {}: landmark {} twice", n, row.landmark));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err("no rows: the table has a header but no landmark".into());
    }
    Ok(rows)
}

pub fn read_depths(path: &Path) -> Result<Vec<Depth>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
    parse_depths(&text).map_err(|e| Error::input(format!("{}: {e}", path.display())))
}

/// A depth table as CSV.
pub fn depths_csv(rows: &[Depth]) -> String {
    let mut s = String::from("landmark,depth,sd,n\n");
    for r in rows {
        let sd = r.sd.map_or(String::new(), |x| format!("{x:.3}"));
        let n = r.n.map_or(String::new(), |x| x.to_string());
        s += &format!("{},{:.3},{sd},{n}\n", r.landmark, r.mean);
    }
    s
}

/// One dowel: the landmark on the skull, its outward normal, the depth and
/// the end q = s + h n (eq. 1).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Dowel {
    pub landmark: String,
    #[serde(serialize_with = "xyz")]
    pub skull: Point3<f64>,
    #[serde(serialize_with = "xyz")]
    pub normal: Vector3<f64>,
    pub depth: f64,
    #[serde(serialize_with = "xyz")]
    pub end: Point3<f64>,
    /// How far the given landmark lay off the skull.
    pub off_skull: f64,
}

/// A point or vector as `[x, y, z]`.
fn xyz<S: serde::Serializer, T: std::ops::Index<usize, Output = f64>>(
    p: &T,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[p[0], p[1], p[2]], s)
}

/// A skull surface ready for normals: its vertices merged (an STL is a
/// soup of separate triangles, and the patch around a landmark is found
/// through shared vertices), its index, triangle adjacency and orientation.
pub struct Skull {
    mesh: TriMesh,
    index: TriangleIndex,
    /// The triangles at each vertex.
    at_vertex: Vec<Vec<usize>>,
    radius: f64,
    /// +1, or −1 when the file's triangles face inwards.
    sign: f64,
    /// Edges between triangles that face opposite ways.
    pub misoriented_edges: usize,
}

impl Skull {
    pub fn new(mesh: &TriMesh) -> Result<Self> {
        let mut mesh = mesh.clone();
        crate::mesh::topology::merge_duplicate_vertices(&mut mesh, 0.0);
        let index = TriangleIndex::new(&mesh)?;
        let (lo, hi) = index.bounding_box();
        let mut at_vertex = vec![Vec::new(); mesh.vertices.len()];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            tri.iter().for_each(|&v| at_vertex[v].push(t));
        }
        let centre = nalgebra::center(&lo, &hi);
        let flux: f64 = mesh
            .triangles
            .iter()
            .map(|t| {
                // 2 A n · (c_t − centre); any point of the triangle's
                // plane gives the centroid's dot product.
                let [a, b, c] = t.map(|v| mesh.vertices[v]);
                (b - a).cross(&(c - a)).dot(&(a - centre))
            })
            .sum();
        let misoriented_edges =
            crate::mesh::topology::surface_topology(&mesh).inconsistently_oriented_edges;
        Ok(Skull {
            misoriented_edges,
            mesh,
            index,
            at_vertex,
            radius: NORMAL_RADIUS * (hi - lo).norm(),
            sign: if flux < 0.0 { -1.0 } else { 1.0 },
        })
    }

    /// Whether the file's triangles face inwards (the normals are flipped).
    pub fn inside_out(&self) -> bool {
        self.sign < 0.0
    }

    /// The closest point of the skull to `p`, the outward unit normal there
    /// (over the connected patch within the radius), and p's distance.
    pub fn normal_at(&self, p: &Point3<f64>) -> Result<(Point3<f64>, Vector3<f64>, f64)> {
        let c = self.index.closest_point(p);
        let (m, r2) = (&self.mesh, self.radius * self.radius);
        let near = |t: usize| {
            m.triangles[t]
                .iter()
                .any(|&v| (m.vertices[v] - c.point).norm_squared() <= r2)
        };
        let mut seen = std::collections::HashSet::from([c.triangle]);
        let mut stack = vec![c.triangle];
        let mut sum = Vector3::zeros();
        while let Some(t) = stack.pop() {
            let [a, b, d] = m.triangles[t].map(|v| m.vertices[v]);
            sum += (b - a).cross(&(d - a));
            for &v in &m.triangles[t] {
                for &u in &self.at_vertex[v] {
                    if near(u) && seen.insert(u) {
                        stack.push(u);
                    }
                }
            }
        }
        let n = (sum * self.sign).try_normalize(0.0).ok_or_else(|| {
            Error::input(format!(
                "the skull's normal at ({:.2}, {:.2}, {:.2}) is undefined (the surface around it cancels out)",
                c.point.x, c.point.y, c.point.z
            ))
        })?;
        Ok((c.point, n, c.distance))
    }
}

/// The dowels of the skull landmarks named in `depths`: those skull
/// landmarks (surface `skull`, or no surface) that the table has. Errors
/// when a table landmark is missing from the file, or fewer than 4 match.
pub fn dowels(skull: &Skull, landmarks: &[Landmark], depths: &[Depth]) -> Result<Vec<Dowel>> {
    let mut out = Vec::new();
    for d in depths {
        let Some(l) = landmarks
            .iter()
            .filter(|l| on_skull(l))
            .find(|l| l.name == d.landmark)
        else {
            return Err(Error::input(format!(
                "the depth table has landmark {} but the skull landmarks do not",
                d.landmark
            )));
        };
        let (s, n, off) = skull.normal_at(&l.point)?;
        out.push(Dowel {
            landmark: d.landmark.clone(),
            skull: s,
            normal: n,
            depth: d.mean,
            end: s + n * d.mean,
            off_skull: off,
        });
    }
    if out.len() < 4 {
        return Err(Error::input(format!(
            "{} dowels: a deformation needs at least 4 landmarks in the depth table",
            out.len()
        )));
    }
    // Tissue is a few per cent of a skull's size (adult mm: 3–25 against a
    // 250–300 diagonal); a table in mm on a skull in cm or m is not.
    let size = skull.radius / NORMAL_RADIUS;
    let deepest = out.iter().map(|d| d.depth).fold(0.0, f64::max);
    if deepest > 0.25 * size {
        return Err(Error::input(format!(
            "the deepest dowel ({deepest:.3}) is {:.0} % of the skull's size ({size:.3}, its bounding-box diagonal): \
             the depth table and the skull are not in the same units",
            100.0 * deepest / size
        )));
    }
    Ok(out)
}

/// One subject's measured depths: per skull landmark, the depth (None
/// where the normal missed the face).
pub type Measured = Vec<(String, Option<f64>)>;

/// The tissue depth at each skull landmark of one subject: the distance
/// along its outward normal to the face (None where the normal misses the
/// face within `reach`).
pub fn measure_depths(
    skull: &Skull,
    face: &TriangleIndex,
    landmarks: &[Landmark],
    reach: f64,
) -> Result<Measured> {
    landmarks
        .iter()
        .filter(|l| on_skull(l))
        .map(|l| {
            let (s, n, _) = skull.normal_at(&l.point)?;
            let hit = face.first_hit(&s, &(s + n * reach));
            Ok((l.name.clone(), hit.map(|h| (h.point - s).norm())))
        })
        .collect()
}

/// A depth table from several subjects' measured depths: per landmark (in
/// the order they are first met) the mean, the sample SD (none from one
/// subject) and the count of the subjects whose normal reached the face; a
/// landmark no subject's normal reached is left out.
pub fn depth_table(subjects: &[Measured]) -> Vec<Depth> {
    let mut names: Vec<&String> = Vec::new();
    for (name, _) in subjects.iter().flatten() {
        if !names.contains(&name) {
            names.push(name);
        }
    }
    names
        .into_iter()
        .filter_map(|name| {
            let v: Vec<f64> = subjects
                .iter()
                .filter_map(|s| s.iter().find(|x| &x.0 == name).and_then(|x| x.1))
                .collect();
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (!v.is_empty()).then(|| Depth {
                landmark: name.clone(),
                mean,
                sd: (v.len() >= 2).then(|| var.sqrt()),
                n: Some(v.len()),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;

    /// On a sphere the normal is radial, outwards, for the file as it is and
    /// inside out; the dowel's end lies at radius r + h.
    #[test]
    fn a_sphere_s_dowels_are_radial_and_an_inside_out_file_is_turned() {
        let mut sphere = generate::icosphere(5);
        for v in sphere.vertices.iter_mut() {
            *v = Point3::from(v.coords * 50.0);
        }
        let lm = |name: &str, p: Point3<f64>| Landmark {
            name: name.into(),
            surface: Some("skull".into()),
            point: p,
        };
        let landmarks = vec![
            lm("a", Point3::new(0.0, 0.0, 51.0)),
            lm("b", Point3::new(30.0, 30.0, 0.0)),
            lm("c", Point3::new(-20.0, 10.0, -40.0)),
            lm("d", Point3::new(10.0, -45.0, 5.0)),
        ];
        let depths = parse_depths("landmark,depth,sd\na,5,1\nb,10\nc,2.5,0.5\nd,7,\n").unwrap();
        // A spreadsheet's quoted export reads the same.
        let quoted =
            "\"Landmark\",\"depth\",\"sd\"\n\"a\",\"5\",\"1\"\n\"b\",10\nc,2.5,0.5\nd,7,\n";
        assert_eq!(parse_depths(quoted).unwrap(), depths);
        let mut flipped = sphere.clone();
        for t in flipped.triangles.iter_mut() {
            t.swap(1, 2);
        }
        for (mesh, inside_out) in [(&sphere, false), (&flipped, true)] {
            let skull = Skull::new(mesh).unwrap();
            assert_eq!(skull.inside_out(), inside_out);
            for (d, h) in dowels(&skull, &landmarks, &depths)
                .unwrap()
                .iter()
                .zip([5.0, 10.0, 2.5, 7.0])
            {
                let radial = d.skull.coords.normalize();
                assert!(
                    d.normal.dot(&radial) > 0.9995,
                    "{}: {}",
                    d.landmark,
                    d.normal
                );
                assert!((d.end.coords.norm() - (d.skull.coords.norm() + h)).abs() < 0.01);
            }
        }
        let missing = parse_depths("landmark,depth\na,5\nzz,3\n").unwrap();
        assert!(dowels(&Skull::new(&sphere).unwrap(), &landmarks, &missing).is_err());
    }

    /// The normal of a thin plate's top does not take the bottom's: the
    /// bottom is within the patch radius but not connected to it within it.
    #[test]
    fn the_other_side_of_thin_bone_is_left_out() {
        // A closed slab 100 × 100 × 1 (thinner than the patch radius, 2.8).
        let slab = generate::box_tets(
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(100.0, 100.0, 1.0),
            [20, 20, 1],
        );
        let slab = crate::mesh::topology::extract_boundary(&slab).surface_with_data(&slab);
        let skull = Skull::new(&slab).unwrap();
        let (_, n, _) = skull.normal_at(&Point3::new(50.0, 50.0, 1.2)).unwrap();
        assert!(n.z > 0.9999, "{n}");
        let (_, n, _) = skull.normal_at(&Point3::new(50.0, 50.0, -0.2)).unwrap();
        assert!(n.z < -0.9999, "{n}");
    }

    #[test]
    fn bad_depth_tables_are_refused_with_the_line() {
        for (text, want) in [
            ("", "empty"),
            ("name,depth\na,1\n", "header"),
            ("landmark,depth\na,-1\n", "line 2"),
            ("landmark,depth\na,nan\n", "line 2"),
            ("landmark,depth\na,1\na,2\n", "twice"),
            ("landmark,depth\n", "no rows"),
            ("landmark,depth\na,1,2,3,4\n", "5 fields"),
            ("landmark,depth\na,1,2,x\n", "not a count"),
        ] {
            let e = parse_depths(text).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        let t = parse_depths(PHANTOM_DEPTHS).unwrap();
        assert!(t.len() >= 20 && t.iter().all(|d| d.mean > 0.5 && d.mean < 40.0));
    }
}
