//! `masque demo --quick` end to end: it runs, its report is what the
//! library computes on the same data, and its figures are the known
//! answers where there are some.

use masque::osteotomy::{predict, Plan};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = match k.parse::<usize>() {
            Ok(i) => &x[i],
            Err(_) => &x[*k],
        };
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number: {x}"))
}

#[test]
fn the_quick_demo_runs_and_its_figures_are_the_librarys() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let run = Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(["demo", "--quick", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let r: Value = serde_json::from_slice(&run.stdout).unwrap();
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r, written, "stdout and report.json differ");
    for f in [
        "report.md",
        "wrap_S00.png",
        "osteotomy_lefort1_S00.png",
        "fem_lame_inner_error.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    // Known answers: the patch test is exact, P1 converges at rates 2 (L2)
    // and 1 (H1), concentric spheres of radii 60 and 50 are 10 apart.
    assert!(num(&r, &["fem", "patch_test_max_rel_error"]) < 1e-10);
    // (--quick stops at h = 1/16: rates 1.91 and 0.984.)
    let last = &r["fem"]["manufactured"][3];
    assert!((num(last, &["l2_rate"]) - 2.0).abs() < 0.1, "{last}");
    assert!((num(last, &["h1_rate"]) - 1.0).abs() < 0.05, "{last}");
    assert!((num(&r, &["geometry", "hausdorff"]) - 10.0).abs() < 1e-9);
    assert!((num(&r, &["geometry", "discrepancy_outer_to_inner"]) - 10.0).abs() < 0.02);
    assert_eq!(num(&r, &["geometry", "sdf_mid_tissue"]), -2.0);
    for c in r["matching"]["cases"].as_array().unwrap() {
        assert_eq!(num(c, &["inverted"]), 0.0, "{c}");
        assert!(num(c, &["final_error"]) < 0.01, "{c}");
    }
    assert!(num(&r, &["wrap", "cases", "0", "clamped_fraction"]) > 0.8);
    // eFace (seed 000) on S00 → S01: closer to the patient's skin than its
    // landmark spline alone (LbT), no tet inverted, a picture beside it.
    let rows = &r["eface"]["rows"];
    assert_eq!(rows[0]["method"], "Eface", "{rows}");
    assert_eq!(rows[1]["method"], "Lbt", "{rows}");
    let re = |k: usize| num(&rows[k], &["scores", "skin", "rms"]);
    assert!(re(0) < 0.5 && re(0) < 0.5 * re(1), "{rows}");
    assert_eq!(num(&rows[0], &["scores", "quality", "inverted"]), 0.0);
    assert!(Path::new(r["eface"]["picture"].as_str().unwrap()).exists());
    // Dowels (seed 002), on the FEM stage's folds: affine MLS and RBF
    // within 2.5 mm of each subject's face (S00's own is 5–6 mm off it),
    // rigid MLS (which cannot scale) within 6.
    let d = &r["dowel"];
    assert_eq!(
        d["loo"]["methods"],
        serde_json::json!(["mls-rigid", "mls-affine", "rbf"])
    );
    let folds = d["loo"]["folds"].as_array().unwrap();
    assert_eq!(folds.len(), d["fem"].as_array().unwrap().len());
    for f in folds {
        let x = f["predicted_to_true"].as_array().unwrap();
        let x: Vec<f64> = x.iter().map(|v| v.as_f64().unwrap()).collect();
        assert!(x[0] < 6.0 && x[1] < 2.5 && x[2] < 2.5, "{f}");
    }
    assert_eq!(d["pictures"].as_array().unwrap().len(), 3);
    // The scan's two orbit-back holes filled within 1 mm of the clean skull.
    let h = &d["holes"];
    assert_eq!(h["filled"], 2, "{h}");
    for p in h["patches"].as_array().unwrap() {
        assert!(p[2].as_f64().unwrap() < 1.0, "{h}");
    }
    assert!(Path::new(h["picture"].as_str().unwrap()).exists());
    // Treatment (seed 003): FEM from the true plan far closer to the truth
    // than PCA + Laplacian (measured: 0.032 against 0.658 mm mean), the best
    // t no worse than t = 0, both pictures written.
    let t = &r["treatment"];
    let mean = |m: &str| t[m]["mean_abs"].as_f64().unwrap();
    assert_eq!(t["patients"], 6);
    assert!(
        mean("fem") < 0.1 && mean("pca_mean") > 3.0 * mean("fem"),
        "{t}"
    );
    assert!(
        mean("pca_best") <= mean("pca_mean") && mean("pca_mean") < 1.5,
        "{t}"
    );
    for p in t["pictures"].as_array().unwrap() {
        assert!(Path::new(p.as_str().unwrap()).exists());
    }
    // Seed 003's feature template drawn on the example patient.
    assert!(
        t["pictures"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p.as_str().unwrap().ends_with("_features.png")),
        "{t}"
    );

    // The same figures from the library on the demo's own database: the
    // Le Fort I plan on S00 gives the report's skin displacement and ratios.
    let db = masque::phantom::Database::read(&out.join("phantom_db")).unwrap();
    let s0 = &db.subject[0];
    let mask = masque::io::read_tet_mesh(&db.path(&s0.mask)).unwrap();
    let lms = masque::io::landmarks::read_csv(&db.path(&s0.landmarks)).unwrap();
    let plan =
        Plan::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("plans/lefort1_advance5.toml"))
            .unwrap();
    let o = predict(&mask, "S00", &plan, &lms, None, &|_| {}).unwrap();
    let stuck = &r["osteotomy"]["cases"][0];
    assert_eq!(
        o.report.max_skin_displacement,
        num(stuck, &["max_skin_displacement"])
    );
    let ls = o
        .report
        .landmarks
        .iter()
        .find(|l| l.name == "labrale_superius")
        .unwrap();
    let reported = stuck["ratios"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["landmark"] == "labrale_superius")
        .unwrap();
    assert_eq!(ls.magnitude, num(reported, &["skin_displacement"]));
    // A descent that takes no step from a template off the target is an
    // error, not a "matched" mesh equal to the template: S00's mask onto
    // S01's with the skull left out of the load made 0 iterations, error
    // 2.66 → 2.66, exit 0.
    {
        use masque::geometry::{Domain, SignMethod, SignedDistance};
        use masque::matching::{
            match_shape_on_demand, target_grid, GridSpacing, MatchOptions, Reach,
        };
        let s1 = &db.subject[1];
        let surface = |rel: &str| {
            let mut m = masque::io::read_surface(&db.path(rel)).unwrap();
            masque::mesh::topology::merge_duplicate_vertices(&mut m, 0.0);
            SignedDistance::new(&m, SignMethod::Pseudonormal).unwrap()
        };
        let dom = Domain::between(surface(&s1.face), surface(&s1.skull)).unwrap();
        let mut grid = target_grid(
            &dom,
            &mask,
            GridSpacing::Divisions(150.0),
            Reach::Local,
            MatchOptions::default().truncation,
        )
        .unwrap();
        let skull_out = MatchOptions {
            exclude_patches: vec![masque::mesh::labels::SKULL],
            max_iterations: 20,
            ..Default::default()
        };
        let field = |p: &nalgebra::Point3<f64>| dom.distance(p);
        let e = match_shape_on_demand(&mask, &mut grid, &field, &skull_out, &|_| {}).err();
        assert!(
            e.as_ref()
                .is_some_and(|e| e.to_string().contains("no step lowered J")),
            "{e:?}"
        );
    }
    // The library's geometry stage reproduces the report's, number for number.
    let g = masque::demo::geometry::geometry_stage(dir.path()).unwrap();
    assert_eq!(
        g.discrepancy_inner_to_outer,
        num(&r, &["geometry", "discrepancy_inner_to_outer"])
    );
    assert_eq!(g.icp_rms_final, num(&r, &["geometry", "icp_rms_final"]));
    assert_eq!(g.sdf_centre, num(&r, &["geometry", "sdf_centre"]));
}
