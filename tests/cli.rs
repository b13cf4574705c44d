//! The command line as a user meets it: generated help for every verb, clap's error
//! and exit status 2 for a wrong flag, one error format (`error:` and the message, no
//! backtrace unless asked for) whatever `RUST_BACKTRACE` says, every error of a
//! scenario file from `check`, and output folders created before a run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vinebench(args: &[&str], envs: &[(&str, &str)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_vinebench"));
    command
        .args(args)
        .env_remove("VINEBENCH_BACKTRACE")
        .env("RUST_BACKTRACE", "1");
    for (k, v) in envs {
        command.env(k, v);
    }
    command.output().expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A fresh folder of this test's own.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vinebench-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    dir
}

const VERBS: [&str; 9] = [
    "run",
    "check",
    "defaults",
    "figures",
    "campaign",
    "demo",
    "imu-replay",
    "imu-synth",
    "imu-error",
];

#[test]
fn every_verb_has_generated_help() {
    let top = vinebench(&["--help"], &[]);
    assert!(top.status.success(), "{}", stderr(&top));
    for verb in VERBS {
        assert!(stdout(&top).contains(verb), "`{verb}` missing from --help");
        let help = vinebench(&[verb, "--help"], &[]);
        assert!(help.status.success(), "{verb} --help: {}", stderr(&help));
        assert!(
            stdout(&help).contains("Usage: vinebench"),
            "{verb}: {}",
            stdout(&help)
        );
    }
    let run = stdout(&vinebench(&["run", "--help"], &[]));
    for flag in ["--seed", "--rrd", "--figures", "--csv"] {
        assert!(run.contains(flag), "run --help lacks {flag}");
    }
    let merge = vinebench(&["campaign", "merge", "--help"], &[]);
    assert!(stdout(&merge).contains("--out"), "{}", stdout(&merge));
    let version = vinebench(&["--version"], &[]);
    assert_eq!(
        stdout(&version).trim(),
        format!("vinebench {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn a_wrong_flag_is_a_usage_error_with_status_2() {
    for args in [
        &["run", "scenarios/clear_view.toml", "--sead", "3"][..],
        &["run"][..],
        &["frobnicate"][..],
        &["run", "scenarios/clear_view.toml", "--seed", "three"][..],
        &["campaign"][..],
    ] {
        let out = vinebench(args, &[]);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).starts_with("error:"),
            "{args:?}: {}",
            stderr(&out)
        );
    }
}

#[test]
fn completions_are_generated() {
    let out = vinebench(&["completions", "bash"], &[]);
    assert!(out.status.success());
    assert!(stdout(&out).contains("imu-replay"));
}

/// A scenario file in `dir` whose `[controller]`, `[supervisor]` and second
/// `[[bunch]]` are each wrong in their own way.
fn three_errors(dir: &Path) -> PathBuf {
    let path = dir.join("three.toml");
    std::fs::write(
        &path,
        "[scenario]\nname = \"three errors\"\n\n\
         [[bunch]]\nattachment_m = [0.40, -0.30, 1.62]\n\n\
         [[bunch]]\nattachement_m = [0.40, 0.10, 1.62]\n\n\
         [controller]\nno_such_gain = 1.0\n\n\
         [supervisor]\nmax_queries = \"four\"\n",
    )
    .expect("writing the scenario");
    path
}

#[test]
fn errors_have_one_format_and_no_backtrace_unless_asked() {
    let dir = scratch("format");
    let bad = three_errors(&dir);
    let bad = bad.to_str().expect("a UTF-8 path");
    for verb in ["run", "check"] {
        let out = vinebench(&[verb, bad], &[]);
        assert_eq!(out.status.code(), Some(1), "{verb}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.starts_with("error: "), "{verb}: {err}");
        assert!(err.contains(bad), "{verb} names the file: {err}");
        assert!(!err.to_lowercase().contains("backtrace"), "{verb}: {err}");
        assert!(!err.contains("panicked"), "{verb}: {err}");
    }
    let asked = vinebench(&["run", bad], &[("VINEBENCH_BACKTRACE", "1")]);
    assert!(stderr(&asked).contains("backtrace"), "{}", stderr(&asked));
    let flag = vinebench(&["--debug", "run", bad], &[]);
    assert!(stderr(&flag).contains("backtrace"), "{}", stderr(&flag));
    let missing = vinebench(&["run", "/nonexistent/x.toml"], &[]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(
        stderr(&missing).starts_with("error: /nonexistent/x.toml"),
        "{}",
        stderr(&missing)
    );
}

#[test]
fn check_reports_every_error_in_a_file() {
    let dir = scratch("three");
    let bad = three_errors(&dir);
    let out = vinebench(&["check", bad.to_str().expect("UTF-8")], &[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    for (line, what) in [(8, "attachement_m"), (11, "no_such_gain"), (14, "four")] {
        assert!(
            err.contains(&format!("line {line}")) && err.contains(what),
            "line {line} ({what}) missing from:\n{err}"
        );
    }
    assert_eq!(err.matches("error: ").count(), 3, "{err}");
}

#[test]
fn range_errors_are_all_reported_too() {
    let dir = scratch("ranges");
    let path = dir.join("ranges.toml");
    std::fs::write(
        &path,
        "[scenario]\nname = \"ranges\"\nduration_s = -1\n\n\
         [[bunch]]\nattachment_m = [0.40, -0.30, 1.62]\n\n\
         [supervisor]\nrelease_s = -2.0\n",
    )
    .expect("writing the scenario");
    let out = vinebench(&["check", path.to_str().expect("UTF-8")], &[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("scenario.duration_s"), "{err}");
    assert!(err.contains("supervisor.release_s"), "{err}");
    assert_eq!(err.matches("error: ").count(), 2, "{err}");
}

#[test]
fn outputs_go_into_folders_that_do_not_exist_yet() {
    let dir = scratch("outputs");
    let scenario = dir.join("short.toml");
    let text = "[scenario]\nname = \"short\"\nduration_s = 1.0\n\n\
                [[bunch]]\nattachment_m = [0.40, -0.30, 1.62]\n";
    std::fs::write(&scenario, text).expect("writing the scenario");
    let csv = dir.join("a/b/run.csv");
    let rrd = dir.join("c/d/run.rrd");
    let figures = dir.join("e/f");
    let out = vinebench(
        &[
            "run",
            scenario.to_str().expect("UTF-8"),
            "--csv",
            csv.to_str().expect("UTF-8"),
            "--rrd",
            rrd.to_str().expect("UTF-8"),
            "--figures",
            figures.to_str().expect("UTF-8"),
        ],
        &[],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(csv.is_file() && rrd.is_file());
    let png = figures.join("short-vinebench_dual_arm.png");
    assert!(
        png.is_file(),
        "{:?}",
        std::fs::read_dir(&figures).map(|d| d.count())
    );
    // A file where a folder must go is refused before the run, naming the flag.
    let blocked = dir.join("blocked");
    std::fs::write(&blocked, "").expect("a file");
    let out = vinebench(
        &[
            "run",
            scenario.to_str().expect("UTF-8"),
            "--csv",
            blocked.join("run.csv").to_str().expect("UTF-8"),
        ],
        &[],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("--csv"), "{}", stderr(&out));
}
