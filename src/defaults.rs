//! `vinebench defaults`: a complete scenario file with every key at its default and a
//! one-line comment from the parameter's own doc comment.
//!
//! The values come from serialising [`ScenarioFile::example`]; the comments from its
//! JSON schema (schemars reads the structs' doc comments), so the documentation is
//! written once, on the fields themselves. Optional keys that are unset by default are
//! listed commented out, and so is the robot's URDF: the file names the robot by its
//! profile (bundled in the binary), never by a path, so it runs from any folder.

use serde_json::Value as Json;
use toml::Value;

use crate::scenario::ScenarioFile;

/// The annotated default scenario as TOML text.
pub fn annotated_defaults() -> String {
    let schema = serde_json::to_value(schemars::schema_for!(ScenarioFile)).unwrap_or(Json::Null);
    let value =
        Value::try_from(ScenarioFile::example()).unwrap_or(Value::Table(Default::default()));
    let mut out = String::from(
        "# A vinebench scenario with every key at its default (`vinebench defaults`).\n\
         # Units are in the key names; lists show one element with its defaults.\n",
    );
    if let Value::Table(table) = &value {
        let doc = Doc { root: &schema };
        doc.table(&[], table, &schema, &mut out);
    }
    out
}

/// The schema and its definitions.
struct Doc<'a> {
    root: &'a Json,
}

impl<'a> Doc<'a> {
    /// Follows `$ref`, `allOf`, and the non-null branch of `anyOf`/`oneOf`.
    fn resolve(&self, mut node: &'a Json) -> &'a Json {
        for _ in 0..16 {
            if let Some(r) = node.get("$ref").and_then(Json::as_str) {
                let name = r.rsplit('/').next().unwrap_or_default();
                match self.root.get("$defs").and_then(|d| d.get(name)) {
                    Some(def) => node = def,
                    None => return node,
                }
                continue;
            }
            let branches = ["allOf", "anyOf", "oneOf"]
                .iter()
                .find_map(|k| node.get(*k).and_then(Json::as_array));
            match branches.and_then(|b| {
                b.iter()
                    .find(|s| s.get("type") != Some(&Json::from("null")))
            }) {
                Some(branch) => node = branch,
                None => return node,
            }
        }
        node
    }

    /// The schema of property `key` of an object schema.
    fn property(&self, object: &'a Json, key: &str) -> Option<&'a Json> {
        self.resolve(object).get("properties")?.get(key)
    }

    /// The schema of an array's elements.
    fn items(&self, array: &'a Json) -> &'a Json {
        let array = self.resolve(array);
        array.get("items").map_or(array, |i| self.resolve(i))
    }

    /// The first paragraph of a node's doc comment, on one line.
    fn comment(&self, node: Option<&Json>) -> String {
        let text = node
            .and_then(|n| {
                n.get("description")
                    .or_else(|| n.get("title"))
                    .or_else(|| self.resolve(n).get("description"))
            })
            .and_then(Json::as_str)
            .unwrap_or("");
        let first = text.split("\n\n").next().unwrap_or("");
        first.split_whitespace().collect::<Vec<_>>().join(" ")
    }

    fn table(&self, path: &[String], table: &toml::Table, schema: &'a Json, out: &mut String) {
        let is_table_array = |v: &Value| matches!(v, Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_table));
        for (key, value) in table {
            if value.is_table() || is_table_array(value) {
                continue;
            }
            // A map's entries (joint name → position) have no schema of their own:
            // the map's comment says what they are.
            let doc = match self.property(schema, key) {
                Some(node) => self.comment(Some(node)),
                None => self.comment(Some(schema)),
            };
            out.push_str(&format!("{key} = {value}  # {doc}\n"));
        }
        self.unset_keys(path, table, schema, out);
        for (key, value) in table {
            let node = self.property(schema, key);
            let mut sub = path.to_vec();
            sub.push(key.clone());
            let header = sub.join(".");
            match value {
                Value::Table(t) => {
                    out.push_str(&format!("\n# {}\n[{header}]\n", self.comment(node)));
                    self.table(&sub, t, node.unwrap_or(&Json::Null), out);
                }
                Value::Array(items) if is_table_array(value) => {
                    let item_schema = node.map_or(&Json::Null, |n| self.items(n));
                    for item in items {
                        if let Value::Table(t) = item {
                            out.push_str(&format!("\n# {}\n[[{header}]]\n", self.comment(node)));
                            self.table(&sub, t, item_schema, out);
                        }
                    }
                }
                _ => {}
            }
        }
    }

    /// Keys the schema knows but the value lacks (optional, unset by default; under
    /// `[robot]`, the profile's).
    fn unset_keys(&self, path: &[String], table: &toml::Table, schema: &'a Json, out: &mut String) {
        let unset = if path == ["robot"] {
            "the profile's unless set"
        } else {
            "unset by default"
        };
        let Some(props) = self
            .resolve(schema)
            .get("properties")
            .and_then(Json::as_object)
        else {
            return;
        };
        for (key, node) in props {
            if !table.contains_key(key) {
                out.push_str(&format!(
                    "# {key} =   # {} ({unset})\n",
                    self.comment(Some(node))
                ));
            }
        }
    }
}
