//! The adaptive controller's spread (the cases of tests/adaptive.rs: 8 corners of the ±30 % box and
//! 3 seeded draws), one plant seed, as JSON on stdout for the experiment tools
//! (`python -m clutchsim.experiments.spread`, `...experiments.ablation`):
//! `--example adaptive_cases [seed]` (default 11). `SET="name=value,..."` overrides flat
//! parameters of `Config::adaptive()` (see plant_sim::env_overrides).
//!
//! Per case and hold of the second sequence: steady-state error [m], switches/s over the last
//! 0.2 s and while holding (from settling, the move's closing switch excluded), settling time [s],
//! on target (< 0.2 mm and < 5 switches/s over the last 0.2 s, the switch criterion waived where the
//! plant cannot make the 16 mm hold's window: tests/adaptive.rs switch_window_unreachable) and on
//! target while holding (no waiver); per case the plant's valve-open bounds of the moves [s].
#[path = "../tests/plant_sim/mod.rs"]
mod plant_sim;
use clutch_control::Config;
use plant_sim::*;
use serde_json::json;

fn main() {
    let seed: u64 = std::env::args().nth(1).map_or(11, |s| s.parse().expect("seed: an integer"));
    let cfg = env_overrides(Config::adaptive());
    let mut cases = corners();
    cases.extend(random_scales(0x5eed_0008, 3));
    let mut rows = vec![];
    for sc in cases {
        let pp = plant_params(sc, seed);
        let h = holds(&run(&cfg, pp.clone(), 2), 1);
        // Hold 2 (16 mm): the switch criterion is waived where the plant cannot get from
        // 23.8 to 16.2 mm in 0.3 s with the exhaust open all the way (tests/adaptive.rs).
        let waive = valve_open_time(&pp, 23.8e-3, 16.2e-3).is_none_or(|t| t > 0.3);
        let holds: Vec<_> = h
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let waived = i == 2 && waive && m.sw_per_s >= 5.0;
                json!({
                    "value": m.value,
                    "ss_err": m.ss_err,
                    "settle": m.settle,
                    "sw_per_s": m.sw_per_s,
                    "sw_settled_per_s": m.sw_settled_per_s,
                    "on_target": m.ss_err < 0.2e-3 && (m.sw_per_s < 5.0 || waived),
                    "waived": waived,
                    "on_target_while_holding": m.ss_err < 0.2e-3 && m.sw_settled_per_s < 5.0,
                })
            })
            .collect();
        let bound = |a: f64, z: f64| valve_open_time(&pp, a, z);
        rows.push(json!({
            "scale": sc,
            "valve_open_bound": {"6->24": bound(6e-3, 24e-3), "24->16": bound(24e-3, 16e-3), "8->6": bound(8e-3, 6e-3)},
            "holds": holds,
        }));
    }
    let out = json!({"seed": seed, "set": std::env::var("SET").unwrap_or_default(), "cases": rows});
    println!("{}", serde_json::to_string_pretty(&out).expect("JSON"));
}
