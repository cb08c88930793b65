//! Shared helpers of the integration tests: locating and unpacking the packaged FMUs, reading the
//! shipped modelDescription.xml, loading the raw C symbols with libloading, a recording logger and
//! a closed-loop (controller + actuator) co-simulation master.
//!
//! The tests exercise the *packaged* `.fmu` archives (what a user gets), not the rlib: they find
//! them in `<workspace>/target/fmu/` (or `$CLUTCH_FMU_DIR`), written by `cargo xtask package`.
#![allow(dead_code, non_snake_case, clippy::missing_safety_doc)]

use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub const CONTROLLER: &str = "ClutchController";
pub const ACTUATOR: &str = "ClutchActuator";

// ---------------------------------------------------------------------------------------------
// Locating and unpacking

/// Candidate folders for the packaged FMUs: `$CLUTCH_FMU_DIR` alone if set; otherwise
/// `$CARGO_TARGET_DIR/fmu` (xtask writes there when that variable is set) and `<workspace>/target/fmu`.
fn fmu_dirs() -> Vec<PathBuf> {
    if let Some(d) = std::env::var_os("CLUTCH_FMU_DIR") {
        return vec![PathBuf::from(d)];
    }
    let mut v = Vec::new();
    if let Some(t) = std::env::var_os("CARGO_TARGET_DIR") {
        v.push(PathBuf::from(t).join("fmu"));
    }
    v.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("target").join("fmu"));
    v
}

/// The path of `<id>.fmu`; panics (never skips) with what to do when it is missing.
pub fn fmu_path(id: &str) -> PathBuf {
    let dirs = fmu_dirs();
    for d in &dirs {
        let p = d.join(format!("{id}.fmu"));
        if p.is_file() {
            warn_if_stale(&p);
            return p;
        }
    }
    panic!(
        "{id}.fmu not found in {:?}: run `cargo xtask package` (or `cargo xtask package --no-validate`) \
         in the workspace first, or point CLUTCH_FMU_DIR at the folder holding the packaged FMUs",
        dirs
    );
}

/// The tests run against the packaged binaries: say so loudly if they are older than the sources.
fn warn_if_stale(fmu: &Path) {
    static WARNED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
    {
        let mut w = WARNED.lock().unwrap_or_else(|e| e.into_inner());
        if w.iter().any(|p| p == fmu) {
            return;
        }
        w.push(fmu.to_path_buf());
    }
    fn newest(dir: &Path, best: &mut Option<std::time::SystemTime>) {
        let Ok(rd) = std::fs::read_dir(dir) else { return };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                newest(&p, best);
            } else if let Ok(m) = e.metadata().and_then(|m| m.modified()) {
                if best.is_none_or(|b| m > b) {
                    *best = Some(m);
                }
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut best = None;
    for d in ["src", "control/src", "plant/src", "modelDescription", "fmus"] {
        newest(&root.join(d), &mut best);
    }
    let fmu_time = std::fs::metadata(fmu).and_then(|m| m.modified()).ok();
    if let (Some(src), Some(f)) = (best, fmu_time) {
        if src > f {
            eprintln!(
                "WARNING: {} is older than the sources; these tests check the packaged binary: \
                 run `cargo xtask package` to test the current code",
                fmu.display()
            );
        }
    }
}

/// An FMU unzipped into its own temporary folder, with its parsed modelDescription.xml.
pub struct Unpacked {
    pub id: String,
    pub dir: tempfile::TempDir,
    pub md: ModelDescription,
}

impl Unpacked {
    pub fn so_path(&self) -> PathBuf {
        self.dir.path().join("binaries").join("linux64").join(format!("{}.so", self.id))
    }
    /// The FMU's resources folder as a file URI (the folder need not exist; these FMUs have none).
    pub fn resource_uri(&self) -> String {
        format!("file://{}/resources", self.dir.path().display())
    }
}

pub fn unpack(id: &str) -> Unpacked {
    let path = fmu_path(id);
    let dir = tempfile::Builder::new().prefix(&format!("clutch-{id}-")).tempdir().expect("temp dir");
    let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut zip = zip::ZipArchive::new(file).unwrap_or_else(|e| panic!("{} is not a zip archive: {e}", path.display()));
    zip.extract(dir.path()).unwrap_or_else(|e| panic!("cannot unzip {}: {e}", path.display()));
    let md = read_description(dir.path());
    assert_eq!(md.model_identifier(), id, "modelIdentifier of {}", path.display());
    let u = Unpacked { id: id.to_string(), dir, md };
    assert!(u.so_path().is_file(), "{} has no binaries/linux64/{id}.so", path.display());
    u
}

// ---------------------------------------------------------------------------------------------
// modelDescription.xml

// The one reader's typed view, as the tests use it (each test file uses part of it).
#[allow(unused_imports)]
pub use model_description::{ModelDescription, Type as Ty, Variable};

/// The modelDescription.xml of the FMU unpacked in `dir`, through the one reader.
pub fn read_description(dir: &Path) -> ModelDescription {
    let path = dir.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ModelDescription::parse(&xml).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

// ---------------------------------------------------------------------------------------------
// The raw C API and the closed loop: the one FMI host (tools/cosim-host's library)

pub use cosim_host::*;

// The FMI 3.0 archives through the `fmi` crate's importer: fmi-schema 0.8 refuses two things of
// the FMI 3.0 schema our descriptions use (see tests/fmi3_importer.rs).

/// The 3.0 archive of `id` as the importer reads it: as packaged if it can, else a copy with
/// the BaseUnit exponent attribute K lowered (and nothing else changed).
pub fn import3(id: &str, dir: &std::path::Path) -> fmi::fmi3::import::Fmi3Import {
    use std::io::{Read, Write};
    let path = fmu_path(&format!("fmi3/{id}"));
    let err = match fmi::import::from_path::<fmi::fmi3::import::Fmi3Import>(&path) {
        Ok(imp) => return imp,
        Err(e) => format!("{e:?}"),
    };
    let known = [("BaseUnit", "K"), ("FmiFloat64", "unit")];
    assert!(known.iter().any(|(e, a)| err.contains(&format!("UnknownField {{ name: \"{e}\", field: \"{a}\" }}"))), "{id}: {err}");
    let mut zin = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
    let copy = dir.join(format!("{id}.fmu"));
    let mut zout = zip::ZipWriter::new(std::fs::File::create(&copy).unwrap());
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().to_string();
        let mut data = vec![];
        f.read_to_end(&mut data).unwrap();
        if name == "modelDescription.xml" {
            let xml = String::from_utf8(data).unwrap().replace(" K=\"", " k=\"");
            data = drop_float64_units(&xml).into_bytes();
        }
        zout.start_file(name, zip::write::SimpleFileOptions::default()).unwrap();
        zout.write_all(&data).unwrap();
    }
    zout.finish().unwrap();
    fmi::import::from_path::<fmi::fmi3::import::Fmi3Import>(&copy).unwrap_or_else(|e| panic!("{id}: {e:?}"))
}

/// `xml` without the unit attributes of its Float64 elements.
pub fn drop_float64_units(xml: &str) -> String {
    xml.lines()
        .map(|l| {
            if !l.trim_start().starts_with("<Float64 ") {
                return l.to_string();
            }
            let Some(at) = l.find(" unit=\"") else { return l.to_string() };
            let end = at + 7 + l[at + 7..].find('"').unwrap() + 1;
            format!("{}{}", &l[..at], &l[end..])
        })
        .collect::<Vec<_>>()
        .join("\n")
}

// ---------------------------------------------------------------------------------------------

/// An unpacked FMU with its library loaded.
pub struct Loaded {
    pub fmu: Unpacked,
    pub host: Fmu,
}

impl std::ops::Deref for Loaded {
    type Target = Fmu;
    fn deref(&self) -> &Fmu {
        &self.host
    }
}

impl std::ops::DerefMut for Loaded {
    fn deref_mut(&mut self) -> &mut Fmu {
        &mut self.host
    }
}

impl Loaded {
    pub fn new(id: &str) -> Loaded {
        let fmu = unpack(id);
        let host = Fmu::load(fmu.dir.path()).unwrap_or_else(|e| panic!("{id}: {e}"));
        Loaded { fmu, host }
    }
    pub fn md(&self) -> &ModelDescription {
        &self.fmu.md
    }
}

/// A small deterministic PRNG (xorshift64*), so the garbage tests are reproducible.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// CRC-32 (IEEE, as crc32fast computes it): to forge envelopes with a valid checksum around a
/// corrupted payload, so the tests reach the payload's own validation.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// Recomputes the trailing CRC of a serialized state after a test changed its bytes.
pub fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len();
    let crc = crc32(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

/// Position (in bytes) of the payload inside a serialized state: magic 8, version 2, GUID length 2,
/// GUID, payload length 4 (see src/state_bytes.rs).
pub fn payload_offset(bytes: &[u8]) -> usize {
    let guid_len = u16::from_le_bytes([bytes[10], bytes[11]]) as usize;
    12 + guid_len + 4
}
