use masque::io::{self, VtkMesh};
use masque::mesh::{quality, topology, TetMesh, TriMesh};
use serde::Serialize;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Mesh file (stl, obj, ply, off, vtk, vtp, vtu).
    pub file: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct SurfaceInfo {
    kind: &'static str,
    vertices: usize,
    triangles: usize,
    vertices_after_merging_duplicates: usize,
    bounds_min: [f64; 3],
    bounds_max: [f64; 3],
    components: usize,
    area: f64,
    enclosed_volume: Option<f64>,
    /// For a closed surface: "outward", or "inward" when its enclosed volume
    /// is negative (every triangle wound the other way).
    facing: Option<&'static str>,
    topology: topology::SurfaceTopology,
    patches: Vec<i32>,
    point_data: Vec<String>,
    cell_data: Vec<String>,
}

#[derive(Serialize)]
struct VolumeInfo {
    kind: &'static str,
    vertices: usize,
    tets: usize,
    labelled_faces: usize,
    bounds_min: [f64; 3],
    bounds_max: [f64; 3],
    components: usize,
    volume: f64,
    regions: Vec<i32>,
    patches: Vec<i32>,
    boundary_faces: usize,
    boundary: topology::SurfaceTopology,
    quality: quality::TetQuality,
    point_data: Vec<String>,
    cell_data: Vec<String>,
}

fn arr(p: nalgebra::Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

fn names(a: &[masque::mesh::DataArray]) -> Vec<String> {
    a.iter().map(|a| a.name.clone()).collect()
}

fn surface_info(m: TriMesh) -> SurfaceInfo {
    let (lo, hi) = m.bounds().unwrap_or_default();
    let mut merged = m.clone();
    topology::merge_duplicate_vertices(&mut merged, 0.0);
    let topo = topology::surface_topology(&merged);
    let (_, components) = topology::surface_components(&merged);
    SurfaceInfo {
        kind: "surface",
        vertices: m.vertices.len(),
        triangles: m.triangles.len(),
        vertices_after_merging_duplicates: merged.vertices.len(),
        bounds_min: arr(lo),
        bounds_max: arr(hi),
        components,
        area: m.area(),
        enclosed_volume: topo.watertight.then(|| merged.signed_volume()),
        facing: topo.watertight.then(|| {
            if merged.signed_volume() < 0.0 {
                "inward"
            } else {
                "outward"
            }
        }),
        topology: topo,
        patches: masque::mesh::labels::present(m.patches.iter().copied()),
        point_data: names(&m.data.point),
        cell_data: names(&m.data.cell),
    }
}

fn volume_info(m: TetMesh) -> VolumeInfo {
    let (lo, hi) = m.bounds().unwrap_or_default();
    let b = topology::extract_boundary(&m);
    VolumeInfo {
        kind: "tetrahedral mesh",
        vertices: m.vertices.len(),
        tets: m.tets.len(),
        labelled_faces: m.faces.len(),
        bounds_min: arr(lo),
        bounds_max: arr(hi),
        components: topology::tet_components(&m).1,
        volume: m.volume(),
        regions: m.regions_present(),
        patches: m.patches_present(),
        boundary_faces: b.surface.triangles.len(),
        boundary: topology::surface_topology(&b.surface),
        quality: quality::tet_quality(&m),
        point_data: names(&m.data.point),
        cell_data: names(&m.data.cell),
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let ext = a
        .file
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let volume = match ext.as_str() {
        "vtu" | "vtk" => match io::read_vtk(&a.file)? {
            VtkMesh::Volume(m) => {
                m.validate_topology(&a.file.display().to_string())?;
                Some(m)
            }
            VtkMesh::Surface(s) => {
                s.validate(&a.file.display().to_string())?;
                return report_surface(s, a.json);
            }
        },
        _ => None,
    };
    match volume {
        Some(m) => {
            let i = volume_info(m);
            if a.json {
                return super::print_json(&i);
            }
            println!("{}: tetrahedral mesh", a.file.display());
            println!(
                "  vertices {}, tets {}, labelled boundary faces {}",
                i.vertices, i.tets, i.labelled_faces
            );
            println!("  bounds {:?} .. {:?}", i.bounds_min, i.bounds_max);
            println!("  components {}, volume {:.6}", i.components, i.volume);
            println!("  regions {:?}, face patches {:?}", i.regions, i.patches);
            println!(
                "  boundary: {} faces, watertight {}, manifold {}, oriented {}",
                i.boundary_faces, i.boundary.watertight, i.boundary.manifold, i.boundary.oriented
            );
            println!(
                "  quality: scaled Jacobian min {:.4} mean {:.4}, inverted {}, volume min {:.3e} max {:.3e}",
                i.quality.min_scaled_jacobian, i.quality.mean_scaled_jacobian, i.quality.inverted, i.quality.min_volume, i.quality.max_volume
            );
            println!(
                "  point data {:?}, cell data {:?}",
                i.point_data, i.cell_data
            );
            Ok(())
        }
        None => report_surface(io::read_surface(&a.file)?, a.json),
    }
}

fn report_surface(m: TriMesh, json: bool) -> anyhow::Result<()> {
    let i = surface_info(m);
    if json {
        return super::print_json(&i);
    }
    println!(
        "surface: {} vertices ({} after merging duplicates), {} triangles",
        i.vertices, i.vertices_after_merging_duplicates, i.triangles
    );
    println!("  bounds {:?} .. {:?}", i.bounds_min, i.bounds_max);
    println!("  components {}, area {:.6}", i.components, i.area);
    let t = &i.topology;
    println!(
        "  watertight {}, manifold {}, oriented {} (boundary edges {}, non-manifold edges {}, non-manifold vertices {}, misoriented edges {})",
        t.watertight, t.manifold, t.oriented, t.boundary_edges, t.non_manifold_edges, t.non_manifold_vertices, t.inconsistently_oriented_edges
    );
    if let Some(v) = i.enclosed_volume {
        println!("  enclosed volume {v:.6}");
    }
    if i.facing == Some("inward") {
        println!(
            "  oriented INWARD: the enclosed volume is negative, every triangle is wound the other way \
             (sdf, match and wrap take it turned outward, with a warning; `masque convert` does not change it)"
        );
    }
    if !i.patches.is_empty() {
        println!("  patches {:?}", i.patches);
    }
    Ok(())
}
