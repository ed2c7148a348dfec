//! What the flight recorder costs the 1 kHz callback: the loop body's cycle alone, and the
//! cycle plus what `contactus run` adds for the record (the `InputRecord` with the state as
//! the loop body read it, its push into the lock-free queue). Both are timed over blocks of 512 calls;
//! between blocks, untimed, the writer's side empties the queue. Inputs: the simulator's FR3 at its start pose,
//! a hold there, the robot time advancing 1 ms per call.
//!
//! The paired comparison runs twice: on the loop body alone, and on the FR3 callback as
//! `contactus run --robot fr3` runs it (the FR3 state converted by `contactus_fr3::robot_input`,
//! which evaluates the franka-rs model for the pose, Jacobian and Coriolis vector, then the loop
//! body), with and without the record.
//!
//! The live view (`contactus run --live`) adds nothing to the callback's code; what it could
//! cost the callback is the writer thread's extra work (publishing) and the server's threads
//! competing for the cores. [`paired_live`] measures that: two writer threads (`run_writer`,
//! each with its log file, the scene on), one of them with a `LiveSink` attached, run side by
//! side; the callback (loop body, records pushed as `contactus run` pushes them, every cycle
//! recorded) is timed in blocks whose queues go to one writer or the other, the order
//! alternating, while that writer drains the previous blocks and publishes; frame images go to
//! the same writer between blocks. Three cases: a control with no live view on either writer
//! (what the bench itself makes of two alike writers), the live view with no client, and with a
//! Foxglove WebSocket client (tungstenite, subscribed to every channel, reading everything). Run:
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
    for live in [Live::Control, Live::NoClient, Live::Client] {
        paired_live(&mut mrx, live);
    }
}

/// What the second writer of [`paired_live`] has.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Live {
    /// No live view either: the two writers alike (the bench's own bias between them).
    Control,
    /// The live view, no client connected.
    NoClient,
    /// The live view, one client subscribed to every channel.
    Client,
}

/// A Foxglove WebSocket client on `url` that subscribes to every advertised channel and reads
/// (and counts) every message until `stop`.
fn watch(url: &str, stop: &std::sync::atomic::AtomicBool) -> u64 {
    use tungstenite::client::IntoClientRequest as _;
    let mut req = url.into_client_request().unwrap();
    req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).unwrap();
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(std::time::Duration::from_millis(50))).unwrap();
    }
    let mut binary = 0u64;
    let mut next_id = 1u64;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                if v["op"] == "advertise" {
                    let subs: Vec<_> = v["channels"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|c| {
                            next_id += 1;
                            serde_json::json!({ "id": next_id, "channelId": c["id"] })
                        })
                        .collect();
                    let msg = serde_json::json!({ "op": "subscribe", "subscriptions": subs });
                    ws.send(tungstenite::Message::text(msg.to_string())).unwrap();
                }
            }
            Ok(tungstenite::Message::Binary(_)) => binary += 1,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => break,
        }
    }
    binary
}

/// The callback with the writer thread plain (variant a) and with the live view attached
/// (variant b), interleaved (see the header).
fn paired_live(mrx: &mut contactus_core::controller::MeasurementConsumer<'_>, mode: Live) {
    use contactus_log::records::{CycleQueue, CycleRecord, FrameImage, Note};
    use contactus_log::thread::{WriterShared, run_writer};
    use contactus_log::writer::LogWriter;
    use std::sync::atomic::Ordering;
    const ROUNDS: usize = 1000;
    const CALLS: u64 = 256;
    let dir = tempfile::tempdir().unwrap();
    let params = Params::paper();
    let start = Sim::new(SimConfig::paper(1)).unwrap().peek_input();
    let body_every = |input: contactus_core::controller::RobotInput| {
        let ctrl = Controller::<256>::new(&params).unwrap();
        let (p_c, _) = contactus_core::geometry::contact_pose(&params.probe, &input.o_p_e, &input.o_r_e, 0.0);
        Box::new(LoopBody::new(ctrl, Plan::Hold(Reference::hold(p_c, input.o_r_e)), None, 1))
    };
    let mut bodies = [body_every(start), body_every(start)];
    let mut inputs = [start, start];
    let mut cq: [Box<CycleQueue>; 2] =
        [Box::new(heapless::spsc::Queue::new()), Box::new(heapless::spsc::Queue::new())];
    let mut iq: [Box<InputQueue>; 2] =
        [Box::new(heapless::spsc::Queue::new()), Box::new(heapless::spsc::Queue::new())];
    let [cq_a, cq_b] = &mut cq;
    let [iq_a, iq_b] = &mut iq;
    let ((ctx_a, crx_a), (ctx_b, crx_b)) = (cq_a.split(), cq_b.split());
    let ((itx_a, irx_a), (itx_b, irx_b)) = (iq_a.split(), iq_b.split());
    let mut ctx = [ctx_a, ctx_b];
    let mut itx = [itx_a, itx_b];
    let (ntx_a, nrx_a) = std::sync::mpsc::channel::<Note>();
    let (ntx_b, nrx_b) = std::sync::mpsc::channel::<Note>();
    let ntx = [ntx_a, ntx_b];
    let shared = [WriterShared::default(), WriterShared::default()];
    let log_a = LogWriter::create(&dir.path().join("plain.mcap"), Default::default()).unwrap();
    let mut log_b = LogWriter::create(&dir.path().join("live.mcap"), Default::default()).unwrap();
    let mut url = String::new();
    if mode != Live::Control {
        let live = contactus_log::live::LiveSink::start("127.0.0.1:0".parse().unwrap(), 50.0).unwrap();
        url = format!("ws://{}", live.addr());
        log_b.attach_live(live).unwrap();
    }
    let client = mode == Live::Client;
    let frame = FrameImage {
        width: 128,
        height: 256,
        encoding: "32FC1",
        bytes_per_pixel: 4,
        data: (0..128 * 256).flat_map(|i| (i as f32).to_le_bytes()).collect(),
    };
    let stop_client = std::sync::atomic::AtomicBool::new(false);
    let mut ns = [Vec::with_capacity(ROUNDS), Vec::with_capacity(ROUNDS)];
    let received = std::thread::scope(|s| {
        let probe = Some(params.probe);
        let (sa, sb) = (&shared[0], &shared[1]);
        let wa = s.spawn(move || run_writer(log_a, crx_a, irx_a, &nrx_a, sa, probe));
        let wb = s.spawn(move || run_writer(log_b, crx_b, irx_b, &nrx_b, sb, probe));
        let watcher = client.then(|| s.spawn(|| watch(&url, &stop_client)));
        if client {
            // Connected and subscribed before the first timed block.
            std::thread::sleep(std::time::Duration::from_millis(500));
        }
        let mut pushed = [0u64; 2];
        for round in 0..ROUNDS {
            for v in [round % 2, 1 - round % 2] {
                // Room in the queues for the block, the writer still busy with the ones before.
                while pushed[v] - shared[v].written.load(Ordering::Relaxed) > 1023 - CALLS {
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
                let t0 = std::time::Instant::now();
                for _ in 0..CALLS {
                    inputs[v].t += 1e-3;
                    let a = ArmState { input: inputs[v], success_rate: 1.0 };
                    let out = bodies[v].cycle(black_box(&a), mrx, false);
                    let pushed_input = itx[v].enqueue(record(&a, &out)).is_ok();
                    let pushed_cycle = out
                        .record
                        .and_then(|r| CycleRecord::encode(0, &r))
                        .is_some_and(|r| ctx[v].enqueue(r).is_ok());
                    black_box((out.command, pushed_input, pushed_cycle));
                }
                ns[v].push(t0.elapsed().as_nanos() as f64 / CALLS as f64);
                pushed[v] += CALLS;
                for _ in 0..2 {
                    ntx[v].send(Note::Frame(0, frame.clone())).unwrap();
                }
            }
        }
        stop_client.store(true, Ordering::Relaxed);
        for sh in &shared {
            sh.done.store(true, Ordering::Release);
        }
        wa.join().unwrap().unwrap();
        wb.join().unwrap().unwrap();
        watcher.map(|w| w.join().unwrap())
    });
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut ratios: Vec<f64> = ns[0].iter().zip(&ns[1]).map(|(a, b)| b / a).collect();
    let [a, b] = &mut ns;
    let (ma, mb, mr) = (median(a), median(b), median(&mut ratios));
    let who = match (mode, received) {
        (Live::Control, _) => "control: neither writer with --live".to_string(),
        (_, Some(n)) => format!("one client ({n} messages received)"),
        (_, None) => "no client".into(),
    };
    let dropped: u64 = shared
        .iter()
        .map(|s| s.dropped.load(Ordering::Relaxed) + s.inputs_dropped.load(Ordering::Relaxed))
        .sum();
    let b_is = if mode == Live::Control { "the other plain writer" } else { "the writer with --live" };
    println!(
        "callback/live: {ROUNDS} rounds of {CALLS} calls each, order alternating, writer busy, {who}: \
         to the plain writer median {ma:.1} ns/call, to {b_is} median {mb:.1} ns/call, \
         median per-round ratio {mr:.4} ({:+.1} %), records dropped {dropped}",
        (mr - 1.0) * 100.0
    );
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
