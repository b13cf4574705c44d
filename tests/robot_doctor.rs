//! `vinebench robot`: the doctor's report on the bundled profiles, one broken profile
//! per problem class (reported with its fix, exit status 1), the reachability map
//! against the bundled scenarios (where they harvest, all three poses are reachable;
//! where they give a bunch up, not), and the template on a small URDF of our own.

#[path = "support/external.rs"]
mod external;

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Point3, Vector3};
use vinebench::robot_doctor::reach::check_cell;
use vinebench::robot_doctor::{diagnose, template, Diagnosis, DoctorOptions, Grid};
use vinebench::scenario::Scenario;
use vinebench_sim::bundled;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vinebench-doctor-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small grid in front of vinebench's robot: the doctor's sweep in well under a
/// second.
fn small_grid() -> Grid {
    Grid {
        x: "0.3:0.5:0.1".parse().unwrap(),
        y: "-0.4:-0.2:0.1".parse().unwrap(),
        z: "1.6".parse().unwrap(),
    }
}

fn doctor(profile: &str) -> Diagnosis {
    diagnose(&DoctorOptions {
        profile: profile.into(),
        out: None,
        grid: small_grid(),
    })
    .unwrap()
}

/// vinebench's bundled profile with `edit` applied, written to `dir` (the URDF named
/// inside the bundle).
fn edited_profile(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> String {
    let ours = bundled::read_to_string(&bundled::profile_path("vinebench_dual_arm")).unwrap();
    let text = edit(ours.replace("../robot/", "bundled:robot/"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

fn has_problem(d: &Diagnosis, what: &str, fix: &str) -> bool {
    d.problems
        .iter()
        .any(|p| p.what.contains(what) && p.fix.contains(fix))
}

#[test]
fn the_bundled_default_profile_is_described_top_to_bottom_without_problems() {
    let d = doctor("vinebench_dual_arm");
    assert!(d.problems.is_empty(), "{}", d.text);
    let order = [
        "chain base_link → right_tcp (the TCP, frame E): 9 joints",
        "arm_right_4_joint      revolute    [0.000, 2.360] rad",
        "tool: the subtree of `right_tool_link`",
        "mass 0.600 kg",
        "F/T sensor: `right_ft_sensor`, fixed to `arm_right_7_link`",
        "head  `head_camera` on link `head_tilt_link`",
        "the head joints head_pan_joint, head_tilt_joint turn it",
        "wrist `right_wrist_camera` on link `arm_right_7_link`",
        "moves with the TCP",
        "head chain torso_yaw_link → head_camera: 2 joints",
        "the approach axis is E's +z, along the tool",
        "up is E's +y",
        "reachability",
        "z = 1.60 m: all three reachable",
        "problems: none",
    ];
    let mut at = 0;
    for line in order {
        let found = d.text[at..].find(line);
        assert!(
            found.is_some(),
            "`{line}` missing (or out of order) in\n{}",
            d.text
        );
        at += found.unwrap_or(0);
    }
}

#[test]
fn the_bundled_tiago_profile_is_described_without_problems() {
    if std::env::var_os("VINEBENCH_EXAMPLE_ROBOT_DATA").is_none() {
        external::missing(
            "example-robot-data",
            "set VINEBENCH_EXAMPLE_ROBOT_DATA to its share/example-robot-data",
        );
        return;
    }
    let d = diagnose(&DoctorOptions {
        profile: "tiago_dual".into(),
        out: None,
        grid: Grid {
            z: "1.2".parse().unwrap(),
            ..small_grid()
        },
    })
    .unwrap();
    assert!(d.problems.is_empty(), "{}", d.text);
    for line in [
        "chain base_footprint → hand_right_grasping_frame (the TCP, frame E): 8 joints",
        "tool: the subtree of `wrist_right_ft_tool_link`",
        "head  `xtion_rgb_optical_frame` on link `head_2_link`",
        "moved by chain joint(s) torso_lift_joint only",
        "wrist `hand_right_wrist_camera`",
        "the approach axis is E's +x, along the tool",
        "up points up",
    ] {
        assert!(d.text.contains(line), "`{line}` missing in\n{}", d.text);
    }
}

#[test]
fn a_missing_camera_frame_is_reported_with_the_frames_to_choose_from() {
    let dir = scratch("camera");
    let p = edited_profile(&dir, "camera", |t| {
        t.replace(
            "frame = \"right_wrist_camera\"",
            "frame = \"right_palm_camera\"",
        )
    });
    let d = doctor(&p);
    assert!(
        has_problem(
            &d,
            "cameras.wrist.frame `right_palm_camera` is not a frame",
            "[[frames]]"
        ) && has_problem(&d, "right_palm_camera", "right_wrist_camera"),
        "{}",
        d.text
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_massless_tool_is_reported() {
    let dir = scratch("massless");
    let urdf = bundled::read_to_string(&bundled::path(bundled::DEFAULT_URDF)).unwrap();
    // The tool link's mass, and only it, set to 0.
    let start = urdf.find("<link name=\"right_tool_link\"").unwrap();
    let mass = start + urdf[start..].find("<mass value=\"").unwrap();
    let end = mass + urdf[mass..].find("/>").unwrap();
    let massless = format!("{}<mass value=\"0\"{}", &urdf[..mass], &urdf[end..]);
    std::fs::write(dir.join("massless.urdf"), massless).unwrap();
    let p = edited_profile(&dir, "massless", |t| {
        t.replace("bundled:robot/vinebench_dual_arm.urdf", "massless.urdf")
    });
    let d = doctor(&p);
    assert!(
        has_problem(
            &d,
            "the tool (the subtree of `right_tool_link`",
            "<inertial> masses"
        ),
        "{}",
        d.text
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_initial_posture_at_a_limit_is_reported_with_a_value_inside() {
    let dir = scratch("limit");
    let p = edited_profile(&dir, "limit", |t| {
        t.replace("arm_right_4_joint = 1.2", "arm_right_4_joint = 0.0")
    });
    assert!(std::fs::read_to_string(&p)
        .unwrap()
        .contains("arm_right_4_joint = 0.0"));
    let d = doctor(&p);
    assert!(
        has_problem(
            &d,
            "initial position of `arm_right_4_joint` 0.000 is at its lower limit",
            "set initial_positions.arm_right_4_joint inside [0.000, 2.360], e.g. 0.236"
        ),
        "{}",
        d.text
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_approach_axis_into_the_wrist_is_reported_with_its_reverse() {
    let dir = scratch("approach");
    let p = edited_profile(&dir, "approach", |t| {
        t.replacen(
            "approach_axis = [0.0, 0.0, 1.0]",
            "approach_axis = [0.0, 0.0, -1.0]",
            1,
        )
    });
    assert!(std::fs::read_to_string(&p)
        .unwrap()
        .contains("[0.0, 0.0, -1.0]"));
    let d = doctor(&p);
    assert!(
        has_problem(
            &d,
            "points back into the wrist",
            "approach_axis = [-0, -0, 1]"
        ),
        "{}",
        d.text
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_chain_joint_off_the_path_is_reported_with_the_path() {
    let dir = scratch("chain");
    let p = edited_profile(&dir, "chain", |t| {
        t.replacen("\"arm_right_7_joint\"", "\"arm_left_7_joint\"", 1)
    });
    let d = doctor(&p);
    assert!(
        has_problem(
            &d,
            "chain.joints arm_left_7_joint are not on the path",
            "arm_right_7_joint"
        ),
        "{}",
        d.text
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_command_exits_1_on_problems_0_without_and_2_on_a_usage_error() {
    let dir = scratch("cli");
    let bad = edited_profile(&dir, "bad", |t| {
        t.replace("frame = \"right_wrist_camera\"", "frame = \"nope\"")
    });
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_vinebench"))
            .arg("robot")
            .args(args)
            .output()
            .unwrap()
    };
    let small = ["--x", "0.4", "--y", "-0.3", "--z", "1.6"];
    let out = run(&[&[bad.as_str()][..], &small].concat());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("problems: 1") && text.contains("fix: name the camera's optical frame"),
        "{text}"
    );
    let out = run(&[&["vinebench_dual_arm"][..], &small].concat());
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    for usage in [
        &["vinebench_dual_arm", "--x", "1:0:0.1"][..],
        &[],
        &["--new", "x"],
    ] {
        let out = run(usage);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{usage:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The cut point of each bunch of a scenario, in the robot's base frame.
fn cut_points_b(s: &Scenario) -> Vec<Vector3<f64>> {
    let x_wb = s.scene.robot_pose.isometry();
    s.scene
        .bunch
        .iter()
        .map(|b| {
            let cut_w = Vector3::from(b.attachment_m)
                - Vector3::z() * (b.cut_fraction * b.peduncle_length_m);
            x_wb.inverse_transform_point(&Point3::from(cut_w)).coords
        })
        .collect()
}

/// Where a bundled scenario harvests every bunch, the map has all three poses
/// reachable at each bunch's cut point; where it gives one up for being out of reach,
/// the map does not.
#[test]
fn the_map_agrees_with_the_bundled_scenarios() {
    let mut files = vec![
        root().join("scenarios/clear_view.toml"),
        root().join("scenarios/row_mixed.toml"),
        root().join("scenarios/two_occluded.toml"),
    ];
    if std::env::var_os("VINEBENCH_EXAMPLE_ROBOT_DATA").is_some() {
        files.push(root().join("scenarios/tiago_dual/clear_view.toml"));
    }
    for file in &files {
        let s = Scenario::load(file).unwrap();
        assert_eq!(
            s.expect.harvested,
            Some(s.scene.bunch.len()),
            "{}",
            file.display()
        );
        let model = s.scene.robot.model().unwrap();
        let q0 = initial_q(&s, &model);
        for p in cut_points_b(&s) {
            let cell = check_cell(&model, &q0, &s.supervisor, p);
            assert!(cell.all(), "{}: bunch at {p:?}: {cell:?}", file.display());
        }
    }
    // out_of_reach.toml: its bunch at x = 1.10 m is given up, the other harvested.
    let s = Scenario::load(&root().join("scenarios/out_of_reach.toml")).unwrap();
    assert_eq!(s.expect.harvested, Some(1));
    let model = s.scene.robot.model().unwrap();
    let q0 = initial_q(&s, &model);
    let cells: Vec<_> = cut_points_b(&s)
        .into_iter()
        .map(|p| check_cell(&model, &q0, &s.supervisor, p))
        .collect();
    assert_eq!(cells.iter().filter(|c| c.all()).count(), 1, "{cells:?}");
    assert!(
        cells.iter().any(|c| c.point_m.x > 1.0 && !c.all()),
        "{cells:?}"
    );
}

fn initial_q(
    s: &Scenario,
    model: &vinebench_controller::model::RobotModel,
) -> nalgebra::DVector<f64> {
    let limits = model.limits();
    nalgebra::DVector::from_iterator(
        model.dof(),
        model.joint_names().iter().zip(limits).map(|(j, l)| {
            s.scene
                .robot
                .initial_positions
                .get(j)
                .copied()
                .unwrap_or(0.0)
                .clamp(l.position_min, l.position_max)
        }),
    )
}

/// The files of the map: PNG, SVG and a CSV with a row per cell; the cell of
/// clear_view's bunch reachable, the cell of out_of_reach's far bunch not.
#[test]
fn the_map_is_written_as_png_svg_and_csv() {
    let dir = scratch("map");
    let d = diagnose(&DoctorOptions {
        profile: "vinebench_dual_arm".into(),
        out: Some(dir.join("maps")),
        grid: Grid {
            x: "0.4:1.1:0.7".parse().unwrap(),
            y: "-0.3".parse().unwrap(),
            z: "1.6".parse().unwrap(),
        },
    })
    .unwrap();
    let names: Vec<String> = d
        .written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "vinebench_dual_arm-reach.png",
            "vinebench_dual_arm-reach.svg",
            "vinebench_dual_arm-reach.csv"
        ]
    );
    let csv = std::fs::read_to_string(dir.join("maps/vinebench_dual_arm-reach.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], "x_m,y_m,z_m,view,pre_grasp,cut");
    assert_eq!(rows[1], "0.4,-0.3,1.6,1,1,1", "{csv}");
    assert!(
        rows[2].starts_with("1.1,-0.3,1.6,") && rows[2] != "1.1,-0.3,1.6,1,1,1",
        "{csv}"
    );
    assert_eq!(rows.len(), 3);
    let png = std::fs::read(dir.join("maps/vinebench_dual_arm-reach.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(dir.join("maps/vinebench_dual_arm-reach.svg")).unwrap();
    assert!(svg.contains("all three") && svg.contains("x (forward) [m]"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small arm of our own: a base, a torso lift, four revolute joints (one of them
/// continuous), a flange, a hand with two fingers and a TCP frame fixed to it.
const SMALL_ARM: &str = r#"<?xml version="1.0"?>
<robot name="small_arm">
  <link name="base"/>
  <link name="torso"><inertial><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="upper"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="fore"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="wrist_a"><inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="wrist_b"><inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="flange"><inertial><mass value="0.2"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="hand"><inertial><origin xyz="0 0 0.05"/><mass value="0.4"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <collision><origin xyz="0 0 0.04"/><geometry><box size="0.06 0.08 0.08"/></geometry></collision></link>
  <link name="finger_l"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="finger_r"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="hand_tcp"/>
  <link name="head_camera_optical_frame"/>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="torso"/><origin xyz="0 0 0.8"/><axis xyz="0 0 1"/><limit lower="0" upper="0.4" velocity="0.1" effort="100"/></joint>
  <joint name="camera_mount" type="fixed"><parent link="torso"/><child link="head_camera_optical_frame"/><origin xyz="0.1 0 0.6" rpy="-1.9 0 -1.5708"/></joint>
  <joint name="shoulder_yaw" type="revolute"><parent link="torso"/><child link="upper"/><origin xyz="0 0 0.4"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" velocity="1.5" effort="50"/></joint>
  <joint name="shoulder_pitch" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="1.5" effort="50"/></joint>
  <joint name="elbow" type="revolute"><parent link="fore"/><child link="wrist_a"/><origin xyz="0.35 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" velocity="1.5" effort="30"/></joint>
  <joint name="wrist_roll" type="continuous"><parent link="wrist_a"/><child link="wrist_b"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/><limit velocity="2" effort="10"/></joint>
  <joint name="wrist_pitch" type="revolute"><parent link="wrist_b"/><child link="flange"/><origin xyz="0.05 0 0" rpy="0 1.5708 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="2" effort="10"/></joint>
  <joint name="hand_mount" type="fixed"><parent link="flange"/><child link="hand"/><origin xyz="0 0 0.02"/></joint>
  <joint name="finger_l_joint" type="prismatic"><parent link="hand"/><child link="finger_l"/><origin xyz="0 0.02 0.08"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" velocity="0.1" effort="10"/></joint>
  <joint name="finger_r_joint" type="prismatic"><parent link="hand"/><child link="finger_r"/><origin xyz="0 -0.02 0.08"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04" velocity="0.1" effort="10"/></joint>
  <joint name="tcp_joint" type="fixed"><parent link="hand"/><child link="hand_tcp"/><origin xyz="0 0 0.1"/></joint>
</robot>
"#;

/// The template of a small URDF: the chain, tool, TCP, head camera and harvest axes it
/// guesses, and the doctor's verdict on it (it loads; what it finds is listed).
#[test]
fn the_template_of_a_small_urdf_is_a_profile_the_doctor_checks() {
    let dir = scratch("template");
    let urdf = dir.join("small_arm.urdf");
    std::fs::write(&urdf, SMALL_ARM).unwrap();
    let text = template::new_profile("small", &urdf).unwrap();
    for line in [
        "joints = [\"lift\", \"shoulder_yaw\", \"shoulder_pitch\", \"elbow\", \"wrist_roll\", \"wrist_pitch\"]",
        "tool_root_link = \"hand\"",
        "ft_sensor_frame = \"flange\"",
        "tip_link = \"hand_tcp\"",
        "base_link = \"base\"",
        "frame = \"head_camera_optical_frame\"",
        "approach_axis = [0.0, 0.0, 1.0]",
        "wrist_roll = 0.000  # continuous",
    ] {
        assert!(text.contains(line), "`{line}` missing in\n{text}");
    }
    // No head joint turns the camera: no [head] table.
    assert!(!text.contains("\n[head]\n"), "{text}");
    let profile = dir.join("small.toml");
    std::fs::write(&profile, &text).unwrap();
    let d = diagnose(&DoctorOptions {
        profile: profile.to_string_lossy().into_owned(),
        out: None,
        grid: Grid {
            x: "0.3:0.7:0.2".parse().unwrap(),
            y: "-0.2:0.2:0.2".parse().unwrap(),
            z: "1.2:1.4:0.2".parse().unwrap(),
        },
    })
    .unwrap();
    assert!(d.text.contains("chain base → hand_tcp"), "{}", d.text);
    assert!(
        d.text
            .contains("wrist_roll             continuous  none (continuous)"),
        "{}",
        d.text
    );
    assert!(d.text.contains("2 movable joints frozen"), "{}", d.text);
    // Whatever it finds comes with a fix; the template loads, so none is a load error.
    assert!(
        d.problems
            .iter()
            .all(|p| !p.fix.is_empty() && !p.what.contains("does not load")),
        "{}",
        d.text
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--new … --out FILE` never overwrites a file silently.
#[test]
fn the_template_does_not_overwrite_without_force() {
    let dir = scratch("overwrite");
    let urdf = dir.join("small_arm.urdf");
    std::fs::write(&urdf, SMALL_ARM).unwrap();
    let out = dir.join("p.toml");
    std::fs::write(&out, "keep me").unwrap();
    let run = |force: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_vinebench"));
        c.args(["robot", "--new", "small", "--urdf"])
            .arg(&urdf)
            .arg("--out")
            .arg(&out);
        if force {
            c.arg("--force");
        }
        c.output().unwrap()
    };
    let refused = run(false);
    assert_eq!(refused.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--force"));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me");
    let forced = run(true);
    assert_eq!(forced.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&forced.stderr).contains("overwritten"));
    assert!(std::fs::read_to_string(&out).unwrap().contains("[chain]"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A profile that does not load is a problem like any other: named, with a fix.
#[test]
fn a_profile_that_does_not_load_is_one_problem_naming_it() {
    let d = doctor("no_such_robot");
    assert_eq!(d.problems.len(), 1, "{}", d.text);
    assert!(
        has_problem(
            &d,
            "no robot profile `no_such_robot` (bundled: tiago_dual, vinebench_dual_arm",
            "correct"
        ),
        "{}",
        d.text
    );
    assert!(d.map.is_none() && d.written.is_empty());
}
