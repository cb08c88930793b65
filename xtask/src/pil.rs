//! `cargo xtask pil`: processor-in-the-loop test of the ECU firmware (`ecu/`) under QEMU.
//!
//! Twice: for the product firmware (the controller in f32, the M4F's hardware float) against the
//! controller FMU with `precision = 1` (single), and for the `f64` feature build against the
//! FMU's default double precision; then the two builds' step costs side by side, and the f32
//! build's worst step, flash and RAM against the budgets (a failure if over).
//!
//! 1. Package the FMUs (`cargo xtask package`; `cargo xtask test` has done so already).
//! 2. Record, with fmpy (`python -m clutchsim.pil_traces`, python/clutchsim/pil_traces.py),
//!    closed-loop runs of the controller FMU with the actuator FMU: the clutch sequence with the
//!    nominal plant, the same with a load-model error (plant Kl, Ll, Ml × 1.25, controller
//!    nominal), the adaptive controller over two sequences with a load error and sensor noise
//!    (it learns), and the PWM + PID baseline. Each trace's header names the firmware preset
//!    (`clutch_ecu::Preset`) that matches the FMU's parameters; a fifth trace runs the adaptive
//!    controller with its 30 ms reference preview. Per sample: t, position_ref, position, pressure,
//!    position_ref_preview as raw f64 bits (`traceK.bin`), and the FMU's valve/mode/fault outputs (`expectedK.bin`).
//! 3. Build the `pil` firmware image (`ecu/`, thumbv7em-none-eabihf, release) and run it under
//!    `qemu-system-arm -machine mps2-an386 -icount shift=3` in the trace directory; it reads
//!    the traces by semihosting and writes `decisionsK.bin`.
//! 4. Compare sample by sample: valve (supply/exhaust), mode, fault code and fault flag must be
//!    identical, and so must the bits of the velocity estimate and of x3 (continuous state, not
//!    only decisions); print the first difference with both sides' values. Print the timing figures.
//!
//! Files go to `$CARGO_TARGET_DIR/pil/{f32,f64}` (default `target/pil/...`). Uses only std.

use std::collections::BTreeMap;
use super::run;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Instructions per SysTick count under `-icount shift=3` (8 ns/instruction, SysTick 25 MHz);
/// the firmware measures it too (`calibration_*`) and the run checks that.
const QEMU_ICOUNT_SHIFT: &str = "3";
const QEMU_TIMEOUT: Duration = Duration::from_secs(900);

struct Sample {
    t: f64,
    position_ref: f64,
    position: f64,
    pressure: f64,
}

/// One sample's result: (valve code, mode, fault code, fault flag or ECU fault bits), and the
/// bits of the controller's velocity estimate and x3 (widened to f64; they carry the velocity
/// filter's and the x3 path's state, so the continuous state is compared bit for bit too).
#[derive(Clone, Copy)]
struct Decision {
    d: [u8; 4],
    velocity_est: u64,
    x3_est: u64,
}

/// Decision record length: 4 codes + 2 f64.
const DECISION: usize = 20;

fn read(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))
}

fn header(bytes: &[u8], magic: &[u8; 8], path: &Path) -> Result<usize, String> {
    if bytes.len() < 16 || &bytes[..8] != magic {
        return Err(format!("{}: bad header", path.display()));
    }
    Ok(u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize)
}

/// The samples of a trace file and its firmware preset code.
fn read_trace(path: &Path) -> Result<(Vec<Sample>, u32), String> {
    let b = read(path)?;
    let n = header(&b, b"CLTRACE2", path)?;
    let preset = u32::from_le_bytes(b[12..16].try_into().expect("a 16-byte header"));
    if b.len() != 16 + 40 * n {
        return Err(format!("{}: {} bytes for {n} records", path.display(), b.len()));
    }
    let f = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"));
    let samples = (0..n)
        .map(|i| {
            let o = 16 + 40 * i;
            Sample { t: f(o), position_ref: f(o + 8), position: f(o + 16), pressure: f(o + 24) }
        })
        .collect();
    Ok((samples, preset))
}

fn read_decisions(path: &Path, magic: &[u8; 8]) -> Result<Vec<Decision>, String> {
    let b = read(path)?;
    let n = header(&b, magic, path)?;
    if b.len() != 16 + DECISION * n {
        return Err(format!("{}: {} bytes for {n} records", path.display(), b.len()));
    }
    let u = |o: usize| u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"));
    Ok((0..n)
        .map(|i| {
            let o = 16 + DECISION * i;
            Decision { d: b[o..o + 4].try_into().expect("4 bytes"), velocity_est: u(o + 4), x3_est: u(o + 12) }
        })
        .collect())
}


fn valve_name(code: u8) -> &'static str {
    match code {
        0 => "Closed",
        1 => "Supply",
        2 => "Exhaust",
        255 => "BOTH OPEN",
        _ => "?",
    }
}

fn mode_name(code: u8) -> &'static str {
    match code {
        0 => "Deactivated",
        1 => "Local",
        2 => "Global",
        3 => "Fault",
        4 => "Pwm",
        _ => "?",
    }
}

/// Run QEMU with a wall-clock limit; returns (success, stdout).
fn qemu(elf: &Path, dir: &Path) -> Result<(bool, String), String> {
    let mut cmd = Command::new("qemu-system-arm");
    cmd.args(["-cpu", "cortex-m4", "-machine", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none"])
        .args(["-icount", &format!("shift={QEMU_ICOUNT_SHIFT},sleep=off")])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(elf)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped());
    eprintln!("+ (cd {}; {cmd:?})", dir.display());
    let mut child = cmd.spawn().map_err(|e| format!("cannot start qemu-system-arm: {e}"))?;
    let mut stdout = child.stdout.take().ok_or("no qemu stdout")?;
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stdout, &mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            break st;
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("qemu did not finish within {} s", QEMU_TIMEOUT.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = reader.join().map_err(|_| "qemu stdout reader panicked")?;
    eprintln!("  qemu finished in {:.1} s (wall), {status}", start.elapsed().as_secs_f64());
    Ok((status.success(), out))
}

fn stats(out: &str) -> Vec<BTreeMap<String, String>> {
    out.lines()
        .filter_map(|l| l.strip_prefix("STAT "))
        .map(|l| {
            l.split_whitespace()
                .filter_map(|kv| kv.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())))
                .collect()
        })
        .collect()
}

fn num(m: &BTreeMap<String, String>, k: &str) -> Result<f64, String> {
    m.get(k).and_then(|v| v.parse::<f64>().ok()).ok_or_else(|| format!("firmware output lacks {k}"))
}

/// The firmware builds the PIL runs: name, extra cargo arguments, and the ClutchController FMU's
/// `precision` parameter that computes the same arithmetic. Both build in `ecu/target`: the `f64`
/// feature is the firmware crate's own, so its dependencies (clutch-control, nalgebra, cortex-m,
/// for the target and for the build script) are shared, and each build's images are used
/// (measured, run) before the next build replaces them.
struct Build {
    name: &'static str,
    features: &'static [&'static str],
    precision: u8,
}

const BUILDS: [Build; 2] = [
    // The product: the M4F's single-precision FPU.
    Build { name: "f32", features: &[], precision: 1 },
    // For comparison (and a double-precision FPU): f64 in software on the M4F.
    Build { name: "f64", features: &["--features", "f64"], precision: 0 },
];

/// Step-cost budget [instructions] of the f32 product build: 10 % of a 1 ms period at 100 MHz,
/// at one instruction per cycle. QEMU's -icount makes the count deterministic.
const STEP_BUDGET: f64 = 10_000.0;
/// Flash and static RAM budgets [bytes] of the release image `ecu`.
const FLASH_BUDGET: u64 = 64 * 1024;
/// Worst-step budgets [instructions] of the f32 build per firmware preset (`clutch_ecu::Preset`
/// code), tighter than [`STEP_BUDGET`]: what the presets cost now, with a little room, so that a
/// change that makes the step dearer is noticed and re-budgeted on purpose. The paper's laws
/// (default preset) and the tuned adaptive controller (measured: 1 260 and 2 925, docs/results.md).
const PRESET_BUDGETS: &[(u32, &str, f64)] = &[(0, "the paper's laws", 1_300.0), (1, "the adaptive preset", 3_000.0)];
const RAM_BUDGET: u64 = 8 * 1024;

/// Per build: (mean, max) instructions per step over all traces, and the image sizes.
struct Figures {
    mean: f64,
    max: f64,
    boot: f64,
    flash: Option<u64>,
    ram: Option<u64>,
}

/// The PIL test (see the module docs).
pub fn pil(root: &Path, package_first: bool) -> Result<(), String> {
    // 1. FMUs (and the venv with fmpy).
    if package_first {
        super::package(true, true)?;
    }
    let mut failures = vec![];
    let mut figures = vec![];
    for b in &BUILDS {
        println!("== firmware build {} (ClutchController FMU with precision = {}) ==", b.name, b.precision);
        match pil_build(root, b, &mut failures) {
            Ok(f) => figures.push((b.name, f)),
            Err(e) => failures.push(format!("{}: {e}", b.name)),
        }
    }
    // Side by side, from this one run.
    println!("step cost on the target (instructions, QEMU -icount; 1 instruction/cycle at 100 MHz: 10 000 = 10 % of 1 ms):");
    for (name, f) in &figures {
        let size = |v: Option<u64>| v.map_or("?".to_string(), |v| v.to_string());
        println!(
            "  {name}: mean {:.0}, max {:.0}; boot (Controller from the build-time eps table) {:.0}; release image flash {} B, static RAM {} B",
            f.mean, f.max, f.boot, size(f.flash), size(f.ram)
        );
    }
    for (name, f) in &figures {
        super::figures::record(
            "pil_build",
            serde_json::json!({"build": name, "mean": f.mean, "max": f.max, "boot": f.boot, "flash": f.flash, "ram": f.ram}),
        )?;
    }
    let presets: Vec<_> = PRESET_BUDGETS.iter().map(|(_, what, budget)| serde_json::json!({"what": what, "budget": budget})).collect();
    super::figures::record(
        "pil_budgets",
        serde_json::json!({"step": STEP_BUDGET, "flash": FLASH_BUDGET, "ram": RAM_BUDGET, "presets": presets}),
    )?;
    if let [(_, a), (_, b)] = figures.as_slice() {
        println!("  f64/f32 ratio: mean {:.1}x, max {:.1}x", b.mean / a.mean, b.max / a.max);
    }
    if let Some((_, f)) = figures.iter().find(|(n, _)| *n == BUILDS[0].name) {
        if f.max >= STEP_BUDGET {
            failures.push(format!("f32 build: worst step {:.0} instructions, budget {STEP_BUDGET:.0}", f.max));
        }
        match (f.flash, f.ram) {
            (Some(flash), Some(ram)) if flash < FLASH_BUDGET && ram < RAM_BUDGET => {}
            (Some(flash), Some(ram)) => failures.push(format!("f32 build: image {flash} B flash / {ram} B RAM over the budget")),
            _ => failures.push("f32 build: no image size (neither llvm-size nor size ran): the flash and RAM budgets are unchecked".into()),
        }
    }
    if failures.is_empty() {
        println!("PIL passed: both firmware builds make the controller FMU's decisions in every sample");
        Ok(())
    } else {
        Err(format!("PIL failed:\n  {}", failures.join("\n  ")))
    }
}

/// Flash (text + data) and static RAM (data + bss) of an ELF, from `llvm-size` (or GNU `size`).
fn image_size(elf: &Path) -> Option<(u64, u64)> {
    let out = ["llvm-size", "size"].iter().find_map(|tool| Command::new(tool).arg(elf).output().ok().filter(|o| o.status.success()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let row: Vec<u64> = text.lines().nth(1)?.split_whitespace().take(3).filter_map(|v| v.parse().ok()).collect();
    match row.as_slice() {
        [t, d, b] => Some((t + d, d + b)),
        _ => None,
    }
}

/// cargo in the firmware's own workspace (`ecu/`, with its own .cargo/config.toml: target,
/// runner, flags) and target dir `target_dir`; the host's flag and target overrides removed.
pub fn ecu_cargo(root: &Path, target_dir: &Path) -> Command {
    let mut c = super::cargo();
    c.current_dir(root.join("ecu"))
        .env("CARGO_TARGET_DIR", target_dir)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET");
    c
}

/// One firmware build: record the traces with the FMU at the build's precision, run the image
/// under QEMU, compare. Differences go to `failures`; the figures are returned.
fn pil_build(root: &Path, b: &Build, failures: &mut Vec<String>) -> Result<Figures, String> {
    let dir = super::target_dir().join("pil").join(b.name);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for entry in std::fs::read_dir(&dir).map_err(|e| e.to_string())? {
        let p = entry.map_err(|e| e.to_string())?.path();
        if p.extension().is_some_and(|e| e == "bin") {
            std::fs::remove_file(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        }
    }
    let py = super::python()?;

    // 2. Record the traces.
    println!("{} build: recording the FMU's traces with fmpy (precision = {}) in {}", b.name, b.precision, dir.display());
    run(Command::new(&py).current_dir(root).args(["-m", "clutchsim.pil_traces"]).arg(&dir).arg(b.precision.to_string()))?;

    // 3. Firmware.
    println!("{} build: building the firmware image", b.name);
    let ecu_target = root.join("ecu/target");
    run(ecu_cargo(root, &ecu_target).args(["build", "--release", "--bins"]).args(b.features))?;
    let release = ecu_target.join("thumbv7em-none-eabihf/release");
    let size = image_size(&release.join("ecu"));
    let elf = release.join("pil");
    println!("{} build: running the firmware under QEMU on every trace (a minute or more)", b.name);
    let (ok, out) = qemu(&elf, &dir)?;
    for l in out.lines() {
        println!("  fw| {l}");
    }
    if !ok {
        return Err("the PIL firmware reported a failure (see its output above)".into());
    }
    let st = stats(&out);
    let find = |k: &str| st.iter().find(|m| m.contains_key(k)).ok_or_else(|| format!("firmware output lacks {k}"));
    let cal = find("calibration_ticks")?;
    let instr_per_tick = num(cal, "calibration_instructions")? / num(cal, "calibration_ticks")?;
    let new_ticks = num(find("controller_new_ticks")?, "controller_new_ticks")?;
    let (mut sum, mut steps, mut max) = (0.0, 0.0, 0.0f64);

    // 4. Compare.
    println!("{} build: comparing the firmware's decisions with the FMU's, sample by sample", b.name);
    let mut k = 0;
    loop {
        let tpath = dir.join(format!("trace{k}.bin"));
        if !tpath.exists() {
            break;
        }
        let case = std::fs::read_to_string(dir.join(format!("case{k}.txt"))).unwrap_or_default();
        let (trace, preset) = read_trace(&tpath)?;
        let exp = read_decisions(&dir.join(format!("expected{k}.bin")), b"CLEXPEC2")?;
        let fw = read_decisions(&dir.join(format!("decisions{k}.bin")), b"CLDECID2")?;
        println!("trace {k}: {}", case.trim());
        if exp.len() != trace.len() || fw.len() != trace.len() {
            failures.push(format!("{}: trace {k}: {} samples, FMU {} decisions, firmware {}", b.name, trace.len(), exp.len(), fw.len()));
            k += 1;
            continue;
        }
        let mut first = None;
        let mut differ = 0;
        let mut switches = 0;
        let mut modes = [0usize; 5];
        for i in 0..trace.len() {
            let (e, f, ev, fv) = (exp[i].d, fw[i].d, exp[i], fw[i]);
            // Firmware byte 3 holds the ECU fault bits; the FMU's fault flag is the controller's.
            let fw_fault = u8::from(f[3] != 0);
            let same = e[0] == f[0] && e[1] == f[1] && e[2] == f[2] && e[3] == fw_fault
                && ev.velocity_est == fv.velocity_est
                && ev.x3_est == fv.x3_est;
            if !same {
                differ += 1;
                first.get_or_insert(i);
            }
            if i > 0 && exp[i - 1].d[0] != e[0] {
                switches += 1;
            }
            if let Some(m) = modes.get_mut(e[1] as usize) {
                *m += 1;
            }
        }
        let st_k = st.iter().find(|m| m.get("trace").map(String::as_str) == Some(&k.to_string()));
        if st_k.is_none() {
            failures.push(format!("{}: trace {k}: the firmware printed no STAT line (no step cost measured)", b.name));
        }
        if let Some(m) = st_k {
            let mean = num(m, "step_ticks_mean_x100")? / 100.0;
            let n = num(m, "steps")?;
            sum += mean * instr_per_tick * n;
            steps += n;
            let worst = num(m, "step_ticks_max")? * instr_per_tick;
            max = max.max(worst);
            for (_, what, budget) in PRESET_BUDGETS.iter().filter(|(p, _, _)| *p == preset && b.name == BUILDS[0].name) {
                if worst > *budget {
                    failures.push(format!("{} build, trace {k}: worst step of {what} {worst:.0} instructions, budget {budget:.0}", b.name));
                }
            }
            let preset_name = clutch_control::Config::PRESETS.get(preset as usize).map_or("?", |p| p.0);
            super::figures::record(
                "pil_trace",
                serde_json::json!({"build": b.name, "trace": k, "case": case.trim(), "preset": preset_name,
                                   "samples": trace.len(), "mean": mean * instr_per_tick, "max": worst, "identical": first.is_none()}),
            )?;
            println!(
                "  step on the target: mean {:.0} / min {:.0} / max {:.0} instructions; overruns {}; ECU fault history 0x{:02x}",
                mean * instr_per_tick,
                num(m, "step_ticks_min")? * instr_per_tick,
                num(m, "step_ticks_max")? * instr_per_tick,
                num(m, "overruns")?,
                num(m, "fault_history")? as u32
            );
        }
        println!(
            "  {} samples, valve state changes {switches}, FMU modes: Deactivated {} Local {} Global {} Fault {} Pwm {}",
            trace.len(),
            modes[0],
            modes[1],
            modes[2],
            modes[3],
            modes[4]
        );
        match first {
            None => println!(
                "  PIL: identical: valve, mode, fault code, fault flag and the bits of velocity_est and x3_est equal in all {} samples",
                trace.len()
            ),
            Some(i) => {
                let (s, e, f) = (&trace[i], exp[i].d, fw[i].d);
                let (ev, fv) = (exp[i], fw[i]);
                let msg = format!(
                    "{} build, trace {k}: {differ} of {} samples differ; first at sample {i}, t = {} s, position_ref = {:e} m, position = {:e} m, pressure = {:e} Pa\n    \
                     FMU:      valve {} mode {} fault_code {} fault {} velocity_est {:e} x3_est {:e}\n    \
                     firmware: valve {} mode {} fault_code {} ECU fault bits 0x{:02x} velocity_est {:e} x3_est {:e}",
                    b.name,
                    trace.len(),
                    s.t,
                    s.position_ref,
                    s.position,
                    s.pressure,
                    valve_name(e[0]),
                    mode_name(e[1]),
                    e[2],
                    e[3],
                    f64::from_bits(ev.velocity_est),
                    f64::from_bits(ev.x3_est),
                    valve_name(f[0]),
                    mode_name(f[1]),
                    f[2],
                    f[3],
                    f64::from_bits(fv.velocity_est),
                    f64::from_bits(fv.x3_est)
                );
                println!("  PIL: DIFFERENT: {msg}");
                failures.push(msg);
            }
        }
        k += 1;
    }
    if k == 0 {
        return Err("no trace was recorded".into());
    }
    println!(
        "  boot: {:.3e} instructions ({:.1} ms at 100 MHz if 1 instruction/cycle); SysTick calibration {instr_per_tick:.3} instructions/count",
        new_ticks * instr_per_tick,
        new_ticks * instr_per_tick / 100e3
    );
    Ok(Figures { mean: sum / steps.max(1.0), max, boot: new_ticks * instr_per_tick, flash: size.map(|s| s.0), ram: size.map(|s| s.1) })
}
