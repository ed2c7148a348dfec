//! What the run hands the log writer, and the log's topics: the fixed-size records the
//! real-time thread pushes ([`CycleRecord`], [`InputRecord`], through [`CycleQueue`] and
//! [`InputQueue`]), the notes of the other threads ([`Note`]: measurements, events, frames,
//! metadata), and the wall clock they are stamped with ([`WallClock`]).
//!
//! Channels:
//! - `/contactus/cycle`: one record every `decimation` control cycles (the loop body's
//!   `contactus_core::CycleRecord`: the core's `Telemetry` with the torques sent, the cycle
//!   index, the time since the start, the desired contact point and
//!   `control_command_success_rate`);
//! - `/contactus/measurement`: every [`Measurement`] the frame thread produced, with `queued`
//!   (handed to the loop);
//! - `/contactus/event`: [`Event`]s (start, stream trouble, errors, the end of the run);
//! - `/contactus/frame`: the probe frames as `foxglove.RawImage` (rows = depth, top = the
//!   probe face; `mono8`, `16UC1` or `32FC1`), every `telemetry.frames_every`-th;
//! - `/contactus/input`: every cycle's [`InputRecord`] (the robot state the loop body got, bit
//!   for bit, the stop request, the measurements it took and the command it returned), in a
//!   fixed little-endian layout (`docs/records.md`): what `contactus replay` re-runs;
//! - `/contactus/tf` and `/contactus/scene`: the 3D scene ([`crate::scene`]).
//!
//! A `contactus.replay` metadata record holds what the replay needs besides the records: the
//! parameters, surface points, task, start state and surface-frame origin of the motion
//! ([`crate::replay::ReplaySetup`]).

use std::collections::BTreeMap;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use contactus_core::Measurement;
use contactus_core::cycle::CYCLE_RECORD_MAX_BYTES;
use serde::Serialize;

/// Capacity of the cycle queue (holds `CYCLE_QUEUE - 1` records, ~4 s at 1 kHz undecimated;
/// 4096 x 320 bytes).
pub const CYCLE_QUEUE: usize = 4096;

/// One logged cycle as it crosses from the real-time thread to the writer: the loop body's
/// [`contactus_core::CycleRecord`] in its postcard bytes (`docs/records.md`, the format an
/// interface board would send over its link), with the wall-clock time it was taken at.
/// Fixed size, `Copy`; encoding needs no allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleRecord {
    /// Wall-clock time, ns since the Unix epoch (the MCAP log time).
    pub wall_ns: u64,
    len: u16,
    bytes: [u8; CYCLE_RECORD_MAX_BYTES],
}

impl CycleRecord {
    /// Encodes `rec` (`None` only if it does not fit, which the size bound rules out).
    #[must_use]
    pub fn encode(wall_ns: u64, rec: &contactus_core::CycleRecord) -> Option<Self> {
        let mut bytes = [0u8; CYCLE_RECORD_MAX_BYTES];
        let len = rec.encode(&mut bytes).ok()?.len();
        Some(Self { wall_ns, len: u16::try_from(len).ok()?, bytes })
    }

    /// The postcard bytes.
    #[must_use]
    pub fn bytes(&self) -> &[u8] {
        self.bytes.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Decodes the record.
    ///
    /// # Errors
    /// postcard's error, as text, for bytes that are not a record.
    pub fn decode(&self) -> Result<contactus_core::CycleRecord, String> {
        contactus_core::CycleRecord::decode(self.bytes()).map_err(|e| format!("cycle record: {e}"))
    }
}

/// One cycle as the loop body saw it and answered: what `contactus replay` re-runs. Fixed
/// size and `Copy`, pushed by the real-time thread into an [`InputQueue`]: the core's
/// [`contactus_core::record::InputRecord`] (whose byte layout is the message) and the wall-clock
/// time the log stamps it with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputRecord {
    /// Wall-clock time, ns since the Unix epoch (the MCAP log time; not in the bytes).
    pub wall_ns: u64,
    /// Cycle index (1 for the first cycle of the motion).
    pub cycle: u64,
    /// The state as the loop body read it (written as
    /// [`contactus_core::controller::RobotInput::to_array`]; the conversion runs on the writer
    /// thread, not in the callback).
    pub input: contactus_core::controller::RobotInput,
    /// `control_command_success_rate` of the state.
    pub success_rate: f64,
    /// The stop request passed to the loop body.
    pub stop: bool,
    /// Measurements the loop took from its queue this cycle.
    pub drained: u8,
    /// The command: `Finish`.
    pub finish: bool,
    /// The command's torques (the last sent for `Finish`), N m.
    pub tau: [f64; 7],
}

pub use contactus_core::record::{INPUT_ENCODING, INPUT_RECORD_BYTES};

impl InputRecord {
    /// The core's record (everything but the wall-clock time).
    #[must_use]
    pub fn core(&self) -> contactus_core::record::InputRecord {
        let Self { wall_ns: _, cycle, input, success_rate, stop, drained, finish, tau } = *self;
        contactus_core::record::InputRecord { cycle, input, success_rate, stop, drained, finish, tau }
    }

    /// The core's layout, [`contactus_core::record::InputRecord::to_bytes`].
    #[must_use]
    pub fn to_bytes(&self) -> [u8; INPUT_RECORD_BYTES] {
        self.core().to_bytes()
    }

    /// Parses [`InputRecord::to_bytes`] (`None` for another length), stamped `wall_ns`.
    #[must_use]
    pub fn from_bytes(wall_ns: u64, b: &[u8]) -> Option<Self> {
        let contactus_core::record::InputRecord { cycle, input, success_rate, stop, drained, finish, tau } =
            contactus_core::record::InputRecord::from_bytes(b)?;
        Some(Self { wall_ns, cycle, input, success_rate, stop, drained, finish, tau })
    }
}

/// Capacity of the input queue (~1 s at 1 kHz; the writer drains it every 5 ms).
pub const INPUT_QUEUE: usize = 1024;

/// The real-time to writer hand-off of the input records.
pub type InputQueue = heapless::spsc::Queue<InputRecord, INPUT_QUEUE>;

/// The real-time to writer hand-off.
pub type CycleQueue = heapless::spsc::Queue<CycleRecord, CYCLE_QUEUE>;

/// A logged event.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    /// Wall-clock time, ns since the Unix epoch.
    #[serde(skip)]
    pub wall_ns: u64,
    /// `info`, `warn` or `error`.
    pub level: &'static str,
    /// What happened.
    pub message: String,
}

/// What the non-real-time threads send the writer.
#[derive(Clone, Debug)]
pub enum Note {
    /// A measurement, with its wall-clock time (ns) and whether it was handed to the loop.
    Measurement(u64, Measurement, bool),
    /// A metadata record (name, entries).
    Metadata(String, BTreeMap<String, String>),
    /// A probe frame as an image, with its wall-clock time (ns).
    Frame(u64, FrameImage),
    /// An event.
    Event(Event),
}

/// A probe frame as a row-major image: `height` rows (depth samples) of `width` columns (scan
/// lines), little-endian pixels of `encoding` (foxglove: `mono8`, `16UC1`, `32FC1`).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// foxglove encoding name.
    pub encoding: &'static str,
    /// Bytes per pixel.
    pub bytes_per_pixel: u32,
    /// `height * width * bytes_per_pixel` bytes, row after row.
    pub data: Vec<u8>,
}

/// Wall-clock ns now.
#[must_use]
pub fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Wall-clock ns from a monotonic instant, given one (instant, wall ns) pair taken together.
/// Cheap and lock-free: usable on the real-time thread.
#[derive(Clone, Copy, Debug)]
pub struct WallClock {
    epoch: Instant,
    epoch_ns: u64,
}

impl WallClock {
    /// Pairs the monotonic and wall clocks now.
    #[must_use]
    pub fn new() -> Self {
        Self { epoch: Instant::now(), epoch_ns: wall_ns() }
    }
    /// Wall-clock ns now.
    #[must_use]
    pub fn now_ns(&self) -> u64 {
        self.at_ns(Instant::now())
    }
    /// Wall-clock ns at `i`.
    #[must_use]
    pub fn at_ns(&self, i: Instant) -> u64 {
        let d = i.saturating_duration_since(self.epoch);
        self.epoch_ns.saturating_add(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
    }
    /// Seconds since the pairing (monotonic).
    #[must_use]
    pub fn secs(&self, i: Instant) -> f64 {
        i.saturating_duration_since(self.epoch).as_secs_f64()
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

/// Topic of the cycle records.
pub const TOPIC_CYCLE: &str = "/contactus/cycle";
/// Topic of the measurements.
pub const TOPIC_MEASUREMENT: &str = "/contactus/measurement";
/// Topic of the events.
pub const TOPIC_EVENT: &str = "/contactus/event";
/// Topic of the input records.
pub const TOPIC_INPUT: &str = "/contactus/input";
/// Topic of the frames.
pub const TOPIC_FRAME: &str = "/contactus/frame";
/// Topic of the transforms (`crate::scene`).
pub const TOPIC_TF: &str = "/contactus/tf";
/// Topic of the scene (`crate::scene`).
pub const TOPIC_SCENE: &str = "/contactus/scene";
