//! Board support for QEMU's `mps2-an386` (Cortex-M4): SysTick 1 kHz tick and cycle timing,
//! FPGA-IO LEDs as the two valve coils, the CMSDK APB watchdog, semihosting file I/O and exit.
//! Only this module touches registers; a real ECU replaces it behind the [`crate::hal`] traits.

use crate::hal::{ValveOutputs, Watchdog};
use core::ptr::{read_volatile, write_volatile};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

/// Processor clock of the MPS2 FPGA image as QEMU models it [Hz] (SysTick with
/// CLKSOURCE = processor clock counts at this rate in virtual time).
pub const SYSCLK_HZ: u32 = 25_000_000;
/// SysTick reload for the 1 ms period.
pub const RELOAD_1MS: u32 = SYSCLK_HZ / 1000 - 1;

/// Start SysTick as the 1 kHz control-task interrupt.
pub fn start_systick(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(RELOAD_1MS);
    syst.clear_current();
    syst.enable_counter();
    syst.enable_interrupt();
}

/// SysTick current value (counts down from [`RELOAD_1MS`]).
#[inline(always)]
pub fn systick_now() -> u32 {
    // SAFETY: read-only access to SYST_CVR.
    unsafe { (*SYST::PTR).cvr.read() & 0x00FF_FFFF }
}

/// SysTick COUNTFLAG (set when the counter wrapped since the last read; reading clears it).
#[inline(always)]
pub fn systick_wrapped() -> bool {
    // SAFETY: read of SYST_CSR (clears COUNTFLAG, which only this module uses).
    unsafe { (*SYST::PTR).csr.read() & (1 << 16) != 0 }
}

/// A free-running down-counter for measuring code that may exceed 1 ms: SysTick with the full
/// 24-bit reload, no interrupt (used before the control task starts).
pub fn start_stopwatch(syst: &mut SYST) {
    syst.disable_interrupt();
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
}

/// Valve coils on the FPGA-IO LED register (LED0 = supply, LED1 = exhaust).
pub struct LedValves {
    state: u32,
}

const FPGAIO_LED: *mut u32 = 0x4002_8000 as *mut u32;

impl LedValves {
    /// Both off.
    pub fn new() -> LedValves {
        // SAFETY: FPGA-IO LED register of the MPS2 board.
        unsafe { write_volatile(FPGAIO_LED, 0) };
        LedValves { state: 0 }
    }
    /// LED register bits as written (bit0 supply, bit1 exhaust).
    pub fn bits(&self) -> u32 {
        // SAFETY: as above.
        unsafe { read_volatile(FPGAIO_LED) & 3 }
    }
    fn set(&mut self, bit: u32, on: bool) {
        if on {
            self.state |= bit;
        } else {
            self.state &= !bit;
        }
        // SAFETY: as above.
        unsafe { write_volatile(FPGAIO_LED, self.state) };
    }
}

impl Default for LedValves {
    fn default() -> Self {
        Self::new()
    }
}

impl ValveOutputs for LedValves {
    fn set_supply(&mut self, open: bool) {
        self.set(1, open);
    }
    fn set_exhaust(&mut self, open: bool) {
        self.set(2, open);
    }
}

/// CMSDK APB watchdog at 0x4000_8000 (QEMU models it on mps2-an386). A timeout first raises
/// the NMI, a second one resets the core.
pub struct CmsdkWatchdog {
    base: usize,
}

impl CmsdkWatchdog {
    /// Start with a timeout of `ms` milliseconds.
    pub fn start(ms: u32) -> CmsdkWatchdog {
        let wd = CmsdkWatchdog { base: 0x4000_8000 };
        // SAFETY: CMSDK watchdog registers: LOCK (0xC00), LOAD (0x00), CTRL (0x08).
        unsafe {
            wd.w(0xC00, 0x1ACC_E551);
            wd.w(0x00, (SYSCLK_HZ / 1000) * ms);
            wd.w(0x08, 0b11); // INTEN | RESEN
            wd.w(0xC00, 0);
        }
        wd
    }
    unsafe fn w(&self, off: usize, v: u32) {
        write_volatile((self.base + off) as *mut u32, v);
    }
    /// Current countdown value.
    pub fn value(&self) -> u32 {
        // SAFETY: VALUE register (0x04), read-only.
        unsafe { read_volatile((self.base + 0x04) as *const u32) }
    }
}

impl Watchdog for CmsdkWatchdog {
    fn feed(&mut self) {
        // SAFETY: INTCLR (0x0C) clears the interrupt and reloads the counter (needs unlock).
        unsafe {
            self.w(0xC00, 0x1ACC_E551);
            self.w(0x0C, 1);
            self.w(0xC00, 0);
        }
    }
}

/// Semihosting file I/O (host files, relative to QEMU's working directory).
pub mod hostfs {
    use cortex_m_semihosting::{nr, syscall};

    /// A host file handle.
    pub struct File(usize);

    /// Open `path` (NUL-free) in mode `mode`: 0 = "r", 1 = "rb", 4 = "w", 5 = "wb".
    pub fn open(path: &str, mode: usize) -> Option<File> {
        // SYS_OPEN wants a NUL-terminated string and its length without the NUL.
        let mut buf = [0u8; 128];
        let b = path.as_bytes();
        if b.len() >= buf.len() {
            return None;
        }
        buf[..b.len()].copy_from_slice(b);
        // SAFETY: semihosting call with a valid NUL-terminated buffer.
        let h = unsafe { syscall!(OPEN, buf.as_ptr(), mode, b.len()) } as isize;
        if h < 0 {
            None
        } else {
            Some(File(h as usize))
        }
    }

    impl File {
        /// Read up to `buf.len()` bytes; returns the number read.
        pub fn read(&mut self, buf: &mut [u8]) -> usize {
            // SAFETY: SYS_READ into a valid buffer; returns the bytes NOT read.
            let left = unsafe { syscall!(READ, self.0, buf.as_mut_ptr(), buf.len()) };
            buf.len().saturating_sub(left)
        }
        /// Write all of `buf`; false on a short write.
        pub fn write(&mut self, buf: &[u8]) -> bool {
            // SAFETY: SYS_WRITE from a valid buffer; returns the bytes NOT written.
            (unsafe { syscall!(WRITE, self.0, buf.as_ptr(), buf.len()) }) == 0
        }
    }

    impl Drop for File {
        fn drop(&mut self) {
            // SAFETY: SYS_CLOSE of a handle we opened.
            unsafe { syscall!(CLOSE, self.0) };
        }
    }

    #[allow(unused_imports)]
    use nr as _;
}

/// End the QEMU run with success or failure.
pub fn exit(ok: bool) -> ! {
    use cortex_m_semihosting::debug;
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::bkpt();
    }
}

/// `n` iterations of a loop of known length, to calibrate SysTick counts against
/// instructions under `-icount` (4 instructions per iteration: subs, nop, nop, bne).
#[inline(never)]
pub fn known_loop(n: u32) {
    // SAFETY: pure register loop.
    unsafe {
        core::arch::asm!(
            "1:",
            "subs {0}, {0}, #1",
            "nop",
            "nop",
            "bne 1b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

/// The fault handlers both board images use: a watchdog timeout (its NMI), a HardFault and a panic
/// end the run with a failure exit status that the PIL and image tests see. A macro, not functions
/// in this library, so that the linker cannot drop them: each binary defines them itself.
#[macro_export]
macro_rules! board_fault_handlers {
    () => {
        #[cortex_m_rt::exception]
        unsafe fn NonMaskableInt() {
            cortex_m_semihosting::hprintln!("ERROR watchdog timeout (NMI)");
            $crate::board::exit(false)
        }

        #[cortex_m_rt::exception]
        unsafe fn HardFault(_ef: &cortex_m_rt::ExceptionFrame) -> ! {
            cortex_m_semihosting::hprintln!("ERROR HardFault");
            $crate::board::exit(false)
        }

        #[panic_handler]
        fn panic(_: &core::panic::PanicInfo) -> ! {
            cortex_m_semihosting::hprintln!("ERROR panic");
            $crate::board::exit(false)
        }
    };
}
