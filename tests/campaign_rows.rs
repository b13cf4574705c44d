//! The files a campaign writes, byte by byte: `trials.csv` and `timings.csv` of rows
//! built here (quoting, nine significant digits, the parameter columns), what
//! `campaign merge` makes of two shards of them, and rows read back give the same
//! bytes again.

use std::path::{Path, PathBuf};

use vinebench::campaign::row::{self, Mix, TimingRow, TrialRow};
use vinebench::campaign::run::{self, Manifest, Shard};
use vinebench::campaign::Campaign;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn out_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vinebench-rows-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The small campaign's three parameter columns.
fn param_names() -> Vec<String> {
    [
        "supervisor.max_speed_m_s",
        "bunch[0].attachment_m",
        "perception.wrist.score_noise",
    ]
    .map(String::from)
    .to_vec()
}

/// A hand-guided success (a vector parameter, a tiny negative margin, times whose sum
/// carries round-off), a trial that could not run (quotes, a comma and `;` in its
/// reason) and a run that gave up.
fn rows() -> Vec<TrialRow> {
    let params = |speed: &str| vec![speed.to_string(), "0.4 -0.3 1.62".into(), "0.05".into()];
    let mut success = TrialRow::failed(0, 0, 4_503_599_627_370_495, params("0.15"), String::new());
    success.outcomes = vec!["harvested".into()];
    success.modes = "ATGA".into();
    success.mix = Mix::HandGuiding;
    success.success = true;
    success.queries = 3;
    success.time_a_s = 17.01;
    success.time_t_s = 7.39;
    success.time_g_s = 2.258224188689437;
    success.human_s = 7.39 + 2.258224188689437;
    success.peak_force_n = 12.125;
    success.force_limited_ticks = 31;
    success.worst_margin = -1e-7;
    let errored = TrialRow::failed(
        1,
        1,
        42,
        params("0.2"),
        "error: bunch[0]: \"0\" is not, in fact; a number".into(),
    );
    let mut gave_up = TrialRow::failed(2, 1, 7, params("0.2"), "given up: no stem in view".into());
    gave_up.outcomes = vec!["given up".into(), "missed".into()];
    gave_up.modes = "AT".into();
    gave_up.queries = 5;
    gave_up.time_a_s = 20.0;
    gave_up.time_t_s = 10.0000000001;
    gave_up.human_s = 10.0000000001;
    gave_up.peak_force_n = 0.5;
    gave_up.worst_margin = 0.25;
    gave_up.hqp_failures = 2;
    gave_up.invariant_breaks = 1;
    vec![success, errored, gave_up]
}

const HEADER: &str = "trial,cell,seed,supervisor.max_speed_m_s,bunch[0].attachment_m,perception.wrist.score_noise,\
outcomes,modes,mix,success,queries,time_a_s,time_t_s,time_g_s,human_s,peak_force_n,force_limited_ticks,worst_margin,hqp_failures,invariant_breaks,reason\n";

const LINES: [&str; 3] = [
    "0,0,4503599627370495,0.15,\"0.4 -0.3 1.62\",0.05,harvested,ATGA,ATG,1,3,17.01,7.39,2.25822419,9.64822419,12.125,31,-0.0000001,0,0,\"\"\n",
    "1,1,42,0.2,\"0.4 -0.3 1.62\",0.05,\"\",,failed,0,0,0,0,0,0,0,0,0,0,0,\"error: bunch[0]: \"\"0\"\" is not, in fact; a number\"\n",
    "2,1,7,0.2,\"0.4 -0.3 1.62\",0.05,\"given up;missed\",AT,failed,0,5,20,10,0,10,0.5,0,0.25,2,1,\"given up: no stem in view\"\n",
];

fn timing(trial: usize, wall_s: f64, real_time_factor: f64) -> String {
    TimingRow {
        trial,
        wall_s,
        real_time_factor,
    }
    .line()
}

fn trials_csv(rows: &[TrialRow]) -> String {
    let mut text = TrialRow::header(&param_names());
    for r in rows {
        text += &r.line();
    }
    text
}

#[test]
fn trials_csv_keeps_its_bytes() {
    assert_eq!(trials_csv(&rows()), HEADER.to_string() + &LINES.concat());
}

#[test]
fn rows_read_back_write_the_same_bytes() {
    let text = trials_csv(&rows());
    let path = Path::new("somewhere/trials.csv");
    let back = row::read_trials(path, &text, &param_names()).unwrap();
    assert_eq!(back.len(), 3);
    assert_eq!(trials_csv(&back), text);
    // What nine digits keep, the row keeps exactly.
    assert_eq!(back[1], rows()[1]);
    assert_eq!(back[0].params, rows()[0].params);
    assert_eq!(back[0].reason, "");
}

#[test]
fn timings_keep_their_bytes() {
    let text = TimingRow::header() + &timing(0, 1.23456, 20.04) + &timing(11, 0.0, 0.0);
    assert_eq!(
        text,
        "trial,wall_s,real_time_factor\n0,1.235,20.0\n11,0.000,0.0\n"
    );
    let back = row::read_timings(Path::new("timings.csv"), &text).unwrap();
    assert_eq!(
        back.iter().map(|t| t.trial).collect::<Vec<_>>(),
        [0, 11],
        "{back:?}"
    );
    assert_eq!(
        back.iter().map(TimingRow::line).collect::<String>(),
        text.split_once('\n').unwrap().1
    );
}

/// Two shards of the small campaign at one trial per cell (trials 0 and 1), written
/// by hand, merge into the rows and timings of both in trial order, byte for byte.
#[test]
fn merged_shards_keep_their_bytes() {
    let campaign = Campaign::load(&root().join("tests/fixtures/campaign_small.toml"))
        .unwrap()
        .with_trials(1);
    assert_eq!(campaign.param_names(), param_names());
    let rows = rows();
    let shards: Vec<PathBuf> = (0..2)
        .map(|k| {
            let dir = out_dir(&format!("shard{k}"));
            let shard = Shard::new(k, 2).unwrap();
            let manifest = toml::to_string(&Manifest::of(&campaign, shard)).unwrap();
            std::fs::write(dir.join("manifest.toml"), manifest).unwrap();
            std::fs::write(dir.join("trials.csv"), trials_csv(&rows[k..=k])).unwrap();
            let wall_s = 2.5 + k as f64;
            let timings = TimingRow::header() + &timing(k, wall_s, 10.0 / wall_s);
            std::fs::write(dir.join("timings.csv"), timings).unwrap();
            dir
        })
        .collect();
    let out = out_dir("merged");
    // Given in reverse: the merge orders by trial.
    let (_, merged) = run::merge(&[shards[1].clone(), shards[0].clone()], &out).unwrap();
    assert_eq!(merged.len(), 2);
    assert_eq!(
        read(&out.join("trials.csv")),
        HEADER.to_string() + LINES[0] + LINES[1]
    );
    assert_eq!(
        read(&out.join("timings.csv")),
        "trial,wall_s,real_time_factor\n0,2.500,4.0\n1,3.500,2.9\n"
    );
    for dir in shards.iter().chain([&out]) {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A shard's file with a column missing, an unknown column, a row short of a value or
/// a value that does not read: the error names the file, the line and the column.
#[test]
fn a_bad_column_is_named_with_its_file_and_line() {
    let path = Path::new("shard-1/trials.csv");
    let good = HEADER.to_string() + &LINES.concat();
    let error = |text: String| {
        row::read_trials(path, &text, &param_names())
            .unwrap_err()
            .to_string()
    };
    let without = good.replacen(",hqp_failures,", ",", 1);
    let e = error(without);
    assert!(e.starts_with("shard-1/trials.csv: line 1:"), "{e}");
    assert!(e.contains("column `hqp_failures` missing"), "{e}");

    let e = error(good.replacen(",reason", ",why", 1));
    assert!(e.contains("line 1: unknown column `why`"), "{e}");

    let e = error(good.replacen(",hqp_failures,", ",queries,", 1));
    assert!(e.contains("line 1: column `queries` twice"), "{e}");

    // The second row three values short: those of the last three columns.
    let short = good.replacen(",0,0,0,\"error", ",\"error", 1);
    let e = error(short);
    assert!(
        e.contains("line 3: no value in column `hqp_failures`"),
        "{e}"
    );

    let e = error(good.replacen("12.125", "twelve", 1));
    assert!(e.contains("line 2: column `peak_force_n`:"), "{e}");
    let e = error(good.replacen(",ATG,1,", ",ATG,yes,", 1));
    assert!(e.contains("line 2: column `success`:"), "{e}");
    let e = error(good.replacen(",ATG,1,", ",ATGA,1,", 1));
    assert!(e.contains("line 2: column `mix`:"), "{e}");

    // A parameter column read by its name, wherever it stands.
    let moved = good
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.splitn(5, ',').collect();
            f.swap(0, 3);
            f.join(",") + "\n"
        })
        .collect::<String>();
    let rows = row::read_trials(path, &moved, &param_names()).unwrap();
    assert_eq!(rows[2].trial, 2);
    assert_eq!(rows[2].params[0], "0.2");

    let path = Path::new("shard-1/timings.csv");
    let e = row::read_timings(path, "trial,wall_s\n0,1.5\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("shard-1/timings.csv: line 1: column `real_time_factor` missing"),
        "{e}"
    );
    let e = row::read_timings(path, "trial,wall_s,real_time_factor\nx,1.5,2.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2: column `trial`:"), "{e}");
}

/// Every column of `trials.csv` is explained in docs/OUTPUTS.md.
#[test]
fn every_column_is_documented() {
    let doc = include_str!("../docs/OUTPUTS.md");
    let header = TrialRow::header(&[]);
    for column in header.trim_end().split(',') {
        assert!(
            doc.contains(&format!("`{column}`")),
            "`{column}` is not in docs/OUTPUTS.md"
        );
    }
}

/// A run whose force limit acts (the clear view with a 5 N limit; at 10 N it never
/// does) has in its row the force-limited ticks its summary counted, more than none,
/// and they read back.
#[test]
fn the_row_carries_the_force_limited_ticks() {
    let path = root().join("scenarios/clear_view.toml");
    let text = read(&path) + "\n[robot]\nforce_limit_n = 5.0\n";
    let scenario = vinebench::scenario::Scenario::parse(&text, &path).unwrap();
    let mut sim = vinebench::closed_loop::ClosedLoop::new(&scenario).unwrap();
    let summary = vinebench::run::judged(&mut sim, &scenario.judge, &mut []).unwrap();
    assert!(summary.force_limited_ticks > 0, "the limit never acted");
    let trial = TrialRow::from_summary(0, 0, 1, Vec::new(), &summary, &scenario.judge);
    assert_eq!(trial.force_limited_ticks, summary.force_limited_ticks);
    let text = TrialRow::header(&[]) + &trial.line();
    let back = row::read_trials(Path::new("trials.csv"), &text, &[]).unwrap();
    assert_eq!(back[0].force_limited_ticks, summary.force_limited_ticks);
}
