//! A judged run: the closed loop watched by the judge and by whatever else the caller
//! hands it (outputs, progress, a test's closure), in that order. The loop itself
//! knows only [`Observer`]s; this is where the judge joins them.

use crate::closed_loop::ClosedLoop;
use crate::error::BenchError;
use crate::judge::{JudgeConfig, Judging, Summary};
use crate::record::Observer;

/// Runs `sim` to its end, the judge (with `judge`, the scenario's `[judge]` table)
/// first, then each of `observers`, watching every tick; returns the judge's summary.
/// An observer's error stops the run.
pub fn judged(
    sim: &mut ClosedLoop,
    judge: &JudgeConfig,
    observers: &mut [&mut dyn Observer],
) -> Result<Summary, BenchError> {
    let mut judging = Judging::new(&sim.view(), judge.clone());
    let mut all: Vec<&mut dyn Observer> = Vec::with_capacity(observers.len() + 1);
    all.push(&mut judging);
    all.extend(observers.iter_mut().map(|o| &mut **o as &mut dyn Observer));
    sim.run(&mut all)?;
    Ok(judging.into_summary())
}
