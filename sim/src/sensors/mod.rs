//! Emulated sensors: each reads the physics, adds its own seeded noise.
//!
//! * [`ft`] — the wrist force/torque sensor.
//! * [`camera`] — pinhole RGB-D cameras: visibility queries, depth and segmentation.
//! * [`raster`] — how a camera frame is rendered: by primitives, with a depth test.
//! * [`ray_hits`] — ray hits on cylinders and boxes in closed form, for the renderer.

pub mod camera;
pub mod ft;
pub mod raster;
mod ray_hits;
