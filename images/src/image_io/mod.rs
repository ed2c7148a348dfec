//! Frame files: binary PGM (P5), greyscale PNG and raw pixel buffers, decoded into pixel
//! buffers that [`contactus_core::FrameView`] borrows (method.md §2: `M` rows of axial samples
//! by `N` columns of scan lines; u8, u16 and f32 pixels; row-major or scan-line-major storage).
//!
//! Every reader treats its input as untrusted: sizes are computed with `checked_mul`, every
//! allocation is bounded by the bytes actually read (a header can never make us allocate more
//! than the file could hold), and nothing here panics on malformed input.
//!
//! Pixel values are passed on unscaled: a PGM's or PNG's maxval does not rescale samples, so
//! the contact threshold `mu_c` stays in the units of the stored pixels (the paper's units are
//! raw pixel sums).
//!
//! - **PGM**: binary `P5` per the Netpbm specification. `maxval <= 255` means one byte per
//!   sample, `maxval > 255` two bytes, most significant first. `#` comments are accepted
//!   anywhere in the header up to the single whitespace byte that ends it (also directly after
//!   the maxval, as Netpbm's own reader does). A sample above maxval, a short raster and bytes
//!   after the raster (a multi-image file) are errors. Plain `P2`, PBM and PPM are rejected by
//!   name. Width = scan lines `N` (columns), height = samples `M` (rows), row-major.
//! - **PNG**: 8- and 16-bit greyscale without alpha (16-bit samples are big-endian in PNG and
//!   converted). Colour, palette, alpha and 1/2/4-bit greyscale are rejected with the reason.
//!   The first frame of an animated PNG is used. Row-major.
//! - **Raw**: `cols x rows` pixels of one [`PixelType`], no header, in the given [`Endian`]
//!   byte order and [`Layout`]; the file must be exactly `cols * rows * size` bytes. 8-bit
//!   raw frames (and 8-bit PGM rasters) are borrowed straight from the file's bytes; wider
//!   pixels are decoded once into a typed buffer. A NaN or infinite f32 pixel is an error
//!   naming its row and column.
//!
//! One file per format: `pgm.rs`, `png.rs`, `raw.rs`; this file holds what they share (the error
//! type, the pixel buffers, bounded file reads) and the format detection.

use std::borrow::Cow;
use std::fmt;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use contactus_core::Layout;
use contactus_core::frame::MAX_COLUMNS;

mod pgm;
mod png;
mod raw;

pub use pgm::{PgmHeader, decode_pgm, decode_pgm_limited, parse_pgm_header, parse_pgm_header_limited};
pub use png::{decode_png, decode_png_capped, decode_png_limited};
pub use raw::{RawSpec, decode_raw};

/// Largest file (and largest decoded raster) accepted for one frame, bytes (256 MiB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Default largest number of rows (axial samples) of a frame: 16 times the 512 a probe of the
/// paper's kind produces, and more than any scan-converted fan image of a clinical scanner.
/// Checked on the header, before any pixel is decoded (`[stream] max_rows` in `contactus run`).
pub const MAX_ROWS: usize = 8192;

/// Largest ratio of inflated to deflated bytes that DEFLATE can achieve (about 1032:1), with a
/// margin: a PNG cannot honestly decode to more than this many times its file size.
const DEFLATE_MAX_RATIO: usize = 1100;

/// Why a frame file could not be decoded. The messages are one line, meant to follow
/// `error: <file>: `.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be opened or read.
    #[error("cannot read file: {0}")]
    Io(#[from] io::Error),
    /// The file is larger than [`MAX_FILE_BYTES`].
    #[error("file is larger than the {MAX_FILE_BYTES}-byte limit for one frame")]
    TooLarge,
    /// Neither a PGM nor a PNG signature.
    #[error(
        "unrecognised file format (expected a binary PGM 'P5' or a PNG; give --raw WxH:TYPE for raw frames)"
    )]
    UnknownFormat,
    /// A recognised but unsupported variant (colour, plain PGM, bit depth ...).
    #[error("unsupported image: {0}")]
    Unsupported(String),
    /// The PGM header is malformed.
    #[error("bad PGM header: {0}")]
    PgmHeader(String),
    /// The raster is shorter than the header says.
    #[error("truncated: the raster needs {expected} bytes after the header, the file has {found}")]
    Truncated {
        /// Bytes the header implies.
        expected: usize,
        /// Bytes present.
        found: usize,
    },
    /// Bytes follow the raster.
    #[error("{extra} bytes after the raster (multi-image PGM files are not supported)")]
    TrailingData {
        /// Number of extra bytes.
        extra: usize,
    },
    /// The image has zero width or height.
    #[error("image has zero width or height")]
    Empty,
    /// More rows than the configured cap ([`MAX_ROWS`] by default).
    #[error("{rows} rows, more than the {max_rows} accepted (a cap against decompression bombs)")]
    TooManyRows {
        /// Rows in the header.
        rows: usize,
        /// The cap.
        max_rows: usize,
    },
    /// More columns than accepted: [`MAX_COLUMNS`] scan lines for the core, or the fan image
    /// cap ([`crate::fan::MAX_FAN_SIDE`]) when the file is a fan image.
    #[error(
        "{cols} columns, more than the {max} supported (scan lines; a scan-converted fan image needs --fan)"
    )]
    TooManyColumns {
        /// Columns in the file.
        cols: usize,
        /// The cap.
        max: usize,
    },
    /// `width * height * bytes per sample` overflows or exceeds [`MAX_FILE_BYTES`].
    #[error("image size {cols}x{rows} is too large")]
    Dimensions {
        /// Columns.
        cols: usize,
        /// Rows.
        rows: usize,
    },
    /// A PGM sample exceeds the header's maxval.
    #[error("sample {value} at row {row}, column {col} exceeds maxval {maxval}")]
    AboveMaxval {
        /// Row (axial sample index).
        row: usize,
        /// Column (scan line index).
        col: usize,
        /// The sample.
        value: u16,
        /// The header's maxval.
        maxval: u16,
    },
    /// A raw file whose size does not match `--raw`.
    #[error("wrong size for --raw {spec}: expected {expected} bytes, the file has {found}")]
    RawSize {
        /// The raw specification.
        spec: RawSpec,
        /// Bytes `--raw` implies.
        expected: usize,
        /// Bytes in the file (or a lower bound, "more than ...").
        found: FoundSize,
    },
    /// A NaN or infinite f32 pixel.
    #[error("pixel at row {row}, column {col} is {value} (f32 frames must be finite)")]
    NonFinite {
        /// Row (axial sample index).
        row: usize,
        /// Column (scan line index).
        col: usize,
        /// The pixel.
        value: f32,
    },
    /// The PNG header claims more pixels than the file could hold compressed.
    #[error("PNG header claims {cols}x{rows} pixels, more than a {file_len}-byte file can hold")]
    PngImplausible {
        /// Columns.
        cols: usize,
        /// Rows.
        rows: usize,
        /// File size.
        file_len: usize,
    },
    /// The PNG decoder failed (truncated, corrupt, ...).
    #[error("PNG decoding failed: {0}")]
    Png(#[from] ::png::DecodingError),
}

/// A file size as far as it is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FoundSize {
    /// Exactly this many bytes.
    Exactly(u64),
    /// More than this many bytes (a non-regular file read up to a bound).
    MoreThan(u64),
}

impl fmt::Display for FoundSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FoundSize::Exactly(n) => write!(f, "{n}"),
            FoundSize::MoreThan(n) => write!(f, "more than {n}"),
        }
    }
}

/// Pixel type of a raw frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelType {
    /// Unsigned 8-bit.
    U8,
    /// Unsigned 16-bit.
    U16,
    /// IEEE 754 single precision.
    F32,
}

impl PixelType {
    /// Bytes per pixel.
    #[must_use]
    pub const fn size(self) -> usize {
        match self {
            PixelType::U8 => 1,
            PixelType::U16 => 2,
            PixelType::F32 => 4,
        }
    }

    /// Name as written in `--raw`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            PixelType::U8 => "u8",
            PixelType::U16 => "u16",
            PixelType::F32 => "f32",
        }
    }
}

/// Byte order of multi-byte raw pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Endian {
    /// Least significant byte first.
    #[default]
    Little,
    /// Most significant byte first.
    Big,
}

/// What a file was decoded from (reported with the result).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Binary PGM, 8-bit samples.
    Pgm8,
    /// Binary PGM, 16-bit samples.
    Pgm16,
    /// Greyscale PNG, 8-bit.
    Png8,
    /// Greyscale PNG, 16-bit.
    Png16,
    /// Raw buffer of the given pixel type.
    Raw(PixelType),
}

impl Format {
    /// Short name: `pgm8`, `pgm16`, `png8`, `png16`, `raw-u8`, `raw-u16`, `raw-f32`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Format::Pgm8 => "pgm8",
            Format::Pgm16 => "pgm16",
            Format::Png8 => "png8",
            Format::Png16 => "png16",
            Format::Raw(PixelType::U8) => "raw-u8",
            Format::Raw(PixelType::U16) => "raw-u16",
            Format::Raw(PixelType::F32) => "raw-f32",
        }
    }
}

/// Decoded pixels: 8-bit pixels borrow the file's bytes when they can.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels<'a> {
    /// 8-bit samples.
    U8(Cow<'a, [u8]>),
    /// 16-bit samples, native byte order.
    U16(Vec<u16>),
    /// f32 samples, native byte order, all finite.
    F32(Vec<f32>),
}

/// A decoded frame, ready for [`contactus_core::FrameView::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct Frame<'a> {
    /// The pixels, `rows * cols` of them.
    pub pixels: Pixels<'a>,
    /// Rows `M` (axial samples).
    pub rows: usize,
    /// Columns `N` (scan lines).
    pub cols: usize,
    /// Storage order of `pixels`.
    pub layout: Layout,
    /// Source format.
    pub format: Format,
}

/// Reads at most `limit + 1` bytes of `path`; the caller decides what a longer file means.
/// Also returns the size the file system reports for a regular file.
///
/// # Errors
/// Any I/O error opening or reading the file.
pub fn read_bounded(path: &Path, limit: u64) -> io::Result<(Vec<u8>, Option<u64>)> {
    let file = File::open(path)?;
    let meta = file.metadata()?;
    let reported = meta.is_file().then_some(meta.len());
    // Pre-size from the reported length, never beyond the bound.
    let capacity = usize::try_from(reported.unwrap_or(0).min(limit.saturating_add(1))).unwrap_or(0);
    let mut bytes = Vec::with_capacity(capacity);
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    Ok((bytes, reported))
}

/// Reads a PGM or PNG file (detected by its signature, not its name).
///
/// # Errors
/// See [`ImageError`].
pub fn read_image_file(path: &Path) -> Result<Vec<u8>, ImageError> {
    let (bytes, reported) = read_bounded(path, MAX_FILE_BYTES)?;
    if bytes.len() as u64 > MAX_FILE_BYTES || reported.is_some_and(|n| n > MAX_FILE_BYTES) {
        return Err(ImageError::TooLarge);
    }
    Ok(bytes)
}

/// Reads a raw frame file, checking that its size is exactly `spec.byte_len`.
///
/// # Errors
/// [`ImageError::Io`] or [`ImageError::RawSize`].
pub fn read_raw_file(path: &Path, spec: RawSpec) -> Result<Vec<u8>, ImageError> {
    let expected = spec.byte_len;
    let (bytes, reported) = read_bounded(path, expected as u64)?;
    if bytes.len() != expected {
        let found = match reported {
            Some(n) => FoundSize::Exactly(n),
            None if bytes.len() > expected => FoundSize::MoreThan(expected as u64),
            None => FoundSize::Exactly(bytes.len() as u64),
        };
        return Err(ImageError::RawSize { spec, expected, found });
    }
    Ok(bytes)
}

const PNG_SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// Decodes a PGM or PNG image from its bytes, choosing the format by signature.
///
/// # Errors
/// See [`ImageError`].
pub fn decode_image(bytes: &[u8]) -> Result<Frame<'_>, ImageError> {
    decode_image_capped(bytes, MAX_ROWS)
}

/// [`decode_image`] with at most `max_rows` rows, checked on the header before any pixel is
/// decoded or allocated.
///
/// # Errors
/// See [`ImageError`].
pub fn decode_image_capped(bytes: &[u8], max_rows: usize) -> Result<Frame<'_>, ImageError> {
    decode_image_limited(bytes, max_rows, MAX_COLUMNS)
}

/// [`decode_image_capped`] with at most `max_cols` columns instead of the core's
/// [`MAX_COLUMNS`] (a scan-converted fan image is wider than any scan-line frame).
///
/// # Errors
/// See [`ImageError`].
pub fn decode_image_limited(bytes: &[u8], max_rows: usize, max_cols: usize) -> Result<Frame<'_>, ImageError> {
    if bytes.starts_with(PNG_SIGNATURE) {
        decode_png_limited(bytes, max_rows, max_cols)
    } else if bytes.first() == Some(&b'P') {
        let h = parse_pgm_header_limited(bytes, max_cols)?;
        if h.height > max_rows {
            return Err(ImageError::TooManyRows { rows: h.height, max_rows });
        }
        decode_pgm_limited(bytes, max_cols)
    } else {
        Err(ImageError::UnknownFormat)
    }
}

fn div(a: usize, b: usize) -> usize {
    a.checked_div(b).unwrap_or(0)
}

fn rem(a: usize, b: usize) -> usize {
    a.checked_rem(b).unwrap_or(0)
}

/// Row and column of element `i` of a `rows x cols` buffer in `layout`.
fn position(i: usize, rows: usize, cols: usize, layout: Layout) -> (usize, usize) {
    match layout {
        Layout::RowMajor => (div(i, cols), rem(i, cols)),
        Layout::ScanLineMajor => (rem(i, rows), div(i, rows)),
    }
}
