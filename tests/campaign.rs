//! Campaigns: the same campaign gives byte-identical `trials.csv` whatever `--jobs`
//! and however it is sharded and merged; a materialised trial run alone reproduces its
//! row; a trial that cannot run is a row with its reason and the campaign completes;
//! bad campaign files name the file and the key; and the bundled occlusion campaign,
//! 110 trials, shows what the FSM does as the leaf covers the stem.

use std::path::{Path, PathBuf};

use vinebench::campaign::row::{self, Mix, TrialRow};
use vinebench::campaign::run::{self, RunOptions, Shard};
use vinebench::campaign::Campaign;
use vinebench::closed_loop::ClosedLoop;
use vinebench::run::judged;
use vinebench::scenario::Scenario;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn out_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vinebench-campaign-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn options(out: &Path, jobs: usize, shard: Shard) -> RunOptions {
    RunOptions {
        jobs: Some(jobs),
        shard,
        out: out.to_path_buf(),
        progress: false,
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_same_campaign_gives_the_same_rows_whatever_the_jobs_and_shards() {
    let campaign = Campaign::load(&root().join("tests/fixtures/campaign_small.toml")).unwrap();
    assert_eq!(campaign.total(), 12);
    let one = out_dir("jobs1");
    let two = out_dir("jobs2");
    run::run(&campaign, &options(&one, 1, Shard::ALL)).unwrap();
    run::run(&campaign, &options(&two, 2, Shard::ALL)).unwrap();
    let rows = read(&one.join("trials.csv"));
    assert_eq!(rows.lines().count(), 13, "a header and 12 rows");
    assert_eq!(rows, read(&two.join("trials.csv")), "--jobs 1 and 2");
    assert_eq!(read(&one.join("report.md")), read(&two.join("report.md")));

    // Three shards, merged.
    let shards: Vec<PathBuf> = (0..3)
        .map(|k| {
            let dir = out_dir(&format!("shard{k}"));
            run::run(&campaign, &options(&dir, 2, Shard::new(k, 3).unwrap())).unwrap();
            let n = read(&dir.join("trials.csv")).lines().count() - 1;
            assert_eq!(n, 4, "shard {k} runs trials {k}, {}, {}", k + 3, k + 6);
            dir
        })
        .collect();
    let merged = out_dir("merged");
    let (c, rows_merged) = run::merge(&shards, &merged).unwrap();
    run::write_report(&c, &merged, &rows_merged).unwrap();
    assert_eq!(rows, read(&merged.join("trials.csv")), "merged shards");
    assert_eq!(
        read(&one.join("report.md")),
        read(&merged.join("report.md"))
    );
    assert_eq!(read(&merged.join("timings.csv")).lines().count(), 13);
    for f in [
        "success.png",
        "success.svg",
        "human_time.png",
        "human_time.svg",
        "manifest.toml",
    ] {
        assert!(merged.join(f).exists(), "{f}");
    }

    // Shards that do not cover the campaign, or cover a trial twice, do not merge.
    let e = run::merge(&shards[..2], &out_dir("partial"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing"), "{e}");
    let e = run::merge(
        &[
            shards[0].clone(),
            shards[0].clone(),
            shards[1].clone(),
            shards[2].clone(),
        ],
        &out_dir("twice"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("twice"), "{e}");
    for d in shards.iter().chain([&one, &two, &merged]) {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_materialised_trial_reproduces_its_row() {
    let campaign = Campaign::load(&root().join("tests/fixtures/campaign_small.toml")).unwrap();
    for k in [0, 7] {
        let (row, _) = run::run_trial(&campaign, k);
        let text = campaign.materialize(k).unwrap();
        // Saved beside the base scenario, as a user would run it.
        let path = root()
            .join("scenarios")
            .join(format!(".materialized-{}-{k}.toml", std::process::id()));
        std::fs::write(&path, &text).unwrap();
        let scenario = Scenario::load(&path);
        let _ = std::fs::remove_file(&path);
        let scenario = scenario.unwrap();
        assert_eq!(scenario.meta.seed, campaign.trial(k).seed);
        let summary = judged(
            &mut ClosedLoop::new(&scenario).unwrap(),
            &scenario.judge,
            &mut [],
        )
        .unwrap();
        let alone = TrialRow::from_summary(
            k,
            row.cell,
            row.seed,
            row.params.clone(),
            &summary,
            &scenario.judge,
        );
        assert_eq!(alone.line(), row.line(), "trial {k}");
    }
}

#[test]
fn a_trial_that_cannot_run_is_a_row_and_the_campaign_completes() {
    let campaign =
        Campaign::load(&root().join("tests/fixtures/campaign_broken_cell.toml")).unwrap();
    let out = out_dir("broken");
    let rows = run::run(&campaign, &options(&out, 2, Shard::ALL)).unwrap();
    assert_eq!(rows.len(), 4);
    assert!(
        rows[..2].iter().all(|r| r.success),
        "the good cell harvests"
    );
    for r in &rows[2..] {
        assert!(!r.success && r.mix == Mix::Failed);
        assert!(
            r.reason.starts_with("error:") && r.reason.contains("max_queries"),
            "{}",
            r.reason
        );
    }
    let report = read(&out.join("report.md"));
    assert!(report.contains("supervisor.max_queries = 0"), "{report}");
    assert!(report.contains("2× error:"), "the failure ranked: {report}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_campaign_files_name_the_file_and_the_key() {
    let dir = out_dir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let base = root().join("scenarios/clear_view.toml");
    let cases = [
        ("[campaign]\nname = \"x\"\nbase = \"B\"\ntrials = 2\nbogus = 1\n", "bogus"),
        ("[campaign]\nname = \"x\"\nbase = \"B\"\ntrials = 0\n", "campaign.trials"),
        (
            "[campaign]\nname = \"x\"\nbase = \"B\"\ntrials = 2\n[[random]]\nkey = \"leaf[0].size_m\"\ndist = \"uniform\"\nlow = 0.1\nhigh = 0.2\n",
            "`leaf` has 0 element(s)",
        ),
        (
            "[campaign]\nname = \"x\"\nbase = \"B\"\ntrials = 2\n[[random]]\nkey = \"a..b\"\ndist = \"uniform\"\nlow = 0.1\nhigh = 0.2\n",
            "random[0].key",
        ),
        (
            "[campaign]\nname = \"x\"\nbase = \"B\"\ntrials = 2\n[[random]]\nkey = \"supervisor.max_queries\"\ndist = \"normal\"\nmean = 3.0\n",
            "random[0].sd",
        ),
        ("[campaign]\nname = \"x\"\nbase = \"missing.toml\"\ntrials = 2\n", "campaign.base"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(
            &path,
            text.replace("\"B\"", &format!("{:?}", base.display().to_string())),
        )
        .unwrap();
        let e = Campaign::load(&path).unwrap_err().to_string();
        assert!(
            e.starts_with(&path.display().to_string()),
            "names the file: {e}"
        );
        assert!(e.contains(needle), "`{needle}` in: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The bundled occlusion campaign at 10 trials per leaf position (110 trials): with
/// the leaf well aside the robot harvests alone; centred on the line of sight it needs
/// the operator; it harvests nearly always.
#[test]
fn the_occlusion_campaign_runs_110_trials() {
    let campaign = Campaign::load(&root().join("campaigns/occlusion.toml"))
        .unwrap()
        .with_trials(10);
    assert_eq!(campaign.total(), 110);
    let out = out_dir("occlusion");
    let rows = run::run(&campaign, &options(&out, 2, Shard::ALL)).unwrap();
    assert_eq!(rows.len(), 110);
    let (cells, all) = vinebench::campaign::report::stats(&campaign, &rows);
    eprint!(
        "{}",
        vinebench::campaign::report::summary_text(
            &cells,
            &all,
            &vinebench::campaign::report::Problems::of(&rows)
        )
    );
    let aside = &cells[0];
    let centred = &cells[10];
    assert!(
        aside.mix[0] >= 8,
        "aside, A alone in {} of 10",
        aside.mix[0]
    );
    assert!(
        centred.mix[0] <= 2,
        "centred, A alone in {} of 10",
        centred.mix[0]
    );
    assert!(
        all.successes >= 100,
        "harvested in {} of 110",
        all.successes
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// `vinebench ARGS…`: its exit code, stdout and stderr.
fn vinebench(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vinebench"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Trial 3 of the small campaign run at 2 trials per cell is in grid cell 1 (cell 0
/// at the file's 6): `--materialize 3 --from DIR` rebuilds it from the run's manifest,
/// and running that file gives its row of `trials.csv`, parameters included. Without
/// the manifest or `--trials`, it refuses to guess and names both flags.
#[test]
fn materialize_from_a_run_reproduces_its_row_in_a_later_cell() {
    let file = root().join("tests/fixtures/campaign_small.toml");
    let out = out_dir("materialize");
    let campaign = Campaign::load(&file).unwrap().with_trials(2);
    run::run(&campaign, &options(&out, 2, Shard::ALL)).unwrap();
    let csv = read(&out.join("trials.csv"));
    let line = csv.lines().nth(1 + 3).unwrap();
    let path = out.join("trials.csv");
    let row = row::read_trials(&path, &csv, &campaign.param_names()).unwrap()[3].clone();
    assert_eq!((row.trial, row.cell), (3, 1), "{line}");

    let fresh = || Campaign::load(&file).unwrap();
    let text = run::materialize(fresh(), 3, None, Some(&out)).unwrap();
    assert_eq!(
        text,
        run::materialize(fresh(), 3, Some(2), None).unwrap(),
        "--trials 2 says the same"
    );
    assert_ne!(
        text,
        fresh().materialize(3).unwrap(),
        "the file's 6 per cell differ"
    );
    let path = root()
        .join("scenarios")
        .join(format!(".materialized-{}-from.toml", std::process::id()));
    std::fs::write(&path, &text).unwrap();
    let scenario = Scenario::load(&path);
    let _ = std::fs::remove_file(&path);
    let scenario = scenario.unwrap();
    assert_eq!(scenario.meta.seed, row.seed);
    assert_eq!(
        format!("{}", scenario.supervisor.max_speed_m_s),
        row.params[0]
    );
    let attachment = scenario.scene.bunch[0].attachment_m.map(|v| format!("{v}"));
    assert_eq!(attachment.join(" "), row.params[1]);
    let summary = judged(
        &mut ClosedLoop::new(&scenario).unwrap(),
        &scenario.judge,
        &mut [],
    )
    .unwrap();
    let alone = TrialRow::from_summary(
        3,
        row.cell,
        row.seed,
        row.params.clone(),
        &summary,
        &scenario.judge,
    );
    assert_eq!(
        alone.line(),
        format!("{line}\n"),
        "modes, outcome, every number"
    );

    // Neither the manifest nor --trials: an error naming both flags.
    let e = run::materialize(fresh(), 3, None, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--from DIR") && e.contains("--trials N"), "{e}");
    let file_arg = file.display().to_string();
    let (code, stdout, stderr) = vinebench(&["campaign", &file_arg, "--materialize", "3"]);
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(stderr.contains("--from DIR"), "{stderr}");
    let out_arg = out.display().to_string();
    let (code, stdout, _) = vinebench(&[
        "campaign",
        &file_arg,
        "--materialize",
        "3",
        "--from",
        &out_arg,
    ]);
    assert_eq!((code, stdout), (Some(0), text.clone()));
    // --trials contradicting the manifest, or a trial the run did not have.
    let e = run::materialize(fresh(), 3, Some(6), Some(&out))
        .unwrap_err()
        .to_string();
    assert!(e.contains("trials_per_cell = 2"), "{e}");
    let e = run::materialize(fresh(), 4, None, Some(&out))
        .unwrap_err()
        .to_string();
    assert!(e.contains("has 4 trials"), "{e}");

    // A manifest of another campaign (here: another seed) is refused.
    let other_dir = out_dir("materialize-other");
    std::fs::create_dir_all(&other_dir).unwrap();
    let other = other_dir.join("other.toml");
    let base = root().join("scenarios/clear_view.toml");
    std::fs::write(
        &other,
        read(&file).replace("seed = 11", "seed = 12").replace(
            "\"../../scenarios/clear_view.toml\"",
            &format!("{:?}", base.display().to_string()),
        ),
    )
    .unwrap();
    let e = run::materialize(Campaign::load(&other).unwrap(), 3, None, Some(&out))
        .unwrap_err()
        .to_string();
    assert!(e.contains("manifest.toml") && e.contains("not of"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&other_dir);
}

/// A campaign file under a temporary directory, its base the clear view.
fn campaign_file(tag: &str, body: &str) -> (PathBuf, PathBuf) {
    let dir = out_dir(tag);
    std::fs::create_dir_all(&dir).unwrap();
    let base = root().join("scenarios/clear_view.toml");
    let path = dir.join(format!("{tag}.toml"));
    let text = format!(
        "[campaign]\nname = \"{tag}\"\nbase = {:?}\ntrials = 1\nseed = 1\n{body}",
        base.display().to_string()
    );
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// A key the scenario format does not have, or a value of the wrong type, is an error
/// at its line in the campaign file before any trial: the file, the line, the key,
/// the valid keys; the CLI exits non-zero and creates no output directory.
#[test]
fn a_campaign_key_typo_is_rejected_before_any_trial_at_its_line() {
    let (dir, path) = campaign_file(
        "typo",
        "\n[[random]]\nkey = \"bunch[0].attachement_m\"\ndist = \"normal\"\nmean = [0.4, -0.3, 1.62]\nsd = 0.01\n",
    );
    let e = Campaign::load(&path).unwrap_err().to_string();
    let name = path.display().to_string();
    assert!(e.starts_with(&name), "names the file: {e}");
    assert!(e.contains("line 8, column 7"), "the key's line: {e}");
    assert!(e.contains("bunch[0].attachement_m"), "the key: {e}");
    assert!(e.contains("^^^^"), "a caret under it: {e}");
    assert!(e.contains("`attachment_m`"), "the valid keys: {e}");

    let out = dir.join("results");
    let out_arg = out.display().to_string();
    let (code, stdout, stderr) = vinebench(&["campaign", &name, "--out", &out_arg]);
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(
        stderr.contains("line 8") && stderr.contains("attachement_m"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing written");

    // A grid value the key's type refuses: the value's line and column.
    let (dir2, path2) = campaign_file(
        "type",
        "\n[[grid]]\nkey = \"supervisor.max_speed_m_s\"\nvalues = [0.15,\n  \"0.2\"]\n",
    );
    let e = Campaign::load(&path2).unwrap_err().to_string();
    assert!(e.contains("line 10, column 3"), "the value's line: {e}");
    assert!(
        e.contains("supervisor.max_speed_m_s") && e.contains("invalid type"),
        "{e}"
    );
    // A choice of a string for an integer key.
    let (dir3, path3) = campaign_file(
        "choice",
        "\n[[random]]\nkey = \"supervisor.max_queries\"\ndist = \"choice\"\nvalues = [2, \"three\"]\n",
    );
    let e = Campaign::load(&path3).unwrap_err().to_string();
    assert!(
        e.contains("line 10, column 14") && e.contains("max_queries"),
        "{e}"
    );
    // Floats drawn for a whole-number key the base leaves unset: at the key, with a hint.
    let (dir4, path4) = campaign_file(
        "float",
        "\n[[random]]\nkey = \"supervisor.max_queries\"\ndist = \"uniform\"\nlow = 2.0\nhigh = 4.0\n",
    );
    let e = Campaign::load(&path4).unwrap_err().to_string();
    assert!(
        e.contains("line 8, column 7") && e.contains("integer = true"),
        "{e}"
    );
    for d in [dir, dir2, dir3, dir4] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The broken-cell campaign (2 of its 4 trials cannot run) exits 1 with the problems
/// line, whole or as two shards, and so does their merge; a clean campaign exits 0.
#[test]
fn a_campaign_with_errored_trials_exits_1_with_a_summary_line() {
    let file = root()
        .join("tests/fixtures/campaign_broken_cell.toml")
        .display()
        .to_string();
    let whole = out_dir("exit-whole");
    let arg = whole.display().to_string();
    let (code, stdout, stderr) = vinebench(&["campaign", &file, "--jobs", "2", "--out", &arg]);
    let line = "problems: 2 of 4 trial(s) errored, 0 broke an invariant";
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(stdout.contains(line), "{stdout}");
    let report = read(&whole.join("report.md"));
    assert!(report.contains("2 of 4 trial(s) errored"), "{report}");
    // The reason as trial 2's row has it, numbers and all, is in the report.
    let csv = read(&whole.join("trials.csv"));
    let names = ["supervisor.max_queries".to_string()];
    let reason = row::read_trials(&whole.join("trials.csv"), &csv, &names).unwrap()[2]
        .reason
        .clone();
    assert!(reason.contains("0 must be ≥ 1"), "{reason}");
    assert!(
        report.contains(&format!("e.g. trial 2: {reason}")),
        "{report}"
    );
    let shards: Vec<PathBuf> = (0..2)
        .map(|k| {
            let dir = out_dir(&format!("exit-shard{k}"));
            let arg = dir.display().to_string();
            let shard = format!("{k}/2");
            let (code, stdout, _) =
                vinebench(&["campaign", &file, "--shard", &shard, "--out", &arg]);
            assert_eq!(code, Some(1), "shard {k}: {stdout}");
            assert!(
                stdout.contains("problems: 1 of 2 trial(s) errored"),
                "{stdout}"
            );
            dir
        })
        .collect();
    let merged = out_dir("exit-merged");
    let mut args = vec!["campaign".to_string(), "merge".into()];
    args.extend(shards.iter().map(|d| d.display().to_string()));
    args.extend(["--out".into(), merged.display().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, stdout, stderr) = vinebench(&args);
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(stdout.contains(line), "{stdout}");
    assert_eq!(
        read(&merged.join("report.md")),
        read(&whole.join("report.md"))
    );

    let (dir, clean) = campaign_file(
        "clean",
        "\n[[grid]]\nkey = \"supervisor.max_queries\"\nvalues = [4]\n",
    );
    let out = dir.join("results").display().to_string();
    let clean = clean.display().to_string();
    let (code, stdout, stderr) = vinebench(&["campaign", &clean, "--out", &out]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    assert!(stdout.contains("problems: none"), "{stdout}");
    for d in shards.iter().chain([&whole, &merged, &dir]) {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Every `## ` heading of a report has something under it before the next.
fn assert_no_empty_section(report: &str) {
    let lines: Vec<&str> = report.lines().filter(|l| !l.trim().is_empty()).collect();
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with('#') {
            let next = lines.get(i + 1).copied().unwrap_or("");
            assert!(
                !next.is_empty() && !next.starts_with('#'),
                "empty section `{l}`:\n{report}"
            );
        }
    }
}

/// Failure reasons are grouped with their numbers masked, but each group shows its
/// first trial's reason with its numbers; a report without failures says so.
#[test]
fn report_reasons_keep_their_numbers_and_no_section_is_empty() {
    let campaign =
        Campaign::load(&root().join("tests/fixtures/campaign_broken_cell.toml")).unwrap();
    let row = |trial: usize, reason: &str| {
        let mut r = TrialRow::failed(trial, trial / 2, 7, vec!["4".into()], reason.into());
        r.success = reason.is_empty();
        r.mix = if r.success {
            Mix::Autonomous
        } else {
            Mix::Failed
        };
        r
    };
    let rows = vec![
        row(0, ""),
        row(1, "given up: the TCP stopped 0.061 m short"),
        row(2, "given up: the TCP stopped 0.125 m short"),
        row(3, "invariant: peak force 31.5 N > 30 N"),
    ];
    let (cells, all) = vinebench::campaign::report::stats(&campaign, &rows);
    let problems = vinebench::campaign::report::Problems::of(&rows);
    let md = vinebench::campaign::report::markdown(&campaign, &cells, &all, &problems);
    assert!(
        md.contains("2× given up: the TCP stopped # m short — e.g. trial 1: given up: the TCP stopped 0.061 m short"),
        "{md}"
    );
    assert!(
        md.contains("e.g. trial 3: invariant: peak force 31.5 N > 30 N"),
        "{md}"
    );
    assert_no_empty_section(&md);

    let clean: Vec<TrialRow> = (0..4).map(|k| row(k, "")).collect();
    let (cells, all) = vinebench::campaign::report::stats(&campaign, &clean);
    let problems = vinebench::campaign::report::Problems::of(&clean);
    let md = vinebench::campaign::report::markdown(&campaign, &cells, &all, &problems);
    assert!(md.contains("None: every trial succeeded."), "{md}");
    assert!(md.contains("Problems: none"), "{md}");
    assert_no_empty_section(&md);
}
