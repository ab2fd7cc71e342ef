//! PNG line charts (plotters) for run reports and the tuning tools. Text is drawn with the
//! DejaVu Sans font of Debian's fonts-dejavu-core, loaded once at run time.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

/// Where fonts-dejavu-core puts its font.
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

fn font() -> Result<(), String> {
    FONT.get_or_init(|| {
        let bytes = std::fs::read(FONT_PATH).map_err(|e| {
            format!("{FONT_PATH}: {e} (install the Debian package fonts-dejavu-core)")
        })?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{FONT_PATH}: not a usable font"))
    })
    .clone()
}

/// One line of a chart.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

/// Draws `series` into a 900 x 500 PNG at `path`.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), String> {
    font()?;
    let all = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        return Err(format!("{}: nothing to plot", path.display()));
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-9);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// One box of a [`layered_figure`]: its label and the boxes of the level above it hangs from.
pub struct FigureBox {
    /// Text in the box.
    pub label: String,
    /// Indices into the level above.
    pub parents: Vec<usize>,
}

/// Draws a layered diagram into a PNG at `path`: one row of boxes per level, top to bottom,
/// each row named on the left by `names`, with a line from each box up to each of its parents
/// (the iOA paper's Fig. 7: retrieved task, procedures, behaviours, objects).
pub fn layered_figure(
    path: &Path,
    title: &str,
    names: &[&str],
    levels: &[Vec<FigureBox>],
) -> Result<(), String> {
    font()?;
    const BOX_W: i32 = 126;
    const BOX_H: i32 = 36;
    const GAP: i32 = 14;
    const ROW: i32 = 110;
    const LEFT: i32 = 150;
    let widest = levels.iter().map(Vec::len).max().unwrap_or(0).max(1) as i32;
    let w = LEFT + widest * (BOX_W + GAP) + GAP;
    let h = 60 + levels.len() as i32 * ROW;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (w as u32, h as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    root.draw(&Text::new(
        title.to_string(),
        (12, 12),
        ("sans-serif", 20).into_font().color(&BLACK),
    ))
    .map_err(|e| err(&e))?;
    // Each box's top-left corner: the row's boxes centred in the space right of the names.
    let corner = |level: usize, i: usize| -> (i32, i32) {
        let n = levels[level].len() as i32;
        let span = w - LEFT;
        let row_w = n * (BOX_W + GAP) - GAP;
        let x0 = LEFT + (span - row_w) / 2;
        (x0 + i as i32 * (BOX_W + GAP), 50 + level as i32 * ROW + 20)
    };
    for (l, level) in levels.iter().enumerate() {
        if let Some(name) = names.get(l) {
            root.draw(&Text::new(
                name.to_string(),
                (12, corner(l, 0).1 + BOX_H / 2 - 8),
                ("sans-serif", 15).into_font().color(&RGBColor(90, 90, 90)),
            ))
            .map_err(|e| err(&e))?;
        }
        for (i, b) in level.iter().enumerate() {
            let (x, y) = corner(l, i);
            if l > 0 {
                for &p in &b.parents {
                    if p < levels[l - 1].len() {
                        let (px, py) = corner(l - 1, p);
                        root.draw(&PathElement::new(
                            vec![(px + BOX_W / 2, py + BOX_H), (x + BOX_W / 2, y)],
                            RGBColor(120, 120, 120).stroke_width(1),
                        ))
                        .map_err(|e| err(&e))?;
                    }
                }
            }
            root.draw(&Rectangle::new(
                [(x, y), (x + BOX_W, y + BOX_H)],
                RGBColor(225, 236, 250).filled(),
            ))
            .map_err(|e| err(&e))?;
            root.draw(&Rectangle::new(
                [(x, y), (x + BOX_W, y + BOX_H)],
                RGBColor(40, 70, 120).stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
            root.draw(&Text::new(
                b.label.clone(),
                (x + 6, y + BOX_H / 2 - 8),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// A camera frame with the current (red) and desired (green) point features drawn, at half the
/// camera's resolution (CRR's VSI mode). The scene itself is not drawn: image rendering comes
/// with the perception part.
#[allow(clippy::too_many_arguments)]
pub fn feature_frame(
    path: &Path,
    camera: &crate::robot::CameraSpec,
    current: &[(f64, f64)],
    desired: &[(f64, f64)],
    caption: &str,
) -> Result<(), String> {
    font()?;
    let (w, h) = (camera.width / 2, camera.height / 2);
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&RGBColor(40, 40, 40)).map_err(|e| err(&e))?;
    let px = |(x, y): (f64, f64)| -> (i32, i32) {
        (
            ((camera.fx * x + camera.cx) / 2.0).round() as i32,
            ((camera.fy * y + camera.cy) / 2.0).round() as i32,
        )
    };
    for &p in desired {
        let (u, v) = px(p);
        root.draw(&Cross::new((u, v), 8, GREEN.stroke_width(2)))
            .map_err(|e| err(&e))?;
    }
    for &p in current {
        let (u, v) = px(p);
        root.draw(&Circle::new((u, v), 6, RED.stroke_width(2)))
            .map_err(|e| err(&e))?;
    }
    root.draw(&Text::new(
        caption.to_string(),
        (10, 10),
        ("sans-serif", 16).into_font().color(&WHITE),
    ))
    .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
