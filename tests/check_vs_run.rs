//! `vinebench check` is `vinebench run` without the simulation: for a set of broken
//! scenario files (bad geometry, missing or malformed URDF, unknown joint or frame, bad
//! gains, non-positive durations, zero counts, unknown keys) `check` fails exactly when
//! `run` fails before its first tick, both messages name the scenario file first, and
//! the key or inner file at fault; a good file passes both. Never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ROBOT: &str = r#"
[robot]
urdf = "URDF"
tool_root_link = "right_tool_link"
ft_sensor_frame = "right_ft_sensor"
[robot.chain]
base_link = "base_link"
tip_link = "right_tcp"
joints = ["torso_lift_joint", "torso_yaw_joint", "arm_right_1_joint", "arm_right_2_joint",
          "arm_right_3_joint", "arm_right_4_joint", "arm_right_5_joint", "arm_right_6_joint",
          "arm_right_7_joint"]
"#;

fn our_urdf() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/robot/vinebench_dual_arm.urdf"
    )
    .to_string()
}

fn header(duration_s: f64) -> String {
    format!("[scenario]\nname = \"probe\"\nduration_s = {duration_s}\n\n[[bunch]]\nattachment_m = [0.40, -0.30, 1.62]\n")
}

/// (file name, contents, what the message must name besides the file).
fn broken(dir: &Path) -> Vec<(&'static str, String, String)> {
    let malformed = dir.join("malformed.urdf");
    std::fs::write(&malformed, "<robot name=\"x\"><link name=").unwrap();
    let robot = |urdf: &str| ROBOT.replace("URDF", urdf);
    vec![
        (
            "bunch_in_robot.toml",
            "[scenario]\nname = \"x\"\n[[bunch]]\nattachment_m = [-0.25, 0.0, 1.5]\n".into(),
            "bunch[0]".into(),
        ),
        (
            "missing_urdf.toml",
            header(1.0) + &robot("no_such_robot.urdf"),
            "no_such_robot.urdf".into(),
        ),
        (
            "malformed_urdf.toml",
            header(1.0) + &robot(malformed.to_str().unwrap()),
            "malformed.urdf".into(),
        ),
        (
            "unknown_joint.toml",
            header(1.0) + &robot(&our_urdf()).replace("arm_right_7_joint", "arm_right_8_joint"),
            "arm_right_8_joint".into(),
        ),
        (
            "unknown_ft_frame.toml",
            header(1.0) + &robot(&our_urdf()).replace("right_ft_sensor", "no_such_frame"),
            "no_such_frame".into(),
        ),
        (
            "unknown_camera_frame.toml",
            header(1.0) + "[robot.cameras.wrist]\nframe = \"nowhere\"\n",
            "nowhere".into(),
        ),
        (
            "unknown_profile.toml",
            "robot = \"no_such_robot\"\n".to_string() + &header(1.0),
            "no_such_robot".into(),
        ),
        (
            "tool_joint_commanded.toml",
            header(1.0)
                + "[robot]\ntool_root_link = \"arm_right_7_link\"\nft_sensor_frame = \"arm_right_6_link\"\n",
            "arm_right_7_link".into(),
        ),
        (
            "negative_damping.toml",
            header(1.0) + "[controller.gains]\nk_d = [253.0, -1.0, 253.0, 27.0, 27.0, 27.0]\n",
            "controller.gains.k_d".into(),
        ),
        (
            "cbf_overshoots.toml",
            header(1.0) + "[controller]\ncbf_gamma = 1000.0\n",
            "controller.cbf_gamma".into(),
        ),
        (
            "zero_duration.toml",
            header(0.0),
            "scenario.duration_s".into(),
        ),
        (
            "zero_release.toml",
            header(1.0) + "[supervisor]\nrelease_s = 0.0\n",
            "supervisor.release_s".into(),
        ),
        (
            "negative_step.toml",
            header(1.0) + "[physics]\ndt_s = -0.001\n",
            "physics.dt_s".into(),
        ),
        (
            "zero_queries.toml",
            header(1.0) + "[supervisor]\nmax_queries = 0\n",
            "supervisor.max_queries".into(),
        ),
        (
            "zero_samples.toml",
            header(1.0) + "[perception]\npeduncle_samples = 0\n",
            "perception.peduncle_samples".into(),
        ),
        (
            "instant_move.toml",
            header(1.0) + "[operator]\nteleop = [{ move_m = [0.1, 0.0, 0.0], over_s = 0.0 }]\n",
            "operator.teleop[0].over_s".into(),
        ),
        (
            "bad_estimator.toml",
            header(1.0) + "[estimator.arm]\nforearm_m = -0.2\n",
            "estimator.arm.forearm_m".into(),
        ),
        (
            "nan_initial.toml",
            header(1.0) + "[initial_positions]\ntorso_lift_joint = nan\n",
            "initial_positions.torso_lift_joint".into(),
        ),
        (
            "unknown_key.toml",
            header(1.0) + "[supervisor]\nmax_querys = 3\n",
            "max_querys".into(),
        ),
        (
            "bad_recording.toml",
            header(1.0) + "[recording]\ngeometry_rate_hz = 0\n",
            "recording.geometry_rate_hz".into(),
        ),
    ]
}

fn vinebench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vinebench"))
        .args(args)
        .output()
        .expect("the vinebench binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// The error message after the prefix every verb writes ("error: ").
fn message<'a>(text: &'a str, prefix: &str) -> &'a str {
    text.lines()
        .find_map(|l| l.strip_prefix(prefix))
        .unwrap_or_else(|| panic!("no `{prefix}` line in:\n{text}"))
}

#[test]
fn check_fails_exactly_when_run_fails_before_the_first_tick() {
    let dir: PathBuf = std::env::temp_dir().join(format!("vinebench-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text, names) in broken(&dir) {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let file = path.to_str().unwrap();
        let check = vinebench(&["check", file]);
        let run = vinebench(&["run", file]);
        let (check_err, run_err) = (stderr(&check), stderr(&run));
        assert!(!check.status.success(), "{name}: check accepted it");
        assert!(!run.status.success(), "{name}: run accepted it");
        for (verb, text, prefix) in [
            ("check", &check_err, "error: "),
            ("run", &run_err, "error: "),
        ] {
            assert!(
                !text.contains("panicked"),
                "{name}: {verb} panicked:\n{text}"
            );
            let m = message(text, prefix);
            assert!(
                m.starts_with(file),
                "{name}: {verb} does not name the file first: {m}"
            );
            assert!(
                text.contains(&names),
                "{name}: {verb} does not name `{names}`: {text}"
            );
        }
        // Run failed before its first tick: no progress, no summary, no run-time error.
        assert!(
            !run_err.contains("at t ="),
            "{name}: run failed while running: {run_err}"
        );
        assert!(run.stdout.is_empty(), "{name}: run printed a summary");
        // One error format: run's errors are check's, word for word.
        let errors = |text: &str| -> Vec<String> {
            text.lines()
                .filter(|l| l.starts_with("error: "))
                .map(String::from)
                .collect()
        };
        assert_eq!(errors(&check_err), errors(&run_err), "{name}");
        eprintln!("{name}: {}", message(&check_err, "error: "));
    }
    let good = dir.join("good.toml");
    std::fs::write(&good, header(0.3)).unwrap();
    let good = good.to_str().unwrap();
    let check = vinebench(&["check", good]);
    assert!(
        check.status.success(),
        "check refused a good file: {}",
        stderr(&check)
    );
    let run = vinebench(&["run", good]);
    assert!(
        run.status.success(),
        "run refused a good file: {}",
        stderr(&run)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
