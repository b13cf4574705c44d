//! Campaign files (`campaigns/*.toml`): a base scenario, random parameters as
//! distributions over scenario key paths, optional grid axes swept exhaustively, the
//! number of trials per grid cell and the base seed. Unknown keys are rejected; errors
//! name the file, the line (parse errors) and the key.
//!
//! ```toml
//! [campaign]
//! name = "occlusion"
//! base = "../scenarios/teleoperation.toml"   # relative to this file
//! trials = 100                               # per grid cell
//! seed = 1
//!
//! [[random]]
//! key = "leaf[0].pose.xyz"
//! dist = "normal"
//! mean = [0.3, -0.3, 1.64]
//! sd = [0.0, 0.005, 0.005]
//!
//! [[random]]
//! key = "supervisor.max_queries"
//! dist = "choice"
//! values = [2, 3, 4]
//!
//! [[grid]]
//! key = "leaf[0].size_m[0]"
//! values = [0.0, 0.01, 0.02]
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::keys::KeyPath;
use crate::error::BenchError;

/// `[campaign]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignMeta {
    /// Name for reports.
    pub name: String,
    /// What the campaign asks.
    #[serde(default)]
    pub description: String,
    /// The base scenario, relative to the campaign file.
    pub base: PathBuf,
    /// Trials per grid cell (the whole campaign when there is no grid).
    pub trials: usize,
    /// Base seed: trial k's parameters and scenario seed are a function of (seed, k).
    #[serde(default)]
    pub seed: u64,
}

/// A distribution of one random parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dist {
    /// Uniform in [low, high].
    Uniform,
    /// Normal with mean and sd, clipped to [min, max] when given.
    Normal,
    /// One of `values`, each equally likely.
    Choice,
}

/// A number or a vector of numbers (one per component of a vector key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Numbers {
    /// One value.
    One(f64),
    /// One per component.
    Many(Vec<f64>),
}

impl Numbers {
    /// Component `i` (a single value applies to every component).
    pub fn at(&self, i: usize) -> Option<f64> {
        match self {
            Numbers::One(v) => Some(*v),
            Numbers::Many(v) => v.get(i).copied(),
        }
    }

    /// How many components it gives (1 for a single value).
    pub fn len(&self) -> usize {
        match self {
            Numbers::One(_) => 1,
            Numbers::Many(v) => v.len(),
        }
    }

    /// Whether it gives none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// `[[random]]`: one sampled parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomParam {
    /// Scenario key path (`bunch[0].attachment_m`, `operator.skill.hand_speed_m_s`).
    pub key: String,
    /// The distribution.
    pub dist: Dist,
    /// Uniform bounds.
    pub low: Option<Numbers>,
    /// See `low`.
    pub high: Option<Numbers>,
    /// Normal mean and standard deviation.
    pub mean: Option<Numbers>,
    /// See `mean`.
    pub sd: Option<Numbers>,
    /// Bounds a normal sample is clipped to.
    pub min: Option<Numbers>,
    /// See `min`.
    pub max: Option<Numbers>,
    /// Choice values (any TOML values the key takes).
    pub values: Option<Vec<toml::Value>>,
    /// Round numeric samples to integers (automatic when the base value is one).
    #[serde(default)]
    pub integer: bool,
}

/// `[[grid]]`: one axis swept exhaustively.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    /// Scenario key path.
    pub key: String,
    /// The values, in order.
    pub values: Vec<toml::Value>,
}

/// A whole campaign file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// What the campaign is.
    pub campaign: CampaignMeta,
    /// Random parameters, drawn in this order.
    #[serde(default)]
    pub random: Vec<RandomParam>,
    /// Grid axes; cells are their product, the first axis slowest.
    #[serde(default)]
    pub grid: Vec<GridAxis>,
}

impl CampaignFile {
    /// Reads and checks a campaign file (the keys' effect on the base scenario is
    /// checked by [`super::Campaign::load`]).
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BenchError::scenario(path, format!("cannot read: {e}")))?;
        Self::parse(&text, path)
    }

    /// Parses and checks campaign text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, BenchError> {
        let file: CampaignFile = toml::from_str(text).map_err(|e| BenchError::scenario(path, e))?;
        file.check().map_err(|m| BenchError::scenario(path, m))?;
        Ok(file)
    }

    /// The shape of every entry: trials, key paths, and the numbers each
    /// distribution needs.
    fn check(&self) -> Result<(), String> {
        if self.campaign.trials == 0 {
            return Err("campaign.trials: must be ≥ 1".into());
        }
        for (i, r) in self.random.iter().enumerate() {
            let at = format!("random[{i}]");
            KeyPath::parse(&r.key).map_err(|e| format!("{at}.key: {e}"))?;
            let need = |name: &str, v: &Option<Numbers>| match v {
                Some(n) if !n.is_empty() => Ok(()),
                _ => Err(format!("{at}.{name}: needed by dist = {:?}", r.dist)),
            };
            match r.dist {
                Dist::Uniform => {
                    need("low", &r.low)?;
                    need("high", &r.high)?;
                    let (lo, hi) = (r.low.as_ref().unwrap(), r.high.as_ref().unwrap());
                    for k in 0..lo.len().max(hi.len()) {
                        match (lo.at(k), hi.at(k)) {
                            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a <= b => {}
                            _ => return Err(format!("{at}: low[{k}] ≤ high[{k}] must hold")),
                        }
                    }
                }
                Dist::Normal => {
                    need("mean", &r.mean)?;
                    need("sd", &r.sd)?;
                    let sd = r.sd.as_ref().unwrap();
                    if (0..sd.len()).any(|k| !sd.at(k).is_some_and(|s| s.is_finite() && s >= 0.0)) {
                        return Err(format!("{at}.sd: must be finite and ≥ 0"));
                    }
                }
                Dist::Choice => {
                    if r.values.as_ref().is_none_or(|v| v.is_empty()) {
                        return Err(format!("{at}.values: needed by dist = choice"));
                    }
                }
            }
        }
        for (i, g) in self.grid.iter().enumerate() {
            KeyPath::parse(&g.key).map_err(|e| format!("grid[{i}].key: {e}"))?;
            if g.values.is_empty() {
                return Err(format!("grid[{i}].values: at least one value"));
            }
        }
        Ok(())
    }
}
