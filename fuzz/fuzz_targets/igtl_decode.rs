//! Fuzz target `igtl_decode`: `contactus_igtl::decode_message` on arbitrary bytes with the
//! default `Limits`.
//!
//! Checks: it never panics; the bytes it says it used lie within the input and cover the
//! 58-byte header plus `BODY_SIZE`; a returned frame has `rows, cols >= 1`,
//! `rows * cols == pixels.len()` and the header version 1 or 2 (the extended header present
//! exactly for version 2); its metadata parses or errs without panicking; and re-encoding the
//! frame with the crate's encoder (version 1, CRC computed) decodes to the same rows, columns
//! and pixel bits (an oracle that ties the decoder to the encoder).
#![no_main]

use contactus_igtl::{
    CrcMode, Endianness, ImageMessageSpec, Limits, Pixels, Timestamp, decode_message, encode_image,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = Limits::default();
    let Ok((frame, used)) = decode_message(data, &limits) else { return };

    assert!(used <= data.len(), "used {used} of {} bytes", data.len());
    let body = u64::try_from(used - 58).unwrap();
    assert!(body <= limits.max_body);
    assert!(frame.rows >= 1 && frame.cols >= 1);
    assert_eq!(frame.rows.checked_mul(frame.cols), Some(frame.pixels.len()), "rows * cols != pixels");
    assert!(frame.header_version == 1 || frame.header_version == 2);
    assert_eq!(frame.extended.is_some(), frame.header_version == 2);
    let _ = frame.metadata();

    // The encoder takes back what the decoder accepted, and the decoder reads it the same.
    let spec = ImageMessageSpec {
        header_version: 1,
        device_name: "Fuzz",
        timestamp: Timestamp::ZERO,
        message_id: 0,
        metadata: &[],
        crc: CrcMode::Compute,
        image: frame.image,
    };
    let bytes = encode_image(&spec, &frame.pixels).expect("a decoded frame re-encodes");
    let (again, again_used) = decode_message(&bytes, &limits).expect("a re-encoded frame decodes");
    assert_eq!(again_used, bytes.len());
    assert_eq!((again.rows, again.cols), (frame.rows, frame.cols));
    // Bitwise (NaN pixels compare unequal as floats).
    assert_eq!(again.pixels.to_bytes(Endianness::Little), frame.pixels.to_bytes(Endianness::Little));
    assert_eq!(
        core::mem::discriminant(&again.pixels),
        core::mem::discriminant(&frame.pixels),
        "scalar type changed"
    );
    let _: &Pixels = &again.pixels;
});
