//! Contact-conditioned force/torque tare (method.md §6).
//!
//! While the image says "no contact" (`S_c = 0`) every 1 kHz wrench sample enters a ring
//! buffer of [`TARE_CAPACITY`] samples of which the newest `window` count (a full window
//! drops its oldest sample). At the onset `S_c: 0 -> 1` the newest `discard` samples are
//! dropped (they may already hold the contact onset, the image being late) and the offset
//! becomes the mean of the rest; with `discard` samples or fewer the previous offset stays.
//! The buffer is then emptied. After contact is lost, collection resumes once `settle`
//! seconds have passed.
//!
//! ```text
//! offset = (1 / keep) sum_{i = s}^{s + keep - 1} f_i,  keep = len - discard,  s = N - len
//! ```
//!
//! Work is bounded and small in every cycle: each sample pushed is also added to the sum of
//! its block of [`TARE_BLOCK`] consecutive samples (counted since the buffer was emptied), and
//! the onset's sum is, oldest first, the samples before the first whole block one by one, the
//! sums of the whole blocks, then the samples after the last whole block one by one: at most
//! `2 (TARE_BLOCK - 1) + TARE_CAPACITY / TARE_BLOCK` additions of a 6-vector instead of
//! `keep`. (The sum is grouped, so it is not the one-by-one sum bit for bit; both are within
//! `(keep - 1) eps/2 sum |f_i|` of the exact sum.)

use crate::config::TareParams;
use crate::types::Vec6;

/// Largest supported window.
pub const TARE_CAPACITY: usize = 1000;

/// Samples per block of the onset's grouped sum.
pub const TARE_BLOCK: usize = 25;

/// Block sums kept: every whole block of the newest [`TARE_CAPACITY`] samples.
const BLOCKS: usize = TARE_CAPACITY / TARE_BLOCK + 1;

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
    /// The latest samples `[f; m]`: sample `i` (counted from 0 since the buffer was
    /// emptied) at `i mod TARE_CAPACITY`, so a full buffer overwrites its oldest.
    buf: [[f64; 6]; TARE_CAPACITY],
    /// Samples written since the buffer was emptied.
    written: u64,
    /// `written mod TARE_CAPACITY`: the slot of the next sample.
    slot: usize,
    /// `written mod TARE_BLOCK`: samples in the block being written.
    in_block: usize,
    /// `(written / TARE_BLOCK) mod BLOCKS`: the slot of the block being written.
    block: usize,
    /// Sum of block `j` (samples `j TARE_BLOCK .. (j + 1) TARE_BLOCK`, one by one from zero)
    /// at `j mod BLOCKS`, for every whole block written.
    blocks: [[f64; 6]; BLOCKS],
    /// Sum of the samples of the block being written, one by one from zero.
    open: [f64; 6],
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
            buf: [[0.0; 6]; TARE_CAPACITY],
            written: 0,
            slot: 0,
            in_block: 0,
            block: 0,
            blocks: [[0.0; 6]; BLOCKS],
            open: [0.0; 6],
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
        // The slots advance by counting, not dividing (a 64-bit division is a library call on
        // a 32-bit core).
        if let Some(b) = self.buf.get_mut(self.slot) {
            *b = slot;
        }
        self.slot = next(self.slot, TARE_CAPACITY);
        self.written = self.written.saturating_add(1);
        add(&mut self.open, &slot);
        self.in_block += 1;
        if self.in_block == TARE_BLOCK {
            if let Some(b) = self.blocks.get_mut(self.block) {
                *b = self.open;
            }
            self.block = next(self.block, BLOCKS);
            self.open = [0.0; 6];
            self.in_block = 0;
        }
        self.len = (self.len + 1).min(window);
    }

    /// The sum of samples `from..to` (counted since the buffer was emptied, within its newest
    /// [`TARE_CAPACITY`]), oldest first: one by one up to the first block boundary, whole
    /// blocks by their sums, one by one after the last boundary.
    fn sum(&self, from: u64, to: u64) -> [f64; 6] {
        let b = TARE_BLOCK as u64;
        let first = from.div_ceil(b);
        let last = to / b;
        let mut sum = [0.0f64; 6];
        if first >= last {
            self.add_samples(&mut sum, from, to);
            return sum;
        }
        self.add_samples(&mut sum, from, first * b);
        let mut j = ring(first, BLOCKS);
        for _ in first..last {
            if let Some(block) = self.blocks.get(j) {
                add(&mut sum, block);
            }
            j = next(j, BLOCKS);
        }
        self.add_samples(&mut sum, last * b, to);
        sum
    }

    fn add_samples(&self, sum: &mut [f64; 6], from: u64, to: u64) {
        let mut i = ring(from, TARE_CAPACITY);
        for _ in from..to {
            if let Some(s) = self.buf.get(i) {
                add(sum, s);
            }
            i = next(i, TARE_CAPACITY);
        }
    }

    fn onset(&mut self, params: &TareParams) {
        let window = params.window.clamp(1, TARE_CAPACITY);
        // Parameters come per call: never trust `len` beyond the current window.
        let len = self.len.min(window);
        if len > params.discard {
            let keep = len - params.discard;
            // The window is the newest `len` samples (len <= written, len <= TARE_CAPACITY);
            // the mean is of its oldest `keep`.
            let from = self.written.saturating_sub(len as u64);
            let sum = self.sum(from, from + keep as u64);
            self.offset = Vec6::from(sum) / keep as f64;
            self.tares = self.tares.wrapping_add(1);
        }
        self.len = 0;
        self.written = 0;
        self.slot = 0;
        self.in_block = 0;
        self.block = 0;
        self.open = [0.0; 6];
        self.phase = TarePhase::InContact;
    }
}

/// The slot after `i` in a ring of `n`.
fn next(i: usize, n: usize) -> usize {
    if i + 1 >= n { 0 } else { i + 1 }
}

/// The slot of sample (or block) `i` in a ring of `n`.
fn ring(i: u64, n: usize) -> usize {
    (i % n as u64) as usize
}

fn add(sum: &mut [f64; 6], v: &[f64; 6]) {
    for (a, x) in sum.iter_mut().zip(v.iter()) {
        *a += *x;
    }
}
