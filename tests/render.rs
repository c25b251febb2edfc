//! The software rasterizer: coverage, depth order, colours and the PNG it writes.
use masque::mesh::{generate, TriMesh};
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
    let mut m = TriMesh::new(v, t);
    // Field: 0 on the far square, 1 on the near one.
    let field: Vec<f64> = (0..m.vertices.len())
        .map(|i| if i < 4 { 0.0 } else { 1.0 })
        .collect();
    m.validate("test").unwrap();
    let img = render(
        &m,
        Some(&field),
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
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.png");
    img.write_png(&p).unwrap();
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (240, 120));
    assert_eq!(&buf[..info.buffer_size()], &img.rgb[..]);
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
    assert!(render(&s, Some(&[1.0, 2.0]), &RenderOptions::default())
        .unwrap_err()
        .to_string()
        .contains("field"));
}
