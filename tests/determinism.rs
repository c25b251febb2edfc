//! The same inputs give the same outputs, byte for byte, for any thread
//! count: an elasticity solve and a matching in rayon pools of 1, 2 and 3
//! threads, and two solves at once.

use masque::fem::{Dirichlet, Elasticity};
use masque::geometry::{Domain, Grid, SignMethod, SignedDistance};
use masque::matching::{match_shape, MatchOptions};
use masque::mesh::generate;
use nalgebra::{Point3, Vector3};

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

fn solve() -> Vec<Vector3<f64>> {
    let m = generate::box_tets(Point3::origin(), Point3::new(1.0, 1.0, 1.0), [12, 12, 12]);
    let n = m.vertices.len();
    let lame = vec![(1.0, 1.0); m.tets.len()];
    let mut el = Elasticity::new(n, &m.tets).unwrap();
    let mut bc = Dirichlet::new(n);
    for (i, p) in m.vertices.iter().enumerate() {
        if p.z < 1e-12 {
            bc.set_node(i, Vector3::zeros());
        }
    }
    let rhs: Vec<f64> = (0..3 * n).map(|i| (i % 7) as f64 * 0.01).collect();
    el.solve(&m.vertices, &lame, 0.0, rhs, &bc).unwrap()
}

#[test]
fn an_elasticity_solve_is_the_same_for_any_thread_count() {
    let one = in_pool(1, solve);
    for t in [2, 3] {
        let other = in_pool(t, solve);
        let d = one
            .iter()
            .zip(&other)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(one == other, "{t} threads: max |Δu| = {d:e}");
    }
}

fn matching() -> (Vec<Point3<f64>>, Vec<f64>) {
    let ball = generate::star_volume(&generate::icosphere(2).vertices, 2, Point3::origin());
    let mut target = generate::icosphere(3);
    for p in &mut target.vertices {
        *p = Point3::new(1.3 * p.x, 0.9 * p.y, 1.1 * p.z);
    }
    let dom = Domain::inside(SignedDistance::new(&target, SignMethod::Pseudonormal).unwrap());
    let (lo, hi) = dom.bounds();
    let grid = Grid::sample(|p| dom.distance(p), &lo, &hi, 0.05, 0.3).unwrap();
    let opts = MatchOptions {
        max_iterations: 15,
        ..Default::default()
    };
    let m = match_shape(&ball, &grid, &opts, &|_| {}).unwrap();
    let j = m.report.history.iter().map(|h| h.j).collect();
    (m.mesh.vertices, j)
}

#[test]
fn a_matching_is_the_same_for_any_thread_count() {
    let one = in_pool(1, matching);
    assert!(
        one.1.len() > 5,
        "the descent ran {} iterations",
        one.1.len()
    );
    for t in [2, 3] {
        let other = in_pool(t, matching);
        assert!(one.1 == other.1, "{t} threads: J per iteration differs");
        assert!(one.0 == other.0, "{t} threads: matched positions differ");
    }
}

/// A study runs two units at once (`craniofacial::units`): two solves at
/// once must give the bits of one alone (METIS's random state is a process
/// global: two orderings at once drew from it in turns and got other
/// permutations, 1e-12 apart downstream).
#[test]
fn two_solves_at_once_give_the_bits_of_one_alone() {
    let alone = in_pool(2, solve);
    // Two threads that start together (a barrier), each solving: their
    // orderings overlap in time, as two study units' do.
    let start = std::sync::Barrier::new(2);
    let (a, b) = std::thread::scope(|s| {
        let go = || {
            start.wait();
            solve()
        };
        let (x, y) = (s.spawn(go), s.spawn(go));
        (x.join().unwrap(), y.join().unwrap())
    });
    let d = alone
        .iter()
        .zip(&a)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max);
    assert!(alone == a && alone == b, "max |Δu| = {d:e}");
}

/// Hole repair (parallel DP diagonals, fairing and projection) and MLS
/// deformation (lanes over points) give the same bits for 1, 2 and 3
/// threads.
#[test]
fn hole_repair_and_mls_are_the_same_for_any_thread_count() {
    use masque::morph::holes::{fill_holes, punch, HoleOptions, Repair};
    use masque::morph::mls::{Mls, MlsOptions, Transform};
    let repair = |r: Repair| {
        let s = generate::icosphere(4);
        let s = masque::mesh::TriMesh::new(
            s.vertices
                .iter()
                .map(|p| Point3::from(p.coords * 50.0))
                .collect(),
            s.triangles,
        );
        let holed = punch(
            &punch(&s, &Point3::new(0.0, 0.0, 50.0), 12.0),
            &Point3::new(50.0, 0.0, 0.0),
            18.0,
        );
        fill_holes(
            &holed,
            &HoleOptions {
                repair: Some(r),
                ..Default::default()
            },
            "sphere",
        )
        .unwrap()
        .mesh
    };
    let deform = |t: Transform| {
        let s = generate::icosphere(5);
        let from: Vec<Point3<f64>> = s.vertices.iter().step_by(97).copied().collect();
        let to: Vec<Point3<f64>> = from
            .iter()
            .map(|p| p + Vector3::new(0.1 * p.y, 0.05 * p.z * p.x, -0.08))
            .collect();
        let m = Mls::new(
            &from,
            &to,
            MlsOptions {
                transform: t,
                ..Default::default()
            },
        )
        .unwrap();
        m.deform(&s.vertices).unwrap().points
    };
    for r in [Repair::Implicit, Repair::Layers] {
        let one = in_pool(1, || repair(r));
        for t in [2, 3] {
            let other = in_pool(t, || repair(r));
            assert!(
                one.vertices == other.vertices && one.triangles == other.triangles,
                "{r:?}, {t} threads"
            );
        }
    }
    for tr in [Transform::Affine, Transform::Rigid] {
        let one = in_pool(1, || deform(tr));
        for t in [2, 3] {
            assert!(one == in_pool(t, || deform(tr)), "{tr:?}, {t} threads");
        }
    }
}

/// A Laplacian deformation of an icosphere of this level (radius 50 mm)
/// with its lowest fifth fixed and `count` handles `stride` vertices apart,
/// moved by a shear and a lift; the result's vertices and whether its factor
/// was split.
fn sphere_deformation(
    level: usize,
    weights: masque::morph::laplacian::Weights,
    count: usize,
    stride: usize,
    iterations: usize,
) -> (Vec<Point3<f64>>, bool, masque::mesh::TriMesh) {
    use masque::morph::laplacian::{Handle, Laplacian};
    let s = generate::icosphere(level);
    let s = masque::mesh::TriMesh::new(
        s.vertices
            .iter()
            .map(|p| Point3::from(p.coords * 50.0))
            .collect(),
        s.triangles,
    );
    let picked: Vec<usize> = (0..count).map(|k| k * stride).collect();
    let handles: Vec<Handle> = picked.iter().map(|&v| Handle::vertex(v)).collect();
    let targets: Vec<Point3<f64>> = picked
        .iter()
        .map(|&v| s.vertices[v] + Vector3::new(0.02 * s.vertices[v].y, 1.0, 0.0))
        .collect();
    let fixed: Vec<usize> = (0..s.vertices.len())
        .filter(|&v| s.vertices[v].z < -30.0)
        .collect();
    let mut lap = Laplacian::new(&s, weights, &handles, &fixed, 1.0).unwrap();
    let d = lap.deform(&targets, Some(iterations)).unwrap().points;
    (d, lap.separator().is_some(), s)
}

/// The rotation-aware Laplacian deformation (parallel assembly, rotations
/// in lanes, one-thread factor) and the quadric curvature give the same
/// bits for 1, 2 and 3 threads.
#[test]
fn laplacian_and_curvature_are_the_same_for_any_thread_count() {
    use masque::morph::laplacian::Weights;
    let run = || {
        let (d, _, s) = sphere_deformation(4, Weights::Cotangent, 40, 61, 3);
        (d, masque::geometry::curvature::mean_curvature(&s))
    };
    let one = in_pool(1, run);
    for t in [2, 3] {
        assert!(in_pool(t, run) == one, "{t} threads");
    }
}

/// The Laplacian's factor split in two halves and a separator (two tasks,
/// each on one thread) gives the same bits for 1, 2 and 3 threads.
#[test]
fn the_split_laplacian_is_the_same_for_any_thread_count() {
    use masque::morph::laplacian::Weights;
    let run = || sphere_deformation(6, Weights::Uniform, 30, 1361, 1);
    let one = in_pool(1, run);
    assert!(one.1, "not split");
    for t in [2, 3] {
        assert!(in_pool(t, run).0 == one.0, "{t} threads");
    }
}

/// Runs `masque args` with RAYON_NUM_THREADS = `threads`; panics with its
/// stderr when it fails.
fn masque_with_threads(threads: usize, args: &[&str]) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "masque {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Every file under `dir`, by relative path: its bytes, or for a JSON
/// report its value with the timings (keys naming seconds) taken out — the
/// one thing that may differ between runs.
fn outputs(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    fn untimed(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                // The timing keys the reports have: seconds, *_seconds,
                // *_s and timings (a new one is added here by name).
                m.retain(|k, _| {
                    !(k == "seconds"
                        || k == "timings"
                        || k.ends_with("_seconds")
                        || k.ends_with("_s"))
                });
                m.values_mut().for_each(untimed);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(untimed),
            _ => {}
        }
    }
    let mut files = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let name = p.strip_prefix(dir).unwrap().display().to_string();
            let bytes = std::fs::read(&p).unwrap();
            let bytes = if name.ends_with(".json") {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                untimed(&mut v);
                serde_json::to_vec(&v).unwrap()
            } else if name.ends_with(".md") {
                // Markdown reports print the timings.
                continue;
            } else {
                bytes
            };
            files.insert(name, bytes);
        }
    }
    files
}

/// The five commands of issue 22 (`phantom`, `solve`, `match`, `wrap`,
/// `osteotomy`) on small inputs write the same bytes with 1 and 2 threads:
/// every mesh, volume and landmark file, and every JSON report but its
/// timings.
#[test]
fn the_commands_write_the_same_bytes_for_1_and_2_threads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let plan = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("plans/lefort1_advance5.toml");
    // Both runs write into the same folder (reports name their files),
    // the first moved aside before the second.
    let o = d.join("run");
    let runs = |t: usize| -> std::path::PathBuf {
        let o = o.clone();
        let db = o.join("db");
        let run = |args: &[String]| {
            let a: Vec<&str> = args.iter().map(|x| x.as_str()).collect();
            masque_with_threads(t, &a)
        };
        let v = |x: &[&str]| x.iter().map(|y| y.to_string()).collect::<Vec<_>>();
        run(&v(&[
            "phantom",
            "--subjects",
            "2",
            "--level",
            "3",
            "--out",
            &s(&db),
        ]));
        run(&v(&[
            "generate",
            "box",
            "--max",
            "10",
            "10",
            "20",
            "--cells",
            "3",
            "3",
            "6",
            "--out",
            &s(&o.join("bar.vtu")),
        ]));
        std::fs::write(o.join("problem.toml"), PROBLEM).unwrap();
        run(&v(&[
            "solve",
            "--mesh",
            &s(&o.join("bar.vtu")),
            "--problem",
            &s(&o.join("problem.toml")),
            "--out",
            &s(&o.join("solved.vtu")),
        ]));
        run(&v(&[
            "match",
            "--template",
            &s(&db.join("S00/skull_volume.vtu")),
            "--target-surface",
            &s(&db.join("S01/skull.stl")),
            "--out",
            &s(&o.join("matched.vtu")),
        ]));
        run(&v(&[
            "wrap",
            "--input",
            &s(&db.join("S00/skull_scan.stl")),
            "--resolution",
            "3",
            "--out",
            &s(&o.join("wrapped.vtp")),
        ]));
        run(&v(&[
            "osteotomy",
            "--mask",
            &s(&db.join("S00/mask.vtu")),
            "--plan",
            &s(&plan),
            "--landmarks",
            &s(&db.join("S00/landmarks.csv")),
            "--out",
            &s(&o.join("osteotomy")),
        ]));
        o
    };
    let one = outputs(&runs(1));
    std::fs::rename(&o, d.join("one")).unwrap();
    let two = outputs(&runs(2));
    assert_eq!(
        one.keys().collect::<Vec<_>>(),
        two.keys().collect::<Vec<_>>()
    );
    assert!(one.len() >= 12, "{:?}", one.keys());
    for (name, bytes) in &one {
        assert!(
            two[name] == *bytes,
            "{name} differs between 1 and 2 threads"
        );
    }
}

const PROBLEM: &str = r#"
[materials.default]
E = 0.003
nu = 0.45
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }
[[traction]]
select = { half_space = { point = [0, 0, 20], normal = [0, 0, 1] } }
vector = [0.0001, 0, 0.0003]
"#;
