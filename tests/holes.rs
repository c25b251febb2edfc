//! Hole repair (seed 002 §3.2.1): loops traced, patches that close the
//! surface, the implicit methods' distance to the surface a hole was cut
//! from (a sphere, a phantom skull), the CLI's report and refusals.

use masque::geometry::TriangleIndex;
use masque::mesh::topology::{boundary_loops, surface_topology};
use masque::mesh::TriMesh;
use masque::morph::holes::{fill_holes, patch_errors, punch, HoleOptions, Repair};
use nalgebra::Point3;
use std::process::Command;

fn sphere(radius: f64) -> TriMesh {
    let s = masque::mesh::generate::icosphere(4);
    TriMesh::new(
        s.vertices
            .iter()
            .map(|p| Point3::from(p.coords * radius))
            .collect(),
        s.triangles,
    )
}

fn repaired(mesh: &TriMesh, repair: Repair) -> masque::morph::holes::Filled {
    fill_holes(
        mesh,
        &HoleOptions {
            repair: Some(repair),
            ..Default::default()
        },
        "test",
    )
    .unwrap()
}

/// Two caps punched from a sphere: two loops, each filled; the result is
/// closed, manifold and consistently oriented with the sphere's volume
/// nearly restored; the implicit patches lie within 0.2 % of the radius of
/// the sphere, the flat ones sag by more than 1 %.
#[test]
fn caps_cut_from_a_sphere_are_restored() {
    let r = 50.0;
    let s = sphere(r);
    let holed = punch(
        &punch(&s, &Point3::new(0.0, 0.0, r), 15.0),
        &Point3::new(r, 0.0, 0.0),
        18.0,
    );
    assert_eq!(boundary_loops(&holed.triangles).loops.len(), 2);
    let truth = TriangleIndex::new(&s).unwrap();
    let mut worst = Vec::new();
    for repair in [Repair::Flat, Repair::Implicit, Repair::Layers] {
        let f = repaired(&holed, repair);
        assert_eq!((f.holes.len(), f.filled()), (2, 2), "{repair:?}");
        let t = surface_topology(&f.mesh);
        assert!(
            t.watertight && t.manifold && t.oriented,
            "{repair:?}: {t:?}"
        );
        assert_eq!(t.euler_characteristic, 2, "{repair:?}: {t:?}");
        let volume = f.mesh.signed_volume() / s.signed_volume();
        assert!(
            (volume - 1.0).abs() < 0.01,
            "{repair:?}: volume ratio {volume}"
        );
        let e = patch_errors(&f, &truth, "truth").unwrap();
        worst.push(e.iter().flatten().map(|e| e.hausdorff).fold(0.0, f64::max) / r);
    }
    assert!(worst[0] > 0.01, "flat {}", worst[0]);
    assert!(
        worst[1] < 0.002 && worst[2] < 0.002,
        "implicit {} layers {}",
        worst[1],
        worst[2]
    );
}

/// Two holes that touch at one vertex (a bow-tie rim: the fans of two
/// vertices with one common neighbour removed) are two loops, not one that
/// crosses itself; each closes, and the surface is whole again.
#[test]
fn holes_meeting_at_a_vertex_are_two_loops() {
    let s = sphere(10.0);
    let nb = masque::mesh::topology::vertex_neighbours(s.vertices.len(), &s.triangles);
    let v1 = 0;
    let v2 = (0..s.vertices.len())
        .find(|&v| {
            v != v1
                && !nb[v1].contains(&v)
                && nb[v].iter().filter(|u| nb[v1].contains(u)).count() == 1
        })
        .unwrap();
    let mut holed = s.clone();
    holed
        .triangles
        .retain(|t| !t.contains(&v1) && !t.contains(&v2));
    let loops = boundary_loops(&holed.triangles);
    assert_eq!(
        (loops.loops.len(), loops.unclosed_edges),
        (2, 0),
        "{:?}",
        loops.loops
    );
    let f = repaired(&holed, Repair::Implicit);
    assert_eq!(f.filled(), 2);
    let t = surface_topology(&f.mesh);
    assert!(t.watertight && t.oriented && t.manifold, "{t:?}");
}

/// A 20 mm hole at the phantom's glabella (level 4 skull): the implicit
/// patch is within a third of the flat one's mean distance to the skull;
/// a hole wider than --max-diameter is left open and said why.
#[test]
fn a_phantom_skull_hole_is_filled_close_to_the_truth() {
    let params = masque::phantom::subject_params(1, 1);
    let s = masque::phantom::generate_subject(
        &params[0],
        masque::phantom::GenOptions {
            level: 4,
            layers: 2,
        },
        1,
    );
    let at = s
        .landmarks
        .iter()
        .find(|l| l.name == "glabella" && l.surface.as_deref() == Some("skull"))
        .unwrap()
        .point;
    let holed = punch(&s.skull, &at, 20.0);
    let truth = TriangleIndex::new(&s.skull).unwrap();
    let flat = patch_errors(&repaired(&holed, Repair::Flat), &truth, "truth").unwrap()[0].unwrap();
    let implicit =
        patch_errors(&repaired(&holed, Repair::Implicit), &truth, "truth").unwrap()[0].unwrap();
    assert!(
        implicit.mean < flat.mean / 3.0,
        "implicit {} flat {}",
        implicit.mean,
        flat.mean
    );
    assert!(implicit.mean < 0.5, "implicit {}", implicit.mean);
    let f = fill_holes(
        &holed,
        &HoleOptions {
            max_diameter: Some(10.0),
            ..Default::default()
        },
        "t",
    )
    .unwrap();
    assert_eq!(f.filled(), 0);
    assert!(f.holes[0]
        .left_open
        .as_deref()
        .unwrap()
        .contains("--max-diameter"));
    assert_eq!(f.mesh.triangles.len(), holed.triangles.len());
}

/// A torus (two tunnels' worth of nothing to fill: genus 1), a lone
/// triangle beside a holed sphere (its rim is a fragment's, left open with
/// the fold), a 1,600-edge rim (left open), auto's choice by rim size.
#[test]
fn tunnels_fragments_long_rims_and_the_automatic_choice() {
    // Torus R = 20, r = 6, 40 × 16 quads split.
    let (nu, nv) = (40, 16);
    let mut v = Vec::new();
    for i in 0..nu {
        for j in 0..nv {
            let (a, b) = (
                std::f64::consts::TAU * i as f64 / nu as f64,
                std::f64::consts::TAU * j as f64 / nv as f64,
            );
            v.push(Point3::new(
                (20.0 + 6.0 * b.cos()) * a.cos(),
                (20.0 + 6.0 * b.cos()) * a.sin(),
                6.0 * b.sin(),
            ));
        }
    }
    let id = |i: usize, j: usize| (i % nu) * nv + (j % nv);
    let mut t = Vec::new();
    for i in 0..nu {
        for j in 0..nv {
            t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let f = fill_holes(&TriMesh::new(v, t), &HoleOptions::default(), "torus").unwrap();
    assert_eq!((f.holes.len(), f.tunnels), (0, 1));

    let mut s = punch(&sphere(50.0), &Point3::new(0.0, 0.0, 50.0), 15.0);
    let o = s.vertices.len();
    s.vertices.extend([
        Point3::new(100.0, 0.0, 0.0),
        Point3::new(101.0, 0.0, 0.0),
        Point3::new(100.0, 1.0, 0.0),
    ]);
    s.triangles.push([o, o + 1, o + 2]);
    let f = repaired(&s, Repair::Implicit);
    assert_eq!((f.holes.len(), f.filled()), (2, 1));
    let lone = f.holes.iter().find(|h| h.rim_edges == 3).unwrap();
    assert!(
        lone.left_open.as_deref().unwrap().contains("fold"),
        "{lone:?}"
    );

    // A cap alone (a sphere above z = 30): its rim borders surface that is
    // there; brought onto it, the patch would lie on the cap, folded back.
    let mut cap = sphere(50.0);
    let keep: Vec<[usize; 3]> = cap
        .triangles
        .iter()
        .filter(|t| t.iter().all(|&v| cap.vertices[v].z > 30.0))
        .copied()
        .collect();
    cap.triangles = keep;
    let f = fill_holes(
        &cap,
        &HoleOptions {
            max_diameter: Some(1e3),
            ..Default::default()
        },
        "cap",
    )
    .unwrap();
    assert!(
        f.holes[0]
            .left_open
            .as_deref()
            .unwrap()
            .contains("folds back"),
        "{:?}",
        f.holes[0]
    );
    assert!(
        f.warnings.iter().any(|w| w.contains("other units")),
        "{:?}",
        f.warnings
    );

    // A fan of 1,600 rim edges round a centre.
    let n = 1600;
    let mut v = vec![Point3::origin()];
    v.extend((0..n).map(|i| {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        Point3::new(a.cos(), a.sin(), 0.0)
    }));
    let t: Vec<[usize; 3]> = (0..n).map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
    let f = fill_holes(&TriMesh::new(v, t), &HoleOptions::default(), "fan").unwrap();
    assert!(
        f.holes[0].left_open.as_deref().unwrap().contains("1500"),
        "{:?}",
        f.holes[0]
    );

    // Auto: implicit up to small_edges rim edges, layers above.
    let holed = punch(
        &punch(&sphere(50.0), &Point3::new(0.0, 0.0, 50.0), 8.0),
        &Point3::new(50.0, 0.0, 0.0),
        16.0,
    );
    let f = fill_holes(
        &holed,
        &HoleOptions {
            small_edges: 20,
            ..Default::default()
        },
        "auto",
    )
    .unwrap();
    let mut by_size: Vec<(usize, Option<Repair>)> =
        f.holes.iter().map(|h| (h.rim_edges, h.repair)).collect();
    by_size.sort_by_key(|x| x.0);
    assert!(
        by_size[0].0 <= 20 && by_size[1].0 > 20,
        "{by_size:?} {:?}",
        f.holes
    );
    assert_eq!(
        (by_size[0].1, by_size[1].1),
        (Some(Repair::Implicit), Some(Repair::Layers)),
        "{:?}",
        f.holes
    );
}

/// The extra points of `fit_through` are on the surface.
#[test]
fn an_implicit_surface_passes_through_its_extra_points() {
    let s = sphere(10.0);
    let normals: Vec<nalgebra::Vector3<f64>> =
        s.vertices.iter().map(|p| p.coords.normalize()).collect();
    let extra = [Point3::new(0.0, 0.0, 11.0), Point3::new(6.0, 7.0, 3.0)];
    let f =
        masque::morph::implicit::Implicit::fit_through(&s.vertices, &normals, 0.5, &extra).unwrap();
    for p in extra {
        assert!(f.value(&p).abs() < 1e-8, "{}", f.value(&p));
    }
    let plain = masque::morph::implicit::Implicit::fit(&s.vertices, &normals, 0.5).unwrap();
    assert!(plain.value(&extra[0]) > 0.5);
}

fn masque(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .output()
        .unwrap()
}

/// The CLI writes the surface and the report (holes found, filled, the
/// patch's distance to --truth); a closed surface has no holes and says so;
/// bad input exits 2 with nothing written.
#[test]
fn masque_holes_reports_and_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let s = sphere(50.0);
    masque::io::write_surface(dir.path().join("sphere.stl").as_path(), &s).unwrap();
    masque::io::write_surface(
        dir.path().join("holed.stl").as_path(),
        &punch(&s, &Point3::new(0.0, 0.0, 50.0), 15.0),
    )
    .unwrap();
    let o = masque(&[
        "holes",
        "--input",
        &p("holed.stl"),
        "--out",
        &p("filled.vtp"),
        "--truth",
        &p("sphere.stl"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("filled.vtp.report.json")).unwrap())
            .unwrap();
    assert_eq!(report["holes_found"], 1);
    assert_eq!(report["holes_filled"], 1);
    assert_eq!(report["holes"][0]["repair"], "implicit");
    assert!(
        report["truth"][0]["hausdorff"].as_f64().unwrap() < 0.1,
        "{}",
        report["truth"]
    );
    let filled = masque::io::read_surface(std::path::Path::new(&p("filled.vtp"))).unwrap();
    assert!(surface_topology(&filled).watertight);
    assert!(filled.data.cell("hole_patch").is_some());

    let o = masque(&[
        "holes",
        "--input",
        &p("sphere.stl"),
        "--out",
        &p("same.stl"),
    ]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 holes found"));

    std::fs::write(p("empty.stl"), b"").unwrap();
    // An ASCII STL whose facets all have two equal corners.
    std::fs::write(
        p("flat.stl"),
        "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid x\n",
    )
    .unwrap();
    // The real skull surface where the truth is a sphere 10 × larger.
    masque::io::write_surface(dir.path().join("big.stl").as_path(), &sphere(500.0)).unwrap();
    // Each case: the arguments after `holes --input INPUT --out x.stl`,
    // and what the error names.
    let x = p("x.stl");
    let with = |input: &str, extra: &[&str]| {
        let mut v: Vec<String> = ["holes", "--input", input, "--out", &x]
            .iter()
            .map(|a| a.to_string())
            .collect();
        v.extend(extra.iter().map(|a| a.to_string()));
        v
    };
    let (holed, big) = (p("holed.stl"), p("big.stl"));
    let folder = dir.path().to_str().unwrap();
    for (args, what) in [
        (with(&p("flat.stl"), &[]), "degenerate"),
        (
            with(&holed, &["--method", "layers", "--small-edges", "9"]),
            "--small-edges",
        ),
        (with(&holed, &["--report", &holed]), "is an input"),
        (with(&holed, &["--report", &x]), "is the --out"),
        (with(&holed, &["--report", folder]), "folder"),
        (with(&holed, &["--truth", &big]), "not the surface"),
        (with(&p("empty.stl"), &[]), "empty.stl"),
        (with(&holed, &["--max-diameter=-1"]), "--max-diameter"),
        (with(&p("missing.stl"), &[]), "missing.stl"),
        (
            vec![
                "holes".into(),
                "--input".into(),
                holed.clone(),
                "--out".into(),
                holed.clone(),
            ],
            "is an input",
        ),
    ] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = masque(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(what), "{args:?}: {err}");
        assert!(!dir.path().join("x.stl").exists());
        assert!(!dir.path().join("x.stl.report.json").exists());
    }
}
