use masque::io::{self, VtkMesh};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input mesh.
    pub input: PathBuf,
    /// Output mesh; format from the extension.
    pub output: PathBuf,
    /// Merge duplicated vertices of a surface before writing (the default
    /// for an STL input, which stores every triangle's corners apart).
    #[arg(long)]
    pub merge: bool,
    /// Keep an STL input's duplicated vertices (a triangle soup) as they are.
    #[arg(long = "keep-duplicates", conflicts_with = "merge")]
    pub keep_duplicates: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let ext = |p: &PathBuf| {
        p.extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase()
    };
    let out_is_volume = ext(&a.output) == "vtu";
    let in_vtk = matches!(ext(&a.input).as_str(), "vtu" | "vtk");
    if in_vtk {
        if let VtkMesh::Volume(m) = io::read_vtk(&a.input)? {
            m.validate_topology(&a.input.display().to_string())?;
            if out_is_volume || ext(&a.output) == "vtk" {
                io::write_tet_mesh(&a.output, &m)?;
            } else {
                // A volume written to a surface format: its boundary.
                let b = masque::mesh::topology::extract_boundary(&m);
                io::write_surface(&a.output, &b.surface)?;
            }
            return Ok(());
        }
    }
    let mut s = io::read_surface(&a.input)?;
    if a.merge || (ext(&a.input) == "stl" && !a.keep_duplicates) {
        masque::mesh::topology::merge_duplicate_vertices(&mut s, 0.0);
    }
    if out_is_volume {
        anyhow::bail!(masque::Error::input(format!(
            "{}: a surface cannot be written as a tetrahedral .vtu; use .vtp",
            a.output.display()
        )));
    }
    io::write_surface(&a.output, &s)?;
    Ok(())
}
