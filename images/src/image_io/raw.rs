//! Raw frames: `cols x rows` pixels of one type without a header (`--raw WxH:TYPE`).

use std::borrow::Cow;
use std::fmt;
use std::str::FromStr;

use contactus_core::Layout;
use contactus_core::frame::MAX_COLUMNS;

use super::{Endian, Format, FoundSize, Frame, ImageError, MAX_FILE_BYTES, PixelType, Pixels, position};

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
    use crate::image_io::*;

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
}
