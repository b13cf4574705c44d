//! `vinebench defaults` prints a complete scenario: it parses back to exactly the
//! defaults (every value printed without loss), every key carries a comment, and the
//! file validates and runs end to end keeping the invariants.

use std::path::PathBuf;
use std::process::Command;

use vinebench::closed_loop::ClosedLoop;
use vinebench::scenario::{Scenario, ScenarioFile};

fn defaults_text() -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_vinebench"))
        .arg("defaults")
        .output()
        .expect("the vinebench binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

#[test]
fn defaults_parse_back_to_the_defaults_and_every_key_is_documented() {
    let text = defaults_text();
    let parsed: ScenarioFile = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(
        parsed,
        ScenarioFile::example(),
        "the printed values are the defaults"
    );
    let mut keys = 0;
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('[') {
            continue;
        }
        keys += 1;
        let (_, comment) = line
            .split_once("  # ")
            .unwrap_or_else(|| panic!("no comment on `{line}`"));
        assert!(comment.trim().len() > 3, "an empty comment on `{line}`");
    }
    // Every section the bench knows is there.
    for section in [
        "[scenario]",
        "[robot]",
        "[[bunch]]",
        "[[leaf]]",
        "[controller]",
        "[controller.hqp]",
        "[supervisor]",
        "[estimator]",
        "[perception]",
        "[operator]",
        "[operator.hand]",
        "[recording]",
        "[judge]",
        "[expect]",
        "[physics]",
        "[sensors.imu]",
        "[robot.cameras.wrist]",
        "[robot.harvest]",
    ] {
        assert!(text.contains(section), "no {section} in the defaults");
    }
    eprintln!("vinebench defaults: {keys} keys, each with a comment");
    assert!(keys > 100, "only {keys} keys");
}

#[test]
fn defaults_validate_and_run() {
    let dir = std::env::temp_dir().join(format!("vinebench-defaults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path: PathBuf = dir.join("defaults.toml");
    std::fs::write(&path, defaults_text()).unwrap();
    let scenario = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut run = ClosedLoop::new(&scenario).unwrap_or_else(|e| panic!("{e}"));
    let summary = vinebench::run::judged(&mut run, &scenario.judge, &mut [])
        .unwrap_or_else(|e| panic!("{e}"));
    let failures = summary.failures(&scenario.expect, &scenario.judge);
    eprintln!(
        "defaults: modes {}, {} queries, {:.1} s simulated",
        summary.mode_sequence(),
        summary.queries,
        summary.sim_time_s
    );
    assert!(failures.is_empty(), "{failures:?}");
    assert!(summary.sim_time_s > 1.0, "the run did something");
    let _ = std::fs::remove_dir_all(&dir);
}
