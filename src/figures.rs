//! The paper's Fig. 5 / Fig. 6 for one run: the TCP's linear speed, the operator's
//! positional offset and the wrist F/T force, stacked on one time axis, with the active
//! mode as background bands (green A, orange T, red G, as in the paper) and the run's
//! events (wrist queries, contact, release, harvest) as thin markers. Written as PNG and
//! SVG.
//!
//! [`FigureData`] collects what the figure shows tick by tick, from a live run (it is
//! an observer of the run; [`FigureData::push`]) or from a recording
//! (`crate::rrd_read`); [`FigureData::write`] draws it.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use vinebench_controller::supervisor::{EventKind, Mode};

use crate::atomic::AtomicFile;
use crate::error::BenchError;
use crate::record::{LoopView, Observer, TickRecord};

/// Size of both images, pixels (the SVG's user units).
pub const SIZE_PX: (u32, u32) = (1200, 900);
/// Band colour of the autonomous mode (the paper's green).
pub const COLOUR_A: RGBColor = RGBColor(76, 175, 80);
/// Band colour of teleoperation (the paper's orange).
pub const COLOUR_T: RGBColor = RGBColor(255, 152, 0);
/// Band colour of hand-guiding (the paper's red).
pub const COLOUR_G: RGBColor = RGBColor(229, 57, 53);
/// Opacity of the mode bands: the curves stay readable over them.
pub const BAND_OPACITY: f64 = 0.22;

/// The font every label uses, bundled so the PNG looks the same on every machine.
pub(crate) const FONT: &str = "sans-serif";
static FONT_TTF: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Width kept right of each plot for its legend, pixels.
const LEGEND_PX: u32 = 135;

/// Series colours: x, y, z components, and the commanded speed.
const AXIS_COLOURS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];
const MEASURED: RGBColor = RGBColor(20, 20, 20);
const COMMANDED: RGBColor = RGBColor(120, 120, 120);

/// The band colour of `mode`.
pub fn band_colour(mode: Mode) -> RGBColor {
    match mode {
        Mode::Autonomous => COLOUR_A,
        Mode::Teleoperation => COLOUR_T,
        Mode::HandGuiding => COLOUR_G,
    }
}

/// A stretch of time in one mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Start, s.
    pub from_s: f64,
    /// End, s.
    pub to_s: f64,
    /// The mode.
    pub mode: Mode,
}

/// A live run's ticks, collected as they come.
impl Observer for FigureData {
    fn tick(&mut self, _run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        self.push(record);
        Ok(())
    }
}

/// A thin vertical marker with a short label.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// When, s.
    pub time_s: f64,
    /// What ("q2 ✓", "contact", "release").
    pub label: String,
}

/// What the figure shows of one run, per control tick.
#[derive(Debug, Clone, Default)]
pub struct FigureData {
    /// The figure's title (the scenario's name).
    pub title: String,
    /// Tick times, s.
    pub time_s: Vec<f64>,
    /// TCP linear speed measured from the plant's state, m/s.
    pub speed_measured_m_s: Vec<f64>,
    /// TCP linear speed the controller commanded (|J q̇|), m/s.
    pub speed_commanded_m_s: Vec<f64>,
    /// The operator's positional offset estimated on board (B), x, y, z, m; NaN before
    /// the estimator is calibrated.
    pub offset_m: [Vec<f64>; 3],
    /// The compensated force at the TCP from the wrist F/T sensor (B), x, y, z, N.
    pub force_n: [Vec<f64>; 3],
    /// The mode timeline.
    pub bands: Vec<Band>,
    /// The events worth a marker.
    pub markers: Vec<Marker>,
    /// A force above this in G counts as a contact (the supervisor's
    /// `contact_force_n`), N.
    pub contact_force_n: f64,
    in_contact: bool,
    tick_s: f64,
}

impl FigureData {
    /// An empty figure; `contact_force_n` marks the start of each hand-guiding contact.
    pub fn new(title: impl Into<String>, contact_force_n: f64) -> Self {
        Self {
            title: title.into(),
            contact_force_n,
            ..Self::default()
        }
    }

    /// Appends one tick of a run.
    pub fn push(&mut self, r: &TickRecord) {
        let offset = r.operator_offset;
        let force = r.wrench.fixed_rows::<3>(0).into_owned();
        let speed_commanded = r.tcp_twist.fixed_rows::<3>(0).norm();
        self.push_sample(Sample {
            time_s: r.time_s,
            mode: r.mode,
            speed_measured_m_s: r.tcp_speed_measured_m_s,
            speed_commanded_m_s: speed_commanded,
            offset_m: offset.map(|o| [o.x, o.y, o.z]),
            force_n: [force.x, force.y, force.z],
        });
        for e in &r.events {
            let label = match &e.kind {
                EventKind::Query { count, success, .. } => {
                    Some(format!("q{count} {}", if *success { "✓" } else { "✗" }))
                }
                EventKind::Mode {
                    from: Mode::HandGuiding,
                    ..
                } => Some("release".into()),
                EventKind::Harvested(_) => Some("harvested".into()),
                EventKind::GaveUp(..) => Some("given up".into()),
                _ => None,
            };
            if let Some(label) = label {
                self.markers.push(Marker {
                    time_s: e.time_s,
                    label,
                });
            }
        }
    }

    /// Appends one sample (a live tick, or one read back from a recording).
    pub fn push_sample(&mut self, s: Sample) {
        if let Some(&last) = self.time_s.last() {
            self.tick_s = s.time_s - last;
        }
        self.time_s.push(s.time_s);
        self.speed_measured_m_s.push(s.speed_measured_m_s);
        self.speed_commanded_m_s.push(s.speed_commanded_m_s);
        let offset = s.offset_m.unwrap_or([f64::NAN; 3]);
        for (series, v) in self.offset_m.iter_mut().zip(offset) {
            series.push(v);
        }
        for (series, v) in self.force_n.iter_mut().zip(s.force_n) {
            series.push(v);
        }
        match self.bands.last_mut() {
            Some(b) if b.mode == s.mode => b.to_s = s.time_s,
            _ => {
                if let Some(b) = self.bands.last_mut() {
                    b.to_s = s.time_s;
                }
                self.bands.push(Band {
                    from_s: s.time_s,
                    to_s: s.time_s,
                    mode: s.mode,
                });
            }
        }
        // A contact starts when the force rises above the threshold in G.
        let force = (s.force_n[0].powi(2) + s.force_n[1].powi(2) + s.force_n[2].powi(2)).sqrt();
        let contact = s.mode == Mode::HandGuiding && force > self.contact_force_n;
        if contact && !self.in_contact {
            self.markers.push(Marker {
                time_s: s.time_s,
                label: "contact".into(),
            });
        }
        self.in_contact = contact;
    }

    /// The end of the time axis, s.
    pub fn end_s(&self) -> f64 {
        self.time_s.last().map_or(1.0, |t| t + self.tick_s)
    }

    /// The mode bands as drawn: the last one extends to the end of the time axis.
    pub fn drawn_bands(&self) -> Vec<Band> {
        let mut bands = self.bands.clone();
        if let Some(b) = bands.last_mut() {
            b.to_s = self.end_s();
        }
        bands
    }

    /// Writes `<stem>.png` and `<stem>.svg`; both or neither.
    pub fn write(&self, stem: &Path) -> Result<[PathBuf; 2], BenchError> {
        register_font();
        let (w, h) = SIZE_PX;
        let fail = |what: &str, e: String| BenchError::Output {
            path: stem.to_path_buf(),
            message: format!("{what}: {e}"),
        };
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area();
            self.draw(&root)
                .map_err(|e| fail("drawing the SVG", e.to_string()))?;
            root.present()
                .map_err(|e| fail("drawing the SVG", e.to_string()))?;
        }
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, SIZE_PX).into_drawing_area();
            self.draw(&root)
                .map_err(|e| fail("drawing the PNG", e.to_string()))?;
            root.present()
                .map_err(|e| fail("drawing the PNG", e.to_string()))?;
        }
        let png = encode_png(&rgb, SIZE_PX).map_err(|e| fail("encoding the PNG", e))?;
        let png_path = stem.with_extension("png");
        let svg_path = stem.with_extension("svg");
        let png_file = AtomicFile::write_all(&png_path, &png)?;
        let svg_file = AtomicFile::write_all(&svg_path, svg.as_bytes())?;
        png_file.commit()?;
        svg_file.commit()?;
        Ok([png_path, svg_path])
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let caption = format!(
            "{}    (background: green A autonomous · orange T teleoperation · red G hand-guiding)",
            self.title
        );
        let body = root.titled(&caption, (FONT, 18))?;
        let panels = body.split_evenly((3, 1));
        // The commanded speed first, so the measured one is drawn over it.
        let speed: [(&str, &[f64], RGBColor); 2] = [
            ("commanded", &self.speed_commanded_m_s, COMMANDED),
            ("measured", &self.speed_measured_m_s, MEASURED),
        ];
        self.panel(&panels[0], "TCP linear speed [m/s]", &speed, true, false)?;
        let offset: Vec<(&str, &[f64], RGBColor)> = ["x", "y", "z"]
            .iter()
            .zip(&self.offset_m)
            .zip(AXIS_COLOURS)
            .map(|((n, v), c)| (*n, v.as_slice(), c))
            .collect();
        self.panel(
            &panels[1],
            "operator offset, base frame [m]",
            &offset,
            false,
            false,
        )?;
        let force: Vec<(&str, &[f64], RGBColor)> = ["fx", "fy", "fz"]
            .iter()
            .zip(&self.force_n)
            .zip(AXIS_COLOURS)
            .map(|((n, v), c)| (*n, v.as_slice(), c))
            .collect();
        self.panel(
            &panels[2],
            "F/T force at the TCP, base frame [N]",
            &force,
            false,
            true,
        )
    }

    /// One panel: bands, markers (labelled in the top panel), curves, legend.
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        y_desc: &str,
        series: &[(&str, &[f64], RGBColor)],
        labels: bool,
        time_axis: bool,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let (lo, hi) = y_range(series.iter().map(|s| s.1));
        let t_end = self.end_s();
        let mut chart = ChartBuilder::on(area)
            .margin_left(10)
            .margin_right(LEGEND_PX)
            .margin_top(if labels { 22 } else { 6 })
            .x_label_area_size(if time_axis { 45 } else { 22 })
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc(if time_axis { "time [s]" } else { "" })
            .y_desc(y_desc)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 16))
            .light_line_style(TRANSPARENT)
            .bold_line_style(BLACK.mix(0.1))
            .draw()?;
        chart.draw_series(self.drawn_bands().iter().map(|b| {
            Rectangle::new(
                [(b.from_s, lo), (b.to_s, hi)],
                band_colour(b.mode).mix(BAND_OPACITY).filled(),
            )
        }))?;
        chart.draw_series(self.markers.iter().map(|m| {
            PathElement::new(
                vec![(m.time_s, lo), (m.time_s, hi)],
                BLACK.mix(0.45).stroke_width(1),
            )
        }))?;
        if labels {
            let colour = BLACK.mix(0.8);
            let style = TextStyle::from((FONT, 13).into_font()).color(&colour);
            for (m, row) in self.markers.iter().zip(label_rows(&self.markers, t_end)) {
                let y = hi - (hi - lo) * (0.01 + 0.07 * row as f64);
                chart.plotting_area().draw(&Text::new(
                    format!(" {}", m.label),
                    (m.time_s, y),
                    style.clone(),
                ))?;
            }
        }
        for &(_, values, colour) in series {
            for run in finite_runs(&self.time_s, values) {
                chart.draw_series(LineSeries::new(run, colour.stroke_width(2)))?;
            }
        }
        legend(area, series, if labels { 22 } else { 6 })
    }
}

/// One tick of what the figure shows.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Tick time, s.
    pub time_s: f64,
    /// The active mode.
    pub mode: Mode,
    /// Measured TCP linear speed, m/s.
    pub speed_measured_m_s: f64,
    /// Commanded TCP linear speed, m/s.
    pub speed_commanded_m_s: f64,
    /// The operator's offset estimated on board (B), m, once calibrated.
    pub offset_m: Option<[f64; 3]>,
    /// The compensated F/T force at the TCP (B), N.
    pub force_n: [f64; 3],
}

/// The legend right of the plot (in the margin kept for it), clear of the curves and
/// the marker labels: a line in each series' colour and its name.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[(&str, &[f64], RGBColor)],
    top_px: i32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = area.dim_in_pixel();
    let x = w as i32 - LEGEND_PX as i32 + 12;
    for (k, &(name, _, colour)) in series.iter().enumerate() {
        let y = top_px + 10 + 20 * k as i32;
        area.draw(&PathElement::new(
            vec![(x, y), (x + 22, y)],
            colour.stroke_width(3),
        ))?;
        area.draw(&Text::new(
            name.to_string(),
            (x + 28, y - 7),
            (FONT, 14).into_font(),
        ))?;
    }
    Ok(())
}

/// The text row of each marker's label: a label that would overlap the one before it
/// goes one row lower (rows restart once clear).
fn label_rows(markers: &[Marker], t_end: f64) -> Vec<usize> {
    // A label is about 7 % of the time axis wide.
    let width = 0.07 * t_end;
    let mut order: Vec<usize> = (0..markers.len()).collect();
    order.sort_by(|&a, &b| markers[a].time_s.total_cmp(&markers[b].time_s));
    let mut rows = vec![0; markers.len()];
    let mut row_end: Vec<f64> = Vec::new();
    for i in order {
        let t = markers[i].time_s;
        let row = row_end
            .iter()
            .position(|&end| end <= t)
            .unwrap_or(row_end.len());
        if row == row_end.len() {
            row_end.push(0.0);
        }
        row_end[row] = t + width;
        rows[i] = row;
    }
    rows
}

/// The y range over every finite value, padded by 8 %; a flat or empty series gets a
/// small symmetric range so the axis still reads.
fn y_range<'a>(series: impl Iterator<Item = &'a [f64]>) -> (f64, f64) {
    let (lo, hi) = series
        .flat_map(|s| s.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-3);
    (lo - 0.08 * span, hi + 0.08 * span)
}

/// The stretches of `(t, v)` where v is finite (NaN breaks a curve).
fn finite_runs(time_s: &[f64], values: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for (&t, &v) in time_s.iter().zip(values) {
        if v.is_finite() {
            current.push((t, v));
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

pub(crate) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bundled font parses; a failure would leave labels out, not crash.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, FONT_TTF);
    });
}

/// An 8-bit RGB image as PNG.
pub(crate) fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(rgb).map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
    }
    Ok(out)
}
