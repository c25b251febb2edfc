//! `masque sdf`, `masque distance`, `masque align`.

use masque::geometry::icp::{align, IcpOptions};
use masque::geometry::{distance, surface_distances, Domain, Grid, SignMethod, SignedDistance};
use masque::mesh::{topology, DataArray, TriMesh};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub(crate) fn read(path: &Path) -> anyhow::Result<TriMesh> {
    let mut m = masque::io::read_surface(path)?;
    topology::merge_duplicate_vertices(&mut m, 0.0);
    Ok(m)
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Sign {
    /// Pseudonormals when the surface is closed and manifold (exact, and ~3×
    /// faster: a level-5 mask grid 11 s against 32 s), else winding numbers.
    Auto,
    /// Generalized winding number: robust to holes and several components.
    Winding,
    /// Angle-weighted pseudonormals: closed manifold surfaces only, faster.
    Pseudonormal,
}

/// The signed distance to `s` with the sign `sign` asks for.
fn signed(s: &TriMesh, sign: Sign) -> masque::Result<SignedDistance> {
    match sign {
        Sign::Auto => SignedDistance::auto(s),
        Sign::Winding => SignedDistance::new(s, SignMethod::WindingNumber),
        Sign::Pseudonormal => SignedDistance::new(s, SignMethod::Pseudonormal),
    }
}

#[derive(clap::Args, Debug)]
pub struct SdfArgs {
    /// The surface whose inside is the domain (e.g. the face).
    #[arg(long)]
    pub surface: PathBuf,
    /// A surface whose inside is removed from the domain (e.g. the skull, for a mask).
    #[arg(long = "outside-of")]
    pub outside_of: Option<PathBuf>,
    /// Grid spacing (units of the input).
    #[arg(
        long,
        required_unless_present = "points",
        allow_negative_numbers = true
    )]
    pub spacing: Option<f64>,
    /// Instead of a grid: evaluate at the points of this text file (x y z per
    /// line, spaces or commas) and write `x,y,z,signed_distance` rows to `--out` (.csv).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// Margin around the surfaces' bounding box (default: 5 spacings).
    #[arg(long, allow_negative_numbers = true)]
    pub margin: Option<f64>,
    #[arg(long, value_enum, default_value = "auto")]
    pub sign: Sign,
    /// Output image data (.vti) with point data `signed_distance`.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct SdfReport {
    dims: [usize; 3],
    points: usize,
    origin: [f64; 3],
    spacing: f64,
    min: f64,
    max: f64,
    seconds: f64,
    queries_per_second: f64,
    output: String,
}

/// The domain inside `surface` (and outside `outside_of`, if given).
pub(crate) fn domain(
    surface: &Path,
    outside_of: Option<&Path>,
    sign: Sign,
) -> anyhow::Result<Domain> {
    Ok(target(surface, outside_of, sign)?.0)
}

/// The warning for a surface that was oriented inward (its sides are taken
/// from the outward orientation).
pub(crate) fn warn_inward(path: &Path, sd: &SignedDistance) {
    if sd.turned_outward {
        eprintln!(
            "warning: {} is oriented inward (its enclosed volume is negative: every triangle is wound the other way); \
             it is taken turned outward, so that negative is inside",
            path.display()
        );
    }
}

/// The domain inside `surface` and outside `outside_of`, and the surfaces
/// themselves as one (its boundary), each file read once.
pub(crate) fn target(
    surface: &Path,
    outside_of: Option<&Path>,
    sign: Sign,
) -> anyhow::Result<(Domain, TriMesh)> {
    let s = read(surface)?;
    let outer = signed(&s, sign).map_err(|e| e.in_file(surface))?;
    warn_inward(surface, &outer);
    Ok(match outside_of {
        None => (Domain::inside(outer), s),
        Some(p) => {
            let t = read(p)?;
            let inner = signed(&t, sign).map_err(|e| e.in_file(p))?;
            warn_inward(p, &inner);
            let both = masque::matching::concatenate(&[&s, &t]);
            (Domain::between(outer, inner)?, both)
        }
    })
}

pub fn sdf(a: SdfArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let kind = match a.points {
        Some(_) => masque::io::Output::Csv,
        None => masque::io::Output::Grid,
    };
    masque::io::check_output(&a.out, kind)?;
    if let (None, Some(h)) = (&a.points, a.spacing) {
        if !(h > 0.0 && h.is_finite()) {
            anyhow::bail!(masque::Error::input(format!(
                "--spacing {h}: the grid spacing must be a positive length"
            )));
        }
    }
    let domain = domain(&a.surface, a.outside_of.as_deref(), a.sign)?;
    if let Some(pts) = &a.points {
        return sdf_points(&domain, pts, &a.out, a.json, t0);
    }
    let spacing = a.spacing.unwrap_or_default();
    let (lo, hi) = domain.bounds();
    let margin = a.margin.unwrap_or(5.0 * spacing);
    let t1 = Instant::now();
    let g = Grid::sample(|p| domain.distance(p), &lo, &hi, spacing, margin)?;
    let dt = t1.elapsed().as_secs_f64();
    g.write_vti(&a.out)?;
    let r = SdfReport {
        dims: g.dims,
        points: g.values.len(),
        origin: [g.origin.x, g.origin.y, g.origin.z],
        spacing: g.spacing,
        min: g.values.iter().copied().fold(f64::INFINITY, f64::min),
        max: g.values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        seconds: t0.elapsed().as_secs_f64(),
        queries_per_second: g.values.len() as f64 / dt,
        output: a.out.display().to_string(),
    };
    if a.json {
        return super::print_json(&r);
    }
    println!(
        "{}×{}×{} grid, spacing {}, signed distance in [{:.4}, {:.4}], {:.2} s ({:.0} queries/s); wrote {}",
        r.dims[0], r.dims[1], r.dims[2], r.spacing, r.min, r.max, r.seconds, r.queries_per_second, r.output
    );
    Ok(())
}

#[derive(Serialize)]
struct PointsReport {
    points: usize,
    query_seconds: f64,
    queries_per_second: f64,
    seconds: f64,
    output: String,
}

fn sdf_points(
    domain: &Domain,
    pts: &Path,
    out: &Path,
    json: bool,
    t0: Instant,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let p = masque::io::points::read_points(pts)?;
    let t1 = Instant::now();
    let d = domain.distances(&p);
    let qs = t1.elapsed().as_secs_f64();
    let mut text = String::with_capacity(p.len() * 64);
    text.push_str("x,y,z,signed_distance\n");
    for (x, v) in p.iter().zip(&d) {
        let _ = writeln!(text, "{:?},{:?},{:?},{:?}", x.x, x.y, x.z, v);
    }
    masque::io::atomic_write(out, |w| w.write_all(text.as_bytes()))?;
    let r = PointsReport {
        points: p.len(),
        query_seconds: qs,
        queries_per_second: p.len() as f64 / qs,
        seconds: t0.elapsed().as_secs_f64(),
        output: out.display().to_string(),
    };
    if json {
        return super::print_json(&r);
    }
    println!(
        "{} points in {:.3} s ({:.0} queries/s); wrote {}",
        r.points, r.query_seconds, r.queries_per_second, r.output
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct DistanceArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Sampling resolution on each surface (default: 1/200 of A's bounding-box diagonal).
    #[arg(long)]
    pub resolution: Option<f64>,
    /// Write A with point data `signed_distance` (to B, negative inside B) and `error_mm` (its magnitude).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn distance_cmd(a: DistanceArgs) -> anyhow::Result<()> {
    if let Some(out) = &a.out {
        // The distances are point data: only VTK formats keep them.
        masque::io::check_output(out, masque::io::Output::SurfaceWithData)?;
    }
    let ma = read(&a.a)?;
    let mb = read(&a.b)?;
    let diag = ma.bounds().map(|(l, h)| (h - l).norm()).unwrap_or(1.0);
    let h = a.resolution.unwrap_or(diag / 200.0);
    if !(h > 0.0) {
        anyhow::bail!(masque::Error::input("--resolution must be positive"));
    }
    let d = surface_distances(&ma, &mb, h)?;
    if let Some(out) = &a.out {
        let sd =
            SignedDistance::new(&mb, SignMethod::WindingNumber).map_err(|e| e.in_file(&a.b))?;
        let v = distance::vertex_distances(&ma, &sd);
        let mut m = ma.clone();
        m.data.set_point(DataArray::scalars(
            "error_mm",
            v.iter().map(|x| x.abs()).collect(),
        ));
        m.data.set_point(DataArray::scalars("signed_distance", v));
        masque::io::write_surface(out, &m)?;
    }
    if a.json {
        return super::print_json(&d);
    }
    println!(
        "A = {}, B = {}, sampling resolution {h:.4}",
        a.a.display(),
        a.b.display()
    );
    println!("                    A → B        B → A");
    println!(
        "  D (RMS)       {:>10.5}   {:>10.5}",
        d.a_to_b.discrepancy, d.b_to_a.discrepancy
    );
    println!(
        "  mean          {:>10.5}   {:>10.5}",
        d.a_to_b.mean, d.b_to_a.mean
    );
    println!(
        "  Hausdorff     {:>10.5}   {:>10.5}",
        d.a_to_b.hausdorff, d.b_to_a.hausdorff
    );
    println!("  symmetric Hausdorff {:.5}", d.hausdorff);
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct AlignArgs {
    #[arg(long)]
    pub moving: PathBuf,
    #[arg(long)]
    pub fixed: PathBuf,
    /// The moving surface after alignment.
    #[arg(long)]
    pub out: PathBuf,
    /// Similarity (with a uniform scale) instead of rigid.
    #[arg(long)]
    pub scale: bool,
    #[arg(long, default_value_t = 100)]
    pub max_iter: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn align_cmd(a: AlignArgs) -> anyhow::Result<()> {
    masque::io::check_output(&a.out, masque::io::Output::Surface)?;
    let moving = masque::io::read_surface(&a.moving)?;
    let fixed = read(&a.fixed)?;
    let r = align(
        &moving,
        &fixed,
        IcpOptions {
            scale: a.scale,
            max_iterations: a.max_iter,
            ..Default::default()
        },
    )?;
    let mut out = moving.clone();
    r.transform.apply_all(&mut out.vertices);
    masque::io::write_surface(&a.out, &out)?;
    if r.relative_rms() > 0.05 {
        eprintln!(
            "warning: after alignment the surfaces are still {:.1} % of the fixed surface's size apart (RMS {:.4}): \
             the shapes differ, or their units do{}",
            100.0 * r.relative_rms(),
            r.rms_final,
            if a.scale { "" } else { " (try --scale)" }
        );
    }
    if a.json {
        return super::print_json(&r);
    }
    println!(
        "{} iterations: symmetric RMS distance {:.5} → {:.5} ({:.2} % of the fixed surface's size), scale {:.6}; wrote {}",
        r.iterations,
        r.rms_initial,
        r.rms_final,
        100.0 * r.relative_rms(),
        r.transform.scale,
        a.out.display()
    );
    Ok(())
}
