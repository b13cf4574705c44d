//! The scene description: everything physical a scenario file sets up (docs/ARCHITECTURE.md §5).
//!
//! Every type is serde with unknown keys rejected and realistic defaults, so the
//! scenario files of the CLI can hold it verbatim. [`Scene::validate`] checks ranges and
//! names the offending field (`bunch[2].mass_kg`); geometric conflicts (a bunch inside
//! the robot) are checked when the world is built.

use serde::{Deserialize, Serialize};

use vinebench_controller::params::{Checker, ParamError};

use crate::error::SimError;
use crate::operator::ImuNoise;
use crate::sensors::ft::FtNoise;
use crate::world::robot::RobotConfig;

/// A pose: position (m) and fixed-axis roll-pitch-yaw (rad), like URDF origins.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct PoseSpec {
    /// Position, m.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
}

impl PoseSpec {
    /// As an isometry.
    pub fn isometry(&self) -> nalgebra::Isometry3<f64> {
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            nalgebra::UnitQuaternion::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]),
        )
    }
}

/// The overhead trellis: parallel wires along x at a fixed height (the canes that carry
/// the bunches hang from them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Pergola {
    /// Height of the wires above the ground, m (default 1.9: a tendone pergola).
    pub height_m: f64,
    /// y positions of the wires, m.
    pub wires_y_m: Vec<f64>,
    /// Extent of the wires along x, m: from `x_min_m` to `x_max_m`.
    pub x_min_m: f64,
    /// See `x_min_m`.
    pub x_max_m: f64,
    /// Wire radius, m.
    pub wire_radius_m: f64,
    /// Radius of the canes from the wires down to the bunches, m (default 0.006; they
    /// occlude cameras and touch nothing).
    pub cane_radius_m: f64,
}

impl Default for Pergola {
    fn default() -> Self {
        Self {
            height_m: 1.9,
            wires_y_m: vec![-0.6, -0.3, 0.0, 0.3, 0.6],
            x_min_m: -0.5,
            x_max_m: 2.0,
            wire_radius_m: 0.003,
            cane_radius_m: 0.006,
        }
    }
}

/// One grape bunch: a peduncle hanging from `attachment_m` and a cluster of berries
/// below it. The bunch is a dynamic body on a spherical joint at the attachment (it
/// swings when touched); the true cut point is `cut_fraction` down the peduncle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Bunch {
    /// Name for reports and the recording.
    pub name: String,
    /// Where the peduncle hangs from (on a cane), m, in W.
    pub attachment_m: [f64; 3],
    /// Peduncle length, m (default 0.06).
    pub peduncle_length_m: f64,
    /// Peduncle radius, m (default 0.004).
    pub peduncle_radius_m: f64,
    /// Where the cut should be, as a fraction of the peduncle from its top (default 0.35:
    /// clear of the berries for the tool's jaws).
    pub cut_fraction: f64,
    /// Cluster radius at its top (shoulders), m (default 0.06).
    pub cluster_radius_m: f64,
    /// Cluster length below the peduncle, m (default 0.18).
    pub cluster_length_m: f64,
    /// Mass of the whole bunch, kg (default 0.5).
    pub mass_kg: f64,
    /// Number of berries (default 40).
    pub berries: usize,
    /// Berry radius, m (default 0.009).
    pub berry_radius_m: f64,
    /// Linear damping of the swinging bunch, 1/s (default 0.1).
    pub linear_damping: f64,
    /// Angular damping of the swinging bunch, 1/s (default 0.3).
    pub angular_damping: f64,
}

impl Default for Bunch {
    fn default() -> Self {
        Self {
            name: "bunch".into(),
            attachment_m: [0.40, -0.3, 1.62],
            peduncle_length_m: 0.06,
            peduncle_radius_m: 0.004,
            cut_fraction: 0.35,
            cluster_radius_m: 0.06,
            cluster_length_m: 0.18,
            mass_kg: 0.5,
            berries: 40,
            berry_radius_m: 0.009,
            linear_damping: 0.1,
            angular_damping: 0.3,
        }
    }
}

/// A tendril or a thin stem near a bunch: a static thin capsule that cameras see and
/// nothing touches; the wrist detector can take it for a peduncle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Tendril {
    /// Upper end, W, m.
    pub from_m: [f64; 3],
    /// Lower end, W, m.
    pub to_m: [f64; 3],
    /// Radius, m (default 0.002).
    #[serde(default = "tendril_radius")]
    pub radius_m: f64,
}

fn tendril_radius() -> f64 {
    0.002
}

impl Tendril {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.finite("from_m", &self.from_m);
        c.finite("to_m", &self.to_m);
        c.positive("radius_m", self.radius_m);
        c.finish()
    }
}

/// A leaf: a thin rectangle. Static leaves are fixed; compliant ones are dynamic bodies
/// hinged at their stem (the top edge's midpoint) with angular springs, so that the arm
/// brushing them pushes them aside and feels it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Leaf {
    /// Name for reports.
    pub name: String,
    /// Pose of the leaf's centre; its plane is the local x–z plane (normal along y).
    pub pose: PoseSpec,
    /// Width (x) and height (z), m (default 0.15 × 0.15).
    pub size_m: [f64; 2],
    /// Thickness, m (default 0.002).
    pub thickness_m: f64,
    /// Whether it yields (default true).
    pub compliant: bool,
    /// Mass of a compliant leaf, kg (default 0.005).
    pub mass_kg: f64,
    /// Angular stiffness of the stem of a compliant leaf, N·m/rad (default 0.05).
    pub stem_stiffness_nm_rad: f64,
    /// Angular damping of the stem, N·m·s/rad (default 0.005).
    pub stem_damping_nms_rad: f64,
    /// Angular damping of a compliant leaf's body, 1/s (default 2: air drag on a leaf).
    pub angular_damping: f64,
}

impl Default for Leaf {
    fn default() -> Self {
        Self {
            name: "leaf".into(),
            pose: PoseSpec {
                xyz: [0.31, -0.3, 1.55],
                rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            },
            size_m: [0.15, 0.15],
            thickness_m: 0.002,
            compliant: true,
            mass_kg: 0.005,
            stem_stiffness_nm_rad: 0.05,
            stem_damping_nms_rad: 0.005,
            angular_damping: 2.0,
        }
    }
}

/// The container bunches are placed in: an open box on the ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Container {
    /// Centre of its floor, m, in W.
    pub floor_center_m: [f64; 3],
    /// Inner size (x, y, height), m.
    pub inner_size_m: [f64; 3],
    /// Wall thickness, m.
    pub wall_m: f64,
}

impl Default for Container {
    fn default() -> Self {
        Self {
            floor_center_m: [0.2, -0.75, 0.0],
            inner_size_m: [0.4, 0.3, 0.25],
            wall_m: 0.01,
        }
    }
}

/// A pinhole RGB-D camera on a robot frame (optical convention: z forward, x right,
/// y down); part of the robot's profile (`[robot.cameras.wrist]` in a scenario). Defaults: RealSense D435 depth stream (87° × 58°, 0.2–3 m useful range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// The robot frame the camera is (URDF link name).
    pub frame: String,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Vertical field of view, degrees.
    pub vfov_deg: f64,
    /// Nearest depth, m.
    pub min_range_m: f64,
    /// Farthest depth, m.
    pub max_range_m: f64,
    /// Image width for depth/segmentation frames, px.
    pub width_px: usize,
    /// Image height, px.
    pub height_px: usize,
    /// Frames per second rendered for the recording (0: only on perception queries).
    pub rate_hz: f64,
}

impl CameraSpec {
    fn with_frame(frame: &str) -> Self {
        Self {
            frame: frame.into(),
            hfov_deg: 87.0,
            vfov_deg: 58.0,
            min_range_m: 0.2,
            max_range_m: 3.0,
            width_px: 160,
            height_px: 120,
            rate_hz: 2.0,
        }
    }
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self::with_frame("right_wrist_camera")
    }
}

/// The head and wrist cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Cameras {
    /// Head camera.
    pub head: CameraSpec,
    /// Wrist camera of the harvesting arm.
    pub wrist: CameraSpec,
}

impl Default for Cameras {
    fn default() -> Self {
        Self {
            head: CameraSpec::with_frame("head_camera"),
            wrist: CameraSpec::with_frame("right_wrist_camera"),
        }
    }
}

/// Physics stepping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSpec {
    /// Physics step, s (default 0.01). The robot is kinematic, so a step away from
    /// contact only has to carry the tool on its sensor joint, the bunches' swing and
    /// the leaves' springs; every F/T, swing and leaf test holds at 10 ms.
    pub dt_s: f64,
    /// Physics steps per control tick (default 1: Ts = 10 ms).
    pub steps_per_tick: usize,
    /// While the robot or the tool is near something it can touch (within Rapier's
    /// 2 cm prediction distance: their contact pair has manifold points), each step is
    /// split into this many (default 4: 2.5 ms).
    /// A brushed leaf then swings back as it does at 1 ms steps; at 5 ms it was kicked
    /// farther and hid the stem on more seeds. At 10 ms it is no longer felt.
    pub contact_substeps: usize,
    /// Rapier solver iterations (substeps) per step (default 1: the F/T sensor reads
    /// the last substep's joint impulse only, so more would hide contacts from it).
    pub solver_iterations: usize,
    /// Control ticks the world runs, the robot still, before t = 0 (default 5): the
    /// tool settles on its sensor joint (the first steps' joint impulses overshoot by
    /// several newtons) and the bunches on their canes, so the first reading is the
    /// tool's weight.
    pub settle_ticks: usize,
    /// A bunch or leaf sleeps (costs nothing until touched, cut or grasped) once every
    /// point of it has moved slower than this for `sleep_after_s`, m/s (Rapier's rule;
    /// default 1e-4; negative: not by this rule, see `rest_within_m`). Rapier's own
    /// default, 0.05 m/s for 0.5 s, froze a bunch swinging a few degrees in mid-swing.
    pub sleep_below_m_s: f64,
    /// See `sleep_below_m_s` and `rest_within_m`, s (default 1).
    pub sleep_after_s: f64,
    /// A bunch or leaf that touches nothing but the fixed scene also sleeps once every
    /// point of it has stayed within this of where it was for `sleep_after_s`, m
    /// (default 2e-4; negative: not by this rule). Bodies come to rest long before
    /// Rapier's speed rule (`sleep_below_m_s`) passes; a swing leaves its pose within a
    /// period. Both negative: nothing sleeps.
    pub rest_within_m: f64,
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            dt_s: 0.01,
            steps_per_tick: 1,
            contact_substeps: 4,
            solver_iterations: 1,
            settle_ticks: 5,
            sleep_below_m_s: 1e-4,
            sleep_after_s: 1.0,
            rest_within_m: 2e-4,
        }
    }
}

/// Sensor noise of every emulated sensor.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// Wrist F/T sensor.
    pub ft: FtNoise,
    /// Operator IMUs.
    pub imu: ImuNoise,
}

/// A whole vineyard scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// The robot.
    pub robot: RobotConfig,
    /// Pose of the robot base in W.
    pub robot_pose: PoseSpec,
    /// Overhead wires.
    pub pergola: Pergola,
    /// Grape bunches.
    pub bunch: Vec<Bunch>,
    /// Leaves.
    pub leaf: Vec<Leaf>,
    /// Tendrils and thin stems.
    pub tendril: Vec<Tendril>,
    /// The container.
    pub container: Container,
    /// Sensor noise.
    pub sensors: SensorNoise,
    /// Physics stepping.
    pub physics: PhysicsSpec,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            robot: RobotConfig::default(),
            robot_pose: PoseSpec::default(),
            pergola: Pergola::default(),
            bunch: vec![Bunch::default()],
            leaf: Vec::new(),
            tendril: Vec::new(),
            container: Container::default(),
            sensors: SensorNoise::default(),
            physics: PhysicsSpec::default(),
        }
    }
}

impl Scene {
    /// Range checks of every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), SimError> {
        let mut c = Checker::new();
        c.finite("robot_pose.xyz", &self.robot_pose.xyz);
        c.finite("robot_pose.rpy", &self.robot_pose.rpy);
        c.nested("robot", self.robot.validate());
        c.nested("pergola", self.pergola.validate());
        for (i, b) in self.bunch.iter().enumerate() {
            c.nested(&format!("bunch[{i}]"), b.validate());
        }
        for (i, l) in self.leaf.iter().enumerate() {
            c.nested(&format!("leaf[{i}]"), l.validate());
        }
        for (i, t) in self.tendril.iter().enumerate() {
            c.nested(&format!("tendril[{i}]"), t.validate());
        }
        c.nested("container", self.container.validate());
        c.nested("physics", self.physics.validate());
        c.nested("sensors", self.sensors.validate());
        c.finish().map_err(SimError::Param)
    }

    /// The time of control tick `tick`, s ([`tick_time_s`]).
    pub fn time_of_tick_s(&self, tick: u64) -> f64 {
        tick_time_s(tick, self.tick_s())
    }

    /// The control period Ts = dt · steps per tick, s.
    pub fn tick_s(&self) -> f64 {
        self.physics.dt_s * self.physics.steps_per_tick as f64
    }
}

/// The time of tick `tick` for a control period `tick_s`, s: `tick / f` when the tick
/// rate f = 1/Ts is a whole number of hertz, so that tick 2 940 at 100 Hz is the double
/// nearest 29.4 (it prints as 29.4), else `tick · Ts`. Never a running sum of periods,
/// whose rounding errors add up (29.400000000001796).
pub fn tick_time_s(tick: u64, tick_s: f64) -> f64 {
    let rate_hz = 1.0 / tick_s;
    if (rate_hz - rate_hz.round()).abs() <= 1e-9 * rate_hz {
        tick as f64 / rate_hz.round()
    } else {
        tick as f64 * tick_s
    }
}

impl Pergola {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("height_m", self.height_m);
        c.positive("wire_radius_m", self.wire_radius_m);
        c.positive("cane_radius_m", self.cane_radius_m);
        c.finite("wires_y_m", &self.wires_y_m);
        if self.x_min_m.partial_cmp(&self.x_max_m) != Some(std::cmp::Ordering::Less) {
            c.fail(
                "x_max_m",
                format!("{} must be above x_min_m = {}", self.x_max_m, self.x_min_m),
            );
        }
        c.finish()
    }
}

impl Bunch {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.finite("attachment_m", &self.attachment_m);
        c.positive("peduncle_length_m", self.peduncle_length_m);
        c.positive("peduncle_radius_m", self.peduncle_radius_m);
        c.positive("cluster_radius_m", self.cluster_radius_m);
        c.positive("cluster_length_m", self.cluster_length_m);
        c.positive("mass_kg", self.mass_kg);
        c.positive("berry_radius_m", self.berry_radius_m);
        c.non_negative("linear_damping", self.linear_damping);
        c.non_negative("angular_damping", self.angular_damping);
        if !(self.cut_fraction > 0.0 && self.cut_fraction < 1.0) {
            c.fail(
                "cut_fraction",
                format!("{} must lie strictly between 0 and 1", self.cut_fraction),
            );
        }
        if self.berries == 0 || self.berries > 500 {
            c.fail(
                "berries",
                format!("{} must be between 1 and 500", self.berries),
            );
        }
        if self.attachment_m[2] <= self.peduncle_length_m + self.cluster_length_m {
            c.fail("attachment_m", "the bunch would reach the ground");
        }
        c.finish()
    }
}

impl Leaf {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.finite("pose.xyz", &self.pose.xyz);
        c.finite("pose.rpy", &self.pose.rpy);
        c.positive("size_m[0]", self.size_m[0]);
        c.positive("size_m[1]", self.size_m[1]);
        c.positive("thickness_m", self.thickness_m);
        c.positive("mass_kg", self.mass_kg);
        c.non_negative("stem_stiffness_nm_rad", self.stem_stiffness_nm_rad);
        c.non_negative("stem_damping_nms_rad", self.stem_damping_nms_rad);
        c.non_negative("angular_damping", self.angular_damping);
        c.finish()
    }
}

impl Container {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.finite("floor_center_m", &self.floor_center_m);
        c.positive_all("inner_size_m", &self.inner_size_m);
        c.positive("wall_m", self.wall_m);
        c.finish()
    }
}

impl CameraSpec {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        for (key, fov) in [("hfov_deg", self.hfov_deg), ("vfov_deg", self.vfov_deg)] {
            if !(fov > 1.0 && fov < 170.0) {
                c.fail(key, format!("{fov} must be between 1 and 170"));
            }
        }
        c.positive("min_range_m", self.min_range_m);
        if self.max_range_m.partial_cmp(&self.min_range_m) != Some(std::cmp::Ordering::Greater) {
            c.fail(
                "max_range_m",
                format!("{} must exceed min_range_m", self.max_range_m),
            );
        }
        if self.width_px == 0 || self.height_px == 0 || self.width_px * self.height_px > 4_000_000 {
            c.fail("width_px", "image size must be between 1 px and 4 Mpx");
        }
        c.non_negative("rate_hz", self.rate_hz);
        c.finish()
    }
}

impl PhysicsSpec {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        c.positive("dt_s", self.dt_s);
        c.at_least("steps_per_tick", self.steps_per_tick as u64, 1);
        c.at_least("contact_substeps", self.contact_substeps as u64, 1);
        c.at_least("solver_iterations", self.solver_iterations as u64, 1);
        c.at_least("settle_ticks", self.settle_ticks as u64, 1);
        c.finite("sleep_below_m_s", &[self.sleep_below_m_s]);
        c.finite("rest_within_m", &[self.rest_within_m]);
        c.positive("sleep_after_s", self.sleep_after_s);
        c.finish()
    }
}

impl SensorNoise {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let mut c = Checker::new();
        let ft = &self.ft;
        c.non_negative("ft.force_noise_n", ft.force_noise_n);
        c.non_negative("ft.torque_noise_nm", ft.torque_noise_nm);
        c.finite("ft.force_bias_n", &ft.force_bias_n);
        c.finite("ft.torque_bias_nm", &ft.torque_bias_nm);
        c.finite("ft.cutoff_hz", &[ft.cutoff_hz]);
        let imu = &self.imu;
        for (name, v) in [
            ("gyro_noise_rad_s", imu.gyro_noise_rad_s),
            ("gyro_bias_rad_s", imu.gyro_bias_rad_s),
            ("gyro_bias_walk_rad_s", imu.gyro_bias_walk_rad_s),
            ("accel_noise_m_s2", imu.accel_noise_m_s2),
            ("accel_bias_m_s2", imu.accel_bias_m_s2),
            ("accel_scale_error", imu.accel_scale_error),
            ("mag_noise_ut", imu.mag_noise_ut),
            ("mag_hard_iron_ut", imu.mag_hard_iron_ut),
        ] {
            c.non_negative(&format!("imu.{name}"), v);
        }
        c.finite("imu.magnetic_field_ut", &imu.magnetic_field_ut);
        c.finish()
    }
}
