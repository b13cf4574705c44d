//! A campaign's keys and values tried against the scenario format before any trial.
//!
//! The scenario format is its serde structs (unknown keys rejected, each with the list
//! of the valid ones), so the check is the format itself: each `[[grid]]` value and
//! each `[[random]]` parameter (every `choice` value, trial 0's draw of a numeric
//! distribution) is set into the base scenario — with the keys before it at their
//! first value, as trials build their scenarios — and the result read as a scenario
//! file. What it rejects is an error at the key's (or the value's) line and column in
//! the campaign file, with a caret under it, like a scenario's parse error. Range
//! checks of the validators (`supervisor.max_queries ≥ 1`, …) are not format errors:
//! such a trial is a row with its reason.

use std::ops::Range;

use serde::Deserialize;
use toml::{Spanned, Table, Value};

use super::file::Dist;
use super::keys::KeyPath;
use super::sample::cell_text;
use super::Campaign;
use crate::error::BenchError;
use crate::scenario::ScenarioFile;

/// Where the entries' keys and values are in the campaign file.
#[derive(Debug, Deserialize)]
struct Spans {
    #[serde(default)]
    random: Vec<EntrySpans>,
    #[serde(default)]
    grid: Vec<EntrySpans>,
}

/// One `[[random]]` or `[[grid]]` entry's spans (other fields ignored).
#[derive(Debug, Deserialize)]
struct EntrySpans {
    key: Spanned<String>,
    #[serde(default)]
    values: Vec<Spanned<Value>>,
}

/// What the scenario format refused.
enum Fault {
    /// The key is not one of the format's (or does not land in the base).
    Key(String),
    /// The key is, but not with this value.
    Value(String),
}

/// Tries every key and value of `campaign` (whose file's text is `text`) against the
/// scenario format.
pub(super) fn against_scenario_format(campaign: &Campaign, text: &str) -> Result<(), BenchError> {
    let spans: Spans = toml::from_str(text).map_err(|e| BenchError::scenario(&campaign.path, e))?;
    let error = |span: Range<usize>, message: String| {
        BenchError::scenario(&campaign.path, at_span(text, span, &message))
    };
    let mut table = campaign.base.clone();
    for ((axis, key), at) in campaign
        .file
        .grid
        .iter()
        .zip(&campaign.grid_keys)
        .zip(&spans.grid)
    {
        for (j, value) in axis.values.iter().enumerate() {
            match try_value(campaign, &table, key, value) {
                Ok(()) => {}
                Err(Fault::Key(m)) => return Err(error(at.key.span(), m)),
                Err(Fault::Value(m)) => {
                    let span = at.values.get(j).map_or(at.key.span(), Spanned::span);
                    return Err(error(span, m));
                }
            }
        }
        set_first(campaign, key, &mut table, axis.values.first())?;
    }
    let trial0 = campaign.trial(0);
    let draws = trial0.params.iter().skip(campaign.file.grid.len());
    for (((param, key), at), (_, draw)) in campaign
        .file
        .random
        .iter()
        .zip(&campaign.random_keys)
        .zip(&spans.random)
        .zip(draws)
    {
        let candidates = match param.dist {
            Dist::Choice => param.values.clone().unwrap_or_default(),
            Dist::Uniform | Dist::Normal => vec![draw.clone()],
        };
        for (j, value) in candidates.iter().enumerate() {
            match try_value(campaign, &table, key, value) {
                Ok(()) => {}
                Err(Fault::Key(m)) => return Err(error(at.key.span(), m)),
                Err(Fault::Value(m)) if param.dist == Dist::Choice => {
                    let span = at.values.get(j).map_or(at.key.span(), Spanned::span);
                    return Err(error(span, m));
                }
                Err(Fault::Value(m)) => {
                    let m = format!(
                        "{m} (dist = \"{}\" draws values like {}, trial 0's)",
                        format!("{:?}", param.dist).to_lowercase(),
                        cell_text(value)
                    );
                    // A whole-number key the base leaves unset draws floats.
                    let hint = if m.contains("invalid type: floating point") && !param.integer {
                        "; `integer = true` rounds the draws"
                    } else {
                        ""
                    };
                    let m = format!("{m}{hint}");
                    return Err(error(at.key.span(), m));
                }
            }
        }
        set_first(campaign, key, &mut table, candidates.first())?;
    }
    // A grid value that reshapes an array can strand a later key in another cell.
    for cell in 0..campaign.cells() {
        let trial = campaign.trial(cell * campaign.file.campaign.trials);
        if let Err((i, m)) = campaign.table_or_key(&trial) {
            let grid = campaign.file.grid.len();
            let at = if i < grid {
                spans.grid.get(i)
            } else {
                spans.random.get(i - grid)
            };
            let m = format!("{m} (in grid cell {cell})");
            return Err(match at {
                Some(at) => error(at.key.span(), m),
                None => BenchError::scenario(&campaign.path, m),
            });
        }
    }
    Ok(())
}

/// Sets `key` to `value` in `table` (a value [`try_value`] accepted), for the keys
/// after it.
fn set_first(
    campaign: &Campaign,
    key: &KeyPath,
    table: &mut Table,
    value: Option<&Value>,
) -> Result<(), BenchError> {
    if let Some(v) = value {
        // Accepted a moment ago on the same table: cannot fail, but say so if it does.
        key.set(table, v.clone())
            .map_err(|m| BenchError::scenario(&campaign.path, m))?;
    }
    Ok(())
}

/// Whether the scenario format takes `table` with `key` set to `value`.
fn try_value(
    campaign: &Campaign,
    table: &Table,
    key: &KeyPath,
    value: &Value,
) -> Result<(), Fault> {
    let named = |m: &str| format!("key `{}`: {m}", key.text);
    let mut table = table.clone();
    key.set(&mut table, value.clone())
        .map_err(|m| Fault::Key(format!("{m} in the base scenario")))?;
    let text = toml::to_string(&table).map_err(|e| Fault::Value(named(&e.to_string())))?;
    let file: ScenarioFile = toml::from_str(&text).map_err(|e| classify(named(e.message())))?;
    // The robot's keys are a profile's, read when the robot is resolved.
    if matches!(key.steps.first(), Some(super::keys::Step::Field(f)) if f == "robot") {
        file.robot
            .resolve(&campaign.base_path)
            .map_err(|e| classify(named(&robot_message(&e))))?;
    }
    Ok(())
}

/// A robot error's message without the base scenario's path (the key is the
/// campaign's).
fn robot_message(e: &BenchError) -> String {
    match e {
        BenchError::Scenario { message, .. } => message.clone(),
        other => other.to_string(),
    }
}

/// An unknown key is the key's fault; anything else (a type, a variant, a range the
/// type holds) the value's.
fn classify(message: String) -> Fault {
    if message.contains("unknown field") {
        Fault::Key(message)
    } else {
        Fault::Value(message)
    }
}

/// `message` at `span` of `text`, laid out like a TOML parse error: the line and
/// column, the line itself with a caret under the span, then the message.
pub fn at_span(text: &str, span: Range<usize>, message: &str) -> String {
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = text[..start].matches('\n').count() + 1;
    let column = text[line_start..start].chars().count() + 1;
    let content = text[line_start..line_end].trim_end_matches('\r');
    let end = span.end.clamp(start, line_end);
    let width = text[start..end].chars().count().max(1);
    let gutter = " ".repeat(line.to_string().len());
    format!(
        "campaign error at line {line}, column {column}\n{gutter} |\n{line} | {content}\n{gutter} | {}{}\n{message}",
        " ".repeat(column - 1),
        "^".repeat(width)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_span_is_shown_with_its_line_and_a_caret() {
        let text = "[[random]]\nkey = \"a.b\"\n";
        let start = text.find("\"a.b\"").unwrap_or(0);
        let shown = at_span(text, start..start + 5, "bad");
        assert_eq!(
            shown,
            "campaign error at line 2, column 7\n  |\n2 | key = \"a.b\"\n  |       ^^^^^\nbad"
        );
    }
}
