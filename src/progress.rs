//! Progress of a run on stderr that fits where it goes: on a terminal an indicatif bar
//! with the simulated time, mode, phase and ETA; in a pipe or a log a plain line every
//! 10 % of the run and nothing else.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

use crate::closed_loop::TickRecord;

/// Ticks of simulated time per bar step (the bar counts centiseconds).
const STEPS_PER_S: f64 = 100.0;

/// The progress display of one run.
pub struct RunProgress {
    bar: Option<ProgressBar>,
    duration_s: f64,
    /// The next tenth of the run a plain line reports.
    next_tenth: u32,
    last_update_s: f64,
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
        }
    }

    /// Reports one tick.
    pub fn tick(&mut self, r: &TickRecord) {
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
                while self.next_tenth <= 10
                    && r.time_s >= self.duration_s * f64::from(self.next_tenth) / 10.0
                {
                    eprintln!("{}", self.line(r));
                    self.next_tenth += 1;
                }
            }
        }
    }

    /// The plain line reported at each tenth of the run.
    pub fn line(&self, r: &TickRecord) -> String {
        format!(
            "{:3} %  t = {:6.1} s  mode {}  {:?}",
            self.next_tenth * 10,
            r.time_s,
            r.mode.letter(),
            r.phase
        )
    }

    /// Ends the display (the bar is cleared; plain lines need nothing).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
