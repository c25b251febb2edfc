//! `masque osteotomy`: move bone segments of a patient mask by a surgical
//! plan and predict the skin.

use masque::fem::post;
use masque::io::landmarks::{self, Landmark};
use masque::mesh::DataArray;
use masque::osteotomy::{landmark_motions, LandmarkMotion, Model, Plan, Sweep};
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The patient: a mask tet mesh whose bone boundary faces are labelled (the plan's skull_patch).
    #[arg(long)]
    pub mask: PathBuf,
    /// The surgical plan (TOML): segments, motions, sliding regions, materials.
    #[arg(long)]
    pub plan: PathBuf,
    /// Output folder: tissue.vtu, skin_before.vtp, skin_after.vtp, landmarks.csv, report.json, PNGs.
    #[arg(long)]
    pub out: PathBuf,
    /// Landmarks (CSV name,x,y,z or name,surface,x,y,z); overrides the plan's [landmarks].
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Solve a series reusing the factorisation: "[SEGMENT.]translate.y=0:10:1" or "[SEGMENT.]rotate.angle=0:6:1".
    #[arg(long)]
    pub sweep: Option<String>,
    /// Skip the before/after renders.
    #[arg(long = "no-render")]
    pub no_render: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct SegmentReport {
    name: String,
    bone_nodes: usize,
    translate: [f64; 3],
    rotate_degrees: Option<f64>,
    max_bone_displacement: f64,
}

#[derive(serde::Serialize)]
struct PatchReport {
    patch: i32,
    vertices: usize,
    mean_displacement: f64,
    max_displacement: f64,
}

#[derive(serde::Serialize)]
struct RegionReport {
    region: i32,
    tets: usize,
    max_von_mises: f64,
    mean_von_mises: f64,
    max_principal_strain: f64,
}

#[derive(serde::Serialize)]
struct SweepRow {
    value: f64,
    seconds: f64,
    max_skin_displacement: f64,
    landmarks: Vec<LandmarkMotion>,
}

#[derive(serde::Serialize)]
struct Report {
    mask: String,
    plan: String,
    nodes: usize,
    tets: usize,
    bone_nodes: usize,
    sliding_nodes: usize,
    /// Per plan fissure: the faces it cut (0: the mask had it open).
    fissure_faces: Vec<(String, usize)>,
    segments: Vec<SegmentReport>,
    setup_seconds: f64,
    solve_seconds: f64,
    max_skin_displacement: f64,
    skin_patches: Vec<PatchReport>,
    regions: Vec<RegionReport>,
    landmarks: Vec<LandmarkMotion>,
    sweep: Option<(String, Vec<SweepRow>)>,
    sweep_seconds: Option<f64>,
    files: Vec<String>,
}

fn read_landmarks(a: &Args, plan: &Plan) -> anyhow::Result<Vec<Landmark>> {
    let path = match (&a.landmarks, &plan.landmarks) {
        (Some(p), _) => p.clone(),
        (None, Some(l)) => plan.base.join(&l.file),
        (None, None) => return Ok(Vec::new()),
    };
    Ok(landmarks::read_csv(&path)?)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mask = masque::io::read_tet_mesh(&a.mask)?;
    let plan = Plan::read(&a.plan)?;
    let lms = read_landmarks(&a, &plan)?;
    let sweep = a.sweep.as_deref().map(Sweep::parse).transpose()?;
    if let Some(s) = &sweep {
        s.apply(&plan.segment, s.values[0])?; // names and rotations checked before any work
    }
    let progress = !a.json;
    if progress {
        eprintln!(
            "osteotomy: {} nodes, {} tets; assembling and factorising …",
            mask.vertices.len(),
            mask.tets.len()
        );
    }
    let mut model = Model::new(&mask, &plan)?;
    let mask = model.mesh.clone(); // with the plan's fissures open
    if progress {
        for (f, &c) in plan.fissure.iter().zip(&model.fissure_faces) {
            match c {
                0 => eprintln!(
                    "  fissure '{}': open already (faces labelled {})",
                    f.name, f.patch
                ),
                c => eprintln!(
                    "  fissure '{}': opened along {c} faces (walls labelled {})",
                    f.name, f.patch
                ),
            }
        }
    }
    let pred = model.solve(&plan.segment)?;
    let u = &pred.displacement;
    let bone_u = model.bone_displacement(&plan.segment);
    let (skin, skin_nodes) = model.skin(plan.skull_patch);
    let motions = if lms.is_empty() {
        Vec::new()
    } else {
        landmark_motions(&model, plan.skull_patch, &lms, u, &bone_u)?
    };
    // Sweep: one back-substitution per value.
    let mut sweep_rows = Vec::new();
    let mut sweep_seconds = None;
    if let Some(s) = &sweep {
        let t = std::time::Instant::now();
        for (k, &x) in s.values.iter().enumerate() {
            let segs = s.apply(&plan.segment, x)?;
            let p = model.solve(&segs)?;
            let g = model.bone_displacement(&segs);
            let lm = if lms.is_empty() {
                Vec::new()
            } else {
                landmark_motions(&model, plan.skull_patch, &lms, &p.displacement, &g)?
            };
            sweep_rows.push(SweepRow {
                value: x,
                seconds: p.seconds,
                max_skin_displacement: skin_nodes
                    .iter()
                    .map(|&i| p.displacement[i].norm())
                    .fold(0.0, f64::max),
                landmarks: lm,
            });
            if progress {
                eprintln!(
                    "  sweep {}/{}: {} = {x}",
                    k + 1,
                    s.values.len(),
                    s.text.split('=').next().unwrap_or("")
                );
            }
        }
        sweep_seconds = Some(t.elapsed().as_secs_f64());
    }

    // Fields.
    let fields = post::element_fields(&mask.vertices, &mask.tets, &model.lame, u);
    let mut tissue = mask.clone();
    tissue.data.set_point(DataArray::vectors("displacement", u));
    tissue.data.set_point(DataArray::scalars(
        "displacement_mm",
        u.iter().map(|v| v.norm()).collect(),
    ));
    // The boundary conditions as solved, so that another solver can be given the same problem:
    // constraint 0 free, 1 displacement prescribed (bone_displacement), 2 sliding (only
    // bone_normal·u = bone_normal·bone_displacement prescribed).
    let n = mask.vertices.len();
    tissue.data.set_point(DataArray::labels(
        "constraint",
        (0..n)
            .map(|i| match (model.bone[i], model.frames[i].is_some()) {
                (false, _) => 0,
                (true, false) => 1,
                (true, true) => 2,
            })
            .collect(),
    ));
    let normals: Vec<Vector3<f64>> = (0..n)
        .map(|i| model.frames[i].map_or(Vector3::zeros(), |q| q.row(0).transpose()))
        .collect();
    tissue
        .data
        .set_point(DataArray::vectors("bone_normal", &normals));
    tissue
        .data
        .set_point(DataArray::vectors("bone_displacement", &bone_u));
    // Each segment's selection as a weight, so that a refined mesh (`masque generate refine`
    // interpolates it) can be given the same cut: select = { weight = "weight_NAME" }.
    for (k, s) in plan.segment.iter().enumerate() {
        tissue.data.set_point(DataArray::scalars(
            &format!("weight_{}", s.name),
            (0..n)
                .map(|i| {
                    if model.segment_of[i] == Some(k) {
                        model.weight[i]
                    } else {
                        0.0
                    }
                })
                .collect(),
        ));
    }
    tissue.data.set_cell(DataArray::with_components(
        "strain",
        6,
        post::voigt(&fields.strain),
    ));
    tissue.data.set_cell(DataArray::with_components(
        "stress",
        6,
        post::voigt(&fields.stress),
    ));
    tissue
        .data
        .set_cell(DataArray::scalars("von_mises", fields.von_mises.clone()));
    let skin_u: Vec<Vector3<f64>> = skin_nodes.iter().map(|&i| u[i]).collect();
    let mags: Vec<f64> = skin_u.iter().map(|v| v.norm()).collect();
    let mut after = skin.clone();
    for (p, d) in after.vertices.iter_mut().zip(&skin_u) {
        *p += d;
    }
    after
        .data
        .set_point(DataArray::vectors("displacement", &skin_u));
    after
        .data
        .set_point(DataArray::scalars("displacement_mm", mags.clone()));

    // Per skin patch and per tissue region.
    let mut patches: Vec<i32> = skin.patches.clone();
    patches.sort_unstable();
    patches.dedup();
    let skin_patches = patches
        .iter()
        .map(|&p| {
            let mut on = vec![false; skin.vertices.len()];
            for (t, &q) in skin.triangles.iter().zip(&skin.patches) {
                if q == p {
                    t.iter().for_each(|&v| on[v] = true);
                }
            }
            let m: Vec<f64> = (0..on.len()).filter(|&v| on[v]).map(|v| mags[v]).collect();
            PatchReport {
                patch: p,
                vertices: m.len(),
                mean_displacement: m.iter().sum::<f64>() / m.len().max(1) as f64,
                max_displacement: m.iter().copied().fold(0.0, f64::max),
            }
        })
        .collect();
    let mut regions: Vec<i32> = (0..mask.tets.len()).map(|t| mask.region(t)).collect();
    regions.sort_unstable();
    regions.dedup();
    let regions = regions
        .iter()
        .map(|&r| {
            let ts: Vec<usize> = (0..mask.tets.len())
                .filter(|&t| mask.region(t) == r)
                .collect();
            let vm: Vec<f64> = ts.iter().map(|&t| fields.von_mises[t]).collect();
            RegionReport {
                region: r,
                tets: ts.len(),
                max_von_mises: vm.iter().copied().fold(0.0, f64::max),
                mean_von_mises: vm.iter().sum::<f64>() / vm.len().max(1) as f64,
                max_principal_strain: ts
                    .iter()
                    .map(|&t| {
                        nalgebra::SymmetricEigen::new(fields.strain[t])
                            .eigenvalues
                            .iter()
                            .copied()
                            .fold(f64::NEG_INFINITY, f64::max)
                    })
                    .fold(f64::NEG_INFINITY, f64::max),
            }
        })
        .collect();
    let segments = plan
        .segment
        .iter()
        .zip(&model.segment_nodes)
        .map(|(s, nodes)| SegmentReport {
            name: s.name.clone(),
            bone_nodes: nodes.len(),
            translate: s.translate,
            rotate_degrees: s.rotate.as_ref().map(|r| r.angle),
            max_bone_displacement: nodes.iter().map(|&i| bone_u[i].norm()).fold(0.0, f64::max),
        })
        .collect();

    // Write everything (nothing above wrote a file).
    let dir = &a.out;
    std::fs::create_dir_all(dir).map_err(|e| masque::Error::io(dir, e))?;
    let mut files = Vec::new();
    let mut put = |name: &str| -> PathBuf {
        let p = dir.join(name);
        files.push(p.display().to_string());
        p
    };
    masque::io::write_tet_mesh(&put("tissue.vtu"), &tissue)?;
    masque::io::write_surface(&put("skin_before.vtp"), &skin)?;
    masque::io::write_surface(&put("skin_after.vtp"), &after)?;
    if !motions.is_empty() {
        super::write_json(&put("landmarks.csv"), &landmark_csv(&motions))?;
    }
    if let Some(s) = &sweep {
        super::write_json(&put("sweep.csv"), &sweep_csv(s, &sweep_rows))?;
    }
    if !a.no_render {
        let opts = masque::report::RenderOptions::default();
        masque::report::render_both(&skin, None, &opts)?.write_png(&put("before.png"))?;
        masque::report::render_both(&after, Some(&mags), &opts)?.write_png(&put("after.png"))?;
    }
    let report_path = put("report.json");
    let report = Report {
        mask: a.mask.display().to_string(),
        plan: a.plan.display().to_string(),
        nodes: mask.vertices.len(),
        tets: mask.tets.len(),
        bone_nodes: model.bone.iter().filter(|&&b| b).count(),
        sliding_nodes: model.frames.iter().filter(|f| f.is_some()).count(),
        fissure_faces: plan
            .fissure
            .iter()
            .map(|f| f.name.clone())
            .zip(model.fissure_faces.iter().copied())
            .collect(),
        segments,
        setup_seconds: model.setup_seconds,
        solve_seconds: pred.seconds,
        max_skin_displacement: mags.iter().copied().fold(0.0, f64::max),
        skin_patches,
        regions,
        landmarks: motions,
        sweep: sweep.as_ref().map(|s| (s.text.clone(), sweep_rows)),
        sweep_seconds,
        files,
    };
    let json = serde_json::to_string_pretty(&report)?;
    super::write_json(&report_path, &json)?;
    if a.json {
        println!("{json}");
        return Ok(());
    }
    print_summary(&report);
    Ok(())
}

fn print_summary(r: &Report) {
    println!(
        "osteotomy on {} ({} nodes, {} tets; {} bone nodes, {} sliding): set-up {:.2} s, solve {:.3} s",
        r.mask, r.nodes, r.tets, r.bone_nodes, r.sliding_nodes, r.setup_seconds, r.solve_seconds
    );
    for s in &r.segments {
        println!(
            "  segment {}: {} bone nodes, translate {:?} mm{}, max bone displacement {:.3} mm",
            s.name,
            s.bone_nodes,
            s.translate,
            s.rotate_degrees
                .map(|a| format!(", rotate {a}°"))
                .unwrap_or_default(),
            s.max_bone_displacement
        );
    }
    println!("  max skin displacement {:.3} mm", r.max_skin_displacement);
    for l in &r.landmarks {
        println!(
            "  {:<20} |u| {:.3} mm  u ({:+.3}, {:+.3}, {:+.3}){}",
            l.name,
            l.magnitude,
            l.displacement[0],
            l.displacement[1],
            l.displacement[2],
            l.ratio
                .map(|q| format!("  soft/hard {q:.2}"))
                .unwrap_or_default()
        );
    }
    if let (Some((text, rows)), Some(s)) = (&r.sweep, r.sweep_seconds) {
        println!(
            "  sweep {text}: {} solves in {s:.3} s (one factorisation)",
            rows.len()
        );
    }
    println!("wrote {}", r.files.join(", "));
}

fn landmark_csv(m: &[LandmarkMotion]) -> String {
    let mut s = String::from("name,x,y,z,x_after,y_after,z_after,ux,uy,uz,magnitude,bone_ux,bone_uy,bone_uz,soft_hard_ratio\n");
    for l in m {
        let b = l.bone_displacement.map_or(",,".to_string(), |b| {
            format!("{:.6},{:.6},{:.6}", b[0], b[1], b[2])
        });
        let _ = writeln!(
            s,
            "{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{b},{}",
            l.name,
            l.before[0],
            l.before[1],
            l.before[2],
            l.after[0],
            l.after[1],
            l.after[2],
            l.displacement[0],
            l.displacement[1],
            l.displacement[2],
            l.magnitude,
            l.ratio.map_or(String::new(), |q| format!("{q:.6}"))
        );
    }
    s
}

fn sweep_csv(s: &Sweep, rows: &[SweepRow]) -> String {
    let param = s.text.split('=').next().unwrap_or("value").trim();
    let names: Vec<&str> = rows
        .first()
        .map(|r| r.landmarks.iter().map(|l| l.name.as_str()).collect())
        .unwrap_or_default();
    let mut out = format!("{param},max_skin_displacement");
    for n in &names {
        let _ = write!(out, ",{n}_magnitude,{n}_soft_hard_ratio");
    }
    out.push('\n');
    for r in rows {
        let _ = write!(out, "{},{:.6}", r.value, r.max_skin_displacement);
        for l in &r.landmarks {
            let _ = write!(
                out,
                ",{:.6},{}",
                l.magnitude,
                l.ratio.map_or(String::new(), |q| format!("{q:.6}"))
            );
        }
        out.push('\n');
    }
    out
}
