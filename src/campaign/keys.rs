//! Scenario key paths: `supervisor.max_queries`, `leaf[0].pose.xyz`,
//! `bunch[1].attachment_m[2]` — table fields joined by dots, array elements by `[i]`.

use toml::{Table, Value};

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// A table field.
    Field(String),
    /// An array element.
    Index(usize),
}

/// A parsed key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyPath {
    /// The text it was parsed from.
    pub text: String,
    /// Its steps; the first is a field.
    pub steps: Vec<Step>,
}

impl KeyPath {
    /// Parses `text`; the error says what is wrong with it.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut steps = Vec::new();
        for part in text.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            let valid = |c: char| c.is_ascii_alphanumeric() || c == '_';
            if name.is_empty() || !name.chars().all(valid) {
                return Err(format!("`{text}`: `{part}` is not a key"));
            }
            steps.push(Step::Field(name.to_string()));
            while !rest.is_empty() {
                let close = rest
                    .find(']')
                    .ok_or_else(|| format!("`{text}`: unclosed `[`"))?;
                let index = rest[1..close]
                    .parse::<usize>()
                    .map_err(|_| format!("`{text}`: `{}` is not an index", &rest[1..close]))?;
                steps.push(Step::Index(index));
                rest = &rest[close + 1..];
                if !rest.is_empty() && !rest.starts_with('[') {
                    return Err(format!("`{text}`: `{rest}` after an index"));
                }
            }
        }
        Ok(Self {
            text: text.to_string(),
            steps,
        })
    }

    /// The value at this path in `table`, if there is one.
    pub fn get<'a>(&self, table: &'a Table) -> Option<&'a Value> {
        let mut steps = self.steps.iter();
        let Some(Step::Field(first)) = steps.next() else {
            return None;
        };
        let mut value = table.get(first)?;
        for step in steps {
            value = match step {
                Step::Field(f) => value.as_table()?.get(f)?,
                Step::Index(i) => value.as_array()?.get(*i)?,
            };
        }
        Some(value)
    }

    /// Sets the value at this path, creating missing tables on the way (a key the base
    /// leaves at its default); array elements must exist.
    pub fn set(&self, table: &mut Table, value: Value) -> Result<(), String> {
        // Work on a Value so tables and arrays are handled alike; put it back after.
        let mut root = Value::Table(std::mem::take(table));
        let result = self.set_in(&mut root, value);
        if let Value::Table(t) = root {
            *table = t;
        }
        result
    }

    fn set_in(&self, root: &mut Value, value: Value) -> Result<(), String> {
        let err = |what: String| format!("`{}`: {what}", self.text);
        let (last, init) = self.steps.split_last().ok_or_else(|| err("empty".into()))?;
        let mut here = root;
        for (k, step) in init.iter().enumerate() {
            // An array the base lacks has no elements to set.
            let next_is_index = matches!(self.steps[k + 1], Step::Index(_));
            here = match step {
                Step::Field(f) => {
                    let t = here
                        .as_table_mut()
                        .ok_or_else(|| err(format!("{} is not a table", self.prefix(k))))?;
                    if next_is_index && !t.contains_key(f) {
                        return Err(err(format!("{} has 0 element(s)", self.prefix(k + 1))));
                    }
                    t.entry(f.clone())
                        .or_insert_with(|| Value::Table(Table::new()))
                }
                Step::Index(i) => {
                    let a = here
                        .as_array_mut()
                        .ok_or_else(|| err(format!("{} is not an array", self.prefix(k))))?;
                    let n = a.len();
                    a.get_mut(*i)
                        .ok_or_else(|| err(format!("{} has {n} element(s)", self.prefix(k))))?
                }
            };
        }
        let at = self.prefix(init.len());
        match last {
            Step::Field(f) => {
                here.as_table_mut()
                    .ok_or_else(|| err(format!("{at} is not a table")))?
                    .insert(f.clone(), value);
            }
            Step::Index(i) => {
                let a = here
                    .as_array_mut()
                    .ok_or_else(|| err(format!("{at} is not an array")))?;
                let n = a.len();
                *a.get_mut(*i)
                    .ok_or_else(|| err(format!("{at} has {n} element(s)")))? = value;
            }
        }
        Ok(())
    }

    /// The path up to step `k` (exclusive), as text.
    fn prefix(&self, k: usize) -> String {
        let mut s = String::new();
        for step in &self.steps[..k] {
            match step {
                Step::Field(f) if s.is_empty() => s.push_str(f),
                Step::Field(f) => {
                    s.push('.');
                    s.push_str(f);
                }
                Step::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        if s.is_empty() {
            "the file".into()
        } else {
            format!("`{s}`")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn paths_parse_get_and_set() {
        let p = KeyPath::parse("leaf[0].pose.xyz[2]").unwrap();
        assert_eq!(
            p.steps,
            vec![
                Step::Field("leaf".into()),
                Step::Index(0),
                Step::Field("pose".into()),
                Step::Field("xyz".into()),
                Step::Index(2)
            ]
        );
        let mut t = table("[[leaf]]\npose = { xyz = [1.0, 2.0, 3.0] }\n");
        assert_eq!(p.get(&t), Some(&Value::Float(3.0)));
        p.set(&mut t, Value::Float(4.5)).unwrap();
        assert_eq!(p.get(&t), Some(&Value::Float(4.5)));
        // Missing tables are created; missing array elements are an error naming them.
        let q = KeyPath::parse("operator.skill.hand_speed_m_s").unwrap();
        q.set(&mut t, Value::Float(0.1)).unwrap();
        assert_eq!(q.get(&t), Some(&Value::Float(0.1)));
        let e = KeyPath::parse("leaf[3].size_m")
            .unwrap()
            .set(&mut t, Value::Float(1.0))
            .unwrap_err();
        assert!(e.contains("`leaf` has 1 element(s)"), "{e}");
        for bad in ["", "a..b", "a[x]", "a[1", "a[1]b", "a-b"] {
            assert!(KeyPath::parse(bad).is_err(), "{bad}");
        }
    }
}
