//! Damaged run logs: single-bit flips across a log of `contactus run --robot sim`, and crafted
//! files whose lengths lie, read by the log reader, `log summary`, `log export` and `replay`.
//!
//! The oracle is the undamaged log's own read. A **silent change** is a value the damaged
//! read yields that differs from the undamaged read and that no damage report covers:
//! - a message from a chunk (keyed by its chunk's byte offset and its place in the chunk)
//!   that is not byte for byte the undamaged message at that key: always a silent change,
//!   since chunk contents are only yielded after their CRC checked;
//! - a metadata record that differs from the undamaged one at its offset, while no damage
//!   report is made (metadata has no CRC of its own; the data-section CRC covers it);
//! - a message or metadata record of the undamaged read that is missing, at an offset that
//!   no damage report's byte range holds.
//!
//! A replay over a damaged log must report damage, never a divergence of the controller.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;
use std::process::Command;

use contactus_log::read::{Damage, Item, LogWalker, MAGIC, Message, read_log_from};
use contactus_log::replay::{Verdict, replay};

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

/// A short session's log, without frame images (so that it is small).
fn small_log(dir: &Path) -> Vec<u8> {
    std::fs::write(dir.join("t.toml"), "[telemetry]\nframes_every = 0\n").unwrap();
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:9", "--speed", "max", "--task", "localize", "--duration", "1.0"])
        .args(["--config", "t.toml", "--log", "run.mcap"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(dir.join("run.mcap")).unwrap()
}

/// Everything a walk yields, keyed by where it sits in the file.
#[derive(Default)]
struct Walked {
    messages: BTreeMap<(u64, usize), Message>,
    metadata: BTreeMap<u64, (String, BTreeMap<String, String>)>,
    damage: Vec<Damage>,
}

fn walk(bytes: &[u8]) -> Option<Walked> {
    let walker = LogWalker::new(Cursor::new(bytes)).ok()?;
    let mut w = Walked::default();
    let mut in_record: BTreeMap<u64, usize> = BTreeMap::new();
    for item in walker {
        match item {
            Item::Message(m) => {
                let k = in_record.entry(m.offset).or_default();
                w.messages.insert((m.offset, *k), m);
                *k += 1;
            }
            Item::Metadata(at, name, md) => {
                w.metadata.insert(at, (name, md));
            }
            Item::Damage(d) => w.damage.push(d),
        }
    }
    Some(w)
}

fn covered(damage: &[Damage], offset: u64) -> bool {
    damage.iter().any(|d| d.offset <= offset && offset < d.end.max(d.offset + 1))
}

/// The silent changes of `damaged` against `clean` (see the module header), as text.
fn silent_changes(clean: &Walked, damaged: &Walked) -> Vec<String> {
    let mut out = Vec::new();
    for (k, m) in &damaged.messages {
        if clean.messages.get(k) != Some(m) {
            out.push(format!("message {k:?} on {} differs from the undamaged read", m.topic));
        }
    }
    for (at, md) in &damaged.metadata {
        if clean.metadata.get(at) != Some(md) && damaged.damage.is_empty() {
            out.push(format!("metadata at {at} differs and no damage is reported"));
        }
    }
    for (k, m) in &clean.messages {
        if !damaged.messages.contains_key(k) && !covered(&damaged.damage, k.0) {
            out.push(format!("message {k:?} on {} is missing and no damage report covers it", m.topic));
        }
    }
    for at in clean.metadata.keys() {
        if !damaged.metadata.contains_key(at) && !covered(&damaged.damage, *at) {
            out.push(format!("metadata at {at} is missing and no damage report covers it"));
        }
    }
    out
}

#[test]
fn no_single_bit_flip_crashes_a_reader_changes_a_value_silently_or_reads_as_a_divergence() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = small_log(dir.path());
    let clean = walk(&bytes).unwrap();
    assert!(clean.damage.is_empty(), "the undamaged log reads without damage: {:?}", clean.damage);
    let log = read_log_from(Cursor::new(&bytes)).unwrap();
    assert_eq!(replay(&log, None).unwrap().verdict(), Verdict::Reproduced);

    // 200 flips spread over the file, and every bit of the length field of every record
    // that holds messages or metadata (the lengths a reader must not trust).
    let n = bytes.len() as u64;
    let mut flips: Vec<(u64, u8)> = (0..200u64).map(|i| ((i * n / 200 + i * 7) % n, (i % 8) as u8)).collect();
    let chunks: Vec<u64> =
        clean.messages.keys().map(|k| k.0).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let mut records: Vec<u64> = chunks.clone();
    records.extend(clean.metadata.keys());
    records.dedup();
    for at in records.iter().take(6) {
        flips.extend((0..64).step_by(5).map(|b| (at + 1 + b / 8, (b % 8) as u8)));
    }

    let (mut detected, mut not_mcap, total) = (0, 0, flips.len());
    for (at, bit) in flips {
        let mut bad = bytes.clone();
        bad[at as usize] ^= 1 << bit;
        let Some(damaged) = walk(&bad) else {
            // Only a damaged magic with a damaged header behind it is refused outright.
            assert!(at < 17, "a flip at byte {at} makes the file unreadable");
            not_mcap += 1;
            continue;
        };
        let silent = silent_changes(&clean, &damaged);
        assert!(silent.is_empty(), "flip of bit {bit} at byte {at}: {silent:?}");
        // The readable rest is read: only the messages of the chunk the flip is in are lost.
        let home = chunks.iter().rev().find(|c| **c <= at);
        let lost: Vec<_> = clean
            .messages
            .keys()
            .filter(|k| Some(&k.0) != home && !damaged.messages.contains_key(k))
            .collect();
        assert!(
            lost.is_empty(),
            "flip of bit {bit} at byte {at} loses other chunks: {lost:?} ({:?})",
            damaged.damage
        );
        if !damaged.damage.is_empty() {
            detected += 1;
        }
        let log = read_log_from(Cursor::new(&bad)).unwrap();
        let _ = contactus_log::summary::summarize(&log);
        match replay(&log, None) {
            Ok(r) => assert_ne!(
                r.verdict(),
                Verdict::Diverged,
                "flip of bit {bit} at byte {at} reads as a divergence: {:?}, damage {:?}",
                r.first,
                log.damage
            ),
            Err(e) => assert!(!log.damage.is_empty(), "flip of bit {bit} at byte {at}: {e} without damage"),
        }
    }
    eprintln!(
        "{total} flips: {detected} reported as damage, {not_mcap} refused as not MCAP, the rest changed nothing read"
    );
    // Flips in the summary section (after the data) change nothing a reader reads; most
    // flips land in the data and are found.
    assert!(detected > 150, "only {detected} flips reported as damage ({not_mcap} not MCAP)");
}

/// A record header: opcode and length.
fn head(op: u8, len: u64) -> Vec<u8> {
    let mut v = vec![op];
    v.extend(len.to_le_bytes());
    v
}

fn string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend(s.as_bytes());
    v
}

/// The magic and a header record.
fn start() -> Vec<u8> {
    let mut body = string("");
    body.extend(string("crafted"));
    let mut v = MAGIC.to_vec();
    v.extend(head(0x01, body.len() as u64));
    v.extend(body);
    v
}

/// An uncompressed chunk of `records` claiming `size` uncompressed bytes and `crc`.
fn chunk(records: &[u8], size: u64, crc: u32) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend(0u64.to_le_bytes());
    body.extend(0u64.to_le_bytes());
    body.extend(size.to_le_bytes());
    body.extend(crc.to_le_bytes());
    body.extend(string(""));
    body.extend((records.len() as u64).to_le_bytes());
    body.extend(records);
    let mut v = head(0x06, body.len() as u64);
    v.extend(body);
    v
}

#[test]
fn crafted_lengths_are_reported_as_damage_at_their_offset_without_allocating_them() {
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    // A record claiming 2^63 bytes.
    let mut huge = start();
    let at_huge = huge.len() as u64;
    huge.extend(head(0x06, 1 << 63));
    huge.extend([0u8; 64]);
    // A chunk whose uncompressed size is a terabyte.
    let mut tera = start();
    let at_tera = tera.len() as u64;
    tera.extend(chunk(&[], 1 << 40, 1));
    // A metadata record whose map claims 4 GiB.
    let mut map = start();
    let at_map = map.len() as u64;
    let mut md = string("contactus.run");
    md.extend(u32::MAX.to_le_bytes());
    map.extend(head(0x0C, md.len() as u64));
    map.extend(md);
    // A chunk whose CRC checks, holding a channel whose topic claims 4 GiB.
    let mut inner = head(0x04, 10);
    inner.extend(1u16.to_le_bytes());
    inner.extend(0u16.to_le_bytes());
    inner.extend(u32::MAX.to_le_bytes());
    inner.extend([0u8; 2]);
    let mut topic = start();
    let at_topic = topic.len() as u64;
    topic.extend(chunk(&inner, inner.len() as u64, crc.checksum(&inner)));
    for (name, bytes, at) in [
        ("huge record", huge, at_huge),
        ("tera chunk", tera, at_tera),
        ("map", map, at_map),
        ("topic", topic, at_topic),
    ] {
        let w = walk(&bytes).unwrap();
        assert!(w.messages.is_empty() && w.metadata.is_empty(), "{name}: nothing is believed");
        assert!(w.damage.iter().any(|d| d.offset == at), "{name}: damage at byte {at}: {:?}", w.damage);
    }
}

#[test]
fn log_summary_export_and_replay_report_damage_and_still_read_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = small_log(dir.path());
    let clean = walk(&bytes).unwrap();
    // Damage the first message chunk's compressed bytes.
    let chunks: Vec<u64> =
        clean.messages.keys().map(|k| k.0).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    assert!(chunks.len() >= 2, "the log has several chunks: {chunks:?}");
    let at = chunks[0] + 100;
    let mut bad = bytes.clone();
    bad[at as usize] ^= 0x10;
    std::fs::write(dir.path().join("run.mcap"), &bad).unwrap();
    let damaged = walk(&bad).unwrap();
    assert!(
        damaged.damage.iter().any(|d| d.offset == chunks[0] && !d.channels.is_empty()),
        "{:?}",
        damaged.damage
    );
    let later = clean.messages.keys().filter(|k| k.0 > chunks[0]).count();
    assert!(later > 0);
    assert_eq!(
        damaged.messages.keys().filter(|k| k.0 > chunks[0]).count(),
        later,
        "the chunks after it read"
    );

    let run = |args: &[&str]| Command::new(BIN).args(args).current_dir(dir.path()).output().unwrap();
    let o = run(&["replay", "run.mcap"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("the log is damaged") && !out.contains("diverges"), "{out}");
    assert!(out.contains(&format!("bytes {}..", chunks[0])), "the damage is located: {out}");
    for args in [&["log", "summary", "run.mcap"][..], &["log", "export", "run.mcap", "--csv", "csv"][..]] {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("damaged") && err.contains(&format!("bytes {}..", chunks[0])),
            "{args:?}: {err}"
        );
    }
}
