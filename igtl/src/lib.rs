//! OpenIGTLink `IMAGE` codec and blocking client for B-mode probe frames.
//!
//! * [`header`], [`image`], [`crc`]: the pure codec (no I/O) — the 58-byte header (versions 1
//!   and 2), the version-2 extended header and metadata, the 72-byte image header, pixels as
//!   uint8 / uint16 / float32 in either endianness, and an encoder.
//! * [`stream`]: reads messages from any `std::io::Read`, bounding `BODY_SIZE` before it
//!   allocates, and tells a rejected message (stream still in sync) from lost framing.
//! * [`client`]: [`IgtlClient`], a TCP client on its own thread that reconnects with
//!   exponential back-off and hands on [`ReceivedFrame`]s with message and arrival times.
//!
//! The byte formats, with a worked message, are specified in `docs/openigtlink.md`.
//!
//! Decoding one message (the crate's encoder makes it here):
//!
//! ```
//! use contactus_igtl::*;
//! let spec = ImageMessageSpec {
//!     header_version: 1,
//!     device_name: "Probe",
//!     timestamp: Timestamp { seconds: 1_700_000_000, fraction: 0x8000_0000 },
//!     message_id: 0,
//!     metadata: &[],
//!     crc: CrcMode::Compute,
//!     image: ImageHeader::frame_2d(8, 4, ScalarType::Uint8, Endianness::Little, (0.3, 0.2)),
//! };
//! let bytes = encode_image(&spec, &Pixels::U8((0..32).collect()))?;
//! let (frame, used) = decode_message(&bytes, &Limits::default())?;
//! assert_eq!((frame.rows, frame.cols, used), (4, 8, 162));
//! // Row-major: M = rows axial samples of N = cols scan lines, pixel (r, c) at r * cols + c.
//! assert_eq!(frame.pixels, Pixels::U8((0..32).collect()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Receiving frames (the host's image thread):
//!
//! ```no_run
//! use contactus_igtl::{ClientConfig, IgtlClient, Pixels, DEFAULT_PORT};
//! use std::time::Duration;
//! let client = IgtlClient::spawn(ClientConfig::new("192.168.0.10", DEFAULT_PORT))?;
//! while let Some(rx) = client.recv_timeout(Duration::from_millis(500)) {
//!     let when = rx.time(); // message timestamp, or arrival time when the sender put 0
//!     match &rx.frame.pixels {
//!         // e.g. contactus_core::FrameView::new(p, rx.frame.rows, rx.frame.cols, Layout::RowMajor)
//!         Pixels::U8(p) => { let _ = (p, when); }
//!         Pixels::U16(p) => { let _ = p; }
//!         Pixels::F32(p) => { let _ = p; }
//!     }
//! }
//! println!("{:?}", client.stats());
//! # Ok::<(), std::io::Error>(())
//! ```
#![forbid(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo
    )
)]

pub mod client;
pub mod crc;
mod error;
pub mod header;
pub mod image;
pub mod status;
pub mod stream;

pub use client::{ClientConfig, ClientEvent, IgtlClient, ReceivedFrame};
pub use error::{Error, Stats};
pub use header::{Header, Limits, Timestamp};
pub use image::{
    CrcMode, EncodeError, Endianness, Frame, ImageHeader, ImageMessageSpec, Pixels, ScalarType, decode_frame,
    decode_message, encode_image,
};

/// The registered OpenIGTLink TCP port.
pub const DEFAULT_PORT: u16 = 18944;
