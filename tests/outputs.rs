//! What a run writes for a researcher: the paper's figures of experiments 1 and 2 (PNG
//! and SVG of the documented size, one mode band per timeline segment and panel, in the
//! paper's colours), the same figure data read back from the run's recording, and the
//! per-tick CSV, which parses back with the documented columns and agrees with the
//! summary.

use std::path::{Path, PathBuf};

use vinebench::closed_loop::ClosedLoop;
use vinebench::csv_export;
use vinebench::figures::{band_colour, FigureData, SIZE_PX};
use vinebench::judge::Summary;
use vinebench::outputs::{OutputPaths, RunOutputs};
use vinebench::scenario::Scenario;
use vinebench_controller::supervisor::Mode;

/// Runs `file` at its own seed with every output into a fresh directory of its own
/// (`tag` keeps tests that run the same file apart).
fn run_with_outputs(file: &str, tag: &str) -> (Summary, PathBuf) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let scenario = Scenario::load(&path).unwrap();
    let stem = Path::new(file)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .to_string();
    let dir =
        std::env::temp_dir().join(format!("vinebench-out-{}-{stem}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let paths = OutputPaths {
        rrd: Some(dir.join(format!("{stem}.rrd"))),
        csv: Some(dir.join(format!("{stem}.csv"))),
        figures: Some(dir.join("figures")),
    };
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let mut outputs = RunOutputs::create(&paths, &sim.view(), &scenario, &path).unwrap();
    let summary = vinebench::run::judged(&mut sim, &scenario.judge, &mut [&mut outputs]).unwrap();
    let written = outputs.finish().unwrap();
    assert_eq!(written.len(), 4, "png, svg, csv, rrd: {written:?}");
    (summary, dir)
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// The fill colours of the SVG's mode bands, in document order.
fn band_fills(svg: &str) -> Vec<String> {
    let colours: Vec<String> = [Mode::Autonomous, Mode::Teleoperation, Mode::HandGuiding]
        .iter()
        .map(|m| {
            let c = band_colour(*m);
            format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2)
        })
        .collect();
    svg.split("<rect")
        .skip(1)
        .filter_map(|r| {
            let r = &r[..r.find("/>").unwrap_or(r.len())];
            colours.iter().find(|c| r.contains(c.as_str())).cloned()
        })
        .collect()
}

fn fill_of(mode: Mode) -> String {
    let c = band_colour(mode);
    format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2)
}

fn check_figures(file: &str, modes: &str) {
    let (summary, dir) = run_with_outputs(file, "figures");
    assert_eq!(summary.mode_sequence(), modes, "{file}");
    let stem = Path::new(file)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .to_string();
    // Named after the scenario file and the robot, so that runs on two robots of one
    // scenario file keep both figures.
    let figure = format!("{stem}-vinebench_dual_arm");
    let png = std::fs::read(dir.join("figures").join(format!("{figure}.png"))).unwrap();
    assert_eq!(png_size(&png), SIZE_PX);
    let svg = std::fs::read_to_string(dir.join("figures").join(format!("{figure}.svg"))).unwrap();
    assert!(svg.starts_with("<svg"), "an SVG document");
    assert!(
        svg.contains(&format!("width=\"{}\"", SIZE_PX.0))
            && svg.contains(&format!("height=\"{}\"", SIZE_PX.1)),
        "SVG of the documented size"
    );
    for text in [
        "TCP linear speed",
        "operator offset",
        "F/T force",
        "time [s]",
    ] {
        assert!(svg.contains(text), "`{text}` labelled");
    }
    // Three panels, each with one band per timeline segment, in the paper's colours.
    let expected: Vec<String> = summary
        .timeline
        .iter()
        .map(|(m, _, _)| fill_of(*m))
        .collect();
    let fills = band_fills(&svg);
    assert_eq!(fills.len(), 3 * expected.len(), "{fills:?}");
    for panel in fills.chunks(expected.len()) {
        assert_eq!(panel, expected.as_slice());
    }

    // The same figure from the recording.
    let live = live_figure(file);
    let read = vinebench::rrd_read::figure_data(&dir.join(format!("{stem}.rrd"))).unwrap();
    assert_eq!(read.title, live.title);
    assert_eq!(read.time_s.len(), live.time_s.len());
    assert_eq!(read.drawn_bands().len(), live.drawn_bands().len());
    for (a, b) in read.drawn_bands().iter().zip(live.drawn_bands()) {
        assert_eq!(a.mode, b.mode);
        assert!((a.from_s - b.from_s).abs() < 1e-6 && (a.to_s - b.to_s).abs() < 1e-6);
    }
    let sorted = |f: &FigureData| {
        let mut m: Vec<(i64, String)> = f
            .markers
            .iter()
            .map(|m| ((m.time_s * 1e6).round() as i64, m.label.clone()))
            .collect();
        m.sort();
        m
    };
    assert_eq!(sorted(&read), sorted(&live));
    for (a, b) in read.speed_measured_m_s.iter().zip(&live.speed_measured_m_s) {
        assert!((a - b).abs() < 1e-12);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The figure data of the same run, collected live.
fn live_figure(file: &str) -> FigureData {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let scenario = Scenario::load(&path).unwrap();
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let mut figure = FigureData::new(&scenario.meta.name, scenario.supervisor.contact_force_n);
    sim.run(&mut [&mut figure]).unwrap();
    figure
}

#[test]
fn the_figure_of_experiment_1_shows_its_modes() {
    check_figures("teleoperation.toml", "ATA");
}

#[test]
fn the_figure_of_experiment_2_shows_its_modes_and_the_contact() {
    check_figures("hand_guiding.toml", "ATGA");
    let figure = live_figure("hand_guiding.toml");
    let labels: Vec<&str> = figure.markers.iter().map(|m| m.label.as_str()).collect();
    for needle in ["q4 ✗", "contact", "release", "harvested"] {
        assert!(labels.contains(&needle), "`{needle}` marked: {labels:?}");
    }
    let contact = figure
        .markers
        .iter()
        .find(|m| m.label == "contact")
        .unwrap();
    let g = figure
        .bands
        .iter()
        .find(|b| b.mode == Mode::HandGuiding)
        .unwrap();
    assert!(contact.time_s >= g.from_s && contact.time_s <= g.to_s);
}

#[test]
fn the_csv_has_the_documented_columns_and_agrees_with_the_summary() {
    let (summary, dir) = run_with_outputs("teleoperation.toml", "csv");
    let text = std::fs::read_to_string(dir.join("teleoperation.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let sim = ClosedLoop::new(
        &Scenario::load(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/teleoperation.toml"),
        )
        .unwrap(),
    )
    .unwrap();
    let joints = sim.model().joint_names().to_vec();
    let expected = csv_export::header(&joints);
    assert_eq!(header, expected.trim_end().split(',').collect::<Vec<_>>());
    // Every documented column is named in the module's table.
    let doc = include_str!("../docs/OUTPUTS.md");
    for name in &header {
        let generic = joints
            .iter()
            .find_map(|j| name.strip_suffix(j.as_str()).map(|p| format!("{p}<j>")))
            .unwrap_or_else(|| name.to_string());
        assert!(
            doc.contains(&format!("`{generic}`")),
            "`{generic}` documented"
        );
    }
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (mode, speed, events) = (col("mode"), col("tcp_speed_meas_m_s"), col("events"));
    let mut time_in = [0.0f64; 3];
    let (mut peak, mut rows, mut with_events) = (0.0f64, 0, 0);
    let tick_s = 0.01;
    for line in lines {
        // The events column is last and quoted; split the rest.
        let (fields, quoted) = line.split_at(line.find(",\"").unwrap());
        let fields: Vec<&str> = fields.split(',').collect();
        assert_eq!(fields.len(), header.len() - 1, "{line}");
        assert!(quoted.ends_with('"'));
        if quoted.len() > 3 {
            with_events += 1;
        }
        let k = match fields[mode] {
            "A" => 0,
            "T" => 1,
            "G" => 2,
            other => panic!("mode {other}"),
        };
        time_in[k] += tick_s;
        peak = peak.max(fields[speed].parse::<f64>().unwrap());
        rows += 1;
    }
    assert_eq!(events, header.len() - 1);
    let ticks = summary.sim_time_s / tick_s;
    assert!(
        (rows as f64 - ticks).abs() <= 1.0,
        "{rows} rows for {ticks} ticks"
    );
    for (k, m) in [Mode::Autonomous, Mode::Teleoperation, Mode::HandGuiding]
        .iter()
        .enumerate()
    {
        assert!(
            (time_in[k] - summary.time_in(*m)).abs() <= 2.0 * tick_s,
            "{m:?}: csv {} s, summary {} s",
            time_in[k],
            summary.time_in(*m)
        );
    }
    assert!(
        (peak - summary.peak_tcp_speed_measured_m_s).abs() < 1e-9,
        "peak speed: csv {peak}, summary {}",
        summary.peak_tcp_speed_measured_m_s
    );
    assert!(with_events >= summary.events.len() / 4, "event rows");
    let _ = std::fs::remove_dir_all(&dir);
}
