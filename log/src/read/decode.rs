//! Per-topic decoding of a run log's message payloads for the readers: each channel's protobuf
//! message ([`crate::schema`], which owns the encodings) as a JSON value, and
//! `/contactus/input`, whose fixed little-endian layout is `docs/records.md`.
//!
//! The payloads come from [`LogWalker`](super::LogWalker), which has already checked their
//! chunk's CRC; a payload that still does not decode is a writer fault or a foreign log, and
//! is reported as [`Decoded::Undecodable`] rather than guessed at.

use super::Message;
use crate::records::{InputRecord, TOPIC_FRAME, TOPIC_INPUT};

/// A message payload, decoded by its topic. (An input record is large and decoded once per
/// cycle of the log; it is moved, not boxed, as the value is short-lived.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded {
    /// `/contactus/input`: an input record, stamped with the message's publish (wall) time.
    Input(InputRecord),
    /// `/contactus/frame`: a probe image (not decoded here: a long run holds gigabytes).
    Frame,
    /// Any other channel (cycle, measurement, event, tf, scene): the message as a JSON value.
    Json(serde_json::Value),
    /// A payload that is not what its topic carries: what is wrong.
    Undecodable(String),
}

/// Decodes `m` by its topic.
#[must_use]
pub fn decode(m: &Message) -> Decoded {
    match &*m.topic {
        TOPIC_FRAME => Decoded::Frame,
        TOPIC_INPUT => crate::schema::decode_input(m.publish_time, &m.data).map_or_else(
            || Decoded::Undecodable(format!("an input record of {} bytes", m.data.len())),
            Decoded::Input,
        ),
        topic => match crate::schema::decode(topic, &m.data) {
            Ok(v) => Decoded::Json(v),
            Err(e) => Decoded::Undecodable(e),
        },
    }
}
