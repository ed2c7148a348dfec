//! Contact-conditioned force/torque tare (method.md §6).
//!
//! While the image says "no contact" (`S_c = 0`) every 1 kHz wrench sample enters a ring
//! buffer of `window` samples (a full buffer overwrites its oldest sample). At the onset
//! `S_c: 0 -> 1` the newest `discard` samples are dropped (they may already hold the contact
//! onset, the image being late) and the offset becomes the mean of the rest; with
//! `discard` samples or fewer the previous offset stays. The buffer is then emptied. After
//! contact is lost, collection resumes once `settle` seconds have passed.
//!
//! The onset costs one pass over at most `window` samples; every other cycle is O(1).

use crate::config::TareParams;
use crate::types::Vec6;

/// Largest supported window.
pub const TARE_CAPACITY: usize = 1000;

/// Where the tare is in its cycle.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TarePhase {
    /// Out of contact, sampling.
    Collecting,
    /// In contact: the offset is fixed.
    InContact,
    /// Contact lost at the given time; sampling resumes after `settle`.
    Settling {
        /// Loop time of the contact loss, s.
        since: f64,
    },
}

/// Ring-buffer tare.
#[derive(Clone, Debug)]
pub struct Tare {
    buf: [[f64; 6]; TARE_CAPACITY],
    head: usize,
    len: usize,
    offset: Vec6,
    phase: TarePhase,
    tares: u32,
}

impl Tare {
    /// A tare with the configured initial offset, collecting.
    #[must_use]
    pub fn new(params: &TareParams) -> Self {
        Self {
            buf: [[0.0; 6]; TARE_CAPACITY],
            head: 0,
            len: 0,
            offset: Vec6::from(params.initial),
            phase: TarePhase::Collecting,
            tares: 0,
        }
    }

    /// Current offset `[f; m]` (same frame as the samples).
    #[must_use]
    pub fn offset(&self) -> Vec6 {
        self.offset
    }

    /// Current phase.
    #[must_use]
    pub fn phase(&self) -> TarePhase {
        self.phase
    }

    /// Samples currently buffered.
    #[must_use]
    pub fn buffered(&self) -> usize {
        self.len
    }

    /// How many times a new offset was taken.
    #[must_use]
    pub fn tare_count(&self) -> u32 {
        self.tares
    }

    /// Feeds one cycle: the raw wrench sample, the image contact state and the loop time.
    /// Non-finite samples are never buffered. Returns the offset to subtract this cycle.
    pub fn update(&mut self, params: &TareParams, sample: &Vec6, contact: bool, t: f64) -> Vec6 {
        let window = params.window.clamp(1, TARE_CAPACITY);
        match (self.phase, contact) {
            (TarePhase::Collecting, false) => self.push(sample, window),
            (TarePhase::Collecting, true) | (TarePhase::Settling { .. }, true) => self.onset(params),
            (TarePhase::InContact, false) => self.phase = TarePhase::Settling { since: t },
            (TarePhase::InContact, true) => {}
            (TarePhase::Settling { since }, false) => {
                if t - since >= params.settle || !(t - since).is_finite() {
                    self.phase = TarePhase::Collecting;
                    self.push(sample, window);
                }
            }
        }
        self.offset
    }

    fn push(&mut self, sample: &Vec6, window: usize) {
        if !sample.iter().all(|v| v.is_finite()) {
            return;
        }
        if let Some(slot) = self.buf.get_mut(self.head) {
            for (s, v) in slot.iter_mut().zip(sample.iter()) {
                *s = *v;
            }
        }
        self.head = (self.head + 1) % window;
        self.len = (self.len + 1).min(window);
    }

    fn onset(&mut self, params: &TareParams) {
        let window = params.window.clamp(1, TARE_CAPACITY);
        // Parameters come per call: never trust `len` or `head` beyond the current window.
        let len = self.len.min(window);
        if len > params.discard {
            let keep = len - params.discard;
            // The oldest sample sits at head - len (mod window).
            let start = (self.head % window + window - len) % window;
            let mut sum = [0.0f64; 6];
            for i in 0..keep {
                if let Some(s) = self.buf.get((start + i) % window) {
                    for (a, v) in sum.iter_mut().zip(s.iter()) {
                        *a += *v;
                    }
                }
            }
            self.offset = Vec6::from(sum) / keep as f64;
            self.tares = self.tares.wrapping_add(1);
        }
        self.len = 0;
        self.head = 0;
        self.phase = TarePhase::InContact;
    }
}
