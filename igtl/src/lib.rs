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
