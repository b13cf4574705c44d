//! Emulated sensors: each reads the physics, adds its own seeded noise.
//!
//! * [`ft`] — the wrist force/torque sensor (owned by the world, re-exported here).
//! * [`camera`] — pinhole RGB-D cameras: visibility queries, depth and segmentation;
//!   its children render the frames ([`camera::raster`]: by primitives, with a depth
//!   test, on closed-form ray hits).

pub mod camera;

/// The wrist F/T sensor lives in the world, which samples it every physics step.
pub use crate::world::ft;
/// The camera's renderer, at its old path.
pub use camera::raster;
