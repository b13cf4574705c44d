//! Range checks of parameter structs, naming the offending key.
//!
//! Every parameter struct that a scenario file can set has a `validate()` that runs a
//! [`Checker`] over its fields and returns its problems as a [`ParamError`] whose
//! `key` is the field's path inside the struct (`gains.k_d[1]`, `hqp.tolerance`); the
//! first problem leads and the others follow in [`ParamError::more`], so a file with
//! three bad values hears of all three. The caller prefixes the path of the struct in
//! the file (`controller.`), so a message reads `key `controller.gains.k_d[1]`: -1
//! must be a finite number ≥ 0`.

use std::fmt;

/// A parameter out of its range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamError {
    /// Path of the key (dotted, with `[i]` for array elements).
    pub key: String,
    /// What is wrong with its value.
    pub problem: String,
    /// The further problems the same check found, each with its own key (none: this
    /// one only).
    pub more: Vec<ParamError>,
}

impl ParamError {
    /// One problem of `key`.
    pub fn new(key: impl Into<String>, problem: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            problem: problem.into(),
            more: Vec::new(),
        }
    }

    /// The same errors with `prefix.` in front of each key.
    pub fn within(mut self, prefix: &str) -> Self {
        self.key = match (prefix.is_empty(), self.key.is_empty()) {
            (true, _) => self.key,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{}", self.key),
        };
        self.more = self.more.into_iter().map(|e| e.within(prefix)).collect();
        self
    }

    /// This problem and each further one on its own (none has `more`).
    pub fn each(mut self) -> Vec<ParamError> {
        let more = std::mem::take(&mut self.more);
        std::iter::once(self)
            .chain(more.into_iter().flat_map(ParamError::each))
            .collect()
    }

    /// A controller error as a parameter error: an invalid parameter keeps its name as
    /// the key; anything else keeps its message under an empty key.
    pub fn from_controller(e: crate::ControllerError) -> Self {
        match e {
            crate::ControllerError::InvalidParameter { name, problem } => Self::new(name, problem),
            other => Self::new("", other.to_string()),
        }
    }
}

impl fmt::Display for ParamError {
    /// The first problem; each further one on a line of its own.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "key `{}`: {}", self.key, self.problem)?;
        for e in &self.more {
            write!(f, "\n{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ParamError {}

/// Collects range checks and keeps every failure, in the order checked.
#[derive(Debug, Default)]
pub struct Checker {
    failures: Vec<ParamError>,
}

impl Checker {
    /// A checker with no failure yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records a failure of `key`.
    pub fn fail(&mut self, key: impl Into<String>, problem: impl Into<String>) {
        self.failures.push(ParamError::new(key, problem));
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
            self.failures.extend(e.within(prefix).each());
        }
    }

    /// Every failure, the first leading, if any.
    pub fn finish(self) -> Result<(), ParamError> {
        let mut failures = self.failures.into_iter();
        match failures.next() {
            Some(mut first) => {
                first.more = failures.collect();
                Err(first)
            }
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checker keeps every failure in the order checked, nested ones under their
    /// prefix, and `each` gives them one by one.
    #[test]
    fn every_failure_is_kept_in_order_with_its_full_key() {
        let mut inner = Checker::new();
        inner.positive("a_s", -1.0);
        inner.within("b", 2.0, 0.0, 1.0);
        let mut outer = Checker::new();
        outer.non_negative("x", f64::NAN);
        outer.nested("inner", inner.finish());
        outer.positive("fine", 1.0);
        outer.at_least("n", 0, 1);
        let keys: Vec<String> = outer
            .finish()
            .expect_err("four failures")
            .within("top")
            .each()
            .into_iter()
            .map(|e| e.key)
            .collect();
        assert_eq!(keys, ["top.x", "top.inner.a_s", "top.inner.b", "top.n"]);
        assert!(Checker::new().finish().is_ok());
        let two = ParamError {
            more: vec![ParamError::new("b", "too big")],
            ..ParamError::new("a", "too small")
        };
        assert_eq!(two.to_string(), "key `a`: too small\nkey `b`: too big");
    }
}
