//! Behavioural tests of the clutch plant.

use clutch_plant::sequence::{record_bang_bang, reference_with_stops, replay, Pattern};
use clutch_plant::*;

fn rt0(p: &Params) -> f64 {
    p.R * p.T0
}

/// Deterministic pseudo-random valve pattern: holds of 1..=20 samples of a random valve pair.
fn random_pattern(seed: u64, n: usize) -> Pattern {
    let mut out = Vec::with_capacity(n);
    let mut i = 0u64;
    while out.len() < n {
        let r = splitmix64_at(seed, i);
        i += 1;
        let hold = 1 + (r % 20) as usize;
        let cmd = match (r >> 8) % 4 {
            0 => (true, false),
            1 => (false, true),
            2 => (false, false),
            _ => (true, true),
        };
        for _ in 0..hold {
            out.push(cmd);
        }
    }
    out.truncate(n);
    out
}

/// Pattern of a bang-bang loop chasing random targets in [-2, 27] mm (so both stops are pushed
/// into), with 15 % of the samples replaced by a random valve pair. Deterministic.
fn random_tracking_pattern(p: &Params, seed: u64, n: usize) -> Pattern {
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.012 }, 0.0).unwrap();
    let mut out = Vec::with_capacity(n);
    let mut target = 0.0;
    let mut next_change = 0usize;
    for k in 0..n {
        let r = splitmix64_at(seed, k as u64);
        if k == next_change {
            target = match (r >> 60) % 3 {
                0 => -0.002,
                1 => 0.027,
                _ => -0.002 + 0.029 * ((r >> 11) as f64 / 9_007_199_254_740_992.0),
            };
            next_change = k + 300 + (r % 600) as usize;
        }
        let e = target - pl.x1();
        let mut cmd = if e > 1e-4 { (true, false) } else if e < -1e-4 { (false, true) } else { (false, false) };
        if (r >> 40) % 100 < 15 {
            cmd = ((r >> 50) & 1 == 1, (r >> 51) & 1 == 1);
        }
        out.push(cmd);
        pl.set_valves(cmd.0, cmd.1);
        pl.advance(1e-3).unwrap();
    }
    out
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

// ------------------------------------------------------------------ rest equilibria

#[test]
fn rest_equilibria_do_not_move() {
    for model in [FlowModel::Ideal, FlowModel::Orifice] {
        let p = Params { flow_model: model, ..Params::default() };
        for &x1 in &[0.0, 0.001, 0.004, 0.0092, 0.015, 0.02, 0.025] {
            let mut pl = Plant::new(p.clone(), Init::AtRest { x1 }, 0.0).unwrap();
            // p·A = fl(x1) + P0·A
            let lhs = pl.pressure() * p.A;
            let rhs = fl(&p, x1) + p.P0 * p.A;
            assert!((lhs - rhs).abs() <= 1e-12 * rhs, "x1 {x1}: {lhs} vs {rhs}");
            let x3 = pl.x3();
            for _ in 0..1000 {
                pl.advance(1e-3).unwrap();
            }
            assert!((pl.time() - 1.0).abs() < 1e-12);
            assert!((pl.x1() - x1).abs() < 1e-12, "x1 moved: {} -> {}", x1, pl.x1());
            assert!(pl.x2().abs() < 1e-10);
            assert_eq!(pl.x3(), x3, "x3 must not change with both valves closed");
            assert_eq!(pl.mass_flow(), 0.0);
        }
    }
}

// ------------------------------------------------------------------ ideal filling

#[test]
fn ideal_filling_rate_and_time_to_stop() {
    let p = Params::ideal();
    let x_start = 0.002;
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: x_start }, 0.0).unwrap();
    let x3_0 = pl.x3();
    pl.set_valves(true, false);
    // x3' = R·T0·Umax exactly (eq. 2), whatever the piston does.
    for _ in 0..100 {
        pl.advance(1e-3).unwrap();
        let expect = x3_0 + rt0(&p) * p.Umax * pl.time();
        assert!((pl.x3() - expect).abs() <= 1e-12 * expect, "{} vs {}", pl.x3(), expect);
    }
    let mut t_hit = f64::NAN;
    for _ in 0..20000 {
        pl.advance(1e-4).unwrap();
        if pl.contact() == Contact::Upper {
            t_hit = pl.time();
            break;
        }
    }
    assert!(t_hit.is_finite(), "never reached the upper stop");
    // Quasi-static estimate: x3 must rise from x3*(start) to x3*(stroke) at R·T0·Umax.
    let t_qs = (x3_at_rest(&p, p.stroke) - x3_at_rest(&p, x_start)) / (rt0(&p) * p.Umax);
    // Dynamic lag: a damped mass following a slowly moving equilibrium lags by D/K in time
    // (steady ramp response of M x'' + D x' + K x = K x_qs(t)), with K the local stiffness
    // dF/dx = fl'(x) + A²·p/V (load + isothermal air spring) at the stroke end.
    let x = p.stroke;
    let pr = x3_at_rest(&p, x) / volume(&p, x); // pressure on arrival (quasi-static)
    let dfl = p.Kl * p.Ll * libm::exp(-p.Ll * x) - p.Ml;
    let k = dfl + p.A * p.A * pr / volume(&p, x);
    let lag = p.D / k;
    let t_est = t_qs + lag;
    println!("t_hit {t_hit:.5} t_qs {t_qs:.5} lag {lag:.5} estimate {t_est:.5}");
    // The lag estimate ignores the variation of K and of the ramp speed along the stroke; allow
    // 10 % of the lag (1.8 ms) plus the 0.1 ms detection grid (measured: 0.56 ms early).
    assert!((t_hit - t_est).abs() < 0.1 * lag + 1e-4, "t_hit {t_hit} estimate {t_est}");
}

// ------------------------------------------------------------------ mass conservation

/// Net mass flow into the chamber [kg/s], written here again from the orifice law (not the
/// plant's code path): supply from PS, exhaust to P0, each `capacity·(p_up/PS)·φ(p_down/p_up)`.
fn orifice_flow_here(p: &Params, pr: f64, us: f64, ue: f64) -> f64 {
    let one = |cap: f64, pres: f64| {
        if pres >= pr {
            cap * (pres / p.PS) * orifice_flow_factor(pr / pres)
        } else {
            -cap * (pr / p.PS) * orifice_flow_factor(pres / pr)
        }
    };
    us * one(p.supply_capacity, p.PS) + ue * one(p.exhaust_capacity, p.P0)
}

/// Mass balance against what the integrator did not compute: the valve flow, from the recorded
/// openings and pressures, integrated separately by the trapezoidal rule at 10 us. Every valve
/// event and ramp kink falls in the middle of a 10 us interval (commands at 5 us + k·10 us, dead
/// time 1.005 ms), where the trapezoid is exact for a jump. What remains is the trapezoid's own
/// error: measured 8.2e-6 of the mass moved at 10 us and 2.1e-6 at 5 us (it scales with h²), the
/// same with the plant's tolerance at 1e-12. And the exact invariant of shut valves: x3 does
/// not change by a bit.
#[test]
fn mass_balance_against_separately_integrated_flow() {
    let p = Params { valve_open_time: 2e-3, valve_close_time: 1e-3, valve_delay: 1.005e-3, ..Params::default() };
    let rt = rt0(&p);
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    let x3_0 = pl.x3();
    let pat = random_pattern(7, 3000);
    let h = 1e-5;
    pl.advance(0.5 * h).unwrap();
    let flow = |pl: &Plant| {
        let (us, ue) = pl.valve_openings();
        orifice_flow_here(&p, pl.pressure(), us, ue)
    };
    let (mut m, mut f_prev, mut through) = (0.0, flow(&pl), 0.0);
    let (mut worst, mut worst_rounding, mut shut_samples) = (0.0f64, 0.0f64, 0);
    for &(s, e) in &pat {
        pl.set_valves(s, e);
        let x3_start = pl.x3();
        let mut shut = true;
        for _ in 0..100 {
            pl.advance(h).unwrap();
            let f = flow(&pl);
            shut &= f == 0.0 && f_prev == 0.0 && pl.valve_openings() == (0.0, 0.0);
            m += 0.5 * h * (f + f_prev);
            through += 0.5 * h * (f.abs() + f_prev.abs());
            f_prev = f;
        }
        if shut {
            assert_eq!(pl.x3().to_bits(), x3_start.to_bits(), "x3 changed with both valves shut at t = {}", pl.time());
            shut_samples += 1;
        }
        let dm = (pl.x3() - x3_0) / rt;
        worst = worst.max((m - dm).abs() / through.max(1e-6));
        worst_rounding = worst_rounding.max((pl.total_mass_in() - dm).abs() / through.max(1e-6));
    }
    println!("mass balance: worst |separately integrated flow - dx3/(R T0)| = {worst:e} of the mass moved ({through:e} kg); the integrator's own mass integral {worst_rounding:e}; {shut_samples} ms with shut valves and x3 constant to the bit");
    assert!(shut_samples > 100, "the pattern must hold the valves shut for a while");
    assert!(worst < 2e-5, "{worst:e}");
    assert!(worst_rounding < 1e-12, "{worst_rounding:e}"); // measured 1.4e-13: the mass integral rides along to rounding
}

// ------------------------------------------------------------------ venting vs filling

#[test]
fn venting_slower_than_filling_and_flow_vanishes_at_ambient() {
    let p = Params::default();
    for &x1 in &[0.004, 0.01, 0.016, 0.022] {
        let mut fill = Plant::new(p.clone(), Init::AtRest { x1 }, 0.0).unwrap();
        fill.set_valves(true, false);
        fill.advance(p.valve_delay).unwrap();
        let mut vent = Plant::new(p.clone(), Init::AtRest { x1 }, 0.0).unwrap();
        vent.set_valves(false, true);
        vent.advance(p.valve_delay).unwrap();
        let (mf, mv) = (fill.mass_flow(), vent.mass_flow());
        println!("x1 {x1}: fill {:.3} Umax, vent {:.3} Umax", mf / p.Umax, mv / p.Umax);
        // Filling from PS is choked (p/PS < 0.528 in the whole rest range): exactly Umax.
        assert!((mf - p.Umax).abs() < 1e-15);
        assert!(mv < 0.0 && -mv < 0.45 * p.Umax);
    }
    // Full moves: 6 -> 20 mm with the supply versus 20 -> 6 mm with the exhaust.
    let time_to = |from: f64, to: f64, cmd: (bool, bool)| {
        let mut pl = Plant::new(p.clone(), Init::AtRest { x1: from }, 0.0).unwrap();
        pl.set_valves(cmd.0, cmd.1);
        for _ in 0..100_000 {
            pl.advance(1e-4).unwrap();
            if (to > from && pl.x1() >= to) || (to < from && pl.x1() <= to) {
                return pl.time();
            }
        }
        f64::INFINITY
    };
    let t_up = time_to(0.006, 0.020, (true, false));
    let t_down = time_to(0.020, 0.006, (false, true));
    println!("6->20 mm {t_up:.4} s, 20->6 mm {t_down:.4} s");
    assert!(t_down > 1.5 * t_up);
    // Venting to rest: p -> P0 from above, the flow goes to zero.
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.003 }, 0.0).unwrap();
    pl.set_valves(false, true);
    let mut last_flow = f64::NEG_INFINITY;
    let mut flow_at_1s = 0.0;
    for i in 0..3000 {
        pl.advance(1e-3).unwrap();
        assert!(pl.pressure() >= p.P0, "p below ambient: {}", pl.pressure());
        let m = pl.mass_flow();
        assert!(m <= 0.0);
        if i == 999 {
            flow_at_1s = m;
        }
        if i >= 1000 {
            assert!(m.abs() <= flow_at_1s.abs(), "venting flow must keep falling");
        }
        last_flow = m;
    }
    println!("after 3 s: p - P0 = {:e} Pa, flow {:e} kg/s", pl.pressure() - p.P0, last_flow);
    assert!(last_flow.abs() < 1e-10 * p.Umax);
    assert!(pl.pressure() - p.P0 < 1e-3);
}

// ------------------------------------------------------------------ end stops

#[test]
fn never_past_the_end_stops_random_pattern() {
    for (fm, fc, fs) in [(FlowModel::Orifice, 0.0, 0.0), (FlowModel::Orifice, 60.0, 90.0), (FlowModel::Ideal, 0.0, 0.0)] {
        let p = Params { flow_model: fm, coulomb_friction: fc, static_friction: fs, ..Params::default() };
        let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.012 }, 0.0).unwrap();
        let pat = random_tracking_pattern(&p, 11, 8000);
        let (mut lo, mut hi) = (0usize, 0usize);
        let (mut pmin, mut pmax) = (f64::INFINITY, 0.0f64);
        replay(&mut pl, &pat, 1e-3, |pl| {
            let x = pl.x1();
            assert!((0.0..=p.stroke).contains(&x), "x1 = {x} at t = {}", pl.time());
            if pl.contact() == Contact::Lower {
                lo += 1;
            }
            if pl.contact() == Contact::Upper {
                hi += 1;
            }
            pmin = pmin.min(pl.pressure());
            pmax = pmax.max(pl.pressure());
        })
        .unwrap();
        println!("{fm:?} fc {fc}: samples at lower {lo}, upper {hi}; p in [{pmin:.1}, {pmax:.1}]");
        assert!(hi > 0, "the pattern must push into the upper stop");
        if fm == FlowModel::Orifice {
            // Physical range from the flow law alone (no clipping anywhere).
            assert!(pmin >= p.P0 && pmax <= p.PS, "p in [{pmin}, {pmax}]");
        } else {
            assert!(lo > 0, "ideal venting must push into the lower stop");
        }
    }
}

#[test]
fn leaves_upper_stop_when_net_force_reverses() {
    let p = Params::default();
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.02 }, 0.0).unwrap();
    pl.set_valves(true, false);
    for _ in 0..600 {
        pl.advance(1e-3).unwrap();
    }
    assert_eq!(pl.contact(), Contact::Upper);
    assert_eq!(pl.x1(), p.stroke);
    let t_cmd = pl.time();
    pl.set_valves(false, true);
    // the supply stays open during the dead time
    pl.advance(p.valve_delay).unwrap();
    let p_start = pl.pressure();
    // Release pressure: A·(p − P0) = fl(stroke).
    let p_rel = p.P0 + fl(&p, p.stroke) / p.A;
    let dt = 1e-5;
    let mut t_leave = f64::NAN;
    let mut p_leave = f64::NAN;
    for _ in 0..200_000 {
        let p_before = pl.pressure();
        pl.advance(dt).unwrap();
        if pl.contact() != Contact::Upper {
            t_leave = pl.time();
            // the release happened within the last dt, between p_before and p
            assert!(p_before >= p_rel && pl.pressure() <= p_rel + 1e-9 * p_rel, "{p_before} {p_rel} {}", pl.pressure());
            p_leave = pl.pressure();
            break;
        }
        assert_eq!(pl.x1(), p.stroke, "held piston must not move");
    }
    assert!(t_leave.is_finite());
    // Independent check of the time: held at the stop, V is constant and
    // dp/dt = −R·T0/V · exhaust_capacity·(p/PS)·φ(P0/p); integrate from p_start to p_rel.
    let v = volume(&p, p.stroke);
    let f = |pp: f64| -rt0(&p) / v * p.exhaust_capacity * (pp / p.PS) * orifice_flow_factor(p.P0 / pp);
    let (mut pp, mut t, h) = (p_start, 0.0, 1e-6);
    while pp > p_rel {
        let k1 = f(pp);
        let k2 = f(pp + 0.5 * h * k1);
        let k3 = f(pp + 0.5 * h * k2);
        let k4 = f(pp + h * k3);
        let pn = pp + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        if pn <= p_rel {
            t += h * (pp - p_rel) / (pp - pn);
            break;
        }
        pp = pn;
        t += h;
    }
    let t_expect = t_cmd + p.valve_delay + t;
    println!("left the stop at {t_leave:.6} s (p = {p_leave:.1} Pa), expected {t_expect:.6} s (p_rel = {p_rel:.1} Pa)");
    assert!(t_leave >= t_expect - 1e-9 && t_leave <= t_expect + dt + 1e-9);
    // and then it moves away from the stop
    pl.advance(0.01).unwrap();
    assert!(pl.x1() < p.stroke && pl.x2() < 0.0);
}

#[test]
fn ideal_venting_rests_on_lower_stop_and_leaves_on_filling() {
    let p = Params::ideal();
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.005 }, 0.0).unwrap();
    pl.set_valves(false, true);
    let mut reached = false;
    for _ in 0..2000 {
        pl.advance(1e-3).unwrap();
        assert!(pl.x1() >= 0.0);
        if pl.contact() == Contact::Lower {
            reached = true;
            break;
        }
    }
    assert!(reached);
    pl.advance(0.05).unwrap();
    assert_eq!(pl.contact(), Contact::Lower);
    assert_eq!(pl.x1(), 0.0);
    // pressure below ambient now (ideal model, eq. 2 exactly): fill again; it leaves when p > P0.
    assert!(pl.pressure() < p.P0);
    pl.set_valves(true, false);
    let mut left = false;
    for _ in 0..100_000 {
        let before = pl.pressure();
        pl.advance(1e-5).unwrap();
        if pl.contact() == Contact::Free {
            assert!(before <= p.P0 + 1e-6 && pl.pressure() >= p.P0 - 1e-6);
            left = true;
            break;
        }
    }
    assert!(left);
}

#[test]
fn stiction_holds_and_releases() {
    let p = Params { coulomb_friction: 150.0, static_friction: 200.0, ..Params::default() };
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    assert_eq!(pl.contact(), Contact::Stuck);
    // A short pulse moves it, then it sticks somewhere with |net force| <= static friction.
    pl.set_valves(true, false);
    pl.advance(0.03).unwrap();
    pl.set_valves(false, false);
    // until it sticks again
    for _ in 0..1000 {
        pl.advance(1e-3).unwrap();
    }
    assert_eq!(pl.contact(), Contact::Stuck);
    assert!(pl.x1() > 0.01);
    let f = static_force(&p, pl.x1(), pl.x3());
    assert!(f.abs() <= p.static_friction);
    let x_stuck = pl.x1();
    pl.advance(0.5).unwrap();
    assert_eq!(pl.x1(), x_stuck);
    // slow venting: it must break away when −F exceeds the static friction.
    pl.set_valves(false, true);
    let mut released = false;
    for _ in 0..100_000 {
        pl.advance(1e-5).unwrap();
        if pl.contact() == Contact::Free {
            let f = static_force(&p, pl.x1(), pl.x3());
            assert!(-f > p.static_friction && -f < p.static_friction + 1.0, "F = {f}");
            released = true;
            break;
        }
    }
    assert!(released);
}

// ------------------------------------------------------------------ convergence

fn run_sequence(p: &Params, pat: &[(bool, bool)], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.006 }, 0.0).unwrap();
    let (mut xs, mut x3s) = (Vec::new(), Vec::new());
    replay(&mut pl, pat, dt, |pl| {
        xs.push(pl.x1());
        x3s.push(pl.x3());
    })
    .unwrap();
    (xs, x3s)
}

/// The same valve pattern through `advance` with `p`, and through the fixed-step RK4 reference
/// with a 10 us sub-step (the plant's integrator before the adaptive one; 20 us vs 10 us there
/// differ by 5e-14 m on this sequence, so it is exact to well below the tolerance here).
fn run_reference(p: &Params, pat: &[(bool, bool)], dt: f64) -> Vec<f64> {
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.006 }, 0.0).unwrap();
    let mut xs = Vec::new();
    for &(s, e) in pat {
        pl.set_valves(s, e);
        pl.advance_reference_rk4(dt, 1e-5).unwrap();
        xs.push(pl.x1());
    }
    xs
}

#[test]
fn convergence_against_tight_references() {
    for model in [FlowModel::Orifice, FlowModel::Ideal] {
        let p = Params { flow_model: model, ..Params::default() };
        let pat = record_bang_bang(&p, 0.006, 1e-3, 3.0, 1e-4, reference_with_stops).unwrap();
        let (a, a3) = run_sequence(&p, &pat, 1e-3);
        let (tight, tight3) = run_sequence(&Params { tolerance: 1e-12, ..p.clone() }, &pat, 1e-3);
        let rk4 = run_reference(&p, &pat, 1e-3);
        let d_tight = max_abs_diff(&a, &tight);
        let d3 = max_abs_diff(&a3, &tight3);
        let d_rk4 = max_abs_diff(&a, &rk4);
        let hits = a.iter().filter(|&&x| x == p.stroke || x == 0.0).count();
        println!("{model:?}: max|dx1| against tolerance 1e-12 = {d_tight:e} m (x3 {d3:e} J), against RK4 at 10 us = {d_rk4:e} m; samples on a stop {hits}");
        assert!(hits > 10, "the sequence must hit an end stop");
        // Measured 9.5e-12 m (orifice) and 1.1e-11 m (ideal) against both references; the bound
        // keeps a margin of about 9x over that, so an accuracy loss shows here long before it
        // reaches the 1e-7 m the controller could notice.
        assert!(d_tight < 1e-10 && d_rk4 < 1e-10, "{d_tight:e} {d_rk4:e}");
    }
}

/// A valve pattern that changes only on a grid of `grid` seconds, replayed with communication
/// steps of `h` (a divisor of `grid`): the state at every grid point, as bits.
fn grid_states(p: &Params, pat: &[(bool, bool)], grid: f64, h: f64) -> Vec<[u64; 6]> {
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.006 }, 0.0).unwrap();
    let m = libm::round(grid / h) as usize;
    let mut out = Vec::new();
    for &(s, e) in pat {
        for _ in 0..m {
            // Repeated at every communication point, as a master does (no-ops in between).
            pl.set_valves(s, e);
            pl.advance(h).unwrap();
        }
        out.push([pl.x1(), pl.x2(), pl.x3(), pl.total_mass_in(), pl.mass_flow(), pl.measured_pressure()].map(f64::to_bits));
    }
    out
}

#[test]
fn bit_identical_for_any_communication_step() {
    for p in [
        Params::default(),
        Params::ideal(),
        Params { coulomb_friction: 40.0, static_friction: 60.0, valve_open_time: 1.5e-3, valve_close_time: 0.7e-3, pressure_noise: 100.0, ..Params::default() },
    ] {
        // Inputs on the 10 ms grid: 0.1, 0.5, 1 and 10 ms steps give the same bits there.
        let pat10 = random_tracking_pattern(&p, 5, 300);
        let base = grid_states(&p, &pat10, 10e-3, 10e-3);
        for h in [1e-3, 0.5e-3, 0.1e-3] {
            let got = grid_states(&p, &pat10, 10e-3, h);
            let first = got.iter().zip(&base).position(|(a, b)| a != b);
            assert_eq!(first, None, "{:?}: h = {h} differs from h = 10 ms at grid point {first:?}", p.flow_model);
        }
        // Inputs on the 1 ms grid: 0.1, 0.5 and 1 ms steps.
        let pat1 = random_tracking_pattern(&p, 6, 3000);
        let base = grid_states(&p, &pat1, 1e-3, 1e-3);
        for h in [0.5e-3, 0.1e-3] {
            let got = grid_states(&p, &pat1, 1e-3, h);
            let first = got.iter().zip(&base).position(|(a, b)| a != b);
            assert_eq!(first, None, "{:?}: h = {h} differs from h = 1 ms at sample {first:?}", p.flow_model);
        }
        let switches = pat1.windows(2).filter(|w| w[0] != w[1]).count();
        println!("{:?}: bit-identical at 300 + 3000 grid points ({switches} valve changes on the 1 ms grid)", p.flow_model);
        assert!(switches > 200);
    }
}

// ------------------------------------------------------------------ valves

#[test]
fn dead_time_is_exact() {
    let p = Params::default();
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    let x3 = pl.x3();
    pl.set_valves(true, false);
    pl.advance(0.5e-3).unwrap();
    assert_eq!(pl.mass_flow(), 0.0);
    assert_eq!(pl.x3(), x3);
    pl.advance(0.5e-3).unwrap(); // now exactly at t + valve_delay
    assert_eq!(pl.time(), p.valve_delay);
    assert_eq!(pl.x3(), x3, "nothing flowed before the dead time elapsed");
    assert!(pl.mass_flow() > 0.0, "the command is effective at t + delay");
    // a command inside a step: ideal flow, command at 0.3 ms, effective at 1.3 ms
    let q = Params { flow_model: FlowModel::Ideal, ..Params::default() };
    let mut pl = Plant::new(q.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    let x3 = pl.x3();
    pl.advance(0.3e-3).unwrap();
    pl.set_valves(true, false);
    pl.advance(1.7e-3).unwrap(); // to 2 ms in one step
    let expect = rt0(&q) * q.Umax * (2e-3 - 1.3e-3);
    assert!(((pl.x3() - x3) - expect).abs() < 1e-12 * expect, "{} vs {}", pl.x3() - x3, expect);
}

#[test]
fn repeated_commands_do_not_grow_the_queue() {
    let mut pl = Plant::new(Params::default(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    for _ in 0..1000 {
        pl.set_valves(true, false);
    }
    assert_eq!(pl.pending_commands(), 1);
    for _ in 0..1000 {
        pl.set_valves(false, true);
        pl.set_valves(true, false);
    }
    assert_eq!(pl.pending_commands(), 1);
    pl.set_valves(false, false); // back to the applied state at the same time: event void
    assert_eq!(pl.pending_commands(), 0);
    for _ in 0..5000 {
        pl.set_valves(true, false);
        pl.advance(1e-4).unwrap();
    }
    assert_eq!(pl.pending_commands(), 0);
}

/// The queue of commands in flight is a fixed array: filling it is an error of the next advance,
/// with the state unchanged, not a reallocation.
#[test]
fn too_many_commands_in_flight_is_an_error() {
    let p = Params::default();
    let mut pl = Plant::new(p.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    // A change every 10 us through a 1 ms dead time: up to 100 in flight.
    for i in 0..PENDING_CAPACITY {
        pl.set_valves(i % 2 == 0, i % 2 == 1);
        pl.advance(1e-5).unwrap();
    }
    assert_eq!(pl.pending_commands(), PENDING_CAPACITY);
    pl.set_valves(false, false);
    let before = pl.state();
    let e = pl.advance(1e-5).unwrap_err();
    assert_eq!(e, PlantError::TooManyPendingCommands);
    assert!(e.to_string().contains("valve_delay"), "{e}");
    assert_eq!(pl.state(), before);
}

/// Parameters whose dynamics need steps far below a microsecond (found by the FMI fuzzer: a
/// temperature of 4.5e15 K) give an error in bounded work, with the state unchanged, rather than
/// an advance that does not return.
#[test]
fn too_fast_dynamics_are_an_error() {
    let p = Params { T0: 4.5e15, ..Params::default() };
    let mut pl = Plant::new(p, Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    pl.advance(1e-3).unwrap();
    pl.set_valves(false, true);
    pl.advance(1e-3).unwrap(); // the command is still inside its dead time
    let before = pl.state();
    let e = pl.advance(0.05).unwrap_err();
    assert!(matches!(e, PlantError::TooManySteps | PlantError::NonFinite), "{e}");
    assert_eq!(pl.state(), before);
}

/// A restored committed point lies at most one integrator step before the time (otherwise the
/// restore itself would have to integrate an unbounded stretch).
#[test]
fn restore_refuses_a_committed_point_far_before_the_time() {
    let mut pl = Plant::new(Params::default(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    pl.set_valves(true, false);
    for _ in 0..20 {
        pl.advance(1e-3).unwrap();
    }
    let mut s = pl.state();
    assert!(s.t - s.t_step <= MAX_STEP);
    s.t_step = s.t - 1.0;
    let e = pl.restore(&s).unwrap_err();
    assert_eq!(e, PlantError::InvalidState { field: "t_step", reason: "more than one integrator step before t" });
}

#[test]
fn opening_and_closing_ramps() {
    let q = Params { flow_model: FlowModel::Ideal, valve_open_time: 2e-3, valve_close_time: 4e-3, ..Params::default() };
    let rtu = rt0(&q) * q.Umax;
    let mut pl = Plant::new(q.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    let x3 = pl.x3();
    pl.set_valves(true, false);
    pl.advance(2e-3).unwrap(); // 1 ms dead time + half the opening ramp
    assert!((pl.valve_openings().0 - 0.5).abs() < 1e-12);
    // ∫ u dt over the first 1 ms of the ramp = (1e-3)²/(2·2e-3)
    let e = rtu * 1e-6 / 4e-3;
    assert!(((pl.x3() - x3) - e).abs() < 1e-9 * e);
    // close in the middle of the ramp: closing starts from 0.5 at rate 1/4e-3 after the dead time
    pl.set_valves(false, false);
    pl.advance(1e-3).unwrap(); // dead time: still opening, reaches 1.0 at exactly 3 ms
    assert_eq!(pl.valve_openings().0, 1.0);
    pl.advance(1e-3).unwrap(); // closing ramp 1 ms in: 0.75
    assert!((pl.valve_openings().0 - 0.75).abs() < 1e-12);
    pl.advance(10e-3).unwrap();
    assert_eq!(pl.valve_openings().0, 0.0);
    // total ∫u dt: opening 1 ms (0.5 ms·1 equivalent... computed exactly):
    // ramp up 2 ms (area 1e-3), then closing 4 ms from 1 to 0 (area 2e-3)
    let total = rtu * (1e-3 + 2e-3);
    assert!(((pl.x3() - x3) - total).abs() < 1e-9 * total, "{} vs {}", pl.x3() - x3, total);
}

// ------------------------------------------------------------------ sensors

#[test]
fn sensor_noise_reproducible_and_quantised() {
    let p = Params { position_noise: 2e-5, pressure_noise: 300.0, seed: 42, ..Params::default() };
    let mk = |p: &Params| Plant::new(p.clone(), Init::AtRest { x1: 0.01 }, 0.0).unwrap();
    let (mut a, mut b) = (mk(&p), mk(&p));
    let mut c = mk(&Params { seed: 43, ..p.clone() });
    let (mut sum, mut sum2, n) = (0.0, 0.0, 5000);
    let mut differs = 0;
    for k in 0..n {
        a.advance(1e-3).unwrap();
        // b reaches the same time with a different call pattern
        for _ in 0..4 {
            b.advance(0.25e-3).unwrap();
        }
        let _ = b.measured_pressure(); // extra calls must not change anything
        c.advance(1e-3).unwrap();
        // The same instant reached by other steps, and read once more, gives the same measurement.
        assert_eq!(a.measured_pressure().to_bits(), b.measured_pressure().to_bits(), "t = {}", a.time());
        let na = a.measured_pressure() - a.pressure();
        let nb = b.measured_pressure() - b.pressure();
        assert!((na - nb).abs() < 1e-9, "noise must depend only on (seed, k)");
        let kk = libm::floor(a.time() / p.sensor_period + 1e-9) as u64;
        assert_eq!(kk, k as u64 + 1);
        assert_eq!(a.measured_pressure(), a.pressure() + p.pressure_noise * gaussian(p.seed, kk, 1));
        if c.measured_pressure() != a.measured_pressure() {
            differs += 1;
        }
        let z = na / p.pressure_noise;
        sum += z;
        sum2 += z * z;
    }
    let mean = sum / n as f64;
    let var = sum2 / n as f64 - mean * mean;
    println!("pressure noise: mean {mean:.4} sd, variance {var:.4} sd^2");
    assert!(mean.abs() < 0.05 && (var - 1.0).abs() < 0.06);
    assert!(differs > n - 5);
    // quantisation
    let q = Params { position_quantum: 1e-4, ..Params::default() };
    let mut pl = Plant::new(q.clone(), Init::AtRest { x1: 0.01234 }, 0.0).unwrap();
    assert!((pl.measured_position() - 0.0123).abs() < 1e-15);
    pl.set_valves(true, false);
    for _ in 0..300 {
        pl.advance(1e-3).unwrap();
        let m = pl.measured_position();
        assert!((m - pl.x1()).abs() <= 0.5e-4 + 1e-15);
        let steps = m / 1e-4;
        assert!((steps - libm::round(steps)).abs() < 1e-9);
    }
}

// ------------------------------------------------------------------ state save / restore

#[test]
fn restore_continues_bit_identically() {
    let p = Params {
        valve_open_time: 1.5e-3,
        valve_close_time: 0.7e-3,
        coulomb_friction: 40.0,
        static_friction: 60.0,
        position_noise: 1e-5,
        position_quantum: 1e-6,
        pressure_noise: 100.0,
        seed: 9,
        ..Params::default()
    };
    let pat = random_pattern(3, 2000);
    let mut a = Plant::new(p.clone(), Init::AtRest { x1: 0.008 }, 0.0).unwrap();
    let dt = 0.37e-3;
    for &(s, e) in &pat[..1000] {
        a.set_valves(s, e);
        a.advance(dt).unwrap();
    }
    // a command in flight and a ramp in progress
    a.set_valves(!pat[999].0, pat[999].1);
    let snap = a.state();
    assert!(!snap.pending.is_empty());
    let mut b = Plant::new(p.clone(), Init::AtRest { x1: 0.02 }, 5.0).unwrap();
    b.restore(&snap).unwrap();
    assert_eq!(b.state(), snap);
    let mut c = a.clone();
    for &(s, e) in &pat[1000..] {
        for pl in [&mut a, &mut b, &mut c] {
            pl.set_valves(s, e);
            pl.advance(dt).unwrap();
        }
        for pl in [&b, &c] {
            assert_eq!(pl.time().to_bits(), a.time().to_bits());
            assert_eq!(pl.x1().to_bits(), a.x1().to_bits());
            assert_eq!(pl.x2().to_bits(), a.x2().to_bits());
            assert_eq!(pl.x3().to_bits(), a.x3().to_bits());
            assert_eq!(pl.total_mass_in().to_bits(), a.total_mass_in().to_bits());
            assert_eq!(pl.measured_position().to_bits(), a.measured_position().to_bits());
            assert_eq!(pl.measured_pressure().to_bits(), a.measured_pressure().to_bits());
        }
    }
    // restoring a bad snapshot is an error and leaves the plant unchanged
    let before = a.state();
    let mut bad = before.clone();
    bad.x1 = -1.0;
    assert!(a.restore(&bad).is_err());
    let mut bad = before.clone();
    bad.contact = 9;
    assert!(a.restore(&bad).is_err());
    let mut bad = before.clone();
    bad.x3 = f64::NAN;
    assert!(a.restore(&bad).is_err());
    assert_eq!(a.state(), before);
}

// ------------------------------------------------------------------ validation

#[test]
fn validation_and_errors() {
    assert!(Params::default().validate().is_ok());
    assert!(Params::ideal().validate().is_ok());
    let cases: Vec<(Params, &str)> = vec![
        (Params { A: f64::NAN, ..Params::default() }, "A"),
        (Params { M: 0.0, ..Params::default() }, "M"),
        (Params { V0: -1.0, ..Params::default() }, "V0"),
        (Params { Umax: f64::INFINITY, ..Params::default() }, "Umax"),
        (Params { supply_capacity: 0.0, ..Params::default() }, "supply_capacity"),
        (Params { stroke: 0.0, ..Params::default() }, "stroke"),
        (Params { sensor_period: 0.0, ..Params::default() }, "sensor_period"),
        (Params { tolerance: 0.0, ..Params::default() }, "tolerance"),
        (Params { tolerance: 0.1, ..Params::default() }, "tolerance"),
        (Params { PS: 1e5, ..Params::default() }, "PS"),
        (Params { coulomb_friction: 10.0, static_friction: 5.0, ..Params::default() }, "static_friction"),
        (Params { position_noise: -1.0, ..Params::default() }, "position_noise"),
        (Params { valve_delay: -1e-3, ..Params::default() }, "valve_delay"),
    ];
    for (p, field) in cases {
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert!(Plant::new(p, Init::AtRest { x1: 0.01 }, 0.0).is_err());
        let _ = format!("{e}");
    }
    assert_eq!(FlowModel::from_i32(0), Some(FlowModel::Ideal));
    assert_eq!(FlowModel::from_i32(1), Some(FlowModel::Orifice));
    assert_eq!(FlowModel::from_i32(2), None);
    let p = Params::default();
    assert!(Plant::new(p.clone(), Init::AtRest { x1: -1e-9 }, 0.0).is_err());
    assert!(Plant::new(p.clone(), Init::AtRest { x1: 0.0251 }, 0.0).is_err());
    assert!(Plant::new(p.clone(), Init::AtRest { x1: f64::NAN }, 0.0).is_err());
    assert!(Plant::new(p.clone(), Init::Explicit { x1: 0.01, x2: 0.0, x3: 0.0 }, 0.0).is_err());
    assert!(Plant::new(p.clone(), Init::Explicit { x1: 0.01, x2: 0.0, x3: 1e6 }, 0.0).is_err());
    assert!(Plant::new(p.clone(), Init::Explicit { x1: 0.0, x2: -0.1, x3: 20.0 }, 0.0).is_err());
    assert!(Plant::new(p.clone(), Init::AtRest { x1: 0.01 }, f64::NAN).is_err());
    let mut pl = Plant::new(p.clone(), Init::Explicit { x1: 0.01, x2: 0.05, x3: 60.0 }, 0.0).unwrap();
    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(pl.advance(h).is_err());
    }
    assert_eq!(pl.time(), 0.0);
    pl.advance(0.1).unwrap();
    assert!(pl.x1() >= 0.0 && pl.x1() <= p.stroke);
    let _ = format!("{}", PlantError::InvalidStep { h: 0.0 });
}

#[test]
fn time_advances_by_exactly_h() {
    let mut pl = Plant::new(Params::default(), Init::AtRest { x1: 0.01 }, 0.123).unwrap();
    let mut t = 0.123;
    for i in 0..1000 {
        let h = 1e-3 * (1.0 + (i % 7) as f64 * 0.1);
        pl.set_valves(i % 3 == 0, i % 5 == 0);
        pl.advance(h).unwrap();
        t += h;
        assert_eq!(pl.time().to_bits(), t.to_bits());
    }
}

#[test]
fn orifice_flow_factor_shape() {
    let rc = critical_ratio();
    assert!((rc - 0.528_281_8).abs() < 1e-6);
    assert_eq!(orifice_flow_factor(0.0), 1.0);
    assert_eq!(orifice_flow_factor(rc), 1.0);
    assert_eq!(orifice_flow_factor(1.0), 0.0);
    // continuous at the critical ratio and at the laminar transition, monotone in between
    assert!((orifice_flow_factor(rc + 1e-9) - 1.0).abs() < 1e-6);
    let a = orifice_flow_factor(LAMINAR_RATIO - 1e-12);
    let b = orifice_flow_factor(LAMINAR_RATIO + 1e-12);
    assert!((a - b).abs() < 1e-9);
    let mut prev = 1.0;
    for i in 1..=1000 {
        let r = rc + (1.0 - rc) * i as f64 / 1000.0;
        let f = orifice_flow_factor(r);
        assert!(f <= prev);
        prev = f;
    }
}

#[test]
fn orifice_piston_hitting_lower_stop_with_momentum() {
    // Moving down fast at 1 mm: it hits x1 = 0 (inelastic), then the net force there decides.
    let p = Params::default();
    let x3 = x3_at_rest(&p, 0.001);
    let mut pl = Plant::new(p.clone(), Init::Explicit { x1: 0.001, x2: -2.0, x3 }, 0.0).unwrap();
    let mut xmin = f64::INFINITY;
    for _ in 0..2000 {
        pl.advance(1e-5).unwrap();
        assert!(pl.x1() >= 0.0);
        xmin = xmin.min(pl.x1());
    }
    // inelastic contact, then pushed off at once (a ≈ 200 m/s² gives < 2e-8 m in one 10 µs step)
    assert!(xmin < 2e-8, "must reach the lower stop, min x1 = {xmin}");
    // with air above P0 at x1 = 0 the net force pushes it back off the stop: it rests at 1 mm
    pl.advance(0.5).unwrap();
    assert!((pl.x1() - 0.001).abs() < 1e-6, "x1 = {}", pl.x1());
}

/// At a time so large that a step is at most an ulp of it, the integrator still progresses
/// (found in review of the fixed-step RK4: t = 1.5e11 s with the 20 us sub-step, and t = 1e8 s
/// with a 10 ns sub-step, never returned from `advance`).
#[test]
fn advance_progresses_at_huge_times() {
    // (4.5e15: one ulp is 0.5 s, so the step must be longer than that to move the time at all.)
    for (t0, tolerance, h) in [(1.5e11, 1e-9, 1e-3), (1e8, 1e-12, 1e-3)] {
        let params = Params { tolerance, ..Params::default() };
        let mut plant = Plant::new(params, Init::AtRest { x1: 0.01 }, t0).unwrap();
        plant.set_valves(true, false);
        for _ in 0..3 {
            let before = plant.time();
            plant.advance(h).unwrap();
            assert!(plant.time() > before, "t0 = {t0}, tolerance = {tolerance}");
        }
        assert!(plant.x1().is_finite() && plant.x3().is_finite());
    }
    // At 4.5e15 s one ulp of the time is 0.5 s, longer than the piston's dynamics: no step can
    // resolve them, and the integrator says so (the state would blow up) instead of hanging or
    // returning garbage.
    let mut plant = Plant::new(Params::default(), Init::AtRest { x1: 0.01 }, 4.5e15).unwrap();
    plant.set_valves(true, false);
    for _ in 0..3 {
        let before = plant.state();
        match plant.advance(1.0) {
            Ok(()) => assert!(plant.x1().is_finite() && plant.x3().is_finite()),
            Err(e) => {
                assert_eq!(e, PlantError::NonFinite);
                assert_eq!(plant.state(), before, "a failed advance changes nothing");
            }
        }
    }
}
