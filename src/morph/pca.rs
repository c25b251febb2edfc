//! A statistical model of landmark displacements (seed 003 §2.4, eqs. 6–11,
//! Algorithm 1): from m patients' landmarks before and after a treatment,
//! the displacement vectors s_j = (d_1, …, d_n) ∈ R³ⁿ (eq. 6, d_i the
//! motion of landmark i), their mean s̄ (eq. 11), and the principal modes
//! v_i with variances λ_i; a prediction is s = s̄ + Σ_i β_i v_i (eq. 10)
//! with β_i ∈ [−t√λ_i, t√λ_i] set by the clinician, added to the new
//! patient's landmarks.
//!
//! Two readings of the seed to state:
//! - Algorithm 1 takes the eigenvectors of A = S Sᵀ, S uncentred; eq. 10
//!   adds the modes to the mean, which is principal component analysis of
//!   the centred S − s̄. The modes here are the centred data's left singular
//!   vectors (faer's thin SVD), λ_i = σ_i² / (m − 1), the sample variances.
//! - The seed tunes every β_i by one t. A prediction here takes either one
//!   t for every retained mode (β_i = t√λ_i) or a β_i per mode, in units of
//!   √λ_i; t = 0 predicts the mean displacement.
//!
//! Each mode's sign is fixed (its largest component positive) so that a
//! saved β means the same shape on every machine.

use crate::error::{Error, Result};
use crate::io::landmarks::Landmark;
use nalgebra::{Point3, Vector3};
use std::path::Path;

/// The file format's name, stored in every model.
pub const FORMAT: &str = "masque-pca-1";

/// The explained variance the retained modes reach by default.
pub const DEFAULT_EXPLAINED: f64 = 0.95;

/// |t| and |β_i| (in √λ_i) at most this (the seed's ±3σ).
pub const MAX_T: f64 = 3.0;

/// One patient's landmarks before and after the treatment.
#[derive(Clone, Debug)]
pub struct Pair {
    /// What names the patient in messages (its files).
    pub name: String,
    pub pre: Vec<Landmark>,
    pub post: Vec<Landmark>,
}

/// The trained model (module docs), as saved.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Model {
    pub format: String,
    /// The landmarks, in the order of the vectors' triples.
    pub landmarks: Vec<String>,
    /// s̄, 3n values.
    pub mean: Vec<f64>,
    /// The retained modes v_i (orthonormal, 3n values each), by decreasing λ.
    pub modes: Vec<Vec<f64>>,
    /// λ_i.
    pub variances: Vec<f64>,
    /// Σ retained λ / Σ all λ.
    pub explained: f64,
    /// m, the patients trained on.
    pub patients: usize,
    /// The mean centroid size of the patients' landmarks before (the root
    /// mean square distance from their centroid): a face in other units
    /// is refused against it.
    pub scale: f64,
}

/// A configuration's centroid size: the root mean square distance of its
/// points from their centroid.
pub fn centroid_size(points: &[Point3<f64>]) -> f64 {
    let n = points.len().max(1) as f64;
    let c = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    (points
        .iter()
        .map(|p| (p.coords - c).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Sizes within this factor of the model's (or of the patients' median)
/// are one population in one unit.
pub const SIZE_FACTOR: f64 = 2.0;

/// How the shape parameters are set.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// β_i = t √λ_i for every retained mode.
    T(f64),
    /// β_i = b_i √λ_i, one b_i per retained mode.
    PerMode(Vec<f64>),
}

impl Model {
    /// Algorithm 1 on the pairs, keeping the fewest modes whose variances
    /// reach `explained` of the total. Refuses fewer than 2 pairs, a pair
    /// whose pre and post landmarks differ from the first pair's names,
    /// non-finite coordinates, `explained` outside (0, 1], a patient whose
    /// size is not the others' (another unit: [`SIZE_FACTOR`]), and
    /// displacements that do not vary.
    pub fn train(pairs: &[Pair], explained: f64) -> Result<Model> {
        if !(explained > 0.0 && explained <= 1.0) {
            return Err(Error::input(format!(
                "explained variance {explained}: it must be in (0, 1]"
            )));
        }
        if pairs.len() < 2 {
            return Err(Error::input(format!(
                "{} patient(s): a model of displacements needs at least 2",
                pairs.len()
            )));
        }
        let names: Vec<String> = pairs[0].pre.iter().map(|l| l.name.clone()).collect();
        let samples: Vec<Vec<f64>> = pairs
            .iter()
            .map(|p| displacement(&names, p))
            .collect::<Result<_>>()?;
        let scale = check_sizes(pairs)?;
        let (m, dim) = (samples.len(), 3 * names.len());
        let mean: Vec<f64> = (0..dim)
            .map(|k| samples.iter().map(|s| s[k]).sum::<f64>() / m as f64)
            .collect();
        let centred = faer::Mat::<f64>::from_fn(dim, m, |r, c| samples[c][r] - mean[r]);
        let svd = centred
            .thin_svd()
            .map_err(|e| Error::Numerical(format!("the displacements' SVD failed: {e:?}")))?;
        let (u, s) = (svd.U(), svd.S().column_vector());
        let all: Vec<f64> = (0..s.nrows())
            .map(|i| s[i] * s[i] / (m - 1) as f64)
            .collect();
        let total: f64 = all.iter().sum();
        // A variance at round-off of the coordinates is no mode.
        let significant = all.iter().filter(|&&l| l > 1e-20 * scale * scale).count();
        if significant == 0 {
            return Err(Error::input(format!(
                "the {m} patients' displacements do not vary (every patient moved alike, or not at all): \
                 there is no mode to model"
            )));
        }
        let mut kept = 0;
        let mut reached = 0.0;
        while kept < significant && (kept == 0 || reached < explained * total) {
            reached += all[kept];
            kept += 1;
        }
        let modes: Vec<Vec<f64>> = (0..kept)
            .map(|i| {
                let v: Vec<f64> = (0..dim).map(|r| u[(r, i)]).collect();
                let largest = v
                    .iter()
                    .copied()
                    .fold(0.0, |a: f64, x| if x.abs() > a.abs() { x } else { a });
                v.iter().map(|x| x * largest.signum()).collect()
            })
            .collect();
        Ok(Model {
            format: FORMAT.into(),
            landmarks: names,
            mean,
            modes,
            variances: all[..kept].to_vec(),
            explained: if total > 0.0 { reached / total } else { 1.0 },
            patients: m,
            scale,
        })
    }

    /// One line: patients, landmarks, modes, explained variance, √λ.
    pub fn summary(&self) -> String {
        let sd: Vec<String> = self
            .variances
            .iter()
            .map(|l| format!("{:.3}", l.sqrt()))
            .collect();
        format!(
            "{} patients, {} landmarks, {} modes explaining {:.1} % of the variance (sd {})",
            self.patients,
            self.landmarks.len(),
            self.modes.len(),
            100.0 * self.explained,
            sd.join(", ")
        )
    }

    /// s = s̄ + Σ β_i v_i (eq. 10), as one displacement per landmark.
    pub fn displacements(&self, shape: &Shape) -> Result<Vec<Vector3<f64>>> {
        let b = self.coefficients(shape)?;
        let mut s = self.mean.clone();
        for ((v, l), b) in self.modes.iter().zip(&self.variances).zip(b) {
            for (s, v) in s.iter_mut().zip(v) {
                *s += b * l.sqrt() * v;
            }
        }
        Ok(s.chunks(3)
            .map(|d| Vector3::new(d[0], d[1], d[2]))
            .collect())
    }

    /// The patient's landmarks moved by the predicted displacements; the
    /// landmarks are matched by name and must be the model's.
    pub fn predict(&self, pre: &[Landmark], shape: &Shape) -> Result<Vec<Landmark>> {
        let points = self.ordered(pre, "the face's landmarks")?;
        let size = centroid_size(&points);
        if !(size <= SIZE_FACTOR * self.scale && size * SIZE_FACTOR >= self.scale) {
            return Err(Error::input(format!(
                "the face's landmarks span {size:.4} (centroid size), the model's patients {:.4}: another unit?",
                self.scale
            )));
        }
        let d = self.displacements(shape)?;
        Ok(self
            .landmarks
            .iter()
            .zip(points.iter().zip(&d))
            .map(|(name, (p, d))| Landmark {
                name: name.clone(),
                surface: None,
                point: p + d,
            })
            .collect())
    }

    /// The b_i (in √λ_i) of the retained modes that come closest to a true
    /// displacement (its projection: the modes are orthonormal), unclamped:
    /// what the best-tuned shape parameters would have been.
    pub fn fit(&self, pair: &Pair) -> Result<Vec<f64>> {
        let s = displacement(&self.landmarks, pair)?;
        Ok(self
            .modes
            .iter()
            .zip(&self.variances)
            .map(|(v, l)| {
                let dot: f64 = v
                    .iter()
                    .zip(s.iter().zip(&self.mean))
                    .map(|(v, (s, m))| v * (s - m))
                    .sum();
                dot / l.sqrt()
            })
            .collect())
    }

    /// The model as JSON.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Numerical(format!("the model as JSON: {e}")))?;
        crate::io::write_text(path, &text)
    }

    /// A saved model, checked: its format, consistent lengths, finite
    /// values, orthonormal modes and positive variances.
    pub fn load(path: &Path) -> Result<Model> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
        let model: Model = serde_json::from_str(&text).map_err(|e| {
            Error::input(format!("{}: not a masque PCA model ({e})", path.display()))
        })?;
        model
            .check()
            .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
        Ok(model)
    }

    fn check(&self) -> std::result::Result<(), String> {
        if self.format != FORMAT {
            return Err(format!("format `{}`, not `{FORMAT}`", self.format));
        }
        let dim = 3 * self.landmarks.len();
        if dim == 0 || self.mean.len() != dim || self.modes.iter().any(|v| v.len() != dim) {
            return Err(format!(
                "{} landmarks but a mean of {} values and modes of {:?}",
                self.landmarks.len(),
                self.mean.len(),
                self.modes.iter().map(Vec::len).collect::<Vec<_>>()
            ));
        }
        if self.variances.len() != self.modes.len()
            || self.variances.iter().any(|l| !(*l > 0.0 && l.is_finite()))
        {
            return Err("the variances are not one positive value per mode".into());
        }
        if self.modes.is_empty() {
            return Err("no modes".into());
        }
        if self.variances.windows(2).any(|w| w[1] > w[0]) {
            return Err("the variances are not in decreasing order".into());
        }
        if !(self.explained > 0.0 && self.explained <= 1.0 + 1e-12) || self.patients < 2 {
            return Err(format!(
                "explained {} and patients {}: not a trained model's",
                self.explained, self.patients
            ));
        }
        if !(self.scale > 0.0 && self.scale.is_finite()) {
            return Err(format!("scale {}: it must be > 0", self.scale));
        }
        for (k, n) in self.landmarks.iter().enumerate() {
            if self.landmarks[..k].contains(n) {
                return Err(format!("the landmark {n} is listed twice"));
            }
        }
        if !self
            .mean
            .iter()
            .chain(self.modes.iter().flatten())
            .all(|x| x.is_finite())
        {
            return Err("a non-finite value".into());
        }
        for (i, a) in self.modes.iter().enumerate() {
            for (j, b) in self.modes.iter().enumerate() {
                let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-6 {
                    return Err(format!(
                        "modes {i} and {j} are not orthonormal (dot {dot:.3e})"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether a shape fits the model: one parameter per mode, each within
    /// ±[`MAX_T`].
    pub fn check_shape(&self, shape: &Shape) -> Result<()> {
        self.coefficients(shape).map(|_| ())
    }

    /// The b_i of a shape, checked against the model and ±[`MAX_T`].
    fn coefficients(&self, shape: &Shape) -> Result<Vec<f64>> {
        let b = match shape {
            Shape::T(t) => vec![*t; self.modes.len()],
            Shape::PerMode(b) if b.len() == self.modes.len() => b.clone(),
            Shape::PerMode(b) => {
                return Err(Error::input(format!(
                    "{} shape parameters for a model with {} modes",
                    b.len(),
                    self.modes.len()
                )))
            }
        };
        if let Some(x) = b.iter().find(|x| !(x.abs() <= MAX_T)) {
            return Err(Error::input(format!(
                "shape parameter {x}: it must be within [−{MAX_T}, {MAX_T}] (standard deviations of its mode)"
            )));
        }
        Ok(b)
    }

    /// The points of `landmarks` in the model's order; refuses a missing
    /// or extra landmark (another landmark set).
    fn ordered(&self, landmarks: &[Landmark], what: &str) -> Result<Vec<Point3<f64>>> {
        let extra: Vec<&str> = landmarks
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !self.landmarks.iter().any(|m| m == n))
            .collect();
        if !extra.is_empty() {
            return Err(Error::input(format!(
                "{what} include {} that the model was not trained on ({}): it was trained on {}",
                extra.len(),
                extra.join(", "),
                self.landmarks.join(", ")
            )));
        }
        ordered(&self.landmarks, landmarks, what)
    }
}

/// The pairs a list names: a CSV with the columns `pre` and `post`, each
/// row two landmark files (paths relative to the list's folder; their face
/// landmarks, surface `face`, `skin` or none), the patient named by its pre
/// file.
pub fn read_pairs(list: &Path) -> Result<Vec<Pair>> {
    let text = std::fs::read_to_string(list)
        .map_err(|e| Error::input(format!("{}: {e}", list.display())))?;
    let bad = |msg: String| Error::input(format!("{}: {msg}", list.display()));
    let (_, cols, lines) = crate::io::landmarks::csv_table(&text).ok_or_else(|| {
        bad("empty: a pair list has a header `pre,post` and one row per patient".into())
    })?;
    let (Some(pre), Some(post)) = (
        cols.iter().position(|c| c == "pre"),
        cols.iter().position(|c| c == "post"),
    ) else {
        return Err(bad(format!(
            "line 1: the header is `{}`, not `pre,post`",
            cols.join(",")
        )));
    };
    let folder = list.parent().unwrap_or(Path::new("."));
    let mut seen: Vec<(String, String)> = Vec::new();
    lines
        .iter()
        .map(|(n, line)| {
            let f = crate::io::landmarks::csv_fields(line);
            let (Some(a), Some(b)) = (f.get(pre), f.get(post)) else {
                return Err(bad(format!(
                    "line {n}: {} fields, not a pre and a post file",
                    f.len()
                )));
            };
            if a.is_empty() || b.is_empty() {
                return Err(bad(format!("line {n}: an empty file name")));
            }
            let key = (a.to_string(), b.to_string());
            if seen.contains(&key) {
                return Err(bad(format!(
                    "line {n}: the pair {a}, {b} again (a patient counted twice)"
                )));
            }
            seen.push(key);
            let (a, b) = (folder.join(a), folder.join(b));
            for p in [&a, &b] {
                if !p.is_file() {
                    return Err(bad(format!("line {n}: {} does not exist", p.display())));
                }
            }
            // A database's files hold skull landmarks too: the face's are the pair.
            let face = |p: &Path| -> Result<Vec<Landmark>> {
                Ok(crate::io::landmarks::read(p)?
                    .into_iter()
                    .filter(Landmark::on_face)
                    .collect())
            };
            Ok(Pair {
                name: format!("{} → {}", a.display(), b.display()),
                pre: face(&a)?,
                post: face(&b)?,
            })
        })
        .collect()
}

/// The patients' sizes (centroid sizes of their landmarks before and
/// after) within [`SIZE_FACTOR`] of their median and of each other: one
/// unit. Returns the mean size before.
fn check_sizes(pairs: &[Pair]) -> Result<f64> {
    let size = |l: &[Landmark]| centroid_size(&l.iter().map(|l| l.point).collect::<Vec<_>>());
    let before: Vec<f64> = pairs.iter().map(|p| size(&p.pre)).collect();
    let mut sorted = before.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let within = |a: f64, b: f64| a <= SIZE_FACTOR * b && b <= SIZE_FACTOR * a;
    for (p, &b) in pairs.iter().zip(&before) {
        let after = size(&p.post);
        if !within(b, median) || !within(after, b) {
            return Err(Error::input(format!(
                "{}: its landmarks span {b:.4} before and {after:.4} after (centroid size), the patients' median \
                 {median:.4}: another unit?",
                p.name
            )));
        }
    }
    Ok(before.iter().sum::<f64>() / before.len() as f64)
}

/// The points named `names`, in that order; refuses a missing or repeated name.
fn ordered(names: &[String], landmarks: &[Landmark], what: &str) -> Result<Vec<Point3<f64>>> {
    names
        .iter()
        .map(|n| {
            let mut found = landmarks.iter().filter(|l| &l.name == n);
            match (found.next(), found.next()) {
                (Some(l), None) if l.point.iter().all(|x| x.is_finite()) => Ok(l.point),
                (Some(_), None) => Err(Error::input(format!(
                    "{what}: {n} has a non-finite coordinate"
                ))),
                (None, _) => Err(Error::input(format!("{what} lack the landmark {n}"))),
                (Some(_), Some(_)) => Err(Error::input(format!("{what} name {n} twice"))),
            }
        })
        .collect()
}

/// s_j of one pair in the order of `names` (eq. 6).
fn displacement(names: &[String], pair: &Pair) -> Result<Vec<f64>> {
    let count = |l: &[Landmark]| l.len();
    if count(&pair.pre) != names.len() || count(&pair.post) != names.len() {
        return Err(Error::input(format!(
            "{}: {} landmarks before and {} after, the model's {}",
            pair.name,
            pair.pre.len(),
            pair.post.len(),
            names.len()
        )));
    }
    let pre = ordered(names, &pair.pre, &format!("{} (before)", pair.name))?;
    let post = ordered(names, &pair.post, &format!("{} (after)", pair.name))?;
    Ok(pre
        .iter()
        .zip(&post)
        .flat_map(|(a, b)| {
            let d = b - a;
            [d.x, d.y, d.z]
        })
        .collect())
}
