//! The records' postcard bytes are exactly those written in docs/records.md, and a
//! `CycleRecord` decodes back (the real-time thread -> log writer path).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::CycleRecord;
use contactus_core::cycle::CYCLE_RECORD_MAX_BYTES;
use contactus_core::record::{Localization, Measurement, Telemetry, encode_measurement, encode_telemetry};
use contactus_core::safety::Fault;

#[test]
fn measurement_bytes_match_the_spec() {
    let m = Measurement {
        t: 1.5,
        seq: 300,
        peak: 12844.0,
        contact: true,
        loc: Some(Localization { a: 0.75, b: 56.5, residual: 0.125, valid: 100, theta: -0.0625 }),
    };
    let mut buf = [0u8; contactus_core::record::MEASUREMENT_MAX_BYTES];
    let bytes = encode_measurement(&m, &mut buf).unwrap().to_vec();
    let expected: Vec<u8> = [
        &[0, 0, 0, 0, 0, 0, 0xF8, 0x3F][..],
        &[0xAC, 0x02],
        &[0, 0, 0, 0, 0, 0x16, 0xC9, 0x40],
        &[0x01, 0x01],
        &[0, 0, 0, 0, 0, 0, 0xE8, 0x3F],
        &[0, 0, 0, 0, 0, 0x40, 0x4C, 0x40],
        &[0, 0, 0, 0, 0, 0, 0xC0, 0x3F],
        &[0x64],
        &[0, 0, 0, 0, 0, 0, 0xB0, 0xBF],
    ]
    .concat();
    assert_eq!(bytes.len(), 53);
    assert_eq!(bytes, expected);
    let back: Measurement = postcard::from_bytes(&bytes).unwrap();
    assert_eq!(back, m);

    let off = Measurement { contact: false, loc: None, ..m };
    let bytes = encode_measurement(&off, &mut buf).unwrap().to_vec();
    assert_eq!(&bytes[bytes.len() - 2..], &[0, 0]);
    assert_eq!(bytes.len(), 8 + 2 + 8 + 2);
}

/// The `Telemetry` of the worked example in docs/records.md: all numbers zero except
/// `t = 1.5` and `tau[6] = -0.0625`, `contact = true`, `fault = Some(ForceLimit)`.
fn telemetry_example() -> Telemetry {
    let mut tau = [0.0; 7];
    tau[6] = -0.0625;
    Telemetry {
        t: 1.5,
        theta: 0.0,
        theta_dot: 0.0,
        weight: 0.0,
        contact: true,
        stale: false,
        o_p_c: [0.0; 3],
        x_p: [0.0; 3],
        x_r: [0.0; 3],
        o_f_tared: [0.0; 6],
        tau,
        fault: Some(Fault::ForceLimit),
    }
}

#[test]
fn telemetry_bytes_match_the_spec() {
    let t = telemetry_example();
    let mut buf = [0u8; contactus_core::record::TELEMETRY_MAX_BYTES];
    let bytes = encode_telemetry(&t, &mut buf).unwrap().to_vec();
    let mut expected = vec![0, 0, 0, 0, 0, 0, 0xF8, 0x3F];
    expected.extend([0u8; 24]);
    expected.extend([1, 0]);
    expected.extend([0u8; 168]);
    expected.extend([0, 0, 0, 0, 0, 0, 0xB0, 0xBF]);
    expected.extend([1, 3]);
    assert_eq!(bytes.len(), 212);
    assert_eq!(bytes, expected);
    let none = Telemetry { fault: None, ..t };
    assert_eq!(encode_telemetry(&none, &mut buf).unwrap().len(), 211);
}

#[test]
fn cycle_record_bytes_match_the_spec_and_decode_back() {
    let r = CycleRecord {
        cycle: 300,
        elapsed: 0.25,
        success_rate: 1.0,
        o_p_d: [0.5, 0.0, 0.25],
        tel: telemetry_example(),
    };
    let mut buf = [0u8; CYCLE_RECORD_MAX_BYTES];
    let bytes = r.encode(&mut buf).unwrap().to_vec();
    let mut expected = vec![0xAC, 0x02];
    for v in [0.25f64, 1.0, 0.5, 0.0, 0.25] {
        expected.extend(v.to_le_bytes());
    }
    // The Telemetry example of docs/records.md, written out.
    expected.extend([0, 0, 0, 0, 0, 0, 0xF8, 0x3F]);
    expected.extend([0u8; 24]);
    expected.extend([1, 0]);
    expected.extend([0u8; 168]);
    expected.extend([0, 0, 0, 0, 0, 0, 0xB0, 0xBF]);
    expected.extend([1, 3]);
    assert_eq!(bytes.len(), 254);
    assert_eq!(bytes, expected);
    assert_eq!(CycleRecord::decode(&bytes).unwrap(), r);
}

#[test]
fn the_largest_cycle_record_fits_the_bound() {
    let big = CycleRecord {
        cycle: u64::MAX,
        elapsed: f64::MAX,
        success_rate: 1.0,
        o_p_d: [f64::MAX; 3],
        tel: Telemetry { fault: Some(Fault::RawForceLimit), ..telemetry_example() },
    };
    let mut buf = [0u8; CYCLE_RECORD_MAX_BYTES];
    let n = big.encode(&mut buf).unwrap().len();
    assert!(n <= CYCLE_RECORD_MAX_BYTES, "{n}");
    assert_eq!(n, 10 + 5 * 8 + 212);
    assert!(CycleRecord::decode(&buf[..n - 1]).is_err(), "a truncated record is an error");
}

/// The input record of the worked example in docs/records.md ("Input records"): cycle 1, the
/// state all zero except `t = 1.5`, success rate 1, `tau[6] = -0.0625`, stop and finish set,
/// two measurements drained.
#[test]
fn input_record_bytes_match_the_spec_and_parse_back() {
    use contactus_core::controller::{ROBOT_INPUT_LEN, RobotInput};
    use contactus_core::record::{INPUT_RECORD_BYTES, InputRecord};
    let mut state = [0.0; ROBOT_INPUT_LEN];
    state[0] = 1.5;
    let mut tau = [0.0; 7];
    tau[6] = -0.0625;
    let r = InputRecord {
        cycle: 1,
        input: RobotInput::from_array(&state),
        success_rate: 1.0,
        stop: true,
        drained: 2,
        finish: true,
        tau,
    };
    let bytes = r.to_bytes();
    assert_eq!(INPUT_RECORD_BYTES, 730);
    let mut expected = vec![0u8; 730];
    expected[0] = 0x01; // cycle 1, u64 LE
    expected[8 + 6..8 + 8].copy_from_slice(&[0xF8, 0x3F]); // t = 1.5
    expected[664 + 6..664 + 8].copy_from_slice(&[0xF0, 0x3F]); // success rate 1.0
    expected[720 + 6..720 + 8].copy_from_slice(&[0xB0, 0xBF]); // tau[6] = -0.0625 at 672 + 6 * 8
    expected[728] = 0x03; // flags: stop | finish << 1
    expected[729] = 0x02; // drained
    assert_eq!(bytes.to_vec(), expected);
    assert_eq!(InputRecord::from_bytes(&bytes), Some(r));
    assert_eq!(InputRecord::from_bytes(&bytes[..729]), None);
    let only_stop = InputRecord { finish: false, ..r };
    assert_eq!(only_stop.to_bytes()[728], 0x01);
}
