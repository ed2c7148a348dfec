//! Greyscale PNG frames (8 and 16 bit), decoded with the `png` crate; sizes checked on the header
//! before anything is allocated.

use std::borrow::Cow;

use contactus_core::Layout;
use contactus_core::frame::MAX_COLUMNS;

use super::{DEFLATE_MAX_RATIO, Format, Frame, ImageError, MAX_FILE_BYTES, MAX_ROWS, Pixels};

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
    let mut decoder = ::png::Decoder::new(bytes);
    decoder.set_transformations(::png::Transformations::IDENTITY);
    let mut reader = decoder.read_info()?;
    let info = reader.info();
    let sample_size = match (info.color_type, info.bit_depth) {
        (::png::ColorType::Grayscale, ::png::BitDepth::Eight) => 1,
        (::png::ColorType::Grayscale, ::png::BitDepth::Sixteen) => 2,
        (::png::ColorType::Grayscale, depth) => {
            return Err(ImageError::Unsupported(format!(
                "{}-bit greyscale PNG; only 8- and 16-bit greyscale is read",
                depth as u8
            )));
        }
        (::png::ColorType::GrayscaleAlpha, _) => {
            return Err(ImageError::Unsupported("greyscale PNG with an alpha channel".into()));
        }
        (::png::ColorType::Rgb, _) => {
            return Err(ImageError::Unsupported("colour (RGB) PNG; expected a greyscale frame".into()));
        }
        (::png::ColorType::Rgba, _) => {
            return Err(ImageError::Unsupported("colour (RGBA) PNG; expected a greyscale frame".into()));
        }
        (::png::ColorType::Indexed, _) => {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image_io::*;

    #[test]
    fn png_header_claiming_more_than_the_file_can_hold_is_rejected_before_allocating() {
        // A valid 1x1 greyscale PNG whose IHDR is rewritten to 256 x 100000 (CRC fixed): 25.6 MB
        // of pixels cannot come out of a file of a few dozen bytes.
        let mut bytes = Vec::new();
        {
            let mut enc = ::png::Encoder::new(&mut bytes, 1, 1);
            enc.set_color(::png::ColorType::Grayscale);
            enc.set_depth(::png::BitDepth::Eight);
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
            let mut enc = ::png::Encoder::new(&mut out, cols, rows);
            enc.set_color(::png::ColorType::Grayscale);
            enc.set_depth(::png::BitDepth::Eight);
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
