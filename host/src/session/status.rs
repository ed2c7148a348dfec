//! The status thread, and the status atomics it reads: what the 1 kHz callback and the probe
//! thread publish about the run (the callback's state last cycle, the frame counts).
//!
//! Twice a second (four times on a terminal) it prints one status line to stderr; every
//! 20 ms it turns changes into log events: the probe stream as the loop sees it (fresh,
//! stale, measurements dropped), the tare's validity (`StreamWatch`) and the command success
//! rate. A closed or failing stderr loses the line and nothing else: the events go to the log
//! writer, never to stderr.

use std::io::{IsTerminal as _, Write as _};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use contactus_log::records::{Event, Note, WallClock};

/// What the loop and the probe thread publish for the status line (and the summary).
#[derive(Debug, Default)]
pub(crate) struct Status {
    pub(crate) cycles: AtomicU64,
    pub(crate) theta: AtomicU64,
    pub(crate) force: AtomicU64,
    pub(crate) success: AtomicU64,
    pub(crate) contact: AtomicBool,
    pub(crate) stale: AtomicBool,
    pub(crate) frames: AtomicU64,
    pub(crate) rejected: AtomicU64,
    pub(crate) lost: AtomicU64,
    pub(crate) handoff_full: AtomicU64,
    /// Measurements the loop's estimator dropped (out of order, duplicate or non-finite).
    pub(crate) dropped: AtomicU64,
    /// Rotation of E since the tare offset was taken, rad, f64 bits.
    pub(crate) tare_turned: AtomicU64,
    /// The tare offset is trusted (the core's hysteresis on `tare.max_turn`).
    pub(crate) tare_valid: AtomicBool,
    /// A core fault is latched.
    pub(crate) faulted: AtomicBool,
    /// Robot time of the last cycle, s, f64 bits.
    pub(crate) robot_t: AtomicU64,
    /// Robot time minus monotonic seconds since `WallClock` pairing, f64 bits; NaN before the loop.
    pub(crate) clock_offset: AtomicU64,
    /// The loop's indentation into the surface model, m, f64 bits; NaN when unknown. The probe
    /// thread hands it to the frame processor (the `Edges` localizer's hint).
    pub(crate) indentation: AtomicU64,
    /// The probe stream's client has connected (OpenIGTLink).
    pub(crate) probe_connected: AtomicBool,
    /// The probe stream's failed connection attempts so far.
    pub(crate) probe_connect_failures: AtomicU64,
    /// The run is over: every thread ends.
    pub(crate) over: AtomicBool,
}

impl Status {
    /// The state before the first cycle: no clock offset or indentation yet, stale, the tare
    /// trusted.
    pub(crate) fn new() -> Self {
        let status = Self::default();
        store_f64(&status.clock_offset, f64::NAN);
        store_f64(&status.indentation, f64::NAN);
        status.stale.store(true, Ordering::Relaxed);
        status.tare_valid.store(true, Ordering::Relaxed);
        status
    }
}

pub(crate) fn store_f64(a: &AtomicU64, v: f64) {
    a.store(v.to_bits(), Ordering::Relaxed);
}

pub(crate) fn load_f64(a: &AtomicU64) -> f64 {
    f64::from_bits(a.load(Ordering::Relaxed))
}

/// Below this `control_command_success_rate` the status thread logs a warning (once, until it
/// is back above [`SUCCESS_OK`]): the FCI stops the robot after 20 lost commands in a row.
pub(crate) const SUCCESS_WARN: f64 = 0.9;
/// The success rate at which a warning is cleared.
const SUCCESS_OK: f64 = 0.95;

/// The status thread: until the run is over.
pub(crate) fn status_loop(status: &Status, wall: &WallClock, notes: &Sender<Note>, mut stream: StreamWatch) {
    let tty = std::io::stderr().is_terminal();
    let mut warned = false;
    let period = Duration::from_millis(if tty { 250 } else { 1000 });
    let mut last = (Instant::now(), 0u64);
    let mut next = Instant::now() + period;
    while !status.over.load(Ordering::Relaxed) {
        // Short sleeps, so the end of the run is never waiting for this thread.
        std::thread::sleep(Duration::from_millis(20));
        for (level, message) in stream.watch(status, false) {
            let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
        }
        let success = load_f64(&status.success);
        if status.cycles.load(Ordering::Relaxed) > 100 && (success < SUCCESS_WARN) != warned {
            warned = !warned;
            let (level, message) = if warned {
                (
                    "warn",
                    format!(
                        "command success rate {success:.2} below {SUCCESS_WARN}: commands are lost on the way to the robot, which stops after 20 lost in a row (communication_constraints_violation); check the network link and the realtime kernel"
                    ),
                )
            } else if success >= SUCCESS_OK {
                ("info", format!("command success rate back at {success:.2}"))
            } else {
                warned = true;
                continue;
            };
            let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
        }
        if Instant::now() < next {
            continue;
        }
        next += period;
        let cycles = status.cycles.load(Ordering::Relaxed);
        if cycles == 0 {
            continue;
        }
        let now = Instant::now();
        let rate = (cycles - last.1) as f64 / now.duration_since(last.0).as_secs_f64().max(1e-9);
        last = (now, cycles);
        let line = format!(
            "contact {:<3} theta_C {:+.3} rad  |F| {:5.1} N  loop {:4.0} Hz  success {:.2}  frames {} lost {} rejected {}{}",
            if status.contact.load(Ordering::Relaxed) { "yes" } else { "no" },
            load_f64(&status.theta),
            load_f64(&status.force),
            rate,
            load_f64(&status.success),
            status.frames.load(Ordering::Relaxed),
            status.lost.load(Ordering::Relaxed),
            status.rejected.load(Ordering::Relaxed),
            if status.stale.load(Ordering::Relaxed) { "  STALE" } else { "" },
        );
        // A closed or full stderr drops the line; the run does not depend on it.
        let mut err = std::io::stderr().lock();
        let _ = if tty { write!(err, "\r{line}   ") } else { writeln!(err, "{line}") };
    }
    for (level, message) in stream.watch(status, true) {
        let _ = notes.send(Note::Event(Event { wall_ns: wall.now_ns(), level, message }));
    }
    if tty {
        let _ = writeln!(std::io::stderr());
    }
}

/// What the status thread says about the probe stream as the loop sees it (the stale and
/// fresh transitions, the measurements and hand-offs lost) and about the tare's validity.
/// Each kind is logged at most once per [`WATCH_EVERY_S`] of robot time (a sender that
/// duplicates every frame, or a frame interval at the stale limit, gives one event per second
/// with counts, not one per frame); a change held past that is reported then, and what is
/// pending at the end of the run is reported at the end.
#[derive(Debug, Default)]
pub(crate) struct StreamWatch {
    /// The loop has seen a fresh stream since the start.
    seen: bool,
    /// Stale state last reported.
    stale: bool,
    dropped: u64,
    full: u64,
    tare_invalid: bool,
    /// Robot time each kind was last reported at, s: stale, losses, tare.
    last: [Option<f64>; 3],
    /// `tare.max_turn`, rad.
    max_turn: f64,
    /// Feed-forward on; the baseline mode (fixed offset).
    ff: bool,
    baseline: bool,
}

/// Shortest interval between two events of one kind from the status thread, robot s.
const WATCH_EVERY_S: f64 = 1.0;

impl StreamWatch {
    /// A watch for a run with `tare.max_turn` (rad), the wrench feed-forward on or off, in the
    /// baseline mode or not.
    pub(crate) fn new(max_turn: f64, ff: bool, baseline: bool) -> Self {
        Self { max_turn, ff, baseline, ..Self::default() }
    }

    /// `final_`: the end of the run, report whatever differs.
    fn due(&mut self, kind: usize, now: f64, final_: bool) -> bool {
        let Some(slot) = self.last.get_mut(kind) else { return false };
        if !final_
            && slot.is_some_and(|t| {
                matches!((now - t).partial_cmp(&WATCH_EVERY_S), Some(std::cmp::Ordering::Less) | None)
            })
        {
            return false;
        }
        *slot = Some(now);
        true
    }

    fn watch(&mut self, status: &Status, final_: bool) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        // Before the first cycle there is no loop state; in a latched fault the estimator
        // reports "stale" without the stream being so.
        if status.cycles.load(Ordering::Acquire) == 0 || status.faulted.load(Ordering::Relaxed) {
            return out;
        }
        let now = load_f64(&status.robot_t);
        let stale = status.stale.load(Ordering::Relaxed);
        if !stale && !self.seen {
            self.seen = true;
            self.stale = false;
            out.push(("info", "probe stream fresh: the loop has its first measurement".to_string()));
        } else if self.seen && stale != self.stale && self.due(0, now, final_) {
            self.stale = stale;
            out.push(if stale {
                (
                    "warn",
                    "probe stream stale: no new measurement within estimator.stale_after; the image is ignored (geometric contact point) and the tare is frozen".to_string(),
                )
            } else {
                ("info", "probe stream fresh again".to_string())
            });
        }
        let dropped = status.dropped.load(Ordering::Relaxed);
        let full = status.handoff_full.load(Ordering::Relaxed);
        if (dropped > self.dropped || full > self.full) && self.due(1, now, final_) {
            if dropped > self.dropped {
                out.push((
                    "warn",
                    format!(
                        "probe stream: {} measurement(s) dropped by the loop as out of order, duplicate or non-finite ({dropped} in all)",
                        dropped - self.dropped
                    ),
                ));
            }
            if full > self.full {
                out.push((
                    "warn",
                    format!(
                        "probe stream: {} measurement(s) not handed to the loop, its queue was full ({full} in all)",
                        full - self.full
                    ),
                ));
            }
            self.dropped = dropped;
            self.full = full;
        }
        let invalid = !status.tare_valid.load(Ordering::Relaxed);
        if invalid != self.tare_invalid && self.due(2, now, final_) {
            self.tare_invalid = invalid;
            let turned = load_f64(&status.tare_turned).to_degrees();
            let reaction = match (self.ff, self.baseline) {
                (true, false) => {
                    "wrench feed-forward faded out until the next tare (lift off, then touch down again)"
                }
                (true, true) => {
                    "wrench feed-forward faded out (the baseline keeps its fixed offset: re-zero the sensor at rest)"
                }
                (false, false) => {
                    "the next tare is at the next contact onset (lift off, then touch down again)"
                }
                (false, true) => "the baseline keeps its fixed offset: re-zero the sensor at rest",
            };
            out.push(if invalid {
                ("warn", format!("tare invalid: E has turned {turned:.0} deg since the offset was taken (tare.max_turn {:.0} deg); {reaction}", self.max_turn_deg()))
            } else {
                ("info", format!("tare valid again ({turned:.0} deg from its posture)"))
            });
        }
        out
    }

    fn max_turn_deg(&self) -> f64 {
        self.max_turn.to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loop's state at robot time `t`, cycle `cycle`.
    fn at(status: &Status, cycle: u64, t: f64, stale: bool) {
        status.stale.store(stale, Ordering::Relaxed);
        store_f64(&status.robot_t, t);
        status.cycles.store(cycle, Ordering::Release);
    }

    fn messages(events: &[(&'static str, String)]) -> Vec<String> {
        events.iter().map(|(level, m)| format!("{level} {}", m.split(':').next().unwrap_or(""))).collect()
    }

    #[test]
    fn stream_changes_are_logged_at_most_once_a_robot_second_and_the_end_reports_what_is_pending() {
        let status = Status::new();
        let mut watch = StreamWatch::new(0.8, true, false);
        // Before the first cycle there is no loop state to report.
        assert!(watch.watch(&status, false).is_empty());
        at(&status, 1, 0.0, false);
        assert_eq!(messages(&watch.watch(&status, false)), ["info probe stream fresh"]);
        at(&status, 100, 0.1, true);
        assert_eq!(messages(&watch.watch(&status, false)), ["warn probe stream stale"]);
        // Fresh again 0.4 s later: held back, then reported once a second has passed.
        at(&status, 500, 0.5, false);
        assert!(watch.watch(&status, false).is_empty());
        at(&status, 1200, 1.2, false);
        assert_eq!(messages(&watch.watch(&status, false)), ["info probe stream fresh again"]);
        // Stale 0.1 s later: held back; the end of the run reports it.
        at(&status, 1300, 1.3, true);
        assert!(watch.watch(&status, false).is_empty());
        assert_eq!(messages(&watch.watch(&status, true)), ["warn probe stream stale"]);
    }
}
