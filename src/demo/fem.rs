//! Demo stage "fem": the FEM core against analytic answers — the patch
//! test, the manufactured solution's convergence rates, the Lamé thick
//! sphere under internal pressure (with a picture of its error).

use crate::error::Result;
use crate::fem::verify::{self, LameResult, Rate};
use crate::mesh::{topology, TetMesh};
use crate::report::{render_both, RenderOptions};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Serialize)]
pub struct FemStage {
    pub patch_test_max_rel_error: f64,
    pub manufactured: Vec<Rate>,
    pub lame: Vec<LameResult>,
    pub lame_mesh: String,
    pub seconds: f64,
}

pub fn fem_stage(out: &Path, quick: bool) -> Result<FemStage> {
    let t0 = Instant::now();
    let patch = verify::patch_test(6, 1)?;
    // --quick: one refinement fewer of each (the finest levels are 90 % of
    // the stage's time; `tests/fem_verify.rs` asserts the full figures).
    let (cubes, shells): (&[usize], &[(usize, usize)]) = if quick {
        (&[2, 4, 8, 16], &[(2, 5), (3, 10)])
    } else {
        (&[2, 4, 8, 16, 32], &[(2, 5), (3, 10), (4, 20)])
    };
    let manufactured = verify::convergence(cubes)?;
    let mut lame = Vec::new();
    let mut mesh_path = String::new();
    let finest = shells.last().unwrap().0;
    for &(level, layers) in shells {
        let (mesh, r) = verify::lame_sphere_solution(level, layers)?;
        if level == finest {
            let p = out.join("fem_lame_shell.vtu");
            crate::io::write_tet_mesh(&p, &mesh)?;
            mesh_path = p.display().to_string();
            render_inner_error(&mesh, &out.join("fem_lame_inner_error.png"))?;
        }
        lame.push(r);
    }
    Ok(FemStage {
        patch_test_max_rel_error: patch,
        manufactured,
        lame,
        lame_mesh: mesh_path,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// A picture: the Lamé shell's inner sphere (r = 1) coloured by the nodal
/// error |u − u_exact| (point data `error`).
fn render_inner_error(mesh: &TetMesh, path: &Path) -> Result<()> {
    let b = topology::extract_boundary(mesh);
    let inner = b.sub_surface(|t| b.surface.triangle(t)[0].coords.norm() < 1.5);
    let err: Option<Vec<f64>> = mesh.data.point("error").map(|e| {
        let e = e.gather(&inner.to_volume);
        (0..e.tuples()).map(|i| e.values.get_f64(i)).collect()
    });
    render_both(
        &inner.surface,
        err.as_deref().map(crate::report::Field::Point),
        &RenderOptions {
            size: 400,
            units: "mm".into(),
            ..Default::default()
        },
    )?
    .write_png(path)
}
