//! Run logs in MCAP (open them in Foxglove or rerun), protobuf messages with their descriptors
//! (the Foxglove SDK's schemas and two of our own, `crate::log_schema`), written off the
//! real-time thread.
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
//!   fixed little-endian layout (`docs/records.md`): what `contactus replay` re-runs.
//!
//! A `contactus.replay` metadata record holds what the replay needs besides the records: the
//! parameters, surface points, task, start state and surface-frame origin of the motion.
//!
//! Time: `log_time` is the robot's clock (ns; `RobotInput::t` of the input and cycle records,
//! the wall time + the latest robot − wall offset for the others), `publish_time` the wall clock
//! (ns since the Unix epoch) when the message was made. The writer merges its queues through a
//! bounded reorder buffer, so each file is in log-time order; the rule, and what happens to a
//! message later than the buffer holds, is `crate::log_clock`'s. Messages held in the buffer
//! (its last second) are written when the file is finished, not after a failed write.
//! The file starts with a `contactus.run` metadata record (command line, configuration).
//!
//! The real-time side only pushes `Copy` records, in their postcard bytes ([`CycleRecord`]),
//! into a lock-free single-producer single-consumer queue ([`CycleQueue`]); a full queue drops
//! the record and counts it. The writer decodes them and writes protobuf. The
//! writer thread ([`run_writer`]) drains the queues, flushes finished chunks every second and
//! always finishes the file (summary and footer) when it is told to stop, so a run that fails
//! still leaves a readable log.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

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

impl FrameImage {
    /// Reads a logged `foxglove.RawImage` message back ([`crate::log_schema::decode_frame`]).
    ///
    /// # Errors
    /// A message naming what is wrong: not a `RawImage`, the encoding, the step, or a pixel
    /// count that is not `width * height`.
    pub fn from_raw_image(msg: &[u8]) -> Result<Self, String> {
        crate::log_schema::decode_frame(msg)
    }
}

/// Topic of the frames.
pub const TOPIC_FRAME: &str = "/contactus/frame";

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

/// An open MCAP log.
pub struct LogWriter {
    w: mcap::Writer<BufWriter<File>>,
    cycle: u16,
    measurement: u16,
    event: u16,
    input: u16,
    frame: u16,
    tf: u16,
    scene: u16,
    seq: u32,
    /// The robot's clock and the reorder buffer (`crate::log_clock`).
    clock: crate::log_clock::LogClock,
}

impl LogWriter {
    /// Creates the file, its schemas and channels, and the run metadata.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn create(path: &Path, metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let f = File::create(path).map_err(|e| format!("cannot create log {}: {e}", path.display()))?;
        Self::start(f, metadata).map_err(|e| format!("cannot write log {}: {e}", path.display()))
    }

    fn start(f: File, metadata: BTreeMap<String, String>) -> Result<Self, String> {
        // zstd chunks: the input records are most of the bytes and compress well.
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .chunk_size(Some(256 * 1024));
        let mut w = opts.create(BufWriter::new(f)).map_err(|e| error_chain(&e))?;
        let mut chan =
            |(name, encoding, data): (String, String, Vec<u8>), topic: &str| -> Result<u16, String> {
                let s = w.add_schema(&name, &encoding, &data).map_err(|e| error_chain(&e))?;
                w.add_channel(s, topic, "protobuf", &BTreeMap::new()).map_err(|e| error_chain(&e))
            };
        use crate::log_schema::schema;
        use foxglove::messages as fg;
        let cycle = chan(schema::<crate::log_schema::Cycle>()?, TOPIC_CYCLE)?;
        let measurement = chan(schema::<crate::log_schema::Measurement>()?, TOPIC_MEASUREMENT)?;
        let event = chan(schema::<fg::Log>()?, TOPIC_EVENT)?;
        let frame = chan(schema::<fg::RawImage>()?, TOPIC_FRAME)?;
        let tf = chan(schema::<fg::FrameTransform>()?, crate::scene::TOPIC_TF)?;
        let scene = chan(schema::<fg::SceneUpdate>()?, crate::scene::TOPIC_SCENE)?;
        // No schema: a fixed binary layout, documented in docs/records.md.
        let input =
            w.add_channel(0, TOPIC_INPUT, INPUT_ENCODING, &BTreeMap::new()).map_err(|e| error_chain(&e))?;
        w.write_metadata(&mcap::records::Metadata { name: "contactus.run".into(), metadata })
            .map_err(|e| error_chain(&e))?;
        // On the disk now: a disk that is already full refuses the run before any motion.
        w.flush().map_err(|e| error_chain(&e))?;
        Ok(Self {
            w,
            cycle,
            measurement,
            event,
            input,
            frame,
            tf,
            scene,
            seq: 0,
            clock: crate::log_clock::LogClock::new(),
        })
    }

    /// Messages written later than their own log time (`crate::log_clock`, rule 3).
    #[must_use]
    pub fn stamped_forward(&self) -> u64 {
        self.clock.stamped_forward()
    }

    /// Hands `data` on `channel`, made at `wall` ns (robot time `robot_s` s when known), to the
    /// reorder buffer, and writes what is due (`crate::log_clock`).
    fn write(&mut self, channel: u16, wall: u64, robot_s: Option<f64>, data: Vec<u8>) -> Result<(), String> {
        self.clock.push(channel, wall, robot_s, data);
        while let Some(m) = self.clock.pop_ready() {
            self.write_now(&m)?;
        }
        Ok(())
    }

    fn write_now(&mut self, m: &crate::log_clock::Stamped) -> Result<(), String> {
        self.seq = self.seq.wrapping_add(1);
        let h = mcap::records::MessageHeader {
            channel_id: m.channel,
            sequence: self.seq,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        self.w.write_to_known_channel(&h, &m.data).map_err(|e| error_chain(&e))
    }

    fn put<T: foxglove::Encode>(
        &mut self,
        channel: u16,
        wall: u64,
        robot_s: Option<f64>,
        msg: &T,
    ) -> Result<(), String> {
        let data = crate::log_schema::encode(msg)?;
        self.write(channel, wall, robot_s, data)
    }

    /// Writes a cycle record.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn cycle(&mut self, r: &CycleRecord) -> Result<(), String> {
        let rec = r.decode()?;
        self.put(self.cycle, r.wall_ns, Some(rec.tel.t), &crate::log_schema::Cycle::from(&rec))
    }

    /// Writes a measurement.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn measurement(&mut self, wall: u64, m: &Measurement, queued: bool) -> Result<(), String> {
        self.put(self.measurement, wall, None, &crate::log_schema::Measurement::new(m, queued))
    }

    /// Writes a frame as a `foxglove.RawImage`.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn frame(&mut self, wall: u64, f: &FrameImage) -> Result<(), String> {
        self.put(self.frame, wall, None, &crate::log_schema::raw_image(f, wall))
    }

    /// Writes the 3D scene of a cycle record (`crate::scene`): E and C in O from the robot
    /// pose `o_p_e`, `o_r_e` and the record's `theta`, and the arc, points and force.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn scene(
        &mut self,
        wall: u64,
        probe: &contactus_core::config::ProbeParams,
        rec: &contactus_core::CycleRecord,
        o_p_e: &contactus_core::types::Vec3,
        o_r_e: &contactus_core::types::Mat3,
    ) -> Result<(), String> {
        use contactus_core::types::Vec3;
        let (p_c, r_c) = crate::scene::contact_frame(probe, o_p_e, o_r_e, rec.tel.theta);
        let t = Some(rec.tel.t);
        self.put(self.tf, wall, t, &crate::scene::frame_transform(wall, "O", "E", o_p_e, o_r_e))?;
        self.put(self.tf, wall, t, &crate::scene::frame_transform(wall, "O", "C", &p_c, &r_c))?;
        let f = &rec.tel.o_f_tared;
        let update = crate::scene::scene_update(
            wall,
            probe,
            &Vec3::from(rec.tel.o_p_c),
            &Vec3::from(rec.o_p_d),
            &Vec3::new(f[0], f[1], f[2]),
            rec.tel.contact,
        );
        self.put(self.scene, wall, t, &update)
    }

    /// Writes an input record.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn input(&mut self, r: &InputRecord) -> Result<(), String> {
        self.write(self.input, r.wall_ns, Some(r.input.t), r.to_bytes().to_vec())
    }

    /// Writes a metadata record.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn metadata(&mut self, name: &str, metadata: &BTreeMap<String, String>) -> Result<(), String> {
        self.w
            .write_metadata(&mcap::records::Metadata { name: name.into(), metadata: metadata.clone() })
            .map_err(|e| error_chain(&e))
    }

    /// Writes an event.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn event(&mut self, e: &Event) -> Result<(), String> {
        self.put(self.event, e.wall_ns, None, &crate::log_schema::log_message(e, e.wall_ns))
    }

    /// Ends the current chunk and flushes it to the file.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn flush(&mut self) -> Result<(), String> {
        self.w.flush().map_err(|e| error_chain(&e))?;
        Ok(())
    }

    /// Gives the file up as it is, without the summary and footer (after a failed write).
    pub fn abandon(self) {
        // A deliberate leak of the writer's state (its chunk buffer, the open file), once per
        // run at most: the process ends soon after, and the OS closes the file.
        std::mem::forget(self);
    }

    /// Writes the summary and footer and closes the file.
    ///
    /// # Errors
    /// I/O or MCAP errors, as text.
    pub fn finish(mut self) -> Result<(), String> {
        while let Some(m) = self.clock.pop_any() {
            self.write_now(&m)?;
        }
        self.w.finish().map_err(|e| error_chain(&e))?;
        let mut inner = self.w.into_inner();
        inner.flush().map_err(|e| error_chain(&e))
    }
}

/// An error and its sources (`mcap`'s I/O error carries the OS error as its source).
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// Counters the writer shares with the rest of the run.
#[derive(Debug, Default)]
pub struct WriterShared {
    /// Set when the run is over; the writer drains what is queued and finishes the file.
    pub done: AtomicBool,
    /// Cycle records the real-time side could not queue.
    pub dropped: AtomicU64,
    /// Cycle records written.
    pub written: AtomicU64,
    /// Set at the first failed write; nothing is written after it.
    pub failed: AtomicBool,
    /// Input records the real-time side could not queue.
    pub inputs_dropped: AtomicU64,
    /// Frame images sent to the writer and not yet written; beyond [`FRAMES_PENDING_MAX`]
    /// the probe thread skips logging a frame (and counts it in `frames_skipped`).
    pub frames_pending: std::sync::atomic::AtomicUsize,
    /// Frame images not logged because the writer was behind.
    pub frames_skipped: AtomicU64,
}

/// Events of one kind written as they are before the rest are counted ([`EventLimiter`]).
pub const EVENTS_FIRST: u64 = 5;

/// Event kinds the limiter tells apart; beyond them, kinds share one count.
const EVENT_KINDS_MAX: usize = 64;

/// Rate limit of the logged events: of each kind (the message with its digits taken out, and
/// its level) the first [`EVENTS_FIRST`] are written as they are; the rest are counted, and
/// once a second each kind with a count gets one summary event ("12,345 more in the last
/// 1 s: ..."). A sender flooding bad messages thus costs a few events a second, not one each.
#[derive(Debug, Default)]
pub struct EventLimiter {
    /// Kind -> (events seen, events counted since the last summary, level, an example).
    kinds: BTreeMap<String, (u64, u64, &'static str, String)>,
}

impl EventLimiter {
    /// The kind of an event: its level and message without digits (a count, an address or a
    /// time does not make a new kind), at most 80 characters.
    fn kind(e: &Event) -> String {
        let mut k: String = e.message.chars().filter(|c| !c.is_ascii_digit()).take(80).collect();
        k.insert_str(0, e.level);
        k
    }

    /// `true`: write `e`; `false`: it is counted into its kind's next summary.
    pub fn admit(&mut self, e: &Event) -> bool {
        let mut kind = Self::kind(e);
        if !self.kinds.contains_key(&kind) && self.kinds.len() >= EVENT_KINDS_MAX {
            kind = format!("{}(other kinds)", e.level);
        }
        let entry = self.kinds.entry(kind).or_insert_with(|| (0, 0, e.level, e.message.clone()));
        entry.0 += 1;
        if entry.0 <= EVENTS_FIRST {
            return true;
        }
        entry.1 += 1;
        entry.3.clone_from(&e.message);
        false
    }

    /// One summary event per kind with events counted since the last call (`wall_ns` their
    /// time; `secs` the time since the last call, for the text); the counts start again.
    pub fn summaries(&mut self, wall_ns: u64, secs: f64) -> Vec<Event> {
        let mut out = Vec::new();
        for (_, counted, level, example) in self.kinds.values_mut() {
            if *counted > 0 {
                out.push(Event {
                    wall_ns,
                    level,
                    message: format!(
                        "{} more events like this in the last {secs:.0} s: {example}",
                        thousands(*counted)
                    ),
                });
                *counted = 0;
            }
        }
        out
    }
}

/// `12345` as `12,345`.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Frame images the writer may have pending before the probe thread skips logging frames.
pub const FRAMES_PENDING_MAX: usize = 16;

/// Notes the writer handles per pass before it drains the real-time queues again.
const NOTES_PER_PASS: usize = 32;

/// A cycle's robot pose, from its input record: cycle, `o_p_e`, `o_r_e`.
type CyclePose = (u64, contactus_core::types::Vec3, contactus_core::types::Mat3);

/// The pose of `cycle` among the drained `poses` (oldest first), dropping the older ones;
/// `None` when that cycle's input record has not been drained (or was dropped).
fn pose_of(
    poses: &mut std::collections::VecDeque<CyclePose>,
    cycle: u64,
) -> Option<(contactus_core::types::Vec3, contactus_core::types::Mat3)> {
    while poses.front().is_some_and(|(c, _, _)| *c < cycle) {
        poses.pop_front();
    }
    poses.front().filter(|(c, _, _)| *c == cycle).map(|(_, p, r)| (*p, *r))
}

/// The writer thread's body: drains the cycle queue and the notes until `shared.done`, then
/// finishes the file. At the first write error it sets `shared.failed`, prints the error at
/// once, and from then on only drains (the producers never block) without touching the file:
/// after a partial write the file ends in a truncated chunk, and readers read up to the last
/// complete one ([`read_log`]). Returns that first error.
pub fn run_writer(
    mut log: LogWriter,
    mut cycles: heapless::spsc::Consumer<'_, CycleRecord>,
    mut inputs: heapless::spsc::Consumer<'_, InputRecord>,
    notes: &Receiver<Note>,
    shared: &WriterShared,
    probe: Option<contactus_core::config::ProbeParams>,
) -> Result<(), String> {
    // The robot pose of each recent cycle (from the input records, which are drained first),
    // so a cycle record's scene uses its own cycle's pose; and the robot time of the last scene.
    let mut poses: std::collections::VecDeque<CyclePose> = std::collections::VecDeque::new();
    let mut last_scene = f64::NEG_INFINITY;
    // Cycle records due for a scene whose pose was not drained yet (their input records were
    // pushed after this pass drained the inputs): drawn on the next pass, oldest first.
    let mut scene_pending: std::collections::VecDeque<(u64, contactus_core::CycleRecord)> =
        std::collections::VecDeque::new();
    let mut first_err: Option<String> = None;
    let mut keep = |r: Result<(), String>| {
        if let Err(e) = r
            && first_err.is_none()
        {
            eprintln!("error: log write failed: {e}; nothing more is written to the log");
            shared.failed.store(true, Ordering::SeqCst);
            first_err = Some(e);
        }
    };
    let mut last_flush = Instant::now();
    let mut limiter = EventLimiter::default();
    let mut last_summary = Instant::now();
    loop {
        let done = shared.done.load(Ordering::Acquire);
        let ok = |s: &WriterShared| !s.failed.load(Ordering::Relaxed);
        while let Some(r) = inputs.dequeue() {
            if ok(shared) {
                keep(log.input(&r));
                if probe.is_some() {
                    let x = r.input;
                    if poses.len() >= 2 * INPUT_QUEUE {
                        poses.pop_front();
                    }
                    poses.push_back((r.cycle, x.o_p_e, x.o_r_e));
                }
            }
        }
        let mut n = 0u64;
        if let Some(p) = &probe {
            while let Some((wall, rec)) = scene_pending.pop_front() {
                if let Some((o_p_e, o_r_e)) = pose_of(&mut poses, rec.cycle)
                    && ok(shared)
                {
                    keep(log.scene(wall, p, &rec, &o_p_e, &o_r_e));
                }
            }
        }
        while let Some(r) = cycles.dequeue() {
            if ok(shared) {
                keep(log.cycle(&r));
                n += 1;
                if let (Some(p), Ok(rec)) = (&probe, r.decode())
                    && rec.tel.t - last_scene >= 1.0 / crate::scene::SCENE_HZ
                {
                    if let Some((o_p_e, o_r_e)) = pose_of(&mut poses, rec.cycle)
                        && ok(shared)
                    {
                        last_scene = rec.tel.t;
                        keep(log.scene(r.wall_ns, p, &rec, &o_p_e, &o_r_e));
                    } else if poses.back().is_none_or(|(c, _, _)| *c < rec.cycle) && scene_pending.len() < 256
                    {
                        last_scene = rec.tel.t;
                        scene_pending.push_back((r.wall_ns, rec));
                    }
                }
            }
        }
        shared.written.fetch_add(n, Ordering::Relaxed);
        // A bounded number of notes per pass (frames are large), so the queues of the
        // real-time side are drained again soon; everything once the run is over.
        let budget = if done { usize::MAX } else { NOTES_PER_PASS };
        let mut handled = 0usize;
        while handled < budget {
            let Ok(note) = notes.try_recv() else { break };
            handled += 1;
            if let Note::Frame(..) = note {
                shared.frames_pending.fetch_sub(1, Ordering::Relaxed);
            }
            if ok(shared) {
                keep(match &note {
                    Note::Measurement(w, m, queued) => log.measurement(*w, m, *queued),
                    Note::Event(e) if limiter.admit(e) => log.event(e),
                    Note::Event(_) => Ok(()),
                    Note::Metadata(name, md) => log.metadata(name, md),
                    Note::Frame(w, f) => log.frame(*w, f),
                });
            }
        }
        if done || last_summary.elapsed() >= Duration::from_secs(1) {
            let secs = last_summary.elapsed().as_secs_f64().max(1.0);
            last_summary = Instant::now();
            for e in limiter.summaries(wall_ns(), secs) {
                if ok(shared) {
                    keep(log.event(&e));
                }
            }
        }
        if done {
            break;
        }
        if handled == budget {
            continue;
        }
        if ok(shared) && last_flush.elapsed() >= Duration::from_secs(1) {
            keep(log.flush());
            last_flush = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if shared.failed.load(Ordering::Relaxed) {
        // `mcap::Writer`'s drop would try to write the summary and footer after the failed
        // write, behind a partial record; the file must end where the failure left it. The
        // writer (its buffers and the file handle) is released without that.
        log.abandon();
        return first_err.map_or(Ok(()), Err);
    }
    // What the writer could not keep, said once at the end.
    let losses = [
        (shared.dropped.load(Ordering::Relaxed), "cycle records dropped (writer behind)"),
        (
            shared.frames_skipped.load(Ordering::Relaxed),
            "frame images not logged (writer behind); their measurements are in the log",
        ),
        (
            shared.inputs_dropped.load(Ordering::Relaxed),
            "input records dropped (writer behind): the log does not replay",
        ),
    ];
    for (n, what) in losses {
        if n > 0 {
            keep(log.event(&Event { wall_ns: wall_ns(), level: "warn", message: format!("{n} {what}") }));
        }
    }
    let forward = log.stamped_forward();
    if forward > 0 {
        keep(log.event(&Event {
            wall_ns: wall_ns(),
            level: "info",
            message: format!(
                "{forward} messages arrived after the reorder window: logged at the log time of the one before them, their publish time their own"
            ),
        }));
    }
    keep(log.finish());
    first_err.map_or(Ok(()), Err)
}

/// Messages of one topic of a log, as JSON values, with the metadata and what did not read
/// (damage, with its byte offset; a truncated file reads up to its last complete chunk).
#[derive(Debug, Default)]
pub struct LogContents {
    /// Topic -> (publish time ns: the wall clock when the message was made, message as JSON,
    /// [`crate::log_schema::decode`]; `null` when it does not decode) in file order.
    pub topics: BTreeMap<String, Vec<(u64, serde_json::Value)>>,
    /// `contactus.run` metadata.
    pub metadata: BTreeMap<String, String>,
    /// `contactus.replay` metadata (empty when the log has none).
    pub replay: BTreeMap<String, String>,
    /// `/contactus/input` records in file order (not in `topics`); records of another length
    /// are counted in `bad_inputs`.
    pub inputs: Vec<InputRecord>,
    /// Input messages that did not parse.
    pub bad_inputs: usize,
    /// Frame images (`/contactus/frame`) in the log; not read into `topics`.
    pub frames: usize,
    /// The parts of the file that did not read, in file order ([`crate::log_read`]); the
    /// rest was read. Values outside the chunks (metadata) are only checked by the
    /// data-section CRC: believe them only when this is empty.
    pub damage: Vec<crate::log_read::Damage>,
}

impl LogContents {
    /// The damage as one line: the first report and how many more (`None`: undamaged).
    #[must_use]
    pub fn damage_line(&self) -> Option<String> {
        damage_line(&self.damage)
    }
}

/// Damage reports as one line: the first and how many more (`None`: undamaged).
#[must_use]
pub fn damage_line(damage: &[crate::log_read::Damage]) -> Option<String> {
    let first = damage.first()?;
    Some(match damage.len() {
        1 => first.to_string(),
        n => format!("{first} (and {} more damage reports)", n - 1),
    })
}

/// Opens a log for a bounded walk over its records ([`crate::log_read::LogWalker`]).
///
/// # Errors
/// The file cannot be opened, or it is not MCAP at all.
pub fn walk_log(path: &Path) -> Result<crate::log_read::LogWalker<File>, String> {
    let f = File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    crate::log_read::LogWalker::new(f)
        .map_err(|e| format!("{}: not a readable MCAP file: {e}", path.display()))
}

/// Reads every message of a log.
///
/// # Errors
/// The file cannot be read or is not MCAP at all.
pub fn read_log(path: &Path) -> Result<LogContents, String> {
    Ok(collect(walk_log(path)?))
}

/// Reads every message of a log held in `src` (a `std::io::Cursor` over bytes, for one).
///
/// # Errors
/// `src` cannot be read or is not MCAP at all.
pub fn read_log_from<R: std::io::Read + std::io::Seek>(src: R) -> Result<LogContents, String> {
    Ok(collect(crate::log_read::LogWalker::new(src).map_err(|e| format!("not a readable MCAP file: {e}"))?))
}

fn collect<R: std::io::Read + std::io::Seek>(walker: crate::log_read::LogWalker<R>) -> LogContents {
    use crate::log_decode::{Decoded, decode};
    use crate::log_read::Item;
    let mut out = LogContents::default();
    for item in walker {
        match item {
            Item::Message(m) => match decode(&m) {
                Decoded::Frame => out.frames += 1,
                Decoded::Input(r) => out.inputs.push(r),
                Decoded::Undecodable(_) if &*m.topic == TOPIC_INPUT => out.bad_inputs += 1,
                Decoded::Json(v) => {
                    out.topics.entry(m.topic.to_string()).or_default().push((m.publish_time, v))
                }
                Decoded::Undecodable(_) => {
                    out.topics
                        .entry(m.topic.to_string())
                        .or_default()
                        .push((m.publish_time, serde_json::Value::Null));
                }
            },
            Item::Metadata(_, name, md) => match name.as_str() {
                "contactus.run" => out.metadata = md,
                "contactus.replay" => out.replay = md,
                _ => {}
            },
            Item::Damage(d) => out.damage.push(d),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use contactus_core::Telemetry;

    fn tel(t: f64) -> Telemetry {
        Telemetry {
            t,
            theta: 0.1,
            theta_dot: 0.0,
            weight: 1.0,
            contact: true,
            stale: false,
            o_p_c: [0.5, 0.0, 0.3],
            x_p: [0.0; 3],
            x_r: [0.0; 3],
            o_f_tared: [0.0, 0.0, -15.0, 0.0, 0.0, 0.0],
            tau: [0.0; 7],
            fault: None,
        }
    }

    #[test]
    fn a_logged_frame_reads_back_as_the_image_it_was() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.mcap");
        let mut log = LogWriter::create(&path, BTreeMap::new()).unwrap();
        let px: Vec<u8> = [1.5f32, -2.0, 0.0, 7.25, 1e-3, 3.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let img = FrameImage { width: 3, height: 2, encoding: "32FC1", bytes_per_pixel: 4, data: px };
        log.frame(1_700_000_000_123_456_789, &img).unwrap();
        log.finish().unwrap();
        let buf = std::fs::read(&path).unwrap();
        let msg = mcap::MessageStream::new(&buf)
            .unwrap()
            .map(Result::unwrap)
            .find(|m| m.channel.topic == TOPIC_FRAME);
        let back = FrameImage::from_raw_image(&msg.unwrap().data).unwrap();
        assert_eq!(back, img);
        // Not an image: named, not a panic (the other failures: `log_schema`).
        assert!(FrameImage::from_raw_image(b"not protobuf").is_err());
    }

    #[test]
    fn a_flood_of_one_event_kind_is_logged_as_its_first_few_and_a_count() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flood.mcap");
        let log = LogWriter::create(&path, BTreeMap::new()).unwrap();
        let mut q: Box<CycleQueue> = Box::new(heapless::spsc::Queue::new());
        let (_, c) = q.split();
        let mut iq: Box<InputQueue> = Box::new(heapless::spsc::Queue::new());
        let (_, ic) = iq.split();
        let (tx, rx) = std::sync::mpsc::channel();
        let flood = 100_000u64;
        for i in 0..flood {
            let message = format!("probe stream: message {i} rejected: bad CRC");
            tx.send(Note::Event(Event { wall_ns: i, level: "warn", message })).unwrap();
        }
        tx.send(Note::Event(Event { wall_ns: 0, level: "info", message: "run ended".into() })).unwrap();
        let shared = WriterShared::default();
        shared.done.store(true, Ordering::Release);
        run_writer(log, c, ic, &rx, &shared, None).unwrap();
        let events = &read_log(&path).unwrap().topics[TOPIC_EVENT];
        let text: Vec<&str> = events.iter().map(|(_, v)| v["message"].as_str().unwrap()).collect();
        assert!(text.len() <= 10, "{} events logged: {:?}", text.len(), &text[..12.min(text.len())]);
        assert!(text.contains(&"run ended"), "another kind passes: {text:?}");
        // Every flooded event is either logged or counted in a summary.
        let logged = text.iter().filter(|m| m.starts_with("probe stream: message")).count() as u64;
        let counted: u64 = text
            .iter()
            .filter_map(|m| m.split(" more events like this").next().filter(|_| m.contains(" more events")))
            .map(|n| n.replace(',', "").parse::<u64>().unwrap())
            .sum();
        assert_eq!(logged, EVENTS_FIRST);
        assert_eq!(logged + counted, flood, "{text:?}");
        assert_eq!(thousands(12_345), "12,345");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1_000_000), "1,000,000");
    }

    #[test]
    fn a_finished_log_reads_back_every_record_by_topic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut md = BTreeMap::new();
        md.insert("command".to_string(), "contactus run".to_string());
        let log = LogWriter::create(&path, md).unwrap();
        let mut q: Box<CycleQueue> = Box::new(heapless::spsc::Queue::new());
        let (mut p, c) = q.split();
        let (tx, rx) = std::sync::mpsc::channel();
        for i in 0..100u64 {
            let rec = contactus_core::CycleRecord {
                cycle: i,
                elapsed: i as f64 * 1e-3,
                success_rate: 1.0,
                o_p_d: [0.5, 0.0, 0.3],
                tel: tel(i as f64 * 1e-3),
            };
            p.enqueue(CycleRecord::encode(1 + i, &rec).unwrap()).unwrap();
        }
        let m = Measurement { t: 0.05, seq: 0, peak: 3000.0, contact: true, loc: None };
        tx.send(Note::Measurement(7, m, true)).unwrap();
        tx.send(Note::Event(Event { wall_ns: 9, level: "info", message: "hello".into() })).unwrap();
        let shared = WriterShared::default();
        shared.done.store(true, Ordering::Release);
        let mut iq: Box<InputQueue> = Box::new(heapless::spsc::Queue::new());
        let (mut ip, ic) = iq.split();
        let input = InputRecord {
            wall_ns: 11,
            cycle: 3,
            input: contactus_core::controller::RobotInput::from_array(&core::array::from_fn(|i| {
                (i as f64).sqrt() - 4.5
            })),
            success_rate: 0.97,
            stop: true,
            drained: 2,
            finish: false,
            tau: [0.5, -1.0, f64::MIN_POSITIVE, 0.0, -0.0, 1e300, 3.0],
        };
        ip.enqueue(input).unwrap();
        run_writer(log, c, ic, &rx, &shared, None).unwrap();
        let got = read_log(&path).unwrap();
        assert_eq!(got.damage, []);
        assert_eq!(got.topics[TOPIC_CYCLE].len(), 100);
        assert_eq!(got.topics[TOPIC_CYCLE][42].1["cycle"], 42);
        assert_eq!(got.topics[TOPIC_CYCLE][42].1["o_f_tared"][2], -15.0);
        assert_eq!(got.topics[TOPIC_MEASUREMENT][0].1["peak"], 3000.0);
        assert_eq!(got.topics[TOPIC_EVENT][0].1["message"], "hello");
        assert_eq!(got.metadata["command"], "contactus run");
        assert_eq!(got.topics[TOPIC_MEASUREMENT][0].1["queued"], true);
        // The input record comes back bit for bit (-0.0 and subnormal bounds included).
        assert_eq!(got.inputs.len(), 1);
        let back = got.inputs[0];
        assert_eq!(back.to_bytes(), input.to_bytes());
        assert_eq!((back.cycle, back.stop, back.finish, back.drained, back.wall_ns), (3, true, false, 2, 11));
        assert_eq!(back.tau[4].to_bits(), (-0.0f64).to_bits());
    }
}
