//! Where a camera is in the world this tick, and which colliders its rays may hit: the
//! world builds it (`VineyardWorld::camera_view`), the camera model renders through it.

use nalgebra::Isometry3;
use rapier3d::prelude::*;

use super::groups::G_PROXY;

/// Where a camera is this tick: its optical frame in W and the robot body it is
/// mounted on (its own housing never blocks its view).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Optical frame pose in W.
    pub x_wc: Isometry3<f64>,
    /// The rigid body carrying the camera, excluded from its rays.
    pub mount: Option<RigidBodyHandle>,
}

impl CameraView {
    /// Rays see every collider but the mount and the contact-only proxies.
    pub(crate) fn filter(&self) -> QueryFilter<'static> {
        let rays =
            InteractionGroups::new(Group::ALL, Group::ALL - G_PROXY, InteractionTestMode::And);
        let filter = QueryFilter::default().groups(rays);
        match self.mount {
            Some(body) => filter.exclude_rigid_body(body),
            None => filter,
        }
    }
}
