//! Where a tick's wall time goes: the plant's and the on-board stack's own stage times
//! plus the recording's, collected per tick, summarised as mean, median and p99 per
//! stage (`cargo bench --bench scenarios`). [`Profiled`] watches a run for it.

use std::fmt::Write as _;
use std::time::Instant;

use crate::error::BenchError;
use crate::record::{LoopView, Observer, RunEnd, TickRecord};

/// The stages of one tick, in the order they run.
pub const STAGES: [&str; 8] = [
    "sensors",
    "estimation",
    "supervisor",
    "controller",
    "operator",
    "perception",
    "physics",
    "recording",
];

/// Per-tick stage times of one run, s.
#[derive(Debug, Clone, Default)]
pub struct Profile {
    ticks: Vec<[f64; STAGES.len()]>,
    /// Physics steps per tick.
    steps: Vec<usize>,
}

/// One stage's statistics over a run's ticks, µs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageStats {
    /// Mean per tick.
    pub mean_us: f64,
    /// Median per tick.
    pub median_us: f64,
    /// 99th percentile per tick.
    pub p99_us: f64,
}

impl Profile {
    /// Adds the tick the loop has just run (its stage times in `run`); `recording_s`
    /// is what writing it took.
    pub fn add(&mut self, run: &LoopView<'_>, recording_s: f64) {
        let plant = run.plant_stages;
        let onboard = run.onboard_stages;
        self.ticks.push([
            plant.sensors_s,
            onboard.estimation_s,
            onboard.supervisor_s,
            onboard.controller_s,
            plant.operator_s,
            plant.perception_s,
            plant.physics_s,
            recording_s,
        ]);
        self.steps.push(plant.physics_steps);
    }

    /// Appends another run's ticks.
    pub fn extend(&mut self, other: &Profile) {
        self.ticks.extend_from_slice(&other.ticks);
        self.steps.extend_from_slice(&other.steps);
    }

    /// Mean physics steps per tick, and the share of ticks that took more than the
    /// fewest any tick took (the ticks stepped finer near a contact).
    pub fn steps(&self) -> (f64, f64) {
        let n = self.steps.len().max(1) as f64;
        let fewest = self.steps.iter().copied().min().unwrap_or(0);
        let mean = self.steps.iter().sum::<usize>() as f64 / n;
        let finer = self.steps.iter().filter(|&&s| s > fewest).count() as f64 / n;
        (mean, finer)
    }

    /// Statistics of the stage named `stage` (one of [`STAGES`]).
    pub fn stage(&self, stage: &str) -> Option<StageStats> {
        STAGES
            .iter()
            .position(|s| *s == stage)
            .map(|k| self.stats(k))
    }

    /// Number of ticks.
    pub fn len(&self) -> usize {
        self.ticks.len()
    }

    /// Whether no tick was added.
    pub fn is_empty(&self) -> bool {
        self.ticks.is_empty()
    }

    /// Statistics of stage `k` (an index into [`STAGES`]), or of the whole tick for
    /// `k == STAGES.len()`.
    pub fn stats(&self, k: usize) -> StageStats {
        let mut us: Vec<f64> = self
            .ticks
            .iter()
            .map(|t| {
                1e6 * if k < STAGES.len() {
                    t[k]
                } else {
                    t.iter().sum()
                }
            })
            .collect();
        us.sort_by(f64::total_cmp);
        let at = |p: f64| {
            us.get(((us.len() as f64 - 1.0) * p).round() as usize)
                .copied()
                .unwrap_or(0.0)
        };
        StageStats {
            mean_us: us.iter().sum::<f64>() / us.len().max(1) as f64,
            median_us: at(0.5),
            p99_us: at(0.99),
        }
    }

    /// The table: one row per stage and the whole tick, mean / median / p99 µs and the
    /// stage's share of the mean tick.
    pub fn table(&self) -> String {
        let total = self.stats(STAGES.len());
        let mut out = format!(
            "  {:<11} {:>9} {:>9} {:>9} {:>7}\n",
            "stage", "mean µs", "median µs", "p99 µs", "share"
        );
        let names = STAGES.iter().copied().chain(["tick"]);
        for (k, name) in names.enumerate() {
            let s = self.stats(k);
            let _ = writeln!(
                out,
                "  {name:<11} {:>9.1} {:>9.1} {:>9.1} {:>6.1}%",
                s.mean_us,
                s.median_us,
                s.p99_us,
                100.0 * s.mean_us / total.mean_us.max(1e-12)
            );
        }
        let (mean, finer) = self.steps();
        let _ = writeln!(
            out,
            "  physics steps per tick: {mean:.2} on average; {:.1}% of ticks stepped finer near a contact",
            100.0 * finer
        );
        out
    }
}

/// An observer and the profile of the run it watches: the loop's stage times of every
/// tick, with the time the observer took as the `recording` stage.
pub struct Profiled<O> {
    /// The observer whose time is the recording stage (the run's outputs).
    pub inner: O,
    /// The profile so far.
    pub profile: Profile,
}

impl<O: Observer> Profiled<O> {
    /// Profiles a run written by `inner`.
    pub fn new(inner: O) -> Self {
        Self {
            inner,
            profile: Profile::default(),
        }
    }
}

impl<O: Observer> Observer for Profiled<O> {
    fn tick(&mut self, run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        let started = Instant::now();
        let written = self.inner.tick(run, record);
        self.profile.add(run, started.elapsed().as_secs_f64());
        written
    }

    fn finish(&mut self, run: &LoopView<'_>, end: &RunEnd) -> Result<(), BenchError> {
        self.inner.finish(run, end)
    }
}
