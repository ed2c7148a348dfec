//! What the flight recorder costs the 1 kHz callback: the loop body's cycle alone, and the
//! cycle plus what `contactus run` adds for the record (the `InputRecord` with the state as
//! the loop body read it, its push into the lock-free queue). Both are timed over blocks of 512 calls;
//! between blocks, untimed, the writer's side empties the queue. Inputs: the simulator's FR3 at its start pose,
//! a hold there, the robot time advancing 1 ms per call.
//!
//! The paired comparison runs twice: on the loop body alone, and on the FR3 callback as
//! `contactus run --robot fr3` runs it (the FR3 state converted by `contactus_fr3::robot_input`,
//! which evaluates the franka-rs model for the pose, Jacobian and Coriolis vector, then the loop
//! body), with and without the record. Run:
//!
//! ```text
//! cargo bench -p contactus-log --bench record -- --warm-up-time 1 --measurement-time 3
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // bench code: a failure panics

use std::hint::black_box;

use contactus_core::controller::{MeasurementQueue, Reference};
use contactus_core::plan::Plan;
use contactus_core::{ArmState, Command, Controller, LoopBody, Params};
use contactus_log::records::{InputQueue, InputRecord};
use contactus_sim::sim::{Sim, SimConfig};
use criterion::{Criterion, criterion_group, criterion_main};

fn body() -> (Box<LoopBody<256>>, contactus_core::controller::RobotInput) {
    let sim = Sim::new(SimConfig::paper(1)).unwrap();
    body_at(sim.peek_input())
}

/// A loop body holding the pose of `input`.
fn body_at(
    input: contactus_core::controller::RobotInput,
) -> (Box<LoopBody<256>>, contactus_core::controller::RobotInput) {
    let params = Params::paper();
    let ctrl = Controller::<256>::new(&params).unwrap();
    let (p_c, _) = contactus_core::geometry::contact_pose(&params.probe, &input.o_p_e, &input.o_r_e, 0.0);
    let plan = Plan::Hold(Reference::hold(p_c, input.o_r_e));
    (Box::new(LoopBody::new(ctrl, plan, None, 10)), input)
}

/// Times `f` over blocks of [`BLOCK`] calls and runs `between` after each block, untimed (the
/// writer's side of the queue).
fn blocks(iters: u64, mut f: impl FnMut(), mut between: impl FnMut()) -> std::time::Duration {
    let mut total = std::time::Duration::ZERO;
    let mut left = iters;
    while left > 0 {
        let n = left.min(BLOCK);
        let t0 = std::time::Instant::now();
        for _ in 0..n {
            f();
        }
        total += t0.elapsed();
        between();
        left -= n;
    }
    total
}

/// Calls per timed block (the input queue holds 1023).
const BLOCK: u64 = 512;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("callback");
    let mut mq: Box<MeasurementQueue> = Box::new(heapless::spsc::Queue::new());
    let (_mtx, mut mrx) = mq.split();
    {
        let (mut b, mut input) = body();
        group.bench_function("cycle", |bn| {
            bn.iter_custom(|iters| {
                blocks(
                    iters,
                    || {
                        input.t += 1e-3;
                        let a = ArmState { input, success_rate: 1.0 };
                        black_box(b.cycle(black_box(&a), &mut mrx, false).command);
                    },
                    || {},
                )
            });
        });
    }
    {
        let (mut b, mut input) = body();
        let mut q: Box<InputQueue> = Box::new(heapless::spsc::Queue::new());
        let (mut tx, mut rx) = q.split();
        group.bench_function("cycle_and_record", |bn| {
            bn.iter_custom(|iters| {
                let mut timed = || {
                    input.t += 1e-3;
                    let a = ArmState { input, success_rate: 1.0 };
                    let out = b.cycle(black_box(&a), &mut mrx, false);
                    let pushed = tx.enqueue(record(&a, &out)).is_ok();
                    black_box((out.command, pushed));
                };
                blocks(iters, &mut timed, || while rx.dequeue().is_some() {})
            });
        });
    }
    group.finish();
    paired(&mut mrx, None);
    let model = franka::Model::from_urdf(include_str!("../../robot/fr3.urdf")).unwrap();
    paired(&mut mrx, Some(&model));
}

/// The record `contactus run` pushes for one cycle.
fn record(a: &ArmState, out: &contactus_core::CycleOut) -> InputRecord {
    let (finish, tau) = match out.command {
        Command::Finish => (true, out.tau),
        Command::Torques(t) => (false, t),
    };
    InputRecord {
        wall_ns: 0,
        cycle: out.cycle,
        input: a.input,
        success_rate: a.success_rate,
        stop: false,
        drained: 0,
        finish,
        tau,
    }
}

/// The two variants interleaved: rounds of one block of each, the order alternating, so that
/// load from other processes on a shared machine falls on both alike. Prints the median
/// per-call time of each variant's blocks and the median of the per-round ratios. With a
/// `model`, each call first converts an FR3 state (at the simulator's start posture) as the
/// FR3 adapter does.
fn paired(mrx: &mut contactus_core::controller::MeasurementConsumer<'_>, model: Option<&franka::Model>) {
    const ROUNDS: usize = 2000;
    const CALLS: usize = 256;
    let start = Sim::new(SimConfig::paper(1)).unwrap().peek_input();
    let mut state = franka::RobotState { q: start.q.into(), ..franka::RobotState::default() };
    let convert = |state: &franka::RobotState, input: &mut contactus_core::controller::RobotInput| {
        if let Some(m) = model {
            *input = contactus_fr3::robot_input(m, state, &contactus_fr3::fr3::IDENTITY_16);
        } else {
            input.t = state.time.as_secs_f64();
        }
    };
    let mut first = start;
    convert(&state, &mut first);
    let (mut plain, mut input_a) = body_at(first);
    let (mut rec, mut input_b) = body_at(first);
    let mut q: Box<InputQueue> = Box::new(heapless::spsc::Queue::new());
    let (mut tx, mut rx) = q.split();
    let mut a_ns = Vec::with_capacity(ROUNDS);
    let mut b_ns = Vec::with_capacity(ROUNDS);
    for round in 0..ROUNDS {
        for variant in [round % 2, 1 - round % 2] {
            let t0 = std::time::Instant::now();
            for _ in 0..CALLS {
                state.time = franka::Duration::from_millis(state.time.as_millis() + 1);
                if variant == 0 {
                    convert(&state, &mut input_a);
                    let a = ArmState { input: input_a, success_rate: 1.0 };
                    black_box(plain.cycle(black_box(&a), mrx, false).command);
                } else {
                    convert(&state, &mut input_b);
                    let a = ArmState { input: input_b, success_rate: 1.0 };
                    let out = rec.cycle(black_box(&a), mrx, false);
                    black_box((out.command, tx.enqueue(record(&a, &out)).is_ok()));
                }
            }
            let per_call = t0.elapsed().as_nanos() as f64 / CALLS as f64;
            if variant == 0 {
                a_ns.push(per_call)
            } else {
                b_ns.push(per_call)
            }
            while rx.dequeue().is_some() {}
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut ratios: Vec<f64> = a_ns.iter().zip(&b_ns).map(|(a, b)| b / a).collect();
    let (ma, mb, mr) = (median(&mut a_ns), median(&mut b_ns), median(&mut ratios));
    let what = if model.is_some() { "fr3_callback" } else { "cycle" };
    println!(
        "callback/paired: {ROUNDS} rounds of {CALLS} calls each, order alternating: {what} median {ma:.1} ns/call, \
         {what}_and_record median {mb:.1} ns/call, median per-round ratio {mr:.4} ({:+.1} %)",
        (mr - 1.0) * 100.0
    );
}

criterion_group! {
    name = benches;
    // No plots: the host crate has no font for plotters (the lab's benches register one).
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
