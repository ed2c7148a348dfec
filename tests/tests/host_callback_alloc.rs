//! The host's 1 kHz callback (`contactus run`'s loop: the core's loop body, the clock offset,
//! the status atomics, the log queue) allocates nothing after start-up, counted over a whole
//! `contactus run --robot sim` session in this process. Only allocations made on the
//! callback's thread while it runs are counted (the simulator's own frame rendering and the
//! other threads are not the callback).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use clap::Parser;
use contactus::cmd::run::{RunArgs, run};
use contactus_sim::torque_arm::CALLBACK_OBSERVER;

struct Counting;
/// Callback invocations.
static CALLS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    /// Allocations on this thread while armed (per thread, so the tests do not see each other).
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn allocs() -> u64 {
    ALLOCS.with(Cell::get)
}

// SAFETY: forwards every call to the system allocator unchanged; it only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.with(Cell::get) {
            ALLOCS.with(|n| n.set(n.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.with(Cell::get) {
            ALLOCS.with(|n| n.set(n.get() + 1));
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Arms the counter for every callback but the first (start-up).
fn observe(entering: bool) {
    if entering {
        let n = CALLS.fetch_add(1, Ordering::Relaxed);
        ARMED.with(|a| a.set(n > 0));
    } else {
        ARMED.with(|a| a.set(false));
    }
}

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    run: RunArgs,
}

#[test]
fn the_host_callback_allocates_nothing_over_a_simulated_session() {
    CALLBACK_OBSERVER.set(observe).expect("first and only observer");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let cli = Cli::parse_from([
        "run",
        "--robot",
        "sim:3",
        "--task",
        "localize",
        "--duration",
        "8",
        "--speed",
        "max",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert_eq!(run(&cli.run), std::process::ExitCode::SUCCESS);
    let calls = CALLS.load(Ordering::Relaxed);
    assert!(calls >= 8000, "a session of 8 s has 8000 cycles, saw {calls}");
    assert_eq!(allocs(), 0, "heap allocations in the host callback over {calls} cycles");
}

#[test]
fn the_counter_sees_an_allocation_while_armed() {
    ARMED.with(|a| a.set(true));
    let before = allocs();
    let v = std::hint::black_box(vec![1u8; 10]);
    let n = allocs() - before;
    ARMED.with(|a| a.set(false));
    drop(v);
    assert!(n >= 1);
}
