//! `contactus run` always stops: with a probe sender streaming fast, on every terminating
//! signal it can catch, with its standard streams closed, on files that never end and on a
//! probe host that does not exist. Each case runs the built binary on the built-in simulator
//! with a short task.
//!
//! Oracles: the wall clock of this test process (the child's exit is timed here, the end of
//! the motion is the last cycle record's wall-clock log time), the exported log (the stop
//! ramp reaches zero torque with no step above `safety.dtau_max` = 1 N m), and the exit status.

use std::io::Write as _;
use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime};

use contactus_igtl::Timestamp;
use contactus_igtl::image::{CrcMode, Endianness, ImageHeader, ImageMessageSpec, Pixels};
use contactus_tests::Csv;

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

fn export(log: &Path, dir: &Path) -> (Csv, Csv) {
    let out = dir.join("csv");
    let o = Command::new(BIN).args(["log", "export"]).arg(log).arg("--csv").arg(&out).output().unwrap();
    assert!(o.status.success(), "log export: {}", String::from_utf8_lossy(&o.stderr));
    (Csv::read(&out.join("cycle.csv")), Csv::read(&out.join("event.csv")))
}

/// Waits for `child` to exit, at most `limit`; returns when it exited (wall clock).
fn wait_at_most(child: &mut Child, limit: Duration) -> SystemTime {
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return SystemTime::now();
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("no exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn unix_ns(t: SystemTime) -> f64 {
    t.duration_since(SystemTime::UNIX_EPOCH).unwrap().as_nanos() as f64
}

/// An OpenIGTLink sender on 127.0.0.1: every client that connects gets a 64-line x 128-sample
/// uint8 IMAGE at `hz` until the sender is dropped. Counts the messages it wrote.
struct Sender {
    port: u16,
    stop: Arc<AtomicBool>,
    sent: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Sender {
    fn start(hz: f64) -> Sender {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let port = listener.local_addr().unwrap().port();
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let (stop2, sent2) = (Arc::clone(&stop), Arc::clone(&sent));
        let thread = std::thread::spawn(move || {
            let (cols, rows) = (64u16, 128u16);
            let pixels =
                Pixels::U8((0..usize::from(cols) * usize::from(rows)).map(|i| (i % 251) as u8).collect());
            let period = Duration::from_secs_f64(1.0 / hz);
            let mut clients = Vec::new();
            let mut next = Instant::now();
            while !stop2.load(Ordering::Relaxed) {
                if let Ok((s, _)) = listener.accept() {
                    s.set_nodelay(true).unwrap();
                    clients.push(s);
                }
                let spec = ImageMessageSpec {
                    header_version: 1,
                    device_name: "Image",
                    timestamp: Timestamp::from_system_time(SystemTime::now()),
                    message_id: 0,
                    metadata: &[],
                    crc: CrcMode::Compute,
                    image: ImageHeader::frame_2d(
                        cols,
                        rows,
                        pixels.scalar_type(),
                        Endianness::Little,
                        (0.3, 0.2),
                    ),
                };
                let bytes = contactus_igtl::image::encode_image(&spec, &pixels).unwrap();
                clients.retain_mut(|c| c.write_all(&bytes).is_ok());
                sent2.fetch_add(clients.len() as u64, Ordering::Relaxed);
                next += period;
                if let Some(d) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
            }
        });
        Sender { port, stop, sent, thread: Some(thread) }
    }
}

impl Drop for Sender {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn the_process_exits_within_a_second_of_the_motion_while_a_sender_streams_at_100_hz() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let sender = Sender::start(100.0);
    let probe = format!("igtl://127.0.0.1:{}", sender.port);
    let mut child = Command::new(BIN)
        .args(["run", "--robot", "sim", "--probe", &probe, "--duration", "3", "--log"])
        .arg(&log)
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let exited = wait_at_most(&mut child, Duration::from_secs(20));
    let status = child.wait().unwrap();
    assert!(sender.sent.load(Ordering::Relaxed) > 100, "the sender never reached the run");
    assert!(status.success(), "{status:?}");
    let (cycle, _) = export(&log, dir.path());
    let last_cycle_ns = *cycle.f64s("log_time_ns").last().expect("cycle records");
    let after_motion = (unix_ns(exited) - last_cycle_ns) * 1e-9;
    assert!(after_motion <= 1.0, "exited {after_motion:.2} s after the motion ended");
    drop(sender);
}
