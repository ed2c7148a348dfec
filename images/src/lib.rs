//! `contactus-images`: B-mode frames as files and as scan-converted fan images, and the two
//! subcommands that work on them offline.
//!
//! One file per part, read top-down:
//!
//! | part | module | what it owns |
//! | --- | --- | --- |
//! | frame files | [`image_io`] | PGM (`pgm.rs`), greyscale PNG (`png.rs`) and raw frames (`raw.rs`): bounded reads, decoded by signature |
//! | fan images | [`fan`] | the core's resampler (`contactus_core::fan`) with its taps on the heap, the `--fan` parser, the fan detected from an image's mask |
//! | PLUS | [`plus`] | the fan geometry of a PLUS device-set configuration (its `ScanConversion` element) |
//! | `contactus frame` | [`frame`] | each file measured on its own (contact state, peak, contact angle); `--detect-fan` |
//! | `contactus calibrate` | [`calibrate`] | `mu_c` / `mu_leave` from frames in air and in contact, or from a recorded session's frames |
//!
//! The resampler itself, the frame path and the method are `contactus-core`'s (`no_std`, so a
//! board resamples and measures as the host does); what needs files, text or a heap is here.
//! The command line of `frame` and `calibrate` (flags, output, exit status) is the `contactus`
//! crate's; `calibrate --log` reads the log through `contactus-log`.
#![forbid(unsafe_code)]

pub mod calibrate;
pub mod fan;
pub mod frame;
pub mod image_io;
pub mod plus;
