//! Reading a run log: the bounded, CRC-checking walk over its records ([`LogWalker`], in
//! `read/walker.rs`; the byte level, record fields and chunk decompression, in
//! `read/chunk.rs`), what the walk yields ([`Item`]: messages, metadata and [`Damage`]), each
//! topic's payload decoded ([`decode`]), and the readers over it: every message of a file at
//! once ([`read_log`], [`LogContents`]) or the walk itself ([`walk_log`]) for the streaming
//! readers (`log summary`, `log export`, `replay`, `calibrate --log`).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use crate::records::{InputRecord, TOPIC_INPUT};

mod chunk;
pub mod decode;
mod walker;

pub use walker::LogWalker;

/// Largest record the walker reads, and largest uncompressed chunk, bytes. The writer's
/// chunks are 256 KiB uncompressed; the largest message is a frame image (a few MiB).
pub const RECORD_MAX: u64 = 64 << 20;

/// Most channels a log may define (the writer defines seven).
pub const CHANNELS_MAX: usize = 256;

/// The MCAP magic, at the start (and end) of the file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// A message as the file holds it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    /// The channel's topic.
    pub topic: Arc<str>,
    /// The channel's message encoding (`protobuf`, or the input records' own).
    pub encoding: Arc<str>,
    /// `log_time`, ns.
    pub log_time: u64,
    /// `publish_time`, ns.
    pub publish_time: u64,
    /// Byte offset of the record that holds the message in the file: its chunk, or the
    /// message record itself outside a chunk.
    pub offset: u64,
    /// The payload.
    pub data: Vec<u8>,
}

/// A part of the file that did not read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Damage {
    /// First byte of the damage in the file.
    pub offset: u64,
    /// One past its last byte (the end of the file for a file cut short).
    pub end: u64,
    /// Topics of the messages the damaged bytes held, where the walker could still tell.
    pub channels: Vec<String>,
    /// What is wrong.
    pub what: String,
    /// The file ends inside the damaged part and nothing after it reads: a file cut short
    /// (a run that ended without finishing its log) rather than bytes changed in place.
    pub cut_short: bool,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "bytes {}..{}", self.offset, self.end)?;
        if !self.channels.is_empty() {
            write!(f, " ({})", self.channels.join(", "))?;
        }
        write!(f, ": {}", self.what)
    }
}

/// One step of the walk.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Item {
    /// A message (from a chunk whose CRC checked, or outside any chunk).
    Message(Message),
    /// A metadata record: its offset, name and entries.
    Metadata(u64, String, BTreeMap<String, String>),
    /// Damage: the walk goes on after it.
    Damage(Damage),
}

/// Messages of one topic of a log, as JSON values, with the metadata and what did not read
/// (damage, with its byte offset; a truncated file reads up to its last complete chunk).
#[derive(Debug, Default)]
pub struct LogContents {
    /// Topic -> (publish time ns: the wall clock when the message was made, message as JSON,
    /// [`crate::schema::decode`]; `null` when it does not decode) in file order.
    pub topics: BTreeMap<String, Vec<(u64, serde_json::Value)>>,
    /// `contactus.run` metadata.
    pub metadata: BTreeMap<String, String>,
    /// `contactus.replay` metadata (empty when the log has none).
    pub replay: BTreeMap<String, String>,
    /// `/contactus/input` records in file order (not in `topics`); records of another length
    /// are counted in `bad_inputs`.
    pub inputs: Vec<InputRecord>,
    /// Input messages that did not parse.
    pub bad_inputs: usize,
    /// Frame images (`/contactus/frame`) in the log; not read into `topics`.
    pub frames: usize,
    /// The parts of the file that did not read, in file order ([`LogWalker`]); the
    /// rest was read. Values outside the chunks (metadata) are only checked by the
    /// data-section CRC: believe them only when this is empty.
    pub damage: Vec<Damage>,
}

impl LogContents {
    /// The damage as one line: the first report and how many more (`None`: undamaged).
    #[must_use]
    pub fn damage_line(&self) -> Option<String> {
        damage_line(&self.damage)
    }
}

/// Damage reports as one line: the first and how many more (`None`: undamaged).
#[must_use]
pub fn damage_line(damage: &[Damage]) -> Option<String> {
    let first = damage.first()?;
    Some(match damage.len() {
        1 => first.to_string(),
        n => format!("{first} (and {} more damage reports)", n - 1),
    })
}

/// Opens a log for a bounded walk over its records ([`LogWalker`]).
///
/// # Errors
/// The file cannot be opened, or it is not MCAP at all.
pub fn walk_log(path: &Path) -> Result<LogWalker<File>, String> {
    let f = File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    LogWalker::new(f).map_err(|e| format!("{}: not a readable MCAP file: {e}", path.display()))
}

/// Reads every message of a log.
///
/// # Errors
/// The file cannot be read or is not MCAP at all.
pub fn read_log(path: &Path) -> Result<LogContents, String> {
    Ok(collect(walk_log(path)?))
}

/// Reads every message of a log held in `src` (a `std::io::Cursor` over bytes, for one).
///
/// # Errors
/// `src` cannot be read or is not MCAP at all.
pub fn read_log_from<R: std::io::Read + std::io::Seek>(src: R) -> Result<LogContents, String> {
    Ok(collect(LogWalker::new(src).map_err(|e| format!("not a readable MCAP file: {e}"))?))
}

fn collect<R: std::io::Read + std::io::Seek>(walker: LogWalker<R>) -> LogContents {
    use decode::{Decoded, decode};
    let mut out = LogContents::default();
    for item in walker {
        match item {
            Item::Message(m) => match decode(&m) {
                Decoded::Frame => out.frames += 1,
                Decoded::Input(r) => out.inputs.push(r),
                Decoded::Undecodable(_) if &*m.topic == TOPIC_INPUT => out.bad_inputs += 1,
                Decoded::Json(v) => {
                    out.topics.entry(m.topic.to_string()).or_default().push((m.publish_time, v))
                }
                Decoded::Undecodable(_) => {
                    out.topics
                        .entry(m.topic.to_string())
                        .or_default()
                        .push((m.publish_time, serde_json::Value::Null));
                }
            },
            Item::Metadata(_, name, md) => match name.as_str() {
                "contactus.run" => out.metadata = md,
                "contactus.replay" => out.replay = md,
                _ => {}
            },
            Item::Damage(d) => out.damage.push(d),
        }
    }
    out
}
