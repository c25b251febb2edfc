use masque::io::{self, landmarks, Output, VtkMesh};
use masque::mesh::quality;
use masque::morph::{far_from_surface, fit_landmarks, Kernel, LandmarkFit};
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum KernelArg {
    /// φ(r) = r² log r, the seed's.
    ThinPlate,
    /// φ(r) = −r, the 3D bending-energy minimiser.
    Biharmonic,
}

#[derive(clap::Args, Debug)]
pub struct TpsArgs {
    /// The mesh to warp: a surface (stl, obj, ply, off, vtp, vtk) or a tet mesh (vtu, vtk).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Landmarks on the mesh (.csv name,x,y,z, .mrk.json, .fcsv or .pp).
    #[arg(long)]
    pub from: PathBuf,
    /// Where they go (CSV; paired with --from by name).
    #[arg(long)]
    pub to: PathBuf,
    /// Smoothing γ of eq. 1 (0: interpolate the landmarks; seed 000: 0.1).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.1)]
    pub gamma: f64,
    #[arg(long, value_enum, default_value = "thin-plate")]
    pub kernel: KernelArg,
    /// The warped mesh (same kind as --mesh).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Report {
    #[serde(flatten)]
    fit: LandmarkFit,
    vertices: usize,
    /// Tets of a tet mesh inverted (or flat) by the warp.
    inverted: Option<usize>,
}

pub fn tps(a: TpsArgs) -> anyhow::Result<()> {
    let volume = matches!(
        a.mesh
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("vtu" | "vtk")
    ) && matches!(io::read_vtk(&a.mesh)?, VtkMesh::Volume(_));
    io::check_output(
        &a.out,
        if volume {
            Output::TetMesh
        } else {
            Output::Surface
        },
    )?;
    if same_file(&a.mesh, &a.out) {
        return Err(masque::Error::input(format!(
            "--out {} is the input mesh: write the warped mesh elsewhere (a rerun would warp it twice)",
            a.out.display()
        ))
        .into());
    }
    let kernel = match a.kernel {
        KernelArg::ThinPlate => Kernel::ThinPlate,
        KernelArg::Biharmonic => Kernel::Biharmonic,
    };
    let from = landmarks::read(&a.from)?;
    let to = landmarks::read(&a.to)?;
    let (f, fit) = fit_landmarks(&from, &to, a.gamma, kernel)?;
    let far = |surface: &masque::mesh::TriMesh| -> anyhow::Result<()> {
        if let Some((name, d, diag)) = far_from_surface(surface, &from)? {
            return Err(masque::Error::input(format!(
                "{}: landmark {name} lies {d:.4} from {} (whose size is {diag:.4}): the landmarks are not in \
                 the mesh's frame or units",
                a.from.display(),
                a.mesh.display()
            ))
            .into());
        }
        Ok(())
    };
    let (vertices, inverted) = if volume {
        let mut m = io::read_tet_mesh(&a.mesh)?;
        far(&masque::mesh::topology::extract_boundary(&m).surface)?;
        m.vertices = f.apply_all(&m.vertices);
        let inv = quality::tet_quality(&m).inverted;
        io::write_tet_mesh(&a.out, &m)?;
        (m.vertices.len(), Some(inv))
    } else {
        let mut m = io::read_surface(&a.mesh)?;
        far(&m)?;
        m.vertices = f.apply_all(&m.vertices);
        io::write_surface(&a.out, &m)?;
        (m.vertices.len(), None)
    };
    for w in fit.warnings() {
        eprintln!("warning: {w}");
    }
    if let Some(n) = inverted.filter(|&n| n > 0) {
        eprintln!("warning: the warp inverted {n} tets (try a larger --gamma, or fewer conflicting landmarks)");
    }
    let r = Report {
        fit,
        vertices,
        inverted,
    };
    if a.json {
        return super::print_json(&r);
    }
    let g = r.fit.gamma;
    println!(
        "{} landmarks, γ {}: residual RMS {:.4}, max {:.4} (mesh units), bending {:.4e}; {} vertices warped{}; wrote {}",
        r.fit.names.len(),
        if g == 0.0 || (1e-4..1e4).contains(&g) { format!("{}", g.abs()) } else { format!("{g:.3e}") },
        r.fit.rms_residual,
        r.fit.max_residual,
        r.fit.bending_energy,
        r.vertices,
        r.inverted.map(|n| format!(", {n} tets inverted")).unwrap_or_default(),
        a.out.display()
    );
    Ok(())
}

/// Whether two paths name one existing file.
pub(crate) fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

#[derive(clap::Args, Debug)]
pub struct EfaceArgs {
    /// The template tet mesh (vtu, vtk) with `face`/`ears` and `skull` boundary patches (a phantom mask).
    #[arg(long)]
    pub template: PathBuf,
    /// The patient's skin surface.
    #[arg(long)]
    pub patient_skin: PathBuf,
    /// The patient's skull surface.
    #[arg(long)]
    pub patient_skull: PathBuf,
    /// Landmarks on the template (.csv name,surface,x,y,z, or .mrk.json/.fcsv with the surface `face` or `skull` as description).
    #[arg(long)]
    pub landmarks_template: PathBuf,
    /// The same landmarks on the patient (paired by name and surface).
    #[arg(long)]
    pub landmarks_patient: PathBuf,
    /// Side of the cells the registered surfaces are sampled in for the volume spline (mm; seed: 3).
    #[arg(long, allow_negative_numbers = true, default_value_t = 3.0)]
    pub resolution: f64,
    /// Smoothing γ of the landmark and volume splines (seed: 0.1).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.1)]
    pub gamma: f64,
    /// Weight α of the dense registration's smoothing term (seed: 1).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    pub alpha: f64,
    /// Weight β of the landmark rows in the dense registration (eq. 5 as printed: 1, a projected vertex's weight; 100 reaches the seed's correspondence error).
    #[arg(long, allow_negative_numbers = true, default_value_t = 100.0)]
    pub landmark_weight: f64,
    /// Most rounds of projection and smoothing per surface (seed: 10–15; they stop earlier when the mean update is below 1e-3 mm).
    #[arg(long, default_value_t = 15)]
    pub max_rounds: usize,
    /// The patient's own tet mesh with `muscle` labels: scores each muscle's recall and precision.
    #[arg(long)]
    pub patient_mask: Option<PathBuf>,
    /// The patient-specific mesh (vtu, vtk): the template's cells and data, its nodes moved.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct EfaceOutput {
    #[serde(flatten)]
    report: masque::morph::eface::EfaceReport,
    scores: masque::morph::score::Scores,
    warnings: Vec<String>,
}

pub fn eface(a: EfaceArgs) -> anyhow::Result<()> {
    use masque::morph::eface::{self, EfaceOptions, Patient};
    io::check_output(&a.out, Output::TetMesh)?;
    refuse_out_over_inputs(&a)?;
    let template = io::read_tet_mesh(&a.template)?;
    eface::TemplateSurfaces::of(&template).map_err(|e| e.in_file(&a.template))?;
    let skin = io::read_surface(&a.patient_skin)?;
    let skull = io::read_surface(&a.patient_skull)?;
    let tl = landmarks::read(&a.landmarks_template)?;
    let pl = landmarks::read(&a.landmarks_patient)?;
    let patient_mask = a
        .patient_mask
        .as_deref()
        .map(io::read_tet_mesh)
        .transpose()?;
    let mut warnings = Vec::new();
    if let (Some(m), Some(p)) = (&patient_mask, &a.patient_mask) {
        if m.data.cell(masque::mesh::labels::MUSCLE_ARRAY).is_none() {
            warnings.push(format!(
                "{} has no `muscle` cell array: no recall or precision is scored",
                p.display()
            ));
        }
    }
    check_frames(&a, &template, &skin, &skull, &tl, &pl)?;
    let mut opts = EfaceOptions {
        gamma: a.gamma,
        resolution: a.resolution,
        ..Default::default()
    };
    opts.dense.alpha = a.alpha;
    opts.dense.max_rounds = a.max_rounds;
    opts.dense.landmark_weight = a.landmark_weight;
    let patient = Patient {
        skin: &skin,
        skull: &skull,
        landmarks: &pl,
    };
    let (mut mesh, report) = eface::eface(&template, &tl, &patient, &opts)?;
    warnings.extend(report.warnings());
    let scores =
        masque::morph::score::score(&template, &mesh, &tl, &patient, patient_mask.as_ref())?;
    let displacement: Vec<nalgebra::Vector3<f64>> = mesh
        .vertices
        .iter()
        .zip(&template.vertices)
        .map(|(p, q)| p - q)
        .collect();
    mesh.data.set_point(masque::mesh::DataArray::vectors(
        "displacement",
        &displacement,
    ));
    io::write_tet_mesh(&a.out, &mesh)?;
    for (what, d) in [("skin", &scores.skin), ("skull", &scores.skull)] {
        if d.max > FAR_MM {
            warnings.push(format!(
                "some of the result's {what} lies {:.1} mm from the patient's (RMS {:.2} mm): the template's \
                 {what} reaches where the patient's has no surface (a scan cut shorter than the template, \
                 or missing anatomy)",
                d.max, d.rms
            ));
        }
    }
    if scores.quality.inverted > 0 {
        warnings.push(format!(
            "{} tets ({:.2} %) are inverted in {} (the seed reports < 0.3 %)",
            scores.quality.inverted,
            scores.quality.inverted_percent,
            a.out.display()
        ));
    }
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let out = EfaceOutput {
        report,
        scores,
        warnings,
    };
    if a.json {
        return super::print_json(&out);
    }
    print_eface(&out, &a.out);
    Ok(())
}

/// A result surface farther than this (mm) from the patient's somewhere is
/// warned of: its RMS can hide it.
const FAR_MM: f64 = 5.0;

/// `--out` must not be any input (a rerun into the patient's mask would
/// overwrite the ground truth).
fn refuse_out_over_inputs(a: &EfaceArgs) -> anyhow::Result<()> {
    let inputs = [
        (&a.template, "--template"),
        (&a.patient_skin, "--patient-skin"),
        (&a.patient_skull, "--patient-skull"),
        (&a.landmarks_template, "--landmarks-template"),
        (&a.landmarks_patient, "--landmarks-patient"),
    ];
    for (p, what) in inputs
        .iter()
        .copied()
        .chain(a.patient_mask.as_ref().map(|p| (p, "--patient-mask")))
    {
        if same_file(p, &a.out) {
            return Err(masque::Error::input(format!(
                "--out {} is the {what} file: write the patient's mesh elsewhere",
                a.out.display()
            ))
            .into());
        }
    }
    Ok(())
}

/// Each landmark file in its surface's frame and units: the template's
/// against its boundary, the patient's `face` and `skull` landmarks against
/// the skin and the skull.
fn check_frames(
    a: &EfaceArgs,
    template: &masque::mesh::TetMesh,
    skin: &masque::mesh::TriMesh,
    skull: &masque::mesh::TriMesh,
    tl: &[landmarks::Landmark],
    pl: &[landmarks::Landmark],
) -> anyhow::Result<()> {
    let boundary = masque::mesh::topology::extract_boundary(template).surface;
    let on = |l: &[landmarks::Landmark], surface: &str| -> Vec<landmarks::Landmark> {
        l.iter()
            .filter(|x| x.surface.as_deref() == Some(surface))
            .cloned()
            .collect()
    };
    for (lms, surface, file, mesh) in [
        (tl.to_vec(), &boundary, &a.landmarks_template, &a.template),
        (on(pl, "face"), skin, &a.landmarks_patient, &a.patient_skin),
        (
            on(pl, "skull"),
            skull,
            &a.landmarks_patient,
            &a.patient_skull,
        ),
    ] {
        if let Some((name, d, diag)) = far_from_surface(surface, &lms)? {
            return Err(masque::Error::input(format!(
                "{}: landmark {name} lies {d:.4} from {} (size {diag:.4}): the landmarks are not in the \
                 surface's frame or units, or on another surface",
                file.display(),
                mesh.display()
            ))
            .into());
        }
    }
    Ok(())
}

fn print_eface(o: &EfaceOutput, path: &std::path::Path) {
    let (r, s) = (&o.report, &o.scores);
    println!(
        "landmark spline: {} landmarks, residual RMS {:.3} mm ({:.2} s)",
        r.landmarks.names.len(),
        r.landmarks.rms_residual,
        r.seconds.landmark_spline
    );
    for (what, st) in [("skin", &r.skin), ("skull", &r.skull)] {
        println!(
            "dense registration of the {what}: {} vertices, {} landmarks, {} rounds{}",
            st.vertices,
            st.landmarks,
            st.rounds,
            if st.converged {
                String::new()
            } else {
                format!(" (not converged: last update {:.2e} mm)", st.last_update)
            }
        );
    }
    println!(
        "volume spline: {} samples at {} mm ({} bad triangles left {} vertices out), {:.2} s",
        r.samples.count,
        r.options.resolution,
        r.samples.bad_triangles,
        r.samples.excluded_vertices,
        r.seconds.volume
    );
    println!(
        "RE skin {:.3} mm (max {:.2}), skull {:.3} mm (max {:.2}) (RMS); CE {:.3} mm (RMS of {} landmarks)",
        s.skin.rms,
        s.skin.max,
        s.skull.rms,
        s.skull.max,
        s.landmarks.rms,
        r.landmarks.names.len()
    );
    println!(
        "quality: scaled Jacobian mean {:.3} min {:.3}, shape mean {:.3}, {} inverted ({:.2} %)",
        s.quality.mean_scaled_jacobian,
        s.quality.min_scaled_jacobian,
        s.quality.mean_shape,
        s.quality.inverted,
        s.quality.inverted_percent
    );
    for m in &s.muscles {
        println!(
            "  {:<18} recall {:.3} precision {:.3}",
            m.muscle, m.recall, m.precision
        );
    }
    println!("wrote {}", path.display());
}

#[derive(clap::Args, Debug)]
pub struct EfaceCompareArgs {
    /// A phantom database (`masque phantom`): its masks carry muscle labels.
    #[arg(long)]
    pub database: PathBuf,
    /// The template subject (default: the first).
    #[arg(long)]
    pub template: Option<String>,
    /// How many patients: the subjects after the template, in database order.
    #[arg(long, default_value_t = 10)]
    pub patients: usize,
    /// Methods, comma-separated: eface, mm, lbt, lbt10, lbt3, elastic.
    #[arg(long, default_value = "eface,mm,lbt,lbt10,lbt3,elastic")]
    pub methods: String,
    /// Sample resolution of eFace's volume spline (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 3.0)]
    pub resolution: f64,
    /// Weight β of eFace's landmark rows (see `masque eface --help`).
    #[arg(long, allow_negative_numbers = true, default_value_t = 100.0)]
    pub landmark_weight: f64,
    /// Also write the table here: CSV (a line per row) if it ends in .csv, else markdown.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct EfaceResolutionArgs {
    /// A phantom database (`masque phantom`).
    #[arg(long)]
    pub database: PathBuf,
    /// The template subject (default: the first).
    #[arg(long)]
    pub template: Option<String>,
    /// The patient subject (default: the one after the template).
    #[arg(long)]
    pub patient: Option<String>,
    /// Weight β of eFace's landmark rows (see `masque eface --help`).
    #[arg(long, allow_negative_numbers = true, default_value_t = 100.0)]
    pub landmark_weight: f64,
    /// Resolutions of the volume spline's samples (mm), comma-separated.
    #[arg(long, allow_hyphen_values = true, default_value = "1,2,3,4,5")]
    pub resolutions: String,
    /// Also write the table here: CSV (a line per row) if it ends in .csv, else markdown.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

/// Seed 000 Fig. 6 on a phantom pair: step 6 of eFace at each resolution.
pub fn eface_resolution(a: EfaceResolutionArgs) -> anyhow::Result<()> {
    use masque::morph::compare::{patients_after, Subject};
    use masque::morph::resolution::{csv, resolution_study, table};
    let resolutions = parse_lengths(&a.resolutions, "--resolutions")?;
    let db = masque::phantom::Database::read(&a.database)?;
    check_table_out(a.out.as_deref(), &db)?;
    let (template, after) = patients_after(&db, a.template.as_deref(), 1)?;
    let patient = a.patient.clone().unwrap_or_else(|| after[0].clone());
    if patient == template {
        return Err(masque::Error::input(format!(
            "--patient {patient} is the template: give another subject"
        ))
        .into());
    }
    let (t, p) = (
        Subject::load(&db, &template)?,
        Subject::load(&db, &patient)?,
    );
    let mut opts = masque::morph::eface::EfaceOptions::default();
    opts.dense.landmark_weight = a.landmark_weight;
    let say = |s: String| eprintln!("{s}");
    eprintln!("{template} → {patient}");
    let rows = resolution_study(
        &t.mask,
        &t.landmarks,
        &p.patient(),
        Some(&p.mask),
        &resolutions,
        &opts,
        &say,
    )?;
    emit_table(
        a.out.as_deref(),
        &table(&rows),
        || csv(&rows),
        a.json,
        &rows,
    )
}

/// Refuse a table `--out` with another extension, or over a file of the
/// database (before any work).
fn check_table_out(
    out: Option<&std::path::Path>,
    db: &masque::phantom::Database,
) -> anyhow::Result<()> {
    let Some(out) = out else { return Ok(()) };
    io::check_output(out, Output::Table)?;
    if let Some(f) = db.files().iter().find(|f| same_file(f, out)) {
        return Err(masque::Error::input(format!(
            "--out {} is the database's file {}: write the table elsewhere",
            out.display(),
            f.display()
        ))
        .into());
    }
    Ok(())
}

/// A study's table: written to `out` (CSV, every row, when it ends in
/// `.csv`; else the markdown), then the rows as JSON or the markdown on
/// stdout.
fn emit_table<T: serde::Serialize>(
    out: Option<&std::path::Path>,
    markdown: &str,
    csv: impl Fn() -> String,
    json: bool,
    rows: &T,
) -> anyhow::Result<()> {
    if let Some(path) = out {
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        io::write_text(path, &if is_csv { csv() } else { markdown.to_string() })?;
    }
    if json {
        return super::print_json(rows);
    }
    print!("{markdown}");
    Ok(())
}

/// Comma-separated lengths (mm), each finite and > 0, none repeated.
fn parse_lengths(s: &str, flag: &str) -> masque::Result<Vec<f64>> {
    let mut out = Vec::new();
    for part in s.split(',') {
        let v: f64 = part.trim().parse().map_err(|_| {
            masque::Error::input(format!("{flag} {s}: `{}` is not a number", part.trim()))
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(masque::Error::input(format!(
                "{flag} {s}: {v} is not a length > 0"
            )));
        }
        if out.contains(&v) {
            return Err(masque::Error::input(format!(
                "{flag} {s}: {v} is given twice"
            )));
        }
        out.push(v);
    }
    Ok(out)
}

pub fn eface_compare(a: EfaceCompareArgs) -> anyhow::Result<()> {
    use masque::morph::compare::{compare, csv, patients_after, table, Method};
    let methods = a
        .methods
        .split(',')
        .map(|m| Method::parse(m.trim()))
        .collect::<masque::Result<Vec<_>>>()?;
    if let Some(m) = methods
        .iter()
        .enumerate()
        .find(|(i, m)| methods[..*i].contains(m))
    {
        return Err(masque::Error::input(format!("--methods names {} twice", m.1.name())).into());
    }
    let db = masque::phantom::Database::read(&a.database)?;
    check_table_out(a.out.as_deref(), &db)?;
    let (template, patients) = patients_after(&db, a.template.as_deref(), a.patients)?;
    let mut opts = masque::morph::eface::EfaceOptions {
        resolution: a.resolution,
        ..Default::default()
    };
    opts.dense.landmark_weight = a.landmark_weight;
    let say = |s: String| eprintln!("{s}");
    let rows = compare(&db, &template, &patients, &methods, &opts, &say)?;
    emit_table(
        a.out.as_deref(),
        &table(&rows, &methods),
        || csv(&rows),
        a.json,
        &rows,
    )
}

#[derive(clap::Args, Debug)]
pub struct QualityArgs {
    /// A tet mesh (vtu, vtk).
    pub mesh: PathBuf,
    #[arg(long)]
    pub json: bool,
}

/// `masque quality`: seed 000's element metrics of a tet mesh.
pub fn quality(a: QualityArgs) -> anyhow::Result<()> {
    let m = io::read_tet_mesh_unchecked(&a.mesh)?;
    let q = quality::tet_quality(&m);
    if a.json {
        return super::print_json(&q);
    }
    println!(
        "{}: {} tets; scaled Jacobian mean {:.4} min {:.4}; shape mean {:.4} min {:.4}; {} inverted or flat ({:.3} %); volume min {:.3e} max {:.3e}",
        a.mesh.display(),
        m.tets.len(),
        q.mean_scaled_jacobian,
        q.min_scaled_jacobian,
        q.mean_shape,
        q.min_shape,
        q.inverted,
        q.inverted_percent,
        q.min_volume,
        q.max_volume
    );
    Ok(())
}
