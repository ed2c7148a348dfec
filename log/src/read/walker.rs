//! A bounded, CRC-checking walk over the records of an MCAP run log: every message with its
//! channel, log time and byte offset, every metadata record, and a [`Damage`] report for each
//! part of the file that does not read.
//!
//! Our own walker rather than the `mcap` crate's readers: those read the whole file into
//! memory (or buffer it), stop at the first error, and report neither the byte offset nor the
//! channels of the damage; a run log is read after a crash, a full disk or a flipped bit, and
//! the readable rest must still be read. The walker reads one record at a time from a
//! `Read + Seek` source, so its memory is one record (and one decompressed chunk), each at most
//! [`RECORD_MAX`] bytes.
//!
//! What it trusts (MCAP spec, <https://mcap.dev/spec>):
//! - No length: every record length is bounded by the bytes left in the file and by
//!   [`RECORD_MAX`], every string, map and chunk inside a record by the record's own bytes, a
//!   chunk's uncompressed size by [`RECORD_MAX`].
//! - A chunk's messages only after its `uncompressed_crc` (CRC-32/ISO-HDLC over the
//!   decompressed records) matches; a chunk without a CRC (0) is refused, since our writer
//!   always writes one.
//! - Records outside chunks (metadata, channel definitions) have no CRC of their own: the
//!   `DataEnd` record's data-section CRC (every byte from the magic up to `DataEnd`) checks
//!   them, so a mismatch there is reported at the end of the walk, after they were yielded.
//!   A consumer decides what to believe once the walk is over ([`LogWalker::damaged`]).
//!
//! After damage (a record whose length is impossible or whose fields do not fit it, a chunk
//! whose CRC fails) the walker does not believe the damaged record's length: it scans forward
//! byte by byte for the next chunk whose CRC checks (or a metadata record that parses
//! exactly, or the `DataEnd` record) and goes on from there. The skipped bytes are one damage
//! report, naming the channels of any messages it could still see in them.
//!
//! The summary section (after `DataEnd`) is not read: everything a reader needs is in the
//! data section.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::io::{Read, Seek, SeekFrom};
use std::sync::Arc;

use super::chunk::{
    CRC32, ChunkError, Cursor, chunk_header_fits, le_u16, le_u32, le_u64, op, open_chunk, parse_channel,
    parse_metadata, record_head, walk_records,
};
use super::{CHANNELS_MAX, Damage, Item, MAGIC, Message, RECORD_MAX};

/// Bytes scanned per read while looking for the next readable record after damage.
const SCAN_WINDOW: usize = 64 * 1024;

#[derive(Clone, Debug)]
struct Channel {
    topic: Arc<str>,
    encoding: Arc<str>,
}

/// The walk over a log's records (an iterator of [`Item`]s).
pub struct LogWalker<R> {
    src: R,
    len: u64,
    pos: u64,
    /// Running data-section CRC; `None` once bytes were skipped (already damaged).
    crc: Option<crc::Digest<'static, u32>>,
    channels: BTreeMap<u16, Channel>,
    /// The summary section's channels (when its CRC checks): for messages whose channel was
    /// defined in a part of the data section that did not read.
    summary_channels: BTreeMap<u16, Channel>,
    pending: VecDeque<Item>,
    /// Damage reports so far.
    damage: usize,
    /// Where a scan for the next readable record starts (after damage), if one is due.
    resync_from: Option<(u64, &'static str)>,
    done: bool,
}

/// Why one record did not read.
enum Bad {
    /// The record's fields do not fit its bytes, or its length is impossible: its length is
    /// not believed.
    Structure(String),
    /// The record is well formed but its content is damaged (CRC): its length is believed.
    Content(String, Vec<String>),
}

impl<R: Read + Seek> LogWalker<R> {
    /// Starts a walk over `src` (a file or a `Cursor` over bytes).
    ///
    /// # Errors
    /// The source cannot be read, or it is not MCAP at all (neither the magic nor, after a
    /// damaged magic, a header record).
    pub fn new(mut src: R) -> Result<Self, String> {
        let len = src.seek(SeekFrom::End(0)).map_err(|e| format!("cannot read: {e}"))?;
        let mut w = Self {
            src,
            len,
            pos: 0,
            crc: Some(CRC32.digest()),
            channels: BTreeMap::new(),
            summary_channels: BTreeMap::new(),
            pending: VecDeque::new(),
            damage: 0,
            resync_from: None,
            done: false,
        };
        let head = w.read_at(0, 9.min(len)).map_err(|e| format!("cannot read: {e}"))?;
        let magic = head.get(..8);
        if magic == Some(MAGIC.as_slice()) {
            w.consume(MAGIC);
            w.pos = 8;
        } else if head.len() == 9 && head.get(8) == Some(&op::HEADER) {
            // A damaged magic before a header record: the rest may read.
            w.push_damage(0, 8, Vec::new(), "the MCAP magic is damaged".into());
            w.crc = None;
            w.pos = 8;
        } else {
            return Err("not an MCAP file (no MCAP magic)".into());
        }
        w.summary_channels = w.read_summary_channels().unwrap_or_default();
        Ok(w)
    }

    /// The channels of the summary section, if the footer and the summary's CRC check.
    fn read_summary_channels(&mut self) -> Option<BTreeMap<u16, Channel>> {
        const FOOTER: u64 = 9 + 20;
        let footer_at = self.len.checked_sub(8 + FOOTER)?;
        let tail = self.read_at(footer_at, FOOTER + 8).ok()?;
        if tail.get(FOOTER as usize..) != Some(MAGIC.as_slice())
            || record_head(&tail) != Some((op::FOOTER, 20))
        {
            return None;
        }
        let start = le_u64(&tail, 9)?;
        let crc = le_u32(&tail, 25)?;
        if start == 0 || start >= footer_at || footer_at - start > RECORD_MAX || crc == 0 {
            return None;
        }
        let summary = self.read_at(start, footer_at - start).ok()?;
        let mut d = CRC32.digest();
        d.update(&summary);
        d.update(tail.get(..25)?);
        if d.finalize() != crc {
            return None;
        }
        let mut channels = BTreeMap::new();
        walk_records(&summary, |opcode, body| {
            if opcode == op::CHANNEL
                && channels.len() < CHANNELS_MAX
                && let Some((id, topic, encoding)) = parse_channel(body)
            {
                channels.insert(id, Channel { topic: topic.into(), encoding: encoding.into() });
            }
            Ok(())
        })
        .ok()?;
        Some(channels)
    }

    /// Damage reports so far (all of them, once the walk is over).
    #[must_use]
    pub fn damaged(&self) -> usize {
        self.damage
    }

    fn push_damage(&mut self, offset: u64, end: u64, channels: Vec<String>, what: String) {
        self.damage += 1;
        self.pending.push_back(Item::Damage(Damage { offset, end, channels, what, cut_short: false }));
    }

    fn push_cut_short(&mut self, offset: u64, what: String) {
        self.damage += 1;
        let end = self.len;
        self.pending.push_back(Item::Damage(Damage {
            offset,
            end,
            channels: Vec::new(),
            what,
            cut_short: true,
        }));
    }

    fn queue(&mut self, items: Vec<Item>) {
        self.damage += items.iter().filter(|i| matches!(i, Item::Damage(_))).count();
        self.pending.extend(items);
    }

    fn consume(&mut self, bytes: &[u8]) {
        if let Some(d) = &mut self.crc {
            d.update(bytes);
        }
    }

    /// `n` bytes at `at` (fewer at the end of the file); `n` is bounded by the caller.
    fn read_at(&mut self, at: u64, n: u64) -> std::io::Result<Vec<u8>> {
        let n = n.min(self.len.saturating_sub(at));
        self.src.seek(SeekFrom::Start(at))?;
        let mut buf = Vec::new();
        (&mut self.src).take(n).read_to_end(&mut buf)?;
        Ok(buf)
    }

    /// Reads the record at `self.pos`, queueing what it yields; `false` at the end.
    fn step(&mut self) -> bool {
        if let Some((from, why)) = self.resync_from.take() {
            return self.resync(from, why);
        }
        let at = self.pos;
        if at >= self.len {
            self.push_cut_short(at, "the file ends before its data section does (cut short)".into());
            return false;
        }
        let head = match self.read_at(at, 9) {
            Ok(h) => h,
            Err(e) => {
                self.push_damage(at, self.len, Vec::new(), format!("cannot read: {e}"));
                return false;
            }
        };
        let Some((opcode, len)) = record_head(&head) else {
            self.push_cut_short(at, "the file ends inside a record header (cut short)".into());
            return false;
        };
        let left = self.len - at - 9;
        if len > left {
            let what = format!("record 0x{opcode:02x} claims {len} bytes, {left} are left in the file");
            if self.find_next(at + 1).0.is_none() {
                self.push_cut_short(at, format!("the file ends inside a record (cut short): {what}"));
                return false;
            }
            return self.damaged_structure(at, what);
        }
        if len > RECORD_MAX {
            let what =
                format!("record 0x{opcode:02x} claims {len} bytes, more than the {RECORD_MAX} allowed");
            return self.damaged_structure(at, what);
        }
        let body = match self.read_at(at + 9, len) {
            Ok(b) if b.len() as u64 == len => b,
            Ok(_) | Err(_) => {
                self.push_damage(at, self.len, Vec::new(), "cannot read the record's bytes".into());
                return false;
            }
        };
        if opcode == op::DATA_END {
            self.data_end(at, &body);
            return false;
        }
        if opcode == op::FOOTER {
            self.push_damage(at, self.len, Vec::new(), "a footer without a data-end record".into());
            return false;
        }
        match self.record(at, opcode, &body) {
            Ok(()) => {
                self.consume(&head);
                self.consume(&body);
                self.pos = at + 9 + len;
                true
            }
            Err(Bad::Structure(what)) => self.damaged_structure(at, what),
            Err(Bad::Content(what, mut channels)) => {
                // The record's fields fit its length: the next record starts after it.
                let end = at + 9 + len;
                if channels.is_empty() {
                    channels = self.indexed_topics(end);
                }
                self.push_damage(at, end, channels, what);
                self.crc = None;
                self.pos = end;
                true
            }
        }
    }

    fn damaged_structure(&mut self, at: u64, what: String) -> bool {
        self.push_damage(at, at + 1, Vec::new(), what);
        self.crc = None;
        self.resync_from = Some((at + 1, "after damage"));
        true
    }

    fn data_end(&mut self, at: u64, body: &[u8]) {
        let Some(stored) = le_u32(body, 0).filter(|_| body.len() == 4) else {
            self.push_damage(
                at,
                at + 9 + body.len() as u64,
                Vec::new(),
                "the data-end record is damaged".into(),
            );
            return;
        };
        if let Some(d) = self.crc.take()
            && stored != 0
        {
            let computed = d.finalize();
            if computed != stored {
                self.push_damage(
                    0,
                    at,
                    Vec::new(),
                    format!(
                        "data-section CRC {computed:08x} is not the recorded {stored:08x}: a record outside the chunks (metadata, a channel, a record header) is damaged"
                    ),
                );
            }
        }
        // The data section is complete; a file without its closing magic was not finished by
        // its writer (or was cut in its summary): said, since its summary and index are gone.
        let tail = self.len.checked_sub(8).and_then(|t| self.read_at(t, 8).ok());
        if tail.as_deref() != Some(MAGIC.as_slice()) {
            self.push_cut_short(
                self.len,
                "the file ends before its closing magic (cut short in the summary; every message was read)"
                    .into(),
            );
        }
    }

    /// Scans from `from` for the next record that proves itself (a chunk whose CRC checks, a
    /// metadata record that parses exactly, the data-end record) and reports the skipped bytes.
    fn resync(&mut self, from: u64, why: &'static str) -> bool {
        let (found, seen) = self.find_next(from);
        if let Some(cand) = found {
            if cand > from {
                self.push_damage(
                    from,
                    cand,
                    seen.into_iter().collect(),
                    format!("{} bytes skipped {why}", cand - from),
                );
            }
            self.pos = cand;
            return true;
        }
        self.push_damage(
            from,
            self.len,
            seen.into_iter().collect(),
            format!("no readable record {why} up to the end of the file"),
        );
        false
    }

    /// The offset of the next record from `from` on that proves itself, and the topics of
    /// the damaged chunks passed on the way.
    fn find_next(&mut self, from: u64) -> (Option<u64>, BTreeSet<String>) {
        let mut at = from;
        let mut seen: BTreeSet<String> = BTreeSet::new();
        while at + 9 <= self.len {
            let Ok(window) = self.read_at(at, SCAN_WINDOW as u64) else { break };
            let mut found = None;
            for (i, b) in window.iter().enumerate() {
                if matches!(*b, op::CHUNK | op::METADATA | op::DATA_END) {
                    let cand = at + i as u64;
                    match self.proves_itself(cand) {
                        Proof::Yes => {
                            found = Some(cand);
                            break;
                        }
                        Proof::No => {}
                        Proof::DamagedChunk(topics) => seen.extend(topics),
                    }
                }
            }
            if found.is_some() {
                return (found, seen);
            }
            at += window.len().max(1) as u64;
        }
        (None, seen)
    }

    fn proves_itself(&mut self, at: u64) -> Proof {
        let Ok(head) = self.read_at(at, 9) else { return Proof::No };
        let Some((opcode, len)) = record_head(&head) else { return Proof::No };
        if len > self.len - at - 9 || len > RECORD_MAX {
            return Proof::No;
        }
        match opcode {
            op::DATA_END => {
                // Four bytes of CRC, then the footer.
                let next = self.read_at(at + 13, 9).ok();
                if len == 4 && next.as_deref().and_then(record_head) == Some((op::FOOTER, 20)) {
                    Proof::Yes
                } else {
                    Proof::No
                }
            }
            op::METADATA => {
                let Ok(body) = self.read_at(at + 9, len) else { return Proof::No };
                if parse_metadata(&body).is_some() { Proof::Yes } else { Proof::No }
            }
            op::CHUNK => {
                // Cheap checks first: the chunk header must fit the record exactly.
                let Ok(start) = self.read_at(at + 9, 48.min(len)) else { return Proof::No };
                if chunk_header_fits(&start, len).is_none() {
                    return Proof::No;
                }
                let Ok(body) = self.read_at(at + 9, len) else { return Proof::No };
                match open_chunk(&body) {
                    Ok(records) => {
                        // Channels defined in the chunk count for it, as in a normal read.
                        if walk_records(&records, |_, _| Ok(())).is_ok() { Proof::Yes } else { Proof::No }
                    }
                    Err(ChunkError::Crc(records)) => Proof::DamagedChunk(self.topics_in(&records)),
                    Err(ChunkError::Structure(_) | ChunkError::Content(_)) => Proof::No,
                }
            }
            _ => Proof::No,
        }
    }

    /// Topics named by the message-index records at `at` (the writer puts one per channel
    /// after each chunk): what a chunk that does not decompress held.
    fn indexed_topics(&mut self, mut at: u64) -> Vec<String> {
        let mut topics = BTreeSet::new();
        while let Ok(head) = self.read_at(at, 11) {
            let Some((op::MESSAGE_INDEX, len)) = record_head(&head) else { break };
            if len > self.len.saturating_sub(at + 9) || len > RECORD_MAX {
                break;
            }
            if let Some(c) = le_u16(&head, 9)
                .and_then(|id| self.channels.get(&id).or_else(|| self.summary_channels.get(&id)))
            {
                topics.insert(c.topic.to_string());
            }
            at += 9 + len;
        }
        topics.into_iter().collect()
    }

    /// Topics of the messages in (untrusted) decompressed chunk records, as far as they parse.
    fn topics_in(&self, records: &[u8]) -> Vec<String> {
        let mut topics = BTreeSet::new();
        let _ = walk_records(records, |opcode, body| {
            if opcode == op::MESSAGE
                && let Some(id) = le_u16(body, 0)
                && let Some(c) = self.channels.get(&id)
            {
                topics.insert(c.topic.to_string());
            }
            if opcode == op::CHANNEL
                && let Some((_, topic, _)) = parse_channel(body)
            {
                topics.insert(topic);
            }
            Ok(())
        });
        topics.into_iter().collect()
    }

    fn record(&mut self, at: u64, opcode: u8, body: &[u8]) -> Result<(), Bad> {
        match opcode {
            op::HEADER => {
                let mut c = Cursor::new(body);
                c.string()
                    .and_then(|_| c.string())
                    .filter(|_| c.rest().is_empty())
                    .map(|_| ())
                    .ok_or_else(|| Bad::Structure("the header record is damaged".into()))
            }
            op::CHUNK => {
                let records = match open_chunk(body) {
                    Ok(r) => r,
                    Err(ChunkError::Crc(records)) => {
                        let topics = self.topics_in(&records);
                        return Err(Bad::Content(
                            "chunk CRC mismatch: its messages are not read".into(),
                            topics,
                        ));
                    }
                    Err(ChunkError::Structure(what)) => return Err(Bad::Structure(what)),
                    Err(ChunkError::Content(what)) => return Err(Bad::Content(what, Vec::new())),
                };
                // The chunk's CRC checked: a record inside that does not parse is a writer
                // fault, reported like damage.
                let mut out = Vec::new();
                let mut channels = self.channels.clone();
                let fallback = &self.summary_channels;
                let walked = walk_records(&records, |opcode, body| {
                    Self::inner(&mut channels, fallback, &mut out, at, opcode, body).map_err(|e| match e {
                        Bad::Structure(w) | Bad::Content(w, _) => w,
                    })
                });
                if let Err(what) = walked {
                    return Err(Bad::Content(
                        format!("a record inside the chunk does not read: {what}"),
                        Vec::new(),
                    ));
                }
                self.channels = channels;
                // Messages on undefined channels: one report for the chunk.
                let mut lost: BTreeSet<String> = BTreeSet::new();
                let mut count = 0usize;
                out.retain(|i| match i {
                    Item::Damage(d) => {
                        lost.extend(d.channels.iter().cloned());
                        count += 1;
                        false
                    }
                    _ => true,
                });
                if count > 0 {
                    out.push(Item::Damage(Damage {
                        offset: at,
                        end: at + 9 + body.len() as u64,
                        channels: lost.into_iter().collect(),
                        what: format!(
                            "{count} messages on channels that are not defined (their definition was lost with earlier damage)"
                        ),
                        cut_short: false,
                    }));
                }
                self.queue(out);
                Ok(())
            }
            op::METADATA => {
                let (name, entries) = parse_metadata(body)
                    .ok_or_else(|| Bad::Structure("a metadata record is damaged".into()))?;
                self.pending.push_back(Item::Metadata(at, name, entries));
                Ok(())
            }
            _ => {
                let mut out = Vec::new();
                let mut channels = self.channels.clone();
                Self::inner(&mut channels, &self.summary_channels, &mut out, at, opcode, body)?;
                self.channels = channels;
                self.queue(out);
                Ok(())
            }
        }
    }

    /// A record that may sit inside a chunk (or outside one): channel, schema, message, index.
    fn inner(
        channels: &mut BTreeMap<u16, Channel>,
        fallback: &BTreeMap<u16, Channel>,
        out: &mut Vec<Item>,
        at: u64,
        opcode: u8,
        body: &[u8],
    ) -> Result<(), Bad> {
        match opcode {
            op::CHANNEL => {
                let (id, topic, encoding) = parse_channel(body)
                    .ok_or_else(|| Bad::Structure("a channel record is damaged".into()))?;
                if !channels.contains_key(&id) && channels.len() >= CHANNELS_MAX {
                    return Err(Bad::Structure(format!("more than {CHANNELS_MAX} channels")));
                }
                channels.insert(id, Channel { topic: topic.into(), encoding: encoding.into() });
                Ok(())
            }
            op::MESSAGE => {
                let mut c = Cursor::new(body);
                let (Some(id), Some(_seq), Some(log_time), Some(publish_time)) =
                    (c.u16(), c.u32(), c.u64(), c.u64())
                else {
                    return Err(Bad::Structure("a message record is damaged".into()));
                };
                let Some(ch) = channels.get(&id).or_else(|| fallback.get(&id)) else {
                    // Its channel was defined in a part of the file that did not read.
                    out.push(Item::Damage(Damage {
                        offset: at,
                        end: at + 1,
                        channels: vec![format!("channel {id}")],
                        what: "a message on a channel that is not defined (lost with earlier damage?)".into(),
                        cut_short: false,
                    }));
                    return Ok(());
                };
                out.push(Item::Message(Message {
                    topic: ch.topic.clone(),
                    encoding: ch.encoding.clone(),
                    log_time,
                    publish_time,
                    offset: at,
                    data: c.rest().to_vec(),
                }));
                Ok(())
            }
            op::SCHEMA | op::MESSAGE_INDEX => Ok(()),
            // Chunk indexes, attachments, statistics and the like belong to the summary or are
            // not written by our writer: anything else in the data section is damage.
            other => Err(Bad::Structure(format!("unexpected record 0x{other:02x} in the data section"))),
        }
    }
}

enum Proof {
    Yes,
    No,
    DamagedChunk(Vec<String>),
}

impl<R: Read + Seek> Iterator for LogWalker<R> {
    type Item = Item;

    fn next(&mut self) -> Option<Item> {
        loop {
            if let Some(item) = self.pending.pop_front() {
                return Some(item);
            }
            if self.done {
                return None;
            }
            if !self.step() {
                self.done = true;
            }
        }
    }
}
