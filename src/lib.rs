//! # vinebench
//!
//! The bench (docs/ARCHITECTURE.md): scenario files, the closed loop that joins the
//! plant ([`vinebench_sim`]) to the on-board stack ([`vinebench_controller`]), the
//! run's judge, the Rerun recorder and the command line.
//!
//! * [`scenario`] — scenario TOML files: the run's meta and every subsystem's own
//!   parameter struct; validation naming the file and the key.
//! * [`closed_loop`] — one tick: `plant.sense()` → on-board step → `plant.act()`.
//! * [`record`] — the tick record, the run's end and the observers of a run (a leaf).
//! * [`judge`] — the summary of a run, its invariants and its `[expect]`.
//! * [`recorder`] — the Rerun `.rrd` recording of a run, with its blueprint (camera
//!   images rendered and logged on their own thread, `camera_frames`).
//! * [`figures`] — the paper's Fig. 5 / 6 of a run (PNG and SVG); [`rrd_read`] reads
//!   their data back from a recording.
//! * [`csv_export`] — the per-tick series as CSV.
//! * [`outputs`] — what a run writes (recording, CSV, figures); [`atomic`] writes each
//!   file whole or not at all.
//! * [`campaign`] — Monte-Carlo campaigns: randomised trials in parallel, sharded,
//!   merged, with statistics and figures.
//! * [`profile`] — where a tick's wall time goes, stage by stage.
//! * [`progress`] — the run's progress on stderr (a bar on a terminal, lines in a log).
//! * [`robot_profile`] — robot profiles (`assets/robots/*.toml`) and a scenario's
//!   `robot` key.
//! * [`defaults`] — the annotated default scenario (`vinebench defaults`).
//! * [`imu_data`] — IMU sample and orientation files: `imu-replay`, `imu-synth`,
//!   `imu-error`.
//! * [`cli`] — the command line's verbs and flags (clap), for `src/main.rs`.
//! * [`error`] — the bench's error type.

#![warn(missing_docs)]

pub mod atomic;
mod camera_frames;
pub mod campaign;
pub mod cli;
pub mod closed_loop;
pub mod csv_export;
pub mod defaults;
pub mod error;
pub mod figures;
pub mod imu_data;
pub mod judge;
pub mod outputs;
pub mod profile;
pub mod progress;
pub mod record;
pub mod recorder;
pub mod robot_profile;
pub mod rrd_read;
pub mod scenario;

pub use error::BenchError;
