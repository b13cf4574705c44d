//! Making a URDF ready for Rapier: add the robot description's frames, resolve
//! `package://` mesh URIs, check every mesh can be read, fuse links held by fixed
//! joints into their moving parent, and take the tool's subtree out as one body with
//! its links' summed mass and inertia.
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

use nalgebra::{Isometry3, Matrix3, Vector3};

use vinebench_controller::model::{
    add_frames, joint_limits, urdf_pose as urdf_pose_of, FrameSpec, JointKind,
};

use crate::error::SimError;

/// Where each original link ended up: the fused link's name and the original link's
/// pose in it.
pub type LinkMap = HashMap<String, (String, Isometry3<f64>)>;

/// A subtree taken out of the robot to be simulated as one dynamic body (the tool).
#[derive(Debug, Clone)]
pub struct DetachedLink {
    /// The subtree fused into its root link: every link's collisions and visuals, and
    /// their summed mass and inertia (about the common centre of mass).
    pub link: urdf_rs::Link,
    /// The (fused) link its root was fixed to.
    pub parent: String,
    /// The root's pose in that link.
    pub offset: Isometry3<f64>,
    /// Every original link and frame of the subtree (the root included).
    pub members: Vec<String>,
}

/// A URDF prepared for Rapier.
#[derive(Debug, Clone)]
pub struct PreparedUrdf {
    /// The rewritten URDF (absolute mesh paths, fixed links fused, detached links
    /// removed).
    pub robot: urdf_rs::Robot,
    /// The same as text, for rapier3d-urdf (which reads it with its own urdf-rs).
    pub text: String,
    /// The subtrees taken out (see [`prepare`]'s `detach`).
    pub detached: Vec<DetachedLink>,
    /// The parsed original, with the added frames.
    pub original: urdf_rs::Robot,
    /// Original link → (fused link, pose in it). The links of a detached subtree map
    /// to the link it hangs from, as if it were rigid: the tool's frames (the TCP, a
    /// camera on the hand) are where the arm's kinematics puts them.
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

/// The package search path: the given folders, then those of `ROS_PACKAGE_PATH`,
/// then `VINEBENCH_EXAMPLE_ROBOT_DATA` (example-robot-data's `share/example-robot-data`
/// folder: the package `example-robot-data` itself).
pub fn package_search_path(extra: &[PathBuf]) -> Vec<PathBuf> {
    let mut path = extra.to_vec();
    if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
        path.extend(std::env::split_paths(&ros));
    }
    if let Some(erd) = std::env::var_os("VINEBENCH_EXAMPLE_ROBOT_DATA") {
        path.push(PathBuf::from(erd));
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

/// What the robot description changes in its URDF before it is prepared.
#[derive(Debug, Clone, Copy, Default)]
pub struct Additions<'a> {
    /// Frames to add.
    pub frames: &'a [FrameSpec],
    /// Links whose collision shapes are dropped (planning envelopes).
    pub envelope_links: &'a [String],
}

/// Reads and prepares `urdf_path`, with the `additions`. The subtrees rooted at the
/// `detach` links (the tool, whose body the F/T sensor weighs) are fused into their
/// roots and taken out, to be simulated as dynamic bodies; none of their joints may
/// keep moving. Movable joints for which `keep_moving` is false are frozen at
/// `frozen_position(name)` (a mimic joint where its leader's puts it; inside its
/// limits) and then fused like fixed joints: joints that are never commanded need no
/// body of their own.
pub fn prepare(
    urdf_path: &Path,
    additions: &Additions,
    search_path: &[PathBuf],
    detach: &[&str],
    keep_moving: impl Fn(&str) -> bool,
    frozen_position: impl Fn(&str) -> f64,
) -> Result<PreparedUrdf, SimError> {
    let text = crate::bundled::read_to_string(urdf_path).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: format!("cannot read: {e}"),
    })?;
    let mut original = urdf_rs::read_from_string(&text).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: format!("cannot parse: {e}"),
    })?;
    add_frames(&mut original, additions.frames, urdf_path).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: e.to_string(),
    })?;
    for name in additions.envelope_links {
        let link = original.links.iter_mut().find(|l| &l.name == name);
        let link = link.ok_or_else(|| SimError::Urdf {
            path: urdf_path.into(),
            problem: format!("envelope link `{name}` is not a link of the URDF"),
        })?;
        link.collision.clear();
    }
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
                crate::bundled::join(&base_dir, p)
            }
        };
        if crate::bundled::is_bundled(&resolved) {
            // rapier3d-urdf reads meshes from files; the bundle holds none.
            return Err(SimError::Urdf {
                path: urdf_path.into(),
                problem: format!(
                    "link `{link}`: mesh {} is not in the bundle (a bundled URDF uses \
                     primitives only)",
                    resolved.display()
                ),
            });
        }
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
        check_detachable(&robot, name, &keep_moving).map_err(|problem| SimError::Urdf {
            path: urdf_path.into(),
            problem,
        })?;
    }
    for joint in robot.joints.iter_mut() {
        let movable = matches!(
            joint.joint_type,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        );
        if movable && !keep_moving(&joint.name) {
            let q = frozen_at(joint, &frozen_position);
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
    let mut link_map = fuse_fixed_links(&mut robot, detach);
    let mut detached = Vec::new();
    for name in detach {
        if let (Some(ji), Some(li)) = (
            robot.joints.iter().position(|j| j.child.link == *name),
            robot.links.iter().position(|l| l.name == *name),
        ) {
            let joint = robot.joints.remove(ji);
            let link = robot.links.remove(li);
            let offset = urdf_pose_of(&joint.origin);
            let mut members = Vec::new();
            for (member, (target, pose)) in link_map.iter_mut() {
                if target == name {
                    *target = joint.parent.link.clone();
                    *pose = offset * *pose;
                    members.push(member.clone());
                }
            }
            members.sort();
            detached.push(DetachedLink {
                link,
                parent: joint.parent.link,
                offset,
                members,
            });
        }
    }
    let text = urdf_rs::write_to_string(&robot).map_err(|e| SimError::Urdf {
        path: urdf_path.into(),
        problem: format!("cannot rewrite: {e}"),
    })?;
    Ok(PreparedUrdf {
        robot,
        text,
        detached,
        original,
        link_map,
    })
}

/// Where a joint that is not commanded is frozen: at `frozen_position` of its name, or,
/// for a mimic joint (a gripper's second finger), where its leader's frozen position puts
/// it (`multiplier · q_leader + offset`); inside its own position limits either way, so
/// the frozen posture is one the robot can take.
fn frozen_at(joint: &urdf_rs::Joint, frozen_position: &impl Fn(&str) -> f64) -> f64 {
    let q = match &joint.mimic {
        Some(m) => {
            m.multiplier.unwrap_or(1.0) * frozen_position(&m.joint) + m.offset.unwrap_or(0.0)
        }
        None => frozen_position(&joint.name),
    };
    match joint_limits(joint) {
        Ok(l) => q.clamp(l.position_min, l.position_max),
        Err(_) => q,
    }
}

fn urdf_pose(x: &Isometry3<f64>) -> urdf_rs::Pose {
    let (r, p, y) = x.rotation.euler_angles();
    let t = x.translation.vector;
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.x, t.y, t.z]),
        rpy: urdf_rs::Vec3([r, p, y]),
    }
}

/// Whether the subtree rooted at `root` can be taken out as one body: the root hangs
/// on a fixed joint, and no joint below it keeps moving.
fn check_detachable(
    robot: &urdf_rs::Robot,
    root: &str,
    keep_moving: impl Fn(&str) -> bool,
) -> Result<(), String> {
    let held_fixed = robot
        .joints
        .iter()
        .any(|j| j.child.link == root && j.joint_type == urdf_rs::JointType::Fixed);
    if !held_fixed {
        return Err(format!(
            "tool link `{root}` must be held by a fixed joint to be simulated as a separate tool body"
        ));
    }
    let mut below = vec![root.to_string()];
    while let Some(link) = below.pop() {
        for joint in robot.joints.iter().filter(|j| j.parent.link == link) {
            let movable = joint.joint_type != urdf_rs::JointType::Fixed;
            if movable && keep_moving(&joint.name) {
                return Err(format!(
                    "joint `{}` lies in the tool's subtree under `{root}` and is commanded: \
                     the tool is one rigid body",
                    joint.name
                ));
            }
            below.push(joint.child.link.clone());
        }
    }
    Ok(())
}

/// `inertial` (in its link's frame) seen from a frame in which that link sits at
/// `offset`: the centre of mass moved, the tensor rotated.
fn inertial_in(
    offset: &Isometry3<f64>,
    inertial: &urdf_rs::Inertial,
) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let com_frame = offset * urdf_pose_of(&inertial.origin);
    let i = &inertial.inertia;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let r = com_frame.rotation.to_rotation_matrix();
    let rotated = r.matrix() * tensor * r.matrix().transpose();
    (inertial.mass.value, com_frame.translation.vector, rotated)
}

/// The sum of two bodies' mass properties (each mass, centre of mass and tensor about
/// it, in one frame) as one URDF inertial about the common centre of mass (parallel
/// axis theorem).
fn summed_inertial(
    a: (f64, Vector3<f64>, Matrix3<f64>),
    b: (f64, Vector3<f64>, Matrix3<f64>),
) -> urdf_rs::Inertial {
    let mass = a.0 + b.0;
    let com = if mass > 0.0 {
        (a.1 * a.0 + b.1 * b.0) / mass
    } else {
        Vector3::zeros()
    };
    let shifted = |(m, c, i): (f64, Vector3<f64>, Matrix3<f64>)| {
        let d: Vector3<f64> = c - com;
        i + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
    };
    let t = shifted(a) + shifted(b);
    urdf_rs::Inertial {
        origin: urdf_rs::Pose {
            xyz: urdf_rs::Vec3([com.x, com.y, com.z]),
            rpy: urdf_rs::Vec3([0.0; 3]),
        },
        mass: urdf_rs::Mass { value: mass },
        inertia: urdf_rs::Inertia {
            ixx: t[(0, 0)],
            ixy: t[(0, 1)],
            ixz: t[(0, 2)],
            iyy: t[(1, 1)],
            iyz: t[(1, 2)],
            izz: t[(2, 2)],
        },
    }
}

/// The links of the subtrees rooted at `roots`, roots included.
fn subtree_links(robot: &urdf_rs::Robot, roots: &[&str]) -> Vec<String> {
    let mut links: Vec<String> = roots.iter().map(|r| r.to_string()).collect();
    let mut k = 0;
    while k < links.len() {
        let children = robot.joints.iter().filter(|j| j.parent.link == links[k]);
        let children: Vec<String> = children.map(|j| j.child.link.clone()).collect();
        links.extend(children);
        k += 1;
    }
    links
}

/// Moves every link attached by a fixed joint (and not in `keep_separate`) into its
/// parent: its visuals and collisions with composed origins, its child joints
/// re-rooted. Inside the `keep_separate` subtrees (the tool, a dynamic body) its mass
/// and inertia are added to the parent's; elsewhere they are dropped (the links are
/// kinematic). Returns where every link went.
fn fuse_fixed_links(robot: &mut urdf_rs::Robot, keep_separate: &[&str]) -> LinkMap {
    let weighed = subtree_links(robot, keep_separate);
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
            if weighed.contains(&parent) {
                parent_link.inertial = summed_inertial(
                    inertial_in(&Isometry3::identity(), &parent_link.inertial),
                    inertial_in(&offset, &child_link.inertial),
                );
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn point_mass(x: f64) -> (f64, Vector3<f64>, Matrix3<f64>) {
        (1.0, Vector3::new(x, 0.0, 0.0), Matrix3::zeros())
    }

    #[test]
    fn two_point_masses_sum_about_their_common_centre() {
        let sum = summed_inertial(point_mass(0.1), point_mass(-0.1));
        assert_eq!(sum.mass.value, 2.0);
        assert!(sum.origin.xyz.0.iter().all(|v| v.abs() < 1e-15));
        let i = &sum.inertia;
        assert!(
            i.ixx.abs() < 1e-15,
            "no inertia about the line of the masses"
        );
        assert!((i.iyy - 0.02).abs() < 1e-15 && (i.izz - 0.02).abs() < 1e-15);
        assert!(i.ixy.abs() + i.ixz.abs() + i.iyz.abs() < 1e-15);
    }

    #[test]
    fn a_link_seen_from_its_parent_is_moved_and_rotated() {
        let inertial = urdf_rs::Inertial {
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3([0.0, 0.0, 0.1]),
                rpy: urdf_rs::Vec3([0.0; 3]),
            },
            mass: urdf_rs::Mass { value: 2.0 },
            inertia: urdf_rs::Inertia {
                ixx: 1.0,
                ixy: 0.0,
                ixz: 0.0,
                iyy: 2.0,
                iyz: 0.0,
                izz: 3.0,
            },
        };
        // The child sits 1 m along the parent's y, turned a quarter about z.
        let offset = Isometry3::new(
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::z() * std::f64::consts::FRAC_PI_2,
        );
        let (m, com, tensor) = inertial_in(&offset, &inertial);
        assert_eq!(m, 2.0);
        assert!((com - Vector3::new(0.0, 1.0, 0.1)).norm() < 1e-12);
        // A quarter turn about z swaps the x and y moments.
        assert!((tensor[(0, 0)] - 2.0).abs() < 1e-12 && (tensor[(1, 1)] - 1.0).abs() < 1e-12);
        assert!((tensor[(2, 2)] - 3.0).abs() < 1e-12);
    }
}
