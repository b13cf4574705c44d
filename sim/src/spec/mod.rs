//! The plant's configuration: everything a scenario file deserialises into for the
//! plant — the scene (pergola, bunches, leaves, tendrils, container, cameras, physics),
//! the robot profile and the sensors' noise — as plain serde data with range checks.
//! It imports no runtime module of the plant; the world, the sensors and the operator
//! model import it and apply it.
//!
//! * [`scene`] — the scene description and its validation.
//! * [`robot`] — the robot profile (URDF, chains, tool, cameras, force limit).
//! * [`operator`] — how the synthetic operator's hand pulls the tool.
//! * [`sensors`] — noise of the wrist F/T sensor and the operator's IMUs.

pub mod operator;
pub mod robot;
pub mod scene;
pub mod sensors;

pub use operator::HandParams;
pub use robot::{HarvestAxes, HeadChain, RobotConfig, ToolRegions};
pub use scene::{
    tick_time_s, Bunch, Container, Leaf, Pergola, PhysicsSpec, PoseSpec, Scene, SensorNoise,
    Tendril, GRAVITY,
};
pub use sensors::{CameraSpec, Cameras, FtNoise, ImuNoise};
