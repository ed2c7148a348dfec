//! Untrusted input: random mutations of valid messages never panic, only yield errors or
//! valid frames; single-bit body errors are always caught by the CRC; huge `BODY_SIZE`
//! values are refused before allocation.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

mod common;

use contactus_igtl::header::HEADER_SIZE;
use contactus_igtl::stream::{MessageReader, ReadError};
use contactus_igtl::{Error, Limits, decode_message};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::io::Cursor;

fn valid_messages() -> Vec<Vec<u8>> {
    let doc = common::sidecar();
    doc["vectors"].as_array().unwrap().iter().map(|v| common::fixture(v["file"].as_str().unwrap())).collect()
}

fn mutate(rng: &mut StdRng, msg: &[u8]) -> Vec<u8> {
    let mut m = msg.to_vec();
    for _ in 0..rng.random_range(1..4) {
        if m.is_empty() {
            break;
        }
        let at = rng.random_range(0..m.len());
        match rng.random_range(0..7) {
            0 => m[at] ^= 1 << rng.random_range(0..8),
            1 => m[at] = rng.random(),
            2 => m.truncate(at),
            3 => {
                let extra: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
                m.splice(at..at, extra);
            }
            4 => {
                // overwrite a header or image-header field with an extreme value
                let field =
                    [0usize, 42, 46, 50, 58, 60, 64, 66, 68, 70, 118, 124, 128].get(rng.random_range(0..13));
                let f = *field.unwrap();
                for (k, b) in m.iter_mut().skip(f).take(8).enumerate() {
                    *b = if rng.random_bool(0.5) { 0xFF } else { (k as u8).wrapping_mul(rng.random()) };
                }
            }
            5 => {
                // zero the CRC so that body corruption reaches the image decoder
                for b in m.iter_mut().skip(50).take(8) {
                    *b = 0;
                }
                if at >= HEADER_SIZE {
                    m[at] = rng.random();
                }
            }
            _ => m.truncate(at.min(HEADER_SIZE + 3)),
        }
    }
    m
}

#[test]
fn random_mutations_of_valid_messages_yield_errors_or_consistent_frames_never_panics() {
    let messages = valid_messages();
    let mut rng = StdRng::seed_from_u64(0x1617_2021);
    let limits = Limits { max_body: 1 << 16 };
    let (mut ok, mut errors) = (0, 0);
    for _ in 0..20_000 {
        let base = &messages[rng.random_range(0..messages.len())];
        let m = mutate(&mut rng, base);
        match decode_message(&m, &limits) {
            Ok((frame, used)) => {
                ok += 1;
                assert!(used <= m.len());
                assert_eq!(frame.pixels.len(), frame.rows * frame.cols);
                assert_eq!(
                    (frame.cols, frame.rows),
                    (usize::from(frame.image.size[0]), usize::from(frame.image.size[1]))
                );
            }
            Err(_) => errors += 1,
        }
    }
    // Both outcomes occur: the mutations are neither all harmless nor all fatal.
    assert!(ok > 100 && errors > 1000, "ok {ok}, errors {errors}");
}

#[test]
fn a_stream_of_mutated_messages_is_read_to_its_end_without_panicking() {
    let messages = valid_messages();
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..300 {
        let mut stream = Vec::new();
        for _ in 0..rng.random_range(1..8) {
            let base = &messages[rng.random_range(0..messages.len())];
            if rng.random_bool(0.3) {
                stream.extend(mutate(&mut rng, base));
            } else {
                stream.extend_from_slice(base);
            }
        }
        let mut reader = MessageReader::new(Cursor::new(stream), Limits { max_body: 1 << 16 });
        for _ in 0..100 {
            match reader.read_frame() {
                Ok(_) | Err(ReadError::Rejected(_)) => {}
                Err(ReadError::Closed | ReadError::Framing(_)) => break,
                Err(e) => panic!("unexpected {e:?}"),
            }
        }
    }
}

#[test]
fn every_single_bit_flip_in_a_crc_protected_body_is_rejected_as_bad_crc() {
    let msg = common::fixture("image_f32_le_v2_4x3.bin");
    for byte in HEADER_SIZE..msg.len() {
        for bit in 0..8 {
            let mut m = msg.clone();
            m[byte] ^= 1 << bit;
            assert_eq!(
                decode_message(&m, &Limits::default()).map(|_| ()),
                Err(Error::BadCrc),
                "byte {byte} bit {bit}"
            );
        }
    }
}

#[test]
fn a_huge_body_size_is_refused_before_any_allocation_or_read() {
    let mut msg = common::fixture("image_u8_v1_8x4.bin");
    msg[42..50].copy_from_slice(&u64::MAX.to_be_bytes());
    assert_eq!(decode_message(&msg, &Limits::default()).map(|_| ()), Err(Error::BodyTooLarge));
    let mut reader = MessageReader::new(Cursor::new(msg), Limits::default());
    assert!(matches!(reader.read_frame(), Err(ReadError::Framing(Error::BodyTooLarge))));
    assert_eq!(reader.bytes_read(), HEADER_SIZE as u64, "nothing read past the header");
    // Just over the default limit is refused; exactly at it is accepted by the header check.
    let limits = Limits::default();
    let mut msg = common::fixture("image_u8_v1_8x4.bin");
    msg[42..50].copy_from_slice(&(limits.max_body + 1).to_be_bytes());
    assert_eq!(decode_message(&msg, &limits).map(|_| ()), Err(Error::BodyTooLarge));
    msg[42..50].copy_from_slice(&limits.max_body.to_be_bytes());
    assert_eq!(decode_message(&msg, &limits).map(|_| ()), Err(Error::Truncated));
}

#[test]
fn default_limit_admits_a_1024_square_float32_frame() {
    use contactus_igtl::{CrcMode, Endianness, ImageHeader, ImageMessageSpec, Pixels, ScalarType, Timestamp};
    let spec = ImageMessageSpec {
        header_version: 2,
        device_name: "Big",
        timestamp: Timestamp::ZERO,
        message_id: 1,
        metadata: &[("k", "v")],
        crc: CrcMode::Zero,
        image: ImageHeader::frame_2d(1024, 1024, ScalarType::Float32, Endianness::Little, (0.1, 0.1)),
    };
    let bytes = contactus_igtl::encode_image(&spec, &Pixels::F32(vec![0.5; 1024 * 1024])).unwrap();
    let (frame, _) = decode_message(&bytes, &Limits::default()).unwrap();
    assert_eq!((frame.rows, frame.cols), (1024, 1024));
}
