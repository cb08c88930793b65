//! Closed loop with the realistic plant (clutch-plant: orifice flow, 1 ms valve dead time,
//! end stops, sensor noise) and the clutch sequence. Shared by tests/adaptive.rs
//! and examples/adaptive_table.rs.
#![allow(dead_code)]

use clutch_control::{Config, Controller, Measurement, Real};
use clutch_plant::{Init, Plant};

use clutch_plant::sequence::CLUTCH_SEQUENCE;

/// Length of one clutch sequence [s].
pub const SEQ: f64 = CLUTCH_SEQUENCE.duration();
/// Sample period [s].
pub const TS: f64 = 1e-3;

/// The clutch sequence [m] ([`CLUTCH_SEQUENCE`]), repeated every [`SEQ`].
pub fn reference(t: f64) -> f64 {
    CLUTCH_SEQUENCE.repeated(t)
}

/// Constant segments (holds) of one sequence: (start, end, value) [s, s, m].
pub fn hold_segments() -> Vec<(f64, f64, f64)> {
    let mut start = 0.0;
    let mut out = vec![];
    for p in CLUTCH_SEQUENCE.pieces {
        if p.rate == 0.0 {
            out.push((start, p.until, p.x0));
        }
        start = p.until;
    }
    out
}

/// Plant with noisy sensors (10 um / 1 kPa RMS, sampled every 1 ms) and the load scaled by (kl, ll, ml).
pub fn plant_params(scale: [f64; 3], seed: u64) -> clutch_plant::Params {
    let d = clutch_plant::Params::default();
    clutch_plant::Params {
        Kl: d.Kl * scale[0],
        Ll: d.Ll * scale[1],
        Ml: d.Ml * scale[2],
        position_noise: 10e-6,
        pressure_noise: 1e3,
        sensor_period: 1e-3,
        seed,
        ..d
    }
}

pub struct Trace<R: Real = f64> {
    /// True position at each sample [m].
    pub x1: Vec<f64>,
    /// Output.switch_count at each sample.
    pub sw: Vec<u32>,
    /// A valve commanded open at each sample.
    pub open: Vec<bool>,
    /// Controller after the run (for its load estimate).
    pub ctl: Controller<R>,
}

/// Run `n_seq` sequences back to back from rest at 6 mm.
pub fn run(cfg: &Config, pp: clutch_plant::Params, n_seq: usize) -> Trace {
    run_as::<f64>(cfg, pp, n_seq)
}

/// [`run`] with the controller computing in `R` (f32: the firmware's arithmetic; the
/// measurements are rounded to `R` as the FMU's `precision = single` does).
pub fn run_as<R: Real>(cfg: &Config, pp: clutch_plant::Params, n_seq: usize) -> Trace<R> {
    let mut ctl = Controller::<R>::new(cfg).expect("valid config");
    let mut plant = Plant::new(pp, Init::AtRest { x1: 6e-3 }, 0.0).expect("valid plant");
    let n = (n_seq as f64 * SEQ / TS).round() as usize;
    let mut tr = Trace { x1: Vec::with_capacity(n), sw: Vec::with_capacity(n), open: Vec::with_capacity(n), ctl };
    for k in 0..n {
        let t = k as f64 * TS;
        let m = Measurement { position: R::of(plant.measured_position()), pressure: R::of(plant.measured_pressure()), age: 0 };
        // x1* and x1* ref_preview ahead (ignored by the controller when ref_preview is 0).
        let o = ctl.step_with_preview(m, R::of(reference(t)), R::of(reference(t + cfg.reference.ref_preview)));
        tr.x1.push(plant.x1());
        tr.sw.push(o.switch_count);
        tr.open.push(o.valve.supply_open() || o.valve.exhaust_open());
        plant.set_valves(o.valve.supply_open(), o.valve.exhaust_open());
        plant.advance(TS).expect("plant step");
    }
    tr.ctl = ctl;
    tr
}

#[derive(Clone, Copy, Debug)]
pub struct HoldMetric {
    pub value: f64,
    /// Max |x1 - ref| over the last 0.1 s of the hold [m].
    pub ss_err: f64,
    /// Time from the hold start after which |e| <= 0.2 mm to its end [s]; None if not settled.
    pub settle: Option<f64>,
    /// Valve switches per second over the last 0.2 s of the hold (the whole hold if shorter).
    pub sw_per_s: f64,
    /// Alternative reading of "while holding" (not the metric; reported beside it):
    /// switches per second over the same window but starting no earlier than `settle`
    /// (the piston inside ±0.2 mm for good), and not counting the closing of a valve that
    /// was already open when the window began (the end of the move, not a hold action); the
    /// plain window rate if the hold never settles. The same definition as the fmpy suite's
    /// `clutchsim.metrics.holding_switch_rate`.
    pub sw_settled_per_s: f64,
}

/// Metrics of every hold of sequence number `seq` (0-based).
pub fn holds<R: Real>(tr: &Trace<R>, seq: usize) -> Vec<HoldMetric> {
    let off = seq as f64 * SEQ;
    hold_segments()
        .into_iter()
        .map(|(a, b, v)| {
            let ia = ((off + a) / TS).round() as usize;
            let ib = (((off + b) / TS).round() as usize).min(tr.x1.len());
            let i_ss = ib.saturating_sub((0.1 / TS).round() as usize).max(ia);
            let i_sw = ib.saturating_sub((0.2 / TS).round() as usize).max(ia);
            let ss_err = tr.x1[i_ss..ib].iter().map(|x| (x - v).abs()).fold(0.0, f64::max);
            let mut settle = Some(0.0);
            for i in (ia..ib).rev() {
                if (tr.x1[i] - v).abs() > 0.2e-3 {
                    settle = if i + 1 < ib { Some((i + 1 - ia) as f64 * TS) } else { None };
                    break;
                }
            }
            let sw = tr.sw[ib - 1] - tr.sw[i_sw.saturating_sub(1)];
            let sw_per_s = sw as f64 / ((ib - i_sw) as f64 * TS);
            let i_arr = settle.map_or(ib - 1, |s| ia + (s / TS).round() as usize);
            let i_st = i_arr.max(i_sw).min(ib - 1);
            // The closing of the valve that made the move is excluded only if the window starts
            // at the arrival (not when it was clamped to the last 0.2 s) and that valve does close
            // inside the window.
            let was_open = i_arr >= i_sw && i_st > 0 && tr.open[i_st - 1] && tr.open[i_st..ib].iter().any(|o| !o);
            let sw_st = (tr.sw[ib - 1] - tr.sw[i_st.saturating_sub(1)]).saturating_sub(u32::from(was_open));
            // Never settled: no holding phase; the plain window rate (as clutchsim.metrics.holding_switch_rate).
            let sw_settled_per_s = if settle.is_some() { sw_st as f64 / ((ib - i_st) as f64 * TS) } else { sw_per_s };
            HoldMetric { value: v, ss_err, settle, sw_per_s, sw_settled_per_s }
        })
        .collect()
}

/// Minimum transition time with a valve held open the whole way (the plant's own bound):
/// from rest at `from`, open supply (to > from) or exhaust, time until x1 first reaches `to`.
pub fn valve_open_time(pp: &clutch_plant::Params, from: f64, to: f64) -> Option<f64> {
    let pp = clutch_plant::Params { position_noise: 0.0, pressure_noise: 0.0, ..pp.clone() };
    let mut plant = Plant::new(pp, Init::AtRest { x1: from }, 0.0).ok()?;
    plant.set_valves(to > from, to < from);
    for k in 0..3000 {
        plant.advance(TS).ok()?;
        if (to > from && plant.x1() >= to) || (to < from && plant.x1() <= to) {
            return Some((k + 1) as f64 * TS);
        }
    }
    None
}

/// Deterministic pseudo-random load scales in [0.7, 1.3]^3 (splitmix64).
pub fn random_scales(seed: u64, n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let mut c = [0.0; 3];
            for (j, cj) in c.iter_mut().enumerate() {
                let r = clutch_plant::splitmix64_at(seed, (3 * i + j) as u64);
                *cj = 0.7 + 0.6 * (r >> 11) as f64 / (1u64 << 53) as f64;
            }
            c
        })
        .collect()
}

/// The 8 corners of the ±30 % box.
pub fn corners() -> Vec<[f64; 3]> {
    let mut v = vec![];
    for a in [0.7, 1.3] {
        for b in [0.7, 1.3] {
            for c in [0.7, 1.3] {
                v.push([a, b, c]);
            }
        }
    }
    v
}

/// Experiment overrides from the environment, for the examples: `SET="name=value,..."` with
/// the flat parameter names of [`Config::REAL_PARAMETERS`] and [`Config::BOOLEAN_PARAMETERS`]
/// (booleans as 0/1), e.g. `SET="x3_track=0"` or `SET="ref_preview=0.03"`.
#[allow(dead_code)]
pub fn env_overrides(mut cfg: Config) -> Config {
    let set = std::env::var("SET").unwrap_or_default();
    for item in set.split(',').filter(|s| !s.is_empty()) {
        let (name, value) = item.split_once('=').unwrap_or_else(|| panic!("SET item {item:?} is not name=value"));
        if let Some(f) = cfg.real_mut(name) {
            *f = value.parse().unwrap_or_else(|_| panic!("SET {name}: {value:?} is not a number"));
        } else if let Some(f) = cfg.bool_mut(name) {
            *f = value == "1" || value == "true";
        } else {
            panic!("SET: no parameter {name}");
        }
    }
    cfg
}
