//! # vinebench-sim
//!
//! The simulated half of vinebench (DESIGN.md §5): the Rapier vineyard world, the
//! emulated wrist F/T sensor and RGB-D cameras, the synthetic operator with IMUs, the
//! scenario schema, the closed loop and the Rerun recorder.
//!
//! * [`operator`] — the synthetic human: arm kinematics, scripted hand motion, IMU
//!   sample synthesis with seeded noise and bias.
//! * [`rng`] — the seeded noise source every sensor uses.

#![warn(missing_docs)]

pub mod operator;
pub mod rng;

pub use vinebench_controller as controller;
