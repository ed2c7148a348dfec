//! Fuzz target `igtl_stream`: `contactus_igtl::stream::MessageReader` over an in-memory
//! stream (`std::io::Cursor`) of arbitrary bytes, reading until the stream closes or framing
//! is lost, with the default `Limits`.
//!
//! Checks: it never panics or hangs (each read consumes at least a header or ends the loop,
//! and an iteration cap backs that up); `bytes_read` never passes the input length and grows
//! by exactly `58 + BODY_SIZE` for every whole message (frame or rejected body); `Closed`
//! comes only at the end of the input; only `Rejected` says the stream can continue; every
//! frame has `rows * cols == pixels.len()` and is the frame `decode_message` reads from the
//! same bytes (the stream and slice decoders agree).
#![no_main]

use contactus_igtl::stream::{MessageReader, ReadError};
use contactus_igtl::{Endianness, Limits, decode_message};
use libfuzzer_sys::fuzz_target;
use std::io::Cursor;

fuzz_target!(|data: &[u8]| {
    let limits = Limits::default();
    let mut reader = MessageReader::new(Cursor::new(data), limits);
    // Every iteration that continues consumes at least the 58-byte header.
    let cap = data.len() / 58 + 2;
    for _ in 0..cap {
        let before = usize::try_from(reader.bytes_read()).unwrap();
        let result = reader.read_frame();
        let after = usize::try_from(reader.bytes_read()).unwrap();
        assert!(after <= data.len() && after >= before);
        match result {
            Ok((header, frame)) => {
                assert_eq!(after - before, 58 + usize::try_from(header.body_size).unwrap());
                assert!(frame.rows >= 1 && frame.cols >= 1);
                assert_eq!(frame.rows.checked_mul(frame.cols), Some(frame.pixels.len()));
                let (same, used) =
                    decode_message(&data[before..], &limits).expect("the slice decoder accepts it too");
                assert_eq!(used, after - before);
                assert_eq!((same.rows, same.cols), (frame.rows, frame.cols));
                assert_eq!(
                    same.pixels.to_bytes(Endianness::Little),
                    frame.pixels.to_bytes(Endianness::Little)
                );
            }
            Err(e) => {
                assert_eq!(e.can_continue(), matches!(e, ReadError::Rejected(_)));
                match e {
                    ReadError::Rejected(reason) => {
                        assert!(!reason.loses_framing(), "{reason:?} rejected but framing kept");
                        assert!(after - before >= 58);
                        // The slice decoder rejects the same message for the same reason.
                        let slice = decode_message(&data[before..after], &limits);
                        assert_eq!(slice.err(), Some(reason));
                    }
                    ReadError::Closed => {
                        assert_eq!(after, data.len(), "closed before the end of the input");
                        assert_eq!(before, after);
                        return;
                    }
                    ReadError::Framing(_) => return,
                    other => panic!("an in-memory reader cannot report {other:?}"),
                }
            }
        }
    }
    panic!("more than {cap} messages from {} bytes", data.len());
});
