//! The meshes of one subject, built from its [`Anatomy`].

use super::anatomy::Anatomy;
pub use super::anatomy::SubjectParams;
use crate::io::landmarks::Landmark;
use crate::mesh::labels::{EARS, FACE, RIM, SKULL};
use crate::mesh::{generate, DataArray, TetMesh, TriMesh};
use crate::rng::SplitMix;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

/// Everything generated for one subject.
pub struct Subject {
    pub params: SubjectParams,
    pub skull: TriMesh,
    pub skull_scan: TriMesh,
    pub face: TriMesh,
    pub mask: TetMesh,
    pub skull_volume: TetMesh,
    /// The neurocranium alone (vault and base, no face or mandible), closed
    /// under the skull base: the counterpart of a BEM outer-skull surface.
    pub cranium_volume: TetMesh,
    /// Each landmark on the skull (surface `skull`) and on the face (`face`).
    pub landmarks: Vec<Landmark>,
    /// D (mm) from the face above the neck cut to the face of the same
    /// skull with the population's mean soft tissue
    /// ([`SubjectParams::mean_tissue`]): what the skull does not determine.
    pub tissue_floor: f64,
}

/// How far the sphere's directions are drawn towards the face (0: uniform).
const FACE_DENSITY: f64 = 0.1;

/// Options of the generator.
#[derive(Clone, Copy, Debug)]
pub struct GenOptions {
    /// Icosphere level of both surfaces (level 5: 10,242 vertices, ~5 mm edges).
    pub level: usize,
    /// Prism layers through the soft tissue.
    pub layers: usize,
}

impl Default for GenOptions {
    fn default() -> Self {
        GenOptions {
            level: 5,
            layers: 3,
        }
    }
}

/// Span the bone's overhangs (as seen from the origin) with a taut
/// membrane, as a wrapped skull does: raise radii until the surface nowhere
/// falls off steeper than `SLOPE` (|∂r/∂s| along the sphere, s the arc length
/// at that radius), so that steps in the radius (the lower border of the
/// mandible, the zygomatic arches, the brow over the orbits) become slopes
/// and no triangle is stretched into a sliver along a ray.
fn membrane(radius: &mut [f64], nbrs: &[Vec<usize>], dirs: &[Point3<f64>]) {
    const SLOPE: f64 = 1.6;
    for _ in 0..1000 {
        let next: Vec<f64> = (0..radius.len())
            .map(|i| {
                nbrs[i].iter().fold(radius[i], |r, &j| {
                    let arc = (dirs[i] - dirs[j]).norm() * radius[j];
                    r.max(radius[j] - SLOPE * arc)
                })
            })
            .collect();
        let change = next
            .iter()
            .zip(radius.iter())
            .map(|(a, b)| a - b)
            .fold(0.0, f64::max);
        radius.copy_from_slice(&next);
        if change < 1e-6 {
            break;
        }
    }
}

/// Even out a surface's triangles without changing its shape: move each
/// vertex half-way to the centroid of its neighbours within its tangent
/// plane, then back onto the original surface (closest point). Where the
/// rays from the origin meet the bone at a grazing angle the sphere's
/// triangles are stretched along the slope; this undoes most of it.
fn relax_tangentially(
    points: Vec<Point3<f64>>,
    triangles: &[[usize; 3]],
    nbrs: &[Vec<usize>],
    iterations: usize,
) -> Vec<Point3<f64>> {
    let original = TriMesh::new(points.clone(), triangles.to_vec());
    let index = match crate::geometry::TriangleIndex::new(&original) {
        Ok(i) => i,
        Err(_) => return points,
    };
    let mut p = points;
    for _ in 0..iterations {
        let normals = crate::mesh::smoothed_vertex_normals(&p, triangles, 0);
        p = (0..p.len())
            .into_par_iter()
            .map(|i| {
                // Neighbours weighted by edge length: long edges pull harder,
                // which evens out edge lengths faster than uniform weights.
                let (mut c, mut w) = (Vector3::zeros(), 0.0);
                for &j in &nbrs[i] {
                    let l = (p[j] - p[i]).norm();
                    c += p[j].coords * l;
                    w += l;
                }
                let d = c / w.max(1e-300) - p[i].coords;
                let t = d - normals[i] * d.dot(&normals[i]);
                index.closest_point(&(p[i] + t * 0.5)).point
            })
            .collect();
    }
    p
}

/// Laplacian smoothing (λ = 0.5) of a surface's vertices, each moving only
/// along its own direction `dir[i]`: the face stays an offset of the skull
/// along the same directions, so the mask's prism columns stay straight.
fn smooth_along(
    points: &mut [Point3<f64>],
    nbrs: &[Vec<usize>],
    dir: &[Vector3<f64>],
    iterations: usize,
) {
    for _ in 0..iterations {
        let next: Vec<Point3<f64>> = (0..points.len())
            .map(|i| {
                let mean: Vector3<f64> = nbrs[i]
                    .iter()
                    .map(|&j| points[j].coords)
                    .sum::<Vector3<f64>>()
                    / nbrs[i].len() as f64;
                points[i] + dir[i] * (0.5 * (mean - points[i].coords).dot(&dir[i]))
            })
            .collect();
        points.copy_from_slice(&next);
    }
}

/// Generate one subject deterministically from its parameters: the skull
/// surface, the face over it, the mask between them, the volumes, the scan
/// and the landmarks.
pub fn generate_subject(params: &SubjectParams, opts: GenOptions, scan_seed: u64) -> Subject {
    let anatomy = Anatomy::new(params);
    let sphere = Sphere::new(opts.level);
    let mut skull_pts = skull_surface(&anatomy, &sphere);
    // Offset directions smoothed over about 15 mm whatever the level.
    let iterations = (16.0 * 4f64.powi(opts.level as i32 - 5)).round().max(3.0) as usize;
    let normals = crate::mesh::smoothed_vertex_normals(&skull_pts, &sphere.triangles, iterations);
    let mut face_pts = face_surface(&anatomy, &sphere, &skull_pts, &normals, iterations);
    let tissue_floor = {
        let mean = Anatomy::new(&params.mean_tissue());
        let floor = face_surface(&mean, &sphere, &skull_pts, &normals, iterations);
        face_distance_above_neck(&anatomy, &sphere.triangles, &face_pts, floor)
    };
    let ear: Vec<bool> = skull_pts.iter().map(|s| anatomy.in_ear(s)).collect();
    let mask = mask_between(
        &anatomy,
        &sphere,
        (&mut skull_pts, &mut face_pts),
        &normals,
        iterations,
        &ear,
        opts.layers,
    );
    let triangles = &sphere.triangles;
    let skull = TriMesh::new(skull_pts.clone(), triangles.clone());
    let mut face = TriMesh::new(face_pts.clone(), triangles.clone());
    face.patches = triangles
        .iter()
        .map(|t| {
            if t.iter().all(|&v| ear[v]) {
                EARS
            } else {
                FACE
            }
        })
        .collect();
    let mut skull_volume = generate::star_volume(&skull_pts, opts.level, Point3::origin());
    // Its boundary is the skull (the mask's skull boundary): only inner nodes move.
    let inner = crate::mesh::smooth::interior_nodes(&skull_volume);
    crate::mesh::smooth::improve_quality(&mut skull_volume, &inner, 0.3, 20);
    let cranium_volume = cranium_volume(&anatomy, opts.level);
    let skull_scan = scan(&skull, &anatomy, scan_seed);
    let landmarks = landmarks(&anatomy, triangles, &skull_pts, &face_pts);
    Subject {
        params: params.clone(),
        skull,
        skull_scan,
        face,
        mask,
        skull_volume,
        cranium_volume,
        landmarks,
        tissue_floor,
    }
}

/// D from the face above the neck cut to another face on the same sphere.
fn face_distance_above_neck(
    anatomy: &Anatomy,
    triangles: &[[usize; 3]],
    face: &[Point3<f64>],
    other: Vec<Point3<f64>>,
) -> f64 {
    let above: Vec<[usize; 3]> = triangles
        .iter()
        .filter(|t| t.iter().all(|&v| anatomy.above_neck(&face[v]) > 0.0))
        .copied()
        .collect();
    let region = TriMesh::new(face.to_vec(), above);
    let other = TriMesh::new(other, triangles.to_vec());
    let h = region.mean_edge_length().max(1e-12);
    crate::geometry::surface_distances(&region, &other, h)
        .map(|d| d.a_to_b.discrepancy)
        .unwrap_or(f64::NAN)
}

/// The subject's sphere of directions: the icosphere drawn towards the face,
/// its triangles and the neighbours of each vertex.
struct Sphere {
    dirs: Vec<Point3<f64>>,
    triangles: Vec<[usize; 3]>,
    nbrs: Vec<Vec<usize>>,
}

impl Sphere {
    /// Sample the face more densely than the back of the head: the lower face
    /// lies ~1.5× farther from the origin than the mean and meets the rays at
    /// a slant, so a uniform sphere would give it triangles twice as large.
    fn new(level: usize) -> Self {
        let (dirs, levels) = generate::icosphere_levels(level);
        let towards = Vector3::new(0.0, 0.75, -0.66).normalize();
        let dirs: Vec<Point3<f64>> = dirs
            .iter()
            .map(|u| Point3::from((u.coords + towards * FACE_DENSITY).normalize()))
            .collect();
        let triangles = levels[level].clone();
        let nbrs = crate::mesh::topology::vertex_neighbours(dirs.len(), &triangles);
        Sphere {
            dirs,
            triangles,
            nbrs,
        }
    }
}

/// The skull: the bone's outermost crossing along each direction, under a
/// membrane (slope limit), lightly smoothed, relaxed tangentially.
fn skull_surface(anatomy: &Anatomy, sphere: &Sphere) -> Vec<Point3<f64>> {
    let (dirs, nbrs) = (&sphere.dirs, &sphere.nbrs);
    let mut radius: Vec<f64> = dirs
        .par_iter()
        .map(|u| anatomy.skull_radius(&u.coords))
        .collect();
    membrane(&mut radius, nbrs, dirs);
    // The slope limit leaves a saw-tooth along the steepest ramps: smooth the radius a little.
    for _ in 0..4 {
        let next: Vec<f64> = (0..radius.len())
            .map(|i| {
                let mean = nbrs[i].iter().map(|&j| radius[j]).sum::<f64>() / nbrs[i].len() as f64;
                0.5 * (radius[i] + mean)
            })
            .collect();
        radius = next;
    }
    let skull_pts: Vec<Point3<f64>> = dirs
        .iter()
        .zip(&radius)
        .map(|(u, r)| Point3::from(u.coords * *r))
        .collect();
    relax_tangentially(skull_pts, &sphere.triangles, nbrs, 8)
}

/// The face over the skull. The soft tissue smooths the bone's relief:
/// offset a smoothed skull (Laplacian, ~15 mm, which partly fills the orbits
/// and the nasal aperture) by the tissue that follows the bone, keep at least
/// the minimum thickness over the true skull, then add the features the bone
/// only partly determines (nose, lips, eyes, ears) along the normals of that
/// surface.
fn face_surface(
    anatomy: &Anatomy,
    sphere: &Sphere,
    skull_pts: &[Point3<f64>],
    normals: &[Vector3<f64>],
    iterations: usize,
) -> Vec<Point3<f64>> {
    let (triangles, nbrs) = (&sphere.triangles, &sphere.nbrs);
    let mut smooth = skull_pts.to_vec();
    smooth_along(&mut smooth, nbrs, normals, 3 * iterations);
    let smooth_normals = crate::mesh::smoothed_vertex_normals(&smooth, triangles, iterations);
    let mut face_pts: Vec<Point3<f64>> = smooth
        .iter()
        .zip(&smooth_normals)
        .zip(skull_pts)
        .map(|((m, n), s)| m + n * anatomy.thickness(s))
        .collect();
    // Alternate the minimum-thickness constraint with light smoothing, so the
    // tissue drapes smoothly over the bone's prominences (a taut skin).
    // The floor is most of the local thickness, so the smoothing rounds off
    // the skin between prominences without thinning the tissue over them
    // (pogonion, gonion, zygion keep their published thickness).
    let floor: Vec<f64> = skull_pts
        .iter()
        .map(|s| anatomy.min_thickness().max(0.85 * anatomy.thickness(s)))
        .collect();
    for round in 0..=8 {
        if round > 0 {
            smooth_along(&mut face_pts, nbrs, normals, iterations / 2 + 1);
        }
        for (((f, s), n), &min) in face_pts.iter_mut().zip(skull_pts).zip(normals).zip(&floor) {
            let t = (*f - s).dot(n);
            if t < min {
                *f += n * (min - t);
            }
        }
    }
    let face_normals = crate::mesh::smoothed_vertex_normals(&face_pts, triangles, 2 * iterations);
    for ((f, s), n) in face_pts.iter_mut().zip(skull_pts).zip(&face_normals) {
        *f += n * anatomy.features(s);
    }
    face_pts
}

/// The mask: prisms over the triangles above the neck cut, its columns
/// leaving the bone along its (smoothed) `normals` and reaching the skin
/// along the skin's — cubic Hermite curves, so that the prisms stay nearly
/// right where the skin is steep over the bone (nose, ears, chin) — with its
/// quality raised and its boundary labelled. The skull and face points take
/// the smoother's moves along their surfaces.
fn mask_between(
    anatomy: &Anatomy,
    sphere: &Sphere,
    (skull_pts, face_pts): (&mut [Point3<f64>], &mut [Point3<f64>]),
    normals: &[Vector3<f64>],
    iterations: usize,
    ear: &[bool],
    layers: usize,
) -> TetMesh {
    let triangles = &sphere.triangles;
    let keep: Vec<[usize; 3]> = triangles
        .iter()
        .filter(|t| {
            t.iter().all(|&v| {
                anatomy.above_neck(&face_pts[v]) > 0.0 && anatomy.above_neck(&skull_pts[v]) > 0.0
            })
        })
        .copied()
        .collect();
    let skin_normals = crate::mesh::smoothed_vertex_normals(face_pts, triangles, iterations / 2);
    let n = skull_pts.len();
    let mut nodes = Vec::with_capacity(n * (layers + 1));
    for l in 0..=layers {
        let s = l as f64 / layers as f64;
        let (h00, h10, h01, h11) = (
            2.0 * s * s * s - 3.0 * s * s + 1.0,
            s * s * s - 2.0 * s * s + s,
            -2.0 * s * s * s + 3.0 * s * s,
            s * s * s - s * s,
        );
        for i in 0..n {
            let (a, b) = (skull_pts[i].coords, face_pts[i].coords);
            let c = (b - a).norm();
            nodes.push(Point3::from(
                a * h00 + normals[i] * (c * h10) + b * h01 + skin_normals[i] * (c * h11),
            ));
        }
    }
    let mut mask = generate::prisms_on_layers(nodes, n, &keep, None);
    improve_mask(&mut mask, triangles, &keep, (skull_pts, face_pts), layers);
    label_mask(&mut mask, ear, n, layers);
    label_muscles(&mut mask, anatomy, &sphere.dirs, layers);
    crate::mesh::topology::remove_unreferenced_tet_vertices(&mut mask);
    mask
}

/// Raise the worst scaled Jacobians: inner nodes move freely, skull and
/// face nodes only along their surfaces (each candidate position is put
/// back on the surface it started on), so both surfaces keep their shape
/// and the mask's boundary stays on them exactly.
fn improve_mask(
    mask: &mut TetMesh,
    triangles: &[[usize; 3]],
    keep: &[[usize; 3]],
    (skull_pts, face_pts): (&mut [Point3<f64>], &mut [Point3<f64>]),
    layers: usize,
) {
    let skull = TriMesh::new(skull_pts.to_vec(), triangles.to_vec());
    let face = TriMesh::new(face_pts.to_vec(), triangles.to_vec());
    let (Ok(on_skull), Ok(on_face)) = (
        crate::geometry::TriangleIndex::new(&skull),
        crate::geometry::TriangleIndex::new(&face),
    ) else {
        return;
    };
    let n = skull_pts.len();
    let top = layers * n;
    // A surface vertex at the neck cut also carries triangles outside the
    // mask, which the smoother does not see: those vertices stay put.
    let mut star = vec![0i32; n];
    for t in triangles {
        for &v in t {
            star[v] += 1;
        }
    }
    for t in keep {
        for &v in t {
            star[v] -= 1;
        }
    }
    crate::mesh::smooth::improve_quality_with(
        mask,
        &|v| (v >= n && v < top) || star[v % n] == 0,
        &|v, x| {
            if v < n {
                on_skull.closest_point(x).point
            } else if v >= top {
                on_face.closest_point(x).point
            } else {
                *x
            }
        },
        0.3,
        20,
    );
    skull_pts.copy_from_slice(&mask.vertices[..n]);
    face_pts.copy_from_slice(&mask.vertices[top..]);
}

/// Each landmark on the skull and, at the same barycentric coordinates of
/// the same triangle, on the face.
fn landmarks(
    anatomy: &Anatomy,
    triangles: &[[usize; 3]],
    skull_pts: &[Point3<f64>],
    face_pts: &[Point3<f64>],
) -> Vec<Landmark> {
    let mut out = Vec::new();
    for (name, d) in anatomy.landmark_directions() {
        let (tri, b) = ray_triangle(skull_pts, triangles, &d);
        let at = |p: &[Point3<f64>]| {
            Point3::from(
                p[tri[0]].coords * b[0] + p[tri[1]].coords * b[1] + p[tri[2]].coords * b[2],
            )
        };
        for (surface, pts) in [("skull", skull_pts), ("face", face_pts)] {
            out.push(Landmark {
                name: name.into(),
                surface: Some(surface.into()),
                point: at(pts),
            });
        }
    }
    out
}

/// The triangle of a star-shaped surface crossed by the ray from the origin
/// along `d`, with the barycentric coordinates of the crossing: the same
/// coordinates on the skull and the face give corresponding points that lie
/// exactly on both meshes.
fn ray_triangle(
    points: &[Point3<f64>],
    tris: &[[usize; 3]],
    d: &Vector3<f64>,
) -> ([usize; 3], [f64; 3]) {
    let mut best = (tris[0], [1.0, 0.0, 0.0], f64::NEG_INFINITY);
    for t in tris {
        let (a, b, c) = (
            points[t[0]].coords,
            points[t[1]].coords,
            points[t[2]].coords,
        );
        if d.dot(&(a + b + c)) <= 0.0 {
            continue;
        }
        // Solve s·d = α a + β b + γ c with α + β + γ = 1: barycentrics ∝ the
        // volumes of (d, b, c), (a, d, c), (a, b, d).
        let w = [d.dot(&b.cross(&c)), a.dot(&d.cross(&c)), a.dot(&b.cross(d))];
        let sum = w[0] + w[1] + w[2];
        let bary = [w[0] / sum, w[1] / sum, w[2] / sum];
        let worst = bary[0].min(bary[1]).min(bary[2]);
        if worst > best.2 {
            best = (*t, bary, worst);
        }
    }
    let (t, b, _) = best;
    let b = b.map(|x| x.max(0.0));
    let s = b[0] + b[1] + b[2];
    (t, b.map(|x| x / s))
}

/// Label the mask's boundary faces: skull (layer 0), face / ears (top layer), rim (sides).
fn label_mask(mask: &mut TetMesh, ear: &[bool], n: usize, layers: usize) {
    let b = crate::mesh::topology::boundary_triangles(mask);
    let top = layers * n;
    let mut faces = Vec::with_capacity(b.len());
    let mut patches = Vec::with_capacity(b.len());
    for f in b {
        let label = if f.iter().all(|&v| v < n) {
            SKULL
        } else if f.iter().all(|&v| v >= top) {
            if f.iter().all(|&v| ear[v - top]) {
                EARS
            } else {
                FACE
            }
        } else {
            RIM
        };
        faces.push(f);
        patches.push(label);
    }
    mask.faces = faces;
    mask.face_patches = patches;
    // Point data: which layer a node is on (0 = skull) for users who select by label.
    let layer: Vec<i32> = (0..mask.vertices.len()).map(|i| (i / n) as i32).collect();
    mask.data.set_point(DataArray::labels("layer", layer));
}

/// The cell array `muscle`: each tet's label at its column's direction (the
/// mean of its nodes' sphere directions; node l·n + i lies on column i,
/// layer l) and its centroid's depth through the layers — the same tets on
/// every subject of a level, wherever its anatomy puts them.
fn label_muscles(mask: &mut TetMesh, anatomy: &Anatomy, dirs: &[Point3<f64>], layers: usize) {
    let n = dirs.len();
    let labels: Vec<i32> = mask
        .tets
        .iter()
        .map(|t| {
            let u: Vector3<f64> = t.iter().map(|&v| dirs[v % n].coords).sum();
            let depth = t.iter().map(|&v| (v / n) as f64).sum::<f64>() / (4.0 * layers as f64);
            anatomy.muscle_at(&u, depth)
        })
        .collect();
    mask.data
        .set_cell(DataArray::labels(crate::mesh::labels::MUSCLE_ARRAY, labels));
}

/// The neurocranium as a star volume over a uniform icosphere of `level`
/// (its surface is smooth: no face-biased sampling, no membrane), inner
/// nodes relaxed as for the skull volume.
fn cranium_volume(anatomy: &Anatomy, level: usize) -> TetMesh {
    let (dirs, _) = generate::icosphere_levels(level);
    let pts: Vec<Point3<f64>> = dirs
        .par_iter()
        .map(|u| Point3::from(u.coords * anatomy.cranium_radius(&u.coords)))
        .collect();
    let mut vol = generate::star_volume(&pts, level, Point3::origin());
    let inner = crate::mesh::smooth::interior_nodes(&vol);
    crate::mesh::smooth::improve_quality(&mut vol, &inner, 0.3, 20);
    vol
}

/// The "CT reconstruction" of a skull: holes at the backs of the orbits and
/// at the foramina, the scan cut at its bottom, small internal components,
/// noise; written as an STL soup it also has every vertex duplicated.
fn scan(skull: &TriMesh, anatomy: &Anatomy, seed: u64) -> TriMesh {
    let mut rng = SplitMix(seed);
    let keep: Vec<[usize; 3]> = skull
        .triangles
        .iter()
        .filter(|t| {
            let p = &skull.vertices;
            let in_hole = t.iter().any(|&v| anatomy.in_scan_hole(&p[v]));
            let below = t.iter().all(|&v| anatomy.above_neck(&p[v]) < 10.0);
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
            25.0 + 5.0 * rng.next_f64(),
        ) * anatomy.scale;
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
