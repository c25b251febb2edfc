//! `masque render`: look at a surface (or a tet mesh's boundary) without ParaView.

use masque::io::{self, VtkMesh};
use masque::mesh::{topology, TriMesh};
use masque::report::render::{colour_field, warp, Field, Frame};
use masque::report::{render, render_both, RenderOptions, View};
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum ViewArg {
    Front,
    Side,
    Both,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A surface, or a tet mesh (its boundary is drawn).
    pub mesh: PathBuf,
    /// Data array to colour by: point data (interpolated), else cell data
    /// (flat; `von_mises` of `solve`, `region`, `patch`). A vector array is
    /// shown by its magnitude.
    #[arg(long)]
    pub field: Option<String>,
    /// Draw the surface displaced by this point vector array (`displacement`).
    #[arg(long)]
    pub warp: Option<String>,
    /// Factor on the --warp displacement.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub warp_scale: f64,
    #[arg(long, value_enum, default_value = "both")]
    pub view: ViewArg,
    /// The direction the face looks: +y in RAS (the phantom's, Slicer's
    /// RAS), -y in LPS (DICOM, Slicer's default for saved models).
    #[arg(long, default_value = "+y", allow_hyphen_values = true)]
    pub front: String,
    /// The direction of the top of the head.
    #[arg(long, default_value = "+z", allow_hyphen_values = true)]
    pub up: String,
    /// Frame the surface by its own principal axes instead of --front/--up
    /// (a scan in an unknown pose).
    #[arg(long, conflicts_with_all = ["front", "up"])]
    pub principal: bool,
    /// Colour range (default: the field's min and max).
    #[arg(long, num_args = 2, allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Units printed under the colour bar.
    #[arg(long, default_value = "mm")]
    pub units: String,
    /// Height of each view in pixels.
    #[arg(long, default_value_t = 600)]
    pub size: usize,
    #[arg(long)]
    pub out: PathBuf,
}

fn read(path: &std::path::Path) -> anyhow::Result<TriMesh> {
    let is_vtk = matches!(
        path.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("vtu" | "vtk" | "vtp")
    );
    if !is_vtk {
        return Ok(io::read_surface(path)?);
    }
    let name = path.display().to_string();
    Ok(match io::read_vtk(path)? {
        VtkMesh::Surface(s) => {
            s.validate(&name)?;
            s
        }
        VtkMesh::Volume(m) => {
            m.validate_topology(&name)?;
            topology::extract_boundary(&m).surface_with_data(&m)
        }
    })
}

pub fn run(a: Args) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::Png)?;
    let frame = if a.principal {
        Frame::Principal
    } else {
        Frame::Axes {
            front: Frame::axis(&a.front)?,
            up: Frame::axis(&a.up)?,
        }
    };
    let mut surface = read(&a.mesh)?;
    if let Some(name) = &a.warp {
        surface = warp(&surface, name, a.warp_scale)
            .map_err(|e| masque::Error::input(format!("{}: {e}", a.mesh.display())))?;
    }
    let values = match &a.field {
        None => None,
        Some(name) => Some(
            colour_field(&surface, name)
                .map_err(|e| masque::Error::input(format!("{}: {e}", a.mesh.display())))?,
        ),
    };
    let field = values.as_ref().map(|(v, point)| {
        if *point {
            Field::Point(v)
        } else {
            Field::Cell(v)
        }
    });
    let opts = RenderOptions {
        size: a.size,
        view: View::Front,
        range: a.range.as_ref().map(|r| (r[0], r[1])),
        units: a.units.clone(),
        frame,
    };
    let img = match a.view {
        ViewArg::Front => render(&surface, field, &opts)?,
        ViewArg::Side => render(
            &surface,
            field,
            &RenderOptions {
                view: View::Side,
                ..opts
            },
        )?,
        ViewArg::Both => render_both(&surface, field, &opts)?,
    };
    img.write_png(&a.out)?;
    eprintln!("wrote {} ({}×{})", a.out.display(), img.width, img.height);
    Ok(())
}
