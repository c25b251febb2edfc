//! Issue 22: a command killed mid-run (SIGKILL) leaves nothing that looks
//! finished. `wrap --series` stages its frames in a hidden sibling folder
//! and writes `--out` last; `osteotomy` stages its folder; `loo` writes
//! loo.json last, `reconstruct` report.json. Each is killed at several
//! moments and its outputs checked: absent, the earlier run's whole, or
//! this run's whole.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn start(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

fn finish(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Kill `child` once `ready` holds (or it exits first); whether it was
/// killed while running.
fn kill_when(mut child: Child, ready: impl Fn() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(120) {
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        if ready() {
            child.kill().unwrap();
            child.wait().unwrap();
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("the command neither reached the point nor ended");
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn database(d: &Path) -> PathBuf {
    let db = d.join("db");
    finish(&[
        "phantom",
        "--subjects",
        "3",
        "--level",
        "3",
        "--out",
        s(&db),
    ]);
    db
}

#[test]
fn a_killed_wrap_series_leaves_no_finished_looking_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = database(d);
    let scan = db.join("S00/skull_scan.stl");
    let (out, series) = (d.join("w.vtp"), d.join("series"));
    let args = [
        "wrap",
        "--input",
        s(&scan),
        "--resolution",
        "4",
        "--series",
        s(&series),
        "--out",
        s(&out),
    ];
    // The staging folder of a run: `.series.partial-<pid>`.
    let frame = || {
        std::fs::read_dir(d).unwrap().flatten().any(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".series.partial-")
                && e.path().join("gamma_003.vtp").exists()
        })
    };
    let partials = || {
        std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .filter(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with(".series.partial-")
            })
            .count()
    };
    // Killed with frames written: no series, no surface, no report.
    assert!(kill_when(start(&args), frame));
    assert!(!series.exists() && !out.exists() && !d.join("w.vtp.report.json").exists());
    // A whole run, then one killed mid-way: the whole one stays as it was.
    finish(&args);
    let whole = listing(&series);
    assert!(
        whole.contains(&"wrapped.vtp".to_string()) && whole.len() > 5,
        "{whole:?}"
    );
    let before = std::fs::read(&out).unwrap();
    assert!(kill_when(start(&args), frame));
    assert_eq!(listing(&series), whole);
    assert_eq!(std::fs::read(&out).unwrap(), before);
    // The next run removes what the killed one left, and a stale
    // sibling's files never reach the series.
    assert_eq!(partials(), 1);
    let stale = d.join(".series.partial-999999999");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("junk.vtp"), b"junk").unwrap();
    finish(&args);
    assert_eq!(partials(), 0);
    assert!(!listing(&series).contains(&"junk.vtp".to_string()));
}

#[test]
fn a_killed_osteotomy_loo_or_reconstruct_leaves_no_finished_looking_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = database(d);
    let plan = Path::new(env!("CARGO_MANIFEST_DIR")).join("plans/lefort1_advance5.toml");
    let out = d.join("ost");
    let (mask, lms) = (db.join("S00/mask.vtu"), db.join("S00/landmarks.csv"));
    let args = [
        "osteotomy",
        "--mask",
        s(&mask),
        "--plan",
        s(&plan),
        "--landmarks",
        s(&lms),
        "--out",
        s(&out),
    ];
    // Whole, or nothing: report.json and every file it names, or no folder.
    let whole_or_nothing = |out: &Path| {
        if !out.exists() {
            return;
        }
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).expect("report.json"))
                .unwrap();
        for f in r["files"].as_array().unwrap() {
            assert!(Path::new(f.as_str().unwrap()).is_file(), "{f}");
        }
    };
    // Killed while its staging folder fills: nothing at the target.
    let staging = |what: &'static str| {
        move || {
            std::fs::read_dir(d).unwrap().flatten().any(|e| {
                e.file_name().to_string_lossy().starts_with(".ost.partial-")
                    && e.path().join(what).exists()
            })
        }
    };
    assert!(kill_when(start(&args), staging("tissue.vtu")));
    assert!(!out.exists());
    // A whole run, then runs killed while writing and at moments through
    // the work: the whole folder stays as it was, or is replaced whole.
    finish(&args);
    whole_or_nothing(&out);
    let report = std::fs::read(out.join("report.json")).unwrap();
    assert!(kill_when(start(&args), staging("skin_after.vtp")));
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report);
    whole_or_nothing(&out);
    for delay_ms in [50, 150, 300, 600, 1200] {
        let t0 = Instant::now();
        let killed = kill_when(start(&args), || {
            t0.elapsed() > Duration::from_millis(delay_ms)
        });
        assert!(out.exists());
        whole_or_nothing(&out);
        if !killed {
            break;
        }
    }
    // loo: loo.json only once every fold is measured.
    let loo = d.join("loo");
    let args = ["loo", "--db", s(&db), "--out", s(&loo)];
    let first_unit = loo.join("cache");
    assert!(kill_when(start(&args), || listing(&first_unit).len() > 1));
    assert!(!loo.join("loo.json").exists() && !loo.join("loo.md").exists());
    finish(&args);
    assert!(loo.join("loo.json").exists());
    // reconstruct: report.json last, after every file it describes.
    let rec = d.join("rec");
    let skull = db.join("S01/skull.stl");
    let args = [
        "reconstruct",
        "--db",
        s(&db),
        "--skull",
        s(&skull),
        "--out",
        s(&rec),
    ];
    let whole_or_unfinished = || {
        if rec.join("report.json").exists() {
            for f in ["face.vtp", "face.stl", "face.png", "overlay.png"] {
                assert!(rec.join(f).is_file(), "report.json without {f}");
            }
        }
    };
    assert!(kill_when(start(&args), || listing(&rec.join("cache"))
        .len()
        > 1));
    assert!(!rec.join("report.json").exists());
    finish(&args);
    assert!(rec.join("report.json").exists());
    // A rerun empties the folder (its report first) and, finding its units
    // cached, goes straight to writing: killed as the first file goes, and
    // while the files come back.
    let files = [
        "report.json",
        "face.vtp",
        "face.stl",
        "face.png",
        "overlay.png",
    ];
    assert!(kill_when(start(&args), || files
        .iter()
        .any(|f| !rec.join(f).exists())));
    whole_or_unfinished();
    finish(&args);
    kill_when(start(&args), || {
        rec.join("face.stl").exists() && !rec.join("overlay.png").exists()
    });
    whole_or_unfinished();
    for delay_ms in [20, 60, 150, 400] {
        let t0 = Instant::now();
        if !kill_when(start(&args), || {
            t0.elapsed() > Duration::from_millis(delay_ms)
        }) {
            break;
        }
        whole_or_unfinished();
    }
    finish(&args);
    whole_or_unfinished();
    assert!(rec.join("report.json").exists());
}

/// The staging folder itself: commit over an earlier folder, a failed run
/// (dropped before commit) leaves the earlier one, a relative path, a
/// folder left aside by a commit killed half-way comes back.
#[test]
fn a_staged_folder_replaces_the_earlier_whole_or_not_at_all() {
    use masque::io::Staged;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("sub/out");
    let write = |s: &Staged, name: &str| std::fs::write(s.path().join(name), name).unwrap();
    let s = Staged::new(&out, "test", false).unwrap();
    write(&s, "a");
    assert!(!out.exists());
    assert!(!s.commit().unwrap());
    assert_eq!(listing(&out), [".masque", "a"]);
    // Dropped before commit: the earlier folder stays, the staging goes.
    let s = Staged::new(&out, "test", false).unwrap();
    write(&s, "b");
    let staging = s.path().to_path_buf();
    drop(s);
    assert!(!staging.exists());
    assert_eq!(listing(&out), [".masque", "a"]);
    // Committed over it: replaced whole.
    let s = Staged::new(&out, "test", false).unwrap();
    write(&s, "c");
    assert!(s.commit().unwrap());
    assert_eq!(listing(&out), [".masque", "c"]);
    assert_eq!(listing(&d.join("sub")), ["out"]);
    // A commit killed between its two renames left the folder aside.
    std::fs::rename(&out, d.join("sub/.out.old")).unwrap();
    let s = Staged::new(&out, "test", false).unwrap();
    assert_eq!(listing(&out), [".masque", "c"]);
    drop(s);
    // Another command's folder is refused; a relative path works.
    std::fs::create_dir_all(d.join("theirs")).unwrap();
    std::fs::write(d.join("theirs/x"), "x").unwrap();
    assert!(Staged::new(&d.join("theirs"), "test", false).is_err());
    let here = std::env::current_dir().unwrap();
    std::env::set_current_dir(d).unwrap();
    let s = Staged::new(Path::new("rel"), "test", false).unwrap();
    write(&s, "r");
    s.commit().unwrap();
    std::env::set_current_dir(here).unwrap();
    assert_eq!(listing(&d.join("rel")), [".masque", "r"]);
}
