//! The FMI 2.0 Co-Simulation host (the `cosim_host` library) as a program: the ClutchController +
//! ClutchActuator pair over the clutch sequence, every communication point printed.
//!
//! `cosim-host <controller-dir> <actuator-dir> [--load-error E] [--t-end T] [--step H]`
//!
//! Each directory is an extracted FMU (`modelDescription.xml`, `binaries/<platform>/<id>.<ext>`);
//! the binary of the platform this host was built for is loaded (`linux64/*.so` or `win64/*.dll`),
//! so the same source, built natively and for `x86_64-pc-windows-gnu` (run under Wine), drives
//! either binary. The GUID, the modelIdentifier and every value reference come from the XML, by
//! variable name; nothing is hard-coded but the names.
//!
//! The closed loop is the one of `python/clutchsim/master.py` (Gauss-Seidel: the controller reads the
//! plant outputs at t and `position_ref(t)` of the clutch sequence (`clutch_plant::sequence`) and steps first, then the plant
//! receives the valve commands and steps). Every communication point prints one line on stdout:
//! the step index, every Real as the hex bit pattern of the f64, the Integers and the Booleans, so
//! two traces are equal exactly when the runs are equal to the last bit. FMU log messages go to
//! stderr.

use clutch_plant::sequence::reference;
use cosim_host::{Fmu, Inst, Pair};
use std::path::PathBuf;

/// The plant outputs recorded, as in clutchsim.master.PLANT_SIGNALS.
const PLANT_REALS: &[&str] = &["position", "velocity", "pressure", "x3", "mass_flow", "position_true", "pressure_true"];
/// The controller outputs recorded, as in clutchsim.master.
const CONTROLLER_REALS: &[&str] = &["flow_cmd", "V1", "V2", "velocity_est", "x3_est", "eps"];
const CONTROLLER_INTS: &[&str] = &["mode", "switch_count", "fault_code"];
const CONTROLLER_BOOLS: &[&str] = &["valve_supply", "valve_exhaust", "fault"];
type Res<T = ()> = Result<T, String>;

struct Options {
    controller: PathBuf,
    actuator: PathBuf,
    load_error: f64,
    t_end: f64,
    h: f64,
}

fn parse_args() -> Res<Options> {
    let usage = "usage: cosim-host <controller-fmu-dir> <actuator-fmu-dir> [--load-error E] [--t-end T] [--step H]";
    let mut dirs = vec![];
    let (mut load_error, mut t_end, mut h) = (0.0, 3.0, 1e-3);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut num = |what: &str| -> Res<f64> {
            args.next().and_then(|v| v.parse().ok()).ok_or(format!("{what} needs a number\n{usage}"))
        };
        match a.as_str() {
            "--load-error" => load_error = num("--load-error")?,
            "--t-end" => t_end = num("--t-end")?,
            "--step" => h = num("--step")?,
            "-h" | "--help" => return Err(usage.into()),
            s if s.starts_with("--") => return Err(format!("unknown option {s}\n{usage}")),
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    let [controller, actuator]: [PathBuf; 2] = dirs.try_into().map_err(|_| usage.to_string())?;
    Ok(Options { controller, actuator, load_error, t_end, h })
}

fn run(o: &Options) -> Res {
    let ctrl_fmu = Fmu::load(&o.controller)?;
    let act_fmu = Fmu::load(&o.actuator)?;
    let n = (o.t_end / o.h).round() as usize;
    let h = o.h;
    let vrs = |f: &Fmu, names: &[&str]| names.iter().map(|name| f.vr(name)).collect::<Vec<u32>>();
    let plant_out = vrs(&act_fmu, PLANT_REALS);
    let (ctrl_reals, ctrl_ints, ctrl_bools) =
        (vrs(&ctrl_fmu, CONTROLLER_REALS), vrs(&ctrl_fmu, CONTROLLER_INTS), vrs(&ctrl_fmu, CONTROLLER_BOOLS));
    let mut pair = Pair::instantiate(&ctrl_fmu, &act_fmu, "cosim-host");
    // The plant's load, the paper's appendix clutch load (eq. 17), scaled by 1 + e (the
    // controller keeps the nominal model).
    if o.load_error != 0.0 {
        let nominal = clutch_plant::Params::default();
        for (k, v) in [("Kl", nominal.Kl), ("Ll", nominal.Ll), ("Ml", nominal.Ml)] {
            pair.plant.must(k, pair.plant.set_real(&[act_fmu.vr(k)], &[v * (1.0 + o.load_error)]));
        }
    }
    // Starts at rest at the reference at t = 0.
    pair.init(reference(0.0), reference(0.0));

    // The header names the columns, nothing else (the Reals are hex bit patterns of the f64).
    println!(
        "# step {} | {} | {} | {}",
        PLANT_REALS.join(" "),
        CONTROLLER_REALS.join(" "),
        CONTROLLER_INTS.join(" "),
        CONTROLLER_BOOLS.join(" ")
    );
    let hex = |v: Vec<f64>| v.iter().map(|x| format!(" {:016x}", x.to_bits())).collect::<String>();
    let ctrl_part = |c: &Inst| {
        let ints: String = c.integers(&ctrl_ints).iter().map(|v| format!(" {v}")).collect();
        let bools: String = c.booleans(&ctrl_bools).iter().map(|v| format!(" {v}")).collect();
        format!("{} |{ints} |{bools}", hex(c.reals(&ctrl_reals)))
    };
    let mut last = String::new();
    for i in 0..n {
        // Row i: the plant at t_i and the controller's decision from that sample.
        let plant = hex(pair.plant.reals(&plant_out));
        pair.step_controller(i as u64, h, reference(i as f64 * h));
        last = ctrl_part(&pair.ctrl);
        println!("{i:5}{plant} |{last}");
        pair.step_plant(i as u64, h);
    }
    // The last row repeats the previous command, as clutchsim.master does.
    println!("{n:5}{} |{last}", hex(pair.plant.reals(&plant_out)));
    // The instances log every call (the host's instances have logging on); what is worth a
    // reader's attention is what did not return OK.
    for inst in [&pair.ctrl, &pair.plant] {
        for l in inst.sink.all().iter().filter(|l| l.status != cosim_host::OK) {
            eprintln!("[{}] {} ({}): {}", l.instance, cosim_host::status_name(l.status), l.category, l.text);
        }
    }
    Ok(())
}

fn main() {
    let result = parse_args().and_then(|o| run(&o));
    if let Err(e) = result {
        eprintln!("cosim-host: {e}");
        std::process::exit(1);
    }
}
