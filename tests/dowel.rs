//! Seed 002's dowel reconstruction on a small phantom database: the CLI's
//! outputs, the leave-one-out's inequalities, and the refusals.

use masque::craniofacial::Members;
use masque::morph::dowel::{dowel_loo, DowelOptions, Method};
use std::path::Path;
use std::process::Command;

fn database(dir: &Path) -> Members {
    masque::phantom::write_database(dir, 4, 7, 3, &|_, _| {}).unwrap();
    Members::read(dir).unwrap()
}

fn masque(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every method brings the reference's face closer to the subject's than
/// it was (D, as `masque loo` measures it), in every fold; RBF passes
/// through the dowel ends.
#[test]
fn every_method_brings_the_reference_face_closer_in_every_fold() {
    let dir = tempfile::tempdir().unwrap();
    let members = database(dir.path());
    let loo = dowel_loo(
        &members,
        "S00",
        None,
        &Method::ALL,
        &DowelOptions::default(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(loo.folds.len(), 3);
    // The undeformed reference face against each subject's.
    let reference =
        masque::craniofacial::database::face_of(&members.list[0].read_mask().unwrap()).surface;
    for (k, f) in loo.folds.iter().enumerate() {
        let truth =
            masque::craniofacial::database::face_of(&members.list[k + 1].read_mask().unwrap())
                .surface;
        let index = masque::geometry::TriangleIndex::new(&truth).unwrap();
        let before = masque::geometry::distance::discrepancy(
            &reference,
            &index,
            masque::craniofacial::loo::quadrature_h(&reference),
        );
        for (m, d) in loo.methods.iter().zip(&f.predicted_to_true) {
            assert!(
                *d < 0.8 * before,
                "{}: {:?} D {d:.3} against {before:.3} undeformed",
                f.subject,
                m
            );
        }
    }
    // One fold alone (as a study's node runs it) is the same fold.
    let one = dowel_loo(
        &members,
        "S00",
        Some(&["S02".to_string()]),
        &Method::ALL,
        &DowelOptions::default(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(one.folds.len(), 1);
    assert_eq!(one.folds[0].subject, "S02");
    assert_eq!(
        one.folds[0].predicted_to_true,
        loo.folds[1].predicted_to_true
    );
    let refused = |ids: &[&str]| {
        let ids: Vec<String> = ids.iter().map(|s| s.to_string()).collect();
        dowel_loo(
            &members,
            "S00",
            Some(&ids),
            &Method::ALL,
            &DowelOptions::default(),
            &|_| {},
        )
        .unwrap_err()
        .to_string()
    };
    assert!(refused(&["S09"]).contains("S09"));
    assert!(refused(&["S01", "S01"]).contains("twice"));
    assert!(refused(&["S00"]).contains("only the reference"));
}

/// `masque depths` then `masque mls` for each method: a surface with the
/// reference's connectivity; RBF interpolates the dowel ends and MLS with
/// Wendland's weight does not; an inside-out skull gives the same face,
/// with a note.
#[test]
fn the_cli_reconstructs_and_an_inside_out_skull_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    database(dir.path());
    let d = dir.path();
    let table = d.join("depths.csv");
    let out = masque(&["depths", "--db", s(d), "--out", s(&table)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = masque::morph::dowels::read_depths(&table).unwrap();
    assert!(rows.len() >= 20, "{rows:?}");
    let skull = d.join("S01/skull.stl");
    let mut flipped = masque::io::read_surface(&skull).unwrap();
    for t in flipped.triangles.iter_mut() {
        t.swap(1, 2);
    }
    let flipped_path = d.join("flipped.stl");
    masque::io::write_surface(&flipped_path, &flipped).unwrap();
    let run = |method: &str, skull: &Path, out: &Path| {
        masque(&[
            "mls",
            "--reference",
            s(&d.join("S00/face.stl")),
            "--ref-landmarks",
            s(&d.join("S00/landmarks.csv")),
            "--skull",
            s(skull),
            "--skull-landmarks",
            s(&d.join("S01/landmarks.csv")),
            "--depths",
            s(&table),
            "--method",
            method,
            "--out",
            s(out),
            "--dowels",
            s(&d.join("dowels.csv")),
        ])
    };
    let reference = masque::io::read_surface(&d.join("S00/face.stl")).unwrap();
    for method in ["rigid", "affine", "rbf"] {
        let out = d.join(format!("{method}.stl"));
        let o = run(method, &skull, &out);
        assert!(
            o.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let face = masque::io::read_surface(&out).unwrap();
        assert_eq!(face.triangles, reference.triangles);
        let again = d.join(format!("{method}_flipped.stl"));
        let o = run(method, &flipped_path, &again);
        assert!(String::from_utf8_lossy(&o.stderr).contains("face inwards"));
        assert_eq!(
            std::fs::read(&out).unwrap(),
            std::fs::read(&again).unwrap(),
            "{method}"
        );
        let said = String::from_utf8_lossy(&o.stdout).to_string();
        if method == "rbf" {
            assert!(said.contains("largest feature-point miss 0.000"), "{said}");
        } else {
            assert!(!said.contains("largest feature-point miss 0.000"), "{said}");
        }
    }
}

/// Bad input exits 2 with the file and the problem named, and writes no
/// face: a depth table naming a landmark the skull lacks, a table in mm on
/// a skull in metres, garbage for a table, reference landmarks in cm on a
/// face in mm, a skull, its landmarks and its table all in cm against a
/// reference in mm, an option the method does not have, the output over
/// an input.
#[test]
fn bad_tables_and_units_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    database(dir.path());
    let d = dir.path();
    let skull_m = d.join("skull_m.stl");
    let mut skull = masque::io::read_surface(&d.join("S01/skull.stl")).unwrap();
    for v in skull.vertices.iter_mut() {
        *v = nalgebra::Point3::from(v.coords * 0.001);
    }
    masque::io::write_surface(&skull_m, &skull).unwrap();
    let lm_m = d.join("lm_m.csv");
    let mut lm = masque::io::landmarks::read_csv(&d.join("S01/landmarks.csv")).unwrap();
    for l in lm.iter_mut() {
        l.point = nalgebra::Point3::from(l.point.coords * 0.001);
    }
    masque::io::landmarks::write_csv(&lm_m, &lm).unwrap();
    std::fs::write(
        d.join("missing.csv"),
        "landmark,depth,sd\nnasion,4,1\nglabella,4,1\nzygion_l,6,1\nno_such_point,5,1\n",
    )
    .unwrap();
    std::fs::write(d.join("garbage.csv"), "\u{0}\u{1}binary").unwrap();
    let scaled = |from: &str, to: &str, f: f64| {
        let mut lm = masque::io::landmarks::read_csv(&d.join(from)).unwrap();
        for l in lm.iter_mut() {
            l.point = nalgebra::Point3::from(l.point.coords * f);
        }
        masque::io::landmarks::write_csv(&d.join(to), &lm).unwrap();
    };
    scaled("S00/landmarks.csv", "ref_cm.csv", 0.1);
    scaled("S01/landmarks.csv", "lm_cm.csv", 0.1);
    let mut skull_cm = masque::io::read_surface(&d.join("S01/skull.stl")).unwrap();
    for v in skull_cm.vertices.iter_mut() {
        *v = nalgebra::Point3::from(v.coords * 0.1);
    }
    masque::io::write_surface(&d.join("skull_cm.stl"), &skull_cm).unwrap();
    let cm: Vec<_> = masque::morph::dowels::parse_depths(masque::morph::dowels::PHANTOM_DEPTHS)
        .unwrap()
        .into_iter()
        .map(|r| masque::morph::dowels::Depth {
            mean: r.mean * 0.1,
            ..r
        })
        .collect();
    std::fs::write(
        d.join("depths_cm.csv"),
        masque::morph::dowels::depths_csv(&cm),
    )
    .unwrap();
    for (reference, skull, landmarks, table, extra, want) in [
        (
            "S00/landmarks.csv",
            "S01/skull.stl",
            "S01/landmarks.csv",
            Some("missing.csv"),
            "",
            "no_such_point",
        ),
        (
            "S00/landmarks.csv",
            "skull_m.stl",
            "lm_m.csv",
            None,
            "",
            "same units",
        ),
        (
            "S00/landmarks.csv",
            "S01/skull.stl",
            "S01/landmarks.csv",
            Some("garbage.csv"),
            "",
            "garbage.csv",
        ),
        (
            "ref_cm.csv",
            "S01/skull.stl",
            "S01/landmarks.csv",
            None,
            "",
            "other units",
        ),
        (
            "S00/landmarks.csv",
            "skull_cm.stl",
            "lm_cm.csv",
            Some("depths_cm.csv"),
            "",
            "not in the same units",
        ),
        (
            "S00/landmarks.csv",
            "S01/skull.stl",
            "S01/landmarks.csv",
            None,
            "--method rbf --weight seed",
            "MLS options",
        ),
        (
            "S00/landmarks.csv",
            "S01/skull.stl",
            "S01/landmarks.csv",
            None,
            "--dowels S01/landmarks.csv",
            "is an input",
        ),
    ] {
        let out = d.join("face.stl");
        let mut args = vec![
            "mls".to_string(),
            "--reference".into(),
            s(&d.join("S00/face.stl")).into(),
            "--ref-landmarks".into(),
            s(&d.join(reference)).into(),
            "--skull".into(),
            s(&d.join(skull)).into(),
            "--skull-landmarks".into(),
            s(&d.join(landmarks)).into(),
            "--out".into(),
            s(&out).into(),
        ];
        for x in extra.split_whitespace() {
            args.push(if x.ends_with(".csv") {
                s(&d.join(x)).into()
            } else {
                x.into()
            });
        }
        if let Some(t) = table {
            args.extend(["--depths".to_string(), s(&d.join(t)).into()]);
        }
        let o = Command::new(env!("CARGO_BIN_EXE_masque"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{want}: {err}");
        assert!(err.contains(want), "{want}: {err}");
        assert!(!out.exists(), "{want}");
        let lm = masque::io::landmarks::read_csv(&d.join("S01/landmarks.csv")).unwrap();
        assert!(lm.len() > 20, "{want}: the landmarks were overwritten");
    }
}
