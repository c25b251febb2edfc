//! A small software rasterizer so a person can look at a surface — a face,
//! a skull, an error map — without ParaView: orthographic front or side view,
//! z-buffer, Lambert shading with a headlight, a perceptual colormap
//! (viridis) for a scalar field, a colour bar with its range and units.
//!
//! Conventions: by default RAS-like coordinates (x to the subject's right... left of the
//! image in the front view, y anterior, z superior). Front view: the camera on
//! the front axis (+y) looking back along it; side view: the camera on
//! front × up (+x). A surface in another frame says which axes are its front
//! and up ([`Frame::Axes`]: an LPS scan has front −y), or is framed by its own
//! principal axes ([`Frame::Principal`]).

use super::font::glyph;
use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use nalgebra::{Point3, Vector3};

/// Which side the camera looks from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    Front,
    Side,
}

/// Which way the subject faces and which way is up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Frame {
    /// Unit vectors: the direction the face looks, and up.
    Axes {
        front: Vector3<f64>,
        up: Vector3<f64>,
    },
    /// The surface's own principal axes (area-weighted covariance of its
    /// triangles): the front view looks along the axis of largest extent
    /// (front to back of a head), up is the axis of the second largest,
    /// each signed so that the surface's third moment along it is positive.
    /// The signs are a convention, not anatomy: a view that shows the back
    /// of a head is fixed with [`Frame::Axes`].
    Principal,
}

impl Default for Frame {
    fn default() -> Self {
        Frame::Axes {
            front: Vector3::y(),
            up: Vector3::z(),
        }
    }
}

impl Frame {
    /// Parse `+x`, `-y`, … (a signed coordinate axis).
    pub fn axis(text: &str) -> Result<Vector3<f64>> {
        let (sign, name) = match text.trim().as_bytes() {
            [b'+', c] => (1.0, *c),
            [b'-', c] => (-1.0, *c),
            [c] => (1.0, *c),
            _ => (0.0, b'?'),
        };
        let mut v = Vector3::zeros();
        match name.to_ascii_lowercase() {
            b'x' => v.x = sign,
            b'y' => v.y = sign,
            b'z' => v.z = sign,
            _ => {
                return Err(Error::input(format!(
                    "axis '{text}': give one of +x, -x, +y, -y, +z, -z"
                )))
            }
        }
        Ok(v)
    }

    /// The front and up axes for `mesh`, orthonormal.
    fn resolve(&self, mesh: &TriMesh) -> Result<(Vector3<f64>, Vector3<f64>)> {
        let (front, up) = match *self {
            Frame::Axes { front, up } => (front, up),
            Frame::Principal => principal_axes(mesh),
        };
        let up = up - front * front.dot(&up) / front.norm_squared().max(1e-300);
        if !(front.norm() > 0.0 && up.norm() > 1e-9 * front.norm()) {
            return Err(Error::input(
                "the front and up axes must differ (and not be opposite)",
            ));
        }
        Ok((front.normalize(), up.normalize()))
    }
}

/// The principal axes of a surface as [`Frame::Principal`] defines them.
fn principal_axes(mesh: &TriMesh) -> (Vector3<f64>, Vector3<f64>) {
    // Triangle centroids weighted by area: the covariance of the surface.
    let tris: Vec<(Vector3<f64>, f64)> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i].coords);
            ((a + b + c) / 3.0, 0.5 * (b - a).cross(&(c - a)).norm())
        })
        .collect();
    let area: f64 = tris.iter().map(|t| t.1).sum::<f64>().max(1e-300);
    let mean = tris.iter().map(|(c, w)| c * *w).sum::<Vector3<f64>>() / area;
    let cov = tris
        .iter()
        .map(|(c, w)| (c - mean) * (c - mean).transpose() * *w)
        .sum::<nalgebra::Matrix3<f64>>()
        / area;
    let eig = cov.symmetric_eigen();
    let mut order = [0, 1, 2];
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let signed = |k: usize| {
        let e: Vector3<f64> = eig.eigenvectors.column(order[k]).into();
        let m3: f64 = tris
            .iter()
            .map(|(c, w)| (c - mean).dot(&e).powi(3) * w)
            .sum();
        if m3 < 0.0 {
            -e
        } else {
            e
        }
    };
    (signed(0), signed(1))
}

/// What colours the surface: one value per vertex (interpolated over each
/// triangle) or one per triangle (flat), through the colour map; or one
/// colour per triangle (`Tone`: materials in one picture, no colour bar).
#[derive(Clone, Copy, Debug)]
pub enum Field<'a> {
    Point(&'a [f64]),
    Cell(&'a [f64]),
    Tone(&'a [[u8; 3]]),
}

impl Field<'_> {
    /// Whether the picture gets a colour bar (a mapped value).
    fn mapped(&self) -> bool {
        !matches!(self, Field::Tone(_))
    }
}

/// An RGB image.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        Image {
            width,
            height,
            rgb: background
                .iter()
                .copied()
                .cycle()
                .take(3 * width * height)
                .collect(),
        }
    }
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
    pub(crate) fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }
    /// Place `other` at column `x0`.
    pub fn blit(&mut self, other: &Image, x0: usize) {
        for y in 0..other.height.min(self.height) {
            for x in 0..other.width {
                self.put(x0 + x, y, other.pixel(x, y));
            }
        }
    }
    pub(crate) fn text(&mut self, x0: usize, y0: usize, s: &str, scale: usize, c: [u8; 3]) {
        let mut x = x0;
        for ch in s.chars() {
            if let Some(g) = glyph(ch) {
                for (r, row) in g.iter().enumerate() {
                    for col in 0..5 {
                        if row >> (4 - col) & 1 == 1 {
                            for dy in 0..scale {
                                for dx in 0..scale {
                                    self.put(x + col * scale + dx, y0 + r * scale + dy, c);
                                }
                            }
                        }
                    }
                }
            }
            x += 6 * scale;
        }
    }

    /// Write as PNG (atomically).
    pub fn write_png(&self, path: &std::path::Path) -> Result<()> {
        crate::io::atomic_write(path, |w| {
            let mut enc = png::Encoder::new(w, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().map_err(std::io::Error::other)?;
            wr.write_image_data(&self.rgb)
                .map_err(std::io::Error::other)?;
            wr.finish().map_err(std::io::Error::other)
        })
    }
}

/// Viridis, sampled at 9 points and interpolated linearly (perceptually uniform, colour-blind safe).
pub fn viridis(t: f64) -> [u8; 3] {
    const C: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * 8.0;
    let i = (x.floor() as usize).min(7);
    let f = x - i as f64;
    let c = [0, 1, 2].map(|k| (C[i][k] * (1.0 - f) + C[i + 1][k] * f).round() as u8);
    c
}

/// Rendering options.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub size: usize,
    pub view: View,
    /// Colour range of the field; None uses its min and max.
    pub range: Option<(f64, f64)>,
    pub units: String,
    pub frame: Frame,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            size: 600,
            view: View::Front,
            range: None,
            units: "mm".into(),
            frame: Frame::default(),
        }
    }
}

/// The view direction, screen right and screen up.
fn camera(
    view: View,
    (front, up): (Vector3<f64>, Vector3<f64>),
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let dir = match view {
        View::Front => -front,
        View::Side => -front.cross(&up),
    };
    (dir, dir.cross(&up), up)
}

/// Render a surface, coloured by `field` (one value per vertex) when given:
/// an orthographic view fitted to the surface, a z-buffer, Phong-shaded
/// triangles, and a colour bar for the field.
pub fn render(mesh: &TriMesh, field: Option<Field>, opts: &RenderOptions) -> Result<Image> {
    check_input(mesh, field)?;
    if let Some((lo, hi)) = opts.range {
        // `--range 2 0` drew everything in one colour with an inverted bar.
        if !(lo < hi && lo.is_finite() && hi.is_finite()) {
            return Err(Error::input(format!(
                "colour range {lo} .. {hi}: give two finite numbers, the lower first"
            )));
        }
    }
    let (dir, right, up) = camera(opts.view, opts.frame.resolve(mesh)?);
    let n = opts.size.max(16);
    let bar = if field.is_some_and(|f| f.mapped()) {
        n / 4
    } else {
        0
    };
    let mut img = Image::new(n + bar, n, [255, 255, 255]);
    let view = Projection::fit(mesh, (dir, right, up), n);
    let (lo, hi) = field_range(opts.range, field);
    let shading = Shading {
        // Vertex normals (area-weighted) interpolated over each triangle (Phong
        // shading), so that a smooth surface looks smooth at any resolution.
        vnormal: crate::mesh::vertex_normals(&mesh.vertices, &mesh.triangles),
        // A key light above and to the left of the camera, and a weaker headlight.
        key: (-dir + up * 0.6 + right * -0.4).normalize(),
        dir,
        field,
        range: (lo, hi),
    };
    let mut depth = vec![f64::INFINITY; n * n];
    for k in 0..mesh.triangles.len() {
        draw_triangle(&mut img, &mut depth, mesh, k, &view, &shading);
    }
    if bar > 0 {
        draw_colour_bar(&mut img, n, bar, lo, hi, &opts.units);
    }
    Ok(img)
}

fn check_input(mesh: &TriMesh, field: Option<Field>) -> Result<()> {
    if mesh.triangles.is_empty() {
        return Err(Error::input(
            "nothing to render: the surface has no triangles",
        ));
    }
    mesh.validate("render")?;
    let (len, want, what) = match field {
        None => return Ok(()),
        Some(Field::Point(f)) => (f.len(), mesh.vertices.len(), "vertices"),
        Some(Field::Cell(f)) => (f.len(), mesh.triangles.len(), "triangles"),
        Some(Field::Tone(f)) => (f.len(), mesh.triangles.len(), "triangles"),
    };
    if len != want {
        return Err(Error::input(format!(
            "field has {len} values for {want} {what}"
        )));
    }
    Ok(())
}

/// The vertices in view coordinates (right, up, depth along the view) and
/// the map to pixels that fits the projected bounding box with a 5 % border.
struct Projection {
    proj: Vec<(f64, f64, f64)>,
    n: usize,
    scale: f64,
    centre: (f64, f64),
}

impl Projection {
    fn fit(
        mesh: &TriMesh,
        (dir, right, up): (Vector3<f64>, Vector3<f64>, Vector3<f64>),
        n: usize,
    ) -> Self {
        let proj: Vec<(f64, f64, f64)> = mesh
            .vertices
            .iter()
            .map(|p| (p.coords.dot(&right), p.coords.dot(&up), p.coords.dot(&dir)))
            .collect();
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(u, v, _) in &proj {
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let span = (u1 - u0).max(v1 - v0).max(1e-300);
        Projection {
            proj,
            n,
            scale: 0.9 * n as f64 / span,
            centre: (0.5 * (u0 + u1), 0.5 * (v0 + v1)),
        }
    }

    /// Vertex `i` in pixels, with its depth.
    fn pixel(&self, i: usize) -> (f64, f64, f64) {
        let (u, v, z) = self.proj[i];
        let (cu, cv) = self.centre;
        (
            self.n as f64 / 2.0 + (u - cu) * self.scale,
            self.n as f64 / 2.0 - (v - cv) * self.scale,
            z,
        )
    }
}

/// The colour range: the given one, else the field's finite extremes.
fn field_range(range: Option<(f64, f64)>, field: Option<Field>) -> (f64, f64) {
    match (range, field) {
        (Some(r), _) => r,
        (None, Some(Field::Point(f) | Field::Cell(f))) => {
            let fin = f.iter().copied().filter(|x| x.is_finite());
            let lo = fin.clone().fold(f64::INFINITY, f64::min);
            let hi = fin.fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() && hi - lo <= 1e-9 * lo.abs().max(hi.abs()) {
                // A constant field up to round-off (uniform stress): one
                // colour, the middle of the map, not noise stretched over it.
                (lo, lo)
            } else if lo.is_finite() {
                (lo, hi)
            } else {
                (0.0, 1.0)
            }
        }
        _ => (0.0, 1.0),
    }
}

/// How pixels are lit and coloured.
struct Shading<'a> {
    vnormal: Vec<Vector3<f64>>,
    key: Vector3<f64>,
    dir: Vector3<f64>,
    field: Option<Field<'a>>,
    range: (f64, f64),
}

impl Shading<'_> {
    /// The colour at barycentric `w` of triangle `t`, with the interpolated
    /// unit normal `nn`: two-sided (the side facing the camera is lit), a
    /// key light and a headlight over an ambient term.
    fn colour(&self, k: usize, t: &[usize; 3], w: [f64; 3], mut nn: Vector3<f64>) -> [u8; 3] {
        if nn.dot(&self.dir) > 0.0 {
            nn = -nn;
        }
        let shade = 0.18 + 0.62 * nn.dot(&self.key).max(0.0) + 0.25 * (-nn.dot(&self.dir)).max(0.0);
        let (lo, hi) = self.range;
        let value = match self.field {
            Some(Field::Point(f)) => Some(w[0] * f[t[0]] + w[1] * f[t[1]] + w[2] * f[t[2]]),
            Some(Field::Cell(f)) => Some(f[k]),
            Some(Field::Tone(c)) => {
                return c[k].map(|c| (c as f64 * shade).round().min(255.0) as u8)
            }
            None => None,
        };
        let base = match value {
            Some(v) => viridis(if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }),
            None => [227, 218, 201], // bone / skin neutral
        };
        base.map(|c| (c as f64 * shade).round().min(255.0) as u8)
    }
}

/// Rasterise one triangle into `img` through the z-buffer `depth`.
fn draw_triangle(
    img: &mut Image,
    depth: &mut [f64],
    mesh: &TriMesh,
    k: usize,
    view: &Projection,
    shading: &Shading,
) {
    let t = &mesh.triangles[k];
    let n = view.n;
    let p: [Point3<f64>; 3] = t.map(|i| mesh.vertices[i]);
    let normal = (p[1] - p[0]).cross(&(p[2] - p[0]));
    let len = normal.norm();
    if len == 0.0 {
        return;
    }
    let vn: [Vector3<f64>; 3] = t.map(|i| {
        let m = shading.vnormal[i].norm();
        if m > 0.0 {
            shading.vnormal[i] / m
        } else {
            normal / len
        }
    });
    let s: [(f64, f64, f64); 3] = t.map(|i| view.pixel(i));
    let (minx, maxx) = (
        s.iter().map(|q| q.0).fold(f64::INFINITY, f64::min),
        s.iter().map(|q| q.0).fold(f64::NEG_INFINITY, f64::max),
    );
    let (miny, maxy) = (
        s.iter().map(|q| q.1).fold(f64::INFINITY, f64::min),
        s.iter().map(|q| q.1).fold(f64::NEG_INFINITY, f64::max),
    );
    let area = (s[1].0 - s[0].0) * (s[2].1 - s[0].1) - (s[2].0 - s[0].0) * (s[1].1 - s[0].1);
    if area.abs() < 1e-12 {
        return;
    }
    let x0 = minx.floor().max(0.0) as usize;
    let x1 = (maxx.ceil() as isize).min(n as isize - 1);
    let y0 = miny.floor().max(0.0) as usize;
    let y1 = (maxy.ceil() as isize).min(n as isize - 1);
    if x1 < 0 || y1 < 0 {
        return;
    }
    for y in y0..=y1 as usize {
        for x in x0..=x1 as usize {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let w0 = ((s[1].0 - px) * (s[2].1 - py) - (s[2].0 - px) * (s[1].1 - py)) / area;
            let w1 = ((s[2].0 - px) * (s[0].1 - py) - (s[0].0 - px) * (s[2].1 - py)) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let z = w0 * s[0].2 + w1 * s[1].2 + w2 * s[2].2;
            // The camera looks along dir: smaller dir·x is nearer.
            if z >= depth[y * n + x] {
                continue;
            }
            depth[y * n + x] = z;
            let mut nn = vn[0] * w0 + vn[1] * w1 + vn[2] * w2;
            let m = nn.norm();
            if m > 0.0 {
                nn /= m;
            }
            img.put(x, y, shading.colour(k, t, [w0, w1, w2], nn));
        }
    }
}

fn label(v: f64) -> String {
    if v == 0.0 || (v.abs() >= 0.01 && v.abs() < 1e4) {
        format!("{v:.2}")
    } else {
        format!("{v:.1e}")
    }
}

fn draw_colour_bar(img: &mut Image, x0: usize, w: usize, lo: f64, hi: f64, units: &str) {
    let h = img.height;
    let (top, bottom) = (h / 10, h - h / 10);
    let bx0 = x0 + w / 8;
    let bx1 = bx0 + w / 5;
    for y in top..bottom {
        let t = (bottom - 1 - y) as f64 / (bottom - 1 - top) as f64;
        let c = viridis(t);
        for x in bx0..bx1 {
            img.put(x, y, c);
        }
    }
    let scale = (h / 300).max(1);
    let tx = bx1 + w / 16;
    img.text(tx, top, &label(hi), scale, [0, 0, 0]);
    img.text(tx, bottom - 7 * scale, &label(lo), scale, [0, 0, 0]);
    img.text(bx0, bottom + 2 * scale, units, scale, [0, 0, 0]);
}

/// Front and side views side by side.
pub fn render_both(mesh: &TriMesh, field: Option<Field>, opts: &RenderOptions) -> Result<Image> {
    let f = render(
        mesh,
        field,
        &RenderOptions {
            view: View::Front,
            ..opts.clone()
        },
    )?;
    let s = render(
        mesh,
        field,
        &RenderOptions {
            view: View::Side,
            ..opts.clone()
        },
    )?;
    let mut out = Image::new(f.width + s.width, f.height, [255, 255, 255]);
    out.blit(&f, 0);
    out.blit(&s, f.width);
    Ok(out)
}

/// The values of the data array `name` of `surface` to colour it by, and
/// whether they are per vertex (true) or per triangle: point data first,
/// then cell data, then the patch labels (`patch`). A vector array gives
/// its magnitude.
pub fn colour_field(surface: &TriMesh, name: &str) -> Result<(Vec<f64>, bool)> {
    if let Some(a) = surface.data.point(name) {
        return Ok((a.magnitudes(), true));
    }
    if let Some(a) = surface.data.cell(name) {
        return Ok((a.magnitudes(), false));
    }
    if name == "patch" && !surface.patches.is_empty() {
        return Ok((surface.patches.iter().map(|&p| p as f64).collect(), false));
    }
    let mut names: Vec<&str> = surface.data.point.iter().map(|x| x.name.as_str()).collect();
    names.extend(surface.data.cell.iter().map(|x| x.name.as_str()));
    if !surface.patches.is_empty() {
        names.push("patch");
    }
    Err(Error::input(format!(
        "no point or cell data '{name}' (present: {})",
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        }
    )))
}

/// `surface` with each vertex moved by `scale` times the point vector array
/// `name` (a displacement field).
pub fn warp(surface: &TriMesh, name: &str, scale: f64) -> Result<TriMesh> {
    let a = surface
        .data
        .point(name)
        .ok_or_else(|| Error::input(format!("no point data '{name}' to warp by")))?;
    let u = a.to_vectors().ok_or_else(|| {
        Error::input(format!(
            "'{name}' has {} components; --warp needs a vector (3)",
            a.components
        ))
    })?;
    if !scale.is_finite() {
        return Err(Error::input(format!(
            "warp scale {scale} is not a finite number"
        )));
    }
    let mut out = surface.clone();
    for (p, d) in out.vertices.iter_mut().zip(&u) {
        *p += d * scale;
    }
    out.validate(name)?;
    Ok(out)
}

/// `surface` with a small sphere (radius `radius`) at each point, and one
/// colour per triangle: `tone` for the surface, each point's own colour for
/// its sphere; render it with [`Field::Tone`] to show where points are.
pub fn with_markers(
    surface: &TriMesh,
    tone: [u8; 3],
    points: &[(Point3<f64>, [u8; 3])],
    radius: f64,
) -> (TriMesh, Vec<[u8; 3]>) {
    let ball = crate::mesh::generate::icosphere(1);
    let mut vertices = surface.vertices.clone();
    let mut triangles = surface.triangles.clone();
    let mut colours = vec![tone; surface.triangles.len()];
    for (p, colour) in points {
        let base = vertices.len();
        vertices.extend(ball.vertices.iter().map(|v| p + v.coords * radius));
        triangles.extend(ball.triangles.iter().map(|t| t.map(|v| v + base)));
        colours.extend(std::iter::repeat_n(*colour, ball.triangles.len()));
    }
    (TriMesh::new(vertices, triangles), colours)
}
