//! The software rasterizer: coverage, depth order, colours and the PNG it writes.
use masque::mesh::{generate, TriMesh};
use masque::report::plot::{log_plot, Series};
use masque::report::render::{viridis, RenderOptions, View};
use masque::report::{render, render_both};
use nalgebra::Point3;

#[test]
fn a_square_covers_the_expected_pixels_and_nearer_surfaces_win() {
    // Two squares facing the front camera (normal ±y): the nearer one (larger y) must hide the other.
    let sq = |y: f64, half: f64| -> (Vec<Point3<f64>>, Vec<[usize; 3]>) {
        (
            vec![
                Point3::new(-half, y, -half),
                Point3::new(half, y, -half),
                Point3::new(half, y, half),
                Point3::new(-half, y, half),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    };
    let (mut v, mut t) = sq(0.0, 1.0);
    let (v2, t2) = sq(5.0, 0.5);
    let off = v.len();
    v.extend(v2);
    t.extend(t2.iter().map(|x| x.map(|i| i + off)));
    let m = TriMesh::new(v, t);
    // Field: 0 on the far square, 1 on the near one.
    let field: Vec<f64> = (0..m.vertices.len())
        .map(|i| if i < 4 { 0.0 } else { 1.0 })
        .collect();
    m.validate("test").unwrap();
    let img = render(
        &m,
        Some(masque::report::Field::Point(&field)),
        &RenderOptions {
            size: 200,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((img.width, img.height), (250, 200));
    // The big square spans 90 % of 200 px: pixels inside are coloured, corners are background.
    assert_eq!(img.pixel(2, 2), [255, 255, 255]);
    let centre = img.pixel(100, 100);
    let top = viridis(1.0);
    assert!(
        (0..3).all(|k| centre[k] <= top[k] && centre[k] as f64 >= 0.9 * top[k] as f64),
        "{centre:?} vs {top:?}"
    );
    // Between the small and the big square: the far one, low end of the colormap.
    let ring = img.pixel(100, 20);
    let bottom = viridis(0.0);
    assert!(
        (0..3).all(|k| ring[k] <= bottom[k] && ring[k] as f64 >= 0.9 * bottom[k] as f64),
        "{ring:?}"
    );
    // Coverage: the far square is 180 × 180 px.
    let coloured = (0..200)
        .filter(|&x| img.pixel(x, 100) != [255, 255, 255])
        .count();
    assert!((178..=182).contains(&coloured), "{coloured}");
}

/// The image written as PNG and decoded again: same size, same pixels.
fn assert_png_round_trip(img: &masque::report::Image) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.png");
    img.write_png(&p).unwrap();
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.width as usize, info.height as usize),
        (img.width, img.height)
    );
    assert_eq!(&buf[..info.buffer_size()], &img.rgb[..]);
}

#[test]
fn both_views_and_png_round_trip() {
    let s = generate::icosphere(3);
    let img = render_both(
        &s,
        None,
        &RenderOptions {
            size: 120,
            view: View::Front,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((img.width, img.height), (240, 120));
    assert_png_round_trip(&img);
    // A sphere fills about π/4 of its square: check the disc area of the front view.
    let covered = (0..120)
        .flat_map(|y| (0..120).map(move |x| (x, y)))
        .filter(|&(x, y)| img.pixel(x, y) != [255, 255, 255])
        .count();
    let expect = std::f64::consts::PI / 4.0 * (0.9f64 * 120.0).powi(2);
    assert!(
        (covered as f64 - expect).abs() < 0.03 * expect,
        "{covered} vs {expect}"
    );
}

#[test]
fn viridis_ends_and_bad_input() {
    assert_eq!(viridis(0.0), [68, 1, 84]);
    assert_eq!(viridis(1.0), [253, 231, 37]);
    assert_eq!(viridis(f64::NAN), viridis(0.0));
    assert!(render(&TriMesh::default(), None, &RenderOptions::default()).is_err());
    let s = generate::icosphere(1);
    assert!(render(
        &s,
        Some(masque::report::Field::Point(&[1.0, 2.0])),
        &RenderOptions::default()
    )
    .unwrap_err()
    .to_string()
    .contains("field"));
}

// Convergence plots (report::plot). Their frame, for 640 × 400: the plot
// area starts at (70, 20) and is 550 × 340 px; iteration i of n is at
// x = 70 + i·549/(n − 1), value v at y = 20 + 339·(hi − log₁₀ v)/(hi − lo)
// over whole decades [lo, hi] covering the positive values.
const PLOT_W: usize = 640;
const PLOT_H: usize = 400;
const WHITE: [u8; 3] = [255, 255, 255];
const GREY: [u8; 3] = [200, 200, 200];
const BLACK: [u8; 3] = [0, 0, 0];
const BLUE: [u8; 3] = [31, 119, 180];
const RED: [u8; 3] = [214, 39, 40];

fn plot(series: &[(&[f64], [u8; 3])]) -> masque::report::Image {
    let s: Vec<Series> = series
        .iter()
        .map(|&(values, colour)| Series { values, colour })
        .collect();
    log_plot(&s, PLOT_W, PLOT_H)
}

fn pixels_of(img: &masque::report::Image, colour: [u8; 3]) -> Vec<(usize, usize)> {
    (0..img.height)
        .flat_map(|y| (0..img.width).map(move |x| (x, y)))
        .filter(|&(x, y)| img.pixel(x, y) == colour)
        .collect()
}

/// Every pixel of `colour` lies within 2 px (rounding and the 2 px pen)
/// of the segment a–b, and every column from a to b has one.
fn assert_drawn_along(img: &masque::report::Image, colour: [u8; 3], a: (f64, f64), b: (f64, f64)) {
    let px = pixels_of(img, colour);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let off: Vec<_> = px
        .iter()
        .filter(|&&(x, y)| {
            let (x, y) = (x as f64, y as f64);
            let across = ((x - a.0) * dy - (y - a.1) * dx).abs() / dx.hypot(dy);
            across > 2.0 || x < a.0 || x > b.0 + 1.0
        })
        .collect();
    assert!(
        off.is_empty(),
        "{} of {} pixels off the line {a:?}–{b:?}, e.g. {:?}",
        off.len(),
        px.len(),
        &off[..off.len().min(5)]
    );
    let missing: Vec<usize> = (a.0 as usize..=b.0 as usize)
        .filter(|&x| !px.iter().any(|p| p.0 == x))
        .collect();
    assert!(missing.is_empty(), "columns without the curve: {missing:?}");
}

/// Rows of the plot area that are grey at column x (the decade lines).
fn grey_rows(img: &masque::report::Image, x: usize) -> Vec<usize> {
    (0..img.height)
        .filter(|&y| img.pixel(x, y) == GREY)
        .collect()
}

/// A geometric series 1 → 10⁻³ over 12 iterations is a straight line from
/// the top left corner of the plot area to its bottom right one, falling
/// left to right; the decades 1e0 … 1e-3 are grey lines (1e-3 under the
/// black x axis) with black labels on their left; the PNG holds the image.
#[test]
fn a_geometric_series_is_a_falling_straight_line_over_decade_lines() {
    let v: Vec<f64> = (0..12)
        .map(|i| 10f64.powf(-3.0 * i as f64 / 11.0))
        .collect();
    let img = plot(&[(&v, BLUE)]);
    assert_eq!((img.width, img.height), (PLOT_W, PLOT_H));
    assert_drawn_along(&img, BLUE, (70.0, 20.0), (619.0, 359.0));
    // Falling: the curve's mean row grows column after column.
    let px = pixels_of(&img, BLUE);
    let mean_row = |x: usize| {
        let ys: Vec<f64> = px.iter().filter(|p| p.0 == x).map(|p| p.1 as f64).collect();
        ys.iter().sum::<f64>() / ys.len() as f64
    };
    for x in (70..600).step_by(20) {
        assert!(
            mean_row(x + 20) > mean_row(x) + 10.0,
            "column {x}: {} then {}",
            mean_row(x),
            mean_row(x + 20)
        );
    }
    // Decade lines at 339/3 px intervals; at x = 610 the curve is near 353.
    assert_eq!(grey_rows(&img, 610), [20, 133, 246]);
    assert_eq!(img.pixel(610, 359), BLACK);
    for y in [20, 133, 246, 359] {
        assert!(
            (y - 7..y + 7).any(|r| (0..70).any(|x| img.pixel(x, r) == BLACK)),
            "no label at row {y}"
        );
    }
    assert_png_round_trip(&img);
}

/// Two series share one axis (the decades of both) and keep their
/// colours; each spans its own iterations: a constant 10^-2.5 over the first
/// 6 of 11 is a horizontal line at its height over the left half.
#[test]
fn two_series_keep_their_colours_on_a_shared_axis() {
    let falling: Vec<f64> = (0..11).map(|i| 10f64.powf(-0.2 * i as f64)).collect();
    let flat = [10f64.powf(-2.5); 6];
    let img = plot(&[(&falling, BLUE), (&flat, RED)]);
    // Decades [-3, 0] (the blue alone would span [-2, 0]); 11 iterations:
    // iteration i at x = 70 + 54.9 i; the blue ends at 10^-2, y = 246.
    assert_drawn_along(&img, BLUE, (70.0, 20.0), (619.0, 246.0));
    assert_eq!(grey_rows(&img, 610), [20, 133, 246]);
    // The flat one: rows 303–304 (20 + 282.5 rounded, and the pen),
    // iterations 1–6: x from 70 to 344 (and the pen).
    let red = pixels_of(&img, RED);
    assert!(
        red.iter()
            .all(|&(x, y)| (303..=304).contains(&y) && (70..=345).contains(&x)),
        "{:?}",
        &red[..5]
    );
    assert!((70..=344).all(|x| red.contains(&(x, 303))));
}

/// Values that have no logarithm (0, negative, NaN, ±∞) are left out: they
/// neither widen the axis nor break the curve, which joins the positive
/// values on either side of them. No positive value at all (or no series)
/// gives a blank image, not a panic.
#[test]
fn values_without_a_logarithm_are_left_out_and_empty_plots_are_blank() {
    let v = [1.0, f64::NAN, 0.0, -1.0, f64::INFINITY, 1e-2];
    let img = plot(&[(&v, BLUE)]);
    // Decades [-2, 0] (∞ does not stretch them), 6 iterations: the segment
    // from iteration 1 (1, top) to 6 (1e-2, bottom).
    assert_drawn_along(&img, BLUE, (70.0, 20.0), (619.0, 359.0));
    assert_eq!(grey_rows(&img, 610), [20, 190]);
    for blank in [
        plot(&[]),
        plot(&[(&[], BLUE)]),
        plot(&[(&[0.0, -2.0, f64::NAN, f64::NEG_INFINITY], BLUE)]),
    ] {
        assert_eq!((blank.width, blank.height), (PLOT_W, PLOT_H));
        assert!(blank.rgb.chunks(3).all(|c| c == WHITE), "not blank");
    }
    // One value: an axis of one decade and nothing to join.
    let one = plot(&[(&[5.0], BLUE)]);
    assert_eq!(grey_rows(&one, 610), [20]);
}

/// Two triangles of one square with different cell values: flat colours,
/// each the colormap's end for its value (a point field would blend them).
#[test]
fn cell_data_colours_each_triangle_flat() {
    let m = TriMesh::new(
        vec![
            Point3::new(-1.0, 0.0, -1.0),
            Point3::new(1.0, 0.0, -1.0),
            Point3::new(1.0, 0.0, 1.0),
            Point3::new(-1.0, 0.0, 1.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    let img = render(
        &m,
        Some(masque::report::Field::Cell(&[0.0, 1.0])),
        &RenderOptions {
            size: 200,
            ..Default::default()
        },
    )
    .unwrap();
    // Front view: x to the image's left. Triangle 0 (x > z side) lies at the
    // image's lower left, triangle 1 at its upper right.
    let (lo, hi) = (img.pixel(40, 160), img.pixel(160, 40));
    let near = |c: [u8; 3], want: [u8; 3]| {
        (0..3).all(|k| c[k] <= want[k] && c[k] as f64 >= 0.8 * want[k] as f64)
    };
    assert!(near(lo, viridis(0.0)), "{lo:?}");
    assert!(near(hi, viridis(1.0)), "{hi:?}");
    assert!(render(
        &m,
        Some(masque::report::Field::Cell(&[0.0])),
        &RenderOptions::default()
    )
    .unwrap_err()
    .to_string()
    .contains("2 triangles"));
}

/// A head facing −y (an LPS scan) drawn with `front = −y` is the head facing
/// +y drawn with the default frame: the same pixels.
#[test]
fn a_frame_with_front_minus_y_sees_what_the_default_sees_of_the_turned_surface() {
    use masque::report::Frame;
    use nalgebra::Vector3;
    // An asymmetric surface: a sphere with a bump on its front (+y) and one to its right (+x).
    let mut s = generate::icosphere(3);
    for p in &mut s.vertices {
        let bump = |d: Vector3<f64>| 0.4 * (-(p.coords - d).norm_squared() * 8.0).exp();
        let k = 1.0 + bump(Vector3::y()) + bump(Vector3::x() * 0.7 + Vector3::z() * 0.7);
        *p = Point3::from(p.coords * k);
    }
    // The same head turned 180° about z: it faces −y.
    let mut turned = s.clone();
    for p in &mut turned.vertices {
        *p = Point3::new(-p.x, -p.y, p.z);
    }
    let opts = RenderOptions {
        size: 100,
        ..Default::default()
    };
    let a = render_both(&s, None, &opts).unwrap();
    let b = render_both(
        &turned,
        None,
        &RenderOptions {
            frame: Frame::Axes {
                front: -Vector3::y(),
                up: Vector3::z(),
            },
            ..opts.clone()
        },
    )
    .unwrap();
    let differ = a
        .rgb
        .iter()
        .zip(&b.rgb)
        .filter(|(x, y)| x.abs_diff(**y) > 2)
        .count();
    assert!(differ < 30, "{differ} bytes differ");
    // And the default frame on the turned head sees it from behind: the images differ.
    let c = render_both(&turned, None, &opts).unwrap();
    let differ = a
        .rgb
        .iter()
        .zip(&c.rgb)
        .filter(|(x, y)| x.abs_diff(**y) > 2)
        .count();
    assert!(differ > 1000, "{differ}");
    assert!(Frame::axis("-y").unwrap() == -Vector3::y() && Frame::axis("w").is_err());
}

/// The principal frame looks along the longest axis of an elongated box in
/// an arbitrary pose: the front view shows its small cross-section.
#[test]
fn the_principal_frame_looks_along_the_longest_axis() {
    use masque::report::Frame;
    use nalgebra::{Rotation3, Vector3};
    let mut s = generate::icosphere(3);
    let r = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.5)),
        0.9,
    );
    for p in &mut s.vertices {
        *p = r * Point3::new(p.x * 1.0, p.y * 4.0, p.z * 2.0);
    }
    let covered = |frame| {
        let img = render(
            &s,
            None,
            &RenderOptions {
                size: 100,
                frame,
                ..Default::default()
            },
        )
        .unwrap();
        let n = (0..100 * 100)
            .filter(|&i| img.pixel(i % 100, i / 100) != [255, 255, 255])
            .count();
        n as f64 / 1e4
    };
    // Along the longest axis (4) the 2 × 1 ellipse is fitted to its long side:
    // it covers π/4 · 0.9² · (1/2) of the square.
    let along = covered(Frame::Principal);
    let expect = std::f64::consts::PI / 4.0 * 0.81 * 0.5;
    assert!((along - expect).abs() < 0.03, "{along} vs {expect}");
}

#[test]
fn warp_moves_each_vertex_by_the_scaled_field() {
    use masque::mesh::DataArray;
    use nalgebra::Vector3;
    let mut s = generate::icosphere(1);
    let u: Vec<Vector3<f64>> = s
        .vertices
        .iter()
        .map(|p| p.coords * 0.5 + Vector3::x())
        .collect();
    s.data.set_point(DataArray::vectors("displacement", &u));
    let w = masque::report::render::warp(&s, "displacement", 2.0).unwrap();
    for ((p, q), d) in s.vertices.iter().zip(&w.vertices).zip(&u) {
        assert!((q - (p + d * 2.0)).norm() < 1e-12);
    }
    s.data
        .set_point(DataArray::scalars("r", vec![0.0; s.vertices.len()]));
    assert!(masque::report::render::warp(&s, "r", 1.0).is_err());
    assert!(masque::report::render::warp(&s, "none", 1.0).is_err());
}
