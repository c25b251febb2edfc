//! `masque render`: look at a surface (or a tet mesh's boundary) without ParaView.

use masque::io::{self, VtkMesh};
use masque::mesh::{topology, DataArray, DataValues, TriMesh};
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
    /// Point-data array to colour by (a vector array is shown by its magnitude).
    #[arg(long)]
    pub field: Option<String>,
    #[arg(long, value_enum, default_value = "both")]
    pub view: ViewArg,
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

fn field_values(a: &DataArray) -> Vec<f64> {
    let c = a.components;
    let get = |i: usize| match &a.values {
        DataValues::F64(v) => v[i],
        DataValues::I32(v) => v[i] as f64,
    };
    (0..a.tuples())
        .map(|t| {
            if c == 1 {
                get(t)
            } else {
                (0..c).map(|k| get(t * c + k).powi(2)).sum::<f64>().sqrt()
            }
        })
        .collect()
}

pub fn run(a: Args) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::Png)?;
    let is_vtk = matches!(
        a.mesh
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("vtu" | "vtk" | "vtp")
    );
    let surface: TriMesh = if is_vtk {
        match io::read_vtk(&a.mesh)? {
            VtkMesh::Surface(s) => {
                s.validate(&a.mesh.display().to_string())?;
                s
            }
            VtkMesh::Volume(m) => {
                m.validate_topology(&a.mesh.display().to_string())?;
                let b = topology::extract_boundary(&m);
                let mut s = b.surface;
                for arr in &m.data.point {
                    s.data.set_point(arr.gather(&b.to_volume));
                }
                s
            }
        }
    } else {
        io::read_surface(&a.mesh)?
    };
    let field = match &a.field {
        None => None,
        Some(name) => {
            let arr = surface.data.point(name).ok_or_else(|| {
                let names: Vec<&str> = surface.data.point.iter().map(|x| x.name.as_str()).collect();
                masque::Error::input(format!(
                    "{}: no point data '{name}' (present: {names:?})",
                    a.mesh.display()
                ))
            })?;
            Some(field_values(arr))
        }
    };
    let opts = RenderOptions {
        size: a.size,
        view: View::Front,
        range: a.range.as_ref().map(|r| (r[0], r[1])),
        units: a.units.clone(),
    };
    let img = match a.view {
        ViewArg::Front => render(&surface, field.as_deref(), &opts)?,
        ViewArg::Side => render(
            &surface,
            field.as_deref(),
            &RenderOptions {
                view: View::Side,
                ..opts
            },
        )?,
        ViewArg::Both => render_both(&surface, field.as_deref(), &opts)?,
    };
    img.write_png(&a.out)?;
    eprintln!("wrote {} ({}×{})", a.out.display(), img.width, img.height);
    Ok(())
}
