//! Templates, transport, reconstruction and leave-one-out (seed 001 §4–5)
//! on a tiny phantom database: invariants of the transport, the refusals,
//! the Table 1 inequalities, and resumption from the cache.

use masque::craniofacial::cache::Cache;
use masque::craniofacial::loo::{leave_one_out, LooOptions};
use masque::craniofacial::predict::{reconstruct, ReconstructOptions, Units, Weighting};
use masque::craniofacial::skull::{skull_nodes, SkullOptions};
use masque::craniofacial::templates::{average, TemplateOptions, Templates};
use masque::craniofacial::transport::Transport;
use masque::craniofacial::Members;
use nalgebra::{Point3, Vector3};
use std::path::Path;

fn database(dir: &Path, n: usize) -> Members {
    masque::phantom::write_database(dir, n, 7, 3, &|_, _| {}).unwrap();
    Members::read(dir).unwrap()
}

fn coarse() -> LooOptions {
    LooOptions {
        templates: TemplateOptions {
            divisions: 60.0,
            max_iterations: 60,
            stop_error: 0.02,
            align: true,
        },
        skull: SkullOptions {
            divisions: 60.0,
            max_iterations: 60,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Elasticity with the skull held where it is moves nothing; with the
/// skull translated by t, every node moves by t (a rigid translation is
/// in the kernel of the strain: the exact solution, to round-off).
#[test]
fn transport_reproduces_rest_and_rigid_translation_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let members = database(dir.path(), 1.max(2));
    let m = &members.list[0];
    let mask = m.read_mask().unwrap();
    let volume = masque::io::read_tet_mesh(&m.skull_volume).unwrap();
    let nodes = skull_nodes(&mask, &volume, "S00").unwrap();
    assert!(nodes.mask.len() > 50);
    let mut t = Transport::new(
        mask.vertices.clone(),
        &mask.tets,
        &nodes.mask,
        masque::craniofacial::transport::POISSON,
    )
    .unwrap();
    let rest: Vec<Point3<f64>> = nodes.mask.iter().map(|&v| mask.vertices[v]).collect();
    let (moved, inverted) = t.solve(&rest).unwrap();
    let worst = moved
        .iter()
        .zip(&mask.vertices)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst}");
    assert_eq!(inverted, 0);
    let shift = Vector3::new(3.0, -2.0, 5.0);
    let (moved, _) = t
        .solve(&rest.iter().map(|p| p + shift).collect::<Vec<_>>())
        .unwrap();
    let worst = moved
        .iter()
        .zip(&mask.vertices)
        .map(|(a, b)| (a - b - shift).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-8, "{worst}");
}

/// A mask whose skull boundary is not the skull volume's is refused, naming it.
#[test]
fn a_mask_whose_skull_is_not_the_skull_volume_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let members = database(dir.path(), 2);
    let (a, b) = (&members.list[0], &members.list[1]);
    let mask = a.read_mask().unwrap();
    let other = masque::io::read_tet_mesh(&b.skull_volume).unwrap();
    let e = skull_nodes(&mask, &other, "subject S00")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("subject S00") && e.contains("not nodes of the skull volume"),
        "{e}"
    );
}

/// Weights must be convex; the mean of one template is that template.
#[test]
fn averages_are_convex_combinations() {
    let dir = tempfile::tempdir().unwrap();
    let members = database(dir.path(), 2);
    let cache = Cache::new(&dir.path().join("cache")).unwrap();
    let t = Templates::build(&members, "S00", None, &coarse().templates, &cache, &|_| {}).unwrap();
    assert_eq!(t.info.len(), 2);
    let path = dir.path().join("T.vtu");
    t.write(&path).unwrap();
    let back = Templates::read(&path).unwrap();
    assert_eq!(back.displacement, t.displacement);
    let u = average(&back, &[("S01".into(), 1.0)]).unwrap();
    assert_eq!(u, t.displacement[1]);
    let half = average(&back, &[("S00".into(), 0.5), ("S01".into(), 0.5)]).unwrap();
    assert!((half[7] - t.displacement[1][7] * 0.5).norm() < 1e-12);
    // Rounded halves (a sum of 0.9996) are taken as meant: divided by their sum.
    let rounded = average(&back, &[("S00".into(), 0.4998), ("S01".into(), 0.4998)]).unwrap();
    assert!((rounded[7] - half[7]).norm() < 1e-12);
    for (w, want) in [
        (
            vec![("S00".to_string(), 0.498), ("S01".to_string(), 0.498)],
            "within 0.001",
        ),
        (vec![("S01".to_string(), 0.7)], "sum to 0.7"),
        (
            vec![("S00".to_string(), 1.5), ("S01".to_string(), -0.5)],
            "[0, 1]",
        ),
        (vec![("S09".to_string(), 1.0)], "no template 'S09'"),
    ] {
        let e = average(&back, &w).unwrap_err().to_string();
        assert!(e.contains(want), "{w:?}: {e}");
    }
    // The BMI weighting favours the template nearest the given BMI.
    let w = Weighting::Bmi(25.0)
        .weights(&[1.0, 1.0], &[24.0, 31.0])
        .unwrap();
    assert!(w[0] > 0.8 && (w[0] + w[1] - 1.0).abs() < 1e-12, "{w:?}");
}

/// The leave-one-out on three subjects: Table 1's inequalities hold in the
/// mean in every fold (transport brings the faces closer, the prediction
/// is nearer the true face than the database faces are); a run whose units
/// are partly gone (killed) resumes and gives the same folds.
#[test]
fn leave_one_out_holds_table_1_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let members = database(&dir.path().join("db"), 3);
    let out = dir.path().join("loo");
    let (first, maps) = leave_one_out(
        &members,
        &coarse(),
        &Cache::new(&out.join("cache")).unwrap(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(first.folds.len(), 3);
    assert_eq!(maps.len(), 3);
    // Three coarse subjects are close to each other (the reference's face
    // is 1.2 mm from S01's): a template already that close may come out a
    // little farther after transport, so the test asks the means; the
    // 26-subject study's figures are in the README.
    for f in &first.folds {
        assert!(f.transported.mean < 0.6 * f.faces.mean, "{f:?}");
        assert!(f.predicted_to_true < 0.6 * f.faces.mean, "{f:?}");
        assert!(f.predicted_to_true <= f.transported.max, "{f:?}");
        assert_eq!(f.templates, 2);
    }
    assert!(first.folds[0].reference.contains("carried onto S01"));
    // Kill: the fold units and one transport gone.
    let cache = out.join("cache");
    for e in std::fs::read_dir(&cache).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        if name.starts_with("fold_") || name.starts_with("transport_S01_onto_S02") {
            std::fs::remove_file(&p).unwrap();
        }
    }
    let (again, _) = leave_one_out(
        &members,
        &coarse(),
        &Cache::new(&out.join("cache")).unwrap(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(again.folds, first.folds);
    assert!(
        again.units_reused > 0 && again.units_computed == 4,
        "{} {}",
        again.units_reused,
        again.units_computed
    );
    // Everything there: nothing computed.
    let (third, _) = leave_one_out(
        &members,
        &coarse(),
        &Cache::new(&out.join("cache")).unwrap(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(
        (third.units_computed, third.folds == first.folds),
        (0, true)
    );
    // Another Poisson ratio: the matchings reused, every transport (3 folds
    // × 2 templates) and fold made anew, other figures.
    let soft = LooOptions {
        poisson: 0.3,
        ..coarse()
    };
    let (fourth, _) = leave_one_out(
        &members,
        &soft,
        &Cache::new(&out.join("cache")).unwrap(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(fourth.units_computed, 9, "{}", fourth.units_reused);
    assert_eq!(fourth.poisson, 0.3);
    for (a, b) in fourth.folds.iter().zip(&first.folds) {
        assert!(a.predicted_to_true != b.predicted_to_true, "{a:?}");
    }
}

fn masque(args: &[&str]) -> (i32, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_masque"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

/// `templates` checks every subject it will match before it matches any:
/// the last subject's face copied from another is refused with nothing
/// computed (the matching of the subject before it not started).
#[test]
fn templates_check_every_subject_before_matching() {
    let dir = tempfile::tempdir().unwrap();
    let members = database(&dir.path().join("db"), 3);
    std::fs::copy(&members.list[1].face, &members.list[2].face).unwrap();
    let cache = Cache::new(&dir.path().join("c")).unwrap();
    let r = Templates::build(&members, "S00", None, &coarse().templates, &cache, &|_| {});
    let err = r.err().expect("a copied face is refused").to_string();
    assert!(err.contains("S02") && err.contains("disagree"), "{err}");
    assert_eq!(
        cache.counts(),
        (0, 0),
        "no matching computed before the refusal"
    );
}

/// Bad databases and inputs: a clear error naming the file, exit 2, and no
/// output folder.
#[test]
fn bad_databases_and_inputs_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    let members = database(&db, 2);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = dir.path().join("out");
    // A Poisson ratio no material has: refused before any matching.
    for nu in ["0.5", "-1.2"] {
        let (code, err) = masque(&["loo", "--db", &s(&db), "--out", &s(&out), "--poisson", nu]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("Poisson"), "{err}");
        assert!(!out.exists());
    }
    // A subject's file missing.
    let face = members.list[1].face.clone();
    std::fs::rename(&face, dir.path().join("kept.stl")).unwrap();
    let (code, err) = masque(&["loo", "--db", &s(&db), "--out", &s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("S01") && err.contains("face.stl") && err.contains("does not exist"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::rename(dir.path().join("kept.stl"), &face).unwrap();
    // A mask with another label set (its ears relabelled face).
    let mask_path = members.list[1].mask.clone();
    let mut mask = masque::io::read_tet_mesh(&mask_path).unwrap();
    let kept = std::fs::read(&mask_path).unwrap();
    for p in &mut mask.face_patches {
        if *p == masque::mesh::labels::EARS {
            *p = masque::mesh::labels::FACE;
        }
    }
    masque::io::write_tet_mesh(&mask_path, &mask).unwrap();
    let (code, err) = masque(&["loo", "--db", &s(&db), "--out", &s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("mask.vtu") && err.contains("patches [1, 2, 4]"),
        "{err}"
    );
    std::fs::write(&mask_path, kept).unwrap();
    // A skull in metres without --align.
    let mut skull = members.list[1].read_skull().unwrap();
    for p in &mut skull.vertices {
        *p *= 0.001;
    }
    let far = dir.path().join("skull_m.stl");
    masque::io::write_surface(&far, &skull).unwrap();
    let rec = dir.path().join("rec");
    let (code, err) = masque(&[
        "reconstruct",
        "--db",
        &s(&db),
        "--skull",
        &s(&far),
        "--out",
        &s(&rec),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--align"), "{err}");
    assert!(!rec.exists(), "a failed run into a new folder leaves it");
    // A subject's face that is another subject's.
    let kept = std::fs::read(&members.list[1].face).unwrap();
    std::fs::copy(&members.list[0].face, &members.list[1].face).unwrap();
    let (code, err) = masque(&["loo", "--db", &s(&db), "--out", &s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("S01") && err.contains("disagree"), "{err}");
    assert!(!out.exists());
    std::fs::write(&members.list[1].face, kept).unwrap();
    // The reference's landmarks are another subject's.
    let lm = members.list[0].landmarks.clone();
    let kept = std::fs::read(&lm).unwrap();
    std::fs::copy(&members.list[1].landmarks, &lm).unwrap();
    let (code, err) = masque(&["loo", "--db", &s(&db), "--out", &s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("landmarks") && err.contains("another subject's"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::write(&lm, kept).unwrap();
    // Only the reference's own fold, which the summary leaves out.
    let (code, err) = masque(&[
        "loo",
        "--db",
        &s(&db),
        "--out",
        &s(&out),
        "--subjects",
        "S00",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("reference's own"), "{err}");
    // A database inside the output folder (a rerun would delete it).
    let (code, err) = masque(&["loo", "--db", &s(&db), "--out", &s(dir.path())]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("inside the output folder"), "{err}");
    assert!(members.list[0].mask.exists());
    // Weights that do not sum to 1.
    let t = dir.path().join("T.vtu");
    let cache = Cache::new(&dir.path().join("c")).unwrap();
    Templates::build(&members, "S00", None, &coarse().templates, &cache, &|_| {})
        .unwrap()
        .write(&t)
        .unwrap();
    let w = dir.path().join("W.vtu");
    let (code, err) = masque(&[
        "average",
        "--templates",
        &s(&t),
        "--weights",
        "S00=0.3,S01=0.3",
        "--out",
        &s(&w),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("sum to 0.6"), "{err}");
    assert!(!w.exists());
    let (code, err) = masque(&[
        "average",
        "--templates",
        &s(&t),
        "--weights",
        "S00=0.5,S01=0.5",
        "--out",
        &s(&w),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(w.exists());
}

/// A study's folder: a rerun keeps its cache wherever it is inside the
/// folder (not only `cache/`) and removes the rest; a failed run into a new
/// folder leaves nothing, unless its cache holds finished units (then the
/// cache and the marker stay, so the same command resumes).
#[test]
fn a_study_folder_keeps_its_cache_and_a_failed_run_leaves_nothing() {
    use masque::io::own_study_folder;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cache = out.join("my_units");
    let f = own_study_folder(&out, "loo", "loo.json", false, &[&cache], &[]).unwrap();
    std::fs::create_dir_all(&cache).unwrap();
    std::fs::write(cache.join("unit.json"), "{}").unwrap();
    std::fs::write(out.join("loo.md"), "old").unwrap();
    f.done();
    let f = own_study_folder(&out, "loo", "loo.json", false, &[&cache], &[]).unwrap();
    assert!(cache.join("unit.json").exists(), "the cache is kept");
    assert!(!out.join("loo.md").exists(), "the old outputs are removed");
    drop(f);
    assert!(
        cache.join("unit.json").exists(),
        "a failed rerun keeps the folder"
    );
    // A failed run into a new folder, nothing cached: no folder left.
    let new = dir.path().join("new");
    let f = own_study_folder(&new, "loo", "loo.json", false, &[&new.join("cache")], &[]).unwrap();
    std::fs::create_dir_all(new.join("cache")).unwrap();
    std::fs::write(new.join("loo.md"), "partial").unwrap();
    drop(f);
    assert!(!new.exists());
    // The same with a finished unit: the cache and the marker stay.
    let f = own_study_folder(&new, "loo", "loo.json", false, &[&new.join("cache")], &[]).unwrap();
    std::fs::create_dir_all(new.join("cache")).unwrap();
    std::fs::write(new.join("cache").join("u.json"), "{}").unwrap();
    std::fs::write(new.join("loo.md"), "partial").unwrap();
    drop(f);
    assert!(new.join("cache").join("u.json").exists());
    assert!(!new.join("loo.md").exists());
    own_study_folder(&new, "loo", "loo.json", false, &[&new.join("cache")], &[])
        .expect("the same command resumes in it")
        .done();
}

/// A cached matching with pre-alignment gives the displacement from the
/// start's own nodes, the similarity included: a ball matched onto a
/// sphere 1.15 times larger and elsewhere ends on it.
#[test]
fn an_aligned_matching_displaces_the_start_itself() {
    use masque::craniofacial::cache::Key;
    use masque::craniofacial::matched::cached_match;
    use masque::geometry::{Domain, SignMethod, SignedDistance};
    use masque::matching::{GridSpacing, MatchOptions, OntoOptions};
    use nalgebra::{Point3, Vector3};
    let ball = masque::mesh::generate::icosphere(2);
    let start = masque::mesh::generate::star_volume(
        &ball.vertices.iter().map(|p| p * 10.0).collect::<Vec<_>>(),
        2,
        Point3::origin(),
    );
    let centre = Vector3::new(3.0, -1.0, 2.0);
    let mut target = masque::mesh::generate::icosphere(4);
    for p in &mut target.vertices {
        *p = *p * 11.5 + centre;
    }
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::new(dir.path()).unwrap();
    let onto = OntoOptions {
        matching: MatchOptions {
            max_iterations: 60,
            ..Default::default()
        },
        spacing: GridSpacing::Absolute(0.3),
        align: true,
        ..Default::default()
    };
    let (info, u) = cached_match("ball", Key::new("test"), &start, &onto, &cache, || {
        let sd = SignedDistance::new(&target, SignMethod::Pseudonormal)?;
        Ok((Domain::inside(sd), target.clone()))
    })
    .unwrap();
    assert!(info.final_error < 0.05, "{info:?}");
    let boundary = masque::mesh::topology::extract_boundary(&start);
    let worst = boundary
        .to_volume
        .iter()
        .map(|&v| (((start.vertices[v] + u[v]).coords - centre).norm() - 11.5).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.3,
        "the matched boundary is {worst} off the target sphere"
    );
}

/// `--align` finds a skull's units, not its size: a subject's skull in
/// centimetres, turned and moved, gives the face of the same skull in
/// millimetres, mapped back (before: the skull was scaled to the
/// reference's size and the face scaled back, its tissue with it).
#[test]
fn aligned_skulls_keep_their_own_size() {
    assert_eq!(Units::Auto.resolve(0.944).0, 1.0);
    assert_eq!(Units::Auto.resolve(9.1).0, 10.0);
    assert_eq!(Units::Auto.resolve(23.0).0, 25.4);
    assert_eq!(Units::Auto.resolve(0.00105).0, 0.001);
    assert_eq!(
        Units::Auto.resolve(3.0).0,
        3.0,
        "no unit: the reference's size"
    );
    assert_eq!(Units::Reference.resolve(0.944).0, 0.944);
    let dir = tempfile::tempdir().unwrap();
    let members = database(&dir.path().join("db"), 3);
    let others = members.without("S02").unwrap();
    let skull = members.get("S02").unwrap().read_skull().unwrap();
    let cache = Cache::new(&dir.path().join("c")).unwrap();
    let opts = ReconstructOptions {
        templates: coarse().templates,
        skull: coarse().skull,
        ..Default::default()
    };
    let plain = reconstruct(&others, &skull, &opts, &cache, &|_| {}).unwrap();
    // A BMI above the database's is said (the weights cannot extrapolate).
    let top = others.list.iter().map(|m| m.bmi).fold(0.0, f64::max);
    let at_bmi = |b: f64, cache: &Cache| {
        let o = ReconstructOptions {
            weighting: Weighting::Bmi(b),
            ..opts.clone()
        };
        reconstruct(&others, &skull, &o, cache, &|_| {})
    };
    let heavy = at_bmi(top + 2.0, &cache).unwrap();
    let said = |r: &masque::craniofacial::predict::Reconstruction| {
        r.warnings()
            .iter()
            .any(|w| w.contains("outside the database's BMIs"))
    };
    assert!(said(&heavy) && !said(&plain), "{:?}", heavy.warnings());
    // In place, a subject's skull is within a degree of the reference's pose;
    // turned 15° about its centroid (in mm, without --align) it is warned of.
    let pose = |r: &masque::craniofacial::predict::Reconstruction| {
        r.warnings()
            .iter()
            .any(|w| w.contains("from the reference skull's pose"))
    };
    let p0 = plain.pose.unwrap();
    assert!(
        p0.degrees < 2.0 && p0.shift < 5.0 && !pose(&plain),
        "{p0:?}"
    );
    let mut turned = skull.clone();
    let n = turned.vertices.len() as f64;
    let g = turned
        .vertices
        .iter()
        .map(|p| p.coords)
        .sum::<nalgebra::Vector3<f64>>()
        / n;
    let (c15, s15) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
    for p in &mut turned.vertices {
        let q = p.coords - g;
        *p = Point3::from(
            g + nalgebra::Vector3::new(c15 * q.x - s15 * q.y, s15 * q.x + c15 * q.y, q.z),
        );
    }
    let t = reconstruct(&others, &turned, &opts, &cache, &|_| {}).unwrap();
    let pt = t.pose.unwrap();
    assert!(
        (pt.degrees - 15.0).abs() < 2.0 && pose(&t),
        "{pt:?} {:?}",
        t.warnings()
    );
    // One no subject is near: refused before any work (nothing cached).
    let empty = Cache::new(&dir.path().join("empty")).unwrap();
    let far = at_bmi(top + 30.0, &empty);
    assert!(far.is_err_and(|e| e.to_string().contains("no template has a weight")));
    assert_eq!(empty.counts(), (0, 0));
    // In cm, turned 30° about z and moved.
    let (c, sn) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let to_cm = |p: &Point3<f64>| {
        Point3::new(
            c * p.x - sn * p.y + 40.0,
            sn * p.x + c * p.y - 7.0,
            p.z + 3.0,
        ) * 0.1
    };
    let mut cm = skull.clone();
    cm.vertices = skull.vertices.iter().map(to_cm).collect();
    let aligned = reconstruct(
        &others,
        &cm,
        &ReconstructOptions {
            align: true,
            ..opts.clone()
        },
        &cache,
        &|_| {},
    )
    .unwrap();
    // Units that make it 9× the reference's are refused (a cm skull read as mm).
    let wrong = reconstruct(
        &others,
        &cm,
        &ReconstructOptions {
            align: true,
            units: Units::MmPer(1.0),
            ..opts.clone()
        },
        &cache,
        &|_| {},
    );
    assert!(
        wrong
            .as_ref()
            .is_err_and(|e| e.to_string().contains("check --units")),
        "{:?}",
        wrong.err()
    );
    let how = aligned.alignment.as_ref().unwrap().units.clone();
    assert!(how.starts_with("cm"), "{how}");
    let scale = aligned.alignment.as_ref().unwrap().mm_per_unit;
    assert!((scale / 10.0 - 1.0).abs() < 1e-9, "{scale}");
    // Both predictions are as close to the subject's true face (in mm);
    // scaled to the reference's size and back, the tissue depths scale with it.
    let truth =
        masque::craniofacial::database::face_of(&members.get("S02").unwrap().read_mask().unwrap())
            .surface;
    let d = |face: &masque::mesh::TriMesh, from_cm: bool| {
        let mut f = face.clone();
        if from_cm {
            // Back from cm, turned and moved, to the database's frame.
            for p in &mut f.vertices {
                let q = *p * 10.0 - nalgebra::Vector3::new(40.0, -7.0, 3.0);
                *p = Point3::new(c * q.x + sn * q.y, -sn * q.x + c * q.y, q.z);
            }
        }
        masque::geometry::surface_distances(&f, &truth, 1.0)
            .unwrap()
            .a_to_b
            .discrepancy
    };
    let reference = reconstruct(
        &others,
        &cm,
        &ReconstructOptions {
            align: true,
            units: Units::Reference,
            ..opts
        },
        &cache,
        &|_| {},
    )
    .unwrap();
    let (dp, da, dr) = (
        d(&plain.prediction.face, false),
        d(&aligned.prediction.face, true),
        d(&reference.prediction.face, true),
    );
    println!(
        "D(pred -> true): plain {dp:.4}, aligned {da:.4}, at the reference's size {dr:.4} ({how})"
    );
    // Matched and transported at the reference's size with the depths kept
    // (OwnSize), the aligned prediction is no worse than the plain one (which
    // bridges the 3 % size difference elastically: 0.886 against 0.777).
    assert!(da < 1.05 * dp, "{da} vs {dp}");
    assert!(dr > 1.1 * da, "{dr} vs {da}");
}
