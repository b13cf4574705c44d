//! The binary works anywhere: copied into a fresh folder outside the clone, it prints
//! the defaults, and checks and runs them and a bundled scenario from that folder.
//! The robot comes from the binary itself (profiles and URDF bundled); the files name
//! it by profile only, never by a path that could lead back to the clone.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Mutex;

/// Held while a test copies the binary and while it starts one. A process forked by
/// one test while another still holds its copy open for writing inherits that
/// descriptor until it execs, and the copy then fails to start ("text file busy").
static FORK_OR_COPY: Mutex<()> = Mutex::new(());

/// The test binary copied to `to`, with no other test forking meanwhile.
fn copy_binary(to: &Path) {
    let _guard = FORK_OR_COPY.lock().unwrap_or_else(|e| e.into_inner());
    std::fs::copy(env!("CARGO_BIN_EXE_vinebench"), to).unwrap();
}

const CLONE: &str = env!("CARGO_MANIFEST_DIR");

/// A fresh folder outside the clone, removed when dropped.
struct Elsewhere(PathBuf);

impl Elsewhere {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("vinebench-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let dir = std::fs::canonicalize(&dir).unwrap();
        let clone = std::fs::canonicalize(CLONE).unwrap();
        assert!(
            !dir.starts_with(&clone),
            "{} is inside the clone",
            dir.display()
        );
        Self(dir)
    }
}

impl Drop for Elsewhere {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The copied binary run in `dir` with `args`, with no package path in its
/// environment (nothing outside the binary to find a robot with).
fn vinebench(bin: &Path, dir: &Path, args: &[&str]) -> Output {
    let child = {
        let _guard = FORK_OR_COPY.lock().unwrap_or_else(|e| e.into_inner());
        Command::new(bin)
            .current_dir(dir)
            .env_remove("ROS_PACKAGE_PATH")
            .env_remove("VINEBENCH_EXAMPLE_ROBOT_DATA")
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    child.wait_with_output().unwrap()
}

fn text(out: &Output) -> String {
    format!(
        "status {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn a_copied_binary_checks_and_runs_scenarios_outside_the_clone() {
    let here = Elsewhere::new("anywhere");
    let bin = here.0.join("vinebench");
    copy_binary(&bin);

    // The defaults name the robot by its profile, and no path of the clone.
    let out = vinebench(&bin, &here.0, &["defaults"]);
    assert!(out.status.success(), "{}", text(&out));
    let defaults = String::from_utf8(out.stdout).unwrap();
    assert!(
        !defaults.contains(CLONE),
        "the defaults name the clone:\n{defaults}"
    );
    assert!(defaults.contains("\nprofile = \"vinebench_dual_arm\""));
    assert!(
        !defaults.lines().any(|l| l.starts_with("urdf =")),
        "the defaults name a URDF path"
    );
    std::fs::write(here.0.join("defaults.toml"), &defaults).unwrap();

    // A bundled scenario copied next to the binary names no robot file either.
    let scenario =
        std::fs::read_to_string(Path::new(CLONE).join("scenarios/clear_view.toml")).unwrap();
    for line in scenario
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
    {
        assert!(
            !line.contains("urdf") && !line.contains(".toml") && !line.contains("package"),
            "clear_view.toml names a file: {line}"
        );
    }
    std::fs::write(here.0.join("clear_view.toml"), &scenario).unwrap();

    let out = vinebench(
        &bin,
        &here.0,
        &["check", "clear_view.toml", "defaults.toml"],
    );
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("ok: clear_view.toml") && stdout.contains("ok: defaults.toml"),
        "{}",
        text(&out)
    );

    let out = vinebench(&bin, &here.0, &["run", "clear_view.toml"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("expect: met"),
        "{}",
        text(&out)
    );

    // The bundled profiles are listed from the binary; a bad one names its scenario.
    std::fs::write(
        here.0.join("nope.toml"),
        "robot = \"nope\"\n\n[scenario]\nname = \"nope\"\n",
    )
    .unwrap();
    let out = vinebench(&bin, &here.0, &["check", "nope.toml"]);
    assert!(!out.status.success(), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("nope.toml")
            && stderr.contains("tiago_dual")
            && stderr.contains("vinebench_dual_arm"),
        "{}",
        text(&out)
    );
}

/// A mistake in a bundled robot's use names the bundled file: an override that names a
/// joint the bundled URDF lacks.
#[test]
fn an_error_in_the_bundled_urdf_says_it_is_bundled() {
    let here = Elsewhere::new("anywhere-bad");
    let bin = here.0.join("vinebench");
    copy_binary(&bin);
    std::fs::write(
        here.0.join("bad.toml"),
        "[scenario]\nname = \"bad\"\n\n[robot.initial_positions]\nno_such_joint = 0.1\n",
    )
    .unwrap();
    let out = vinebench(&bin, &here.0, &["check", "bad.toml"]);
    assert!(!out.status.success(), "{}", text(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bundled:robot/vinebench_dual_arm.urdf")
            && stderr.contains("no_such_joint"),
        "{}",
        text(&out)
    );
}
