//! `masque features`: seed 003's curvature feature template on a face.

use masque::io::{self, landmarks, Output};
use masque::morph::features::{feature_template, picture, Frame, TemplateOptions};
use masque::report::render::Frame as ViewFrame;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct FeaturesArgs {
    /// The face (any surface format; a whole head will do).
    #[arg(long)]
    pub face: PathBuf,
    /// The template's 29 points (landmarks: .csv name,x,y,z, .mrk.json, .fcsv or .pp).
    #[arg(long)]
    pub out: PathBuf,
    /// Also a picture of the face with the points (PNG).
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// The face's anterior axis (+x, -y, …).
    #[arg(long, default_value = "+y", allow_hyphen_values = true)]
    pub anterior: String,
    /// The face's up axis.
    #[arg(long, default_value = "+z", allow_hyphen_values = true)]
    pub up: String,
    /// σ of the Gaussian smoothing the curvature along each profile (input units).
    #[arg(long, default_value_t = TemplateOptions::default().smoothing)]
    pub smoothing: f64,
    #[arg(long)]
    pub json: bool,
}

pub fn features(a: FeaturesArgs) -> anyhow::Result<()> {
    io::check_output(&a.out, Output::Landmarks)?;
    if let Some(p) = &a.png {
        io::check_output(p, Output::Png)?;
    }
    for out in std::iter::once(&a.out).chain(a.png.as_ref()) {
        if super::morph::same_file(out, &a.face) {
            anyhow::bail!(masque::Error::input(format!(
                "{} is the input face: give another output",
                out.display()
            )));
        }
    }
    let frame = Frame {
        anterior: ViewFrame::axis(&a.anterior)?,
        up: ViewFrame::axis(&a.up)?,
    };
    let opts = TemplateOptions {
        frame,
        smoothing: a.smoothing,
    };
    let face = io::read_surface(&a.face)?;
    let t = feature_template(&face, &opts).map_err(|e| e.in_file(&a.face))?;
    let image = a
        .png
        .as_ref()
        .map(|_| picture(&face, &t, &frame))
        .transpose()?;
    super::prepare_output(&a.out, None)?;
    landmarks::write(&a.out, &t.points)?;
    if let (Some(p), Some(image)) = (&a.png, image) {
        image.write_png(p)?;
    }
    if a.json {
        return super::print_json(&t);
    }
    println!(
        "{}: {} points (nose tip at {:.1}, {:.1}, {:.1}); {}",
        a.out.display(),
        t.points.len(),
        t.nose_tip[0],
        t.nose_tip[1],
        t.nose_tip[2],
        if t.fallbacks.is_empty() {
            "every point at a curvature extremum".to_string()
        } else {
            format!(
                "{} side-profile points at the centre's height (no extremum near): {}",
                t.fallbacks.len(),
                t.fallbacks.join(", ")
            )
        }
    );
    Ok(())
}
