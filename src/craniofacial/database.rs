//! The subjects of a database as the reconstruction reads them: the
//! `db.toml` of `masque phantom`, or any folder laid out the same way (a
//! user's own subjects). Every file a subject names is checked before any
//! work, and a mask whose patches are not the database's is refused, naming
//! the file.

use super::cache::file_hash;
use crate::error::{Error, Result};
use crate::geometry::{SignMethod, SignedDistance};
use crate::mesh::topology::{extract_boundary, merge_duplicate_vertices, SubSurface};
use crate::mesh::{labels, TetMesh, TriMesh};
use crate::phantom::Database;
use std::path::{Path, PathBuf};

/// One subject's files (absolute) and what the reconstruction conditions on.
#[derive(Clone, Debug)]
pub struct Member {
    pub id: String,
    pub bmi: f64,
    /// The mask M_i (tet mesh, patches skull, face, ears, rim).
    pub mask: PathBuf,
    /// The closed skull surface S_i.
    pub skull: PathBuf,
    /// The closed skin surface (the whole head): the face's inside.
    pub face: PathBuf,
    /// The skull volume (tet mesh): only the reference's is used.
    pub skull_volume: PathBuf,
    /// Landmarks (`name,surface,x,y,z`): the reference's place the eyes.
    pub landmarks: PathBuf,
    /// For a phantom: D from the face to the same skull's face with the
    /// population's mean soft tissue (the floor of a reconstruction's error).
    pub tissue_floor: Option<f64>,
}

/// The members of a database, in `db.toml` order.
#[derive(Clone, Debug)]
pub struct Members {
    pub root: PathBuf,
    pub list: Vec<Member>,
}

impl Members {
    /// Read `dir/db.toml` and check that every file it names exists.
    pub fn read(dir: &Path) -> Result<Self> {
        // `--db DIR/db.toml` means DIR.
        let dir = match dir.file_name() {
            Some(n) if n == "db.toml" && dir.is_file() => dir.parent().unwrap_or(Path::new(".")),
            _ => dir,
        };
        if dir.is_file() {
            return Err(Error::input(format!(
                "{}: a database is a folder holding db.toml (or that db.toml itself), not this file",
                dir.display()
            )));
        }
        let db = Database::read(dir)?;
        if db.subject.len() < 2 {
            return Err(Error::input(format!(
                "{}: a reconstruction needs at least 2 subjects, the database has {}",
                dir.join("db.toml").display(),
                db.subject.len()
            )));
        }
        let mut list = Vec::new();
        for s in &db.subject {
            let m = Member {
                id: s.id.clone(),
                bmi: s.bmi,
                mask: db.path(&s.mask),
                skull: db.path(&s.skull),
                face: db.path(&s.face),
                skull_volume: db.path(&s.skull_volume),
                landmarks: db.path(&s.landmarks),
                tissue_floor: s.tissue_floor,
            };
            for p in [&m.mask, &m.skull, &m.face, &m.skull_volume, &m.landmarks] {
                if !p.is_file() {
                    return Err(Error::input(format!(
                        "{}: subject {} names {}, which does not exist",
                        dir.join("db.toml").display(),
                        s.id,
                        p.display()
                    )));
                }
            }
            list.push(m);
        }
        let mut ids: Vec<&str> = list.iter().map(|m| m.id.as_str()).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::input(format!(
                "{}: subject {} appears twice",
                dir.join("db.toml").display(),
                w[0]
            )));
        }
        Ok(Members {
            root: dir.to_path_buf(),
            list,
        })
    }

    /// The member with this id (an error lists the ids).
    /// The reference subject: `given` (checked), or the first.
    pub fn reference(&self, given: Option<&str>) -> Result<&Member> {
        match given {
            Some(id) => self.get(id),
            None => Ok(&self.list[0]),
        }
    }

    pub fn get(&self, id: &str) -> Result<&Member> {
        self.list.iter().find(|m| m.id == id).ok_or_else(|| {
            Error::input(format!(
                "no subject '{id}' in {} (subjects: {})",
                self.root.join("db.toml").display(),
                self.ids().join(", ")
            ))
        })
    }

    /// Every file the database names (and its folder): the inputs a run
    /// must not delete.
    pub fn files(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = vec![&self.root];
        for m in &self.list {
            v.extend(
                [&m.mask, &m.skull, &m.face, &m.skull_volume, &m.landmarks].map(|p| p.as_path()),
            );
        }
        v
    }

    pub fn ids(&self) -> Vec<String> {
        self.list.iter().map(|m| m.id.clone()).collect()
    }

    /// The database without subject `id` (its skull the unknown of a
    /// reconstruction); refused when it is not there or would leave fewer
    /// than 2 subjects.
    pub fn without(&self, id: &str) -> Result<Members> {
        self.get(id)?;
        if self.list.len() < 3 {
            return Err(Error::input(format!(
                "{}: without {id}, fewer than 2 subjects are left",
                self.root.join("db.toml").display()
            )));
        }
        Ok(Members {
            root: self.root.clone(),
            list: self.list.iter().filter(|m| m.id != id).cloned().collect(),
        })
    }
}

/// The patches a database mask must have.
pub const MASK_PATCHES: [i32; 4] = [labels::SKULL, labels::FACE, labels::EARS, labels::RIM];

impl Member {
    /// The mask, checked: valid tets, and the patches skull, face, ears and rim.
    pub fn read_mask(&self) -> Result<TetMesh> {
        let m = crate::io::read_tet_mesh(&self.mask)?;
        let have = m.patches_present();
        if have != MASK_PATCHES {
            return Err(Error::input(format!(
                "{}: subject {}'s mask has patches {have:?}, the database's masks have {:?} \
                 (skull, face, ears, rim)",
                self.mask.display(),
                self.id,
                MASK_PATCHES
            )));
        }
        Ok(m)
    }

    /// A closed surface (duplicated vertices merged: STL).
    fn read_closed(path: &Path) -> Result<TriMesh> {
        let mut s = crate::io::read_surface(path)?;
        merge_duplicate_vertices(&mut s, 0.0);
        Ok(s)
    }

    pub fn read_skull(&self) -> Result<TriMesh> {
        Self::read_closed(&self.skull)
    }

    pub fn read_face(&self) -> Result<TriMesh> {
        Self::read_closed(&self.face)
    }

    /// The signed distance to the skin (negative inside the head).
    pub fn face_distance(&self) -> Result<SignedDistance> {
        SignedDistance::new(&self.read_face()?, SignMethod::Pseudonormal)
            .map_err(|e| e.in_file(&self.face))
    }

    /// The signed distance to the skull (negative inside the bone).
    pub fn skull_distance(&self) -> Result<SignedDistance> {
        SignedDistance::new(&self.read_skull()?, SignMethod::Pseudonormal)
            .map_err(|e| e.in_file(&self.skull))
    }

    /// The hashes of the files a template matching onto this subject reads.
    /// Refuse a subject whose files are not one subject's: the mask's
    /// skull and face patches must lie on its `skull` and `face` surfaces
    /// (within 1e-4 of the mask's size, at every 50th vertex) — a file
    /// copied from another subject is millimetres off.
    pub fn check_consistent(&self, mask: &TetMesh, skull: &TriMesh, face: &TriMesh) -> Result<()> {
        let b = extract_boundary(mask);
        let diag = mask
            .bounds()
            .map(|(lo, hi)| (hi - lo).norm())
            .unwrap_or(1.0);
        for (label, surface, path) in [
            (labels::SKULL, skull, &self.skull),
            (labels::FACE, face, &self.face),
        ] {
            let index =
                crate::geometry::TriangleIndex::new(surface).map_err(|e| e.in_file(path))?;
            let part = b
                .sub_surface(|t| b.surface.patches.get(t) == Some(&label))
                .surface;
            let pts: Vec<_> = part.vertices.iter().step_by(50).copied().collect();
            let off = index.farthest_distance(&pts);
            if off > 1e-4 * diag {
                return Err(Error::input(format!(
                    "{} and {}: subject {}'s files disagree: the mask's {} patch lies up to {off:.4} from that \
                     surface — one of them is another subject's, or the mask was remeshed after the surfaces \
                     were written",
                    self.mask.display(),
                    path.display(),
                    self.id,
                    if label == labels::SKULL { "skull" } else { "face" },
                )));
            }
        }
        Ok(())
    }

    pub fn target_hash(&self) -> Result<String> {
        Ok(format!(
            "{}+{}",
            file_hash(&self.face)?,
            file_hash(&self.skull)?
        ))
    }
}

/// The face of a mask: its boundary faces labelled face or ears, with the
/// mask node of each vertex.
pub fn face_of(mask: &TetMesh) -> SubSurface {
    let b = extract_boundary(mask);
    b.sub_surface(|t| {
        matches!(
            b.surface.patches.get(t),
            Some(&labels::FACE) | Some(&labels::EARS)
        )
    })
}
