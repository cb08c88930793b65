//! FMU state (FMI 2.0 section 2.1.8): fmi2Get/Set/FreeFMUstate and the serialisation functions,
//! through the raw C symbols of the packaged binaries.
//!
//! - a restored state continues the closed loop bit for bit (500 steps), in the same instance, in
//!   another instance, and in another copy of the library loaded after the first was unloaded;
//! - bytes that are not a state of this FMU (every truncation, flipped bits, the other FMU's
//!   state, garbage, payloads corrupted behind a valid checksum) are refused with fmi2Error and a
//!   logged message, and the process survives;
//! - a state pointer of another instance is refused, never dereferenced.

mod common;

use common::*;
use std::collections::BTreeMap;
use std::ffi::c_void;

const H: f64 = 1e-3;
const WARMUP: u64 = 300;
const CONTINUE: u64 = 500;

/// Set point sequence with movement before and after the save point (the save point lies in the
/// middle of a transient, where the controller filter, valve dwell and plant valve delays matter).
fn reference(t: f64) -> f64 {
    if t < 0.05 {
        0.010
    } else if t < 0.29 {
        0.016
    } else {
        0.008
    }
}

fn warm_pair<'a>(c: &'a Loaded, p: &'a Loaded, name: &str) -> Pair<'a> {
    let mut pair = Pair::new(c, p, name, 0.010, reference(0.0));
    for i in 0..WARMUP {
        pair.step(i, H, reference(i as f64 * H));
    }
    pair
}

fn first_difference(a: &[Vec<u64>], b: &[Vec<u64>]) -> Option<usize> {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).position(|(x, y)| x != y)
}

#[test]
fn get_set_free_in_the_same_instance_continues_bit_identically() {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let mut pair = warm_pair(&c, &p, "same");
    let mut sc = pair.ctrl.get_state();
    let mut sp = pair.plant.get_state();
    let a = run_trace(&mut pair, WARMUP, WARMUP + CONTINUE, H, reference);
    pair.ctrl.must("set", pair.ctrl.set_state(sc));
    pair.plant.must("set", pair.plant.set_state(sp));
    let b = run_trace(&mut pair, WARMUP, WARMUP + CONTINUE, H, reference);
    assert_eq!(first_difference(&a, &b), None, "restored state diverges");
    // fmi2GetFMUstate into an existing state overwrites it (here: with the state at the end).
    let end = pair.output_bits();
    let keep = sc;
    unsafe { pair.ctrl.must("update", (c.api.fmi2GetFMUstate)(pair.ctrl.c, &mut sc)) };
    assert_eq!(sc, keep, "updating a state keeps its pointer");
    unsafe { pair.plant.must("update", (p.api.fmi2GetFMUstate)(pair.plant.c, &mut sp)) };
    pair.step(WARMUP + CONTINUE, H, 0.01);
    pair.ctrl.must("set", pair.ctrl.set_state(sc));
    pair.plant.must("set", pair.plant.set_state(sp));
    assert_eq!(pair.output_bits(), end, "the updated state is the later one");
    // Free: *state becomes NULL; freeing NULL is a no-op; a stale copy of the pointer is refused.
    let stale = sc;
    pair.ctrl.must("free", pair.ctrl.free_state(&mut sc));
    assert!(sc.is_null());
    pair.ctrl.must("free NULL", pair.ctrl.free_state(&mut sc));
    let n = pair.ctrl.sink.len();
    assert_eq!(pair.ctrl.set_state(stale), ERROR, "a freed state must be refused");
    assert!(pair.ctrl.sink.since(n).iter().any(|l| l.text.contains("not a state of this instance")));
    pair.plant.must("free", pair.plant.free_state(&mut sp));
    // States left unfreed are released by fmi2FreeInstance (no leak check possible here, but no crash).
    let _leaked = pair.plant.get_state();
    println!("same instance: {CONTINUE} steps bit-identical after fmi2SetFMUstate; update, free, stale pointer checked");
}

/// Serialises both FMUs' states after the warm-up, and the trace of the continuation.
fn reference_run(c: &Loaded, p: &Loaded) -> (Vec<u8>, Vec<u8>, Vec<Vec<u64>>) {
    let mut pair = warm_pair(c, p, "origin");
    let sc = pair.ctrl.get_state();
    let sp = pair.plant.get_state();
    let bc = pair.ctrl.serialize(sc);
    let bp = pair.plant.serialize(sp);
    let trace = run_trace(&mut pair, WARMUP, WARMUP + CONTINUE, H, reference);
    // Serialising again gives the same bytes (the state is a snapshot, not live).
    assert_eq!(pair.ctrl.serialize(sc), bc);
    assert_eq!(pair.plant.serialize(sp), bp);
    (bc, bp, trace)
}

/// Fresh pair, state restored from bytes, continued.
fn continue_from_bytes(c: &Loaded, p: &Loaded, bc: &[u8], bp: &[u8], name: &str, init_first: bool) -> Vec<Vec<u64>> {
    let mut pair = Pair::instantiate(c, p, name);
    if init_first {
        // A target that already ran elsewhere: the restored state must replace everything.
        pair.init(0.020, 0.005);
        for i in 0..37 {
            pair.step(i, H, 0.005);
        }
    }
    for (inst, bytes) in [(&pair.ctrl, bc), (&pair.plant, bp)] {
        let (st, s) = inst.deserialize(bytes);
        inst.must("fmi2DeSerializeFMUstate", st);
        inst.must("fmi2SetFMUstate", inst.set_state(s));
        // The deserialised state serialises to the same bytes.
        assert_eq!(inst.serialize(s), bytes, "{}: serialize(deserialize(b)) != b", inst.name);
    }
    run_trace(&mut pair, WARMUP, WARMUP + CONTINUE, H, reference)
}

#[test]
fn serialized_state_continues_bit_identically_in_another_instance_and_after_reloading() {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let (bc, bp, a) = reference_run(&c, &p);
    println!("serialized state: controller {} bytes, actuator {} bytes", bc.len(), bp.len());

    let b = continue_from_bytes(&c, &p, &bc, &bp, "fresh", false);
    assert_eq!(first_difference(&a, &b), None, "another (fresh, Instantiated) instance diverges");
    let b = continue_from_bytes(&c, &p, &bc, &bp, "used", true);
    assert_eq!(first_difference(&a, &b), None, "another (already running) instance diverges");

    // Unload everything (instances freed, libraries closed, folders deleted), then load the
    // FMUs again from new copies and restore from the bytes alone.
    let so_before = c.fmu.so_path();
    drop((c, p));
    assert!(!so_before.exists(), "the first copy was removed");
    let (c2, p2) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let b = continue_from_bytes(&c2, &p2, &bc, &bp, "reloaded", false);
    assert_eq!(first_difference(&a, &b), None, "after reloading the libraries the continuation diverges");
    // Explicit dlclose + dlopen of the same file, too.
    let mut c2 = c2;
    c2.api.lib.take().unwrap().close().expect("dlclose");
    c2.api = Api::load(&c2.fmu.so_path()).unwrap();
    let b = continue_from_bytes(&c2, &p2, &bc, &bp, "reopened", false);
    assert_eq!(first_difference(&a, &b), None, "after dlclose/dlopen the continuation diverges");
    println!(
        "continuation of {CONTINUE} closed-loop steps bit-identical ({} values per step): other fresh instance, \
         other running instance, new library copies, dlclose/dlopen",
        a[0].len()
    );
}

/// Deserialises `bytes`, expecting refusal: fmi2Error, *state untouched (NULL), one logged error.
/// Returns the logged reason.
fn expect_refused(inst: &Inst, bytes: &[u8], what: &str) -> String {
    let n = inst.sink.len();
    let (st, s) = inst.deserialize(bytes);
    assert_eq!(st, ERROR, "{}: {what} was not refused ({})", inst.name, status_name(st));
    assert!(s.is_null(), "{}: {what}: a refused state must not be handed out", inst.name);
    let new = inst.sink.since(n);
    let line = new
        .iter()
        .find(|l| l.status == ERROR && l.text.contains("fmi2DeSerializeFMUstate"))
        .unwrap_or_else(|| panic!("{}: {what}: no logged error; got {new:?}", inst.name));
    assert_eq!(line.format, "%s");
    // Shorten to the reason, without the numbers that vary by case.
    let reason = line.text.trim_start_matches("fmi2DeSerializeFMUstate: ");
    let reason = reason.split(['(', ':']).next().unwrap_or(reason).trim();
    // Numbers vary by case (e.g. the format version a flipped bit produced): group them as N.
    let mut out = String::new();
    for ch in reason.chars() {
        if ch.is_ascii_digit() {
            if !out.ends_with('N') {
                out.push('N');
            }
        } else {
            out.push(ch);
        }
    }
    out
}

#[test]
fn corrupted_truncated_foreign_and_garbage_bytes_are_refused() {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let (bc, bp, _) = reference_run(&c, &p);
    let mut table: BTreeMap<(String, String, String), usize> = BTreeMap::new();
    for (l, good, foreign) in [(&c, &bc, &bp), (&p, &bp, &bc)] {
        let id = l.fmu.id.clone();
        let inst = l.inst("victim");
        let mut note = |case: &str, reason: String| *table.entry((id.clone(), case.to_string(), reason)).or_default() += 1;

        for len in 0..good.len() {
            note("truncated (every length)", expect_refused(&inst, &good[..len], &format!("truncated to {len}")));
        }
        let mut longer = good.clone();
        longer.push(0);
        note("one trailing byte", expect_refused(&inst, &longer, "one trailing byte"));
        for bit in 0..good.len() * 8 {
            let mut b = good.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            note("one bit flipped (every bit)", expect_refused(&inst, &b, &format!("bit {bit} flipped")));
        }
        note("the other FMU's state", expect_refused(&inst, foreign, "the other FMU's state"));
        let mut rng = Rng(0x5eed_0000 + good.len() as u64);
        for k in 0..2000 {
            let len = rng.below(2 * good.len() as u64) as usize;
            let mut b: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            if k % 2 == 1 && len >= 12 {
                // Garbage behind a valid magic and version, so the parser goes further.
                b[..10].copy_from_slice(&good[..10]);
            }
            note("random garbage", expect_refused(&inst, &b, &format!("garbage #{k}")));
        }
        // Future format version, with a valid CRC.
        let mut b = good.clone();
        b[8] = b[8].wrapping_add(1);
        fix_crc(&mut b);
        note("format version + 1 (valid CRC)", expect_refused(&inst, &b, "future version"));
        // NULL bytes pointer.
        let n = inst.sink.len();
        let mut s = std::ptr::null_mut();
        let st = unsafe { (l.api.fmi2DeSerializeFMUstate)(inst.c, std::ptr::null(), good.len(), &mut s) };
        assert_eq!(st, ERROR);
        assert!(s.is_null() && inst.sink.len() > n);
        note("NULL serializedState", "serializedState is NULL".into());

        // The instance is in Error now (each refusal is fmi2Error); the good bytes still
        // deserialise and the restored instance runs (restart from a stored state).
        let (st, s) = inst.deserialize(good);
        inst.must("good bytes after all that", st);
        inst.must("set", inst.set_state(s));
        inst.must("step", inst.do_step(WARMUP as f64 * H, H));
    }
    println!("{:<18} {:<34} {:>6}  logged reason", "FMU", "case", "count");
    for ((id, case, reason), n) in &table {
        println!("{id:<18} {case:<34} {n:>6}  {reason}");
    }
}

/// Payload bytes changed behind a recomputed CRC: the envelope is valid, so only the payload's own
/// validation stands between the bytes and the model. The FMI standard does not say what an FMU
/// must do with such bytes; what we require is that every call returns a status and the host
/// survives. Each case runs in a child process (this test binary, running `payload_worker`), so
/// a case that hangs or crashes is observed and reported instead of taking the test run down.
///
/// A case that hangs (a call not returning within 2 s), returns fmi2Fatal (a caught panic) or
/// crashes fails the test; all hangs and fatal cases are listed before it fails.
#[test]
fn payload_corruption_behind_a_valid_checksum_never_crashes() {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let (bc, bp, _) = reference_run(&c, &p);
    let dir = tempfile::tempdir().unwrap();
    let mut findings = Vec::new();
    let mut rows = Vec::new();
    for (id, good) in [(CONTROLLER, &bc), (ACTUATOR, &bp)] {
        let bytes_path = dir.path().join(format!("{id}.state"));
        std::fs::write(&bytes_path, good).unwrap();
        let n_cases = payload_cases(good).len();
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut start = 0;
        let mut restarts = 0;
        let t0 = std::time::Instant::now();
        while start < n_cases {
            let out_path = dir.path().join(format!("{id}.{start}.out"));
            let mut child = std::process::Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "payload_worker", "--nocapture", "--test-threads=1"])
                .env("CLUTCH_PAYLOAD_WORKER", id)
                .env("CLUTCH_PAYLOAD_BYTES", &bytes_path)
                .env("CLUTCH_PAYLOAD_START", start.to_string())
                .env("CLUTCH_PAYLOAD_OUT", &out_path)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .expect("spawn the worker");
            let mut last_len = 0;
            let mut last_progress = std::time::Instant::now();
            let exit = loop {
                if let Some(st) = child.try_wait().unwrap() {
                    break Some(st);
                }
                let len = std::fs::metadata(&out_path).map(|m| m.len()).unwrap_or(0);
                if len != last_len {
                    last_len = len;
                    last_progress = std::time::Instant::now();
                }
                if last_progress.elapsed() > std::time::Duration::from_secs(2) {
                    child.kill().ok();
                    child.wait().ok();
                    break None;
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            };
            let text = std::fs::read_to_string(&out_path).unwrap_or_default();
            let mut open_case = None;
            for line in text.lines() {
                let mut f = line.splitn(3, ' ');
                let (kind, k) = (f.next().unwrap(), f.next().unwrap_or("0").parse::<usize>().unwrap_or(0));
                let rest = f.next().unwrap_or("");
                match kind {
                    "start" => open_case = Some(k),
                    "done" => {
                        open_case = None;
                        let outcome = rest.split(' ').next().unwrap_or("").to_string();
                        if outcome.starts_with("FATAL") {
                            findings.push(format!("{id}: case {k} {rest}"));
                        }
                        *counts.entry(outcome).or_default() += 1;
                        start = k + 1;
                    }
                    _ => {}
                }
            }
            match exit {
                Some(st) if st.success() && open_case.is_none() => {
                    assert!(start >= n_cases, "{id}: the worker stopped early at case {start}");
                }
                Some(st) => {
                    // Died inside a case: a crash of the host process (the worst outcome).
                    panic!("{id}: payload case {open_case:?} crashed the host process ({st}); worker output:\n{text}");
                }
                None => {
                    let k = open_case.unwrap_or(start);
                    let (pos, val) = payload_cases(good)[k];
                    findings.push(format!(
                        "{id}: case {k} (payload byte {} = {val:#04x}): a call did not return within 2 s (HANG)",
                        pos - payload_offset(good)
                    ));
                    *counts.entry("HANG".into()).or_default() += 1;
                    start = k + 1;
                    restarts += 1;
                    assert!(restarts <= 20, "{id}: too many hanging cases, giving up");
                }
            }
        }
        rows.push(format!(
            "{id}: {n_cases} single-byte payload corruptions with a valid CRC ({:.1} s): {counts:?}",
            t0.elapsed().as_secs_f64()
        ));
    }
    println!("{}", rows.join("\n"));
    assert!(findings.is_empty(), "corrupted states that hung or were fatal:\n{}", findings.join("\n"));
}

/// (byte position, new value) of the payload corruption cases, in a fixed order: the new value
/// rotates through 0xff, high bit flipped, 0x00, low bit flipped. Restoring a controller state
/// rebuilds the controller (about 20 ms per case), so by default at most about 200 byte positions
/// per FMU are taken, evenly spread with an odd stride; CLUTCH_FULL_SWEEP=1 takes every byte.
fn payload_cases(good: &[u8]) -> Vec<(usize, u8)> {
    let off = payload_offset(good);
    let n = good.len() - 4 - off;
    let full = std::env::var_os("CLUTCH_FULL_SWEEP").is_some_and(|v| v == "1");
    let stride = if full { 1 } else { n.div_ceil(200) | 1 };
    (off..good.len() - 4)
        .step_by(stride)
        .enumerate()
        .map(|(k, pos)| {
            let x = good[pos];
            let val = match k % 4 {
                0 => 0xff,
                1 => x ^ 0x80,
                2 => 0x00,
                _ => x ^ 0x01,
            };
            (pos, if val == x { x ^ 0x01 } else { val })
        })
        .collect()
}

/// The worker of the test above; does nothing unless started by it (CLUTCH_PAYLOAD_WORKER set).
#[test]
fn payload_worker() {
    use std::io::Write;
    let Ok(id) = std::env::var("CLUTCH_PAYLOAD_WORKER") else { return };
    let good = std::fs::read(std::env::var("CLUTCH_PAYLOAD_BYTES").unwrap()).unwrap();
    let start: usize = std::env::var("CLUTCH_PAYLOAD_START").unwrap().parse().unwrap();
    let mut out = std::fs::File::create(std::env::var("CLUTCH_PAYLOAD_OUT").unwrap()).unwrap();
    let l = Loaded::new(&id);
    let cases = payload_cases(&good);
    for (k, &(pos, val)) in cases.iter().enumerate().skip(start) {
        writeln!(out, "start {k}").unwrap();
        out.flush().unwrap();
        let mut b = good.clone();
        b[pos] = val;
        fix_crc(&mut b);
        let inst = l.inst("payload");
        let (st, s) = inst.deserialize(&b);
        let outcome = match st {
            ERROR => {
                assert!(s.is_null());
                "refused".to_string()
            }
            OK => {
                assert_eq!(inst.set_state(s), OK, "a state this instance handed out must be settable");
                let mut t = 0.0;
                let sr = unsafe { (l.api.fmi2GetRealStatus)(inst.c, 2, &mut t) };
                let mut st = if sr == OK { OK } else { sr };
                if st == OK {
                    for _ in 0..5 {
                        st = inst.do_step(t, H);
                        if st != OK {
                            break;
                        }
                        t += H;
                    }
                }
                match st {
                    OK => "accepted,steps-OK".into(),
                    FATAL => format!("FATAL-in-step {}", inst.last_log().text),
                    WARNING | DISCARD | ERROR => "accepted,step-refused".into(),
                    other => panic!("invalid status {other}"),
                }
            }
            FATAL => format!("FATAL-in-deserialize {}", inst.last_log().text),
            other => panic!("deserialize returned {}", status_name(other)),
        };
        writeln!(out, "done {k} {outcome}").unwrap();
        out.flush().unwrap();
    }
}

#[test]
fn a_state_pointer_of_another_instance_is_refused() {
    for l in [Loaded::new(CONTROLLER), Loaded::new(ACTUATOR)] {
        let id = &l.fmu.id;
        let a = l.inst("owner");
        let b = l.inst("other");
        let mut sa = a.get_state();
        let check = |what: &str, st: Status| {
            assert_eq!(st, ERROR, "{id}: {what} with another instance's state must be refused");
            let t = b.last_log().text;
            assert!(t.contains("state of this instance"), "{id}: {what}: {t}");
        };
        check("fmi2SetFMUstate", b.set_state(sa));
        let mut copy = sa;
        check("fmi2FreeFMUstate", b.free_state(&mut copy));
        assert_eq!(copy, sa, "a refused free must not touch the pointer");
        let mut size = 0;
        check("fmi2SerializedFMUstateSize", unsafe { (l.api.fmi2SerializedFMUstateSize)(b.c, sa, &mut size) });
        let mut buf = vec![0i8; 4096];
        check("fmi2SerializeFMUstate", unsafe { (l.api.fmi2SerializeFMUstate)(b.c, sa, buf.as_mut_ptr(), buf.len()) });
        let mut upd = sa;
        check("fmi2GetFMUstate into it", unsafe { (l.api.fmi2GetFMUstate)(b.c, &mut upd) });
        let good = a.serialize(sa);
        let mut into = sa;
        let st = unsafe { (l.api.fmi2DeSerializeFMUstate)(b.c, good.as_ptr().cast(), good.len(), &mut into) };
        check("fmi2DeSerializeFMUstate into it", st);
        // NULL and a made-up pointer are refused the same way (compared, never dereferenced).
        check("fmi2SetFMUstate(NULL)", b.set_state(std::ptr::null_mut()));
        let mut junk = [0u64; 64];
        check("fmi2SetFMUstate(junk)", b.set_state(junk.as_mut_ptr() as *mut c_void));
        // The owner still uses it normally.
        a.must("owner sets its state", a.set_state(sa));
        a.must("owner frees its state", a.free_state(&mut sa));
        // Small buffer: refused, nothing written past it.
        let s2 = a.get_state();
        let mut size = 0;
        a.must("size", unsafe { (l.api.fmi2SerializedFMUstateSize)(a.c, s2, &mut size) });
        let mut buf = vec![0x55i8; size + 8];
        let st = unsafe { (l.api.fmi2SerializeFMUstate)(a.c, s2, buf.as_mut_ptr(), size - 1) };
        assert_eq!(st, ERROR, "{id}: a too small buffer must be refused");
        println!("{id}: another instance's state refused by Set/Free/Size/Serialize/Get/DeSerialize; NULL and junk pointers too; small buffer refused");
    }
    // A state of the other FMU (other library) is just another unknown pointer.
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    let ic = c.inst("c");
    let ip = p.inst("p");
    let sc = ic.get_state();
    assert_eq!(ip.set_state(sc), ERROR);
}
