//! Throughput of the plant: a 3 s clutch sequence at 1 ms communication steps, valves replayed
//! from a pattern recorded once (bang-bang position loop around `sequence::reference`).
//! Prints simulated seconds per wall-clock second. Run: `cargo bench -p clutch-plant`.

use clutch_plant::sequence::{record_bang_bang, reference, reference_with_stops, replay};
use clutch_plant::{FlowModel, Init, Params, Plant};
use std::time::Instant;

fn main() {
    let dt = 1e-3;
    let duration = 3.0;
    for (name, reference_fn) in [("clutch sequence", reference as fn(f64) -> f64), ("with end stops", reference_with_stops)] {
        for model in [FlowModel::Orifice, FlowModel::Ideal] {
            // None: the adaptive integrator; Some(substep): the fixed-step RK4 reference.
            for substep in [None, Some(2e-5)] {
                let p = Params { flow_model: model, ..Params::default() };
                let pattern = match record_bang_bang(&p, 0.006, dt, duration, 1e-4, reference_fn) {
                    Ok(pat) => pat,
                    Err(e) => {
                        eprintln!("recording failed: {e}");
                        return;
                    }
                };
                let switches = pattern.windows(2).filter(|w| w[0] != w[1]).count();
                let reps = 10;
                let mut checksum = 0.0;
                let start = Instant::now();
                for _ in 0..reps {
                    let mut plant = match Plant::new(p.clone(), Init::AtRest { x1: 0.006 }, 0.0) {
                        Ok(pl) => pl,
                        Err(e) => {
                            eprintln!("{e}");
                            return;
                        }
                    };
                    let replayed = match substep {
                        None => replay(&mut plant, &pattern, dt, |_| {}),
                        Some(s) => pattern.iter().try_for_each(|&(a, b)| {
                            plant.set_valves(a, b);
                            plant.advance_reference_rk4(dt, s)
                        }),
                    };
                    if let Err(e) = replayed {
                        eprintln!("{e}");
                        return;
                    }
                    checksum += plant.x1();
                }
                let wall = start.elapsed().as_secs_f64();
                let rate = reps as f64 * duration / wall;
                println!(
                    "{name:>16} {:<8} {:<14}: {:>7.1} simulated s per wall s ({:.2} ms per 3 s run, {switches} valve switches, x1_end {:.4} mm)",
                    format!("{model:?}"),
                    substep.map_or("adaptive".to_string(), |s| format!("RK4 {:.0} us", s * 1e6)),
                    rate,
                    wall / reps as f64 * 1e3,
                    checksum / reps as f64 * 1e3
                );
            }
        }
    }
}
