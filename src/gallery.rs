//! The README's gallery: the figures of the paper's two experiments and of the
//! occlusion campaign in `docs/figures/`, and beside them `docs/figures/gallery.toml`,
//! what each figure shows (a run's scenario, seed, mode timeline with its switch
//! times, harvest times, run length; the campaign's outcome mix and human time per
//! cell). Both are written by one command, [`BLESS_COMMAND`]; the same test without
//! its variable runs the scenarios and the campaign again and fails when the committed
//! sidecar no longer matches them, so a change of behaviour cannot leave the pictures
//! stale unnoticed.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::campaign::report::{self, CellStats};
use crate::campaign::run::run_trial;
use crate::campaign::Campaign;
use crate::closed_loop::ClosedLoop;
use crate::error::BenchError;
use crate::figures::FigureData;
use crate::judge::BunchOutcome;
use crate::record::Observer;
use crate::scenario::Scenario;

/// The command that regenerates the gallery (figures and sidecar).
pub const BLESS_COMMAND: &str = "VINEBENCH_BLESS_GALLERY=1 cargo test --test gallery";

/// The sidecar, relative to the repository root.
pub const SIDECAR: &str = "docs/figures/gallery.toml";

/// The folder of the figures, relative to the repository root.
pub const FIGURES_DIR: &str = "docs/figures";

/// The scenarios the README shows, relative to the repository root, each run at its
/// own seed (as the README's commands run them); the figure is
/// `docs/figures/<stem>.png`.
pub const SCENARIOS: &[&str] = &[
    "scenarios/teleoperation.toml",
    "scenarios/hand_guiding.toml",
];

/// The campaign the README shows, relative to the repository root, and its trials per
/// cell there; its figures are `docs/figures/<stem>_success.png` and
/// `<stem>_human_time.png`.
pub const CAMPAIGN: (&str, usize) = ("campaigns/occlusion.toml", 20);

/// What the campaign's figures show.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignFacts {
    /// The campaign file, relative to the repository root.
    pub campaign: String,
    /// Trials per grid cell.
    pub trials_per_cell: usize,
    /// The figures' files, relative to the repository root.
    pub pngs: Vec<String>,
    /// Per grid cell, then all trials.
    pub cells: Vec<CellStats>,
    /// Every trial.
    pub all: CellStats,
}

/// What one figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureFacts {
    /// The scenario file, relative to the repository root.
    pub scenario: String,
    /// The seed it ran at.
    pub seed: u64,
    /// The figure's file, relative to the repository root.
    pub png: String,
    /// The control period, s (the times' resolution).
    pub tick_s: f64,
    /// Simulated time of the whole run, s.
    pub run_length_s: f64,
    /// Mode segments: letter, start, end (s).
    pub timeline: Vec<(char, f64, f64)>,
    /// When each harvested bunch reached the container, s.
    pub harvested_s: Vec<f64>,
    /// Wrist queries answered.
    pub queries: u32,
}

impl FigureFacts {
    /// The mode letters in order ("ATA").
    pub fn modes(&self) -> String {
        self.timeline.iter().map(|(m, _, _)| *m).collect()
    }
}

/// Runs the gallery scenario `scenario` (relative to `root`); with `figures_dir`, also
/// draws its figure there (`<stem>.png`; the SVG is not kept).
pub fn run(
    root: &Path,
    scenario: &str,
    figures_dir: Option<&Path>,
) -> Result<FigureFacts, BenchError> {
    let path = root.join(scenario);
    let loaded = Scenario::load(&path)?;
    let mut sim = ClosedLoop::new(&loaded)?;
    let mut figure = FigureData::new(loaded.meta.name.clone(), loaded.supervisor.contact_force_n);
    let mut observers: Vec<&mut dyn Observer> = Vec::new();
    if figures_dir.is_some() {
        observers.push(&mut figure);
    }
    let summary = crate::run::judged(&mut sim, &loaded.judge, &mut observers)?;
    let stem = path
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    if let Some(dir) = figures_dir {
        let [_png, svg] = figure.write(&dir.join(&stem))?;
        // The SVGs are left out of the repository for size.
        std::fs::remove_file(&svg)
            .map_err(|e| BenchError::output(&svg, format!("cannot remove: {e}")))?;
    }
    Ok(FigureFacts {
        scenario: scenario.into(),
        seed: loaded.meta.seed,
        png: format!("{FIGURES_DIR}/{stem}.png"),
        tick_s: loaded.tick_s(),
        run_length_s: summary.sim_time_s,
        timeline: summary
            .timeline
            .iter()
            .map(|(m, a, b)| (m.letter(), *a, *b))
            .collect(),
        harvested_s: summary
            .bunches
            .iter()
            .filter_map(|b| match b {
                BunchOutcome::Harvested(t) => Some(*t),
                _ => None,
            })
            .collect(),
        queries: summary.queries,
    })
}

/// Every gallery scenario's facts (and, with `figures_dir`, its figure).
pub fn run_all(root: &Path, figures_dir: Option<&Path>) -> Result<Vec<FigureFacts>, BenchError> {
    SCENARIOS
        .iter()
        .map(|s| run(root, s, figures_dir))
        .collect()
}

/// Runs the gallery's campaign (every trial, on every core); with `figures_dir`, also
/// draws its figures there.
pub fn run_campaign(root: &Path, figures_dir: Option<&Path>) -> Result<CampaignFacts, BenchError> {
    let (file, trials) = CAMPAIGN;
    let campaign = Campaign::load(&root.join(file))?.with_trials(trials);
    let rows: Vec<_> = (0..campaign.total())
        .into_par_iter()
        .map(|k| run_trial(&campaign, k).0)
        .collect();
    let (cells, all) = report::stats(&campaign, &rows);
    let stem = Path::new(file)
        .file_stem()
        .map_or_else(|| "campaign".into(), |s| s.to_string_lossy().into_owned());
    let names = ["success", "human_time"];
    if let Some(dir) = figures_dir {
        // The campaign's plots are drawn into a folder of their own, then the PNGs
        // copied under the gallery's names.
        let scratch =
            std::env::temp_dir().join(format!("vinebench-gallery-{}", std::process::id()));
        std::fs::create_dir_all(&scratch)
            .map_err(|e| BenchError::output(&scratch, format!("cannot create: {e}")))?;
        let x_desc = campaign
            .file
            .grid
            .first()
            .map_or_else(|| "cell".to_string(), |g| g.key.clone());
        crate::campaign::plots::write(
            &scratch,
            &campaign.file.campaign.name,
            &x_desc,
            &cells,
            &rows,
        )?;
        for name in names {
            let to = dir.join(format!("{stem}_{name}.png"));
            std::fs::copy(scratch.join(format!("{name}.png")), &to)
                .map_err(|e| BenchError::output(&to, format!("cannot write: {e}")))?;
        }
        let _ = std::fs::remove_dir_all(&scratch);
    }
    Ok(CampaignFacts {
        campaign: file.into(),
        trials_per_cell: trials,
        pngs: names
            .iter()
            .map(|n| format!("{FIGURES_DIR}/{stem}_{n}.png"))
            .collect(),
        cells,
        all,
    })
}

/// The README's sentence about the campaign's human time.
pub fn campaign_readme_phrase(c: &CampaignFacts) -> String {
    format!(
        "median {:.1} s and p90 {:.1} s",
        c.all.human_median_s, c.all.human_p90_s
    )
}

/// Decimals that show a time to the tick.
fn decimals(tick_s: f64) -> usize {
    (-tick_s.log10()).ceil().clamp(0.0, 9.0) as usize
}

/// The sidecar's text: one `[[figure]]` per run's figure, times to the tick, and the
/// campaign's `[campaign]`.
pub fn sidecar_text(figures: &[FigureFacts], campaign: &CampaignFacts) -> String {
    let mut out = format!(
        "# What the README's figures show, written with them by\n#   {BLESS_COMMAND}\n\
         # `cargo test --test gallery` fails when the runs no longer give this.\n"
    );
    for f in figures {
        let d = decimals(f.tick_s);
        let t = |s: f64| format!("{s:.d$}");
        let _ = writeln!(out, "\n[[figure]]");
        let _ = writeln!(out, "png = \"{}\"", f.png);
        let _ = writeln!(out, "scenario = \"{}\"", f.scenario);
        let _ = writeln!(out, "seed = {}", f.seed);
        let _ = writeln!(out, "run_length_s = {}", t(f.run_length_s));
        let _ = writeln!(out, "modes = \"{}\"", f.modes());
        let _ = writeln!(out, "queries = {}", f.queries);
        let harvested: Vec<String> = f.harvested_s.iter().map(|s| t(*s)).collect();
        let _ = writeln!(out, "harvested_s = [{}]", harvested.join(", "));
        let _ = writeln!(out, "timeline = [");
        for (mode, from, to) in &f.timeline {
            let _ = writeln!(
                out,
                "  {{ mode = \"{mode}\", from_s = {}, to_s = {} }},",
                t(*from),
                t(*to)
            );
        }
        let _ = writeln!(out, "]");
    }
    let c = campaign;
    let _ = writeln!(out, "\n[campaign]");
    let _ = writeln!(out, "file = \"{}\"", c.campaign);
    let _ = writeln!(out, "trials_per_cell = {}", c.trials_per_cell);
    let pngs: Vec<String> = c.pngs.iter().map(|p| format!("\"{p}\"")).collect();
    let _ = writeln!(out, "pngs = [{}]", pngs.join(", "));
    let _ = writeln!(
        out,
        "# Per cell: trials harvested in A alone, with T, with T and G, failed; human time (s)."
    );
    // A cell without trials has no human time: TOML's `nan`, not Rust's `NaN`.
    let seconds = |s: f64| {
        if s.is_nan() {
            "nan".to_string()
        } else {
            format!("{s:.2}")
        }
    };
    let cell = |s: &CellStats| {
        format!(
            "{{ cell = \"{}\", n = {}, a = {}, at = {}, atg = {}, failed = {}, human_median_s = {}, human_p90_s = {} }}",
            s.label,
            s.n,
            s.mix[0],
            s.mix[1],
            s.mix[2],
            s.mix[3],
            seconds(s.human_median_s),
            seconds(s.human_p90_s)
        )
    };
    let _ = writeln!(out, "cells = [");
    for s in &c.cells {
        let _ = writeln!(out, "  {},", cell(s));
    }
    let _ = writeln!(out, "]");
    let _ = writeln!(out, "all = {}", cell(&c.all));
    out
}

/// The README's sentence about a figure must give its run length: `a N s run`
/// (rounded to the second).
pub fn readme_phrase(f: &FigureFacts) -> String {
    format!("a {:.0} s run", f.run_length_s)
}

/// Writes the sidecar under `root` (whole or not at all).
pub fn write_sidecar(
    root: &Path,
    figures: &[FigureFacts],
    campaign: &CampaignFacts,
) -> Result<PathBuf, BenchError> {
    let path = root.join(SIDECAR);
    let text = sidecar_text(figures, campaign);
    crate::atomic::AtomicFile::write_all(&path, text.as_bytes())?.commit()?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_written_to_the_tick() {
        assert_eq!(decimals(0.01), 2);
        assert_eq!(decimals(0.001), 3);
        assert_eq!(decimals(0.002), 3);
        let f = FigureFacts {
            scenario: "scenarios/x.toml".into(),
            seed: 3,
            png: "docs/figures/x.png".into(),
            tick_s: 0.01,
            run_length_s: 58.000000001,
            timeline: vec![('A', 0.0, 12.339999), ('T', 12.339999, 58.000000001)],
            harvested_s: vec![57.5],
            queries: 2,
        };
        let cell = CellStats::of(&[], None, "all trials".into(), None);
        let campaign = CampaignFacts {
            campaign: "campaigns/c.toml".into(),
            trials_per_cell: 2,
            pngs: vec!["docs/figures/c_success.png".into()],
            cells: vec![cell.clone()],
            all: cell,
        };
        let text = sidecar_text(std::slice::from_ref(&f), &campaign);
        assert!(text.contains("run_length_s = 58.00\n"), "{text}");
        assert!(
            text.contains("{ mode = \"T\", from_s = 12.34, to_s = 58.00 }"),
            "{text}"
        );
        assert!(text.contains("modes = \"AT\"\n"));
        let parsed: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(parsed["figure"].as_array().map(Vec::len), Some(1));
        assert_eq!(
            parsed["campaign"]["cells"].as_array().map(Vec::len),
            Some(1)
        );
        assert_eq!(readme_phrase(&f), "a 58 s run");
    }
}
