//! # vinebench-sim
//!
//! The simulated half of vinebench (DESIGN.md §5): the Rapier vineyard world, the
//! emulated wrist F/T sensor and RGB-D cameras, the synthetic operator with IMUs, the
//! scenario schema, the closed loop and the Rerun recorder. Under construction: for now
//! it only re-exports the controller it will drive.

#![warn(missing_docs)]

pub use vinebench_controller as controller;
