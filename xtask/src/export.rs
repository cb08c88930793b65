//! `cargo xtask export`: the presets and the scenarios, defined once in Rust, as JSON next to the
//! FMUs for the Python tools (python/clutchsim) and for a user's own master.
//!
//! - `presets.json`: per preset of [`Config::PRESETS`], in that order, the ClutchController
//!   parameters (by FMU name) whose values differ from the FMU's start values (which are
//!   `Config::default()`, a unit test of the binding checks).
//! - `scenarios.json`: per scenario of [`clutch_plant::sequence::SCENARIOS`], its pieces
//!   (until [s], x0 [m], rate [m/s]: x1* = x0 + (t − start)·rate from the previous piece's end).

use clutch_control::Config;
use clutch_fmu::generated::controller;
use clutch_fmu::vars::{Causality, Var};
use serde_json::{json, Map, Value};
use std::path::Path;

/// Is `name` a parameter of the ClutchController FMU?
fn is_fmu_parameter(name: &str) -> bool {
    fn any<V: Var>(name: &str) -> bool {
        V::ALL.iter().any(|v| v.meta().causality == Causality::Parameter && v.meta().name == name)
    }
    any::<controller::Real>(name) || any::<controller::Boolean>(name) || any::<controller::Integer>(name)
}

/// The FMU parameters in which `cfg` differs from `Config::default()`, by name.
pub fn preset_parameters(name: &str, cfg: &Config) -> Result<Map<String, Value>, String> {
    let base = Config::default();
    let mut out = Map::new();
    let mut put = |p: &str, v: Value| -> Result<(), String> {
        if !is_fmu_parameter(p) {
            return Err(format!("preset {name} sets {p}, which is no parameter of the ClutchController FMU"));
        }
        out.insert(p.to_string(), v);
        Ok(())
    };
    if cfg.law != base.law {
        put("law", json!(cfg.law as i32))?;
    }
    if cfg.deactivation.mode != base.deactivation.mode {
        put("deactivation", json!(cfg.deactivation.mode as i32))?;
    }
    for &p in Config::REAL_PARAMETERS {
        if cfg.real(p).map(f64::to_bits) != base.real(p).map(f64::to_bits) {
            put(p, json!(cfg.real(p)))?;
        }
    }
    for &p in Config::BOOLEAN_PARAMETERS {
        if cfg.boolean(p) != base.boolean(p) {
            put(p, json!(cfg.boolean(p)))?;
        }
    }
    for &p in Config::COUNT_PARAMETERS {
        if cfg.count(p) != base.count(p) {
            put(p, json!(cfg.count(p)))?;
        }
    }
    Ok(out)
}

pub fn presets() -> Result<Value, String> {
    let mut out = Map::new();
    for (name, make) in Config::PRESETS {
        let cfg = make();
        // A preset the FMU cannot reproduce from its parameters would be a silent lie.
        if cfg.validate().is_err() {
            return Err(format!("preset {name} is not a valid configuration"));
        }
        out.insert(name.to_string(), Value::Object(preset_parameters(name, &cfg)?));
    }
    Ok(Value::Object(out))
}

pub fn scenarios() -> Value {
    let mut out = Map::new();
    for s in clutch_plant::sequence::SCENARIOS {
        let pieces: Vec<Value> = s.pieces.iter().map(|p| json!({"until": p.until, "x0": p.x0, "rate": p.rate})).collect();
        out.insert(s.name.to_string(), json!({"description": s.description, "duration": s.duration(), "pieces": pieces}));
    }
    Value::Object(out)
}

/// Writes presets.json and scenarios.json into `dir`.
pub fn export(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for (file, value) in [("presets.json", presets()?), ("scenarios.json", scenarios())] {
        let path = dir.join(file);
        let text = serde_json::to_string_pretty(&value).map_err(|e| e.to_string())? + "\n";
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each exported preset, set on the FMU's defaults, gives the preset's configuration back.
    #[test]
    fn presets_round_trip_through_their_parameters() {
        for (name, make) in Config::PRESETS {
            let mut cfg = Config::default();
            for (p, v) in preset_parameters(name, &make()).unwrap() {
                match p.as_str() {
                    "law" => cfg.law = clutch_control::Law::from_i32(v.as_i64().unwrap() as i32).unwrap(),
                    "deactivation" => {
                        cfg.deactivation.mode = clutch_control::DeactivationMode::from_i32(v.as_i64().unwrap() as i32).unwrap()
                    }
                    _ => {
                        if let Some(f) = cfg.real_mut(&p) {
                            *f = v.as_f64().unwrap();
                        } else if let Some(f) = cfg.bool_mut(&p) {
                            *f = v.as_bool().unwrap();
                        } else {
                            *cfg.count_mut(&p).unwrap() = v.as_u64().unwrap() as u32;
                        }
                    }
                }
            }
            assert_eq!(cfg, make(), "{name}");
        }
        assert_eq!(preset_parameters("adaptive", &Config::adaptive()).unwrap(), json!({"adaptive": true}).as_object().cloned().unwrap());
    }

    #[test]
    fn scenarios_keep_every_piece() {
        let v = scenarios();
        let seq = &v["clutch_sequence"];
        assert_eq!(seq["duration"], json!(3.0));
        assert_eq!(seq["pieces"].as_array().unwrap().len(), clutch_plant::sequence::CLUTCH_SEQUENCE.pieces.len());
        assert_eq!(seq["pieces"][3], json!({"until": 2.3, "x0": 0.016, "rate": -0.008}));
    }
}
