//! The world's collision groups: who touches whom, and what camera rays see. The
//! world owns them; the robot, the vineyard and the camera's ray filter
//! ([`super::view::CameraView`]) read them here.

use rapier3d::prelude::*;

// Collision groups: the kinematic robot and the tool never touch each other; leaves do
// not touch leaves or the static scene (they overlap by design).
/// The robot's links.
pub(crate) const G_ROBOT: Group = Group::GROUP_1;
/// The tool.
pub(crate) const G_TOOL: Group = Group::GROUP_2;
/// Leaves.
pub(crate) const G_LEAF: Group = Group::GROUP_3;
/// Peduncles and berries.
pub(crate) const G_BUNCH: Group = Group::GROUP_4;
/// The pergola, the canes, the tendrils and the container.
pub(crate) const G_STATIC: Group = Group::GROUP_5;
/// Contact proxies that cameras must not see.
pub(crate) const G_PROXY: Group = Group::GROUP_6;
/// What camera rays belong to: only camera-visible sensors list it in their filter.
pub(crate) const G_CAMERA: Group = Group::GROUP_7;
/// The parts of a bunch that touch things: peduncle and berry proxy.
pub(crate) const BUNCH_SOLIDS: Group = G_BUNCH.union(G_PROXY);
/// What a bunch touches.
pub(crate) const BUNCH_INTERACTS: Group = G_ROBOT
    .union(G_TOOL)
    .union(G_LEAF)
    .union(G_BUNCH)
    .union(G_PROXY)
    .union(G_STATIC);

pub(crate) fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}
