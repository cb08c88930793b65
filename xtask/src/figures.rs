//! Measured figures as data, for docs/results.md (`cargo xtask report`): the Rust side of
//! python/clutchsim/figures.py, in the same line format. When `CLUTCH_FIGURES` names a file, each
//! record is appended to it as one JSON line; otherwise nothing is written.

use serde_json::{Map, Value};
use std::io::Write;

pub const ENV: &str = "CLUTCH_FIGURES";

/// Appends `{"name": name, ..values}`; `values` must be a JSON object.
pub fn record(name: &str, values: Value) -> Result<(), String> {
    let Ok(path) = std::env::var(ENV) else { return Ok(()) };
    let mut line = Map::new();
    line.insert("name".into(), name.into());
    match values {
        Value::Object(m) => line.extend(m),
        other => return Err(format!("figure {name}: values must be an object, not {other}")),
    }
    let text = format!("{}\n", Value::Object(line));
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| format!("{ENV}={path}: {e}"))
}
