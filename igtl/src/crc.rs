//! CRC-64 of an OpenIGTLink body: ECMA-182 polynomial `0x42F0E1EBA9EA3693`, initial value 0,
//! not reflected (MSB first), no final XOR.
//!
//! This is the parameter set catalogued as `CRC-64/ECMA-182`; its check value (the CRC of the
//! ASCII bytes `123456789`) is `0x6C40DF5F0B497347`. A CRC field of 0 in a header means the
//! sender did not compute one ("not checked").

/// The generator polynomial without its x^64 term.
pub const POLY: u64 = 0x42F0_E1EB_A9EA_3693;

const TABLE: [u64; 256] = build_table();

// `i < 256` indexes a 256-entry table: cannot go out of bounds.
#[allow(clippy::indexing_slicing)]
const fn build_table() -> [u64; 256] {
    let mut table = [0u64; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u64) << 56;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & (1 << 63) != 0 { (crc << 1) ^ POLY } else { crc << 1 };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// CRC-64/ECMA-182 of `data`.
#[must_use]
pub fn crc64(data: &[u8]) -> u64 {
    update(0, data)
}

/// Continues a CRC-64/ECMA-182 computation (start with 0) over more bytes.
#[must_use]
// A `u8` index into a 256-entry table cannot go out of bounds.
#[allow(clippy::indexing_slicing)]
pub fn update(mut crc: u64, data: &[u8]) -> u64 {
    for &byte in data {
        let index = ((crc >> 56) as u8) ^ byte;
        crc = (crc << 8) ^ TABLE[usize::from(index)];
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit-at-a-time reference, independent of the table.
    fn crc64_bitwise(data: &[u8]) -> u64 {
        let mut crc = 0u64;
        for &byte in data {
            crc ^= u64::from(byte) << 56;
            for _ in 0..8 {
                crc = if crc & (1 << 63) != 0 { (crc << 1) ^ POLY } else { crc << 1 };
            }
        }
        crc
    }

    #[test]
    fn check_value_of_the_catalogued_parameter_set() {
        assert_eq!(crc64(b"123456789"), 0x6C40_DF5F_0B49_7347);
    }

    #[test]
    fn table_driven_crc_equals_the_bitwise_reference() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
        for len in [0, 1, 2, 7, 8, 9, 255, 1000] {
            assert_eq!(crc64(&data[..len]), crc64_bitwise(&data[..len]), "len {len}");
        }
        assert_eq!(crc64(&[]), 0);
    }

    #[test]
    fn incremental_update_equals_one_shot() {
        let data = b"OpenIGTLink body bytes";
        let (a, b) = data.split_at(5);
        assert_eq!(update(update(0, a), b), crc64(data));
    }
}
