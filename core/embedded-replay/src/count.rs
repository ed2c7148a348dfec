//! Instruction counting with the SysTick under QEMU's `-icount shift=0`.
//!
//! With `-icount shift=0` QEMU advances its virtual clock by exactly 1 ns per executed guest
//! instruction, and the MPS2 boards clock the SysTick (processor clock source) at 25 MHz in
//! that virtual time: one SysTick tick is 40 instructions. A count is the SysTick difference
//! around a call times 40, so it has a resolution of 40 instructions. [`Timer::calibrate`]
//! checks the whole chain on a loop of known length before anything is counted; without
//! `-icount` (the SysTick then follows the host's clock) it fails. QEMU counts instructions,
//! not cycles: it models no pipeline, cache or memory wait states.

use core::arch::asm;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

use crate::stack;

/// Instructions per SysTick tick: 25 MHz SysTick, 1 ns per instruction.
pub const INSNS_PER_TICK: u32 = 40;
/// The SysTick is a 24-bit down-counter.
const MASK: u32 = 0x00ff_ffff;

/// The running SysTick.
pub struct Timer {
    /// Ticks counted for an empty interval (the two reads), subtracted from every count.
    overhead: u32,
}

impl Timer {
    /// Starts the SysTick free-running on the processor clock.
    pub fn take() -> Result<Self, &'static str> {
        let mut p = cortex_m::Peripherals::take().ok_or("core peripherals already taken")?;
        p.SYST.set_clock_source(SystClkSource::Core);
        p.SYST.set_reload(MASK);
        p.SYST.clear_current();
        p.SYST.enable_counter();
        Ok(Self { overhead: 0 })
    }

    /// Ticks elapsed while `f` runs.
    #[inline(always)]
    fn ticks<R>(&self, f: impl FnOnce() -> R) -> (R, u32) {
        let t0 = SYST::get_current();
        let r = f();
        let t1 = SYST::get_current();
        (r, t0.wrapping_sub(t1) & MASK)
    }

    /// Checks that ticks count instructions: a loop of exactly `2 n` instructions must count
    /// as `2 n` within one tick.
    pub fn calibrate(&mut self) -> Result<(), &'static str> {
        let ((), empty) = self.ticks(|| ());
        self.overhead = empty;
        let n: u32 = 1_000_000;
        let ((), t) = self.ticks(|| spin(n));
        let counted = t.saturating_sub(empty) * INSNS_PER_TICK;
        cortex_m_semihosting::hprintln!(
            "calibration: a loop of {} instructions counted as {} ({} per tick, empty interval {} ticks)",
            2 * n,
            counted,
            INSNS_PER_TICK,
            empty
        );
        if counted.abs_diff(2 * n) > INSNS_PER_TICK {
            return Err("the SysTick does not count instructions (run QEMU with -icount shift=0)");
        }
        Ok(())
    }

    /// Runs `f`; returns its result, the instructions it executed (resolution
    /// [`INSNS_PER_TICK`]) and the stack it used below the caller's stack pointer, bytes.
    #[inline(always)]
    pub fn measure<R>(&mut self, f: impl FnOnce() -> R) -> (R, u32, u32) {
        let sp = stack::paint();
        let (r, t) = self.ticks(f);
        let used = stack::used(sp);
        (r, t.saturating_sub(self.overhead) * INSNS_PER_TICK, used)
    }
}

/// Exactly `2 n` instructions (`subs`, `bne`), `n >= 1`.
#[inline(always)]
fn spin(n: u32) {
    // SAFETY: register-only loop; touches no memory and no stack.
    #[allow(unsafe_code)]
    unsafe {
        asm!("2:", "subs {n}, {n}, #1", "bne 2b", n = inout(reg) n => _, options(nomem, nostack));
    }
}

/// The core running this program: its name (CPUID part number) and whether its FPU does
/// double precision (MVFR0).
pub fn cpu() -> (&'static str, bool) {
    // SAFETY: CPUID (0xE000_ED00) and MVFR0 (0xE000_EF40) are read-only System Control Space
    // registers of every ARMv7-M core with an FPU; reading them has no side effect.
    #[allow(unsafe_code)]
    let (cpuid, mvfr0) = unsafe {
        (
            core::ptr::read_volatile(0xE000_ED00 as *const u32),
            core::ptr::read_volatile(0xE000_EF40 as *const u32),
        )
    };
    let name = match (cpuid >> 4) & 0xfff {
        0xc24 => "Cortex-M4",
        0xc27 => "Cortex-M7",
        _ => "an unknown core",
    };
    (name, (mvfr0 >> 8) & 0xf != 0)
}
