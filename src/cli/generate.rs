use masque::mesh::generate;
use nalgebra::Point3;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(clap::Subcommand, Debug)]
pub enum What {
    /// A box of Kuhn-split cubes.
    Box {
        #[arg(long, num_args = 3, default_values_t = [0.0, 0.0, 0.0])]
        min: Vec<f64>,
        #[arg(long, num_args = 3, default_values_t = [1.0, 1.0, 1.0])]
        max: Vec<f64>,
        /// Cells per axis.
        #[arg(long, num_args = 3, default_values_t = [8, 8, 8])]
        cells: Vec<usize>,
        #[arg(long)]
        out: PathBuf,
    },
    /// A spherical shell r ≤ |x| ≤ R (icosphere × radial layers).
    Shell {
        #[arg(long, default_value_t = 1.0)]
        inner: f64,
        #[arg(long, default_value_t = 2.0)]
        outer: f64,
        /// Icosphere subdivision level.
        #[arg(long, default_value_t = 3)]
        level: usize,
        #[arg(long, default_value_t = 4)]
        layers: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Uniform refinement of a tet mesh: each tet into 8, labelled faces into 4 (labels and
    /// regions kept); or, with --box and --max-edge, local longest-edge bisection inside a box.
    Refine {
        /// The tet mesh to refine.
        #[arg(long)]
        mesh: PathBuf,
        /// How many times (each multiplies the tets by 8).
        #[arg(long, default_value_t = 1)]
        times: usize,
        /// Refine only the tets whose centroid is in this box (min x y z, max x y z) ...
        #[arg(long, num_args = 6, allow_negative_numbers = true, value_names = ["XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"], requires = "max_edge")]
        r#box: Option<Vec<f64>>,
        /// ... until none of their edges is longer than this (bisection; the mesh stays conforming).
        #[arg(long, requires = "box")]
        max_edge: Option<f64>,
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let (What::Box { out, .. } | What::Shell { out, .. } | What::Refine { out, .. }) = &a.what;
    masque::io::check_output(out, masque::io::Output::TetMesh)?;
    let (mesh, out) = match a.what {
        What::Box {
            min,
            max,
            cells,
            out,
        } => {
            if (0..3).any(|k| !(max[k] > min[k])) || cells.iter().any(|&c| c == 0) {
                anyhow::bail!(masque::Error::input(
                    "box: need max > min on every axis and at least one cell per axis"
                ));
            }
            (
                generate::box_tets(
                    Point3::new(min[0], min[1], min[2]),
                    Point3::new(max[0], max[1], max[2]),
                    [cells[0], cells[1], cells[2]],
                ),
                out,
            )
        }
        What::Shell {
            inner,
            outer,
            level,
            layers,
            out,
        } => {
            if !(inner > 0.0 && outer > inner) || layers == 0 || level > 8 {
                anyhow::bail!(masque::Error::input(
                    "shell: need 0 < inner < outer, layers ≥ 1, level ≤ 8"
                ));
            }
            (
                generate::spherical_shell(Point3::origin(), inner, outer, level, layers),
                out,
            )
        }
        What::Refine {
            mesh,
            out,
            r#box: Some(b),
            max_edge: Some(h),
            ..
        } => {
            if !(h > 0.0) || (0..3).any(|k| !(b[k + 3] >= b[k])) {
                anyhow::bail!(masque::Error::input(
                    "refine: --max-edge must be positive and the box's max ≥ its min"
                ));
            }
            let m = masque::io::read_tet_mesh(&mesh)?;
            let inside = |c: &Point3<f64>| (0..3).all(|k| c[k] >= b[k] && c[k] <= b[k + 3]);
            (masque::mesh::refine::bisect_region(&m, inside, h), out)
        }
        What::Refine {
            mesh, times, out, ..
        } => {
            if times == 0 || times > 4 {
                anyhow::bail!(masque::Error::input(
                    "refine: --times must be 1 to 4 (each multiplies the tets by 8)"
                ));
            }
            let m = masque::io::read_tet_mesh(&mesh)?;
            (
                masque::mesh::refine::subdivide_times(&m, times as u32)
                    .map_err(|e| e.in_file(&mesh))?,
                out,
            )
        }
    };
    masque::io::write_tet_mesh(&out, &mesh)?;
    eprintln!(
        "wrote {} ({} vertices, {} tets)",
        out.display(),
        mesh.vertices.len(),
        mesh.tets.len()
    );
    Ok(())
}
