//! The tare against an independent reference: a plain ring buffer of exactly `window` slots
//! whose onset mean sums its samples one by one, oldest first. With the same parameters on
//! every call, every cycle's offset must agree within the two sums' rounding: the tare sums in
//! blocks, and each of the two sums of `keep` terms is within `(keep - 1) eps/2 sum |f_i|` of
//! the exact one, so the means differ by at most `(keep - 1) eps mean |f_i|`.

use contactus_core::config::{Params, TareParams};
use contactus_core::tare::{TARE_CAPACITY, Tare};
use contactus_core::types::Vec6;
use proptest::prelude::*;

/// The reference: `window` slots, `head` the next write, `len` the filled count.
struct RingTare {
    buf: Vec<[f64; 6]>,
    head: usize,
    len: usize,
    offset: Vec6,
    /// Per component, `(keep - 1) eps mean |f_i|` of the last onset mean (0 before).
    tolerance: Vec6,
    collecting: bool,
    in_contact: bool,
    since: f64,
}

impl RingTare {
    fn new(p: &TareParams) -> Self {
        let window = p.window.clamp(1, TARE_CAPACITY);
        Self {
            buf: vec![[0.0; 6]; window],
            head: 0,
            len: 0,
            offset: Vec6::from(p.initial),
            tolerance: Vec6::zeros(),
            collecting: true,
            in_contact: false,
            since: 0.0,
        }
    }

    fn push(&mut self, s: &Vec6) {
        if !s.iter().all(|v| v.is_finite()) {
            return;
        }
        let window = self.buf.len();
        self.buf[self.head] = (*s).into();
        self.head = (self.head + 1) % window;
        self.len = (self.len + 1).min(window);
    }

    fn onset(&mut self, p: &TareParams) {
        let window = self.buf.len();
        if self.len > p.discard {
            let keep = self.len - p.discard;
            let start = (self.head + window - self.len) % window;
            let mut sum = [0.0f64; 6];
            let mut abs = [0.0f64; 6];
            for i in 0..keep {
                for ((a, m), v) in
                    sum.iter_mut().zip(abs.iter_mut()).zip(self.buf[(start + i) % window].iter())
                {
                    *a += *v;
                    *m += v.abs();
                }
            }
            self.offset = Vec6::from(sum) / keep as f64;
            self.tolerance = Vec6::from(abs) / keep as f64 * ((keep - 1) as f64 * f64::EPSILON);
        }
        self.len = 0;
        self.head = 0;
        self.collecting = false;
        self.in_contact = true;
    }

    fn update(&mut self, p: &TareParams, s: &Vec6, contact: bool, t: f64) -> Vec6 {
        if contact {
            if !self.in_contact {
                self.onset(p);
            }
        } else if self.in_contact {
            self.in_contact = false;
            self.since = t;
        } else if self.collecting {
            self.push(s);
        } else if t - self.since >= p.settle || !(t - self.since).is_finite() {
            self.collecting = true;
            self.push(s);
        }
        self.offset
    }
}

fn wrench() -> impl Strategy<Value = Vec6> {
    prop_oneof![
        20 => prop::array::uniform6(-80.0f64..80.0).prop_map(Vec6::from),
        1 => Just(Vec6::repeat(f64::NAN)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn every_offset_equals_the_plain_ring_buffers_one_by_one_mean_within_its_rounding(
        window in 2usize..=TARE_CAPACITY,
        discard_frac in 0.0f64..1.0,
        // (contact, samples in that phase)
        phases in prop::collection::vec((any::<bool>(), 1usize..2500), 1..8),
        samples in prop::collection::vec(wrench(), 64),
    ) {
        let discard = ((window - 1) as f64 * discard_frac) as usize;
        let p = TareParams { window, discard, settle: 0.05, ..Params::paper().tare };
        let mut tare = Tare::new(&p);
        let mut reference = RingTare::new(&p);
        let mut k = 0usize;
        for (contact, n) in phases {
            for _ in 0..n {
                let t = k as f64 * 1e-3;
                // Shift each sample by a cycle-dependent amount so no two are alike.
                let s = samples[k % samples.len()] + Vec6::repeat(k as f64 * 1e-3);
                let got = tare.update(&p, &s, contact, t);
                let want = reference.update(&p, &s, contact, t);
                for ((g, w), tol) in got.iter().zip(want.iter()).zip(reference.tolerance.iter()) {
                    prop_assert!((g - w).abs() <= *tol, "cycle {}: {} against {} (tolerance {})", k, g, w, tol);
                }
                prop_assert_eq!(tare.buffered(), reference.len, "cycle {}", k);
                k += 1;
            }
        }
    }
}
