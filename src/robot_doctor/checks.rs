//! The problems the doctor looks for, each with its fix: names the URDF lacks, a tool
//! without mass, an initial posture at a limit, cameras the chains cannot carry, an
//! approach axis that points back into the wrist, a harvest orientation the wrist
//! cannot reach, and whatever the on-board models or the simulator refuse.

use std::fmt::Write as _;

use nalgebra::{Isometry3, Translation3};
use vinebench_controller::kinematics::{inverse_kinematics, Kinematics};
use vinebench_controller::model::{joint_limits, RobotModel};

use super::describe::{approach_vs_tool, margin};
use super::reach::ReachMap;
use super::tree::{camera_candidates, movable};
use super::{Examined, Problem};

/// Every problem found before the map: the profile against its URDF, the models, the
/// simulator.
pub(super) fn all(e: &Examined) -> Vec<Problem> {
    let mut found = Vec::new();
    names(e, &mut found);
    chain_path(e, &mut found);
    tool_mass(e, &mut found);
    initial_posture(e, &mut found);
    camera_mounts(e, &mut found);
    approach_direction(e, &mut found);
    builders(e, &mut found);
    found
}

/// Every name the profile gives that the URDF lacks.
fn names(e: &Examined, found: &mut Vec<Problem>) {
    let r = e.robot;
    let links = |e: &Examined| {
        let mut names: Vec<&str> = e.tree.robot.links.iter().map(|l| l.name.as_str()).collect();
        names.truncate(12);
        names.join(", ")
    };
    for (key, link) in [
        ("chain.base_link", &r.chain.base_link),
        ("chain.tip_link", &r.chain.tip_link),
    ] {
        if !e.tree.has_link(link) {
            found.push(Problem::new(
                format!("{key} `{link}` is not a link of the URDF"),
                format!("name a link of the URDF (its first links: {} …), or add the TCP as a [[frames]] entry", links(e)),
            ));
        }
    }
    for (key, frame) in [
        ("cameras.head.frame", &r.cameras.head.frame),
        ("cameras.wrist.frame", &r.cameras.wrist.frame),
    ] {
        if !e.tree.has_link(frame) {
            let candidates = camera_candidates(e.tree.robot);
            let listed = if candidates.is_empty() {
                "the URDF has no link that looks like a camera".to_string()
            } else {
                format!("the URDF's camera-like frames: {}", candidates.join(", "))
            };
            found.push(Problem::new(
                format!("{key} `{frame}` is not a frame of the URDF"),
                format!("name the camera's optical frame ({listed}), or add one as a [[frames]] entry (name, parent link, xyz, rpy; z along the optical axis, x right, y down)"),
            ));
        }
    }
    if let Some(root) = &r.tool_root_link {
        if !e.tree.has_link(root) {
            found.push(Problem::new(
                format!("tool_root_link `{root}` is not a link of the URDF"),
                "name the first link of the hand or tool after the wrist (held by a fixed joint to the F/T frame, with the hand's mass below it)",
            ));
        }
    }
    if !e.tree.has_link(&r.ft_sensor_frame) {
        found.push(Problem::new(
            format!("ft_sensor_frame `{}` is not a frame of the URDF", r.ft_sensor_frame),
            "name the wrist frame the tool is weighed in (the link the tool root is fixed to), or add it as a [[frames]] entry",
        ));
    }
    for (key, joints) in [
        ("chain.joints", &r.chain.joints),
        ("head.joints", &r.head.joints),
    ] {
        for name in joints {
            match e.tree.joint(name) {
                None => found.push(Problem::new(
                    format!("{key}: `{name}` is not a joint of the URDF"),
                    format!(
                        "list the movable joints of the {} from its base to its tip, in order",
                        if key == "head.joints" { "head" } else { "arm" }
                    ),
                )),
                Some(j) if !movable(j) => found.push(Problem::new(
                    format!("{key}: `{name}` is a fixed joint"),
                    "drop it from the list: only movable joints are commanded",
                )),
                Some(_) => {}
            }
        }
    }
    if !r.head.joints.is_empty() && !e.tree.has_link(&r.head.base_link) {
        found.push(Problem::new(
            format!(
                "head.base_link `{}` is not a link of the URDF",
                r.head.base_link
            ),
            "name the link the first head joint hangs on (the torso)",
        ));
    }
}

/// The chain's joints against the path from its base to its tip.
fn chain_path(e: &Examined, found: &mut Vec<Problem>) {
    let c = &e.robot.chain;
    if !(e.tree.has_link(&c.base_link) && e.tree.has_link(&c.tip_link)) {
        return;
    }
    let Some(path) = e.tree.path(&c.base_link, &c.tip_link) else {
        found.push(Problem::new(
            format!(
                "chain.tip_link `{}` does not hang below chain.base_link `{}`",
                c.tip_link, c.base_link
            ),
            "take the base link from the joints above the tip (the URDF's root, or the torso)",
        ));
        return;
    };
    let on_path: Vec<&str> = path
        .iter()
        .filter(|j| movable(j))
        .map(|j| j.name.as_str())
        .collect();
    let off: Vec<&str> = c
        .joints
        .iter()
        .map(String::as_str)
        .filter(|j| !on_path.contains(j) && e.tree.joint(j).is_some())
        .collect();
    if !off.is_empty() {
        found.push(Problem::new(
            format!(
                "chain.joints {} are not on the path from `{}` to `{}`",
                off.join(", "),
                c.base_link,
                c.tip_link
            ),
            format!("the path's movable joints are: {}", on_path.join(", ")),
        ));
    }
}

/// A tool the F/T sensor would weigh as nothing.
fn tool_mass(e: &Examined, found: &mut Vec<Problem>) {
    let Some(root) = &e.robot.tool_root_link else {
        return;
    };
    if !e.tree.has_link(root) {
        return;
    }
    let mass_kg = super::tree::subtree_mass_kg(&e.tree, root);
    if mass_kg <= 0.0 {
        found.push(Problem::new(
            format!("the tool (the subtree of `{root}`, {} links) has no mass", e.tree.subtree(root).len()),
            "give the hand's links <inertial> masses in the URDF (the simulator hangs the tool on the F/T sensor as a body with that mass), or set tool_root_link to the hand's root",
        ));
    }
}

/// Initial positions outside the range or at a limit (inside the controller's limit
/// margin, where its joint-limit barrier has no room).
fn initial_posture(e: &Examined, found: &mut Vec<Problem>) {
    let r = e.robot;
    for name in r.chain.joints.iter().chain(&r.head.joints) {
        let Some(Ok(l)) = e.tree.joint(name).map(joint_limits) else {
            continue;
        };
        let given = r.initial_positions.get(name).copied().unwrap_or(0.0);
        let Some((m, side)) = margin(&l, given) else {
            continue;
        };
        let inside = |f: f64| l.position_min + f * (l.position_max - l.position_min);
        let fix = format!(
            "set initial_positions.{name} inside [{:.3}, {:.3}], e.g. {:.3} (a tenth of the range in from that limit)",
            l.position_min,
            l.position_max,
            if side == "lower" { inside(0.1) } else { inside(0.9) }
        );
        let shown = if r.initial_positions.contains_key(name) {
            ""
        } else {
            " (not given: 0)"
        };
        if m < 0.0 {
            found.push(Problem::new(
                format!("initial position of `{name}` {given:.3}{shown} is outside its range [{:.3}, {:.3}] (the plant clamps it to the {side} limit)", l.position_min, l.position_max),
                fix,
            ));
        } else if m <= e.limit_margin {
            found.push(Problem::new(
                format!("initial position of `{name}` {given:.3}{shown} is at its {side} limit (margin {m:.4}, the controller keeps {:.4})", e.limit_margin),
                fix,
            ));
        }
    }
}

/// The wrist camera must ride on the arm chain; the head camera on the head (or fixed
/// to something the arm's chain carries).
fn camera_mounts(e: &Examined, found: &mut Vec<Problem>) {
    let wrist = &e.robot.cameras.wrist.frame;
    let c = &e.robot.chain;
    if e.tree.has_link(wrist)
        && e.tree.has_link(&c.base_link)
        && e.tree.path(&c.base_link, wrist).is_none()
    {
        found.push(Problem::new(
            format!("the wrist camera `{wrist}` does not hang below the chain's base `{}`: the on-board model cannot place it", c.base_link),
            "name a camera frame on the arm (on the hand or the forearm), or add one as a [[frames]] entry on the hand",
        ));
    }
    let head = &e.robot.cameras.head.frame;
    let hj = &e.robot.head.joints;
    if !hj.is_empty() && e.tree.has_link(head) {
        let above: Vec<&str> = e
            .tree
            .joints_above(head)
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        let missing: Vec<&str> = hj
            .iter()
            .map(String::as_str)
            .filter(|j| !above.contains(j))
            .collect();
        if !missing.is_empty() {
            found.push(Problem::new(
                format!("head joints {} do not move the head camera `{head}`", missing.join(", ")),
                "list the joints between head.base_link and the head camera (or set `[head] joints = []` for a fixed camera)",
            ));
        }
    }
}

/// An approach axis that points from the TCP back into the wrist: the tool would meet
/// the bunch with its back.
fn approach_direction(e: &Examined, found: &mut Vec<Problem>) {
    if let Some(deg) = approach_vs_tool(e) {
        if deg >= 150.0 {
            let a = e.robot.harvest.approach_axis;
            found.push(Problem::new(
                format!("harvest.approach_axis {a:?} points back into the wrist ({deg:.0}° from the wrist→TCP line)"),
                format!("point it along the tool, away from the wrist: approach_axis = [{}, {}, {}]", -a[0], -a[1], -a[2]),
            ));
        }
    }
}

/// What the on-board models and the simulator refuse.
fn builders(e: &Examined, found: &mut Vec<Problem>) {
    let already = |found: &Vec<Problem>| !found.is_empty();
    // Their errors repeat a name problem found above; they add what those miss.
    if let Err(why) = &e.arm {
        if !already(found) {
            found.push(Problem::new(format!("the on-board arm model: {why}"), "correct [chain] (base_link, tip_link, joints: the movable joints from base to tip)"));
        }
    }
    if let Some(Err(why)) = &e.head {
        found.push(Problem::new(format!("the on-board head model: {why}"), "correct [head] (base_link on the arm chain or fixed to it, joints up to the head camera), or set `[head] joints = []`"));
    }
    if let Err(why) = &e.sim {
        if !already(found) {
            found.push(Problem::new(format!("the simulator: {why}"), "correct what the message names (a mesh on the package path, a link or joint of the profile)"));
        }
    }
}

/// Problems the map shows: nowhere reachable, and whether the wrist can turn the
/// approach axis to the harvest orientation at all.
pub(super) fn reach(e: &Examined, model: &RobotModel, map: &ReachMap) -> Vec<Problem> {
    let mut found = Vec::new();
    if map.cells.iter().any(|c| c.all()) {
        return found;
    }
    let q0 = e.q0(model);
    let turn = Kinematics::new(model, &q0).ok().and_then(|k| {
        // The harvest orientation where the TCP is now: how close the wrist gets.
        let target = Isometry3::from_parts(
            Translation3::from(k.x_be().translation.vector),
            e.supervisor.harvest_orientation,
        );
        let (q, _) = inverse_kinematics(model, &target, &[q0.clone(), model.mid_range()]).ok()?;
        let reached = Kinematics::new(model, &q).ok()?;
        Some(
            reached
                .x_be()
                .rotation
                .angle_to(&target.rotation)
                .to_degrees(),
        )
    });
    let axes = format!(
        "{:?} / {:?}",
        e.robot.harvest.approach_axis, e.robot.harvest.up_axis
    );
    match turn {
        Some(deg) if deg > 3.0 => found.push(Problem::new(
            format!("the wrist cannot turn the approach axis to horizontal: at the initial TCP position it gets no closer than {deg:.0}° to the harvest orientation, and no cell of the map is reachable"),
            format!("check [harvest] approach_axis / up_axis ({axes}): the approach axis must be an axis of E the wrist can point forward and level, up one it can point up (see `harvest axes` above)"),
        )),
        _ => found.push(Problem::new(
            format!("no cell of the map has all three harvest poses reachable ({} of {} cells have one or two)", map.any_reachable(), map.cells.len()),
            "move the grid where the arm reaches (--x, --y, --z), or check the harvest axes and the initial posture",
        )),
    }
    found
}

/// The problems as the report's last section.
pub(super) fn problems_text(problems: &[Problem]) -> String {
    let mut out = String::new();
    if problems.is_empty() {
        out += "problems: none\n";
        return out;
    }
    let _ = writeln!(out, "problems: {}", problems.len());
    for (i, p) in problems.iter().enumerate() {
        let _ = writeln!(out, "  {}. {}\n     fix: {}", i + 1, p.what, p.fix);
    }
    out
}
