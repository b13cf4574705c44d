//! `vinebench run … --csv PATH`: the run's per-tick series as CSV, for pandas or polars;
//! [`TickCsv`] is an observer of the run.
//!
//! The columns, their units and frames are documented in `docs/OUTPUTS.md` (a test
//! checks that every column is there).

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::DVector;

use crate::atomic::AtomicFile;
use crate::error::BenchError;
use crate::judge::event_text;
use crate::record::{LoopView, Observer, TickRecord};

/// Writes the per-tick CSV of a run (see the module documentation for the columns).
pub struct TickCsv {
    file: AtomicFile,
    previous_q: Option<DVector<f64>>,
    tick_s: f64,
    line: String,
}

impl TickCsv {
    /// Starts `path` with the header for the chain's `joints`; `tick_s` is the control
    /// period (the measured joint velocity's divisor).
    pub fn create(path: &Path, joints: &[String], tick_s: f64) -> Result<Self, BenchError> {
        let mut file = AtomicFile::create(path)?;
        file.write(header(joints).as_bytes())?;
        Ok(Self {
            file,
            previous_q: None,
            tick_s,
            line: String::new(),
        })
    }

    /// Appends the row of one tick.
    pub fn row(&mut self, r: &TickRecord) -> Result<(), BenchError> {
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{},{},{:?}", r.time_s, r.mode.letter(), r.phase);
        let measured = match &self.previous_q {
            Some(p) => (&r.q - p) / self.tick_s,
            None => DVector::zeros(r.q.len()),
        };
        for v in r.q.iter().chain(r.qdot.iter()).chain(measured.iter()) {
            let _ = write!(l, ",{v}");
        }
        let p = r.tcp_w.translation.vector;
        let o = r.tcp_w.rotation;
        let _ = write!(
            l,
            ",{},{},{},{},{},{},{}",
            p.x, p.y, p.z, o.w, o.i, o.j, o.k
        );
        let _ = write!(l, ",{}", r.tcp_speed_measured_m_s);
        for v in r.tcp_twist.fixed_rows::<3>(0).iter() {
            let _ = write!(l, ",{v}");
        }
        match r.operator_offset {
            Some(o) => {
                let _ = write!(l, ",{},{},{}", o.x, o.y, o.z);
            }
            None => l.push_str(",,,"),
        }
        let t = r.operator_offset_true;
        let _ = write!(l, ",{},{},{}", t.x, t.y, t.z);
        for v in r.wrench.iter() {
            let _ = write!(l, ",{v}");
        }
        let _ = write!(l, ",{}", u8::from(r.hqp_ok));
        let events: Vec<String> = r.events.iter().map(event_text).collect();
        let _ = writeln!(l, ",{}", quoted(&events.join("; ")));
        self.previous_q = Some(r.q.clone());
        self.file.write(self.line.as_bytes())
    }

    /// Puts the file in place.
    pub fn finish(self) -> Result<std::path::PathBuf, BenchError> {
        self.file.commit()
    }
}

/// Every tick a row; the file is put in place by [`TickCsv::finish`] once the run and
/// every other output succeeded.
impl Observer for TickCsv {
    fn tick(&mut self, _run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        self.row(record)
    }
}

/// The header line.
pub fn header(joints: &[String]) -> String {
    let mut h = String::from("time_s,mode,phase");
    for prefix in ["q_", "qdot_cmd_", "qdot_meas_"] {
        for j in joints {
            let _ = write!(h, ",{prefix}{j}");
        }
    }
    h.push_str(",tcp_x_m,tcp_y_m,tcp_z_m,tcp_qw,tcp_qx,tcp_qy,tcp_qz,tcp_speed_meas_m_s");
    h.push_str(",tcp_vx_cmd_m_s,tcp_vy_cmd_m_s,tcp_vz_cmd_m_s");
    h.push_str(",offset_x_m,offset_y_m,offset_z_m");
    h.push_str(",offset_true_x_m,offset_true_y_m,offset_true_z_m");
    h.push_str(",force_x_n,force_y_n,force_z_n,torque_x_nm,torque_y_nm,torque_z_nm");
    h.push_str(",hqp_ok,events\n");
    h
}

/// A CSV field in double quotes, inner quotes doubled.
fn quoted(text: &str) -> String {
    format!("\"{}\"", text.replace('"', "\"\""))
}
