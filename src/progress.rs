//! Progress of a run on stderr that fits where it goes: on a terminal an indicatif bar
//! with the simulated time, mode, phase and ETA; in a pipe or a log a plain line every
//! 10 % of the run and nothing else.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

use vinebench_controller::supervisor::{Mode, Phase};

use crate::error::BenchError;
use crate::record::{LoopView, Observer, TickRecord};

/// Ticks of simulated time per bar step (the bar counts centiseconds).
const STEPS_PER_S: f64 = 100.0;

/// The progress display of one run.
pub struct RunProgress {
    bar: Option<ProgressBar>,
    duration_s: f64,
    /// The next tenth of the run a plain line reports.
    next_tenth: u32,
    last_update_s: f64,
    /// The last tick seen: time, mode, phase.
    last: Option<(f64, Mode, Phase)>,
}

impl RunProgress {
    /// Progress over a run of `duration_s` simulated seconds: a bar when stderr is a
    /// terminal, plain lines otherwise.
    pub fn new(duration_s: f64) -> Self {
        Self::with_terminal(duration_s, std::io::stderr().is_terminal())
    }

    /// As [`RunProgress::new`], with the choice made by the caller.
    pub fn with_terminal(duration_s: f64, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let bar = ProgressBar::new((duration_s * STEPS_PER_S).round() as u64);
            let style = ProgressStyle::with_template(
                "[{bar:30.green/white}] {msg}  elapsed {elapsed}, ETA {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#>.");
            bar.set_style(style);
            bar
        });
        Self {
            bar,
            duration_s,
            next_tenth: 1,
            last_update_s: f64::NEG_INFINITY,
            last: None,
        }
    }

    /// Reports one tick.
    pub fn tick(&mut self, r: &TickRecord) {
        self.last = Some((r.time_s, r.mode, r.phase));
        match &self.bar {
            Some(bar) => {
                if r.time_s - self.last_update_s >= 0.1 {
                    self.last_update_s = r.time_s;
                    bar.set_position((r.time_s * STEPS_PER_S) as u64);
                    bar.set_message(format!(
                        "{:6.1} s  mode {}  {:?}",
                        r.time_s,
                        r.mode.letter(),
                        r.phase
                    ));
                }
            }
            None => {
                for line in self.due_lines(r.time_s, r.mode, r.phase) {
                    eprintln!("{line}");
                }
            }
        }
    }

    /// The plain lines due at `time_s`: one for each tenth of the run reached.
    pub fn due_lines(&mut self, time_s: f64, mode: Mode, phase: Phase) -> Vec<String> {
        let mut lines = Vec::new();
        while self.next_tenth <= 10 && time_s >= self.duration_s * f64::from(self.next_tenth) / 10.0
        {
            lines.push(format!(
                "{:3} %  t = {time_s:6.1} s  mode {}  {phase:?}",
                self.next_tenth * 10,
                mode.letter()
            ));
            self.next_tenth += 1;
        }
        lines
    }

    /// The line that ends a plain display when the last tenth was not reported: the
    /// supervisor was done early, or the time limit came within the last tick (whose
    /// start is the last time seen).
    pub fn final_line(&self) -> Option<String> {
        let (time_s, mode, phase) = self.last?;
        let why = if phase == Phase::Done {
            format!(
                "done   t = {time_s:6.1} s  mode {}  {phase:?} (before the scenario's",
                mode.letter()
            )
        } else {
            format!(
                "ended  t = {time_s:6.1} s  mode {}  {phase:?} (the time limit: the scenario's",
                mode.letter()
            )
        };
        (self.next_tenth <= 10).then(|| format!("{why} {:.0} s)", self.duration_s))
    }

    /// Ends the display: the bar is cleared; plain lines end with the final one.
    pub fn finish(&self) {
        match &self.bar {
            Some(bar) => bar.finish_and_clear(),
            None => {
                if let Some(line) = self.final_line() {
                    eprintln!("{line}");
                }
            }
        }
    }
}

impl Observer for RunProgress {
    fn tick(&mut self, _run: &LoopView<'_>, record: &TickRecord) -> Result<(), BenchError> {
        RunProgress::tick(self, record);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Off a terminal, a line at each tenth of the run and nothing else; a run that
    /// ends early says so once.
    #[test]
    fn plain_progress_is_a_line_per_tenth() {
        let mut p = RunProgress::with_terminal(50.0, false);
        let mut lines = Vec::new();
        for k in 0..=3000 {
            let t = f64::from(k) * 0.01;
            lines.extend(p.due_lines(t, Mode::Autonomous, Phase::Detect));
            p.last = Some((t, Mode::Autonomous, Phase::Done));
        }
        assert_eq!(lines.len(), 6, "{lines:?}");
        assert!(lines[0].starts_with(" 10 %  t =    5.0 s"), "{}", lines[0]);
        assert!(lines[5].starts_with(" 60 %  t =   30.0 s"), "{}", lines[5]);
        let last = p.final_line().expect("ended early");
        assert!(last.contains("30.0 s") && last.contains("Done"), "{last}");
        for k in 3001..=5000 {
            lines.extend(p.due_lines(f64::from(k) * 0.01, Mode::Autonomous, Phase::Detect));
        }
        assert_eq!(lines.len(), 10);
        assert!(
            p.final_line().is_none(),
            "a run to its end needs no final line"
        );
        // A run stopped by its time limit, the last tick starting just before it, says
        // so (not that it ended before it).
        let mut p = RunProgress::with_terminal(50.0, false);
        for k in 0..5000 {
            p.due_lines(f64::from(k) * 0.01, Mode::HandGuiding, Phase::HandGuide);
            p.last = Some((f64::from(k) * 0.01, Mode::HandGuiding, Phase::HandGuide));
        }
        let last = p.final_line().expect("the 100 % line was not due");
        assert!(
            last.starts_with("ended") && last.contains("time limit"),
            "{last}"
        );
    }
}
