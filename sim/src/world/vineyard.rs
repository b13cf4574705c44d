//! The vineyard: robot, pergola wires and canes, dynamic grape bunches, leaves, the
//! container and the ground, stepped at the control rate with physics steps inside.
//!
//! Collider `user_data` carries what a segmentation camera reports: the class in the
//! low byte ([`Class`]) and the instance (bunch or leaf index + 1) above it.

use nalgebra::{DVector, Isometry3, Point3, UnitQuaternion, Vector3};
use rapier3d::parry::query;
use rapier3d::prelude::*;
use vinebench_controller::ft::Payload;
use vinebench_controller::params::ParamError;
use vinebench_controller::spatial::Wrench;

use super::rest::RestWatch;
use super::robot::SimRobot;
use super::truth::Truth;
use crate::adapter::{from_pose, from_vec, to_pose, to_vec};
use crate::error::SimError;
use crate::operator::hand::Hand;
use crate::rng::{Rng, Stream};
use crate::scene::{Bunch, Leaf, PhysicsSpec, Scene};
use crate::sensors::ft::FtSensor;

/// What a collider is, for segmentation and visibility.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Class {
    /// Nothing (a ray that hit nothing).
    None = 0,
    /// A robot link.
    Robot = 1,
    /// The harvesting tool.
    Tool = 2,
    /// A leaf.
    Leaf = 3,
    /// Berries of a bunch.
    Berries = 4,
    /// A bunch's peduncle.
    Peduncle = 5,
    /// Pergola wires and canes.
    Pergola = 6,
    /// The container.
    Container = 7,
    /// The ground.
    Ground = 8,
    /// A cane from a wire down to a bunch (instance: the bunch).
    Cane = 9,
    /// A tendril or thin stem.
    Tendril = 10,
}

impl Class {
    /// Class and instance from a collider's user data.
    pub fn decode(user_data: u128) -> (Class, u32) {
        let class = match (user_data & 0xff) as u8 {
            1 => Class::Robot,
            2 => Class::Tool,
            3 => Class::Leaf,
            4 => Class::Berries,
            5 => Class::Peduncle,
            6 => Class::Pergola,
            7 => Class::Container,
            8 => Class::Ground,
            9 => Class::Cane,
            10 => Class::Tendril,
            _ => Class::None,
        };
        (class, (user_data >> 8) as u32)
    }

    /// The segmentation instance of scene item `index` (bunches, leaves, canes,
    /// tendrils): instances count from 1, 0 is "no instance".
    pub fn instance_of(index: usize) -> u32 {
        index as u32 + 1
    }

    fn encode(self, instance: u32) -> u128 {
        self as u128 | ((instance as u128) << 8)
    }
}

// Collision groups: the kinematic robot and the tool never touch each other; leaves do
// not touch leaves or the static scene (they overlap by design).
const G_ROBOT: Group = super::robot::GROUP_ROBOT;
const G_TOOL: Group = super::robot::GROUP_TOOL;
const G_LEAF: Group = Group::GROUP_3;
const G_BUNCH: Group = Group::GROUP_4;
const G_STATIC: Group = Group::GROUP_5;
/// Contact proxies that cameras must not see.
pub(crate) const G_PROXY: Group = Group::GROUP_6;
/// What camera rays belong to: only camera-visible sensors list it in their filter.
pub(crate) const G_CAMERA: Group = Group::GROUP_7;
/// The parts of a bunch that touch things: peduncle and berry proxy.
const BUNCH_SOLIDS: Group = G_BUNCH.union(G_PROXY);
const BUNCH_INTERACTS: Group = G_ROBOT
    .union(G_TOOL)
    .union(G_LEAF)
    .union(G_BUNCH)
    .union(G_PROXY)
    .union(G_STATIC);

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// A bunch in the world.
#[derive(Debug, Clone)]
pub(crate) struct SimBunch {
    /// Its description.
    pub(crate) spec: Bunch,
    /// The dynamic body; its origin is the top of the peduncle.
    pub(crate) body: RigidBodyHandle,
    /// The peduncle's collider.
    pub(crate) peduncle: ColliderHandle,
    /// The berries' (compound) collider, a sensor: what cameras see.
    pub(crate) berries: ColliderHandle,
    /// The rounded convex hull around the berries: what touches.
    pub(crate) proxy: Option<ColliderHandle>,
    /// The joint to the cane, until it is cut.
    pub(crate) cane_joint: Option<ImpulseJointHandle>,
    /// Berry centres in the body frame (for visibility sampling and rendering).
    pub(crate) berry_centres: Vec<Vector3<f64>>,
    com_local: Vector3<f64>,
}

impl SimBunch {
    /// Body pose in W.
    pub(crate) fn pose(&self, world: &PhysicsWorld) -> Isometry3<f64> {
        from_pose(world.bodies[self.body].position())
    }

    /// Peduncle top and bottom in W.
    pub(crate) fn peduncle_w(&self, world: &PhysicsWorld) -> (Vector3<f64>, Vector3<f64>) {
        let x = self.pose(world);
        let top = x * Point3::origin();
        let bottom = x * Point3::new(0.0, 0.0, -self.spec.peduncle_length_m);
        (top.coords, bottom.coords)
    }

    /// The true cut point in W.
    pub(crate) fn cut_point_w(&self, world: &PhysicsWorld) -> Vector3<f64> {
        let x = self.pose(world);
        (x * Point3::new(
            0.0,
            0.0,
            -self.spec.cut_fraction * self.spec.peduncle_length_m,
        ))
        .coords
    }

    /// Centre of the berry cluster (its centroid) in W.
    pub(crate) fn cluster_center_w(&self, world: &PhysicsWorld) -> Vector3<f64> {
        (self.pose(world) * Point3::from(self.com_local)).coords
    }

    /// Whether the bunch still hangs from its cane.
    pub(crate) fn attached(&self) -> bool {
        self.cane_joint.is_some()
    }
}

/// What closing the gripper did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspOutcome {
    /// The peduncle of this bunch was in the jaws: it is held.
    Grasped(usize),
    /// No peduncle in the jaws.
    Missed,
}

/// What closing the scissors did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CutOutcome {
    /// This bunch's peduncle was between the blades: it is cut from the cane.
    Cut(usize),
    /// No peduncle between the blades.
    Missed,
}

/// The simulated vineyard. Its state is private: the bench drives it through the
/// mutating methods here, and reads ground truth through [`VineyardWorld::truth`].
pub struct VineyardWorld {
    physics: PhysicsWorld,
    robot: SimRobot,
    bunches: Vec<SimBunch>,
    leaves: Vec<RigidBodyHandle>,
    scene: Scene,
    ft: FtSensor,
    last_ft: Wrench,
    hand: Option<Hand>,
    held: Option<(usize, ImpulseJointHandle)>,
    rest: RestWatch,
    /// Control ticks since t = 0 (the clock counts ticks; time is derived, never summed).
    ticks: u64,
}

impl VineyardWorld {
    /// Builds the world of `scene` (validated here) with noise seeded by `seed`.
    pub fn new(scene: &Scene, seed: u64) -> Result<Self, SimError> {
        scene.validate()?;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -(crate::operator::GRAVITY as Real));
        physics.integration_parameters.dt = scene.physics.dt_s as Real;
        physics.integration_parameters.num_solver_iterations = scene.physics.solver_iterations;
        let robot = SimRobot::build(&mut physics, &scene.robot, &scene.robot_pose.isometry())?;
        set_robot_groups(&mut physics, &robot);

        let ground = physics.bodies.insert(RigidBodyBuilder::fixed());
        let ground_collider = ColliderBuilder::cuboid(20.0, 20.0, 0.05)
            .translation(Vector::new(0.0, 0.0, -0.05))
            .collision_groups(groups(G_STATIC, G_TOOL | BUNCH_SOLIDS))
            .user_data(Class::Ground.encode(0));
        physics
            .colliders
            .insert_with_parent(ground_collider, ground, &mut physics.bodies);
        add_pergola(&mut physics, ground, scene);
        add_container(&mut physics, ground, scene);

        let mut rng = Rng::new(seed, Stream::BunchBerries);
        let mut bunches = Vec::new();
        for (i, spec) in scene.bunch.iter().enumerate() {
            let bunch = add_bunch(&mut physics, ground, spec, i, &mut rng);
            check_clear_of_robot(&physics, &robot, bunch.berries, &format!("bunch[{i}]"))?;
            bunches.push(bunch);
        }
        let mut leaves = Vec::new();
        for (i, spec) in scene.leaf.iter().enumerate() {
            leaves.push(add_leaf(&mut physics, ground, spec, i));
        }
        let sleepers = bunches.iter().map(|b| b.body).chain(leaves.iter().copied());
        for body in sleepers.collect::<Vec<_>>() {
            set_sleep_threshold(&mut physics, body, &scene.physics);
        }
        // Fill the broad phase so that ray casts work before the first tick: one
        // microsecond step (`detect_collisions` alone trips an island-manager assertion
        // on a fresh world). Nothing moves measurably.
        let dt = physics.integration_parameters.dt;
        physics.integration_parameters.dt = 1e-6;
        physics.step();
        physics.integration_parameters.dt = dt;
        let mut world = Self {
            physics,
            robot,
            bunches,
            leaves,
            scene: scene.clone(),
            ft: FtSensor::new(scene.sensors.ft, seed),
            last_ft: Wrench::zeros(),
            hand: None,
            held: None,
            rest: RestWatch::default(),
            ticks: 0,
        };
        // Settling ticks, so that the sensors have a steady reading at t = 0 (an empty
        // F/T reading would look like the tool's weight lifted off).
        for _ in 0..scene.physics.settle_ticks {
            world.step_tick();
        }
        world.ticks = 0;
        world.rest = RestWatch::new(&world.physics, &world.loose_bodies(), 0.0);
        Ok(world)
    }

    /// The bodies of the bunches and of the compliant leaves (what may sleep).
    fn loose_bodies(&self) -> Vec<RigidBodyHandle> {
        let dynamic = |b: &RigidBodyHandle| {
            self.physics
                .bodies
                .get(*b)
                .is_some_and(|rb| rb.is_dynamic())
        };
        self.bunches
            .iter()
            .map(|b| b.body)
            .chain(self.leaves.iter().copied())
            .filter(dynamic)
            .collect()
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        crate::scene::tick_time_s(self.ticks, self.scene.tick_s())
    }

    /// The scene this world was built from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Joint-velocity command for the chain, held until the next call.
    pub fn set_command(&mut self, qdot: &DVector<f64>) {
        self.robot.set_command(qdot);
    }

    /// Joint-velocity command for the head chain, held until the next call.
    pub fn set_head_command(&mut self, qdot: &DVector<f64>) {
        self.robot.set_head_command(qdot);
    }

    /// Encoders of the head chain (empty without one).
    pub fn head_state(&self) -> DVector<f64> {
        self.robot.head_state()
    }

    /// The operator's hand on the tool (None: hands off).
    pub fn set_hand(&mut self, hand: Option<Hand>) {
        self.hand = hand;
    }

    /// Pose in W of leaf `i`.
    pub(crate) fn leaf_pose(&self, i: usize) -> Option<Isometry3<f64>> {
        Some(from_pose(
            self.physics.bodies.get(*self.leaves.get(i)?)?.position(),
        ))
    }

    /// The tool's up axis in the grip (TCP) frame: along the stem while harvesting.
    pub fn tool_up_axis(&self) -> Vector3<f64> {
        Vector3::from(self.scene.robot.harvest.up_axis)
    }

    /// The operator's hand on the tool, if any.
    pub fn hand(&self) -> Option<&Hand> {
        self.hand.as_ref()
    }

    /// The operator's hand on the tool, to pull elsewhere.
    pub fn hand_mut(&mut self) -> Option<&mut Hand> {
        self.hand.as_mut()
    }

    /// Read-only ground truth, for the operator model, the perception model and the
    /// judge (never for the on-board side, which gets [`Self::joint_state`],
    /// [`Self::ft_reading`] and [`Self::payload`] through its `Sensors`).
    pub fn truth(&self) -> Truth<'_> {
        Truth::new(self)
    }

    /// The tool alone as a payload of the F/T sensor (its datasheet mass and centre of
    /// mass; none without a tool).
    pub fn tool_payload(&self) -> Payload {
        self.robot.tool().map_or(Payload::NONE, |tool| Payload {
            mass_kg: tool.mass_kg,
            com_s: tool.com_in_sensor,
        })
    }

    pub(crate) fn physics(&self) -> &PhysicsWorld {
        &self.physics
    }

    pub(crate) fn robot(&self) -> &SimRobot {
        &self.robot
    }

    pub(crate) fn bunches(&self) -> &[SimBunch] {
        &self.bunches
    }

    /// One control tick: `steps_per_tick` physics steps (`contact_substeps` times as
    /// many while the robot or the tool is within 2 cm of something it can touch) with
    /// actuation, the hand's push and F/T sampling, then the F/T reading of the tick.
    /// Returns the number of steps it took.
    pub fn step_tick(&mut self) -> usize {
        let spec = &self.scene.physics;
        let steps = if self.robot_near_contact() {
            spec.steps_per_tick * spec.contact_substeps
        } else {
            spec.steps_per_tick
        };
        let dt = self.scene.tick_s() / steps as f64;
        self.physics.integration_parameters.dt = dt as Real;
        for _ in 0..steps {
            self.robot.actuate(&mut self.physics, dt);
            if let Some(tool) = self.robot.tool() {
                let body = tool.body;
                // The grip point is only needed while a hand pushes (most ticks: not).
                let grip = self.hand.as_ref().and_then(|_| {
                    self.robot
                        .frame_pose(&self.physics, &self.scene.robot.chain.tip_link)
                });
                let rb = &mut self.physics.bodies[body];
                rb.reset_forces(false);
                rb.reset_torques(false);
                if let (Some(hand), Some(grip)) = (self.hand.as_mut(), grip) {
                    let point = grip.translation.vector;
                    let velocity = from_vec(rb.velocity_at_point(to_vec(&point)));
                    let force = hand.force(&point, &velocity, dt);
                    rb.add_force_at_point(to_vec(&force), to_vec(&point), true);
                    let torque = hand.torque(&grip.rotation, &from_vec(rb.angvel()), dt);
                    rb.add_torque(to_vec(&torque), true);
                }
            }
            self.physics.step();
            if let Some(tool) = self.robot.tool() {
                self.ft.sample(&self.physics, tool);
            }
        }
        self.last_ft = self.ft.read(self.scene.tick_s());
        self.ticks += 1;
        let time_s = self.time_s();
        // A held bunch moves with the tool, which never sleeps.
        let held = self.held.map(|(i, _)| self.bunches[i].body);
        self.rest
            .after_tick(&mut self.physics, &self.scene.physics, time_s, held);
        steps
    }

    /// Whether a robot link or the tool is within Rapier's prediction distance (2 cm) of
    /// anything it can touch (their contact pair has manifold points): the next tick is
    /// stepped finer. Two centimetres is more than the robot moves in a tick; a pair
    /// whose boxes merely overlap (a tool beside a bunch, 30 % of all ticks) is not near.
    fn robot_near_contact(&self) -> bool {
        let robot = |c: ColliderHandle| {
            self.physics
                .colliders
                .get(c)
                .is_some_and(|c| matches!(Class::decode(c.user_data).0, Class::Robot | Class::Tool))
        };
        self.physics.narrow_phase.contact_pairs().any(|pair| {
            robot(pair.collider1) != robot(pair.collider2)
                && pair.manifolds().iter().any(|m| !m.points.is_empty())
        })
    }

    /// Encoders of the chain: (q, q̇).
    pub fn joint_state(&self) -> (DVector<f64>, DVector<f64>) {
        self.robot.joint_state()
    }

    /// Physics steps so far in which the robot's force limit overrode its command.
    pub fn force_limited_steps(&self) -> u64 {
        self.robot.force_limited_steps()
    }

    /// The F/T reading of the last tick (the wrench the tool side exerts on the wrist,
    /// at S, in S).
    pub fn ft_reading(&self) -> Wrench {
        self.last_ft
    }

    /// What hangs on the sensor: the tool and, once grasped, the bunch (COM in S).
    pub fn payload(&self) -> Payload {
        if self.robot.tool().is_none() {
            return Payload::NONE;
        }
        let base = self.tool_payload();
        match (self.held, self.robot.sensor_pose(&self.physics)) {
            (Some((i, _)), Some(x_ws)) => {
                let b = &self.bunches[i];
                let com_w = b.cluster_center_w(&self.physics);
                let com_s = x_ws.inverse_transform_point(&Point3::from(com_w)).coords;
                base.with(&Payload {
                    mass_kg: b.spec.mass_kg,
                    com_s,
                })
            }
            _ => base,
        }
    }

    /// Pose in W of any robot frame.
    pub(crate) fn frame_pose(&self, frame: &str) -> Option<Isometry3<f64>> {
        self.robot.frame_pose(&self.physics, frame)
    }

    /// Where a camera mounted on robot frame `frame` is and what carries it.
    pub(crate) fn camera_view(&self, frame: &str) -> Option<crate::sensors::camera::CameraView> {
        Some(crate::sensors::camera::CameraView {
            x_wc: self.frame_pose(frame)?,
            mount: self.robot.frame_body(frame),
        })
    }

    /// The TCP pose in W.
    pub(crate) fn tcp_pose(&self) -> Option<Isometry3<f64>> {
        self.frame_pose(&self.scene.robot.chain.tip_link)
    }

    /// The bunch held by the gripper, if any.
    pub(crate) fn held_bunch(&self) -> Option<usize> {
        self.held.map(|(i, _)| i)
    }

    fn peduncles_in(&self, half: [f64; 3], center: [f64; 3], only_attached: bool) -> Option<usize> {
        let tcp = self.tcp_pose()?;
        let center = Vector3::from(center);
        self.bunches.iter().enumerate().find_map(|(i, b)| {
            if only_attached && !b.attached() {
                return None;
            }
            let (top, bottom) = b.peduncle_w(&self.physics);
            let a = tcp.inverse_transform_point(&Point3::from(top)).coords - center;
            let c = tcp.inverse_transform_point(&Point3::from(bottom)).coords - center;
            segment_crosses_box(&a, &c, &Vector3::from(half)).then_some(i)
        })
    }

    /// Closes the gripper: holds the bunch whose peduncle is in the jaws, if any.
    pub fn close_gripper(&mut self) -> GraspOutcome {
        if let Some((i, _)) = self.held {
            return GraspOutcome::Grasped(i);
        }
        let (Some(i), Some(tool)) = (
            self.peduncles_in(
                self.scene.robot.tool_regions.grasp_half_m,
                self.scene.robot.tool_regions.grasp_center_m,
                false,
            ),
            self.robot.tool(),
        ) else {
            return GraspOutcome::Missed;
        };
        let tool_body = tool.body;
        let x_tool = from_pose(self.physics.bodies[tool_body].position());
        let x_bunch = self.bunches[i].pose(&self.physics);
        let joint = FixedJointBuilder::new()
            .local_frame1(to_pose(&(x_tool.inverse() * x_bunch)))
            .local_frame2(Pose::IDENTITY)
            .contacts_enabled(false)
            .build();
        let handle =
            self.physics
                .impulse_joints
                .insert(tool_body, self.bunches[i].body, joint, true);
        // Held rigidly, the bunch must not be squeezed against the kinematic arm (rigid
        // against rigid gives kilonewtons); it still touches leaves, wires, the container.
        self.set_bunch_groups(i, G_LEAF | BUNCH_SOLIDS | G_STATIC);
        self.held = Some((i, handle));
        GraspOutcome::Grasped(i)
    }

    /// Opens the gripper, releasing any held bunch (it falls).
    pub fn open_gripper(&mut self) {
        if let Some((i, joint)) = self.held.take() {
            self.physics.impulse_joints.remove(joint, true);
            self.set_bunch_groups(i, BUNCH_INTERACTS);
        }
    }

    fn set_bunch_groups(&mut self, i: usize, filter: Group) {
        let b = &self.bunches[i];
        let solids = [
            (Some(b.peduncle), G_BUNCH, filter & !G_STATIC),
            (b.proxy, G_PROXY, filter),
        ];
        for (collider, member, f) in solids {
            if let Some(c) = collider.and_then(|h| self.physics.colliders.get_mut(h)) {
                c.set_collision_groups(groups(member, f));
            }
        }
    }

    /// Closes the scissors: cuts the peduncle between the blades from its cane, if any.
    pub fn close_scissors(&mut self) -> CutOutcome {
        let regions = &self.scene.robot.tool_regions;
        let Some(i) = self.peduncles_in(regions.blade_half_m, regions.blade_center_m, true) else {
            return CutOutcome::Missed;
        };
        if let Some(joint) = self.bunches[i].cane_joint.take() {
            self.physics.impulse_joints.remove(joint, true);
        }
        CutOutcome::Cut(i)
    }

    /// Whether bunch `i` rests inside the container.
    pub(crate) fn in_container(&self, i: usize) -> bool {
        let k = &self.scene.container;
        let c = self.bunches[i].cluster_center_w(&self.physics);
        let d = c - Vector3::from(k.floor_center_m);
        d.x.abs() <= 0.5 * k.inner_size_m[0]
            && d.y.abs() <= 0.5 * k.inner_size_m[1]
            && d.z >= 0.0
            && d.z <= k.inner_size_m[2]
    }
}

/// Slab test: does the segment a–c cross the box |x| ≤ half (componentwise)?
fn segment_crosses_box(a: &Vector3<f64>, c: &Vector3<f64>, half: &Vector3<f64>) -> bool {
    let d = c - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if a[k].abs() > half[k] {
                return false;
            }
        } else {
            let (mut lo, mut hi) = ((-half[k] - a[k]) / d[k], (half[k] - a[k]) / d[k]);
            if lo > hi {
                std::mem::swap(&mut lo, &mut hi);
            }
            t0 = t0.max(lo);
            t1 = t1.min(hi);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

fn set_robot_groups(physics: &mut PhysicsWorld, robot: &SimRobot) {
    let tool_body = robot.tool().map(|t| t.body);
    let robot_bodies: Vec<RigidBodyHandle> = robot.bodies().collect();
    for (_, collider) in physics.colliders.iter_mut() {
        let Some(parent) = collider.parent() else {
            continue;
        };
        if Some(parent) == tool_body {
            collider.set_collision_groups(groups(G_TOOL, G_LEAF | BUNCH_SOLIDS | G_STATIC));
            collider.user_data = Class::Tool.encode(0);
        } else if robot_bodies.contains(&parent) {
            collider.set_collision_groups(groups(G_ROBOT, G_LEAF | BUNCH_SOLIDS));
            collider.user_data = Class::Robot.encode(0);
        }
    }
}

fn add_pergola(physics: &mut PhysicsWorld, ground: RigidBodyHandle, scene: &Scene) {
    let p = &scene.pergola;
    let half = 0.5 * (p.x_max_m - p.x_min_m);
    let mid = 0.5 * (p.x_max_m + p.x_min_m);
    for &y in &p.wires_y_m {
        let wire = ColliderBuilder::capsule_x(half as Real, p.wire_radius_m as Real)
            .translation(Vector::new(mid as Real, y as Real, p.height_m as Real))
            .collision_groups(groups(G_STATIC, G_TOOL | BUNCH_SOLIDS))
            .user_data(Class::Pergola.encode(0));
        physics
            .colliders
            .insert_with_parent(wire, ground, &mut physics.bodies);
    }
    // A cane from the nearest wire down to each bunch's attachment.
    for (i, b) in scene.bunch.iter().enumerate() {
        let a = Vector3::from(b.attachment_m);
        let Some(&wire_y) = p
            .wires_y_m
            .iter()
            .min_by(|u, v| (*u - a.y).abs().total_cmp(&(*v - a.y).abs()))
        else {
            continue;
        };
        // The cane's rounded end stops at the attachment, not below it.
        let cane_radius = p.cane_radius_m;
        let top = Vector3::new(a.x, wire_y, p.height_m);
        let end = a + Vector3::new(0.0, 0.0, cane_radius);
        if (top - end).norm() < 1e-3 {
            continue;
        }
        let cane = ColliderBuilder::capsule_from_endpoints(
            to_vec(&top),
            to_vec(&end),
            cane_radius as Real,
        )
        // Canes bend; rigid, they would stop the tool with kilonewtons. They occlude
        // cameras (only camera rays are in their filter) but touch nothing.
        .collision_groups(groups(G_STATIC, G_CAMERA))
        .user_data(Class::Cane.encode(Class::instance_of(i)));
        physics
            .colliders
            .insert_with_parent(cane, ground, &mut physics.bodies);
    }
    for (i, t) in scene.tendril.iter().enumerate() {
        let tendril = ColliderBuilder::capsule_from_endpoints(
            to_vec(&Vector3::from(t.from_m)),
            to_vec(&Vector3::from(t.to_m)),
            t.radius_m as Real,
        )
        .collision_groups(groups(G_STATIC, G_CAMERA))
        .user_data(Class::Tendril.encode(Class::instance_of(i)));
        physics
            .colliders
            .insert_with_parent(tendril, ground, &mut physics.bodies);
    }
}

fn add_container(physics: &mut PhysicsWorld, ground: RigidBodyHandle, scene: &Scene) {
    let k = &scene.container;
    let c = Vector3::from(k.floor_center_m);
    let [sx, sy, sz] = k.inner_size_m;
    let w = k.wall_m;
    let boxes = [
        (
            Vector3::new(0.0, 0.0, -0.5 * w),
            Vector3::new(0.5 * sx + w, 0.5 * sy + w, 0.5 * w),
        ),
        (
            Vector3::new(0.5 * (sx + w), 0.0, 0.5 * sz),
            Vector3::new(0.5 * w, 0.5 * sy + w, 0.5 * sz),
        ),
        (
            Vector3::new(-0.5 * (sx + w), 0.0, 0.5 * sz),
            Vector3::new(0.5 * w, 0.5 * sy + w, 0.5 * sz),
        ),
        (
            Vector3::new(0.0, 0.5 * (sy + w), 0.5 * sz),
            Vector3::new(0.5 * sx, 0.5 * w, 0.5 * sz),
        ),
        (
            Vector3::new(0.0, -0.5 * (sy + w), 0.5 * sz),
            Vector3::new(0.5 * sx, 0.5 * w, 0.5 * sz),
        ),
    ];
    for (offset, half) in boxes {
        let p = c + offset + Vector3::new(0.0, 0.0, w);
        let wall = ColliderBuilder::cuboid(half.x as Real, half.y as Real, half.z as Real)
            .translation(to_vec(&p))
            .collision_groups(groups(G_STATIC, G_TOOL | BUNCH_SOLIDS))
            .user_data(Class::Container.encode(0));
        physics
            .colliders
            .insert_with_parent(wall, ground, &mut physics.bodies);
    }
}

fn add_bunch(
    physics: &mut PhysicsWorld,
    ground: RigidBodyHandle,
    spec: &Bunch,
    index: usize,
    rng: &mut Rng,
) -> SimBunch {
    let attachment = Vector3::from(spec.attachment_m);
    let l = spec.peduncle_length_m;
    // Berries in a downward cone below the peduncle, seeded.
    let mut berry_centres = Vec::with_capacity(spec.berries);
    for _ in 0..spec.berries {
        let depth = rng.uniform().powf(0.8);
        // Narrow at the rachis, widest at the shoulders (a quarter down), tapering.
        let profile = (0.4 + 2.4 * depth).min(1.0) * (1.0 - 0.75 * depth);
        let radius = spec.cluster_radius_m * profile * rng.uniform().sqrt();
        let angle = std::f64::consts::TAU * rng.uniform();
        let z =
            -l - spec.berry_radius_m - depth * (spec.cluster_length_m - 2.0 * spec.berry_radius_m);
        berry_centres.push(Vector3::new(radius * angle.cos(), radius * angle.sin(), z));
    }
    let com_local = berry_centres.iter().sum::<Vector3<f64>>() / berry_centres.len() as f64;
    let r = 0.5 * spec.cluster_radius_m;
    let inertia = 0.4 * spec.mass_kg * r * r;
    // The seeded berries put the centre of mass a little off the peduncle's axis: the
    // bunch hangs with it plumb below the attachment, at rest (built with the axis
    // vertical, it swung by centimetres from t = 0 and never came to rest).
    let plumb = UnitQuaternion::rotation_between(&com_local, &-Vector3::z())
        .unwrap_or_else(UnitQuaternion::identity);
    let body = physics.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(to_pose(&Isometry3::from_parts(attachment.into(), plumb)))
            .additional_mass_properties(MassProperties::new(
                to_vec(&com_local),
                spec.mass_kg as Real,
                Vector::splat(inertia as Real),
            ))
            .angular_damping(spec.angular_damping as Real)
            .linear_damping(spec.linear_damping as Real),
    );
    let interacts = BUNCH_INTERACTS;
    let peduncle = ColliderBuilder::capsule_z((0.5 * l) as Real, spec.peduncle_radius_m as Real)
        .translation(Vector::new(0.0, 0.0, (-0.5 * l) as Real))
        .density(0.0)
        .collision_groups(groups(G_BUNCH, interacts & !G_STATIC))
        .user_data(Class::Peduncle.encode(Class::instance_of(index)));
    let peduncle = physics
        .colliders
        .insert_with_parent(peduncle, body, &mut physics.bodies);
    let balls: Vec<(Pose, SharedShape)> = berry_centres
        .iter()
        .map(|c| {
            (
                Pose::from_translation(to_vec(c)),
                SharedShape::ball(spec.berry_radius_m as Real),
            )
        })
        .collect();
    // What the cameras see: every berry, as a sensor (no contacts).
    let berries = ColliderBuilder::new(SharedShape::compound(balls))
        .sensor(true)
        .density(0.0)
        .collision_groups(groups(G_BUNCH, G_CAMERA))
        .user_data(Class::Berries.encode(Class::instance_of(index)));
    let berries = physics
        .colliders
        .insert_with_parent(berries, body, &mut physics.bodies);
    // What touches: one rounded convex hull around the berries (a leaf resting on a
    // 40-ball compound made hundreds of contacts; the hull makes a handful).
    let centres: Vec<Vector> = berry_centres.iter().map(to_vec).collect();
    let proxy = SharedShape::round_convex_hull(&centres, spec.berry_radius_m as Real).map(|hull| {
        let proxy = ColliderBuilder::new(hull)
            .density(0.0)
            .friction(0.8)
            .collision_groups(groups(G_PROXY, interacts))
            .user_data(Class::Berries.encode(Class::instance_of(index)));
        physics
            .colliders
            .insert_with_parent(proxy, body, &mut physics.bodies)
    });
    let joint = SphericalJointBuilder::new()
        .local_anchor1(to_vec(&attachment))
        .local_anchor2(Vector::ZERO)
        .build();
    let cane_joint = Some(physics.impulse_joints.insert(ground, body, joint, true));
    SimBunch {
        spec: spec.clone(),
        body,
        peduncle,
        berries,
        proxy,
        cane_joint,
        berry_centres,
        com_local,
    }
}

fn add_leaf(
    physics: &mut PhysicsWorld,
    ground: RigidBodyHandle,
    spec: &Leaf,
    index: usize,
) -> RigidBodyHandle {
    let pose = spec.pose.isometry();
    let shape = ColliderBuilder::cuboid(
        (0.5 * spec.size_m[0]) as Real,
        (0.5 * spec.thickness_m) as Real,
        (0.5 * spec.size_m[1]) as Real,
    )
    .friction(0.5)
    .collision_groups(groups(G_LEAF, G_ROBOT | G_TOOL | BUNCH_SOLIDS))
    .user_data(Class::Leaf.encode(Class::instance_of(index)));
    if !spec.compliant {
        let body = physics
            .bodies
            .insert(RigidBodyBuilder::fixed().pose(to_pose(&pose)));
        physics
            .colliders
            .insert_with_parent(shape.density(0.0), body, &mut physics.bodies);
        return body;
    }
    let volume = spec.size_m[0] * spec.size_m[1] * spec.thickness_m;
    let body = physics.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(to_pose(&pose))
            .gravity_scale(0.0)
            .angular_damping(spec.angular_damping as Real),
    );
    physics.colliders.insert_with_parent(
        shape.density((spec.mass_kg / volume) as Real),
        body,
        &mut physics.bodies,
    );
    // Hinged at the stem (top edge) with angular springs back to its rest pose.
    let stem_local = Vector3::new(0.0, 0.0, 0.5 * spec.size_m[1]);
    let stem_world = pose * Point3::from(stem_local);
    let (k, c) = (
        spec.stem_stiffness_nm_rad as Real,
        spec.stem_damping_nms_rad as Real,
    );
    let mut joint = GenericJointBuilder::new(JointAxesMask::LIN_AXES)
        .local_frame1(Pose::from_parts(
            to_vec(&stem_world.coords),
            crate::adapter::to_rot(&pose.rotation),
        ))
        .local_frame2(Pose::from_translation(to_vec(&stem_local)))
        .contacts_enabled(false)
        .build();
    for axis in [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ] {
        joint.set_motor_position(axis, 0.0, k, c);
    }
    physics.impulse_joints.insert(ground, body, joint, true);
    body
}

/// When a bunch or leaf may sleep (see [`crate::scene::PhysicsSpec::sleep_below_m_s`]).
fn set_sleep_threshold(physics: &mut PhysicsWorld, body: RigidBodyHandle, spec: &PhysicsSpec) {
    if let Some(rb) = physics.bodies.get_mut(body) {
        let activation = rb.activation_mut();
        activation.normalized_linear_threshold = spec.sleep_below_m_s as Real;
        activation.time_until_sleep = spec.sleep_after_s as Real;
    }
}

fn check_clear_of_robot(
    physics: &PhysicsWorld,
    robot: &SimRobot,
    collider: ColliderHandle,
    field: &str,
) -> Result<(), SimError> {
    let target = &physics.colliders[collider];
    for (_, other) in physics.colliders.iter() {
        let Some(parent) = other.parent() else {
            continue;
        };
        if !robot.bodies().any(|b| b == parent) {
            continue;
        }
        let hit = query::intersection_test(
            target.position(),
            target.shape(),
            other.position(),
            other.shape(),
        );
        if hit.is_ok_and(|h| h.intersecting) {
            return Err(SimError::Param(ParamError::new(
                field,
                "the bunch is inside the robot",
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bunch's centre, tick by tick, after a small push (a swing of a few
    /// degrees), with the scene's sleep settings.
    fn swing(physics: PhysicsSpec) -> Vec<Vector3<f64>> {
        let scene = Scene {
            physics,
            ..Scene::default()
        };
        let mut world = VineyardWorld::new(&scene, 1).unwrap();
        push(&mut world, 0, 0.3);
        (0..400)
            .map(|_| {
                world.step_tick();
                world.bunches[0].cluster_center_w(&world.physics)
            })
            .collect()
    }

    #[test]
    fn a_swinging_bunch_swings_on_as_if_it_could_not_sleep() {
        let never = swing(PhysicsSpec {
            sleep_below_m_s: -1.0,
            rest_within_m: -1.0,
            ..PhysicsSpec::default()
        });
        let default = swing(PhysicsSpec::default());
        let gap = |a: &[Vector3<f64>], b: &[Vector3<f64>]| {
            a.iter()
                .zip(b)
                .map(|(p, q)| (p - q).norm())
                .fold(0.0, f64::max)
        };
        let amplitude = never
            .iter()
            .map(|p| (p - never[0]).norm())
            .fold(0.0, f64::max);
        assert!(
            amplitude > 0.005,
            "the push should swing the bunch ({amplitude} m)"
        );
        assert!(
            gap(&never, &default) < 1e-9,
            "sleeping changed the swing by {} m",
            gap(&never, &default)
        );
        // Rapier's own thresholds (0.05 m/s for 0.5 s) freeze it mid-swing.
        let rapier = swing(PhysicsSpec {
            sleep_below_m_s: 0.05,
            sleep_after_s: 0.5,
            ..PhysicsSpec::default()
        });
        assert!(
            gap(&never, &rapier) > 1e-3,
            "the test should see a frozen swing"
        );
    }

    /// Sets bunch `i` swinging about the x axis through its attachment at `rate_rad_s`
    /// (the centre of mass moving with the swing, as a push would leave it).
    fn push(world: &mut VineyardWorld, i: usize, rate_rad_s: f64) {
        let attachment = Vector3::from(world.bunches[i].spec.attachment_m);
        let arm = world.bunches[i].cluster_center_w(&world.physics) - attachment;
        let omega = Vector3::new(rate_rad_s, 0.0, 0.0);
        let rb = &mut world.physics.bodies[world.bunches[i].body];
        rb.set_angvel(to_vec(&omega), true);
        rb.set_linvel(to_vec(&omega.cross(&arm)), true);
    }

    /// A scene of bunches and leaves, none near the robot.
    fn quiet_scene(physics: PhysicsSpec) -> VineyardWorld {
        let first = Bunch::default();
        let scene = Scene {
            physics,
            bunch: (0..3)
                .map(|i| Bunch {
                    attachment_m: [0.45, -0.75 - 0.16 * i as f64, 1.62],
                    ..first.clone()
                })
                .collect(),
            leaf: (0..4)
                .map(|i| Leaf {
                    pose: crate::scene::PoseSpec {
                        xyz: [0.24, -0.70 - 0.08 * i as f64, 1.50],
                        rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
                    },
                    ..Leaf::default()
                })
                .collect(),
            ..Scene::default()
        };
        VineyardWorld::new(&scene, 3).unwrap()
    }

    /// The seeded berries put a bunch's centre of mass off its peduncle's axis; built
    /// plumb, it hangs still from the start (it used to swing by centimetres).
    #[test]
    fn a_bunch_hangs_plumb_and_still_from_the_start() {
        let mut world = quiet_scene(PhysicsSpec {
            sleep_below_m_s: -1.0,
            rest_within_m: -1.0,
            ..PhysicsSpec::default()
        });
        let start: Vec<Vector3<f64>> = (0..3)
            .map(|i| world.bunches[i].cluster_center_w(&world.physics))
            .collect();
        for (i, centre) in start.iter().enumerate() {
            let attachment = Vector3::from(world.bunches[i].spec.attachment_m);
            let below = centre - attachment;
            assert!(
                below.xy().norm() < 1e-6 && below.z < -0.05,
                "bunch {i}'s centre of mass is not plumb below its attachment: {below:?}"
            );
        }
        let mut farthest: f64 = 0.0;
        for _ in 0..200 {
            world.step_tick();
            for (i, s) in start.iter().enumerate() {
                farthest =
                    farthest.max((world.bunches[i].cluster_center_w(&world.physics) - s).norm());
            }
        }
        assert!(farthest < 1e-6, "a bunch moved by {farthest} m in 2 s");
    }

    /// Nothing touches them: every bunch and leaf is asleep within 2 s; a push wakes a
    /// bunch, which swings and falls asleep again once its swing has died down.
    #[test]
    fn untouched_bunches_and_leaves_fall_asleep_and_a_push_wakes_them() {
        let mut world = quiet_scene(PhysicsSpec::default());
        let bodies = world.loose_bodies();
        let asleep = |w: &VineyardWorld| {
            bodies
                .iter()
                .filter(|&&b| w.physics.bodies[b].is_sleeping())
                .count()
        };
        for _ in 0..200 {
            world.step_tick();
        }
        assert_eq!(
            asleep(&world),
            bodies.len(),
            "everything untouched sleeps within 2 s"
        );
        let pushed = world.bunches[1].body;
        push(&mut world, 1, 0.05);
        let before = world.bunches[1].cluster_center_w(&world.physics);
        world.step_tick();
        world.step_tick();
        assert!(
            !world.physics.bodies[pushed].is_sleeping(),
            "the push woke the bunch"
        );
        let moved = (world.bunches[1].cluster_center_w(&world.physics) - before).norm();
        assert!(moved > 1e-4, "the pushed bunch swings ({moved} m in 20 ms)");
        // The swing (about 1 mm) decays at about 5 % per second.
        for _ in 0..6000 {
            world.step_tick();
        }
        assert_eq!(
            asleep(&world),
            bodies.len(),
            "the swing died down and it slept again"
        );
    }

    /// Bunches cut one after another over the container pile up in it and stay there,
    /// put to sleep or not (a bunch put to sleep on another that was still settling
    /// was thrown out of the container when it woke).
    #[test]
    fn bunches_dropped_on_one_another_stay_in_the_container() {
        let first = Bunch::default();
        let scene = Scene {
            bunch: (0..3)
                .map(|i| Bunch {
                    attachment_m: [0.18 + 0.03 * i as f64, -0.75 + 0.02 * i as f64, 0.9],
                    ..first.clone()
                })
                .collect(),
            ..Scene::default()
        };
        let mut world = VineyardWorld::new(&scene, 5).unwrap();
        for i in 0..3 {
            let cane = world.bunches[i].cane_joint.take().unwrap();
            world.physics.impulse_joints.remove(cane, true);
            for _ in 0..300 {
                world.step_tick();
            }
        }
        for _ in 0..1000 {
            world.step_tick();
        }
        for i in 0..3 {
            assert!(
                world.in_container(i),
                "bunch {i} at {:?}",
                world.bunches[i].cluster_center_w(&world.physics)
            );
        }
    }
}
