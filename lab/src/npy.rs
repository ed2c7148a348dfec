//! NumPy `.npy` files (format version 1.0), written for the side-by-side harness's Python
//! references (`tools/perf/`: `numpy.load` reads them as they are).
//!
//! ```text
//! \x93NUMPY  01 00  LEN (u16, little-endian)  HEADER  data
//! HEADER = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }" padded with spaces
//!          and ended by '\n' so that 10 + LEN is a multiple of 64
//! ```
//!
//! Data in C order (the last index fastest), little-endian.

use std::path::Path;

/// Element types: their NumPy `descr` and their little-endian bytes.
pub trait Element: Copy {
    /// The NumPy type string.
    const DESCR: &'static str;
    /// Appends the value's little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
}

impl Element for u8 {
    const DESCR: &'static str = "|u1";
    fn put(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}

impl Element for f32 {
    const DESCR: &'static str = "<f4";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl Element for f64 {
    const DESCR: &'static str = "<f8";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

/// The bytes of a `.npy` file holding `data` with `shape` (C order).
///
/// # Errors
/// When `data` does not hold `shape`'s number of elements.
pub fn encode<T: Element>(shape: &[usize], data: &[T]) -> Result<Vec<u8>, String> {
    let count: usize = shape.iter().product();
    if count != data.len() {
        return Err(format!("npy: shape {shape:?} holds {count} elements, {} given", data.len()));
    }
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let tuple = if dims.len() == 1 { format!("{},", dims.concat()) } else { dims.join(", ") };
    let mut header = format!("{{'descr': '{}', 'fortran_order': False, 'shape': ({tuple}), }}", T::DESCR);
    // Magic (6), version (2), length (2), the header and its newline: a multiple of 64 bytes.
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let len = u16::try_from(header.len()).map_err(|_| "npy: header too long".to_string())?;
    let mut out = Vec::with_capacity(10 + header.len() + size_of_val(data));
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for &v in data {
        v.put(&mut out);
    }
    Ok(out)
}

/// Writes [`encode`]'s bytes to `path`.
///
/// # Errors
/// [`encode`]'s, or the file's.
pub fn write<T: Element>(path: &Path, shape: &[usize], data: &[T]) -> Result<(), String> {
    let bytes = encode(shape, data)?;
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_two_by_one_f64_array_is_numpys_exact_bytes() {
        // What numpy.save writes for np.array([[1.0], [-2.0]]) (numpy 2.4: 144 bytes).
        let bytes = encode(&[2, 1], &[1.0f64, -2.0]).unwrap();
        let mut expected = b"\x93NUMPY\x01\x00\x76\x00".to_vec();
        let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 1), }";
        expected.extend_from_slice(header.as_bytes());
        expected.extend(std::iter::repeat_n(b' ', 118 - header.len() - 1));
        expected.push(b'\n');
        expected.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0xf0, 0x3f, 0, 0, 0, 0, 0, 0, 0, 0xc0]);
        assert_eq!(bytes, expected);
        assert_eq!((10 + 118) % 64, 0);
    }

    #[test]
    fn a_one_dimensional_shape_has_the_trailing_comma_and_a_wrong_count_is_refused() {
        let bytes = encode(&[3], &[7u8, 8, 9]).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("'descr': '|u1', 'fortran_order': False, 'shape': (3,), }"), "{text}");
        // 10 + 57 header bytes + '\n' is past 64: the header block is padded to 128.
        assert_eq!(bytes.len(), 128 + 3);
        assert_eq!(&bytes[128..], &[7, 8, 9]);
        assert!(encode(&[2, 2], &[1u8, 2, 3]).is_err());
    }
}
