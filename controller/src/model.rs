//! The immutable robot model: one serial chain (base link → tip frame) cut out of a URDF.
//!
//! Any URDF loads: links and joints off the chain are ignored, fixed joints on the path
//! are folded into the next moving joint's origin, and a movable joint on the path that
//! mimics a chain joint (`<mimic joint=… multiplier=… offset=…/>`) moves as
//! `q_mimic = multiplier · q_leader + offset`. Mesh file names are never opened here, so
//! `package://` URIs cannot break loading.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::{ControllerError, Result};

/// Which joints form the chain, from the base link to the tip (TCP) link.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ChainSpec {
    /// Link the Jacobian and all poses are expressed in (frame B).
    pub base_link: String,
    /// Link at the chain's end (frame E, the TCP).
    pub tip_link: String,
    /// The actuated joints, in the order of the joint vector q (base → tip).
    pub joints: Vec<String>,
}

impl ChainSpec {
    /// The paper's harvesting chain on vinebench's own robot: torso lift + yaw + the
    /// seven right-arm joints (n = 9), from `base_link` to `right_tcp`.
    pub fn vinebench_right_arm() -> Self {
        let mut joints = vec![
            "torso_lift_joint".to_string(),
            "torso_yaw_joint".to_string(),
        ];
        joints.extend((1..=7).map(|i| format!("arm_right_{i}_joint")));
        Self {
            base_link: "base_link".into(),
            tip_link: "right_tcp".into(),
            joints,
        }
    }
}

/// A frame a robot description adds to its URDF: a massless link fixed to `parent` at
/// `xyz`/`rpy` (URDF conventions). Used for what a URDF lacks, such as a camera
/// mounted on a third-party hand; the controller and the plant both add it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct FrameSpec {
    /// Name of the new frame (must not be a link of the URDF).
    pub name: String,
    /// The link (or earlier added frame) it is fixed to.
    pub parent: String,
    /// Position in the parent, m.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Fixed-axis roll, pitch, yaw in the parent, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// Reads and parses a URDF file and adds the robot description's frames to it (parse
/// once, then cut every chain of the robot from it with [`RobotModel::from_urdf`]; a
/// chain's tip or camera may be an added frame).
pub fn read_urdf_with_frames(path: &Path, frames: &[FrameSpec]) -> Result<urdf_rs::Robot> {
    let text = std::fs::read_to_string(path).map_err(|source| ControllerError::UrdfRead {
        path: path.to_path_buf(),
        source,
    })?;
    parse_urdf_with_frames(&text, path, frames)
}

/// [`read_urdf_with_frames`] for URDF text already read (from a file, or from memory:
/// a robot bundled in the binary); `source` names it in errors.
pub fn parse_urdf_with_frames(
    text: &str,
    source: &Path,
    frames: &[FrameSpec],
) -> Result<urdf_rs::Robot> {
    let mut robot = urdf_rs::read_from_string(text).map_err(|e| ControllerError::UrdfParse {
        path: source.to_path_buf(),
        message: e.to_string(),
    })?;
    add_frames(&mut robot, frames, source)?;
    Ok(robot)
}

/// Adds `frames` to a parsed URDF as massless links on fixed joints named
/// `<frame>_joint`, in order (a frame may hang from an earlier one). Errors name the
/// frame: an unknown parent, a name already taken, a non-finite pose.
pub fn add_frames(robot: &mut urdf_rs::Robot, frames: &[FrameSpec], source: &Path) -> Result<()> {
    for frame in frames {
        let fail = |problem: String| ControllerError::AddedFrame {
            path: source.to_path_buf(),
            frame: frame.name.clone(),
            problem,
        };
        if robot.links.iter().any(|l| l.name == frame.name) {
            return Err(fail("the URDF already has a link of that name".into()));
        }
        if !robot.links.iter().any(|l| l.name == frame.parent) {
            return Err(fail(format!(
                "no link named `{}` to fix it to",
                frame.parent
            )));
        }
        if !frame.xyz.iter().chain(&frame.rpy).all(|v| v.is_finite()) {
            return Err(fail("its xyz and rpy must be finite".into()));
        }
        robot.links.push(urdf_rs::Link {
            name: frame.name.clone(),
            inertial: Default::default(),
            visual: Vec::new(),
            collision: Vec::new(),
        });
        robot.joints.push(urdf_rs::Joint {
            name: format!("{}_joint", frame.name),
            joint_type: urdf_rs::JointType::Fixed,
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3(frame.xyz),
                rpy: urdf_rs::Vec3(frame.rpy),
            },
            parent: urdf_rs::LinkName {
                link: frame.parent.clone(),
            },
            child: urdf_rs::LinkName {
                link: frame.name.clone(),
            },
            axis: Default::default(),
            limit: Default::default(),
            calibration: None,
            dynamics: None,
            mimic: None,
            safety_controller: None,
        });
    }
    Ok(())
}

/// Position, velocity and effort limits of one chain joint. Infinite where the URDF
/// gives none (continuous joints, or a velocity/effort of 0, which URDFs use for "unset").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position, rad or m.
    pub position_min: f64,
    /// Highest position, rad or m.
    pub position_max: f64,
    /// Largest speed |q̇|, rad/s or m/s.
    pub velocity_max: f64,
    /// Largest effort, N·m or N.
    pub effort_max: f64,
}

/// How a segment's joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (revolute and continuous URDF joints).
    Revolute,
    /// Translation along the axis.
    Prismatic,
}

impl JointKind {
    /// The child's displacement in the joint frame at joint value `value` (rad or m)
    /// about or along the unit `axis`.
    pub fn displacement(self, axis: &Unit<Vector3<f64>>, value: f64) -> Isometry3<f64> {
        match self {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(axis, value),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(axis.into_inner() * value),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// One moving joint of the path with everything rigid before it folded into `origin`.
#[derive(Debug, Clone)]
pub(crate) struct Segment {
    /// URDF name of the joint.
    pub name: String,
    /// Pose of the joint frame in the previous segment's child-link frame.
    pub origin: Isometry3<f64>,
    pub kind: JointKind,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Index into q of the coordinate driving this joint.
    pub coordinate: usize,
    /// `q_joint = multiplier · q[coordinate] + offset` (1 and 0 unless a mimic joint).
    pub multiplier: f64,
    pub offset: f64,
}

/// A link or frame rigidly attached to the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FrameId(pub(crate) usize);

#[derive(Debug, Clone)]
pub(crate) struct AttachedFrame {
    /// Number of segments between the base and the link the frame is fixed to.
    pub after_segments: usize,
    /// Pose of the frame in that link.
    pub offset: Isometry3<f64>,
}

/// Immutable kinematic model of one chain. Build it once; compute a
/// [`Kinematics`](crate::kinematics::Kinematics) from it every tick.
#[derive(Debug, Clone)]
pub struct RobotModel {
    source: PathBuf,
    robot_name: String,
    spec: ChainSpec,
    limits: Vec<JointLimits>,
    pub(crate) segments: Vec<Segment>,
    pub(crate) frames: Vec<AttachedFrame>,
    frame_names: HashMap<String, FrameId>,
    tip: FrameId,
}

/// URDF `xyz` + `rpy` (fixed-axis roll, pitch, yaw: R = Rz·Ry·Rx) as an isometry.
pub fn urdf_pose(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

impl RobotModel {
    /// Reads a URDF file and cuts out the chain.
    pub fn from_urdf_file(path: impl AsRef<Path>, spec: &ChainSpec) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::UrdfRead {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&text, path, spec)
    }

    /// Parses URDF text; `source` names it in errors (a file path, or e.g. `<inline>`).
    pub fn from_urdf_str(text: &str, source: impl AsRef<Path>, spec: &ChainSpec) -> Result<Self> {
        let source = source.as_ref().to_path_buf();
        let robot = urdf_rs::read_from_string(text).map_err(|e| ControllerError::UrdfParse {
            path: source.clone(),
            message: e.to_string(),
        })?;
        Self::from_urdf(&robot, source, spec)
    }

    /// Builds the model from an already parsed URDF.
    pub fn from_urdf(robot: &urdf_rs::Robot, source: PathBuf, spec: &ChainSpec) -> Result<Self> {
        let tree = Tree::new(robot, &source)?;
        let cut = ChainCut {
            robot,
            source: &source,
            spec,
        };
        let path_joints = cut.path(&tree)?;
        let limits = cut.listed_joint_limits(&path_joints)?;
        let (segments, attached) = cut.segments(&path_joints)?;
        let (frames, frame_names) = attached_frames(robot, &tree, attached);
        let tip = frame_names[&spec.tip_link];
        Ok(Self {
            source,
            robot_name: robot.name.clone(),
            spec: spec.clone(),
            limits,
            segments,
            frames,
            frame_names,
            tip,
        })
    }

    /// The chain's degrees of freedom n (length of q).
    pub fn dof(&self) -> usize {
        self.spec.joints.len()
    }

    /// The chain this model was built for.
    pub fn chain(&self) -> &ChainSpec {
        &self.spec
    }

    /// Names of the joints of q, in order.
    pub fn joint_names(&self) -> &[String] {
        &self.spec.joints
    }

    /// Limits of every joint of q, in order.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    /// How each coordinate of q moves (rad for a revolute joint, m for a prismatic
    /// one), in order: the kind of the first joint it drives.
    pub fn coordinate_kinds(&self) -> Vec<JointKind> {
        (0..self.dof())
            .map(|i| {
                self.segments
                    .iter()
                    .find(|s| s.coordinate == i)
                    .map_or(JointKind::Revolute, |s| s.kind)
            })
            .collect()
    }

    /// The URDF's `<robot name>`.
    pub fn robot_name(&self) -> &str {
        &self.robot_name
    }

    /// Where the URDF came from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// Names of the moving joints on the path, base to tip, mimic joints included.
    pub fn moving_joints_on_path(&self) -> impl Iterator<Item = &str> {
        self.segments.iter().map(|s| s.name.as_str())
    }

    /// The tip frame E.
    pub fn tip(&self) -> FrameId {
        self.tip
    }

    /// A link rigidly attached to the chain (sensor, camera, tool frames…).
    pub fn frame(&self, name: &str) -> Result<FrameId> {
        self.frame_names
            .get(name)
            .copied()
            .ok_or_else(|| ControllerError::FrameNotOnChain {
                path: self.source.clone(),
                frame: name.to_string(),
                base: self.spec.base_link.clone(),
                tip: self.spec.tip_link.clone(),
            })
    }

    /// The midpoint of every joint's range (0 where unlimited): a safe default posture.
    pub fn mid_range(&self) -> nalgebra::DVector<f64> {
        nalgebra::DVector::from_iterator(
            self.dof(),
            self.limits.iter().map(|l| {
                if l.position_min.is_finite() && l.position_max.is_finite() {
                    0.5 * (l.position_min + l.position_max)
                } else {
                    0.0
                }
            }),
        )
    }
}

/// The limits of a URDF joint (see [`JointLimits`] for what "unset" means), or what is
/// wrong with them.
pub fn joint_limits(joint: &urdf_rs::Joint) -> std::result::Result<JointLimits, String> {
    let l = &joint.limit;
    let positive_or_unset = |v: f64| {
        if v.is_finite() && v > 0.0 {
            v
        } else {
            f64::INFINITY
        }
    };
    let (lo, hi) = if joint.joint_type == urdf_rs::JointType::Continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (l.lower, l.upper)
    };
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return Err(format!(
            "position limits [{lo}, {hi}] are empty or not numbers"
        ));
    }
    Ok(JointLimits {
        position_min: lo,
        position_max: hi,
        velocity_max: positive_or_unset(l.velocity),
        effort_max: positive_or_unset(l.effort),
    })
}

/// Parent/child structure of a URDF.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    /// child link → index of the joint that has it as child
    parent_joint: HashMap<&'a str, usize>,
    children: HashMap<&'a str, Vec<usize>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot, source: &Path) -> Result<Self> {
        let mut parent_joint = HashMap::new();
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if parent_joint.insert(j.child.link.as_str(), i).is_some() {
                return Err(ControllerError::NotATree {
                    path: source.to_path_buf(),
                    link: j.child.link.clone(),
                    problem: "is the child of more than one joint".into(),
                });
            }
            children.entry(j.parent.link.as_str()).or_default().push(i);
        }
        Ok(Self {
            robot,
            parent_joint,
            children,
        })
    }

    fn has_link(&self, name: &str) -> bool {
        self.robot.links.iter().any(|l| l.name == name)
    }

    fn children(&self, link: &str) -> &[usize] {
        self.children.get(link).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Joint indices from `base` down to `tip`, or None if `tip` is not below `base`.
    fn path(&self, base: &str, tip: &str) -> Option<Vec<usize>> {
        let mut joints = Vec::new();
        let mut link = tip;
        while link != base {
            let &j = self.parent_joint.get(link)?;
            if joints.len() > self.robot.joints.len() {
                return None; // a cycle
            }
            joints.push(j);
            link = self.robot.joints[j].parent.link.as_str();
        }
        joints.reverse();
        Some(joints)
    }
}

/// A link rigidly attached to the chain: its name, how many segments precede it, and
/// its pose after them.
type Attached = (String, usize, Isometry3<f64>);

/// Cutting one chain out of a URDF: the steps of [`RobotModel::from_urdf`].
struct ChainCut<'a> {
    robot: &'a urdf_rs::Robot,
    source: &'a PathBuf,
    spec: &'a ChainSpec,
}

impl ChainCut<'_> {
    /// The joints on the tree path from the base link to the tip link.
    fn path(&self, tree: &Tree) -> Result<Vec<usize>> {
        let spec = self.spec;
        for link in [&spec.base_link, &spec.tip_link] {
            if !tree.has_link(link) {
                return Err(ControllerError::UnknownLink {
                    path: self.source.clone(),
                    link: link.clone(),
                });
            }
        }
        tree.path(&spec.base_link, &spec.tip_link)
            .ok_or_else(|| ControllerError::FrameNotOnChain {
                path: self.source.clone(),
                frame: spec.tip_link.clone(),
                base: spec.base_link.clone(),
                tip: spec.tip_link.clone(),
            })
    }

    /// Every listed joint is on the path, in order — or, for a joint that only drives
    /// mimic joints on the path (a gripper's actuated finger, say), led by one of them.
    /// Returns their limits, in the chain's order.
    fn listed_joint_limits(&self, path_joints: &[usize]) -> Result<Vec<JointLimits>> {
        let (robot, spec) = (self.robot, self.spec);
        let mimic_leaders: Vec<&str> = path_joints
            .iter()
            .filter_map(|&j| robot.joints[j].mimic.as_ref().map(|m| m.joint.as_str()))
            .collect();
        let mut last = None;
        let mut limits = Vec::with_capacity(spec.joints.len());
        for name in &spec.joints {
            let Some(joint) = robot.joints.iter().find(|j| &j.name == name) else {
                return Err(ControllerError::UnknownJoint {
                    path: self.source.clone(),
                    joint: name.clone(),
                });
            };
            let on_path = path_joints
                .iter()
                .position(|&j| robot.joints[j].name == *name);
            match on_path {
                Some(p) if last.is_none_or(|l| p > l) => last = Some(p),
                None if mimic_leaders.contains(&name.as_str()) => {}
                _ => {
                    return Err(ControllerError::JointNotOnChain {
                        path: self.source.clone(),
                        joint: name.clone(),
                        base: spec.base_link.clone(),
                        tip: spec.tip_link.clone(),
                    })
                }
            }
            let limit = joint_limits(joint).map_err(|problem| ControllerError::BadJoint {
                path: self.source.clone(),
                joint: name.clone(),
                problem,
            })?;
            limits.push(limit);
        }
        Ok(limits)
    }

    /// The moving segments along the path (fixed joints folded into the next origin),
    /// and the links rigidly attached to the path so far.
    fn segments(&self, path_joints: &[usize]) -> Result<(Vec<Segment>, Vec<Attached>)> {
        let mut segments = Vec::new();
        let mut pending = Isometry3::identity();
        let mut attached: Vec<Attached> =
            vec![(self.spec.base_link.clone(), 0, Isometry3::identity())];
        for &ji in path_joints {
            let joint = &self.robot.joints[ji];
            let origin = urdf_pose(&joint.origin);
            if !origin.translation.vector.iter().all(|v| v.is_finite())
                || !origin.rotation.coords.iter().all(|v| v.is_finite())
            {
                return Err(self.bad(joint, "origin is not finite".into()));
            }
            let Some(kind) = self.kind(joint)? else {
                pending *= origin;
                attached.push((joint.child.link.clone(), segments.len(), pending));
                continue;
            };
            let axis = Vector3::from(joint.axis.xyz.0);
            let axis = Unit::try_new(axis, 1e-9)
                .filter(|a| a.iter().all(|v| v.is_finite()))
                .ok_or_else(|| {
                    self.bad(
                        joint,
                        format!("axis {:?} is zero or not finite", joint.axis.xyz.0),
                    )
                })?;
            let (coordinate, multiplier, offset) = self.coordinate(joint)?;
            segments.push(Segment {
                name: joint.name.clone(),
                origin: pending * origin,
                kind,
                axis,
                coordinate,
                multiplier,
                offset,
            });
            pending = Isometry3::identity();
            attached.push((
                joint.child.link.clone(),
                segments.len(),
                Isometry3::identity(),
            ));
        }
        Ok((segments, attached))
    }

    fn bad(&self, joint: &urdf_rs::Joint, problem: String) -> ControllerError {
        ControllerError::BadJoint {
            path: self.source.clone(),
            joint: joint.name.clone(),
            problem,
        }
    }

    /// The joint's kind, or None for a fixed joint.
    fn kind(&self, joint: &urdf_rs::Joint) -> Result<Option<JointKind>> {
        match joint.joint_type {
            urdf_rs::JointType::Fixed => Ok(None),
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                Ok(Some(JointKind::Revolute))
            }
            urdf_rs::JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
            ref other => Err(ControllerError::UnsupportedJoint {
                path: self.source.clone(),
                joint: joint.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            }),
        }
    }

    /// The chain coordinate that drives a moving joint, with its mimic multiplier and
    /// offset (1 and 0 for a listed joint).
    fn coordinate(&self, joint: &urdf_rs::Joint) -> Result<(usize, f64, f64)> {
        let spec = self.spec;
        let coordinate_of = |name: &str| spec.joints.iter().position(|j| j == name);
        if let Some(c) = coordinate_of(&joint.name) {
            return Ok((c, 1.0, 0.0));
        }
        let unlisted = || ControllerError::UnlistedJoint {
            path: self.source.clone(),
            joint: joint.name.clone(),
            base: spec.base_link.clone(),
            tip: spec.tip_link.clone(),
        };
        let mimic = joint.mimic.as_ref().ok_or_else(unlisted)?;
        let c = coordinate_of(&mimic.joint).ok_or_else(unlisted)?;
        Ok((
            c,
            mimic.multiplier.unwrap_or(1.0),
            mimic.offset.unwrap_or(0.0),
        ))
    }
}

/// Every link hanging off the path through fixed joints only is a usable frame.
fn attached_frames(
    robot: &urdf_rs::Robot,
    tree: &Tree,
    attached: Vec<Attached>,
) -> (Vec<AttachedFrame>, HashMap<String, FrameId>) {
    let mut frames = Vec::new();
    let mut frame_names = HashMap::new();
    let mut queue = attached;
    while let Some((link, after_segments, offset)) = queue.pop() {
        if frame_names.contains_key(&link) {
            continue;
        }
        frame_names.insert(link.clone(), FrameId(frames.len()));
        frames.push(AttachedFrame {
            after_segments,
            offset,
        });
        for &ci in tree.children(&link) {
            let child = &robot.joints[ci];
            if child.joint_type == urdf_rs::JointType::Fixed {
                queue.push((
                    child.child.link.clone(),
                    after_segments,
                    offset * urdf_pose(&child.origin),
                ));
            }
        }
    }
    (frames, frame_names)
}
