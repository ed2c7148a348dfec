//! Replays the committed fixtures (`fixtures/sim-rolling/`) through `contactus-core` on a
//! Cortex-M and compares every output with the host's, bit for bit:
//!
//! - every frame through a fresh `FrameProcessor` per estimator (parabola, edges), as
//!   `tests/tests/fixtures_replay.rs` does: peak, contact, and the localisation (`a`, `b`,
//!   residual, `|V|`, `theta_C`);
//! - a fan image of `fixtures/fan/` resampled to 128 x 512 scan lines by a
//!   `contactus_core::fan::FanTable` built on the board into static tap storage: the samples
//!   inside the image and every output byte against the host's;
//! - the 200-cycle step window through a fresh `Controller::<1024>` with the fixture's surface,
//!   the board's own parabola measurements accepted at their delivery cycles: the seven
//!   torques, the contact point, `theta_C`, `thetadot_C`, the image weight, contact and fault.
//!
//! Around each `FrameProcessor::process` and `Controller::step` it reads the SysTick; under
//! QEMU with `-icount shift=0` that counts executed instructions ([`count`]). It also measures
//! the stack each call used ([`stack`]). It prints a summary over semihosting and exits with
//! status 0 when everything is bit-identical, 1 otherwise (or on any error).
//!
//! Run by `tools/board_replay.sh` (docs/performance.md, "Emulated Cortex-M replay").
#![no_std]
#![no_main]

mod count;
mod fixture;
mod stack;

use core::cell::RefCell;
use core::fmt::{self, Write as _};
use core::hint::black_box;

use contactus_core::config::Localizer;
use contactus_core::fan::{FanTable, Tap};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{
    Controller, FrameProcessor, FrameView, Layout, Measurement, Params, Reference, RobotInput, StepOutput,
};
use cortex_m::interrupt::Mutex;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};

use fixture::{
    ExpectedMeasurement, FAN_EXPECTED, FAN_FILE, FAN_GEOMETRY, FAN_HEIGHT, FAN_INSIDE, FAN_LINES, FAN_PIXELS,
    FAN_SAMPLES, FAN_WIDTH, FRAME_COLS, FRAME_ROWS, FRAMES, STEPS, SURFACE,
};

/// Surface capacity, as in the host replay test.
const SURFACE_CAPACITY: usize = 1024;

/// Output samples of the fan case.
const FAN_OUT: usize = FAN_LINES * FAN_SAMPLES;

/// The fan table's taps, in static storage as a board keeps them (768 KiB of RAM for 128 x
/// 512), and its output frame.
static FAN_TAPS: Mutex<RefCell<[Tap; FAN_OUT]>> = Mutex::new(RefCell::new([Tap::EMPTY; FAN_OUT]));
static FAN_SCAN_LINES: Mutex<RefCell<[u8; FAN_OUT]>> = Mutex::new(RefCell::new([0; FAN_OUT]));

#[entry]
fn main() -> ! {
    let status = match run() {
        Ok(true) => {
            hprintln!("board replay: PASS (bit-identical)");
            debug::EXIT_SUCCESS
        }
        Ok(false) => {
            hprintln!("board replay: FAIL (outputs differ from the host's, above)");
            debug::EXIT_FAILURE
        }
        Err(e) => {
            hprintln!("board replay: error: {}", e);
            debug::EXIT_FAILURE
        }
    };
    debug::exit(status);
    #[allow(clippy::empty_loop)]
    loop {}
}

/// Divergences from the host's outputs: how many, and the first one.
#[derive(Default)]
struct Divergences {
    count: u32,
}

impl Divergences {
    /// Compares two f64 by their bits; prints the first few differences.
    fn f64(&mut self, what: fmt::Arguments<'_>, board: f64, host: f64) {
        if board.to_bits() != host.to_bits() {
            self.report(format_args!(
                "{what}: board {board:?} (0x{:016x}), host {host:?} (0x{:016x})",
                board.to_bits(),
                host.to_bits()
            ));
        }
    }

    fn eq<T: PartialEq + fmt::Debug>(&mut self, what: fmt::Arguments<'_>, board: T, host: T) {
        if board != host {
            self.report(format_args!("{what}: board {board:?}, host {host:?}"));
        }
    }

    fn report(&mut self, msg: fmt::Arguments<'_>) {
        if self.count < 10 {
            hprintln!("DIVERGENCE {}", msg);
        }
        self.count += 1;
    }
}

/// Instruction counts of one kind of call.
struct Counts<const N: usize> {
    insns: [u32; N],
    stack: u32,
    len: usize,
}

impl<const N: usize> Counts<N> {
    const fn new() -> Self {
        Self { insns: [0; N], stack: 0, len: 0 }
    }

    fn push(&mut self, insns: u32, stack: u32) {
        if let Some(slot) = self.insns.get_mut(self.len) {
            *slot = insns;
            self.len += 1;
        }
        self.stack = self.stack.max(stack);
    }

    fn print(&mut self, what: &str) {
        let v = self.insns.get_mut(..self.len).unwrap_or_default();
        v.sort_unstable();
        let (min, max) = (v.first().copied().unwrap_or(0), v.last().copied().unwrap_or(0));
        let median = v.get(v.len() / 2).copied().unwrap_or(0);
        let total: u64 = v.iter().map(|&x| u64::from(x)).sum();
        hprintln!(
            "{}: n={} instructions median={} min={} max={} total={}; stack max {} B",
            what,
            v.len(),
            median,
            min,
            max,
            total,
            self.stack
        );
    }
}

fn run() -> Result<bool, &'static str> {
    let mut timer = count::Timer::take()?;
    let (cpu, fp64) = count::cpu();
    // FPSCR: bit 24 flush-to-zero, bit 25 default NaN, bits 22-23 rounding mode (0: nearest).
    let fpscr = cortex_m::register::fpscr::read().bits();
    hprintln!(
        "board replay: contactus-core fixtures/sim-rolling on {} (FPU double precision: {}; FPSCR 0x{:08x})",
        cpu,
        if fp64 { "yes" } else { "no" },
        fpscr
    );
    timer.calibrate()?;

    let params: Params = postcard::from_bytes(fixture::PARAMS)
        .map_err(|_| "params.postcard does not decode as core Params")?;
    let mut div = Divergences::default();

    // Frames -> measurements, a fresh processor per estimator, frames in order.
    let frame_len = FRAME_ROWS * FRAME_COLS;
    let mut parabola = [None::<Measurement>; FRAMES.len()];
    for (name, localizer) in [("parabola", Localizer::Parabola), ("edges", Localizer::Edges)] {
        let mut p = params;
        p.image.localizer = localizer;
        let mut proc = FrameProcessor::new(&p);
        let mut counts = Counts::<{ FRAMES.len() }>::new();
        for (case, m_out) in FRAMES.iter().zip(parabola.iter_mut()) {
            let start = case.index as usize * frame_len;
            let px = fixture::PIXELS
                .get(start..start + frame_len)
                .ok_or("frames.u8 is shorter than the frame table")?;
            let view = FrameView::new(px, FRAME_ROWS, FRAME_COLS, Layout::RowMajor)
                .map_err(|_| "frame shape refused")?;
            let (m, insns, stack) = timer.measure(|| frame(&mut proc, &view, case.t_acq));
            counts.push(insns, stack);
            let m = m.map_err(|_| "FrameProcessor::process refused a fixture frame")?;
            let expected = if localizer == Localizer::Parabola { &case.parabola } else { &case.edges };
            check_measurement(&mut div, &m, expected, name, case.index);
            if localizer == Localizer::Parabola {
                *m_out = Some(m);
            }
        }
        let mut label = Label::default();
        let _ = write!(label, "frame ({name}, {}x{} u8)", FRAME_ROWS, FRAME_COLS);
        counts.print(label.as_str());
    }

    // A fan image -> scan lines: the table built here, from the geometry alone.
    let fan_differ = cortex_m::interrupt::free(|cs| -> Result<usize, &'static str> {
        let mut taps = FAN_TAPS.borrow(cs).try_borrow_mut().map_err(|_| "fan taps in use")?;
        let mut out = FAN_SCAN_LINES.borrow(cs).try_borrow_mut().map_err(|_| "fan output in use")?;
        let (table, insns, stack) = timer.measure(|| {
            black_box(FanTable::build(
                black_box(&FAN_GEOMETRY),
                FAN_WIDTH,
                FAN_HEIGHT,
                FAN_LINES,
                FAN_SAMPLES,
                taps.as_mut_slice(),
            ))
        });
        let table = table.map_err(|_| "FanTable::build refused the fixture's fan geometry")?;
        let mut counts = Counts::<1>::new();
        counts.push(insns, stack);
        counts.print("fan table (FanTable::build, once at setup)");
        div.eq(format_args!("fan {FAN_FILE} samples inside"), table.inside(), FAN_INSIDE);
        let (r, insns, stack) = timer.measure(|| fan_frame(&table, FAN_PIXELS, out.as_mut_slice()));
        r.map_err(|_| "FanTable::convert refused the fixture's fan frame")?;
        let mut counts = Counts::<1>::new();
        counts.push(insns, stack);
        let mut label = Label::default();
        let _ = write!(label, "fan frame ({FAN_WIDTH}x{FAN_HEIGHT} u8 -> {FAN_LINES}x{FAN_SAMPLES})");
        counts.print(label.as_str());
        if FAN_EXPECTED.len() != FAN_OUT {
            return Err("fan_expected.u8 is not lines x samples long");
        }
        let mut differ = 0;
        for (i, (&board, &host)) in out.iter().zip(FAN_EXPECTED).enumerate() {
            if board != host {
                differ += 1;
                div.eq(
                    format_args!("fan {FAN_FILE} line {} sample {}", i / FAN_SAMPLES, i % FAN_SAMPLES),
                    board,
                    host,
                );
            }
        }
        Ok(differ)
    })?;

    // Robot inputs -> torques: a fresh controller with the fixture's surface.
    let mut ctl =
        Controller::<SURFACE_CAPACITY>::new(&params).map_err(|_| "Controller::new refused params.json")?;
    for p in &SURFACE {
        ctl.surface_mut().push(*p).map_err(|_| "surface capacity exceeded")?;
    }
    let mut counts = Counts::<{ STEPS.len() }>::new();
    let mut accepted = 0u32;
    for case in &STEPS {
        for &i in case.frames {
            if let Some(m) = parabola.get(i).copied().flatten() {
                ctl.accept(&m);
                accepted += 1;
            }
        }
        let input = RobotInput {
            t: case.t,
            q: Vec7::from(case.q),
            dq: Vec7::from(case.dq),
            o_p_e: Vec3::from(case.o_p_e),
            o_r_e: Mat3::from_column_slice(&case.o_r_e),
            j_e: Jac::from_column_slice(&case.j_e),
            o_f_ext: Vec6::from(case.o_f_ext),
            coriolis: Vec7::from(case.coriolis),
        };
        let reference = Reference {
            o_p_d: Vec3::from(case.o_p_d),
            o_r_d: Mat3::from_column_slice(&case.o_r_d),
            o_twist_d: Vec6::from(case.o_twist_d),
        };
        let (out, insns, stack) = timer.measure(|| step(&mut ctl, &input, &reference));
        counts.push(insns, stack);
        let k = case.k;
        for (i, (a, b)) in out.tau.iter().zip(case.tau).enumerate() {
            div.f64(format_args!("cycle {k} tau{i}"), *a, b);
        }
        for (i, (a, b)) in out.diag.o_p_c.iter().zip(case.o_p_c).enumerate() {
            div.f64(format_args!("cycle {k} o_p_c{i}"), *a, b);
        }
        div.f64(format_args!("cycle {k} theta"), out.diag.theta, case.theta);
        div.f64(format_args!("cycle {k} theta_dot"), out.diag.theta_dot, case.theta_dot);
        div.f64(format_args!("cycle {k} weight"), out.diag.estimate.weight, case.weight);
        div.eq(format_args!("cycle {k} contact"), out.diag.estimate.contact, case.contact);
        let mut fault = Label::default();
        if let Some(f) = out.diag.fault {
            let _ = write!(fault, "{f:?}");
        }
        div.eq(format_args!("cycle {k} fault"), fault.as_str(), case.fault);
    }
    counts.print("step (Controller::<1024>::step)");
    if accepted == 0 {
        return Err("no frame was delivered in the step window");
    }

    hprintln!(
        "compared: {} frames x 2 estimators, {} steps ({} measurements accepted), a fan frame ({} samples, {} differ); divergences: {}",
        FRAMES.len(),
        STEPS.len(),
        accepted,
        FAN_OUT,
        fan_differ,
        div.count
    );
    Ok(div.count == 0)
}

/// One frame through the processor; not inlined, so the count covers exactly this call.
#[inline(never)]
fn frame(proc: &mut FrameProcessor, view: &FrameView<'_, u8>, t: f64) -> contactus_core::Result<Measurement> {
    black_box(proc.process(black_box(view), black_box(t)))
}

/// One fan image resampled; not inlined, so the count covers exactly this call.
#[inline(never)]
fn fan_frame(
    table: &FanTable<&mut [Tap]>,
    image: &[u8],
    out: &mut [u8],
) -> Result<(), contactus_core::fan::FanError> {
    black_box(table.convert(black_box(image), out))
}

/// One 1 kHz cycle; not inlined, so the count covers exactly this call.
#[inline(never)]
fn step(ctl: &mut Controller<SURFACE_CAPACITY>, input: &RobotInput, reference: &Reference) -> StepOutput {
    black_box(ctl.step(black_box(input), black_box(reference)))
}

fn check_measurement(
    div: &mut Divergences,
    m: &Measurement,
    e: &ExpectedMeasurement,
    name: &str,
    index: u32,
) {
    div.f64(format_args!("{name} frame {index} peak"), m.peak, e.peak);
    div.eq(format_args!("{name} frame {index} contact"), m.contact, e.contact);
    match (m.loc, e.loc) {
        (Some(l), Some(x)) => {
            div.f64(format_args!("{name} frame {index} a"), l.a, x.a);
            div.f64(format_args!("{name} frame {index} b"), l.b, x.b);
            div.f64(format_args!("{name} frame {index} residual"), l.residual, x.residual);
            div.eq(format_args!("{name} frame {index} valid"), l.valid, x.valid);
            div.f64(format_args!("{name} frame {index} theta"), l.theta, x.theta);
        }
        (None, None) => {}
        (b, h) => div.eq(format_args!("{name} frame {index} localised"), b.is_some(), h.is_some()),
    }
}

/// A short text in a fixed buffer (truncated when full).
struct Label {
    buf: [u8; 64],
    len: usize,
}

impl Default for Label {
    fn default() -> Self {
        Self { buf: [0; 64], len: 0 }
    }
}

impl Label {
    fn as_str(&self) -> &str {
        self.buf.get(..self.len).and_then(|b| core::str::from_utf8(b).ok()).unwrap_or("?")
    }
}

impl fmt::Write for Label {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for &c in s.as_bytes() {
            let slot = self.buf.get_mut(self.len).ok_or(fmt::Error)?;
            *slot = c;
            self.len += 1;
        }
        Ok(())
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("board replay: panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}
