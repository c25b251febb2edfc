//! VTK legacy (`.vtk`) and XML (`.vtu`, `.vtp`, `.vti`) through vtkio.
//!
//! A tet mesh is written as an unstructured grid of tetrahedra followed by its
//! labelled boundary faces as triangle cells; cell data `region` (per tet,
//! −1 on faces) and `patch` (per face, −1 on tets) tell them apart in
//! ParaView, and reading splits them again. Named point and cell data
//! round-trip (floating arrays as Float64, labels as Int32).

use super::atomic_write;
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
    super::read_bytes(path)?; // clear error for a missing or empty file
    let p = path.to_path_buf();
    // vtkio may panic on malformed input; turn that into a parse error.
    let vtk = std::panic::catch_unwind(move || Vtk::import(&p))
        .map_err(|_| Error::parse(path, None, "malformed VTK file (the parser gave up)"))?
        .map_err(|e| Error::parse(path, None, format!("not a readable VTK file: {e}")))?;
    let parse = |m: &str| Error::parse(path, None, m.to_string());
    match vtk.data {
        DataSet::UnstructuredGrid { pieces, .. } => {
            let piece = first_piece(pieces, path)?;
            let points = points(piece.points, path)?;
            let (conn, offsets) = piece.cells.cell_verts.into_xml();
            let types = piece.cells.types;
            if types.len() != offsets.len() {
                return Err(parse("cell types and cell connectivity disagree in length"));
            }
            let mut tets = Vec::new();
            let mut tris = Vec::new();
            let mut kinds = Vec::with_capacity(types.len()); // 0 tet, 1 tri, 2 ignored
            let mut start = 0usize;
            for (c, (&t, &end)) in types.iter().zip(&offsets).enumerate() {
                let end = end as usize;
                if end < start || end > conn.len() {
                    return Err(parse(&format!("cell {c} has an invalid offset")));
                }
                let v: Vec<usize> = conn[start..end].iter().map(|&i| i as usize).collect();
                start = end;
                match (t, v.len()) {
                    (CellType::Tetra, 4) => {
                        tets.push([v[0], v[1], v[2], v[3]]);
                        kinds.push(0)
                    }
                    (CellType::Triangle, 3) => {
                        tris.push([v[0], v[1], v[2]]);
                        kinds.push(1)
                    }
                    (CellType::Vertex | CellType::Line | CellType::PolyLine | CellType::PolyVertex, _) => kinds.push(2),
                    (other, n) => {
                        return Err(parse(&format!(
                            "cell {c} is a {other:?} with {n} points: masque reads tetrahedra and triangles only"
                        )))
                    }
                }
            }
            let (point_data, cell_data) = attributes(piece.data, path)?;
            let split = |keep: u8| -> Vec<DataArray> {
                cell_data
                    .iter()
                    .map(|a| select_rows(a, &kinds, keep))
                    .collect()
            };
            if !tets.is_empty() {
                let mut tet_data = split(0);
                let mut face_data = split(1);
                let regions = take_labels(&mut tet_data, &REGION_ALIASES);
                let patches = take_labels(
                    &mut face_data,
                    &[PATCH, REGION, "gmsh:physical", "CellEntityIds"],
                );
                tet_data.retain(|a| a.name != PATCH);
                let face_patches = if tris.is_empty() {
                    vec![]
                } else {
                    patches.unwrap_or_else(|| vec![-1; tris.len()])
                };
                Ok(VtkMesh::Volume(TetMesh {
                    vertices: points,
                    tets,
                    regions: regions.unwrap_or_default(),
                    faces: tris,
                    face_patches,
                    data: Attributes {
                        point: point_data,
                        cell: tet_data,
                    },
                }))
            } else {
                let mut tri_data = split(1);
                let patches = take_labels(&mut tri_data, &[PATCH, REGION]);
                Ok(VtkMesh::Surface(TriMesh {
                    vertices: points,
                    triangles: tris,
                    patches: patches.unwrap_or_default(),
                    data: Attributes {
                        point: point_data,
                        cell: tri_data,
                    },
                }))
            }
        }
        DataSet::PolyData { pieces, .. } => {
            let piece = first_piece(pieces, path)?;
            let points = points(piece.points, path)?;
            let mut triangles = Vec::new();
            let mut per_cell_rows = Vec::new(); // source cell of each triangle
            let nverts = piece.verts.as_ref().map_or(0, |v| v.num_cells())
                + piece.lines.as_ref().map_or(0, |v| v.num_cells());
            if let Some(polys) = piece.polys {
                let (conn, offsets) = polys.into_xml();
                let mut start = 0usize;
                for (c, &end) in offsets.iter().enumerate() {
                    let end = end as usize;
                    if end < start + 3 || end > conn.len() {
                        return Err(parse(&format!(
                            "polygon {c} has an invalid offset or fewer than 3 points"
                        )));
                    }
                    let v = &conn[start..end];
                    for k in 1..v.len() - 1 {
                        triangles.push([v[0] as usize, v[k] as usize, v[k + 1] as usize]);
                        per_cell_rows.push(nverts + c);
                    }
                    start = end;
                }
            }
            if piece.strips.as_ref().is_some_and(|s| s.num_cells() > 0) {
                return Err(parse(
                    "triangle strips are not supported; convert to polygons",
                ));
            }
            let (point_data, cell_data) = attributes(piece.data, path)?;
            let mut tri_data: Vec<DataArray> = cell_data
                .iter()
                .map(|a| gather_rows(a, &per_cell_rows))
                .collect();
            let patches = take_labels(&mut tri_data, &[PATCH, REGION]);
            Ok(VtkMesh::Surface(TriMesh {
                vertices: points,
                triangles,
                patches: patches.unwrap_or_default(),
                data: Attributes {
                    point: point_data,
                    cell: tri_data,
                },
            }))
        }
        _ => Err(parse(
            "VTK data set is neither an unstructured grid nor poly data",
        )),
    }
}

fn first_piece<P: model::PieceData>(pieces: Vec<Piece<P>>, path: &Path) -> Result<P> {
    if pieces.len() > 1 {
        return Err(Error::parse(
            path,
            None,
            "multi-piece VTK files are not supported",
        ));
    }
    pieces
        .into_iter()
        .next()
        .ok_or_else(|| Error::parse(path, None, "VTK file has no data piece"))?
        .into_loaded_piece_data(None)
        .map_err(|e| Error::parse(path, None, format!("cannot load VTK piece: {e}")))
}

fn points(buf: IOBuffer, path: &Path) -> Result<Vec<Point3<f64>>> {
    let v: Vec<f64> = buf
        .cast_into::<f64>()
        .ok_or_else(|| Error::parse(path, None, "point coordinates are not numeric"))?;
    if v.len() % 3 != 0 {
        return Err(Error::parse(
            path,
            None,
            "point coordinate count is not a multiple of 3",
        ));
    }
    Ok(v.chunks_exact(3)
        .map(|c| Point3::new(c[0], c[1], c[2]))
        .collect())
}

fn to_values(buf: IOBuffer) -> Option<DataValues> {
    Some(match buf {
        IOBuffer::F32(_) | IOBuffer::F64(_) => DataValues::F64(buf.cast_into::<f64>()?),
        IOBuffer::Bit(_) => return None,
        other => DataValues::I32(
            other
                .cast_into::<i64>()?
                .into_iter()
                .map(|x| x.clamp(i32::MIN as i64, i32::MAX as i64) as i32)
                .collect(),
        ),
    })
}

fn attributes(data: model::Attributes, path: &Path) -> Result<(Vec<DataArray>, Vec<DataArray>)> {
    let conv = |attrs: Vec<Attribute>| -> Result<Vec<DataArray>> {
        let mut out = Vec::new();
        for a in attrs {
            if let Attribute::DataArray(d) = a {
                let components = d.elem.num_comp() as usize;
                let name = d.name.clone();
                let values = to_values(d.data).ok_or_else(|| {
                    Error::parse(
                        path,
                        None,
                        format!("data array '{name}' has an unsupported type"),
                    )
                })?;
                out.push(DataArray {
                    name,
                    components,
                    values,
                });
            }
        }
        Ok(out)
    };
    Ok((conv(data.point)?, conv(data.cell)?))
}

fn select_rows(a: &DataArray, kinds: &[u8], keep: u8) -> DataArray {
    let rows: Vec<usize> = kinds
        .iter()
        .enumerate()
        .filter(|(_, &k)| k == keep)
        .map(|(i, _)| i)
        .collect();
    gather_rows(a, &rows)
}

fn gather_rows(a: &DataArray, rows: &[usize]) -> DataArray {
    let c = a.components;
    let values = match &a.values {
        DataValues::F64(v) => DataValues::F64(
            rows.iter()
                .flat_map(|&r| v[r * c..(r + 1) * c].iter().copied())
                .collect(),
        ),
        DataValues::I32(v) => DataValues::I32(
            rows.iter()
                .flat_map(|&r| v[r * c..(r + 1) * c].iter().copied())
                .collect(),
        ),
    };
    DataArray {
        name: a.name.clone(),
        components: c,
        values,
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

fn header(title: &str) -> (Version, String, ByteOrder) {
    (
        Version::new((1, 0)),
        title.to_string(),
        ByteOrder::LittleEndian,
    )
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
    let (version, title, byte_order) = header("masque surface");
    let version = if legacy {
        Version::new((4, 2))
    } else {
        version
    };
    let byte_order = if legacy {
        ByteOrder::BigEndian
    } else {
        byte_order
    };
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
    let (version, title, byte_order) = header("masque tetrahedral mesh");
    let version = if legacy {
        Version::new((4, 2))
    } else {
        version
    };
    let byte_order = if legacy {
        ByteOrder::BigEndian
    } else {
        byte_order
    };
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
