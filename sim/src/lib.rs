//! # vinebench-sim
//!
//! The plant of vinebench (docs/ARCHITECTURE.md): everything that exists only because
//! the robot is simulated. The Rapier vineyard world, the emulated sensors, the
//! synthetic operator and the perception model. It knows nothing of scenario files,
//! recordings or verdicts (the bench's), and the on-board stack knows nothing of it:
//! the two meet in [`plant::Plant`], which hands the robot one
//! [`vinebench_controller::onboard::Sensors`] value per tick.
//!
//! * [`plant`] — one tick of the plant: sense, then act.
//! * [`spec`] — the configuration leaf: the serde scene description (robot profile,
//!   pergola, bunches, leaves, container, cameras, sensor noise, physics) with
//!   key-naming validation; [`scene`] is its scene part, at its old path.
//! * [`world`] — the Rapier world, below sensors and operator: robot (kinematic
//!   multibody from the URDF), tool on the F/T sensor, the operator's hand on it,
//!   bunches, leaves, its collision groups; and [`world::Truth`], the read-only ground
//!   truth.
//! * [`sensors`] — the pinhole RGB-D cameras (and the wrist F/T sensor, which the
//!   world samples every physics step).
//! * [`perception`] — head detection and wrist cut-point estimation from what the
//!   cameras really see.
//! * [`operator`] — the synthetic human: arm, IMU synthesis, hand, and the scripted
//!   policy that reacts to the robot's requests.
//! * [`rng`] — the seeded noise streams.
//! * [`bundled`] — the bundled robots (profiles and URDF) embedded in the binary,
//!   behind virtual `bundled:` paths.
//! * [`adapter`] — glam (Rapier) ↔ nalgebra (controller) conversions, in one place.

#![warn(missing_docs)]

pub mod adapter;
pub mod bundled;
pub mod error;
pub mod operator;
pub mod perception;
pub mod plant;
pub mod rng;
pub mod sensors;
pub mod spec;
pub use spec::scene;
pub mod world;

pub use error::SimError;

pub use vinebench_controller as controller;
