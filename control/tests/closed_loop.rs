#![allow(clippy::field_reassign_with_default, clippy::type_complexity, clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
//! Closed loop: eq. 2 with RK4 at 50 µs, ZOH at Ts, 1 ms valve dead time; the
//! controller sees only sampled position and pressure (its filter estimates velocity).

mod sim;
use clutch_control::{Config, DeactivationMode, Law, Mode};

fn check(law: Law, deact: DeactivationMode, x_ref: f64) -> sim::Summary {
    let mut cfg = Config::default();
    cfg.law = law;
    cfg.deactivation.mode = deact;
    let run = sim::simulate(&cfg, 0.010, x_ref, 1.0, 1);
    assert!(run.out.iter().all(|o| o.fault.is_none()), "fault in a noise-free run");
    let s = sim::summarize(&run, x_ref, 0.5);
    println!(
        "{law:?} {deact:?} 10 -> {:.0} mm: reach {:?} s, steady |e| {:.3} mm, switches total {} / last 0.5 s {}, local samples {}",
        x_ref * 1e3,
        s.t_reach,
        s.steady_err * 1e3,
        s.total_switches,
        s.hold_switches,
        s.local_samples
    );
    let t = s.t_reach.expect("never within 0.2 mm");
    assert!(t < 0.3, "reach time {t}");
    assert!(s.steady_err < 0.2e-3, "steady error {}", s.steady_err);
    s
}

#[test]
fn steps_with_hysteresis_deactivation() {
    for law in [Law::Local, Law::Global, Law::Combined] {
        for x_ref in [0.013, 0.007] {
            let s = check(law, DeactivationMode::PositionHysteresis, x_ref);
            // Holds do not chatter.
            assert!(s.hold_switches <= 2, "hold switches {}", s.hold_switches);
            if law == Law::Combined {
                assert!(s.local_samples > 0, "combined law never used w1");
            }
        }
    }
}

#[test]
fn steps_with_position_deactivation() {
    for law in [Law::Local, Law::Global, Law::Combined] {
        for x_ref in [0.013, 0.007] {
            check(law, DeactivationMode::Position, x_ref);
        }
    }
}

#[test]
fn large_steps_combined() {
    // Full-stroke moves are limited by the valve flow (about 0.39 s for the stroke).
    let cfg = Config::default();
    for (x0, xr) in [(0.002, 0.022), (0.022, 0.003)] {
        let run = sim::simulate(&cfg, x0, xr, 1.5, 1);
        let s = sim::summarize(&run, xr, 0.5);
        println!("combined {x0} -> {xr}: reach {:?} steady {:.3} mm switches {}", s.t_reach, s.steady_err * 1e3, s.total_switches);
        assert!(s.t_reach.is_some() && s.steady_err < 0.2e-3);
        assert!(run.out.iter().any(|o| o.mode == Mode::Global));
    }
}

#[test]
fn rest_at_set_point_stays_quiet() {
    // Starting at rest on the set point: no valve activity, no fault (stuck detector must
    // not false-trigger with bit-identical noise-free measurements).
    let cfg = Config::default();
    let run = sim::simulate(&cfg, 0.012, 0.012, 2.0, 1);
    assert!(run.out.iter().all(|o| o.fault.is_none() && o.switch_count == 0));
}
