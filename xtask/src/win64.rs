//! win64 binaries: cross-built with MinGW-w64 (`x86_64-pc-windows-gnu`), checked to need nothing
//! beyond Windows system DLLs, and proven bit-identical to the linux64 binaries under Wine.
//!
//! - [`available`]: are the rustup target and the MinGW-w64 tools installed? (else: skip win64)
//! - [`build`], [`dll_path`], [`archive_entry`]: the DLLs and their `binaries/win64/` entry.
//! - [`check_imports`], [`check_exports`]: system DLLs only; the FMI 2.0 Co-Simulation API exported.
//! - [`compare_under_wine`]: `tools/cosim-host` runs the closed loop of `python/clutchsim/master.py`
//!   natively on the linux64 `.so` files and, built for Windows, under Wine on the win64 `.dll`
//!   files of the packaged `.fmu` archives; the two traces (every Real as its f64 bit pattern, every
//!   Integer and Boolean, every step) must be equal.
//!
//! Self-contained (std and the zip crate only), so it can be used from `main.rs` as `mod win64;`.

use std::io::Read as _;
use super::run;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Instant;

/// The Rust target of the win64 binaries.
pub const TARGET: &str = "x86_64-pc-windows-gnu";
/// The FMUs the comparison drives (controller first, as cosim-host expects).
const PAIR: [&str; 2] = ["ClutchController", "ClutchActuator"];
/// The load errors the comparison runs (the plant's Kl, Ll, Ml scaled by 1 + e).
const LOAD_ERRORS: [&str; 2] = ["0", "0.25"];

type Res<T = ()> = Result<T, String>;

fn gcc() -> String {
    std::env::var("CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER").unwrap_or_else(|_| "x86_64-w64-mingw32-gcc".into())
}

fn objdump() -> String {
    std::env::var("MINGW_OBJDUMP").unwrap_or_else(|_| "x86_64-w64-mingw32-objdump".into())
}

fn cargo(root: &Path, target_dir: &Path) -> Command {
    let mut c = super::cargo();
    c.current_dir(root).env("CARGO_TARGET_DIR", target_dir);
    c
}

fn output(cmd: &mut Command) -> Res<Output> {
    cmd.output().map_err(|e| format!("cannot start {:?}: {e}", cmd.get_program()))
}


/// Ok if the win64 binaries can be built and checked here: the Rust standard library for
/// `x86_64-pc-windows-gnu` (`rustup target add x86_64-pc-windows-gnu`) and the MinGW-w64 linker
/// and objdump (Debian: `gcc-mingw-w64-x86-64`). The Err says what is missing.
pub fn available() -> Res {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = output(Command::new(&rustc).args(["--print", "target-libdir", "--target", TARGET]))?;
    let libdir = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    let has_std = out.status.success()
        && std::fs::read_dir(&libdir)
            .map(|d| d.filter_map(|e| e.ok()).any(|e| e.file_name().to_string_lossy().starts_with("libstd-")))
            .unwrap_or(false);
    if !has_std {
        return Err(format!("the Rust target {TARGET} is not installed (rustup target add {TARGET})"));
    }
    for tool in [gcc(), objdump()] {
        match Command::new(&tool).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status() {
            Ok(s) if s.success() => {}
            _ => return Err(format!("{tool} not found (Debian/Ubuntu: apt-get install gcc-mingw-w64-x86-64)")),
        }
    }
    Ok(())
}

/// `cargo build --release --target x86_64-pc-windows-gnu -p <package>...` into `target_dir`.
pub fn build(root: &Path, target_dir: &Path, packages: &[&str]) -> Res {
    let mut c = cargo(root, target_dir);
    c.args(["build", "--release", "--target", TARGET]);
    for p in packages {
        c.args(["-p", p]);
    }
    run(&mut c)
}

/// Where [`build`] leaves the DLL of a cdylib named `identifier`.
pub fn dll_path(target_dir: &Path, identifier: &str) -> PathBuf {
    target_dir.join(TARGET).join("release").join(format!("{identifier}.dll"))
}

/// The archive entry of the DLL: (`binaries/win64/<id>.dll`, its bytes, mode 0o755), in the form of
/// the entries `main.rs` passes to `zip_fmu`.
pub fn archive_entry(target_dir: &Path, identifier: &str) -> Res<(String, Vec<u8>, u32)> {
    let dll = dll_path(target_dir, identifier);
    let bytes = std::fs::read(&dll).map_err(|e| format!("{}: {e}", dll.display()))?;
    Ok((format!("binaries/win64/{identifier}.dll"), bytes, 0o755))
}

fn pe_dump(dll: &Path) -> Res<String> {
    let out = output(Command::new(objdump()).arg("-p").arg(dll))?;
    if !out.status.success() {
        return Err(format!("{} -p {}: {}", objdump(), dll.display(), String::from_utf8_lossy(&out.stderr).trim()));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The DLLs every Windows (10 and later) has; the binary may import these and nothing else. In
/// particular not MinGW's libgcc_s_seh-1.dll, libwinpthread-1.dll or libstdc++-6.dll.
fn is_system_dll(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    const DLLS: &[&str] = &[
        "kernel32.dll",
        "ntdll.dll",
        "msvcrt.dll",
        "ucrtbase.dll",
        "userenv.dll",
        "ws2_32.dll",
        "bcrypt.dll",
        "bcryptprimitives.dll",
        "advapi32.dll",
        "shell32.dll",
        "ole32.dll",
    ];
    DLLS.contains(&n.as_str()) || n.starts_with("api-ms-win-crt-") || n.starts_with("api-ms-win-core-")
}

/// The DLL names of the import table.
pub fn imports(dll: &Path) -> Res<Vec<String>> {
    let dump = pe_dump(dll)?;
    let names: Vec<String> =
        dump.lines().filter_map(|l| l.trim().strip_prefix("DLL Name:")).map(|n| n.trim().to_string()).collect();
    if names.is_empty() {
        return Err(format!("{}: no import table found in the objdump output", dll.display()));
    }
    Ok(names)
}

/// The DLL depends on Windows system DLLs only (the import table, `objdump -p`).
pub fn check_imports(dll: &Path) -> Res {
    let names = imports(dll)?;
    let foreign: Vec<&String> = names.iter().filter(|n| !is_system_dll(n)).collect();
    if !foreign.is_empty() {
        return Err(format!(
            "{} imports {foreign:?}, which are not Windows system DLLs (all imports: {names:?})",
            dll.display()
        ));
    }
    Ok(())
}

/// The FMI 2.0 Co-Simulation functions a host resolves by name.
const FMI2_CS_FUNCTIONS: &[&str] = &[
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
];

/// The DLL exports every FMI 2.0 Co-Simulation function under its plain (undecorated) name.
pub fn check_exports(dll: &Path) -> Res {
    let dump = pe_dump(dll)?;
    // the "[Ordinal/Name Pointer] Table" lines: "\t[   3] fmi2DoStep"
    let exported: std::collections::BTreeSet<&str> = dump
        .lines()
        .filter_map(|l| l.trim().strip_prefix('[').and_then(|r| r.split_once(']')).map(|(_, n)| n.trim()))
        .collect();
    let missing: Vec<&&str> = FMI2_CS_FUNCTIONS.iter().filter(|f| !exported.contains(**f)).collect();
    if !missing.is_empty() {
        return Err(format!("{} does not export {missing:?}", dll.display()));
    }
    Ok(())
}

/// The Wine loader for 64-bit programs: `$WINE`, else `wine64` on the PATH, Debian's
/// `/usr/lib/wine/wine64`, or `wine`.
pub fn wine() -> Res<PathBuf> {
    let mut candidates: Vec<PathBuf> = vec![];
    if let Ok(w) = std::env::var("WINE") {
        candidates.push(w.into());
    }
    candidates.extend(["wine64", "/usr/lib/wine/wine64", "/usr/lib64/wine/wine64", "wine"].map(PathBuf::from));
    for c in candidates {
        let ok = Command::new(&c).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status();
        if ok.is_ok_and(|s| s.success()) {
            return Ok(c);
        }
    }
    Err("Wine not found (Debian/Ubuntu: apt-get install wine64; or set WINE)".into())
}

fn wineserver(wine: &Path) -> PathBuf {
    let sibling = wine.with_file_name("wineserver");
    if sibling.is_absolute() && sibling.exists() {
        return sibling;
    }
    for c in ["/usr/lib/wine/wineserver", "/usr/lib64/wine/wineserver", "/usr/bin/wineserver"] {
        if Path::new(c).exists() {
            return c.into();
        }
    }
    "wineserver".into()
}

/// A Unix path as a Windows program under Wine sees it (Wine maps `/` to drive Z:).
fn wine_path(p: &Path) -> String {
    format!("Z:{}", p.display()).replace('/', "\\")
}

/// A throwaway directory (the extracted FMUs and the WINEPREFIX); on drop the prefix's wineserver
/// is stopped and the directory removed.
struct Scratch {
    dir: PathBuf,
    wineserver: Option<PathBuf>,
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if let Some(ws) = &self.wineserver {
            // only the server of our own fresh prefix
            let _ = Command::new(ws).arg("-k").env("WINEPREFIX", self.dir.join("prefix")).status();
            let _ = Command::new(ws).arg("-w").env("WINEPREFIX", self.dir.join("prefix")).status();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Extracts `fmu` into `dir` (entries with a safe relative name only).
fn extract(fmu: &Path, dir: &Path) -> Res {
    let file = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| format!("{}: {e}", fmu.display()))?;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| e.to_string())?;
        let Some(name) = entry.enclosed_name() else { continue };
        let path = dir.join(name);
        if entry.is_dir() {
            std::fs::create_dir_all(&path).map_err(|e| e.to_string())?;
            continue;
        }
        std::fs::create_dir_all(path.parent().unwrap()).map_err(|e| e.to_string())?;
        let mut data = vec![];
        entry.read_to_end(&mut data).map_err(|e| e.to_string())?;
        std::fs::write(&path, data).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

/// The first difference of two cosim-host traces, with the columns that differ (Reals decoded).
fn first_difference(linux: &str, windows: &str) -> Option<String> {
    let header: Vec<&str> = linux
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches('#')
        .split_whitespace()
        .filter(|w| *w != "|")
        .collect();
    let fields = |l: &str| l.split_whitespace().filter(|w| *w != "|").map(str::to_string).collect::<Vec<_>>();
    let (mut a, mut b) = (linux.lines(), windows.lines());
    let mut n = 0;
    loop {
        n += 1;
        match (a.next(), b.next()) {
            (None, None) => return None,
            (Some(x), Some(y)) if x == y => continue,
            (Some(x), Some(y)) => {
                let (fx, fy) = (fields(x), fields(y));
                let mut cols = vec![];
                for (k, (u, v)) in fx.iter().zip(&fy).enumerate() {
                    if u != v {
                        let name = header.get(k).copied().unwrap_or("?");
                        let decode = |s: &str| {
                            if s.len() == 16 {
                                u64::from_str_radix(s, 16).map(|b| format!("{s} = {:e}", f64::from_bits(b))).unwrap_or(s.into())
                            } else {
                                s.into()
                            }
                        };
                        cols.push(format!("{name}: linux64 {} / win64 {}", decode(u), decode(v)));
                    }
                }
                let valves = ["valve_supply", "valve_exhaust"];
                let valve_note = if cols.iter().any(|c| valves.iter().any(|v| c.starts_with(v))) {
                    "the valve decisions differ"
                } else {
                    "valve decisions still equal"
                };
                return Some(format!(
                    "first difference at trace line {n} (step {}; {valve_note}):\n  {}\n  linux64: {x}\n  win64:   {y}",
                    fx.first().map(String::as_str).unwrap_or("?"),
                    cols.join("\n  ")
                ));
            }
            (x, y) => {
                return Some(format!(
                    "the traces differ in length: line {n} is {} on linux64 and {} on win64",
                    if x.is_some() { "present" } else { "missing" },
                    if y.is_some() { "present" } else { "missing" }
                ))
            }
        }
    }
}

/// Runs the closed loop (the clutch sequence, 3 s at 1 ms, load errors 0 and 0.25) through
/// `tools/cosim-host`: natively on the linux64 binaries and under Wine on the win64 binaries of
/// `<target_dir>/fmu/{ClutchController,ClutchActuator}.fmu`. Ok with a summary line if every trace
/// line is equal (all Reals to the last bit, Integers, Booleans); else Err with the first
/// difference. Wine runs in a fresh WINEPREFIX in a temporary directory, removed afterwards.
pub fn compare_under_wine(root: &Path, target_dir: &Path) -> Res<String> {
    let started = Instant::now();
    let wine = wine()?;
    let version = output(Command::new(&wine).arg("--version"))
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    run(cargo(root, target_dir).args(["build", "--release", "--quiet", "-p", "cosim-host"]))?;
    run(cargo(root, target_dir).args(["build", "--release", "--quiet", "-p", "cosim-host", "--target", TARGET]))?;
    let host_linux = target_dir.join("release").join("cosim-host");
    let host_win = target_dir.join(TARGET).join("release").join("cosim-host.exe");

    let scratch = Scratch {
        dir: std::env::temp_dir().join(format!("clutch-fmu-win64-{}", std::process::id())),
        wineserver: Some(wineserver(&wine)),
    };
    let _ = std::fs::remove_dir_all(&scratch.dir);
    let mut dirs = vec![];
    let mut dll_imports = serde_json::Map::new();
    for id in PAIR {
        let fmu = target_dir.join("fmu").join(format!("{id}.fmu"));
        let dir = scratch.dir.join(id);
        extract(&fmu, &dir)?;
        for bin in [format!("binaries/linux64/{id}.so"), format!("binaries/win64/{id}.dll")] {
            if !dir.join(&bin).exists() {
                return Err(format!("{} has no {bin} (package with the win64 binaries first)", fmu.display()));
            }
        }
        dll_imports.insert(id.to_string(), imports(&dir.join(format!("binaries/win64/{id}.dll")))?.into());
        dirs.push(dir);
    }

    // A fresh prefix; no window, no Mono/Gecko installers.
    let prefix = scratch.dir.join("prefix");
    let wine_cmd = |program: &Path| {
        let mut c = Command::new(&wine);
        c.arg(program)
            .env("WINEPREFIX", &prefix)
            .env("WINEDEBUG", "-all")
            .env("WINEDLLOVERRIDES", "mscoree,mshtml=")
            .env_remove("DISPLAY")
            .env_remove("WAYLAND_DISPLAY");
        c
    };
    // Wine's background processes (services, explorer) inherit the standard handles and live on
    // for seconds after the program ends: its output goes to files, never to pipes we would read
    // to EOF (that waits for them, about 3 s per run).
    let run_logged = |cmd: &mut Command, name: &str| -> Res<(std::process::ExitStatus, String, String)> {
        let (out, err) = (scratch.dir.join(format!("{name}.out")), scratch.dir.join(format!("{name}.err")));
        let file = |p: &Path| std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()));
        let status = cmd
            .stdin(Stdio::null())
            .stdout(file(&out)?)
            .stderr(file(&err)?)
            .status()
            .map_err(|e| format!("cannot start {:?}: {e}", cmd.get_program()))?;
        let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
        Ok((status, read(&out), read(&err)))
    };
    let t_prefix = Instant::now();
    let (status, _, err) = run_logged(wine_cmd(Path::new("wineboot")).arg("--init"), "wineboot")?;
    if !status.success() {
        return Err(format!("wineboot --init failed with {status}: {}", err.trim()));
    }
    // Rust's std (1.78+) imports ProcessPrng from bcryptprimitives.dll (Windows 10+); Wine before
    // 9 lacks it, so the throwaway prefix gets a test-only stand-in (never shipped in an FMU).
    let system32 = prefix.join("drive_c/windows/system32");
    let shim = if system32.join("bcryptprimitives.dll").exists() {
        ""
    } else {
        let src = root.join("tools/cosim-host/wine/bcryptprimitives.c");
        let out = output(
            Command::new(gcc())
                .args(["-O2", "-shared", "-s", "-o"])
                .arg(system32.join("bcryptprimitives.dll"))
                .arg(&src)
                .arg("-lbcrypt"),
        )?;
        if !out.status.success() {
            return Err(format!("cannot build the ProcessPrng stand-in: {}", String::from_utf8_lossy(&out.stderr).trim()));
        }
        ", with the test-only bcryptprimitives.dll stand-in"
    };
    let prefix_secs = t_prefix.elapsed().as_secs_f64();

    let mut wine_secs = 0.0;
    let mut lines = 0;
    for e in LOAD_ERRORS {
        let native = output(Command::new(&host_linux).args(&dirs).args(["--load-error", e]))?;
        if !native.status.success() {
            return Err(format!("cosim-host (linux64, load error {e}) failed: {}", String::from_utf8_lossy(&native.stderr).trim()));
        }
        let t = Instant::now();
        let (status, b, err) = run_logged(
            wine_cmd(&host_win).arg(wine_path(&dirs[0])).arg(wine_path(&dirs[1])).args(["--load-error", e]),
            &format!("win64-{e}"),
        )?;
        wine_secs += t.elapsed().as_secs_f64();
        if !status.success() {
            return Err(format!("cosim-host.exe under {} (load error {e}) failed with {status}: {}", wine.display(), err.trim()));
        }
        let a = String::from_utf8_lossy(&native.stdout);
        if a.lines().count() < 2 {
            return Err(format!("cosim-host (linux64) printed no trace: {}", String::from_utf8_lossy(&native.stderr).trim()));
        }
        if let Some(d) = first_difference(&a, &b) {
            return Err(format!("win64 under Wine differs from linux64 (load error {e}): {d}"));
        }
        lines += a.lines().count() - 1;
    }
    drop(scratch);
    crate::figures::record(
        "win64",
        serde_json::json!({"wine": version, "load_errors": LOAD_ERRORS, "trace_lines": lines, "identical": true, "imports": dll_imports}),
    )?;
    Ok(format!(
        "win64 binaries under {version} identical to linux64: {} runs (load error {}), {lines} trace lines, every Real to the last bit, the valve decisions equal{shim}; prefix {prefix_secs:.1} s, Wine runs {wine_secs:.1} s, {:.1} s in all",
        LOAD_ERRORS.len(),
        LOAD_ERRORS.join(", "),
        started.elapsed().as_secs_f64()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_dlls_only() {
        for ok in ["KERNEL32.dll", "ntdll.dll", "msvcrt.dll", "api-ms-win-core-synch-l1-2-0.dll", "api-ms-win-crt-math-l1-1-0.dll", "bcryptprimitives.dll"] {
            assert!(is_system_dll(ok), "{ok}");
        }
        for bad in ["libgcc_s_seh-1.dll", "libwinpthread-1.dll", "libstdc++-6.dll", "python3.dll"] {
            assert!(!is_system_dll(bad), "{bad}");
        }
    }

    #[test]
    fn wine_paths() {
        assert_eq!(wine_path(Path::new("/tmp/x/ClutchController")), "Z:\\tmp\\x\\ClutchController");
    }

    #[test]
    fn differences_name_the_column() {
        let head = "# step position velocity | flow_cmd | mode | valve_supply valve_exhaust\n";
        let a = format!("{head}    0 3f789374bc6a7efa 0000000000000000 | 0000000000000000 | 0 | false false\n");
        let b = format!("{head}    0 3f789374bc6a7efb 0000000000000000 | 0000000000000000 | 0 | false false\n");
        assert_eq!(first_difference(&a, &a), None);
        let d = first_difference(&a, &b).unwrap();
        assert!(d.contains("line 2") && d.contains("position: linux64 3f789374bc6a7efa") && d.contains("valve decisions still equal"), "{d}");
        let c = format!("{head}    0 3f789374bc6a7efa 0000000000000000 | 0000000000000000 | 0 | true false\n");
        assert!(first_difference(&a, &c).unwrap().contains("valve decisions differ"));
    }
}
