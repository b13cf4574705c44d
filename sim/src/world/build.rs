//! Building the vineyard's bodies from the scene: the pergola with its canes and
//! tendrils, the container, the bunches, the leaves, the robot's collision groups, and
//! the check that no bunch starts inside the robot.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rapier3d::parry::query;
use rapier3d::prelude::*;
use vinebench_controller::params::ParamError;

use super::bunch::SimBunch;
use super::class::Class;
use super::groups::{
    groups, BUNCH_INTERACTS, BUNCH_SOLIDS, G_BUNCH, G_CAMERA, G_LEAF, G_PROXY, G_ROBOT, G_STATIC,
    G_TOOL,
};
use super::robot::SimRobot;
use crate::adapter::{to_pose, to_vec};
use crate::error::SimError;
use crate::rng::Rng;
use crate::spec::{Bunch, Leaf, PhysicsSpec, Scene};

pub(super) fn set_robot_groups(physics: &mut PhysicsWorld, robot: &SimRobot) {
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

pub(super) fn add_pergola(physics: &mut PhysicsWorld, ground: RigidBodyHandle, scene: &Scene) {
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

pub(super) fn add_container(physics: &mut PhysicsWorld, ground: RigidBodyHandle, scene: &Scene) {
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

pub(super) fn add_bunch(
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

pub(super) fn add_leaf(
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

/// When a bunch or leaf may sleep (see [`crate::spec::PhysicsSpec::sleep_below_m_s`]).
pub(super) fn set_sleep_threshold(
    physics: &mut PhysicsWorld,
    body: RigidBodyHandle,
    spec: &PhysicsSpec,
) {
    if let Some(rb) = physics.bodies.get_mut(body) {
        let activation = rb.activation_mut();
        activation.normalized_linear_threshold = spec.sleep_below_m_s as Real;
        activation.time_until_sleep = spec.sleep_after_s as Real;
    }
}

pub(super) fn check_clear_of_robot(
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
