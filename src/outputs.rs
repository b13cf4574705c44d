//! What a run writes besides its summary: the Rerun recording, the per-tick CSV and the
//! paper's figures, each optional and each an observer of the run; [`RunOutputs`]
//! watches the run for all of them, so that a run that fails leaves none behind.

use std::path::{Path, PathBuf};

use crate::csv_export::TickCsv;
use crate::error::BenchError;
use crate::figures::FigureData;
use crate::record::{LoopView, Observer, TickRecord};
use crate::recorder::{Recorder, RunInfo};
use crate::scenario::Scenario;

/// Where a run writes (each `None`: not written).
#[derive(Debug, Clone, Default)]
pub struct OutputPaths {
    /// The Rerun recording.
    pub rrd: Option<PathBuf>,
    /// The per-tick CSV.
    pub csv: Option<PathBuf>,
    /// The directory of the figures (`<scenario file stem>.png` and `.svg`).
    pub figures: Option<PathBuf>,
}

impl OutputPaths {
    /// Creates the folder of every output (the figures' folder, the recording's and
    /// the CSV's parent), or says which flag's path cannot be written, before anything
    /// runs.
    pub fn prepare(&self) -> Result<(), BenchError> {
        let files = [("--rrd", &self.rrd), ("--csv", &self.csv)];
        for (flag, path) in files.iter().filter_map(|(f, p)| p.as_ref().map(|p| (f, p))) {
            if path.is_dir() {
                return Err(BenchError::output(
                    path,
                    format!("{flag}: is a folder, not a file"),
                ));
            }
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                create_folder(parent, flag)?;
            }
        }
        if let Some(dir) = &self.figures {
            create_folder(dir, "--figures")?;
        }
        Ok(())
    }
}

fn create_folder(dir: &Path, flag: &str) -> Result<(), BenchError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| BenchError::output(dir, format!("{flag}: cannot create the folder: {e}")))
}

/// The outputs of one run, fed tick by tick.
pub struct RunOutputs {
    recorder: Option<Recorder>,
    csv: Option<TickCsv>,
    figure: Option<(FigureData, PathBuf)>,
    /// The first error a sink met; later ticks are not written.
    error: Option<BenchError>,
}

impl RunOutputs {
    /// Opens every output `paths` asks for, for the loop `sim` shows (before its run).
    pub fn create(
        paths: &OutputPaths,
        sim: &LoopView<'_>,
        scenario: &Scenario,
        scenario_path: &Path,
    ) -> Result<Self, BenchError> {
        paths.prepare()?;
        let csv = match &paths.csv {
            Some(p) => Some(TickCsv::create(p, sim.model.joint_names(), sim.tick_s)?),
            None => None,
        };
        let figure = match &paths.figures {
            Some(dir) => {
                // The scenario file and the robot: runs of one scenario file on two
                // robots, or of two files of one name, do not overwrite each other.
                let stem = format!(
                    "{}-{}",
                    scenario_path
                        .file_stem()
                        .map_or_else(|| "run".into(), |s| s.to_string_lossy()),
                    sim.model.robot_name()
                );
                Some((
                    FigureData::new(
                        scenario.meta.name.clone(),
                        scenario.supervisor.contact_force_n,
                    ),
                    dir.join(stem),
                ))
            }
            None => None,
        };
        // The recording last: a failure above leaves no partial recording behind.
        let recorder = match &paths.rrd {
            Some(p) => {
                let rec = Recorder::create(p, &sim.truth, &scenario.recording)?;
                let info = RunInfo {
                    name: scenario.meta.name.clone(),
                    seed: scenario.meta.seed,
                    contact_force_n: scenario.supervisor.contact_force_n,
                };
                if let Err(e) = rec.log_run_info(&info) {
                    rec.abandon();
                    return Err(e);
                }
                Some(rec)
            }
            None => None,
        };
        Ok(Self {
            recorder,
            csv,
            figure,
            error: None,
        })
    }

    /// Hands one tick to every output (the first error is kept for
    /// [`RunOutputs::finish`], and later ticks are not written).
    fn write_tick(&mut self, run: &LoopView<'_>, r: &TickRecord) {
        if self.error.is_some() {
            return;
        }
        let sinks: [Option<&mut dyn Observer>; 3] = [
            self.recorder.as_mut().map(|o| o as &mut dyn Observer),
            self.csv.as_mut().map(|o| o as &mut dyn Observer),
            self.figure.as_mut().map(|(o, _)| o as &mut dyn Observer),
        ];
        let result = sinks.into_iter().flatten().try_for_each(|o| o.tick(run, r));
        if let Err(e) = result {
            self.error = Some(e);
        }
    }

    /// Puts every output in place; returns what was written. On an error nothing
    /// more is put in place.
    pub fn finish(self) -> Result<Vec<PathBuf>, BenchError> {
        let Self {
            recorder,
            csv,
            figure,
            error,
        } = self;
        let mut written = Vec::new();
        let result = (|| {
            if let Some(e) = error {
                return Err(e);
            }
            if let Some((figure, stem)) = &figure {
                written.extend(figure.write(stem)?);
            }
            if let Some(csv) = csv {
                written.push(csv.finish()?);
            }
            Ok(())
        })();
        match (result, recorder) {
            (Err(e), Some(rec)) => {
                rec.abandon();
                Err(e)
            }
            (Err(e), None) => Err(e),
            (Ok(()), Some(rec)) => {
                written.push(rec.finish()?);
                Ok(written)
            }
            (Ok(()), None) => Ok(written),
        }
    }

    /// Drops every output unwritten (the run failed).
    pub fn abandon(self) {
        if let Some(rec) = self.recorder {
            rec.abandon();
        }
    }
}

/// The outputs watch a run; a write error is kept and returned by [`RunOutputs::finish`]
/// (the run goes on, so that its summary is still judged).
impl Observer for RunOutputs {
    fn tick(&mut self, run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        self.write_tick(run, record);
        Ok(())
    }
}
