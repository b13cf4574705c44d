//! The doctor's description of a profile, for a newcomer reading top to bottom: the
//! chain, the tool, the F/T frame, the cameras, the head chain and the harvest axes.

use std::fmt::Write as _;

use nalgebra::{Point3, Vector3};
use urdf_rs::JointType;
use vinebench_controller::kinematics::Kinematics;
use vinebench_controller::model::{joint_limits, JointLimits};
use vinebench_sim::spec::sensors::CameraSpec;

use super::tree::movable;
use super::Examined;

/// Every section, in reading order.
pub(super) fn all(e: &Examined, profile: &str) -> String {
    let mut out = String::new();
    header(&mut out, e, profile);
    chain(&mut out, e);
    tool(&mut out, e);
    ft_sensor(&mut out, e);
    cameras(&mut out, e);
    head(&mut out, e);
    harvest_axes(&mut out, e);
    out
}

fn header(out: &mut String, e: &Examined, profile: &str) {
    let r = e.robot;
    let _ = writeln!(out, "robot profile {profile} (name `{}`)", r.name);
    if !r.description.is_empty() {
        let _ = writeln!(out, "  {}", r.description);
    }
    let _ = writeln!(
        out,
        "  URDF {} (robot `{}`: {} links, {} joints, {} of them movable)",
        r.urdf.display(),
        e.tree.robot.name,
        e.tree.robot.links.len(),
        e.tree.robot.joints.len(),
        e.tree.robot.joints.iter().filter(|j| movable(j)).count()
    );
    match &e.sim {
        Ok(()) => {
            let _ = writeln!(
                out,
                "  the simulator builds it (meshes found, links fused, tool attached)"
            );
        }
        Err(why) => {
            let _ = writeln!(out, "  the simulator cannot build it: {why}");
        }
    }
}

/// A joint's type in words.
pub(super) fn kind(t: &JointType) -> &'static str {
    match t {
        JointType::Revolute => "revolute",
        JointType::Continuous => "continuous",
        JointType::Prismatic => "prismatic",
        JointType::Fixed => "fixed",
        JointType::Floating => "floating",
        JointType::Planar => "planar",
        JointType::Spherical => "spherical",
    }
}

/// Whether the joint's unit is m (else rad).
fn metres(t: &JointType) -> bool {
    *t == JointType::Prismatic
}

/// The margin of `q` to the nearest limit, and which (None without limits).
pub(super) fn margin(l: &JointLimits, q: f64) -> Option<(f64, &'static str)> {
    if !(l.position_min.is_finite() && l.position_max.is_finite()) {
        return None;
    }
    let (lower, upper) = (q - l.position_min, l.position_max - q);
    Some(if lower <= upper {
        (lower, "lower")
    } else {
        (upper, "upper")
    })
}

fn joint_rows(out: &mut String, e: &Examined, joints: &[String]) {
    let _ = writeln!(
        out,
        "  {:<22} {:<11} {:<22} {:<14} {:>9}  margin to the nearest limit",
        "joint", "type", "limits", "velocity", "initial"
    );
    for name in joints {
        let Some(j) = e.tree.joint(name) else {
            let _ = writeln!(out, "  {name:<22} (not a joint of the URDF)");
            continue;
        };
        let unit = if metres(&j.joint_type) { "m" } else { "rad" };
        let (limits, velocity, margin_text) = match joint_limits(j) {
            Ok(l) => {
                let q = e.initial(name);
                let limits = if l.position_min.is_finite() && l.position_max.is_finite() {
                    format!("[{:.3}, {:.3}] {unit}", l.position_min, l.position_max)
                } else {
                    "none (continuous)".to_string()
                };
                let velocity = if l.velocity_max.is_finite() {
                    format!("{:.2} {unit}/s", l.velocity_max)
                } else {
                    "none".to_string()
                };
                let m = match margin(&l, q) {
                    Some((m, side)) => format!("{m:.3} {unit} ({side})"),
                    None => "— (no limits)".into(),
                };
                (limits, velocity, m)
            }
            Err(why) => (why, String::new(), String::new()),
        };
        let given = if e.robot.initial_positions.contains_key(name) {
            ""
        } else {
            " (default)"
        };
        let _ = writeln!(
            out,
            "  {name:<22} {:<11} {limits:<22} {velocity:<14} {:>9.3}  {margin_text}{given}",
            kind(&j.joint_type),
            e.initial(name)
        );
    }
}

fn chain(out: &mut String, e: &Examined) {
    let c = &e.robot.chain;
    let _ = writeln!(
        out,
        "\nchain {} → {} (the TCP, frame E): {} joints",
        c.base_link,
        c.tip_link,
        c.joints.len()
    );
    joint_rows(out, e, &c.joints);
    if let Err(why) = &e.arm {
        let _ = writeln!(out, "  the on-board model cannot be built: {why}");
    }
}

fn tool(out: &mut String, e: &Examined) {
    let Some(root) = &e.robot.tool_root_link else {
        let _ = writeln!(out, "\ntool: none (no `tool_root_link`)");
        return;
    };
    let _ = writeln!(
        out,
        "\ntool: the subtree of `{root}`, one dynamic body on the F/T sensor"
    );
    let prepared = match &e.prepared {
        Ok(p) => p,
        Err(why) => {
            let _ = writeln!(out, "  the simulator cannot prepare it: {why}");
            return;
        }
    };
    let Some(d) = prepared.detached.first() else {
        return;
    };
    let inertial = &d.link.inertial;
    let com_root = Point3::from(inertial.origin.xyz.0);
    // The centre of mass in the F/T frame, when the sensor sits on the link the tool
    // hangs from (as it must, to weigh it).
    let com_ft = prepared
        .link_map
        .get(&e.robot.ft_sensor_frame)
        .filter(|(fused, _)| *fused == d.parent)
        .map(|(_, sensor)| sensor.inverse() * d.offset * com_root);
    let frozen: Vec<&str> = d
        .members
        .iter()
        .filter_map(|m| e.tree.joints_above(m).last().copied())
        .filter(|j| movable(j) && d.members.contains(&j.child.link))
        .map(|j| j.name.as_str())
        .collect();
    let _ = writeln!(
        out,
        "  {} links and frames fused ({} movable joints frozen at their initial positions), hung on `{}`",
        d.members.len(),
        frozen.len(),
        d.parent
    );
    let _ = writeln!(out, "  mass {:.3} kg", inertial.mass.value);
    match com_ft {
        Some(c) => {
            let _ = writeln!(
                out,
                "  centre of mass ({:.3}, {:.3}, {:.3}) m in the F/T frame `{}`, {:.3} m from it",
                c.x,
                c.y,
                c.z,
                e.robot.ft_sensor_frame,
                c.coords.norm()
            );
        }
        None => {
            let _ = writeln!(
                out,
                "  centre of mass ({:.3}, {:.3}, {:.3}) m in `{root}`",
                com_root.x, com_root.y, com_root.z
            );
        }
    }
}

fn ft_sensor(out: &mut String, e: &Examined) {
    let ft = &e.robot.ft_sensor_frame;
    let joints = e.tree.joints_above(ft);
    let last = joints.iter().rev().find(|j| movable(j));
    let carrier = if e.tree.has_link(ft) {
        e.tree.carrier(ft)
    } else {
        "?"
    };
    let _ = writeln!(
        out,
        "\nF/T sensor: `{ft}`, fixed to `{carrier}`{}",
        last.map(|j| format!(" (after joint `{}`)", j.name))
            .unwrap_or_default()
    );
}

fn cameras(out: &mut String, e: &Examined) {
    let _ = writeln!(out, "\ncameras");
    camera(out, e, "head", &e.robot.cameras.head);
    camera(out, e, "wrist", &e.robot.cameras.wrist);
}

/// Where a camera hangs and what moves it.
fn camera(out: &mut String, e: &Examined, which: &str, spec: &CameraSpec) {
    let frame = spec.frame.as_str();
    let fov = format!(
        "{:.0}° × {:.0}°, {:.2}–{:.1} m",
        spec.hfov_deg, spec.vfov_deg, spec.min_range_m, spec.max_range_m
    );
    if !e.tree.has_link(frame) {
        let _ = writeln!(
            out,
            "  {which:<5} `{frame}`: not a frame of the URDF ({fov})"
        );
        return;
    }
    let carrier = e.tree.carrier(frame);
    let _ = writeln!(out, "  {which:<5} `{frame}` on link `{carrier}`; {fov}");
    let _ = writeln!(out, "        {}", camera_motion(e, frame));
}

/// Which chain joints move a frame, in words.
pub(super) fn camera_motion(e: &Examined, frame: &str) -> String {
    let above: Vec<&str> = e
        .tree
        .joints_above(frame)
        .iter()
        .filter(|j| movable(j))
        .map(|j| j.name.as_str())
        .collect();
    let chain = &e.robot.chain.joints;
    let moved_by: Vec<&str> = chain
        .iter()
        .map(String::as_str)
        .filter(|j| above.contains(j))
        .collect();
    let not_by: Vec<&str> = chain
        .iter()
        .map(String::as_str)
        .filter(|j| !above.contains(j))
        .collect();
    let head: Vec<&str> = e
        .robot
        .head
        .joints
        .iter()
        .map(String::as_str)
        .filter(|j| above.contains(j))
        .collect();
    let in_tool = match &e.prepared {
        Ok(p) => p
            .detached
            .first()
            .is_some_and(|d| d.members.iter().any(|m| m == frame)),
        Err(_) => false,
    };
    let mut words = if not_by.is_empty() {
        "moves with the TCP (every chain joint moves it)".to_string()
    } else if moved_by.is_empty() {
        "no chain joint moves it".to_string()
    } else {
        // Usually the joints it misses are the chain's tail: name the first and count.
        let tail = chain.ends_with(&not_by.iter().map(|j| j.to_string()).collect::<Vec<_>>());
        let missed = if tail && not_by.len() > 1 {
            format!(
                "{} (and the {} chain joints after it)",
                not_by[0],
                not_by.len() - 1
            )
        } else {
            not_by.join(", ")
        };
        format!(
            "moved by chain joint(s) {} only: it sits before {missed}, which move the TCP and not the camera",
            moved_by.join(", ")
        )
    };
    if !head.is_empty() {
        words += &format!("; the head joints {} turn it", head.join(", "));
    }
    if in_tool {
        words += "; on the tool body";
    }
    words
}

fn head(out: &mut String, e: &Examined) {
    let h = &e.robot.head;
    if h.joints.is_empty() {
        let _ = writeln!(
            out,
            "\nhead chain: none (the head camera stays where the initial posture puts it)"
        );
        return;
    }
    let _ = writeln!(
        out,
        "\nhead chain {} → {}: {} joints",
        h.base_link,
        e.robot.cameras.head.frame,
        h.joints.len()
    );
    joint_rows(out, e, &h.joints);
    if let Some(Err(why)) = &e.head {
        let _ = writeln!(out, "  the on-board head model cannot be built: {why}");
    }
}

/// A direction in B in words ("forward, 12° below level").
pub(super) fn direction_words(v: &Vector3<f64>) -> String {
    let v = v.normalize();
    let elevation_deg = v.z.clamp(-1.0, 1.0).asin().to_degrees();
    if elevation_deg > 60.0 {
        return format!("up ({elevation_deg:.0}° above level)");
    }
    if elevation_deg < -60.0 {
        return format!("down ({:.0}° below level)", -elevation_deg);
    }
    let heading_deg = v.y.atan2(v.x).to_degrees();
    let way = match heading_deg {
        h if h.abs() <= 30.0 => "forward",
        h if (30.0..=60.0).contains(&h) => "forward-left",
        h if (-60.0..-30.0).contains(&h) => "forward-right",
        h if (60.0..=120.0).contains(&h) => "left",
        h if (-120.0..-60.0).contains(&h) => "right",
        _ => "backward",
    };
    let level = if elevation_deg.abs() < 3.0 {
        "level".to_string()
    } else if elevation_deg > 0.0 {
        format!("{elevation_deg:.0}° above level")
    } else {
        format!("{:.0}° below level", -elevation_deg)
    };
    format!("{way} ({heading_deg:+.0}° from B's +x), {level}")
}

/// An axis of E in words ("E's +z").
pub(super) fn axis_words(a: &[f64; 3]) -> String {
    let v = Vector3::from(*a);
    let names = ["x", "y", "z"];
    for (i, n) in names.iter().enumerate() {
        let unit = Vector3::ith(i, 1.0);
        if (v.normalize() - unit).norm() < 1e-9 {
            return format!("E's +{n}");
        }
        if (v.normalize() + unit).norm() < 1e-9 {
            return format!("E's −{n}");
        }
    }
    format!("E's ({:.3}, {:.3}, {:.3})", v.x, v.y, v.z)
}

/// Where the approach axis points relative to the tool: the angle, deg, between it and
/// the line from the F/T frame to the TCP, in E (None when the two coincide or the
/// model cannot say).
pub(super) fn approach_vs_tool(e: &Examined) -> Option<f64> {
    let model = e.arm.as_ref().ok()?;
    let k = Kinematics::new(model, &e.q0(model)).ok()?;
    let ft = model.frame(&e.robot.ft_sensor_frame).ok()?;
    let x_be = k.x_be();
    let wrist_to_tcp = x_be.translation.vector - k.frame_pose(model, ft).translation.vector;
    if wrist_to_tcp.norm() < 0.02 {
        return None;
    }
    let in_e = x_be.rotation.inverse() * wrist_to_tcp;
    let a = Vector3::from(e.robot.harvest.approach_axis).normalize();
    Some(
        a.dot(&in_e.normalize())
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees(),
    )
}

fn harvest_axes(out: &mut String, e: &Examined) {
    let h = &e.robot.harvest;
    let _ = writeln!(out, "\nharvest axes (the TCP's orientation while harvesting: approach along B's +x, level; up along B's +z)");
    let along = match approach_vs_tool(e) {
        Some(deg) if deg <= 30.0 => format!(
            ", along the tool: away from the wrist towards the TCP ({deg:.0}° off that line)"
        ),
        Some(deg) if deg >= 150.0 => {
            format!(", back into the wrist ({deg:.0}° from the wrist→TCP line)")
        }
        Some(deg) => format!(", across the tool ({deg:.0}° from the wrist→TCP line)"),
        None => String::new(),
    };
    let _ = writeln!(
        out,
        "  the approach axis is {}{along}",
        axis_words(&h.approach_axis)
    );
    let _ = writeln!(out, "  up is {}", axis_words(&h.up_axis));
    let Ok(model) = &e.arm else {
        return;
    };
    let Ok(k) = Kinematics::new(model, &e.q0(model)) else {
        return;
    };
    let r = k.x_be().rotation;
    let a = r * Vector3::from(h.approach_axis);
    let u = r * Vector3::from(h.up_axis);
    let p = k.x_be().translation.vector;
    let off_deg = r.angle_to(&e.supervisor.harvest_orientation).to_degrees();
    let _ = writeln!(
        out,
        "  at the initial posture the TCP is at ({:.3}, {:.3}, {:.3}) m in B; the approach axis points {}; up points {}; {off_deg:.0}° from the harvest orientation",
        p.x,
        p.y,
        p.z,
        direction_words(&a),
        direction_words(&u)
    );
}
