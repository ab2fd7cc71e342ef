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
