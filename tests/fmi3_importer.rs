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

use common::{ModelDescription, Wiring, ACTUATOR, CONTROLLER};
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

fn md2(imp: &Fmi2Import) -> ModelDescription {
    ModelDescription::parse(&std::fs::read_to_string(imp.archive_path().join("modelDescription.xml")).unwrap())
}

/// The loop's value references, from the 2.0 descriptions (the same in both versions:
/// test_fmi3.py): the host's wiring and the controller's flow_cmd.
fn wiring(ci: &Fmi2Import, pi: &Fmi2Import) -> (Wiring, u32) {
    let (cmd, pmd) = (md2(ci), md2(pi));
    (Wiring::new(&cmd.shared, &pmd.shared), cmd.vr("flow_cmd"))
}

/// (plant position_true, controller flow_cmd) per step, as bits.
type Trace = Vec<(u64, u64)>;

fn loop_fmi2(ci: &Fmi2Import, pi: &Fmi2Import, (w, c_flow): (Wiring, u32)) -> Trace {
    let mut c = ci.instantiate_cs("controller", false, true).unwrap();
    let mut p = pi.instantiate_cs("actuator", false, true).unwrap();
    let Wiring { c_ref, c_pos, c_pres, c_supply: c_sup, c_exhaust: c_exh, p_pos, p_pres, p_true, p_supply: p_sup, p_exhaust: p_exh, .. } = w;
    c.setup_experiment(None, 0.0, None).unwrap();
    p.setup_experiment(None, 0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    p.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    p.exit_initialization_mode().unwrap();
    let mut trace = vec![];
    for i in 0..N {
        let t = f64::from(i) * H;
        let mut y = [0.0; 3];
        p.get_real(&[p_pos, p_pres, p_true], &mut y).unwrap();
        c.set_real(&[c_pos, c_pres, c_ref], &[y[0], y[1], reference(t)]).unwrap();
        c.do_step(t, H, true).unwrap();
        let mut v = [0; 2];
        c.get_boolean(&[c_sup, c_exh], &mut v).unwrap();
        let mut w = [0.0];
        c.get_real(&[c_flow], &mut w).unwrap();
        p.set_boolean(&[p_sup, p_exh], &v).unwrap();
        p.do_step(t, H, true).unwrap();
        trace.push((y[2].to_bits(), w[0].to_bits()));
    }
    trace
}

fn loop_fmi3((w, c_flow): (Wiring, u32)) -> Trace {
    let dir = tempfile::tempdir().unwrap();
    let ci = common::import3(CONTROLLER, dir.path());
    let pi = common::import3(ACTUATOR, dir.path());
    // the importer's own parse of the 3.0 description
    assert_eq!(ci.model_description().fmi_version, "3.0");
    let token = &ci.model_description().instantiation_token;
    assert!(token.starts_with('{') && token.len() == 38, "{token}");
    let mut c = ci.instantiate_cs("controller", false, true, false, false, &[]).unwrap();
    let mut p = pi.instantiate_cs("actuator", false, true, false, false, &[]).unwrap();
    let Wiring { c_ref, c_pos, c_pres, c_supply: c_sup, c_exhaust: c_exh, p_pos, p_pres, p_true, p_supply: p_sup, p_exhaust: p_exh, .. } = w;
    c.enter_initialization_mode(None, 0.0, None).unwrap();
    p.enter_initialization_mode(None, 0.0, None).unwrap();
    c.exit_initialization_mode().unwrap();
    p.exit_initialization_mode().unwrap();
    let mut trace = vec![];
    for i in 0..N {
        let t = f64::from(i) * H;
        let mut y = [0.0; 3];
        p.get_float64(&[p_pos, p_pres, p_true], &mut y).unwrap();
        c.set_float64(&[c_pos, c_pres, c_ref], &[y[0], y[1], reference(t)]).unwrap();
        let (mut ev, mut term, mut early, mut last) = (true, true, true, 0.0);
        c.do_step(t, H, true, &mut ev, &mut term, &mut early, &mut last).unwrap();
        assert!(!ev && !term && !early && last == t + H);
        let mut v = [false; 2];
        c.get_boolean(&[c_sup, c_exh], &mut v).unwrap();
        let mut w = [0.0];
        c.get_float64(&[c_flow], &mut w).unwrap();
        p.set_boolean(&[p_sup, p_exh], &v).unwrap();
        p.do_step(t, H, true, &mut ev, &mut term, &mut early, &mut last).unwrap();
        trace.push((y[2].to_bits(), w[0].to_bits()));
    }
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
