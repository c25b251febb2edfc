//! `masque demo`: the main job on embedded data (no input files needed).
//! The stages live in the library ([`masque::demo`]); this prints their tables.

use masque::demo::Report;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "demo")]
    pub out: PathBuf,
    /// Print the report as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// A smaller, faster run (3 coarser phantom subjects).
    #[arg(long)]
    pub quick: bool,
    /// Replace what the output folder holds even if another program or command wrote it.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let quiet = a.json;
    let say = |s: String| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    super::say_replaced(&a.out, masque::io::own_folder(&a.out, "demo", a.force)?);
    let report = masque::demo::run(&a.out, a.quick, &say)?;
    if a.json {
        println!("{}", report.json()?);
        return Ok(());
    }
    print_phantom(&report);
    print_wrap(&report);
    print_matching(&report);
    print_reconstruction(&report);
    print_osteotomy(&report);
    print_treatment(&report);
    print_fem(&report);
    print_geometry(&report);
    println!("report: {}", a.out.join("report.json").display());
    Ok(())
}

fn print_phantom(report: &Report) {
    let ph = &report.phantom;
    println!(
        "Phantom database: {} subjects in {}",
        ph.subjects, ph.database
    );
    println!(
        "  face discrepancy D to subject S00 after rigid alignment (mm): {}",
        ph.face_discrepancy_after_alignment
            .iter()
            .map(|x| format!("{x:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  masks: {} tets each (about), min scaled Jacobian {}",
        ph.mask_tets[0],
        ph.mask_min_scaled_jacobian
            .iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  pictures: {} ({:.1} s)",
        ph.pictures.join(", "),
        ph.seconds
    );
}

fn print_wrap(report: &Report) {
    println!("Sphere wrapping of the scanned skulls (seed 001 §2)");
    for c in &report.wrap.cases {
        println!(
            "  {} (level {}, {} vertices): {} iterations ({}), {:.1} % clamped ({:.1} % outside the pockets), {:.1} % stopped off the scan, {:.1} s",
            c.subject,
            c.resolution,
            c.gamma_vertices,
            c.iterations,
            c.stop_reason,
            100.0 * c.clamped_fraction,
            100.0 * c.clean.clamped_fraction_outside,
            100.0 * c.stopped_fraction,
            c.seconds
        );
        println!(
            "    to the clean skull: symmetric Hausdorff {:.2} mm outside the pockets ({}); {:.2} mm overall; mean {:.3} / {:.3} mm",
            c.clean.hausdorff_outside,
            c.regions_text(),
            c.clean.hausdorff,
            c.clean.wrapped_to_clean.mean,
            c.clean.clean_to_wrapped.mean
        );
        println!(
            "    d_H(Γ_k, scan) {:.2} → {:.2} mm, non-increasing: {}",
            c.hausdorff_first,
            c.hausdorff_last,
            c.monotone_text()
        );
    }
}

fn print_matching(report: &Report) {
    println!("Elastic shape matching (seed 001 §3)");
    for c in &report.matching.cases {
        println!(
            "  {} ({} tets): boundary error {:.3} → {:.4} mm (max |d_T| {:.3}), {} iterations, min scaled Jacobian {:.3}, {} inverted, {:.1} s (+ {:.1} s for the grid)",
            c.what, c.tets, c.initial_error, c.final_error, c.final_max_abs, c.iterations,
            c.min_scaled_jacobian, c.inverted, c.seconds, c.grid_seconds
        );
    }
}

fn print_reconstruction(report: &Report) {
    let r = &report.reconstruction;
    let s = &r.loo.summary;
    println!(
        "Face reconstruction, leave-one-out (seed 001 §4–5): {} folds, reference {}",
        s.folds, r.loo.reference
    );
    println!(
        "  D(predicted → true) {:.3} mean ({:.3}–{:.3}) mm; transported faces {:.3}, database faces {:.3} mean",
        s.predicted_to_true.mean,
        s.predicted_to_true.min,
        s.predicted_to_true.max,
        s.transported.mean,
        s.faces.mean
    );
    println!(
        "  true face ranked first {}/{}, every face closer {}/{}, closer than every database face {}/{}; \
         region of interest mean |e| {:.3} mm, {:.1} % within ±2.5 mm",
        s.rank_one,
        s.folds,
        s.every_face_closer,
        s.folds,
        s.closer_than_every_database_face,
        s.folds,
        s.region_of_interest_mean_abs.mean,
        100.0 * s.region_of_interest_within_2_5mm.mean
    );
    println!(
        "  {} at BMI {}: predictions at the extremes {:.2} mm apart ({:.1} s)",
        r.bmi_subject,
        r.bmi
            .iter()
            .map(|b| format!("{}", b.bmi))
            .collect::<Vec<_>>()
            .join(", "),
        r.bmi_extremes_apart,
        r.seconds
    );
}

fn print_osteotomy(report: &Report) {
    let o = &report.osteotomy;
    println!(
        "Osteotomy: Le Fort I, 5 mm advancement of {}'s maxilla ({} bone nodes moved, {} tets)",
        o.subject, o.bone_nodes_moved, o.tets
    );
    for c in &o.cases {
        println!(
            "  {}: max skin displacement {:.2} mm; soft/hard {}; set-up {:.2} s, solve {:.3} s",
            c.what,
            c.max_skin_displacement,
            c.ratios
                .iter()
                .map(|r| format!("{} {}", r.meaning, format!("{:.2}", r.soft_hard_ratio)))
                .collect::<Vec<_>>()
                .join(", "),
            c.setup_seconds,
            c.solve_seconds
        );
    }
    println!(
        "  sweep 0–10 mm: labrale superius moves {} mm ({} solves, {:.2} s on one factorisation)",
        o.sweep
            .iter()
            .map(|(_, y)| format!("{y:.2}"))
            .collect::<Vec<_>>()
            .join(", "),
        o.sweep.len(),
        o.sweep_seconds
    );
}

fn print_treatment(report: &Report) {
    let t = &report.treatment;
    println!("Treatment prediction (seed 003): {} phantom patients after a mandibular opening, lower third", t.patients);
    for (what, m) in [
        ("FEM, true plan, population ν", &t.fem),
        ("PCA + Laplacian, t = 0", &t.pca_mean),
        ("PCA + Laplacian, best t", &t.pca_best),
        ("PCA + Laplacian, β fitted to the outcome", &t.pca_fitted),
    ] {
        println!(
            "  {what}: mean |dev| {:.3} mm, 95th pct {:.3} mm, seed's figure (5 best ranges) {:.2} mm, worst {:.2} mm, {:.3} s per prediction",
            m.mean_abs, m.p95_abs, m.best_five_range, m.worst_range, m.seconds_per_prediction
        );
    }
    println!("  ({:.1} s)", t.seconds);
}

fn print_fem(report: &Report) {
    let f = &report.fem;
    println!("FEM core (P1 linear elasticity)");
    println!(
        "  patch test: max nodal error / max displacement = {:.2e}",
        f.patch_test_max_rel_error
    );
    println!("  manufactured solution on the unit cube (Kuhn tets):");
    println!("      h        L2 error    rate    H1 error    rate");
    for r in &f.manufactured {
        let fmt = |x: Option<f64>| {
            x.map(|v| format!("{v:.3}"))
                .unwrap_or_else(|| "  -  ".into())
        };
        println!(
            "    {:.4}   {:.3e}   {}   {:.3e}   {}",
            r.h,
            r.l2_error,
            fmt(r.l2_rate),
            r.h1_error,
            fmt(r.h1_rate)
        );
    }
    println!("  Lamé sphere a = 1, b = 2, internal pressure (radial error / u_r(a)):");
    println!("    level layers   nodes     tets   inner surface   all nodes");
    for r in &f.lame {
        println!(
            "    {:>5} {:>6} {:>7} {:>8}   {:>12.3e}   {:>9.3e}",
            r.level, r.layers, r.nodes, r.tets, r.inner_rel_error, r.max_rel_error
        );
    }
    println!("  wrote {} ({:.1} s)", f.lame_mesh, f.seconds);
}

fn print_geometry(report: &Report) {
    let g = &report.geometry;
    println!("Geometry");
    println!(
        "  D between spheres r = 60 and r = 50 (exact 10): {:.4} / {:.4}, Hausdorff {:.4}",
        g.discrepancy_outer_to_inner, g.discrepancy_inner_to_outer, g.hausdorff
    );
    println!(
        "  mask signed distance on a {}×{}×{} grid: {:.4} at r = 52 (exact −2), {:.4} at the centre (exact +50)",
        g.grid_dims[0], g.grid_dims[1], g.grid_dims[2], g.sdf_mid_tissue, g.sdf_centre
    );
    println!(
        "  ICP of a rotated copy: rotation error {:.2e}, RMS after {:.2e}",
        g.icp_rotation_error, g.icp_rms_final
    );
    println!("  wrote {} ({:.1} s)", g.mask_grid, g.seconds);
}
