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

/// The next `count` frames (each checked against the server's pattern), within 20 s.
fn received(client: &IgtlClient, count: usize) -> Vec<ReceivedFrame> {
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut seen = Vec::new();
    while seen.len() < count {
        assert!(Instant::now() < deadline, "only {} frames; stats {:?}", seen.len(), client.stats());
        if let Some(f) = client.recv_timeout(Duration::from_millis(200)) {
            check(&f);
            seen.push(f);
        }
    }
    seen
}

/// The indices n of the next `count` frames.
fn frames(client: &IgtlClient, count: usize) -> Vec<u32> {
    received(client, count).iter().map(check).collect()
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

/// Starts `tools/igtl_serve.py --answer-in-client-version` (answers in version 2 with metadata
/// once the client has spoken version 2, as PLUS does), its stdout piped.
fn serve_plus_like(python: &std::path::Path, port: u16) -> KillOnDrop {
    let child = Command::new(python)
        .arg(common::workspace().join("tools").join("igtl_serve.py"))
        .args(["--port", &port.to_string(), "--rate", "50", "--duration", "30", "--answer-in-client-version"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start tools/igtl_serve.py");
    KillOnDrop(child)
}

#[test]
fn a_server_that_answers_in_the_clients_version_sends_version_2_with_metadata_after_the_hello() {
    let Some(python) = common::venv_python() else {
        common::skip(
            "a_server_that_answers_in_the_clients_version_sends_version_2_with_metadata_after_the_hello",
        );
        return;
    };
    for hello in [true, false] {
        let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let mut server = serve_plus_like(&python, port);
        std::thread::sleep(Duration::from_millis(500));
        let mut config = ClientConfig::new("127.0.0.1", port);
        config.queue_capacity = 256;
        config.hello = hello;
        let client = IgtlClient::spawn(config).unwrap();
        let got = received(&client, 12);
        let last = got.last().unwrap();
        if hello {
            // The server saw the client's version-2 STATUS (its own parser) ...
            client.stop();
            let _ = server.0.kill();
            let mut out = String::new();
            use std::io::Read as _;
            let _ = server.0.stdout.take().unwrap().read_to_string(&mut out);
            assert!(out.contains("client sent STATUS v2"), "server saw: {out:?}");
            // ... and answered in version 2 with its metadata, which the client decodes.
            assert_eq!(last.frame.header_version, 2);
            let md = last.frame.metadata().unwrap();
            assert!(md.iter().any(|(k, v)| k == "ContactusPeer" && v == "v2"), "{md:?}");
            // The spacing is the metadata's, not the header matrix's (pyigtl's identity).
            let (spacing, source) = last.frame.spacing();
            assert_eq!(spacing, [0.25, 0.125, 1.0]);
            assert_eq!(source, contactus_igtl::image::SpacingSource::Metadata("Spacing".into()));
        } else {
            // Without the hello the server stays in version 1 (PLUS's behaviour).
            assert!(got.iter().all(|f| f.frame.header_version == 1));
            let (spacing, source) = got[0].frame.spacing();
            assert_eq!(
                (spacing, source),
                ([1.0, 1.0, 1.0], contactus_igtl::image::SpacingSource::ImageHeader)
            );
            client.stop();
        }
    }
}
