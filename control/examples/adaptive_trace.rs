//! Debug trace of one adaptive run: `--example adaptive_trace -- KL LL ML [t0 t1 every seed]`.
#[path = "../tests/plant_sim/mod.rs"]
mod plant_sim;
use clutch_control::{Config, Controller, Measurement};
use clutch_plant::{Init, Plant};
use plant_sim::*;

fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    let sc = [a[0], a[1], a[2]];
    let (t0, t1, every) = (a.get(3).copied().unwrap_or(0.0), a.get(4).copied().unwrap_or(6.0), a.get(5).copied().unwrap_or(10.0) as usize);
    let pp = plant_params(sc, a.get(6).map_or(7, |&s| s as u64));
    let cfg = env_overrides(Config::adaptive());
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut plant = Plant::new(pp.clone(), Init::AtRest { x1: 6e-3 }, 0.0).unwrap();
    for k in 0..((t1 / TS) as usize) {
        let t = k as f64 * TS;
        let m = Measurement { position: plant.measured_position(), pressure: plant.measured_pressure(), age: 0 };
        let r = reference(t);
        let o = ctl.step(m, r);
        if t >= t0 && k % every == 0 {
            let st = ctl.state();
            let cp = cfg.params;
            let x3a = if st.air.n > 0 { st.air.mean } else { o.x3_est };
            let x3s = clutch_control::model::x3_star_fl(&cp, r, o.fl_ref);
            let k = (o.fl_ref + cp.A * cp.P0) + clutch_control::model::volume(&cp, r) / cp.A * clutch_control::model::fl_prime(&cp, r);
            let xp = r + (x3a - x3s) / k;
            print!("xp {:6.3} ", xp * 1e3);
            println!("{t:.3} ref {:5.2} x {:6.3} v {:7.2}mm/s {:?} {:?} learn {} lay {} n {} fl_est {:7.1} fl_true {:7.1} sw {}",
                r * 1e3, plant.x1() * 1e3, o.velocity_est * 1e3, o.mode, o.valve, o.learning as u8, st.shaping.layer_off as u8, st.air.n,
                o.fl_ref, clutch_plant::fl(&pp, r), o.switch_count);
        }
        plant.set_valves(o.valve.supply_open(), o.valve.exhaust_open());
        plant.advance(TS).unwrap();
        // Load estimate against the true load at the knots, at the end of each sequence.
        if (k + 1) % ((SEQ / TS) as usize) == 0 {
            let cp = cfg.params;
            let cells: Vec<String> = (0..clutch_control::load::estimator::KNOTS).map(|i| {
                let x = i as f64 * clutch_control::LoadEstimate::spacing(&cp);
                format!("{:.1}:{:+.0}", x * 1e3, ctl.load_estimate().fl(&cp, x) - clutch_plant::fl(&pp, x))
            }).collect();
            println!("{:.1} s: fl_est - fl_true at the knots [mm:N] {}", (k + 1) as f64 * TS, cells.join(" "));
        }
    }
}

