//! The loop body's `CycleRecord` postcard bytes are exactly those written in docs/records.md,
//! and they decode back to the record (the real-time thread -> log writer path).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::CycleRecord;
use contactus_core::cycle::CYCLE_RECORD_MAX_BYTES;
use contactus_core::record::Telemetry;
use contactus_core::safety::Fault;

fn telemetry() -> Telemetry {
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
fn cycle_record_bytes_match_the_spec_and_decode_back() {
    let r = CycleRecord {
        cycle: 300,
        elapsed: 0.25,
        success_rate: 1.0,
        o_p_d: [0.5, 0.0, 0.25],
        tel: telemetry(),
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
        tel: Telemetry { fault: Some(Fault::RawForceLimit), ..telemetry() },
    };
    let mut buf = [0u8; CYCLE_RECORD_MAX_BYTES];
    let n = big.encode(&mut buf).unwrap().len();
    assert!(n <= CYCLE_RECORD_MAX_BYTES, "{n}");
    assert_eq!(n, 10 + 5 * 8 + 212);
    assert!(CycleRecord::decode(&buf[..n - 1]).is_err(), "a truncated record is an error");
}
