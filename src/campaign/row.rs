//! One trial's row of `trials.csv`, and its timing row of `timings.csv`.
//!
//! `trials.csv` columns: `trial`, `cell`, `seed`, one column per grid key then per
//! random key (the value; vectors space-separated), `outcomes` (per bunch, `;`-joined:
//! `harvested`, `given up`, `dropped` or `missed`: not finished), `modes` (the run's mode sequence, e.g. `ATA`),
//! `mix` (`A`, `AT`, `ATG` or `failed`), `success` (1 when every bunch was harvested
//! and every invariant kept), `queries`, `time_a_s`, `time_t_s`, `time_g_s`, `human_s`
//! (T + G), `peak_force_n`, `worst_margin` (rad or m), `hqp_failures`,
//! `invariant_breaks`, `reason` (why the trial failed; empty on success). Nothing in it
//! depends on the machine: the same campaign gives the same bytes.
//! `timings.csv`: `trial`, `wall_s`, `real_time_factor`.

use crate::judge::{BunchOutcome, Expect, JudgeConfig, Summary};
use vinebench_controller::supervisor::{EventKind, Mode};

/// Which modes a trial needed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Mix {
    /// Autonomous alone.
    Autonomous,
    /// With teleoperation.
    Teleoperation,
    /// With hand-guiding.
    HandGuiding,
    /// Not a success.
    Failed,
}

impl Mix {
    /// Every mix, in report order.
    pub const ALL: [Mix; 4] = [
        Mix::Autonomous,
        Mix::Teleoperation,
        Mix::HandGuiding,
        Mix::Failed,
    ];

    /// The CSV text.
    pub fn text(self) -> &'static str {
        match self {
            Mix::Autonomous => "A",
            Mix::Teleoperation => "AT",
            Mix::HandGuiding => "ATG",
            Mix::Failed => "failed",
        }
    }

    /// What the report calls it.
    pub fn label(self) -> &'static str {
        match self {
            Mix::Autonomous => "A only",
            Mix::Teleoperation => "A+T",
            Mix::HandGuiding => "A+T+G",
            Mix::Failed => "failed",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.text() == text)
    }
}

/// One trial's result.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    /// Trial index.
    pub trial: usize,
    /// Grid cell.
    pub cell: usize,
    /// Scenario seed.
    pub seed: u64,
    /// Parameter values as CSV text (grid keys, then random keys).
    pub params: Vec<String>,
    /// Per bunch: `harvested`, `given up`, `dropped` or `missed` (not finished).
    pub outcomes: Vec<String>,
    /// Mode sequence.
    pub modes: String,
    /// Mode mix.
    pub mix: Mix,
    /// Every bunch harvested, every invariant kept.
    pub success: bool,
    /// Wrist queries.
    pub queries: u32,
    /// Time in A, T, G, s.
    pub time_s: [f64; 3],
    /// Peak compensated force at the TCP, N.
    pub peak_force_n: f64,
    /// Worst joint-limit margin, rad or m.
    pub worst_margin: f64,
    /// Ticks with a failed HQP level.
    pub hqp_failures: usize,
    /// Invariants the run broke.
    pub invariant_breaks: usize,
    /// Why it failed (empty on success).
    pub reason: String,
}

impl TrialRow {
    /// The row of a finished run.
    pub fn from_summary(
        trial: usize,
        cell: usize,
        seed: u64,
        params: Vec<String>,
        summary: &Summary,
        judge: &JudgeConfig,
    ) -> Self {
        let breaks = summary.failures(&Expect::default(), judge);
        let outcomes: Vec<String> = summary
            .bunches
            .iter()
            .map(|b| match b {
                BunchOutcome::Harvested(_) => "harvested",
                BunchOutcome::GaveUp { .. } => "given up",
                BunchOutcome::Dropped(_) => "dropped",
                BunchOutcome::Unfinished(_) => "missed",
            })
            .map(String::from)
            .collect();
        let all_harvested = summary
            .bunches
            .iter()
            .all(|b| matches!(b, BunchOutcome::Harvested(_)));
        let success = all_harvested && breaks.is_empty();
        let modes = summary.mode_sequence();
        let mix = if !success {
            Mix::Failed
        } else if modes.contains('G') {
            Mix::HandGuiding
        } else if modes.contains('T') {
            Mix::Teleoperation
        } else {
            Mix::Autonomous
        };
        let reason = if let Some(b) = breaks.first() {
            format!("invariant: {b}")
        } else if let Some(e) = summary
            .events
            .iter()
            .find(|e| matches!(e.kind, EventKind::GaveUp(..)))
        {
            format!("given up: {}", e.reason)
        } else if let Some((i, b)) = summary
            .bunches
            .iter()
            .enumerate()
            .find(|(_, b)| !matches!(b, BunchOutcome::Harvested(_)))
        {
            format!("bunch {i} {}: {}", b.label(), b.reason())
        } else {
            String::new()
        };
        Self {
            trial,
            cell,
            seed,
            params,
            outcomes,
            modes,
            mix,
            success,
            queries: summary.queries,
            time_s: [
                summary.time_in(Mode::Autonomous),
                summary.time_in(Mode::Teleoperation),
                summary.time_in(Mode::HandGuiding),
            ],
            peak_force_n: summary.peak_force_n,
            worst_margin: summary.worst_limit_margin,
            hqp_failures: summary.hqp_failures,
            invariant_breaks: breaks.len(),
            reason,
        }
    }

    /// The row of a trial that could not run (`reason` says why).
    pub fn failed(
        trial: usize,
        cell: usize,
        seed: u64,
        params: Vec<String>,
        reason: String,
    ) -> Self {
        Self {
            trial,
            cell,
            seed,
            params,
            outcomes: Vec::new(),
            modes: String::new(),
            mix: Mix::Failed,
            success: false,
            queries: 0,
            time_s: [0.0; 3],
            peak_force_n: 0.0,
            worst_margin: 0.0,
            hqp_failures: 0,
            invariant_breaks: 0,
            reason,
        }
    }

    /// Whether the trial errored: it could not run or it panicked (its reason starts
    /// `error:` or `panic:`, as [`TrialRow::failed`] rows' do), as opposed to a run
    /// that ended without a harvest.
    pub fn errored(&self) -> bool {
        self.reason.starts_with("error:") || self.reason.starts_with("panic:")
    }

    /// Time in T and G, s.
    pub fn human_s(&self) -> f64 {
        self.time_s[1] + self.time_s[2]
    }

    /// The header of `trials.csv` for these parameter names.
    pub fn header(param_names: &[String]) -> String {
        let mut h = vec!["trial".to_string(), "cell".into(), "seed".into()];
        h.extend(param_names.iter().map(|n| quoted(n)));
        h.extend(
            [
                "outcomes",
                "modes",
                "mix",
                "success",
                "queries",
                "time_a_s",
                "time_t_s",
                "time_g_s",
                "human_s",
                "peak_force_n",
                "worst_margin",
                "hqp_failures",
                "invariant_breaks",
                "reason",
            ]
            .map(String::from),
        );
        h.join(",") + "\n"
    }

    /// The CSV line; measured values with nine significant digits, more than any
    /// of them carries (a sum of two times reads 24.4, not 24.400000000000002).
    pub fn line(&self) -> String {
        let mut f = vec![
            self.trial.to_string(),
            self.cell.to_string(),
            self.seed.to_string(),
        ];
        f.extend(self.params.iter().map(|p| quoted(p)));
        f.push(quoted(&self.outcomes.join(";")));
        f.push(self.modes.clone());
        f.push(self.mix.text().into());
        f.push(u8::from(self.success).to_string());
        f.push(self.queries.to_string());
        f.extend(self.time_s.iter().map(|&t| measured(t)));
        f.push(measured(self.human_s()));
        f.push(measured(self.peak_force_n));
        f.push(measured(self.worst_margin));
        f.push(self.hqp_failures.to_string());
        f.push(self.invariant_breaks.to_string());
        f.push(quoted(&self.reason));
        f.join(",") + "\n"
    }

    /// Parses a line written by [`TrialRow::line`] with `params` parameter columns.
    pub fn parse(line: &str, params: usize) -> Result<Self, String> {
        let f = split_csv(line);
        let want = 3 + params + 14;
        if f.len() != want {
            return Err(format!("{} fields, expected {want}", f.len()));
        }
        let num = |i: usize| -> Result<f64, String> {
            f[i].parse::<f64>()
                .map_err(|_| format!("field {i}: `{}` is not a number", f[i]))
        };
        let int = |i: usize| -> Result<u64, String> {
            f[i].parse::<u64>()
                .map_err(|_| format!("field {i}: `{}` is not an integer", f[i]))
        };
        let p = 3 + params;
        let outcomes = if f[p].is_empty() {
            Vec::new()
        } else {
            f[p].split(';').map(String::from).collect()
        };
        Ok(Self {
            trial: int(0)? as usize,
            cell: int(1)? as usize,
            seed: int(2)?,
            params: f[3..p].to_vec(),
            outcomes,
            modes: f[p + 1].clone(),
            mix: Mix::parse(&f[p + 2]).ok_or_else(|| format!("mix `{}`", f[p + 2]))?,
            success: f[p + 3] == "1",
            queries: int(p + 4)? as u32,
            time_s: [num(p + 5)?, num(p + 6)?, num(p + 7)?],
            peak_force_n: num(p + 9)?,
            worst_margin: num(p + 10)?,
            hqp_failures: int(p + 11)? as usize,
            invariant_breaks: int(p + 12)? as usize,
            reason: f[p + 13].clone(),
        })
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a space.
fn quoted(text: &str) -> String {
    if text.contains([',', '"', ' ', ';']) || text.is_empty() {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Splits a CSV line (quoted fields, doubled quotes inside).
pub fn split_csv(line: &str) -> Vec<String> {
    let line = line.trim_end_matches(['\n', '\r']);
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut in_quotes = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, in_quotes) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => in_quotes = !in_quotes,
            (',', false) => fields.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// `v` rounded to nine significant digits, in its shortest form (the sign and size of
/// a tiny negative margin kept: -1e-7 stays -0.0000001).
fn measured(v: f64) -> String {
    let rounded: f64 = format!("{v:.8e}").parse().unwrap_or(v);
    format!("{rounded}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_survives_its_csv_line() {
        let row = TrialRow {
            trial: 12,
            cell: 3,
            seed: 4_503_599_627_370_495,
            params: vec!["0.1 0.2".into(), "4".into()],
            outcomes: vec!["harvested".into(), "given up".into()],
            modes: "ATA".into(),
            mix: Mix::Failed,
            success: false,
            queries: 3,
            time_s: [10.25, 3.5, 0.0],
            peak_force_n: 12.125,
            worst_margin: -1e-7,
            hqp_failures: 1,
            invariant_breaks: 2,
            reason: "given up: \"no\", really".into(),
        };
        let params = vec!["a.b".to_string(), "c".into()];
        let header = split_csv(&TrialRow::header(&params));
        let line = row.line();
        assert_eq!(split_csv(&line).len(), header.len());
        assert_eq!(TrialRow::parse(&line, 2).unwrap(), row);
        assert!(TrialRow::parse("1,2,3", 2).is_err());
    }

    #[test]
    fn measured_values_are_written_without_round_off_noise() {
        assert_eq!(measured(17.01 + 7.39), "24.4");
        assert_eq!(measured(0.0010000000000000005), "0.001");
        assert_eq!(measured(2.258224188689437), "2.25822419");
        assert_eq!(measured(-1e-7), "-0.0000001");
        assert_eq!(measured(0.0), "0");
        assert_eq!(measured(52.43), "52.43");
    }
}
