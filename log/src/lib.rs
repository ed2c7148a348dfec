//! `contactus-log`: the flight recorder of `contactus run`, and everything that reads its logs.
//!
//! A run log is an MCAP file (open it in Foxglove or rerun) of protobuf messages with their
//! descriptors (the Foxglove SDK's schemas and two of our own), written off the real-time
//! thread, in the robot's clock and in order. One file per part, read top-down:
//!
//! | part | module | what it owns |
//! | --- | --- | --- |
//! | records | [`records`] | what the run hands the writer (`CycleRecord`, `InputRecord`, `Note`), the topics, the wall clock |
//! | writer thread | [`thread`] | `run_writer`: drains the queues, flushes, finishes the file; events rate-limited |
//! | file | [`writer`] | `LogWriter`: schemas, channels, one method per kind of message |
//! | encodings | [`schema`] | each topic's message, encoded and decoded in one place |
//! | clock | [`clock`] | `log_time` on the robot's clock, through a bounded reorder buffer |
//! | live view | [`live`] | `LiveSink`: the Foxglove WebSocket server of `contactus run --live`, fed by the writer |
//! | 3D scene | [`scene`] | `foxglove.FrameTransform` and `foxglove.SceneUpdate` from the cycle records |
//! | reading | [`read`] | the bounded, CRC-checking walk (`LogWalker`, damage located), per-topic decoding, `read_log` |
//! | `contactus log summary` | [`summary`] | a run in numbers, in one bounded pass |
//! | `contactus log export` | [`export`] | one CSV file per topic, in two bounded passes |
//! | `contactus replay` | [`replay`] | the core's loop body re-run on the recorded inputs, bit for bit |
//!
//! The byte formats are `docs/records.md`. The command line of `log` and `replay` (arguments,
//! exit status) is the `contactus` crate's; the method (the records' contents, the loop body
//! a replay re-runs) is `contactus-core`'s.
#![forbid(unsafe_code)]

pub mod clock;
pub mod export;
#[cfg(feature = "live")]
pub mod live;
pub mod read;
pub mod records;
pub mod replay;
pub mod scene;
pub mod schema;
pub mod summary;
pub mod thread;
pub mod writer;
