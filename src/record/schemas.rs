//! The JSON schemas of packline's own messages, derived from the serde types that write them
//! (`schemars`), so a field added to a record is in its schema too.
//!
//! Foxglove reads a channel's JSON schema to learn its fields, and its parser takes only a plain
//! form: every definition written out where it is used (no `$ref`), a single `type` on every
//! field, and `items` on every array. [`plain`] brings schemars' output to that form. The
//! files in `schemas/` are these schemas as text (`SCHEMAS` embeds them in every log), and the
//! test `the_schema_files_are_what_the_types_generate` holds them equal; with
//! `PACKLINE_WRITE_SCHEMAS=1` it rewrites them. (The `foxglove.*` files are Foxglove's own
//! definitions, written by `schemas/make.py`.)

use schemars::generate::{Contract, SchemaSettings};
use schemars::{JsonSchema, Schema};
use serde_json::{Map, Value};

use crate::line::{BinSummary, DecisionRecord, ModeChange, ScanRecord, ShiftAlarm};

/// The schema of `T` for the channel schema `name`, in Foxglove's plain form.
fn schema_of<T: JsonSchema>(name: &str, description: &str) -> Value {
    let generator = SchemaSettings::draft2020_12()
        .with(|s| {
            s.inline_subschemas = true;
            s.contract = Contract::Serialize;
        })
        .into_generator();
    let schema: Schema = generator.into_root_schema_for::<T>();
    let mut v = plain(schema.to_value());
    if let Value::Object(m) = &mut v {
        m.insert("title".into(), Value::String(name.into()));
        m.insert("description".into(), Value::String(description.into()));
    }
    v
}

/// Foxglove's plain form of a schemars schema: `format` dropped (Foxglove reads none), an
/// optional field's `"type": ["T", "null"]` made `"type": "T"` (an absent field is left out, as
/// the writer does, never sent as null), a `oneOf` of string constants made one `enum`, and no
/// empty `$defs`.
pub fn plain(v: Value) -> Value {
    match v {
        Value::Object(m) => {
            let mut out = Map::new();
            for (k, val) in m {
                match k.as_str() {
                    "format" => {}
                    "$defs" if val.as_object().is_some_and(|d| d.is_empty()) => {}
                    "type" => {
                        let t = match val {
                            Value::Array(ts) => {
                                let mut ts: Vec<Value> =
                                    ts.into_iter().filter(|t| t != "null").collect();
                                if ts.len() == 1 {
                                    ts.remove(0)
                                } else {
                                    Value::Array(ts)
                                }
                            }
                            t => t,
                        };
                        out.insert(k, t);
                    }
                    _ => {
                        out.insert(k, plain(val));
                    }
                }
            }
            if let Some(e) = string_constants(&out) {
                out.remove("oneOf");
                out.insert("type".into(), Value::String("string".into()));
                out.insert("enum".into(), e);
            }
            Value::Object(out)
        }
        Value::Array(a) => Value::Array(a.into_iter().map(plain).collect()),
        v => v,
    }
}

/// The values of a `oneOf` whose every branch is a string constant (a unit enum's variants
/// with their doc comments), as one `enum` list.
fn string_constants(m: &Map<String, Value>) -> Option<Value> {
    let branches = m.get("oneOf")?.as_array()?;
    let values: Option<Vec<Value>> = branches
        .iter()
        .map(|b| {
            let c = b.get("const")?;
            c.is_string().then(|| c.clone())
        })
        .collect();
    values.map(Value::Array)
}

/// Every packline schema by channel schema name, as the files hold them.
pub fn packline_schemas() -> Vec<(&'static str, String)> {
    let all = [
        (
            "packline.Decision",
            schema_of::<DecisionRecord>(
                "packline.Decision",
                "One placement decision of a packing line, with everything that explains it",
            ),
        ),
        (
            "packline.BinSummary",
            schema_of::<BinSummary>("packline.BinSummary", "A bin closed by a packing line"),
        ),
        (
            "packline.ModeChange",
            schema_of::<ModeChange>(
                "packline.ModeChange",
                "A line switched between the production policy and the MPC planner",
            ),
        ),
        (
            "packline.ShiftAlarm",
            schema_of::<ShiftAlarm>(
                "packline.ShiftAlarm",
                "A line's shift alarm raised or cleared: the parcels it decided lately were \
                 unusual for it (familiarity below the threshold for a run of decisions), or \
                 usual again",
            ),
        ),
        (
            "packline.Scan",
            schema_of::<ScanRecord<'static>>(
                "packline.Scan",
                "A parcel the line controller's scanner reported: it joined the line's queue",
            ),
        ),
    ];
    all.into_iter()
        .map(|(name, v)| {
            let mut text = serde_json::to_string_pretty(&v).expect("a schema serializes");
            text.push('\n');
            (name, text)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_ref_and_one_type(v: &Value, at: &str) {
        match v {
            Value::Object(m) => {
                assert!(!m.contains_key("$ref"), "{at}: a $ref");
                if let Some(t) = m.get("type") {
                    assert!(t.is_string(), "{at}: type {t}");
                    if t == "array" {
                        assert!(m.contains_key("items"), "{at}: an array without items");
                    }
                }
                for (k, x) in m {
                    no_ref_and_one_type(x, &format!("{at}.{k}"));
                }
            }
            Value::Array(a) => a.iter().for_each(|x| no_ref_and_one_type(x, at)),
            _ => {}
        }
    }

    #[test]
    fn the_schema_files_are_what_the_types_generate() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas");
        let write = std::env::var_os("PACKLINE_WRITE_SCHEMAS").is_some();
        for (name, text) in packline_schemas() {
            let v: Value = serde_json::from_str(&text).unwrap();
            no_ref_and_one_type(&v, name);
            let path = dir.join(format!("{name}.json"));
            if write {
                std::fs::write(&path, &text).unwrap();
            }
            let file = std::fs::read_to_string(&path).unwrap();
            assert!(
                file == text,
                "{} is not what the types generate: PACKLINE_WRITE_SCHEMAS=1 cargo test --lib \
                 the_schema_files_are_what_the_types_generate rewrites it",
                path.display()
            );
        }
    }

    #[test]
    fn the_plain_form_drops_null_and_format_and_makes_string_enums() {
        let v = serde_json::json!({
            "type": "object",
            "properties": {
                "w": {"type": ["number", "null"], "format": "float"},
                "mode": {"oneOf": [{"const": "PROD", "description": "p"}, {"const": "MPC"}]}
            },
            "$defs": {}
        });
        assert_eq!(
            plain(v),
            serde_json::json!({
                "type": "object",
                "properties": {
                    "w": {"type": "number"},
                    "mode": {"type": "string", "enum": ["PROD", "MPC"]}
                }
            })
        );
    }
}
