//! The robot in Rapier: a kinematic multibody built by rapier3d-urdf from the prepared
//! URDF, driven by joint-velocity commands, with the tool as a dynamic body held to the
//! wrist by a fixed impulse joint (the F/T sensor).
//!
//! Rapier ignores URDF velocity and effort limits, and the multibody's own joint
//! limits are cleared (a kinematic joint with limits panics on the first step,
//! docs/ARCHITECTURE.md §9): the actuation enforces both position and velocity limits itself, per
//! physics substep. The engine integrates the kinematic joints exactly; encoders read
//! the multibody's joint coordinates.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{DVector, Isometry3, Vector3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};
use serde::{Deserialize, Serialize};
use vinebench_controller::model::{joint_limits, urdf_pose, ChainSpec, JointLimits};

use super::urdf_prep::{self, LinkMap};
use crate::adapter::{from_pose, to_pose, to_vec};
use crate::error::SimError;

/// Which robot, which chain is commanded, where the tool and its sensor are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// The URDF file.
    pub urdf: PathBuf,
    /// Extra folders for `package://` URIs (searched before `ROS_PACKAGE_PATH`).
    #[serde(default)]
    pub package_path: Vec<PathBuf>,
    /// The commanded chain (joint order of q and q̇).
    pub chain: ChainSpec,
    /// The tool link, simulated as a dynamic body on the F/T sensor (None: no tool).
    pub tool_link: Option<String>,
    /// The F/T sensor frame: the fixed joint holding the tool is anchored there.
    pub ft_sensor_frame: String,
    /// Jaw and blade regions of the harvesting tool around the TCP.
    #[serde(default)]
    pub tool_regions: ToolRegions,
    /// Initial positions of any movable joints (others start at 0, clamped into range).
    /// Joints outside the chain keep theirs for the whole run: they are frozen, which
    /// keeps Rapier's multibody small (its cost grows with its degrees of freedom).
    #[serde(default)]
    pub initial_positions: Vec<(String, f64)>,
}

/// vinebench's own robot (`assets/robot/vinebench_dual_arm.urdf`): a `[robot]` section
/// changes only the keys it gives.
impl Default for RobotConfig {
    fn default() -> Self {
        Self::vinebench(PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/robot/vinebench_dual_arm.urdf"
        )))
    }
}

impl RobotConfig {
    /// vinebench's dual-arm robot with the paper's right-arm chain and harvesting tool.
    pub fn vinebench(urdf: PathBuf) -> Self {
        Self {
            urdf,
            package_path: Vec::new(),
            chain: ChainSpec::vinebench_right_arm(),
            tool_link: Some("right_tool_link".into()),
            ft_sensor_frame: "right_ft_sensor".into(),
            tool_regions: ToolRegions::default(),
            initial_positions: Vec::new(),
        }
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

/// One movable joint of the multibody.
#[derive(Debug, Clone)]
struct SimJoint {
    name: String,
    /// The link in the multibody (stable; its assembly id is not: Rapier renumbers the
    /// generalized coordinates when the root becomes fixed on the first step).
    link_id: usize,
    /// Index of the free coordinate in the joint's 6 coordinates (LinX = 0, AngX = 3).
    coordinate: usize,
    limits: JointLimits,
}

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

/// The robot inside a [`PhysicsWorld`].
#[derive(Debug, Clone)]
pub struct SimRobot {
    multibody_root: RigidBodyHandle,
    joints: Vec<SimJoint>,
    chain: Vec<usize>,
    link_bodies: HashMap<String, RigidBodyHandle>,
    link_map: LinkMap,
    tool: Option<ToolBody>,
    sensor_link: String,
    sensor_in_link: Isometry3<f64>,
    command: Vec<f64>,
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
        let initial = |name: &str| {
            config
                .initial_positions
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| *v)
                .unwrap_or(0.0)
        };
        let prepared = prepare_urdf(config, initial)?;
        let loaded = load_multibody(world, &prepared.text, path, base_pose)?;
        let (joints, multibody_root) = movable_joints(world, &loaded, &prepared.original);
        let multibody_root = multibody_root
            .ok_or_else(|| urdf_error(path, "the URDF has no movable joint".into()))?;
        let chain = chain_indices(config, &joints)?;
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
        let mut robot = Self {
            multibody_root,
            command: vec![0.0; chain.len()],
            joints,
            chain,
            link_bodies: loaded.link_bodies,
            link_map: prepared.link_map.clone(),
            tool: None,
            sensor_link,
            sensor_in_link,
        };
        robot.set_positions(world, |name, limits| {
            initial(name).clamp(limits.position_min, limits.position_max)
        });
        if let Some(detached) = prepared.detached.first() {
            robot.tool = Some(robot.attach_tool(world, detached, path)?);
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

    /// Sets every joint position (kinematically, no motion) from `position(name, limits)`.
    fn set_positions(
        &mut self,
        world: &mut PhysicsWorld,
        position: impl Fn(&str, &JointLimits) -> f64,
    ) {
        let Some(multibody) = self.multibody_mut(&mut world.multibody_joints) else {
            return;
        };
        let mut disp = vec![0.0; multibody.ndofs()];
        for j in &self.joints {
            let Some(link) = multibody.link(j.link_id) else {
                continue;
            };
            let current = link.joint().coords()[j.coordinate] as f64;
            disp[link.assembly_id()] = (position(&j.name, &j.limits) - current) as Real;
        }
        multibody.apply_displacements(&disp);
        multibody.forward_kinematics(&world.bodies, false);
        multibody.update_rigid_bodies(&mut world.bodies, false);
    }

    fn multibody_mut<'a>(&self, joints: &'a mut MultibodyJointSet) -> Option<&'a mut Multibody> {
        let link = *joints.rigid_body_link(self.multibody_root)?;
        joints.get_multibody_mut(link.multibody)
    }

    fn multibody<'a>(&self, world: &'a PhysicsWorld) -> Option<&'a Multibody> {
        let link = *world
            .multibody_joints
            .rigid_body_link(self.multibody_root)?;
        world.multibody_joints.get_multibody(link.multibody)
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
        let frame = nalgebra::UnitQuaternion::from_matrix(&eig.eigenvectors);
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
        for collision in &detached.link.collision {
            let origin = urdf_pose(&collision.origin);
            if let Some(shape) = primitive_shape(&collision.geometry) {
                let collider = ColliderBuilder::new(shape)
                    .position(to_pose(&origin))
                    .density(0.0)
                    .friction(0.6);
                world
                    .colliders
                    .insert_with_parent(collider, body, &mut world.bodies);
            }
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

    /// Writes this substep's joint velocities into the multibody: the command clamped
    /// by the velocity limits and by what keeps each joint inside its range after `dt`.
    pub fn actuate(&self, world: &mut PhysicsWorld, dt: f64) {
        let q = self.all_positions(world);
        let Some(multibody) = self.multibody_mut(&mut world.multibody_joints) else {
            return;
        };
        let assembly: Vec<Option<usize>> = self
            .joints
            .iter()
            .map(|j| multibody.link(j.link_id).map(|l| l.assembly_id()))
            .collect();
        let mut v = multibody.generalized_velocity_mut();
        for (k, j) in self.joints.iter().enumerate() {
            let Some(index) = assembly[k] else { continue };
            let wanted = self
                .chain
                .iter()
                .position(|&c| c == k)
                .map(|i| self.command[i])
                .unwrap_or(0.0);
            let l = &j.limits;
            let allowed = wanted
                .clamp(-l.velocity_max, l.velocity_max)
                .clamp((l.position_min - q[k]) / dt, (l.position_max - q[k]) / dt);
            v[index] = allowed as Real;
        }
    }

    fn all_positions(&self, world: &PhysicsWorld) -> Vec<f64> {
        let Some(multibody) = self.multibody(world) else {
            return vec![0.0; self.joints.len()];
        };
        self.joints
            .iter()
            .map(|j| {
                multibody
                    .link(j.link_id)
                    .map(|l| l.joint().coords()[j.coordinate] as f64)
                    .unwrap_or(0.0)
            })
            .collect()
    }

    /// Encoders: positions and velocities of the chain joints.
    pub fn joint_state(&self, world: &PhysicsWorld) -> (DVector<f64>, DVector<f64>) {
        let all = self.all_positions(world);
        let q = DVector::from_iterator(self.chain.len(), self.chain.iter().map(|&k| all[k]));
        let multibody = self.multibody(world);
        let qdot = DVector::from_iterator(
            self.chain.len(),
            self.chain.iter().map(|&k| {
                multibody
                    .and_then(|m| Some(m.joint_velocity(m.link(self.joints[k].link_id)?)[0] as f64))
                    .unwrap_or(0.0)
            }),
        );
        (q, qdot)
    }

    /// Position of any movable joint by name.
    pub fn joint_position(&self, world: &PhysicsWorld, name: &str) -> Option<f64> {
        let k = self.joints.iter().position(|j| j.name == name)?;
        Some(self.all_positions(world)[k])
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

    /// The rigid body that carries an original URDF link or frame.
    pub fn frame_body(&self, frame: &str) -> Option<RigidBodyHandle> {
        self.link_bodies.get(&self.link_map.get(frame)?.0).copied()
    }

    /// Pose in W of the F/T sensor frame (on the wrist side).
    pub fn sensor_pose(&self, world: &PhysicsWorld) -> Option<Isometry3<f64>> {
        let body = self.link_bodies.get(&self.sensor_link)?;
        Some(from_pose(world.bodies.get(*body)?.position()) * self.sensor_in_link)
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

    /// Names of all movable joints, in the multibody's order.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }
}

/// A Rapier shape for a URDF primitive (URDF cylinders run along z, Rapier's along y).
fn primitive_shape(geometry: &urdf_rs::Geometry) -> Option<SharedShape> {
    match geometry {
        urdf_rs::Geometry::Box { size } => Some(SharedShape::cuboid(
            size.0[0] as Real / 2.0,
            size.0[1] as Real / 2.0,
            size.0[2] as Real / 2.0,
        )),
        urdf_rs::Geometry::Sphere { radius } => Some(SharedShape::ball(*radius as Real)),
        urdf_rs::Geometry::Cylinder { radius, length }
        | urdf_rs::Geometry::Capsule { radius, length } => {
            let shape = SharedShape::cylinder(*length as Real / 2.0, *radius as Real);
            let upright =
                Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
            Some(SharedShape::compound(vec![(upright, shape)]))
        }
        urdf_rs::Geometry::Mesh { .. } => None,
    }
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
    let detach: Vec<&str> = config.tool_link.iter().map(String::as_str).collect();
    let in_chain = |name: &str| config.chain.joints.iter().any(|j| j == name);
    let prepared = urdf_prep::prepare(path, &search, &detach, in_chain, initial)?;
    for (name, _) in &config.initial_positions {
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

/// The robot as rapier3d-urdf inserted it: link bodies by name, joint names and handles.
struct LoadedMultibody {
    link_bodies: HashMap<String, RigidBodyHandle>,
    joint_names: Vec<String>,
    joint_handles: Vec<Option<MultibodyJointHandle>>,
}

/// Loads the prepared URDF as a kinematic multibody (limits cleared: the actuation
/// enforces them), its base at `base_pose`.
fn load_multibody(
    world: &mut PhysicsWorld,
    text: &str,
    path: &Path,
    base_pose: &Isometry3<f64>,
) -> Result<LoadedMultibody, SimError> {
    let options = UrdfLoaderOptions {
        make_roots_fixed: true,
        // A compound collider cannot hold triangle meshes: links become convex hulls.
        mesh_converter: Some(MeshConverter::ConvexHull),
        shift: to_pose(base_pose),
        collider_blueprint: ColliderBuilder::default().density(0.0).friction(0.6),
        // A slow robot must not fall asleep: its joints would stop integrating.
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        ..UrdfLoaderOptions::default()
    };
    let (mut urdf_robot, parsed) = UrdfRobot::from_str(text, options, Path::new("/"))
        .map_err(|e| urdf_error(path, format!("rapier3d-urdf: {e}")))?;
    for joint in &mut urdf_robot.joints {
        joint.joint.limit_axes = JointAxesMask::empty();
    }
    let link_names: Vec<String> = urdf_robot
        .links
        .iter()
        .map(|l| parsed.links[l.urdf_link_index].name.clone())
        .collect();
    let joint_names: Vec<String> = urdf_robot
        .joints
        .iter()
        .map(|j| parsed.joints[j.urdf_joint_index].name.clone())
        .collect();
    let handles = urdf_robot.insert_using_multibody_joints(
        &mut world.bodies,
        &mut world.colliders,
        &mut world.multibody_joints,
        UrdfMultibodyOptions::JOINTS_ARE_KINEMATIC | UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    Ok(LoadedMultibody {
        link_bodies: link_names
            .into_iter()
            .zip(handles.links.iter().map(|l| l.body))
            .collect(),
        joint_names,
        joint_handles: handles.joints.iter().map(|j| j.joint).collect(),
    })
}

/// Movable joints, by name, with their place in the generalized coordinates, and the
/// multibody's root body.
fn movable_joints(
    world: &PhysicsWorld,
    loaded: &LoadedMultibody,
    original: &urdf_rs::Robot,
) -> (Vec<SimJoint>, Option<RigidBodyHandle>) {
    let mut joints = Vec::new();
    let mut root = None;
    for (name, handle) in loaded.joint_names.iter().zip(&loaded.joint_handles) {
        let Some(handle) = *handle else { continue };
        let Some((multibody, link_id)) = world.multibody_joints.get(handle) else {
            continue;
        };
        root = Some(multibody.root().rigid_body_handle());
        let Some(link) = multibody.link(link_id) else {
            continue;
        };
        let free = !link.joint().data.locked_axes.bits();
        let coordinate = if free & JointAxesMask::LIN_X.bits() != 0 {
            0
        } else if free & JointAxesMask::ANG_X.bits() != 0 {
            3
        } else {
            continue; // fixed
        };
        let urdf_joint = original.joints.iter().find(|j| &j.name == name);
        let limits = urdf_joint
            .and_then(|j| joint_limits(j).ok())
            .unwrap_or(JointLimits {
                position_min: f64::NEG_INFINITY,
                position_max: f64::INFINITY,
                velocity_max: f64::INFINITY,
                effort_max: f64::INFINITY,
            });
        joints.push(SimJoint {
            name: name.clone(),
            link_id,
            coordinate,
            limits,
        });
    }
    (joints, root)
}

/// Index in `joints` of each chain joint, in the chain's order.
fn chain_indices(config: &RobotConfig, joints: &[SimJoint]) -> Result<Vec<usize>, SimError> {
    config
        .chain
        .joints
        .iter()
        .map(|name| {
            joints.iter().position(|j| &j.name == name).ok_or_else(|| {
                urdf_error(
                    &config.urdf,
                    format!("chain joint `{name}` is not a movable joint of the simulated robot"),
                )
            })
        })
        .collect()
}
