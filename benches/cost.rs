//! The cost of what a master pays for, side by side in one run (`cargo xtask bench`):
//! - the plant's doStep (through the FMI layer) on the valve trace of the clutch sequence in
//!   closed loop with the controller, with the adaptive integrator and with the fixed-step RK4
//!   reference it replaced (20 us sub-steps), as mean and worst over the trace, and their ratios;
//! - the controller's doStep on the same trace's measurements;
//! - fmi2GetReal of one variable against fmi2GetReal of none (the layer's own cost per call).
//!
//! Method: each trace is replayed `REPS` times from the same start; every doStep is timed with
//! `Instant` around the call, and the per-step time is the minimum over the replays (a replay
//! is bit-identical, so the minimum drops what another process took, not work the step did).
//! Mean and worst are taken over those minima. Timings are indicative on a shared machine; the
//! ratios from one run are the figures to compare.

use clutch_fmu::fmi2::*;
use clutch_fmu::generated::{actuator, controller};
use clutch_fmu::layer;
use clutch_fmu::models::{actuator::Actuator, controller::Controller};
use clutch_fmu::vars::Var;
#[path = "../tests/support/layer_host.rs"]
mod layer_host;
use clutch_plant::sequence::reference;
use clutch_plant::{Init, Params, Plant};
use std::hint::black_box;
use std::time::Instant;

const REPS: usize = 7;
const H: f64 = 1e-3;
const STEPS: usize = 3000;

/// The closed loop of the two FMUs over the clutch sequence: each sample's controller inputs
/// (x1*, position, pressure) and valve commands.
fn record() -> Vec<([f64; 3], [fmi2Boolean; 2])> {
    let c_in = [controller::Real::position_ref, controller::Real::position, controller::Real::pressure].map(|v| v.meta().vr);
    let c_valves = [controller::Boolean::valve_supply, controller::Boolean::valve_exhaust].map(|v| v.meta().vr);
    let a_valves = [actuator::Boolean::valve_supply, actuator::Boolean::valve_exhaust].map(|v| v.meta().vr);
    let a_out = [actuator::Real::position, actuator::Real::pressure].map(|v| v.meta().vr);
    let mut trace = Vec::with_capacity(STEPS);
    unsafe {
        let ctrl = layer_host::initialised::<Controller>(controller::GUID);
        let act = layer_host::initialised::<Actuator>(actuator::GUID);
        for k in 0..STEPS {
            let t = k as f64 * H;
            let mut y = [0.0; 2];
            layer::get_real::<Actuator>(act, a_out.as_ptr(), 2, y.as_mut_ptr());
            let inputs = [reference(t), y[0], y[1]];
            layer::set_real::<Controller>(ctrl, c_in.as_ptr(), 3, inputs.as_ptr());
            assert_eq!(layer::do_step::<Controller>(ctrl, t, H, 1), fmi2Status::OK);
            let mut valves = [0; 2];
            layer::get_boolean::<Controller>(ctrl, c_valves.as_ptr(), 2, valves.as_mut_ptr());
            layer::set_boolean::<Actuator>(act, a_valves.as_ptr(), 2, valves.as_ptr());
            assert_eq!(layer::do_step::<Actuator>(act, t, H, 1), fmi2Status::OK);
            trace.push((inputs, valves));
        }
        layer::free_instance::<Controller>(ctrl);
        layer::free_instance::<Actuator>(act);
    }
    trace
}

/// Per-step minimum over the replays of `step(k)` timed around the call, after `setup`.
fn per_step_min<S>(mut setup: impl FnMut() -> S, mut step: impl FnMut(&mut S, usize)) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; STEPS];
    for _ in 0..REPS {
        let mut s = setup();
        for (k, b) in best.iter_mut().enumerate() {
            let t0 = Instant::now();
            step(&mut s, k);
            *b = b.min(t0.elapsed().as_secs_f64());
        }
    }
    best
}

fn mean_worst(v: &[f64]) -> (f64, f64) {
    (v.iter().sum::<f64>() / v.len() as f64, v.iter().copied().fold(0.0, f64::max))
}

fn main() {
    let trace = record();
    let switches = trace.windows(2).filter(|w| w[0].1 != w[1].1).count();
    let a_valves = [actuator::Boolean::valve_supply, actuator::Boolean::valve_exhaust].map(|v| v.meta().vr);
    let c_in = [controller::Real::position_ref, controller::Real::position, controller::Real::pressure].map(|v| v.meta().vr);

    // The plant FMU's doStep, valves set before each step as a master does.
    let fmu_plant = per_step_min(
        || unsafe { layer_host::initialised::<Actuator>(actuator::GUID) },
        |&mut act, k| unsafe {
            layer::set_boolean::<Actuator>(act, a_valves.as_ptr(), 2, trace[k].1.as_ptr());
            black_box(layer::do_step::<Actuator>(act, k as f64 * H, H, 1));
        },
    );
    // The plant crate alone, adaptive and fixed-step RK4 on the same trace (no FMI layer), so the
    // integrators compare on equal terms.
    let start = || Plant::new(Params::default(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    let adaptive = per_step_min(start, |pl, k| {
        pl.set_valves(trace[k].1[0] != 0, trace[k].1[1] != 0);
        black_box(pl.advance(H)).unwrap();
    });
    let rk4 = per_step_min(start, |pl, k| {
        pl.set_valves(trace[k].1[0] != 0, trace[k].1[1] != 0);
        black_box(pl.advance_reference_rk4(H, 2e-5)).unwrap();
    });
    // The controller FMU's doStep on the recorded measurements.
    let fmu_ctrl = per_step_min(
        || unsafe { layer_host::initialised::<Controller>(controller::GUID) },
        |&mut ctrl, k| unsafe {
            layer::set_real::<Controller>(ctrl, c_in.as_ptr(), 3, trace[k].0.as_ptr());
            black_box(layer::do_step::<Controller>(ctrl, k as f64 * H, H, 1));
        },
    );
    // fmi2GetReal of one output and of none, on the plant FMU after the trace.
    let (get_one, get_none) = unsafe {
        let act = layer_host::initialised::<Actuator>(actuator::GUID);
        let pos = actuator::Real::position.meta().vr;
        let time = |n: usize| {
            let mut best = f64::INFINITY;
            for _ in 0..REPS {
                let mut v = 0.0;
                let t0 = Instant::now();
                for _ in 0..100_000 {
                    black_box(layer::get_real::<Actuator>(black_box(act), &pos, black_box(n), &mut v));
                }
                best = best.min(t0.elapsed().as_secs_f64() / 100_000.0);
            }
            best
        };
        let r = (time(1), time(0));
        layer::free_instance::<Actuator>(act);
        r
    };

    let us = 1e6;
    let (am, aw) = mean_worst(&adaptive);
    let (rm, rw) = mean_worst(&rk4);
    let (fm, fw) = mean_worst(&fmu_plant);
    let (cm, cw) = mean_worst(&fmu_ctrl);
    println!("clutch sequence in closed loop, {STEPS} doSteps of 1 ms, {switches} valve changes; per-step minimum of {REPS} replays");
    println!("{:<44} {:>10} {:>10}", "", "mean [us]", "worst [us]");
    println!("{:<44} {:>10.3} {:>10.3}", "plant, adaptive Dormand-Prince 5(4)", am * us, aw * us);
    println!("{:<44} {:>10.3} {:>10.3}", "plant, fixed-step RK4 at 20 us (reference)", rm * us, rw * us);
    println!("{:<44} {:>10.3} {:>10.3}", "plant FMU fmi2DoStep (adaptive, with layer)", fm * us, fw * us);
    println!("{:<44} {:>10.3} {:>10.3}", "controller FMU fmi2DoStep", cm * us, cw * us);
    println!("{:<44} {:>10.4}", "fmi2GetReal, 1 variable", get_one * us);
    println!("{:<44} {:>10.4}", "fmi2GetReal, 0 variables (the layer alone)", get_none * us);
    println!("ratios: RK4 / adaptive mean {:.1}x, worst {:.2}x; plant FMU / controller FMU mean {:.1}x; GetReal 1 / 0 variables {:.2}x",
        rm / am, rw / aw, fm / cm, get_one / get_none);
}
