//! The release ECU image for QEMU `mps2-an386`: the 1 kHz control task in the SysTick
//! interrupt on the production path (ADC counts → calibration → controller → valve stage →
//! watchdog). QEMU has no ADC for this board, so `StubAdc` stands in for the sensor driver:
//! it reports a piston held at 10 mm (reference 16 mm) with a pressure reading that follows the
//! valves, and from period 100 to 109 a pressure
//! channel shorted to the rail, to show the safe hold. After 200 periods the image prints a
//! summary and exits. A real board replaces `StubAdc`, `LedValves` and the watchdog behind
//! the `clutch_ecu::hal` traits.
#![no_std]
#![no_main]

use core::cell::RefCell;
use core::sync::atomic::{AtomicBool, Ordering};
use cortex_m::interrupt::Mutex;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::hprintln;

use clutch_ecu::board::{self, CmsdkWatchdog, LedValves};
use clutch_ecu::clutch_control::Valve;
use clutch_ecu::hal::{RawSample, Sensors};
use clutch_ecu::task::{ControlTask, TaskConfig};

const PERIODS: u32 = 200;

struct StubAdc {
    period: u32,
    pos: u16,
    pres: u16,
}

impl StubAdc {
    /// Toy chamber: an open valve moves the pressure reading by 2 counts and the position by 1
    /// count per period (real sensors change while a valve is open; a frozen one would trip the
    /// stuck detectors, for pressure and for position).
    fn after(&mut self, coils: Valve) {
        match coils {
            Valve::Supply => {
                self.pres = self.pres.saturating_add(2).min(3000);
                self.pos = self.pos.saturating_add(1).min(4000);
            }
            Valve::Exhaust => {
                self.pres = self.pres.saturating_sub(2).max(500);
                self.pos = self.pos.saturating_sub(1).max(100);
            }
            Valve::Closed => {}
        }
    }
}

impl Sensors for StubAdc {
    fn position(&mut self) -> RawSample {
        RawSample { counts: self.pos, age: 0 }
    }
    fn pressure(&mut self) -> RawSample {
        let shorted = (100..110).contains(&self.period);
        RawSample { counts: if shorted { 4095 } else { self.pres }, age: 0 }
    }
}

struct App {
    task: ControlTask,
    adc: StubAdc,
    valves: LedValves,
    wd: CmsdkWatchdog,
    overrun_pending: bool,
    faulted: u32,
    fed: u32,
    supply: u32,
    max_ticks: u32,
}

static APP: Mutex<RefCell<Option<App>>> = Mutex::new(RefCell::new(None));
static DONE: AtomicBool = AtomicBool::new(false);

/// Bytes below main's frame painted to measure the stack high-water mark.
const PAINT: usize = 32 * 1024;
const PATTERN: u32 = 0xA5A5_5A5A;

/// Paint PAINT bytes below the current stack pointer (leaving 256 bytes for this call).
#[inline(never)]
fn paint_stack() -> usize {
    let sp = cortex_m::register::msp::read() as usize - 256;
    let lo = sp - PAINT;
    let mut p = lo;
    while p < sp {
        // SAFETY: unused stack RAM below the current frame (RAM is 4 MiB, nothing else there).
        unsafe { core::ptr::write_volatile(p as *mut u32, PATTERN) };
        p += 4;
    }
    lo
}

/// Bytes of the painted region that were overwritten, from the top of RAM.
fn stack_used(lo: usize) -> usize {
    let mut p = lo;
    // SAFETY: reads of the painted region.
    while unsafe { core::ptr::read_volatile(p as *const u32) } == PATTERN {
        p += 4;
    }
    extern "C" {
        static _stack_start: u32;
    }
    // Linker symbol (top of the stack): only its address is taken.
    let top = core::ptr::addr_of!(_stack_start) as usize;
    top - p
}

#[entry]
fn main() -> ! {
    let painted = paint_stack();
    let mut cp = cortex_m::Peripherals::take().unwrap_or_else(|| board::exit(false));
    let Ok(ctrl) = clutch_ecu::default_controller() else { board::exit(false) };
    let cfg = TaskConfig::default();
    let adc = StubAdc { period: 0, pos: cfg.position.counts_of(0.010), pres: cfg.pressure.counts_of(2.6e5) };
    let app = App {
        task: ControlTask::new(ctrl, cfg),
        adc,
        valves: LedValves::new(),
        wd: CmsdkWatchdog::start(50),
        overrun_pending: false,
        faulted: 0,
        fed: 0,
        supply: 0,
        max_ticks: 0,
    };
    cortex_m::interrupt::free(|cs| *APP.borrow(cs).borrow_mut() = Some(app));
    board::start_systick(&mut cp.SYST);
    while !DONE.load(Ordering::SeqCst) {
        cortex_m::asm::wfi();
    }
    cp.SYST.disable_interrupt();
    hprintln!("ECU stack_high_water_bytes={}", stack_used(painted));
    let ok = cortex_m::interrupt::free(|cs| {
        let g = APP.borrow(cs).borrow();
        let Some(a) = g.as_ref() else { return false };
        hprintln!(
            "ECU periods={} supply_open={} faulted={} watchdog_fed={} fault_history={} step_ticks_max={}",
            a.task.periods(),
            a.supply,
            a.faulted,
            a.fed,
            a.task.fault_history().0,
            a.max_ticks
        );
        // 10 periods with the shorted sensor + the controller's 10-sample recovery - 1.
        a.faulted == 19 && a.fed == PERIODS - 19
    });
    board::exit(ok)
}

#[exception]
fn SysTick() {
    let _ = board::systick_wrapped();
    let t0 = board::systick_now();
    cortex_m::interrupt::free(|cs| {
        let mut g = APP.borrow(cs).borrow_mut();
        let Some(a) = g.as_mut() else { return };
        let overrun = a.overrun_pending;
        let r = a.task.run(&mut a.adc, 0.016, 0.016, overrun, &mut a.valves, &mut a.wd);
        a.adc.after(r.coils);
        a.adc.period += 1;
        a.faulted += u32::from(r.fault);
        a.fed += u32::from(r.fed);
        a.supply += u32::from(r.coils == Valve::Supply);
        a.max_ticks = a.max_ticks.max(t0.wrapping_sub(board::systick_now()));
        a.overrun_pending = board::systick_wrapped();
        if a.task.periods() >= PERIODS {
            DONE.store(true, Ordering::SeqCst);
        }
    });
}

clutch_ecu::board_fault_handlers!();
