//! Contact state from the column-profile peak: `S_c = 1 if A_c > mu_c` (method.md §2, P2),
//! with optional hysteresis and debounce.
//!
//! With `mu_leave == mu_c` and `debounce == 0` (the paper preset) this is exactly the paper's
//! strict single threshold. Hysteresis: out of contact, `A_c > mu_c` enters; in contact,
//! `A_c <= mu_leave` leaves (`mu_leave <= mu_c`). Debounce `d`: the state switches only after
//! the raw decision has disagreed with it on `d + 1` consecutive frames.

use crate::config::ImageParams;

/// Contact-state machine, one per image stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ContactDetector {
    state: bool,
    disagree: u32,
}

impl ContactDetector {
    /// Starts out of contact.
    #[must_use]
    pub const fn new() -> Self {
        Self { state: false, disagree: 0 }
    }

    /// Current state `S_c`.
    #[must_use]
    pub fn in_contact(&self) -> bool {
        self.state
    }

    /// Feeds one frame's peak `A_c` and returns the new state. A NaN peak counts as "no
    /// contact evidence" (raw decision false); `+inf` exceeds any threshold.
    pub fn update(&mut self, peak: f64, params: &ImageParams) -> bool {
        let raw = if self.state { peak > params.mu_leave } else { peak > params.mu_c };
        if raw == self.state {
            self.disagree = 0;
        } else {
            self.disagree = self.disagree.saturating_add(1);
            if self.disagree > params.debounce {
                self.state = raw;
                self.disagree = 0;
            }
        }
        self.state
    }
}
