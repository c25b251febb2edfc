//! What `masque osteotomy` computes and writes: the prediction of a plan
//! on a mask, its sweep, the tissue with the boundary conditions as solved,
//! the skin before and after, per-patch and per-region figures, the
//! landmark and sweep tables. [`predict`] computes everything and writes
//! nothing; [`Outcome::write`] writes it.

use super::landmarks::{landmark_motions, LandmarkMotion, OFF_SURFACE_MM};
use super::{Model, Plan, Segment, Sweep};
use crate::error::{Error, Result};
use crate::fem::post::{self, ElementFields};
use crate::io::landmarks::Landmark;
use crate::mesh::{labels, DataArray, TetMesh, TriMesh};
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

#[derive(Clone, Debug, serde::Serialize)]
pub struct SegmentReport {
    pub name: String,
    pub bone_nodes: usize,
    pub translate: [f64; 3],
    pub rotate_degrees: Option<f64>,
    pub max_bone_displacement: f64,
}

/// The skin's displacement over the vertices of one boundary patch.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PatchReport {
    pub patch: i32,
    pub vertices: usize,
    pub mean_displacement: f64,
    pub max_displacement: f64,
}

/// Stress and strain over the tets of one tissue region.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RegionReport {
    pub region: i32,
    pub tets: usize,
    pub max_von_mises: f64,
    pub mean_von_mises: f64,
    pub max_principal_strain: f64,
}

/// One value of a sweep.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SweepRow {
    pub value: f64,
    pub seconds: f64,
    pub max_skin_displacement: f64,
    pub landmarks: Vec<LandmarkMotion>,
}

/// `report.json` of `masque osteotomy`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    pub mask: String,
    pub plan: String,
    pub nodes: usize,
    pub tets: usize,
    pub bone_nodes: usize,
    pub sliding_nodes: usize,
    /// Per plan fissure: the faces it cut (0: the mask had it open).
    pub fissure_faces: Vec<(String, usize)>,
    pub segments: Vec<SegmentReport>,
    pub setup_seconds: f64,
    pub solve_seconds: f64,
    pub max_skin_displacement: f64,
    pub skin_patches: Vec<PatchReport>,
    pub regions: Vec<RegionReport>,
    pub landmarks: Vec<LandmarkMotion>,
    pub sweep: Option<(String, Vec<SweepRow>)>,
    pub sweep_seconds: Option<f64>,
    /// The files written (filled by [`Outcome::write`]).
    pub files: Vec<String>,
}

/// Everything a plan's prediction gives, before anything is written.
pub struct Outcome {
    pub report: Report,
    /// The mask as solved (fissures open) with the fields and the solved
    /// boundary conditions (see [`Model::tissue`]).
    pub tissue: TetMesh,
    pub skin_before: TriMesh,
    /// The skin moved, with `displacement` and `displacement_mm`.
    pub skin_after: TriMesh,
    /// |u| at each skin vertex.
    pub skin_magnitude: Vec<f64>,
}

impl Model {
    /// Solve the plan's segments with the swept parameter at each of its
    /// values, on this model's factorisation (one back-substitution each).
    /// `progress(k, count, value)` after each.
    pub fn sweep(
        &mut self,
        plan: &Plan,
        sweep: &Sweep,
        landmarks: &[Landmark],
        progress: &dyn Fn(usize, usize, f64),
    ) -> Result<Vec<SweepRow>> {
        let skin_nodes = self.skin().to_volume;
        let mut rows = Vec::with_capacity(sweep.values.len());
        for (k, &x) in sweep.values.iter().enumerate() {
            let segs = sweep.apply(&plan.segment, x)?;
            let p = self.solve(&segs)?;
            let g = self.bone_displacement(&segs);
            let motions = if landmarks.is_empty() {
                Vec::new()
            } else {
                landmark_motions(self, landmarks, &p.displacement, &g)?
            };
            rows.push(SweepRow {
                value: x,
                seconds: p.seconds,
                max_skin_displacement: max_norm(skin_nodes.iter().map(|&i| &p.displacement[i])),
                landmarks: motions,
            });
            progress(k + 1, sweep.values.len(), x);
        }
        Ok(rows)
    }

    /// The skin moved by the tissue displacement `u`, with point data
    /// `displacement` and `displacement_mm`, and |u| at each skin vertex.
    pub fn skin_after(&self, u: &[Vector3<f64>]) -> (TriMesh, Vec<f64>) {
        let skin = self.skin();
        let skin_u: Vec<Vector3<f64>> = skin.to_volume.iter().map(|&i| u[i]).collect();
        let mags: Vec<f64> = skin_u.iter().map(|v| v.norm()).collect();
        let mut after = skin.surface;
        for (p, d) in after.vertices.iter_mut().zip(&skin_u) {
            *p += d;
        }
        after
            .data
            .set_point(DataArray::vectors("displacement", &skin_u));
        after
            .data
            .set_point(DataArray::scalars("displacement_mm", mags.clone()));
        (after, mags)
    }

    /// The mask as solved with the displacement `u` of `segments`' motions:
    /// point data `displacement`, `displacement_mm` and the boundary
    /// conditions as solved, so that another solver can be given the same
    /// problem (`constraint`: 0 free, 1 displacement prescribed
    /// (`bone_displacement`), 2 sliding, only `bone_normal`·u =
    /// `bone_normal`·`bone_displacement` prescribed); each segment's
    /// selection as a weight `weight_NAME`, so that a refined mesh (`masque
    /// generate refine` interpolates it) can be given the same cut with
    /// `select = { weight = "weight_NAME" }`; cell data strain, stress, von
    /// Mises (`fields`).
    pub fn tissue(
        &self,
        segments: &[Segment],
        u: &[Vector3<f64>],
        fields: &ElementFields,
    ) -> TetMesh {
        let n = self.mesh.vertices.len();
        let mut tissue = self.mesh.clone();
        let d = &mut tissue.data;
        d.set_point(DataArray::vectors("displacement", u));
        d.set_point(DataArray::scalars(
            "displacement_mm",
            u.iter().map(|v| v.norm()).collect(),
        ));
        d.set_point(DataArray::labels(
            "constraint",
            (0..n)
                .map(|i| match (self.bone[i], self.frames.get(i).is_some()) {
                    (false, _) => 0,
                    (true, false) => 1,
                    (true, true) => 2,
                })
                .collect(),
        ));
        let normals: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                self.frames
                    .get(i)
                    .map_or(Vector3::zeros(), |q| q.row(0).transpose())
            })
            .collect();
        d.set_point(DataArray::vectors("bone_normal", &normals));
        d.set_point(DataArray::vectors(
            "bone_displacement",
            &self.bone_displacement(segments),
        ));
        for (k, s) in segments.iter().enumerate() {
            let w = (0..n)
                .map(|i| match self.segments.segment_of[i] == Some(k) {
                    true => self.segments.weight[i],
                    false => 0.0,
                })
                .collect();
            d.set_point(DataArray::scalars(&format!("weight_{}", s.name), w));
        }
        fields.attach(d);
        tissue
    }
}

/// Predict the plan on `mask` (named `mask_source` in the report): open its
/// fissures, factorise, solve, follow the landmarks, run the sweep.
/// `say` gets progress lines.
pub fn predict(
    mask: &TetMesh,
    mask_source: &str,
    plan: &Plan,
    landmarks: &[Landmark],
    sweep: Option<&Sweep>,
    say: &dyn Fn(String),
) -> Result<Outcome> {
    if let Some(s) = sweep {
        s.apply(&plan.segment, s.values[0])?; // names and rotations checked before any work
    }
    super::landmarks::check_surfaces(landmarks)?;
    say(format!(
        "osteotomy: {} nodes, {} tets; assembling and factorising …",
        mask.vertices.len(),
        mask.tets.len()
    ));
    let mut model = Model::new(mask, plan)?;
    for (f, &c) in plan.fissure.iter().zip(&model.fissure_faces) {
        say(match c {
            0 => format!(
                "  fissure '{}': open already (faces labelled {})",
                f.name, f.patch
            ),
            c => format!(
                "  fissure '{}': opened along {c} faces (walls labelled {})",
                f.name, f.patch
            ),
        });
    }
    let pred = model.solve(&plan.segment)?;
    let u = &pred.displacement;
    let bone_u = model.bone_displacement(&plan.segment);
    let motions = if landmarks.is_empty() {
        Vec::new()
    } else {
        landmark_motions(&model, landmarks, u, &bone_u)?
    };
    for l in motions
        .iter()
        .filter(|l| l.distance_to_skin > OFF_SURFACE_MM)
    {
        say(format!(
            "  warning: landmark '{}' is {:.1} mm from the mask's skin (below the neck cut, another subject's, other units?); \
             it is followed at its closest skin point",
            l.name, l.distance_to_skin
        ));
    }
    let (sweep_rows, sweep_seconds) = match sweep {
        Some(s) => {
            let t = Instant::now();
            let label = s.text.split('=').next().unwrap_or("").to_string();
            let rows = model.sweep(plan, s, landmarks, &|k, count, x| {
                say(format!("  sweep {k}/{count}: {label} = {x}"))
            })?;
            (
                Some((s.text.clone(), rows)),
                Some(t.elapsed().as_secs_f64()),
            )
        }
        None => (None, None),
    };
    let mesh = &model.mesh;
    let fields = post::element_fields(&mesh.vertices, &mesh.tets, &model.lame, u);
    let tissue = model.tissue(&plan.segment, u, &fields);
    let skin = model.skin();
    let (after, mags) = model.skin_after(u);
    let report = Report {
        mask: mask_source.to_string(),
        plan: plan.source.clone(),
        nodes: mesh.vertices.len(),
        tets: mesh.tets.len(),
        bone_nodes: model.bone.iter().filter(|&&b| b).count(),
        sliding_nodes: model.frames.count(),
        fissure_faces: plan
            .fissure
            .iter()
            .map(|f| f.name.clone())
            .zip(model.fissure_faces.iter().copied())
            .collect(),
        segments: segment_reports(plan, &model, &bone_u),
        setup_seconds: model.setup_seconds,
        solve_seconds: pred.seconds,
        max_skin_displacement: mags.iter().copied().fold(0.0, f64::max),
        skin_patches: patch_reports(&skin.surface, &mags),
        regions: region_reports(mesh, &fields),
        landmarks: motions,
        sweep: sweep_rows,
        sweep_seconds,
        files: Vec::new(),
    };
    Ok(Outcome {
        report,
        tissue,
        skin_before: skin.surface,
        skin_after: after,
        skin_magnitude: mags,
    })
}

impl Outcome {
    /// Write tissue.vtu, skin_before.vtp, skin_after.vtp, landmarks.csv and
    /// landmarks_before/after.mrk.json (when there are landmarks), sweep.csv (with a sweep), before.png and
    /// after.png (with `render`) and report.json into `dir` (created);
    /// `report.files` lists them.
    ///
    /// The report names the files as in `shown_as`: the folder `dir`
    /// becomes once committed ([`crate::io::Staged`]), or `dir` itself.
    pub fn write_as(&mut self, dir: &Path, shown_as: &Path, render: bool) -> Result<()> {
        use crate::io;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut files = Vec::new();
        let mut put = |name: &str| {
            files.push(shown_as.join(name).display().to_string());
            dir.join(name)
        };
        io::write_tet_mesh(&put("tissue.vtu"), &self.tissue)?;
        io::write_surface(&put("skin_before.vtp"), &self.skin_before)?;
        io::write_surface(&put("skin_after.vtp"), &self.skin_after)?;
        if !self.report.landmarks.is_empty() {
            let m = &self.report.landmarks;
            io::write_text(&put("landmarks.csv"), &landmark_csv(m))?;
            // The same points for 3D Slicer: one markups point list each.
            let at = |p: fn(&LandmarkMotion) -> [f64; 3]| -> Vec<Landmark> {
                m.iter()
                    .map(|l| Landmark {
                        name: l.name.clone(),
                        surface: Some("face".into()),
                        point: p(l).into(),
                    })
                    .collect()
            };
            io::landmarks::write(&put("landmarks_before.mrk.json"), &at(|l| l.before))?;
            io::landmarks::write(&put("landmarks_after.mrk.json"), &at(|l| l.after))?;
        }
        if let Some((text, rows)) = &self.report.sweep {
            io::write_text(&put("sweep.csv"), &sweep_csv(text, rows))?;
        }
        if render {
            let opts = crate::report::RenderOptions::default();
            crate::report::render_both(&self.skin_before, None, &opts)?
                .write_png(&put("before.png"))?;
            crate::report::render_both(
                &self.skin_after,
                Some(crate::report::Field::Point(&self.skin_magnitude)),
                &opts,
            )?
            .write_png(&put("after.png"))?;
        }
        let report_path = put("report.json");
        self.report.files = files;
        io::write_text(&report_path, &self.report_json()?)
    }

    /// The report as pretty JSON.
    pub fn report_json(&self) -> Result<String> {
        serde_json::to_string_pretty(&self.report).map_err(|e| Error::Numerical(e.to_string()))
    }
}

fn max_norm<'a>(v: impl Iterator<Item = &'a Vector3<f64>>) -> f64 {
    v.map(|x| x.norm()).fold(0.0, f64::max)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn segment_reports(plan: &Plan, model: &Model, bone_u: &[Vector3<f64>]) -> Vec<SegmentReport> {
    plan.segment
        .iter()
        .zip(&model.segments.nodes)
        .map(|(s, nodes)| SegmentReport {
            name: s.name.clone(),
            bone_nodes: nodes.len(),
            translate: s.translate,
            rotate_degrees: s.rotate.as_ref().map(|r| r.angle),
            max_bone_displacement: max_norm(nodes.iter().map(|&i| &bone_u[i])),
        })
        .collect()
}

/// The skin displacement `mags` over each patch of the skin.
fn patch_reports(skin: &TriMesh, mags: &[f64]) -> Vec<PatchReport> {
    labels::present(skin.patches.iter().copied())
        .into_iter()
        .map(|p| {
            let mut on = vec![false; skin.vertices.len()];
            for (t, &q) in skin.triangles.iter().zip(&skin.patches) {
                if q == p {
                    t.iter().for_each(|&v| on[v] = true);
                }
            }
            let m: Vec<f64> = (0..on.len()).filter(|&v| on[v]).map(|v| mags[v]).collect();
            PatchReport {
                patch: p,
                vertices: m.len(),
                mean_displacement: mean(&m),
                max_displacement: m.iter().copied().fold(0.0, f64::max),
            }
        })
        .collect()
}

/// Von Mises stress and the largest principal strain over each region.
fn region_reports(mesh: &TetMesh, fields: &ElementFields) -> Vec<RegionReport> {
    mesh.regions_present()
        .into_iter()
        .map(|r| {
            let ts: Vec<usize> = (0..mesh.tets.len())
                .filter(|&t| mesh.region(t) == r)
                .collect();
            let vm: Vec<f64> = ts.iter().map(|&t| fields.von_mises[t]).collect();
            let max_principal = |t: usize| {
                nalgebra::SymmetricEigen::new(fields.strain[t])
                    .eigenvalues
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            RegionReport {
                region: r,
                tets: ts.len(),
                max_von_mises: vm.iter().copied().fold(0.0, f64::max),
                mean_von_mises: mean(&vm),
                max_principal_strain: ts
                    .iter()
                    .map(|&t| max_principal(t))
                    .fold(f64::NEG_INFINITY, f64::max),
            }
        })
        .collect()
}

fn optional(x: Option<f64>) -> String {
    x.map_or(String::new(), |q| format!("{q:.6}"))
}

/// `landmarks.csv`: each skin landmark before and after, its displacement,
/// the bone's at the bone landmark of the same name, the soft/hard ratio.
fn landmark_csv(m: &[LandmarkMotion]) -> String {
    let mut s = String::from("name,x,y,z,x_after,y_after,z_after,ux,uy,uz,magnitude,bone_ux,bone_uy,bone_uz,soft_hard_ratio,distance_to_skin\n");
    for l in m {
        let b = l.bone_displacement.map_or(",,".to_string(), |b| {
            format!("{:.6},{:.6},{:.6}", b[0], b[1], b[2])
        });
        let [x, y, z] = l.before;
        let [xa, ya, za] = l.after;
        let [ux, uy, uz] = l.displacement;
        let _ = writeln!(
            s,
            "{},{x:.6},{y:.6},{z:.6},{xa:.6},{ya:.6},{za:.6},{ux:.6},{uy:.6},{uz:.6},{:.6},{b},{},{:.6}",
            l.name,
            l.magnitude,
            optional(l.ratio),
            l.distance_to_skin
        );
    }
    s
}

/// `sweep.csv`: per value, the largest skin displacement and each
/// landmark's displacement and soft/hard ratio.
fn sweep_csv(text: &str, rows: &[SweepRow]) -> String {
    let param = text.split('=').next().unwrap_or("value").trim();
    let names: Vec<&str> = rows
        .first()
        .map(|r| r.landmarks.iter().map(|l| l.name.as_str()).collect())
        .unwrap_or_default();
    let mut out = format!("{param},max_skin_displacement");
    for n in &names {
        let _ = write!(out, ",{n}_magnitude,{n}_soft_hard_ratio");
    }
    out.push('\n');
    for r in rows {
        let _ = write!(out, "{},{:.6}", r.value, r.max_skin_displacement);
        for l in &r.landmarks {
            let _ = write!(out, ",{:.6},{}", l.magnitude, optional(l.ratio));
        }
        out.push('\n');
    }
    out
}
