//! PNG line charts (plotters) for run reports and the tuning tools. Text is drawn with the
//! DejaVu Sans font of Debian's fonts-dejavu-core, loaded once at run time.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

/// Where fonts-dejavu-core puts its font.
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

/// Checks that a figure can be written at `path`: its directory exists (the drawing backend
/// would otherwise fail with an error that names neither).
fn writable(path: &Path) -> Result<(), String> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(format!(
            "{}: cannot write the figure: the directory {} does not exist",
            path.display(),
            dir.display()
        ));
    }
    Ok(())
}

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
    writable(path)?;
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

/// Draws `s` on `root` (the figure at `path`) with its top left at `at`, in the sans-serif font
/// `size` pixels high.
fn label(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    path: &Path,
    s: &str,
    at: (i32, i32),
    size: i32,
    colour: RGBColor,
) -> Result<(), String> {
    root.draw(&Text::new(
        s.to_string(),
        at,
        ("sans-serif", size).into_font().color(&colour),
    ))
    .map_err(|e| format!("{}: {e}", path.display()))
}

/// A procedure of a [`task_tree_figure`]: its label and its rows, each a behaviour and the
/// objects it acted on.
pub struct TreeProcedure {
    /// The procedure.
    pub label: String,
    /// (behaviour, objects) per row, in order.
    pub rows: Vec<(String, String)>,
}

/// Words of `text` wrapped into lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.len() + 1 + word.len() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// Draws a task tree into a PNG at `path`, as the iOA paper draws its Fig. 7: four columns
/// named by `columns` (the task, its procedures, their behaviours, the behaviours' objects),
/// left to right; `task` spans every row, each procedure spans its behaviours' rows, and a line
/// joins each box to the box it hangs from. A procedure with no behaviour keeps one empty row.
pub fn task_tree_figure(
    path: &Path,
    title: &str,
    columns: [&str; 4],
    task: &str,
    procedures: &[TreeProcedure],
) -> Result<(), String> {
    writable(path)?;
    font()?;
    const ROW: i32 = 34;
    const BOX_H: i32 = 26;
    const TOP: i32 = 80;
    // Each column's left edge and width.
    const X: [i32; 4] = [16, 270, 450, 650];
    const W: [i32; 4] = [220, 150, 170, 240];
    let rows: Vec<usize> = procedures.iter().map(|p| p.rows.len().max(1)).collect();
    let total: i32 = rows.iter().sum::<usize>().max(1) as i32;
    let w = (X[3] + W[3] + 16) as u32;
    let h = (TOP + total * ROW + 24) as u32;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let text = |s: &str, x: i32, y: i32, size: i32, colour: RGBColor| {
        label(&root, path, s, (x, y), size, colour)
    };
    let boxed = |x: i32, y: i32, bw: i32, bh: i32| -> Result<(), String> {
        root.draw(&Rectangle::new(
            [(x, y), (x + bw, y + bh)],
            RGBColor(225, 236, 250).filled(),
        ))
        .map_err(|e| err(&e))?;
        root.draw(&Rectangle::new(
            [(x, y), (x + bw, y + bh)],
            RGBColor(40, 70, 120).stroke_width(1),
        ))
        .map_err(|e| err(&e))
    };
    let line = |a: (i32, i32), b: (i32, i32)| {
        root.draw(&PathElement::new(
            vec![
                a,
                (a.0 + (b.0 - a.0) / 2, a.1),
                (a.0 + (b.0 - a.0) / 2, b.1),
                b,
            ],
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(|e| err(&e))
    };
    text(title, 12, 12, 17, BLACK)?;
    for (c, name) in columns.iter().enumerate() {
        text(name, X[c], TOP - 30, 15, RGBColor(90, 90, 90))?;
    }
    // The task: a box as tall as it needs, centred on all the rows.
    let lines = wrap(task, 28);
    let task_h = lines.len().max(1) as i32 * 18 + 10;
    let task_y = TOP + (total * ROW - task_h) / 2;
    boxed(X[0], task_y, W[0], task_h)?;
    for (i, l) in lines.iter().enumerate() {
        text(l, X[0] + 8, task_y + 6 + 18 * i as i32, 14, BLACK)?;
    }
    let mut row = 0i32;
    for (p, n) in procedures.iter().zip(&rows) {
        let n = *n as i32;
        let py = TOP + row * ROW + (n * ROW - BOX_H) / 2;
        line((X[0] + W[0], task_y + task_h / 2), (X[1], py + BOX_H / 2))?;
        boxed(X[1], py, W[1], BOX_H)?;
        text(&p.label, X[1] + 8, py + 5, 14, BLACK)?;
        for (i, (behaviour, objects)) in p.rows.iter().enumerate() {
            let by = TOP + (row + i as i32) * ROW + (ROW - BOX_H) / 2;
            line((X[1] + W[1], py + BOX_H / 2), (X[2], by + BOX_H / 2))?;
            boxed(X[2], by, W[2], BOX_H)?;
            text(behaviour, X[2] + 8, by + 5, 14, BLACK)?;
            if !objects.is_empty() {
                text(objects, X[3], by + 5, 14, RGBColor(40, 70, 120))?;
            }
        }
        row += n;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws a confusion matrix into a PNG at `path`: one row per true label (`rows`), one column
/// per predicted label (`columns`, which begin with the rows' labels), each cell its count,
/// shaded by its share of its row; the diagonal's cells in blue, the others in red.
pub fn confusion_figure(
    path: &Path,
    title: &str,
    rows: &[String],
    columns: &[String],
    counts: &[Vec<usize>],
) -> Result<(), String> {
    writable(path)?;
    font()?;
    const CELL: i32 = 74;
    const LEFT: i32 = 150;
    const TOP: i32 = 120;
    let w = (LEFT + CELL * columns.len() as i32 + 24) as u32;
    let h = (TOP + CELL * rows.len() as i32 + 50) as u32;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let text = |s: &str, x: i32, y: i32, size: i32, colour: RGBColor| {
        label(&root, path, s, (x, y), size, colour)
    };
    text(title, 12, 12, 17, BLACK)?;
    text("inferred", LEFT, 44, 14, RGBColor(90, 90, 90))?;
    text("scene of", 12, TOP - 22, 14, RGBColor(90, 90, 90))?;
    for (j, c) in columns.iter().enumerate() {
        for (k, l) in wrap(&c.replace('-', "- "), 10).iter().enumerate() {
            let l = l.replace("- ", "-");
            text(
                &l,
                LEFT + CELL * j as i32 + 4,
                66 + 16 * k as i32,
                13,
                BLACK,
            )?;
        }
    }
    for (i, (r, row)) in rows.iter().zip(counts).enumerate() {
        let y = TOP + CELL * i as i32;
        text(r, 12, y + CELL / 2 - 8, 14, BLACK)?;
        let total = row.iter().sum::<usize>().max(1) as f64;
        for (j, &n) in row.iter().enumerate() {
            let x = LEFT + CELL * j as i32;
            let share = n as f64 / total;
            let fade = |c: u8| (255.0 - (255.0 - c as f64) * share) as u8;
            let fill = if i == j {
                RGBColor(fade(40), fade(90), fade(170))
            } else {
                RGBColor(fade(190), fade(40), fade(40))
            };
            root.draw(&Rectangle::new(
                [(x, y), (x + CELL, y + CELL)],
                fill.filled(),
            ))
            .map_err(|e| err(&e))?;
            root.draw(&Rectangle::new(
                [(x, y), (x + CELL, y + CELL)],
                RGBColor(160, 160, 160).stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
            let ink = if share > 0.5 { WHITE } else { BLACK };
            text(&n.to_string(), x + CELL / 2 - 8, y + CELL / 2 - 9, 18, ink)?;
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
    writable(path)?;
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
