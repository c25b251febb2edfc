//! The database format: one folder with `db.toml` and a sub-folder per
//! subject holding `skull.stl`, `skull_scan.stl`, `face.stl` (and `face.vtp`
//! with the `patch` labels), `mask.vtu`, `skull_volume.vtu`, `cranium_volume.vtu` (the
//! neurocranium alone), `landmarks.csv`.

use super::model::{generate_subject, GenOptions, SubjectParams};
use crate::error::{Error, Result};
use crate::io;
use crate::mesh::labels;
use crate::rng::SplitMix;
use std::path::{Path, PathBuf};

/// One subject's entry in `db.toml` (paths relative to the database folder).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SubjectEntry {
    pub id: String,
    pub sex: String,
    pub age: f64,
    pub bmi: f64,
    pub scale: f64,
    pub skull: String,
    pub skull_scan: String,
    pub face: String,
    pub face_patches: String,
    pub mask: String,
    pub skull_volume: String,
    pub cranium_volume: String,
    pub landmarks: String,
    /// D (mm) from this face to the face the phantom makes on the same
    /// skull with the population's mean soft tissue: the part of the face
    /// its skull does not determine, the floor of any reconstruction's error.
    #[serde(default)]
    pub tissue_floor: Option<f64>,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Patches {
    pub skull: i32,
    pub face: i32,
    pub ears: i32,
    pub rim: i32,
}

/// The format written: 2 adds per-subject soft tissue independent of the
/// bone (`SubjectParams::tissue`), thin skin at rhinion, and `tissue_floor`.
pub const FORMAT: &str = "masque-phantom-db 2";

/// `db.toml`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Database {
    pub format: String,
    pub seed: u64,
    pub generator: String,
    pub patches: Patches,
    pub subject: Vec<SubjectEntry>,
    #[serde(skip)]
    pub root: PathBuf,
}

impl Database {
    pub fn read(dir: &Path) -> Result<Self> {
        let p = dir.join("db.toml");
        if !p.is_file() {
            return Err(Error::input(format!(
                "{}: no database here (no db.toml): make one with `masque phantom`, or lay out \
                 your subjects as the README's database section says",
                dir.display()
            )));
        }
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let mut db: Database = toml::from_str(&text)
            .map_err(|e| Error::input(format!("{}: {}", p.display(), e.to_string().trim_end())))?;
        db.root = dir.to_path_buf();
        Ok(db)
    }
    pub fn path(&self, rel: &str) -> PathBuf {
        self.root.join(rel)
    }

    /// Every file the database names, and `db.toml`: what an output must
    /// not overwrite.
    pub fn files(&self) -> Vec<PathBuf> {
        let mut out = vec![self.root.join("db.toml")];
        for s in &self.subject {
            for rel in [
                &s.skull,
                &s.skull_scan,
                &s.face,
                &s.face_patches,
                &s.mask,
                &s.skull_volume,
                &s.cranium_volume,
                &s.landmarks,
            ] {
                out.push(self.path(rel));
            }
        }
        out
    }
}

/// The parameters of the subjects S00, S01, … of a database with this seed.
pub fn subject_params(n: usize, seed: u64) -> Vec<SubjectParams> {
    let mut rng = SplitMix(seed);
    let mut tissue = SplitMix(seed ^ 0x7155_0e5f_ace5_u64);
    (0..n)
        .map(|k| {
            let mut p = SubjectParams::random(&format!("S{k:02}"), &mut rng);
            p.draw_tissue(&mut tissue);
            p
        })
        .collect()
}

/// Generate `n` subjects from `seed` into `dir` (created). Reproducible: the
/// same seed and options give byte-identical files.
pub fn write_database(
    dir: &Path,
    n: usize,
    seed: u64,
    level: usize,
    progress: &dyn Fn(usize, usize),
) -> Result<Database> {
    write_database_layers(dir, n, seed, level, None, progress)
}

/// [`write_database`] with the number of prism layers through the tissue
/// given (None: the level's default).
pub fn write_database_layers(
    dir: &Path,
    n: usize,
    seed: u64,
    level: usize,
    layers: Option<usize>,
    progress: &dyn Fn(usize, usize),
) -> Result<Database> {
    if n == 0 {
        return Err(Error::input("--subjects must be at least 1"));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // Prism layers so that no layer is taller than ~1.6 edge lengths where
    // the tissue is thickest (nose, ears: ~25 mm) nor flatter than ~0.25
    // where it is thinnest (4.5 mm): the bounds of a scaled Jacobian ≥ 0.2
    // for a prism cut in three tets. Edges: ~6.4 mm at level 4, 3.2 at 5.
    let layers = layers.unwrap_or(match level {
        0..=3 => 2,
        4 => 2,
        5 => 3,
        _ => 6,
    });
    let opts = GenOptions { level, layers };
    let mut entries = Vec::new();
    for (k, params) in subject_params(n, seed).into_iter().enumerate() {
        progress(k, n);
        let id = params.id.clone();
        let s = generate_subject(
            &params,
            opts,
            seed.wrapping_mul(1000).wrapping_add(k as u64),
        );
        let sub = dir.join(&id);
        std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
        let rel = |f: &str| format!("{id}/{f}");
        io::write_surface(&sub.join("skull.stl"), &s.skull)?;
        io::write_surface(&sub.join("skull_scan.stl"), &s.skull_scan)?;
        let mut face_plain = s.face.clone();
        face_plain.patches.clear();
        io::write_surface(&sub.join("face.stl"), &face_plain)?;
        io::write_surface(&sub.join("face.vtp"), &s.face)?;
        io::write_tet_mesh(&sub.join("mask.vtu"), &s.mask)?;
        io::write_tet_mesh(&sub.join("skull_volume.vtu"), &s.skull_volume)?;
        io::write_tet_mesh(&sub.join("cranium_volume.vtu"), &s.cranium_volume)?;
        io::landmarks::write_csv(&sub.join("landmarks.csv"), &s.landmarks)?;
        entries.push(SubjectEntry {
            id: id.clone(),
            sex: if params.sex > 0.5 {
                "male".into()
            } else {
                "female".into()
            },
            age: (params.age * 10.0).round() / 10.0,
            bmi: (params.bmi * 10.0).round() / 10.0,
            scale: (params.scale * 1e4).round() / 1e4,
            skull: rel("skull.stl"),
            skull_scan: rel("skull_scan.stl"),
            face: rel("face.stl"),
            face_patches: rel("face.vtp"),
            mask: rel("mask.vtu"),
            skull_volume: rel("skull_volume.vtu"),
            cranium_volume: rel("cranium_volume.vtu"),
            landmarks: rel("landmarks.csv"),
            tissue_floor: s
                .tissue_floor
                .is_finite()
                .then(|| (s.tissue_floor * 1e4).round() / 1e4),
        });
    }
    progress(n, n);
    let db = Database {
        format: FORMAT.into(),
        seed,
        generator: format!(
            "masque {} phantom, icosphere level {level}",
            env!("CARGO_PKG_VERSION")
        ),
        patches: Patches {
            skull: labels::SKULL,
            face: labels::FACE,
            ears: labels::EARS,
            rim: labels::RIM,
        },
        subject: entries,
        root: dir.to_path_buf(),
    };
    let text = toml::to_string(&db).map_err(|e| Error::Numerical(e.to_string()))?;
    io::write_text(&dir.join("db.toml"), &text)?;
    Ok(db)
}
