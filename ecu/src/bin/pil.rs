//! Processor-in-the-loop image for QEMU `mps2-an386`.
//!
//! Reads `trace0.bin`, `trace1.bin`, … (see `clutch_ecu::trace`) from QEMU's working
//! directory through semihosting, builds the controller of each trace's preset (its header:
//! `Config::default()`, the FMU's defaults, `Config::adaptive()` or `Config::pwm_pid()`) with the
//! build-time eps table (`clutch_ecu::controller`; the default one is timed at boot), and for
//! each trace runs the control task in the 1 kHz SysTick interrupt, one trace sample per period, through `ControlTask::step_si` (the path after the ADC
//! conversion stage: the trace's f64 position/pressure bits go to the controller, rounded to
//! `clutch_ecu::Float` exactly as the controller FMU rounds them with `precision = single`; with
//! the `f64` feature unchanged).
//! Each period's coils, mode, fault code and fault flags go to `decisions<k>.bin`; timing
//! lines `STAT ...` go to stdout. Run with `-icount shift=3` (see README).
#![no_std]
#![no_main]

use core::cell::{RefCell, UnsafeCell};
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use cortex_m::interrupt::Mutex;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::hprintln;

use clutch_ecu::board::{self, hostfs, CmsdkWatchdog, LedValves};
use clutch_ecu::task::{ControlTask, SiSample, TaskConfig};
use clutch_ecu::trace;
use clutch_ecu::Float;

const MAX_RECORDS: usize = 20_000;

struct Buf<const N: usize>(UnsafeCell<[u8; N]>);
// SAFETY: main fills/drains the buffers only while the SysTick task is stopped; the task
// touches them only while it runs (sequenced through the RUNNING flag).
unsafe impl<const N: usize> Sync for Buf<N> {}

static TRACE: Buf<{ MAX_RECORDS * trace::RECORD }> = Buf(UnsafeCell::new([0; MAX_RECORDS * trace::RECORD]));
static OUT: Buf<{ MAX_RECORDS * trace::OUT_RECORD }> = Buf(UnsafeCell::new([0; MAX_RECORDS * trace::OUT_RECORD]));

struct Run {
    task: ControlTask,
    valves: LedValves,
    wd: CmsdkWatchdog,
    n: usize,
    i: usize,
    overrun_pending: bool,
    overruns: u32,
    min: u32,
    max: u32,
    sum: u64,
    led_mismatch: u32,
    /// Smallest SysTick value seen at handler entry (interrupt latency check).
    entry_min: u32,
}

static RUN: Mutex<RefCell<Option<Run>>> = Mutex::new(RefCell::new(None));
static RUNNING: AtomicBool = AtomicBool::new(false);
/// Stopwatch mode (before the task starts): SysTick wraps counted here.
static STOPWATCH: AtomicBool = AtomicBool::new(false);
static WRAPS: AtomicU32 = AtomicU32::new(0);

/// Stopwatch in SysTick counts (24-bit counter + wrap count).
fn stopwatch_read() -> u64 {
    loop {
        let w0 = WRAPS.load(Ordering::SeqCst);
        let c = board::systick_now();
        let w1 = WRAPS.load(Ordering::SeqCst);
        if w0 == w1 {
            return u64::from(w0) * 0x0100_0000 + u64::from(0x00FF_FFFF - c);
        }
    }
}

#[entry]
fn main() -> ! {
    let mut cp = cortex_m::Peripherals::take().unwrap_or_else(|| board::exit(false));
    hprintln!("PIL clutch-ecu on mps2-an386");

    // Calibrate SysTick counts against instructions (-icount): a loop of 4 instructions/iter.
    board::start_stopwatch(&mut cp.SYST);
    STOPWATCH.store(true, Ordering::SeqCst);
    cp.SYST.enable_interrupt();
    let t0 = stopwatch_read();
    board::known_loop(250_000);
    let cal = stopwatch_read() - t0;
    hprintln!("STAT calibration_instructions=1000000 calibration_ticks={}", cal);

    // Boot cost of the controller: Config::default() with the build-time eps table
    // (clutch_ecu::default_controller; `cargo xtask pil` reads the key controller_new_ticks).
    let t0 = stopwatch_read();
    let ctrl = match clutch_ecu::default_controller() {
        Ok(c) => c,
        Err(_) => {
            hprintln!("ERROR Controller::with_eps_table rejected Config::default() or the table");
            board::exit(false)
        }
    };
    let new_ticks = stopwatch_read() - t0;
    hprintln!("STAT controller_new_ticks={}", new_ticks);
    cp.SYST.disable_interrupt();
    STOPWATCH.store(false, Ordering::SeqCst);

    let mut ok = true;
    let mut k = 0u32;
    let mut name = [0u8; 16];
    loop {
        let fname = fmt_name(&mut name, b"trace", k);
        let Some(mut f) = hostfs::open(fname, 1) else { break };
        let mut header = [0u8; trace::HEADER];
        if f.read(&mut header) != trace::HEADER {
            hprintln!("ERROR {}: short header", fname);
            board::exit(false);
        }
        let Some((n, preset)) = trace::parse_header(&header) else {
            hprintln!("ERROR {}: bad magic", fname);
            board::exit(false)
        };
        let Some(preset) = clutch_ecu::Preset::from_u32(preset) else {
            hprintln!("ERROR {}: unknown controller preset {}", fname, preset);
            board::exit(false)
        };
        // The boot-measured controller for the default preset; another preset builds its own.
        let ctrl = if preset == clutch_ecu::Preset::Default {
            ctrl
        } else {
            match clutch_ecu::controller(preset) {
                Ok(c) => c,
                Err(_) => {
                    hprintln!("ERROR the firmware rejected preset {:?}", preset);
                    board::exit(false)
                }
            }
        };
        let n = n as usize;
        if n > MAX_RECORDS {
            hprintln!("ERROR {}: {} records > {}", fname, n, MAX_RECORDS);
            board::exit(false);
        }
        // SAFETY: the task is stopped (RUNNING false).
        let buf = unsafe { &mut *TRACE.0.get() };
        if f.read(&mut buf[..n * trace::RECORD]) != n * trace::RECORD {
            hprintln!("ERROR {}: short data", fname);
            board::exit(false);
        }
        drop(f);

        let run = Run {
            task: ControlTask::new(ctrl, TaskConfig::default()),
            valves: LedValves::new(),
            wd: CmsdkWatchdog::start(50),
            n,
            i: 0,
            overrun_pending: false,
            overruns: 0,
            min: u32::MAX,
            max: 0,
            sum: 0,
            led_mismatch: 0,
            entry_min: u32::MAX,
        };
        cortex_m::interrupt::free(|cs| *RUN.borrow(cs).borrow_mut() = Some(run));
        RUNNING.store(true, Ordering::SeqCst);
        board::start_systick(&mut cp.SYST);
        while RUNNING.load(Ordering::SeqCst) {
            cortex_m::asm::wfi();
        }
        cp.SYST.disable_interrupt();
        cp.SYST.disable_counter();
        let run = cortex_m::interrupt::free(|cs| RUN.borrow(cs).borrow_mut().take());
        let Some(run) = run else { board::exit(false) };
        hprintln!(
            "STAT trace={} steps={} step_ticks_min={} step_ticks_mean_x100={} step_ticks_max={} overruns={} fault_history={} led_mismatch={} entry_min={}",
            k,
            run.n,
            run.min,
            run.sum * 100 / run.n.max(1) as u64,
            run.max,
            run.overruns,
            run.task.fault_history().0,
            run.led_mismatch,
            run.entry_min
        );
        ok &= run.led_mismatch == 0;

        let oname = fmt_name(&mut name, b"decisions", k);
        let Some(mut o) = hostfs::open(oname, 5) else {
            hprintln!("ERROR cannot create {}", oname);
            board::exit(false)
        };
        // SAFETY: the task is stopped.
        let out = unsafe { &*OUT.0.get() };
        if !(o.write(&trace::out_header(n as u32)) && o.write(&out[..n * trace::OUT_RECORD])) {
            hprintln!("ERROR short write to {}", oname);
            board::exit(false);
        }
        k += 1;
    }
    hprintln!("STAT traces={}", k);
    board::exit(ok && k > 0)
}

/// "<prefix><k>.bin" into `buf`.
fn fmt_name<'a>(buf: &'a mut [u8; 16], prefix: &[u8], k: u32) -> &'a str {
    let mut len = 0;
    for &b in prefix {
        buf[len] = b;
        len += 1;
    }
    let mut digits = [0u8; 10];
    let mut d = 0;
    let mut v = k;
    loop {
        digits[d] = b'0' + (v % 10) as u8;
        d += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    while d > 0 {
        d -= 1;
        buf[len] = digits[d];
        len += 1;
    }
    for &b in b".bin" {
        buf[len] = b;
        len += 1;
    }
    core::str::from_utf8(&buf[..len]).unwrap_or("")
}

#[exception]
fn SysTick() {
    if STOPWATCH.load(Ordering::Relaxed) {
        WRAPS.fetch_add(1, Ordering::SeqCst);
        return;
    }
    // Reading CSR clears COUNTFLAG (set by the wrap that raised this interrupt).
    let _ = board::systick_wrapped();
    let t_start = board::systick_now();
    cortex_m::interrupt::free(|cs| {
        let mut guard = RUN.borrow(cs).borrow_mut();
        let Some(run) = guard.as_mut() else { return };
        if run.i >= run.n {
            RUNNING.store(false, Ordering::SeqCst);
            return;
        }
        // SAFETY: only this handler touches the buffers while RUNNING.
        let tr = unsafe { &*TRACE.0.get() };
        let out = unsafe { &mut *OUT.0.get() };
        let i = run.i;
        let Some(s) = trace::parse_record(&tr[i * trace::RECORD..(i + 1) * trace::RECORD]) else { return };
        // `as` rounds to nearest: the FMU's conversion (identity for f64).
        let sample = SiSample { position: s.position as Float, pressure: s.pressure as Float, age: 0, range_fault: false };
        let overrun = run.overrun_pending;
        let r = run.task.step_si(sample, s.position_ref as Float, s.position_ref_preview as Float, overrun, &mut run.valves, &mut run.wd);
        let t_end = board::systick_now();
        let ticks = t_start.wrapping_sub(t_end);
        if run.valves.bits() != (u32::from(r.coils.supply_open()) | (u32::from(r.coils.exhaust_open()) << 1)) {
            run.led_mismatch += 1;
        }
        let rec = &mut out[i * trace::OUT_RECORD..(i + 1) * trace::OUT_RECORD];
        rec[0] = r.coils.code() as u8;
        rec[1] = r.decision.mode as i32 as u8;
        rec[2] = r.decision.fault.map_or(0, |f| f.code()) as u8;
        rec[3] = r.faults.0;
        rec[4..12].copy_from_slice(&f64::from(r.decision.velocity_est).to_bits().to_le_bytes());
        rec[12..20].copy_from_slice(&f64::from(r.decision.x3_est).to_bits().to_le_bytes());
        run.entry_min = run.entry_min.min(t_start);
        run.min = run.min.min(ticks);
        run.max = run.max.max(ticks);
        run.sum += u64::from(ticks);
        run.i += 1;
        // Overrun: the next tick already fired while this period's work ran.
        run.overrun_pending = board::systick_wrapped();
        if run.overrun_pending {
            run.overruns += 1;
        }
        if run.i >= run.n {
            RUNNING.store(false, Ordering::SeqCst);
        }
    });
}

clutch_ecu::board_fault_handlers!();
