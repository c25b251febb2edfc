//! Seed 002 §3.2.1's hole repair against the truth: holes punched in a
//! level-5 phantom skull (10,242 vertices, edges ~3.4 mm) at seven sites and
//! four radii, each filled by the faired membrane (flat), the implicit
//! method and the advancing layers (ALS); the patch's area-weighted mean
//! and largest distance to the skull it was cut from (mm), and the time.
//! Then the phantom's own scanned skull (its orbit-back holes, noise 0.3 mm).
//! `cargo bench --bench holes`.

use masque::geometry::TriangleIndex;
use masque::morph::holes::{fill_holes, patch_errors, punch, HoleOptions, Repair};
use masque::phantom::{generate_subject, subject_params, GenOptions};

fn main() {
    let params = subject_params(2, 1);
    let s = generate_subject(
        &params[1],
        GenOptions {
            level: 5,
            layers: 2,
        },
        1,
    );
    let truth = TriangleIndex::new(&s.skull).unwrap();
    let sites = [
        "vertex",
        "glabella",
        "zygion_l",
        "frontotemporale_l",
        "euryon_l",
        "opisthocranion",
        "pogonion",
    ];
    let methods = [Repair::Flat, Repair::Implicit, Repair::Layers];
    println!("| site | radius | rim edges | flat mean / max | implicit mean / max | layers mean / max | layers (s) |");
    println!("|---|---|---|---|---|---|---|");
    let mut sums = vec![[0.0f64; 2]; 3];
    let mut cases = 0;
    for site in sites {
        let at = s
            .landmarks
            .iter()
            .find(|l| l.name == site && l.surface.as_deref() == Some("skull"))
            .unwrap()
            .point;
        for radius in [5.0, 10.0, 20.0, 30.0] {
            let holed = punch(&s.skull, &at, radius);
            let mut row = format!("| {site} | {radius} |");
            let mut seconds = 0.0;
            for (k, &m) in methods.iter().enumerate() {
                let opts = HoleOptions {
                    repair: Some(m),
                    ..Default::default()
                };
                let f = fill_holes(&holed, &opts, "phantom").unwrap();
                assert_eq!(f.holes.len(), 1, "{site} {radius}: {} holes", f.holes.len());
                let e = patch_errors(&f, &truth, "truth").unwrap()[0].unwrap();
                if site == "glabella" && radius == 20.0 && m == Repair::Implicit {
                    write_render(&f.mesh, "glabella_r20");
                }
                if k == 0 {
                    row += &format!(" {} |", f.holes[0].rim_edges);
                }
                row += &format!(" {:.3} / {:.3} |", e.mean, e.hausdorff);
                sums[k][0] += e.mean;
                sums[k][1] = sums[k][1].max(e.hausdorff);
                seconds = f.seconds;
            }
            cases += 1;
            println!("{row} {seconds:.3} |");
        }
    }
    println!(
        "| all {cases} | | | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} | |",
        sums[0][0] / cases as f64,
        sums[0][1],
        sums[1][0] / cases as f64,
        sums[1][1],
        sums[2][0] / cases as f64,
        sums[2][1]
    );
    real_scan(&methods);
    println!("\nThe phantom's scanned skull (noise 0.3 mm):");
    for &m in &methods {
        let opts = HoleOptions {
            repair: Some(m),
            ..Default::default()
        };
        let f = fill_holes(&s.skull_scan, &opts, "scan").unwrap();
        let e = patch_errors(&f, &truth, "truth").unwrap();
        let filled: Vec<String> = e
            .iter()
            .zip(&f.holes)
            .filter_map(|(e, h)| {
                e.map(|e| format!("{} edges: {:.3} / {:.3}", h.rim_edges, e.mean, e.hausdorff))
            })
            .collect();
        println!(
            "  {}: {} holes, {} filled: {}",
            m.name(),
            f.holes.len(),
            f.filled(),
            filled.join("; ")
        );
    }
}

/// A repaired surface as VTP (its `hole_patch` array) in target/holes/.
fn write_render(mesh: &masque::mesh::TriMesh, name: &str) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/holes");
    std::fs::create_dir_all(&dir).unwrap();
    masque::io::write_surface(&dir.join(format!("{name}.vtp")), mesh).unwrap();
}

/// Holes punched in the real scan (`../shared/realdata/skull_scan_defective.stl`,
/// closed: it has no holes of its own) at its extreme points along ±x, +y,
/// −y and +z, radii 2, 4 and 8 % of its bounding-box diagonal; the truth
/// is the scan itself.
fn real_scan(methods: &[Repair]) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/realdata/skull_scan_defective.stl");
    if !path.exists() {
        println!("\n(no {}: the real scan is skipped)", path.display());
        return;
    }
    let mut scan = masque::io::read_surface(&path).unwrap();
    masque::mesh::topology::merge_duplicate_vertices(&mut scan, 0.0);
    let truth = TriangleIndex::new(&scan).unwrap();
    let (lo, hi) = scan.bounds().unwrap();
    let diag = (hi - lo).norm();
    println!("\nThe real scan (diagonal {diag:.2} units), holes punched at its extremes; distances in % of the diagonal:");
    println!("| site | radius (% diag) | holes | rim edges | flat mean / max | implicit mean / max | layers mean / max |");
    println!("|---|---|---|---|---|---|---|");
    let extreme = |d: nalgebra::Vector3<f64>| {
        *scan
            .vertices
            .iter()
            .max_by(|a, b| a.coords.dot(&d).total_cmp(&b.coords.dot(&d)))
            .unwrap()
    };
    let sites = [
        ("+x", nalgebra::Vector3::x()),
        ("-x", -nalgebra::Vector3::x()),
        ("+y", nalgebra::Vector3::y()),
        ("-y", -nalgebra::Vector3::y()),
        ("+z", nalgebra::Vector3::z()),
    ];
    for (name, d) in sites {
        let at = extreme(d);
        for pct in [2.0, 4.0, 8.0] {
            let holed = punch(&scan, &at, pct / 100.0 * diag);
            let mut row = String::new();
            for (k, &m) in methods.iter().enumerate() {
                let opts = HoleOptions {
                    repair: Some(m),
                    ..Default::default()
                };
                let f = fill_holes(&holed, &opts, "real scan").unwrap();
                let e: Vec<_> = patch_errors(&f, &truth, "truth")
                    .unwrap()
                    .into_iter()
                    .flatten()
                    .collect();
                if k == 0 {
                    let edges: Vec<String> =
                        f.holes.iter().map(|h| h.rim_edges.to_string()).collect();
                    row += &format!(
                        "| {name} | {pct} | {} ({} filled) | {} |",
                        f.holes.len(),
                        f.filled(),
                        edges.join(", ")
                    );
                }
                let mean = e.iter().map(|e| e.mean).sum::<f64>() / e.len().max(1) as f64;
                let max = e.iter().map(|e| e.hausdorff).fold(0.0, f64::max);
                row += &format!(" {:.3} / {:.3} |", 100.0 * mean / diag, 100.0 * max / diag);
                if name == "+z" && pct == 8.0 && m == Repair::Implicit {
                    write_render(&f.mesh, "real_scan_top_8pct");
                }
            }
            println!("{row}");
        }
    }
}
