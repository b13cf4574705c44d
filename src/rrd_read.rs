//! Reads a run's figure data back from its `.rrd` recording (`vinebench figures`), with
//! Rerun's own decoder: the scalar series under `plots/`, the `events` log and the
//! `run_info` document the recorder writes; and, for checks, a moving frame's logged
//! poses.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use re_log_encoding::DecoderApp;
use re_sdk::log::{Chunk, LogMsg};
use re_sdk::{StoreKind, TimelineName};
use re_sdk_types::archetypes as rr;
use vinebench_controller::supervisor::{Mode, SupervisorConfig};

use crate::error::BenchError;
use crate::figures::{FigureData, Marker, Sample};
use crate::recorder::RunInfo;

/// Every scalar series of the recording (entity path → time in ns → value), the event
/// texts and the run information.
#[derive(Default)]
struct Recorded {
    series: BTreeMap<String, BTreeMap<i64, f64>>,
    events: Vec<(i64, String)>,
    info: Option<String>,
}

/// The figure data of the run recorded in `path`.
pub fn figure_data(path: &Path) -> Result<FigureData, BenchError> {
    let recorded = read(path)?;
    let bad = |what: String| BenchError::output(path, what);
    // A recording from before `run_info` existed: named after its file, with the
    // default contact threshold.
    let info: RunInfo = match &recorded.info {
        Some(text) => toml::from_str(text).map_err(|e| bad(format!("run_info: {e}")))?,
        None => RunInfo {
            name: path
                .file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
            seed: 0,
            contact_force_n: SupervisorConfig::default().contact_force_n,
        },
    };
    let series = |name: &str| recorded.series.get(name);
    let Some(speed) = series("/plots/tcp_speed_measured") else {
        return Err(bad("no /plots/tcp_speed_measured series".into()));
    };
    let mode = series("/plots/mode").ok_or_else(|| bad("no /plots/mode series".into()))?;
    let at = |name: &str, t: i64| series(name).and_then(|s| s.get(&t)).copied();
    let mut figure = FigureData::new(info.name, info.contact_force_n);
    for (&t, &speed_measured_m_s) in speed {
        let mode = match mode.get(&t).copied() {
            Some(v) if v < 0.5 => Mode::Autonomous,
            Some(v) if v < 1.5 => Mode::Teleoperation,
            Some(_) => Mode::HandGuiding,
            None => return Err(bad(format!("no mode at t = {} s", seconds(t)))),
        };
        let speed_commanded_m_s = ["A", "T", "G"]
            .iter()
            .find_map(|m| at(&format!("/plots/tcp_speed/{m}"), t))
            .unwrap_or(f64::NAN);
        let offset = ["x", "y", "z"].map(|a| at(&format!("/plots/operator_offset/{a}"), t));
        let force = ["x", "y", "z"].map(|a| at(&format!("/plots/wrench/f{a}"), t).unwrap_or(0.0));
        figure.push_sample(Sample {
            time_s: seconds(t),
            mode,
            speed_measured_m_s,
            speed_commanded_m_s,
            offset_m: match offset {
                [Some(x), Some(y), Some(z)] => Some([x, y, z]),
                _ => None,
            },
            force_n: force,
        });
    }
    for (t, text) in &recorded.events {
        if let Some(label) = marker_label(text) {
            figure.markers.push(Marker {
                time_s: seconds(*t),
                label,
            });
        }
    }
    Ok(figure)
}

/// The marker a recorded event text gets (the recorder's wording), if any.
fn marker_label(text: &str) -> Option<String> {
    if let Some(rest) = text.strip_prefix("wrist query ") {
        let count = rest.split_whitespace().next()?;
        let found = rest.split(": ").nth(1)?.starts_with("found");
        return Some(format!("q{count} {}", if found { "✓" } else { "✗" }));
    }
    if text.starts_with("mode G → ") {
        return Some("release".into());
    }
    if text.starts_with("bunch ") {
        if text.contains(" harvested") {
            return Some("harvested".into());
        }
        if text.contains(" given up") {
            return Some("given up".into());
        }
    }
    None
}

/// A logged pose: translation and quaternion (x, y, z, w).
pub type LoggedPose = ([f32; 3], [f32; 4]);

/// The poses logged for `entity` (a `Transform3D`'s translation and quaternion), by
/// tick: what a viewer shows for a moving frame (the TCP, a link).
pub fn poses(path: &Path, entity: &str) -> Result<BTreeMap<i64, LoggedPose>, BenchError> {
    let tick = TimelineName::from_static_str("tick");
    let translation = rr::Transform3D::descriptor_translation().component;
    let quaternion = rr::Transform3D::descriptor_quaternion().component;
    let mut out = BTreeMap::new();
    for_each_chunk(path, |chunk| {
        if chunk.entity_path().to_string() != entity {
            return;
        }
        let ticks = chunk.iter_indices(&tick).map(|(t, _)| t.as_i64());
        let rows = chunk
            .iter_slices::<[f32; 3]>(translation)
            .zip(chunk.iter_slices::<[f32; 4]>(quaternion));
        for (t, (p, q)) in ticks.zip(rows) {
            if let (Some(p), Some(q)) = (p.first(), q.first()) {
                out.insert(t, (*p, *q));
            }
        }
    })?;
    Ok(out)
}

/// Calls `visit` with every chunk of the recording's data (not of its blueprint).
fn for_each_chunk(path: &Path, mut visit: impl FnMut(&Chunk)) -> Result<(), BenchError> {
    let file =
        File::open(path).map_err(|e| BenchError::output(path, format!("cannot read: {e}")))?;
    for msg in DecoderApp::decode_lazy(BufReader::new(file)) {
        let msg =
            msg.map_err(|e| BenchError::output(path, format!("not a readable recording: {e}")))?;
        let LogMsg::ArrowMsg(store, arrow) = msg else {
            continue;
        };
        if store.kind() != StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow)
            .map_err(|e| BenchError::output(path, format!("bad chunk: {e}")))?;
        visit(&chunk);
    }
    Ok(())
}

/// The `events` log of the recording in `path`: each text with its simulated time, s.
pub fn event_texts(path: &Path) -> Result<Vec<(f64, String)>, BenchError> {
    Ok(read(path)?
        .events
        .into_iter()
        .map(|(t, text)| (seconds(t), text))
        .collect())
}

fn seconds(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

fn read(path: &Path) -> Result<Recorded, BenchError> {
    let sim_time = TimelineName::from_static_str("sim_time");
    let scalars = rr::Scalars::descriptor_scalars().component;
    let text_log = rr::TextLog::descriptor_text().component;
    let document = rr::TextDocument::descriptor_text().component;
    let mut recorded = Recorded::default();
    for_each_chunk(path, |chunk| {
        let entity = chunk.entity_path().to_string();
        if entity.starts_with("/plots/") {
            let out = recorded.series.entry(entity).or_default();
            let times = chunk.iter_indices(&sim_time).map(|(t, _)| t.as_i64());
            for (t, values) in times.zip(chunk.iter_slices::<f64>(scalars)) {
                if let Some(v) = values.first() {
                    out.insert(t, *v);
                }
            }
        } else if entity == "/events" {
            let times = chunk.iter_indices(&sim_time).map(|(t, _)| t.as_i64());
            for (t, texts) in times.zip(chunk.iter_slices::<String>(text_log)) {
                for text in texts {
                    recorded.events.push((t, text.as_str().to_string()));
                }
            }
        } else if entity == "/run_info" {
            if let Some(text) = chunk.iter_slices::<String>(document).flatten().next() {
                recorded.info = Some(text.as_str().to_string());
            }
        }
    })?;
    recorded.events.sort_by_key(|(t, _)| *t);
    Ok(recorded)
}
