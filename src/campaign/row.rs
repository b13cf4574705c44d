//! One trial's row of `trials.csv`, and its timing row of `timings.csv`, written and
//! read with serde by column name.
//!
//! `trials.csv` has one column per field of [`TrialRow`], named as the field and in
//! its order, except `params`: in its place one column per campaign parameter (grid
//! keys, then random keys), named by the key (docs/OUTPUTS.md lists the columns).
//! Nothing in it depends on the machine: the same campaign gives the same bytes.
//! Measured values are written to nine significant digits; text fields (parameters,
//! outcomes, reason) are quoted when empty or holding a comma, quote, space, `;` or a
//! line break, every other field never.
//! `timings.csv`: `trial`, `wall_s`, `real_time_factor` ([`TimingRow`]).

use std::path::Path;

use serde::de::{self, Deserializer};
use serde::{Deserialize, Serialize, Serializer};

use crate::error::BenchError;
use crate::judge::{BunchOutcome, Expect, JudgeConfig, Summary};
use vinebench_controller::supervisor::{EventKind, Mode};

/// Which modes a trial needed.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub enum Mix {
    /// Autonomous alone.
    #[serde(rename = "A")]
    Autonomous,
    /// With teleoperation.
    #[serde(rename = "AT")]
    Teleoperation,
    /// With hand-guiding.
    #[serde(rename = "ATG")]
    HandGuiding,
    /// Not a success.
    #[default]
    #[serde(rename = "failed")]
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
}

/// One trial's result: a row of `trials.csv`, a column per field.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Trial index.
    pub trial: usize,
    /// Grid cell.
    pub cell: usize,
    /// Scenario seed.
    pub seed: u64,
    /// Parameter values as CSV text (grid keys, then random keys; vectors
    /// space-separated): one column each, named by the key.
    #[serde(
        default,
        serialize_with = "write_texts",
        deserialize_with = "read_nothing"
    )]
    pub params: Vec<String>,
    /// Per bunch: `harvested`, `given up`, `dropped` or `missed` (not finished);
    /// one column, `;`-joined.
    #[serde(serialize_with = "write_outcomes", deserialize_with = "read_outcomes")]
    pub outcomes: Vec<String>,
    /// Mode sequence (e.g. `ATA`).
    pub modes: String,
    /// Mode mix.
    pub mix: Mix,
    /// Every bunch harvested, every invariant kept (`1` or `0`).
    #[serde(serialize_with = "write_flag", deserialize_with = "read_flag")]
    pub success: bool,
    /// Wrist queries.
    pub queries: u32,
    /// Time in A, s.
    #[serde(serialize_with = "write_measured")]
    pub time_a_s: f64,
    /// Time in T, s.
    #[serde(serialize_with = "write_measured")]
    pub time_t_s: f64,
    /// Time in G, s.
    #[serde(serialize_with = "write_measured")]
    pub time_g_s: f64,
    /// Human time, T + G, s.
    #[serde(serialize_with = "write_measured")]
    pub human_s: f64,
    /// Peak compensated force at the TCP, N.
    #[serde(serialize_with = "write_measured")]
    pub peak_force_n: f64,
    /// Ticks in which the robot's own force limit overrode the command.
    pub force_limited_ticks: usize,
    /// Worst joint-limit margin, rad or m.
    #[serde(serialize_with = "write_measured")]
    pub worst_margin: f64,
    /// Ticks with a failed HQP level.
    pub hqp_failures: usize,
    /// Invariants the run broke.
    pub invariant_breaks: usize,
    /// Why it failed (empty on success).
    #[serde(serialize_with = "write_text")]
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
        let time_t_s = summary.time_in(Mode::Teleoperation);
        let time_g_s = summary.time_in(Mode::HandGuiding);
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
            time_a_s: summary.time_in(Mode::Autonomous),
            time_t_s,
            time_g_s,
            human_s: time_t_s + time_g_s,
            peak_force_n: summary.peak_force_n,
            force_limited_ticks: summary.force_limited_ticks,
            worst_margin: summary.worst_limit_margin,
            hqp_failures: summary.hqp_failures,
            invariant_breaks: breaks.len(),
            reason,
        }
    }

    /// The row of a trial that could not run (`reason` says why): nothing measured.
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
            reason,
            ..Self::default()
        }
    }

    /// Whether the trial errored: it could not run or it panicked (its reason starts
    /// `error:` or `panic:`, as [`TrialRow::failed`] rows' do), as opposed to a run
    /// that ended without a harvest.
    pub fn errored(&self) -> bool {
        self.reason.starts_with("error:") || self.reason.starts_with("panic:")
    }

    /// The simulated time of the run (A + T + G), s.
    pub fn sim_s(&self) -> f64 {
        self.time_a_s + self.time_t_s + self.time_g_s
    }

    /// The header of `trials.csv` for these parameter names.
    pub fn header(param_names: &[String]) -> String {
        let columns: Vec<String> = fields::<TrialRow>()
            .iter()
            .flat_map(|&f| match f {
                PARAMS => param_names.iter().map(|n| quoted(n)).collect(),
                _ => vec![f.to_string()],
            })
            .collect();
        columns.join(",") + "\n"
    }

    /// The CSV line (without the header).
    pub fn line(&self) -> String {
        csv_line(self)
    }
}

/// The field whose place the parameter columns take.
const PARAMS: &str = "params";

/// One line of `timings.csv`: a trial's wall time and real-time factor (the only
/// machine-dependent file).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingRow {
    /// Trial index.
    pub trial: usize,
    /// Wall time of the trial, s (written to ms).
    #[serde(serialize_with = "write_ms")]
    pub wall_s: f64,
    /// Simulated over wall time (written to one decimal).
    #[serde(serialize_with = "write_tenth")]
    pub real_time_factor: f64,
}

impl TimingRow {
    /// The header of `timings.csv`.
    pub fn header() -> String {
        fields::<TimingRow>().join(",") + "\n"
    }

    /// The CSV line (without the header).
    pub fn line(&self) -> String {
        csv_line(self)
    }
}

/// One record, fields as the serializers above write them (quoting is theirs: the
/// writer adds none).
fn csv_line(record: &impl Serialize) -> String {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .quote_style(csv::QuoteStyle::Never)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Serialising our own rows into memory fails only on a bug (a field the CSV
    // serializer cannot take), which the tests would show.
    let written = writer
        .serialize(record)
        .map_err(|e| e.to_string())
        .and_then(|()| writer.into_inner().map_err(|e| e.to_string()));
    match written {
        Ok(bytes) => String::from_utf8_lossy(&bytes).into_owned(),
        Err(e) => unreachable!("a row always serialises: {e}"),
    }
}

/// The rows of a `trials.csv` (`path` names it in errors) of a campaign whose
/// parameter columns are `param_names`: every column found by its name, in any order;
/// a missing or unknown column, or a value that does not read, is an error naming the
/// file, the line and the column.
pub fn read_trials(
    path: &Path,
    text: &str,
    param_names: &[String],
) -> Result<Vec<TrialRow>, BenchError> {
    let expected: Vec<&str> = fields::<TrialRow>()
        .iter()
        .flat_map(|&f| match f {
            PARAMS => param_names.iter().map(String::as_str).collect(),
            _ => vec![f],
        })
        .collect();
    let mut table = Table::read(path, text, &expected)?;
    let param_columns: Vec<usize> = param_names
        .iter()
        .map(|n| table.column(n))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    while let Some((record, mut row)) = table.next::<TrialRow>()? {
        row.params = param_columns
            .iter()
            .map(|&k| record.get(k).unwrap_or_default().to_string())
            .collect();
        rows.push(row);
    }
    Ok(rows)
}

/// The rows of a `timings.csv` (`path` names it in errors), as [`read_trials`].
pub fn read_timings(path: &Path, text: &str) -> Result<Vec<TimingRow>, BenchError> {
    let mut table = Table::read(path, text, fields::<TimingRow>())?;
    let mut rows = Vec::new();
    while let Some((_, row)) = table.next::<TimingRow>()? {
        rows.push(row);
    }
    Ok(rows)
}

/// A CSV file being read by column name: its header checked against the columns
/// expected, its records deserialised one by one.
struct Table<'a> {
    path: &'a Path,
    header: csv::StringRecord,
    records: csv::StringRecordsIntoIter<&'a [u8]>,
}

impl<'a> Table<'a> {
    /// Opens `text` and checks that its header has every column of `expected` once
    /// and no other.
    fn read(path: &'a Path, text: &'a str, expected: &[&str]) -> Result<Self, BenchError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            // Rows of the wrong length are reported here, with the column's name.
            .flexible(true)
            .from_reader(text.as_bytes());
        let header = reader
            .headers()
            .map_err(|e| BenchError::output(path, format!("line 1: {e}")))?
            .clone();
        let at_header = |m: String| BenchError::output(path, format!("line 1: {m}"));
        for (k, name) in header.iter().enumerate() {
            if !expected.contains(&name) {
                return Err(at_header(format!("unknown column `{name}`")));
            }
            if header.iter().take(k).any(|n| n == name) {
                return Err(at_header(format!("column `{name}` twice")));
            }
        }
        if let Some(name) = expected.iter().find(|n| !header.iter().any(|h| h == **n)) {
            return Err(at_header(format!("column `{name}` missing")));
        }
        Ok(Self {
            path,
            header,
            records: reader.into_records(),
        })
    }

    /// The index of the column `name` (which [`Table::read`] checked is there).
    fn column(&self, name: &str) -> Result<usize, BenchError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| BenchError::output(self.path, format!("column `{name}` missing")))
    }

    /// The next record and what it reads as, or `None` at the end.
    fn next<T: de::DeserializeOwned + Serialize + Default>(
        &mut self,
    ) -> Result<Option<(csv::StringRecord, T)>, BenchError> {
        let Some(record) = self.records.next() else {
            return Ok(None);
        };
        let record = record.map_err(|e| BenchError::output(self.path, e))?;
        let line = record.position().map_or(0, |p| p.line());
        let at = |m: String| BenchError::output(self.path, format!("line {line}: {m}"));
        if record.len() < self.header.len() {
            let name = self.header.get(record.len()).unwrap_or_default();
            return Err(at(format!(
                "no value in column `{name}` (the row has {} values, the header {} columns)",
                record.len(),
                self.header.len()
            )));
        }
        if record.len() > self.header.len() {
            return Err(at(format!(
                "{} values, more than the header's {} columns",
                record.len(),
                self.header.len()
            )));
        }
        let row = record
            .deserialize(Some(&self.header))
            .map_err(|e| match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => {
                    // csv knows the field of a number that does not parse; for a value
                    // a field's own reader refuses (a mix, a flag) it is found here.
                    let column = err
                        .field()
                        .and_then(|k| self.header.get(k as usize))
                        .or_else(|| self.refused_column::<T>(&record));
                    match column {
                        Some(name) => at(format!("column `{name}`: {}", err.kind())),
                        None => at(err.kind().to_string()),
                    }
                }
                _ => at(e.to_string()),
            })?;
        Ok(Some((record, row)))
    }

    /// The column whose value makes `record` fail to read: the first one that, given
    /// the value a default `T` writes there, lets the record read.
    fn refused_column<T: de::DeserializeOwned + Serialize + Default>(
        &self,
        record: &csv::StringRecord,
    ) -> Option<&str> {
        let names = fields::<T>().iter().filter(|&&f| f != PARAMS);
        let line = csv_line(&T::default());
        let defaults = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(line.as_bytes())
            .records()
            .next()?
            .ok()?;
        let default_of: Vec<(&str, &str)> = names.copied().zip(defaults.iter()).collect();
        self.header.iter().enumerate().find_map(|(k, name)| {
            let (_, default) = default_of.iter().find(|(n, _)| *n == name)?;
            let mut mended: csv::StringRecord = record.iter().take(k).collect();
            mended.push_field(default);
            mended.extend(record.iter().skip(k + 1));
            mended
                .deserialize::<T>(Some(&self.header))
                .is_ok()
                .then_some(name)
        })
    }
}

/// The names of `T`'s fields, in order, as its `Deserialize` declares them.
fn fields<'de, T: Deserialize<'de>>() -> &'static [&'static str] {
    /// A deserializer that only listens: the struct's field list is all it keeps.
    struct Probe<'p>(&'p mut &'static [&'static str]);
    impl<'de> Deserializer<'de> for Probe<'_> {
        type Error = de::value::Error;
        fn deserialize_any<V: de::Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(de::Error::custom("not a struct"))
        }
        fn deserialize_struct<V: de::Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _visitor: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(de::Error::custom("only the fields were asked for"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map
            enum identifier ignored_any
        }
    }
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(Probe(&mut fields));
    fields
}

/// A text field, quoted when needed ([`quoted`]).
fn write_text<S: Serializer>(text: &str, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&quoted(text))
}

/// Text fields, one column each.
fn write_texts<S: Serializer>(texts: &[String], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(texts.iter().map(|t| quoted(t)))
}

/// Nothing: the parameter columns are read by their names ([`read_trials`]).
fn read_nothing<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<String>, D::Error> {
    de::IgnoredAny::deserialize(d)?;
    Ok(Vec::new())
}

/// The outcomes, `;`-joined in one column.
fn write_outcomes<S: Serializer>(outcomes: &[String], s: S) -> Result<S::Ok, S::Error> {
    write_text(&outcomes.join(";"), s)
}

fn read_outcomes<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<String>, D::Error> {
    let text = String::deserialize(d)?;
    Ok(if text.is_empty() {
        Vec::new()
    } else {
        text.split(';').map(String::from).collect()
    })
}

/// A flag as `1` or `0`.
fn write_flag<S: Serializer>(flag: &bool, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u8(u8::from(*flag))
}

fn read_flag<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
    match String::deserialize(d)?.as_str() {
        "1" => Ok(true),
        "0" => Ok(false),
        other => Err(de::Error::invalid_value(
            de::Unexpected::Str(other),
            &"1 or 0",
        )),
    }
}

fn write_measured<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&measured(*v))
}

fn write_ms<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&format!("{v:.3}"))
}

fn write_tenth<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&format!("{v:.1}"))
}

/// A CSV field, quoted when it is empty or holds a comma, a quote, a space, `;` or a
/// line break (the writer quotes nothing itself, so that the other fields never are).
fn quoted(text: &str) -> String {
    if text.contains([',', '"', ' ', ';', '\n', '\r']) || text.is_empty() {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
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
            time_a_s: 10.25,
            time_t_s: 3.5,
            human_s: 3.5,
            peak_force_n: 12.125,
            worst_margin: -1e-7,
            hqp_failures: 1,
            invariant_breaks: 2,
            reason: "given up: \"no\", really".into(),
            ..TrialRow::default()
        };
        let params = vec!["a.b".to_string(), "c".into()];
        let header = TrialRow::header(&params);
        let line = row.line();
        let path = Path::new("trials.csv");
        let read = |line: &str| read_trials(path, &format!("{header}{line}"), &params);
        let fields = |text: &str| {
            let mut reader = csv::ReaderBuilder::new()
                .has_headers(false)
                .from_reader(text.as_bytes());
            reader
                .records()
                .next()
                .map_or(0, |r| r.map_or(0, |r| r.len()))
        };
        assert_eq!(fields(&line), fields(&header));
        assert_eq!(read(&line).unwrap(), [row]);
        assert!(read("1,2,3\n").is_err());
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
