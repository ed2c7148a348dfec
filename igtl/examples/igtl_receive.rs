//! Receive B-mode frames from an OpenIGTLink sender (PLUS, 3D Slicer, pyigtl) and print one
//! line per frame plus the counters every second:
//!
//! ```text
//! cargo run -p contactus-igtl --example igtl_receive -- 127.0.0.1 18944
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_igtl::{ClientConfig, ClientEvent, DEFAULT_PORT, IgtlClient};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn main() -> std::io::Result<()> {
    let mut args = std::env::args().skip(1);
    let host = args.next().unwrap_or_else(|| "127.0.0.1".into());
    let port = args.next().and_then(|p| p.parse().ok()).unwrap_or(DEFAULT_PORT);
    let mut config = ClientConfig::new(host, port);
    config.on_event = Some(Arc::new(|e: &ClientEvent| eprintln!("igtl: {e:?}")));
    let client = IgtlClient::spawn(config)?;
    let mut last_stats = Instant::now();
    loop {
        if let Some(rx) = client.recv_timeout(Duration::from_millis(200)) {
            let f = &rx.frame;
            println!(
                "{} {}x{} {:?} t={:.6} (message time {})",
                f.device_name,
                f.cols,
                f.rows,
                f.pixels.scalar_type(),
                rx.time().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64()),
                if rx.message_time.is_some() { "from sender" } else { "0: arrival time used" },
            );
        }
        if last_stats.elapsed() >= Duration::from_secs(1) {
            let s = client.stats();
            let rejected: Vec<String> =
                s.rejected_by_reason().map(|(e, n)| format!("{}={n}", e.name())).collect();
            eprintln!(
                "frames {} dropped {} reconnects {} rejected [{}]",
                s.frames,
                s.dropped_frames,
                s.reconnects,
                rejected.join(" ")
            );
            last_stats = Instant::now();
        }
    }
}
