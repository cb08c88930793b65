#![allow(clippy::field_reassign_with_default, clippy::needless_range_loop)]
//! The adaptive controller: load estimate, boundary layer, PWM + PID baseline, on the realistic
//! plant (clutch-plant: orifice flow, 1 ms valve dead time, 10 µm / 1 kPa sensor noise).
//! Two clutch sequences per case: the first learns, the holds of the second are measured.

mod plant_sim;
use clutch_control::load::estimator as adapt;

use clutch_control::{Config, ReferenceConfig, Controller, LoadEstimate, Measurement};
use plant_sim::*;

fn cases() -> Vec<[f64; 3]> {
    let mut v = corners();
    v.extend(random_scales(0x5eed_0008, 3));
    v
}

#[test]
fn estimator_starts_nominal_resets_and_stays_bounded() {
    let cfg = Config::adaptive();
    let mut c = Controller::<f64>::new(&cfg).unwrap();
    assert_eq!(c.load_estimate(), &LoadEstimate::default());
    // Feed a piston "at rest" with absurd (but in-range) pressures: the estimate moves but
    // never beyond ±adapt_bound.
    for k in 0..20_000u32 {
        let p = if (k / 500) % 2 == 0 { 11.9e5 } else { 0.51e5 };
        c.step(Measurement { position: 0.012, pressure: p, age: 0 }, 0.012);
    }
    let est = *c.load_estimate();
    assert!(est.c.iter().any(|&x| x != 0.0), "never learnt");
    assert!(est.c.iter().all(|&x| x.abs() <= cfg.adaptive.cfg.load.adapt_bound), "{:?}", est.c);
    c.reset_load_estimate();
    assert_eq!(c.load_estimate(), &LoadEstimate::default());
    // set_load_estimate clamps and sanitises.
    let mut bad = LoadEstimate::default();
    bad.c[3] = f64::NAN;
    bad.c[4] = 1e9;
    c.set_load_estimate(&bad);
    assert_eq!(c.load_estimate().c[3], 0.0);
    assert_eq!(c.load_estimate().c[4], cfg.adaptive.cfg.load.adapt_bound);
}

#[test]
fn set_point_memory_stores_recalls_and_replaces_the_oldest() {
    let tol = clutch_control::SP_MEMORY_TOL;
    let mut m = clutch_control::SetPointMemory::<f64>::default();
    assert_eq!(m.recall(0.016, tol), None, "starts empty");
    m.store(0.016, 2400.0, tol);
    assert_eq!(m.recall(0.016 + 0.5 * tol, tol), Some((0.016, 2400.0)));
    assert_eq!(m.recall(0.016 + 2.0 * tol, tol), None, "outside the tolerance");
    // The same set point again replaces its entry (no duplicate).
    m.store(0.016 + 0.5 * tol, 2410.0, tol);
    assert_eq!(m.recall(0.016, tol), Some((0.016 + 0.5 * tol, 2410.0)));
    assert_eq!(m.age.iter().filter(|a| **a > 0).count(), 1);
    // Non-finite values are not stored.
    m.store(f64::NAN, 1.0, tol);
    m.store(0.008, f64::INFINITY, tol);
    assert_eq!(m.recall(0.008, tol), None);
    // Full: the oldest entry (16 mm, stored first) goes.
    for (i, x) in [0.006, 0.008, 0.024, 0.012].into_iter().enumerate() {
        m.store(x, 100.0 * i as f64, tol);
    }
    assert_eq!(m.recall(0.016, tol), None, "oldest replaced");
    for x in [0.006, 0.008, 0.024, 0.012] {
        assert!(m.recall(x, tol).is_some(), "{x}");
    }
    // At the end of the clock the stamps are renumbered: the oldest (6 mm) still goes first.
    m.clock = u32::MAX;
    m.store(0.020, 1.0, tol);
    assert_eq!(m.recall(0.006, tol), None, "oldest replaced after the renumbering");
    assert!(m.age.iter().all(|a| *a >= 1 && *a <= 5), "{:?}", m.age);
    assert_eq!(m.recall(0.020, tol), Some((0.020, 1.0)));
    // The controller forgets it with the load estimate.
    let mut c = Controller::<f64>::new(&Config::adaptive()).unwrap();
    let mut st = c.state();
    st.load.memory.x = [0.016, 0.0, 0.0, 0.0];
    st.load.memory.f = [2400.0, 0.0, 0.0, 0.0];
    st.load.memory.age = [1, 0, 0, 0];
    st.load.memory.clock = 0; // behind its entry: restored as at least the newest stamp
    c.restore(&st);
    assert_eq!(c.state().load.memory.age, [1, 0, 0, 0], "restored");
    assert_eq!(c.state().load.memory.clock, 1);
    c.reset_load_estimate();
    assert_eq!(c.state().load.memory.age, [0; 4], "reset with the estimate");
}

/// A remembered set point is used when a later step lands on it: the hold starts with the
/// set-point load the previous hold ended with, not with the curve the moves left.
#[test]
fn set_point_memory_recalled_on_a_step_not_on_a_ramp() {
    let cfg = Config::adaptive();
    let pp = plant_params([1.3, 1.3, 0.7], 11);
    let mut ctl = Controller::<f64>::new(&cfg).unwrap();
    let mut plant = clutch_plant::Plant::new(pp, clutch_plant::Init::AtRest { x1: 6e-3 }, 0.0).unwrap();
    let mut stored = None;
    let mut fl_16_second = None;
    let (mut ramp_bias, mut recalled_bias) = (0.0f64, 0.0f64);
    for k in 0..6000usize {
        let t = k as f64 * TS;
        let m = Measurement { position: plant.measured_position(), pressure: plant.measured_pressure(), age: 0 };
        let x1r = reference(t);
        let f_before = ctl.load_estimate().fl(&cfg.params, x1r);
        let o = ctl.step(m, x1r);
        let st = ctl.state();
        if stored.is_none() && (t - 1.302).abs() < 0.5 * TS {
            // The 16 mm hold of the first sequence has just ended: remembered.
            let i = st.load.memory.x.iter().position(|x| (x - 0.016).abs() < 1e-9).expect("16 mm remembered");
            stored = Some(st.load.memory.f[i]);
        }
        if (t - 3.801).abs() < 0.5 * TS {
            fl_16_second = Some(o.fl_ref);
            recalled_bias = st.load.sp_bias;
        }
        // On the ramp (a new x1* every sample) nothing is recalled. Its first samples
        // (15.992, 15.984 mm) are the ones within reach of the remembered 16 mm. The bias is
        // reset at every new x1*; what remains is one rest sample's learning at x1*, carried
        // in the bias for that sample (the set-point load is frozen against data updates at
        // rest), and nothing else.
        if t > 1.3 + 0.5 * TS && t < 2.29 {
            // Exactly minus what this sample's learning moved at x1* (0 when not at rest).
            let moved = ctl.load_estimate().fl(&cfg.params, x1r) - f_before;
            ramp_bias = ramp_bias.max((st.load.sp_bias + moved).abs());
        }
        plant.set_valves(o.valve.supply_open(), o.valve.exhaust_open());
        plant.advance(TS).unwrap();
    }
    let (f_mem, f_now) = (stored.unwrap(), fl_16_second.unwrap());
    // The second sequence's 16 mm step aims with the remembered load.
    assert!((f_now - f_mem).abs() < 1e-6, "fl_ref {f_now} vs remembered {f_mem}");
    assert!(ramp_bias < 1e-9, "ramp: bias off the learning's compensation by {ramp_bias} N");
    assert!(recalled_bias.abs() > 1.0, "recalled {recalled_bias} N");
}

/// The open-valve x3 tracker (Config::x3_track): exact on a straight line from its third
/// sample, the raw sample before that; on a noisy line its error is well below one sample's.
#[test]
fn x3_track_fits_the_opening() {
    use clutch_control::observe::air::{X3Track, X3_TRACK_MIN};
    let line = |k: u32| 105.0 - 0.08 * f64::from(k);
    let mut t = X3Track::<f64>::default();
    for k in 0..200u32 {
        let got = t.update(line(k));
        assert!((got - line(k)).abs() < 1e-9, "k = {k}: {got}");
    }
    // Noise of 0.35 J RMS (1 kPa at 16 mm), a seeded LCG: the fit's RMS error over the
    // opening's samples from 16 on is less than 0.65 of the raw one.
    let mut seed = 0x5eed_u64;
    let mut noise = || {
        let mut u = 0.0;
        for _ in 0..12 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            u += (seed >> 11) as f64 / (1u64 << 53) as f64;
        }
        0.35 * (u - 6.0)
    };
    t.reset();
    assert_eq!(t.n, 0);
    let (mut raw, mut fit) = (0.0, 0.0);
    for k in 0..400u32 {
        let y = line(k) + noise();
        let got = t.update(y);
        if k + 1 < X3_TRACK_MIN {
            assert_eq!(got, y, "raw sample until {X3_TRACK_MIN}");
        }
        if k >= 16 {
            raw += (y - line(k)).powi(2);
            fit += (got - line(k)).powi(2);
        }
    }
    // Measured 0.078 (a tracker restarted every 6 samples scores 0.82).
    assert!(fit < 0.15 * raw, "fit {fit} raw {raw}");
    // f32 (the firmware) on a long opening with a large drift (100 J over 5000 samples):
    // the same fit as f64 to well below the noise.
    let (mut t32, mut t64) = (X3Track::<f32>::default(), X3Track::<f64>::default());
    let mut worst = 0.0f64;
    for k in 0..5000u32 {
        let y = 105.0 - 0.02 * f64::from(k) + noise();
        let a = t32.update(y as f32);
        let b = t64.update(f64::from(y as f32));
        worst = worst.max((f64::from(a) - b).abs());
    }
    assert!(worst < 1e-3, "f32 vs f64: {worst} J");
}

/// A controller restored from a state taken while the tracker is mid-opening continues with
/// the same decisions and outputs, bit for bit (the FMU's get/set state).
#[test]
fn x3_track_state_restores_mid_opening() {
    let cfg = Config::adaptive();
    let mut ctl = Controller::<f64>::new(&cfg).unwrap();
    let mut plant = clutch_plant::Plant::new(plant_params([1.2, 0.8, 1.1], 5), clutch_plant::Init::AtRest { x1: 6e-3 }, 0.0).unwrap();
    let mut twin: Option<Controller<f64>> = None;
    let mut compared = 0;
    for k in 0..3000usize {
        let t = k as f64 * TS;
        let m = Measurement { position: plant.measured_position(), pressure: plant.measured_pressure(), age: 0 };
        if twin.is_none() && ctl.state().air.track.n >= 5 {
            let mut fresh = Controller::new(&cfg).unwrap();
            fresh.restore(&ctl.state());
            assert_eq!(fresh.state(), ctl.state());
            twin = Some(fresh);
        }
        let o = ctl.step(m, reference(t));
        if let Some(tw) = twin.as_mut() {
            assert_eq!(tw.step(m, reference(t)), o, "t = {t}");
            compared += 1;
        }
        plant.set_valves(o.valve.supply_open(), o.valve.exhaust_open());
        plant.advance(TS).unwrap();
    }
    assert!(compared > 1000, "{compared}");
}

#[test]
fn correction_curve_formulas() {
    let p = clutch_control::Params::default();
    let mut e = LoadEstimate::default();
    for i in 0..adapt::KNOTS {
        e.c[i] = 100.0 * i as f64 - 300.0;
    }
    let h = LoadEstimate::spacing(&p);
    // Interpolation, slope, integral (trapezoids) against a fine quadrature.
    for &x in &[0.0, 0.3e-3, 3.1e-3, 12.5e-3, 24.9e-3, 25e-3] {
        let n = 20_000;
        let q: f64 = (0..n).map(|j| e.correction(&p, (j as f64 + 0.5) * x / n as f64) * x / n as f64).sum();
        assert!((e.correction_integral(&p, x) - q).abs() < 1e-6, "x {x}");
    }
    assert!((e.correction(&p, 1.5 * h) - (e.c[1] + e.c[2]) / 2.0).abs() < 1e-9);
    assert!((e.correction_slope(&p, 1.5 * h) - 100.0 / h).abs() < 1e-6);
    assert_eq!(e.correction(&p, -1.0), e.c[0]);
    assert_eq!(e.correction(&p, 1.0), e.c[adapt::KNOTS - 1]);
    assert_eq!(e.correction(&p, f64::NAN), e.c[0]);
}

/// The parametric part (adapt_param): slope and integral exact against finite differences
/// and quadrature, constant beyond the stroke; the fit recovers a correction that lies in
/// the basis from data at a few positions, over the stroke from 5 mm.
#[test]
fn parametric_correction_formulas_and_fit() {
    let p = clutch_control::Params::default();
    let mut e = LoadEstimate::default();
    e.theta = [1500.0, -800.0, 120.0];
    for &x in &[0.3e-3, 3.1e-3, 12.5e-3, 24.9e-3] {
        let d = 1e-7;
        let fd = (e.correction(&p, x + d) - e.correction(&p, x - d)) / (2.0 * d);
        assert!((e.correction_slope(&p, x) - fd).abs() < 1e-3 * fd.abs().max(1.0), "x {x}");
    }
    for &x in &[0.0, 3.1e-3, 12.5e-3, 25e-3, 26e-3] {
        let n = 20_000;
        let q: f64 = (0..n).map(|j| e.correction(&p, (j as f64 + 0.5) * x / n as f64) * x / n as f64).sum();
        assert!((e.correction_integral(&p, x) - q).abs() < 1e-6, "x {x}");
    }
    assert_eq!(e.correction(&p, 1.0), e.correction(&p, p.stroke));
    // Fit: true correction in the span, data (rest-like) at 6, 8, 16 and 24 mm only.
    let target = e;
    let mut f = LoadEstimate::default();
    for _ in 0..50 {
        for &x in &[6e-3, 8e-3, 16e-3, 24e-3] {
            let force = clutch_control::model::fl(&p, x) + target.parametric(&p, x);
            f.fit(&p, x, force, 1.0, 0.9995, 4000.0);
        }
    }
    // From 5 mm (below the lowest data point the three functions are extrapolated).
    for i in 10..=50 {
        let x = i as f64 * 0.5e-3;
        let d = f.parametric(&p, x) - target.parametric(&p, x);
        assert!(d.abs() < 30.0, "x {x}: {d}");
    }
}

#[test]
fn defaults_keep_the_paper_laws() {
    let d = Config::default();
    assert!(!d.adaptive.on);
    // With `adaptive` off, the adaptive controller's mechanisms (at their tuned values in
    // the defaults) do not act: the same trace, sample for sample, as with every one of them
    // switched off by hand.
    let mut off = d;
    for name in ["adapt_moving", "adapt_param", "adapt_integral", "adapt_integral_force", "x3_average", "x3_track",
        "rest_predict", "correction_pulse", "sp_memory"]
    {
        *off.bool_mut(name).unwrap() = false;
    }
    for name in ["boundary_layer", "boundary_layer_leave"] {
        *off.real_mut(name).unwrap() = 0.0;
    }
    *off.real_mut("ramp_band_scale").unwrap() = 1.0;
    let pp = plant_params([1.3, 0.7, 1.3], 1);
    let (a, b) = (run(&d, pp.clone(), 1), run(&off, pp.clone(), 1));
    assert_eq!(a.x1, b.x1);
    assert_eq!(a.sw, b.sw);
    // A default controller never learns, whatever it sees.
    assert_eq!(a.ctl.load_estimate(), &LoadEstimate::default());
    // With `adaptive` on, they do.
    assert_ne!(run(&Config::adaptive(), pp, 1).x1, a.x1);
}

#[test]
fn state_restore_identity_adaptive_and_pwm() {
    for cfg in [Config::adaptive(), Config::pwm_pid()] {
        let tr = run(&cfg, plant_params([0.8, 1.2, 1.1], 3), 1);
        let mut c = tr.ctl;
        let s = c.state();
        let mut fresh = Controller::new(&cfg).unwrap();
        fresh.restore(&s);
        assert_eq!(fresh.state(), s);
        let m = Measurement { position: 0.01, pressure: 4e5, age: 0 };
        assert_eq!(fresh.step(m, 0.012), c.step(m, 0.012));
    }
}

/// Settling times of the second sequence's holds [s] (None = not settled).
fn settle(cfg: &Config, sc: [f64; 3]) -> Vec<(Option<f64>, f64, f64)> {
    holds(&run(cfg, plant_params(sc, 11), 2), 1).iter().map(|h| (h.settle, h.ss_err, h.sw_per_s)).collect()
}

#[test]
fn nominal_load_no_loss_against_combined() {
    let base = settle(&Config::default(), [1.0; 3]);
    let ad = settle(&Config::adaptive(), [1.0; 3]);
    for (i, (b, a)) in base.iter().zip(&ad).enumerate() {
        println!("hold {i}: combined {:?}  adaptive {:?}", b, a);
        let (tb, ta) = (b.0.expect("combined settles"), a.0.expect("adaptive settles"));
        assert!(ta <= tb * 1.05 + 2e-3, "hold {i}: adaptive settles in {ta}, combined {tb}");
        assert!(a.1 < 0.2e-3, "hold {i}: ss error {}", a.1);
    }
}

/// Measured status of the target over the case spread (see the report): counts
/// holds of the second sequence that meet |e| < 0.2 mm and < 5 switches/s. The 0.1 s
/// hold at the start is excluded (it is the end of the previous sequence's 6 mm hold).
fn score(cfg: &Config) -> (usize, usize, f64) {
    let mut ok = 0;
    let mut n = 0;
    let mut err_sum = 0.0;
    for sc in cases() {
        for (i, (_, e, sw)) in settle(cfg, sc).into_iter().enumerate() {
            if i == 0 {
                continue;
            }
            n += 1;
            err_sum += e;
            if e < 0.2e-3 && sw < 5.0 {
                ok += 1;
            }
        }
    }
    (ok, n, err_sum / n as f64)
}

#[test]
fn adaptive_beats_the_paper_under_load_error() {
    let (ok_a, n, err_a) = score(&Config::adaptive());
    let (ok_c, _, err_c) = score(&Config::default());
    println!("adaptive: {ok_a}/{n} holds on target, mean ss error {:.3} mm", err_a * 1e3);
    println!("combined: {ok_c}/{n} holds on target, mean ss error {:.3} mm", err_c * 1e3);
    // Regression guard on what is achieved now (with the upper-stop load bound and
    // adapt_move_v_max 0.1: measured 22/44 holds on target and 0.072 mm mean error, against
    // 5/44 and 3.6 mm; 21/44 and 0.138 mm before them, 17/44 and 0.146 mm before the
    // set-point integral action; 28/44 and 0.047 mm with adapt_stop_tol, adapt_param and
    // ramp_band_scale 0.5): NOT the full target (see
    // target_over_twelve_plant_seeds).
    assert!(err_a < 0.1 * err_c, "mean error {err_a} vs paper {err_c}");
    assert!(ok_a >= 4 * ok_c, "{ok_a}/{n} vs {ok_c}/{n}");
    // With the 16 mm hold's switch criterion waived where the plant cannot meet it
    // (switch_window_unreachable), over all 55 holds: measured 48/55 (41/55 before
    // adapt_stop_tol, adapt_param and ramp_band_scale 0.5; 38/55 before the upper-stop
    // bound and adapt_move_v_max 0.1).
    let mut ok_w = 0;
    for sc in cases() {
        let pp = plant_params(sc, 11);
        for (i, (_, e, sw)) in settle(&Config::adaptive(), sc).into_iter().enumerate() {
            ok_w += usize::from(e < 0.2e-3 && (sw < 5.0 || switch_window_unreachable(&pp, i)));
        }
    }
    println!("adaptive, waiver applied: {ok_w}/55");
    assert!(ok_w >= 39, "{ok_w}/55");
}

/// Holds whose switch window the plant itself cannot reach without a valve still open:
/// the 16 mm hold's window starts 0.3 s after the 24 -> 16 mm step, and with the exhaust held
/// open the whole way the piston needs longer than that even from the most favourable start
/// and end inside the 0.2 mm tolerance (23.8 -> 16.2 mm; 0.296-0.343 s over the spread, 0.323 s
/// nominal). The closing switch then falls inside the window: >= 5 switches/s is forced.
/// Measured per case from the plant (valve_open_time), not assumed.
fn switch_window_unreachable(pp: &clutch_plant::Params, hold: usize) -> bool {
    hold == 2 && valve_open_time(pp, 23.8e-3, 16.2e-3).is_none_or(|t| t > 0.3)
}

/// The target over 12 plant seeds (11-22) x 11 cases, 660 holds of the second
/// sequence: steady-state error below 0.2 mm in every hold, and < 5 switches/s while holding
/// (`HoldMetric::sw_settled_per_s`, the fmpy suite's `clutchsim.metrics.holding_switch_rate`: from the
/// piston's arrival, the move's own closing excluded; no waiver) in at least 650 (651
/// measured). Most misses are the 8 mm hold, which begins at the last sample of the
/// 16 -> 8 mm ramp: the ramp-following pulse that is open or opens there is counted as the
/// hold's (at that sample x1* has moved by one ramp step, as on every ramp sample before).
#[test]
fn target_over_twelve_plant_seeds() {
    let (mut ok, mut n) = (0, 0);
    for seed in 11..=22 {
        for sc in cases() {
            for (i, h) in holds(&run(&Config::adaptive(), plant_params(sc, seed), 2), 1).iter().enumerate() {
                n += 1;
                assert!(h.ss_err < 0.2e-3, "seed {seed} {sc:?} hold {i}: {:.3} mm", h.ss_err * 1e3);
                ok += usize::from(h.sw_settled_per_s < 5.0);
            }
        }
    }
    assert_eq!(n, 660);
    assert!(ok >= 650, "{ok}/660 holds on target (651 measured)");
}

/// Ramp step of the preview tests [m/sample] (8 mm/s at 1 kHz, the clutch sequence's).
const RAMP_STEP: f64 = -8e-6;

/// x1* at sample k: 16 mm until `start`, a ramp of `steps` RAMP_STEPs, held until `step_at`,
/// then a step to 6 mm.
fn ramp_then_step(k: usize, start: usize, steps: usize, step_at: usize) -> f64 {
    if k < start {
        16e-3
    } else if k <= start + steps {
        16e-3 + RAMP_STEP * (k - start) as f64
    } else if k < step_at {
        16e-3 + RAMP_STEP * steps as f64
    } else {
        6e-3
    }
}

/// The reference preview (Config::ref_preview) on a ramp: the laws' reference (Output::x1_ref)
/// leads x1* by one more ramp step per ramp sample up to the horizon, reaches the ramp's end a
/// horizon early and stays there, takes x1* itself on holds, ignores a preview against the
/// ramp's direction, beyond the horizon's reach, or NaN; with ref_preview = 0 the preview
/// argument changes nothing. In f32 as in f64.
#[test]
fn reference_preview_leads_ramps_only() {
    let cfg = Config { reference: ReferenceConfig { ref_preview: 0.005 }, ..Config::adaptive() }; // 5 samples
    let n = 5usize;
    let d = RAMP_STEP;
    // Hold at 16 mm (10 samples), ramp 16 -> 15.84 mm (20 steps), hold, then a step to 6 mm.
    let x = |k: usize| ramp_then_step(k, 10, 20, 60);
    let m = Measurement { position: 16e-3, pressure: 4.2e5, age: 0 };
    let mut c = Controller::<f64>::new(&cfg).unwrap();
    for k in 0..70 {
        let o = c.step_with_preview(m, x(k), x(k + n));
        let want = if (11..=30).contains(&k) {
            // ramp samples: the lead builds up one step per sample, capped by the horizon and
            // by what the preview shows (the ramp's end)
            let lead = (k - 10).min(n) as f64 * d;
            let lead = if lead < x(k + n) - x(k) { x(k + n) - x(k) } else { lead };
            x(k) + lead
        } else {
            x(k) // holds, the ramp's first sample and the step: x1* itself
        };
        assert!((o.x1_ref - want).abs() < 1e-12, "sample {k}: {} mm, want {} mm", o.x1_ref * 1e3, want * 1e3);
    }
    // A preview against the ramp's direction, beyond its reach, or NaN.
    for (ahead, want_lead) in [(16e-3 + 1e-4, 0.0), (15e-3, 0.0), (f64::NAN, 0.0)] {
        let mut c = Controller::<f64>::new(&cfg).unwrap();
        c.step_with_preview(m, 16e-3, 16e-3);
        let o = c.step_with_preview(m, 16e-3 + d, ahead);
        assert!((o.x1_ref - (16e-3 + d + want_lead)).abs() < 1e-12, "ahead {ahead}: {}", o.x1_ref);
    }
    // Off: the preview argument changes nothing.
    let off = Config::adaptive();
    let (mut a, mut b) = (Controller::<f64>::new(&off).unwrap(), Controller::<f64>::new(&off).unwrap());
    for k in 0..70 {
        let (oa, ob) = (a.step(m, x(k)), b.step_with_preview(m, x(k), 3e-3));
        assert_eq!(format!("{oa:?}"), format!("{ob:?}"), "sample {k}");
    }
    assert_eq!(a.state(), b.state());
    // f32 (the firmware's arithmetic): the same references to f32 resolution.
    let mut c32 = Controller::<f32>::new(&cfg).unwrap();
    let mut c64 = Controller::<f64>::new(&cfg).unwrap();
    let m32 = Measurement { position: 16e-3f32, pressure: 4.2e5f32, age: 0 };
    for k in 0..70 {
        let o32 = c32.step_with_preview(m32, x(k) as f32, x(k + n) as f32);
        let o64 = c64.step_with_preview(m, x(k), x(k + n));
        assert!((f64::from(o32.x1_ref) - o64.x1_ref).abs() < 5e-9, "f32 sample {k}");
    }
}

/// A step inside the horizon is not anticipated, and a ramp faster than half a step per
/// sample gets no preview: the laws' reference never passes the hold the ramp ends in, never
/// moves back, and moves by at most two ramp steps per sample (so the controller never sees a
/// step that x1* does not make).
#[test]
fn reference_preview_does_not_anticipate_steps() {
    let cfg = Config::adaptive_preview(); // 30 samples
    let d = RAMP_STEP;
    // Ramp 16 -> 15.6 mm (50 steps), a 10-sample hold, a step to 6 mm (the review's case).
    let x = |k: usize| ramp_then_step(k, 5, 50, 66);
    let m = Measurement { position: 16e-3, pressure: 4.2e5, age: 0 };
    let mut c = Controller::<f64>::new(&cfg).unwrap();
    let mut prev = f64::NAN;
    for k in 0..66 {
        let o = c.step_with_preview(m, x(k), x(k + 30));
        assert!(o.x1_ref >= 16e-3 + d * 50.0 - 1e-12, "sample {k}: {} mm, past the hold", o.x1_ref * 1e3);
        if k > 0 {
            let mv = o.x1_ref - prev;
            assert!(mv <= 1e-12 && mv >= 2.0 * d - 1e-12, "sample {k}: moved {} um", mv * 1e6);
        }
        prev = o.x1_ref;
    }
    // 60 um per sample (above SP_STEP / 2): no preview.
    let mut c = Controller::<f64>::new(&cfg).unwrap();
    for k in 0..40 {
        let r = |k: usize| 20e-3 - 60e-6 * k as f64;
        let o = c.step_with_preview(m, r(k), r(k + 30));
        assert_eq!(o.x1_ref, r(k), "sample {k}");
    }
}

/// A state restored mid-ramp continues the preview bit for bit (prev_ref_in, preview_lead).
#[test]
fn reference_preview_state_restores_mid_ramp() {
    let cfg = Config { reference: ReferenceConfig { ref_preview: 0.01 }, ..Config::adaptive() };
    let x = |k: usize| if k < 5 { 16e-3 } else { 16e-3 - 8e-6 * (k - 5) as f64 };
    let m = Measurement { position: 16e-3, pressure: 4.2e5, age: 0 };
    let mut c = Controller::<f64>::new(&cfg).unwrap();
    let mut twin = Controller::<f64>::new(&cfg).unwrap();
    for k in 0..40 {
        if k == 12 {
            twin.restore(&c.state());
        }
        let o = c.step_with_preview(m, x(k), x(k + 10));
        if k >= 12 {
            let ot = twin.step_with_preview(m, x(k), x(k + 10));
            assert_eq!(format!("{o:?}"), format!("{ot:?}"), "sample {k}");
        }
    }
    assert_eq!(c.state(), twin.state());
    assert!((c.state().reference.preview.lead + 10.0 * 8e-6).abs() < 1e-12, "{}", c.state().reference.preview.lead);
}

/// The target with a 30 ms reference preview (Config::ref_preview = 0.03, the
/// controller also given x1* 30 ms ahead) over the same 12 plant seeds x 11 cases: every hold
/// below 0.2 mm, < 5 switches/s while holding in at least 657 of 660 (658 measured; without
/// the preview 651), and none of the misses in the 8 mm hold after the ramp.
#[test]
fn target_with_reference_preview() {
    let cfg = Config::adaptive_preview();
    let (mut ok, mut n, mut at_8mm) = (0, 0, vec![]);
    for seed in 11..=22 {
        for sc in cases() {
            for (i, h) in holds(&run(&cfg, plant_params(sc, seed), 2), 1).iter().enumerate() {
                n += 1;
                assert!(h.ss_err < 0.2e-3, "seed {seed} {sc:?} hold {i}: {:.3} mm", h.ss_err * 1e3);
                if h.sw_settled_per_s < 5.0 {
                    ok += 1;
                } else if i == 3 {
                    at_8mm.push(format!("seed {seed} {sc:?}: {:.0}/s while holding", h.sw_settled_per_s));
                }
            }
        }
    }
    assert_eq!(n, 660);
    assert!(at_8mm.is_empty(), "the 8 mm hold misses:\n{}", at_8mm.join("\n"));
    assert!(ok >= 657, "{ok}/660 holds on target (658 measured)");
}
