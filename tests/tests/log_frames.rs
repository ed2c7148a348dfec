//! The probe frames in the run log as `foxglove.RawImage` (what Foxglove's Image panel shows),
//! read back with the mcap crate directly: the schema is Foxglove's, and a decoded image is the
//! frame that was sent (a replayed PGM byte for byte; the simulator's scan-line-major frame
//! transposed so that its column sums give the measurement's peak).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use std::path::Path;
use std::process::Command;

use base64::Engine as _;

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

/// (schema name, schema encoding, message JSON) of every message on `topic`, in file order.
fn messages(path: &Path, topic: &str) -> Vec<(String, String, serde_json::Value)> {
    let buf = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&buf)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            let s = m.channel.schema.as_ref().expect("a schema");
            (s.name.clone(), s.encoding.clone(), serde_json::from_slice(&m.data).unwrap())
        })
        .collect()
}

fn pixels(msg: &serde_json::Value) -> Vec<u8> {
    base64::engine::general_purpose::STANDARD.decode(msg["data"].as_str().unwrap()).unwrap()
}

#[test]
fn a_replayed_frame_is_logged_as_a_foxglove_raw_image_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let frames = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/sim-rolling/frames");
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:2", "--task", "hold", "--duration", "1", "--speed", "max"])
        .arg("--probe")
        .arg(format!("replay:{}", frames.display()))
        .args(["--replay-hz", "20", "--log", "run.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got = messages(&dir.path().join("run.mcap"), "/contactus/frame");
    assert!(!got.is_empty(), "frames are logged by default");
    let (name, encoding, first) = &got[0];
    assert_eq!((name.as_str(), encoding.as_str()), ("foxglove.RawImage", "jsonschema"));
    for key in ["timestamp", "frame_id", "width", "height", "encoding", "step", "data"] {
        assert!(first.get(key).is_some(), "foxglove.RawImage field {key}: {first}");
    }
    assert!(first["timestamp"]["sec"].as_u64().unwrap() > 1_600_000_000);
    // The first file of the directory, parsed here: "P5\n<w> <h>\n255\n" then the raster.
    let pgm = std::fs::read(frames.join("frame_000.pgm")).unwrap();
    let text = String::from_utf8_lossy(&pgm[..20]).to_string();
    let mut fields = text.split_ascii_whitespace();
    assert_eq!(fields.next(), Some("P5"));
    let (w, h): (u64, u64) =
        (fields.next().unwrap().parse().unwrap(), fields.next().unwrap().parse().unwrap());
    let raster = &pgm[pgm.len() - (w * h) as usize..];
    assert_eq!((first["width"].as_u64(), first["height"].as_u64()), (Some(w), Some(h)));
    assert_eq!((first["encoding"].as_str(), first["step"].as_u64()), (Some("mono8"), Some(w)));
    assert!(pixels(first) == raster, "the logged image is the file's raster");
}

#[test]
fn the_simulators_scan_lines_are_logged_as_an_image_whose_column_sums_give_the_peak() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("every3.toml"), "[telemetry]\nframes_every = 3\n").unwrap();
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:2", "--task", "approach", "--speed", "max", "--config", "every3.toml"])
        .args(["--log", "run.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = dir.path().join("run.mcap");
    let frames = messages(&log, "/contactus/frame");
    let meas = messages(&log, "/contactus/measurement");
    assert!(meas.len() > 20);
    // Every third frame: the first, fourth, ... of the measurements.
    assert_eq!(
        frames.len(),
        meas.len().div_ceil(3),
        "{} frames for {} measurements",
        frames.len(),
        meas.len()
    );
    for (k, (_, _, f)) in frames.iter().enumerate() {
        let (w, h) = (f["width"].as_u64().unwrap() as usize, f["height"].as_u64().unwrap() as usize);
        assert_eq!((w, h), (128, 512), "columns = scan lines, rows = depth");
        let px = pixels(f);
        let peak = (0..w).map(|c| (0..h).map(|r| f64::from(px[r * w + c])).sum::<f64>()).fold(0.0, f64::max);
        let m = &meas[3 * k].2;
        assert_eq!(
            peak,
            m["peak"].as_f64().unwrap(),
            "frame {k}: the column sums of the image are the profile"
        );
    }
}
