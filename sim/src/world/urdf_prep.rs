//! Making a URDF ready for Rapier: resolve `package://` mesh URIs, check every mesh can
//! be read, and fuse links held by fixed joints into their moving parent.
//!
//! rapier3d-urdf joins a `package://` URI onto the mesh folder and silently loads
//! nothing (docs/ARCHITECTURE.md §9), so URIs are resolved here against a package search path
//! (the scenario's, then `ROS_PACKAGE_PATH`), and a mesh that cannot be found or read
//! is an error naming the mesh and its link. Fusing fixed links (sensor frames, covers,
//! tool flanges…) into the moving link that carries them leaves one rigid body per
//! moving link — the robot is driven kinematically, so nothing is lost — and is what
//! makes a 130-link third-party robot simulate ten times faster.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

use vinebench_controller::model::{urdf_pose as urdf_pose_of, JointKind};

use crate::error::SimError;

/// Where each original link ended up: the fused link's name and the original link's
/// pose in it.
pub type LinkMap = HashMap<String, (String, Isometry3<f64>)>;

/// A link taken out of the robot to be simulated as its own dynamic body (the tool).
#[derive(Debug, Clone)]
pub struct DetachedLink {
    /// The URDF link (its collisions, visuals and inertial).
    pub link: urdf_rs::Link,
    /// The (fused) link it was fixed to.
    pub parent: String,
    /// Its pose in that link.
    pub offset: Isometry3<f64>,
}

/// A URDF prepared for Rapier.
#[derive(Debug, Clone)]
pub struct PreparedUrdf {
    /// The rewritten URDF text (absolute mesh paths, fixed links fused, detached links
    /// removed).
    pub text: String,
    /// The links taken out (see [`prepare`]'s `detach`).
    pub detached: Vec<DetachedLink>,
    /// The parsed original.
    pub original: urdf_rs::Robot,
    /// Original link → (fused link, pose in it).
    pub link_map: LinkMap,
}

/// Finds `package://NAME/rest` under the search path: `DIR/NAME/rest` or, when DIR is
/// itself the package folder, `DIR/rest`.
pub fn resolve_package_uri(uri: &str, search_path: &[PathBuf]) -> Option<PathBuf> {
    let rest = uri.strip_prefix("package://")?;
    let (name, file) = rest.split_once('/')?;
    search_path.iter().find_map(|dir| {
        let nested = dir.join(name).join(file);
        if nested.exists() {
            return Some(nested);
        }
        (dir.file_name().is_some_and(|d| d == name) && dir.join(file).exists())
            .then(|| dir.join(file))
    })
}

/// The package search path: the given folders, then those of `ROS_PACKAGE_PATH`.
pub fn package_search_path(extra: &[PathBuf]) -> Vec<PathBuf> {
    let mut path = extra.to_vec();
    if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
        path.extend(std::env::split_paths(&ros));
    }
    path
}

fn mesh_filenames(robot: &mut urdf_rs::Robot) -> impl Iterator<Item = (String, &mut String)> {
    robot.links.iter_mut().flat_map(|link| {
        let name = link.name.clone();
        let visuals = link.visual.iter_mut().map(|v| &mut v.geometry);
        let collisions = link.collision.iter_mut().map(|c| &mut c.geometry);
        visuals.chain(collisions).filter_map(move |g| match g {
            urdf_rs::Geometry::Mesh { filename, .. } => Some((name.clone(), filename)),
            _ => None,
        })
    })
}

/// Reads and prepares `urdf_path`. The `detach` links (the tool, whose body the F/T
/// sensor weighs) are not fused but taken out, to be simulated as dynamic bodies.
/// Movable joints for which `keep_moving` is false are frozen at `frozen_position(name)`
/// and then fused like fixed joints: a kinematic multibody costs Rapier a full
/// mass-matrix update per step whatever moves, so joints that are never commanded
/// should not be in it.
pub fn prepare(
    urdf_path: &Path,
    search_path: &[PathBuf],
    detach: &[&str],
    keep_moving: impl Fn(&str) -> bool,
    frozen_position: impl Fn(&str) -> f64,
) -> Result<PreparedUrdf, SimError> {
    let text = std::fs::read_to_string(urdf_path).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: format!("cannot read: {e}"),
    })?;
    let original = urdf_rs::read_from_string(&text).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: format!("cannot parse: {e}"),
    })?;
    let base_dir = urdf_path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut robot = original.clone();

    for (link, filename) in mesh_filenames(&mut robot) {
        let resolved = if filename.starts_with("package://") {
            resolve_package_uri(filename, search_path).ok_or_else(|| SimError::Urdf {
                path: urdf_path.into(),
                problem: format!(
                    "link `{link}`: mesh `{filename}` not found on the package path {search_path:?} \
                     (set the scenario's package path or ROS_PACKAGE_PATH)"
                ),
            })?
        } else {
            let p = Path::new(filename.strip_prefix("file://").unwrap_or(filename));
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base_dir.join(p)
            }
        };
        std::fs::File::open(&resolved).map_err(|e| SimError::Urdf {
            path: urdf_path.into(),
            problem: format!(
                "link `{link}`: cannot read mesh {}: {e}",
                resolved.display()
            ),
        })?;
        *filename = resolved.to_string_lossy().into_owned();
    }

    for name in detach {
        let fixed_child = robot
            .joints
            .iter()
            .any(|j| j.child.link == *name && j.joint_type == urdf_rs::JointType::Fixed);
        let leaf = !robot.joints.iter().any(|j| j.parent.link == *name);
        if !fixed_child || !leaf {
            return Err(SimError::Urdf {
                path: urdf_path.into(),
                problem: format!("link `{name}` must be a leaf held by a fixed joint to be simulated as a separate tool body"),
            });
        }
    }
    for joint in robot.joints.iter_mut() {
        let movable = matches!(
            joint.joint_type,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        );
        if movable && !keep_moving(&joint.name) {
            let q = frozen_position(&joint.name);
            let axis = nalgebra::Vector3::from(joint.axis.xyz.0);
            let Some(axis) = nalgebra::Unit::try_new(axis, 1e-9) else {
                continue;
            };
            let kind = if joint.joint_type == urdf_rs::JointType::Prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            };
            let motion = kind.displacement(&axis, q);
            joint.origin = urdf_pose(&(urdf_pose_of(&joint.origin) * motion));
            joint.joint_type = urdf_rs::JointType::Fixed;
        }
    }
    let link_map = fuse_fixed_links(&mut robot, detach);
    let mut detached = Vec::new();
    for name in detach {
        if let (Some(ji), Some(li)) = (
            robot.joints.iter().position(|j| j.child.link == *name),
            robot.links.iter().position(|l| l.name == *name),
        ) {
            let joint = robot.joints.remove(ji);
            let link = robot.links.remove(li);
            detached.push(DetachedLink {
                link,
                parent: joint.parent.link,
                offset: urdf_pose_of(&joint.origin),
            });
        }
    }
    let text = urdf_rs::write_to_string(&robot).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: format!("cannot rewrite: {e}"),
    })?;
    Ok(PreparedUrdf {
        text,
        detached,
        original,
        link_map,
    })
}

fn urdf_pose(x: &Isometry3<f64>) -> urdf_rs::Pose {
    let (r, p, y) = x.rotation.euler_angles();
    let t = x.translation.vector;
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.x, t.y, t.z]),
        rpy: urdf_rs::Vec3([r, p, y]),
    }
}

/// Moves every link attached by a fixed joint (and not in `keep_separate`) into its
/// parent: its visuals and collisions with composed origins, its child joints
/// re-rooted. Inertia is dropped with it (the robot's links are kinematic). Returns
/// where every link went.
fn fuse_fixed_links(robot: &mut urdf_rs::Robot, keep_separate: &[&str]) -> LinkMap {
    let mut map: LinkMap = robot
        .links
        .iter()
        .map(|l| (l.name.clone(), (l.name.clone(), Isometry3::identity())))
        .collect();
    let fusable = |j: &urdf_rs::Joint| {
        j.joint_type == urdf_rs::JointType::Fixed && !keep_separate.contains(&j.child.link.as_str())
    };
    while let Some(ji) = robot.joints.iter().position(fusable) {
        let joint = robot.joints.remove(ji);
        let (parent, child) = (joint.parent.link.clone(), joint.child.link.clone());
        let offset = urdf_pose_of(&joint.origin);
        let Some(ci) = robot.links.iter().position(|l| l.name == child) else {
            continue;
        };
        let child_link = robot.links.remove(ci);
        if let Some(parent_link) = robot.links.iter_mut().find(|l| l.name == parent) {
            for mut v in child_link.visual {
                v.origin = urdf_pose(&(offset * urdf_pose_of(&v.origin)));
                parent_link.visual.push(v);
            }
            for mut c in child_link.collision {
                c.origin = urdf_pose(&(offset * urdf_pose_of(&c.origin)));
                parent_link.collision.push(c);
            }
        }
        for j in robot.joints.iter_mut().filter(|j| j.parent.link == child) {
            j.parent.link = parent.clone();
            j.origin = urdf_pose(&(offset * urdf_pose_of(&j.origin)));
        }
        for (target, pose) in map.values_mut() {
            if *target == child {
                *target = parent.clone();
                *pose = offset * *pose;
            }
        }
    }
    map
}
