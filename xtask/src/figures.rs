//! Measured figures as data, for docs/results.md (`cargo xtask report`): the Rust side of
//! python/clutchsim/figures.py, in the same line format. When `CLUTCH_FIGURES` names a file, each
//! record is appended to it as one JSON line; otherwise nothing is written.

use serde_json::{Map, Value};
use std::io::Write;

pub const ENV: &str = "CLUTCH_FIGURES";

/// Appends `{"name": name, ..values}`; `values` must be a JSON object.
pub fn record(name: &str, values: Value) -> Result<(), String> {
    match std::env::var(ENV) {
        Ok(path) => record_to(&path, name, values),
        Err(_) => Ok(()),
    }
}

/// The records' file, taken out of the environment: the commands started from now on record
/// nothing, and only what the caller records with [`record_to`] goes there.
pub fn take_sink() -> Option<String> {
    let path = std::env::var(ENV).ok();
    std::env::remove_var(ENV);
    path
}

pub fn record_to(path: &str, name: &str, values: Value) -> Result<(), String> {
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
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| format!("{ENV}={path}: {e}"))
}
