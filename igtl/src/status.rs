//! The OpenIGTLink `STATUS` message the client sends on connect, in header version 2.
//!
//! PLUS (and servers built on the OpenIGTLink library's client bookkeeping) answer a client in
//! the header version the client last spoke: until a client has sent a version-2 message they
//! send version-1 headers and no metadata. 3D Slicer sends a version-2 `STATUS` on connect for
//! that reason; so does [`crate::IgtlClient`] (`ClientConfig::hello`, on by default). A server
//! that only speaks version 1 reads the header's body size and can skip the message.
//!
//! Wire layout (all big-endian):
//!
//! ```text
//! header (58)      version 2, "STATUS", device name, timestamp, body size, CRC-64 of the body
//! extended (12)    extended header size 12, metadata header size 2, metadata size 0, message id
//! content          code u16 (1 = OK), subcode i64, error name char[20], message, NUL
//! metadata (2)     entry count 0
//! ```

use crate::crc::crc64;
use crate::header::{EXTENDED_HEADER_SIZE, ExtendedHeader, HEADER_VERSION_2, Header, Timestamp, name_field};

/// `STATUS` code "OK".
pub const STATUS_OK: u16 = 1;

/// A version-2 `STATUS` message: `code`, `subcode`, `error_name` (at most 20 bytes, cut
/// otherwise), `message` (NUL-terminated on the wire), from `device` (at most 20 bytes, cut
/// otherwise), stamped `timestamp`.
#[must_use]
pub fn encode_status(
    device: &str,
    timestamp: Timestamp,
    message_id: u32,
    code: u16,
    subcode: i64,
    error_name: &str,
    message: &str,
) -> Vec<u8> {
    let cut = |s: &str, n: usize| -> String {
        let mut end = s.len().min(n);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        s.get(..end).unwrap_or("").to_string()
    };
    let mut content = Vec::with_capacity(2 + 8 + 20 + message.len() + 1);
    content.extend_from_slice(&code.to_be_bytes());
    content.extend_from_slice(&subcode.to_be_bytes());
    let name: [u8; 20] = name_field(&cut(error_name, 20)).unwrap_or([0; 20]);
    content.extend_from_slice(&name);
    content.extend_from_slice(message.as_bytes());
    content.push(0);
    let metadata = 0u16.to_be_bytes();
    let ext = ExtendedHeader {
        extended_header_size: EXTENDED_HEADER_SIZE as u16,
        metadata_header_size: metadata.len() as u16,
        metadata_size: 0,
        message_id,
    };
    let mut body = Vec::with_capacity(EXTENDED_HEADER_SIZE + content.len() + metadata.len());
    body.extend_from_slice(&ext.to_bytes());
    body.extend_from_slice(&content);
    body.extend_from_slice(&metadata);
    let header = Header {
        version: HEADER_VERSION_2,
        type_name: name_field("STATUS").unwrap_or([0; 12]),
        device_name: name_field(&cut(device, 20)).unwrap_or([0; 20]),
        timestamp,
        body_size: body.len() as u64,
        crc: crc64(&body),
    };
    let mut out = header.to_bytes().to_vec();
    out.extend_from_slice(&body);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::header::{Limits, split_body};

    #[test]
    fn the_status_message_parses_back_as_a_version_2_message_with_a_valid_crc() {
        let bytes = encode_status("contactus", Timestamp::default(), 7, STATUS_OK, 0, "", "hello");
        let head: &[u8; 58] = bytes.get(..58).and_then(|b| b.try_into().ok()).unwrap();
        let h = Header::parse(head, &Limits::default()).unwrap();
        assert_eq!((h.version, h.type_str(), h.device_name().as_str()), (2, "STATUS", "contactus"));
        assert_eq!(h.body_size as usize, bytes.len() - 58);
        let body = split_body(&h, &bytes[58..]).unwrap();
        let ext = body.extended.unwrap();
        assert_eq!(
            (ext.extended_header_size, ext.metadata_header_size, ext.metadata_size, ext.message_id),
            (12, 2, 0, 7)
        );
        assert_eq!(&body.content[..2], &[0, 1]);
        assert_eq!(&body.content[30..], b"hello\0");
        assert_eq!(body.metadata, &[0, 0]);
    }
}
