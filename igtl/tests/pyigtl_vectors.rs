//! The committed pyigtl vectors (`fixtures/igtl/`, made by `tools/igtl_vectors.py`) decode to
//! exactly the fields in their sidecar, and our encoder reproduces their bytes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

mod common;

use common::{fixture, sidecar};
use contactus_igtl::header::{HEADER_SIZE, Header};
use contactus_igtl::image::ImageMessageSpec;
use contactus_igtl::stream::{MessageReader, ReadError};
use contactus_igtl::{
    CrcMode, Endianness, Error, Frame, ImageHeader, Limits, Pixels, ScalarType, Timestamp, decode_message,
    encode_image,
};
use serde_json::Value;
use std::io::Cursor;

fn u64_of(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not an integer: {v}"))
}

fn u16s(v: &Value) -> Vec<u16> {
    v.as_array().unwrap().iter().map(|x| u64_of(x) as u16).collect()
}

fn expected_pixels(v: &Value) -> Pixels {
    let values = v["pixels"].as_array().unwrap();
    match v["pixel_type"].as_str().unwrap() {
        "u8" => Pixels::U8(values.iter().map(|x| u64_of(x) as u8).collect()),
        "u16" => Pixels::U16(values.iter().map(|x| u64_of(x) as u16).collect()),
        "f32" => Pixels::F32(values.iter().map(|x| x.as_f64().unwrap() as f32).collect()),
        other => panic!("pixel type {other}"),
    }
}

fn reencode(frame: &Frame, header: &Header) -> Vec<u8> {
    let metadata = frame.metadata().unwrap();
    let pairs: Vec<(&str, &str)> = metadata.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    let spec = ImageMessageSpec {
        header_version: frame.header_version,
        device_name: &frame.device_name,
        timestamp: frame.timestamp,
        message_id: frame.extended.map_or(0, |e| e.message_id),
        metadata: &pairs,
        crc: if header.crc == 0 { CrcMode::Zero } else { CrcMode::Compute },
        image: frame.image,
    };
    encode_image(&spec, &frame.pixels).unwrap()
}

#[test]
fn every_committed_vector_decodes_to_its_sidecar_fields_and_re_encodes_to_the_same_bytes() {
    let doc = sidecar();
    assert_eq!(doc["pyigtl"], "0.3.4");
    let vectors = doc["vectors"].as_array().unwrap();
    assert!(vectors.len() >= 12, "expected the full vector set, found {}", vectors.len());
    let mut decoded = 0;
    for v in vectors {
        let name = v["file"].as_str().unwrap();
        let bytes = fixture(name);
        let result = decode_message(&bytes, &Limits::default());
        if let Some(err) = v.get("error") {
            let expected = Error::from_name(err.as_str().unwrap()).unwrap();
            assert_eq!(result.map(|_| ()), Err(expected), "{name}");
            continue;
        }
        let (frame, used) = result.unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(used, bytes.len(), "{name}");
        let header = Header::parse(bytes[..HEADER_SIZE].try_into().unwrap(), &Limits::default()).unwrap();

        let h = &v["header"];
        assert_eq!(u64::from(header.version), u64_of(&h["version"]), "{name}");
        assert_eq!(header.type_str(), h["type"], "{name}");
        assert_eq!(frame.device_name, h["device_name"], "{name}");
        assert_eq!(u64::from(frame.timestamp.seconds), u64_of(&h["timestamp_seconds"]), "{name}");
        assert_eq!(u64::from(frame.timestamp.fraction), u64_of(&h["timestamp_fraction"]), "{name}");
        assert_eq!(header.body_size, u64_of(&h["body_size"]), "{name}");
        assert_eq!(format!("{:016x}", header.crc), h["crc"], "{name}");

        match &v["extended"] {
            Value::Null => assert_eq!(frame.extended, None, "{name}"),
            e => {
                let ext = frame.extended.unwrap();
                assert_eq!(u64::from(ext.extended_header_size), u64_of(&e["extended_header_size"]));
                assert_eq!(u64::from(ext.metadata_header_size), u64_of(&e["metadata_header_size"]));
                assert_eq!(u64::from(ext.metadata_size), u64_of(&e["metadata_size"]));
                assert_eq!(u64::from(ext.message_id), u64_of(&e["message_id"]));
            }
        }
        let metadata: Vec<Value> =
            frame.metadata().unwrap().into_iter().map(|(k, val)| serde_json::json!([k, val])).collect();
        assert_eq!(Value::Array(metadata), v["metadata"], "{name}");

        let i = &v["image"];
        let ih = frame.image;
        assert_eq!(u64::from(ih.version), u64_of(&i["version"]), "{name}");
        assert_eq!(u64::from(ih.components), u64_of(&i["components"]), "{name}");
        assert_eq!(u64::from(ih.scalar_type), u64_of(&i["scalar_type"]), "{name}");
        assert_eq!(u64::from(ih.endianness), u64_of(&i["endianness"]), "{name}");
        assert_eq!(u64::from(ih.coordinate), u64_of(&i["coordinate"]), "{name}");
        assert_eq!(ih.size.to_vec(), u16s(&i["size"]), "{name}");
        let matrix: Vec<f32> =
            i["matrix"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
        assert_eq!(ih.matrix.to_vec(), matrix, "{name}");
        assert_eq!(ih.subvolume_offset.to_vec(), u16s(&i["subvolume_offset"]), "{name}");
        assert_eq!(ih.subvolume_size.to_vec(), u16s(&i["subvolume_size"]), "{name}");

        assert_eq!(frame.rows as u64, u64_of(&v["rows"]), "{name}");
        assert_eq!(frame.cols as u64, u64_of(&v["cols"]), "{name}");
        assert_eq!(frame.pixels, expected_pixels(v), "{name}");

        // Our encoder produces every form these vectors use (v1 and v2, metadata, CRC or 0).
        assert_eq!(common::hex(&reencode(&frame, &header)), common::hex(&bytes), "{name}: re-encoded bytes");
        decoded += 1;
    }
    assert!(decoded >= 7, "only {decoded} frame vectors decoded");
}

#[test]
fn our_frame_constructor_writes_the_image_header_pyigtl_writes_for_an_identity_matrix() {
    let bytes = fixture("image_u8_v1_8x4.bin");
    let (frame, _) = decode_message(&bytes, &Limits::default()).unwrap();
    assert_eq!(frame.image, ImageHeader::frame_2d(8, 4, ScalarType::Uint8, Endianness::Little, (1.0, 1.0)));
}

#[test]
fn spacing_and_centre_follow_pyigtl_s_ijk_to_world_matrix() {
    // GIVEN pyigtl's matrix: 0.3 mm along i, 0.2 mm along j, origin (10, -5, 2), 5 x 3 pixels
    let (frame, _) = decode_message(&fixture("image_u16_le_v1_5x3.bin"), &Limits::default()).unwrap();
    // THEN spacing is the column lengths and the position is the image centre, origin + (size-1)/2 * spacing
    let s = frame.image.spacing();
    assert!((s[0] - 0.3).abs() < 1e-6 && (s[1] - 0.2).abs() < 1e-6 && (s[2] - 1.0).abs() < 1e-6, "{s:?}");
    let c = frame.image.centre();
    let expected = [10.0 + 2.0 * 0.3, -5.0 + 1.0 * 0.2, 2.0];
    for (got, want) in c.iter().zip(expected) {
        assert!((got - want).abs() < 1e-5, "{c:?}");
    }
}

#[test]
fn a_stream_of_mixed_messages_yields_the_frames_and_skips_the_rest_in_order() {
    let doc = sidecar();
    let stream = &doc["stream"];
    let bytes = fixture(stream["file"].as_str().unwrap());
    let mut reader = MessageReader::new(Cursor::new(bytes), Limits::default());
    let vectors = doc["vectors"].as_array().unwrap();
    for stem in stream["messages"].as_array().unwrap() {
        let v = vectors
            .iter()
            .find(|v| v["file"].as_str().unwrap() == format!("{}.bin", stem.as_str().unwrap()))
            .unwrap();
        match (reader.read_frame(), v.get("error")) {
            (Ok((_, frame)), None) => assert_eq!(frame.pixels, expected_pixels(v), "{stem}"),
            (Err(ReadError::Rejected(e)), Some(name)) => assert_eq!(e.name(), name, "{stem}"),
            (other, _) => panic!("{stem}: unexpected {other:?}"),
        }
    }
    assert!(matches!(reader.read_frame(), Err(ReadError::Closed)));
}

/// The hex bytes between the `worked-bytes` markers of `docs/openigtlink.md`.
fn documented_worked_bytes() -> Vec<u8> {
    let path = common::workspace().join("docs").join("openigtlink.md");
    let doc = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let start = doc.find("<!-- worked-bytes:begin -->").expect("begin marker");
    let end = doc.find("<!-- worked-bytes:end -->").expect("end marker");
    let mut out = Vec::new();
    for line in doc[start..end].lines() {
        // lines look like "0000  00 01 49 4d ...  | comment"
        let Some((offset, rest)) = line.split_once("  ") else { continue };
        if offset.len() != 4 || !offset.chars().all(|c| c.is_ascii_hexdigit()) {
            continue;
        }
        assert_eq!(usize::from_str_radix(offset, 16).unwrap(), out.len(), "offset column of line {line:?}");
        let hexpart = rest.split('|').next().unwrap();
        for byte in hexpart.split_whitespace() {
            out.push(u8::from_str_radix(byte, 16).unwrap_or_else(|_| panic!("bad hex {byte:?} in {line:?}")));
        }
    }
    out
}

#[test]
fn the_worked_message_in_the_spec_page_is_the_pyigtl_vector_and_our_encoding() {
    // GIVEN the frame the spec page describes: 8 scan lines x 4 samples, pixel (j, i) = 16 j + i
    let pixels = Pixels::U8((0..4u8).flat_map(|j| (0..8u8).map(move |i| 16 * j + i)).collect());
    let spec = ImageMessageSpec {
        header_version: 1,
        device_name: "Probe",
        timestamp: Timestamp { seconds: 1_700_000_000, fraction: 0x8000_0000 },
        message_id: 0,
        metadata: &[],
        crc: CrcMode::Compute,
        image: ImageHeader::frame_2d(8, 4, ScalarType::Uint8, Endianness::Little, (1.0, 1.0)),
    };
    let ours = encode_image(&spec, &pixels).unwrap();
    let documented = documented_worked_bytes();
    assert_eq!(documented.len(), 162);
    assert_eq!(common::hex(&documented), common::hex(&fixture("image_u8_v1_8x4.bin")), "spec page vs pyigtl");
    assert_eq!(common::hex(&ours), common::hex(&documented), "our encoder vs spec page");
    // Spot checks of the fields the page annotates.
    assert_eq!(&documented[2..7], b"IMAGE");
    assert_eq!(u64::from_be_bytes(documented[42..50].try_into().unwrap()), 104);
    assert_eq!(u64::from_be_bytes(documented[50..58].try_into().unwrap()), 0x94b1_314b_da45_d217);
    assert_eq!(&documented[130..138], &[0, 1, 2, 3, 4, 5, 6, 7]);
}
