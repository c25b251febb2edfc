use masque::io::{self, landmarks, Output, VtkMesh};
use masque::mesh::quality;
use masque::morph::{far_from_surface, fit_landmarks, Kernel, LandmarkFit};
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum KernelArg {
    /// φ(r) = r² log r, the seed's.
    ThinPlate,
    /// φ(r) = −r, the 3D bending-energy minimiser.
    Biharmonic,
}

#[derive(clap::Args, Debug)]
pub struct TpsArgs {
    /// The mesh to warp: a surface (stl, obj, ply, off, vtp, vtk) or a tet mesh (vtu, vtk).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Landmarks on the mesh (CSV: name,x,y,z).
    #[arg(long)]
    pub from: PathBuf,
    /// Where they go (CSV; paired with --from by name).
    #[arg(long)]
    pub to: PathBuf,
    /// Smoothing γ of eq. 1 (0: interpolate the landmarks; seed 000: 0.1).
    #[arg(long, default_value_t = 0.1)]
    pub gamma: f64,
    #[arg(long, value_enum, default_value = "thin-plate")]
    pub kernel: KernelArg,
    /// The warped mesh (same kind as --mesh).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Report {
    #[serde(flatten)]
    fit: LandmarkFit,
    vertices: usize,
    /// Tets of a tet mesh inverted (or flat) by the warp.
    inverted: Option<usize>,
}

pub fn tps(a: TpsArgs) -> anyhow::Result<()> {
    let volume = matches!(
        a.mesh
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("vtu" | "vtk")
    ) && matches!(io::read_vtk(&a.mesh)?, VtkMesh::Volume(_));
    io::check_output(
        &a.out,
        if volume {
            Output::TetMesh
        } else {
            Output::Surface
        },
    )?;
    if same_file(&a.mesh, &a.out) {
        return Err(masque::Error::input(format!(
            "--out {} is the input mesh: write the warped mesh elsewhere (a rerun would warp it twice)",
            a.out.display()
        ))
        .into());
    }
    let kernel = match a.kernel {
        KernelArg::ThinPlate => Kernel::ThinPlate,
        KernelArg::Biharmonic => Kernel::Biharmonic,
    };
    let from = landmarks::read_csv(&a.from)?;
    let to = landmarks::read_csv(&a.to)?;
    let (f, fit) = fit_landmarks(&from, &to, a.gamma, kernel)?;
    let far = |surface: &masque::mesh::TriMesh| -> anyhow::Result<()> {
        if let Some((name, d, diag)) = far_from_surface(surface, &from)? {
            return Err(masque::Error::input(format!(
                "{}: landmark {name} lies {d:.4} from {} (whose size is {diag:.4}): the landmarks are not in \
                 the mesh's frame or units",
                a.from.display(),
                a.mesh.display()
            ))
            .into());
        }
        Ok(())
    };
    let (vertices, inverted) = if volume {
        let mut m = io::read_tet_mesh(&a.mesh)?;
        far(&masque::mesh::topology::extract_boundary(&m).surface)?;
        m.vertices = f.apply_all(&m.vertices);
        let inv = quality::tet_quality(&m).inverted;
        io::write_tet_mesh(&a.out, &m)?;
        (m.vertices.len(), Some(inv))
    } else {
        let mut m = io::read_surface(&a.mesh)?;
        far(&m)?;
        m.vertices = f.apply_all(&m.vertices);
        io::write_surface(&a.out, &m)?;
        (m.vertices.len(), None)
    };
    for w in fit.warnings() {
        eprintln!("warning: {w}");
    }
    if let Some(n) = inverted.filter(|&n| n > 0) {
        eprintln!("warning: the warp inverted {n} tets (try a larger --gamma, or fewer conflicting landmarks)");
    }
    let r = Report {
        fit,
        vertices,
        inverted,
    };
    if a.json {
        return super::print_json(&r);
    }
    let g = r.fit.gamma;
    println!(
        "{} landmarks, γ {}: residual RMS {:.4}, max {:.4} (mesh units), bending {:.4e}; {} vertices warped{}; wrote {}",
        r.fit.names.len(),
        if g == 0.0 || (1e-4..1e4).contains(&g) { format!("{}", g.abs()) } else { format!("{g:.3e}") },
        r.fit.rms_residual,
        r.fit.max_residual,
        r.fit.bending_energy,
        r.vertices,
        r.inverted.map(|n| format!(", {n} tets inverted")).unwrap_or_default(),
        a.out.display()
    );
    Ok(())
}

/// Whether two paths name one existing file.
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}
