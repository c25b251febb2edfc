//! VTK legacy (`.vtk`) and XML (`.vtu`, `.vtp`, `.vti`): written through
//! vtkio, read by [`vtk_read`] (which also reads what meshio and ParaView write).
//!
//! A tet mesh is written as an unstructured grid of tetrahedra followed by its
//! labelled boundary faces as triangle cells; cell data `region` (per tet,
//! −1 on faces) and `patch` (per face, −1 on tets) tell them apart in
//! ParaView, and reading splits them again. Named point and cell data
//! round-trip (floating arrays as Float64, labels as Int32).

use super::{atomic_write, vtk_read};
use crate::error::{Error, Result};
use crate::mesh::{Attributes, DataArray, DataValues, TetMesh, TriMesh};
use nalgebra::Point3;
use std::path::Path;
use vtkio::model::{
    self, Attribute, ByteOrder, CellType, Cells, DataSet, ElementType, IOBuffer, Piece,
    PolyDataPiece, UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

/// What a VTK file held.
pub enum VtkMesh {
    Surface(TriMesh),
    Volume(TetMesh),
}

const REGION: &str = "region";
const PATCH: &str = "patch";
/// Region/patch arrays written by other tools, accepted on reading.
const REGION_ALIASES: [&str; 4] = [REGION, "gmsh:physical", "CellEntityIds", "tetgen:ref"];

pub fn read_vtk(path: &Path) -> Result<VtkMesh> {
    let bytes = super::read_bytes(path)?;
    let legacy = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("vtk"));
    let g = if legacy {
        vtk_read::read_legacy(path, &bytes)?
    } else {
        vtk_read::read_xml(path, &bytes)?
    };
    let parse = |m: &str| Error::parse(path, None, m.to_string());
    if g.points.len() % 3 != 0 {
        return Err(parse("point coordinate count is not a multiple of 3"));
    }
    let points: Vec<Point3<f64>> = g
        .points
        .chunks_exact(3)
        .map(|c| Point3::new(c[0], c[1], c[2]))
        .collect();
    check_data_lengths(&g, points.len(), path)?;
    let cells = MeshCells::split(&g.cells, path)?;
    Ok(if cells.tets.is_empty() {
        cells.surface(points, g.point_data, &g.cell_data)
    } else {
        cells.volume(points, g.point_data, &g.cell_data)
    })
}

/// Every point-data array has a tuple per point, every cell-data array one
/// per cell.
fn check_data_lengths(g: &vtk_read::RawGrid, points: usize, path: &Path) -> Result<()> {
    let bad = |what: &str, a: &DataArray, n: usize, of: &str| {
        Err(Error::parse(
            path,
            None,
            format!(
                "{what} data '{}' has {} tuples for {n} {of}",
                a.name,
                a.tuples()
            ),
        ))
    };
    if let Some(a) = g.point_data.iter().find(|a| a.tuples() != points) {
        return bad("point", a, points, "points");
    }
    if let Some(a) = g.cell_data.iter().find(|a| a.tuples() != g.cells.len()) {
        return bad("cell", a, g.cells.len(), "cells");
    }
    Ok(())
}

/// A VTK data set's cells as masque's: tets, and triangles (polygons,
/// quads and strips fanned), each with the cell it came from (to carry the
/// cell data); vertices and lines are skipped.
struct MeshCells {
    tets: Vec<[usize; 4]>,
    tris: Vec<[usize; 3]>,
    tet_rows: Vec<usize>,
    tri_rows: Vec<usize>,
}

impl MeshCells {
    fn split(cells: &[(u8, Vec<usize>)], path: &Path) -> Result<Self> {
        use vtk_read::*;
        let mut out = MeshCells {
            tets: Vec::new(),
            tris: Vec::new(),
            tet_rows: Vec::new(),
            tri_rows: Vec::new(),
        };
        for (c, (t, v)) in cells.iter().enumerate() {
            match (*t, v.len()) {
                (VTK_TETRA, 4) => {
                    out.tets.push([v[0], v[1], v[2], v[3]]);
                    out.tet_rows.push(c);
                }
                (VTK_TRIANGLE | VTK_POLYGON | VTK_QUAD, n) if n >= 3 => {
                    for k in 1..n - 1 {
                        out.tris.push([v[0], v[k], v[k + 1]]);
                        out.tri_rows.push(c);
                    }
                }
                (VTK_TRIANGLE_STRIP, n) if n >= 3 => {
                    for k in 0..n - 2 {
                        out.tris.push(if k % 2 == 0 { [v[k], v[k + 1], v[k + 2]] } else { [v[k + 1], v[k], v[k + 2]] });
                        out.tri_rows.push(c);
                    }
                }
                (VTK_VERTEX | VTK_POLY_VERTEX | VTK_LINE | VTK_POLY_LINE, _) => {}
                (other, n) => {
                    return Err(Error::parse(
                        path,
                        None,
                        format!("cell {c} has VTK type {other} with {n} points: masque reads tetrahedra (10) and triangles/polygons only"),
                    ))
                }
            }
        }
        Ok(out)
    }

    /// A tet mesh: the triangles are its labelled faces (patch from `patch`,
    /// `region`, or Gmsh's and Dolfin's names), regions from the tets' labels.
    fn volume(
        self,
        points: Vec<Point3<f64>>,
        point: Vec<DataArray>,
        cell: &[DataArray],
    ) -> VtkMesh {
        let mut tet_data: Vec<DataArray> = cell.iter().map(|a| a.gather(&self.tet_rows)).collect();
        let mut face_data: Vec<DataArray> = cell.iter().map(|a| a.gather(&self.tri_rows)).collect();
        let regions = take_labels(&mut tet_data, &REGION_ALIASES);
        let patches = take_labels(
            &mut face_data,
            &[PATCH, REGION, "gmsh:physical", "CellEntityIds"],
        );
        tet_data.retain(|a| a.name != PATCH);
        let face_patches = if self.tris.is_empty() {
            vec![]
        } else {
            patches.unwrap_or_else(|| vec![-1; self.tris.len()])
        };
        VtkMesh::Volume(TetMesh {
            vertices: points,
            tets: self.tets,
            regions: regions.unwrap_or_default(),
            faces: self.tris,
            face_patches,
            data: Attributes {
                point,
                cell: tet_data,
            },
        })
    }

    /// A surface, patches from `patch` or `region`.
    fn surface(
        self,
        points: Vec<Point3<f64>>,
        point: Vec<DataArray>,
        cell: &[DataArray],
    ) -> VtkMesh {
        let mut tri_data: Vec<DataArray> = cell.iter().map(|a| a.gather(&self.tri_rows)).collect();
        let patches = take_labels(&mut tri_data, &[PATCH, REGION]);
        VtkMesh::Surface(TriMesh {
            vertices: points,
            triangles: self.tris,
            patches: patches.unwrap_or_default(),
            data: Attributes {
                point,
                cell: tri_data,
            },
        })
    }
}

/// Remove the first single-component array whose name is in `names`, as labels.
fn take_labels(arrays: &mut Vec<DataArray>, names: &[&str]) -> Option<Vec<i32>> {
    for n in names {
        if let Some(i) = arrays
            .iter()
            .position(|a| a.name == *n && a.components == 1)
        {
            let a = arrays.remove(i);
            return Some(match a.values {
                DataValues::I32(v) => v,
                DataValues::F64(v) => v.into_iter().map(|x| x.round() as i32).collect(),
            });
        }
    }
    None
}

fn attribute(a: &DataArray) -> Attribute {
    let elem = match a.components {
        1 => ElementType::Scalars {
            num_comp: 1,
            lookup_table: None,
        },
        3 => ElementType::Vectors,
        n => ElementType::Generic(n as u32),
    };
    let data = match &a.values {
        DataValues::F64(v) => IOBuffer::F64(v.clone()),
        DataValues::I32(v) => IOBuffer::I32(v.clone()),
    };
    Attribute::DataArray(model::DataArray {
        name: a.name.clone(),
        elem,
        data,
    })
}

fn flat_points(points: &[Point3<f64>]) -> IOBuffer {
    IOBuffer::F64(points.iter().flat_map(|p| [p.x, p.y, p.z]).collect())
}

fn export(path: &Path, vtk: Vtk) -> Result<()> {
    let legacy = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("vtk"));
    atomic_write(path, |w| {
        let r = if legacy {
            vtk.write_legacy(w)
        } else {
            vtk.write_xml(w)
        };
        r.map_err(|e| std::io::Error::other(e.to_string()))
    })
}

/// Version, title and byte order: legacy `.vtk` files are written as
/// version 4.2, big endian (the legacy format's only byte order); XML as
/// version 1.0, little endian.
/// A legacy file's title carries the frame (`io::frame`) as Slicer reads it.
fn header(title: &str, legacy: bool) -> (Version, String, ByteOrder) {
    if legacy {
        (
            Version::new((4, 2)),
            format!("{title} {}", super::frame::SPACE_TAG),
            ByteOrder::BigEndian,
        )
    } else {
        (
            Version::new((1, 0)),
            title.to_string(),
            ByteOrder::LittleEndian,
        )
    }
}

pub fn write_surface(path: &Path, mesh: &TriMesh) -> Result<()> {
    let legacy = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("vtk"));
    let mut cell: Vec<Attribute> = mesh.data.cell.iter().map(attribute).collect();
    if !mesh.patches.is_empty() {
        cell.push(attribute(&DataArray::labels(PATCH, mesh.patches.clone())));
    }
    let data = model::Attributes {
        point: mesh.data.point.iter().map(attribute).collect(),
        cell,
    };
    let conn: Vec<u64> = mesh
        .triangles
        .iter()
        .flat_map(|t| t.map(|v| v as u64))
        .collect();
    let offsets: Vec<u64> = (1..=mesh.triangles.len() as u64).map(|i| 3 * i).collect();
    let (version, title, byte_order) = header("masque surface", legacy);
    let polys = if legacy {
        VertexNumbers::Legacy {
            num_cells: mesh.triangles.len() as u32,
            vertices: mesh
                .triangles
                .iter()
                .flat_map(|t| [3, t[0] as u32, t[1] as u32, t[2] as u32])
                .collect(),
        }
    } else {
        VertexNumbers::XML {
            connectivity: conn,
            offsets,
        }
    };
    let vtk = Vtk {
        version,
        title,
        byte_order,
        file_path: None,
        data: DataSet::inline(PolyDataPiece {
            points: flat_points(&mesh.vertices),
            polys: Some(polys),
            data,
            ..Default::default()
        }),
    };
    export(path, vtk)
}

pub fn write_volume(path: &Path, mesh: &TetMesh) -> Result<()> {
    let legacy = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("vtk"));
    let nt = mesh.tets.len();
    let nf = mesh.faces.len();
    let pad = |a: &DataArray| -> DataArray {
        let extra = nf * a.components;
        let values = match &a.values {
            DataValues::F64(v) => DataValues::F64(
                v.iter()
                    .copied()
                    .chain(std::iter::repeat(f64::NAN).take(extra))
                    .collect(),
            ),
            DataValues::I32(v) => DataValues::I32(
                v.iter()
                    .copied()
                    .chain(std::iter::repeat(-1).take(extra))
                    .collect(),
            ),
        };
        DataArray {
            name: a.name.clone(),
            components: a.components,
            values,
        }
    };
    let mut cell: Vec<Attribute> = mesh.data.cell.iter().map(|a| attribute(&pad(a))).collect();
    let regions: Vec<i32> = (0..nt)
        .map(|t| mesh.region(t))
        .chain(std::iter::repeat(-1).take(nf))
        .collect();
    cell.push(attribute(&DataArray::labels(REGION, regions)));
    if nf > 0 {
        let patches: Vec<i32> = std::iter::repeat(-1)
            .take(nt)
            .chain(mesh.face_patches.iter().copied())
            .collect();
        cell.push(attribute(&DataArray::labels(PATCH, patches)));
    }
    let mut types = vec![CellType::Tetra; nt];
    types.extend(std::iter::repeat(CellType::Triangle).take(nf));
    let cell_verts = if legacy {
        let mut vertices = Vec::with_capacity(5 * nt + 4 * nf);
        for t in &mesh.tets {
            vertices.push(4);
            vertices.extend(t.iter().map(|&v| v as u32));
        }
        for f in &mesh.faces {
            vertices.push(3);
            vertices.extend(f.iter().map(|&v| v as u32));
        }
        VertexNumbers::Legacy {
            num_cells: (nt + nf) as u32,
            vertices,
        }
    } else {
        let mut connectivity: Vec<u64> =
            mesh.tets.iter().flat_map(|t| t.map(|v| v as u64)).collect();
        connectivity.extend(mesh.faces.iter().flat_map(|f| f.map(|v| v as u64)));
        let mut offsets: Vec<u64> = (1..=nt as u64).map(|i| 4 * i).collect();
        offsets.extend((1..=nf as u64).map(|i| 4 * nt as u64 + 3 * i));
        VertexNumbers::XML {
            connectivity,
            offsets,
        }
    };
    let (version, title, byte_order) = header("masque tetrahedral mesh", legacy);
    let vtk = Vtk {
        version,
        title,
        byte_order,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: flat_points(&mesh.vertices),
            cells: Cells { cell_verts, types },
            data: model::Attributes {
                point: mesh.data.point.iter().map(attribute).collect(),
                cell,
            },
        }),
    };
    export(path, vtk)
}

/// Write a scalar field sampled on a regular grid as `.vti` image data.
/// `values` are x-fastest, dims = number of samples per axis.
pub fn write_image_data(
    path: &Path,
    origin: [f64; 3],
    spacing: [f64; 3],
    dims: [usize; 3],
    arrays: &[DataArray],
) -> Result<()> {
    let extent = model::Extent::Ranges([
        0..=(dims[0] as i32 - 1),
        0..=(dims[1] as i32 - 1),
        0..=(dims[2] as i32 - 1),
    ]);
    let vtk = Vtk {
        version: Version::new((1, 0)),
        title: "masque grid".into(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::ImageData {
            extent: extent.clone(),
            origin: origin.map(|x| x as f32),
            spacing: spacing.map(|x| x as f32),
            meta: None,
            pieces: vec![Piece::Inline(Box::new(model::ImageDataPiece {
                extent,
                data: model::Attributes {
                    point: arrays.iter().map(attribute).collect(),
                    cell: vec![],
                },
            }))],
        },
    };
    export(path, vtk)
}
