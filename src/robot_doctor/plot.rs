//! The reachability map's figure: a top view of the grid per height (x forward, y
//! left, in B), each cell coloured by which harvest poses are reachable, the robot
//! base marked at B's origin. PNG and SVG, drawn with the figures' plotters setup and
//! bundled font.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::reach::ReachMap;
use crate::error::BenchError;
use crate::figures::{encode_png, register_font, COLOUR_A, FONT};

/// Width of the figure, pixels; its height grows with the rows of panels.
const WIDTH_PX: u32 = 1400;
/// Height of one row of panels, pixels.
const ROW_PX: u32 = 460;
/// Title band and legend band, pixels.
const TITLE_PX: u32 = 50;
const LEGEND_PX: u32 = 95;
/// Panels per row.
const COLUMNS: usize = 3;

/// The colour and legend label of each combination (view, pre-grasp, cut).
fn class(which: [bool; 3]) -> (RGBColor, &'static str) {
    match which {
        [true, true, true] => (COLOUR_A, "all three"),
        [false, true, true] => (RGBColor(255, 152, 0), "pre-grasp + cut, no view"),
        [true, false, true] => (RGBColor(156, 39, 176), "view + cut, no pre-grasp"),
        [true, true, false] => (RGBColor(3, 169, 244), "view + pre-grasp, no cut"),
        [true, false, false] => (RGBColor(33, 80, 200), "view only"),
        [false, true, false] => (RGBColor(121, 85, 72), "pre-grasp only"),
        [false, false, true] => (RGBColor(229, 57, 53), "cut only"),
        [false, false, false] => (RGBColor(224, 224, 224), "none"),
    }
}

/// Every combination, in the legend's order.
const CLASSES: [[bool; 3]; 8] = [
    [true, true, true],
    [false, true, true],
    [true, false, true],
    [true, true, false],
    [true, false, false],
    [false, true, false],
    [false, false, true],
    [false, false, false],
];

/// The figure as PNG bytes and SVG text (`what` names it in errors).
pub fn render(map: &ReachMap, title: &str, what: &Path) -> Result<(Vec<u8>, String), BenchError> {
    register_font();
    let heights = map.grid.z.values().len().max(1);
    let rows = heights.div_ceil(COLUMNS) as u32;
    let size = (WIDTH_PX, TITLE_PX + rows * ROW_PX + LEGEND_PX);
    let fail = |e: String| BenchError::output(what, e);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root, map, title).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root, map, title).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    let png = encode_png(&rgb, size).map_err(fail)?;
    Ok((png, svg))
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &ReachMap,
    title: &str,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (width, height) = root.dim_in_pixel();
    let (top, rest) = root.split_vertically(TITLE_PX);
    top.draw(&Text::new(
        title.to_string(),
        (20, 14),
        (FONT, 22).into_font().color(&BLACK),
    ))?;
    let (panels, legend_area) = rest.split_vertically(height - TITLE_PX - LEGEND_PX);
    let rows = map.grid.z.values().len().div_ceil(COLUMNS).max(1);
    let areas = panels.split_evenly((rows, COLUMNS));
    for ((z_m, cells), area) in map.by_height().into_iter().zip(areas.iter()) {
        panel(area, map, z_m, &cells)?;
    }
    legend(&legend_area, map, width)
}

/// One height's top view.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &ReachMap,
    z_m: f64,
    cells: &[&super::reach::Cell],
) -> DrawResult<DB> {
    let (gx, gy) = (map.grid.x, map.grid.y);
    let (hx, hy) = (gx.step_m / 2.0, gy.step_m / 2.0);
    // The base at B's origin is always in view.
    let x_range = (gx.from_m - hx).min(-0.1)..(gx.to_m + hx).max(0.1);
    let y_range = (gy.from_m - hy).min(-0.1)..(gy.to_m + hy).max(0.1);
    let reachable = cells.iter().filter(|c| c.all()).count();
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "z = {z_m:.2} m   ({reachable} of {} cells: all three)",
                cells.len()
            ),
            (FONT, 17),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x_range, y_range)?;
    chart
        .configure_mesh()
        .x_desc("x (forward) [m]")
        .y_desc("y (left) [m]")
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.08))
        .draw()?;
    chart.draw_series(cells.iter().map(|c| {
        let (x, y) = (c.point_m.x, c.point_m.y);
        Rectangle::new(
            [(x - hx, y - hy), (x + hx, y + hy)],
            class(c.which()).0.filled(),
        )
    }))?;
    // The base: a dark circle at B's origin with an arrow along its forward +x.
    chart.draw_series([Circle::new((0.0, 0.0), 7, BLACK.filled())])?;
    chart.draw_series([PathElement::new(
        vec![(0.0, 0.0), (0.15, 0.0)],
        BLACK.stroke_width(3),
    )])?;
    chart.draw_series([Text::new(
        "base",
        (0.02, -0.04),
        (FONT, 14).into_font().color(&BLACK),
    )])?;
    Ok(())
}

/// The combinations that occur, as coloured squares with labels in one row.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &ReachMap,
    width: u32,
) -> DrawResult<DB> {
    let present: Vec<[bool; 3]> = CLASSES
        .into_iter()
        .filter(|k| map.cells.iter().any(|c| c.which() == *k))
        .collect();
    // Four entries a row.
    let slot = (width as i32 - 40) / 4;
    area.draw(&Text::new(
        "cells by which harvest poses the on-board workspace check reaches (view, pre-grasp, cut):",
        (20, 6),
        (FONT, 15).into_font().color(&BLACK),
    ))?;
    for (i, k) in present.iter().enumerate() {
        let (colour, label) = class(*k);
        let x = 20 + (i % 4) as i32 * slot;
        let y = 30 + (i / 4) as i32 * 28;
        area.draw(&Rectangle::new([(x, y), (x + 18, y + 18)], colour.filled()))?;
        area.draw(&Rectangle::new([(x, y), (x + 18, y + 18)], BLACK.mix(0.4)))?;
        area.draw(&Text::new(
            label.to_string(),
            (x + 24, y + 2),
            (FONT, 15).into_font().color(&BLACK),
        ))?;
    }
    Ok(())
}
