//! The byte level of a run log's walk: record headers, the fields inside a record (every
//! length checked against the bytes left), and a chunk's decompression and CRC.
//!
//! Nothing here believes a length: a string, a map or a chunk's records are taken only when
//! they fit the bytes of the record that holds them, a chunk's uncompressed size only up to
//! [`RECORD_MAX`], and a chunk's records only once their CRC matches ([`open_chunk`]).

use std::collections::BTreeMap;

use super::RECORD_MAX;

/// CRC-32/ISO-HDLC, MCAP's checksum of chunks, the data section and the summary.
pub(super) static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Record opcodes (MCAP spec, "Records").
pub(super) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const METADATA: u8 = 0x0C;
    pub const DATA_END: u8 = 0x0F;
}

/// Opcode and length of a record header (9 bytes).
pub(super) fn record_head(b: &[u8]) -> Option<(u8, u64)> {
    Some((*b.first()?, le_u64(b, 1)?))
}

pub(super) fn le_u16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at.checked_add(2)?)?.try_into().ok()?))
}

pub(super) fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at.checked_add(4)?)?.try_into().ok()?))
}

pub(super) fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at.checked_add(8)?)?.try_into().ok()?))
}

/// Reads the fields of a record's bytes; every length is checked against what is left.
pub(super) struct Cursor<'a> {
    b: &'a [u8],
}

impl<'a> Cursor<'a> {
    pub(super) fn new(b: &'a [u8]) -> Self {
        Self { b }
    }
    pub(super) fn take(&mut self, n: u64) -> Option<&'a [u8]> {
        let n = usize::try_from(n).ok()?;
        if n > self.b.len() {
            return None;
        }
        let (head, rest) = self.b.split_at(n);
        self.b = rest;
        Some(head)
    }
    pub(super) fn u16(&mut self) -> Option<u16> {
        le_u16(self.take(2)?, 0)
    }
    pub(super) fn u32(&mut self) -> Option<u32> {
        le_u32(self.take(4)?, 0)
    }
    pub(super) fn u64(&mut self) -> Option<u64> {
        le_u64(self.take(8)?, 0)
    }
    pub(super) fn string(&mut self) -> Option<String> {
        let n = self.u32()?;
        String::from_utf8(self.take(u64::from(n))?.to_vec()).ok()
    }
    pub(super) fn map(&mut self) -> Option<BTreeMap<String, String>> {
        let n = self.u32()?;
        let mut inner = Cursor::new(self.take(u64::from(n))?);
        let mut m = BTreeMap::new();
        while !inner.b.is_empty() {
            let k = inner.string()?;
            let v = inner.string()?;
            m.insert(k, v);
        }
        Some(m)
    }
    pub(super) fn rest(&self) -> &'a [u8] {
        self.b
    }
}

pub(super) fn parse_metadata(body: &[u8]) -> Option<(String, BTreeMap<String, String>)> {
    let mut c = Cursor::new(body);
    let name = c.string()?;
    let entries = c.map()?;
    c.rest().is_empty().then_some((name, entries))
}

pub(super) fn parse_channel(body: &[u8]) -> Option<(u16, String, String)> {
    let mut c = Cursor::new(body);
    let id = c.u16()?;
    let _schema = c.u16()?;
    let topic = c.string()?;
    let encoding = c.string()?;
    let _md = c.map()?;
    c.rest().is_empty().then_some((id, topic, encoding))
}

pub(super) enum ChunkError {
    /// Decompressed, and the CRC does not match (the untrusted records).
    Crc(Vec<u8>),
    /// The chunk's fields do not fit its record: its length is not believed.
    Structure(String),
    /// The fields fit, but the compressed data or the sizes are damaged.
    Content(String),
}

/// Checks that a chunk's header fields fit its record length `len` (from the first 40 or so
/// bytes of the body); the compression name's length.
pub(super) fn chunk_header_fits(start: &[u8], len: u64) -> Option<()> {
    let clen = u64::from(le_u32(start, 28)?);
    if clen > 8 {
        return None;
    }
    let records_at = usize::try_from(32 + clen).ok()?;
    let records_len = le_u64(start, records_at)?;
    (32 + clen + 8).checked_add(records_len).filter(|&n| n == len).map(|_| ())
}

/// The decompressed records of a chunk, once its CRC matches.
pub(super) fn open_chunk(body: &[u8]) -> Result<Vec<u8>, ChunkError> {
    let bad = |w: &str| ChunkError::Structure(format!("chunk: {w}"));
    let damaged = |w: &str| ChunkError::Content(format!("chunk: {w}"));
    let mut c = Cursor::new(body);
    let (Some(_start), Some(_end), Some(size), Some(crc)) = (c.u64(), c.u64(), c.u64(), c.u32()) else {
        return Err(bad("header cut short"));
    };
    let compression = c.string().ok_or_else(|| bad("compression name damaged"))?;
    let n = c.u64().ok_or_else(|| bad("records length damaged"))?;
    let data = c.take(n).ok_or_else(|| bad("records length beyond the record"))?;
    if !c.rest().is_empty() {
        return Err(bad("bytes after the records"));
    }
    if size > RECORD_MAX {
        return Err(damaged(&format!("uncompressed size {size} is more than the {RECORD_MAX} allowed")));
    }
    let size = usize::try_from(size).map_err(|_| damaged("uncompressed size"))?;
    let records = match compression.as_str() {
        "" => data.to_vec(),
        // At most `size` bytes out: a lying size fails instead of allocating.
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| damaged(&format!("zstd: {e}")))?,
        other => return Err(damaged(&format!("compression {other:?} is not read"))),
    };
    if records.len() != size {
        return Err(damaged(&format!("{} bytes decompressed, the header says {size}", records.len())));
    }
    if crc == 0 {
        return Err(damaged("no CRC (the writer always writes one)"));
    }
    if CRC32.checksum(&records) != crc {
        return Err(ChunkError::Crc(records));
    }
    Ok(records)
}

/// Calls `f(opcode, body)` for each record of decompressed chunk bytes; stops at the first
/// record that does not fit or that `f` refuses.
pub(super) fn walk_records(
    records: &[u8],
    mut f: impl FnMut(u8, &[u8]) -> Result<(), String>,
) -> Result<(), String> {
    let mut c = Cursor::new(records);
    while !c.rest().is_empty() {
        let (Some(opcode), Some(len)) = (c.take(1).and_then(|b| b.first().copied()), c.u64()) else {
            return Err("a record header is cut short".into());
        };
        let body =
            c.take(len).ok_or_else(|| format!("record 0x{opcode:02x} of {len} bytes runs past the chunk"))?;
        f(opcode, body)?;
    }
    Ok(())
}
