//! Named point and cell data carried by meshes (round-trips through VTK files).

/// Values of one named array: floating point or integer labels.
#[derive(Clone, Debug, PartialEq)]
pub enum DataValues {
    F64(Vec<f64>),
    I32(Vec<i32>),
}

impl DataValues {
    pub fn len(&self) -> usize {
        match self {
            DataValues::F64(v) => v.len(),
            DataValues::I32(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Value `i` as f64 (labels converted).
    pub fn get_f64(&self, i: usize) -> f64 {
        match self {
            DataValues::F64(v) => v[i],
            DataValues::I32(v) => v[i] as f64,
        }
    }
}

/// A named array with `components` values per point or cell.
#[derive(Clone, Debug, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: DataValues,
}

impl DataArray {
    pub fn scalars(name: &str, values: Vec<f64>) -> Self {
        DataArray {
            name: name.into(),
            components: 1,
            values: DataValues::F64(values),
        }
    }
    pub fn labels(name: &str, values: Vec<i32>) -> Self {
        DataArray {
            name: name.into(),
            components: 1,
            values: DataValues::I32(values),
        }
    }
    pub fn vectors(name: &str, values: &[nalgebra::Vector3<f64>]) -> Self {
        DataArray {
            name: name.into(),
            components: 3,
            values: DataValues::F64(values.iter().flat_map(|v| [v.x, v.y, v.z]).collect()),
        }
    }
    pub fn with_components(name: &str, components: usize, values: Vec<f64>) -> Self {
        DataArray {
            name: name.into(),
            components,
            values: DataValues::F64(values),
        }
    }
    /// Number of tuples (points or cells) this array covers.
    pub fn tuples(&self) -> usize {
        self.values.len() / self.components.max(1)
    }

    /// One value per tuple: the value of a scalar array, the Euclidean norm
    /// of a vector (or tensor) array's components.
    pub fn magnitudes(&self) -> Vec<f64> {
        let c = self.components.max(1);
        (0..self.tuples())
            .map(|t| {
                if c == 1 {
                    self.values.get_f64(t)
                } else {
                    (0..c)
                        .map(|k| self.values.get_f64(t * c + k).powi(2))
                        .sum::<f64>()
                        .sqrt()
                }
            })
            .collect()
    }

    /// A 3-component array as vectors (None for another number of components).
    pub fn to_vectors(&self) -> Option<Vec<nalgebra::Vector3<f64>>> {
        (self.components == 3).then(|| {
            (0..self.tuples())
                .map(|t| nalgebra::Vector3::from_fn(|k, _| self.values.get_f64(3 * t + k)))
                .collect()
        })
    }

    /// The array restricted (or re-ordered, or repeated) to the given tuples.
    pub fn gather(&self, rows: &[usize]) -> DataArray {
        let c = self.components;
        fn pick<T: Copy>(v: &[T], rows: &[usize], c: usize) -> Vec<T> {
            rows.iter()
                .flat_map(|&r| v[r * c..(r + 1) * c].iter().copied())
                .collect()
        }
        let values = match &self.values {
            DataValues::F64(v) => DataValues::F64(pick(v, rows, c)),
            DataValues::I32(v) => DataValues::I32(pick(v, rows, c)),
        };
        DataArray {
            name: self.name.clone(),
            components: c,
            values,
        }
    }
}

/// Point data and cell data of a mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Attributes {
    pub point: Vec<DataArray>,
    pub cell: Vec<DataArray>,
}

impl Attributes {
    pub fn point(&self, name: &str) -> Option<&DataArray> {
        self.point.iter().find(|a| a.name == name)
    }
    pub fn cell(&self, name: &str) -> Option<&DataArray> {
        self.cell.iter().find(|a| a.name == name)
    }
    /// Insert or replace a point array.
    pub fn set_point(&mut self, array: DataArray) {
        set(&mut self.point, array)
    }
    /// Insert or replace a cell array.
    pub fn set_cell(&mut self, array: DataArray) {
        set(&mut self.cell, array)
    }
    pub(crate) fn check_lengths(&self, points: usize, cells: usize) -> Result<(), String> {
        for (kind, arrays, n) in [("point", &self.point, points), ("cell", &self.cell, cells)] {
            for a in arrays {
                if a.components == 0 || a.values.len() != n * a.components {
                    return Err(format!(
                        "{kind} data '{}' has {} values, expected {} x {}",
                        a.name,
                        a.values.len(),
                        n,
                        a.components
                    ));
                }
            }
        }
        Ok(())
    }
}

fn set(arrays: &mut Vec<DataArray>, array: DataArray) {
    match arrays.iter_mut().find(|a| a.name == array.name) {
        Some(slot) => *slot = array,
        None => arrays.push(array),
    }
}
