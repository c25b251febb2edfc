//! Finished units of a long study (a matching, a transport, a fold) kept
//! on disk, so that a run that is killed and started again with the same
//! command resumes where it stopped and gives the same numbers.
//!
//! A unit is a JSON file `<name>.json` holding the key it was computed
//! for (the SHA-256 of everything it depends on: input files' bytes,
//! options, the program version) and its metadata, beside an optional
//! `<name>.bin` of little-endian f64 (a displacement field): the binary is
//! written first, the JSON last, both atomically, and the JSON holds the
//! binary's SHA-256: a unit is whole or not taken (a kill between the two
//! writes under a name whose key alternates leaves a JSON that does not
//! match the binary). A unit whose key differs (a changed input) is recomputed;
//! the others are reused.

use crate::error::{Error, Result};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A key under construction: the parts a unit depends on, hashed in order.
#[derive(Clone)]
pub struct Key(Sha256);

impl Key {
    /// A key for units of this `kind` (and this version of masque).
    pub fn new(kind: &str) -> Self {
        let mut h = Sha256::new();
        h.update(env!("CARGO_PKG_VERSION").as_bytes());
        h.update([0]);
        h.update(kind.as_bytes());
        h.update([0]);
        Key(h)
    }
    /// Add a part (a string, a file's hash, options in their Debug form).
    pub fn with(mut self, part: &str) -> Self {
        self.0.update(part.as_bytes());
        self.0.update([0]);
        self
    }
    pub fn hex(&self) -> String {
        hex(&self.0.clone().finalize())
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The SHA-256 of points' coordinates (their bits), in hex.
pub fn points_hash(p: &[nalgebra::Point3<f64>]) -> String {
    let mut h = Sha256::new();
    for q in p {
        for c in [q.x, q.y, q.z] {
            h.update(c.to_le_bytes());
        }
    }
    hex(&h.finalize())
}

/// The SHA-256 of a surface: its vertices' coordinates and its triangles.
pub fn surface_hash(s: &crate::mesh::TriMesh) -> String {
    let mut h = Sha256::new();
    h.update(points_hash(&s.vertices).as_bytes());
    for t in &s.triangles {
        for v in t {
            h.update((*v as u64).to_le_bytes());
        }
    }
    hex(&h.finalize())
}

/// A unit's values read as `n` 3-vectors, refused (naming the unit) when
/// they are not 3n: a unit stored for another mesh.
pub fn triples(name: &str, values: &[f64], n: usize) -> Result<Vec<nalgebra::Vector3<f64>>> {
    if values.len() != 3 * n {
        return Err(Error::input(format!(
            "cache unit {name} has {} values for {n} nodes",
            values.len()
        )));
    }
    Ok(crate::fem::to_vectors(values))
}

/// The SHA-256 of a file's bytes, in hex (an error names the file).
pub fn file_hash(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(hex(&Sha256::digest(&bytes)))
}

#[derive(Serialize, Deserialize)]
struct Stored<M> {
    key: String,
    meta: M,
    /// Number of f64 in the binary part, and its SHA-256.
    values: usize,
    #[serde(default)]
    bin_sha256: Option<String>,
}

/// The folder of units, with counts of what was reused and computed.
pub struct Cache {
    dir: PathBuf,
    reused: AtomicUsize,
    computed: AtomicUsize,
}

impl Cache {
    pub fn new(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Ok(Cache {
            dir: dir.to_path_buf(),
            reused: AtomicUsize::new(0),
            computed: AtomicUsize::new(0),
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Units reused from an earlier run and units computed by this one.
    pub fn counts(&self) -> (usize, usize) {
        (
            self.reused.load(Ordering::Relaxed),
            self.computed.load(Ordering::Relaxed),
        )
    }

    /// The unit `name` for `key`: read back when it is stored with that
    /// key, else `compute`d (metadata and f64 values) and stored.
    pub fn unit<M: Serialize + DeserializeOwned>(
        &self,
        name: &str,
        key: &Key,
        compute: impl FnOnce() -> Result<(M, Vec<f64>)>,
    ) -> Result<(M, Vec<f64>)> {
        let key = key.hex();
        if let Some(found) = self.read(name, &key) {
            self.reused.fetch_add(1, Ordering::Relaxed);
            return Ok(found);
        }
        let (meta, values) = compute()?;
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let stem = Self::stem(name, &key);
        let bin = self.dir.join(format!("{stem}.bin"));
        crate::io::atomic_write(&bin, |w| w.write_all(&bytes))?;
        let stored = Stored {
            key,
            meta,
            values: values.len(),
            bin_sha256: Some(hex(&Sha256::digest(&bytes))),
        };
        let text = serde_json::to_string(&stored).map_err(|e| Error::Numerical(e.to_string()))?;
        crate::io::write_text(&self.dir.join(format!("{stem}.json")), &text)?;
        self.computed.fetch_add(1, Ordering::Relaxed);
        Ok((stored.meta, values))
    }

    /// A unit's file name: its name and its key's first 16 hex digits, so
    /// that runs on other inputs sharing the folder (another database, other
    /// options) add their units beside these instead of replacing them.
    fn stem(name: &str, key: &str) -> String {
        format!("{name}_{}", &key[..16.min(key.len())])
    }

    /// Whether the unit `name` is stored with `key` and a binary part of its
    /// length (without reading and hashing it: [`Cache::unit`] does, and
    /// computes a unit that does not read back whole).
    pub fn has(&self, name: &str, key: &Key) -> bool {
        let (key, stem) = (key.hex(), Self::stem(name, &key.hex()));
        let stored = std::fs::read_to_string(self.dir.join(format!("{stem}.json")))
            .ok()
            .and_then(|t| serde_json::from_str::<Stored<serde_json::Value>>(&t).ok());
        let len = std::fs::metadata(self.dir.join(format!("{stem}.bin"))).map(|m| m.len());
        matches!((stored, len), (Some(st), Ok(n)) if st.key == key && n == 8 * st.values as u64)
    }

    /// A stored unit with this key, whole (None for absent, stale or torn).
    fn read<M: DeserializeOwned>(&self, name: &str, key: &str) -> Option<(M, Vec<f64>)> {
        let stem = Self::stem(name, key);
        let text = std::fs::read_to_string(self.dir.join(format!("{stem}.json"))).ok()?;
        let stored: Stored<M> = serde_json::from_str(&text).ok()?;
        if stored.key != key {
            return None;
        }
        let bytes = std::fs::read(self.dir.join(format!("{stem}.bin"))).ok()?;
        if bytes.len() != 8 * stored.values {
            return None;
        }
        if let Some(sha) = &stored.bin_sha256 {
            if *sha != hex(&Sha256::digest(&bytes)) {
                return None;
            }
        }
        let values = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        Some((stored.meta, values))
    }
}
