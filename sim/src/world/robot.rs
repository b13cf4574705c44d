//! The robot in Rapier: one kinematic body per link of the prepared URDF, posed every
//! physics step from joint positions this module integrates from the joint-velocity
//! command ([`LinkTree`]), with the tool as a dynamic body held to the wrist by a fixed
//! impulse joint (the F/T sensor).
//!
//! Rapier ignores URDF velocity and effort limits; the actuation enforces position and
//! velocity limits itself, per physics step. Encoders read the integrated joint
//! positions (f64) and the velocities applied in the last step.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::{DVector, Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};
use serde::{Deserialize, Serialize};
use vinebench_controller::model::{parse_urdf_with_frames, ChainSpec, FrameSpec, RobotModel};
use vinebench_controller::ControllerError;

use super::cylinder;
use super::link_tree::LinkTree;
use super::urdf_prep::{self, LinkMap};
use crate::adapter::{from_pose, to_pose, to_vec};
use crate::error::SimError;
use crate::scene::Cameras;
use crate::sensors::ft::FtSensor;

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
    /// whole run: they are frozen.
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

/// Collision group of the robot's links.
pub const GROUP_ROBOT: Group = Group::GROUP_1;
/// Collision group of the tool.
pub const GROUP_TOOL: Group = Group::GROUP_2;

/// The dynamic tool and the joint that weighs it.
#[derive(Debug, Clone)]
pub struct ToolBody {
    /// The tool's rigid body.
    pub body: RigidBodyHandle,
    /// The fixed impulse joint from the wrist (body 1) to the tool (body 2), anchored at
    /// the F/T sensor frame on both sides.
    pub joint: ImpulseJointHandle,
    /// Tool mass, kg.
    pub mass_kg: f64,
    /// Tool centre of mass in the sensor frame, m.
    pub com_in_sensor: Vector3<f64>,
}

/// The robot inside a [`PhysicsWorld`]: one kinematic body per (fused) link, posed
/// from the joint positions the actuation integrates, and the dynamic tool.
#[derive(Debug, Clone)]
pub struct SimRobot {
    tree: LinkTree,
    /// The body of each link of `tree`, in its order.
    tree_bodies: Vec<RigidBodyHandle>,
    link_bodies: HashMap<String, RigidBodyHandle>,
    /// The root link's pose in W.
    x_w_root: Isometry3<f64>,
    /// Joint positions and velocities, one per movable joint of `tree`.
    q: Vec<f64>,
    qdot: Vec<f64>,
    /// Scratch: every link's pose in W.
    poses: Vec<Isometry3<f64>>,
    chain: Vec<usize>,
    /// Index in the tree's joints of each head joint, in the head chain's order.
    head: Vec<usize>,
    link_map: LinkMap,
    tool: Option<ToolBody>,
    /// The original links and frames of the tool's subtree.
    tool_members: Vec<String>,
    sensor_in_link: Isometry3<f64>,
    /// The sensor link's index in `tree` (and `tree_bodies`).
    sensor_index: usize,
    /// `RobotConfig::force_limit_n` and `force_limit_retreat_m_s`.
    force_limit_n: f64,
    force_limit_retreat_m_s: f64,
    /// The push the arm backs off from, W, N (None: it follows its command).
    retreating_from: Option<Vector3<f64>>,
    /// Physics steps the force limit overrode the command (for reports and tests).
    force_limited_steps: u64,
    command: Vec<f64>,
    head_command: Vec<f64>,
}

fn urdf_error(path: &Path, problem: String) -> SimError {
    SimError::Urdf {
        path: path.into(),
        problem,
    }
}

impl SimRobot {
    /// Loads the robot into `world` with its base at `base_pose` (W).
    pub fn build(
        world: &mut PhysicsWorld,
        config: &RobotConfig,
        base_pose: &Isometry3<f64>,
    ) -> Result<Self, SimError> {
        let path = &config.urdf;
        let initial = |name: &str| config.initial_positions.get(name).copied().unwrap_or(0.0);
        let prepared = prepare_urdf(config, initial)?;
        let tree = LinkTree::new(&prepared.robot).map_err(|e| urdf_error(path, e))?;
        if tree.joints.is_empty() {
            return Err(urdf_error(path, "the URDF has no movable joint".into()));
        }
        let link_bodies = insert_link_bodies(world, &prepared.text, path, &tree)?;
        let chain = joint_indices(config, &tree, &config.chain.joints, "chain")?;
        let head = joint_indices(config, &tree, &config.head.joints, "head")?;
        let (sensor_link, sensor_in_link) = prepared
            .link_map
            .get(&config.ft_sensor_frame)
            .cloned()
            .ok_or_else(|| {
                urdf_error(
                    path,
                    format!(
                        "F/T sensor frame `{}` is not a link of the URDF",
                        config.ft_sensor_frame
                    ),
                )
            })?;
        let q = tree
            .joints
            .iter()
            .map(|j| initial(&j.name).clamp(j.limits.position_min, j.limits.position_max))
            .collect();
        let sensor_index = tree
            .links
            .iter()
            .position(|l| *l == sensor_link)
            .ok_or_else(|| {
                urdf_error(
                    path,
                    format!("F/T sensor link `{sensor_link}` is fused away"),
                )
            })?;
        let mut robot = Self {
            tree_bodies: tree.links.iter().map(|l| link_bodies[l]).collect(),
            qdot: vec![0.0; tree.joints.len()],
            q,
            tree,
            x_w_root: *base_pose,
            poses: Vec::new(),
            command: vec![0.0; chain.len()],
            chain,
            head_command: vec![0.0; head.len()],
            head,
            link_bodies,
            link_map: prepared.link_map.clone(),
            tool: None,
            tool_members: Vec::new(),
            sensor_in_link,
            sensor_index,
            force_limit_n: config.force_limit_n,
            force_limit_retreat_m_s: config.force_limit_retreat_m_s,
            retreating_from: None,
            force_limited_steps: 0,
        };
        robot.pose_links(world, Placement::Teleport);
        if let Some(detached) = prepared.detached.first() {
            robot.tool = Some(robot.attach_tool(world, detached, path)?);
            robot.tool_members = detached.members.clone();
        }
        robot.separate_tool_from_links(world);
        Ok(robot)
    }

    /// The tool hangs on the sensor alone: it must never touch the (kinematic) links
    /// around it, or the sensor would weigh those contacts.
    fn separate_tool_from_links(&self, world: &mut PhysicsWorld) {
        let tool = self.tool.as_ref().map(|t| t.body);
        let links: Vec<RigidBodyHandle> = self.link_bodies.values().copied().collect();
        let others = Group::ALL - (GROUP_ROBOT | GROUP_TOOL);
        for (_, collider) in world.colliders.iter_mut() {
            let Some(parent) = collider.parent() else {
                continue;
            };
            let member = if Some(parent) == tool {
                GROUP_TOOL
            } else if links.contains(&parent) {
                GROUP_ROBOT
            } else {
                continue;
            };
            collider.set_collision_groups(InteractionGroups::new(
                member,
                others,
                InteractionTestMode::And,
            ));
        }
    }

    /// Poses every link body from the joint positions: moved there during the next
    /// physics step (the engine derives the links' velocities from the motion, so
    /// contacts see them move), or placed there at once.
    fn pose_links(&mut self, world: &mut PhysicsWorld, placement: Placement) {
        self.tree
            .poses_into(&self.x_w_root, &self.q, &mut self.poses);
        for (&body, pose) in self.tree_bodies.iter().zip(&self.poses) {
            let pose = to_pose(pose);
            // A link that stays put is not touched: `get_mut` flags a body as changed,
            // and Rapier then processes it at the next step (the idle arm, the head).
            let unchanged = world.bodies.get(body).is_none_or(|rb| {
                !rb.is_kinematic() || (*rb.position() == pose && *rb.next_position() == pose)
            });
            if placement == Placement::NextStep && unchanged {
                continue;
            }
            let Some(rb) = world.bodies.get_mut(body) else {
                continue;
            };
            match placement {
                Placement::NextStep => rb.set_next_kinematic_position(pose),
                Placement::Teleport => rb.set_position(pose, true),
            }
        }
    }

    fn attach_tool(
        &self,
        world: &mut PhysicsWorld,
        detached: &urdf_prep::DetachedLink,
        path: &Path,
    ) -> Result<ToolBody, SimError> {
        let flange = *self.link_bodies.get(&detached.parent).ok_or_else(|| {
            urdf_error(
                path,
                format!("tool parent link `{}` has no body", detached.parent),
            )
        })?;
        let flange_pose = from_pose(world.bodies[flange].position());
        let tool_pose = flange_pose * detached.offset;
        let inertial = &detached.link.inertial;
        let mass_kg = inertial.mass.value;
        if !(mass_kg.is_finite() && mass_kg > 0.0) {
            return Err(urdf_error(
                path,
                format!("tool link `{}` needs a positive mass", detached.link.name),
            ));
        }
        let com_in_tool = Vector3::from(inertial.origin.xyz.0);
        let i = &inertial.inertia;
        let inertia = nalgebra::Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let eig = inertia.symmetric_eigen();
        let principal = eig.eigenvalues.map(|v| v.max(1e-6));
        // The eigenvectors may form a reflection; flipping one axis makes them a
        // rotation (nalgebra's `from_matrix` iterates forever on a reflection).
        let mut axes = eig.eigenvectors;
        if axes.determinant() < 0.0 {
            axes.set_column(2, &(-axes.column(2)));
        }
        let frame = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(axes),
        );
        let com_rot = nalgebra::UnitQuaternion::from_euler_angles(
            inertial.origin.rpy.0[0],
            inertial.origin.rpy.0[1],
            inertial.origin.rpy.0[2],
        ) * frame;
        let mass_props = MassProperties::with_principal_inertia_frame(
            to_vec(&com_in_tool),
            mass_kg as Real,
            to_vec(&principal),
            crate::adapter::to_rot(&com_rot),
        );
        let body = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(to_pose(&tool_pose))
                .additional_mass_properties(mass_props)
                .can_sleep(false)
                .ccd_enabled(true),
        );
        for collider in tool_colliders(&detached.link, path)? {
            world
                .colliders
                .insert_with_parent(collider, body, &mut world.bodies);
        }
        // The sensor frame, seen from both bodies.
        let sensor_in_flange = self.sensor_in_link;
        let sensor_in_tool = detached.offset.inverse() * sensor_in_flange;
        let joint = FixedJointBuilder::new()
            .local_frame1(to_pose(&sensor_in_flange))
            .local_frame2(to_pose(&sensor_in_tool))
            .build();
        let joint = world.impulse_joints.insert(flange, body, joint, true);
        let com_in_sensor = sensor_in_tool.inverse() * nalgebra::Point3::from(com_in_tool);
        Ok(ToolBody {
            body,
            joint,
            mass_kg,
            com_in_sensor: com_in_sensor.coords,
        })
    }

    /// Joint-velocity command for the chain (q̇ in the chain's order), held until the next
    /// call. Non-finite entries are treated as 0.
    pub fn set_command(&mut self, qdot: &DVector<f64>) {
        for (c, v) in self.command.iter_mut().zip(qdot.iter()) {
            *c = if v.is_finite() { *v } else { 0.0 };
        }
    }

    /// Joint-velocity command for the head chain, held like the arm's.
    pub fn set_head_command(&mut self, qdot: &DVector<f64>) {
        for (c, v) in self.head_command.iter_mut().zip(qdot.iter()) {
            *c = if v.is_finite() { *v } else { 0.0 };
        }
    }

    /// The command a joint of the tree gets this step: its chain's, else 0.
    fn wanted(&self, k: usize) -> f64 {
        let of = |indices: &[usize], command: &[f64]| {
            indices.iter().position(|&c| c == k).map(|i| command[i])
        };
        of(&self.chain, &self.command)
            .or_else(|| of(&self.head, &self.head_command))
            .unwrap_or(0.0)
    }

    /// Integrates this physics step's joint motion and poses the links for it: the
    /// command (or the force limit's retreat) clamped by the velocity limits and by what
    /// keeps each joint inside its range after `dt`.
    pub fn actuate(&mut self, world: &mut PhysicsWorld, dt: f64) {
        let retreat = self.force_limit_retreat(world);
        for k in 0..self.tree.joints.len() {
            let retreating = retreat
                .as_ref()
                .and_then(|qdot| Some(qdot[self.chain.iter().position(|&c| c == k)?]));
            let wanted = retreating.unwrap_or_else(|| self.wanted(k));
            let l = &self.tree.joints[k].limits;
            let q = self.q[k];
            let allowed = wanted
                .clamp(-l.velocity_max, l.velocity_max)
                .clamp((l.position_min - q) / dt, (l.position_max - q) / dt);
            self.qdot[k] = allowed;
            self.q[k] = (q + allowed * dt).clamp(l.position_min, l.position_max);
        }
        self.pose_links(world, Placement::NextStep);
    }

    /// The push from outside on `tool`, W, N: the F/T joint's last impulses less the
    /// tool's weight.
    fn push_on_tool(&self, world: &PhysicsWorld, tool: &ToolBody) -> Option<Vector3<f64>> {
        let x_ws = self.sensor_pose(world)?;
        let on_wrist = x_ws.rotation * FtSensor::raw(world, tool).linear();
        Some(on_wrist + Vector3::z() * (crate::operator::GRAVITY * tool.mass_kg))
    }

    /// The chain's joint velocities that back the tool off along the push while the
    /// force limit is engaged (it engages over the limit and lets go under half of it).
    fn force_limit_retreat(&mut self, world: &PhysicsWorld) -> Option<Vec<f64>> {
        let tool = self.tool.as_ref().filter(|_| self.force_limit_n > 0.0)?;
        // (A solver that blew up gives no direction to back off along.)
        let push = self
            .push_on_tool(world, tool)
            .filter(|p| p.iter().all(|x| x.is_finite()))?;
        let com_in_sensor = tool.com_in_sensor;
        let engage = push.norm() > self.force_limit_n;
        let hold = self.retreating_from.is_some() && push.norm() > 0.5 * self.force_limit_n;
        if !(engage || hold) {
            self.retreating_from = None;
            return None;
        }
        // While the push fades, keep backing off the way it pointed when it was strong.
        let direction = match self.retreating_from {
            Some(from) if !engage => from,
            _ => push,
        };
        self.retreating_from = Some(direction);
        self.force_limited_steps += 1;
        let velocity = direction.normalize() * self.force_limit_retreat_m_s;
        Some(self.joint_velocities_moving(&com_in_sensor, &velocity))
    }

    /// Chain joint velocities that move the point `point_in_sensor` (the tool's centre
    /// of mass) at `velocity` (W): damped least squares on the finite-difference
    /// Jacobian of the link tree, solved again without the joints at a limit it would
    /// drive further out (their clamp would otherwise bend the retreat's direction).
    fn joint_velocities_moving(
        &self,
        point_in_sensor: &Vector3<f64>,
        velocity: &Vector3<f64>,
    ) -> Vec<f64> {
        const STEP_RAD: f64 = 1e-6;
        // Caps joint speeds near a singularity at about v / DAMPING.
        const DAMPING: f64 = 0.02;
        let com = Point3::from(*point_in_sensor);
        let mut poses = Vec::new();
        let mut com_at = |q: &[f64]| {
            self.tree.poses_into(&self.x_w_root, q, &mut poses);
            (poses[self.sensor_index] * self.sensor_in_link * com).coords
        };
        let here = com_at(&self.q);
        let mut jacobian = nalgebra::Matrix3xX::zeros(self.chain.len());
        let mut q = self.q.clone();
        for (i, &k) in self.chain.iter().enumerate() {
            q[k] += STEP_RAD;
            jacobian.set_column(i, &((com_at(&q) - here) / STEP_RAD));
            q[k] = self.q[k];
        }
        let solve = |jacobian: &nalgebra::Matrix3xX<f64>| {
            let jjt = jacobian * jacobian.transpose() + Matrix3::identity() * DAMPING * DAMPING;
            jjt.try_inverse().map_or_else(
                || DVector::zeros(self.chain.len()),
                |inverse| jacobian.transpose() * (inverse * velocity),
            )
        };
        let mut qdot = solve(&jacobian);
        let mut blocked = false;
        for (i, &k) in self.chain.iter().enumerate() {
            let l = &self.tree.joints[k].limits;
            let q = self.q[k];
            if (q <= l.position_min && qdot[i] < 0.0) || (q >= l.position_max && qdot[i] > 0.0) {
                jacobian.column_mut(i).fill(0.0);
                blocked = true;
            }
        }
        if blocked {
            qdot = solve(&jacobian);
        }
        qdot.iter().copied().collect()
    }

    /// Physics steps in which the force limit overrode the command.
    pub fn force_limited_steps(&self) -> u64 {
        self.force_limited_steps
    }

    /// Encoders: positions and velocities of the chain joints.
    pub fn joint_state(&self) -> (DVector<f64>, DVector<f64>) {
        let pick =
            |v: &[f64]| DVector::from_iterator(self.chain.len(), self.chain.iter().map(|&k| v[k]));
        (pick(&self.q), pick(&self.qdot))
    }

    /// Encoders of the head chain (empty without one).
    pub fn head_state(&self) -> DVector<f64> {
        DVector::from_iterator(self.head.len(), self.head.iter().map(|&k| self.q[k]))
    }

    /// Position of any movable joint by name.
    pub fn joint_position(&self, name: &str) -> Option<f64> {
        let k = self.tree.joints.iter().position(|j| j.name == name)?;
        Some(self.q[k])
    }

    /// Pose in W of any original URDF link or frame (fused links included).
    pub fn frame_pose(&self, world: &PhysicsWorld, frame: &str) -> Option<Isometry3<f64>> {
        let (link, offset) = self.link_map.get(frame)?;
        let body = self.link_bodies.get(link)?;
        Some(from_pose(world.bodies.get(*body)?.position()) * offset)
    }

    /// The fused link that carries an original URDF link, and its pose in it.
    pub fn fused_link(&self, link: &str) -> Option<(&str, Isometry3<f64>)> {
        self.link_map
            .get(link)
            .map(|(fused, offset)| (fused.as_str(), *offset))
    }

    /// The rigid body that carries an original URDF link or frame: the tool's body for
    /// the links of its subtree (a camera on the hand), else the link's.
    pub fn frame_body(&self, frame: &str) -> Option<RigidBodyHandle> {
        match &self.tool {
            Some(tool) if self.tool_members.iter().any(|m| m == frame) => Some(tool.body),
            _ => self.link_bodies.get(&self.link_map.get(frame)?.0).copied(),
        }
    }

    /// Pose in W of the F/T sensor frame (on the wrist side).
    pub fn sensor_pose(&self, world: &PhysicsWorld) -> Option<Isometry3<f64>> {
        let body = self.tree_bodies[self.sensor_index];
        Some(from_pose(world.bodies.get(body)?.position()) * self.sensor_in_link)
    }

    /// The tool body, if the robot has one.
    pub fn tool(&self) -> Option<&ToolBody> {
        self.tool.as_ref()
    }

    /// Number of rigid bodies of the robot (after fusion), tool included.
    pub fn body_count(&self) -> usize {
        self.link_bodies.len() + usize::from(self.tool.is_some())
    }

    /// Names of the (fused) links that carry bodies.
    pub fn link_names(&self) -> impl Iterator<Item = &str> {
        self.link_bodies.keys().map(String::as_str)
    }

    /// Every rigid body of the robot's links (not the tool).
    pub fn bodies(&self) -> impl Iterator<Item = RigidBodyHandle> + '_ {
        self.link_bodies.values().copied()
    }

    /// Names of all movable joints, in the link tree's order.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.tree.joints.iter().map(|j| j.name.as_str())
    }
}

/// rapier3d-urdf's options for the robot: every link keeps its body, meshes become
/// convex hulls (a compound collider cannot hold triangle meshes), colliders carry no
/// mass (the URDF's inertials give it).
fn loader_options() -> UrdfLoaderOptions {
    UrdfLoaderOptions {
        mesh_converter: Some(MeshConverter::ConvexHull),
        collider_blueprint: ColliderBuilder::default().density(0.0).friction(0.6),
        squeeze_empty_fixed_links: false,
        ..UrdfLoaderOptions::default()
    }
}

/// The colliders of the fused tool link (primitives and meshes alike, built by
/// rapier3d-urdf as for every other link), positioned in the link's frame.
fn tool_colliders(link: &urdf_rs::Link, path: &Path) -> Result<Vec<Collider>, SimError> {
    let alone = urdf_rs::Robot {
        name: "tool".into(),
        version: None,
        links: vec![link.clone()],
        joints: Vec::new(),
        materials: Vec::new(),
    };
    let text = urdf_rs::write_to_string(&alone)
        .map_err(|e| urdf_error(path, format!("cannot write the tool link: {e}")))?;
    let (tool, _) = UrdfRobot::from_str(&text, loader_options(), Path::new("/"))
        .map_err(|e| urdf_error(path, format!("rapier3d-urdf, tool link: {e}")))?;
    Ok(tool
        .links
        .into_iter()
        .flat_map(|l| l.colliders.into_iter().map(|c| c.collider))
        .map(|mut collider| {
            cylinder::box_cylinder(&mut collider);
            collider
        })
        .collect())
}

/// The URDF prepared for Rapier (package:// resolved, fixed links fused, the tool
/// detached, joints outside the chain frozen at their initial positions), after
/// checking the initial positions name movable joints with finite values.
fn prepare_urdf(
    config: &RobotConfig,
    initial: impl Fn(&str) -> f64,
) -> Result<urdf_prep::PreparedUrdf, SimError> {
    let path = &config.urdf;
    for (name, value) in &config.initial_positions {
        if !value.is_finite() {
            return Err(urdf_error(
                path,
                format!("initial position of `{name}` is not finite"),
            ));
        }
    }
    let search = urdf_prep::package_search_path(&config.package_path);
    let detach: Vec<&str> = config.tool_root_link.iter().map(String::as_str).collect();
    let in_chain = |name: &str| {
        config.chain.joints.iter().any(|j| j == name)
            || config.head.joints.iter().any(|j| j == name)
    };
    let prepared = urdf_prep::prepare(
        path,
        &urdf_prep::Additions {
            frames: &config.frames,
            envelope_links: &config.envelope_links,
        },
        &search,
        &detach,
        in_chain,
        initial,
    )?;
    for name in config.initial_positions.keys() {
        if !prepared
            .original
            .joints
            .iter()
            .any(|j| &j.name == name && j.joint_type != urdf_rs::JointType::Fixed)
        {
            return Err(urdf_error(
                path,
                format!("initial position for unknown joint `{name}`"),
            ));
        }
    }
    Ok(prepared)
}

/// How [`SimRobot::pose_links`] moves the link bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Placement {
    /// Through the next physics step (kinematic motion).
    NextStep,
    /// At once (building the robot).
    Teleport,
}

/// Inserts one body per link of the prepared URDF with its colliders (rapier3d-urdf
/// builds them: meshes become convex hulls): the root fixed, every other link a
/// position-driven kinematic body. No joints: [`LinkTree`] poses the links.
fn insert_link_bodies(
    world: &mut PhysicsWorld,
    text: &str,
    path: &Path,
    tree: &LinkTree,
) -> Result<HashMap<String, RigidBodyHandle>, SimError> {
    let (urdf_robot, parsed) = UrdfRobot::from_str(text, loader_options(), Path::new("/"))
        .map_err(|e| urdf_error(path, format!("rapier3d-urdf: {e}")))?;
    let root = &tree.links[0];
    let mut bodies = HashMap::new();
    for link in urdf_robot.links {
        let name = parsed.links[link.urdf_link_index].name.clone();
        let kind = if &name == root {
            RigidBodyType::Fixed
        } else {
            RigidBodyType::KinematicPositionBased
        };
        let mut body = link.body;
        body.set_body_type(kind, false);
        let handle = world.bodies.insert(body);
        for collider in link.colliders {
            let mut collider = collider.collider;
            cylinder::box_cylinder(&mut collider);
            world
                .colliders
                .insert_with_parent(collider, handle, &mut world.bodies);
        }
        bodies.insert(name, handle);
    }
    if let Some(missing) = tree.links.iter().find(|l| !bodies.contains_key(*l)) {
        return Err(urdf_error(path, format!("link `{missing}` got no body")));
    }
    Ok(bodies)
}

/// Index in the tree's joints of each of `joints` (the `key` chain's), in its order.
fn joint_indices(
    config: &RobotConfig,
    tree: &LinkTree,
    joints: &[String],
    key: &str,
) -> Result<Vec<usize>, SimError> {
    joints
        .iter()
        .map(|name| {
            tree.joints
                .iter()
                .position(|j| &j.name == name)
                .ok_or_else(|| {
                    urdf_error(
                        &config.urdf,
                        format!(
                            "key `robot.{key}.joints`: `{name}` is not a movable joint of the simulated robot{}",
                            if key == "head" {
                                " (a robot without a head chain sets `[robot.head] joints = []`)"
                            } else {
                                ""
                            }
                        ),
                    )
                })
        })
        .collect()
}
