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
            for substep in [2e-5, 1e-5] {
                let p = Params { flow_model: model, substep, ..Params::default() };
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
                    if let Err(e) = replay(&mut plant, &pattern, dt, |_| {}) {
                        eprintln!("{e}");
                        return;
                    }
                    checksum += plant.x1();
                }
                let wall = start.elapsed().as_secs_f64();
                let rate = reps as f64 * duration / wall;
                println!(
                    "{name:>16} {:<8} substep {:>3.0} us: {:>7.1} simulated s per wall s ({:.2} ms per 3 s run, {switches} valve switches, x1_end {:.4} mm)",
                    format!("{model:?}"),
                    substep * 1e6,
                    rate,
                    wall / reps as f64 * 1e3,
                    checksum / reps as f64 * 1e3
                );
            }
        }
    }
}
