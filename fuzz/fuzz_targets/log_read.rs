//! Fuzz target `log_read`: the run-log reader (`contactus::log_read::LogWalker`, and
//! `telemetry::read_log_from` with `log summary`'s `summarize` on what it read) on arbitrary
//! bytes.
//!
//! Checks: no panic, no hang; every damage report lies within the file (`offset <= end <=
//! len`, a file cut short ends at `len`); every message's record offset is inside the file
//! and its payload no longer than the file; the walk yields at most one item per input byte
//! and a few more (it always moves forward).
#![no_main]

use std::io::Cursor;

use contactus::log_read::{Item, LogWalker};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let len = data.len() as u64;
    if let Ok(walker) = LogWalker::new(Cursor::new(data)) {
        let mut items = 0u64;
        for item in walker {
            items += 1;
            assert!(items <= len + 8, "the walk does not move forward");
            match item {
                Item::Message(m) => {
                    assert!(m.offset < len, "a message outside the file");
                    assert!((m.data.len() as u64) < len, "a payload longer than the file");
                }
                Item::Metadata(at, _, _) => assert!(at < len, "metadata outside the file"),
                Item::Damage(d) => {
                    assert!(d.offset <= d.end && d.end <= len, "damage {d} outside a file of {len} bytes");
                }
            }
        }
    }
    if let Ok(log) = contactus::telemetry::read_log_from(Cursor::new(data)) {
        let _ = contactus::cmd::log::summarize(&log);
    }
});
