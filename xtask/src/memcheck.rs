//! `cargo xtask memcheck`: the FMU libraries under valgrind's memcheck.
//!
//! Four runs against the packaged FMUs (target/fmu, or $CARGO_TARGET_DIR/fmu), side by side:
//! 1. the bad-input harness (tests/bad_inputs.rs, its table test `bad_inputs_harness`: every misuse
//!    of the C API through the raw symbols), built by `cargo test --release --no-run`;
//! 2. the FMI 3.0 hostile-host tests (tests/fmi3_hostile.rs: the fmi3 entry points misused, and
//!    corrupted states) against the 3.0 archives, built the same way;
//! 3. the Model Exchange entry points misused (tests/model_exchange_hostile.rs, FMI 2.0; the 3.0
//!    ones are in run 2), built the same way;
//! 4. a short fmpy co-simulation of the closed loop and the plant as Model Exchange under fmpy's
//!    CVode (`python -m clutchsim.master --t-end 0.3 --model-exchange 0.1`) with the venv's Python,
//!    PYTHONMALLOC=malloc so that valgrind sees Python's allocations.
//!
//! All under `valgrind --tool=memcheck --leak-check=full --errors-for-leak-kinds=definite`. The
//! log is parsed rather than trusting the exit code: Python, numpy and the dynamic loader have
//! their own definite leaks and a few errors that are not ours. A record is attributed to us when
//! its stack mentions one of our libraries or crates (ClutchController, ClutchActuator, clutch_*,
//! an fmi2* symbol). For the test binaries, whose every frame is our code or Rust's std, every error and
//! every definitely lost block counts. The check: zero errors and zero definitely lost bytes that
//! are ours. Valgrind options `--keep-debuginfo=yes` keeps the symbols of the libraries the
//! importers unload (dlclose) before the leak check runs.
//!
//! Needs valgrind (scripts/setup.sh installs it) and the venv (`python()` in main.rs makes it).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Stack text that makes a valgrind record ours.
/// (Not "fmi3": it would match any path under a folder named after the standard, and the fmi3*
/// symbols are ours only inside the two libraries, which the first two entries already match.)
const OURS: &[&str] = &["ClutchController", "ClutchActuator", "clutch_", "fmi2"];

const VALGRIND_ARGS: &[&str] = &[
    "--tool=memcheck",
    "--leak-check=full",
    "--errors-for-leak-kinds=definite",
    "--error-exitcode=1",
    "--keep-debuginfo=yes",
    "--num-callers=40",
    // -v: the log lists every library read ("--pid-- Reading syms from ..."), to check that
    // both FMU libraries were really loaded under valgrind.
    "-v",
];

/// What one valgrind log says.
#[derive(Debug, Default)]
struct Report {
    errors: usize,
    our_errors: Vec<String>,
    definite_bytes: u64,
    definite_records: usize,
    our_definite_bytes: u64,
    our_leaks: Vec<String>,
    /// The "ERROR SUMMARY" line.
    summary: String,
}

fn is_ours(block: &str) -> bool {
    OURS.iter().any(|m| block.contains(m))
}

/// Parses a valgrind log (all lines prefixed `==pid== `): records are separated by empty lines;
/// an error record has a stack ("at 0x" / "by 0x") and comes before the heap summary; a leak
/// record starts with "... bytes in ... blocks are definitely lost in loss record".
fn parse(log: &str, count_all: bool) -> Report {
    let mut r = Report::default();
    let body: Vec<&str> = log
        .lines()
        .filter(|l| !l.starts_with("--"))
        .map(|l| if l.starts_with("==") { l.splitn(3, "==").nth(2).unwrap_or("").trim_start() } else { l })
        .collect();
    let mut blocks: Vec<String> = Vec::new();
    let mut cur = String::new();
    for l in body {
        if l.trim().is_empty() {
            if !cur.is_empty() {
                blocks.push(std::mem::take(&mut cur));
            }
        } else {
            cur.push_str(l);
            cur.push('\n');
        }
    }
    if !cur.is_empty() {
        blocks.push(cur);
    }
    let mut in_heap = false;
    for b in &blocks {
        let first = b.lines().next().unwrap_or("");
        if first.starts_with("HEAP SUMMARY") {
            in_heap = true;
            continue;
        }
        if first.starts_with("ERROR SUMMARY") || b.contains("\nERROR SUMMARY") {
            r.summary = b.lines().find(|l| l.starts_with("ERROR SUMMARY")).unwrap_or("").to_string();
        }
        let has_stack = b.lines().any(|l| l.trim_start().starts_with("at 0x") || l.trim_start().starts_with("by 0x"));
        if in_heap {
            if first.contains("definitely lost in loss record") {
                let bytes: u64 = first.split_whitespace().next().unwrap_or("0").replace(',', "").parse().unwrap_or(0);
                r.definite_bytes += bytes;
                r.definite_records += 1;
                if count_all || is_ours(b) {
                    r.our_definite_bytes += bytes;
                    r.our_leaks.push(b.clone());
                }
            }
        } else if has_stack && !first.starts_with("Memcheck") && !first.starts_with("Warning") {
            r.errors += 1;
            if count_all || is_ours(b) {
                r.our_errors.push(b.clone());
            }
        }
    }
    r
}

/// The log files valgrind wrote for `prefix` (one per process: %p).
fn logs(dir: &Path, prefix: &str) -> Result<String, String> {
    let mut text = String::new();
    let rd = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut names: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    names.sort();
    for p in names {
        if p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix)) {
            text.push_str(&std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?);
            text.push('\n');
        }
    }
    if text.is_empty() {
        return Err(format!("valgrind wrote no log {prefix}.* in {}", dir.display()));
    }
    Ok(text)
}

/// Runs `cmd` under valgrind; `done` must appear in its stdout (the program itself succeeded:
/// valgrind's --error-exitcode=1 hides the program's own exit code).
fn valgrind(dir: &Path, prefix: &str, cmd: &Command, done: &str) -> Result<(), String> {
    let program = cmd.get_program().to_owned();
    let args: Vec<_> = cmd.get_args().map(|a| a.to_owned()).collect();
    let mut vg = Command::new("valgrind");
    vg.args(VALGRIND_ARGS)
        .arg(format!("--log-file={}", dir.join(format!("{prefix}.%p.log")).display()))
        .arg(program)
        .args(args);
    if let Some(d) = cmd.get_current_dir() {
        vg.current_dir(d);
    }
    for (k, v) in cmd.get_envs() {
        match v {
            Some(v) => vg.env(k, v),
            None => vg.env_remove(k),
        };
    }
    eprintln!("+ {vg:?}");
    let out = vg.output().map_err(|e| format!("cannot start valgrind (scripts/setup.sh installs it): {e}"))?;
    // Exit 1 may be valgrind's own --error-exitcode (judged from the log, since third-party leaks
    // trigger it too); whether the program itself succeeded is told by its output.
    let text = String::from_utf8_lossy(&out.stdout);
    if !text.contains(done) || !(out.status.success() || out.status.code() == Some(1)) {
        return Err(format!(
            "{prefix} under valgrind failed ({}):\n{text}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(())
}

/// Builds the test binary of tests/`name`.rs and returns its path (from cargo's JSON messages).
/// The workspace's test arguments, as in `cargo xtask test`: the same feature set, so the binary
/// that run built is reused instead of clutch-fmu and its dependents being compiled a second
/// time for the root package's features alone.
fn test_executable(root: &Path, name: &str) -> Result<PathBuf, String> {
    let out = super::cargo()
        .current_dir(root)
        .args(super::WORKSPACE_TESTS)
        .args(["--no-run", "--test", name, "--message-format=json"])
        .output()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !out.status.success() {
        return Err(format!("building tests/{name}.rs failed:\n{}", String::from_utf8_lossy(&out.stderr)));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    for line in text.lines() {
        if line.contains("\"reason\":\"compiler-artifact\"") && line.contains(&format!("\"name\":\"{name}\"")) {
            if let Some(rest) = line.split("\"executable\":\"").nth(1) {
                let exe = rest.split('"').next().unwrap_or("");
                if !exe.is_empty() {
                    return Ok(PathBuf::from(exe.replace("\\\\", "\\")));
                }
            }
        }
    }
    Err(format!("cargo did not report the {name} test executable"))
}

/// Both FMU libraries were loaded under valgrind (else "nothing of ours" means nothing).
fn loaded_both(log: &str, what: &str) -> Result<(), String> {
    for lib in ["ClutchController.so", "ClutchActuator.so"] {
        if !log.lines().any(|l| l.contains("Reading syms from") && l.contains(lib)) {
            return Err(format!("{what}: valgrind's log shows no {lib} loaded"));
        }
    }
    Ok(())
}

fn judge(name: &str, r: &Report, secs: f64, failures: &mut Vec<String>) -> String {
    let line = format!(
        "{name}: {:.0} s under valgrind; {} error(s) ({} ours), {} bytes definitely lost in {} record(s) ({} bytes ours); {}",
        secs,
        r.errors,
        r.our_errors.len(),
        r.definite_bytes,
        r.definite_records,
        r.our_definite_bytes,
        r.summary
    );
    if !r.our_errors.is_empty() {
        failures.push(format!("{name}: memory errors in our code:\n{}", r.our_errors.join("\n")));
    }
    if r.our_definite_bytes > 0 {
        failures.push(format!("{name}: {} bytes definitely lost by our code:\n{}", r.our_definite_bytes, r.our_leaks.join("\n")));
    }
    line
}

/// Runs the checks side by side and prints a summary; Err if valgrind found errors or definite leaks of ours.
pub fn memcheck(root: &Path) -> Result<(), String> {
    let dir = std::env::temp_dir().join(format!("clutch-memcheck-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let test = |name: &str, args: &[&str]| -> Result<Command, String> {
        let mut cmd = Command::new(test_executable(root, name)?);
        cmd.current_dir(root).args(args);
        Ok(cmd)
    };
    // One run under valgrind: key (log file prefix), command, what its stdout must print, what it
    // checks, `count_all` (see `parse`), and the summary label.
    struct Run {
        key: &'static str,
        cmd: Command,
        expect: &'static str,
        what: &'static str,
        count_all: bool,
        label: &'static str,
    }
    let mut python = Command::new(super::python()?);
    python.current_dir(root).args(["-m", "clutchsim.master", "--t-end", "0.3", "--model-exchange", "0.1"]).env("PYTHONMALLOC", "malloc");
    let runs = [
        // 1. The bad-input harness (the table test only).
        Run {
            key: "bad_inputs",
            cmd: test("bad_inputs", &["--exact", "bad_inputs_harness", "--test-threads=1"])?,
            expect: "test result: ok. 1 passed",
            what: "the bad-input harness",
            count_all: true,
            label: "bad-input harness (tests/bad_inputs.rs, bad_inputs_harness)",
        },
        // 2. The FMI 3.0 face misused (the file's tests but its fuzzer, which the plain run covers).
        Run {
            key: "fmi3_hostile",
            cmd: test("fmi3_hostile", &["--test-threads=1", "--skip", "fuzz"])?,
            expect: "test result: ok. 4 passed",
            what: "the FMI 3.0 hostile-host tests",
            count_all: true,
            label: "FMI 3.0 hostile host (tests/fmi3_hostile.rs)",
        },
        // 3. The Model Exchange entry points misused (FMI 2.0 face).
        Run {
            key: "model_exchange_hostile",
            cmd: test("model_exchange_hostile", &["--test-threads=1"])?,
            expect: "test result: ok. 3 passed",
            what: "the Model Exchange hostile-host tests",
            count_all: true,
            label: "Model Exchange hostile host (tests/model_exchange_hostile.rs)",
        },
        // 4. An fmpy co-simulation of the closed loop, and the plant as Model Exchange under CVode.
        Run {
            key: "python",
            cmd: python,
            expect: "model exchange ok: 101 samples",
            what: "the fmpy co-simulation",
            count_all: false,
            label: "fmpy co-simulation (clutchsim.master, 0.3 s) and Model Exchange (0.1 s)",
        },
    ];

    // Valgrind runs one thread at a time: the runs (independent processes, each with its own
    // log files) go side by side, so that every core has one; judged in order afterwards.
    let dir = &dir;
    let results: Vec<(&Run, Result<f64, String>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = runs
            .iter()
            .map(|r| {
                scope.spawn(move || {
                    let t0 = Instant::now();
                    valgrind(dir, r.key, &r.cmd, r.expect).map(|()| t0.elapsed().as_secs_f64())
                })
            })
            .collect();
        runs.iter().zip(handles).map(|(r, h)| (r, h.join().unwrap_or_else(|_| Err(format!("{}: the thread panicked", r.key))))).collect()
    });
    let mut failures = Vec::new();
    let mut lines = Vec::new();
    for (r, secs) in results {
        let secs = secs?;
        let log = logs(dir, r.key)?;
        // Both FMU libraries must have been loaded, else the run checked nothing of ours.
        loaded_both(&log, r.what)?;
        lines.push(judge(r.label, &parse(&log, r.count_all), secs, &mut failures));
    }

    println!("memcheck summary:\n  {}", lines.join("\n  "));
    if failures.is_empty() {
        let _ = std::fs::remove_dir_all(dir);
        println!("memcheck: no memory errors and no definite leaks in the FMU libraries");
        Ok(())
    } else {
        Err(format!("memcheck failed (logs in {}):\n{}", dir.display(), failures.join("\n\n")))
    }
}

#[cfg(test)]
mod tests {
    use super::parse;

    const LOG: &str = "==12== Memcheck, a memory error detector
==12== Command: python x.py
--12-- Reading syms from /tmp/x/binaries/linux64/ClutchController.so
==12== 
==12== Invalid read of size 8
==12==    at 0x4A: PyObject_Foo (in /usr/lib/libpython3.11.so)
==12== 
==12== Conditional jump or move depends on uninitialised value(s)
==12==    at 0x5B: clutch_fmu::layer::do_step (layer.rs:10)
==12==    by 0x5C: fmi2DoStep (in /tmp/x/binaries/linux64/ClutchController.so)
==12== 
==12== HEAP SUMMARY:
==12==     in use at exit: 1,000 bytes in 3 blocks
==12== 
==12== 1,024 bytes in 1 blocks are definitely lost in loss record 2 of 3
==12==    at 0x1: malloc (vg_replace_malloc.c:381)
==12==    by 0x2: PyMem_Malloc (in /usr/lib/libpython3.11.so)
==12== 
==12== 48 bytes in 2 blocks are definitely lost in loss record 3 of 3
==12==    at 0x1: malloc (vg_replace_malloc.c:381)
==12==    by 0x3: alloc::alloc (in /tmp/x/binaries/linux64/ClutchActuator.so)
==12== 
==12== ERROR SUMMARY: 4 errors from 4 contexts (suppressed: 0 from 0)
";

    #[test]
    fn attributes_records_to_our_libraries() {
        let r = parse(LOG, false);
        assert_eq!((r.errors, r.our_errors.len()), (2, 1));
        assert_eq!((r.definite_bytes, r.definite_records, r.our_definite_bytes), (1072, 2, 48));
        assert!(r.summary.starts_with("ERROR SUMMARY: 4 errors"));
        assert!(super::loaded_both(LOG, "log").is_err(), "only the controller is in the log");
        let all = parse(LOG, true);
        assert_eq!((all.our_errors.len(), all.our_definite_bytes), (2, 1072));
    }
}
