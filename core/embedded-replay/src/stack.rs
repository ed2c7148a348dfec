//! Stack use of one call, measured: the window below the caller's stack pointer is filled
//! with a pattern before the call, and afterwards the lowest word no longer holding it marks
//! the deepest point the call reached.

use core::arch::asm;

/// Bytes painted below the stack pointer (the static bound of docs/performance.md is ~8.5 KB
/// for a frame and ~5 KB for a step).
pub const WINDOW: usize = 64 * 1024;
const PATTERN: u32 = 0x5a5a_c3c3;

/// Paints `[sp - WINDOW, sp)` and returns `sp`. Inlined into the caller, so `sp` is the
/// caller's; the loop itself uses registers only.
#[inline(always)]
pub fn paint() -> usize {
    let sp: usize;
    // SAFETY: the words below the stack pointer are free (no interrupts are enabled, nothing
    // else runs); the RAM below the main stack is 4 MiB minus the statics, far more than WINDOW.
    #[allow(unsafe_code)]
    unsafe {
        asm!(
            "mov {sp}, sp",
            "sub {p}, {sp}, {win}",
            "2:",
            "str {pat}, [{p}], #4",
            "cmp {p}, {sp}",
            "blo 2b",
            sp = out(reg) sp,
            p = out(reg) _,
            win = in(reg) WINDOW,
            pat = in(reg) PATTERN,
            options(nostack),
        );
    }
    sp
}

/// Bytes of the window below `sp` (from [`paint`]) that were written since: `WINDOW` means
/// the window was too small.
#[inline(always)]
pub fn used(sp: usize) -> u32 {
    let mut addr = sp - WINDOW;
    while addr < sp {
        // SAFETY: `addr` is word-aligned (sp is 8-byte aligned), inside the painted window
        // in RAM, below the live stack: reading it disturbs nothing.
        #[allow(unsafe_code)]
        let w = unsafe { core::ptr::read_volatile(addr as *const u32) };
        if w != PATTERN {
            break;
        }
        addr += 4;
    }
    (sp - addr) as u32
}
