//! Project tasks: `cargo xtask package | export | demo | sweep | test | bench | pil | memcheck`.
//!
//! - `package`: release build of both FMU crates, one deterministic `.fmu` archive each in
//!   `target/fmu/` (FMI 2.0) and in `target/fmu/fmi3/` (FMI 3.0, the same binary, which exports
//!   both APIs), checked with `ldd` (C runtime only) and fmpy's `validate_fmu`; then `export`.
//! - `export`: the controller presets and the clutch scenarios as JSON in `target/fmu/`
//!   (presets.json, scenarios.json), which the Python package `clutchsim` loads.
//! - `demo`: package, then co-simulate the clutch sequence through fmpy and write `results/`.
//! - `test`: every test of the project (cargo tests, the packaged FMUs through the `fmi` importer,
//!   the fmpy suite, the thumbv7em build and its panic-freedom check).
//! - `bench`: the benchmarks of the control and plant crates, then what a master pays per FMI
//!   call (benches/cost.rs: plant doStep with the adaptive integrator against the fixed-step RK4
//!   reference, controller doStep, fmi2GetReal with one variable against none), as ratios.

mod export;
mod figures;
mod memcheck;
mod pil;
mod ssp;
mod win64;

use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(Parser)]
#[command(about = "clutch-fmu project tasks")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build both FMUs in release mode and write target/fmu/*.fmu
    Package {
        /// Skip fmpy's validate_fmu (it needs the Python venv)
        #[arg(long)]
        no_validate: bool,
        /// Skip the win64 DLLs (quick local builds; skipped anyway when the cross tools are missing)
        #[arg(long)]
        no_win64: bool,
    },
    /// Write the presets and scenarios as JSON next to the FMUs (target/fmu/presets.json, scenarios.json)
    Export,
    /// Package, then co-simulate the clutch sequence with fmpy and write results/ (CSV, PNG, table)
    Demo {
        /// Extra arguments for `python -m clutchsim.demo` (e.g. --law local --deactivation position --load-error 0.25)
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Run every test: cargo test, the packaged FMUs through the fmi crate, pytest, the MCU build
    Test,
    /// Run the benchmarks (controller step; plant throughput; per-call cost of the FMUs, as ratios)
    Bench,
    /// Processor-in-the-loop: the ECU firmware under QEMU against the controller FMU, sample by sample
    Pil,
    /// Run the bad-input harness and an fmpy co-simulation under valgrind memcheck
    Memcheck,
    /// Package with the win64 DLLs, then run the closed loop under wine against linux64, to the last bit
    Win64,
    /// Measure again and write docs/results.md: the commands of the named sections (all without a
    /// name), then the page from what they recorded (`python -m clutchsim.report`)
    Report {
        /// Sections to measure (sequence, fmpy, pil, ...; see python/clutchsim/report/sections.py), or
        /// --render (the page from docs/results/*.json as they are) or --check (is the page that?)
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Package, then run a Monte Carlo or grid campaign of co-simulations on Dask (`python -m clutchsim.sweep`)
    Sweep {
        /// Arguments for `python -m clutchsim.sweep` (e.g. --runs 64 --workers 2 --scheduler tcp://host:8786)
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

/// One FMU to package: its cargo package, modelIdentifier, shipped XML, and any documentation
/// generated from the model crate itself (so the page cannot drift from the code).
struct Fmu {
    package: &'static str,
    identifier: &'static str,
    xml: &'static str,
    /// The FMI 3.0 modelDescription.xml build.rs derived from the same source.
    xml3: &'static str,
    generated_doc: fn() -> String,
}

/// The controller's fault codes, from the control crate.
fn fault_code_table() -> String {
    let mut rows = String::from("<h2>Fault codes (output <code>fault_code</code>)</h2>\n<table><tr><th>code</th><th>meaning</th></tr>\n<tr><td>0</td><td>no fault</td></tr>\n");
    for code in 1.. {
        let Some(f) = clutch_control::FaultCode::from_i32(code) else { break };
        rows.push_str(&format!("<tr><td>{code}</td><td>{:?}: {}</td></tr>\n", f, xml_escape(f.description())));
    }
    rows + "</table>\n"
}

const FMUS: &[Fmu] = &[
    Fmu {
        package: "fmu-controller",
        identifier: "ClutchController",
        xml: clutch_fmu::generated::controller::MODEL_DESCRIPTION,
        xml3: clutch_fmu::generated::controller::MODEL_DESCRIPTION_FMI3,
        generated_doc: fault_code_table,
    },
    Fmu {
        package: "fmu-actuator",
        identifier: "ClutchActuator",
        xml: clutch_fmu::generated::actuator::MODEL_DESCRIPTION,
        xml3: clutch_fmu::generated::actuator::MODEL_DESCRIPTION_FMI3,
        generated_doc: String::new,
    },
];

type Res<T = ()> = Result<T, String>;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

fn run(cmd: &mut Command) -> Res {
    eprintln!("+ {cmd:?}");
    let status = cmd.status().map_err(|e| format!("cannot start {cmd:?}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{cmd:?} failed with {status}"))
    }
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

/// The repo's Python venv, created from the pinned requirements when missing or outdated, with
/// the project's Python package (python/clutchsim) installed in editable mode.
fn python() -> Res<PathBuf> {
    let root = root();
    let venv = root.join(".venv");
    let py = venv.join("bin/python");
    let req_path = root.join("tests/python/requirements.txt");
    let pyproject = root.join("python/pyproject.toml");
    let read = |p: &Path| std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()));
    let stamp_text = read(&req_path)? + &read(&pyproject)?;
    let stamp = venv.join("requirements.stamp");
    if py.exists() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(stamp_text.as_str()) {
        return Ok(py);
    }
    let system_python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    run(Command::new(&system_python).args(["-m", "venv"]).arg(&venv))?;
    let pip = || {
        let mut c = Command::new(&py);
        c.args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check"]);
        c
    };
    run(pip().arg("-r").arg(&req_path))?;
    // The dependencies are pinned above; the package adds none of its own.
    run(pip().args(["--no-deps", "--no-build-isolation", "-e"]).arg(root.join("python")))?;
    std::fs::write(&stamp, stamp_text).map_err(|e| e.to_string())?;
    Ok(py)
}

/// A self-contained HTML page: what the FMU is, the paper, our readings, every variable.
fn documentation(fmu: &Fmu) -> Res<String> {
    let prose_path = root().join("modelDescription").join(format!("{}.html", fmu.identifier));
    let prose = std::fs::read_to_string(&prose_path).map_err(|e| format!("{}: {e}", prose_path.display()))?;
    let md = model_description::ModelDescription::parse(fmu.xml).map_err(|e| format!("{}: {e}", fmu.identifier))?;
    let mut rows = String::new();
    for v in &md.variables {
        let t = |k: &str| xml_escape(v.type_attr(k).unwrap_or_default());
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            xml_escape(&v.name),
            v.value_reference,
            xml_escape(v.element.attr("causality").unwrap_or_default()),
            v.ty.name(),
            t("unit"),
            t("start"),
            t("min"),
            t("max"),
            xml_escape(&v.description),
        ));
    }
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{id}</title>\n<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto;line-height:1.4}}table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 6px;font-size:90%;vertical-align:top}}</style></head><body>\n<h1>{id}</h1>\n{prose}\n{generated}<h2>Variables</h2>\n<table><tr><th>name</th><th>vr</th><th>causality</th><th>type</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>meaning</th></tr>\n{rows}</table>\n</body></html>\n",
        id = fmu.identifier,
        generated = (fmu.generated_doc)(),
    ))
}


/// Text escaped for an XML or HTML attribute or element.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Only the C runtime may be needed: the FMU must load in any host on any Linux.
fn check_ldd(so: &Path) -> Res {
    let out = Command::new("ldd").arg(so).output().map_err(|e| format!("ldd: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let allowed = ["linux-vdso", "libc.so", "libm.so", "libpthread.so", "libdl.so", "libgcc_s.so", "ld-linux", "librt.so"];
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if !allowed.iter().any(|a| line.starts_with(a) || line.contains(&format!("/{a}"))) {
            return Err(format!("{} needs {line}, which is not part of the C runtime", so.display()));
        }
    }
    Ok(())
}

fn zip_fmu(path: &Path, entries: &[(String, Vec<u8>, u32)]) -> Res {
    use zip::write::SimpleFileOptions;
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    for (name, data, mode) in entries {
        // Fixed time stamp and permissions, fixed order: the same input gives the same bytes.
        let options = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .compression_level(Some(9))
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(*mode);
        zip.start_file(name.as_str(), options).map_err(|e| e.to_string())?;
        zip.write_all(data).map_err(|e| e.to_string())?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    Ok(())
}

fn target_dir() -> PathBuf {
    std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| root().join("target"))
}

fn package(validate: bool, want_win64: bool) -> Res {
    let root = root();
    let mut build = cargo();
    build.args(["build", "--release"]);
    for f in FMUS {
        build.args(["-p", f.package]);
    }
    run(&mut build)?;
    let target = target_dir();
    let win64 = want_win64
        && match win64::available() {
            Ok(()) => true,
            Err(e) => {
                eprintln!("skipping win64: {e}");
                false
            }
        };
    if win64 {
        let packages: Vec<&str> = FMUS.iter().map(|f| f.package).collect();
        win64::build(&root, &target, &packages)?;
    }
    let out_dir = target.join("fmu");
    std::fs::create_dir_all(&out_dir).map_err(|e| e.to_string())?;
    let out_dir3 = out_dir.join("fmi3");
    std::fs::create_dir_all(&out_dir3).map_err(|e| e.to_string())?;
    let py = if validate { Some(python()?) } else { None };
    let validate_fmu = |fmu_path: &Path| -> Res {
        let Some(py) = &py else { return Ok(()) };
        run(Command::new(py).args(["-m", "clutchsim.validate"]).arg(fmu_path))
            .map_err(|_| format!("fmpy's validate_fmu reported problems in {}", fmu_path.display()))
    };
    for f in FMUS {
        let so = target.join("release").join(format!("lib{}.so", f.identifier));
        check_ldd(&so)?;
        let binary = std::fs::read(&so).map_err(|e| format!("{}: {e}", so.display()))?;
        let mut entries = vec![
            ("modelDescription.xml".to_string(), f.xml.as_bytes().to_vec(), 0o644),
            (format!("binaries/linux64/{}.so", f.identifier), binary, 0o755),
        ];
        if win64 {
            let dll = win64::dll_path(&target, f.identifier);
            win64::check_imports(&dll)?;
            win64::check_exports(&dll)?;
            entries.push(win64::archive_entry(&target, f.identifier)?);
        }
        entries.push(("documentation/index.html".to_string(), documentation(f)?.into_bytes(), 0o644));
        let fmu_path = out_dir.join(format!("{}.fmu", f.identifier));
        zip_fmu(&fmu_path, &entries)?;
        validate_fmu(&fmu_path)?;
        // FMI 3.0: the same binary and documentation under the 3.0 platform tuples.
        let mut entries3 = vec![("modelDescription.xml".to_string(), f.xml3.as_bytes().to_vec(), 0o644)];
        for (name, data, mode) in entries.into_iter().skip(1) {
            let name = name
                .replace("binaries/linux64/", "binaries/x86_64-linux/")
                .replace("binaries/win64/", "binaries/x86_64-windows/");
            entries3.push((name, data, mode));
        }
        let fmu3_path = out_dir3.join(format!("{}.fmu", f.identifier));
        zip_fmu(&fmu3_path, &entries3)?;
        validate_fmu(&fmu3_path)?;
        for p in [&fmu_path, &fmu3_path] {
            println!("wrote {} ({} bytes){}", p.display(), std::fs::metadata(p).map(|m| m.len()).unwrap_or(0), if validate { ", validated by fmpy" } else { "" });
        }
    }
    // The closed loop as an SSP 1.0 system, for tools that import systems rather than FMUs.
    let ssp_path = out_dir.join("ClutchSystem.ssp");
    ssp::write_ssp(&out_dir, &ssp_path, FMUS[0].xml, FMUS[1].xml)?;
    println!("wrote {}", ssp_path.display());
    export::export(&out_dir)
}

fn sweep(args: &[String]) -> Res {
    package(true, true)?;
    run(Command::new(python()?).current_dir(root()).args(["-m", "clutchsim.sweep"]).args(args))
}

fn report(args: &[String]) -> Res {
    if !args.iter().any(|a| a == "--render" || a == "--check") {
        package(true, true)?;
    }
    run(Command::new(python()?).current_dir(root()).args(["-m", "clutchsim.report"]).args(args))
}

fn win64_under_wine() -> Res {
    package(true, true)?;
    println!("{}", win64::compare_under_wine(&root(), &target_dir())?);
    Ok(())
}

fn demo(args: &[String]) -> Res {
    package(true, true)?;
    let py = python()?;
    run(Command::new(py).current_dir(root()).args(["-m", "clutchsim.demo"]).args(args))
}

/// `cargo test` of every crate but xtask (whose tests `cargo xtask test` runs in the dev profile),
/// in release; memcheck builds its test binaries with the same arguments, so they are reused.
const WORKSPACE_TESTS: &[&str] = &["test", "--workspace", "--exclude", "xtask", "--release"];

/// Wall and CPU time of each phase of `cargo xtask test`. The machine may be shared with other
/// builds, so CPU seconds (what this process and the children it waited for used, user + sys) tell
/// the cost of a phase better than its wall time alone.
#[derive(Default)]
struct Phases {
    /// (phase, wall s, CPU s, passed)
    rows: Vec<(&'static str, f64, f64, bool)>,
    /// Where the phases are recorded for `cargo xtask report ci` (figures::take_sink).
    sink: Option<String>,
}

/// User + sys CPU seconds of this process and of its waited-for children (getrusage).
fn cpu_seconds() -> f64 {
    let used = |who| {
        // SAFETY: getrusage only writes the rusage struct it is given.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(who, &mut u) } != 0 {
            return 0.0;
        }
        let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        s(u.ru_utime) + s(u.ru_stime)
    };
    used(libc::RUSAGE_SELF) + used(libc::RUSAGE_CHILDREN)
}

impl Phases {
    fn run(&mut self, name: &'static str, phase: impl FnOnce() -> Res) -> Res {
        let (t0, cpu0) = (std::time::Instant::now(), cpu_seconds());
        eprintln!("== phase: {name}");
        let result = phase();
        let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - cpu0);
        self.rows.push((name, wall, cpu, result.is_ok()));
        if let Some(path) = &self.sink {
            let row = serde_json::json!({"phase": name, "wall": wall, "cpu": cpu, "passed": result.is_ok()});
            figures::record_to(path, "test_phase", row)?;
        }
        result
    }

    fn table(&self) -> String {
        let width = self.rows.iter().map(|r| r.0.len()).max().unwrap_or(0).max("total".len());
        let mut t = format!("{:width$}  {:>7}  {:>7}\n", "phase", "wall s", "CPU s");
        for (name, wall, cpu, ok) in &self.rows {
            t += &format!("{name:width$}  {wall:7.1}  {cpu:7.1}{}\n", if *ok { "" } else { "  FAILED" });
        }
        let (wall, cpu) = self.rows.iter().fold((0.0, 0.0), |(w, c), r| (w + r.1, c + r.2));
        t + &format!("{:width$}  {wall:7.1}  {cpu:7.1}", "total")
    }
}

fn test() -> Res {
    // The phases are the figures of a test run; what the tests themselves measure is not recorded.
    let mut phases = Phases { sink: figures::take_sink(), ..Phases::default() };
    let result = test_phases(&mut phases);
    println!("cargo xtask test, time per phase:\n{}", phases.table());
    result
}

fn test_phases(phases: &mut Phases) -> Res {
    // Every tool the tests need is required: a missing one fails the run instead of skipping a check.
    win64::available()
        .and_then(|()| win64::wine().map(drop))
        .map_err(|e| format!("cargo xtask test needs the win64 toolchain and wine (scripts/setup.sh installs them): {e}"))?;
    phases.run("python venv", || python().map(drop))?;
    // Unit and integration tests of every crate; the integration tests in tests/ load the packaged
    // FMUs, so package first.
    phases.run("package (linux64 + win64, fmpy validation)", || package(true, true))?;
    phases.run("cargo test: build", || run(cargo().args(WORKSPACE_TESTS).arg("--no-run")))?;
    phases.run("cargo test: run", || run(cargo().args(WORKSPACE_TESTS)))?;
    // xtask's own tests in the dev profile `cargo xtask` was built in: its dependencies are
    // there already (in release they would be compiled once more, clap and zip among them).
    phases.run("xtask tests", || run(cargo().args(["test", "-p", "xtask"])))?;
    // No memory errors or leaks of ours: the bad-input harness and an fmpy run under valgrind.
    phases.run("valgrind memcheck", || memcheck::memcheck(&root()))?;
    // The win64 DLLs under wine against the linux64 .so files, to the last bit.
    phases.run("win64 under wine", || win64::compare_under_wine(&root(), &target_dir()).map(|s| println!("{s}")))?;
    phases.run("thumbv7em build, panic-freedom check", || {
        // The controller crate as it is built for the ECU: no_std on a Cortex-M4F, no panic path.
        run(cargo().args(["build", "-p", "clutch-control", "--target", "thumbv7em-none-eabihf", "--release"]))?;
        // The checker disassembles the rlib just built (its own cargo build finds it fresh)
        // instead of compiling the crate and nalgebra again in its default target/h-control.
        run(Command::new("bash").current_dir(root()).env("CARGO_TARGET_DIR", target_dir()).arg("control/check-panic-free.sh"))?;
        // ... and the checker catches a panic injected into the step.
        run(Command::new("bash").current_dir(root()).args(["control/check-panic-free.sh", "--self-test"]))
    })?;
    // The firmware's hardware-independent part (task, presets, calibration, trace format) on the host.
    phases.run("ecu host tests", || {
        run(pil::ecu_cargo(&root(), &root().join("ecu/target/host")).args(["test", "--lib", "--target", "x86_64-unknown-linux-gnu"]))
    })?;
    // The ECU demo image under QEMU (its runner): 200 periods with a stub ADC, a shorted pressure
    // channel in between; it exits non-zero unless the safe hold and the recovery took the
    // expected periods.
    phases.run("ecu demo under QEMU", || run(pil::ecu_cargo(&root(), &root().join("ecu/target")).args(["run", "--release", "--bin", "ecu"])))?;
    // The firmware on the same controller crate, under QEMU, against the packaged controller FMU.
    phases.run("PIL (QEMU against the FMU)", || pil::pil(&root(), false))?;
    phases.run("fmpy suite (pytest)", || {
        let py = python()?;
        // On every core (pytest-xdist), a file per worker at a time: the module-scoped fixtures
        // (one Dask cluster, the adaptive spread's co-simulations) are made once, as in one process.
        run(Command::new(py).current_dir(root()).args(["-m", "pytest", "-q", "-n", "auto", "--dist", "loadfile", "tests/python"]))
    })
}

fn bench() -> Res {
    run(cargo().args(["bench", "-p", "clutch-control", "-p", "clutch-plant"]))?;
    run(cargo().args(["bench", "-p", "clutch-fmu", "--bench", "cost"]))
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Package { no_validate, no_win64 } => package(!no_validate, !no_win64),
        Cmd::Export => export::export(&target_dir().join("fmu")),
        Cmd::Demo { args } => demo(&args),
        Cmd::Test => test(),
        Cmd::Bench => bench(),
        Cmd::Pil => pil::pil(&root(), true),
        Cmd::Memcheck => package(true, true).and_then(|()| memcheck::memcheck(&root())),
        Cmd::Sweep { args } => sweep(&args),
        Cmd::Win64 => win64_under_wine(),
        Cmd::Report { args } => report(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Same entries, same bytes: the archive carries no time stamp or host detail.
    #[test]
    fn archives_are_deterministic() {
        let dir = std::env::temp_dir().join(format!("xtask-zip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let entries = vec![
            ("modelDescription.xml".to_string(), FMUS[0].xml.as_bytes().to_vec(), 0o644),
            ("binaries/linux64/x.so".to_string(), vec![7u8; 1000], 0o755),
        ];
        let (a, b) = (dir.join("a.fmu"), dir.join("b.fmu"));
        zip_fmu(&a, &entries).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1100)); // a different wall-clock second
        zip_fmu(&b, &entries).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn documentation_lists_every_variable_and_the_fault_codes() {
        let page = documentation(&FMUS[0]).unwrap();
        for name in ["position_ref", "valve_supply", "delta", "band_leave", "stroke"] {
            assert!(page.contains(&format!("<code>{name}</code>")), "{name} missing");
        }
        assert!(page.contains("PressureStuck"));
    }
}
