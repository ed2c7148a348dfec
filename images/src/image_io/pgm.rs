//! Binary PGM (`P5`) frames, per the Netpbm specification (the rules are in the parent module's
//! header).

use std::borrow::Cow;

use contactus_core::Layout;
use contactus_core::frame::MAX_COLUMNS;

use super::{Format, Frame, ImageError, Pixels, position};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image_io::*;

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
}
