//! Campaigns: Monte-Carlo evaluation of shared control (`vinebench campaign`).
//!
//! A campaign file ([`file`]) names a base scenario, random parameters and grid axes
//! over scenario key paths ([`keys`]). Trial k's concrete scenario is a pure function
//! of the campaign file, its base scenario, the trials per grid cell and k
//! ([`sample`]): its grid cell is k / trials per cell, its draws come from a generator
//! seeded by (seed, k) alone. Before any trial, every key and value is tried against the
//! scenario format ([`check`]): a typo is an error at its line in the campaign file. Trials run in parallel ([`run`]), each a row of
//! `trials.csv` ([`row`]); [`report`] turns rows into statistics per grid cell (success
//! with a Wilson 95 % interval, the mode mix, human time, queries, failure reasons) and
//! [`plots`] into figures. Shards (`--shard K/N`, Slurm job arrays) run trials K, K+N,
//! …; `campaign merge` joins them into the same files a single run writes.

pub mod check;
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
    campaign_hash: String,
    base_hash: String,
}

/// FNV-1a (64 bits) of `text`, as `fnv1a64:` and 16 hex digits.
fn content_hash(text: &str) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in text.bytes() {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    format!("fnv1a64:{hash:016x}")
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
    /// Loads `path` and its base scenario; every key path and value must be one the
    /// scenario format takes ([`check`]), else an error at its line in `path`.
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BenchError::scenario(path, format!("cannot read: {e}")))?;
        let file = CampaignFile::parse(&text, path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let base_path = dir.join(&file.campaign.base);
        let base_text = std::fs::read_to_string(&base_path).map_err(|e| {
            BenchError::scenario(path, format!("campaign.base: {}: {e}", base_path.display()))
        })?;
        let base: Table =
            toml::from_str(&base_text).map_err(|e| BenchError::scenario(&base_path, e))?;
        // The base itself must be a valid scenario.
        Scenario::parse(&base_text, &base_path)?;
        let parse = |key: &str| KeyPath::parse(key).map_err(|e| BenchError::scenario(path, e));
        let campaign = Self {
            path: path.to_path_buf(),
            random_keys: file
                .random
                .iter()
                .map(|r| parse(&r.key))
                .collect::<Result<_, _>>()?,
            grid_keys: file
                .grid
                .iter()
                .map(|g| parse(&g.key))
                .collect::<Result<_, _>>()?,
            file,
            base_path,
            base,
            campaign_hash: content_hash(&text),
            base_hash: content_hash(&base_text),
        };
        check::against_scenario_format(&campaign, &text)?;
        Ok(campaign)
    }

    /// A hash of the campaign file's content (FNV-1a, 64 bits, as hex): with
    /// [`Campaign::base_hash`] and the trials per cell it identifies every trial's
    /// scenario; results directories record it.
    pub fn campaign_hash(&self) -> String {
        self.campaign_hash.clone()
    }

    /// A hash of the base scenario file's content, like [`Campaign::campaign_hash`].
    pub fn base_hash(&self) -> String {
        self.base_hash.clone()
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
        self.table_or_key(trial).map_err(|(_, m)| m)
    }

    /// [`Campaign::table`], its error with the index of the key that failed (grid
    /// keys, then random keys, as in [`Trial::params`]).
    fn table_or_key(&self, trial: &Trial) -> Result<Table, (usize, String)> {
        let mut table = self.base.clone();
        let keys = self.grid_keys.iter().chain(&self.random_keys);
        for (i, (key, (_, value))) in keys.zip(&trial.params).enumerate() {
            key.set(&mut table, value.clone()).map_err(|m| (i, m))?;
        }
        let seed = Value::Integer(trial.seed as i64);
        // `scenario` is a table of every valid base: the seed always lands.
        if let Some(Value::Table(meta)) = table.get_mut("scenario") {
            meta.insert("seed".into(), seed);
        }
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
        let cells = if self.cells() > 1 {
            format!(
                "grid cell {} of {} ({} trial(s) per cell)",
                trial.cell,
                self.cells(),
                self.file.campaign.trials
            )
        } else {
            "one grid cell".into()
        };
        let mut header = format!(
            "# Trial {index} of campaign {} ({}), {cells}, from {}.\n",
            self.file.campaign.name,
            self.path.display(),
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
