//! The 58-byte OpenIGTLink header, the version-2 extended header and metadata, and the
//! body split: `[extended header (12)] content [metadata header, metadata]`.
//!
//! All numbers are big-endian. Header layout (byte offsets):
//!
//! ```text
//!  0  u16      VERSION    1 = OpenIGTLink 1/2 header, 2 = OpenIGTLink 3 (extended header)
//!  2  char[12] TYPE       "IMAGE", NUL-padded
//! 14  char[20] DEVICE     NUL-padded (20 bytes without NUL allowed)
//! 34  u32      seconds    Unix time, high half of the 64-bit TIMESTAMP
//! 38  u32      fraction   of a second in units of 2^-32, low half
//! 42  u64      BODY_SIZE  bytes after the header
//! 50  u64      CRC        CRC-64/ECMA-182 of the body; 0 = not computed
//! ```

use crate::crc::crc64;
use crate::error::Error;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Size of the fixed header.
pub const HEADER_SIZE: usize = 58;
/// Size of the version-2 extended header at the start of the body.
pub const EXTENDED_HEADER_SIZE: usize = 12;
/// Header version of OpenIGTLink protocol versions 1 and 2.
pub const HEADER_VERSION_1: u16 = 1;
/// Header version of OpenIGTLink protocol version 3 (extended header and metadata).
pub const HEADER_VERSION_2: u16 = 2;
/// Length of the `TYPE` field.
pub const TYPE_LEN: usize = 12;
/// Length of the `DEVICE_NAME` field.
pub const DEVICE_NAME_LEN: usize = 20;

/// Bounds applied to untrusted input before anything is allocated or read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest accepted `BODY_SIZE` in bytes. A header announcing more is rejected with
    /// [`Error::BodyTooLarge`] before its body is allocated or read.
    pub max_body: u64,
}

impl Limits {
    /// The default `max_body`: a 1024 x 1024 float32 frame (4 MiB of pixels) plus the 72-byte
    /// image header, the 12-byte extended header and 64 KiB for metadata: 4 259 924 bytes.
    pub const DEFAULT_MAX_BODY: u64 = 1024 * 1024 * 4 + 72 + 12 + 64 * 1024;
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_body: Self::DEFAULT_MAX_BODY }
    }
}

/// The 64-bit OpenIGTLink timestamp: Unix seconds and a binary fraction of a second.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Timestamp {
    /// Whole seconds since 1970-01-01T00:00:00Z (high 32 bits on the wire).
    pub seconds: u32,
    /// Fraction of a second in units of 2^-32 s (low 32 bits on the wire).
    pub fraction: u32,
}

impl Timestamp {
    /// The "no timestamp" value many senders put.
    pub const ZERO: Timestamp = Timestamp { seconds: 0, fraction: 0 };

    /// From the wire's 64-bit value.
    #[must_use]
    pub fn from_u64(raw: u64) -> Self {
        Self { seconds: (raw >> 32) as u32, fraction: raw as u32 }
    }

    /// The wire's 64-bit value.
    #[must_use]
    pub fn to_u64(self) -> u64 {
        (u64::from(self.seconds) << 32) | u64::from(self.fraction)
    }

    /// True when the sender put 0 (no timestamp).
    #[must_use]
    pub fn is_zero(self) -> bool {
        self.to_u64() == 0
    }

    /// Seconds since the Unix epoch, `seconds + fraction / 2^32`.
    #[must_use]
    pub fn as_secs_f64(self) -> f64 {
        f64::from(self.seconds) + f64::from(self.fraction) / 4_294_967_296.0
    }

    /// As a `SystemTime` (fraction rounded down to whole nanoseconds).
    #[must_use]
    pub fn to_system_time(self) -> SystemTime {
        let nanos = (u64::from(self.fraction) * 1_000_000_000) >> 32;
        UNIX_EPOCH + Duration::new(u64::from(self.seconds), nanos as u32)
    }

    /// From a `SystemTime`; times before 1970 or after 2106 saturate.
    #[must_use]
    pub fn from_system_time(t: SystemTime) -> Self {
        let d = t.duration_since(UNIX_EPOCH).unwrap_or(Duration::ZERO);
        let seconds = u32::try_from(d.as_secs()).unwrap_or(u32::MAX);
        let fraction = ((u64::from(d.subsec_nanos()) << 32) / 1_000_000_000) as u32;
        Self { seconds, fraction }
    }
}

/// A parsed 58-byte header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// [`HEADER_VERSION_1`] or [`HEADER_VERSION_2`].
    pub version: u16,
    /// `TYPE`, NUL-padded printable ASCII (validated by [`Header::parse`]).
    pub type_name: [u8; TYPE_LEN],
    /// `DEVICE_NAME`, NUL-padded; see [`Header::device_name`].
    pub device_name: [u8; DEVICE_NAME_LEN],
    /// `TIMESTAMP`.
    pub timestamp: Timestamp,
    /// `BODY_SIZE`: bytes following the header.
    pub body_size: u64,
    /// `CRC`: CRC-64 of the body, 0 when the sender did not compute it.
    pub crc: u64,
}

pub(crate) fn be_u16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_be_bytes(b.get(at..at + 2)?.try_into().ok()?))
}
pub(crate) fn be_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_be_bytes(b.get(at..at + 4)?.try_into().ok()?))
}
pub(crate) fn be_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_be_bytes(b.get(at..at + 8)?.try_into().ok()?))
}
pub(crate) fn array<const N: usize>(b: &[u8], at: usize) -> Option<[u8; N]> {
    b.get(at..at + N)?.try_into().ok()
}

/// Text of a NUL-padded name field up to its first NUL.
fn field_text(field: &[u8]) -> &[u8] {
    let end = field.iter().position(|&c| c == 0).unwrap_or(field.len());
    field.get(..end).unwrap_or(field)
}

/// Encodes `text` into a NUL-padded field of `N` bytes; `None` if it does not fit or holds NUL.
#[must_use]
pub fn name_field<const N: usize>(text: &str) -> Option<[u8; N]> {
    let src = text.as_bytes();
    if src.len() > N || src.contains(&0) {
        return None;
    }
    let mut out = [0u8; N];
    out.get_mut(..src.len())?.copy_from_slice(src);
    Some(out)
}

impl Header {
    /// Parses and checks a header: version, type name and `BODY_SIZE` against `limits`.
    /// Nothing else is trusted yet (the CRC is checked with the body).
    ///
    /// # Errors
    /// [`Error::UnsupportedHeaderVersion`], [`Error::BadTypeName`], [`Error::BodyTooLarge`];
    /// all three mean the stream has lost its framing ([`Error::loses_framing`]).
    pub fn parse(bytes: &[u8; HEADER_SIZE], limits: &Limits) -> Result<Self, Error> {
        let b: &[u8] = bytes;
        let version = be_u16(b, 0).ok_or(Error::Truncated)?;
        if version != HEADER_VERSION_1 && version != HEADER_VERSION_2 {
            return Err(Error::UnsupportedHeaderVersion);
        }
        let type_name: [u8; TYPE_LEN] = array(b, 2).ok_or(Error::Truncated)?;
        let text = field_text(&type_name);
        let padding_is_nul = type_name.get(text.len()..).is_some_and(|rest| rest.iter().all(|&c| c == 0));
        if text.is_empty() || !text.iter().all(|c| c.is_ascii_graphic()) || !padding_is_nul {
            return Err(Error::BadTypeName);
        }
        let device_name = array(b, 14).ok_or(Error::Truncated)?;
        let timestamp = Timestamp::from_u64(be_u64(b, 34).ok_or(Error::Truncated)?);
        let body_size = be_u64(b, 42).ok_or(Error::Truncated)?;
        let crc = be_u64(b, 50).ok_or(Error::Truncated)?;
        if body_size > limits.max_body {
            return Err(Error::BodyTooLarge);
        }
        Ok(Self { version, type_name, device_name, timestamp, body_size, crc })
    }

    /// The 58 wire bytes of this header.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; HEADER_SIZE] {
        let mut out = [0u8; HEADER_SIZE];
        let parts: [&[u8]; 6] = [
            &self.version.to_be_bytes(),
            &self.type_name,
            &self.device_name,
            &self.timestamp.to_u64().to_be_bytes(),
            &self.body_size.to_be_bytes(),
            &self.crc.to_be_bytes(),
        ];
        let mut at = 0;
        for part in parts {
            if let Some(dst) = out.get_mut(at..at + part.len()) {
                dst.copy_from_slice(part);
            }
            at += part.len();
        }
        out
    }

    /// `TYPE` up to its NUL (always ASCII after [`Header::parse`]).
    #[must_use]
    pub fn type_str(&self) -> &str {
        core::str::from_utf8(field_text(&self.type_name)).unwrap_or("")
    }

    /// `DEVICE_NAME` up to its first NUL, as UTF-8 (invalid bytes replaced).
    #[must_use]
    pub fn device_name(&self) -> String {
        String::from_utf8_lossy(field_text(&self.device_name)).into_owned()
    }
}

/// The version-2 extended header (first 12 bytes of the body).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExtendedHeader {
    /// Size of the extended header itself; content starts at this offset of the body (12).
    pub extended_header_size: u16,
    /// Size of the metadata header: 2-byte index count + 8 bytes per entry.
    pub metadata_header_size: u16,
    /// Size of the metadata keys and values after the metadata header.
    pub metadata_size: u32,
    /// Message id chosen by the sender.
    pub message_id: u32,
}

impl ExtendedHeader {
    /// The 12 wire bytes.
    #[must_use]
    pub fn to_bytes(&self) -> [u8; EXTENDED_HEADER_SIZE] {
        let mut out = [0u8; EXTENDED_HEADER_SIZE];
        let (a, rest) = out.split_at_mut(2);
        a.copy_from_slice(&self.extended_header_size.to_be_bytes());
        let (b, rest) = rest.split_at_mut(2);
        b.copy_from_slice(&self.metadata_header_size.to_be_bytes());
        let (c, d) = rest.split_at_mut(4);
        c.copy_from_slice(&self.metadata_size.to_be_bytes());
        d.copy_from_slice(&self.message_id.to_be_bytes());
        out
    }
}

/// A body split into its parts (CRC already checked).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Body<'a> {
    /// Present for header version 2.
    pub extended: Option<ExtendedHeader>,
    /// The message content (for `IMAGE`: the 72-byte image header and the pixels).
    pub content: &'a [u8],
    /// Metadata header followed by metadata (empty for version 1).
    pub metadata: &'a [u8],
}

/// Checks the CRC and splits `body` (exactly `header.body_size` bytes) into extended header,
/// content and metadata.
///
/// # Errors
/// [`Error::Truncated`] / [`Error::BodySizeMismatch`] if `body` is shorter / longer than
/// `BODY_SIZE`; [`Error::BadCrc`]; for version 2, [`Error::BadExtendedHeader`] and
/// [`Error::BadMetadataSize`].
pub fn split_body<'a>(header: &Header, body: &'a [u8]) -> Result<Body<'a>, Error> {
    let len = body.len() as u64;
    if len < header.body_size {
        return Err(Error::Truncated);
    }
    if len > header.body_size {
        return Err(Error::BodySizeMismatch);
    }
    if header.crc != 0 && crc64(body) != header.crc {
        return Err(Error::BadCrc);
    }
    if header.version != HEADER_VERSION_2 {
        return Ok(Body { extended: None, content: body, metadata: &[] });
    }
    let ext = ExtendedHeader {
        extended_header_size: be_u16(body, 0).ok_or(Error::BadExtendedHeader)?,
        metadata_header_size: be_u16(body, 2).ok_or(Error::BadExtendedHeader)?,
        metadata_size: be_u32(body, 4).ok_or(Error::BadExtendedHeader)?,
        message_id: be_u32(body, 8).ok_or(Error::BadExtendedHeader)?,
    };
    let start = usize::from(ext.extended_header_size);
    if start < EXTENDED_HEADER_SIZE || start > body.len() {
        return Err(Error::BadExtendedHeader);
    }
    let after_ext = body.get(start..).ok_or(Error::BadExtendedHeader)?;
    let meta_len = u64::from(ext.metadata_header_size) + u64::from(ext.metadata_size);
    let meta_len = usize::try_from(meta_len).map_err(|_| Error::BadMetadataSize)?;
    let content_len = after_ext.len().checked_sub(meta_len).ok_or(Error::BadMetadataSize)?;
    let (content, metadata) = after_ext.split_at(content_len);
    Ok(Body { extended: Some(ext), content, metadata })
}

/// Parses a version-2 metadata block (metadata header of `metadata_header_size` bytes, then
/// keys and values) into `(key, value)` pairs. Values in ASCII (IANA 3) or UTF-8 (IANA 106)
/// are decoded; any other encoding is decoded as lossy UTF-8.
///
/// # Errors
/// [`Error::BadMetadata`] if the index count or entry sizes overrun the block.
pub fn parse_metadata(block: &[u8], metadata_header_size: u16) -> Result<Vec<(String, String)>, Error> {
    if block.is_empty() {
        return Ok(Vec::new());
    }
    let mh = usize::from(metadata_header_size);
    let count = usize::from(be_u16(block, 0).ok_or(Error::BadMetadata)?);
    if 2 + count * 8 != mh || mh > block.len() {
        return Err(Error::BadMetadata);
    }
    let mut at = mh;
    let mut out = Vec::with_capacity(count);
    for entry in 0..count {
        let e = 2 + entry * 8;
        let key_size = usize::from(be_u16(block, e).ok_or(Error::BadMetadata)?);
        let value_size = be_u32(block, e + 4).ok_or(Error::BadMetadata)? as usize;
        let key = block.get(at..at.saturating_add(key_size)).ok_or(Error::BadMetadata)?;
        at += key_size;
        let value = block.get(at..at.saturating_add(value_size)).ok_or(Error::BadMetadata)?;
        at += value_size;
        out.push((String::from_utf8_lossy(key).into_owned(), String::from_utf8_lossy(value).into_owned()));
    }
    if at != block.len() {
        return Err(Error::BadMetadata);
    }
    Ok(out)
}

/// IANA character set number for US-ASCII, as used in metadata entries.
pub const IANA_ASCII: u16 = 3;
/// IANA character set number for UTF-8.
pub const IANA_UTF8: u16 = 106;

/// Encodes `(key, value)` pairs as a metadata block (metadata header + keys and values), the
/// way pyigtl does: value encoding ASCII (3) when the value is ASCII, UTF-8 (106) otherwise.
/// Returns the block and the metadata header size; `None` if a size overflows its field.
#[must_use]
pub fn encode_metadata(entries: &[(&str, &str)]) -> Option<(Vec<u8>, u16)> {
    let count = u16::try_from(entries.len()).ok()?;
    let header_size = u16::try_from(2 + entries.len() * 8).ok()?;
    let mut out = Vec::new();
    out.extend_from_slice(&count.to_be_bytes());
    for (key, value) in entries {
        out.extend_from_slice(&u16::try_from(key.len()).ok()?.to_be_bytes());
        let encoding = if value.is_ascii() { IANA_ASCII } else { IANA_UTF8 };
        out.extend_from_slice(&encoding.to_be_bytes());
        out.extend_from_slice(&u32::try_from(value.len()).ok()?.to_be_bytes());
    }
    for (key, value) in entries {
        out.extend_from_slice(key.as_bytes());
        out.extend_from_slice(value.as_bytes());
    }
    Some((out, header_size))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(version: u16, body_size: u64) -> Header {
        Header {
            version,
            type_name: name_field("IMAGE").unwrap(),
            device_name: name_field("Probe").unwrap(),
            timestamp: Timestamp { seconds: 1_700_000_000, fraction: 0x8000_0000 },
            body_size,
            crc: 0,
        }
    }

    #[test]
    fn header_round_trips_through_its_bytes() {
        let h = header(2, 1234);
        assert_eq!(Header::parse(&h.to_bytes(), &Limits::default()), Ok(h));
        assert_eq!(h.type_str(), "IMAGE");
        assert_eq!(h.device_name(), "Probe");
    }

    #[test]
    fn header_checks_version_type_and_body_bound_before_the_body() {
        let limits = Limits { max_body: 100 };
        let mut b = header(1, 100).to_bytes();
        assert!(Header::parse(&b, &limits).is_ok());
        b[43] = 0xFF; // body size far beyond the limit
        assert_eq!(Header::parse(&b, &limits), Err(Error::BodyTooLarge));
        for v in [0u16, 3, 0x4947] {
            let mut b = header(1, 0).to_bytes();
            b[..2].copy_from_slice(&v.to_be_bytes());
            assert_eq!(Header::parse(&b, &limits), Err(Error::UnsupportedHeaderVersion));
        }
        let mut b = header(1, 0).to_bytes();
        b[2] = 0; // empty type
        assert_eq!(Header::parse(&b, &limits), Err(Error::BadTypeName));
        let mut b = header(1, 0).to_bytes();
        b[9] = b'X'; // non-NUL after the terminator
        assert_eq!(Header::parse(&b, &limits), Err(Error::BadTypeName));
        let mut b = header(1, 0).to_bytes();
        b[3] = b' ';
        assert_eq!(Header::parse(&b, &limits), Err(Error::BadTypeName));
    }

    #[test]
    fn device_name_may_fill_all_twenty_bytes() {
        let mut h = header(1, 0);
        h.device_name = name_field("ABCDEFGHIJKLMNOPQRST").unwrap();
        assert_eq!(h.device_name(), "ABCDEFGHIJKLMNOPQRST");
        assert!(name_field::<20>("ABCDEFGHIJKLMNOPQRSTU").is_none());
    }

    #[test]
    fn timestamp_halves_are_seconds_and_binary_fraction() {
        let t = Timestamp::from_u64(0x6553_F100_8000_0000);
        assert_eq!(t, Timestamp { seconds: 1_700_000_000, fraction: 0x8000_0000 });
        assert_eq!(t.as_secs_f64(), 1_700_000_000.5);
        assert_eq!(t.to_system_time(), UNIX_EPOCH + Duration::from_millis(1_700_000_000_500));
        assert_eq!(Timestamp::from_system_time(t.to_system_time()), t);
        assert!(Timestamp::ZERO.is_zero());
    }

    #[test]
    fn version_2_body_splits_into_extended_header_content_and_metadata() {
        let (meta, mh) = encode_metadata(&[("Probe", "C5-2"), ("k", "v\u{e9}")]).unwrap();
        let ext = ExtendedHeader {
            extended_header_size: 12,
            metadata_header_size: mh,
            metadata_size: (meta.len() - usize::from(mh)) as u32,
            message_id: 7,
        };
        let mut body = ext.to_bytes().to_vec();
        body.extend_from_slice(b"content");
        body.extend_from_slice(&meta);
        let mut h = header(2, body.len() as u64);
        h.crc = crc64(&body);
        let split = split_body(&h, &body).unwrap();
        assert_eq!(split.extended, Some(ext));
        assert_eq!(split.content, b"content");
        let parsed = parse_metadata(split.metadata, mh).unwrap();
        assert_eq!(parsed, vec![("Probe".into(), "C5-2".into()), ("k".into(), "v\u{e9}".into())]);
        // A wrong CRC, a short ext size and oversized metadata are each named.
        h.crc ^= 1;
        assert_eq!(split_body(&h, &body), Err(Error::BadCrc));
        h.crc = 0;
        let mut bad = body.clone();
        bad[1] = 11;
        assert_eq!(split_body(&h, &bad), Err(Error::BadExtendedHeader));
        let mut bad = body.clone();
        bad[4..8].copy_from_slice(&u32::MAX.to_be_bytes());
        assert_eq!(split_body(&h, &bad), Err(Error::BadMetadataSize));
        assert_eq!(split_body(&h, &body[..body.len() - 1]), Err(Error::Truncated));
    }
}
