//! Attribution of load-estimate updates (debugging the learning): which learning path wrote the
//! knots. `--example adaptive_attrib -- KL LL ML seed [t_end]`. Each sample whose step changed
//! the knots is classified (rest: the rest detector accepted it; stop: upper-stop bound;
//! moving: steady-motion learning) and the sample's force error against the true load at the
//! measured position is recorded; at t_end the per-knot error and the signed knot change per
//! source are printed. Env ATTRIB_EVENTS=N prints events with |sample error| > N newtons.
#[path = "../tests/plant_sim/mod.rs"]
mod plant_sim;
use clutch_control::load::estimator::KNOTS;
use clutch_control::{Config, Controller, LoadEstimate, Measurement};
use clutch_plant::{Init, Plant};
use plant_sim::*;

fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    let sc = [a[0], a[1], a[2]];
    let seed = a.get(3).map_or(11, |&s| s as u64);
    let t_end = a.get(4).copied().unwrap_or(SEQ);
    let ev_thr: f64 = std::env::var("ATTRIB_EVENTS").ok().and_then(|s| s.parse().ok()).unwrap_or(f64::INFINITY);
    let pp = plant_params(sc, seed);
    let cfg = env_overrides(Config::adaptive());
    let cp = cfg.params;
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut plant = Plant::new(pp.clone(), Init::AtRest { x1: 6e-3 }, 0.0).unwrap();
    // [source][knot]: signed change, |change|; sources rest, moving, stop.
    let mut dsum = [[0.0f64; KNOTS]; 3];
    let mut dabs = [[0.0f64; KNOTS]; 3];
    let mut nev = [0usize; 3];
    let mut errs: [Vec<f64>; 3] = [vec![], vec![], vec![]];
    let names = ["rest", "moving", "stop"];
    for k in 0..((t_end / TS).round() as usize) {
        let t = k as f64 * TS;
        let m = Measurement { position: plant.measured_position(), pressure: plant.measured_pressure(), age: 0 };
        let before = ctl.load_estimate().c;
        let o = ctl.step(m, reference(t));
        let st = ctl.state();
        let after = ctl.load_estimate().c;
        if before != after {
            let src = if st.load.rest.n > 0 { 0 } else if m.position > cp.stroke - cfg.adaptive.cfg.load.adapt_margin { 2 } else { 1 };
            let force = match src {
                0 => {
                    let x3 = if st.air.n > 0 { st.air.mean } else { m.pressure * (cp.A * m.position + cp.V0) };
                    cp.A * (x3 / (cp.A * m.position + cp.V0) - cp.P0)
                }
                _ => cp.A * (m.pressure - cp.P0) - cp.D * o.velocity_est,
            };
            let err = force - clutch_plant::fl(&pp, m.position);
            nev[src] += 1;
            errs[src].push(err);
            for i in 0..KNOTS {
                dsum[src][i] += after[i] - before[i];
                dabs[src][i] += (after[i] - before[i]).abs();
            }
            if err.abs() > ev_thr {
                println!("{t:.3} {:6} x {:6.3} (true {:6.3}) v_true {:7.2} v_est {:7.2} mm/s err {:+7.0} N rest_n {} still {} held {} valve {:?}",
                    names[src], m.position * 1e3, plant.x1() * 1e3, plant.x2() * 1e3, o.velocity_est * 1e3, err, st.load.rest.n, st.load.rest.still, st.driver.held, o.valve);
            }
        }
        if std::env::var("ATTRIB_KNOTS").is_ok() && k % 50 == 0 {
            let cells: Vec<String> = (0..KNOTS).map(|i| {
                let x = i as f64 * LoadEstimate::spacing(&cp);
                format!("{:+5.0}", ctl.load_estimate().fl(&cp, x) - clutch_plant::fl(&pp, x))
            }).collect();
            println!("{t:.2} x {:6.2} ref {:5.2} | {}", plant.x1() * 1e3, reference(t) * 1e3, cells.join(" "));
        }
        plant.set_valves(o.valve.supply_open(), o.valve.exhaust_open());
        plant.advance(TS).unwrap();
    }
    let fine: Vec<String> = (0..=50).map(|i| {
        let x = i as f64 * 0.5e-3;
        format!("{:.1}:{:+.0}", x * 1e3, ctl.load_estimate().fl(&cp, x) - clutch_plant::fl(&pp, x))
    }).collect();
    println!("fine est-true: {}", fine.join(" "));
    for s in 0..3 {
        let e = &errs[s];
        let mean = e.iter().sum::<f64>() / e.len().max(1) as f64;
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt();
        let mx = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        println!("{:6}: {:5} updates, sample error vs true fl: mean {:+6.0} rms {:6.0} max {:6.0} N", names[s], nev[s], mean, rms, mx);
    }
    println!(" knot mm | est-true | nominal-true | signed change rest / moving / stop | |change| rest / moving / stop");
    for i in 0..KNOTS {
        let x = i as f64 * LoadEstimate::spacing(&cp);
        let est = ctl.load_estimate().fl(&cp, x) - clutch_plant::fl(&pp, x);
        let nom = clutch_control::LoadEstimate::<f64>::default().fl(&cp, x) - clutch_plant::fl(&pp, x);
        println!("{:6.1} | {:+6.0} | {:+6.0} | {:+6.0} {:+6.0} {:+6.0} | {:6.0} {:6.0} {:6.0}", x * 1e3, est, nom,
            dsum[0][i], dsum[1][i], dsum[2][i], dabs[0][i], dabs[1][i], dabs[2][i]);
    }
}

