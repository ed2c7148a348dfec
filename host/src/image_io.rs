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

use std::borrow::Cow;
use std::fmt;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;
use std::str::FromStr;

use contactus_core::Layout;
use contactus_core::frame::MAX_COLUMNS;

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
    Png(#[from] png::DecodingError),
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

/// Geometry and pixel type of a raw frame: `--raw WxH:TYPE`, `W` columns (scan lines) by `H`
/// rows (axial samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawSpec {
    /// Columns `N` (scan lines), `1..=MAX_COLUMNS`.
    pub cols: usize,
    /// Rows `M` (axial samples), at least 1.
    pub rows: usize,
    /// Pixel type.
    pub pixel: PixelType,
    /// `cols * rows * pixel.size()`, at most [`MAX_FILE_BYTES`].
    pub byte_len: usize,
}

impl fmt::Display for RawSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}:{}", self.cols, self.rows, self.pixel.name())
    }
}

impl FromStr for RawSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let usage = || format!("expected WxH:TYPE (W columns, H rows, TYPE u8|u16|f32), got '{s}'");
        let (dims, ty) = s.split_once(':').ok_or_else(usage)?;
        let (w, h) = dims.split_once(['x', 'X']).ok_or_else(usage)?;
        let parse = |v: &str, what: &str| -> Result<usize, String> {
            if v.is_empty() || !v.bytes().all(|c| c.is_ascii_digit()) {
                return Err(format!("{what} '{v}' is not a positive integer"));
            }
            v.parse::<usize>().map_err(|_| format!("{what} '{v}' is too large"))
        };
        let cols = parse(w, "width")?;
        let rows = parse(h, "height")?;
        let pixel = match ty {
            "u8" => PixelType::U8,
            "u16" => PixelType::U16,
            "f32" => PixelType::F32,
            _ => return Err(format!("pixel type '{ty}' is not one of u8, u16, f32")),
        };
        if cols == 0 || rows == 0 {
            return Err(format!("width and height must be at least 1, got {cols}x{rows}"));
        }
        if cols > MAX_COLUMNS {
            return Err(format!("width {cols} is more than the {MAX_COLUMNS} columns supported"));
        }
        let byte_len = cols
            .checked_mul(rows)
            .and_then(|n| n.checked_mul(pixel.size()))
            .filter(|&n| n as u64 <= MAX_FILE_BYTES)
            .ok_or_else(|| format!("{cols}x{rows}:{ty} is larger than the {MAX_FILE_BYTES}-byte limit"))?;
        Ok(Self { cols, rows, pixel, byte_len })
    }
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

/// The header of a binary PGM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PgmHeader {
    /// Width: columns `N` (scan lines).
    pub width: usize,
    /// Height: rows `M` (axial samples).
    pub height: usize,
    /// Largest sample value, `1..=65535`.
    pub maxval: u16,
    /// Offset of the first raster byte.
    pub raster_offset: usize,
}

impl PgmHeader {
    /// Bytes per sample: 1 for `maxval <= 255`, else 2.
    #[must_use]
    pub const fn sample_size(&self) -> usize {
        if self.maxval <= 255 { 1 } else { 2 }
    }
}

/// Netpbm whitespace: blank, TAB, LF, VT, FF, CR.
const fn is_pnm_space(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\n' | 0x0b | 0x0c | b'\r')
}

struct HeaderCursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl HeaderCursor<'_> {
    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    /// Skips a comment starting at `pos` (a `#`) through its terminating LF or CR.
    /// Returns false if the file ends inside the comment.
    fn skip_comment(&mut self) -> bool {
        while let Some(c) = self.peek() {
            self.pos += 1;
            if c == b'\n' || c == b'\r' {
                return true;
            }
        }
        false
    }

    /// Skips whitespace and comments; returns whether anything was skipped.
    fn skip_separators(&mut self) -> bool {
        let start = self.pos;
        while let Some(c) = self.peek() {
            if is_pnm_space(c) {
                self.pos += 1;
            } else if c == b'#' {
                self.skip_comment();
            } else {
                break;
            }
        }
        self.pos > start
    }

    /// Reads one decimal header field preceded by at least one separator.
    fn field(&mut self, what: &str) -> Result<u64, ImageError> {
        let separated = self.skip_separators();
        let start = self.pos;
        let mut value: u64 = 0;
        while let Some(c @ b'0'..=b'9') = self.peek() {
            value = value
                .checked_mul(10)
                .and_then(|v| v.checked_add(u64::from(c - b'0')))
                .ok_or_else(|| ImageError::PgmHeader(format!("{what} is too large")))?;
            self.pos += 1;
        }
        if self.pos == start {
            return Err(ImageError::PgmHeader(match self.peek() {
                None => format!("file ends before the {what}"),
                Some(c) => format!("expected the {what} (a decimal number), found byte 0x{c:02x}"),
            }));
        }
        if !separated {
            return Err(ImageError::PgmHeader(format!("no whitespace before the {what}")));
        }
        Ok(value)
    }
}

/// Parses the header of a binary PGM (`P5`).
///
/// # Errors
/// [`ImageError::PgmHeader`], [`ImageError::Unsupported`] for other Netpbm variants,
/// [`ImageError::UnknownFormat`], [`ImageError::Empty`], [`ImageError::TooManyColumns`].
pub fn parse_pgm_header(bytes: &[u8]) -> Result<PgmHeader, ImageError> {
    parse_pgm_header_limited(bytes, MAX_COLUMNS)
}

/// [`parse_pgm_header`] with at most `max_cols` columns.
///
/// # Errors
/// See [`parse_pgm_header`].
pub fn parse_pgm_header_limited(bytes: &[u8], max_cols: usize) -> Result<PgmHeader, ImageError> {
    match bytes.get(..2) {
        Some(b"P5") => {}
        Some(b"P2") => {
            return Err(ImageError::Unsupported("plain (ASCII) PGM 'P2'; only binary 'P5' is read".into()));
        }
        Some(b"P1" | b"P4") => {
            return Err(ImageError::Unsupported("PBM bitmap; expected greyscale PGM".into()));
        }
        Some(b"P3" | b"P6") => {
            return Err(ImageError::Unsupported(
                "PPM is a colour format; expected greyscale PGM 'P5'".into(),
            ));
        }
        Some(b"P7") => return Err(ImageError::Unsupported("PAM; expected PGM 'P5'".into())),
        _ => return Err(ImageError::UnknownFormat),
    }
    let mut cur = HeaderCursor { bytes, pos: 2 };
    let width = cur.field("width")?;
    let height = cur.field("height")?;
    let maxval = cur.field("maxval")?;
    // The header ends with exactly one whitespace byte (or a comment through its newline).
    match cur.peek() {
        None => return Err(ImageError::PgmHeader("file ends after the maxval".into())),
        Some(b'#') => {
            if !cur.skip_comment() {
                return Err(ImageError::PgmHeader("file ends inside a comment after the maxval".into()));
            }
        }
        Some(c) if is_pnm_space(c) => cur.pos += 1,
        Some(c) => {
            return Err(ImageError::PgmHeader(format!(
                "maxval must be followed by one whitespace byte, found byte 0x{c:02x}"
            )));
        }
    }
    let maxval = match u16::try_from(maxval) {
        Ok(m) if m >= 1 => m,
        _ => return Err(ImageError::PgmHeader(format!("maxval {maxval} is outside 1..=65535"))),
    };
    let (Ok(width), Ok(height)) = (usize::try_from(width), usize::try_from(height)) else {
        return Err(ImageError::PgmHeader("width or height is too large".into()));
    };
    if width == 0 || height == 0 {
        return Err(ImageError::Empty);
    }
    if width > max_cols {
        return Err(ImageError::TooManyColumns { cols: width, max: max_cols });
    }
    Ok(PgmHeader { width, height, maxval, raster_offset: cur.pos })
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

/// Decodes a binary PGM; 8-bit rasters are borrowed from `bytes`.
///
/// # Errors
/// See [`parse_pgm_header`]; [`ImageError::Dimensions`], [`ImageError::Truncated`],
/// [`ImageError::TrailingData`], [`ImageError::AboveMaxval`].
pub fn decode_pgm(bytes: &[u8]) -> Result<Frame<'_>, ImageError> {
    decode_pgm_limited(bytes, MAX_COLUMNS)
}

/// [`decode_pgm`] with at most `max_cols` columns.
///
/// # Errors
/// See [`decode_pgm`].
pub fn decode_pgm_limited(bytes: &[u8], max_cols: usize) -> Result<Frame<'_>, ImageError> {
    let h = parse_pgm_header_limited(bytes, max_cols)?;
    let (rows, cols) = (h.height, h.width);
    let expected = cols
        .checked_mul(rows)
        .and_then(|n| n.checked_mul(h.sample_size()))
        .ok_or(ImageError::Dimensions { cols, rows })?;
    let raster = bytes.get(h.raster_offset..).unwrap_or(&[]);
    if raster.len() < expected {
        return Err(ImageError::Truncated { expected, found: raster.len() });
    }
    if raster.len() > expected {
        return Err(ImageError::TrailingData { extra: raster.len() - expected });
    }
    let above = |i: usize, value: u16| {
        let (row, col) = position(i, rows, cols, Layout::RowMajor);
        ImageError::AboveMaxval { row, col, value, maxval: h.maxval }
    };
    if h.sample_size() == 1 {
        if let Some(i) = raster.iter().position(|&v| u16::from(v) > h.maxval) {
            return Err(above(i, u16::from(raster.get(i).copied().unwrap_or(0))));
        }
        Ok(Frame {
            pixels: Pixels::U8(Cow::Borrowed(raster)),
            rows,
            cols,
            layout: Layout::RowMajor,
            format: Format::Pgm8,
        })
    } else {
        let (pairs, _) = raster.as_chunks::<2>();
        let data: Vec<u16> = pairs.iter().map(|&p| u16::from_be_bytes(p)).collect();
        if let Some(i) = data.iter().position(|&v| v > h.maxval) {
            return Err(above(i, data.get(i).copied().unwrap_or(0)));
        }
        Ok(Frame { pixels: Pixels::U16(data), rows, cols, layout: Layout::RowMajor, format: Format::Pgm16 })
    }
}

/// Decodes an 8- or 16-bit greyscale PNG.
///
/// # Errors
/// [`ImageError::Png`], [`ImageError::Unsupported`], [`ImageError::TooManyColumns`],
/// [`ImageError::PngImplausible`], [`ImageError::Dimensions`].
pub fn decode_png(bytes: &[u8]) -> Result<Frame<'static>, ImageError> {
    decode_png_capped(bytes, MAX_ROWS)
}

/// [`decode_png`] with at most `max_rows` rows (checked on the header, before decoding).
///
/// # Errors
/// See [`ImageError`].
pub fn decode_png_capped(bytes: &[u8], max_rows: usize) -> Result<Frame<'static>, ImageError> {
    decode_png_limited(bytes, max_rows, MAX_COLUMNS)
}

/// [`decode_png_capped`] with at most `max_cols` columns.
///
/// # Errors
/// See [`ImageError`].
pub fn decode_png_limited(
    bytes: &[u8],
    max_rows: usize,
    max_cols: usize,
) -> Result<Frame<'static>, ImageError> {
    let mut decoder = png::Decoder::new(bytes);
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info()?;
    let info = reader.info();
    let sample_size = match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Eight) => 1,
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => 2,
        (png::ColorType::Grayscale, depth) => {
            return Err(ImageError::Unsupported(format!(
                "{}-bit greyscale PNG; only 8- and 16-bit greyscale is read",
                depth as u8
            )));
        }
        (png::ColorType::GrayscaleAlpha, _) => {
            return Err(ImageError::Unsupported("greyscale PNG with an alpha channel".into()));
        }
        (png::ColorType::Rgb, _) => {
            return Err(ImageError::Unsupported("colour (RGB) PNG; expected a greyscale frame".into()));
        }
        (png::ColorType::Rgba, _) => {
            return Err(ImageError::Unsupported("colour (RGBA) PNG; expected a greyscale frame".into()));
        }
        (png::ColorType::Indexed, _) => {
            return Err(ImageError::Unsupported(
                "palette (indexed colour) PNG; expected a greyscale frame".into(),
            ));
        }
    };
    let (w, h) = info.size();
    let (Ok(cols), Ok(rows)) = (usize::try_from(w), usize::try_from(h)) else {
        return Err(ImageError::Dimensions { cols: usize::MAX, rows: usize::MAX });
    };
    if cols == 0 || rows == 0 {
        return Err(ImageError::Empty);
    }
    if cols > max_cols {
        return Err(ImageError::TooManyColumns { cols, max: max_cols });
    }
    if rows > max_rows {
        return Err(ImageError::TooManyRows { rows, max_rows });
    }
    let len = cols
        .checked_mul(rows)
        .and_then(|n| n.checked_mul(sample_size))
        .filter(|&n| n as u64 <= MAX_FILE_BYTES)
        .ok_or(ImageError::Dimensions { cols, rows })?;
    // Every row also carries a filter byte, so the inflated stream is len + rows bytes.
    if len.saturating_add(rows) > bytes.len().saturating_mul(DEFLATE_MAX_RATIO) {
        return Err(ImageError::PngImplausible { cols, rows, file_len: bytes.len() });
    }
    if reader.output_buffer_size() != len {
        return Err(ImageError::Dimensions { cols, rows });
    }
    let mut buf = vec![0u8; len];
    reader.next_frame(&mut buf)?;
    if sample_size == 1 {
        Ok(Frame {
            pixels: Pixels::U8(Cow::Owned(buf)),
            rows,
            cols,
            layout: Layout::RowMajor,
            format: Format::Png8,
        })
    } else {
        let (pairs, _) = buf.as_chunks::<2>();
        let data = pairs.iter().map(|&p| u16::from_be_bytes(p)).collect();
        Ok(Frame { pixels: Pixels::U16(data), rows, cols, layout: Layout::RowMajor, format: Format::Png16 })
    }
}

/// Decodes a raw frame of exactly `spec.byte_len` bytes; u8 frames are borrowed from `bytes`.
///
/// # Errors
/// [`ImageError::RawSize`] for a buffer of the wrong length, [`ImageError::NonFinite`] for a
/// NaN or infinite f32 pixel.
pub fn decode_raw(
    bytes: &[u8],
    spec: RawSpec,
    endian: Endian,
    layout: Layout,
) -> Result<Frame<'_>, ImageError> {
    if bytes.len() != spec.byte_len {
        return Err(ImageError::RawSize {
            spec,
            expected: spec.byte_len,
            found: FoundSize::Exactly(bytes.len() as u64),
        });
    }
    let pixels = match spec.pixel {
        PixelType::U8 => Pixels::U8(Cow::Borrowed(bytes)),
        PixelType::U16 => {
            let (pairs, _) = bytes.as_chunks::<2>();
            Pixels::U16(
                pairs
                    .iter()
                    .map(|&p| match endian {
                        Endian::Little => u16::from_le_bytes(p),
                        Endian::Big => u16::from_be_bytes(p),
                    })
                    .collect(),
            )
        }
        PixelType::F32 => {
            let (quads, _) = bytes.as_chunks::<4>();
            let data: Vec<f32> = quads
                .iter()
                .map(|&q| match endian {
                    Endian::Little => f32::from_le_bytes(q),
                    Endian::Big => f32::from_be_bytes(q),
                })
                .collect();
            if let Some((i, &value)) = data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                let (row, col) = position(i, spec.rows, spec.cols, layout);
                return Err(ImageError::NonFinite { row, col, value });
            }
            Pixels::F32(data)
        }
    };
    Ok(Frame { pixels, rows: spec.rows, cols: spec.cols, layout, format: Format::Raw(spec.pixel) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pgm(header: &str, raster: &[u8]) -> Vec<u8> {
        let mut v = header.as_bytes().to_vec();
        v.extend_from_slice(raster);
        v
    }

    fn expect_header_error(bytes: &[u8], needle: &str) {
        match parse_pgm_header(bytes) {
            Err(ImageError::PgmHeader(msg)) => assert!(msg.contains(needle), "{msg:?} lacks {needle:?}"),
            other => panic!("expected a header error containing {needle:?}, got {other:?}"),
        }
    }

    #[test]
    fn pgm_header_reads_width_as_columns_and_height_as_rows() {
        let h = parse_pgm_header(b"P5\n3 2\n255\n\x01\x02\x03\x04\x05\x06").unwrap();
        assert_eq!(h, PgmHeader { width: 3, height: 2, maxval: 255, raster_offset: 11 });
        let f = decode_pgm(b"P5\n3 2\n255\n\x01\x02\x03\x04\x05\x06").unwrap();
        assert_eq!((f.rows, f.cols, f.layout, f.format), (2, 3, Layout::RowMajor, Format::Pgm8));
        assert_eq!(f.pixels, Pixels::U8(Cow::Borrowed(&[1, 2, 3, 4, 5, 6][..])));
    }

    #[test]
    fn pgm_comments_are_skipped_anywhere_in_the_header() {
        let bytes = pgm("P5# after magic\n#own line\r\n 2 # w\n\t1#h\n# before maxval\n255\n", &[7, 9]);
        let h = parse_pgm_header(&bytes).unwrap();
        assert_eq!((h.width, h.height, h.maxval), (2, 1, 255));
        assert_eq!(bytes.get(h.raster_offset..), Some(&[7u8, 9][..]));
    }

    #[test]
    fn pgm_comment_directly_after_maxval_ends_the_header_with_its_newline() {
        // Netpbm's reader treats "255#c\n" as maxval, comment, then the delimiting newline.
        let bytes = pgm("P5 2 1 255#comment\n", &[b'#', 10]);
        let f = decode_pgm(&bytes).unwrap();
        assert_eq!(f.pixels, Pixels::U8(Cow::Borrowed(&[b'#', 10][..])));
    }

    #[test]
    fn pgm_raster_starting_with_whitespace_or_hash_bytes_is_not_eaten() {
        // Exactly one whitespace byte ends the header; the raster may begin with 0x20 or '#'.
        let f = decode_pgm(b"P5 3 1 255\n #\n").unwrap();
        assert_eq!(f.pixels, Pixels::U8(Cow::Borrowed(&b" #\n"[..])));
    }

    #[test]
    fn pgm_maxval_above_255_means_two_byte_big_endian_samples() {
        let bytes = pgm("P5 2 1 65535\n", &[0x12, 0x34, 0xff, 0xfe]);
        let f = decode_pgm(&bytes).unwrap();
        assert_eq!(f.format, Format::Pgm16);
        assert_eq!(f.pixels, Pixels::U16(vec![0x1234, 0xfffe]));
        // 256 is the smallest two-byte maxval; 255 is still one byte per sample.
        let bytes = pgm("P5 1 1 256\n", &[0x01, 0x00]);
        assert_eq!(decode_pgm(&bytes).unwrap().pixels, Pixels::U16(vec![256]));
        let bytes = pgm("P5 2 1 255\n", &[0x01, 0x00]);
        assert_eq!(decode_pgm(&bytes).unwrap().pixels, Pixels::U8(Cow::Borrowed(&[1, 0][..])));
    }

    #[test]
    fn pgm_maxval_must_be_in_one_to_65535() {
        expect_header_error(b"P5 1 1 0\n\x00", "maxval 0");
        expect_header_error(b"P5 1 1 65536\n\x00\x00", "maxval 65536");
    }

    #[test]
    fn pgm_samples_above_maxval_are_rejected_with_their_position() {
        match decode_pgm(&pgm("P5 2 2 100\n", &[1, 2, 3, 101])) {
            Err(ImageError::AboveMaxval { row: 1, col: 1, value: 101, maxval: 100 }) => {}
            other => panic!("{other:?}"),
        }
        match decode_pgm(&pgm("P5 1 1 1000\n", &[0x03, 0xe9])) {
            Err(ImageError::AboveMaxval { value: 1001, maxval: 1000, .. }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn pgm_truncated_raster_reports_expected_and_found_bytes() {
        match decode_pgm(&pgm("P5 4 2 255\n", &[0; 7])) {
            Err(ImageError::Truncated { expected: 8, found: 7 }) => {}
            other => panic!("{other:?}"),
        }
        match decode_pgm(&pgm("P5 2 2 65535\n", &[0; 7])) {
            Err(ImageError::Truncated { expected: 8, found: 7 }) => {}
            other => panic!("{other:?}"),
        }
        match decode_pgm(b"P5 4 2 255\n") {
            Err(ImageError::Truncated { expected: 8, found: 0 }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn pgm_truncated_header_is_a_header_error() {
        expect_header_error(b"P5", "before the width");
        expect_header_error(b"P5 4", "before the height");
        expect_header_error(b"P5 4 2 ", "before the maxval");
        expect_header_error(b"P5 4 2 255", "ends after the maxval");
        expect_header_error(b"P5 4 2 255#no newline", "inside a comment");
        expect_header_error(b"P5 4 2 # comment to the end", "before the maxval");
    }

    #[test]
    fn pgm_malformed_fields_are_header_errors() {
        expect_header_error(b"P54 2 255\n", "no whitespace before the width");
        expect_header_error(b"P5 4x 2 255\n", "expected the height");
        expect_header_error(b"P5 -4 2 255\n", "expected the width");
        expect_header_error(b"P5 4 2 255x", "one whitespace byte");
        expect_header_error(b"P5 99999999999999999999999 2 255\n", "width is too large");
    }

    #[test]
    fn pgm_zero_size_and_too_many_columns_are_rejected() {
        assert!(matches!(parse_pgm_header(b"P5 0 2 255\n"), Err(ImageError::Empty)));
        assert!(matches!(parse_pgm_header(b"P5 2 0 255\n"), Err(ImageError::Empty)));
        assert!(matches!(
            parse_pgm_header(b"P5 257 1 255\n"),
            Err(ImageError::TooManyColumns { cols: 257, max: MAX_COLUMNS })
        ));
        assert!(parse_pgm_header(b"P5 256 1 255\n").is_ok());
    }

    #[test]
    fn pgm_huge_height_cannot_allocate_beyond_the_file() {
        // 256 x (2^62) x 2 overflows usize: an error, not a panic or an allocation.
        let r = decode_pgm(b"P5 256 4611686018427387904 65535\n\x00\x00");
        assert!(matches!(r, Err(ImageError::Dimensions { .. })), "{r:?}");
        let r = decode_pgm(b"P5 256 100000000 65535\n\x00\x00");
        assert!(matches!(r, Err(ImageError::Truncated { found: 2, .. })), "{r:?}");
    }

    #[test]
    fn pgm_trailing_bytes_are_rejected() {
        assert!(matches!(
            decode_pgm(&pgm("P5 1 1 255\n", &[1, 2])),
            Err(ImageError::TrailingData { extra: 1 })
        ));
    }

    #[test]
    fn other_netpbm_variants_are_rejected_by_name() {
        for (magic, needle) in
            [("P2", "plain"), ("P6", "colour"), ("P3", "colour"), ("P4", "PBM"), ("P7", "PAM")]
        {
            let bytes = format!("{magic} 1 1 255\n\x00");
            match parse_pgm_header(bytes.as_bytes()) {
                Err(ImageError::Unsupported(msg)) => assert!(msg.contains(needle), "{magic}: {msg}"),
                other => panic!("{magic}: {other:?}"),
            }
        }
        assert!(matches!(decode_image(b"P9 1 1 255\n\x00"), Err(ImageError::UnknownFormat)));
        assert!(matches!(decode_image(b"GIF89a"), Err(ImageError::UnknownFormat)));
        assert!(matches!(decode_image(b""), Err(ImageError::UnknownFormat)));
    }

    #[test]
    fn raw_spec_parses_width_as_columns_and_height_as_rows() {
        let s: RawSpec = "128x512:u16".parse().unwrap();
        assert_eq!(s, RawSpec { cols: 128, rows: 512, pixel: PixelType::U16, byte_len: 131_072 });
        assert_eq!(s.to_string(), "128x512:u16");
        for bad in ["128x512", "128:u8", "0x5:u8", "5x0:u8", "257x1:u8", "1x1:i8", "-1x1:u8", "x1:u8", "1x1:"]
        {
            assert!(bad.parse::<RawSpec>().is_err(), "{bad}");
        }
        // Overflowing or oversized products are rejected, not wrapped.
        assert!("256x18446744073709551615:f32".parse::<RawSpec>().is_err());
        assert!("256x1000000000:u8".parse::<RawSpec>().is_err());
    }

    #[test]
    fn raw_u16_and_f32_follow_the_requested_byte_order() {
        let spec: RawSpec = "2x1:u16".parse().unwrap();
        let le = decode_raw(&[0x01, 0x02, 0x03, 0x04], spec, Endian::Little, Layout::RowMajor).unwrap();
        assert_eq!(le.pixels, Pixels::U16(vec![0x0201, 0x0403]));
        let be = decode_raw(&[0x01, 0x02, 0x03, 0x04], spec, Endian::Big, Layout::RowMajor).unwrap();
        assert_eq!(be.pixels, Pixels::U16(vec![0x0102, 0x0304]));
        let spec: RawSpec = "1x1:f32".parse().unwrap();
        let bytes = 1.5f32.to_be_bytes();
        let f = decode_raw(&bytes, spec, Endian::Big, Layout::RowMajor).unwrap();
        assert_eq!(f.pixels, Pixels::F32(vec![1.5]));
    }

    #[test]
    fn raw_non_finite_pixel_is_located_in_image_coordinates() {
        let spec: RawSpec = "3x2:f32".parse().unwrap();
        let mut bytes = Vec::new();
        for i in 0..6 {
            let v = if i == 4 { f32::NAN } else { 1.0 };
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        // Element 4: row 1, column 1 in row-major order; row 0, column 2 scan-line-major.
        match decode_raw(&bytes, spec, Endian::Little, Layout::RowMajor) {
            Err(ImageError::NonFinite { row: 1, col: 1, .. }) => {}
            other => panic!("{other:?}"),
        }
        match decode_raw(&bytes, spec, Endian::Little, Layout::ScanLineMajor) {
            Err(ImageError::NonFinite { row: 0, col: 2, .. }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn raw_of_the_wrong_length_is_rejected() {
        let spec: RawSpec = "2x2:u16".parse().unwrap();
        assert!(matches!(
            decode_raw(&[0; 7], spec, Endian::Little, Layout::RowMajor),
            Err(ImageError::RawSize { .. })
        ));
    }

    #[test]
    fn png_header_claiming_more_than_the_file_can_hold_is_rejected_before_allocating() {
        // A valid 1x1 greyscale PNG whose IHDR is rewritten to 256 x 100000 (CRC fixed): 25.6 MB
        // of pixels cannot come out of a file of a few dozen bytes.
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, 1, 1);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            enc.write_header().unwrap().write_image_data(&[0]).unwrap();
        }
        let ihdr = 8 + 8; // signature, length + type
        bytes.splice(ihdr..ihdr + 8, [0, 0, 1, 0, 0x00, 0x01, 0x86, 0xa0]);
        let crc = crc32(bytes.get(12..ihdr + 13).unwrap());
        bytes.splice(ihdr + 13..ihdr + 17, crc.to_be_bytes());
        // Without a row cap the implausibility check still refuses it; with the default cap
        // the row count alone does.
        let r = decode_png_capped(&bytes, usize::MAX);
        assert!(matches!(r, Err(ImageError::PngImplausible { cols: 256, rows: 100_000, .. })), "{r:?}");
        assert!(matches!(decode_png(&bytes), Err(ImageError::TooManyRows { rows: 100_000, .. })));
    }

    /// CRC-32 (ISO-HDLC) as PNG uses it, bitwise: an oracle independent of the png crate.
    fn crc32(data: &[u8]) -> u32 {
        let mut crc = 0xffff_ffffu32;
        for &b in data {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
            }
        }
        !crc
    }

    #[test]
    fn a_png_declaring_more_rows_than_the_cap_is_refused_before_decoding() {
        // A valid, highly compressible 256 x 20000 PNG (5 MB of pixels in a few kB).
        let (cols, rows) = (256u32, 20_000u32);
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, cols, rows);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&vec![0u8; (cols * rows) as usize]).unwrap();
        }
        assert!(out.len() < 100_000, "{} bytes", out.len());
        let e = decode_image(&out).unwrap_err();
        assert!(matches!(e, ImageError::TooManyRows { rows: 20_000, max_rows: MAX_ROWS }), "{e}");
        // The same file decodes under a cap that admits it.
        let f = decode_image_capped(&out, 20_000).unwrap();
        assert_eq!((f.rows, f.cols), (20_000, 256));
        // A PGM is refused on its header too.
        let mut pgm = b"P5 4 9000 255\n".to_vec();
        pgm.extend(vec![0u8; 4 * 9000]);
        assert!(matches!(decode_image(&pgm), Err(ImageError::TooManyRows { rows: 9000, .. })));
    }
}
