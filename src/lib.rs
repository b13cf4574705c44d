//! # vinebench
//!
//! The bench (docs/ARCHITECTURE.md): scenario files, the closed loop that joins the
//! plant ([`vinebench_sim`]) to the on-board stack ([`vinebench_controller`]), the
//! run's judge, the Rerun recorder and the command line.
//!
//! * [`scenario`] — scenario TOML files: the run's meta and every subsystem's own
//!   parameter struct; validation naming the file and the key.
//! * [`closed_loop`] — one tick: `plant.sense()` → on-board step → `plant.act()`.
//! * [`judge`] — the summary of a run, its invariants and its `[expect]`.
//! * [`recorder`] — the Rerun `.rrd` recording of a run.
//! * [`defaults`] — the annotated default scenario (`vinebench defaults`).
//! * [`error`] — the bench's error type.

#![warn(missing_docs)]

pub mod closed_loop;
pub mod defaults;
pub mod error;
pub mod judge;
pub mod recorder;
pub mod scenario;

pub use error::BenchError;
