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
//! * [`scene`] — the serde scene description (robot, pergola, bunches, leaves,
//!   container, cameras, sensor noise, physics) with key-naming validation.
//! * [`world`] — the Rapier world: robot (kinematic multibody from the URDF), tool on
//!   the F/T sensor, bunches, leaves; and [`world::Truth`], the read-only ground truth.
//! * [`sensors`] — the wrist F/T sensor and the pinhole RGB-D cameras.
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
pub mod scene;
pub mod sensors;
pub mod world;

pub use error::SimError;

pub use vinebench_controller as controller;
