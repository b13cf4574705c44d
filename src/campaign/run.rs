//! Running a campaign: the trials of a shard in parallel on a rayon pool, in chunks so
//! memory stays bounded whatever the trial count, rows written in trial order; a trial
//! that errors, panics or breaks an invariant is a row with its reason. Then the report
//! and the figures. `merge` joins shards' directories into what one run writes.

use std::io::IsTerminal;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::report;
use super::row::{self, TimingRow, TrialRow};
use super::sample::cell_text;
use super::{plots, Campaign};
use crate::atomic::AtomicFile;
use crate::closed_loop::ClosedLoop;
use crate::error::BenchError;

/// Which trials a run takes: K, K + N, K + 2N, … of the campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, from 0.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("`{text}`: a shard is K/N"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| format!("`{text}`: `{s}` is not a whole number"))
        };
        Self::new(parse(k)?, parse(n)?)
    }

    /// Shard `index` of `count`.
    pub fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: K must be below N"));
        }
        Ok(Self { index, count })
    }

    /// The shard a scheduler assigns: Slurm's `SLURM_ARRAY_TASK_ID` /
    /// `SLURM_ARRAY_TASK_COUNT` (with `SLURM_ARRAY_TASK_MIN` subtracted), or
    /// Kubernetes' `JOB_COMPLETION_INDEX` with `VINEBENCH_SHARD_COUNT`.
    pub fn from_env() -> Result<Option<Self>, String> {
        let var = |name: &str| std::env::var(name).ok();
        let number = |name: &str, v: String| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("{name} = `{v}` is not a whole number"))
        };
        if let (Some(id), Some(count)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT"))
        {
            let min = match var("SLURM_ARRAY_TASK_MIN") {
                Some(m) => number("SLURM_ARRAY_TASK_MIN", m)?,
                None => 0,
            };
            let id = number("SLURM_ARRAY_TASK_ID", id)?;
            return Self::new(
                id.saturating_sub(min),
                number("SLURM_ARRAY_TASK_COUNT", count)?,
            )
            .map(Some);
        }
        if let (Some(id), Some(count)) = (var("JOB_COMPLETION_INDEX"), var("VINEBENCH_SHARD_COUNT"))
        {
            return Self::new(
                number("JOB_COMPLETION_INDEX", id)?,
                number("VINEBENCH_SHARD_COUNT", count)?,
            )
            .map(Some);
        }
        Ok(None)
    }

    /// The trials of this shard among `total`.
    pub fn trials(self, total: usize) -> impl Iterator<Item = usize> {
        (self.index..total).step_by(self.count)
    }
}

/// How a campaign runs.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads (None: every core).
    pub jobs: Option<usize>,
    /// The trials to run.
    pub shard: Shard,
    /// Where the results go.
    pub out: PathBuf,
    /// Show progress (a bar on a terminal, a line per 10 % otherwise).
    pub progress: bool,
}

/// What a results directory holds besides the rows: the campaign and the shard, so
/// `merge` can check its inputs belong together and rebuild the report, and
/// `--materialize K --from DIR` can rebuild trial K exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The campaign file (absolute).
    pub campaign: PathBuf,
    /// The campaign's name (empty in directories written before it was recorded).
    #[serde(default)]
    pub name: String,
    /// [`Campaign::campaign_hash`] of the file it ran (absent in older directories).
    #[serde(default)]
    pub campaign_hash: Option<String>,
    /// [`Campaign::base_hash`] of the base scenario it ran (absent in older directories).
    #[serde(default)]
    pub base_hash: Option<String>,
    /// Trials per cell it ran with.
    pub trials_per_cell: usize,
    /// Trials in the whole campaign.
    pub total: usize,
    /// The shard this directory holds (0/1 for a whole or merged run).
    pub shard: Shard,
}

impl Manifest {
    /// The manifest of a run of `campaign` (as loaded, `--trials` applied) over `shard`.
    pub fn of(campaign: &Campaign, shard: Shard) -> Self {
        Self {
            campaign: std::fs::canonicalize(&campaign.path)
                .unwrap_or_else(|_| campaign.path.clone()),
            name: campaign.file.campaign.name.clone(),
            campaign_hash: Some(campaign.campaign_hash()),
            base_hash: Some(campaign.base_hash()),
            trials_per_cell: campaign.file.campaign.trials,
            total: campaign.total(),
            shard,
        }
    }

    /// Whether the directory's run was of `campaign` as it is now: the same campaign
    /// file and base scenario content (the file's path alone in directories without
    /// hashes). `dir` names the directory in the error.
    pub fn check_campaign(&self, campaign: &Campaign, dir: &Path) -> Result<(), BenchError> {
        let now = Self::of(campaign, self.shard);
        let same = match (&self.campaign_hash, &self.base_hash) {
            (Some(c), Some(b)) => {
                Some(c) == now.campaign_hash.as_ref() && Some(b) == now.base_hash.as_ref()
            }
            _ => self.campaign == now.campaign,
        };
        if same {
            return Ok(());
        }
        let what = |m: &Manifest| {
            format!(
                "{} (campaign {}, base scenario {})",
                m.campaign.display(),
                m.campaign_hash.as_deref().unwrap_or("unrecorded"),
                m.base_hash.as_deref().unwrap_or("unrecorded")
            )
        };
        Err(BenchError::output(
            dir.join("manifest.toml"),
            format!(
                "this run was of campaign `{}` {}, not of {} as it is now: its trials' scenarios differ",
                self.name,
                what(self),
                what(&now)
            ),
        ))
    }
}

/// `--materialize K`: trial `index`'s scenario file. Its grid cell is
/// index / trials per cell, so with several cells the trials per cell must be known:
/// from `from` (a results directory: its manifest, checked to be of this campaign),
/// or `trials` (`--trials`, as the run was given); with neither it is an error that
/// names both flags. With one cell the trials per cell do not matter.
pub fn materialize(
    campaign: Campaign,
    index: usize,
    trials: Option<usize>,
    from: Option<&Path>,
) -> Result<String, BenchError> {
    let path = campaign.path.clone();
    let at = |m: String| BenchError::scenario(&path, format!("--materialize {index}: {m}"));
    let campaign = match (from, trials) {
        (Some(dir), _) => {
            let manifest = read_manifest(dir)?;
            manifest.check_campaign(&campaign, dir)?;
            if let Some(t) = trials.filter(|&t| t != manifest.trials_per_cell) {
                return Err(at(format!(
                    "--trials {t}, but {} says the run had trials_per_cell = {}",
                    dir.join("manifest.toml").display(),
                    manifest.trials_per_cell
                )));
            }
            let campaign = campaign.with_trials(manifest.trials_per_cell);
            if index >= manifest.total {
                return Err(at(format!(
                    "the run in {} has {} trials",
                    dir.display(),
                    manifest.total
                )));
            }
            campaign
        }
        (None, Some(t)) => {
            let campaign = campaign.with_trials(t);
            if index >= campaign.total() {
                return Err(at(format!(
                    "with --trials {t} the campaign has {} trials",
                    campaign.total()
                )));
            }
            campaign
        }
        (None, None) if campaign.cells() > 1 => {
            return Err(at(format!(
                "a trial's grid cell is its index / the trials per cell, and this campaign has {} cells: \
                 give --from DIR (the run's results directory, whose manifest.toml records them) \
                 or --trials N (as the run was given; the file says {})",
                campaign.cells(),
                campaign.file.campaign.trials
            )));
        }
        (None, None) => campaign,
    };
    campaign.materialize(index)
}

/// One trial, start to end: its row and its wall time, s.
pub fn run_trial(campaign: &Campaign, index: usize) -> (TrialRow, f64) {
    let trial = campaign.trial(index);
    let params: Vec<String> = trial.params.iter().map(|(_, v)| cell_text(v)).collect();
    let start = Instant::now();
    let failed =
        |reason: String| TrialRow::failed(index, trial.cell, trial.seed, params.clone(), reason);
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<TrialRow, String> {
        let scenario = campaign.scenario(&trial)?;
        let mut sim = ClosedLoop::new(&scenario).map_err(|e| e.to_string())?;
        let summary =
            crate::run::judged(&mut sim, &scenario.judge, &mut []).map_err(|e| e.to_string())?;
        Ok(TrialRow::from_summary(
            index,
            trial.cell,
            trial.seed,
            params.clone(),
            &summary,
            &scenario.judge,
        ))
    }));
    let row = match outcome {
        Ok(Ok(row)) => row,
        Ok(Err(e)) => failed(format!("error: {e}")),
        Err(panic) => {
            let text = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into());
            failed(format!("panic: {text}"))
        }
    };
    (row, start.elapsed().as_secs_f64())
}

/// Runs the shard's trials and writes `trials.csv`, `timings.csv`, `manifest.toml`,
/// `report.md` and the figures into `options.out`; returns the rows.
pub fn run(campaign: &Campaign, options: &RunOptions) -> Result<Vec<TrialRow>, BenchError> {
    let out = &options.out;
    std::fs::create_dir_all(out)
        .map_err(|e| BenchError::output(out, format!("cannot create: {e}")))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.unwrap_or(0))
        .build()
        .map_err(|e| BenchError::output(out, e))?;
    let indices: Vec<usize> = options.shard.trials(campaign.total()).collect();
    let mut trials = AtomicFile::create(&out.join("trials.csv"))?;
    let mut timings = AtomicFile::create(&out.join("timings.csv"))?;
    trials.write(TrialRow::header(&campaign.param_names()).as_bytes())?;
    timings.write(TimingRow::header().as_bytes())?;
    let mut progress = Progress::new(indices.len(), options.progress);
    let mut rows = Vec::with_capacity(indices.len());
    // Chunks of a few trials per thread: parallel, in order, bounded in memory.
    let chunk = pool.current_num_threads().max(1) * 4;
    for batch in indices.chunks(chunk) {
        let results: Vec<(TrialRow, f64)> =
            pool.install(|| batch.par_iter().map(|&k| run_trial(campaign, k)).collect());
        for (row, wall_s) in results {
            trials.write(row.line().as_bytes())?;
            let sim_s = row.sim_s();
            let timing = TimingRow {
                trial: row.trial,
                wall_s,
                real_time_factor: if wall_s > 0.0 { sim_s / wall_s } else { 0.0 },
            };
            timings.write(timing.line().as_bytes())?;
            progress.done_one();
            rows.push(row);
        }
    }
    progress.finish();
    trials.commit()?;
    timings.commit()?;
    write_manifest(out, &Manifest::of(campaign, options.shard))?;
    write_report(campaign, out, &rows)?;
    Ok(rows)
}

fn write_manifest(out: &Path, manifest: &Manifest) -> Result<(), BenchError> {
    let text = toml::to_string(manifest).map_err(|e| BenchError::output(out, e))?;
    AtomicFile::write_all(&out.join("manifest.toml"), text.as_bytes())?.commit()?;
    Ok(())
}

/// `report.md` and the figures from `rows`; the report's text is also returned.
pub fn write_report(
    campaign: &Campaign,
    out: &Path,
    rows: &[TrialRow],
) -> Result<String, BenchError> {
    let (cells, all) = report::stats(campaign, rows);
    let problems = report::Problems::of(rows);
    let md = report::markdown(campaign, &cells, &all, &problems);
    AtomicFile::write_all(&out.join("report.md"), md.as_bytes())?.commit()?;
    let x_desc = campaign
        .file
        .grid
        .first()
        .map_or_else(|| "cell".to_string(), |g| g.key.clone());
    plots::write(out, &campaign.file.campaign.name, &x_desc, &cells, rows)?;
    Ok(report::summary_text(&cells, &all, &problems))
}

/// Joins the results of shards (`dirs`) into `out`: the same `trials.csv`,
/// `timings.csv`, report and figures one run of the whole campaign writes. The shards
/// must come from one campaign and cover every trial exactly once.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(Campaign, Vec<TrialRow>), BenchError> {
    let first = dirs
        .first()
        .ok_or_else(|| BenchError::output(out, "merge needs shard directories"))?;
    let manifest = read_manifest(first)?;
    let campaign = Campaign::load(&manifest.campaign)?.with_trials(manifest.trials_per_cell);
    // The report is rebuilt from the campaign file: it must be the one the shards ran.
    manifest.check_campaign(&campaign, first)?;
    let param_names = campaign.param_names();
    let header = TrialRow::header(&param_names);
    let mut rows: Vec<TrialRow> = Vec::new();
    let mut timings: Vec<TimingRow> = Vec::new();
    for dir in dirs {
        let m = read_manifest(dir)?;
        let identity = |m: &Manifest| {
            (
                m.campaign.clone(),
                m.campaign_hash.clone(),
                m.base_hash.clone(),
                m.trials_per_cell,
                m.total,
            )
        };
        if identity(&m) != identity(&manifest) {
            return Err(BenchError::output(
                dir,
                format!("from another campaign than {}", first.display()),
            ));
        }
        let path = dir.join("trials.csv");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| BenchError::output(&path, format!("cannot read: {e}")))?;
        rows.extend(row::read_trials(&path, &text, &param_names)?);
        let path = dir.join("timings.csv");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| BenchError::output(&path, format!("cannot read: {e}")))?;
        timings.extend(row::read_timings(&path, &text)?);
    }
    rows.sort_by_key(|r| r.trial);
    timings.sort_by_key(|t| t.trial);
    for (k, row) in rows.iter().enumerate() {
        if row.trial != k {
            let what = if row.trial < k { "twice" } else { "missing" };
            let trial = if row.trial < k { row.trial } else { k };
            return Err(BenchError::output(
                out,
                format!("trial {trial} is {what} in the shards"),
            ));
        }
    }
    if rows.len() != manifest.total {
        return Err(BenchError::output(
            out,
            format!(
                "the shards hold {} of {} trials",
                rows.len(),
                manifest.total
            ),
        ));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| BenchError::output(out, format!("cannot create: {e}")))?;
    let mut trials = AtomicFile::create(&out.join("trials.csv"))?;
    trials.write(header.as_bytes())?;
    for row in &rows {
        trials.write(row.line().as_bytes())?;
    }
    let mut times = AtomicFile::create(&out.join("timings.csv"))?;
    times.write(TimingRow::header().as_bytes())?;
    for timing in &timings {
        times.write(timing.line().as_bytes())?;
    }
    trials.commit()?;
    times.commit()?;
    write_manifest(
        out,
        &Manifest {
            shard: Shard::ALL,
            ..manifest
        },
    )?;
    Ok((campaign, rows))
}

fn read_manifest(dir: &Path) -> Result<Manifest, BenchError> {
    let path = dir.join("manifest.toml");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| BenchError::output(&path, format!("cannot read: {e}")))?;
    toml::from_str(&text).map_err(|e| BenchError::output(&path, e))
}

/// Campaign progress: an indicatif bar on a terminal, a line per 10 % otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    total: usize,
    done: usize,
    next_tenth: usize,
    start: Instant,
    enabled: bool,
}

impl Progress {
    fn new(total: usize, enabled: bool) -> Self {
        let bar = (enabled && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::new(total as u64);
            if let Ok(style) = ProgressStyle::with_template(
                "[{bar:30.green/white}] {pos}/{len} trials  elapsed {elapsed}, ETA {eta}",
            ) {
                bar.set_style(style.progress_chars("#>."));
            }
            bar
        });
        Self {
            bar,
            total,
            done: 0,
            next_tenth: 1,
            start: Instant::now(),
            enabled,
        }
    }

    fn done_one(&mut self) {
        self.done += 1;
        if let Some(bar) = &self.bar {
            bar.inc(1);
            return;
        }
        while self.enabled
            && self.next_tenth <= 10
            && self.done * 10 >= self.next_tenth * self.total
        {
            let elapsed = self.start.elapsed().as_secs_f64();
            let eta = elapsed / self.done as f64 * (self.total - self.done) as f64;
            eprintln!(
                "{:3} %  {}/{} trials  elapsed {elapsed:.0} s, ETA {eta:.0} s",
                self.next_tenth * 10,
                self.done,
                self.total
            );
            self.next_tenth += 1;
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
