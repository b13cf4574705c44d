//! A campaign's figures (PNG and SVG): the success rate and the mode mix per grid cell
//! with Wilson 95 % intervals (`success`), and the distribution of human intervention
//! time (`human_time`).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::report::{percent, CellStats};
use super::row::TrialRow;
use crate::atomic::AtomicFile;
use crate::error::BenchError;
use crate::figures::{encode_png, register_font, COLOUR_A, COLOUR_G, COLOUR_T, FONT};

/// Size of both figures, pixels.
pub const PLOT_PX: (u32, u32) = (1000, 620);

/// Colours of the mixes: the paper's mode colours, grey for failed.
const MIX_COLOURS: [RGBColor; 4] = [COLOUR_A, COLOUR_T, COLOUR_G, RGBColor(90, 90, 90)];

/// Draws one figure with `$draw(&root)` on an SVG and on a bitmap, and writes
/// `dir/<stem>.svg` and `.png`.
macro_rules! save {
    ($dir:expr, $stem:expr, $draw:expr) => {{
        let dir: &Path = $dir;
        let fail = |e: String| BenchError::output(dir, e);
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, PLOT_PX).into_drawing_area();
            $draw(&root).map_err(|e| fail(e.to_string()))?;
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        let (w, h) = PLOT_PX;
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, PLOT_PX).into_drawing_area();
            $draw(&root).map_err(|e| fail(e.to_string()))?;
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        let png = encode_png(&rgb, PLOT_PX).map_err(fail)?;
        let a = AtomicFile::write_all(&dir.join(format!("{}.png", $stem)), &png)?;
        let b = AtomicFile::write_all(&dir.join(format!("{}.svg", $stem)), svg.as_bytes())?;
        vec![a.commit()?, b.commit()?]
    }};
}

/// Writes `dir/success.{png,svg}` and `dir/human_time.{png,svg}`.
pub fn write(
    dir: &Path,
    title: &str,
    x_desc: &str,
    cells: &[CellStats],
    rows: &[TrialRow],
) -> Result<Vec<PathBuf>, BenchError> {
    register_font();
    let human: Vec<f64> = rows.iter().map(|r| r.human_s).collect();
    let mut written = save!(dir, "success", |root| draw_success(
        root, title, x_desc, cells
    ));
    written.extend(save!(dir, "human_time", |root| draw_human(
        root, title, &human
    )));
    Ok(written)
}

/// x, share %, and its interval's low and high, %.
type SharePoint = (f64, f64, f64, f64);

/// Success and each mix's share per cell, with their Wilson intervals as error bars.
fn draw_success<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    cells: &[CellStats],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    // The first grid axis' values when every cell has one; else the cell index.
    let xs: Vec<f64> = match cells.iter().map(|c| c.x).collect::<Option<Vec<f64>>>() {
        Some(xs) if !xs.is_empty() => xs,
        _ => (0..cells.len()).map(|i| i as f64).collect(),
    };
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let span = hi - lo;
    let pad = if span > 0.0 { 0.05 * span } else { 0.5 };
    // Each series a little aside, so the error bars of equal shares do not hide each
    // other.
    let dodge = if span > 0.0 { 0.006 * span } else { 0.02 };
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{title}: outcome per cell (Wilson 95 % intervals)"),
            (FONT, 20),
        )
        .margin(15)
        .margin_right(150)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((lo - pad)..(hi + pad), 0.0..100.0)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("share of trials [%]")
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.1))
        .draw()?;
    let mut series: Vec<(String, RGBColor, Vec<SharePoint>)> = vec![(
        "success".into(),
        BLACK,
        cells
            .iter()
            .zip(&xs)
            .map(|(c, &x)| {
                let x = x - 2.0 * dodge;
                (
                    x,
                    percent(c.successes, c.n),
                    100.0 * c.interval.0,
                    100.0 * c.interval.1,
                )
            })
            .collect(),
    )];
    for (k, label) in ["A only", "A+T", "A+T+G", "failed"].iter().enumerate() {
        series.push((
            (*label).into(),
            MIX_COLOURS[k],
            cells
                .iter()
                .zip(&xs)
                .map(|(c, &x)| {
                    let (a, b) = c.mix_interval[k];
                    let x = x + (k as f64 - 1.0) * dodge;
                    (x, percent(c.mix[k], c.n), 100.0 * a, 100.0 * b)
                })
                .collect(),
        ));
    }
    let (plot_w, _) = chart.plotting_area().dim_in_pixel();
    for (i, (label, colour, points)) in series.iter().enumerate() {
        let width = if i == 0 { 3 } else { 2 };
        chart.draw_series(LineSeries::new(
            points.iter().map(|p| (p.0, p.1)),
            colour.stroke_width(width),
        ))?;
        chart.draw_series(
            points
                .iter()
                .map(|p| ErrorBar::new_vertical(p.0, p.2, p.1, p.3, colour.stroke_width(1), 6)),
        )?;
        chart.draw_series(
            points
                .iter()
                .map(|p| Circle::new((p.0, p.1), 3, colour.filled())),
        )?;
        let y = 30 + 22 * i as i32;
        let x = 15 + 60 + plot_w as i32 + 15;
        root.draw(&PathElement::new(
            vec![(x, y), (x + 22, y)],
            colour.stroke_width(3),
        ))?;
        root.draw(&Text::new(
            label.clone(),
            (x + 28, y - 7),
            (FONT, 14).into_font(),
        ))?;
    }
    Ok(())
}

/// A histogram of human intervention time over every trial.
fn draw_human<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    human_s: &[f64],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let max = human_s.iter().copied().fold(0.0f64, f64::max);
    let bins = 30usize;
    let width = (max / bins as f64).max(0.5);
    let mut counts = vec![0usize; bins + 1];
    for &h in human_s {
        counts[((h / width) as usize).min(bins)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{title}: human intervention time (T + G) per trial"),
            (FONT, 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..(width * (bins + 1) as f64), 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("human time [s]")
        .y_desc("trials")
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.1))
        .draw()?;
    chart.draw_series(counts.iter().enumerate().map(|(i, &k)| {
        let x0 = i as f64 * width;
        Rectangle::new(
            [(x0, 0.0), (x0 + width * 0.92, k as f64)],
            COLOUR_T.mix(0.85).filled(),
        )
    }))?;
    Ok(())
}
