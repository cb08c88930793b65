use clutch_plant::sequence::{reference, reference_with_stops};
use clutch_plant::*;
fn main() {
    let rk4 = std::env::args().nth(1).as_deref() == Some("rk4");
    let mut h: u64 = 0xcbf29ce484222325;
    let mut mix = |v: u64| { for b in v.to_le_bytes() { h ^= b as u64; h = h.wrapping_mul(0x100000001b3); } };
    let cases = [
        Params::default(),
        Params::ideal(),
        Params { valve_open_time: 1.5e-3, valve_close_time: 0.7e-3, coulomb_friction: 40.0, static_friction: 60.0, position_noise: 1e-5, pressure_noise: 100.0, seed: 3, ..Params::default() },
    ];
    for p in cases.iter() {
        for rf in [reference as fn(f64) -> f64, reference_with_stops] {
            let adv = |pl: &mut Plant, dt: f64| if rk4 { pl.advance_reference_rk4(dt, 2e-5) } else { pl.advance(dt) };
            // record (bang-bang as sequence::record_bang_bang)
            let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.006 }, 0.0).unwrap();
            let mut pat = vec![];
            for _ in 0..3000 {
                let e = rf(pl.time()) - pl.measured_position();
                let cmd = if e > 1e-4 { (true, false) } else if e < -1e-4 { (false, true) } else { (false, false) };
                pat.push(cmd);
                pl.set_valves(cmd.0, cmd.1);
                adv(&mut pl, 1e-3).unwrap();
            }
            let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.006 }, 0.0).unwrap();
            for &(s, e) in &pat {
                pl.set_valves(s, e);
                adv(&mut pl, 1e-3).unwrap();
                for v in [pl.x1(), pl.x2(), pl.x3(), pl.total_mass_in(), pl.measured_position(), pl.measured_pressure(), pl.mass_flow()] { mix(v.to_bits()); }
            }
        }
    }
    println!("probe hash {h:016x}");
}
