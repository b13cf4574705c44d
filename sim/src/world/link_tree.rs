//! Forward kinematics of the prepared URDF's whole link tree, in f64: where every link
//! body must be for joint positions q.
//!
//! The robot is driven kinematically (the actuation integrates q̇ itself), so it needs
//! no dynamics: each link is a kinematic rigid body posed from these poses every physics
//! step. A Rapier multibody did the same work with a mass-matrix update per step, which
//! was a third of a whole closed-loop run.

use nalgebra::{Isometry3, Unit, Vector3};
use vinebench_controller::model::{joint_limits, urdf_pose, JointKind, JointLimits};

/// One movable joint of the tree.
#[derive(Debug, Clone)]
pub(crate) struct TreeJoint {
    /// URDF joint name.
    pub name: String,
    /// Position, velocity and effort limits (infinite where the URDF gives none).
    pub limits: JointLimits,
    axis: Unit<Vector3<f64>>,
    kind: JointKind,
}

/// One link: where it hangs in its parent, and by which joint.
#[derive(Debug, Clone)]
struct Node {
    parent: Option<usize>,
    /// The joint frame in the parent link's frame.
    origin: Isometry3<f64>,
    /// The movable joint (index into [`LinkTree::joints`]); None: fixed to the parent.
    joint: Option<usize>,
}

/// The link tree of a URDF, links in root-to-leaf order.
#[derive(Debug, Clone)]
pub(crate) struct LinkTree {
    /// Link names, in the tree's order (parents before children).
    pub links: Vec<String>,
    /// Movable joints, in the tree's order.
    pub joints: Vec<TreeJoint>,
    nodes: Vec<Node>,
}

impl LinkTree {
    /// The tree of `robot`: one root, every other link the child of exactly one joint.
    pub fn new(robot: &urdf_rs::Robot) -> Result<Self, String> {
        let child_of = |link: &str| robot.joints.iter().find(|j| j.child.link == link);
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| child_of(l).is_none())
            .collect();
        let [root] = roots[..] else {
            return Err(format!("the URDF must have one root link, found {roots:?}"));
        };
        let mut tree = Self {
            links: vec![root.to_owned()],
            joints: Vec::new(),
            nodes: vec![Node {
                parent: None,
                origin: Isometry3::identity(),
                joint: None,
            }],
        };
        // Breadth first from the root: every parent is placed before its children.
        let mut next = 0;
        while next < tree.links.len() {
            let parent = tree.links[next].clone();
            for joint in robot.joints.iter().filter(|j| j.parent.link == parent) {
                tree.add_child(next, joint)?;
            }
            next += 1;
        }
        if tree.links.len() != robot.links.len() {
            return Err("the URDF's links do not form one tree".into());
        }
        Ok(tree)
    }

    fn add_child(&mut self, parent: usize, joint: &urdf_rs::Joint) -> Result<(), String> {
        use urdf_rs::JointType;
        let kind = match joint.joint_type {
            JointType::Revolute | JointType::Continuous => Some(JointKind::Revolute),
            JointType::Prismatic => Some(JointKind::Prismatic),
            JointType::Fixed => None,
            ref other => {
                return Err(format!(
                    "joint `{}`: type {other:?} is not supported (fixed, revolute, continuous, prismatic)",
                    joint.name
                ))
            }
        };
        let joint_index = match kind {
            Some(kind) => {
                let axis = Unit::try_new(Vector3::from(joint.axis.xyz.0), 1e-9)
                    .ok_or_else(|| format!("joint `{}` has a zero axis", joint.name))?;
                let limits = joint_limits(joint).unwrap_or(JointLimits {
                    position_min: f64::NEG_INFINITY,
                    position_max: f64::INFINITY,
                    velocity_max: f64::INFINITY,
                    effort_max: f64::INFINITY,
                });
                self.joints.push(TreeJoint {
                    name: joint.name.clone(),
                    limits,
                    axis,
                    kind,
                });
                Some(self.joints.len() - 1)
            }
            None => None,
        };
        self.links.push(joint.child.link.clone());
        self.nodes.push(Node {
            parent: Some(parent),
            origin: urdf_pose(&joint.origin),
            joint: joint_index,
        });
        Ok(())
    }

    /// Every link's pose in W for the base (root) at `x_w_root` and joint positions `q`
    /// (one per [`Self::joints`]), written into `poses` (resized to the links).
    pub fn poses_into(
        &self,
        x_w_root: &Isometry3<f64>,
        q: &[f64],
        poses: &mut Vec<Isometry3<f64>>,
    ) {
        poses.clear();
        for node in &self.nodes {
            let parent = node.parent.map_or(*x_w_root, |p| poses[p]);
            let joint_frame = parent * node.origin;
            let pose = match node.joint {
                Some(j) => {
                    let joint = &self.joints[j];
                    joint_frame * joint.kind.displacement(&joint.axis, q[j])
                }
                None => joint_frame,
            };
            poses.push(pose);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const URDF: &str = r#"<robot name="t">
      <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
      <joint name="lift" type="prismatic"><parent link="base"/><child link="a"/>
        <origin xyz="0 0 1"/><axis xyz="0 0 1"/><limit lower="0" upper="0.5" velocity="0.1" effort="1"/></joint>
      <joint name="turn" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
      <joint name="tip" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0.5 0 0"/></joint>
    </robot>"#;

    #[test]
    fn poses_compose_origins_and_joint_motions() {
        let robot = urdf_rs::read_from_string(URDF).unwrap();
        let tree = LinkTree::new(&robot).unwrap();
        assert_eq!(tree.links, ["base", "a", "b", "c"]);
        assert_eq!(tree.joints.len(), 2);
        assert_eq!(tree.joints[0].limits.position_max, 0.5);
        let mut poses = Vec::new();
        let base = Isometry3::translation(0.0, 0.0, 0.1);
        tree.poses_into(&base, &[0.2, std::f64::consts::FRAC_PI_2], &mut poses);
        let tip = poses[3].translation.vector;
        // Lifted to z = 0.1 + 1 + 0.2, turned a quarter so the 0.5 m tip points along +y.
        assert!((tip - Vector3::new(1.0, 0.5, 1.3)).norm() < 1e-12, "{tip}");
    }

    #[test]
    fn a_second_root_is_an_error() {
        let text = URDF.replace(
            "<link name=\"c\"/>",
            "<link name=\"c\"/><link name=\"stray\"/>",
        );
        let robot = urdf_rs::read_from_string(&text).unwrap();
        let error = LinkTree::new(&robot).unwrap_err();
        assert!(error.contains("one root"), "{error}");
    }
}
