//! The plant (ClutchActuator) as Model Exchange through the independent `fmi` importer, FMI 2.0
//! and 3.0: a host of our own integrates the states with classical RK4 at 10 us, handles the
//! time events the FMU announces (valve commands after their dead time), locates state events by
//! bisection on the event indicators, and takes the valve inputs in Event Mode every 1 ms. Its
//! trajectory must follow the Co-Simulation plant (the FMU's own integrator, through the same
//! importer's 2.0 CS instance) on the same valve trace, into both end stops, with friction.

mod common;

use common::{ModelDescription, ACTUATOR};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi3::GetSet as _;
use fmi::traits::{FmiImport, FmiInstance, FmiModelExchange};
use fmi::EventFlags;

const H: f64 = 1e-3;
const N: usize = 2000;
/// The host's RK4 step [s].
const RK4_STEP: f64 = 1e-5;

/// (time, supply, exhaust): into the upper stop, out, into the lower stop (the ideal law vents
/// into it), short moves that stick and slip.
const TRACE: &[(f64, bool, bool)] = &[
    (0.0, false, false), (0.05, true, false), (0.4, false, false), (0.45, false, true), (1.2, false, false),
    (1.25, true, false), (1.32, false, true), (1.36, false, false), (1.5, true, false), (1.53, false, false),
    (1.6, false, true), (1.65, false, false),
];

/// Ideal flow law (it reaches the lower stop), stiction and Coulomb friction: every contact event.
const PARAMS: &[(&str, f64)] = &[("coulomb_friction", 150.0), ("static_friction", 250.0), ("position_start", 0.01)];

fn valves_at(t: f64) -> (bool, bool) {
    let row = TRACE.iter().rev().find(|r| r.0 <= t + 1e-12).unwrap();
    (row.1, row.2)
}

fn md() -> ModelDescription {
    let imp = fmi::import::from_path::<Fmi2Import>(&common::fmu_path(ACTUATOR)).unwrap();
    common::read_description(imp.archive_path())
}

/// The CS plant: (x1, x3) at every communication point.
fn co_simulation(md: &ModelDescription) -> Vec<[f64; 2]> {
    let imp = fmi::import::from_path::<Fmi2Import>(&common::fmu_path(ACTUATOR)).unwrap();
    let mut p = imp.instantiate_cs("cs", false, true).unwrap();
    p.setup_experiment(None, 0.0, None).unwrap();
    let (vrs, vals): (Vec<u32>, Vec<f64>) = PARAMS.iter().map(|(n, v)| (md.vr(n), *v)).unzip();
    p.set_real(&vrs, &vals).unwrap();
    p.set_integer(&[md.vr("flow_model")], &[0]).unwrap();
    fmi::fmi2::instance::Common::enter_initialization_mode(&mut p).unwrap();
    fmi::fmi2::instance::Common::exit_initialization_mode(&mut p).unwrap();
    let out = [md.vr("position_true"), md.vr("x3")];
    let mut rows = vec![];
    for i in 0..N {
        let t = i as f64 * H;
        let mut y = [0.0; 2];
        p.get_real(&out, &mut y).unwrap();
        rows.push(y);
        let (s, e) = valves_at(t);
        p.set_boolean(&[md.vr("valve_supply"), md.vr("valve_exhaust")], &[s.into(), e.into()]).unwrap();
        p.do_step(t, H, true).unwrap();
    }
    rows
}

/// What differs between the importer's 2.0 and 3.0 instances: setting values.
trait Host: FmiModelExchange {
    fn set_reals(&mut self, vrs: &[u32], v: &[f64]);
    fn set_ints(&mut self, vrs: &[u32], v: &[i32]);
    fn set_bools(&mut self, vrs: &[u32], v: &[bool]);
}
impl Host for fmi::fmi2::instance::InstanceME {
    fn set_reals(&mut self, vrs: &[u32], v: &[f64]) {
        self.set_real(vrs, v).unwrap();
    }
    fn set_ints(&mut self, vrs: &[u32], v: &[i32]) {
        self.set_integer(vrs, v).unwrap();
    }
    fn set_bools(&mut self, vrs: &[u32], v: &[bool]) {
        let v: Vec<i32> = v.iter().map(|&b| b.into()).collect();
        self.set_boolean(vrs, &v).unwrap();
    }
}
impl Host for fmi::fmi3::instance::InstanceME {
    fn set_reals(&mut self, vrs: &[u32], v: &[f64]) {
        self.set_float64(vrs, v).unwrap();
    }
    fn set_ints(&mut self, vrs: &[u32], v: &[i32]) {
        self.set_int32(vrs, v).unwrap();
    }
    fn set_bools(&mut self, vrs: &[u32], v: &[bool]) {
        self.set_boolean(vrs, v).unwrap();
    }
}

/// The host's explicit loop: (x1, x3) at every communication point, and the number of state
/// events it located.
fn model_exchange<I: Host>(p: &mut I, md: &ModelDescription) -> (Vec<[f64; 2]>, usize)
where
    <I as FmiInstance>::Status: std::fmt::Debug,
{
    let (vrs, vals): (Vec<u32>, Vec<f64>) = PARAMS.iter().map(|(n, v)| (md.vr(n), *v)).unzip();
    p.set_reals(&vrs, &vals);
    p.set_ints(&[md.vr("flow_model")], &[0]);
    p.enter_initialization_mode(None, 0.0, None).unwrap();
    p.exit_initialization_mode().unwrap();
    let valves = [md.vr("valve_supply"), md.vr("valve_exhaust")];
    let mut flags = EventFlags::default();
    let mut x = [0.0; 3];
    let mut z0 = [0.0; 4];
    let mut rows = vec![];
    let mut state_events = 0;
    let mut t = 0.0;
    // Event Mode at t: the inputs of t, then the event update.
    let event = |p: &mut I, t: f64, flags: &mut EventFlags| {
        let (s, e) = valves_at(t);
        p.set_bools(&valves, &[s, e]);
        p.update_discrete_states(flags).unwrap();
        assert!(!flags.discrete_states_need_update && !flags.terminate_simulation);
    };
    event(p, t, &mut flags);
    p.enter_continuous_time_mode().unwrap();
    for i in 0..N {
        let t_comm = (i + 1) as f64 * H;
        p.get_continuous_states(&mut x).unwrap();
        rows.push([x[0], x[2]]);
        while t < t_comm {
            let t_end = flags.next_event_time.map_or(t_comm, |te| te.min(t_comm));
            let h = RK4_STEP.min(t_end - t);
            p.get_event_indicators(&mut z0).unwrap();
            let x0 = x;
            let mut x1 = rk4(p, t, x0, h);
            let crossed = |p: &mut I, z0: &[f64; 4]| {
                let mut z = [0.0; 4];
                p.get_event_indicators(&mut z).unwrap();
                z.iter().zip(z0).any(|(z, z0)| *z < 0.0 && *z0 >= 0.0)
            };
            let state_event = crossed(p, &z0);
            let mut step = h;
            if state_event {
                let (mut lo, mut hi) = (0.0, h);
                while hi - lo > 1e-13 {
                    let mid = 0.5 * (lo + hi);
                    rk4(p, t, x0, mid);
                    if crossed(p, &z0) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                x1 = rk4(p, t, x0, hi);
                step = hi;
                state_events += 1;
            }
            t += step;
            x = x1;
            let (mut enter, mut terminate) = (true, true);
            p.completed_integrator_step(true, &mut enter, &mut terminate).unwrap();
            assert!(!enter && !terminate);
            let time_event = flags.next_event_time.is_some_and(|te| te <= t + 1e-12);
            let input_event = t >= t_comm - 1e-12 && i + 1 < N;
            if state_event || time_event || input_event {
                p.enter_event_mode().unwrap();
                event(p, t, &mut flags);
                if flags.values_of_continuous_states_changed {
                    p.get_continuous_states(&mut x).unwrap();
                }
                p.enter_continuous_time_mode().unwrap();
            }
        }
        t = t_comm;
    }
    p.terminate().unwrap();
    (rows, state_events)
}

/// One classical RK4 step through the FMU's derivatives; leaves the FMU at (t + h, result).
fn rk4<I: FmiModelExchange>(p: &mut I, t: f64, x: [f64; 3], h: f64) -> [f64; 3]
where
    <I as FmiInstance>::Status: std::fmt::Debug,
{
    let mut f = |tt: f64, xx: [f64; 3]| {
        p.set_time(tt).unwrap();
        p.set_continuous_states(&xx).unwrap();
        let mut d = [0.0; 3];
        p.get_continuous_state_derivatives(&mut d).unwrap();
        d
    };
    let add = |a: [f64; 3], b: [f64; 3], c: f64| [a[0] + c * b[0], a[1] + c * b[1], a[2] + c * b[2]];
    let k1 = f(t, x);
    let k2 = f(t + h / 2.0, add(x, k1, h / 2.0));
    let k3 = f(t + h / 2.0, add(x, k2, h / 2.0));
    let k4 = f(t + h, add(x, k3, h));
    let y = [0, 1, 2].map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    p.set_time(t + h).unwrap();
    p.set_continuous_states(&y).unwrap();
    y
}

/// Max |x1 ME - x1 CS| [m] and max |x3 ME - x3 CS| [J].
fn max_errors(me: &[[f64; 2]], cs: &[[f64; 2]]) -> (f64, f64) {
    assert_eq!(me.len(), cs.len());
    me.iter().zip(cs).fold((0.0f64, 0.0f64), |(a, b), (m, c)| (a.max((m[0] - c[0]).abs()), b.max((m[1] - c[1]).abs())))
}

// Measured (12 state events): 9.8e-12 m and 7.2e-10 J, as the plant crate's own RK4 host; the
// bounds leave a margin of 10 and stay far inside the requirement (1e-6 m).
const MAX_DX1: f64 = 1e-10;
const MAX_DX3: f64 = 1e-8;

#[test]
fn fmi2_model_exchange_follows_co_simulation() {
    let md = md();
    let cs = co_simulation(&md);
    assert_eq!(cs.iter().map(|r| r[0]).fold(0.0, f64::max), 0.025, "the upper stop is reached");
    assert_eq!(cs.iter().map(|r| r[0]).fold(1.0, f64::min), 0.0, "the lower stop is reached");
    let imp = fmi::import::from_path::<Fmi2Import>(&common::fmu_path(ACTUATOR)).unwrap();
    let mut p = imp.instantiate_me("me", false, true).unwrap();
    let mut n = [0.0; 3];
    p.get_nominals_of_continuous_states(&mut n).unwrap();
    assert!(n.iter().all(|v| *v > 0.0), "{n:?}");
    let (me, events) = model_exchange(&mut p, &md);
    let (dx1, dx3) = max_errors(&me, &cs);
    println!("fmi crate, FMI 2.0 ME (RK4 at 10 us, {events} state events) vs CS: max |dx1| = {dx1:e} m, max |dx3| = {dx3:e} J");
    assert!(events >= 3, "stops and releases located: {events}");
    assert!(dx1 < MAX_DX1 && dx3 < MAX_DX3, "max |dx1| = {dx1:e} m, max |dx3| = {dx3:e} J");
}

#[test]
fn fmi3_model_exchange_follows_co_simulation() {
    use fmi::fmi3::import::Fmi3Import;
    let md = md();
    let cs = co_simulation(&md);
    let dir = tempfile::tempdir().unwrap();
    let imp: Fmi3Import = common::import3(ACTUATOR, dir.path());
    let mut p = fmi::fmi3::Fmi3Model::instantiate_me(&imp, "me", false, true).unwrap();
    let (me, events) = model_exchange(&mut p, &md);
    let (dx1, dx3) = max_errors(&me, &cs);
    println!("fmi crate, FMI 3.0 ME (RK4 at 10 us, {events} state events) vs CS: max |dx1| = {dx1:e} m, max |dx3| = {dx3:e} J");
    assert!(events >= 3, "stops and releases located: {events}");
    assert!(dx1 < MAX_DX1 && dx3 < MAX_DX3, "max |dx1| = {dx1:e} m, max |dx3| = {dx3:e} J");
}
