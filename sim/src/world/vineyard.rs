//! The vineyard: robot, pergola wires and canes, dynamic grape bunches, leaves, the
//! container and the ground, stepped at the control rate with physics steps inside.
//! Its bodies are built in `build.rs`; collider `user_data` carries what a
//! segmentation camera reports ([`Class`]).

use nalgebra::{DVector, Isometry3, Point3, Vector3};
use rapier3d::prelude::*;
use vinebench_controller::ft::Payload;
use vinebench_controller::spatial::Wrench;

use super::build::{
    add_bunch, add_container, add_leaf, add_pergola, check_clear_of_robot, set_robot_groups,
    set_sleep_threshold,
};
use super::bunch::SimBunch;
pub use super::class::Class;
use super::ft::FtSensor;
use super::groups::{
    groups, BUNCH_INTERACTS, BUNCH_SOLIDS, G_BUNCH, G_LEAF, G_PROXY, G_STATIC, G_TOOL,
};
use super::hand::Hand;
use super::rest::RestWatch;
use super::robot::SimRobot;
use super::view::CameraView;
use crate::adapter::{from_pose, from_vec, to_pose, to_vec};
use crate::error::SimError;
use crate::rng::{Rng, Stream};
use crate::spec::Scene;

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
        physics.gravity = Vector::new(0.0, 0.0, -(crate::spec::GRAVITY as Real));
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
        crate::spec::tick_time_s(self.ticks, self.scene.tick_s())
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
    pub(crate) fn camera_view(&self, frame: &str) -> Option<CameraView> {
        Some(CameraView {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{Bunch, Leaf, PhysicsSpec};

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
                    pose: crate::spec::PoseSpec {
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
