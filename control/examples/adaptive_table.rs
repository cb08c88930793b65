//! Comparison table: the paper's laws with each deactivation, the adaptive
//! controller and the PWM + PID baseline, on the realistic plant with sensor noise,
//! nominal and wrong clutch loads. Two clutch sequences: the first learns, the second
//! is evaluated. `cargo run -p clutch-control --release --example adaptive_table`
#[path = "../tests/plant_sim/mod.rs"]
mod plant_sim;

use clutch_control::{Config, DeactivationConfig, DeactivationMode, Law};
use plant_sim::*;

fn main() {
    let loads: Vec<(&str, [f64; 3])> = vec![
        ("nominal", [1.0, 1.0, 1.0]),
        ("Kl+30%", [1.3, 1.0, 1.0]),
        ("Kl-30%", [0.7, 1.0, 1.0]),
        ("all+30%", [1.3, 1.3, 1.3]),
        ("all-30%", [0.7, 0.7, 0.7]),
        ("+30,-30,+30", [1.3, 0.7, 1.3]),
        ("-30,+30,-30", [0.7, 1.3, 0.7]),
    ];
    let mut cfgs: Vec<(String, Config)> = vec![];
    for law in [Law::Global, Law::Local, Law::Combined] {
        for d in [DeactivationMode::Lyapunov, DeactivationMode::Position, DeactivationMode::PositionHysteresis] {
            cfgs.push((format!("{law:?}/{d:?}"), Config { law, deactivation: DeactivationConfig { mode: d, ..Default::default() }, ..Config::default() }));
        }
    }
    cfgs.push(("Adaptive (Combined/PosHyst)".into(), Config::adaptive()));
    // With a 30 ms reference preview: the controller also gets x1* 30 ms ahead (plant_sim::run).
    cfgs.push(("Adaptive + 30 ms preview".into(), Config::adaptive_preview()));
    cfgs.push(("PWM+PID".into(), Config::pwm_pid()));
    let only: Option<String> = std::env::args().nth(1);
    println!("hold values [mm]: 6(0-0.1) 24(0.1-0.8) 16(0.8-1.3) 8(2.3-2.5) 6(2.5-3); second sequence; columns per hold: ss err [mm] / settle [ms] / switches/s over the last 0.2 s / switches/s while holding (from arrival, the move's closing excluded)");
    println!("valve-open bound (plant, nominal): 6->24 {:?} s, 24->16 {:?} s, 8->6 {:?} s",
        valve_open_time(&plant_params([1.0; 3], 0), 6e-3, 24e-3),
        valve_open_time(&plant_params([1.0; 3], 0), 24e-3, 16e-3),
        valve_open_time(&plant_params([1.0; 3], 0), 8e-3, 6e-3));
    // Markdown summary per controller and load over the 24, 16, 8 and 6 mm holds: worst ss error,
    // worst settling time of the three moves against the plant's own bound (valve held open the
    // whole way), worst switch rate while holding, and how many of the four holds meet < 0.2 mm
    // and < 5 switches/s while holding.
    let mut summary: Vec<(String, Vec<String>)> = cfgs.iter().map(|(n, _)| (n.clone(), vec![])).collect();
    for (lname, sc) in &loads {
        let pp = plant_params(*sc, 7);
        // (hold index, physical bound of the move that starts it)
        let bounds = [(1, valve_open_time(&pp, 6e-3, 24e-3)), (2, valve_open_time(&pp, 24e-3, 16e-3)), (4, valve_open_time(&pp, 8e-3, 6e-3))];
        println!("\n== load {lname} (Kl, Ll, Ml scale {:?}); 24->16 valve-open bound {:?} s", sc, valve_open_time(&pp, 24e-3, 16e-3));
        for (ci, (name, cfg)) in cfgs.iter().enumerate() {
            if let Some(o) = &only { if !name.contains(o.as_str()) { continue; } }
            let tr = run(cfg, pp.clone(), 2);
            let h = holds(&tr, 1);
            let last4 = &h[1..];
            let we = last4.iter().map(|m| m.ss_err).fold(0.0, f64::max);
            let ws = last4.iter().map(|m| m.sw_settled_per_s).fold(0.0, f64::max);
            let ok = last4.iter().filter(|m| m.ss_err < 0.2e-3 && m.sw_settled_per_s < 5.0).count();
            let ratio = bounds.iter().try_fold(0.0f64, |acc, &(i, b)| Some(acc.max(h[i].settle? / b?)));
            let ratio = ratio.map_or("unsettled".into(), |r| format!("{r:.2}x"));
            summary[ci].1.push(format!("{:.2} mm, {ratio}, {:.0}/s, {ok}/4", we * 1e3, ws));
            let cells: Vec<String> = h.iter().map(|m| format!("{:6.3}/{:>4}/{:4.0}/{:4.0}", m.ss_err * 1e3,
                m.settle.map_or("  - ".into(), |s| format!("{:.0}", s * 1e3)), m.sw_per_s, m.sw_settled_per_s)).collect();
            println!("{:34} {}", name, cells.join(" | "));
        }
    }
    println!("\n| controller | {} |", loads.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(" | "));
    println!("|---|{}", "---|".repeat(loads.len()));
    for (name, cells) in summary.iter().filter(|(_, c)| !c.is_empty()) {
        println!("| {name} | {} |", cells.join(" | "));
    }
}
