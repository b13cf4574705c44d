//! Range checks of parameter structs, naming the offending key.
//!
//! Every parameter struct that a scenario file can set has a `validate()` that runs a
//! [`Checker`] over its fields and returns the first problem as a [`ParamError`] whose
//! `key` is the field's path inside the struct (`gains.k_d[1]`, `hqp.tolerance`). The
//! caller prefixes the path of the struct in the file (`controller.`), so a message
//! reads `key `controller.gains.k_d[1]`: -1 must be a finite number ≥ 0`.

use std::fmt;

/// A parameter out of its range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamError {
    /// Path of the key (dotted, with `[i]` for array elements).
    pub key: String,
    /// What is wrong with its value.
    pub problem: String,
}

impl ParamError {
    /// The same error with `prefix.` in front of the key.
    pub fn within(mut self, prefix: &str) -> Self {
        self.key = match (prefix.is_empty(), self.key.is_empty()) {
            (true, _) => self.key,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{}", self.key),
        };
        self
    }

    /// A controller error as a parameter error: an invalid parameter keeps its name as
    /// the key; anything else keeps its message under an empty key.
    pub fn from_controller(e: crate::ControllerError) -> Self {
        match e {
            crate::ControllerError::InvalidParameter { name, problem } => {
                Self { key: name, problem }
            }
            other => Self {
                key: String::new(),
                problem: other.to_string(),
            },
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "key `{}`: {}", self.key, self.problem)
    }
}

impl std::error::Error for ParamError {}

/// Collects range checks and keeps the first failure.
#[derive(Debug, Default)]
pub struct Checker {
    first: Option<ParamError>,
}

impl Checker {
    /// A checker with no failure yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records a failure of `key` (only the first one is kept).
    pub fn fail(&mut self, key: impl Into<String>, problem: impl Into<String>) {
        if self.first.is_none() {
            self.first = Some(ParamError {
                key: key.into(),
                problem: problem.into(),
            });
        }
    }

    /// Every value finite.
    pub fn finite(&mut self, key: &str, values: &[f64]) {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            let key = if values.len() == 1 {
                key.to_string()
            } else {
                format!("{key}[{i}]")
            };
            self.fail(key, format!("{} must be a finite number", values[i]));
        }
    }

    /// A finite number > 0 (durations, lengths, masses, gains that must act).
    pub fn positive(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key, format!("{v} must be a finite number > 0"));
        }
    }

    /// A finite number ≥ 0 (noise levels, thresholds, optional gains).
    pub fn non_negative(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key, format!("{v} must be a finite number ≥ 0"));
        }
    }

    /// Every element a finite number > 0; the key names the element.
    pub fn positive_all(&mut self, key: &str, values: &[f64]) {
        for (i, v) in values.iter().enumerate() {
            self.positive(&format!("{key}[{i}]"), *v);
        }
    }

    /// `lo ≤ v ≤ hi`, finite.
    pub fn within(&mut self, key: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            self.fail(key, format!("{v} must lie between {lo} and {hi}"));
        }
    }

    /// A count ≥ `min`.
    pub fn at_least(&mut self, key: &str, v: u64, min: u64) {
        if v < min {
            self.fail(key, format!("{v} must be ≥ {min}"));
        }
    }

    /// Runs a nested struct's checks under `prefix`.
    pub fn nested(&mut self, prefix: &str, result: Result<(), ParamError>) {
        if let Err(e) = result {
            if self.first.is_none() {
                self.first = Some(e.within(prefix));
            }
        }
    }

    /// The first failure, if any.
    pub fn finish(self) -> Result<(), ParamError> {
        match self.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
