//! The radial skull / face model and the meshes built from it.

use crate::fem::verify::SplitMix;
use crate::mesh::{generate, quality, DataArray, TetMesh, TriMesh};
use nalgebra::{Point3, Vector3};

/// Boundary patch labels of a mask (also written in `db.toml`).
pub const PATCH_SKULL: i32 = 1;
pub const PATCH_FACE: i32 = 2;
pub const PATCH_EARS: i32 = 3;
pub const PATCH_RIM: i32 = 4;

/// The parameters that make one subject.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SubjectParams {
    pub id: String,
    /// 0 female-like … 1 male-like (brow ridge, mandible, size).
    pub sex: f64,
    pub age: f64,
    /// Body-mass-like index (18–35): scales the thick soft tissue of cheeks and chin.
    pub bmi: f64,
    pub scale: f64,
    /// Shape-mode amplitudes (standard normal), one per feature.
    pub modes: Vec<f64>,
}

impl SubjectParams {
    pub fn random(id: &str, rng: &mut SplitMix) -> Self {
        let mut normal = || {
            // Box–Muller.
            let (u1, u2) = (rng.next_f64().max(1e-12), rng.next_f64());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let sex = if normal() > 0.0 { 1.0 } else { 0.0 };
        let age = 20.0 + 50.0 * (0.5 + 0.2 * normal()).clamp(0.0, 1.0);
        let bmi = (24.0 + 4.0 * normal()).clamp(17.0, 38.0);
        let scale = (1.0 + 0.04 * normal() + 0.04 * (sex - 0.5)).clamp(0.85, 1.15);
        let modes = (0..FEATURES.len()).map(|_| normal()).collect();
        SubjectParams {
            id: id.into(),
            sex,
            age,
            bmi,
            scale,
            modes,
        }
    }
}

/// A named angular feature: centre direction, angular width, amplitude (mm),
/// relative variation between subjects, and how much sex adds (fraction).
struct Feature {
    dir: [f64; 3],
    width: f64,
    amp: f64,
    var: f64,
    sex: f64,
}

const fn f(dir: [f64; 3], width: f64, amp: f64, var: f64, sex: f64) -> Feature {
    Feature {
        dir,
        width,
        amp,
        var,
        sex,
    }
}

/// Skull features (the left/right pairs are listed with x = ±).
const FEATURES: [Feature; 18] = [
    f([0.3, 0.85, 0.38], 0.14, 4.0, 0.3, 0.6),  // brow ridge L
    f([-0.3, 0.85, 0.38], 0.14, 4.0, 0.3, 0.6), // brow ridge R
    f([0.33, 0.88, 0.15], 0.13, -16.0, 0.15, 0.0), // orbit L
    f([-0.33, 0.88, 0.15], 0.13, -16.0, 0.15, 0.0), // orbit R
    f([0.0, 0.96, -0.08], 0.09, -8.0, 0.2, 0.0), // nasal aperture
    f([0.0, 0.97, 0.1], 0.08, 4.0, 0.3, 0.2),   // nasal bones
    f([0.72, 0.6, -0.05], 0.16, 9.0, 0.25, 0.3), // zygomatic L
    f([-0.72, 0.6, -0.05], 0.16, 9.0, 0.25, 0.3), // zygomatic R
    f([0.0, 0.88, -0.32], 0.2, 13.0, 0.2, 0.2), // maxilla
    f([0.0, 0.72, -0.62], 0.24, 20.0, 0.2, 0.4), // mandible body
    f([0.0, 0.8, -0.56], 0.11, 6.0, 0.35, 0.5), // chin (pogonion)
    f([0.62, 0.22, -0.68], 0.2, 11.0, 0.25, 0.5), // gonial angle L
    f([-0.62, 0.22, -0.68], 0.2, 11.0, 0.25, 0.5), // gonial angle R
    f([0.0, -0.92, 0.12], 0.25, 5.0, 0.3, 0.3), // occiput
    f([0.0, -0.25, -0.95], 0.35, -18.0, 0.1, 0.0), // cranial base
    f([0.0, 0.35, 0.93], 0.5, 3.0, 0.5, 0.0),   // vault height
    f([0.95, -0.1, 0.2], 0.4, 2.0, 0.5, 0.0),   // parietal L
    f([-0.95, -0.1, 0.2], 0.4, 2.0, 0.5, 0.0),  // parietal R
];

fn unit(d: [f64; 3]) -> Vector3<f64> {
    Vector3::from(d).normalize()
}

/// Angular Gaussian: amp·exp(−(1 − u·c)/w²).
fn bump(u: &Vector3<f64>, c: &Vector3<f64>, w: f64, amp: f64) -> f64 {
    amp * (-(1.0 - u.dot(c)) / (w * w)).exp()
}

/// Skull radius along the unit direction u.
pub fn skull_radius(p: &SubjectParams, u: &Vector3<f64>) -> f64 {
    let (ax, ay, az) = (68.0, 88.0, 74.0);
    let base = 1.0 / ((u.x / ax).powi(2) + (u.y / ay).powi(2) + (u.z / az).powi(2)).sqrt();
    let mut r = base;
    for (k, ft) in FEATURES.iter().enumerate() {
        let amp = ft.amp
            * (1.0 + ft.var * p.modes.get(k).copied().unwrap_or(0.0))
            * (1.0 + ft.sex * (p.sex - 0.5));
        r += bump(u, &unit(ft.dir), ft.width, amp);
    }
    p.scale * r
}

/// Soft-tissue thickness (mm) along u, before the ears.
pub fn thickness(p: &SubjectParams, u: &Vector3<f64>) -> f64 {
    let fat = p.bmi / 24.0;
    let mut t = 5.0;
    // Scalp thinner on the vault, a little more at the back of the neck.
    t += bump(u, &unit([0.0, 0.0, 1.0]), 0.6, -1.0);
    // Forehead and nasion stay thin (4–6 mm).
    t += bump(u, &unit([0.0, 0.9, 0.42]), 0.15, 0.5);
    // Cheeks: 15–25 mm with fat.
    for sx in [1.0, -1.0] {
        t += bump(u, &unit([0.58 * sx, 0.72, -0.28]), 0.2, 11.0 * fat);
        // Eyelids and orbital fat fill part of the orbits.
        t += bump(u, &unit([0.33 * sx, 0.88, 0.15]), 0.1, 11.0);
    }
    // Nose (pronasale), lips, chin.
    t += bump(u, &unit([0.0, 0.985, -0.05]), 0.085, 15.0);
    t += bump(u, &unit([0.0, 0.97, -0.02]), 0.12, 5.0);
    t += bump(u, &unit([0.0, 0.92, -0.38]), 0.07, 9.0);
    t += bump(u, &unit([0.0, 0.9, -0.46]), 0.06, 7.0);
    t += bump(u, &unit([0.0, 0.8, -0.58]), 0.12, 5.0 * fat);
    // Under the jaw and the neck.
    t += bump(u, &unit([0.0, 0.3, -0.95]), 0.35, 8.0 * fat);
    t
}

const EAR_DIRS: [[f64; 3]; 2] = [[1.0, -0.05, 0.05], [-1.0, -0.05, 0.05]];
const EAR_WIDTH: f64 = 0.12;

fn ear(u: &Vector3<f64>) -> f64 {
    EAR_DIRS
        .iter()
        .map(|d| bump(u, &unit(*d), EAR_WIDTH, 10.0))
        .sum()
}

fn in_ear_patch(u: &Vector3<f64>) -> bool {
    EAR_DIRS
        .iter()
        .any(|d| u.dot(&unit(*d)) > 1.0 - 2.2 * EAR_WIDTH * EAR_WIDTH)
}

/// A named landmark on the skull or the face.
#[derive(Clone, Debug)]
pub struct Landmark {
    pub name: String,
    /// "skull" or "face".
    pub surface: &'static str,
    pub point: Point3<f64>,
}

/// Landmark directions: (name, direction, on skull, on face).
const LANDMARKS: [(&str, [f64; 3]); 20] = [
    ("vertex", [0.0, 0.1, 1.0]),
    ("glabella", [0.0, 0.9, 0.38]),
    ("nasion", [0.0, 0.95, 0.24]),
    ("rhinion", [0.0, 0.97, 0.08]),
    ("subspinale", [0.0, 0.93, -0.2]),
    ("prosthion", [0.0, 0.9, -0.33]),
    ("pogonion", [0.0, 0.8, -0.56]),
    ("menton", [0.0, 0.6, -0.78]),
    ("gonion_l", [0.62, 0.22, -0.68]),
    ("gonion_r", [-0.62, 0.22, -0.68]),
    ("zygion_l", [0.8, 0.5, -0.05]),
    ("zygion_r", [-0.8, 0.5, -0.05]),
    ("orbitale_l", [0.33, 0.86, 0.02]),
    ("orbitale_r", [-0.33, 0.86, 0.02]),
    ("frontotemporale_l", [0.55, 0.7, 0.45]),
    ("frontotemporale_r", [-0.55, 0.7, 0.45]),
    ("opisthocranion", [0.0, -1.0, 0.15]),
    ("euryon_l", [1.0, -0.1, 0.35]),
    ("euryon_r", [-1.0, -0.1, 0.35]),
    ("mid_philtrum", [0.0, 0.95, -0.28]),
];

/// Everything generated for one subject.
pub struct Subject {
    pub params: SubjectParams,
    pub skull: TriMesh,
    pub skull_scan: TriMesh,
    pub face: TriMesh,
    pub mask: TetMesh,
    pub skull_volume: TetMesh,
    pub landmarks: Vec<Landmark>,
}

/// Options of the generator.
#[derive(Clone, Copy, Debug)]
pub struct GenOptions {
    /// Icosphere level of both surfaces (level 5: 10,242 vertices, ~5 mm edges).
    pub level: usize,
    /// Prism layers through the soft tissue.
    pub layers: usize,
    /// The mask is cut at the neck below this z (mm).
    pub neck_z: f64,
}

impl Default for GenOptions {
    fn default() -> Self {
        GenOptions {
            level: 5,
            layers: 3,
            neck_z: -60.0,
        }
    }
}

/// Generate one subject deterministically from its parameters.
pub fn generate_subject(params: &SubjectParams, opts: GenOptions, scan_seed: u64) -> Subject {
    let sphere = generate::icosphere(opts.level);
    let dirs: Vec<Vector3<f64>> = sphere.vertices.iter().map(|p| p.coords).collect();
    let rs: Vec<f64> = dirs.iter().map(|u| skull_radius(params, u)).collect();
    let rf: Vec<f64> = dirs
        .iter()
        .zip(&rs)
        .map(|(u, r)| r + thickness(params, u) + ear(u))
        .collect();
    let skull_pts: Vec<Point3<f64>> = dirs
        .iter()
        .zip(&rs)
        .map(|(u, r)| Point3::from(u * *r))
        .collect();
    let face_pts: Vec<Point3<f64>> = dirs
        .iter()
        .zip(&rf)
        .map(|(u, r)| Point3::from(u * *r))
        .collect();
    let skull = TriMesh::new(skull_pts.clone(), sphere.triangles.clone());
    let mut face = TriMesh::new(face_pts.clone(), sphere.triangles.clone());
    face.patches = sphere
        .triangles
        .iter()
        .map(|t| {
            if t.iter().all(|&v| in_ear_patch(&dirs[v])) {
                PATCH_EARS
            } else {
                PATCH_FACE
            }
        })
        .collect();
    // Mask: prisms over the triangles above the neck cut.
    let keep: Vec<[usize; 3]> = sphere
        .triangles
        .iter()
        .filter(|t| {
            t.iter()
                .all(|&v| face_pts[v].z > opts.neck_z && skull_pts[v].z > opts.neck_z)
        })
        .copied()
        .collect();
    let spacing: Vec<f64> = (0..=opts.layers)
        .map(|l| l as f64 / opts.layers as f64)
        .collect();
    // Radial prisms shear along the surface gradient of |x|: order by radius for short diagonals.
    let radius: Vec<f64> = face_pts.iter().map(|p| p.coords.norm()).collect();
    let mut mask =
        generate::layered_prisms_ordered(&skull_pts, &face_pts, &keep, &spacing, Some(&radius));
    label_mask(&mut mask, &keep, &dirs, skull_pts.len(), opts.layers);
    crate::mesh::topology::remove_unreferenced_tet_vertices(&mut mask);
    let skull_volume = skull_volume(&skull_pts, &sphere.triangles);
    let skull_scan = scan(&skull, &dirs, scan_seed);
    let mut landmarks = Vec::new();
    for (name, d) in LANDMARKS {
        let u = unit(d);
        let r = skull_radius(params, &u);
        landmarks.push(Landmark {
            name: name.into(),
            surface: "skull",
            point: Point3::from(u * r),
        });
        landmarks.push(Landmark {
            name: name.into(),
            surface: "face",
            point: Point3::from(u * (r + thickness(params, &u) + ear(&u))),
        });
    }
    Subject {
        params: params.clone(),
        skull,
        skull_scan,
        face,
        mask,
        skull_volume,
        landmarks,
    }
}

/// Label the mask's boundary faces: skull (layer 0), face / ears (top layer), rim (sides).
fn label_mask(
    mask: &mut TetMesh,
    keep: &[[usize; 3]],
    dirs: &[Vector3<f64>],
    n: usize,
    layers: usize,
) {
    let b = crate::mesh::topology::boundary_faces(mask);
    let top = layers * n;
    let mut faces = Vec::with_capacity(b.len());
    let mut patches = Vec::with_capacity(b.len());
    for (f, _, _) in b {
        let label = if f.iter().all(|&v| v < n) {
            PATCH_SKULL
        } else if f.iter().all(|&v| v >= top) {
            if f.iter().all(|&v| in_ear_patch(&dirs[v - top])) {
                PATCH_EARS
            } else {
                PATCH_FACE
            }
        } else {
            PATCH_RIM
        };
        faces.push(f);
        patches.push(label);
    }
    let _ = keep;
    mask.faces = faces;
    mask.face_patches = patches;
    // Point data: which layer a node is on (0 = skull) for users who select by label.
    let layer: Vec<i32> = (0..mask.vertices.len()).map(|i| (i / n) as i32).collect();
    mask.data.set_point(DataArray::labels("layer", layer));
}

/// A closed tet mesh of the skull's inside: layers from the surface towards a
/// core at 25 % of the radius, graded geometrically so that each layer is about
/// as thick as the triangles are wide at its radius; the core is filled by a
/// fan to the centre (its tets are the flattest of the mesh).
fn skull_volume(surface: &[Point3<f64>], triangles: &[[usize; 3]]) -> TetMesh {
    const CORE: f64 = 0.25;
    let core: Vec<Point3<f64>> = surface
        .iter()
        .map(|p| Point3::from(p.coords * CORE))
        .collect();
    let (mut e, mut r) = (0.0, 0.0);
    for t in triangles {
        e += (surface[t[1]] - surface[t[0]]).norm();
        r += surface[t[0]].coords.norm();
    }
    let rel = (e / r).max(1e-3);
    // Capped at 6 layers: the skull volume is solved on many times by skull matching.
    let layers = (((1.0 / CORE).ln() / (1.0 + rel).ln()).ceil() as usize).clamp(1, 6);
    let q = (1.0 / CORE).powf(1.0 / layers as f64);
    let spacing: Vec<f64> = (0..=layers)
        .map(|l| (CORE * q.powi(l as i32) - CORE) / (1.0 - CORE))
        .collect();
    let radius: Vec<f64> = surface.iter().map(|p| p.coords.norm()).collect();
    // Layer 0 is the core, the last layer the surface.
    let mut m =
        generate::layered_prisms_ordered(&core, surface, triangles, &spacing, Some(&radius));
    let centre = m.vertices.len();
    m.vertices.push(Point3::origin());
    for t in triangles {
        m.tets.push([centre, t[0], t[1], t[2]]);
    }
    quality::orient_tets_positive(&mut m);
    m
}

/// The "CT reconstruction" of a skull: holes at the orbits and foramina, the
/// scan cut at its bottom, small internal components, noise; written as an
/// STL soup it also has every vertex duplicated.
fn scan(skull: &TriMesh, dirs: &[Vector3<f64>], seed: u64) -> TriMesh {
    let mut rng = SplitMix(seed);
    let holes = [
        unit([0.33, 0.88, 0.15]),
        unit([-0.33, 0.88, 0.15]),
        unit([0.0, -0.25, -0.95]),
        unit([0.3, 0.6, -0.5]),
        unit([-0.3, 0.6, -0.5]),
    ];
    let hole_size = [0.985, 0.985, 0.99, 0.998, 0.998];
    let keep: Vec<[usize; 3]> = skull
        .triangles
        .iter()
        .filter(|t| {
            let c = (dirs[t[0]] + dirs[t[1]] + dirs[t[2]]).normalize();
            let in_hole = holes.iter().zip(hole_size).any(|(h, s)| c.dot(h) > s);
            let below = t.iter().all(|&v| skull.vertices[v].z < -55.0);
            !in_hole && !below
        })
        .copied()
        .collect();
    let mut vertices: Vec<Point3<f64>> = skull
        .vertices
        .iter()
        .map(|p| {
            p + Vector3::new(
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
            ) * 0.3
        })
        .collect();
    let mut triangles = keep;
    // Small internal components (bone fragments and noise inside the cranium).
    for k in 0..4 {
        let s = generate::icosphere(1);
        let c = Vector3::new(
            -20.0 + 13.0 * k as f64,
            -10.0 + 5.0 * rng.next_f64(),
            5.0 * rng.next_f64(),
        );
        let off = vertices.len();
        vertices.extend(
            s.vertices
                .iter()
                .map(|p| Point3::from(p.coords * (2.0 + rng.next_f64()) + c)),
        );
        triangles.extend(s.triangles.iter().map(|t| t.map(|v| v + off)));
    }
    let mut m = TriMesh::new(vertices, triangles);
    crate::mesh::topology::remove_unreferenced_vertices(&mut m);
    m
}
