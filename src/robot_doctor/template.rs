//! `vinebench robot --new NAME --urdf PATH`: a commented starting profile guessed from
//! a URDF, for the doctor to check. The guesses:
//!
//! * the chain: the path from the URDF's root down to the tip with the most movable
//!   joints, cut before the hand (the first link after three movable joints whose
//!   subtree branches into several short movable chains: fingers); a right arm wins a
//!   tie;
//! * the TCP: a frame rigid with the chain's last link whose name says so (tcp, grasp,
//!   tool0, end_effector…), else the tool's root;
//! * the tool: the one link fixed below the chain's last link whose subtree has mass
//!   (the hand); when there are several (fingers fixed straight to the wrist) or none,
//!   the one that carries the TCP; the F/T frame is the link it is fixed to;
//! * the cameras: the URDF's camera-like frames off the arm for the head (a fixed scene
//!   camera is added on the root when there is none), a wrist camera added 10 cm
//!   behind the TCP looking along the approach;
//! * the harvest axes: the approach axis the TCP axis nearest the wrist→TCP line, up
//!   the TCP axis pointing most upward at the initial posture;
//! * the initial posture: the middle of each chain joint's range.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{DVector, Matrix3, Rotation3, UnitQuaternion, Vector3};
use urdf_rs::Joint;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{joint_limits, ChainSpec, RobotModel};
use vinebench_sim::bundled;

use super::tree::{camera_candidates, movable, subtree_mass_kg, UrdfTree};
use crate::error::BenchError;

/// Names of TCP frames, best first.
const TCP_WORDS: [&str; 8] = [
    "grasping_frame",
    "tcp",
    "grasp",
    "tool0",
    "end_effector",
    "ee_link",
    "tool",
    "gripper",
];

/// The longest arm chain's guess.
struct Guess<'a> {
    base: &'a str,
    joints: Vec<&'a Joint>,
    /// The chain's last link (the last joint's child).
    last_link: &'a str,
    tool_root: Option<&'a str>,
    ft_frame: &'a str,
    tip: &'a str,
}

/// The starting profile of the robot in `urdf` (a path; relative paths in the profile
/// are written as given, relative to where the profile will be).
pub fn new_profile(name: &str, urdf: &Path) -> Result<String, BenchError> {
    let text = bundled::read_to_string(urdf)
        .map_err(|e| BenchError::scenario(urdf, format!("cannot read: {e}")))?;
    let robot = urdf_rs::read_from_string(&text)
        .map_err(|e| BenchError::scenario(urdf, format!("cannot parse: {e}")))?;
    let tree = UrdfTree::new(&robot);
    let guess = guess_chain(&tree).ok_or_else(|| {
        BenchError::scenario(urdf, "no chain of movable joints from a root link to a tip")
    })?;
    let chain = ChainSpec {
        base_link: guess.base.into(),
        tip_link: guess.tip.into(),
        joints: guess.joints.iter().map(|j| j.name.clone()).collect(),
    };
    let model = RobotModel::from_urdf(&robot, urdf.to_path_buf(), &chain)
        .map_err(|e| BenchError::scenario(urdf, format!("the guessed chain: {e}")))?;
    let q0 = model.mid_range();
    let (approach, up) = harvest_axes(&model, &q0, &guess);
    Ok(write_profile(
        name, urdf, &tree, &guess, &chain, &q0, approach, up,
    ))
}

/// The root-to-leaf path with the most movable joints, cut before the hand.
fn guess_chain<'a>(tree: &UrdfTree<'a>) -> Option<Guess<'a>> {
    let mut best: Option<(usize, bool, Vec<&'a Joint>)> = None;
    for leaf in tree.leaves() {
        let path = cut_before_hand(tree, tree.joints_above(leaf));
        let count = path.iter().filter(|j| movable(j)).count();
        let right = path.iter().any(|j| {
            let n = j.name.to_lowercase();
            n.contains("right") || n.starts_with("r_") || n.contains("_r_")
        });
        let better = match &best {
            None => true,
            Some((c, r, _)) => count > *c || (count == *c && right && !*r),
        };
        if better && count > 0 {
            best = Some((count, right, path));
        }
    }
    let (_, _, path) = best?;
    let movable_joints: Vec<&'a Joint> = path.iter().copied().filter(|j| movable(j)).collect();
    let last = *movable_joints.last()?;
    let base = path.first()?.parent.link.as_str();
    let last_link = last.child.link.as_str();
    // The tool: the link fixed below the last chain link whose subtree has mass (the
    // hand). Several such links (fingers fixed straight to the wrist) make no one
    // subtree the whole hand: no tool is guessed.
    let fixed_children: Vec<&'a str> = tree
        .children_of(last_link)
        .iter()
        .filter(|j| !movable(j))
        .map(|j| j.child.link.as_str())
        .collect();
    let with_mass: Vec<&'a str> = fixed_children
        .iter()
        .copied()
        .filter(|l| subtree_mass_kg(tree, l) > 0.0)
        .collect();
    let rigid = tree.rigid_with(last_link);
    let tip = TCP_WORDS
        .iter()
        .find_map(|w| rigid.iter().find(|l| l.to_lowercase().contains(w)).copied());
    let tool_root = match with_mass.as_slice() {
        [one] => Some(*one),
        // Fingers fixed straight to the wrist: the child that carries the TCP, else
        // the largest; the doctor then says what it lacks.
        _ => fixed_children
            .iter()
            .copied()
            .find(|l| tip.is_some_and(|t| tree.rigid_with(l).contains(&t)))
            .or_else(|| {
                fixed_children
                    .iter()
                    .copied()
                    .max_by_key(|l| tree.subtree(l).len())
            }),
    };
    let ft_frame = tool_root.map_or(last_link, |root| {
        tree.joints_above(root)
            .last()
            .map_or(last_link, |j| j.parent.link.as_str())
    });
    let tip = tip.unwrap_or(tool_root.unwrap_or(last_link));
    Some(Guess {
        base,
        joints: movable_joints,
        last_link,
        tool_root,
        ft_frame,
        tip,
    })
}

/// The path up to (not into) the hand: the first link after three movable joints from
/// which two or more branches of at most four movable joints each hang (fingers).
fn cut_before_hand<'a>(tree: &UrdfTree<'a>, path: Vec<&'a Joint>) -> Vec<&'a Joint> {
    let mut moved = 0;
    for (i, j) in path.iter().enumerate() {
        if moved >= 3 {
            let link = j.parent.link.as_str();
            let branches: Vec<usize> = tree
                .children_of(link)
                .iter()
                .map(|b| usize::from(movable(b)) + tree.movable_below(b.child.link.as_str()))
                .filter(|&n| n > 0)
                .collect();
            if branches.len() >= 2 && branches.iter().all(|&n| n <= 4) {
                // The hand's root is `link`: keep the fixed joints down to it.
                let mut kept = path[..i].to_vec();
                while kept.last().is_some_and(|j| !movable(j)) {
                    kept.pop();
                }
                return kept;
            }
        }
        if movable(j) {
            moved += 1;
        }
    }
    path
}

/// The approach axis (the TCP axis nearest the wrist→TCP line, z when the TCP sits on
/// the wrist) and up (the remaining axis pointing most upward at `q`).
fn harvest_axes(model: &RobotModel, q: &DVector<f64>, guess: &Guess) -> ([f64; 3], [f64; 3]) {
    let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
    let Ok(k) = Kinematics::new(model, q) else {
        return ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
    };
    let x_be = *k.x_be();
    let wrist = model
        .frame(guess.last_link)
        .map(|f| k.frame_pose(model, f).translation.vector)
        .unwrap_or(x_be.translation.vector);
    let line = x_be.rotation.inverse() * (x_be.translation.vector - wrist);
    let approach = if line.norm() < 0.01 {
        Vector3::z()
    } else {
        let i = (0..3)
            .max_by(|&a, &b| line[a].abs().total_cmp(&line[b].abs()))
            .unwrap_or(2);
        axes[i] * line[i].signum()
    };
    let up_in_e = x_be.rotation.inverse() * Vector3::z();
    let up = axes
        .iter()
        .filter(|a| a.dot(&approach).abs() < 0.5)
        .map(|a| *a * up_in_e.dot(a).signum())
        .max_by(|a, b| a.dot(&up_in_e).total_cmp(&b.dot(&up_in_e)))
        .unwrap_or(Vector3::y());
    let array = |v: Vector3<f64>| [v.x, v.y, v.z].map(|c| if c == 0.0 { 0.0 } else { c });
    (array(approach), array(up))
}

/// URDF rpy (R = Rz·Ry·Rx) of the rotation whose columns are `x`, `y`, `z`.
fn rpy(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> [f64; 3] {
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[x, y, z]),
    ));
    let (roll, pitch, yaw) = r.euler_angles();
    [roll, pitch, yaw].map(|a| (a * 1e4).round() / 1e4)
}

fn list(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("\"{n}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

#[allow(clippy::too_many_arguments)]
fn write_profile(
    name: &str,
    urdf: &Path,
    tree: &UrdfTree,
    guess: &Guess,
    chain: &ChainSpec,
    q0: &DVector<f64>,
    approach: [f64; 3],
    up: [f64; 3],
) -> String {
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(
        w,
        "# A starting profile for `{}`, guessed by `vinebench robot --new` from",
        tree.robot.name
    );
    let _ = writeln!(
        w,
        "# {}. Check it with `vinebench robot <this file> --out DIR`: the doctor lists",
        urdf.display()
    );
    let _ = writeln!(
        w,
        "# what is wrong and draws where the arm reaches. Every guess is marked GUESS."
    );
    let _ = writeln!(w, "name = \"{name}\"");
    let _ = writeln!(
        w,
        "description = \"{} (profile from vinebench robot --new)\"",
        tree.robot.name
    );
    let _ = writeln!(
        w,
        "# Relative to this file; or package://PACKAGE/... found on the package path."
    );
    let _ = writeln!(
        w,
        "urdf = {}",
        toml::Value::String(urdf.display().to_string())
    );
    let _ = writeln!(w, "package_path = []");
    match guess.tool_root {
        Some(root) => {
            let _ = writeln!(
                w,
                "# GUESS: the hand, everything below `{}`; one body on the F/T sensor.",
                guess.last_link
            );
            let _ = writeln!(w, "tool_root_link = \"{root}\"");
        }
        None => {
            let _ = writeln!(
                w,
                "# No link is fixed below `{}`: name the hand's root link (a link held by a fixed\n\
                 # joint, with the hand's mass below it); every profile needs a tool.",
                guess.last_link
            );
            let _ = writeln!(w, "tool_root_link = \"\"");
        }
    }
    let _ = writeln!(
        w,
        "# GUESS: the frame the tool is fixed to, where the wrist F/T sensor weighs it."
    );
    let _ = writeln!(w, "ft_sensor_frame = \"{}\"", guess.ft_frame);
    let _ = writeln!(w, "force_limit_n = 150.0\n");

    let rigid = tree.rigid_with(guess.last_link);
    let _ = writeln!(
        w,
        "# Frames rigid with the hand (candidates for the TCP): {}",
        rigid.join(", ")
    );
    let _ = writeln!(w, "[chain]");
    let _ = writeln!(w, "base_link = \"{}\"", chain.base_link);
    let _ = writeln!(
        w,
        "# GUESS: the TCP, frame E. Between the jaws, where the stem is cut."
    );
    let _ = writeln!(w, "tip_link = \"{}\"", chain.tip_link);
    let _ = writeln!(
        w,
        "# GUESS: the longest chain of movable joints from the root, up to the hand."
    );
    let names: Vec<&str> = chain.joints.iter().map(String::as_str).collect();
    let _ = writeln!(w, "joints = [{}]\n", list(&names));

    let _ = writeln!(
        w,
        "# The harvest axes are axes of E: harvesting, the approach axis points along B's +x,"
    );
    let _ = writeln!(
        w,
        "# level, into the bunch (along the fingers), and up along B's +z (the side the blades"
    );
    let _ = writeln!(
        w,
        "# sit on, above the grip). GUESS: approach is E's axis nearest the wrist→TCP line; up"
    );
    let _ = writeln!(
        w,
        "# the one pointing most upward at the initial posture. The doctor prints both in words."
    );
    let _ = writeln!(w, "[harvest]");
    let _ = writeln!(w, "approach_axis = {approach:?}");
    let _ = writeln!(w, "up_axis = {up:?}\n");

    let mut candidates = camera_candidates(tree.robot);
    // Optical frames first: their z is the optical axis.
    candidates.sort_by_key(|c| (!c.contains("rgb_optical"), !c.contains("optical")));
    // Off the arm: not moved by the arm's joints after the first (a torso lift may
    // carry the head).
    let arm_start = guess.joints.get(1).or(guess.joints.first());
    let arm_links: Vec<&str> =
        arm_start.map_or(Vec::new(), |j| tree.subtree(j.child.link.as_str()));
    let head_camera = candidates.iter().find(|c| !arm_links.contains(c)).copied();
    let _ = writeln!(
        w,
        "# Camera-like frames of the URDF: {}",
        if candidates.is_empty() {
            "none".to_string()
        } else {
            candidates.join(", ")
        }
    );
    let on_hand: Vec<&str> = candidates
        .iter()
        .copied()
        .filter(|c| {
            rigid.contains(c) || guess.tool_root.is_some_and(|t| tree.subtree(t).contains(c))
        })
        .collect();
    if !on_hand.is_empty() {
        let _ = writeln!(
            w,
            "# Camera frames on the hand: {} (name one in [cameras.wrist] instead of the frame\n\
             # added below if it is an optical frame: z along the optical axis, x right, y down).",
            on_hand.join(", ")
        );
    }
    // A wrist camera 10 cm behind the TCP, looking along the approach (optical frame:
    // z forward, x right, y down).
    let a = Vector3::from(approach);
    let u = Vector3::from(up);
    let wrist_xyz = (-0.1 * a).map(|c| (c * 1e4).round() / 1e4 + 0.0);
    let _ = writeln!(
        w,
        "# GUESS: a wrist camera 10 cm behind the TCP looking along the approach axis"
    );
    let _ = writeln!(
        w,
        "# (z forward, x right, y down). Move it where the robot's wrist camera is."
    );
    let _ = writeln!(
        w,
        "[[frames]]\nname = \"{name}_wrist_camera\"\nparent = \"{}\"",
        chain.tip_link
    );
    let _ = writeln!(
        w,
        "xyz = [{}, {}, {}]",
        wrist_xyz.x, wrist_xyz.y, wrist_xyz.z
    );
    let _ = writeln!(w, "rpy = {:?}\n", rpy((-u).cross(&a), -u, a));
    let root = tree
        .roots()
        .first()
        .copied()
        .unwrap_or(chain.base_link.as_str())
        .to_string();
    if head_camera.is_none() {
        let _ = writeln!(
            w,
            "# GUESS: no camera off the arm: a fixed scene camera 1.6 m above the root,"
        );
        let _ = writeln!(
            w,
            "# looking forward and 0.4 rad down. Put it where the robot's camera is."
        );
        let fwd = Vector3::new(0.4f64.cos(), 0.0, -(0.4f64.sin()));
        let right = -Vector3::y();
        let _ = writeln!(
            w,
            "[[frames]]\nname = \"{name}_scene_camera\"\nparent = \"{root}\""
        );
        let _ = writeln!(w, "xyz = [0.0, 0.0, 1.6]");
        let _ = writeln!(w, "rpy = {:?}\n", rpy(right, fwd.cross(&right), fwd));
    }
    let head_frame = head_camera.map_or(format!("{name}_scene_camera"), str::to_string);
    let _ = writeln!(w, "[cameras.head]\nframe = \"{head_frame}\"\nhfov_deg = 58.0\nvfov_deg = 45.0\nmin_range_m = 0.3\nmax_range_m = 3.5\n");
    let _ = writeln!(w, "[cameras.wrist]\nframe = \"{name}_wrist_camera\"\nhfov_deg = 87.0\nvfov_deg = 58.0\nmin_range_m = 0.1\nmax_range_m = 3.0\n");

    // The head: movable joints above the head camera that the arm does not use.
    let head_joints: Vec<&Joint> = head_camera.map_or(Vec::new(), |c| {
        tree.joints_above(c)
            .into_iter()
            .filter(|j| movable(j) && !chain.joints.contains(&j.name))
            .collect()
    });
    if let Some(first) = head_joints.first() {
        let names: Vec<&str> = head_joints.iter().map(|j| j.name.as_str()).collect();
        let _ = writeln!(
            w,
            "# GUESS: the joints that turn the head camera and not the arm."
        );
        let _ = writeln!(
            w,
            "[head]\nbase_link = \"{}\"\njoints = [{}]\n",
            first.parent.link,
            list(&names)
        );
    } else {
        let _ = writeln!(
            w,
            "# No joint turns the head camera: no [head] table (it stays where it is).\n"
        );
    }

    let _ = writeln!(
        w,
        "# GUESS: the middle of each joint's range. Move the hand in front of the robot, below"
    );
    let _ = writeln!(
        w,
        "# the canopy, near the harvest orientation; the doctor prints each joint's margin."
    );
    let _ = writeln!(w, "[initial_positions]");
    for (j, q) in chain.joints.iter().zip(q0.iter()) {
        let continuous = tree
            .joint(j)
            .and_then(|j| joint_limits(j).ok())
            .is_some_and(|l| !l.position_min.is_finite());
        let _ = writeln!(
            w,
            "{j} = {:.3}{}",
            q,
            if continuous { "  # continuous" } else { "" }
        );
    }
    out
}
