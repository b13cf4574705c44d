//! Ground truth, read-only: what only the operator model, the perception model and the
//! judge may know (where the bunches really are, whether the jaws hold a peduncle,
//! where the TCP really is). The on-board side never sees it: it gets a `Sensors`
//! value per tick.

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::PhysicsWorld;

use super::bunch::SimBunch;
use super::view::CameraView;
use super::vineyard::VineyardWorld;
use crate::adapter::from_pose;
use crate::spec::{Bunch, Scene};

impl VineyardWorld {
    /// Read-only ground truth, for the operator model, the perception model and the
    /// judge (never for the on-board side, which gets [`Self::joint_state`],
    /// [`Self::ft_reading`] and [`Self::payload`] through its `Sensors`).
    pub fn truth(&self) -> Truth<'_> {
        Truth::new(self)
    }
}

/// A read-only view of the vineyard's true state.
#[derive(Clone, Copy)]
pub struct Truth<'a> {
    world: &'a VineyardWorld,
}

/// One bunch's true state.
#[derive(Clone, Copy)]
pub struct BunchTruth<'a> {
    bunch: &'a SimBunch,
    physics: &'a PhysicsWorld,
}

impl<'a> BunchTruth<'a> {
    /// Its description in the scene.
    pub fn spec(&self) -> &'a Bunch {
        &self.bunch.spec
    }

    /// Body pose in W (origin: the top of the peduncle).
    pub fn pose(&self) -> Isometry3<f64> {
        self.bunch.pose(self.physics)
    }

    /// Peduncle top and bottom in W.
    pub fn peduncle_w(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.bunch.peduncle_w(self.physics)
    }

    /// The true cut point in W.
    pub fn cut_point_w(&self) -> Vector3<f64> {
        self.bunch.cut_point_w(self.physics)
    }

    /// Centre of the berry cluster in W.
    pub fn cluster_center_w(&self) -> Vector3<f64> {
        self.bunch.cluster_center_w(self.physics)
    }

    /// Whether it still hangs from its cane.
    pub fn attached(&self) -> bool {
        self.bunch.attached()
    }

    /// Berry centres in W.
    pub fn berry_centres_w(&self) -> Vec<Vector3<f64>> {
        let x = self.pose();
        self.bunch
            .berry_centres
            .iter()
            .map(|c| (x * Point3::from(*c)).coords)
            .collect()
    }
}

impl<'a> Truth<'a> {
    pub(crate) fn new(world: &'a VineyardWorld) -> Self {
        Self { world }
    }

    pub(crate) fn physics(&self) -> &'a PhysicsWorld {
        self.world.physics()
    }

    pub(crate) fn sim_bunch(&self, i: usize) -> Option<&'a SimBunch> {
        self.world.bunches().get(i)
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.world.time_s()
    }

    /// The scene the world was built from.
    pub fn scene(&self) -> &'a Scene {
        self.world.scene()
    }

    /// Number of bunches (scene order).
    pub fn bunch_count(&self) -> usize {
        self.world.bunches().len()
    }

    /// Bunch `i`'s true state.
    pub fn bunch(&self, i: usize) -> Option<BunchTruth<'a>> {
        Some(BunchTruth {
            bunch: self.world.bunches().get(i)?,
            physics: self.physics(),
        })
    }

    /// Every bunch, in scene order.
    pub fn bunches(&self) -> impl Iterator<Item = BunchTruth<'a>> + 'a {
        let physics = self.physics();
        self.world
            .bunches()
            .iter()
            .map(move |bunch| BunchTruth { bunch, physics })
    }

    /// Pose in W of any robot frame (URDF link).
    pub fn frame_pose(&self, frame: &str) -> Option<Isometry3<f64>> {
        self.world.frame_pose(frame)
    }

    /// The TCP pose in W.
    pub fn tcp_pose(&self) -> Option<Isometry3<f64>> {
        self.world.tcp_pose()
    }

    /// Pose in W of the dynamic tool body, if the robot has a tool.
    pub fn tool_pose(&self) -> Option<Isometry3<f64>> {
        let tool = self.world.robot().tool()?;
        Some(from_pose(self.physics().bodies.get(tool.body)?.position()))
    }

    /// Pose in W of leaf `i`.
    pub fn leaf_pose(&self, i: usize) -> Option<Isometry3<f64>> {
        self.world.leaf_pose(i)
    }

    /// The bunch held by the gripper.
    pub fn held_bunch(&self) -> Option<usize> {
        self.world.held_bunch()
    }

    /// Whether bunch `i` rests inside the container.
    pub fn in_container(&self, i: usize) -> bool {
        i < self.bunch_count() && self.world.in_container(i)
    }

    /// Names of the robot's (fused) link bodies.
    pub fn link_names(&self) -> impl Iterator<Item = &'a str> + 'a {
        self.world.robot().link_names()
    }

    /// The fused body that carries URDF link `link`, and the link's pose in it.
    pub fn fused_link(&self, link: &str) -> Option<(&'a str, Isometry3<f64>)> {
        self.world.robot().fused_link(link)
    }

    /// Where a camera mounted on robot frame `frame` is, and what carries it.
    pub fn camera_view(&self, frame: &str) -> Option<CameraView> {
        self.world.camera_view(frame)
    }
}
