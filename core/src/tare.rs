//! Contact-conditioned force/torque tare (method.md §6).
//!
//! While the image says "no contact" (`S_c = 0`) every 1 kHz wrench sample enters a ring
//! buffer (`heapless::HistoryBuf`) of which the newest `window` samples count (a full window
//! drops its oldest sample). At the onset `S_c: 0 -> 1` the newest `discard` samples are
//! dropped (they may already hold the contact onset, the image being late) and the offset
//! becomes the mean of the rest, summed oldest first; with `discard` samples or fewer the
//! previous offset stays. The buffer is then emptied. After contact is lost, collection
//! resumes once `settle` seconds have passed.
//!
//! The onset costs one pass over at most `window` samples; every other cycle is O(1).

use heapless::HistoryBuf;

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
    /// The latest samples `[f; m]`, up to [`TARE_CAPACITY`]; a full buffer overwrites its
    /// oldest.
    buf: HistoryBuf<[f64; 6], TARE_CAPACITY>,
    /// How many of the newest samples in `buf` are in the window: grows by one per sample
    /// pushed, capped at that call's `window` (so a window shrunk between calls counts only
    /// the newest samples).
    len: usize,
    /// Samples refused (non-finite or beyond `sample_max`) since start.
    rejected: u32,
    offset: Vec6,
    phase: TarePhase,
    tares: u32,
}

impl Tare {
    /// A tare with the configured initial offset, collecting.
    #[must_use]
    pub fn new(params: &TareParams) -> Self {
        Self {
            buf: HistoryBuf::new(),
            len: 0,
            rejected: 0,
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

    /// Samples refused since start: non-finite, or a component beyond `sample_max`.
    #[must_use]
    pub fn rejected(&self) -> u32 {
        self.rejected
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
            (TarePhase::Collecting, false) => self.push(sample, window, params.sample_max),
            (TarePhase::Collecting, true) | (TarePhase::Settling { .. }, true) => self.onset(params),
            (TarePhase::InContact, false) => self.phase = TarePhase::Settling { since: t },
            (TarePhase::InContact, true) => {}
            (TarePhase::Settling { since }, false) => {
                if t - since >= params.settle || !(t - since).is_finite() {
                    self.phase = TarePhase::Collecting;
                    self.push(sample, window, params.sample_max);
                }
            }
        }
        self.offset
    }

    fn push(&mut self, sample: &Vec6, window: usize, sample_max: f64) {
        // Non-finite or out-of-bound samples are not collected: the window's sum stays below
        // TARE_CAPACITY * sample_max and cannot overflow.
        if !sample.iter().all(|v| v.abs() <= sample_max) {
            self.rejected = self.rejected.wrapping_add(1);
            return;
        }
        let mut slot = [0.0f64; 6];
        for (s, v) in slot.iter_mut().zip(sample.iter()) {
            *s = *v;
        }
        self.buf.write(slot);
        self.len = (self.len + 1).min(window);
    }

    fn onset(&mut self, params: &TareParams) {
        let window = params.window.clamp(1, TARE_CAPACITY);
        // Parameters come per call: never trust `len` beyond the current window.
        let len = self.len.min(window);
        if len > params.discard {
            let keep = len - params.discard;
            // The window is the newest `len` samples; sum its oldest `keep`, oldest first, one
            // sample at a time from zero (the summation order of the mean is part of the
            // result: it must not change).
            let older = self.buf.len().saturating_sub(len);
            let mut sum = [0.0f64; 6];
            for s in self.buf.oldest_ordered().skip(older).take(keep) {
                for (a, v) in sum.iter_mut().zip(s.iter()) {
                    *a += *v;
                }
            }
            self.offset = Vec6::from(sum) / keep as f64;
            self.tares = self.tares.wrapping_add(1);
        }
        self.len = 0;
        self.buf.clear();
        self.phase = TarePhase::InContact;
    }
}
