//! The FMI 3.0 archives through the independent `fmi` importer (its fmi3 feature): it parses the
//! shipped 3.0 modelDescription.xml with its own schema types, loads the binary from
//! binaries/x86_64-linux and calls it as an FMI 3.0 master would. The closed loop it runs must
//! equal, bit for bit, the same loop through its FMI 2.0 importer on the 2.0 archives.
//!
//! fmi-schema 0.8 (the importer's parser) refuses two things of the FMI 3.0 schema that our
//! descriptions use: it spells the BaseUnit attribute `K` in lower case, and it knows no `unit`
//! attribute on Float64. The test checks that these are the reasons it refuses the packaged
//! archive, and runs a copy with `K` lowered and the units dropped (metadata only: the binary,
//! the token and every value reference stay as packaged).

mod common;

use common::{Wiring, ACTUATOR, CONTROLLER};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model, GetSet as _};
use fmi::traits::FmiImport;

const H: f64 = 1e-3;
const N: u32 = 400;

fn reference(t: f64) -> f64 {
    if t < 0.05 - 1e-9 {
        0.010
    } else {
        0.016
    }
}


/// The loop's value references, from the 2.0 descriptions (the same in both versions:
/// test_fmi3.py): the host's wiring and the controller's flow_cmd.
fn wiring(ci: &Fmi2Import, pi: &Fmi2Import) -> (Wiring, u32) {
    let (cmd, pmd) = (common::read_description(ci.archive_path()), common::read_description(pi.archive_path()));
    (Wiring::new(&cmd, &pmd), cmd.vr("flow_cmd"))
}

/// (plant position_true, controller flow_cmd) per step, as bits.
type Trace = Vec<(u64, u64)>;

/// What the loop asks of a Co-Simulation instance, through either importer.
trait Cs {
    fn reals(&mut self, vr: &[u32], v: &mut [f64]);
    fn set_reals(&mut self, vr: &[u32], v: &[f64]);
    fn valves(&mut self, vr: [u32; 2]) -> [bool; 2];
    fn set_valves(&mut self, vr: [u32; 2], v: [bool; 2]);
    fn step(&mut self, t: f64);
}

impl Cs for fmi::fmi2::instance::InstanceCS {
    fn reals(&mut self, vr: &[u32], v: &mut [f64]) {
        self.get_real(vr, v).unwrap();
    }
    fn set_reals(&mut self, vr: &[u32], v: &[f64]) {
        self.set_real(vr, v).unwrap();
    }
    fn valves(&mut self, vr: [u32; 2]) -> [bool; 2] {
        let mut v = [0; 2];
        self.get_boolean(&vr, &mut v).unwrap();
        v.map(|b| b != 0)
    }
    fn set_valves(&mut self, vr: [u32; 2], v: [bool; 2]) {
        self.set_boolean(&vr, &v.map(i32::from)).unwrap();
    }
    fn step(&mut self, t: f64) {
        self.do_step(t, H, true).unwrap();
    }
}

impl Cs for fmi::fmi3::instance::InstanceCS {
    fn reals(&mut self, vr: &[u32], v: &mut [f64]) {
        self.get_float64(vr, v).unwrap();
    }
    fn set_reals(&mut self, vr: &[u32], v: &[f64]) {
        self.set_float64(vr, v).unwrap();
    }
    fn valves(&mut self, vr: [u32; 2]) -> [bool; 2] {
        let mut v = [false; 2];
        self.get_boolean(&vr, &mut v).unwrap();
        v
    }
    fn set_valves(&mut self, vr: [u32; 2], v: [bool; 2]) {
        self.set_boolean(&vr, &v).unwrap();
    }
    fn step(&mut self, t: f64) {
        let (mut ev, mut term, mut early, mut last) = (true, true, true, 0.0);
        self.do_step(t, H, true, &mut ev, &mut term, &mut early, &mut last).unwrap();
        assert!(!ev && !term && !early && last == t + H);
    }
}

/// The closed loop both versions run, from initialised instances.
fn closed_loop(c: &mut impl Cs, p: &mut impl Cs, (w, c_flow): (Wiring, u32)) -> Trace {
    let Wiring { c_ref, c_pos, c_pres, c_supply, c_exhaust, p_pos, p_pres, p_true, p_supply, p_exhaust, .. } = w;
    let mut trace = vec![];
    for i in 0..N {
        let t = f64::from(i) * H;
        let mut y = [0.0; 3];
        p.reals(&[p_pos, p_pres, p_true], &mut y);
        c.set_reals(&[c_pos, c_pres, c_ref], &[y[0], y[1], reference(t)]);
        c.step(t);
        let v = c.valves([c_supply, c_exhaust]);
        let mut w = [0.0];
        c.reals(&[c_flow], &mut w);
        p.set_valves([p_supply, p_exhaust], v);
        p.step(t);
        trace.push((y[2].to_bits(), w[0].to_bits()));
    }
    trace
}

fn loop_fmi2(ci: &Fmi2Import, pi: &Fmi2Import, wiring: (Wiring, u32)) -> Trace {
    let mut c = ci.instantiate_cs("controller", false, true).unwrap();
    let mut p = pi.instantiate_cs("actuator", false, true).unwrap();
    c.setup_experiment(None, 0.0, None).unwrap();
    p.setup_experiment(None, 0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    p.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    p.exit_initialization_mode().unwrap();
    closed_loop(&mut c, &mut p, wiring)
}

fn loop_fmi3(wiring: (Wiring, u32)) -> Trace {
    let dir = tempfile::tempdir().unwrap();
    let ci = common::import3(CONTROLLER, dir.path());
    let pi = common::import3(ACTUATOR, dir.path());
    // the importer's own parse of the 3.0 description
    assert_eq!(ci.model_description().fmi_version, "3.0");
    let token = &ci.model_description().instantiation_token;
    assert!(token.starts_with('{') && token.len() == 38, "{token}");
    let mut c = ci.instantiate_cs("controller", false, true, false, false, &[]).unwrap();
    let mut p = pi.instantiate_cs("actuator", false, true, false, false, &[]).unwrap();
    c.enter_initialization_mode(None, 0.0, None).unwrap();
    p.enter_initialization_mode(None, 0.0, None).unwrap();
    c.exit_initialization_mode().unwrap();
    p.exit_initialization_mode().unwrap();
    let trace = closed_loop(&mut c, &mut p, wiring);
    c.terminate().unwrap();
    p.terminate().unwrap();
    trace
}

#[test]
fn closed_loop_through_the_fmi3_importer_equals_fmi2() {
    let ci = fmi::import::from_path::<Fmi2Import>(&common::fmu_path(CONTROLLER)).unwrap();
    let pi = fmi::import::from_path::<Fmi2Import>(&common::fmu_path(ACTUATOR)).unwrap();
    let w = wiring(&ci, &pi);
    let t3 = loop_fmi3(w);
    let t2 = loop_fmi2(&ci, &pi, w);
    assert_eq!(t3, t2);
    let x_end = f64::from_bits(t3.last().unwrap().0);
    assert!((x_end - 0.016).abs() < 0.2e-3, "the loop reached the set point: {x_end}");
    println!("fmi crate: {N} steps of the FMI 3.0 pair equal the FMI 2.0 pair bit for bit; x1 = {x_end}");
}
