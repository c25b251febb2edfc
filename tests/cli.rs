//! The `masque` binary: figures it prints, exit codes and no partial output on bad input.
use std::path::{Path, PathBuf};
use std::process::Command;

fn masque() -> Command {
    Command::new(env!("CARGO_BIN_EXE_masque"))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = masque().args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

struct Case {
    _dir: tempfile::TempDir,
    dir: PathBuf,
    mesh: PathBuf,
}

/// `masque generate box` of a 10 × 10 × 20 mm bar with `cells` Kuhn cubes per axis, to `path`.
fn bar_mesh(path: &Path, cells: [&str; 3]) {
    let (c, _, e) = run(&[
        "generate",
        "box",
        "--max",
        "10",
        "10",
        "20",
        "--cells",
        cells[0],
        cells[1],
        cells[2],
        "--out",
        s(path),
    ]);
    assert_eq!(c, 0, "{e}");
}

/// A 10 × 10 × 20 mm bar of 2 × 2 × 4 Kuhn cubes.
fn bar() -> Case {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_path_buf();
    let mesh = d.join("bar.vtu");
    bar_mesh(&mesh, ["2", "2", "4"]);
    Case {
        _dir: dir,
        dir: d,
        mesh,
    }
}

const UNIAXIAL: &str = r#"
[materials.default]
E = 0.003
nu = 0.45
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }
components = ["z"]
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [-1, 0, 0] } }
components = ["x"]
[[dirichlet]]
select = { half_space = { point = [0, 0, 0], normal = [0, -1, 0] } }
components = ["y"]
[[traction]]
select = { half_space = { point = [0, 0, 20], normal = [0, 0, 1] } }
vector = [0, 0, 0.0003]
"#;

#[test]
fn solve_reproduces_uniaxial_tension_exactly() {
    let c = bar();
    let prob = c.dir.join("p.toml");
    std::fs::write(&prob, UNIAXIAL).unwrap();
    let out = c.dir.join("r.vtu");
    let (code, stdout, err) = run(&[
        "solve",
        "--mesh",
        s(&c.mesh),
        "--problem",
        s(&prob),
        "--out",
        s(&out),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(j["dofs"], 3 * 3 * 3 * 5);
    // σ = 0.3 kPa, E = 3 kPa: εz = 0.1, εx = εy = −0.045; the far corner (10, 10, 20) moves most.
    let (ez, ex) = (0.1, -0.045);
    let exact = ((ez * 20.0f64).powi(2) + 2.0 * (ex * 10.0f64).powi(2)).sqrt();
    let got = j["max_displacement"].as_f64().unwrap();
    assert!((got - exact).abs() < 1e-9 * exact, "{got} vs {exact}");
    let vm = j["max_von_mises"].as_f64().unwrap();
    assert!(
        (vm - 0.0003).abs() < 1e-12,
        "von Mises of uniaxial stress is the stress: {vm}"
    );
    // The output reads back with its fields.
    let m = masque::io::read_tet_mesh(&out).unwrap();
    assert!(m.data.point("displacement").is_some() && m.data.cell("stress").is_some());
    // render colours by its cell data (uniform von Mises: one colour, the
    // middle of the map for a flat field) on the displaced boundary; a
    // scalar to warp by or an unknown name is refused.
    let png = c.dir.join("vm.png");
    let (code, _, err) = run(&[
        "render",
        s(&out),
        "--field",
        "von_mises",
        "--warp",
        "displacement",
        "--view",
        "front",
        "--size",
        "100",
        "--out",
        s(&png),
    ]);
    assert_eq!(code, 0, "{err}");
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    r.next_frame(&mut buf).unwrap();
    let mid = masque::report::render::viridis(0.5);
    let centre = &buf[3 * (50 * 125 + 50)..3 * (50 * 125 + 50) + 3];
    assert!(
        (0..3).all(|k| centre[k] <= mid[k] && centre[k] as f64 >= 0.6 * mid[k] as f64),
        "{centre:?}"
    );
    for (args, want) in [
        (vec!["--warp", "von_mises"], "no point data 'von_mises'"),
        (vec!["--field", "vonmises"], "present: displacement"),
        (vec!["--front", "+z"], "must differ"),
    ] {
        let png2 = c.dir.join("bad.png");
        let (code, _, err) = run(&[&["render", s(&out), "--out", s(&png2)][..], &args].concat());
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!png2.exists());
    }
}

#[test]
fn info_and_convert_report_numbers() {
    let c = bar();
    let (code, out, err) = run(&["info", s(&c.mesh), "--json"]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["tets"], 6 * 16);
    assert!((j["volume"].as_f64().unwrap() - 2000.0).abs() < 1e-9);
    assert_eq!(j["quality"]["inverted"], 0);
    assert_eq!(j["boundary"]["watertight"], true);
    let stl = c.dir.join("b.stl");
    let (code, _, err) = run(&["convert", s(&c.mesh), s(&stl)]);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = run(&["info", s(&stl), "--json"]);
    assert_eq!(code, 0);
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["topology"]["watertight"], true);
    assert!((j["enclosed_volume"].as_f64().unwrap() - 2000.0).abs() < 1e-3);
}

/// Run `solve` with a problem text and expect exit 2, a message containing `want`, and no output file.
fn expect_bad_problem(c: &Case, name: &str, problem: &str, want: &str) {
    let prob = c.dir.join(format!("{name}.toml"));
    std::fs::write(&prob, problem).unwrap();
    let out = c.dir.join(format!("{name}.vtu"));
    let (code, _, err) = run(&[
        "solve",
        "--mesh",
        s(&c.mesh),
        "--problem",
        s(&prob),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 2, "{name}: {err}");
    assert!(err.contains(want), "{name}: expected '{want}' in: {err}");
    assert!(!out.exists(), "{name}: output written despite the error");
}

#[test]
fn bad_problems_exit_2_without_output() {
    let c = bar();
    let mat = "[materials.default]\nE = 0.003\nnu = 0.45\n";
    let fix =
        "[[dirichlet]]\nselect = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }\n";
    expect_bad_problem(
        &c,
        "region",
        &format!("{mat}{fix}[materials.region.5]\nE = 1.0\nnu = 0.3\n"),
        "no region 5",
    );
    expect_bad_problem(
        &c,
        "label",
        &format!("{mat}[[dirichlet]]\nselect = {{ label = {{ name = \"fixed\", value = 1 }} }}\n"),
        "no point data 'fixed'",
    );
    expect_bad_problem(&c, "empty_set", &format!("{mat}[[dirichlet]]\nselect = {{ box = {{ min = [50, 50, 50], max = [60, 60, 60] }} }}\n"), "matches no node");
    expect_bad_problem(
        &c,
        "singular",
        &format!("{mat}[[traction]]\nselect = {{ all = true }}\nvector = [0, 0, 1]\n"),
        "singular",
    );
    expect_bad_problem(&c, "no_material", &fix.to_string(), "materials");
    expect_bad_problem(
        &c,
        "nu",
        &format!("[materials.default]\nE = 0.003\nnu = 0.5\n{fix}"),
        "Poisson",
    );
    expect_bad_problem(&c, "syntax", "this is [not toml", "syntax.toml");
    expect_bad_problem(
        &c,
        "no_face",
        &format!("{mat}{fix}[[pressure]]\nselect = {{ patch = 4 }}\nvalue = 1.0\n"),
        "no face patch 4",
    );
    // Found by a new user: each of these used to exit 0 with a wrong answer.
    // A NaN load gave an all-NaN solution reported as max |u| = 0.
    expect_bad_problem(
        &c,
        "nan_load",
        &format!("{mat}{fix}[[pressure]]\nselect = {{ all = true }}\nvalue = nan\n"),
        "is not finite",
    );
    expect_bad_problem(
        &c,
        "nan_disp",
        &format!("{mat}[[dirichlet]]\nselect = {{ all = true }}\ndisplacement = [nan, 0, 0]\n"),
        "is not finite",
    );
    // Two sets prescribing different values to one dof: the last one won.
    expect_bad_problem(
        &c,
        "conflict",
        &format!("{mat}{fix}[[dirichlet]]\nselect = {{ half_space = {{ point = [0, 0, 0], normal = [0, 0, -1] }} }}\ndisplacement = [1, 0, 0]\n"),
        "and 0 by dirichlet[0]",
    );
    expect_bad_problem(
        &c,
        "no_components",
        &format!("{mat}[[dirichlet]]\nselect = {{ all = true }}\ncomponents = []\n"),
        "prescribes nothing",
    );
    std::fs::write(c.dir.join("empty.txt"), "\n").unwrap();
    expect_bad_problem(
        &c,
        "empty_nodes",
        &format!("{mat}[[dirichlet]]\nselect = {{ nodes = \"empty.txt\" }}\n"),
        "lists no node",
    );
    // One fixed node leaves the rotations about it free: |u| ~ 1e13, exit 0.
    std::fs::write(c.dir.join("one.txt"), "0\n").unwrap();
    expect_bad_problem(
        &c,
        "one_node",
        &format!("{mat}[[dirichlet]]\nselect = {{ nodes = \"one.txt\" }}\n[[traction]]\nselect = {{ all = true }}\nvector = [0, 0, 0.001]\n"),
        "leave 3 rigid motion(s)",
    );
    // A blended plane is not a whole-node selection.
    expect_bad_problem(
        &c,
        "blend",
        &format!("{mat}[[dirichlet]]\nselect = {{ planes = [ {{ point = [0, 0, 10], normal = [0, 0, -1], blend = 4 }} ] }}\n"),
        "takes whole nodes",
    );
}

/// The selection vocabulary in a problem: `{ patch = k }` and a node file
/// (commas or white space) fix the same nodes as the half-space they stand
/// for, and sharp planes count nodes on the plane in, as half-spaces do.
#[test]
fn problem_selections_agree_with_each_other() {
    let c = bar();
    let m = masque::io::read_tet_mesh(&c.mesh).unwrap();
    let bottom: Vec<String> = (0..m.vertices.len())
        .filter(|&i| m.vertices[i].z.abs() < 1e-9)
        .map(|i| i.to_string())
        .collect();
    std::fs::write(c.dir.join("bottom.txt"), bottom.join(",")).unwrap();
    let mat = "[materials.default]\nE = 0.003\nnu = 0.45\n";
    let top = "[[traction]]\nselect = { half_space = { point = [0, 0, 20], normal = [0, 0, 1] } }\nvector = [0, 0, 0.001]\n";
    let solve = |name: &str, select: &str| -> String {
        let prob = c.dir.join(format!("{name}.toml"));
        std::fs::write(
            &prob,
            format!("{mat}[[dirichlet]]\nselect = {select}\n{top}"),
        )
        .unwrap();
        let out = c.dir.join(format!("{name}.vtu"));
        let (code, json, err) = run(&[
            "solve",
            "--mesh",
            s(&c.mesh),
            "--problem",
            s(&prob),
            "--out",
            s(&out),
            "--json",
        ]);
        assert_eq!(code, 0, "{name}: {err}");
        let r: serde_json::Value = serde_json::from_str(&json).unwrap();
        format!("{} {}", r["constrained_dofs"], r["max_displacement"])
    };
    let reference = solve(
        "half",
        "{ half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }",
    );
    assert_eq!(
        solve(
            "planes",
            "{ planes = [ { point = [0, 0, 0], normal = [0, 0, -1] } ] }"
        ),
        reference
    );
    assert_eq!(solve("nodes", "{ nodes = \"bottom.txt\" }"), reference);
}

#[test]
fn bad_meshes_exit_2_without_output() {
    let c = bar();
    let prob = c.dir.join("p.toml");
    std::fs::write(&prob, UNIAXIAL).unwrap();
    let bad = |name: &str, bytes: &[u8], want: &str| {
        let m = c.dir.join(name);
        std::fs::write(&m, bytes).unwrap();
        let out = c.dir.join(format!("{name}.out.vtu"));
        let (code, _, err) = run(&[
            "solve",
            "--mesh",
            s(&m),
            "--problem",
            s(&prob),
            "--out",
            s(&out),
        ]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(name) && err.contains(want),
            "{name}: expected '{want}': {err}"
        );
        assert!(!out.exists());
    };
    bad("empty.vtu", b"", "empty");
    let text = std::fs::read(&c.mesh).unwrap();
    bad("truncated.vtu", &text[..text.len() / 2], "truncated");
    let mut m = masque::io::read_tet_mesh(&c.mesh).unwrap();
    m.vertices[7].y = f64::NAN;
    masque::io::write_tet_mesh(&c.dir.join("nan.vtu"), &m).unwrap();
    bad(
        "nan.vtu",
        &std::fs::read(c.dir.join("nan.vtu")).unwrap(),
        "vertex 7 has a non-finite",
    );
    bad("inverted.vtk", b"# vtk DataFile Version 2.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 1 0 2 3\nCELL_TYPES 1\n10\n", "non-positive volume");
    // A missing file and a usage error.
    let (code, _, err) = run(&["info", "/nonexistent/file.stl"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = run(&["solve", "--mesh"]);
    assert_eq!(code, 2);
}

fn write_sphere(path: &Path, r: f64, c: [f64; 3], level: usize) {
    let mut s = masque::mesh::generate::icosphere(level);
    for p in &mut s.vertices {
        *p = nalgebra::Point3::new(c[0], c[1], c[2]) + p.coords * r;
    }
    masque::io::write_surface(path, &s).unwrap();
}

#[test]
fn geometry_commands_report_numbers_and_refuse_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (outer, inner, far) = (d.join("outer.stl"), d.join("inner.stl"), d.join("far.stl"));
    write_sphere(&outer, 10.0, [0.0; 3], 4);
    write_sphere(&inner, 6.0, [0.0; 3], 4);
    write_sphere(&far, 6.0, [30.0, 0.0, 0.0], 2);
    // distance: D between concentric spheres is the radius gap.
    let (code, out, err) = run(&[
        "distance",
        s(&outer),
        s(&inner),
        "--json",
        "--out",
        s(&d.join("map.vtp")),
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let dab = j["a_to_b"]["discrepancy"].as_f64().unwrap();
    assert!((dab - 4.0).abs() < 0.05, "{dab}");
    let map = masque::io::read_surface(&d.join("map.vtp")).unwrap();
    assert!(map.data.point("signed_distance").is_some() && map.data.point("error_mm").is_some());
    // sdf of a mask: inside the outer sphere, outside the inner one.
    let vti = d.join("mask.vti");
    let (code, out, err) = run(&[
        "sdf",
        "--surface",
        s(&outer),
        "--outside-of",
        s(&inner),
        "--spacing",
        "1",
        "--json",
        "--out",
        s(&vti),
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    // Deepest tissue point is midway: −2 (polyhedral spheres: a little less).
    assert!((j["min"].as_f64().unwrap() + 2.0).abs() < 0.1, "{j}");
    assert!(vti.exists());
    // Bad inputs: exit 2, no output.
    let bad = |args: &[&str], out: &Path, want: &str| {
        let (code, _, err) = run(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected '{want}' in {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    };
    let o = d.join("x.vti");
    bad(
        &[
            "sdf",
            "--surface",
            s(&outer),
            "--outside-of",
            s(&far),
            "--spacing",
            "1",
            "--out",
            s(&o),
        ],
        &o,
        "not nested",
    );
    bad(
        &[
            "sdf",
            "--surface",
            s(&outer),
            "--spacing",
            "0.0001",
            "--out",
            s(&o),
        ],
        &o,
        "GiB",
    );
    let empty = d.join("empty.stl");
    std::fs::write(&empty, b"").unwrap();
    bad(
        &[
            "sdf",
            "--surface",
            s(&empty),
            "--spacing",
            "1",
            "--out",
            s(&o),
        ],
        &o,
        "empty",
    );
    let open = d.join("open.obj");
    std::fs::write(&open, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    bad(
        &[
            "sdf",
            "--surface",
            s(&open),
            "--sign",
            "pseudonormal",
            "--spacing",
            "0.1",
            "--out",
            s(&o),
        ],
        &o,
        "closed",
    );
    let nan = d.join("nan.obj");
    std::fs::write(&nan, b"v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n").unwrap();
    let m = d.join("m.vtp");
    bad(
        &["distance", s(&nan), s(&outer), "--out", s(&m)],
        &m,
        "non-finite",
    );
    let al = d.join("al.stl");
    bad(
        &[
            "align",
            "--moving",
            s(&empty),
            "--fixed",
            s(&outer),
            "--out",
            s(&al),
        ],
        &al,
        "empty",
    );
}

#[test]
fn wrap_refuses_inputs_that_enclose_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = |name: &str, text: &str, want: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let out = dir.path().join(format!("{name}.wrapped.stl"));
        let (code, _, err) = run(&["wrap", "--input", s(&p), "--out", s(&out)]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(name) && err.contains(want),
            "{name}: expected '{want}': {err}"
        );
        assert!(!out.exists());
    };
    bad("empty.stl", "", "empty");
    bad("one.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "flat");
    bad(
        "line.obj",
        "v 0 0 0\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf 1 2 3\nf 2 3 4\n",
        "flat",
    );
    bad(
        "nan.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 nan\nf 1 2 3\nf 1 2 4\n",
        "non-finite",
    );
    bad(
        "cloud.ply",
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n",
        "no triangles",
    );
}

/// The boundary of the box [lo, hi] as an OBJ (12 triangles, outward), with
/// the face `skip` (0..6) left out when given (an open target).
fn cube_obj(lo: [f64; 3], hi: [f64; 3], skip: Option<usize>) -> String {
    let mut s = String::new();
    for z in [lo[2], hi[2]] {
        for y in [lo[1], hi[1]] {
            for x in [lo[0], hi[0]] {
                s += &format!("v {x} {y} {z}\n");
            }
        }
    }
    // Vertex i = x + 2y + 4z (1-based in OBJ); two triangles per face, outward.
    let faces = [
        [[1, 3, 4], [1, 4, 2]], // z = lo
        [[5, 6, 8], [5, 8, 7]], // z = hi
        [[1, 2, 6], [1, 6, 5]], // y = lo
        [[3, 7, 8], [3, 8, 4]], // y = hi
        [[1, 5, 7], [1, 7, 3]], // x = lo
        [[2, 4, 8], [2, 8, 6]], // x = hi
    ];
    for (k, f) in faces.iter().enumerate() {
        if Some(k) != skip {
            for t in f {
                s += &format!("f {} {} {}\n", t[0], t[1], t[2]);
            }
        }
    }
    s
}

#[test]
fn match_moves_a_box_onto_a_box_and_refuses_bad_targets() {
    let c = bar();
    let d = &c.dir;
    let write = |name: &str, text: String| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // An 11 × 11 × 16 box around the middle of a 10 × 10 × 20 bar (finer than
    // the fixture's): the bar must shrink along z and grow along x, y onto it.
    let bar = d.join("fine.vtu");
    bar_mesh(&bar, ["6", "6", "12"]);
    let target = write(
        "cube.obj",
        cube_obj([-0.5, -0.5, 2.0], [10.5, 10.5, 18.0], None),
    );
    let out = d.join("m.vtu");
    let (code, stdout, err) = run(&[
        "match",
        "--template",
        s(&bar),
        "--target-surface",
        s(&target),
        "--out",
        s(&out),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["inverted"], 0);
    let (e0, e) = (
        r["initial_error"].as_f64().unwrap(),
        r["final_error"].as_f64().unwrap(),
    );
    // Sharp edges and corners: the smooth elastic field rounds them a little.
    assert!(e0 > 1.0 && e < 0.25 * e0, "{e0} → {e}");
    assert!(out.exists());
    // Side files are named <out>.<what> (one convention for every command).
    for side in ["m.vtu.report.json", "m.vtu.convergence.png"] {
        assert!(d.join(side).exists(), "{side}");
    }
    // Far away, no --align: refused with the advice; with --align it runs.
    let far = write("far.obj", cube_obj([100.0; 3], [112.0; 3], None));
    let out2 = d.join("far.vtu");
    let args = [
        "match",
        "--template",
        s(&bar),
        "--target-surface",
        s(&far),
        "--out",
        s(&out2),
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--align"), "{err}");
    assert!(!out2.exists());
    let (code, _, err) = run(&[&args[..], &["--align"]].concat());
    assert_eq!(code, 0, "{err}");
    // An open target with pseudonormal signs: refused, naming the file.
    let open = write(
        "open.obj",
        cube_obj([-1.0, -1.0, 4.0], [11.0, 11.0, 16.0], Some(2)),
    );
    let out3 = d.join("open.vtu");
    let (code, _, err) = run(&[
        "match",
        "--template",
        s(&bar),
        "--target-surface",
        s(&open),
        "--out",
        s(&out3),
        "--sign",
        "pseudonormal",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("open.obj"), "{err}");
    assert!(!out3.exists());
    // A template with an inverted tet: refused at reading, naming the file.
    let inv = d.join("inverted.vtu");
    let p = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let m = masque::mesh::TetMesh::new(
        p.iter().map(|&c| nalgebra::Point3::from(c)).collect(),
        vec![[0, 2, 1, 3]],
    );
    masque::io::write_tet_mesh(&inv, &m).unwrap();
    let out4 = d.join("inv_out.vtu");
    let (code, _, err) = run(&[
        "match",
        "--template",
        s(&inv),
        "--target-surface",
        s(&target),
        "--out",
        s(&out4),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("inverted.vtu") && err.contains("inverted"),
        "{err}"
    );
    assert!(!out4.exists());
}

/// `masque osteotomy` on a small phantom: a Le Fort I advancement writes
/// its outputs, with the segment moved exactly and the skin following;
/// bad plans and masks are refused (exit 2, the reason named, nothing written).
#[test]
fn osteotomy_predicts_the_skin_and_refuses_bad_plans() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = d.join("db");
    let (c, _, e) = run(&[
        "phantom",
        "--subjects",
        "1",
        "--level",
        "3",
        "--out",
        s(&db),
    ]);
    assert_eq!(c, 0, "{e}");
    let mask = db.join("S00/mask.vtu");
    let lms = db.join("S00/landmarks.csv");
    // --layers: three prism layers instead of the level's two, 3/2 the tets; 0 refused.
    let db3 = d.join("db3");
    let (c, _, e) = run(&[
        "phantom",
        "--subjects",
        "1",
        "--level",
        "3",
        "--layers",
        "3",
        "--out",
        s(&db3),
    ]);
    assert_eq!(c, 0, "{e}");
    let two = masque::io::read_tet_mesh(&mask).unwrap().tets.len();
    let three = masque::io::read_tet_mesh(&db3.join("S00/mask.vtu"))
        .unwrap()
        .tets
        .len();
    assert_eq!(2 * three, 3 * two);
    let (c, _, e) = run(&[
        "phantom",
        "--subjects",
        "1",
        "--level",
        "3",
        "--layers",
        "0",
        "--out",
        s(&d.join("db0")),
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--layers must be between 1 and 12"), "{e}");
    let plan_text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("plans/lefort1_advance5.toml"),
    )
    .unwrap();
    let plan = d.join("plan.toml");
    std::fs::write(&plan, &plan_text).unwrap();
    let out = d.join("out");
    let (c, stdout, e) = run(&[
        "osteotomy",
        "--mask",
        s(&mask),
        "--plan",
        s(&plan),
        "--landmarks",
        s(&lms),
        "--out",
        s(&out),
        "--sweep",
        "maxilla.translate.y=0:4:2",
        "--json",
    ]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!((r["segments"][0]["max_bone_displacement"].as_f64().unwrap() - 5.0).abs() < 1e-9);
    let max_skin = r["max_skin_displacement"].as_f64().unwrap();
    assert!(max_skin > 2.0 && max_skin < 6.0, "{max_skin}");
    let ls = r["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["name"] == "labrale_superius")
        .unwrap();
    let ratio = ls["ratio"].as_f64().unwrap();
    assert!(ratio > 0.3 && ratio <= 1.05, "{ratio}");
    // The oral fissure is open: the lower lip stays with the mandible, the
    // solved mask has the slit's doubled nodes and its side record.
    assert!(
        r["fissure_faces"][0][1].as_u64().unwrap() > 0,
        "{}",
        r["fissure_faces"]
    );
    let li = r["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["name"] == "labrale_inferius")
        .unwrap();
    assert!(li["magnitude"].as_f64().unwrap() < 0.5, "{li}");
    let before = masque::io::read_tet_mesh(&mask).unwrap();
    let solved = masque::io::read_tet_mesh(&out.join("tissue.vtu")).unwrap();
    assert!(solved.vertices.len() > before.vertices.len());
    assert_eq!(solved.tets.len(), before.tets.len());
    assert!(solved.data.point("fissure_side_oral").is_some());
    assert!(solved.face_patches.contains(&5));
    // Every labelled face of the solved mask is a boundary face (walls of opened faces only).
    assert_eq!(
        masque::mesh::topology::boundary_faces(&solved).len(),
        solved.faces.len()
    );
    // The sweep is linear in the advancement: 4 mm gives twice the 2 mm skin motion.
    let rows = r["sweep"][1].as_array().unwrap();
    let m = |k: usize| rows[k]["max_skin_displacement"].as_f64().unwrap();
    assert!(
        m(0).abs() < 1e-12 && (m(2) - 2.0 * m(1)).abs() < 1e-9 * m(2),
        "{} {} {}",
        m(0),
        m(1),
        m(2)
    );
    for f in [
        "tissue.vtu",
        "skin_before.vtp",
        "skin_after.vtp",
        "landmarks.csv",
        "landmarks_before.mrk.json",
        "landmarks_after.mrk.json",
        "sweep.csv",
        "report.json",
        "before.png",
        "after.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The Slicer point lists hold the report's landmarks, before and after.
    let after = masque::io::landmarks::read(&out.join("landmarks_after.mrk.json")).unwrap();
    let reported = r["landmarks"].as_array().unwrap();
    assert_eq!(after.len(), reported.len());
    for (a, l) in after.iter().zip(reported) {
        assert_eq!(a.name, l["name"].as_str().unwrap());
        for k in 0..3 {
            assert_eq!(a.point[k], l["after"][k].as_f64().unwrap(), "{}", a.name);
        }
    }
    // The same landmarks given as a Slicer fiducial list (RAS, as Slicer
    // 4.6 wrote them) move the same: read in LPS, they are the same points.
    let fcsv = d.join("lms.fcsv");
    let lms_ras: String = masque::io::landmarks::read(&lms)
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let p = l.point;
            let desc = l.surface.as_deref().unwrap_or("");
            format!(
                "{i},{},{},{},0,0,0,1,1,1,0,{},{desc},\n",
                -p.x, -p.y, p.z, l.name
            )
        })
        .collect();
    std::fs::write(&fcsv, format!("# CoordinateSystem = RAS\n{lms_ras}")).unwrap();
    let (c, stdout2, e) = run(&[
        "osteotomy",
        "--mask",
        s(&mask),
        "--plan",
        s(&plan),
        "--landmarks",
        s(&fcsv),
        "--out",
        s(&d.join("out_fcsv")),
        "--no-render",
        "--json",
    ]);
    assert_eq!(c, 0, "{e}");
    let r2: serde_json::Value = serde_json::from_str(&stdout2).unwrap();
    assert_eq!(r2["landmarks"], r["landmarks"]);
    // Bad plans: exit 2, the reason, no output folder.
    let bad = |name: &str, text: &str, want: &str| {
        let p = d.join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let o = d.join(format!("out_{name}"));
        let (c, _, e) = run(&[
            "osteotomy",
            "--mask",
            s(&mask),
            "--plan",
            s(&p),
            "--out",
            s(&o),
        ]);
        assert_eq!(c, 2, "{name}: {e}");
        assert!(e.contains(want), "{name}: {e}");
        assert!(!o.exists(), "{name}: wrote {o:?}");
    };
    let head = "[materials.default]\nE = 0.003\nnu = 0.45\n";
    bad(
        "nobone",
        &format!("{head}[[segment]]\nname = \"x\"\nselect = {{ box = {{ min = [500, 500, 500], max = [600, 600, 600] }} }}\n"),
        "no bone node",
    );
    bad(
        "axis",
        &format!("{head}[[segment]]\nname = \"x\"\nselect = {{ planes = [ {{ point = [0, 0, -60], normal = [0, 0, -1] }} ] }}\nrotate = {{ angle = 5, axis = [0, 0, 0] }}\n"),
        "zero length",
    );
    bad(
        "overlap",
        &format!(
            "{plan_text}[[segment]]\nname = \"chin\"\nselect = {{ planes = [ {{ point = [0, 0, -40], normal = [0, 0, -1] }} ] }}\n"
        ),
        "overlaps segment 'maxilla'",
    );
    // A mask without the bone label: a plain box of tets.
    let boxm = d.join("box.vtu");
    bar_mesh(&boxm, ["2", "2", "4"]);
    let o = d.join("out_box");
    let (c, _, e) = run(&[
        "osteotomy",
        "--mask",
        s(&boxm),
        "--plan",
        s(&plan),
        "--out",
        s(&o),
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(
        e.contains("no boundary faces labelled skull_patch = 1"),
        "{e}"
    );
    assert!(!o.exists());
}

/// Values outside their meaning are refused before any work, not drawn or
/// wrapped into a plausible-looking file (issue 24 item 7).
#[test]
fn values_outside_their_meaning_are_refused() {
    let c = bar();
    let tet = c.dir.join("tet.obj");
    std::fs::write(
        &tet,
        "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let png = c.dir.join("r.png");
    let wrapped = c.dir.join("w.vtp");
    for (args, want) in [
        (
            vec!["render", s(&c.mesh), "--range", "2", "0", "--out", s(&png)],
            "lower first",
        ),
        (
            vec![
                "wrap",
                "--input",
                s(&tet),
                "--step",
                "5",
                "--out",
                s(&wrapped),
            ],
            "outside (0, 0.1]",
        ),
        (
            vec![
                "wrap",
                "--input",
                s(&tet),
                "--iterations",
                "0",
                "--out",
                s(&wrapped),
            ],
            "at least 1",
        ),
        (
            vec![
                "wrap",
                "--input",
                s(&tet),
                "--start-level",
                "0",
                "--out",
                s(&wrapped),
            ],
            "outside [2, resolution 5]",
        ),
        (
            vec![
                "wrap",
                "--input",
                s(&tet),
                "--start-level",
                "9",
                "--out",
                s(&wrapped),
            ],
            "start level 9",
        ),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    assert!(!png.exists() && !wrapped.exists());
}

/// A command that owns an output folder empties it when it wrote it before
/// (a rerun with fewer subjects kept S01/ beside the new S00/, and looked
/// current), refuses someone else's non-empty folder unless --force, and
/// every output's extension is checked before any work (`sdf --out g.csv`
/// wrote VTI XML); a missing output folder is created, by every command.
#[test]
fn output_folders_and_extensions_mean_what_they_say() {
    let c = bar();
    let db = c.dir.join("db");
    let phantom = |n: &str, extra: &[&str]| {
        let mut args = vec![
            "phantom",
            "--subjects",
            n,
            "--level",
            "2",
            "--out",
            s(&db),
            "--json",
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    let (code, _, err) = phantom("2", &[]);
    assert_eq!(code, 0);
    assert!(
        db.join("S01").is_dir() && !err.contains("replaced"),
        "{err}"
    );
    let (code, _, err) = phantom("1", &[]);
    assert_eq!(code, 0, "{err}");
    // The rerun says it replaced the earlier outputs.
    assert!(
        err.contains("held an earlier run's outputs: replaced"),
        "{err}"
    );
    assert!(
        db.join("S00").is_dir() && !db.join("S01").exists(),
        "a stale subject stayed"
    );
    // Someone else's folder: refused, untouched; --force replaces it.
    let mine = c.dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let (code, _, err) = run(&[
        "phantom",
        "--subjects",
        "1",
        "--level",
        "2",
        "--out",
        s(&mine),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not empty") && mine.join("notes.txt").exists(),
        "{err}"
    );
    let (code, _, err) = run(&[
        "phantom",
        "--subjects",
        "1",
        "--level",
        "2",
        "--out",
        s(&mine),
        "--force",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!mine.join("notes.txt").exists() && mine.join("db.toml").exists());
    // Extensions, refused before any work (and nothing written).
    let skull = db.join("S00/skull.stl");
    let out = |name: &str| c.dir.join(name);
    let (g, r, d, x) = (out("g.csv"), out("r.jpg"), out("d.stl"), out("x.stl"));
    for (args, want) in [
        (
            vec![
                "sdf",
                "--surface",
                s(&skull),
                "--spacing",
                "2",
                "--out",
                s(&g),
            ],
            ".vti",
        ),
        (vec!["render", s(&skull), "--out", s(&r)], ".png"),
        (
            vec!["distance", s(&skull), s(&skull), "--out", s(&d)],
            ".vtp",
        ),
        (
            vec![
                "solve",
                "--mesh",
                s(&c.mesh),
                "--problem",
                "p.toml",
                "--out",
                s(&x),
            ],
            ".vtu",
        ),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    assert!([g, r, d, x].iter().all(|p| !p.exists()));
    // A missing folder is created.
    let deep = c.dir.join("new/deeper/b.vtk");
    let (code, _, err) = run(&["convert", s(&c.mesh), s(&deep)]);
    assert_eq!(code, 0, "{err}");
    assert!(deep.exists());
}

/// Friction a new user met: `sdf --points` with a header line, `--spacing
/// -1` (parsed as a flag) and `--spacing 0` (blamed on --margin), and
/// `convert` from STL writing a soup.
#[test]
fn sdf_and_convert_take_what_users_give() {
    let c = bar();
    let tet = c.dir.join("tet.obj");
    std::fs::write(
        &tet,
        "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let stl = c.dir.join("tet.stl");
    assert_eq!(run(&["convert", s(&tet), s(&stl)]).0, 0);
    let back = c.dir.join("back.obj");
    assert_eq!(run(&["convert", s(&stl), s(&back)]).0, 0);
    let text = std::fs::read_to_string(&back).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.starts_with("v ")).count(),
        4,
        "an STL soup was written as is"
    );
    let pts = c.dir.join("p.csv");
    std::fs::write(&pts, "x,y,z\n1,1,1\n").unwrap();
    let out = c.dir.join("d.csv");
    let (code, _, err) = run(&[
        "sdf",
        "--surface",
        s(&tet),
        "--points",
        s(&pts),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let d: f64 = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(3)
        .unwrap()
        .parse()
        .unwrap();
    assert!((d + 1.0).abs() < 1e-12, "{d}");
    for h in ["-1", "0"] {
        let (code, _, err) = run(&[
            "sdf",
            "--surface",
            s(&tet),
            "--spacing",
            h,
            "--out",
            s(&c.dir.join("g.vti")),
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("positive length"), "{err}");
    }
}

/// `masque tps`: a bar warped by 8 corner landmarks moved affinely is that
/// affine map at every vertex (JSON residuals 0); a landmark file naming a
/// landmark twice, or sharing fewer than 4 names, exits 2 with no output.
#[test]
fn tps_warps_by_named_landmarks_and_refuses_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bar = d.join("bar.vtu");
    bar_mesh(&bar, ["2", "2", "4"]);
    let corners: Vec<[f64; 3]> = (0..8)
        .map(|c| {
            [
                10.0 * (c & 1) as f64,
                10.0 * ((c >> 1) & 1) as f64,
                20.0 * (c >> 2) as f64,
            ]
        })
        .collect();
    let moved = |p: &[f64; 3]| {
        [
            1.1 * p[0] + 0.1 * p[2] + 3.0,
            0.9 * p[1] - 1.0,
            p[2] + 0.05 * p[0],
        ]
    };
    let csv = |name: &str, pts: &[[f64; 3]]| {
        let mut t = String::from("name,x,y,z\n");
        for (i, p) in pts.iter().enumerate() {
            t += &format!("c{i},{},{},{}\n", p[0], p[1], p[2]);
        }
        let path = d.join(name);
        std::fs::write(&path, t).unwrap();
        path
    };
    let from = csv("from.csv", &corners);
    let to = csv("to.csv", &corners.iter().map(moved).collect::<Vec<_>>());
    let tps = |to: &Path, out: &Path, more: &[&str]| {
        let mut args = vec![
            "tps",
            "--mesh",
            s(&bar),
            "--from",
            s(&from),
            "--to",
            s(to),
            "--out",
            s(out),
        ];
        args.extend_from_slice(more);
        run(&args)
    };
    let out = d.join("warped.vtu");
    let (c, o, e) = tps(&to, &out, &["--json"]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert!(
        r["max_residual"].as_f64().unwrap() < 1e-9 && r["inverted"] == 0,
        "{o}"
    );
    let (before, after) = (
        masque::io::read_tet_mesh(&bar).unwrap(),
        masque::io::read_tet_mesh(&out).unwrap(),
    );
    for (p, q) in before.vertices.iter().zip(&after.vertices) {
        let want = moved(&[p.x, p.y, p.z]);
        assert!(
            (q - nalgebra::Point3::from(want)).norm() < 1e-6,
            "{p} → {q}"
        );
    }
    let twice = d.join("twice.csv");
    std::fs::write(
        &twice,
        "name,x,y,z\nc0,0,0,0\nc0,1,0,0\nc1,0,1,0\nc2,0,0,1\nc3,1,1,1\n",
    )
    .unwrap();
    let few = csv("few.csv", &corners[..3]);
    // The output over the input: refused, the input untouched.
    let before_bytes = std::fs::read(&bar).unwrap();
    let (c, _, e) = tps(&to, &bar, &[]);
    assert!(c == 2 && e.contains("input mesh"), "{e}");
    assert_eq!(std::fs::read(&bar).unwrap(), before_bytes);
    for bad in [&twice, &few] {
        let out2 = d.join("no.vtu");
        let (c, _, e) = tps(bad, &out2, &[]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("twice") || e.contains("in common"), "{e}");
        assert!(!out2.exists());
    }
}

/// `masque eface` on a level-3 phantom: a patient-specific mesh with
/// scores; refused with exit 2 and no output: landmark files with too few
/// names in common, a resolution coarser than the template, coincident
/// landmarks with γ 0, landmarks in other units.
#[test]
fn eface_makes_a_patient_mesh_and_refuses_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = d.join("db");
    let (c, _, e) = run(&[
        "phantom",
        "--out",
        s(&db),
        "--subjects",
        "2",
        "--level",
        "3",
    ]);
    assert_eq!(c, 0, "{e}");
    let subjects: Vec<String> = std::fs::read_dir(&db)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let (a, b) = (db.join(&subjects[0]), db.join(&subjects[1]));
    let lt = a.join("landmarks.csv");
    let eface = |lp: &Path, out: &Path, more: &[&str]| {
        let mut args = vec![
            "eface".to_string(),
            "--template".into(),
            s(&a.join("mask.vtu")).into(),
            "--patient-skin".into(),
            s(&b.join("face.stl")).into(),
            "--patient-skull".into(),
            s(&b.join("skull.stl")).into(),
            "--landmarks-template".into(),
            s(&lt).into(),
            "--landmarks-patient".into(),
            s(lp).into(),
            "--out".into(),
            s(out).into(),
        ];
        args.extend(more.iter().map(|x| x.to_string()));
        let refs: Vec<&str> = args.iter().map(|x| x.as_str()).collect();
        run(&refs)
    };
    let out = d.join("p.vtu");
    let lp = b.join("landmarks.csv");
    let mask = b.join("mask.vtu");
    let (c, o, e) = eface(&lp, &out, &["--patient-mask", s(&mask), "--json"]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&o).unwrap();
    let sc = &r["scores"];
    assert!(sc["skin"]["rms"].as_f64().unwrap() < 0.5, "{sc}");
    assert_eq!(sc["quality"]["inverted"], 0, "{sc}");
    assert!(sc["mean_recall"].as_f64().unwrap() > 0.5, "{sc}");
    let m = masque::io::read_tet_mesh(&out).unwrap();
    assert!(m.data.point("displacement").is_some() && m.data.cell("muscle").is_some());
    // Bad inputs.
    let text = std::fs::read_to_string(&lp).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let renamed: String = std::iter::once(header.to_string())
        .chain(lines.clone().map(|l| format!("x{l}")))
        .collect::<Vec<_>>()
        .join("\n");
    let few = d.join("renamed.csv");
    std::fs::write(&few, renamed).unwrap();
    let metres: String = std::iter::once(header.to_string())
        .chain(lines.clone().map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = f.len();
            let scaled: Vec<String> = f[n - 3..]
                .iter()
                .map(|v| format!("{}", v.parse::<f64>().unwrap() / 1000.0))
                .collect();
            format!("{},{}", f[..n - 3].join(","), scaled.join(","))
        }))
        .collect::<Vec<_>>()
        .join("\n");
    let m_csv = d.join("metres.csv");
    std::fs::write(&m_csv, metres).unwrap();
    let ttext = std::fs::read_to_string(&lt).unwrap();
    let mut tl: Vec<String> = ttext.lines().map(String::from).collect();
    tl[2] = {
        let first: Vec<&str> = tl[1].split(',').collect();
        let second: Vec<&str> = tl[2].split(',').collect();
        format!("{},{},{}", second[0], second[1], first[2..].join(","))
    };
    let coincident = d.join("coincident.csv");
    std::fs::write(&coincident, tl.join("\n")).unwrap();
    for (lp, more, says) in [
        (&few, vec![], "in common"),
        (&lp, vec!["--resolution", "500"], "resolution"),
        (&m_csv, vec![], "units"),
    ] {
        let no = d.join("no.vtu");
        let (c, _, e) = eface(lp, &no, &more);
        assert!(c == 2 && e.contains(says), "{says}: {c} {e}");
        assert!(!no.exists());
    }
    // Two template landmarks at one point, no smoothing: a singular spline.
    let no = d.join("no.vtu");
    let (ma, fb, kb) = (a.join("mask.vtu"), b.join("face.stl"), b.join("skull.stl"));
    let (c, _, e) = run(&[
        "eface",
        "--template",
        s(&ma),
        "--patient-skin",
        s(&fb),
        "--patient-skull",
        s(&kb),
        "--landmarks-template",
        s(&coincident),
        "--landmarks-patient",
        s(&lp),
        "--gamma",
        "0",
        "--out",
        s(&no),
    ]);
    assert!(c == 2 && e.contains("coincide"), "{c} {e}");
    assert!(!no.exists());
    // Skin and skull swapped: the mesh would come out inside out.
    let (c, _, e) = run(&[
        "eface",
        "--template",
        s(&ma),
        "--patient-skin",
        s(&kb),
        "--patient-skull",
        s(&fb),
        "--landmarks-template",
        s(&lt),
        "--landmarks-patient",
        s(&lp),
        "--out",
        s(&no),
    ]);
    assert!(c == 2 && e.contains("enclose"), "{c} {e}");
    assert!(!no.exists());
    // The output over the patient's own mask: refused, the mask untouched.
    let before = std::fs::read(&mask).unwrap();
    let (c, _, e) = eface(&lp, &mask, &["--patient-mask", s(&mask)]);
    assert!(c == 2 && e.contains("--patient-mask"), "{c} {e}");
    assert_eq!(std::fs::read(&mask).unwrap(), before);
    // One patient landmark (the first, vertex, on top of the skull) 15 mm
    // above its surface: run, and said.
    let shifted: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i != 1 {
                return l.to_string();
            }
            let mut f: Vec<String> = l.split(',').map(String::from).collect();
            let n = f.len();
            f[n - 1] = format!("{}", f[n - 1].parse::<f64>().unwrap() + 15.0);
            f.join(",")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let off = d.join("off.csv");
    std::fs::write(&off, shifted).unwrap();
    let (c, o, e) = eface(&off, &d.join("off.vtu"), &["--json"]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert!(
        r["warnings"].to_string().contains("mm from the patient"),
        "{}",
        r["warnings"]
    );
    // Another subject's landmarks for the patient (most off its surfaces),
    // and a decimal comma in a row: refused.
    let (c, _, e) = eface(&lt, &d.join("other.vtu"), &[]);
    assert!(
        c == 2 && e.contains("patient landmarks lie more than"),
        "{c} {e}"
    );
    let comma = d.join("comma.csv");
    std::fs::write(
        &comma,
        format!("{}\n{},1\n", text.trim_end(), lines.clone().next().unwrap()),
    )
    .unwrap();
    let (c, _, e) = eface(&comma, &d.join("comma.vtu"), &[]);
    assert!(c == 2 && e.contains("decimal comma"), "{c} {e}");
    // A negative γ is our refusal, not clap's.
    let (c, _, e) = eface(&lp, &d.join("neg.vtu"), &["--gamma", "-1"]);
    assert!(c == 2 && e.contains("γ"), "{c} {e}");
    // The resolution study (seed 000 Fig. 6): a table with a row per
    // resolution, JSON that says so; a typo in the list is refused.
    let table = d.join("res.md");
    let (c, o, e) = run(&[
        "eface-resolution",
        "--database",
        s(&db),
        "--resolutions",
        "3,20",
        "--out",
        s(&table),
        "--json",
    ]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(r["rows"].as_array().unwrap().len(), 2, "{r}");
    assert!(
        r["rows"][1]["samples"].as_u64() < r["rows"][0]["samples"].as_u64(),
        "{r}"
    );
    assert_eq!(
        std::fs::read_to_string(&table)
            .unwrap()
            .matches("\n| ")
            .count(),
        3
    );
    // The table over a database file, or in a mesh format: refused, the file kept.
    let coarse_to = |out: &str| {
        run(&[
            "eface-resolution",
            "--database",
            s(&db),
            "--resolutions",
            "20",
            "--out",
            out,
        ])
    };
    let before = std::fs::read(&lp).unwrap();
    for (out, says) in [(s(&lp), "database's file"), ("t.vtu", "must end in")] {
        let (c, _, e) = coarse_to(out);
        assert!(c == 2 && e.contains(says), "{out}: {c} {e}");
    }
    assert_eq!(std::fs::read(&lp).unwrap(), before);
    let table_csv = d.join("res.csv");
    let (c, _, e) = coarse_to(s(&table_csv));
    assert_eq!(c, 0, "{e}");
    let t = std::fs::read_to_string(&table_csv).unwrap();
    assert!(
        t.starts_with("resolution_mm,samples,") && t.lines().count() == 2,
        "{t}"
    );
    for (list, says) in [("3,x", "not a number"), ("3,3", "twice"), ("0", "> 0")] {
        let (c, _, e) = run(&[
            "eface-resolution",
            "--database",
            s(&db),
            "--resolutions",
            list,
        ]);
        assert!(c == 2 && e.contains(says), "{list}: {c} {e}");
    }
    let (c, _, e) = run(&[
        "eface-resolution",
        "--database",
        s(&db),
        "--patient",
        &subjects[0],
    ]);
    assert!(c == 2 && e.contains("template"), "{c} {e}");
}

/// `masque quality` reports what `mesh::quality` computes, and counts an
/// inverted tet instead of refusing the mesh.
#[test]
fn quality_reports_shape_and_counts_inverted_tets() {
    let dir = tempfile::tempdir().unwrap();
    let bar = dir.path().join("bar.vtu");
    bar_mesh(&bar, ["2", "2", "4"]);
    let (c, o, e) = run(&["quality", s(&bar), "--json"]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&o).unwrap();
    let m = masque::io::read_tet_mesh(&bar).unwrap();
    let q = masque::mesh::quality::tet_quality(&m);
    assert_eq!(r["inverted"], 0);
    assert!(
        (r["mean_shape"].as_f64().unwrap() - q.mean_shape).abs() < 1e-12,
        "{o}"
    );
    let mut bad = m.clone();
    bad.tets[0].swap(0, 1);
    let flipped = dir.path().join("flipped.vtu");
    masque::io::write_tet_mesh(&flipped, &bad).unwrap();
    let (c, o, e) = run(&["quality", s(&flipped), "--json"]);
    assert_eq!(c, 0, "{e}");
    let r: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(r["inverted"], 1, "{o}");
    let (c, _, e) = run(&["quality", s(&dir.path().join("missing.vtu"))]);
    assert!(c == 2 && e.contains("missing.vtu"), "{c} {e}");
}

/// `masque laplacian` moves handles on a sphere to their targets (a
/// translation of all of them moves every vertex by it), `masque pca train`
/// and `predict` round-trip a model; bad input exits 2 and writes nothing.
#[test]
fn laplacian_and_pca_commands() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sphere = d.join("sphere.stl");
    write_sphere(&sphere, 50.0, [0.0; 3], 3);
    let write = |name: &str, rows: &[(&str, [f64; 3])]| {
        let mut t = String::from("name,x,y,z\n");
        for (n, p) in rows {
            t += &format!("{n},{},{},{}\n", p[0], p[1], p[2]);
        }
        std::fs::write(d.join(name), t).unwrap();
        d.join(name)
    };
    let at = [
        ("a", [50.0, 0.0, 0.0]),
        ("b", [0.0, 50.0, 0.0]),
        ("c", [0.0, 0.0, 50.0]),
        ("d", [-50.0, 0.0, 0.0]),
    ];
    let moved: Vec<(&str, [f64; 3])> = at
        .iter()
        .map(|(n, p)| (*n, [p[0] + 3.0, p[1], p[2] - 2.0]))
        .collect();
    let handles = write("handles.csv", &at);
    let targets = write("targets.csv", &moved);
    let out = d.join("moved.vtp");
    let (c, o, e) = run(&[
        "laplacian",
        "--mesh",
        s(&sphere),
        "--handles",
        s(&handles),
        "--targets",
        s(&targets),
        "--out",
        s(&out),
        "--json",
    ]);
    assert_eq!(c, 0, "{e}");
    let j: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(j["handles"], 4);
    // The STL soup's corners are joined first: compare with the joined input.
    let mut before = masque::io::read_surface(&sphere).unwrap();
    masque::mesh::topology::merge_duplicate_vertices(&mut before, 0.0);
    let after = masque::io::read_surface(&out).unwrap();
    assert_eq!(after.vertices.len(), before.vertices.len());
    let worst = after
        .vertices
        .iter()
        .zip(&before.vertices)
        .map(|(a, b)| (a - b - nalgebra::Vector3::new(3.0, 0.0, -2.0)).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
    // A handle off the surface, a target without a handle: exit 2, no output.
    let far = write("far.csv", &[("a", [90.0, 0.0, 0.0])]);
    let extra = write("extra.csv", &[("a", [1.0, 0.0, 0.0]), ("zz", [0.0; 3])]);
    for (h, t, want) in [
        (&far, &far, "off the surface"),
        (&handles, &extra, "zz names no handle"),
    ] {
        let bad = d.join("bad.vtp");
        let (c, _, e) = run(&[
            "laplacian",
            "--mesh",
            s(&sphere),
            "--handles",
            s(h),
            "--targets",
            s(t),
            "--out",
            s(&bad),
        ]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains(want), "{e}");
        assert!(!bad.exists());
    }
    // PCA: two patients moved differently; t = 0 predicts the mean.
    let post2: Vec<(&str, [f64; 3])> = at
        .iter()
        .map(|(n, p)| (*n, [p[0] + 1.0, p[1], p[2]]))
        .collect();
    write("post2.csv", &post2);
    std::fs::write(
        d.join("pairs.csv"),
        "pre,post\nhandles.csv,targets.csv\nhandles.csv,post2.csv\n",
    )
    .unwrap();
    let model = d.join("model.json");
    let (c, o, e) = run(&[
        "pca",
        "train",
        "--pairs",
        s(&d.join("pairs.csv")),
        "--out",
        s(&model),
    ]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("2 patients, 4 landmarks, 1 modes"), "{o}");
    let pred = d.join("pred.vtp");
    let lm = d.join("pred.csv");
    let (c, _, e) = run(&[
        "pca",
        "predict",
        "--model",
        s(&model),
        "--face",
        s(&sphere),
        "--landmarks",
        s(&handles),
        "--t",
        "0",
        "--handle-weight",
        "1e4",
        "--out",
        s(&pred),
        "--landmarks-out",
        s(&lm),
    ]);
    assert_eq!(c, 0, "{e}");
    let got = masque::io::landmarks::read_csv(&lm).unwrap();
    assert!(
        (got[0].point - nalgebra::Point3::new(52.0, 0.0, -1.0)).norm() < 1e-9,
        "{:?}",
        got[0]
    );
    for args in [vec!["--t", "4"], vec!["--beta", "1,2"]] {
        let bad = d.join("bad2.vtp");
        let mut a = vec![
            "pca",
            "predict",
            "--model",
            s(&model),
            "--face",
            s(&sphere),
            "--landmarks",
            s(&handles),
            "--out",
            s(&bad),
        ];
        a.extend(args);
        let (c, _, e) = run(&a);
        assert_eq!(c, 2, "{e}");
        assert!(!bad.exists());
    }
    let (c, _, e) = run(&[
        "pca",
        "predict",
        "--model",
        s(&d.join("pairs.csv")),
        "--face",
        s(&sphere),
        "--landmarks",
        s(&handles),
        "--out",
        s(&d.join("x.vtp")),
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("not a masque PCA model"), "{e}");
    // A study too small for its groups.
    let (c, _, e) = run(&["pca", "study", "--patients", "4"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("at least two patients besides a group"), "{e}");
}

/// `masque features` on a phantom face: 29 points in a CSV and a picture;
/// a sphere (no face) and parallel axes exit 2 and write nothing.
#[test]
fn features_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = d.join("db");
    // Level 3's edges (about 5 mm) are too coarse for the lips' curvature.
    let (c, _, e) = run(&[
        "phantom",
        "--subjects",
        "1",
        "--level",
        "4",
        "--out",
        s(&db),
    ]);
    assert_eq!(c, 0, "{e}");
    let face = db.join("S00").join("face.stl");
    let (out, png) = (d.join("t.csv"), d.join("t.png"));
    let (c, o, e) = run(&[
        "features",
        "--face",
        s(&face),
        "--out",
        s(&out),
        "--png",
        s(&png),
    ]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("29 points"), "{o}");
    let rows = std::fs::read_to_string(&out).unwrap();
    assert_eq!(rows.lines().count(), 30, "{rows}");
    assert!(rows.contains("\nc1,") && rows.contains("\nf5,"));
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let sphere = d.join("sphere.stl");
    write_sphere(&sphere, 80.0, [0.0; 3], 4);
    let bad = d.join("bad.csv");
    let (c, _, e) = run(&["features", "--face", s(&sphere), "--out", s(&bad)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("sphere.stl") && e.contains("curvature"), "{e}");
    let (c, _, e) = run(&[
        "features",
        "--face",
        s(&face),
        "--out",
        s(&bad),
        "--up",
        "+y",
    ]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("perpendicular"), "{e}");
    assert!(!bad.exists());
}
