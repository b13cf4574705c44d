//! Statistics of a campaign's rows, per grid cell and over all: success rate with a
//! Wilson 95 % interval, the mix of A only / A+T / A+T+G / failed, human intervention
//! time (median, p90), the queries histogram and the failure reasons ranked; as
//! `report.md` and as the text printed at the end of a campaign. Computed from the rows
//! alone, so a merged campaign reports exactly what a single run does.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::row::{Mix, TrialRow};
use super::Campaign;

/// z of a two-sided 95 % interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval of `successes` in `n` trials at `z` (n = 0: [0, 1]).
pub fn wilson(successes: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n_f = n as f64;
    let p = successes as f64 / n_f;
    let z2 = z * z;
    let denominator = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / denominator;
    let half = z / denominator * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The `q` quantile (0–1) of sorted values, by the nearest rank (NaN when empty).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (q * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

/// What the rows of one grid cell (or of all) say.
#[derive(Debug, Clone, PartialEq)]
pub struct CellStats {
    /// The cell (None: every trial).
    pub cell: Option<usize>,
    /// "key = value, …" of the cell ("all trials" for the whole).
    pub label: String,
    /// The cell's value on the first grid axis, when it is a number.
    pub x: Option<f64>,
    /// Trials.
    pub n: usize,
    /// Successful trials.
    pub successes: usize,
    /// Wilson 95 % interval of the success rate.
    pub interval: (f64, f64),
    /// Trials per mix, in [`Mix::ALL`] order.
    pub mix: [usize; 4],
    /// Wilson 95 % interval of each mix's share.
    pub mix_interval: [(f64, f64); 4],
    /// Human intervention time (T + G) over the cell's trials: median and p90, s.
    pub human_median_s: f64,
    /// See `human_median_s`.
    pub human_p90_s: f64,
    /// Trials per number of wrist queries.
    pub queries: BTreeMap<u32, usize>,
    /// Failure reasons grouped by their text with numbers masked, most frequent
    /// first.
    pub reasons: Vec<ReasonGroup>,
}

/// Failure reasons that differ only in their numbers, and the first of them as it was.
#[derive(Debug, Clone, PartialEq)]
pub struct ReasonGroup {
    /// The reason with every number replaced by `#` (what groups).
    pub pattern: String,
    /// Trials with a reason of this pattern.
    pub count: usize,
    /// The lowest-numbered such trial.
    pub example_trial: usize,
    /// Its reason, numbers kept.
    pub example: String,
}

impl ReasonGroup {
    /// `k× pattern — e.g. trial t: example` (the pattern alone when it is the example).
    pub fn text(&self) -> String {
        if self.pattern == self.example {
            format!(
                "{}× {} (e.g. trial {})",
                self.count, self.example, self.example_trial
            )
        } else {
            format!(
                "{}× {} — e.g. trial {}: {}",
                self.count, self.pattern, self.example_trial, self.example
            )
        }
    }
}

/// Groups the reasons of `rows` (in trial order) by [`generalise`], most frequent
/// first, each with its first trial's reason as the example.
fn group_reasons(rows: &[&TrialRow]) -> Vec<ReasonGroup> {
    let mut groups: BTreeMap<String, ReasonGroup> = BTreeMap::new();
    for r in rows.iter().filter(|r| !r.reason.is_empty()) {
        let pattern = generalise(&r.reason);
        let group = groups
            .entry(pattern.clone())
            .or_insert_with(|| ReasonGroup {
                pattern,
                count: 0,
                example_trial: r.trial,
                example: r.reason.clone(),
            });
        group.count += 1;
        // Rows come in trial order from a run and from a merge; keep the lowest anyway.
        if r.trial < group.example_trial {
            group.example_trial = r.trial;
            group.example = r.reason.clone();
        }
    }
    let mut groups: Vec<ReasonGroup> = groups.into_values().collect();
    groups.sort_by(|a, b| {
        b.count
            .cmp(&a.count)
            .then_with(|| a.pattern.cmp(&b.pattern))
    });
    groups
}

/// The trials whose results are not to be trusted as outcomes: they errored (could not
/// run, or panicked) or broke one of the judge's invariants. A trial that ran clean
/// but did not harvest (given up, missed) is an outcome, counted in the statistics,
/// not a problem; campaigns do not evaluate the base scenario's `[expect]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Problems {
    /// Trials looked at.
    pub trials: usize,
    /// Trials that errored or panicked.
    pub errored: usize,
    /// Trials that ran but broke at least one invariant.
    pub broke_invariants: usize,
}

impl Problems {
    /// The problems among `rows`.
    pub fn of(rows: &[TrialRow]) -> Self {
        Self {
            trials: rows.len(),
            errored: rows.iter().filter(|r| r.errored()).count(),
            broke_invariants: rows.iter().filter(|r| r.invariant_breaks > 0).count(),
        }
    }

    /// Whether any trial errored or broke an invariant (the campaign then exits 1).
    pub fn any(&self) -> bool {
        self.errored + self.broke_invariants > 0
    }

    /// One line: how many trials errored and how many broke invariants.
    pub fn line(&self) -> String {
        if self.any() {
            format!(
                "problems: {} of {} trial(s) errored, {} broke an invariant",
                self.errored, self.trials, self.broke_invariants
            )
        } else {
            format!(
                "problems: none (of {} trial(s), none errored or broke an invariant)",
                self.trials
            )
        }
    }
}

impl CellStats {
    /// The statistics of `rows`.
    pub fn of(rows: &[&TrialRow], cell: Option<usize>, label: String, x: Option<f64>) -> Self {
        let n = rows.len();
        let successes = rows.iter().filter(|r| r.success).count();
        let mut mix = [0; 4];
        for r in rows {
            mix[Mix::ALL.iter().position(|m| *m == r.mix).unwrap_or(3)] += 1;
        }
        let mut human: Vec<f64> = rows.iter().map(|r| r.human_s).collect();
        human.sort_by(f64::total_cmp);
        let mut queries = BTreeMap::new();
        for r in rows {
            *queries.entry(r.queries).or_insert(0) += 1;
        }
        let reasons = group_reasons(rows);
        Self {
            cell,
            label,
            x,
            n,
            successes,
            interval: wilson(successes, n, Z95),
            mix,
            mix_interval: mix.map(|k| wilson(k, n, Z95)),
            human_median_s: quantile(&human, 0.5),
            human_p90_s: quantile(&human, 0.9),
            queries,
            reasons,
        }
    }
}

impl CellStats {
    /// In percent: the success rate, its interval's ends, and each mix's share in
    /// [`Mix::ALL`] order.
    pub fn percentages(&self) -> [f64; 7] {
        let [a, at, atg, failed] = self.mix.map(|k| percent(k, self.n));
        [
            percent(self.successes, self.n),
            100.0 * self.interval.0,
            100.0 * self.interval.1,
            a,
            at,
            atg,
            failed,
        ]
    }
}

/// A reason with its numbers replaced by `#`, so that like failures group.
fn generalise(reason: &str) -> String {
    let mut out = String::new();
    let mut in_number = false;
    for c in reason.chars() {
        if c.is_ascii_digit() || (in_number && c == '.') {
            if !in_number {
                out.push('#');
            }
            in_number = true;
        } else {
            in_number = false;
            out.push(c);
        }
    }
    out
}

/// The statistics of every grid cell (in cell order), then of all trials.
pub fn stats(campaign: &Campaign, rows: &[TrialRow]) -> (Vec<CellStats>, CellStats) {
    let mut by_cell: BTreeMap<usize, Vec<&TrialRow>> = BTreeMap::new();
    for r in rows {
        by_cell.entry(r.cell).or_default().push(r);
    }
    let cells = (0..campaign.cells())
        .map(|c| {
            let rows = by_cell.get(&c).map(Vec::as_slice).unwrap_or_default();
            let (label, x) = cell_label(campaign, c);
            CellStats::of(rows, Some(c), label, x)
        })
        .collect();
    let all: Vec<&TrialRow> = rows.iter().collect();
    (cells, CellStats::of(&all, None, "all trials".into(), None))
}

/// "key = value, …" of a cell, and its first axis' value as a number.
pub fn cell_label(campaign: &Campaign, cell: usize) -> (String, Option<f64>) {
    let grid = &campaign.file.grid;
    if grid.is_empty() {
        return ("all trials".into(), None);
    }
    let idx = campaign.cell_indices(cell);
    let label = grid
        .iter()
        .zip(&idx)
        .map(|(g, &i)| format!("{} = {}", g.key, super::sample::cell_text(&g.values[i])))
        .collect::<Vec<_>>()
        .join(", ");
    let v = &grid[0].values[idx[0]];
    let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    (label, x)
}

/// `text` with its first letter upper-case.
fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map_or_else(String::new, |c| c.to_uppercase().chain(chars).collect())
}

/// `k` of `n` in percent (0 when n = 0).
pub fn percent(k: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

/// The short text printed at the end of a campaign: one line per cell, the total, the
/// most frequent failure and the [`Problems`] line.
pub fn summary_text(cells: &[CellStats], all: &CellStats, problems: &Problems) -> String {
    let mut out = String::new();
    let line = |s: &CellStats| {
        let [success, lo, hi, a, at, atg, failed] = s.percentages();
        format!(
            "{:<40} n {:>5}  success {success:5.1} % [{lo:5.1}, {hi:5.1}]  A {a:5.1} %  A+T {at:5.1} %  A+T+G {atg:5.1} %  failed {failed:5.1} %  human median {:5.1} s, p90 {:5.1} s",
            s.label, s.n, s.human_median_s, s.human_p90_s
        )
    };
    if cells.len() > 1 {
        for c in cells {
            let _ = writeln!(out, "{}", line(c));
        }
    }
    let _ = writeln!(out, "{}", line(all));
    if let Some(group) = all.reasons.first() {
        let _ = writeln!(out, "most frequent failure: {}", group.text());
    }
    let _ = writeln!(out, "{}", problems.line());
    out
}

/// `report.md`.
pub fn markdown(
    campaign: &Campaign,
    cells: &[CellStats],
    all: &CellStats,
    problems: &Problems,
) -> String {
    let c = &campaign.file.campaign;
    let mut out = String::new();
    let _ = writeln!(out, "# Campaign: {}\n", c.name);
    if !c.description.is_empty() {
        let _ = writeln!(out, "{}\n", c.description);
    }
    let _ = writeln!(
        out,
        "Base scenario `{}`, {} trial(s) per cell, {} cell(s), {} trial(s), seed {}.\n",
        c.base.display(),
        c.trials,
        campaign.cells(),
        all.n,
        c.seed
    );
    let _ = writeln!(
        out,
        "A trial succeeds when every bunch is harvested and every invariant holds. Intervals are Wilson 95 %. Human time is T + G per trial.\n"
    );
    let _ = writeln!(out, "{}\n", capitalised(&problems.line()));
    let _ = writeln!(
        out,
        "| cell | n | success | 95 % interval | A only | A+T | A+T+G | failed | human median (s) | human p90 (s) |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    let row = |s: &CellStats| {
        let [success, lo, hi, a, at, atg, failed] = s.percentages();
        format!(
            "| {} | {} | {success:.1} % | {lo:.1}–{hi:.1} % | {a:.1} % | {at:.1} % | {atg:.1} % | {failed:.1} % | {:.1} | {:.1} |",
            s.label, s.n, s.human_median_s, s.human_p90_s
        )
    };
    if cells.len() > 1 {
        for s in cells {
            let _ = writeln!(out, "{}", row(s));
        }
    }
    let _ = writeln!(
        out,
        "{}\n",
        row(all).replacen("| all trials", "| **all trials**", 1)
    );
    // Without a grid the one cell is the whole campaign: listed once.
    let per_cell = if cells.len() > 1 { cells } else { &[] };
    let _ = writeln!(out, "## Wrist queries per trial\n");
    let _ = writeln!(out, "| cell | queries: trials |");
    let _ = writeln!(out, "|---|---|");
    for s in per_cell.iter().chain(std::iter::once(all)) {
        let hist = s
            .queries
            .iter()
            .map(|(q, k)| format!("{q}: {k}"))
            .collect::<Vec<_>>()
            .join(", ");
        let hist = if hist.is_empty() { "none".into() } else { hist };
        let _ = writeln!(out, "| {} | {hist} |", s.label);
    }
    let _ = writeln!(out, "\n## Failure reasons, most frequent first\n");
    if all.reasons.is_empty() {
        let _ = writeln!(out, "None: every trial succeeded.\n");
    } else {
        let _ = writeln!(
            out,
            "Reasons that differ only in their numbers are one group (numbers shown as `#`), with its first trial's reason as it was.\n"
        );
    }
    for s in per_cell.iter().chain(std::iter::once(all)) {
        if s.reasons.is_empty() {
            continue;
        }
        let _ = writeln!(out, "**{}**\n", s.label);
        for group in &s.reasons {
            let _ = writeln!(out, "- {}", group.text());
        }
        let _ = writeln!(out);
    }
    let _ = writeln!(
        out,
        "Figures: `success.png` / `.svg` (success and mode mix per cell), `human_time.png` / `.svg` (distribution of human time). Rows: `trials.csv`; wall time per trial: `timings.csv`."
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against values computed independently (the closed form, evaluated in Python).
    #[test]
    fn wilson_matches_known_intervals() {
        for (s, n, lo, hi) in [
            (5, 10, 0.2366, 0.7634),
            (90, 100, 0.8256, 0.9448),
            (0, 20, 0.0, 0.1611),
            (20, 20, 0.8389, 1.0),
            (81, 263, 0.2553, 0.3662),
        ] {
            let (a, b) = wilson(s, n, Z95);
            assert!(
                (a - lo).abs() < 5e-5 && (b - hi).abs() < 5e-5,
                "{s}/{n}: {a} {b}"
            );
        }
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
    }

    #[test]
    fn quantiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 5.0);
        assert_eq!(quantile(&v, 0.9), 9.0);
        assert_eq!(quantile(&v, 1.0), 10.0);
        assert_eq!(quantile(&[3.0], 0.9), 3.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn reasons_group_without_their_numbers() {
        assert_eq!(
            generalise("given up: the TCP stopped 0.061 m short, 2 times"),
            "given up: the TCP stopped # m short, # times"
        );
    }

    #[test]
    fn a_reason_group_shows_its_first_trial_with_its_numbers() {
        let row = |trial: usize, reason: &str| {
            TrialRow::failed(trial, 0, 1, Vec::new(), reason.to_string())
        };
        let rows = [
            row(4, "given up: stopped 0.061 m short"),
            row(2, "given up: stopped 0.125 m short"),
            row(7, "error: bad key"),
        ];
        let refs: Vec<&TrialRow> = rows.iter().collect();
        let groups = group_reasons(&refs);
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].pattern, "given up: stopped # m short");
        assert_eq!((groups[0].count, groups[0].example_trial), (2, 2));
        assert_eq!(
            groups[0].text(),
            "2× given up: stopped # m short — e.g. trial 2: given up: stopped 0.125 m short"
        );
        assert_eq!(groups[1].text(), "1× error: bad key (e.g. trial 7)");
        let problems = Problems::of(&rows);
        assert_eq!((problems.errored, problems.broke_invariants), (1, 0));
        assert!(problems.any());
        assert!(
            problems.line().contains("1 of 3 trial(s) errored"),
            "{}",
            problems.line()
        );
    }
}
