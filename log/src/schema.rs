//! The messages of a run log, in one place: what each topic carries, how one message is
//! encoded (protobuf, with the schema descriptors Foxglove, `@mcap/core` and rerun read) and
//! how a reader turns the bytes of one message back into a value.
//!
//! | topic                    | schema                   | from                             |
//! |--------------------------|--------------------------|----------------------------------|
//! | `/contactus/cycle`       | `cycle.Cycle`            | [`Cycle`] (this module)          |
//! | `/contactus/measurement` | `measurement.Measurement`  | [`Measurement`] (this module) |
//! | `/contactus/event`       | `foxglove.Log`           | the Foxglove SDK                 |
//! | `/contactus/frame`       | `foxglove.RawImage`      | the Foxglove SDK                 |
//! | `/contactus/tf`          | `foxglove.FrameTransform`| the Foxglove SDK                 |
//! | `/contactus/scene`       | `foxglove.SceneUpdate`   | the Foxglove SDK                 |
//! | `/contactus/input`       | none (`contactus.input.v1` layout, `docs/records.md`) | core |
//!
//! The two messages of our own are written with the SDK's `Encode` derive (its descriptor goes
//! into the file; the derive names a schema `<lowercase struct name>.<struct name>`) and read
//! with a `prost` derive of the same struct: the SDK numbers the fields 1, 2, … in declaration
//! order, and the `tag`s below say the same (the tests decode the SDK's bytes with them, and
//! the viewers' readers decode them with the descriptor, `tests/tests/suite/log_viewers.rs`).
//!
//! Readers call [`decode`] (topic, bytes → the message as JSON, the field names of the schema)
//! or, for a frame, [`decode_frame`] (bytes → [`FrameImage`]); [`decode_input`] reads the replay
//! channel. Units and frames are those of `contactus_core::record::Telemetry` and
//! `contactus_core::Measurement`: SI units, vectors in the robot base frame O.

use bytes::Bytes;

use foxglove::messages::{RawImage, Timestamp, log::Level};
use serde_json::{Value, json};

use crate::records::{Event, FrameImage, InputRecord};

/// One logged control cycle (`cycle.Cycle`): the loop body's `CycleRecord`, flat.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message, serde::Serialize)]
pub struct Cycle {
    /// Cycle index (1 for the first cycle of the motion).
    #[prost(uint64, tag = "1")]
    pub cycle: u64,
    /// Robot time since the first cycle, s.
    #[prost(double, tag = "2")]
    pub elapsed: f64,
    /// `control_command_success_rate` of the robot state, 0..=1.
    #[prost(double, tag = "3")]
    pub success_rate: f64,
    /// Desired contact point `p_d`, O, m (x, y, z).
    #[prost(double, repeated, tag = "4")]
    pub o_p_d: Vec<f64>,
    /// Robot time, s.
    #[prost(double, tag = "5")]
    pub t: f64,
    /// `theta_C`, rad.
    #[prost(double, tag = "6")]
    pub theta: f64,
    /// `thetadot_C`, rad/s.
    #[prost(double, tag = "7")]
    pub theta_dot: f64,
    /// Image weight of the estimator target, 0..=1.
    #[prost(double, tag = "8")]
    pub weight: f64,
    /// Image contact state.
    #[prost(bool, tag = "9")]
    pub contact: bool,
    /// Image stream stale.
    #[prost(bool, tag = "10")]
    pub stale: bool,
    /// Contact point `p_C`, O, m.
    #[prost(double, repeated, tag = "11")]
    pub o_p_c: Vec<f64>,
    /// Position error `x_p`, O, m.
    #[prost(double, repeated, tag = "12")]
    pub x_p: Vec<f64>,
    /// Orientation error `x_R`, O, rad.
    #[prost(double, repeated, tag = "13")]
    pub x_r: Vec<f64>,
    /// Tared, filtered wrench at E, O: force N (x, y, z) then moment N m.
    #[prost(double, repeated, tag = "14")]
    pub o_f_tared: Vec<f64>,
    /// Torque command, N m, joints 1..7.
    #[prost(double, repeated, tag = "15")]
    pub tau: Vec<f64>,
    /// Latched fault (the `Fault` variant's name), absent without one.
    #[prost(string, optional, tag = "16")]
    pub fault: Option<String>,
}

impl From<&contactus_core::CycleRecord> for Cycle {
    fn from(r: &contactus_core::CycleRecord) -> Self {
        let t = &r.tel;
        Self {
            cycle: r.cycle,
            elapsed: r.elapsed,
            success_rate: r.success_rate,
            o_p_d: r.o_p_d.to_vec(),
            t: t.t,
            theta: t.theta,
            theta_dot: t.theta_dot,
            weight: t.weight,
            contact: t.contact,
            stale: t.stale,
            o_p_c: t.o_p_c.to_vec(),
            x_p: t.x_p.to_vec(),
            x_r: t.x_r.to_vec(),
            o_f_tared: t.o_f_tared.to_vec(),
            tau: t.tau.to_vec(),
            // The serde name of the variant, as the JSON logs had it.
            fault: t.fault.and_then(|f| serde_json::to_value(f).ok()?.as_str().map(str::to_string)),
        }
    }
}

/// The contact-centre estimate of a measurement (`localization.Localization`).
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message, serde::Serialize)]
pub struct Localization {
    /// Parabola amplitude `a*`.
    #[prost(double, tag = "1")]
    pub a: f64,
    /// Contact-centre column `b*`.
    #[prost(double, tag = "2")]
    pub b: f64,
    /// Fit residual.
    #[prost(double, tag = "3")]
    pub residual: f64,
    /// Valid columns `|V|`.
    #[prost(uint32, tag = "4")]
    pub valid: u32,
    /// Contact angle `theta_C`, rad.
    #[prost(double, tag = "5")]
    pub theta: f64,
}

/// One logged measurement (`measurement.Measurement`): what a frame said, and whether it was
/// handed to the loop.
#[derive(Clone, PartialEq, foxglove::Encode, prost::Message, serde::Serialize)]
pub struct Measurement {
    /// Acquisition time of the frame on the loop's clock (the robot time), s.
    #[prost(double, tag = "1")]
    pub t: f64,
    /// Frame sequence number (wraps).
    #[prost(uint32, tag = "2")]
    pub seq: u32,
    /// Column-profile peak `A_c`, pixel-sum units.
    #[prost(double, tag = "3")]
    pub peak: f64,
    /// Contact state `S_c`.
    #[prost(bool, tag = "4")]
    pub contact: bool,
    /// Contact-centre estimate, absent out of contact.
    #[prost(message, optional, tag = "5")]
    pub loc: Option<Localization>,
    /// Handed to the loop.
    #[prost(bool, tag = "6")]
    pub queued: bool,
}

impl Measurement {
    /// The message of `m`.
    #[must_use]
    pub fn new(m: &contactus_core::Measurement, queued: bool) -> Self {
        Self {
            t: m.t,
            seq: m.seq,
            peak: m.peak,
            contact: m.contact,
            loc: m.loc.map(|l| Localization {
                a: l.a,
                b: l.b,
                residual: l.residual,
                valid: u32::from(l.valid),
                theta: l.theta,
            }),
            queued,
        }
    }

    /// The core's measurement (`None` when `valid` does not fit its `u16`).
    #[must_use]
    pub fn measurement(&self) -> Option<contactus_core::Measurement> {
        let loc = match &self.loc {
            Some(l) => Some(contactus_core::measurement::Localization {
                a: l.a,
                b: l.b,
                residual: l.residual,
                valid: u16::try_from(l.valid).ok()?,
                theta: l.theta,
            }),
            None => None,
        };
        Some(contactus_core::Measurement {
            t: self.t,
            seq: self.seq,
            peak: self.peak,
            contact: self.contact,
            loc,
        })
    }
}

/// A protobuf timestamp from ns (saturating at the u32 seconds' end, 2106).
#[must_use]
pub fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    // Below 1e9: fits.
    let nsec = u32::try_from(ns % 1_000_000_000).unwrap_or(0);
    Timestamp::new(sec, nsec)
}

/// An event as a `foxglove.Log` (`name` = "contactus", the level mapped to the SDK's).
#[must_use]
pub fn log_message(e: &Event, ns: u64) -> foxglove::messages::Log {
    let level = match e.level {
        "error" => Level::Error,
        "warn" => Level::Warning,
        _ => Level::Info,
    };
    foxglove::messages::Log {
        timestamp: Some(timestamp(ns)),
        level: level as i32,
        message: e.message.clone(),
        name: "contactus".into(),
        file: String::new(),
        line: 0,
    }
}

/// A frame as a `foxglove.RawImage` in frame `probe`.
#[must_use]
pub fn raw_image(f: &FrameImage, ns: u64) -> RawImage {
    RawImage {
        timestamp: Some(timestamp(ns)),
        frame_id: "probe".into(),
        width: f.width,
        height: f.height,
        encoding: f.encoding.into(),
        step: f.width.saturating_mul(f.bytes_per_pixel),
        data: Bytes::copy_from_slice(&f.data),
    }
}

/// The encoded bytes of a message of the SDK's `Encode` trait.
///
/// # Errors
/// The SDK's encoding error, as text (its buffer grows, so only on a bug).
pub fn encode<T: foxglove::Encode>(msg: &T) -> Result<Vec<u8>, String> {
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    msg.encode(&mut buf).map_err(|e| format!("encoding a message: {e}"))?;
    Ok(buf)
}

/// A schema as an MCAP schema record needs it: (name, encoding, data).
pub type SchemaParts = (String, String, Vec<u8>);

/// The schema of `T` as an MCAP schema record needs it: (name, encoding, data).
///
/// # Errors
/// `T` has no schema (not the case for any type here).
pub fn schema<T: foxglove::Encode>() -> Result<SchemaParts, String> {
    let s = T::get_schema().ok_or("a message type without a schema")?;
    Ok((s.name, s.encoding, s.data.into_owned()))
}

fn bad(topic: &str, e: impl std::fmt::Display) -> String {
    format!("{topic}: not a message of its schema: {e}")
}

/// Decodes a cycle message.
///
/// # Errors
/// The bytes are not a `cycle.Cycle`.
pub fn decode_cycle(data: &[u8]) -> Result<Cycle, String> {
    <Cycle as prost::Message>::decode(data).map_err(|e| bad(crate::records::TOPIC_CYCLE, e))
}

/// Decodes a measurement message.
///
/// # Errors
/// The bytes are not a `measurement.Measurement`.
pub fn decode_measurement(data: &[u8]) -> Result<Measurement, String> {
    <Measurement as prost::Message>::decode(data).map_err(|e| bad(crate::records::TOPIC_MEASUREMENT, e))
}

/// Decodes an event: its level (`info`, `warn`, `error`) and message.
///
/// # Errors
/// The bytes are not a `foxglove.Log`.
pub fn decode_event(data: &[u8]) -> Result<(&'static str, String), String> {
    let log = <foxglove::messages::Log as prost::Message>::decode(data)
        .map_err(|e| bad(crate::records::TOPIC_EVENT, e))?;
    let level = match Level::try_from(log.level) {
        Ok(Level::Error | Level::Fatal) => "error",
        Ok(Level::Warning) => "warn",
        _ => "info",
    };
    Ok((level, log.message))
}

/// Decodes a frame: a `foxglove.RawImage` of `mono8`, `16UC1` or `32FC1` pixels, tightly
/// packed (`step = width * bytes per pixel`).
///
/// # Errors
/// A message naming what is wrong: not a `RawImage`, another encoding, a step or a pixel count
/// that does not match the size.
pub fn decode_frame(data: &[u8]) -> Result<FrameImage, String> {
    let img = <RawImage as prost::Message>::decode(data).map_err(|e| bad(crate::records::TOPIC_FRAME, e))?;
    let (encoding, bytes_per_pixel) = match img.encoding.as_str() {
        "mono8" => ("mono8", 1u32),
        "16UC1" => ("16UC1", 2),
        "32FC1" => ("32FC1", 4),
        other => return Err(format!("encoding {other:?} is not mono8, 16UC1 or 32FC1")),
    };
    let (width, height) = (img.width, img.height);
    if u64::from(img.step) != u64::from(width) * u64::from(bytes_per_pixel) {
        return Err(format!("step {} for {width} columns of {encoding}", img.step));
    }
    let expected = u64::from(width) * u64::from(height) * u64::from(bytes_per_pixel);
    if img.data.len() as u64 != expected {
        return Err(format!("{} bytes of data for {width}x{height} {encoding}", img.data.len()));
    }
    Ok(FrameImage { width, height, encoding, bytes_per_pixel, data: img.data.to_vec() })
}

impl FrameImage {
    /// Reads a logged `foxglove.RawImage` message back ([`decode_frame`]).
    ///
    /// # Errors
    /// A message naming what is wrong: not a `RawImage`, the encoding, the step, or a pixel
    /// count that is not `width * height`.
    pub fn from_raw_image(msg: &[u8]) -> Result<Self, String> {
        decode_frame(msg)
    }
}

/// Decodes an input record (the replay channel), stamped `log_time`; `None` for bytes of
/// another length.
#[must_use]
pub fn decode_input(log_time: u64, data: &[u8]) -> Option<InputRecord> {
    InputRecord::from_bytes(log_time, data)
}

/// One message of `topic` as JSON with the field names of its schema (what `log summary`,
/// `log export` and `replay` read): a cycle and a measurement flat as their structs (`loc`
/// `null` when absent, `fault` `null` without one); an event `{level, message}`; a transform,
/// a scene or an image in the SDK's serde form (image data in base64). Non-finite numbers are
/// `null`, as JSON has no such numbers.
///
/// # Errors
/// An unknown topic (the input channel included: [`decode_input`]) or bytes that are not a
/// message of the topic's schema.
pub fn decode(topic: &str, data: &[u8]) -> Result<Value, String> {
    let to_json = |v: Result<Value, serde_json::Error>| v.map_err(|e| bad(topic, e));
    match topic {
        crate::records::TOPIC_CYCLE => to_json(serde_json::to_value(decode_cycle(data)?)),
        crate::records::TOPIC_MEASUREMENT => to_json(serde_json::to_value(decode_measurement(data)?)),
        crate::records::TOPIC_EVENT => {
            let (level, message) = decode_event(data)?;
            Ok(json!({"level": level, "message": message}))
        }
        crate::records::TOPIC_FRAME => to_json(serde_json::to_value(
            <RawImage as prost::Message>::decode(data).map_err(|e| bad(topic, e))?,
        )),
        crate::records::TOPIC_TF => to_json(serde_json::to_value(
            <foxglove::messages::FrameTransform as prost::Message>::decode(data)
                .map_err(|e| bad(topic, e))?,
        )),
        crate::records::TOPIC_SCENE => to_json(serde_json::to_value(
            <foxglove::messages::SceneUpdate as prost::Message>::decode(data).map_err(|e| bad(topic, e))?,
        )),
        other => Err(format!("{other}: no decoder for this topic")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> contactus_core::CycleRecord {
        contactus_core::CycleRecord {
            cycle: 42,
            elapsed: 0.041,
            success_rate: 0.97,
            o_p_d: [0.5, -0.0, 0.3],
            tel: contactus_core::Telemetry {
                t: 12.5,
                theta: -0.1,
                theta_dot: 1e-300,
                weight: 0.25,
                contact: true,
                stale: false,
                o_p_c: [0.5, 0.01, 0.29],
                x_p: [1e-3, -2e-3, 3e-3],
                x_r: [0.0, 0.5, -0.5],
                o_f_tared: [0.1, 0.2, -15.0, 0.01, 0.02, 0.03],
                tau: [1.0, -2.0, 3.0, -4.0, 0.5, -0.25, f64::MIN_POSITIVE],
                fault: Some(contactus_core::safety::Fault::ForceLimit),
            },
        }
    }

    #[test]
    fn the_sdk_encoding_and_the_prost_decoding_of_a_cycle_agree() {
        let msg = Cycle::from(&record());
        let bytes = encode(&msg).unwrap();
        // The SDK writes repeated numbers unpacked and default values explicitly, prost packs
        // and omits them: other bytes, the same message for both readers.
        assert_eq!(decode_cycle(&bytes).unwrap(), msg);
        assert_eq!(decode_cycle(&prost::Message::encode_to_vec(&msg)).unwrap(), msg);
        let none = Cycle { fault: None, ..msg };
        assert_eq!(decode_cycle(&encode(&none).unwrap()).unwrap().fault, None);
    }

    #[test]
    fn a_measurement_comes_back_as_the_core_measurement_it_was() {
        let m = contactus_core::Measurement {
            t: 0.125,
            seq: u32::MAX,
            peak: 3000.5,
            contact: true,
            loc: Some(contactus_core::measurement::Localization {
                a: 0.3,
                b: 63.5,
                residual: 1e-4,
                valid: 120,
                theta: -0.05,
            }),
        };
        for (m, queued) in
            [(m, true), (contactus_core::Measurement { loc: None, contact: false, ..m }, false)]
        {
            let bytes = encode(&Measurement::new(&m, queued)).unwrap();
            let back = decode_measurement(&bytes).unwrap();
            assert_eq!((back.measurement(), back.queued), (Some(m), queued));
        }
    }

    #[test]
    fn the_schemas_are_protobuf_descriptors_named_as_the_viewers_expect() {
        let (name, encoding, data) = schema::<Cycle>().unwrap();
        assert_eq!((name.as_str(), encoding.as_str()), ("cycle.Cycle", "protobuf"));
        let set =
            <foxglove::prost_types::FileDescriptorSet as prost::Message>::decode(data.as_slice()).unwrap();
        let fields: Vec<(String, i32)> = set
            .file
            .iter()
            .flat_map(|f| &f.message_type)
            .filter(|m| m.name() == "Cycle")
            .flat_map(|m| &m.field)
            .map(|f| (f.name().to_string(), f.number()))
            .collect();
        // The descriptor names the fields as the JSON view does (what the layout's message
        // paths use), numbered 1..=16 (the SDK's bytes are prost's: the tags above).
        let json = serde_json::to_value(Cycle::from(&record())).unwrap();
        let mut named: Vec<&str> = fields.iter().map(|(n, _)| n.as_str()).collect();
        named.sort_unstable();
        let keys: Vec<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(named, keys);
        let mut numbers: Vec<i32> = fields.iter().map(|(_, k)| *k).collect();
        numbers.sort_unstable();
        assert_eq!(numbers, (1..=16).collect::<Vec<_>>());
        let (name, encoding, _) = schema::<RawImage>().unwrap();
        assert_eq!((name.as_str(), encoding.as_str()), ("foxglove.RawImage", "protobuf"));
    }

    #[test]
    fn a_frame_comes_back_as_the_image_it_was_and_bad_messages_are_named() {
        let px: Vec<u8> = [1.5f32, -2.0, 0.0, 7.25, 1e-3, 3.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let img = FrameImage { width: 3, height: 2, encoding: "32FC1", bytes_per_pixel: 4, data: px };
        let bytes = encode(&raw_image(&img, 1_700_000_000_123_456_789)).unwrap();
        assert_eq!(decode_frame(&bytes).unwrap(), img);
        let with = |f: &dyn Fn(&mut RawImage)| {
            let mut m = raw_image(&img, 0);
            f(&mut m);
            decode_frame(&encode(&m).unwrap()).unwrap_err()
        };
        assert!(with(&|m| m.data = Bytes::from_static(&[0; 5])).contains("5 bytes of data for 3x2"));
        assert!(with(&|m| m.encoding = "rgb8".into()).contains("rgb8"));
        assert!(with(&|m| m.step = 3).contains("step 3"));
        assert!(decode_frame(&[0xff, 0xff]).unwrap_err().contains("/contactus/frame"));
    }

    #[test]
    fn an_event_keeps_its_level_and_message() {
        for level in ["info", "warn", "error"] {
            let e = Event { wall_ns: 1, level, message: format!("a {level} event") };
            let bytes = encode(&log_message(&e, 5)).unwrap();
            assert_eq!(decode_event(&bytes).unwrap(), (level, format!("a {level} event")));
        }
    }
}
