//! `masque osteotomy`: move bone segments of a patient mask by a surgical
//! plan and predict the skin.

use masque::io::landmarks::{self, Landmark};
use masque::osteotomy::{predict, Plan, Report, Sweep};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The patient: a mask tet mesh whose bone boundary faces are labelled (the plan's skull_patch).
    #[arg(long)]
    pub mask: PathBuf,
    /// The surgical plan (TOML): segments, motions, sliding regions, materials.
    #[arg(long)]
    pub plan: PathBuf,
    /// Output folder: tissue.vtu, skin_before.vtp, skin_after.vtp, landmarks.csv, landmarks_before/after.mrk.json, report.json, PNGs.
    #[arg(long)]
    pub out: PathBuf,
    /// Landmarks (.csv name,x,y,z or name,surface,x,y,z; Slicer .mrk.json or .fcsv; MeshLab .pp); overrides the plan's [landmarks].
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
    /// Replace what the output folder holds even if another program or command wrote it.
    #[arg(long)]
    pub force: bool,
}

fn read_landmarks(a: &Args, plan: &Plan) -> anyhow::Result<Vec<Landmark>> {
    let path = match (&a.landmarks, &plan.landmarks) {
        (Some(p), _) => p.clone(),
        (None, Some(l)) => plan.base.join(&l.file),
        (None, None) => return Ok(Vec::new()),
    };
    Ok(landmarks::read(&path)?)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mask = masque::io::read_tet_mesh(&a.mask)?;
    let plan = Plan::read(&a.plan)?;
    let lms = read_landmarks(&a, &plan)?;
    let sweep = a.sweep.as_deref().map(Sweep::parse).transpose()?;
    masque::io::check_folder(&a.out, "osteotomy", a.force)?;
    let quiet = a.json;
    let say = |s: String| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let mask_source = a.mask.display().to_string();
    let mut outcome = predict(&mask, &mask_source, &plan, &lms, sweep.as_ref(), &say)?;
    // Written whole or not at all (a killed run leaves the earlier folder).
    let staged = masque::io::Staged::new(&a.out, "osteotomy", a.force)?;
    outcome.write_as(staged.path(), &a.out, !a.no_render)?;
    super::say_replaced(&a.out, staged.commit()?);
    if a.json {
        println!("{}", outcome.report_json()?);
        return Ok(());
    }
    print_summary(&outcome.report);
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
