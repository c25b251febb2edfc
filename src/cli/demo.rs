//! `masque demo`: the main job on embedded data (no input files needed).
//! Stage "fem": the FEM core against analytic answers.

use masque::fem::verify;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "demo")]
    pub out: PathBuf,
    /// Print the report as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Rate {
    h: f64,
    l2_error: f64,
    h1_error: f64,
    l2_rate: Option<f64>,
    h1_rate: Option<f64>,
}

#[derive(Serialize)]
struct FemStage {
    patch_test_max_rel_error: f64,
    manufactured: Vec<Rate>,
    lame: Vec<verify::LameResult>,
    lame_mesh: String,
    seconds: f64,
}

#[derive(Serialize)]
struct Report {
    fem: FemStage,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).map_err(|e| masque::Error::io(&a.out, e))?;
    let say = |s: String| {
        if !a.json {
            eprintln!("{s}");
        }
    };
    let t0 = Instant::now();
    say("[fem] patch test, manufactured solution, Lamé thick sphere".into());
    let patch = verify::patch_test(6, 1)?;
    let mut rates: Vec<Rate> = Vec::new();
    for n in [2, 4, 8, 16, 32] {
        let (h, l2, h1) = verify::manufactured_errors(n)?;
        let prev = rates.last();
        rates.push(Rate {
            h,
            l2_error: l2,
            h1_error: h1,
            l2_rate: prev.map(|p| (p.l2_error / l2).log2()),
            h1_rate: prev.map(|p| (p.h1_error / h1).log2()),
        });
    }
    let mut lame = Vec::new();
    let mut mesh_path = String::new();
    for (level, layers) in [(2, 5), (3, 10), (4, 20)] {
        let (mesh, r) = verify::lame_sphere_solution(level, layers)?;
        if level == 4 {
            let p = a.out.join("fem_lame_shell.vtu");
            masque::io::write_tet_mesh(&p, &mesh)?;
            mesh_path = p.display().to_string();
        }
        lame.push(r);
    }
    let report = Report {
        fem: FemStage {
            patch_test_max_rel_error: patch,
            manufactured: rates,
            lame,
            lame_mesh: mesh_path,
            seconds: t0.elapsed().as_secs_f64(),
        },
    };
    let json = serde_json::to_string_pretty(&report)?;
    let rp = a.out.join("report.json");
    masque::io::atomic_write(&rp, |w| w.write_all(json.as_bytes()))?;
    if a.json {
        println!("{json}");
        return Ok(());
    }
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
    println!(
        "  wrote {} and {} ({:.1} s)",
        f.lame_mesh,
        rp.display(),
        f.seconds
    );
    Ok(())
}
