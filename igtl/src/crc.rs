//! CRC-64 of an OpenIGTLink body: ECMA-182 polynomial `0x42F0E1EBA9EA3693`, initial value 0,
//! not reflected (MSB first), no final XOR.
//!
//! This is the parameter set catalogued as `CRC-64/ECMA-182`; its check value (the CRC of the
//! ASCII bytes `123456789`) is `0x6C40DF5F0B497347`. A CRC field of 0 in a header means the
//! sender did not compute one ("not checked").

/// The generator polynomial without its x^64 term.
pub const POLY: u64 = 0x42F0_E1EB_A9EA_3693;

/// The `crc` crate's table-driven engine for the catalogued `CRC-64/ECMA-182` parameter set
/// (the tests check its parameters against the ones above).
static CRC64: crc::Crc<u64> = crc::Crc::<u64>::new(&crc::CRC_64_ECMA_182);

/// CRC-64/ECMA-182 of `data`.
#[must_use]
pub fn crc64(data: &[u8]) -> u64 {
    CRC64.checksum(data)
}

/// Continues a CRC-64/ECMA-182 computation (start with 0) over more bytes.
///
/// With initial value 0, no reflection and no final XOR, the CRC register is the CRC itself,
/// so a previous result is a valid starting register.
#[must_use]
pub fn update(crc: u64, data: &[u8]) -> u64 {
    let mut digest = CRC64.digest_with_initial(crc);
    digest.update(data);
    digest.finalize()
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
    fn the_crc_crate_parameter_set_is_the_one_openigtlink_uses() {
        let a = &crc::CRC_64_ECMA_182;
        assert_eq!(a.width, 64);
        assert_eq!(a.poly, POLY);
        assert_eq!(a.init, 0);
        assert!(!a.refin);
        assert!(!a.refout);
        assert_eq!(a.xorout, 0);
        assert_eq!(a.check, 0x6C40_DF5F_0B49_7347);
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
