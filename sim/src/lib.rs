//! # vinebench-sim
//!
//! The simulated half of vinebench (DESIGN.md §5): the Rapier vineyard world, the
//! emulated wrist F/T sensor and RGB-D cameras, the synthetic operator with IMUs, the
//! scenario schema, the closed loop and the Rerun recorder.
//!
//! * [`operator`] — the synthetic human: arm kinematics, scripted hand motion, IMU
//!   sample synthesis with seeded noise and bias.
//! * [`scene`] — the serde scene description (bunches, leaves, pergola, container,
//!   cameras, noise, physics) with field-naming validation.
//! * [`scenario`] — scenario TOML files: scene, parameters, `[expect]`.
//! * [`rng`] — the seeded noise source every sensor uses.
//! * [`world`] — the Rapier world: robot (kinematic multibody from the URDF), tool on
//!   the F/T sensor.
//! * [`sensors`] — the wrist F/T sensor and the pinhole RGB-D cameras.
//! * [`perception`] — head detection and wrist cut-point estimation from what the
//!   cameras really see.
//! * [`closed_loop`] — one control tick end to end: sensors → supervisor → perception →
//!   HQP → actuation → physics.
//! * [`recorder`] — the Rerun `.rrd` recording of a run.
//! * [`summary`] — the verdict of a run and its `[expect]` check.
//! * [`adapter`] — glam (Rapier) ↔ nalgebra (controller) conversions, in one place.

#![warn(missing_docs)]

pub mod adapter;
pub mod closed_loop;
pub mod error;
pub mod operator;
pub mod perception;
#[cfg(feature = "record")]
pub mod recorder;
pub mod rng;
pub mod scenario;
pub mod scene;
pub mod sensors;
pub mod summary;
pub mod world;

pub use error::SimError;

pub use vinebench_controller as controller;
