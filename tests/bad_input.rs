//! The README's bad-input table (issue 22), each row run here: the command
//! exits 2, says what is wrong (the excerpt of its message in the table),
//! names the file at fault, and writes nothing. The table in the README is
//! made from these cases: run with MASQUE_BLESS=1 to write it again after a
//! case is added or a message changes; without, a README that differs fails.

use std::path::{Path, PathBuf};
use std::process::Command;

/// One bad input: `args` (`{d}` is the fixture folder), the excerpt of the
/// message, the file the message must name (if any), the output that must
/// not appear.
struct Case {
    command: &'static str,
    input: &'static str,
    args: &'static str,
    says: &'static str,
    names: Option<&'static str>,
    output: Option<&'static str>,
}

const fn case(
    command: &'static str,
    input: &'static str,
    args: &'static str,
    says: &'static str,
    names: Option<&'static str>,
    output: Option<&'static str>,
) -> Case {
    Case {
        command,
        input,
        args,
        says,
        names,
        output,
    }
}

const CASES: &[Case] = &[
    case("info", "empty file", "info {d}/empty.stl", "the file is empty", Some("empty.stl"), None),
    case("convert", "truncated binary STL", "convert {d}/trunc.stl {d}/out.obj", "truncated or not an STL file", Some("trunc.stl"), Some("out.obj")),
    case("convert", "garbage for OBJ", "convert {d}/garbage.obj {d}/out.stl", "not a text file (OBJ is text)", Some("garbage.obj"), Some("out.stl")),
    case("convert", "NaN coordinate (PLY)", "convert {d}/nan.ply {d}/out.stl", "has a non-finite coordinate", Some("nan.ply"), Some("out.stl")),
    case("convert", "out-of-range index (OFF)", "convert {d}/range.off {d}/out.stl", "vertex index 7 out of range (3 vertices)", Some("range.off"), Some("out.stl")),
    case("convert", "a header announcing 10^9 triangles", "convert {d}/billion.stl {d}/out.obj", "announces 1000000000 triangles", Some("billion.stl"), Some("out.obj")),
    case("solve", "inverted tet", "solve --mesh {d}/inverted.vtk --problem {d}/p_ok.toml --out {d}/o.vtu", "non-positive volume", Some("inverted.vtk"), Some("o.vtu")),
    case("solve", "truncated VTU", "solve --mesh {d}/trunc.vtu --problem {d}/p_ok.toml --out {d}/o.vtu", "truncated or not a VTK XML file", Some("trunc.vtu"), Some("o.vtu")),
    case("solve", "missing label", "solve --mesh {d}/bar.vtu --problem {d}/p_label.toml --out {d}/o.vtu", "the mesh has no point data 'fixed'", Some("p_label.toml"), Some("o.vtu")),
    case("solve", "absurd parameter (E < 0)", "solve --mesh {d}/bar.vtu --problem {d}/p_E.toml --out {d}/o.vtu", "Young's modulus E = -1 must be positive", Some("p_E.toml"), Some("o.vtu")),
    case("solve", "NaN load", "solve --mesh {d}/bar.vtu --problem {d}/p_nan.toml --out {d}/o.vtu", "is not finite", Some("p_nan.toml"), Some("o.vtu")),
    case("sdf", "open surface where a closed one is needed", "sdf --surface {d}/open.obj --sign pseudonormal --spacing 1 --out {d}/s.vti", "need a closed, manifold, consistently oriented surface", Some("open.obj"), Some("s.vti")),
    case("sdf", "absurd parameter (spacing 0)", "sdf --surface {d}/db/S00/skull.stl --spacing 0 --out {d}/s.vti", "the grid spacing must be a positive length", None, Some("s.vti")),
    case("match", "NaN coordinate in the target", "match --template {d}/db/S00/skull_volume.vtu --target-surface {d}/nan.ply --out {d}/m.vtu", "has a non-finite coordinate", Some("nan.ply"), Some("m.vtu")),
    case("match", "target in other units (metres)", "match --template {d}/db/S00/skull_volume.vtu --target-surface {d}/skull_m.stl --out {d}/m.vtu", "they are not aligned; align them first", None, Some("m.vtu")),
    case("wrap", "empty file", "wrap --input {d}/empty.stl --out {d}/w.vtp", "the file is empty", Some("empty.stl"), Some("w.vtp")),
    case("wrap", "absurd parameter (--step 5)", "wrap --input {d}/db/S00/skull_scan.stl --step 5 --out {d}/w.vtp", "step 5 is outside (0, 0.1]", None, Some("w.vtp")),
    case("osteotomy", "missing label (skull_patch)", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/plan_label.toml --out {d}/ost", "no boundary faces labelled skull_patch = 9", Some("plan_label.toml"), Some("ost")),
    case("osteotomy", "garbage plan", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/garbage.toml --out {d}/ost", "expected", Some("garbage.toml"), Some("ost")),
    case("osteotomy", "NaN landmark", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/plan.toml --landmarks {d}/nan.csv --out {d}/ost", "coordinate 'nan' is not finite", Some("nan.csv"), Some("ost")),
    case("osteotomy", "Slicer markups with no control points", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/plan.toml --landmarks {d}/empty.mrk.json --out {d}/ost", "no control points", Some("empty.mrk.json"), Some("ost")),
    case("osteotomy", "Slicer markups in an unknown coordinate system", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/plan.toml --landmarks {d}/ijk.mrk.json --out {d}/ost", "unknown coordinateSystem 'IJK'", Some("ijk.mrk.json"), Some("ost")),
    case("osteotomy", "a MeshLab point not placed", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/plan.toml --landmarks {d}/inactive.pp --out {d}/ost", "inactive (not placed in MeshLab)", Some("inactive.pp"), Some("ost")),
    case("osteotomy", "a typo in a sweep", "osteotomy --mask {d}/db/S00/mask.vtu --plan {d}/plan.toml --sweep maxila.translate.y=0:4:2 --out {d}/ost", "no segment named 'maxila'", None, Some("ost")),
    case("laplacian", "handles not on the mesh", "laplacian --mesh {d}/db/S00/face.stl --handles {d}/offmesh.csv --targets {d}/offmesh.csv --out {d}/lap.stl", "off the surface", Some("offmesh.csv"), Some("lap.stl")),
    case("features", "not a face", "features --face {d}/db/S00/skull.stl --out {d}/f.csv", "fewer than four curvature extrema", Some("skull.stl"), Some("f.csv")),
    case("phantom", "absurd parameter (--subjects 0)", "phantom --subjects 0 --out {d}/pp", "--subjects must be at least 1", None, Some("pp")),
    case("templates", "unknown subject", "templates --db {d}/db --only S07 --out {d}/t.vtu", "no subject 'S07'", Some("db.toml"), Some("t.vtu")),
    case("templates", "absurd parameter (--match-divisions 5)", "templates --db {d}/db --match-divisions 5 --out {d}/t.vtu", "give 20 to 1000", None, Some("t.vtu")),
    case("loo", "absurd parameter (ν = 0.7)", "loo --db {d}/db --out {d}/l --poisson 0.7", "must lie in (-1, 0.5)", None, Some("l")),
    case("loo", "no database", "loo --db {d}/nowhere --out {d}/l", "db.toml", Some("nowhere"), Some("l")),
    case("reconstruct", "skull in other units", "reconstruct --db {d}/db --skull {d}/skull_m.stl --out {d}/r", "other units or another pose", None, Some("r")),
];

fn masque(args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .output()
        .unwrap()
}

/// The fixture folder: a level-3 phantom and the bad files.
fn fixtures(d: &Path) {
    let run = |a: &str| {
        let o = masque(
            &a.split(' ')
                .map(|s| s.replace("{d}", d.to_str().unwrap()))
                .collect::<Vec<_>>(),
        );
        assert!(
            o.status.success(),
            "{a}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    run("phantom --subjects 3 --level 3 --out {d}/db");
    run("generate box --max 10 10 20 --cells 2 2 4 --out {d}/bar.vtu");
    let w = |name: &str, bytes: &[u8]| std::fs::write(d.join(name), bytes).unwrap();
    w("empty.stl", b"");
    let skull = std::fs::read(d.join("db/S00/skull.stl")).unwrap();
    w("trunc.stl", &skull[..300]);
    let mut billion = vec![b' '; 80];
    billion.extend_from_slice(&1_000_000_000u32.to_le_bytes());
    billion.extend_from_slice(&[0; 16]);
    w("billion.stl", &billion);
    w(
        "garbage.obj",
        &(0..200u32)
            .map(|i| (i * 97 % 251) as u8 | 0x80)
            .collect::<Vec<_>>(),
    );
    w("nan.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n");
    w("range.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
    w("inverted.vtk", b"# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 0 2 1 3\nCELL_TYPES 1\n10\n");
    let mask = std::fs::read(d.join("db/S00/mask.vtu")).unwrap();
    w("trunc.vtu", &mask[..2000]);
    w(
        "open.obj",
        b"v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\n",
    );
    let fix =
        "[[dirichlet]]\nselect = { half_space = { point = [0, 0, 0], normal = [0, 0, -1] } }\n";
    w(
        "p_ok.toml",
        format!("[materials.default]\nE = 1.0\nnu = 0.3\n{fix}").as_bytes(),
    );
    w(
        "p_E.toml",
        format!("[materials.default]\nE = -1.0\nnu = 0.3\n{fix}").as_bytes(),
    );
    w("p_nan.toml", format!("[materials.default]\nE = 1.0\nnu = 0.3\n{fix}[[traction]]\nselect = {{ half_space = {{ point = [0, 0, 20], normal = [0, 0, 1] }} }}\nvector = [0, nan, 1]\n").as_bytes());
    w("p_label.toml", b"[materials.default]\nE = 1.0\nnu = 0.3\n[[dirichlet]]\nselect = { label = { name = \"fixed\", value = 1 } }\n");
    let plan = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("plans/lefort1_advance5.toml"),
    )
    .unwrap();
    w("plan.toml", plan.as_bytes());
    w(
        "plan_label.toml",
        plan.replace("skull_patch = 1", "skull_patch = 9")
            .as_bytes(),
    );
    w("garbage.toml", b"garbage");
    w("nan.csv", b"name,x,y,z\nnasion,nan,0,0\n");
    for f in ["empty.mrk.json", "ijk.mrk.json"] {
        let from = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/landmarks")
            .join(f);
        std::fs::copy(from, d.join(f)).unwrap();
    }
    w("inactive.pp", b"<!DOCTYPE PickedPoints>\n<PickedPoints>\n <point x=\"1\" y=\"2\" z=\"3\" active=\"0\" name=\"nasion\"/>\n</PickedPoints>\n");
    w("offmesh.csv", b"name,x,y,z\nfoo,1000,1000,1000\n");
    // S01's skull in metres.
    let mut s = masque::io::read_surface(&d.join("db/S01/skull.stl")).unwrap();
    s.vertices
        .iter_mut()
        .for_each(|p| *p = nalgebra::Point3::from(p.coords * 1e-3));
    masque::io::write_surface(&d.join("skull_m.stl"), &s).unwrap();
}

fn table() -> String {
    let mut t = String::from(
        "| command | bad input | what masque says (excerpt) | exit |\n|---|---|---|---|\n",
    );
    for c in CASES {
        t.push_str(&format!(
            "| `{}` | {} | {} | 2 |\n",
            c.command,
            c.input,
            c.says.replace('|', "\\|")
        ));
    }
    t
}

const BEGIN: &str = "<!-- bad-input-table: made by tests/bad_input.rs -->\n";
const END: &str = "<!-- end of the bad-input table -->";

#[test]
fn every_bad_input_of_the_table_exits_2_naming_the_problem_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fixtures(d);
    let mut failures = Vec::new();
    for c in CASES {
        let args: Vec<String> = c
            .args
            .split(' ')
            .map(|a| a.replace("{d}", d.to_str().unwrap()))
            .collect();
        let o = masque(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        let out = c.output.map(|p| d.join(p));
        let problems: Vec<String> = [
            (o.status.code() != Some(2)).then(|| format!("exit {:?}", o.status.code())),
            (!err.contains(c.says)).then(|| format!("message lacks {:?}", c.says)),
            c.names
                .filter(|n| !err.contains(n))
                .map(|n| format!("message does not name {n}")),
            out.filter(|p: &PathBuf| p.exists())
                .map(|p| format!("{} was written", p.display())),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !problems.is_empty() {
            failures.push(format!(
                "{} ({}): {}\n  stderr: {}",
                c.command,
                c.input,
                problems.join("; "),
                err.trim()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The README's table is these cases.
    let readme_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let start = readme
        .find(BEGIN)
        .expect("README: no bad-input table marker");
    let end = start
        + readme[start..]
            .find(END)
            .expect("README: no end marker after the table's");
    let want = table();
    let have = &readme[start + BEGIN.len()..end];
    if have != want {
        if std::env::var_os("MASQUE_BLESS").is_some() {
            let new = format!("{}{BEGIN}{want}{}", &readme[..start], &readme[end..]);
            std::fs::write(&readme_path, new).unwrap();
        } else {
            panic!("README's bad-input table differs from tests/bad_input.rs (MASQUE_BLESS=1 rewrites it):\n{want}");
        }
    }
}

/// Work that would not fit in memory is refused before it starts, with the
/// figure: a grid and a refinement, under `MASQUE_MEMORY` (the job's limit
/// as a batch system sets it) and under the machine's own memory.
#[test]
fn work_beyond_the_memory_is_refused_with_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = |p: &str| d.join(p).to_str().unwrap().to_string();
    let run = |env: Option<&str>, args: &[String]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_masque"));
        c.args(args);
        if let Some(m) = env {
            c.env("MASQUE_MEMORY", m);
        }
        c.output().unwrap()
    };
    let bar = s("bar.vtu");
    let o = run(
        None,
        &[
            "generate", "box", "--max", "10", "10", "20", "--cells", "4", "4", "8", "--out", &bar,
        ]
        .map(String::from),
    );
    assert!(o.status.success());
    // 768 tets refined 4 times: 3.1 M tets, about 0.2 GiB: refused under 100 MB.
    let refine = [
        "generate",
        "refine",
        "--mesh",
        &bar,
        "--times",
        "4",
        "--out",
        &s("fine.vtu"),
    ]
    .map(String::from);
    let o = run(Some("100M"), &refine);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("4 refinements of 768 tets (3145728 tets) needs ")
            && err.contains("MiB available"),
        "{err}"
    );
    assert!(err.contains("bar.vtu"), "{err}");
    assert!(!d.join("fine.vtu").exists());
    // A size that is not one is refused, not ignored.
    let o = run(Some("8 gigs"), &refine);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("MASQUE_MEMORY=\"8 gigs\" is not a memory size"),
        "{err}"
    );
    // A grid of 10^12 nodes, on this machine's own memory.
    std::fs::write(
        d.join("tet.obj"),
        "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let sdf = [
        "sdf",
        "--surface",
        &s("tet.obj"),
        "--spacing",
        "0.001",
        "--out",
        &s("g.vti"),
    ]
    .map(String::from);
    let o = run(None, &sdf);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("grid needs") && err.contains("use a larger spacing"),
        "{err}"
    );
    assert!(!d.join("g.vti").exists());
}

/// A leave-one-out or a template set that would not fit is refused before
/// any unit, with the figure; `loo --footprint` prints that figure, which
/// is not below the peak resident set measured for the same work.
#[test]
fn a_study_beyond_the_memory_is_refused_and_its_footprint_holds_its_peak() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = |p: &str| d.join(p).to_str().unwrap().to_string();
    let run = |env: &[(&str, &str)], args: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_masque"));
        c.args(args).env("RAYON_NUM_THREADS", "1");
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    let db = s("db");
    // Level 4: the factor is most of the estimate (at level 3 the process is).
    let o = run(
        &[],
        &["phantom", "--subjects", "2", "--level", "4", "--out", &db],
    );
    assert!(o.status.success());
    let o = run(&[], &["loo", "--db", &db, "--footprint"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = |k: &str| f[k].as_f64().unwrap();
    assert_eq!(n("units_at_once"), 1.0);
    assert!(n("factor_entries") > 1e6 && n("tets") > 10000.0, "{f}");
    assert_eq!(
        n("peak_bytes"),
        n("unit_bytes") + masque::craniofacial::footprint::PROCESS_BYTES as f64
    );
    assert_eq!(f["fits"], serde_json::Value::Bool(true));
    // Refused under a limit below it: exit 2, the figure, nothing written.
    let skull = format!("{db}/S01/skull.stl");
    for cmd in [
        vec!["loo", "--db", &db, "--out", &s("loo")],
        vec!["templates", "--db", &db, "--out", &s("t.vtu")],
        vec![
            "reconstruct",
            "--db",
            &db,
            "--skull",
            &skull,
            "--out",
            &s("rec"),
        ],
    ] {
        let o = run(&[("MASQUE_MEMORY", "200M")], &cmd);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("unit(s) at once, each about")
                && err.contains("tet mask")
                && err.contains("MiB available"),
            "{err}"
        );
    }
    for out in ["loo", "t.vtu", "rec"] {
        assert!(!d.join(out).exists(), "{out}");
    }
    // The same leave-one-out run: its own peak (its rusage from wait4)
    // within the estimate, and not far below it.
    let child = Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(["loo", "--db", &db, "--out", &s("loo")])
        .env("RAYON_NUM_THREADS", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let (mut status, mut u) = (0, unsafe { std::mem::zeroed::<libc::rusage>() });
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut u) };
    assert!(pid > 0 && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0);
    let peak = u.ru_maxrss as f64 * 1024.0;
    assert!(
        peak <= n("peak_bytes") && peak > 0.6 * n("peak_bytes"),
        "measured {peak} bytes, estimated {}",
        n("peak_bytes")
    );
    // A refusal into that folder leaves the earlier run's outputs as they were.
    let before = std::fs::read(d.join("loo/loo.json")).unwrap();
    let o = run(
        &[("MASQUE_MEMORY", "200M")],
        &["loo", "--db", &db, "--out", &s("loo")],
    );
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(d.join("loo/loo.json")).unwrap(), before);
    assert!(d.join("loo/loo.md").is_file() && d.join("loo/folds").is_dir());
}
