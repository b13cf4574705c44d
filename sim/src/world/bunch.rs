//! A grape bunch as the world holds it: its bodies, colliders and cane joint, and where
//! its parts are.

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

use crate::adapter::from_pose;
use crate::spec::Bunch;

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
    /// Centre of mass in the body frame (the body is built plumb below it).
    pub(super) com_local: Vector3<f64>,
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
