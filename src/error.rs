//! The bench's one error type. Every error about a scenario names the file first, then
//! the key or the inner file (URDF, mesh).

use std::path::PathBuf;

/// What can go wrong in the bench.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A scenario (or campaign) file cannot be read, parsed, validated or built into a
    /// world; the message names the line and key, or the inner file.
    #[error("{path}: {message}")]
    Scenario {
        /// The scenario file.
        path: PathBuf,
        /// What is wrong, where.
        message: String,
    },
    /// A run failed after it started (the controller refused a sample, …).
    #[error("{path}: at t = {time_s:.2} s: {message}")]
    Run {
        /// The scenario file.
        path: PathBuf,
        /// Simulated time of the failure, s.
        time_s: f64,
        /// What went wrong.
        message: String,
    },
    /// Several errors found in one pass (every error of a scenario file, not only the
    /// first), each on its own.
    #[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n"))]
    Several(Vec<BenchError>),
    /// An output (recording, table) could not be written.
    #[error("{path}: {message}")]
    Output {
        /// The output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl BenchError {
    /// A scenario error in `path` from anything displayable.
    pub fn scenario(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Self::Scenario {
            path: path.into(),
            message: message.to_string(),
        }
    }

    /// None for no errors, the error itself for one, [`BenchError::Several`] for more.
    pub fn from_several(mut errors: Vec<BenchError>) -> Option<Self> {
        match errors.len() {
            0 => None,
            1 => errors.pop(),
            _ => Some(Self::Several(errors)),
        }
    }

    /// An output error for `path`.
    pub fn output(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Self::Output {
            path: path.into(),
            message: message.to_string(),
        }
    }
}
