//! The Rapier world of the vineyard.
//!
//! * [`urdf_prep`] — URDF resolution, mesh checks and fixed-link fusion.
//! * [`link_tree`] — forward kinematics of the prepared URDF's link tree.
//! * [`cylinder`] — the robot's cylinders, with a closed-form bounding box.
//! * [`robot`] — the robot as kinematic link bodies driven by joint velocities, its
//!   encoders, and the tool as a dynamic body on the F/T sensor's fixed joint.
//! * [`rest`] — bunches and leaves at rest go to sleep.
//! * [`ft`] — the wrist F/T sensor: the tool on its fixed joint, sampled every step.
//! * [`hand`] — the operator's hand pulling the tool, applied every physics step.
//! * [`groups`] — the collision groups: who touches whom, what camera rays see.
//! * [`view`] — where a camera is this tick and which colliders its rays may hit.
//! * [`vineyard`] — the whole scene: pergola, bunches, leaves, container, gripper and
//!   scissors, stepped per control tick.
//!   Built in `build` (pergola, container, bunches, leaves); `bunch` is a bunch's
//!   bodies, `class` the collider classes cameras report.
//! * [`truth`] — the read-only ground-truth view for the operator and perception
//!   models and the judge.

mod build;
mod bunch;
mod class;
pub(crate) mod cylinder;
pub mod ft;
pub(crate) mod groups;
pub mod hand;
mod link_tree;
mod rest;
pub mod robot;
pub mod truth;
pub mod urdf_prep;
pub mod view;
pub mod vineyard;

pub use class::Class;
pub use truth::{BunchTruth, Truth};
pub use view::CameraView;
pub use vineyard::{CutOutcome, GraspOutcome, VineyardWorld};
