//! Campaigns: Monte-Carlo evaluation of shared control (`vinebench campaign`).
//!
//! A campaign file ([`file`]) names a base scenario, random parameters and grid axes
//! over scenario key paths ([`keys`]). Trial k's concrete scenario is a pure function
//! of (campaign, k) ([`sample`]): its grid cell is k / trials, its draws come from a
//! generator seeded by (seed, k) alone. Trials run in parallel ([`run`]), each a row of
//! `trials.csv` ([`row`]); [`report`] turns rows into statistics per grid cell (success
//! with a Wilson 95 % interval, the mode mix, human time, queries, failure reasons) and
//! [`plots`] into figures. Shards (`--shard K/N`, Slurm job arrays) run trials K, K+N,
//! …; `campaign merge` joins them into the same files a single run writes.

pub mod file;
pub mod keys;
pub mod plots;
pub mod report;
pub mod row;
pub mod run;
pub mod sample;

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use crate::error::BenchError;
use crate::scenario::Scenario;
use file::CampaignFile;
use keys::KeyPath;
use sample::TrialRng;

/// A loaded campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The campaign file.
    pub path: PathBuf,
    /// Its content.
    pub file: CampaignFile,
    /// The base scenario file.
    pub base_path: PathBuf,
    base: Table,
    random_keys: Vec<KeyPath>,
    grid_keys: Vec<KeyPath>,
}

/// One trial's concrete parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Its index in the campaign.
    pub index: usize,
    /// Its grid cell.
    pub cell: usize,
    /// The scenario seed.
    pub seed: u64,
    /// Grid values, then random draws, in file order (key, value).
    pub params: Vec<(String, Value)>,
}

impl Campaign {
    /// Loads `path` and its base scenario; every key path must apply to the base.
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let file = CampaignFile::load(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let base_path = dir.join(&file.campaign.base);
        let text = std::fs::read_to_string(&base_path).map_err(|e| {
            BenchError::scenario(path, format!("campaign.base: {}: {e}", base_path.display()))
        })?;
        let base: Table = toml::from_str(&text).map_err(|e| BenchError::scenario(&base_path, e))?;
        // The base itself must be a valid scenario.
        Scenario::parse(&text, &base_path)?;
        let parse = |key: &str| KeyPath::parse(key).expect("checked by CampaignFile::load");
        let campaign = Self {
            path: path.to_path_buf(),
            random_keys: file.random.iter().map(|r| parse(&r.key)).collect(),
            grid_keys: file.grid.iter().map(|g| parse(&g.key)).collect(),
            file,
            base_path,
            base,
        };
        // Every key must land somewhere in the base (an array element it lacks, a
        // value where a table is, … is named here, not in a trial).
        for k in 0..campaign.cells() {
            campaign
                .table(&campaign.trial(k * campaign.file.campaign.trials))
                .map_err(|m| BenchError::scenario(path, m))?;
        }
        Ok(campaign)
    }

    /// Grid cells (1 without a grid).
    pub fn cells(&self) -> usize {
        self.file.grid.iter().map(|g| g.values.len()).product()
    }

    /// Trials in the whole campaign.
    pub fn total(&self) -> usize {
        self.cells() * self.file.campaign.trials
    }

    /// Sets the number of trials per cell (`--trials`).
    pub fn with_trials(mut self, trials: usize) -> Self {
        self.file.campaign.trials = trials.max(1);
        self
    }

    /// The grid value indices of cell `cell` (first axis slowest).
    pub fn cell_indices(&self, cell: usize) -> Vec<usize> {
        let mut rest = cell;
        let mut out = vec![0; self.file.grid.len()];
        for (i, g) in self.file.grid.iter().enumerate().rev() {
            out[i] = rest % g.values.len();
            rest /= g.values.len();
        }
        out
    }

    /// The column names of the parameters: grid keys, then random keys.
    pub fn param_names(&self) -> Vec<String> {
        self.file
            .grid
            .iter()
            .map(|g| g.key.clone())
            .chain(self.file.random.iter().map(|r| r.key.clone()))
            .collect()
    }

    /// Trial `index`'s grid cell, seed and draws.
    pub fn trial(&self, index: usize) -> Trial {
        let cell = index / self.file.campaign.trials;
        let mut rng = TrialRng::new(self.file.campaign.seed, index as u64);
        // 52 bits: a TOML integer, and an exact f64.
        let seed = rng.next_u64() >> 12;
        let mut params: Vec<(String, Value)> = self
            .file
            .grid
            .iter()
            .zip(self.cell_indices(cell))
            .map(|(g, i)| (g.key.clone(), g.values[i].clone()))
            .collect();
        for (r, key) in self.file.random.iter().zip(&self.random_keys) {
            let value = sample::draw(r, key.get(&self.base), &mut rng);
            params.push((r.key.clone(), value));
        }
        Trial {
            index,
            cell,
            seed,
            params,
        }
    }

    /// The trial's scenario as a TOML table (the base with the trial's values).
    pub fn table(&self, trial: &Trial) -> Result<Table, String> {
        let mut table = self.base.clone();
        let keys = self.grid_keys.iter().chain(&self.random_keys);
        for (key, (_, value)) in keys.zip(&trial.params) {
            key.set(&mut table, value.clone())?;
        }
        KeyPath::parse("scenario.seed")
            .expect("a valid path")
            .set(&mut table, Value::Integer(trial.seed as i64))?;
        Ok(table)
    }

    /// The trial's scenario file, as `vinebench campaign FILE --materialize K` prints
    /// it: `vinebench run` on it reproduces the trial's row.
    pub fn materialize(&self, index: usize) -> Result<String, BenchError> {
        let trial = self.trial(index);
        let table = self
            .table(&trial)
            .map_err(|m| BenchError::scenario(&self.path, m))?;
        let body = toml::to_string(&table).map_err(|e| BenchError::scenario(&self.path, e))?;
        let mut header = format!(
            "# Trial {index} of campaign {} ({}), grid cell {}, from {}.\n",
            self.file.campaign.name,
            self.path.display(),
            trial.cell,
            self.base_path.display()
        );
        for (k, v) in &trial.params {
            header.push_str(&format!("#   {k} = {}\n", sample::cell_text(v)));
        }
        Ok(header + &body)
    }

    /// The trial's scenario, validated; errors name the campaign, the trial and then
    /// the base scenario's file and key.
    pub fn scenario(&self, trial: &Trial) -> Result<Scenario, String> {
        let table = self.table(trial)?;
        let text = toml::to_string(&table).map_err(|e| e.to_string())?;
        Scenario::parse(&text, &self.base_path).map_err(|e| e.to_string())
    }
}
