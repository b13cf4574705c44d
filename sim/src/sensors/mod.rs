//! Emulated sensors: each reads the physics, adds its own seeded noise.
//!
//! * [`ft`] — the wrist force/torque sensor.

pub mod ft;
