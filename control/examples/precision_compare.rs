//! The f32 controller (the firmware's arithmetic) against the f64 one on the
//! realistic plant, per hold of the second clutch sequence: steady-state error [mm],
//! settling time [ms] and switches/s, for the default (combined) and adaptive
//! configurations, nominal load and the 8 corners of the ±30 % box.
//! `cargo run -p clutch-control --release --example precision_compare`.
#[path = "../tests/plant_sim/mod.rs"]
mod plant_sim;
use clutch_control::Config;
use plant_sim::*;

fn cells(h: &[HoldMetric]) -> String {
    h.iter()
        .map(|m| format!("{:5.3}/{:>4}/{:3.0}", m.ss_err * 1e3, m.settle.map_or("-".into(), |s| format!("{:.0}", s * 1e3)), m.sw_per_s))
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() {
    let mut cases = vec![[1.0; 3]];
    cases.extend(corners());
    let mut worst = [0.0f64; 2];
    for (name, cfg) in [("combined", Config::default()), ("adaptive", Config::adaptive())] {
        for sc in &cases {
            let h64 = holds(&run_as::<f64>(&cfg, plant_params(*sc, 11), 2), 1);
            let h32 = holds(&run_as::<f32>(&cfg, plant_params(*sc, 11), 2), 1);
            println!("{name} [{:.1},{:.1},{:.1}]\n  f64 {}\n  f32 {}", sc[0], sc[1], sc[2], cells(&h64), cells(&h32));
            for (a, b) in h64.iter().zip(&h32) {
                worst[0] = worst[0].max((a.ss_err - b.ss_err).abs());
                if let (Some(x), Some(y)) = (a.settle, b.settle) {
                    worst[1] = worst[1].max((x - y).abs());
                }
            }
        }
    }
    println!("largest |f32 - f64|: ss error {:.3} mm, settling {:.0} ms", worst[0] * 1e3, worst[1] * 1e3);
}
