//! The Rapier world of the vineyard.
//!
//! * [`urdf_prep`] — URDF resolution, mesh checks and fixed-link fusion.
//! * [`robot`] — the robot as a kinematic multibody driven by joint velocities, its
//!   encoders, and the tool as a dynamic body on the F/T sensor's fixed joint.

pub mod robot;
pub mod urdf_prep;
