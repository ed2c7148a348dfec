//! Fuzz target `log_read`: the run-log reader (`contactus_log::read::LogWalker`, and
//! `read::read_log_from` with `log summary`'s `summarize` on what it read) on arbitrary
//! bytes.
//!
//! Checks: no panic, no hang; every damage report lies within the file (`offset <= end <=
//! len`, a file cut short ends at `len`); every message's record offset is inside the file
//! and its payload no longer than the chunk cap (`RECORD_MAX`); the walk ends (libFuzzer's
//! timeout catches a walk that does not move forward). A small zstd chunk may decompress to
//! many messages, so the number of items is not bounded by the input's length.
#![no_main]

use std::io::Cursor;

use contactus_log::read::{Item, LogWalker, RECORD_MAX};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let len = data.len() as u64;
    if let Ok(walker) = LogWalker::new(Cursor::new(data)) {
        for item in walker {
            match item {
                Item::Message(m) => {
                    assert!(m.offset < len, "a message outside the file");
                    assert!((m.data.len() as u64) <= RECORD_MAX, "a payload beyond the cap");
                }
                Item::Metadata(at, _, _) => assert!(at < len, "metadata outside the file"),
                Item::Damage(d) => {
                    assert!(d.offset <= d.end && d.end <= len, "damage {d} outside a file of {len} bytes");
                }
            }
        }
    }
    if let Ok(log) = contactus_log::read::read_log_from(Cursor::new(data)) {
        let _ = contactus_log::summary::summarize(&log);
    }
});
