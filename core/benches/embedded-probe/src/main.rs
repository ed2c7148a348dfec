//! The smallest program that keeps both real-time paths of the core: frame processing of a
//! u8 512x128 frame and one `Controller::step_draining`. Inputs come from fixed RAM addresses
//! hidden behind `black_box`, so nothing is constant-folded; the program is built and
//! measured, never run.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use contactus_core::controller::{MeasurementQueue, Reference, RobotInput};
use contactus_core::{Controller, FrameProcessor, FrameView, Layout, Params};

/// Surface capacity on the embedded target.
const SURFACE: usize = 64;

static mut CONTROLLER: MaybeUninit<Controller<SURFACE>> = MaybeUninit::uninit();
static mut QUEUE: MeasurementQueue = MeasurementQueue::new();

/// Frame path: P1–P2, L1–L5 on one u8 frame; the measurement goes into the queue.
#[unsafe(no_mangle)]
#[inline(never)]
pub fn contactus_frame(fp: &mut FrameProcessor, queue: &mut MeasurementQueue, px: &[u8; 512 * 128], t: f64) {
    if let Ok(view) = FrameView::new(px, 512, 128, Layout::RowMajor)
        && let Ok(m) = fp.process(&view, t)
    {
        let (mut producer, _) = queue.split();
        let _ = producer.enqueue(m);
    }
}

/// Loop path: one 1 kHz cycle.
#[unsafe(no_mangle)]
#[inline(never)]
pub fn contactus_step(
    ctrl: &mut Controller<SURFACE>,
    queue: &mut MeasurementQueue,
    input: &RobotInput,
    reference: &Reference,
    tau: &mut [f64; 7],
) {
    let (_, mut consumer) = queue.split();
    let out = ctrl.step_draining(&mut consumer, input, reference);
    *tau = out.tau.into();
}

/// Hidden addresses standing in for DMA buffers and the robot state.
fn at<T>(addr: usize) -> &'static mut T {
    // SAFETY: never executed; the addresses only keep the optimiser from seeing the data.
    unsafe { &mut *(black_box(addr) as *mut T) }
}

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    let params = Params::paper();
    let Ok(c) = Controller::new(&params) else { loop {} };
    // SAFETY: single-threaded start-up; the statics are used only here.
    let (ctrl, queue) = unsafe { ((*addr_of_mut!(CONTROLLER)).write(c), &mut *addr_of_mut!(QUEUE)) };
    let mut fp = ctrl.frame_processor();
    loop {
        contactus_frame(&mut fp, queue, at(0x2002_0000), black_box(0.0));
        contactus_step(ctrl, queue, at(0x2003_0000), at(0x2003_1000), at(0x2003_2000));
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
