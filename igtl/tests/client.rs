//! `IgtlClient` against an in-process TCP sender: frames with both timestamps, rejected
//! messages counted while the connection carries on, reconnection with back-off after the
//! sender goes away or sends a bad header, idle timeout, prompt stop.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_igtl::image::encode_raw;
use contactus_igtl::{
    ClientConfig, CrcMode, Endianness, Error, IgtlClient, ImageHeader, ImageMessageSpec, Pixels, ScalarType,
    Stats, Timestamp, encode_image,
};
use std::io::Write;
use std::net::TcpListener;
use std::thread;
use std::time::{Duration, Instant, SystemTime};

fn frame_msg(value: u8, timestamp: Timestamp) -> Vec<u8> {
    let spec = ImageMessageSpec {
        header_version: 1,
        device_name: "Probe",
        timestamp,
        message_id: 0,
        metadata: &[],
        crc: CrcMode::Compute,
        image: ImageHeader::frame_2d(8, 4, ScalarType::Uint8, Endianness::Little, (0.3, 0.2)),
    };
    encode_image(&spec, &Pixels::U8(vec![value; 32])).unwrap()
}

fn config(port: u16) -> ClientConfig {
    let mut c = ClientConfig::new("127.0.0.1", port);
    c.backoff_initial = Duration::from_millis(10);
    c.backoff_max = Duration::from_millis(80);
    c.poll_interval = Duration::from_millis(10);
    c.queue_capacity = 64;
    c
}

fn wait_for(client: &IgtlClient, what: &str, cond: impl Fn(&Stats) -> bool) -> Stats {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let s = client.stats();
        if cond(&s) {
            return s;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}: {s:?}");
        thread::sleep(Duration::from_millis(5));
    }
}

fn recv_value(client: &IgtlClient) -> (u8, contactus_igtl::ReceivedFrame) {
    let f = client.recv_timeout(Duration::from_secs(10)).expect("a frame");
    match &f.frame.pixels {
        Pixels::U8(p) => (p[0], f),
        other => panic!("{other:?}"),
    }
}

#[test]
fn frames_flow_rejects_are_counted_and_the_client_reconnects_after_loss_and_bad_headers() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let stamped = Timestamp { seconds: 1_700_000_000, fraction: 0x4000_0000 };
    let sender = thread::spawn(move || {
        // Connection 1: two frames, a STATUS message, a frame with a corrupt pixel (CRC), a
        // frame; then the sender goes away.
        let (mut s, _) = listener.accept().unwrap();
        s.write_all(&frame_msg(1, stamped)).unwrap();
        s.write_all(&frame_msg(2, Timestamp::ZERO)).unwrap();
        s.write_all(&encode_raw("STATUS", "Probe", Timestamp::ZERO, &[0; 30]).unwrap()).unwrap();
        let mut bad = frame_msg(99, stamped);
        *bad.last_mut().unwrap() ^= 0x55;
        s.write_all(&bad).unwrap();
        s.write_all(&frame_msg(3, stamped)).unwrap();
        thread::sleep(Duration::from_millis(50));
        drop(s);
        // Connection 2: a frame, then 58 bytes that are not a header: framing is lost.
        let (mut s, _) = listener.accept().unwrap();
        s.write_all(&frame_msg(4, stamped)).unwrap();
        s.write_all(&[0xAB; 58]).unwrap();
        // Connection 3 (while 2 may still be open on our side): one more frame.
        let (mut s3, _) = listener.accept().unwrap();
        s3.write_all(&frame_msg(5, stamped)).unwrap();
        thread::sleep(Duration::from_millis(300));
        drop(s);
    });
    let client = IgtlClient::spawn(config(port)).unwrap();

    let (v, f) = recv_value(&client);
    assert_eq!(v, 1);
    assert_eq!(f.message_time, Some(SystemTime::UNIX_EPOCH + Duration::from_millis(1_700_000_000_250)));
    assert_eq!(f.time(), f.message_time.unwrap());
    assert_eq!(f.frame.device_name, "Probe");
    assert_eq!((f.frame.rows, f.frame.cols), (4, 8));
    let (v, f) = recv_value(&client);
    assert_eq!(v, 2);
    assert_eq!(f.message_time, None, "the sender put 0");
    assert_eq!(f.time(), f.arrival_time);
    assert!(f.arrival_time.duration_since(SystemTime::UNIX_EPOCH).unwrap().as_secs() > 1_700_000_000);
    assert_eq!(recv_value(&client).0, 3, "the corrupt frame was skipped, the next one arrived");
    assert_eq!(recv_value(&client).0, 4, "reconnected after the sender went away");
    assert_eq!(recv_value(&client).0, 5, "reconnected after a bad header");
    sender.join().unwrap();

    let s = client.stats();
    assert_eq!(s.frames, 5);
    assert_eq!(s.rejected(Error::UnknownMessageType), 1);
    assert_eq!(s.rejected(Error::BadCrc), 1);
    assert_eq!(s.rejected(Error::UnsupportedHeaderVersion), 1);
    assert_eq!(s.rejected_total(), 3);
    assert!(s.reconnects >= 2, "{s:?}");
    assert_eq!(s.connects, s.reconnects + 1);
    assert!(s.bytes >= 6 * 162, "{s:?}");
}

#[test]
fn the_client_retries_with_back_off_until_the_sender_appears() {
    // GIVEN a port with nobody listening
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let client = IgtlClient::spawn(config(port)).unwrap();
    // WHEN some attempts have failed
    let s = wait_for(&client, "failed attempts", |s| s.connect_failures >= 3);
    assert_eq!(s.connects, 0);
    // THEN the attempts are spaced by the back-off: 10, 20, 40, 80, 80 ... ms, so few in 300 ms
    let before = client.stats().connect_failures;
    thread::sleep(Duration::from_millis(300));
    let during = client.stats().connect_failures - before;
    assert!((1..=8).contains(&during), "{during} attempts in 300 ms");
    // AND once a sender listens the client connects and receives
    let listener = TcpListener::bind(("127.0.0.1", port)).unwrap();
    let (mut s, _) = listener.accept().unwrap();
    s.write_all(&frame_msg(7, Timestamp::ZERO)).unwrap();
    assert_eq!(recv_value(&client).0, 7);
    assert_eq!(client.stats().connects, 1);
}

#[test]
fn a_silent_connection_is_dropped_after_the_idle_timeout_and_re_established() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let mut c = config(port);
    c.idle_timeout = Some(Duration::from_millis(100));
    let client = IgtlClient::spawn(c).unwrap();
    let (silent, _) = listener.accept().unwrap();
    let (mut second, _) = listener.accept().unwrap();
    second.write_all(&frame_msg(8, Timestamp::ZERO)).unwrap();
    assert_eq!(recv_value(&client).0, 8);
    let s = client.stats();
    assert!(s.idle_timeouts >= 1 && s.reconnects >= 1, "{s:?}");
    drop(silent);
}

#[test]
fn dropping_the_client_stops_its_thread_promptly_while_it_waits_for_data() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let mut c = config(port);
    c.idle_timeout = None;
    let client = IgtlClient::spawn(c).unwrap();
    let (_open, _) = listener.accept().unwrap();
    wait_for(&client, "connection", |s| s.connects == 1);
    let t = Instant::now();
    client.stop();
    assert!(t.elapsed() < Duration::from_millis(500), "stop took {:?}", t.elapsed());
}

#[test]
fn a_slow_consumer_gets_the_newest_frames_and_the_dropped_ones_are_counted() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let mut c = config(port);
    c.queue_capacity = 2;
    let client = IgtlClient::spawn(c).unwrap();
    let (mut s, _) = listener.accept().unwrap();
    for v in 0..10 {
        s.write_all(&frame_msg(v, Timestamp::ZERO)).unwrap();
    }
    let stats = wait_for(&client, "ten frames", |s| s.frames == 10);
    assert_eq!(stats.dropped_frames, 8);
    assert_eq!(recv_value(&client).0, 8);
    assert_eq!(recv_value(&client).0, 9);
    // latest() keeps only the newest
    for v in 20..23 {
        s.write_all(&frame_msg(v, Timestamp::ZERO)).unwrap();
    }
    wait_for(&client, "three more", |s| s.frames == 13);
    let newest = client.latest().unwrap();
    assert_eq!(newest.frame.pixels, Pixels::U8(vec![22; 32]));
    assert!(client.try_recv().is_none());
}
