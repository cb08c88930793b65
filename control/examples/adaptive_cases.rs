//! The adaptive controller's spread (the cases of tests/adaptive.rs: 8 corners of the ±30 % box and 3 seeded
//! draws, plant seed 11): per case and hold of the second sequence, ss error [mm] and
//! switches/s, with the holds meeting the target (* = miss, w = switch criterion waived: see
//! tests/adaptive.rs switch_window_unreachable). `--example adaptive_cases [seed]`.
#[path = "../tests/plant_sim/mod.rs"]
mod plant_sim;
use clutch_control::Config;
use plant_sim::*;

fn main() {
    let seed: u64 = std::env::args().nth(1).map_or(11, |s| s.parse().unwrap());
    let cfg = env_overrides(Config::adaptive());
    let mut cases = corners();
    cases.extend(random_scales(0x5eed_0008, 3));
    let (mut ok_all, mut n_all, mut worst_e, mut worst_sw) = (0, 0, 0.0f64, 0.0f64);
    let mut ok_settled = 0;
    for sc in cases {
        let h = holds(&run(&cfg, plant_params(sc, seed), 2), 1);
        let pp = plant_params(sc, seed);
        // Hold 2 (16 mm): the switch criterion is waived where the plant cannot get from
        // 23.8 to 16.2 mm in 0.3 s with the exhaust open all the way (tests/adaptive.rs).
        let waive = valve_open_time(&pp, 23.8e-3, 16.2e-3).is_none_or(|t| t > 0.3);
        let good = |i: usize, m: &HoldMetric| m.ss_err < 0.2e-3 && (m.sw_per_s < 5.0 || (i == 2 && waive));
        let ok = h.iter().enumerate().filter(|(i, m)| good(*i, m)).count();
        let cells: Vec<String> = h.iter().enumerate().map(|(i, m)| format!("{:6.3}/{:3.0}{}", m.ss_err * 1e3, m.sw_per_s,
            if good(i, m) { if i == 2 && waive && m.sw_per_s >= 5.0 { "w" } else { " " } } else { "*" })).collect();
        let we = h.iter().map(|m| m.ss_err).fold(0.0, f64::max);
        let ws = h.iter().map(|m| m.sw_per_s).fold(0.0, f64::max);
        let b = |a: f64, z: f64| valve_open_time(&pp, a, z).map_or("-".into(), |t| format!("{:.0}", t * 1e3));
        println!("  valve-open bound [ms]: 6->24 {} (0.5 s to the window), 24->16 {} (0.3 s), 8->6 {} (0.3 s)",
            b(6e-3, 24e-3), b(24e-3, 16e-3), b(8e-3, 6e-3));
        println!("[{:.3},{:.3},{:.3}] {}/5  worst {:.3} mm {:3.0}/s | {}", sc[0], sc[1], sc[2], ok, we * 1e3, ws, cells.join(" "));
        // Alternative "while holding" (HoldMetric::sw_settled_per_s, no waiver): reported only.
        let alt: Vec<String> = h.iter().map(|m| format!("{:.0}{}", m.sw_settled_per_s,
            if m.ss_err < 0.2e-3 && m.sw_settled_per_s < 5.0 { "" } else { "*" })).collect();
        ok_settled += h.iter().filter(|m| m.ss_err < 0.2e-3 && m.sw_settled_per_s < 5.0).count();
        println!("    from settling, move's closing switch excluded [1/s]: {}", alt.join(" "));
        ok_all += ok; n_all += 5; worst_e = worst_e.max(we); worst_sw = worst_sw.max(ws);
    }
    println!("alternative reading (switches from settling, move's closing excluded, no waiver): {ok_settled}/{n_all}");
    println!("total {ok_all}/{n_all}, worst {:.3} mm, {:.0}/s", worst_e * 1e3, worst_sw);
}

