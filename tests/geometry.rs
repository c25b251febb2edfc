//! Geometry queries against brute force and analytic answers.
use masque::geometry::banded::Band;
use masque::geometry::triangle::{closest_point_on_triangle, segment_triangle};
use masque::geometry::{
    surface_distances, Domain, Grid, SignMethod, SignedDistance, TriangleIndex,
};
use masque::mesh::{generate, TriMesh};
use masque::rng::SplitMix;
use nalgebra::{Point3, Vector3};
use std::path::Path;

fn sphere(r: f64, c: Point3<f64>, level: usize) -> TriMesh {
    let mut s = generate::icosphere(level);
    for p in &mut s.vertices {
        *p = c + p.coords * r;
    }
    s
}

fn brute_closest(m: &TriMesh, p: &Point3<f64>) -> f64 {
    (0..m.triangles.len())
        .filter(|&t| m.face_normal_area2(t).norm() > 0.0)
        .map(|t| {
            let [a, b, c] = m.triangle(t);
            (closest_point_on_triangle(p, &a, &b, &c).0 - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

fn random_points(n: usize, lo: Point3<f64>, hi: Point3<f64>, seed: u64) -> Vec<Point3<f64>> {
    let mut r = SplitMix(seed);
    (0..n)
        .map(|_| {
            Point3::new(
                lo.x + (hi.x - lo.x) * r.next_f64(),
                lo.y + (hi.y - lo.y) * r.next_f64(),
                lo.z + (hi.z - lo.z) * r.next_f64(),
            )
        })
        .collect()
}

#[test]
fn closest_point_and_sign_match_brute_force_on_a_sphere() {
    let s = sphere(10.0, Point3::new(1.0, 2.0, 3.0), 3);
    let idx = TriangleIndex::new(&s).unwrap();
    let sd_w = SignedDistance::new(&s, SignMethod::WindingNumber).unwrap();
    let sd_p = SignedDistance::new(&s, SignMethod::Pseudonormal).unwrap();
    for p in random_points(
        2000,
        Point3::new(-15.0, -15.0, -15.0),
        Point3::new(17.0, 19.0, 21.0),
        1,
    ) {
        let d = idx.closest_point(&p).distance;
        assert!((d - brute_closest(&s, &p)).abs() <= 1e-12 * (1.0 + d));
        let inside = (p - Point3::new(1.0, 2.0, 3.0)).norm() < 10.0;
        let margin = d > 1e-6;
        if margin {
            // Exact polyhedral inside/outside: compare the two sign methods.
            assert_eq!(sd_w.distance(&p) < 0.0, sd_p.distance(&p) < 0.0, "{p:?}");
            // Far from the facets, the polyhedron and the sphere agree.
            if ((p - Point3::new(1.0, 2.0, 3.0)).norm() - 10.0).abs() > 0.2 {
                assert_eq!(sd_p.distance(&p) < 0.0, inside);
            }
        }
    }
}

/// A blob (not a sphere: distances vary), its index, and 3000 points around
/// and inside it.
fn blob_and_points(seed: u64) -> (TriMesh, TriangleIndex, Vec<Point3<f64>>) {
    let s = blob(3);
    let idx = TriangleIndex::new(&s).unwrap();
    let pts = random_points(
        3000,
        Point3::new(-14.0, -14.0, -14.0),
        Point3::new(14.0, 14.0, 14.0),
        seed,
    );
    (s, idx, pts)
}

#[test]
fn any_within_and_the_farthest_distance_equal_brute_force() {
    let (s, idx, pts) = blob_and_points(7);
    let d: Vec<f64> = pts.iter().map(|p| brute_closest(&s, p)).collect();
    for (p, &dp) in pts.iter().zip(&d) {
        // Just inside and just outside the ball of the exact distance.
        assert!(idx.any_within(p, dp * (1.0 + 1e-9) + 1e-12), "{p:?}");
        assert!(!idx.any_within(p, dp * (1.0 - 1e-6)), "{p:?}");
    }
    // Also points on a sphere about the blob: their distances vary
    // smoothly, so many come within a hair of the maximum.
    let ring = sphere(20.0, Point3::origin(), 4).vertices;
    for pts in [pts, ring] {
        let want = pts.iter().map(|p| brute_closest(&s, p)).fold(0.0, f64::max);
        let got = idx.farthest_distance(&pts);
        assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
        // The maximum is found wherever it lies in the list (chunks of 1024).
        let mut rev = pts.clone();
        rev.reverse();
        assert_eq!(idx.farthest_distance(&rev).to_bits(), got.to_bits());
    }
}

#[test]
fn winding_number_is_robust_and_matches_exact_sum() {
    let s = sphere(1.0, Point3::origin(), 3);
    let idx = TriangleIndex::new(&s).unwrap();
    for p in random_points(
        500,
        Point3::new(-2.0, -2.0, -2.0),
        Point3::new(2.0, 2.0, 2.0),
        2,
    ) {
        let w = idx.winding_number(&p);
        let we = idx.winding_number_exact(&p);
        assert!((w - we).abs() < 0.05, "{p:?}: fast {w} exact {we}");
        let r = p.coords.norm();
        if (r - 1.0).abs() > 0.05 {
            assert!(
                (we - if r < 1.0 { 1.0 } else { 0.0 }).abs() < 1e-9,
                "{p:?}: {we}"
            );
        }
    }
    // A sphere with a hole still classifies points well away from the hole.
    let mut holed = s.clone();
    let drop: Vec<usize> = (0..holed.triangles.len())
        .filter(|&t| holed.triangle(t)[0].z > 0.9)
        .collect();
    for &t in drop.iter().rev() {
        holed.triangles.remove(t);
    }
    let h = TriangleIndex::new(&holed).unwrap();
    assert!(h.winding_number(&Point3::new(0.0, 0.0, -0.5)) > 0.5);
    assert!(h.winding_number(&Point3::new(0.0, 0.0, -1.5)) < 0.5);
}

#[test]
fn segment_hits_are_exact_and_ordered() {
    let s = sphere(2.0, Point3::origin(), 2);
    let idx = TriangleIndex::new(&s).unwrap();
    let a = Point3::new(-5.0, 0.1, 0.2);
    let b = Point3::new(5.0, 0.1, 0.2);
    let hits = idx.segment_hits(&a, &b);
    assert_eq!(hits.len(), 2);
    assert!(hits[0].t < hits[1].t);
    let brute: Vec<f64> = (0..s.triangles.len())
        .filter_map(|t| {
            let [p, q, r] = s.triangle(t);
            segment_triangle(&a, &(b - a), 1.0, &p, &q, &r)
        })
        .collect();
    assert_eq!(brute.len(), 2);
    let first = idx.first_hit(&a, &b).unwrap();
    assert_eq!(first, hits[0]);
    assert!((first.point.x + 2.0).abs() < 0.05);
    // A segment that stops short of the surface hits nothing.
    assert!(idx.first_hit(&a, &Point3::new(-3.0, 0.1, 0.2)).is_none());
    let ray = idx
        .ray_first_hit(&Point3::origin(), &Vector3::new(0.0, 0.0, 1.0), 10.0)
        .unwrap();
    assert!((ray.t - ray.point.z).abs() < 1e-12 && ray.t > 1.9 && ray.t <= 2.0);
}

#[test]
fn box_distances_are_analytic() {
    let m = generate::box_tets(Point3::origin(), Point3::new(2.0, 4.0, 6.0), [1, 2, 3]);
    let b = masque::mesh::topology::extract_boundary(&m).surface;
    let sd = SignedDistance::new(&b, SignMethod::Pseudonormal).unwrap();
    let exact = |p: &Point3<f64>| {
        let q = Vector3::new(
            (p.x - 1.0).abs() - 1.0,
            (p.y - 2.0).abs() - 2.0,
            (p.z - 3.0).abs() - 3.0,
        );
        let outside = q.map(|x| x.max(0.0)).norm();
        outside + q.x.max(q.y).max(q.z).min(0.0)
    };
    for p in random_points(
        3000,
        Point3::new(-3.0, -3.0, -3.0),
        Point3::new(5.0, 7.0, 9.0),
        3,
    ) {
        let d = sd.distance(&p);
        assert!((d - exact(&p)).abs() < 1e-12, "{p:?}: {d} vs {}", exact(&p));
    }
}

#[test]
fn discrepancy_between_concentric_spheres_is_the_radius_gap() {
    // Exact distance from a point on a polyhedral sphere of radius a to a fine one of radius b.
    let a = sphere(5.0, Point3::origin(), 4);
    let b = sphere(7.0, Point3::origin(), 5);
    let d = surface_distances(&a, &b, 0.5).unwrap();
    eprintln!("{d:?}");
    // Faceting: vertices lie on the spheres, facet centres up to r(1 − cos θ) inside.
    assert!((d.a_to_b.discrepancy - 2.0).abs() < 0.02, "{d:?}");
    assert!((d.b_to_a.discrepancy - 2.0).abs() < 0.02, "{d:?}");
    assert!(d.hausdorff >= 2.0 - 1e-9 && d.hausdorff < 2.05, "{d:?}");
    // D alone (what a leave-one-out reads) is the same number, to the bit.
    let ib = TriangleIndex::new(&b).unwrap();
    let alone = masque::geometry::distance::discrepancy(&a, &ib, 0.5);
    assert_eq!(alone.to_bits(), d.a_to_b.discrepancy.to_bits());
    // Identical surfaces: zero.
    let z = surface_distances(&a, &a, 0.5).unwrap();
    assert!(z.hausdorff < 1e-12 && z.a_to_b.discrepancy < 1e-12);
}

#[test]
fn grid_interpolates_value_and_gradient() {
    let s = sphere(3.0, Point3::origin(), 4);
    let sd = SignedDistance::new(&s, SignMethod::Pseudonormal).unwrap();
    let (lo, hi) = s.bounds().unwrap();
    let g = Grid::sample(|p| sd.distance(p), &lo, &hi, 0.25, 1.0).unwrap();
    assert_eq!(
        g.dims,
        [0, 1, 2].map(|k| ((hi[k] - lo[k] + 2.0) / 0.25).ceil() as usize + 1)
    );
    // Near the surface, |∇d| ≈ 1 and d ≈ |x| − 3.
    for p in random_points(
        200,
        Point3::new(-3.5, -3.5, -3.5),
        Point3::new(3.5, 3.5, 3.5),
        4,
    ) {
        let r = p.coords.norm();
        if (r - 3.0).abs() < 0.5 && r > 1.0 {
            let (v, gr) = g.interpolate(&p);
            assert!((v - (r - 3.0)).abs() < 0.05, "{p:?}: {v} vs {}", r - 3.0);
            assert!((gr.norm() - 1.0).abs() < 0.1, "{gr:?}");
            assert!(gr.normalize().dot(&(p.coords / r)) > 0.98);
        }
    }
    // A linear field is reproduced exactly, with its gradient.
    let lin = Grid::sample(|p| 2.0 * p.x - p.y + 0.5 * p.z + 1.0, &lo, &hi, 0.5, 0.0).unwrap();
    let (v, gr) = lin.interpolate(&Point3::new(0.3, -1.1, 2.2));
    assert!((v - (0.6 + 1.1 + 1.1 + 1.0)).abs() < 1e-12);
    assert!((gr - Vector3::new(2.0, -1.0, 0.5)).norm() < 1e-12);
}

/// The signed distance to a sphere of radius 10 that counts its
/// evaluations, and the sphere's bounds.
struct CountedSphere {
    sd: SignedDistance,
    lo: Point3<f64>,
    hi: Point3<f64>,
    count: std::sync::atomic::AtomicUsize,
}

impl CountedSphere {
    fn new() -> Self {
        let s = sphere(10.0, Point3::origin(), 4);
        let (lo, hi) = s.bounds().unwrap();
        CountedSphere {
            sd: SignedDistance::new(&s, SignMethod::Pseudonormal).unwrap(),
            lo,
            hi,
            count: Default::default(),
        }
    }

    fn distance(&self, p: &Point3<f64>) -> f64 {
        self.count
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.sd.distance(p)
    }

    /// Evaluations since the last call.
    fn take(&self) -> usize {
        self.count.swap(0, std::sync::atomic::Ordering::Relaxed)
    }
}

/// The banded grid (geometry::banded) holds the dense grid's bits at every
/// node within the band, the interpolant of exact values elsewhere (close
/// to d far from the surfaces), and evaluates d at far fewer nodes.
#[test]
fn a_banded_grid_is_exact_in_its_band_and_cheaper() {
    let s = CountedSphere::new();
    let (lo, hi) = (s.lo, s.hi);
    let f = |p: &Point3<f64>| s.distance(p);
    let dense = Grid::sample(&f, &lo, &hi, 0.5, 12.0).unwrap();
    let n_dense = s.take();
    let band = 2.0;
    let banded = Grid::sample_banded(&f, &lo, &hi, 0.5, 12.0, &Band::uniform(band)).unwrap();
    let n_banded = s.take();
    assert_eq!((banded.dims, banded.origin), (dense.dims, dense.origin));
    let (mut in_band, mut worst_far) = (0, 0.0f64);
    for (a, b) in dense.values.iter().zip(&banded.values) {
        if a.abs() <= band {
            assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b} in the band");
            in_band += 1;
        } else {
            // A convex combination of corners all beyond the band: beyond
            // it too, on the same side (what a truncation at −band reads).
            assert!(b.abs() > band && a.signum() == b.signum(), "{a} vs {b}");
            if *a > 0.0 {
                worst_far = worst_far.max((a - b).abs() / a);
            }
        }
    }
    assert!(in_band > 10_000, "{in_band}");
    eprintln!("{n_banded} exact of {n_dense}, worst outside {worst_far:.2e}");
    // Outside the sphere d is smooth (no medial axis): the interpolant is
    // within 5 % of it. (Inside, across the centre, it is not.)
    assert!(
        worst_far < 0.05,
        "worst relative error outside the band {worst_far}"
    );
    assert_eq!(n_dense, dense.values.len());
    assert!(
        n_banded * 3 < n_dense,
        "{n_banded} exact evaluations of {n_dense}"
    );
    // An infinite band is the dense grid.
    let all = Grid::sample_banded(&f, &lo, &hi, 0.5, 12.0, &Band::uniform(f64::INFINITY)).unwrap();
    assert_eq!(all.values, dense.values);
}

/// A checked one-sided band: exact from −inside to outside (the dense
/// grid's bits), every other node beyond the band on its own side, and
/// fewer evaluations than the unchecked band of the same widths (no far
/// cells held back for their interpolants' accuracy).
#[test]
fn a_checked_band_is_exact_on_its_two_sides_and_cheaper() {
    let s = CountedSphere::new();
    let (lo, hi) = (s.lo, s.hi);
    let f = |p: &Point3<f64>| s.distance(p);
    let dense = Grid::sample(&f, &lo, &hi, 0.5, 12.0).unwrap();
    let (inside, outside) = (2.0, 0.9);
    let mut runs = vec![];
    for checked in [false, true] {
        s.take();
        let band = Band {
            inside,
            outside,
            checked,
            ..Band::default()
        };
        let g = Grid::sample_banded(&f, &lo, &hi, 0.5, 12.0, &band).unwrap();
        for (a, b) in dense.values.iter().zip(&g.values) {
            if (-inside..=outside).contains(a) {
                assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b} in the band");
            } else {
                assert!(*b > outside || *b < -inside, "{a} vs {b}");
                assert_eq!(a.signum(), b.signum(), "{a} vs {b}");
            }
        }
        runs.push(s.take());
    }
    assert!(runs[1] * 2 < runs[0], "{runs:?} evaluations");
}

#[test]
fn mask_domain_is_inside_face_and_outside_skull() {
    let face =
        SignedDistance::new(&sphere(10.0, Point3::origin(), 3), SignMethod::Pseudonormal).unwrap();
    let skull =
        SignedDistance::new(&sphere(6.0, Point3::origin(), 3), SignMethod::Pseudonormal).unwrap();
    let mask = Domain::between(face, skull).unwrap();
    assert!(mask.distance(&Point3::new(8.0, 0.0, 0.0)) < 0.0);
    assert!(mask.distance(&Point3::new(0.0, 0.0, 0.0)) > 0.0); // inside the skull: not tissue
    assert!(mask.distance(&Point3::new(0.0, 12.0, 0.0)) > 0.0);
    // Not nested: refused.
    let a =
        SignedDistance::new(&sphere(5.0, Point3::origin(), 2), SignMethod::WindingNumber).unwrap();
    let b = SignedDistance::new(
        &sphere(5.0, Point3::new(8.0, 0.0, 0.0), 2),
        SignMethod::WindingNumber,
    )
    .unwrap();
    let e = Domain::between(a, b).err().unwrap();
    assert!(e.to_string().contains("not nested"));
}

#[test]
fn bad_surfaces_are_refused_and_degenerate_triangles_ignored() {
    assert!(TriangleIndex::new(&TriMesh::default()).is_err());
    let mut s = sphere(1.0, Point3::origin(), 1);
    s.vertices[0].x = f64::NAN;
    assert!(TriangleIndex::new(&s)
        .unwrap_err()
        .to_string()
        .contains("non-finite"));
    // Degenerate triangles are left out; queries are unchanged.
    let mut s = sphere(1.0, Point3::origin(), 2);
    let n = s.vertices.len();
    s.triangles.push([0, 0, 1]);
    s.triangles.push([0, 1, n - 1]);
    s.vertices.push(s.vertices[0]);
    let last = s.triangles.len() - 1;
    s.triangles[last] = [0, n, 1]; // zero area: vertex n duplicates vertex 0
    let idx = TriangleIndex::new(&s).unwrap();
    assert_eq!(idx.degenerate, 2);
    let p = Point3::new(0.3, 0.2, 2.0);
    assert!((idx.closest_point(&p).distance - brute_closest(&s, &p)).abs() < 1e-12);
    // A grid too large for memory is refused with its size.
    let e = Grid::dims_for(&Point3::origin(), &Point3::new(1e4, 1e4, 1e4), 0.01, 0.0).unwrap_err();
    assert!(e.to_string().contains("GiB"), "{e}");
}

/// `../shared/realdata` (relative to the project root): real surfaces kept
/// beside the project, absent on a user's fresh machine.
fn realdata_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/realdata")
}

/// Says which real-data files a test could not check, on the terminal (a
/// direct write to stderr is not captured by the test harness, unlike
/// `eprintln!`), and fails when `CI` is set while `../shared` is there: a
/// missing file there is a broken setup, not a fresh machine.
fn report_missing_realdata(test: &str, missing: &[&str]) {
    use std::io::Write;
    if missing.is_empty() {
        return;
    }
    let dir = realdata_dir();
    let shared = dir.parent().is_some_and(|p| p.is_dir());
    let why = if shared {
        format!("not in {}", dir.display())
    } else {
        format!("{} is absent", dir.parent().unwrap().display())
    };
    let _ = writeln!(
        std::io::stderr(),
        "{test}: skipped {} of the real-data files ({why}): {}",
        missing.len(),
        missing.join(", ")
    );
    assert!(
        !(shared && std::env::var_os("CI").is_some()),
        "{test}: CI is set and ../shared exists, but {} is missing",
        missing.join(", ")
    );
}

#[test]
fn closest_point_and_signed_distance_equal_brute_force_on_real_surfaces() {
    use rayon::prelude::*;
    let mut missing = Vec::new();
    for (name, method) in [
        ("mne_sample_outer_skin.stl", SignMethod::Pseudonormal),
        ("mne_sample_outer_skull.stl", SignMethod::Pseudonormal),
        ("skull_scan_defective.stl", SignMethod::WindingNumber),
    ] {
        let path = realdata_dir().join(name);
        if !path.exists() {
            missing.push(name);
            continue;
        }
        let t0 = std::time::Instant::now();
        let mut m = masque::io::read_surface(&path).unwrap();
        masque::mesh::topology::merge_duplicate_vertices(&mut m, 0.0);
        let idx = TriangleIndex::new(&m).unwrap();
        let sd = SignedDistance::new(&m, method).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        let ext = hi - lo;
        // The brute force costs points × triangles: about 5·10⁷ closest-point
        // tests per file (10⁴ points on the MNE surfaces, 10³ on the scan).
        let n_points = (50_000_000 / m.triangles.len()).clamp(1000, 10_000);
        let pts = random_points(n_points, lo - ext * 0.2, hi + ext * 0.2, 5);
        let bad: Vec<String> = pts
            .par_iter()
            .filter_map(|p| {
                let b = brute_closest(&m, p);
                let d = idx.closest_point(p).distance;
                if (d - b).abs() > 1e-12 * ext.norm() {
                    return Some(format!("{p:?}: closest {d} vs brute force {b}"));
                }
                // Brute-force sign: the exact winding number summed over every triangle.
                let w = idx.winding_number_exact(p);
                if (w - 0.5).abs() < 0.05 {
                    return None; // on the fence of an open surface: no reference sign
                }
                let exact = if w > 0.5 { -b } else { b };
                let s = sd.distance(p);
                ((s - exact).abs() > 1e-12 * ext.norm())
                    .then(|| format!("{p:?}: signed {s} vs brute force {exact} (w = {w})"))
            })
            .collect();
        assert!(
            bad.is_empty(),
            "{name}: {} of {n_points} differ, e.g. {}",
            bad.len(),
            bad[0]
        );
        println!(
            "{name}: {n_points} points, {} triangles, {:.2} s",
            m.triangles.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    report_missing_realdata(
        "closest_point_and_signed_distance_equal_brute_force_on_real_surfaces",
        &missing,
    );
}

/// A bounded closest-point query is the unbounded one when the surface lies
/// within its radius (same triangle, same bits) and None when it does not.
#[test]
fn a_bounded_closest_point_is_the_closest_point_or_none() {
    let (_, idx, pts) = blob_and_points(11);
    let (mut found, mut missed) = (0, 0);
    for (k, p) in pts.iter().enumerate() {
        let c = idx.closest_point(p);
        // Radii about the exact distance: at it, a little above and below.
        let r = c.distance * [1.0, 1.0 + 1e-12, 1.5, 1.0 - 1e-6, 0.5][k % 5];
        match idx.closest_point_within(p, r) {
            Some(b) => {
                assert!(r >= c.distance, "{p:?}: found beyond {r}");
                assert_eq!(
                    (b.triangle, b.distance.to_bits()),
                    (c.triangle, c.distance.to_bits())
                );
                found += 1;
            }
            None => {
                assert!(r < c.distance, "{p:?}: missed within {r} ≥ {}", c.distance);
                missed += 1;
            }
        }
    }
    assert!(
        found > 1500 && missed > 1000,
        "{found} found, {missed} missed"
    );
}

/// The mask domain's distance from one index of both closed surfaces is
/// max(d_outer, −d_inner) bit for bit, at points everywhere (inside the
/// inner surface, between, outside), with the surfaces off-centre; with
/// winding-number signs (two queries) too.
#[test]
fn a_mask_domain_is_the_max_of_its_two_signed_distances() {
    let outer_mesh = blob(3);
    let inner_mesh = sphere(5.0, Point3::new(1.5, -0.5, 0.3), 3);
    let pts = random_points(
        4000,
        Point3::new(-16.0, -14.0, -12.0),
        Point3::new(16.0, 14.0, 12.0),
        5,
    );
    for method in [SignMethod::Pseudonormal, SignMethod::WindingNumber] {
        let sd = |m: &TriMesh| SignedDistance::new(m, method).unwrap();
        let (o, i) = (sd(&outer_mesh), sd(&inner_mesh));
        let mask = Domain::between(sd(&outer_mesh), sd(&inner_mesh)).unwrap();
        let mut sides = [0; 3];
        for p in &pts {
            let (dout, din) = (o.distance(p), i.distance(p));
            let want = dout.max(-din);
            assert_eq!(
                mask.distance(p).to_bits(),
                want.to_bits(),
                "{method:?} {p:?}"
            );
            sides[if din < 0.0 {
                0
            } else if dout < 0.0 {
                1
            } else {
                2
            }] += 1;
        }
        assert!(sides.iter().all(|&n| n > 50), "{sides:?}");
    }
}

/// An asymmetric closed blob (no symmetry for the alignment to confuse).
fn blob(level: usize) -> TriMesh {
    let mut s = generate::icosphere(level);
    for p in &mut s.vertices {
        let u = p.coords;
        let r =
            10.0 * (1.0 + 0.25 * u.x + 0.15 * u.x * u.y + 0.2 * u.z * u.z - 0.1 * u.y * u.z * u.x);
        *p = Point3::from(Vector3::new(1.3 * u.x, 0.9 * u.y, 0.7 * u.z) * r);
    }
    s
}

#[test]
fn icp_recovers_a_known_rigid_and_similarity_transform() {
    use masque::geometry::icp::{align, IcpOptions};
    let fixed = blob(4);
    let rot = nalgebra::Rotation3::from_euler_angles(0.4, -0.3, 0.8).into_inner();
    let t = Vector3::new(5.0, -3.0, 12.0);
    for (scale, s) in [(false, 1.0), (true, 1.3)] {
        // moving = inverse transform of fixed, so aligning it back must give (s, rot, t).
        let mut moving = fixed.clone();
        for p in &mut moving.vertices {
            *p = Point3::from(rot.transpose() * (p.coords - t) / s);
        }
        let r = align(
            &moving,
            &fixed,
            IcpOptions {
                scale,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(r.rms_initial > 1.0);
        assert!(r.rms_final < 1e-6, "{r:?}");
        let m = r.transform.matrix();
        assert!((m - rot).norm() < 1e-6, "{r:?}");
        assert!(
            (Vector3::from(r.transform.translation) - t).norm() < 1e-5,
            "{r:?}"
        );
        assert!((r.transform.scale - s).abs() < 1e-7, "{r:?}");
    }
}

#[test]
fn icp_aligns_a_partial_surface_from_a_rough_start() {
    use masque::geometry::icp::{align, IcpOptions};
    let fixed = blob(4);
    // The moving surface is only part of the fixed one (its vertices with y > −2),
    // so principal axes do not match and ICP has to converge by itself.
    let rot = nalgebra::Rotation3::from_euler_angles(0.15, -0.1, 0.2).into_inner();
    let t = Vector3::new(1.5, -1.0, 2.0);
    let keep: Vec<usize> = (0..fixed.vertices.len())
        .filter(|&i| fixed.vertices[i].y > -2.0)
        .collect();
    let moving = TriMesh::new(
        keep.iter()
            .map(|&i| Point3::from(rot.transpose() * (fixed.vertices[i].coords - t)))
            .collect(),
        vec![],
    );
    let r = align(&moving, &fixed, IcpOptions::default()).unwrap();
    assert!(r.rms_initial > 0.5, "{r:?}");
    assert!(r.rms_final < 1e-6, "{r:?}");
    assert!((r.transform.matrix() - rot).norm() < 1e-5, "{r:?}");
}

#[test]
fn batch_queries_in_morton_order_equal_single_queries() {
    let s = blob(3);
    let dom = Domain::inside(SignedDistance::new(&s, SignMethod::Pseudonormal).unwrap());
    let pts = random_points(
        5000,
        Point3::new(-20.0, -20.0, -20.0),
        Point3::new(20.0, 20.0, 20.0),
        9,
    );
    let batch = dom.distances(&pts);
    for (p, d) in pts.iter().zip(&batch) {
        assert_eq!(d.to_bits(), dom.distance(p).to_bits());
    }
    let mut order = masque::geometry::sdf::morton_order(&pts);
    order.sort_unstable();
    assert_eq!(order, (0..pts.len()).collect::<Vec<_>>());
}

/// Align `shape` moved by a similarity of scale `s` (a 20° turn, a shift of
/// a third of its size) back onto itself, and `shape` onto the moved one:
/// the scale within 1e-6 relative and the rotation within 0.1° both ways.
fn check_unknown_units(name: &str, shape: &TriMesh, s: f64) {
    use masque::geometry::icp::{align, IcpOptions};
    let rot = nalgebra::Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(0.3, -1.0, 0.4)),
        20f64.to_radians(),
    );
    let (lo, hi) = shape.bounds().unwrap();
    let shift = (hi - lo) * (s / 3.0);
    let mut moved = shape.clone();
    for p in &mut moved.vertices {
        *p = Point3::from(rot * p.coords * s + shift);
    }
    let opts = IcpOptions {
        scale: true,
        ..Default::default()
    };
    for (moving, fixed, scale, r_true) in [
        (&moved, shape, 1.0 / s, rot.inverse()),
        (shape, &moved, s, rot),
    ] {
        let r = align(moving, fixed, opts).unwrap();
        // The angle of R·R_true⁻¹ from its trace, clamped: an exact answer's
        // trace can round past 3 (acos of 1 + 1e-16 is NaN).
        let off = r.transform.matrix() * r_true.inverse().matrix();
        let angle = ((off.trace() - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        let rel = (r.transform.scale / scale - 1.0).abs();
        assert!(
            rel < 1e-6 && angle < 0.1,
            "{name} at scale {s}: scale {} (expected {scale}, relative error {rel:.1e}), rotation off by {angle:.3}°",
            r.transform.scale
        );
        assert!(
            r.rms_final <= r.rms_initial,
            "{name}: worse than the identity"
        );
        assert!(r.relative_rms() < 1e-6, "{name}: {}", r.relative_rms());
    }
}

/// Scans come in unknown units (mm, inches, metres): a skull 1000× larger
/// than the one it is aligned to collapsed to scale 1e-6 when the initial
/// scale came from area-weighted sums (it scaled as s⁴).
#[test]
fn similarity_icp_finds_unknown_units_both_ways() {
    let params = masque::phantom::subject_params(1, 1);
    let opts = masque::phantom::GenOptions {
        level: 3,
        layers: 2,
    };
    let skull = masque::phantom::generate_subject(&params[0], opts, 1).skull;
    let mut missing = Vec::new();
    let real = realdata_dir().join("mne_sample_outer_skull.stl");
    let mne = real
        .exists()
        .then(|| masque::io::read_surface(&real).unwrap());
    if mne.is_none() {
        missing.push("mne_sample_outer_skull.stl");
    }
    for s in [0.001, 0.0254, 1.0, 25.4, 1000.0] {
        check_unknown_units("phantom skull", &skull, s);
        if let Some(m) = &mne {
            check_unknown_units("MNE outer skull", m, s);
        }
    }
    report_missing_realdata("similarity_icp_finds_unknown_units_both_ways", &missing);
}

/// Rigid alignment never ends worse than no alignment (it returned an RMS
/// of 55 from a start of 25 for a skull in metres onto one in mm), and
/// says how far apart the surfaces still are.
#[test]
fn rigid_icp_is_never_worse_than_the_identity() {
    use masque::geometry::icp::{align, IcpOptions};
    let big = blob(3);
    let mut small = big.clone();
    for p in &mut small.vertices {
        *p = Point3::from(p.coords * 0.001);
    }
    for (moving, fixed) in [(&small, &big), (&big, &small)] {
        let r = align(moving, fixed, IcpOptions::default()).unwrap();
        assert!(r.rms_final <= r.rms_initial, "{r:?}");
        assert!(
            r.relative_rms() > 0.05,
            "the remaining gap is reported: {r:?}"
        );
    }
}

/// An inward-oriented closed surface (every triangle wound the other way:
/// negative enclosed volume) has the same signed distance as the outward
/// one, with both sign methods, and says it was turned (it gave +25 at the
/// centre of a skull, and a match onto it diverged).
#[test]
fn an_inward_surface_is_taken_turned_outward() {
    let outward = sphere(10.0, Point3::new(1.0, 2.0, 3.0), 3);
    let mut inward = outward.clone();
    inward.flip();
    assert!(inward.signed_volume() < 0.0);
    let probes = [
        Point3::new(1.0, 2.0, 3.0),
        Point3::new(9.0, 2.0, 3.0),
        Point3::new(30.0, 0.0, 0.0),
    ];
    for method in [SignMethod::WindingNumber, SignMethod::Pseudonormal] {
        let a = SignedDistance::new(&outward, method).unwrap();
        let b = SignedDistance::new(&inward, method).unwrap();
        assert!(!a.turned_outward && b.turned_outward);
        for p in &probes {
            assert_eq!(a.distance(p), b.distance(p), "{method:?} at {p}");
        }
        assert!(b.distance(&probes[0]) < -9.0);
    }
    let mut m = inward.clone();
    assert!(m.orient_outward());
    assert!(!m.orient_outward());
    assert!(m.signed_volume() > 0.0);
}

/// A band of balls: every node inside a ball is exact (the dense grid's
/// bits), and `Grid::exact` and `exact_at` say where.
#[test]
fn a_banded_grid_is_exact_inside_its_balls() {
    let s = sphere(10.0, Point3::origin(), 4);
    let sd = SignedDistance::new(&s, SignMethod::Pseudonormal).unwrap();
    let (lo, hi) = s.bounds().unwrap();
    let f = |p: &Point3<f64>| sd.distance(p);
    let dense = Grid::sample(f, &lo, &hi, 0.5, 12.0).unwrap();
    let ball = (Point3::new(0.0, 0.0, 16.0), 3.0);
    let band = Band {
        balls: vec![ball],
        ..Band::uniform(1.0)
    };
    let g = Grid::sample_banded(f, &lo, &hi, 0.5, 12.0, &band).unwrap();
    let exact = g.exact.as_ref().unwrap();
    let [nx, ny, _] = g.dims;
    let mut inside = 0;
    for (i, (a, b)) in dense.values.iter().zip(&g.values).enumerate() {
        let p = g.origin
            + Vector3::new(
                (i % nx) as f64,
                ((i / nx) % ny) as f64,
                (i / (nx * ny)) as f64,
            ) * 0.5;
        if (p - ball.0).norm() <= ball.1 || a.abs() <= 1.0 {
            assert_eq!(a.to_bits(), b.to_bits(), "{p}: {a} vs {b}");
            assert!(exact[i], "{p}");
            inside += 1;
        }
        if exact[i] {
            assert_eq!(a.to_bits(), b.to_bits(), "{p}: marked exact");
        }
    }
    assert!(inside > 1000, "{inside}");
    assert!(g.exact_at(&Point3::new(0.1, 0.2, 16.3)) && !g.exact_at(&Point3::new(0.1, 0.2, 21.3)));
}

/// An open cylinder of radius r around the z axis, `around` × `along`
/// vertices, length l, triangles facing outwards.
fn cylinder(r: f64, l: f64, around: usize, along: usize) -> TriMesh {
    let mut vertices = Vec::new();
    for k in 0..along {
        for j in 0..around {
            // Alternate rows turned by half a step: equilateral-ish triangles.
            let t = (j as f64 + 0.5 * (k % 2) as f64) / around as f64 * std::f64::consts::TAU;
            vertices.push(Point3::new(
                r * t.cos(),
                r * t.sin(),
                l * k as f64 / (along - 1) as f64,
            ));
        }
    }
    let id = |k: usize, j: usize| k * around + j % around;
    let mut triangles = Vec::new();
    for k in 0..along - 1 {
        for j in 0..around {
            let (a, b, c, d) = (id(k, j), id(k, j + 1), id(k + 1, j), id(k + 1, j + 1));
            if k % 2 == 0 {
                triangles.push([a, b, c]);
                triangles.push([b, d, c]);
            } else {
                triangles.push([a, d, c]);
                triangles.push([a, b, d]);
            }
        }
    }
    TriMesh::new(vertices, triangles)
}

/// Seed 003 eqs. 2–5: the quadric fit's mean curvature is 1/R on spheres
/// and 1/(2R) on cylinders within 2 % at moderate resolution (the
/// cylinder's open ends within 4 %), the sign flips with the orientation,
/// and the figure does not depend on the units.
#[test]
fn quadric_mean_curvature_of_spheres_and_cylinders() {
    use masque::geometry::curvature::mean_curvature;
    for (level, radius) in [(3, 1.0), (4, 50.0)] {
        let mut s = generate::icosphere(level);
        for v in s.vertices.iter_mut() {
            *v = Point3::from(v.coords * radius);
        }
        let h = mean_curvature(&s);
        let worst = h
            .iter()
            .map(|h| (h * radius - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.02, "sphere level {level}: {worst}");
        s.flip();
        assert!(mean_curvature(&s).iter().all(|h| h * radius < -0.98));
    }
    for (radius, around) in [(10.0, 40), (0.01, 40)] {
        let c = cylinder(radius, 6.0 * radius, around, 41);
        let h = mean_curvature(&c);
        let err = |k: usize| (2.0 * h[k] * radius - 1.0).abs();
        let ends = |k: usize| k < around || k >= h.len() - around;
        let worst = (0..h.len())
            .filter(|&k| !ends(k))
            .map(err)
            .fold(0.0, f64::max);
        let worst_ends = (0..h.len())
            .filter(|&k| ends(k))
            .map(err)
            .fold(0.0, f64::max);
        // Measured: 0.49 % inside, 3.0 % on the open ends (a one-sided
        // two-ring fit).
        assert!(worst < 0.02, "cylinder r = {radius}: {worst}");
        assert!(
            worst_ends < 0.04,
            "cylinder r = {radius}, ends: {worst_ends}"
        );
    }
}

/// Plane sections (seed 003 §2.3's contours): a sphere's is one closed
/// circle on the plane, also where the plane passes through vertices; an
/// open cylinder cut through its axis gives two open lines of its length;
/// a plane that misses gives nothing.
#[test]
fn plane_sections_of_spheres_and_cylinders() {
    use masque::geometry::section::plane_section;
    let s = sphere(1.0, Point3::origin(), 4);
    for z in [0.3, 0.0, -0.95] {
        let cut = plane_section(&s, &Point3::new(0.0, 0.0, z), &Vector3::z());
        assert_eq!(cut.len(), 1, "z = {z}");
        let c = &cut[0];
        assert!(c.closed, "z = {z}");
        for p in c.points() {
            assert!((p.z - z).abs() < 1e-12 && p.coords.norm() <= 1.0 + 1e-12);
        }
        let circle = std::f64::consts::TAU * (1.0 - z * z).sqrt();
        let err = (c.length() / circle - 1.0).abs();
        assert!(
            err < 0.01,
            "z = {z}: length {} against {circle}",
            c.length()
        );
        // The crossings are shared edges: no two equal, each consecutive
        // pair in one triangle.
        let mut edges: Vec<[usize; 2]> = c.crossings.iter().map(|x| x.edge).collect();
        edges.sort();
        edges.dedup();
        assert_eq!(edges.len(), c.crossings.len());
    }
    let cyl = cylinder(2.0, 10.0, 24, 11);
    let cut = plane_section(&cyl, &Point3::new(0.0, 0.0, 0.0), &Vector3::x());
    assert_eq!(cut.len(), 2);
    for c in &cut {
        assert!(!c.closed);
        // The rows are staggered: the line zigzags a little.
        assert!((c.length() - 10.0).abs() < 0.01, "{}", c.length());
        assert!(c.points().iter().all(|p| p.x.abs() < 1e-12));
    }
    assert!(plane_section(&s, &Point3::new(0.0, 0.0, 2.0), &Vector3::z()).is_empty());
    assert!(plane_section(&s, &Point3::origin(), &Vector3::zeros()).is_empty());
}
