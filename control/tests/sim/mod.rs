//! Closed-loop test bench shared by the integration tests: eq. 2 integrated with RK4
//! at 50 µs, the controller sampled every Ts with zero-order hold, and a valve dead
//! time of one sample (the command computed at t_k acts from t_k + 1 ms).
#![allow(dead_code)]

use clutch_control::{model, Config, Controller, Measurement, Mode, Output, Valve};

pub struct Run {
    pub t: Vec<f64>,
    pub x1: Vec<f64>,
    pub out: Vec<Output>,
}

pub fn rk4(cfg: &Config, x: [f64; 3], w: f64, h: f64) -> [f64; 3] {
    let p = &cfg.params;
    let add = |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
    let k1 = model::dynamics(p, x, w);
    let k2 = model::dynamics(p, add(x, k1, h / 2.0), w);
    let k3 = model::dynamics(p, add(x, k2, h / 2.0), w);
    let k4 = model::dynamics(p, add(x, k3, h), w);
    let mut y = [0.0; 3];
    for i in 0..3 {
        y[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    // End stops at 0 and stroke.
    if y[0] < 0.0 {
        y[0] = 0.0;
        y[1] = y[1].max(0.0);
    }
    if y[0] > p.stroke {
        y[0] = p.stroke;
        y[1] = y[1].min(0.0);
    }
    y
}

/// Simulate from rest at `x_start` with reference `x_ref` for `t_end` seconds.
pub fn simulate(cfg: &Config, x_start: f64, x_ref: f64, t_end: f64, dead_samples: usize) -> Run {
    let p = cfg.params;
    let mut ctl = Controller::new(cfg).expect("valid config");
    let mut x = [x_start, 0.0, model::x3_star(&p, x_start)];
    let n = (t_end / p.Ts).round() as usize;
    let sub = (p.Ts / 50e-6).round() as usize;
    let h = p.Ts / sub as f64;
    let mut pipe = vec![Valve::Closed; dead_samples];
    let mut run = Run { t: vec![], x1: vec![], out: vec![] };
    for k in 0..n {
        let m = Measurement { position: x[0], pressure: model::pressure(&p, x[0], x[2]), age: 0 };
        let o = ctl.step(m, x_ref);
        run.t.push(k as f64 * p.Ts);
        run.x1.push(x[0]);
        run.out.push(o);
        pipe.push(o.valve);
        let applied = pipe.remove(0);
        let w = applied.flow(p.Umax);
        for _ in 0..sub {
            x = rk4(cfg, x, w, h);
        }
    }
    run
}

pub struct Summary {
    /// First time |e| ≤ 0.2 mm [s].
    pub t_reach: Option<f64>,
    /// Max |e| over the last `hold` seconds [m].
    pub steady_err: f64,
    /// Switch count over the last `hold` seconds.
    pub hold_switches: u32,
    pub total_switches: u32,
    pub local_samples: usize,
}

pub fn summarize(run: &Run, x_ref: f64, hold: f64) -> Summary {
    let n = run.t.len();
    let t_end = run.t[n - 1];
    let t_reach = run.t.iter().zip(&run.x1).find(|(_, x)| (*x - x_ref).abs() <= 0.2e-3).map(|(t, _)| *t);
    let mut steady_err = 0.0f64;
    let mut first_sw = None;
    for i in 0..n {
        if run.t[i] >= t_end - hold {
            steady_err = steady_err.max((run.x1[i] - x_ref).abs());
            if first_sw.is_none() {
                first_sw = Some(run.out[i].switch_count);
            }
        }
    }
    let last = run.out[n - 1].switch_count;
    Summary {
        t_reach,
        steady_err,
        hold_switches: last - first_sw.unwrap_or(last),
        total_switches: last,
        local_samples: run.out.iter().filter(|o| o.mode == Mode::Local).count(),
    }
}
