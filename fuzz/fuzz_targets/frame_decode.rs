//! Fuzz target `frame_decode`: the frame file decoders of `contactus_images::image_io` —
//! `decode_image` / `decode_image_capped` (PGM and PNG by signature) on the whole input, and
//! `decode_raw` on the input after a 4-byte prefix that picks the raw specification
//! (`WxH:TYPE`, parsed as `--raw` is, by `RawSpec::from_str`), byte order and layout.
//!
//! Checks: nothing panics; an accepted image has `1..=MAX_COLUMNS` columns, `1..=MAX_ROWS`
//! rows, `rows * cols` pixels, a format that matches its pixel type, and is accepted by
//! `contactus_core::FrameView::new` and its column profile (what the host decodes, the core
//! takes); the row cap holds and does not change an accepted frame; a raw frame is accepted
//! exactly when its length is `byte_len` and (f32) every pixel is finite, holds exactly the
//! pixels an independent decode of the bytes gives, and a non-finite pixel is reported at the
//! row and column where the first one is.
#![no_main]

use contactus_images::image_io::{
    Endian, Format, Frame, ImageError, MAX_ROWS, PixelType, Pixels, RawSpec, decode_image,
    decode_image_capped, decode_raw,
};
use contactus_core::frame::MAX_COLUMNS;
use contactus_core::{FrameView, Layout};
use libfuzzer_sys::fuzz_target;

/// The frame is well-formed and the core takes it.
fn check_frame(f: &Frame<'_>) {
    assert!(f.rows >= 1 && f.cols >= 1 && f.cols <= MAX_COLUMNS, "{}x{}", f.cols, f.rows);
    let n = f.rows.checked_mul(f.cols).expect("rows * cols fits");
    match (&f.pixels, f.format) {
        (Pixels::U8(p), Format::Pgm8 | Format::Png8 | Format::Raw(PixelType::U8)) => {
            assert_eq!(p.len(), n);
            FrameView::new(p, f.rows, f.cols, f.layout).unwrap().profile().unwrap();
        }
        (Pixels::U16(p), Format::Pgm16 | Format::Png16 | Format::Raw(PixelType::U16)) => {
            assert_eq!(p.len(), n);
            FrameView::new(p, f.rows, f.cols, f.layout).unwrap().profile().unwrap();
        }
        (Pixels::F32(p), Format::Raw(PixelType::F32)) => {
            assert_eq!(p.len(), n);
            assert!(p.iter().all(|v| v.is_finite()));
            FrameView::new(p, f.rows, f.cols, f.layout).unwrap().profile().unwrap();
        }
        (p, format) => panic!("format {format:?} with pixels {:?}", core::mem::discriminant(p)),
    }
}

fn images(data: &[u8]) {
    let full = decode_image(data);
    if let Ok(f) = &full {
        check_frame(f);
        assert!(f.rows <= MAX_ROWS);
        assert_eq!(f.layout, Layout::RowMajor);
    }
    let cap = usize::from(data.last().copied().unwrap_or(0)) + 1;
    match (decode_image_capped(data, cap), &full) {
        (Ok(c), Ok(f)) => {
            assert!(c.rows <= cap);
            assert_eq!(&c, f, "the cap changed an accepted frame");
        }
        (Ok(c), Err(e)) => {
            panic!("capped decode accepted {}x{} that the default cap rejects: {e}", c.cols, c.rows)
        }
        (Err(ImageError::TooManyRows { rows, max_rows }), Ok(f)) => {
            assert_eq!((rows, max_rows), (f.rows, cap));
            assert!(f.rows > cap);
        }
        (Err(e), Ok(f)) => panic!("capped decode of {}x{} (cap {cap}) failed: {e}", f.cols, f.rows),
        (Err(_), Err(_)) => {}
    }
}

fn raw(data: &[u8]) {
    let [b0, b1, b2, b3, body @ ..] = data else { return };
    let pixel = match b0 % 3 {
        0 => PixelType::U8,
        1 => PixelType::U16,
        _ => PixelType::F32,
    };
    let endian = if b0 & 0x04 != 0 { Endian::Big } else { Endian::Little };
    let layout = if b0 & 0x08 != 0 { Layout::ScanLineMajor } else { Layout::RowMajor };
    // Mostly 1..=256 columns; sometimes 0 or beyond MAX_COLUMNS (must be refused by the spec).
    let cols = if b0 & 0x10 != 0 { usize::from(*b1) * 3 } else { usize::from(*b1) + 1 };
    let size = match pixel {
        PixelType::U8 => 1,
        PixelType::U16 => 2,
        PixelType::F32 => 4,
    };
    // Mostly the rows the body holds (a well-sized buffer), else rows from the prefix.
    let rows = if b0 & 0x20 == 0 && cols > 0 {
        body.len() / (cols * size)
    } else {
        usize::from(u16::from_le_bytes([*b2, *b3]))
    };
    let body = if b0 & 0x40 == 0 { body.get(..rows * cols * size).unwrap_or(body) } else { body };
    let text = format!("{cols}x{rows}:{}", pixel.name());
    let spec: RawSpec = match text.parse() {
        Ok(s) => s,
        Err(_) => {
            assert!(cols == 0 || rows == 0 || cols > MAX_COLUMNS, "{text} refused");
            return;
        }
    };
    assert_eq!((spec.cols, spec.rows, spec.pixel, spec.byte_len), (cols, rows, pixel, cols * rows * size));

    // An independent decode of the bytes.
    let exact = body.len() == spec.byte_len;
    let words: Vec<u32> = body
        .chunks_exact(size)
        .map(|c| {
            let mut b = [0u8; 4];
            b[..size].copy_from_slice(c);
            if endian == Endian::Big {
                b[..size].reverse();
            }
            u32::from_le_bytes(b)
        })
        .collect();
    let first_bad = (pixel == PixelType::F32)
        .then(|| words.iter().position(|w| !f32::from_bits(*w).is_finite()))
        .flatten();

    match decode_raw(body, spec, endian, layout) {
        Ok(f) => {
            assert!(exact && first_bad.is_none());
            check_frame(&f);
            assert_eq!((f.rows, f.cols, f.layout), (rows, cols, layout));
            match &f.pixels {
                Pixels::U8(p) => assert_eq!(&p[..], body),
                Pixels::U16(p) => assert!(p.iter().zip(&words).all(|(a, b)| u32::from(*a) == *b)),
                Pixels::F32(p) => assert!(p.iter().zip(&words).all(|(a, b)| a.to_bits() == *b)),
            }
        }
        Err(ImageError::RawSize { expected, .. }) => {
            assert!(!exact);
            assert_eq!(expected, spec.byte_len);
        }
        Err(ImageError::NonFinite { row, col, value }) => {
            assert!(exact);
            let i = first_bad.expect("a non-finite pixel exists");
            let at = match layout {
                Layout::RowMajor => row * cols + col,
                Layout::ScanLineMajor => col * rows + row,
            };
            assert!(row < rows && col < cols, "({row}, {col}) outside {cols}x{rows}");
            assert_eq!(at, i, "reported ({row}, {col}) but the first non-finite pixel is {i}");
            assert_eq!(value.to_bits(), words[i]);
        }
        Err(e) => panic!("decode_raw: unexpected error {e}"),
    }
}

fuzz_target!(|data: &[u8]| {
    images(data);
    raw(data);
});
