//! Campaigns: the same campaign gives byte-identical `trials.csv` whatever `--jobs`
//! and however it is sharded and merged; a materialised trial run alone reproduces its
//! row; a trial that cannot run is a row with its reason and the campaign completes;
//! bad campaign files name the file and the key; and the bundled occlusion campaign,
//! 110 trials, shows what the FSM does as the leaf covers the stem.

use std::path::{Path, PathBuf};

use vinebench::campaign::row::{Mix, TrialRow};
use vinebench::campaign::run::{self, RunOptions, Shard};
use vinebench::campaign::Campaign;
use vinebench::closed_loop::ClosedLoop;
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
        let summary = ClosedLoop::new(&scenario).unwrap().run(|_| {}).unwrap();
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
        vinebench::campaign::report::summary_text(&cells, &all)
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
