//! The robot profile: which URDF, which chains are commanded, where the tool, its
//! sensor and the cameras are, how the tool harvests (`assets/robots/<name>.toml`, or a
//! scenario's `[robot]` table). Plain data with its range checks and the on-board models
//! it describes; the Rapier robot built from it is `world::robot`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use vinebench_controller::model::{parse_urdf_with_frames, ChainSpec, FrameSpec, RobotModel};
use vinebench_controller::ControllerError;

use super::sensors::Cameras;

/// A robot description (a profile, `assets/robots/<name>.toml`): which URDF, which
/// chain is commanded, where the tool, its sensor and the cameras are, how the tool
/// harvests. A scenario names a profile and may override any of its keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// The profile's name (for reports).
    pub name: String,
    /// What the robot is.
    pub description: String,
    /// The URDF file: a path (relative to the file that gives it), a `package://` URI
    /// found on the package path, or `bundled:robot/vinebench_dual_arm.urdf` (ours,
    /// embedded in the binary).
    pub urdf: PathBuf,
    /// Extra folders for `package://` URIs (searched before `ROS_PACKAGE_PATH` and
    /// `VINEBENCH_EXAMPLE_ROBOT_DATA`).
    pub package_path: Vec<PathBuf>,
    /// Frames added to the URDF (massless links on fixed joints): what the URDF lacks,
    /// such as a wrist camera mounted on a third-party hand.
    pub frames: Vec<FrameSpec>,
    /// Links whose collision shapes are planning envelopes, not the robot's surface
    /// (TIAGo's `hand_right_safety_box` encloses the whole hand): they touch nothing.
    pub envelope_links: Vec<String>,
    /// The commanded chain (joint order of q and q̇); its tip is the TCP, frame E.
    pub chain: ChainSpec,
    /// Root of the tool's subtree (the whole hand with its fingers), simulated as one
    /// dynamic body on the F/T sensor with the subtree's summed mass and inertia. Its
    /// joints are frozen at their initial positions. None: no tool.
    pub tool_root_link: Option<String>,
    /// The F/T sensor frame: the fixed joint holding the tool is anchored there.
    pub ft_sensor_frame: String,
    /// The robot controller's own force limit (a cobot's power-and-force limiting and
    /// collision reaction, ISO/TS 15066), N: once something outside pushes the tool
    /// harder than this, the arm ignores its command and backs the tool's centre of
    /// mass off along the push at `force_limit_retreat_m_s` until the push is below half
    /// the limit. The arm is kinematic, so without it a command into a rigid wire or a
    /// pinned bunch meets no give and the contact reaches kilonewtons. Default 150
    /// (UR's default force limit); 0: none.
    pub force_limit_n: f64,
    /// Speed of the force limit's retreat, m/s (default 0.02).
    pub force_limit_retreat_m_s: f64,
    /// Jaw and blade regions of the harvesting tool around the TCP.
    pub tool_regions: ToolRegions,
    /// How the tool meets a bunch, in the TCP frame.
    pub harvest: HarvestAxes,
    /// The head and wrist RGB-D cameras.
    pub cameras: Cameras,
    /// The head: a second commanded chain that turns the head camera. A profile
    /// without a `[head]` table has none: the head stays where `initial_positions`
    /// puts it.
    #[serde(default)]
    pub head: HeadChain,
    /// Initial positions of any movable joints by name, rad or m (others start at 0,
    /// clamped into range). Joints outside the commanded chains keep theirs for the
    /// whole run: they are frozen (a mimic joint where its leader's position puts it).
    pub initial_positions: BTreeMap<String, f64>,
}

/// vinebench's own robot (`assets/robot/vinebench_dual_arm.urdf`, bundled in the
/// binary), as its profile `assets/robots/vinebench_dual_arm.toml` describes it.
impl Default for RobotConfig {
    fn default() -> Self {
        Self::vinebench(crate::bundled::path(crate::bundled::DEFAULT_URDF))
    }
}

impl RobotConfig {
    /// vinebench's dual-arm robot with the paper's right-arm chain and harvesting tool.
    pub fn vinebench(urdf: PathBuf) -> Self {
        Self {
            name: "vinebench_dual_arm".into(),
            description: String::new(),
            urdf,
            package_path: Vec::new(),
            frames: Vec::new(),
            envelope_links: Vec::new(),
            chain: ChainSpec::vinebench_right_arm(),
            tool_root_link: Some("right_tool_link".into()),
            ft_sensor_frame: "right_ft_sensor".into(),
            force_limit_n: 150.0,
            force_limit_retreat_m_s: 0.02,
            tool_regions: ToolRegions::default(),
            harvest: HarvestAxes::default(),
            cameras: Cameras::default(),
            head: HeadChain {
                base_link: "torso_yaw_link".into(),
                joints: vec!["head_pan_joint".into(), "head_tilt_joint".into()],
            },
            initial_positions: BTreeMap::new(),
        }
    }

    /// The on-board model of the head chain (from its mount to the head camera's
    /// optical frame), when the robot has one.
    pub fn head_model(&self) -> Option<Result<RobotModel, ControllerError>> {
        let spec = self.head.chain(&self.cameras.head.frame)?;
        Some(
            self.urdf()
                .and_then(|robot| self.chain_model(&robot, &spec)),
        )
    }

    /// The on-board models of the commanded chain and, when the robot has one, of the
    /// head chain (with its own error), from one reading of the URDF.
    pub fn models(
        &self,
    ) -> Result<(RobotModel, Option<Result<RobotModel, ControllerError>>), ControllerError> {
        let robot = self.urdf()?;
        let arm = self.chain_model(&robot, &self.chain)?;
        let head = self
            .head
            .chain(&self.cameras.head.frame)
            .map(|spec| self.chain_model(&robot, &spec));
        Ok((arm, head))
    }

    /// The on-board model of the commanded chain: the URDF with the added frames.
    pub fn model(&self) -> Result<RobotModel, ControllerError> {
        self.chain_model(&self.urdf()?, &self.chain)
    }

    /// The robot's URDF with the profile's added frames.
    fn urdf(&self) -> Result<urdf_rs::Robot, ControllerError> {
        let text = crate::bundled::read_to_string(&self.urdf).map_err(|source| {
            ControllerError::UrdfRead {
                path: self.urdf.clone(),
                source,
            }
        })?;
        parse_urdf_with_frames(&text, &self.urdf, &self.frames)
    }

    /// The on-board model of the chain `spec` cut from `robot`.
    fn chain_model(
        &self,
        robot: &urdf_rs::Robot,
        spec: &ChainSpec,
    ) -> Result<RobotModel, ControllerError> {
        RobotModel::from_urdf(robot, self.urdf.clone(), spec)
    }

    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.non_negative("force_limit_n", self.force_limit_n);
        if self.force_limit_n > 0.0 {
            // A limit that does not back off would hold the arm still for good.
            c.positive("force_limit_retreat_m_s", self.force_limit_retreat_m_s);
        }
        c.nested("tool_regions", self.tool_regions.validate());
        c.nested("harvest", self.harvest.validate());
        c.nested("cameras.head", self.cameras.head.validate());
        c.nested("cameras.wrist", self.cameras.wrist.validate());
        for (name, q) in &self.initial_positions {
            c.finite(&format!("initial_positions.{name}"), &[*q]);
        }
        for name in &self.head.joints {
            if self.chain.joints.contains(name) {
                c.fail(
                    "head.joints",
                    format!("`{name}` is a joint of the arm chain too"),
                );
            }
        }
        if !self.head.joints.is_empty() && self.head.base_link.is_empty() {
            c.fail(
                "head.base_link",
                "the head chain needs the link it hangs on",
            );
        }
        c.finish()
    }
}

/// The head chain of a robot profile: from the link its first joint hangs on to the
/// head camera.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HeadChain {
    /// The link the head's first joint hangs on: a link of the arm chain (the torso)
    /// or one fixed to it. The head model is expressed there.
    pub base_link: String,
    /// The head's joints (pan, tilt), from the base link to the head camera. Empty: no
    /// head chain (a scenario disables it with `[robot.head] joints = []`).
    pub joints: Vec<String>,
}

impl HeadChain {
    /// The head's chain spec, ending at the head camera's frame (none without joints).
    pub fn chain(&self, camera_frame: &str) -> Option<ChainSpec> {
        (!self.joints.is_empty()).then(|| ChainSpec {
            base_link: self.base_link.clone(),
            tip_link: camera_frame.to_string(),
            joints: self.joints.clone(),
        })
    }
}

/// How the tool meets a bunch, as two axes of the TCP frame E. Harvesting, the
/// approach axis points along the robot's working direction (B's +x, level) and the up
/// axis up (B's +z): this fixes the harvesting orientation of E in B.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct HarvestAxes {
    /// The TCP axis that points into the bunch along the approach, in E (default z).
    pub approach_axis: [f64; 3],
    /// The TCP axis that points up along the stem while harvesting, in E (default y:
    /// the blades sit above the jaws along it); orthogonal to the approach axis.
    pub up_axis: [f64; 3],
}

impl Default for HarvestAxes {
    fn default() -> Self {
        Self {
            approach_axis: [0.0, 0.0, 1.0],
            up_axis: [0.0, 1.0, 0.0],
        }
    }
}

impl HarvestAxes {
    /// Range checks: unit-length-able, orthogonal axes. The error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.finite("approach_axis", &self.approach_axis);
        c.finite("up_axis", &self.up_axis);
        let (a, u) = (
            Vector3::from(self.approach_axis),
            Vector3::from(self.up_axis),
        );
        if a.norm() < 1e-9 {
            c.fail("approach_axis", "must not be zero");
        } else if u.norm() < 1e-9 {
            c.fail("up_axis", "must not be zero");
        } else if a.normalize().dot(&u.normalize()).abs() > 1e-6 {
            c.fail("up_axis", "must be orthogonal to approach_axis");
        }
        c.finish()
    }

    /// The harvesting orientation of E in B: the approach axis along B's +x, the up
    /// axis along B's +z.
    pub fn orientation_in_base(&self) -> UnitQuaternion<f64> {
        let a = Vector3::from(self.approach_axis).normalize();
        let u = Vector3::from(self.up_axis);
        let u = (u - a * a.dot(&u)).normalize();
        let in_tcp = Matrix3::from_columns(&[a, u, a.cross(&u)]);
        let in_base: Matrix3<f64> =
            Matrix3::from_columns(&[Vector3::x(), Vector3::z(), -Vector3::y()]);
        // Both bases are orthonormal and right-handed: the product is a rotation.
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            in_base * in_tcp.transpose(),
        ))
    }
}

/// Jaw and blade regions of the harvesting tool, as half-extents of boxes centred on
/// the TCP in the TCP frame (z: approach axis). A peduncle whose segment crosses a box
/// is in it: the gripper holds it, the scissors cut it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ToolRegions {
    /// Gripper jaws, half-extents (x, y, z), m (default 0.015, 0.015, 0.02).
    pub grasp_half_m: [f64; 3],
    /// Centre of the jaws' region in the TCP frame, m (default at the TCP).
    pub grasp_center_m: [f64; 3],
    /// Scissor blades, half-extents (x, y, z), m (default 0.015, 0.004, 0.02: a thin
    /// slab across the stem).
    pub blade_half_m: [f64; 3],
    /// Centre of the blades' region in the TCP frame, m (default 0.006 m up the stem
    /// from the jaws, along the TCP's +y, which is up in the harvesting orientation:
    /// the cut is made above the grip, so the jaws keep the bunch; a stem that ends
    /// below the blades is grasped but not cut).
    pub blade_center_m: [f64; 3],
}

impl Default for ToolRegions {
    fn default() -> Self {
        Self {
            grasp_half_m: [0.015, 0.015, 0.02],
            grasp_center_m: [0.0, 0.0, 0.0],
            blade_half_m: [0.015, 0.004, 0.02],
            blade_center_m: [0.0, 0.006, 0.0],
        }
    }
}

impl ToolRegions {
    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), vinebench_controller::params::ParamError> {
        let mut c = vinebench_controller::params::Checker::new();
        c.positive_all("grasp_half_m", &self.grasp_half_m);
        c.positive_all("blade_half_m", &self.blade_half_m);
        c.finite("grasp_center_m", &self.grasp_center_m);
        c.finite("blade_center_m", &self.blade_center_m);
        c.finish()
    }
}
