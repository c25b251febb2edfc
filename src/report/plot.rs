//! Convergence plots: curves against the iteration on a log₁₀ y axis, with
//! decade ticks labelled (the built-in font has digits, `e`, `-`, `.`).

use super::render::Image;

/// One curve: its values (index = iteration − 1) and colour.
pub struct Series<'a> {
    pub values: &'a [f64],
    pub colour: [u8; 3],
}

/// Plot positive values of each series on a log scale, `width × height` pixels.
pub fn log_plot(series: &[Series], width: usize, height: usize) -> Image {
    let mut img = Image::new(width, height, [255, 255, 255]);
    let (left, right, top, bottom) = (70, 20, 20, 40);
    let (w, h) = (width - left - right, height - top - bottom);
    let pos = |v: &f64| *v > 0.0 && v.is_finite();
    let logs = series
        .iter()
        .flat_map(|s| s.values.iter().filter(|v| pos(v)).map(|v| v.log10()));
    let (lo, hi) = logs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return img;
    }
    let (lo, hi) = (lo.floor(), hi.ceil().max(lo.floor() + 1.0));
    let n = series
        .iter()
        .map(|s| s.values.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let px = |i: usize| left + (i * (w - 1)) / (n - 1);
    let py = |v: f64| top + (((hi - v.log10()) / (hi - lo)) * (h - 1) as f64).round() as usize;
    let grey = [200, 200, 200];
    let black = [0, 0, 0];
    // Decade lines and labels.
    for e in lo as i32..=hi as i32 {
        let y = py(10f64.powi(e));
        for x in left..left + w {
            img.put(x, y, grey);
        }
        img.text(4, y.saturating_sub(7), &format!("1e{e}"), 2, black);
    }
    // Axes and iteration ticks (5 of them).
    for y in top..top + h {
        img.put(left, y, black);
    }
    for x in left..left + w {
        img.put(x, top + h - 1, black);
    }
    for k in 0..=4 {
        let i = k * (n - 1) / 4;
        let x = px(i);
        for y in top + h - 1..top + h + 5 {
            img.put(x, y, black);
        }
        img.text(
            x.saturating_sub(6),
            top + h + 10,
            &format!("{}", i + 1),
            2,
            black,
        );
    }
    // Curves: segments between consecutive positive values, 2 px thick.
    for s in series {
        let pts: Vec<(usize, usize)> = s
            .values
            .iter()
            .enumerate()
            .filter(|(_, v)| pos(v))
            .map(|(i, v)| (px(i), py(*v)))
            .collect();
        for pair in pts.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            let steps = (x1 as i64 - x0 as i64)
                .abs()
                .max((y1 as i64 - y0 as i64).abs())
                .max(1);
            for t in 0..=steps {
                let x = x0 as f64 + (x1 as f64 - x0 as f64) * t as f64 / steps as f64;
                let y = y0 as f64 + (y1 as f64 - y0 as f64) * t as f64 / steps as f64;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    img.put(x as usize + dx, y as usize + dy, s.colour);
                }
            }
        }
    }
    img
}
