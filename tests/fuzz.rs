//! Fuzzing of the FMI API, on stable Rust: a seeded random generator of FMI call
//! sequences and arguments against the packaged FMUs, through the raw C symbols (tests/common).
//!
//! Two fuzzers, each run for both FMUs in a child process (this test binary again, the hidden
//! `fuzz_worker` test) watched by the parent test, so that a crash (signal) or a call that never
//! returns is caught and reported with the seed and the calls of the sequence that caused it:
//!
//! - `fuzz_call_sequences`: many random sequences; each instantiates with random but mostly valid
//!   arguments, then makes 20-200 calls drawn from the whole API (setup/enter/exit/doStep with
//!   random and bad t and h, get/set of valid, unknown and mistyped value references with values
//!   including NaN/Inf/huge, fmi2SetDebugLogging with random categories, get/set/free/serialize/
//!   deserialize of FMU states including random and mutated bytes, reset, terminate, the status
//!   and derivative functions), then frees the instance. The choice of the next call leans towards
//!   the normal life cycle (setup, enter, exit, steps, reset after an error) so that deep states
//!   are reached. Arguments are bounded so that steps stay short (h < 1 s nearly always; the
//!   plant's sensor_period never below 1 us).
//! - `fuzz_deserialize`: valid serialized states taken mid-run (moving, holding, in a sensor
//!   fault, in initialisation mode, terminated, in the Error state) are mutated (bit flips, byte
//!   changes, field overwrites with interesting values, truncation, extension, chunk deletion/
//!   duplication, splicing two states, including the other FMU's) and, most of the time, the
//!   payload length and CRC-32 are recomputed so that the payload parser itself is exercised.
//!   Accepted bytes are set into the instance and stepped a few times; an accepted state, once
//!   re-serialized, must be accepted again.
//!
//! Oracles (a violation fails the test and prints the seed and the calls):
//! - the process never crashes and no call takes more than `CALL_LIMIT` (hang);
//! - every status is OK, Warning, Discard or Error, never Fatal (a Fatal is a panic caught inside
//!   the FMU) nor anything else;
//! - every fmi2Error comes with at least one message logged with status fmi2Error, and every
//!   message goes through the "%s" format;
//! - the FMI 2.0 state machine: a call that the standard does not allow in the instance's state
//!   returns fmi2Error (in particular, after an Error only the getters, the FMU-state functions,
//!   fmi2SetDebugLogging, fmi2Reset and fmi2FreeInstance may succeed); the fuzzer keeps its own
//!   model of the state (including the state stored in every FMU state it holds);
//! - calls that must succeed do: fmi2Instantiate with valid arguments; the FMU-state functions on
//!   a live state of the instance; fmi2DeSerializeFMUstate of intact bytes of the same FMU;
//!   fmi2GetBoolean gives fmi2True/fmi2False and fmi2GetReal writes every value when OK.
//!
//! Budget: by default about 10-15 s of wall time on 2 cores (a fixed number of iterations, so the
//! run is deterministic). Environment:
//! - `CLUTCH_FUZZ_SEED`: the master seed (decimal or 0x-hex; default `DEFAULT_SEED`);
//! - `CLUTCH_FUZZ_ITERS`: the number of iterations (default `DEFAULT_ITERS`); an iteration is
//!   one random call sequence for the controller and 5 for the actuator, and 3 (controller) or 20
//!   (actuator) mutated states for the deserialization fuzzer (the actuator is much cheaper);
//! - `CLUTCH_FUZZ_REPLAY=api:<ModelIdentifier>:<sequence seed>` replays one call sequence
//!   in-process, printing every call and status (`fuzz_replay`; the seed is the one a failure
//!   prints); `deser:<ModelIdentifier>:<case seed>` replays one mutated state.
//!
//! A longer campaign (e.g. an hour, with a new seed each time):
//! ```text
//! cargo xtask package --no-win64
//! CLUTCH_FUZZ_SEED=$RANDOM$RANDOM CLUTCH_FUZZ_ITERS=20000 \
//!     cargo test --release --test fuzz -- --nocapture fuzz_
//! ```
//! Every failure found becomes a named regression test at the end of this file, holding the
//! minimal call sequence.

mod common;

use common::*;
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_void, CString};
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

const DEFAULT_SEED: u64 = 0xC1C7_F022_2024_0007;
const DEFAULT_ITERS: u64 = 200;
/// Call sequences per iteration: the actuator's are about 15 times cheaper than the
/// controller's (building a controller tabulates eps, at every exit from initialisation).
const API_PER_ITER_CONTROLLER: u64 = 1;
const API_PER_ITER_ACTUATOR: u64 = 5;
/// Mutated states per iteration (restoring a controller state rebuilds the controller: ~10 ms).
const DESER_PER_ITER_CONTROLLER: u64 = 3;
const DESER_PER_ITER_ACTUATOR: u64 = 20;
/// A call that takes longer than this is a hang.
const CALL_LIMIT: Duration = Duration::from_secs(10);

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Err(_) => default,
        Ok(s) => {
            let s = s.trim();
            let v = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
                Some(h) => u64::from_str_radix(&h.replace('_', ""), 16),
                None => s.replace('_', "").parse(),
            };
            v.unwrap_or_else(|_| panic!("{name}={s:?} is not an integer"))
        }
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of case `k` of fuzzer `kind` for FMU `id`, derived from the master seed.
fn case_seed(master: u64, kind: &str, id: &str, k: u64) -> u64 {
    let mut h = master;
    for b in kind.bytes().chain(id.bytes()) {
        h = splitmix(h ^ u64::from(b));
    }
    splitmix(h.wrapping_add(k.wrapping_mul(0x9e37_79b9_7f4a_7c15)))
}

/// common::Rng (xorshift64*) with the helpers the generators need.
struct R(Rng);
impl R {
    fn new(seed: u64) -> R {
        R(Rng(splitmix(seed) | 1))
    }
    fn u64(&mut self) -> u64 {
        self.0.next()
    }
    fn below(&mut self, n: usize) -> usize {
        self.0.below(n.max(1) as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn unit(&mut self) -> f64 {
        (self.u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
    /// Index by weight.
    fn weighted(&mut self, w: &[u32]) -> usize {
        let total: u32 = w.iter().sum();
        let mut x = self.below(total as usize) as u32;
        for (i, &wi) in w.iter().enumerate() {
            if x < wi {
                return i;
            }
            x -= wi;
        }
        w.len() - 1
    }
}

const INTERESTING_REALS: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    1e-3,
    -1e-3,
    0.5,
    1e6,
    -1e6,
    1e308,
    -1e308,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    1e-300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    4.5e15,
    9.3e18,
];
const INTERESTING_INTS: &[i32] = &[0, 1, 2, 3, 4, 5, -1, -2, 10, 20, 255, 65536, i32::MAX, i32::MIN, i32::MAX - 1];

// ---------------------------------------------------------------------------------------------
// The parent: runs the workers and watches them

/// Runs the worker for (`kind`, FMU) in a child process; returns its summary line, or panics
/// with everything needed to reproduce a crash, a hang or an oracle violation.
fn run_worker(kind: &str, id: &str, dir: &Path) -> std::process::Child {
    let out = dir.join(format!("{kind}.{id}.out"));
    let err = dir.join(format!("{kind}.{id}.err"));
    std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "fuzz_worker", "--nocapture", "--test-threads=1"])
        .env("CLUTCH_FUZZ_WORKER", format!("{kind}:{id}"))
        .env("CLUTCH_FUZZ_OUT", &out)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .expect("spawn the fuzz worker")
}

/// The last sequence's lines of a worker's output (from its last "case" line).
fn last_case(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines.iter().rposition(|l| l.starts_with("case ")).unwrap_or(0);
    let tail = &lines[start..];
    let keep = 400;
    if tail.len() > keep {
        format!("{}\n  ... ({} lines)\n{}", tail[0], tail.len() - keep, tail[tail.len() - keep + 1..].join("\n"))
    } else {
        tail.join("\n")
    }
}

fn watch(kind: &str) {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let mut running: Vec<(&str, std::process::Child)> =
        [CONTROLLER, ACTUATOR].into_iter().map(|id| (id, run_worker(kind, id, dir.path()))).collect();
    let mut failures = Vec::new();
    let mut summaries = Vec::new();
    for (id, child) in running.iter_mut() {
        let out = dir.path().join(format!("{kind}.{id}.out"));
        let err = dir.path().join(format!("{kind}.{id}.err"));
        let (mut last_len, mut last_progress) = (0, Instant::now());
        let exit = loop {
            if let Some(st) = child.try_wait().unwrap() {
                break Some(st);
            }
            let len = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
            if len != last_len {
                (last_len, last_progress) = (len, Instant::now());
            }
            if last_progress.elapsed() > CALL_LIMIT {
                child.kill().ok();
                child.wait().ok();
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        let stderr = std::fs::read_to_string(&err).unwrap_or_default();
        match exit {
            Some(st) if st.success() && text.lines().any(|l| l.starts_with("summary")) => {
                summaries.push(text.lines().filter(|l| l.starts_with("summary")).collect::<Vec<_>>().join("\n"));
            }
            Some(st) => failures.push(format!(
                "{kind} fuzzer, {id}: the worker failed ({st}): an oracle was violated or the process crashed.\n\
                 stderr:\n{}\nlast case:\n{}",
                stderr.trim_end(),
                last_case(&text)
            )),
            None => failures.push(format!(
                "{kind} fuzzer, {id}: a call did not return within {} s (HANG); the last line is the call.\nlast case:\n{}",
                CALL_LIMIT.as_secs(),
                last_case(&text)
            )),
        }
    }
    println!("{kind} fuzzer: {:.1} s wall\n{}", t0.elapsed().as_secs_f64(), summaries.join("\n"));
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn fuzz_call_sequences() {
    watch("api");
}

#[test]
fn fuzz_deserialize() {
    watch("deser");
}

/// The worker of the two tests above; does nothing unless started by them.
#[test]
fn fuzz_worker() {
    let Ok(spec) = std::env::var("CLUTCH_FUZZ_WORKER") else { return };
    let (kind, id) = spec.split_once(':').unwrap();
    let file = std::fs::File::create(std::env::var("CLUTCH_FUZZ_OUT").unwrap()).unwrap();
    let mut out = Out { file: Some(std::io::BufWriter::new(file)), echo: false };
    let master = env_u64("CLUTCH_FUZZ_SEED", DEFAULT_SEED);
    let iters = env_u64("CLUTCH_FUZZ_ITERS", DEFAULT_ITERS);
    match kind {
        "api" => api_campaign(id, master, iters, &mut out),
        "deser" => deser_campaign(id, master, iters, &mut out),
        k => panic!("unknown fuzzer {k}"),
    }
}

/// Replays one case in-process with every call printed (see the module comment).
#[test]
fn fuzz_replay() {
    let Ok(spec) = std::env::var("CLUTCH_FUZZ_REPLAY") else { return };
    let mut f = spec.splitn(3, ':');
    let (kind, id, seed) = (f.next().unwrap(), f.next().unwrap(), f.next().expect("kind:id:seed"));
    std::env::set_var("CLUTCH_FUZZ_SEED_ONE", seed);
    let seed = env_u64("CLUTCH_FUZZ_SEED_ONE", 0);
    let mut out = Out { file: None, echo: true };
    match kind {
        "api" => {
            let l = Loaded::new(id);
            let mut pool = Vec::new();
            api_sequence(&l, seed, &mut pool, &mut Stats::default(), &mut out);
        }
        "deser" => {
            let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
            let bases = base_states(&c, &p);
            let l = if id == CONTROLLER { &c } else { &p };
            let inst = l.inst("fuzz.deser");
            deser_case(l, &inst, &bases, id, seed, &mut Stats::default(), &mut out);
        }
        k => panic!("unknown fuzzer {k}"),
    }
}

/// Where the calls are written: the worker's progress file, and/or stdout for a replay.
struct Out {
    file: Option<std::io::BufWriter<std::fs::File>>,
    echo: bool,
}
impl Out {
    fn line(&mut self, s: &str) {
        if let Some(f) = &mut self.file {
            writeln!(f, "{s}").unwrap();
            f.flush().unwrap();
        }
        if self.echo {
            println!("{s}");
        }
    }
}

#[derive(Default)]
struct Stats {
    calls: u64,
    by_status: [u64; 6],
    accepted: u64,
    refused: u64,
    stepped: u64,
    deepest: HashMap<&'static str, u64>,
}

// ---------------------------------------------------------------------------------------------
// The model of the FMI 2.0 state machine (the standard's table, section 4.2.4)

const INSTANTIATED: u8 = 1;
const INIT: u8 = 2;
const STEP_COMPLETE: u8 = 3;
const STEP_FAILED: u8 = 4;
const STEP_CANCELED: u8 = 5;
const TERMINATED: u8 = 6;
const ERROR_STATE: u8 = 7;

fn state_name(s: u8) -> &'static str {
    ["?", "Instantiated", "InitializationMode", "StepComplete", "StepFailed", "StepCanceled", "Terminated", "Error", "Fatal"]
        .get(s as usize)
        .copied()
        .unwrap_or("?")
}

const fn set(states: &[u8]) -> u16 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= 1 << states[i];
        i += 1;
    }
    m
}
const A_ALL: u16 = set(&[1, 2, 3, 4, 5, 6, 7]);
const A_INSTANTIATED: u16 = set(&[INSTANTIATED]);
const A_INIT: u16 = set(&[INIT]);
const A_STEP: u16 = set(&[STEP_COMPLETE]);
const A_TERMINATE: u16 = set(&[STEP_COMPLETE, STEP_FAILED]);
const A_GET: u16 = set(&[INIT, STEP_COMPLETE, STEP_FAILED, STEP_CANCELED, TERMINATED, ERROR_STATE]);
const A_SET: u16 = set(&[INSTANTIATED, INIT, STEP_COMPLETE]);
const A_STATUS: u16 = set(&[STEP_COMPLETE, STEP_FAILED, STEP_CANCELED, TERMINATED]);
const A_OUT_DER: u16 = set(&[STEP_COMPLETE, STEP_FAILED, STEP_CANCELED, TERMINATED, ERROR_STATE]);
const A_NEVER: u16 = 0;

/// What the fuzzer knows of an FMU state it holds.
#[derive(Clone, Copy, Debug)]
struct Snap {
    state: u8,
    time: f64,
    stop: Option<f64>,
}

/// The layer's part of a serialized state: instance state, start time, stop time, time.
fn parse_snap(bytes: &[u8]) -> Option<Snap> {
    if bytes.len() < 12 {
        return None;
    }
    let off = payload_offset(bytes);
    let b = bytes.get(off..off + 26)?;
    let f = |i: usize| f64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    Some(Snap { state: b[0], time: f(18), stop: (b[9] != 0).then(|| f(10)) })
}

/// The fuzzer's model of one instance.
struct Shadow {
    state: u8,
    time: f64,
    stop: Option<f64>,
    /// Live FMU states of the instance (pointer -> what they hold).
    live: HashMap<usize, Snap>,
    /// Freed state pointers (passing them back must be refused unless the address was reused).
    stale: Vec<usize>,
}

// ---------------------------------------------------------------------------------------------
// The call-sequence fuzzer

fn api_campaign(id: &str, master: u64, iters: u64, out: &mut Out) {
    let l = Loaded::new(id);
    let mut pool: Vec<Vec<u8>> = Vec::new();
    let mut stats = Stats::default();
    let t0 = Instant::now();
    let iters = iters * if id == CONTROLLER { API_PER_ITER_CONTROLLER } else { API_PER_ITER_ACTUATOR };
    for k in 0..iters {
        let seed = case_seed(master, "api", id, k);
        out.line(&format!("case {k} seed {seed:#018x} (replay: CLUTCH_FUZZ_REPLAY=api:{id}:{seed:#x})"));
        api_sequence(&l, seed, &mut pool, &mut stats, out);
    }
    let s = &stats;
    out.line(&format!(
        "summary api {id}: {iters} sequences, {} calls in {:.1} s (OK {}, Warning {}, Discard {}, Error {}); \
         deserialized states accepted {} / refused {}; states reached: {:?}",
        s.calls,
        t0.elapsed().as_secs_f64(),
        s.by_status[0],
        s.by_status[1],
        s.by_status[2],
        s.by_status[3],
        s.accepted,
        s.refused,
        {
            let mut v: Vec<_> = s.deepest.iter().map(|(k, v)| format!("{k} {v}")).collect();
            v.sort();
            v
        }
    ));
}

/// Per-sequence context.
struct Seq<'a, 'o> {
    l: &'a Loaded,
    api: &'a Api,
    inst: Inst<'a>,
    sh: Shadow,
    r: R,
    seed: u64,
    out: &'o mut Out,
    /// Calls made so far, for the failure message.
    log: Vec<String>,
    stats: &'o mut Stats,
    /// Plausible measurements for the controller (a random walk), valve commands for the plant.
    pos: f64,
    pres: f64,
    pos_ref: f64,
}

impl<'a, 'o> Seq<'a, 'o> {
    fn fail(&self, msg: &str) -> ! {
        panic!(
            "{} sequence seed {:#x}: {msg}\n(replay: CLUTCH_FUZZ_REPLAY=api:{}:{:#x})\ncalls:\n{}\nFMU log (last 30 lines):\n{}",
            self.l.fmu.id,
            self.seed,
            self.l.fmu.id,
            self.seed,
            self.log.join("\n"),
            {
                let all = self.inst.sink.all();
                all[all.len().saturating_sub(30)..]
                    .iter()
                    .map(|l| format!("[{}] {}", status_name(l.status), l.text))
                    .collect::<Vec<_>>()
                    .join("\n")
            }
        )
    }

    /// Makes one call through `f`, then checks the oracles and updates the model.
    /// `allowed`: the states in which the standard allows the call; `must_ok`: the call is valid.
    fn call(&mut self, desc: String, allowed: u16, must_ok: bool, f: impl FnOnce(&Self) -> Status) -> Status {
        let line = format!("  {desc}");
        self.out.line(&line);
        self.log.push(line);
        let n = self.inst.sink.len();
        let before = self.sh.state;
        let st = f(self);
        self.stats.calls += 1;
        if let Some(c) = self.stats.by_status.get_mut(st as usize) {
            *c += 1;
        }
        let line = format!("    = {}", status_name(st));
        self.out.line(&line);
        self.log.push(line);
        match st {
            OK | WARNING | DISCARD | ERROR => {}
            FATAL => self.fail(&format!("{desc} returned fmi2Fatal (a panic inside the FMU)")),
            other => self.fail(&format!("{desc} returned the invalid status {other}")),
        }
        if st == ERROR {
            let logged = self.inst.sink.lines.lock().unwrap()[n..].iter().any(|l| l.status == ERROR);
            if !logged {
                self.fail(&format!("{desc} returned fmi2Error without logging a message with status fmi2Error"));
            }
        }
        let legal = allowed & (1 << before) != 0;
        if !legal && st != ERROR {
            self.fail(&format!(
                "{desc} is not allowed in state {} but returned {} (expected fmi2Error)",
                state_name(before),
                status_name(st)
            ));
        }
        if legal && must_ok && st != OK {
            self.fail(&format!("{desc} is valid in state {} but returned {}", state_name(before), status_name(st)));
        }
        if st == ERROR {
            self.sh.state = ERROR_STATE;
        }
        st
    }

    fn h(&mut self) -> f64 {
        match self.r.weighted(&[60, 15, 10, 4, 1, 10]) {
            0 => 1e-3,
            1 => self.r.uniform(0.0, 0.01),
            2 => self.r.uniform(0.01, 0.2),
            3 => self.r.uniform(0.2, 1.0),
            4 => self.r.uniform(1.0, 3.0),
            _ => *self.r.pick(&[0.0, -1e-3, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, f64::MAX, 5e-324, 1e-300, -0.0]),
        }
    }

    fn t(&mut self) -> f64 {
        let now = self.sh.time;
        match self.r.weighted(&[85, 5, 10]) {
            0 => now,
            1 => now + now.abs() * 1e-12 + 1e-13,
            _ => *self.r.pick(&[now + 1.0, now - 1e-3, f64::NAN, f64::INFINITY, 0.0, -1.0, now + 1e-3, 1e300]),
        }
    }

    fn real_value(&mut self, v: Option<&Variable>) -> f64 {
        let x = match (self.r.weighted(&[45, 15, 40]), v) {
            (0, Some(v)) => {
                let start: f64 = v.start().and_then(|s| s.parse().ok()).unwrap_or(0.0);
                let lo = v.min.unwrap_or(start - start.abs() - 1.0);
                let hi = v.max.unwrap_or(start + start.abs() + 1.0);
                if self.r.chance(0.5) {
                    start * self.r.uniform(0.5, 1.5)
                } else {
                    self.r.uniform(lo, hi)
                }
            }
            (1, Some(v)) => v.start().and_then(|s| s.parse().ok()).unwrap_or(0.0),
            (2, _) if self.r.chance(0.15) => f64::from_bits(self.r.u64()),
            _ => *self.r.pick(INTERESTING_REALS),
        };
        // Bound the work of a step: the plant's sensor period.
        if v.is_some_and(|v| v.name == "sensor_period") && x > 0.0 && x < 1e-6 {
            return 1e-6;
        }
        x
    }

    fn int_value(&mut self, v: Option<&Variable>) -> i32 {
        match self.r.weighted(&[40, 50, 10]) {
            0 => v.and_then(|v| v.start()).and_then(|s| s.parse().ok()).unwrap_or(0) + self.r.below(3) as i32 - 1,
            1 => *self.r.pick(INTERESTING_INTS),
            _ => self.r.u64() as i32,
        }
    }

    /// Value references for a call of type `ty`: mostly of that type, some of another type, some
    /// unknown.
    fn vrs(&mut self, ty: Ty) -> Vec<(u32, Option<Variable>)> {
        let l = self.l;
        let md = l.md();
        let n = match self.r.weighted(&[5, 60, 35]) {
            0 => 0,
            1 => 1,
            _ => 2 + self.r.below(4),
        };
        (0..n)
            .map(|_| match self.r.weighted(&[75, 12, 13]) {
                0 => {
                    let of: Vec<&Variable> = md.variables.iter().filter(|v| v.ty == ty).collect();
                    let v = (*self.r.pick(&of)).clone();
                    (v.value_reference, Some(v))
                }
                1 => {
                    let v = self.r.pick(&md.variables).clone();
                    (v.value_reference, Some(v))
                }
                _ => {
                    let x = self.r.u64() as u32 & 0xffff;
                    (*self.r.pick(&[0, 9, 99, 999, 65535, u32::MAX, x]), None)
                }
            })
            .collect()
    }

    /// NULL pointers now and then (only where n > 0 makes them an error).
    fn maybe_null<T>(&mut self, p: *const T, n: usize) -> *const T {
        if n > 0 && self.r.chance(0.03) {
            std::ptr::null()
        } else {
            p
        }
    }

    fn desc_vals<T: std::fmt::Debug>(vrs: &[u32], v: &[T]) -> String {
        vrs.iter().zip(v).map(|(r, x)| format!("{r}={x:?}")).collect::<Vec<_>>().join(", ")
    }

    // --- the calls ---

    fn setup(&mut self) {
        let start = match self.r.weighted(&[80, 10, 10]) {
            0 => 0.0,
            1 => self.r.uniform(-1.0, 10.0),
            _ => *self.r.pick(&[f64::NAN, f64::INFINITY, 1e300, 4.5e15, -1e9]),
        };
        let stop = match self.r.weighted(&[60, 30, 10]) {
            0 => None,
            1 => Some(start + self.r.uniform(0.01, 5.0)),
            _ => Some(*self.r.pick(&[f64::NAN, start - 1.0, f64::INFINITY, start])),
        };
        let (tol_def, tol) = (self.r.chance(0.3), *self.r.pick(&[1e-6, 0.0, -1.0, f64::NAN]));
        let desc = format!("fmi2SetupExperiment(tol {tol_def} {tol}, start {start:e}, stop {stop:?})");
        let st = self.call(desc, A_INSTANTIATED, false, |s| unsafe {
            (s.api.fmi2SetupExperiment)(s.inst.c, c_int::from(tol_def), tol, start, c_int::from(stop.is_some()), stop.unwrap_or(0.0))
        });
        if st == OK || st == WARNING {
            self.sh.time = start;
            self.sh.stop = stop;
        }
    }

    /// A call whose only effect in the model is the state it enters when it succeeds.
    fn transition(&mut self, func: &str, allowed: u16, to: u8, f: impl FnOnce(&Self) -> Status) {
        if self.call(func.into(), allowed, false, f) <= WARNING {
            self.sh.state = to;
        }
    }

    fn enter(&mut self) {
        self.transition("fmi2EnterInitializationMode", A_INSTANTIATED, INIT, |s| s.inst.enter_init());
    }

    fn exit(&mut self) {
        self.transition("fmi2ExitInitializationMode", A_INIT, STEP_COMPLETE, |s| s.inst.exit_init());
    }

    fn do_step(&mut self) {
        let (t, h) = (self.t(), self.h());
        let no_prior = c_int::from(self.r.chance(0.8));
        let st = self.call(format!("fmi2DoStep(t = {t:e}, h = {h:e})"), A_STEP, false, |s| unsafe {
            (s.api.fmi2DoStep)(s.inst.c, t, h, no_prior)
        });
        match st {
            OK | WARNING => {
                self.sh.time = t + h;
                self.stats.stepped += 1;
            }
            DISCARD => self.sh.state = STEP_FAILED,
            _ => {}
        }
    }

    /// The measurements (controller) or valve commands (plant) of a normal loop, then a step.
    fn loop_step(&mut self) {
        let l = self.l;
        let md = l.md();
        if self.l.fmu.id == CONTROLLER {
            self.pos = (self.pos + self.r.uniform(-3e-4, 3e-4)).clamp(0.0, 0.025);
            self.pres = (self.pres + self.r.uniform(-2e4, 2e4)).clamp(1.2e5, 9.5e5);
            if self.r.chance(0.05) {
                self.pos_ref = self.r.uniform(0.005, 0.02);
            }
            let vr = [md.vr("position"), md.vr("pressure"), md.vr("position_ref")];
            let mut v = [self.pos, self.pres, self.pos_ref];
            if self.r.chance(0.05) {
                // A bad measurement: NaN/Inf (a sensor fault when nan_is_sensor_fault) or implausible.
                v[self.r.below(2)] = *self.r.pick(&[f64::NAN, f64::INFINITY, -1.0, 0.5, 0.0, 2e6, 1e308]);
            }
            self.call(format!("fmi2SetReal({})", Self::desc_vals(&vr, &v)), A_SET, false, |s| s.inst.set_real(&vr, &v));
        } else {
            let vr = [md.vr("valve_supply"), md.vr("valve_exhaust")];
            let (a, b) = (self.r.chance(0.4), self.r.chance(0.4));
            let v = [a, b && !a];
            self.call(format!("fmi2SetBoolean({})", Self::desc_vals(&vr, &v)), A_SET, false, |s| s.inst.set_boolean(&vr, &v));
        }
        self.do_step();
    }

    fn terminate(&mut self) {
        self.transition("fmi2Terminate", A_TERMINATE, TERMINATED, |s| s.inst.terminate());
    }

    fn reset(&mut self) {
        if self.call("fmi2Reset".into(), A_ALL, true, |s| s.inst.reset()) <= WARNING {
            self.sh.state = INSTANTIATED;
            self.sh.time = 0.0;
            self.sh.stop = None;
        }
    }

    fn set_values(&mut self) {
        let ty = *self.r.pick(&[Ty::Real, Ty::Real, Ty::Integer, Ty::Boolean]);
        let refs = self.vrs(ty);
        let vr: Vec<u32> = refs.iter().map(|r| r.0).collect();
        let n = vr.len();
        let vrp = self.maybe_null(vr.as_ptr(), n);
        match ty {
            Ty::Real => {
                let v: Vec<f64> = refs.iter().map(|r| self.real_value(r.1.as_ref())).collect();
                let vp = self.maybe_null(v.as_ptr(), n);
                let d = format!("fmi2SetReal({}){}", Self::desc_vals(&vr, &v), nulls(vrp, vp));
                self.call(d, A_SET, false, |s| unsafe { (s.api.fmi2SetReal)(s.inst.c, vrp, n, vp) });
            }
            Ty::Integer => {
                let v: Vec<c_int> = refs.iter().map(|r| self.int_value(r.1.as_ref())).collect();
                let vp = self.maybe_null(v.as_ptr(), n);
                let d = format!("fmi2SetInteger({}){}", Self::desc_vals(&vr, &v), nulls(vrp, vp));
                self.call(d, A_SET, false, |s| unsafe { (s.api.fmi2SetInteger)(s.inst.c, vrp, n, vp) });
            }
            _ => {
                let v: Vec<c_int> = (0..n).map(|_| *self.r.pick(&[0, 1, 0, 1, 0, 1, 2, -1, i32::MIN])).collect();
                let vp = self.maybe_null(v.as_ptr(), n);
                let d = format!("fmi2SetBoolean({}){}", Self::desc_vals(&vr, &v), nulls(vrp, vp));
                self.call(d, A_SET, false, |s| unsafe { (s.api.fmi2SetBoolean)(s.inst.c, vrp, n, vp) });
            }
        }
    }

    fn get_values(&mut self) {
        let ty = *self.r.pick(&[Ty::Real, Ty::Integer, Ty::Boolean]);
        let vr: Vec<u32> = self.vrs(ty).into_iter().map(|r| r.0).collect();
        let n = vr.len();
        let vrp = self.maybe_null(vr.as_ptr(), n);
        let null_out = n > 0 && self.r.chance(0.03);
        let d = format!("fmi2Get{ty:?}({vr:?}){}", if null_out { " value=NULL" } else { "" });
        match ty {
            Ty::Real => {
                const SENTINEL: u64 = 0x7ff8_dead_beef_0000;
                let mut v = vec![f64::from_bits(SENTINEL); n];
                let vp = if null_out { std::ptr::null_mut() } else { v.as_mut_ptr() };
                let st = self.call(d.clone(), A_GET, false, |s| unsafe { (s.api.fmi2GetReal)(s.inst.c, vrp, n, vp) });
                if st == OK && v.iter().any(|x| x.to_bits() == SENTINEL) {
                    self.fail(&format!("{d} returned OK but left a value unwritten"));
                }
            }
            Ty::Integer => {
                let mut v = vec![0; n];
                let vp = if null_out { std::ptr::null_mut() } else { v.as_mut_ptr() };
                self.call(d, A_GET, false, |s| unsafe { (s.api.fmi2GetInteger)(s.inst.c, vrp, n, vp) });
            }
            _ => {
                let mut v = vec![-7; n];
                let vp = if null_out { std::ptr::null_mut() } else { v.as_mut_ptr() };
                let st = self.call(d.clone(), A_GET, false, |s| unsafe { (s.api.fmi2GetBoolean)(s.inst.c, vrp, n, vp) });
                if st == OK && v.iter().any(|&b| b != TRUE && b != FALSE) {
                    self.fail(&format!("{d} returned OK with values {v:?}, not fmi2True/fmi2False"));
                }
            }
        }
    }

    fn strings(&mut self) {
        let vr: Vec<u32> = (0..self.r.below(3)).map(|_| *self.r.pick(&[0, 1, 2, 200, 12345])).collect();
        let n = vr.len();
        if self.r.chance(0.5) {
            let mut v: Vec<*const c_char> = vec![std::ptr::null(); n];
            self.call(format!("fmi2GetString({vr:?})"), A_GET, false, |s| unsafe {
                (s.api.fmi2GetString)(s.inst.c, vr.as_ptr(), n, v.as_mut_ptr())
            });
        } else {
            let text = CString::new("%s%n").unwrap();
            let v: Vec<*const c_char> = (0..n).map(|i| if i == 1 { std::ptr::null() } else { text.as_ptr() }).collect();
            self.call(format!("fmi2SetString({vr:?})"), A_SET, false, |s| unsafe {
                (s.api.fmi2SetString)(s.inst.c, vr.as_ptr(), n, v.as_ptr())
            });
        }
    }

    fn debug_logging(&mut self) {
        let on = self.r.chance(0.6);
        let l = self.l;
        let cats = &l.md().log_categories;
        let names: Vec<CString> = (0..self.r.below(4))
            .map(|_| {
                if self.r.chance(0.85) {
                    CString::new(self.r.pick(cats).as_str()).unwrap()
                } else {
                    CString::new(*self.r.pick(&["bogus", "", "logall", "%s%n"])).unwrap()
                }
            })
            .collect();
        let mut ptrs: Vec<*const c_char> = names.iter().map(|c| c.as_ptr()).collect();
        if !ptrs.is_empty() && self.r.chance(0.05) {
            ptrs[0] = std::ptr::null();
        }
        let n = ptrs.len();
        let p = if n > 0 && self.r.chance(0.05) { std::ptr::null() } else { ptrs.as_ptr() };
        let d = format!("fmi2SetDebugLogging({on}, {names:?}){}", if p.is_null() { " categories=NULL" } else { "" });
        self.call(d, A_ALL, false, |s| unsafe { (s.api.fmi2SetDebugLogging)(s.inst.c, c_int::from(on), n, p) });
    }

    fn status(&mut self) {
        let kind = *self.r.pick(&[0, 1, 2, 3, 2, 3, -1, 99]);
        let null = self.r.chance(0.1);
        let which = self.r.below(5);
        let name = ["fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"][which];
        let d = format!("{name}(kind {kind}){}", if null { " value=NULL" } else { "" });
        let mut i: c_int = 0;
        let mut x: f64 = 0.0;
        let mut sp: *const c_char = std::ptr::null();
        self.call(d, A_STATUS, false, |s| unsafe {
            let (a, c) = (s.api, s.inst.c);
            let ip = if null { std::ptr::null_mut() } else { &mut i as *mut c_int };
            match which {
                0 => (a.fmi2GetStatus)(c, kind, ip),
                1 => (a.fmi2GetRealStatus)(c, kind, if null { std::ptr::null_mut() } else { &mut x }),
                2 => (a.fmi2GetIntegerStatus)(c, kind, ip),
                3 => (a.fmi2GetBooleanStatus)(c, kind, ip),
                _ => (a.fmi2GetStringStatus)(c, kind, if null { std::ptr::null_mut() } else { &mut sp }),
            }
        });
    }

    fn unsupported(&mut self) {
        let vr = [1u32, 2];
        let mut out = [0.0f64; 2];
        let order = [1 as c_int, 1];
        match self.r.below(4) {
            0 => self.call("fmi2GetDirectionalDerivative".into(), A_GET, false, |s| unsafe {
                (s.api.fmi2GetDirectionalDerivative)(s.inst.c, vr.as_ptr(), 2, vr.as_ptr(), 2, out.as_ptr(), out.as_mut_ptr())
            }),
            1 => self.call("fmi2SetRealInputDerivatives".into(), A_SET, false, |s| unsafe {
                (s.api.fmi2SetRealInputDerivatives)(s.inst.c, vr.as_ptr(), 2, order.as_ptr(), out.as_ptr())
            }),
            2 => self.call("fmi2GetRealOutputDerivatives".into(), A_OUT_DER, false, |s| unsafe {
                (s.api.fmi2GetRealOutputDerivatives)(s.inst.c, vr.as_ptr(), 2, order.as_ptr(), out.as_mut_ptr())
            }),
            _ => self.call("fmi2CancelStep".into(), A_NEVER, false, |s| unsafe { (s.api.fmi2CancelStep)(s.inst.c) }),
        };
    }

    /// A live state, a stale (freed) one, NULL or a junk pointer; and whether it is live.
    fn some_state(&mut self, live_bias: f64) -> (*mut c_void, bool) {
        let live: Vec<usize> = {
            let mut v: Vec<usize> = self.sh.live.keys().copied().collect();
            v.sort();
            v
        };
        let p = if !live.is_empty() && self.r.chance(live_bias) {
            *self.r.pick(&live)
        } else {
            match self.r.below(3) {
                0 if !self.sh.stale.is_empty() => *self.r.pick(&self.sh.stale),
                1 => 0,
                _ => 0x1000 + 8 * self.r.below(64),
            }
        };
        (p as *mut c_void, self.sh.live.contains_key(&p))
    }

    fn snap_now(&self) -> Snap {
        Snap { state: self.sh.state, time: self.sh.time, stop: self.sh.stop }
    }

    fn get_state(&mut self) {
        let (mut p, live) = if self.sh.live.len() < 6 && self.r.chance(0.7) {
            (std::ptr::null_mut(), false)
        } else {
            self.some_state(0.85)
        };
        let valid = p.is_null() || live;
        let before = self.snap_now();
        let d = format!("fmi2GetFMUstate(into {p:?})");
        let st = self.call(d, A_ALL, valid, |s| unsafe { (s.api.fmi2GetFMUstate)(s.inst.c, &mut p) });
        if st == OK {
            self.sh.live.insert(p as usize, before);
            self.sh.stale.retain(|&s| s != p as usize);
        }
    }

    fn set_state(&mut self) {
        let (p, live) = self.some_state(0.85);
        let st = self.call(format!("fmi2SetFMUstate({p:?})"), A_ALL, live, |s| unsafe { (s.api.fmi2SetFMUstate)(s.inst.c, p) });
        if st == OK {
            let snap = self.sh.live[&(p as usize)];
            self.sh.state = snap.state;
            self.sh.time = snap.time;
            self.sh.stop = snap.stop;
        }
    }

    fn free_state(&mut self) {
        let (mut p, live) = self.some_state(0.8);
        let valid = live || p.is_null();
        let q = p;
        let st = self.call(format!("fmi2FreeFMUstate({p:?})"), A_ALL, valid, |s| unsafe { (s.api.fmi2FreeFMUstate)(s.inst.c, &mut p) });
        if st == OK && !q.is_null() {
            self.sh.live.remove(&(q as usize));
            self.sh.stale.push(q as usize);
            if !p.is_null() {
                self.fail("fmi2FreeFMUstate returned OK but did not set the pointer to NULL");
            }
        }
    }

    fn serialize(&mut self, pool: &mut Vec<Vec<u8>>) {
        let (p, live) = self.some_state(0.9);
        let mut size = 0usize;
        let st = self.call(format!("fmi2SerializedFMUstateSize({p:?})"), A_ALL, live, |s| unsafe {
            (s.api.fmi2SerializedFMUstateSize)(s.inst.c, p, &mut size)
        });
        if st != OK {
            return;
        }
        if size > 1 << 20 {
            self.fail(&format!("fmi2SerializedFMUstateSize gave {size} bytes"));
        }
        let (len, ok) = match self.r.weighted(&[80, 10, 10]) {
            0 => (size, true),
            1 => (size - 1, false),
            _ => (size + 16, true),
        };
        let mut buf = vec![0u8; len + 8];
        let st = self.call(format!("fmi2SerializeFMUstate({p:?}, {len} bytes)"), A_ALL, ok, |s| unsafe {
            (s.api.fmi2SerializeFMUstate)(s.inst.c, p, buf.as_mut_ptr() as *mut c_char, len)
        });
        if st == OK {
            if buf[size..].iter().any(|&b| b != 0) {
                self.fail("fmi2SerializeFMUstate wrote past the size it reported");
            }
            buf.truncate(size);
            if pool.len() < 32 {
                pool.push(buf);
            } else {
                let k = self.r.below(pool.len());
                pool[k] = buf;
            }
        }
    }

    fn deserialize(&mut self, pool: &[Vec<u8>]) {
        let (bytes, intact): (Vec<u8>, bool) = match self.r.weighted(&[45, 40, 10, 5]) {
            0 if !pool.is_empty() => (self.r.pick(pool).clone(), true),
            1 if !pool.is_empty() => {
                let b = self.r.pick(pool).clone();
                let other = self.r.pick(pool).clone();
                (mutate(&mut self.r, b, &other), false)
            }
            3 => (Vec::new(), false),
            _ => ((0..self.r.below(300)).map(|_| self.r.u64() as u8).collect(), false),
        };
        let null_bytes = self.r.chance(0.03);
        let (mut into, live) = if self.r.chance(0.8) || self.sh.live.is_empty() {
            (std::ptr::null_mut(), false)
        } else {
            self.some_state(0.8)
        };
        let target_ok = into.is_null() || live;
        let d = format!(
            "fmi2DeSerializeFMUstate({} bytes {}, into {into:?}){}",
            bytes.len(),
            if intact { "intact".to_string() } else { format!("{:02x?}", &bytes[..bytes.len().min(48)]) },
            if null_bytes { " serializedState=NULL" } else { "" }
        );
        let bp = if null_bytes { std::ptr::null() } else { bytes.as_ptr() as *const c_char };
        let st = self.call(d, A_ALL, intact && target_ok && !null_bytes, |s| unsafe {
            (s.api.fmi2DeSerializeFMUstate)(s.inst.c, bp, bytes.len(), &mut into)
        });
        if st == OK {
            self.stats.accepted += 1;
            let Some(snap) = parse_snap(&bytes) else { self.fail("accepted bytes without a layer header") };
            self.sh.live.insert(into as usize, snap);
            self.sh.stale.retain(|&s| s != into as usize);
        } else {
            self.stats.refused += 1;
        }
    }
}

fn nulls<A, B>(a: *const A, b: *const B) -> &'static str {
    match (a.is_null(), b.is_null()) {
        (false, false) => "",
        (true, false) => " vr=NULL",
        (false, true) => " value=NULL",
        (true, true) => " vr=NULL value=NULL",
    }
}

fn api_sequence(l: &Loaded, seed: u64, pool: &mut Vec<Vec<u8>>, stats: &mut Stats, out: &mut Out) {
    let api = &l.api;
    let mut r = R::new(seed);
    // fmi2Instantiate with random but mostly valid arguments.
    let name_ok = r.chance(0.95);
    let name = if name_ok { format!("fuzz{}{}", r.below(100), if r.chance(0.1) { " %s%n\u{e9}" } else { "" }) } else { String::new() };
    let ty_ok = r.chance(0.97);
    let guid_ok = r.chance(0.95);
    let guid = if guid_ok { l.guid().to_string() } else { r.pick(&["{00000000-0000-0000-0000-000000000000}", "", "x"]).to_string() };
    let resources = r.pick(&["file:///tmp/", "file:///tmp/a%20b/", "http://example.com/", "file://host/x", "file:///bad%zz", ""]).to_string();
    let null_res = r.chance(0.1);
    let logging_on = r.chance(0.7);
    let cname = CString::new(name.clone()).unwrap();
    let cguid = CString::new(guid.clone()).unwrap();
    let cres = CString::new(resources.clone()).unwrap();
    let desc = format!(
        "fmi2Instantiate({name:?}, {}, guid {}, resources {}, loggingOn {logging_on})",
        if ty_ok { "CS" } else { "fmuType 7" },
        if guid_ok { "ok" } else { guid.as_str() },
        if null_res { "NULL" } else { resources.as_str() }
    );
    out.line(&format!("  {desc}"));
    let raw = unsafe {
        instantiate_raw(
            api,
            cname.as_ptr(),
            // The sequences below follow the Co-Simulation state machine, so the invalid type is
            // neither interface (the actuator's Model Exchange: tests/model_exchange_hostile.rs).
            if ty_ok { CO_SIMULATION } else { 7 },
            cguid.as_ptr(),
            if null_res { std::ptr::null() } else { cres.as_ptr() },
            true,
            logging_on,
        )
    };
    let valid = name_ok && ty_ok && guid_ok;
    stats.calls += 1;
    if raw.c.is_null() {
        out.line("    = NULL");
        assert!(!valid, "{}: {desc} returned NULL with valid arguments; log:\n{}", l.fmu.id, raw.sink.texts());
        assert!(
            raw.sink.all().iter().any(|m| m.status == ERROR),
            "{}: {desc} returned NULL without logging an error (seed {seed:#x})",
            l.fmu.id
        );
        return;
    }
    out.line("    = instance");
    assert!(valid, "{}: {desc} accepted invalid arguments (seed {seed:#x})", l.fmu.id);
    let inst = Inst::from_raw(api, raw, &name);
    let mut s = Seq {
        l,
        api,
        inst,
        sh: Shadow { state: INSTANTIATED, time: 0.0, stop: None, live: HashMap::new(), stale: Vec::new() },
        r,
        seed,
        out,
        log: vec![format!("  {desc}"), "    = instance".into()],
        stats,
        pos: 0.01,
        pres: 4.2e5,
        pos_ref: 0.012,
    };
    let n_calls = 20 + s.r.below(181);
    for _ in 0..n_calls {
        // Lean towards the life cycle, otherwise anything.
        let natural = s.r.chance(0.7);
        match (natural, s.sh.state) {
            (true, INSTANTIATED) => {
                if l.fmu.id == CONTROLLER && s.r.chance(0.15) {
                    // NaN/Inf measurements as sensor faults (fmi2Warning) rather than errors.
                    let vr = [l.md().vr("nan_is_sensor_fault")];
                    let on = s.r.chance(0.7);
                    s.call(format!("fmi2SetBoolean({}={on})", vr[0]), A_SET, false, |s| s.inst.set_boolean(&vr, &[on]));
                } else if s.r.chance(0.4) {
                    s.setup()
                } else if s.r.chance(0.3) {
                    s.set_values()
                } else {
                    s.enter()
                }
            }
            (true, INIT) => {
                if s.r.chance(0.3) {
                    s.set_values()
                } else if s.r.chance(0.2) {
                    s.get_values()
                } else {
                    s.exit()
                }
            }
            (true, STEP_COMPLETE) => s.loop_step(),
            (true, _) if s.r.chance(0.7) => s.reset(),
            _ => match s.r.weighted(&[3, 3, 3, 10, 4, 3, 10, 10, 2, 4, 4, 3, 6, 5, 4, 5, 6]) {
                0 => s.setup(),
                1 => s.enter(),
                2 => s.exit(),
                3 => s.do_step(),
                4 => s.terminate(),
                5 => s.reset(),
                6 => s.set_values(),
                7 => s.get_values(),
                8 => s.strings(),
                9 => s.debug_logging(),
                10 => s.status(),
                11 => s.unsupported(),
                12 => s.get_state(),
                13 => s.set_state(),
                14 => s.free_state(),
                15 => s.serialize(pool),
                _ => s.deserialize(pool),
            },
        }
        *s.stats.deepest.entry(state_name(s.sh.state)).or_default() += 1;
    }
    // Free some states explicitly; fmi2FreeInstance frees the rest.
    let mut keys: Vec<usize> = s.sh.live.keys().copied().collect();
    keys.sort();
    for k in keys {
        if !s.r.chance(0.5) {
            continue;
        }
        let mut p = k as *mut c_void;
        s.call(format!("fmi2FreeFMUstate({p:?})"), A_ALL, true, |s| unsafe { (s.api.fmi2FreeFMUstate)(s.inst.c, &mut p) });
    }
    if s.inst.sink.all().iter().any(|m| m.format != "%s") {
        s.fail("a message was logged with a format other than \"%s\"");
    }
    s.out.line("  fmi2FreeInstance");
    drop(s.inst);
}

// ---------------------------------------------------------------------------------------------
// Mutations of serialized states

/// 1 to 4 random mutations of `b` (`other`: a second state for splicing); most of the time the
/// payload length and the CRC are recomputed afterwards, so the payload parser sees the change.
fn mutate(r: &mut R, mut b: Vec<u8>, other: &[u8]) -> Vec<u8> {
    let off = if b.len() >= 16 { payload_offset(&b).min(b.len()) } else { 0 };
    let fix = r.chance(0.7);
    // With the checksum fixed, aim at the payload (header damage is simply refused).
    let pos = |r: &mut R, len: usize| -> usize {
        if len == 0 {
            0
        } else if fix && off + 4 < len && r.chance(0.9) {
            off + r.below(len - 4 - off)
        } else {
            r.below(len)
        }
    };
    for _ in 0..1 + r.below(4) {
        match r.below(9) {
            0 => {
                for _ in 0..1 + r.below(8) {
                    if !b.is_empty() {
                        let p = pos(r, b.len());
                        b[p] ^= 1 << r.below(8);
                    }
                }
            }
            1 if !b.is_empty() => {
                let p = pos(r, b.len());
                let x = r.u64() as u8;
                b[p] = *r.pick(&[0, 1, 2, 3, 7, 8, 0x7f, 0x80, 0xfe, 0xff, x]);
            }
            2 if b.len() >= 8 => {
                // An 8-byte field (f64 / u64) with an interesting value.
                let p = pos(r, b.len() - 7).min(b.len() - 8);
                let v: u64 = match r.below(3) {
                    0 => r.pick(INTERESTING_REALS).to_bits(),
                    1 => *r.pick(&[0, 1, u64::MAX, i64::MAX as u64, i64::MIN as u64, 1 << 32, 1 << 53, 1_000_000_000_000]),
                    _ => r.u64(),
                };
                b[p..p + 8].copy_from_slice(&v.to_le_bytes());
            }
            3 if b.len() >= 4 => {
                let p = pos(r, b.len() - 3).min(b.len() - 4);
                b[p..p + 4].copy_from_slice(&r.pick(INTERESTING_INTS).to_le_bytes());
            }
            4 => {
                let n = r.below(b.len() + 1);
                b.truncate(n);
            }
            5 => {
                for _ in 0..1 + r.below(32) {
                    b.push(r.u64() as u8);
                }
            }
            6 if !other.is_empty() => {
                let i = r.below(b.len() + 1);
                let j = r.below(other.len());
                b.truncate(i);
                b.extend_from_slice(&other[j..]);
            }
            7 if b.len() > 2 => {
                // Delete or duplicate a chunk.
                let p = pos(r, b.len());
                let n = 1 + r.below(16.min(b.len() - p));
                if r.chance(0.5) {
                    b.drain(p..p + n);
                } else {
                    let chunk = b[p..p + n].to_vec();
                    b.splice(p..p, chunk);
                }
            }
            _ => {
                if !b.is_empty() {
                    let p = pos(r, b.len());
                    b[p] = b[p].wrapping_add(1);
                }
            }
        }
    }
    if fix && b.len() >= 16 {
        let off = payload_offset(&b);
        if off + 4 <= b.len() && r.chance(0.8) {
            let n = (b.len() - 4 - off) as u32;
            b[off - 4..off].copy_from_slice(&n.to_le_bytes());
        }
        fix_crc(&mut b);
    }
    b
}

// ---------------------------------------------------------------------------------------------
// The deserialization fuzzer

struct Bases {
    /// (label, bytes) of valid states of each FMU.
    ctrl: Vec<(String, Vec<u8>)>,
    plant: Vec<(String, Vec<u8>)>,
}

fn reference(t: f64) -> f64 {
    if t < 0.05 {
        0.010
    } else if t < 0.3 {
        0.016
    } else {
        0.008
    }
}

fn ser(i: &Inst) -> Vec<u8> {
    let mut s = i.get_state();
    let b = i.serialize(s);
    i.must("free", i.free_state(&mut s));
    b
}

/// Valid serialized states of both FMUs: instantiated, in initialisation mode, mid-move, holding,
/// in a sensor fault (NaN accepted as a fault), terminated, in the Error state.
fn base_states(c: &Loaded, p: &Loaded) -> Bases {
    let mut b = Bases { ctrl: Vec::new(), plant: Vec::new() };
    let fresh_c = c.inst("base.c");
    let fresh_p = p.inst("base.p");
    b.ctrl.push(("instantiated".into(), ser(&fresh_c)));
    b.plant.push(("instantiated".into(), ser(&fresh_p)));
    fresh_c.must("setup", fresh_c.setup(0.0, Some(10.0)));
    fresh_c.must("enter", fresh_c.enter_init());
    fresh_p.must("setup", fresh_p.setup(0.0, Some(10.0)));
    fresh_p.must("enter", fresh_p.enter_init());
    b.ctrl.push(("init".into(), ser(&fresh_c)));
    b.plant.push(("init".into(), ser(&fresh_p)));

    let h = 1e-3;
    let mut pair = Pair::new(c, p, "base", 0.010, reference(0.0));
    for i in 0..500u64 {
        pair.step(i, h, reference(i as f64 * h));
        if [0, 60, 120, 290, 499].contains(&i) {
            b.ctrl.push((format!("t={} ms", i + 1), ser(&pair.ctrl)));
            b.plant.push((format!("t={} ms", i + 1), ser(&pair.plant)));
        }
    }
    pair.ctrl.must("terminate", pair.ctrl.terminate());
    pair.plant.must("terminate", pair.plant.terminate());
    b.ctrl.push(("terminated".into(), ser(&pair.ctrl)));
    b.plant.push(("terminated".into(), ser(&pair.plant)));

    // A controller in a sensor fault (NaN position accepted with nan_is_sensor_fault = true).
    let mut pair = Pair::instantiate(c, p, "base.fault");
    let vr = c.md().vr("nan_is_sensor_fault");
    pair.ctrl.must("nan_is_sensor_fault", pair.ctrl.set_boolean(&[vr], &[true]));
    pair.init(0.010, 0.012);
    for i in 0..100u64 {
        pair.step(i, h, 0.012);
    }
    let w = pair.w;
    let st = pair.ctrl.set_real(&[w.c_pos], &[f64::NAN]);
    assert_eq!(st, WARNING, "NaN with nan_is_sensor_fault");
    pair.ctrl.must("step", pair.ctrl.do_step(0.1, h));
    b.ctrl.push(("sensor fault".into(), ser(&pair.ctrl)));
    // Error state.
    assert_eq!(pair.ctrl.do_step(5.0, h), ERROR);
    assert_eq!(pair.plant.do_step(5.0, h), ERROR);
    b.ctrl.push(("error".into(), ser(&pair.ctrl)));
    b.plant.push(("error".into(), ser(&pair.plant)));
    b
}

fn deser_campaign(id: &str, master: u64, iters: u64, out: &mut Out) {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let t0 = Instant::now();
    let bases = base_states(&c, &p);
    let l = if id == CONTROLLER { &c } else { &p };
    let n = iters * if id == CONTROLLER { DESER_PER_ITER_CONTROLLER } else { DESER_PER_ITER_ACTUATOR };
    let mut stats = Stats::default();
    let mut inst = l.inst("fuzz.deser");
    for k in 0..n {
        if k % 100 == 99 {
            inst = l.inst("fuzz.deser");
        }
        let seed = case_seed(master, "deser", id, k);
        out.line(&format!("case {k} seed {seed:#018x} (replay: CLUTCH_FUZZ_REPLAY=deser:{id}:{seed:#x})"));
        deser_case(l, &inst, &bases, id, seed, &mut stats, out);
    }
    out.line(&format!(
        "summary deser {id}: {n} mutated states in {:.1} s: accepted {} (stepped {}), refused {}; {} calls (OK {}, Warning {}, Discard {}, Error {})",
        t0.elapsed().as_secs_f64(),
        stats.accepted,
        stats.stepped,
        stats.refused,
        stats.calls,
        stats.by_status[0],
        stats.by_status[1],
        stats.by_status[2],
        stats.by_status[3],
    ));
}

fn deser_case(l: &Loaded, inst: &Inst, bases: &Bases, id: &str, seed: u64, stats: &mut Stats, out: &mut Out) {
    let mut r = R::new(seed);
    let own = if id == CONTROLLER { &bases.ctrl } else { &bases.plant };
    let foreign = if id == CONTROLLER { &bases.plant } else { &bases.ctrl };
    let (label, base) = r.pick(own).clone();
    let (olabel, other) = if r.chance(0.85) { r.pick(own).clone() } else { r.pick(foreign).clone() };
    let bytes = mutate(&mut r, base.clone(), &other);
    let mut calls = vec![format!("  base {label:?} ({} bytes), splice partner {olabel:?}", base.len())];
    calls.push(format!("  bytes ({}): {:02x?}", bytes.len(), bytes));
    out.line(&calls[0]);
    out.line(&format!("  {} bytes, differing at {:?}", bytes.len(), diff_positions(&base, &bytes)));
    let mut d = DCase { id, seed, calls, out, stats };
    let mut s: *mut c_void = std::ptr::null_mut();
    let st = d.check(inst, "fmi2DeSerializeFMUstate".into(), |i| unsafe {
        (i.api.fmi2DeSerializeFMUstate)(i.c, bytes.as_ptr() as *const c_char, bytes.len(), &mut s)
    });
    if st != OK {
        d.stats.refused += 1;
        if !s.is_null() {
            d.fail(inst, "a refused state set the FMUstate pointer");
        }
        return;
    }
    d.stats.accepted += 1;
    let st = d.check(inst, "fmi2SetFMUstate".into(), |i| i.set_state(s));
    if st != OK {
        d.fail(inst, "an accepted state could not be set");
    }
    // Re-serialized, an accepted state is accepted again.
    if r.chance(0.25) {
        let b2 = ser(inst);
        let mut s2: *mut c_void = std::ptr::null_mut();
        let st = d.check(inst, "fmi2DeSerializeFMUstate(re-serialized)".into(), |i| unsafe {
            (i.api.fmi2DeSerializeFMUstate)(i.c, b2.as_ptr() as *const c_char, b2.len(), &mut s2)
        });
        if st != OK {
            d.fail(inst, "the re-serialized accepted state is refused");
        }
        d.check(inst, "fmi2FreeFMUstate(re-serialized)".into(), |i| i.free_state(&mut s2));
    }
    let snap = parse_snap(&bytes).unwrap();
    let md = l.md();
    let (reals, ints, bools) = (md.outputs_of(Ty::Real), md.outputs_of(Ty::Integer), md.outputs_of(Ty::Boolean));
    let mut t = snap.time;
    for k in 0..5 {
        d.check(inst, format!("get outputs ({} reals)", reals.len()), |i| {
            let a = i.get_real(&reals).0;
            let b = i.get_integer(&ints).0;
            let c = i.get_boolean(&bools).0;
            a.max(b).max(c)
        });
        if id == CONTROLLER {
            let vr = [md.vr("position"), md.vr("pressure"), md.vr("position_ref")];
            let v = [0.01 + 1e-4 * k as f64, 4e5, 0.012];
            d.check(inst, "fmi2SetReal(position, pressure, position_ref)".into(), |i| i.set_real(&vr, &v));
        } else {
            let vr = [md.vr("valve_supply"), md.vr("valve_exhaust")];
            d.check(inst, "fmi2SetBoolean(valves)".into(), |i| i.set_boolean(&vr, &[k % 2 == 0, false]));
        }
        let h = if r.chance(0.8) { 1e-3 } else { r.uniform(1e-4, 0.05) };
        let st = d.check(inst, format!("fmi2DoStep({t:e}, {h:e})"), |i| i.do_step(t, h));
        if st != OK {
            break;
        }
        d.stats.stepped += 1;
        t += h;
    }
    d.check(inst, "fmi2FreeFMUstate".into(), |i| i.free_state(&mut s));
}

/// One deserialization case: its calls so far, and the oracles of every call.
struct DCase<'o> {
    id: &'o str,
    seed: u64,
    calls: Vec<String>,
    out: &'o mut Out,
    stats: &'o mut Stats,
}

impl DCase<'_> {
    fn fail(&self, inst: &Inst, msg: &str) -> ! {
        let all = inst.sink.all();
        panic!(
            "{id} deserialization case seed {seed:#x}: {msg}\n(replay: CLUTCH_FUZZ_REPLAY=deser:{id}:{seed:#x})\n{}\nFMU log (last 20 lines):\n{}",
            self.calls.join("\n"),
            all[all.len().saturating_sub(20)..].iter().map(|l| format!("[{}] {}", status_name(l.status), l.text)).collect::<Vec<_>>().join("\n"),
            id = self.id,
            seed = self.seed,
        )
    }

    fn check(&mut self, inst: &Inst, what: String, f: impl FnOnce(&Inst) -> Status) -> Status {
        self.out.line(&format!("  {what}"));
        let n = inst.sink.len();
        let st = f(inst);
        self.calls.push(format!("  {what} = {}", status_name(st)));
        self.out.line(&format!("    = {}", status_name(st)));
        self.stats.calls += 1;
        if let Some(c) = self.stats.by_status.get_mut(st as usize) {
            *c += 1;
        }
        match st {
            OK | WARNING | DISCARD => {}
            ERROR => {
                if !inst.sink.lines.lock().unwrap()[n..].iter().any(|l| l.status == ERROR) {
                    self.fail(inst, &format!("{what} returned fmi2Error without logging an error"));
                }
            }
            FATAL => self.fail(inst, &format!("{what} returned fmi2Fatal (a panic inside the FMU)")),
            s => self.fail(inst, &format!("{what} returned the invalid status {s}")),
        }
        st
    }
}

fn diff_positions(a: &[u8], b: &[u8]) -> String {
    let d: Vec<usize> = (0..a.len().min(b.len())).filter(|&i| a[i] != b[i]).collect();
    let mut s = format!("{:?}", &d[..d.len().min(24)]);
    if d.len() > 24 {
        s += &format!(" (+{})", d.len() - 24);
    }
    if a.len() != b.len() {
        s += &format!(" length {} -> {}", a.len(), b.len());
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Regression tests: every failure the fuzzers found, as its minimal call sequence.

/// Not a finding: guards the fuzzer itself (its model of the state machine and its oracles) on a
/// fixed short sequence, so that a change of the harness that makes every call "illegal" is seen.
#[test]
fn fuzzer_model_agrees_on_a_plain_life_cycle() {
    let l = Loaded::new(ACTUATOR);
    let i = l.inst("plain");
    let md = l.md();
    assert_eq!(i.do_step(0.0, 1e-3), ERROR, "doStep in Instantiated");
    assert_eq!(i.reset(), OK);
    i.must("setup", i.setup(0.0, Some(1.0)));
    i.must("enter", i.enter_init());
    i.must("exit", i.exit_init());
    i.must("step", i.do_step(0.0, 1e-3));
    let mut s = i.get_state();
    let b = i.serialize(s);
    let snap = parse_snap(&b).unwrap();
    assert_eq!((snap.state, snap.time, snap.stop), (STEP_COMPLETE, 1e-3, Some(1.0)));
    assert_eq!(i.set_real(&[md.vr("A")], &[1.0]), ERROR, "fixed parameter after init");
    assert_eq!(i.set_boolean(&[md.vr("valve_supply")], &[true]), ERROR, "set in the Error state");
    assert_eq!(i.set_state(s), OK, "state functions are allowed in the Error state");
    i.must("step after restore", i.do_step(1e-3, 1e-3));
    i.must("free", i.free_state(&mut s));
}

/// Runs the test `worker` of this binary in a child process (CLUTCH_FUZZ_CHILD=1 set) and
/// returns its exit status (None if it did not finish within `limit`: killed) and stdout.
fn in_child(worker: &str, limit: Duration) -> (Option<std::process::ExitStatus>, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", worker, "--nocapture", "--test-threads=1"])
        .env("CLUTCH_FUZZ_CHILD", "1")
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return (Some(st), std::fs::read_to_string(&out).unwrap_or_default());
        }
        if t0.elapsed() > limit {
            child.kill().ok();
            child.wait().ok();
            return (None, std::fs::read_to_string(&out).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Found by `fuzz_call_sequences` (seed 0xC1C7F02220240007, ClutchActuator sequence 335):
/// fmi2DoStep never returned when the start time was so large that the plant's integration substep
/// (2e-5 s, the fixed-step RK4 of then) was below half an ulp of the time (ulp(4.5e15) = 0.5):
/// t + substep == t, the substep loop made no progress. Minimal sequence: fmi2SetupExperiment(start 4.5e15), enter, exit,
/// fmi2DoStep(4.5e15, 0.62). Expected: the call returns (fmi2Error with a message, or a
/// computed step), never a hang. The controller gets the same sequence. Fixed in c3e2ed7 (both
/// FMUs refuse a step that cannot advance the time, the plant a sub-step below the resolution).
#[test]
fn regression_step_at_a_huge_start_time_returns() {
    let limit = Duration::from_secs(5);
    match in_child("regression_step_at_a_huge_start_time_worker", limit) {
        (None, out) => panic!(
            "a step at a huge start time did not return within {} s (HANG; the last line is the call):\n{out}",
            limit.as_secs()
        ),
        (Some(st), out) => {
            println!("{out}");
            assert!(st.success(), "the worker failed ({st}):\n{out}");
        }
    }
}

#[test]
fn regression_step_at_a_huge_start_time_worker() {
    if std::env::var_os("CLUTCH_FUZZ_CHILD").is_none() {
        return;
    }
    for id in [CONTROLLER, ACTUATOR] {
        let l = Loaded::new(id);
        for (start, h) in [(4.5e15, 1e-3), (4.5e15, 0.62), (1e300, 1.0)] {
            let i = l.inst("huge-start");
            i.must("setup", i.setup(start, None));
            i.must("enter", i.enter_init());
            i.must("exit", i.exit_init());
            println!("{id}: fmi2DoStep({start:e}, {h}) ...");
            let n = i.sink.len();
            let st = i.do_step(start, h);
            let log = i.sink.since(n).iter().map(|l| l.text.clone()).collect::<Vec<_>>().join(" | ");
            println!("{id}: fmi2DoStep({start:e}, {h}) = {} {log}", status_name(st));
            assert!(matches!(st, OK | WARNING | DISCARD | ERROR), "{id}: status {}", status_name(st));
            assert!(st != ERROR || !log.is_empty(), "{id}: fmi2Error without a message");
        }
    }
}
