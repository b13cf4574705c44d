//! The URDF as a tree of links and joints, for the doctor's questions: which joints
//! move a link, which link a frame is fixed to, the path between two links, a subtree.

use std::collections::HashMap;

use urdf_rs::{Joint, JointType, Robot};

/// A URDF's parent/child structure (links by name).
pub struct UrdfTree<'a> {
    /// The parsed URDF.
    pub robot: &'a Robot,
    /// Child link → the joint that has it as child.
    parent: HashMap<&'a str, &'a Joint>,
    /// Parent link → the joints that have it as parent, in the file's order.
    children: HashMap<&'a str, Vec<&'a Joint>>,
}

/// Whether a joint moves (anything but `fixed`).
pub fn movable(joint: &Joint) -> bool {
    joint.joint_type != JointType::Fixed
}

impl<'a> UrdfTree<'a> {
    /// The tree of `robot` (a link that is the child of two joints keeps the first).
    pub fn new(robot: &'a Robot) -> Self {
        let mut parent = HashMap::new();
        let mut children: HashMap<&str, Vec<&Joint>> = HashMap::new();
        for j in &robot.joints {
            parent.entry(j.child.link.as_str()).or_insert(j);
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        Self {
            robot,
            parent,
            children,
        }
    }

    /// Whether `name` is a link (or an added frame) of the URDF.
    pub fn has_link(&self, name: &str) -> bool {
        self.robot.links.iter().any(|l| l.name == name)
    }

    /// The joint called `name`.
    pub fn joint(&self, name: &str) -> Option<&'a Joint> {
        self.robot.joints.iter().find(|j| j.name == name)
    }

    /// The links that are no joint's child (the base of a robot; more than one for a
    /// URDF that is a forest).
    pub fn roots(&self) -> Vec<&'a str> {
        self.robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !self.parent.contains_key(l))
            .collect()
    }

    /// The joints from the root down to `link`, root first.
    pub fn joints_above(&self, link: &str) -> Vec<&'a Joint> {
        let mut joints = Vec::new();
        let mut at = link;
        while let Some(j) = self.parent.get(at) {
            // A malformed URDF with a cycle must not loop forever.
            if joints.len() > self.robot.joints.len() {
                break;
            }
            joints.push(*j);
            at = j.parent.link.as_str();
        }
        joints.reverse();
        joints
    }

    /// The link `link` is rigidly fixed to: up through fixed joints to the child of the
    /// nearest movable joint (or the root).
    pub fn carrier(&self, link: &'a str) -> &'a str {
        let mut at = link;
        for _ in 0..=self.robot.joints.len() {
            match self.parent.get(at) {
                Some(j) if !movable(j) => at = j.parent.link.as_str(),
                _ => break,
            }
        }
        at
    }

    /// The joints from `base` down to `tip`, when `tip` lies below `base`.
    pub fn path(&self, base: &str, tip: &str) -> Option<Vec<&'a Joint>> {
        let above = self.joints_above(tip);
        if base == tip {
            return Some(Vec::new());
        }
        let start = above.iter().position(|j| j.parent.link == base)?;
        Some(above[start..].to_vec())
    }

    /// The joints whose parent is `link`.
    pub fn children_of(&self, link: &str) -> &[&'a Joint] {
        self.children.get(link).map_or(&[], Vec::as_slice)
    }

    /// Every link of the subtree rooted at `root` (itself first).
    pub fn subtree(&self, root: &'a str) -> Vec<&'a str> {
        let mut links = vec![root];
        let mut i = 0;
        while i < links.len() && links.len() <= self.robot.links.len() {
            for j in self.children_of(links[i]) {
                links.push(j.child.link.as_str());
            }
            i += 1;
        }
        links
    }

    /// [`Self::subtree`] for a root name not borrowed from the URDF.
    pub fn subtree_owned(&self, root: &str) -> Vec<&'a str> {
        match self.robot.links.iter().find(|l| l.name == root) {
            Some(l) => self.subtree(l.name.as_str()),
            None => Vec::new(),
        }
    }

    /// The movable joints of the subtree rooted at `root`.
    pub fn movable_below(&self, root: &'a str) -> usize {
        self.subtree(root)
            .iter()
            .flat_map(|l| self.children_of(l))
            .filter(|j| movable(j))
            .count()
    }

    /// The links reachable from `root` through fixed joints only (itself first): the
    /// frames rigid with it.
    pub fn rigid_with(&self, root: &'a str) -> Vec<&'a str> {
        let mut links = vec![root];
        let mut i = 0;
        while i < links.len() && links.len() <= self.robot.links.len() {
            for j in self.children_of(links[i]) {
                if !movable(j) {
                    links.push(j.child.link.as_str());
                }
            }
            i += 1;
        }
        links
    }

    /// The leaf links (no joint below them).
    pub fn leaves(&self) -> Vec<&'a str> {
        self.robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| self.children_of(l).is_empty())
            .collect()
    }
}

/// Words in link names that mark a camera frame.
const CAMERA_WORDS: [&str; 8] = [
    "camera",
    "optical",
    "rgb",
    "depth",
    "xtion",
    "realsense",
    "kinect",
    "cam_",
];

/// The URDF's links that look like camera frames.
pub fn camera_candidates(robot: &urdf_rs::Robot) -> Vec<&str> {
    robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| {
            let n = n.to_lowercase();
            CAMERA_WORDS.iter().any(|w| n.contains(w))
        })
        .collect()
}

/// The summed mass of the links of the subtree rooted at `root`, kg.
pub fn subtree_mass_kg(tree: &UrdfTree, root: &str) -> f64 {
    tree.subtree_owned(root)
        .iter()
        .filter_map(|l| tree.robot.links.iter().find(|k| &k.name == l))
        .map(|l| l.inertial.mass.value)
        .filter(|m| m.is_finite())
        .sum()
}
