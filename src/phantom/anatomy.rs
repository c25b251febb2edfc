//! The anatomy of one phantom subject: an implicit skull built from smooth
//! primitives, the soft-tissue thickness field over it, the ears and the
//! landmark positions. Lengths in mm, at unit scale (the subject's scale
//! multiplies everything at the end); x to the subject's left, y anterior,
//! z superior, origin between the ear canals (about porion height).

use nalgebra::{Point3, Vector3};

/// Number of shape modes (standard-normal amplitudes) a subject carries.
pub const MODES: usize = 15;

/// Soft-tissue modes independent of the bone (standard-normal amplitudes):
/// what a face has that its skull does not determine. (The lips vary by
/// the shape mode 12 and age: a mode of their own moved the oral fissure of
/// the Le Fort I plan off the lips' line.) Each is a Gaussian
/// change of the tissue thickness (or, for the nose and lips, of the
/// features on top of it) at an anatomical site, its standard deviation
/// that of adult tissue-depth studies at that site (about 1 mm on the
/// forehead and temples, 1.5–2 mm at the chin and nose, 3 mm over
/// the jaw and under the chin, 3.5 mm over the cheeks: e.g. De Greef et al. 2006).
/// (centre at unit scale, σ, SD in mm, feature or tissue, mirrored).
pub const TISSUE_SITES: [([f64; 3], f64, f64, bool, bool); 14] = [
    ([0.0, 80.0, 55.0], 25.0, 1.0, false, false), // forehead
    ([46.0, 60.0, -40.0], 15.0, 3.5, false, false), // cheek, left
    ([-46.0, 60.0, -40.0], 15.0, 3.5, false, false), // cheek, right
    ([0.0, 88.0, -80.0], 10.0, 2.0, false, false), // chin pad
    ([0.0, 25.0, -85.0], 20.0, 3.0, false, false), // submental
    ([50.0, 20.0, -66.0], 12.0, 2.0, false, true), // masseters
    ([60.0, 50.0, 30.0], 15.0, 1.2, false, true), // temples
    ([0.0, 100.0, -14.0], 6.0, 1.5, true, false), // nasal tip
    ([15.0, 95.0, -17.0], 5.0, 1.0, true, true),  // alae
    ([35.0, 85.0, -20.0], 10.0, 1.2, false, false), // infraorbital, left
    ([-35.0, 85.0, -20.0], 10.0, 1.2, false, false), // infraorbital, right
    ([25.0, 92.0, -35.0], 9.0, 1.5, false, true), // nasolabial folds
    ([20.0, 88.0, -70.0], 9.0, 1.5, false, true), // mental region
    ([35.0, 80.0, 45.0], 12.0, 1.0, false, true), // lateral forehead
];

/// The parameters that make one subject.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SubjectParams {
    pub id: String,
    /// 0 female-like … 1 male-like (brow ridge, mandible, nose, size).
    pub sex: f64,
    /// Years; older subjects have cheeks set lower and thinner lips.
    pub age: f64,
    /// Body-mass-like index (17–38): scales cheeks, chin, submental and neck tissue.
    pub bmi: f64,
    pub scale: f64,
    /// Shape-mode amplitudes (standard normal); see [`Anatomy::new`] for what each moves.
    pub modes: Vec<f64>,
    /// Soft-tissue amplitudes (standard normal) at [`TISSUE_SITES`],
    /// independent of the bone (empty: the population mean).
    #[serde(default)]
    pub tissue: Vec<f64>,
}

impl SubjectParams {
    pub fn random(id: &str, rng: &mut crate::rng::SplitMix) -> Self {
        let mut normal = || {
            // Box–Muller.
            let (u1, u2) = (rng.next_f64().max(1e-12), rng.next_f64());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let sex = if normal() > 0.0 { 1.0 } else { 0.0 };
        let age = 20.0 + 50.0 * (0.5 + 0.2 * normal()).clamp(0.0, 1.0);
        let bmi = (24.0 + 4.0 * normal()).clamp(17.0, 38.0);
        let scale = (1.0 + 0.03 * normal() + 0.04 * (sex - 0.5)).clamp(0.88, 1.12);
        let modes = (0..MODES).map(|_| normal()).collect();
        SubjectParams {
            id: id.into(),
            sex,
            age,
            bmi,
            scale,
            modes,
            tissue: Vec::new(),
        }
    }

    /// Draw the soft-tissue amplitudes (from their own stream, so the bone
    /// of every subject is that of a database drawn without them).
    pub fn draw_tissue(&mut self, rng: &mut crate::rng::SplitMix) {
        self.tissue = (0..TISSUE_SITES.len())
            .map(|_| {
                let (u1, u2) = (rng.next_f64().max(1e-12), rng.next_f64());
                (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
            })
            .collect();
    }

    /// The same skull with the population's mean soft tissue: BMI 24, age
    /// 45, the soft-tissue shape modes (nose, lips, cheeks) and amplitudes
    /// zero. What the skull alone determines of the face.
    pub fn mean_tissue(&self) -> Self {
        let mut p = self.clone();
        p.bmi = 24.0;
        p.age = 45.0;
        for k in 10..=13 {
            if let Some(m) = p.modes.get_mut(k) {
                *m = 0.0;
            }
        }
        p.tissue.clear();
        p
    }

    fn mode(&self, k: usize) -> f64 {
        self.modes.get(k).copied().unwrap_or(0.0).clamp(-3.0, 3.0)
    }

    fn tissue_mode(&self, k: usize) -> f64 {
        self.tissue.get(k).copied().unwrap_or(0.0).clamp(-3.0, 3.0)
    }
}

type V = Vector3<f64>;

fn v(x: f64, y: f64, z: f64) -> V {
    V::new(x, y, z)
}

#[derive(Clone, Copy, Debug)]
enum Shape {
    Ellipsoid { c: V, a: V },
    Capsule { a: V, b: V, r: f64 },
    Ball { c: V, r: f64 },
}

impl Shape {
    /// Signed distance (exact for balls and capsules; for ellipsoids the
    /// usual first-order bound k0(k0 − 1)/k1, exact on the surface).
    fn sd(&self, p: &V) -> f64 {
        match *self {
            Shape::Ellipsoid { c, a } => {
                let q = p - c;
                let k0 = q.component_div(&a).norm();
                let k1 = q.component_div(&a.component_mul(&a)).norm();
                if k1 < 1e-12 {
                    -a.min()
                } else {
                    k0 * (k0 - 1.0) / k1
                }
            }
            Shape::Capsule { a, b, r } => {
                let (pa, ba) = (p - a, b - a);
                let h = (pa.dot(&ba) / ba.norm_squared()).clamp(0.0, 1.0);
                (pa - ba * h).norm() - r
            }
            Shape::Ball { c, r } => (p - c).norm() - r,
        }
    }
}

/// Polynomial smooth minimum with blend radius k.
fn smin(a: f64, b: f64, k: f64) -> f64 {
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// A Gaussian bump of amplitude `amp` and width `sigma` at `c`.
fn gauss(p: &V, c: V, sigma: f64, amp: f64) -> f64 {
    amp * (-(p - c).norm_squared() / (2.0 * sigma * sigma)).exp()
}

/// One subject's anatomy at unit scale.
pub struct Anatomy {
    /// Bone: smooth union of these (shape, blend radius) …
    bone: Vec<(Shape, f64)>,
    /// … minus these (orbits, nasal aperture).
    cuts: Vec<(Shape, f64)>,
    /// Soft tissue: base thickness plus Gaussian bumps (centre, σ, amplitude).
    tissue: Vec<(V, f64, f64)>,
    /// Features on top of the smoothed tissue (centre, σ, amplitude).
    features: Vec<(V, f64, f64)>,
    /// The nasal dorsum: a ridge from the root to the tip (ends, σ at each
    /// end, height at each end), its height and width growing linearly.
    nose: (V, V, [f64; 2], [f64; 2]),
    pub ear_centres: [V; 2],
    pub ear_radius: f64,
    landmarks: Vec<(&'static str, V)>,
    muscles: Vec<Muscle>,
    /// The neck cut (unit normal n, offset d at unit scale): the mask keeps n·x > d.
    neck: (V, f64),
    /// The orbits' balls (centre, radius at unit scale).
    orbits: Vec<(V, f64)>,
    pub scale: f64,
    /// The cranial (width, length, height) relative to the mean: stretches
    /// the neurocranium of `cranium`.
    cranial_stretch: V,
}

/// Base soft-tissue thickness (mm): scalp and forehead.
const BASE_THICKNESS: f64 = 5.0;

impl Anatomy {
    /// Modes: 0 cranial length, 1 cranial width, 2 vault height, 3 face
    /// height, 4 prognathism, 5 zygomatic width, 6 chin projection,
    /// 7 mandible width, 8 orbit size, 9 brow ridge, 10 nose projection,
    /// 11 nose width, 12 lips, 13 cheeks, 14 occiput.
    pub fn new(p: &SubjectParams) -> Self {
        let d = Dims::new(p);
        let (mut tissue, mut features) = soft_tissue(&d);
        for (k, &(c, sigma, sd, feature, mirrored)) in TISSUE_SITES.iter().enumerate() {
            let amp = sd * p.tissue_mode(k);
            let c = v(c[0], c[1] + d.dy, c[2]);
            let sites = if mirrored {
                vec![c, v(-c.x, c.y, c.z)]
            } else {
                vec![c]
            };
            for c in sites {
                if feature {
                    features.push((c, sigma, amp));
                } else {
                    tissue.push((c, sigma, amp));
                }
            }
        }
        let orbits = sym(32.0, 88.0 + d.dy * 0.5, 12.0)
            .into_iter()
            .map(|c| (c, d.orbit_r))
            .collect();
        let mut a = Anatomy {
            neck: neck(&d),
            orbits,
            bone: bone(&d),
            cuts: cuts(&d),
            tissue,
            features,
            // The cartilaginous dorsum, from rhinion (the nasal bones' lower
            // end, where the skin is 2–4 mm) to the tip.
            nose: (
                v(0.0, 96.0 + d.dy * 0.8, 2.0),
                v(0.0, 100.0 + d.dy, -13.0),
                [4.0, d.nose_w],
                [0.0, 0.4 * d.nose],
            ),
            ear_centres: [v(73.0, -8.0, -4.0), v(-73.0, -8.0, -4.0)],
            ear_radius: 18.0,
            cranial_stretch: v(d.cw / 70.0, d.cl / 92.0, d.ch / 82.0),
            landmarks: landmarks(&d),
            muscles: muscles(&d),
            scale: 1.0,
        };
        a.place_on_bone();
        a.scale = p.scale;
        a
    }

    /// The tissue bumps and the ears sit on the bone: put each centre on
    /// the skull along its ray from the origin.
    fn place_on_bone(&mut self) {
        let on_bone = |a: &Anatomy, c: V| c.normalize() * a.skull_radius(&c.normalize());
        let tissue: Vec<(V, f64, f64)> = self
            .tissue
            .iter()
            .map(|&(c, s, amp)| (on_bone(self, c), s, amp))
            .collect();
        let ears = self.ear_centres.map(|c| on_bone(self, c));
        self.features = self
            .features
            .iter()
            .map(|&(c, s, amp)| (on_bone(self, c), s, amp))
            .collect();
        self.nose = (
            on_bone(self, self.nose.0),
            on_bone(self, self.nose.1),
            self.nose.2,
            self.nose.3,
        );
        self.tissue = tissue;
        self.ear_centres = ears;
    }

    /// The bone's implicit function at a unit-scale point (< 0 inside).
    pub fn bone(&self, p: &V) -> f64 {
        let mut d = f64::INFINITY;
        for (i, (s, k)) in self.bone.iter().enumerate() {
            let e = s.sd(p);
            d = if i == 0 { e } else { smin(d, e, *k) };
        }
        for (s, k) in &self.cuts {
            d = -smin(-d, s.sd(p), *k);
        }
        d
    }

    /// The neurocranium's implicit function at a unit-scale point (< 0
    /// inside): the braincase closed under the skull base, without the face
    /// and the mandible — the counterpart of an MRI/BEM "outer skull"
    /// surface. Its shape (a vault, a flat base, two posterolateral lobes
    /// and the anterior fossa's floor cut away above the orbits) was fitted
    /// once to the outer skull of the MNE "sample" subject (radial RMS
    /// 2.2 mm from 1,500 directions, no semi-axis under 30 mm); the subject's cranial length, width
    /// and height modes stretch it along y, x and z.
    pub fn cranium(&self, p: &V) -> f64 {
        let q = p.component_div(&self.cranial_stretch);
        let e = |c: V, a: V| Shape::Ellipsoid { c, a }.sd(&q);
        let mut d = e(v(0.0, -2.0, 47.5), v(67.1, 90.7, 60.7));
        d = smin(d, e(v(0.0, 12.6, 0.7), v(68.1, 59.8, 30.1)), 29.6);
        for s in [-1.0, 1.0] {
            d = smin(d, e(v(s * 14.9, -33.0, 14.9), v(51.3, 54.4, 56.9)), 29.6);
        }
        -smin(-d, e(v(0.0, 92.3, -34.1), v(109.9, 60.2, 40.7)), 59.3)
    }

    /// The skull's radius along the unit direction u (subject scale): the
    /// outermost crossing of the bone's zero level along the ray from the
    /// origin, so that the skull surface is star-shaped by construction.
    pub fn skull_radius(&self, u: &V) -> f64 {
        self.radius_of(u, &|p| self.bone(p))
    }

    /// The neurocranium's radius along the unit direction u (subject scale).
    pub fn cranium_radius(&self, u: &V) -> f64 {
        self.radius_of(u, &|p| self.cranium(p))
    }

    /// The outermost crossing of `f`'s zero level along the ray from the
    /// origin in the direction u (subject scale).
    fn radius_of(&self, u: &V, f: &dyn Fn(&V) -> f64) -> f64 {
        let (mut hi, step) = (180.0, 1.0);
        while hi > step && f(&(u * (hi - step))) > 0.0 {
            hi -= step;
        }
        let mut lo = (hi - step).max(0.0);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if f(&(u * mid)) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        self.scale * 0.5 * (lo + hi)
    }

    /// Soft-tissue thickness (mm, subject scale) over the skull point `x`
    /// (subject scale) that follows the bone: scalp, eyelids over the
    /// orbits, cheeks, chin, under the jaw, neck.
    pub fn thickness(&self, x: &Point3<f64>) -> f64 {
        let p = x.coords / self.scale;
        let mut t = BASE_THICKNESS;
        for &(c, s, a) in &self.tissue {
            t += gauss(&p, c, s, a);
        }
        self.scale * t
    }

    /// The thinnest soft tissue anywhere (mm, subject scale): over the
    /// nasal bones.
    pub fn min_thickness(&self) -> f64 {
        self.scale * 1.8
    }

    /// Soft-tissue features added on top of the smoothed tissue (mm,
    /// subject scale): nose, lips, ears.
    pub fn features(&self, x: &Point3<f64>) -> f64 {
        let p = x.coords / self.scale;
        let mut t = 0.0;
        for &(c, s, a) in &self.features {
            t += gauss(&p, c, s, a);
        }
        let (a, b, sigma, height) = self.nose;
        let ba = b - a;
        let h = ((p - a).dot(&ba) / ba.norm_squared()).clamp(0.0, 1.0);
        let (s, amp) = (
            sigma[0] + (sigma[1] - sigma[0]) * h,
            height[0] + (height[1] - height[0]) * h,
        );
        t += gauss(&p, a + ba * h, s, amp);
        for &c in &self.ear_centres {
            t += gauss(&p, c, 9.0, 12.0);
        }
        self.scale * t
    }

    /// Whether a skull point (subject scale) carries the ear patch.
    pub fn in_ear(&self, x: &Point3<f64>) -> bool {
        let p = x.coords / self.scale;
        self.ear_centres
            .iter()
            .any(|c| (p - c).norm() < self.ear_radius)
    }

    /// Signed height of a point (subject scale) above the neck cut (mm).
    pub fn above_neck(&self, x: &Point3<f64>) -> f64 {
        self.neck.0.dot(&x.coords) - self.scale * self.neck.1
    }

    /// Whether a skull point (subject scale) lies in one of the scan's holes:
    /// the backs of the orbits, the foramen magnum, the mental foramina.
    pub fn in_scan_hole(&self, x: &Point3<f64>) -> bool {
        let p = x.coords / self.scale;
        let holes = [
            (v(30.0, 72.0, 12.0), 10.0),
            (v(-30.0, 72.0, 12.0), 10.0),
            (v(0.0, -15.0, -52.0), 16.0),
            (v(24.0, 84.0, -72.0), 4.0),
            (v(-24.0, 84.0, -72.0), 4.0),
        ];
        holes.iter().any(|(c, r)| (p - c).norm() < *r)
    }

    /// The region of a skull point (subject scale) that an enclosing surface
    /// cannot follow, if any: the orbits (sockets with holes at their
    /// backs), the skull base below the scan's cut (the scan has no surface
    /// there, and a wrap spans the opening), the scan's other holes. 5 mm
    /// margins. Used to evaluate wraps of the scan against the clean skull.
    pub fn wrap_concavity(&self, x: &Point3<f64>) -> Option<&'static str> {
        let p = x.coords / self.scale;
        let margin = 5.0;
        if self.orbits.iter().any(|(c, r)| (p - c).norm() < r + margin) {
            return Some("orbits");
        }
        // The scan keeps triangles at least 10 mm above the neck plane: the
        // wrap spans the opening and sags into it; the skull base, the floor
        // of the mouth and the underside of the chin within 20 mm above the
        // opening are out of its reach.
        if self.above_neck(x) < 30.0 * self.scale {
            return Some("skull base within 20 mm of the scan's open bottom");
        }
        // Medial to the mandibular rami, under the skull base: a pocket
        // open only downwards, which the wrap spans from ramus to ramus.
        if p.x.abs() < 45.0 + margin
            && p.y > -20.0 - margin
            && p.y < 60.0 + margin
            && p.z < -30.0 + margin
        {
            return Some("between the mandibular rami, under the skull base");
        }
        let holes = [
            (v(0.0, -15.0, -52.0), 16.0),
            (v(24.0, 84.0, -72.0), 4.0),
            (v(-24.0, 84.0, -72.0), 4.0),
        ];
        if holes.iter().any(|(c, r)| (p - c).norm() < r + margin) {
            return Some("scan holes (foramen magnum, mental foramina)");
        }
        None
    }

    /// The muscle label (numbers of [`crate::mesh::labels::MUSCLES`]; 0 for
    /// none) at direction `u` from the origin and `depth` through the soft
    /// tissue (0 on the bone, 1 at the skin).
    pub fn muscle_at(&self, u: &V, depth: f64) -> i32 {
        let u = u.normalize();
        self.muscles
            .iter()
            .find(|m| {
                (m.depth.0..=m.depth.1).contains(&depth)
                    && m.segments
                        .iter()
                        .any(|&(a, b)| arc_distance(&u, &a, &b) < m.radius)
            })
            .map_or(0, |m| m.label)
    }

    /// Landmark names with their direction from the origin.
    pub fn landmark_directions(&self) -> impl Iterator<Item = (&'static str, V)> + '_ {
        self.landmarks.iter().map(|(n, p)| (*n, p.normalize()))
    }
}

/// A subject's dimensions at unit scale (mm), from its parameters.
struct Dims {
    sex: f64,
    fat: f64,
    /// Face height and prognathism offsets.
    dz: f64,
    dy: f64,
    /// Zygomatic body and gonion, x.
    zw: f64,
    gx: f64,
    chin_y: f64,
    chin_r: f64,
    orbit_r: f64,
    brow_r: f64,
    /// Cranial length, width, height.
    cl: f64,
    cw: f64,
    ch: f64,
    occiput: f64,
    nose: f64,
    nose_w: f64,
    lips: f64,
    cheeks: f64,
    sag: f64,
}

impl Dims {
    /// Modes: 0 cranial length, 1 cranial width, 2 vault height, 3 face
    /// height, 4 prognathism, 5 zygomatic width, 6 chin projection,
    /// 7 mandible width, 8 orbit size, 9 brow ridge, 10 nose projection,
    /// 11 nose width, 12 lips, 13 cheeks, 14 occiput.
    fn new(p: &SubjectParams) -> Self {
        let m = |k| p.mode(k);
        let sex = p.sex.clamp(0.0, 1.0);
        let fat = (p.bmi / 24.0).clamp(0.6, 1.7);
        let age = (p.age - 40.0).clamp(-25.0, 40.0);
        let dy = 2.5 * m(4);
        // Soft tissue (published ranges, e.g. De Greef et al. 2006): forehead
        // and nasion 5–7 mm, cheeks 15–25 mm, lips 11–14 mm, chin 10–12 mm.
        Dims {
            sex,
            fat,
            dz: 4.0 * m(3) + 3.0 * sex,
            dy,
            zw: 49.0 + 2.5 * m(5) + 1.5 * sex,
            gx: 46.0 + 3.0 * m(7) + 2.5 * sex,
            chin_y: 80.0 + dy + 3.0 * m(6) + 1.5 * sex,
            chin_r: 10.5 + 2.0 * sex,
            orbit_r: 17.0 + 1.0 * m(8),
            brow_r: 4.5 + 2.0 * sex + 0.8 * m(9),
            cl: 92.0 + 4.0 * m(0),
            cw: 70.0 + 3.0 * m(1),
            ch: 82.0 + 4.0 * m(2),
            occiput: m(14),
            nose: (18.0 + 3.5 * m(10) + 3.0 * sex).max(8.0),
            nose_w: (8.5 + 0.8 * m(11)).max(5.0),
            lips: (1.0 + 0.15 * m(12) - 0.004 * age).clamp(0.5, 1.6),
            cheeks: fat * (1.0 + 0.12 * m(13)),
            sag: 0.12 * age,
        }
    }
}

/// A point and its mirror image across the midsagittal plane.
fn sym(x: f64, y: f64, z: f64) -> [V; 2] {
    [v(x, y, z), v(-x, y, z)]
}

/// The bone's primitives (shape, blend radius of the smooth union).
fn bone(d: &Dims) -> Vec<(Shape, f64)> {
    let mut bone: Vec<(Shape, f64)> = vec![
        // Neurocranium and its base.
        (
            Shape::Ellipsoid {
                c: v(0.0, -8.0, 30.0),
                a: v(d.cw, d.cl, d.ch),
            },
            0.0,
        ),
        (
            Shape::Ellipsoid {
                c: v(0.0, -12.0 - 2.0 * d.occiput, -10.0),
                a: v(52.0, 64.0 + 3.0 * d.occiput, 42.0),
            },
            22.0,
        ),
        // Upper face plate (around the orbits) and maxilla.
        (
            Shape::Ellipsoid {
                c: v(0.0, 50.0 + d.dy * 0.5, 8.0),
                a: v(57.0, 39.0, 28.0),
            },
            14.0,
        ),
        (
            Shape::Ellipsoid {
                c: v(0.0, 48.0 + d.dy, -24.0 - d.dz * 0.4),
                a: v(38.0, 42.0, 30.0 + d.dz * 0.4),
            },
            14.0,
        ),
        // Dental arches.
        (
            Shape::Ellipsoid {
                c: v(0.0, 60.0 + d.dy, -55.0 - d.dz),
                a: v(33.0, 28.0, 13.0),
            },
            10.0,
        ),
        // Nasal bones.
        (
            Shape::Capsule {
                a: v(0.0, 84.0 + d.dy * 0.5, 20.0),
                b: v(0.0, 93.0 + d.dy, 0.0),
                r: 4.5,
            },
            5.0,
        ),
        // Brow ridge.
        (
            Shape::Capsule {
                a: v(-36.0, 80.0, 30.0),
                b: v(36.0, 80.0, 30.0),
                r: d.brow_r,
            },
            16.0,
        ),
        // Chin and the floor of the mouth between the mandible's sides.
        (
            Shape::Ball {
                c: v(0.0, d.chin_y, -78.0 - d.dz),
                r: d.chin_r,
            },
            10.0,
        ),
        (
            Shape::Ellipsoid {
                c: v(0.0, 32.0, -58.0 - d.dz),
                a: v(38.0, 44.0, 24.0),
            },
            16.0,
        ),
    ];
    for s in [-1.0, 1.0] {
        bone.extend(bilateral_bone(d, s));
    }
    bone
}

/// The bone of one side (`s` = 1 left, −1 right): zygomatic body and arch,
/// mandible body and ramus, mastoid.
fn bilateral_bone(d: &Dims, s: f64) -> Vec<(Shape, f64)> {
    let mut bone = Vec::with_capacity(5);
    bone.push((
        Shape::Ellipsoid {
            c: v(s * d.zw, 64.0 + d.dy, -8.0),
            a: v(10.0, 12.0, 13.0),
        },
        14.0,
    ));
    bone.push((
        Shape::Capsule {
            a: v(s * d.zw, 60.0 + d.dy, -10.0),
            b: v(s * (d.zw + 9.0), 12.0, -12.0),
            r: 6.0,
        },
        6.0,
    ));
    // Mandible: body from the chin to the gonial angle, ramus up to the condyle.
    let gonion = v(s * d.gx, 14.0, -74.0 - d.dz);
    bone.push((
        Shape::Capsule {
            a: v(s * 12.0, d.chin_y - 6.0, -76.0 - d.dz),
            b: gonion,
            r: 9.0 + d.sex,
        },
        8.0,
    ));
    bone.push((
        Shape::Capsule {
            a: gonion,
            b: v(s * (d.gx + 3.0), 2.0, -22.0),
            r: 8.0,
        },
        8.0,
    ));
    // Mastoid process.
    bone.push((
        Shape::Ball {
            c: v(s * 52.0, -14.0, -26.0),
            r: 11.0,
        },
        10.0,
    ));
    bone
}

/// What the bone loses: the nasal aperture and the orbits.
fn cuts(d: &Dims) -> Vec<(Shape, f64)> {
    let mut cuts = vec![(
        Shape::Ellipsoid {
            c: v(0.0, 99.0 + d.dy, -14.0 - d.dz * 0.2),
            a: v(10.5, 10.0, 15.0),
        },
        4.0,
    )];
    for c in sym(32.0, 88.0 + d.dy * 0.5, 12.0) {
        cuts.push((Shape::Ball { c, r: d.orbit_r }, 5.0));
    }
    cuts
}

/// The soft tissue's Gaussian bumps over the base thickness, and the
/// features added on top of the smoothed tissue (centre, σ, amplitude).
#[allow(clippy::type_complexity)]
fn soft_tissue(d: &Dims) -> (Vec<(V, f64, f64)>, Vec<(V, f64, f64)>) {
    let mut features = vec![
        (v(0.0, 100.0 + d.dy, -14.0), 0.9 * d.nose_w, 0.4 * d.nose),
        (v(0.0, 92.0 + d.dy, -40.0 - d.dz * 0.6), 6.0, 5.0 * d.lips),
        (v(0.0, 93.0 + d.dy, -54.0 - d.dz * 0.9), 5.0, 6.0 * d.lips),
    ];
    let mut tissue = vec![
        // Thin skin over the nasal bones (rhinion 2–4 mm).
        (v(0.0, 98.0 + d.dy * 0.8, 4.0), 8.0, -3.5),
        // The nasal aperture is filled by the cartilage of the d.nose.
        (v(0.0, 96.0 + d.dy, -14.0 - d.dz * 0.2), 8.0, 4.0),
        (v(0.0, 92.0 + d.dy, -47.0 - d.dz * 0.7), 12.0, 6.0),
        (v(0.0, d.chin_y + 8.0, -80.0 - d.dz), 10.0, 7.5 * d.fat),
        (
            v(0.0, d.chin_y - 6.0, -96.0 - d.dz),
            12.0,
            3.0 + 1.5 * d.fat,
        ),
        (v(0.0, 25.0, -85.0 - d.dz), 20.0, 6.0 * d.fat),
        (v(0.0, -60.0, -55.0), 25.0, 8.0 * d.fat),
    ];
    for s in [-1.0, 1.0] {
        features.push((v(s * 32.0, 80.0 + d.dy * 0.5, 12.0), 6.0, -3.0));
        tissue.push((
            v(s * 46.0, 60.0 + d.dy, -40.0 - d.sag),
            15.0,
            15.0 * d.cheeks,
        ));
        features.push((v(s * 15.0, 95.0 + d.dy, -17.0), 5.0, 6.0 * d.nose / 18.0));
        tissue.push((v(s * 64.0, 30.0, 12.0), 15.0, 4.0));
        // The gonial angle's pad (gonion 8–18 mm).
        tissue.push((v(s * d.gx, 12.0, -80.0 - d.dz), 10.0, 3.5 * d.fat.sqrt()));
        // Masseter over the gonial angle.
        tissue.push((
            v(s * (d.gx + 4.0), 20.0, -66.0 - d.dz),
            12.0,
            8.0 * d.fat.sqrt(),
        ));
    }
    (tissue, features)
}

/// The landmarks' directions (points along their rays from the origin).
fn landmarks(d: &Dims) -> Vec<(&'static str, V)> {
    vec![
        ("vertex", v(0.0, -5.0, 115.0)),
        ("glabella", v(0.0, 88.0, 34.0)),
        ("nasion", v(0.0, 88.0, 20.0)),
        ("rhinion", v(0.0, 98.0, 2.0)),
        ("subspinale", v(0.0, 90.0, -34.0)),
        ("prosthion", v(0.0, 90.0, -46.0)),
        ("pogonion", v(0.0, 92.0, -80.0)),
        ("menton", v(0.0, 74.0, -94.0)),
        ("gonion_l", v(50.0, 12.0, -80.0)),
        ("gonion_r", v(-50.0, 12.0, -80.0)),
        ("zygion_l", v(64.0, 42.0, -10.0)),
        ("zygion_r", v(-64.0, 42.0, -10.0)),
        ("orbitale_l", v(32.0, 88.0, -7.0)),
        ("orbitale_r", v(-32.0, 88.0, -7.0)),
        ("frontotemporale_l", v(45.0, 68.0, 50.0)),
        ("frontotemporale_r", v(-45.0, 68.0, 50.0)),
        ("opisthocranion", v(0.0, -100.0, 30.0)),
        ("euryon_l", v(70.0, -10.0, 40.0)),
        ("euryon_r", v(-70.0, -10.0, 40.0)),
        ("mid_philtrum", v(0.0, 92.0, -40.0)),
        // Soft-tissue profile points of orthognathic planning (their
        // bone counterparts along the same rays: ANS region, upper and
        // lower incisors), at the d.nose's base and the d.lips' bumps.
        ("subnasale", v(0.0, 94.0, -25.0 - 0.2 * d.dz)),
        ("labrale_superius", v(0.0, 92.0, -40.0 - 0.6 * d.dz)),
        ("labrale_inferius", v(0.0, 93.0, -54.0 - 0.9 * d.dz)),
    ]
}

/// A muscle of the phantom: the directions within `radius` (radians) of any
/// of its arcs (great-circle arcs between the directions of their two ends,
/// its origin and insertion), at depths through the tissue in `depth`.
struct Muscle {
    label: i32,
    segments: Vec<(V, V)>,
    radius: f64,
    depth: (f64, f64),
}

/// The angle between direction `u` and the great-circle arc from `a` to `b`
/// (all unit after normalising `a`, `b`).
fn arc_distance(u: &V, a: &V, b: &V) -> f64 {
    let (a, b) = (a.normalize(), b.normalize());
    let angle = |x: &V, y: &V| x.dot(y).clamp(-1.0, 1.0).acos();
    let n = a.cross(&b);
    if n.norm() < 1e-12 {
        return angle(u, &a);
    }
    let n = n.normalize();
    // The foot of u on the arc's great circle, and whether it lies between a and b.
    let foot = u - n * u.dot(&n);
    let inside = a.cross(&foot).dot(&n) >= 0.0 && foot.cross(&b).dot(&n) >= 0.0;
    if inside && foot.norm() > 1e-12 {
        u.dot(&n).clamp(-1.0, 1.0).asin().abs()
    } else {
        angle(u, &a).min(angle(u, &b))
    }
}

/// The muscles, placed between the bony and soft-tissue points they run
/// between (unit scale, x to the subject's left), both sides (Standring,
/// Gray's Anatomy, ch. 29): the masseter from the zygomatic arch to the
/// mandible's angle, on the bone; zygomaticus major from the zygomatic body
/// to the corner of the mouth, mid-depth; the buccinator from the molar
/// alveoli to the corner of the mouth, deep in the cheek; orbicularis oris
/// in both lips, under the skin; the mentalis from the incisive fossa down
/// the chin, on the bone. The mouth follows the face height as the lip
/// landmarks do.
fn muscles(d: &Dims) -> Vec<Muscle> {
    let both = |a: [f64; 3], b: [f64; 3]| {
        vec![
            (v(a[0], a[1], a[2]), v(b[0], b[1], b[2])),
            (v(-a[0], a[1], a[2]), v(-b[0], b[1], b[2])),
        ]
    };
    let (upper, lower, corner) = (-42.0 - 0.6 * d.dz, -55.0 - 0.9 * d.dz, -48.0 - 0.75 * d.dz);
    let deg = |x: f64| x.to_radians();
    vec![
        Muscle {
            label: 1,
            segments: both([56.0, 40.0, -20.0], [48.0, 16.0, -72.0]),
            radius: deg(8.0),
            depth: (0.0, 0.6),
        },
        Muscle {
            label: 2,
            segments: both([46.0, 70.0, -18.0], [26.0, 86.0, corner]),
            radius: deg(3.5),
            depth: (0.3, 0.8),
        },
        Muscle {
            label: 3,
            segments: both([42.0, 58.0, corner], [26.0, 84.0, corner]),
            radius: deg(4.5),
            depth: (0.0, 0.45),
        },
        Muscle {
            label: 4,
            segments: vec![
                (v(-24.0, 88.0, upper), v(24.0, 88.0, upper)),
                (v(-24.0, 88.0, lower), v(24.0, 88.0, lower)),
            ],
            radius: deg(4.0),
            depth: (0.35, 1.0),
        },
        Muscle {
            label: 5,
            segments: both([7.0, 92.0, -62.0 - d.dz], [4.0, 90.0, -78.0 - d.dz]),
            radius: deg(4.0),
            depth: (0.0, 0.6),
        },
    ]
}

/// The neck cut (unit normal n, offset): a plane from under the menton to
/// the back of the skull base.
fn neck(d: &Dims) -> (V, f64) {
    let (front, back) = (v(0.0, 74.0, -100.0 - d.dz), v(0.0, -80.0, -45.0));
    let t = back - front;
    let n = v(0.0, -t.z, t.y).normalize();
    let n = if n.z < 0.0 { -n } else { n };
    (n, n.dot(&front))
}
