//! Landmark files in the layouts 3D Slicer and MeshLab write: each reads to
//! the same named points in LPS (a RAS file with x and y negated), each
//! writer's file reads back to what was written, and bad files are refused
//! with the file and the point named.

use masque::io::landmarks::{self, Landmark};
use nalgebra::Point3;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/landmarks")
        .join(name)
}

/// The three points of the fixtures, in LPS.
fn expected() -> Vec<(&'static str, Point3<f64>)> {
    vec![
        ("nasion", Point3::new(1.5, -95.25, 30.125)),
        ("pronasale", Point3::new(0.0, -110.5, 0.75)),
        ("pogonion", Point3::new(-0.25, -98.0, -55.5)),
    ]
}

fn assert_points(got: &[Landmark], what: &str) {
    let want = expected();
    assert_eq!(got.len(), want.len(), "{what}");
    for (l, (name, p)) in got.iter().zip(&want) {
        assert_eq!(l.name, *name, "{what}");
        assert!(
            (l.point - p).norm() < 1e-9,
            "{what}: {} at {} not {}",
            l.name,
            l.point,
            p
        );
    }
}

#[test]
fn every_format_reads_the_same_points_in_lps() {
    for f in [
        "three.csv",
        "slicer5_lps.mrk.json",
        "slicer_ras.mrk.json",
        "slicer5_lps.fcsv",
        "slicer46_ras.fcsv",
        "meshlab.pp",
    ] {
        assert_points(&landmarks::read(&data(f)).unwrap(), f);
    }
}

#[test]
fn a_description_naming_a_surface_is_the_surface_and_any_other_is_a_note() {
    let l = landmarks::read(&data("slicer5_lps.mrk.json")).unwrap();
    assert_eq!(l[0].surface, None);
    assert_eq!(l[1].surface.as_deref(), Some("face"));
    assert_eq!(
        l[2].surface, None,
        "'tip of the chin' is a note, not a surface"
    );
    let f = landmarks::read(&data("slicer5_lps.fcsv")).unwrap();
    assert_eq!(f[1].surface.as_deref(), Some("face"));
}

#[test]
fn what_masque_writes_reads_back_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let mut lms = landmarks::read(&data("three.csv")).unwrap();
    lms[0].point.x = 1.0 / 3.0; // not a short decimal
    for (i, l) in lms.iter_mut().enumerate() {
        l.surface = Some(["skull", "face", "face"][i].into());
    }
    lms[1].name = "Sn, \"subnasale\"".into(); // a comma and quotes, as Slicer quotes them
    for ext in ["csv", "mrk.json", "fcsv", "pp"] {
        let p = dir.path().join(format!("l.{ext}"));
        let mut lms = lms.clone();
        if ext == "pp" {
            // (a .pp file has no surfaces: face landmarks only)
            lms.iter_mut().for_each(|l| l.surface = None);
        }
        landmarks::write(&p, &lms).unwrap();
        let back = landmarks::read(&p).unwrap();
        assert_eq!(back.len(), 3, "{ext}");
        for (a, b) in lms.iter().zip(&back) {
            assert_eq!(a.name, b.name, "{ext}");
            // csv, fcsv and pp write 6 decimals, markups JSON every digit.
            let tol = if ext == "mrk.json" { 0.0 } else { 5e-7 };
            assert!(
                (a.point - b.point).norm() <= tol,
                "{ext}: {} vs {}",
                a.point,
                b.point
            );
            if ext != "pp" {
                assert_eq!(a.surface, b.surface, "{ext}");
            }
        }
    }
    // The markups file is LPS, as Slicer 5 writes it.
    let text = std::fs::read_to_string(dir.path().join("l.mrk.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let m = &v["markups"][0];
    assert_eq!(m["type"], "Fiducial");
    assert_eq!(m["coordinateSystem"], "LPS");
    assert_eq!(m["controlPoints"][1]["label"], "Sn, \"subnasale\"");
    assert_eq!(m["controlPoints"][1]["positionStatus"], "defined");
    assert!(v["@schema"].as_str().unwrap().contains("markups-schema"));
    let fcsv = std::fs::read_to_string(dir.path().join("l.fcsv")).unwrap();
    assert!(fcsv.contains("# CoordinateSystem = LPS\n"));
}

#[test]
fn a_ras_file_differs_from_its_lps_twin_by_the_sign_of_x_and_y() {
    let lps = landmarks::read(&data("slicer5_lps.mrk.json")).unwrap();
    let text = std::fs::read_to_string(data("slicer5_lps.mrk.json")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // The same numbers, declared RAS: the points are mirrored in x and y.
    let p = dir.path().join("as_ras.mrk.json");
    std::fs::write(&p, text.replace("\"LPS\"", "\"RAS\"")).unwrap();
    let ras = landmarks::read(&p).unwrap();
    for (a, b) in lps.iter().zip(&ras) {
        assert_eq!(b.point, Point3::new(-a.point.x, -a.point.y, a.point.z));
    }
}

fn refusal(name: &str, text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    let e = landmarks::read(&p).unwrap_err().to_string();
    assert!(e.contains(name), "the error names the file: {e}");
    e
}

#[test]
fn bad_landmark_files_are_refused_saying_why() {
    let empty = std::fs::read_to_string(data("empty.mrk.json")).unwrap();
    assert!(refusal("e.mrk.json", &empty).contains("no control points"));
    let ijk = std::fs::read_to_string(data("ijk.mrk.json")).unwrap();
    assert!(refusal("i.mrk.json", &ijk).contains("unknown coordinateSystem 'IJK'"));
    let cases = [
        ("a.mrk.json", "not json", "not JSON"),
        ("b.mrk.json", "{\"x\": 1}", "no \"markups\" list"),
        (
            "c.mrk.json",
            r#"{"markups":[{"type":"Curve","controlPoints":[{"label":"a","position":[0,0,0]}]}]}"#,
            "the file holds: Curve",
        ),
        (
            "d.mrk.json",
            r#"{"markups":[{"type":"Fiducial","controlPoints":[{"label":"","position":[0,0,0]}]}]}"#,
            "no label",
        ),
        (
            "e2.mrk.json",
            r#"{"markups":[{"type":"Fiducial","controlPoints":[{"label":"a","position":[0,0]}]}]}"#,
            "not three numbers",
        ),
        (
            "f.mrk.json",
            r#"{"markups":[{"type":"Fiducial","controlPoints":[{"label":"a","position":[0,0,0],"positionStatus":"undefined"}]}]}"#,
            "not placed",
        ),
        (
            "g.mrk.json",
            r#"{"markups":[{"type":"Fiducial","coordinateUnits":"um","controlPoints":[{"label":"a","position":[0,0,0]}]}]}"#,
            "millimetres only",
        ),
        (
            "h.mrk.json",
            r#"{"markups":[{"type":"Fiducial","controlPoints":[{"label":"a","position":[0,0,0]},{"label":"a","position":[1,0,0]}]}]}"#,
            "control points 1 and 2: the landmark 'a' is given twice",
        ),
        (
            "a.fcsv",
            "# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n",
            "a fiducial list with no points",
        ),
        (
            "b.fcsv",
            "# CoordinateSystem = XYZ\n0,1,2,3,0,0,0,1,1,1,0,a,,\n",
            "unknown CoordinateSystem 'XYZ'",
        ),
        ("c.fcsv", "0,1,nan,3,0,0,0,1,1,1,0,a,,\n", "not finite"),
        ("d.fcsv", "0,1,2,3,0,0,0,1,1,1,0,,,\n", "no label"),
        ("a.pp", "<PickedPoints></PickedPoints>", "no points"),
        (
            "b.pp",
            "<Other><point x=\"1\" y=\"2\" z=\"3\" name=\"a\"/></Other>",
            "not a MeshLab picked points file",
        ),
        (
            "c.pp",
            "<PickedPoints><point x=\"1\" y=\"2\" z=\"3\" active=\"0\" name=\"a\"/></PickedPoints>",
            "inactive",
        ),
        (
            "d.pp",
            "<PickedPoints><point x=\"1\" y=\"q\" z=\"3\" name=\"a\"/></PickedPoints>",
            "y='q' is not a number",
        ),
        ("e.txt", "name,x,y,z\n", "cannot tell the landmark format"),
    ];
    for (name, text, says) in cases {
        let e = refusal(name, text);
        assert!(e.contains(says), "{name}: {e}");
    }
}

#[test]
fn what_a_reader_would_refuse_or_misread_is_not_written() {
    let l = |n: &str, s: Option<&str>| Landmark {
        name: n.into(),
        surface: s.map(str::to_string),
        point: Point3::origin(),
    };
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Vec<Landmark>, &str)> = vec![
        (
            "x.pp",
            vec![l("prosthion", Some("skull"))],
            "a .pp file has no surfaces",
        ),
        ("x.mrk.json", vec![], "no landmarks to write"),
        ("x.csv", vec![l("", None)], "no name"),
        ("x.fcsv", vec![l("a\nb", None)], "a line break"),
        ("x.csv", vec![l("a", None), l("a", None)], "is given twice"),
    ];
    for (name, lms, says) in cases {
        let p = dir.path().join(name);
        let e = landmarks::write(&p, &lms).unwrap_err().to_string();
        assert!(e.contains(says) && e.contains(name), "{name}: {e}");
        assert!(!p.exists(), "{name} was written");
    }
}

#[test]
fn quoted_fcsv_fields_hold_commas_and_quotes_as_slicer_writes_them() {
    let text = "# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n\
                # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n\
                n_0,1.5,-2,3.25,0,0,0,1,1,1,0,\"q\"\"x\",skull,\n\
                n_1,4,5,6,0,0,0,1,1,1,0,\"Sn, subnasale\",face,\n";
    let l = landmarks::parse_fcsv(text).unwrap();
    assert_eq!(l[0].name, "q\"x");
    assert_eq!(l[0].surface.as_deref(), Some("skull"));
    assert_eq!(l[1].name, "Sn, subnasale");
    assert_eq!(l[1].surface.as_deref(), Some("face"));
    assert_eq!(l[1].point, Point3::new(4.0, 5.0, 6.0));
}
