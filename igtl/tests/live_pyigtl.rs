//! Live interoperability: a pyigtl `OpenIGTLinkServer` (`tools/igtl_serve.py`) in a child
//! process streams frames to `IgtlClient`; killing it and starting it again exercises the
//! reconnect path against a real peer. Needs `.venv/bin/python` (`tools/igtl_venv.sh`);
//! without it the test prints a loud `SKIP:` line. Every child is killed by its pid in a guard,
//! also when the test fails.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

mod common;

use contactus_igtl::{ClientConfig, IgtlClient, Pixels, ReceivedFrame};
use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Kills and reaps the child when dropped.
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(python: &std::path::Path, port: u16) -> KillOnDrop {
    let child = Command::new(python)
        .arg(common::workspace().join("tools").join("igtl_serve.py"))
        .args([
            "--port",
            &port.to_string(),
            "--rate",
            "50",
            "--duration",
            "30",
            "--rows",
            "16",
            "--cols",
            "32",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start tools/igtl_serve.py");
    KillOnDrop(child)
}

/// Checks a frame against the server's pattern and returns its index n.
fn check(f: &ReceivedFrame) -> u32 {
    assert_eq!(f.frame.device_name, "Probe");
    assert_eq!((f.frame.rows, f.frame.cols), (16, 32));
    let ts = f.frame.timestamp;
    assert_eq!(ts.fraction % 0x2000_0000, 0, "timestamp on a 1/8 s grid: {ts:?}");
    let n = (ts.seconds - 1_700_000_000) * 8 + ts.fraction / 0x2000_0000;
    let Pixels::U8(p) = &f.frame.pixels else { panic!("{:?}", f.frame.pixels) };
    for j in 0..16u32 {
        for i in 0..32u32 {
            assert_eq!(
                u32::from(p[(j * 32 + i) as usize]),
                (16 * j + i + n) % 256,
                "frame {n} pixel ({j}, {i})"
            );
        }
    }
    assert!(f.message_time.is_some());
    n
}

fn frames(client: &IgtlClient, count: usize) -> Vec<u32> {
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut seen = Vec::new();
    while seen.len() < count {
        assert!(Instant::now() < deadline, "only {} frames; stats {:?}", seen.len(), client.stats());
        if let Some(f) = client.recv_timeout(Duration::from_millis(200)) {
            seen.push(check(&f));
        }
    }
    seen
}

#[test]
fn a_pyigtl_server_streams_frames_to_the_client_which_reconnects_after_the_server_is_killed() {
    let Some(python) = common::venv_python() else {
        common::skip(
            "a_pyigtl_server_streams_frames_to_the_client_which_reconnects_after_the_server_is_killed",
        );
        return;
    };
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut config = ClientConfig::new("127.0.0.1", port);
    config.queue_capacity = 256;
    let client = IgtlClient::spawn(config).unwrap();

    let server = serve(&python, port);
    let first = frames(&client, 5);
    assert!(first.windows(2).all(|w| w[1] > w[0]), "frames in order: {first:?}");

    drop(server); // SIGKILL: the sender goes away
    let deadline = Instant::now() + Duration::from_secs(10);
    while client.stats().disconnects == 0 {
        assert!(Instant::now() < deadline, "disconnect not noticed: {:?}", client.stats());
        std::thread::sleep(Duration::from_millis(20));
    }
    while client.try_recv().is_some() {}

    let _server = serve(&python, port);
    let again = frames(&client, 3);
    assert!(again.windows(2).all(|w| w[1] > w[0]), "{again:?}");
    let s = client.stats();
    assert!(s.reconnects >= 1, "{s:?}");
    assert_eq!(s.rejected_total(), 0, "{s:?}");
}
