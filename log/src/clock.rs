//! The log's clock and order: every message of a run log gets a `log_time` on the robot's
//! clock, and the file is written in `log_time` order through a bounded reorder buffer.
//!
//! Messages come from queues that meet in the writer thread (input and cycle records from the
//! 1 kHz callback, measurements, frames and events from other threads), each stamped with the
//! wall clock (ns since the Unix epoch; kept as the message's `publish_time`), the records of
//! the callback also with the robot's time (`RobotInput::t`, s). The rule:
//!
//! 1. A message that carries the robot's time is logged at it, and sets the offset robot − wall
//!    to its own; any other message is logged at its wall time + the latest offset (the latest,
//!    so a simulator paced faster than real time keeps its messages near their records).
//!    Messages before that (the start events) wait, at most [`PENDING_MAX`] of them; a log whose
//!    first robot time never comes (or comes later than that) is on the wall clock throughout.
//! 2. A message is written once a message [`WINDOW_NS`] later (in log time) has arrived, or
//!    when more than [`HELD_MAX`] are held, or at the end, smallest log time first.
//! 3. A message that would still be earlier than one already written is written at that one's
//!    log time ("stamped forward") and counted ([`LogClock::stamped_forward`]).
//!
//! So each file's log times never go back.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// How long a message is held for later-arriving earlier ones, ns of log time (1 s: the writer
/// drains every 5 ms, but takes all the input records of a pass before the cycle records, and
/// a simulator paced at 10x puts 10 ms of robot time in each ms of wall time).
pub const WINDOW_NS: u64 = 1_000_000_000;
/// Messages held at most (about 1.5 s of input and cycle records at 1 kHz, undecimated:
/// ~12 MB).
pub const HELD_MAX: usize = 16384;
/// Messages that may wait for the first robot time.
pub const PENDING_MAX: usize = 4096;

/// A message ready to be written.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Stamped {
    /// Log time, ns (the robot's clock).
    pub log_time: u64,
    /// Arrival order (ties keep it).
    order: u64,
    /// MCAP channel id.
    pub channel: u16,
    /// Wall-clock time the message was made, ns since the Unix epoch.
    pub publish_time: u64,
    /// The encoded message.
    pub data: Vec<u8>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Clock {
    /// No robot time seen yet.
    Unknown,
    /// robot ns − wall ns.
    Robot(i128),
    /// The wall clock (no robot time came in time).
    Wall,
}

/// The reorder buffer and clock of one log file.
#[derive(Debug)]
pub struct LogClock {
    clock: Clock,
    pending: Vec<(u64, u16, Vec<u8>)>,
    held: BinaryHeap<Reverse<Stamped>>,
    newest: u64,
    last_out: u64,
    order: u64,
    stamped_forward: u64,
}

impl Default for LogClock {
    fn default() -> Self {
        Self::new()
    }
}

/// Robot seconds as ns, `None` when not a time (NaN, negative, beyond u64 ns).
fn robot_ns(t: f64) -> Option<u64> {
    let ns = (t * 1e9).round();
    // 1.8e19 ns is below u64::MAX (1.84e19): the cast is exact enough and in range.
    (ns.is_finite() && (0.0..1.8e19).contains(&ns)).then_some(ns as u64)
}

impl LogClock {
    /// An empty buffer, clock unknown.
    #[must_use]
    pub fn new() -> Self {
        Self {
            clock: Clock::Unknown,
            pending: Vec::new(),
            held: BinaryHeap::new(),
            newest: 0,
            last_out: 0,
            order: 0,
            stamped_forward: 0,
        }
    }

    /// Messages written later than their own log time (rule 3).
    #[must_use]
    pub fn stamped_forward(&self) -> u64 {
        self.stamped_forward
    }

    fn hold(&mut self, log_time: u64, channel: u16, publish_time: u64, data: Vec<u8>) {
        self.order += 1;
        self.newest = self.newest.max(log_time);
        self.held.push(Reverse(Stamped { log_time, order: self.order, channel, publish_time, data }));
    }

    fn on_wall(&self, wall: u64) -> u64 {
        match self.clock {
            Clock::Robot(off) => u64::try_from((i128::from(wall) + off).max(0)).unwrap_or(u64::MAX),
            Clock::Wall | Clock::Unknown => wall,
        }
    }

    /// Takes a message made at `wall` ns (and at robot time `robot_s` s when it carries one).
    pub fn push(&mut self, channel: u16, wall: u64, robot_s: Option<f64>, data: Vec<u8>) {
        let robot = robot_s.and_then(robot_ns);
        if self.clock == Clock::Unknown {
            if let Some(r) = robot {
                self.clock = Clock::Robot(i128::from(r) - i128::from(wall));
                for (w, c, d) in std::mem::take(&mut self.pending) {
                    let t = self.on_wall(w);
                    self.hold(t, c, w, d);
                }
            } else if self.pending.len() < PENDING_MAX {
                self.pending.push((wall, channel, data));
                return;
            } else {
                self.clock = Clock::Wall;
                for (w, c, d) in std::mem::take(&mut self.pending) {
                    self.hold(w, c, w, d);
                }
            }
        }
        let t = match (self.clock, robot) {
            (Clock::Robot(_), Some(r)) => {
                self.clock = Clock::Robot(i128::from(r) - i128::from(wall));
                r
            }
            _ => self.on_wall(wall),
        };
        self.hold(t, channel, wall, data);
    }

    fn release(&mut self, Reverse(mut m): Reverse<Stamped>) -> Stamped {
        if m.log_time < self.last_out {
            self.stamped_forward += 1;
            m.log_time = self.last_out;
        }
        self.last_out = m.log_time;
        m
    }

    /// The next message due (rule 2), if any.
    pub fn pop_ready(&mut self) -> Option<Stamped> {
        let due = self.held.peek().is_some_and(|Reverse(m)| {
            m.log_time.saturating_add(WINDOW_NS) <= self.newest || self.held.len() > HELD_MAX
        });
        if due { self.held.pop().map(|m| self.release(m)) } else { None }
    }

    /// The next message of what is left (at the end of the file), if any.
    pub fn pop_any(&mut self) -> Option<Stamped> {
        if !self.pending.is_empty() {
            self.clock = Clock::Wall;
            for (w, c, d) in std::mem::take(&mut self.pending) {
                self.hold(w, c, w, d);
            }
        }
        self.held.pop().map(|m| self.release(m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(c: &mut LogClock, all: bool) -> Vec<(u64, u16, u64)> {
        let mut out = Vec::new();
        while let Some(m) = if all { c.pop_any() } else { c.pop_ready() } {
            out.push((m.log_time, m.channel, m.publish_time));
        }
        out
    }

    #[test]
    fn messages_from_interleaved_queues_come_out_in_robot_time_with_their_wall_time_kept() {
        // GIVEN a start event, then cycles (robot time 10 s at wall 1000 s) and late frames
        let mut c = LogClock::new();
        let wall0 = 1_000_000_000_000u64;
        c.push(9, wall0 - 5_000_000, None, vec![]);
        for k in 0..400u64 {
            c.push(1, wall0 + k * 1_000_000, Some(10.0 + k as f64 * 1e-3), vec![]);
            if k % 50 == 49 {
                // A frame made 30 ms before the cycle it arrives with.
                c.push(2, wall0 + (k - 30) * 1_000_000, None, vec![]);
            }
        }
        let mut out = drain(&mut c, false);
        out.extend(drain(&mut c, true));
        // THEN all 409 come out, never going back, on the robot's clock
        assert_eq!(out.len(), 1 + 400 + 8);
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(c.stamped_forward(), 0, "the window covers 30 ms");
        assert_eq!(out[0], (10_000_000_000 - 5_000_000, 9, wall0 - 5_000_000), "the start event, mapped");
        let frame = out.iter().find(|m| m.1 == 2).unwrap();
        assert_eq!(frame.0, 10_000_000_000 + 19_000_000, "robot time of wall + offset");
    }

    #[test]
    fn a_message_later_than_the_window_is_stamped_forward_and_counted() {
        let mut c = LogClock::new();
        let wall0 = 5_000_000_000u64;
        for k in 0..2000u64 {
            c.push(1, wall0 + k * 1_000_000, Some(1.0 + k as f64 * 1e-3), vec![]);
        }
        // The first second is written; a message made at the first record arrives now.
        let mut out = drain(&mut c, false);
        assert_eq!(out.len(), 1000, "the records of 1.000 s to 1.999 s");
        c.push(2, wall0, None, vec![]);
        out.extend(drain(&mut c, true));
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(c.stamped_forward(), 1);
        let late = out.iter().find(|m| m.1 == 2).unwrap();
        assert!(late.0 > 1_000_000_000 && late.2 == wall0, "{late:?}");
    }

    #[test]
    fn a_robot_clock_faster_than_the_wall_keeps_the_other_messages_beside_their_records() {
        // GIVEN a simulator at 10x: 1 ms of robot time per 0.1 ms of wall time
        let mut c = LogClock::new();
        for k in 0..3000u64 {
            c.push(1, 1_000_000_000 + k * 100_000, Some(k as f64 * 1e-3), vec![]);
            if k % 100 == 99 {
                // A frame made 5 ms of wall time before it arrives (50 ms of robot time).
                c.push(2, 1_000_000_000 + (k - 50) * 100_000, None, vec![]);
            }
        }
        let mut out = drain(&mut c, false);
        out.extend(drain(&mut c, true));
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(c.stamped_forward(), 0);
        // The last frame: 5 ms of wall before the cycle it came with, on the latest offset.
        let last = out.iter().rfind(|m| m.1 == 2).unwrap();
        assert_eq!(last.0, 2_999_000_000 - 5_000_000);
    }

    #[test]
    fn a_log_without_a_robot_time_is_on_the_wall_clock() {
        let mut c = LogClock::new();
        c.push(9, 30, None, vec![]);
        c.push(9, 10, None, vec![]);
        c.push(1, 20, Some(f64::NAN), vec![]);
        assert_eq!(drain(&mut c, true), vec![(10, 9, 10), (20, 1, 20), (30, 9, 30)]);
    }
}
