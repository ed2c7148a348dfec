//! The probe frames in the run log as `foxglove.RawImage` (what Foxglove's Image panel shows),
//! read back with the mcap crate and the log's decoders (`contactus_log::schema::decode`, the
//! JSON view of the protobuf message): the schema is Foxglove's, and a decoded image is the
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
            (s.name.clone(), s.encoding.clone(), contactus_log::schema::decode(topic, &m.data).unwrap())
        })
        .collect()
}

/// `contactus run --robot sim:2 --task approach --speed max` with `extra`, logging to
/// `dir/run.mcap`; returns the log's path.
fn approach(dir: &Path, extra: &[&str]) -> std::path::PathBuf {
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:2", "--task", "approach", "--speed", "max"])
        .args(extra)
        .args(["--log", "run.mcap"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("run.mcap")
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
    assert_eq!((name.as_str(), encoding.as_str()), ("foxglove.RawImage", "protobuf"));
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
    let log = approach(dir.path(), &["--config", "every3.toml"]);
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

/// Rotates `v` by the unit quaternion `q` (x, y, z, w), written out: v + 2w (u x v) + 2 u x (u x v).
fn rotate(q: &serde_json::Value, v: [f64; 3]) -> [f64; 3] {
    let (x, y, z, w) = (
        q["x"].as_f64().unwrap(),
        q["y"].as_f64().unwrap(),
        q["z"].as_f64().unwrap(),
        q["w"].as_f64().unwrap(),
    );
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let u = [x, y, z];
    let t = cross(u, v);
    let t2 = cross(u, t);
    [v[0] + 2.0 * (w * t[0] + t2[0]), v[1] + 2.0 * (w * t[1] + t2[1]), v[2] + 2.0 * (w * t[2] + t2[2])]
}

fn xyz(v: &serde_json::Value) -> [f64; 3] {
    [v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap(), v["z"].as_f64().unwrap()]
}

#[test]
fn the_scene_and_transforms_are_foxgloves_and_agree_with_the_records() {
    let dir = tempfile::tempdir().unwrap();
    let log = approach(dir.path(), &[]);
    let tf = messages(&log, "/contactus/tf");
    let scene = messages(&log, "/contactus/scene");
    assert!(scene.len() > 90, "~30 Hz over 4 s: {}", scene.len());
    assert_eq!(tf.len(), 2 * scene.len(), "E and C per scene");
    assert!(tf.iter().all(|(n, e, _)| n == "foxglove.FrameTransform" && e == "protobuf"));
    assert!(scene.iter().all(|(n, e, _)| n == "foxglove.SceneUpdate" && e == "protobuf"));
    // The probe of the run, from the log's own metadata (the paper's: r = 50 mm, span 48 deg).
    let md = contactus_log::read::read_log(&log).unwrap().metadata;
    let params: serde_json::Value = serde_json::from_str(&md["params"]).unwrap();
    let p = &params["probe"];
    let (r, half) = (p["radius"].as_f64().unwrap(), p["span"].as_f64().unwrap() / 2.0);
    assert!((r - 0.05).abs() < 1e-12 && (half - 24f64.to_radians()).abs() < 1e-12);
    let c: [f64; 3] = core::array::from_fn(|i| p["e_c_p"][i].as_f64().unwrap());
    for (k, (_, _, s)) in scene.iter().enumerate() {
        let (e, cc) = (&tf[2 * k].2, &tf[2 * k + 1].2);
        assert_eq!((e["parent_frame_id"].as_str(), e["child_frame_id"].as_str()), (Some("O"), Some("E")));
        assert_eq!(cc["child_frame_id"].as_str(), Some("C"));
        let q = &e["rotation"];
        let norm: f64 = ["x", "y", "z", "w"].iter().map(|k| q[k].as_f64().unwrap().powi(2)).sum();
        assert!((norm - 1.0).abs() < 1e-9);
        let arc = &s["entities"][0];
        assert_eq!((arc["frame_id"].as_str(), arc["id"].as_str()), (Some("E"), Some("probe_arc")));
        let first = xyz(&arc["lines"][0]["points"][0]);
        let expect = [c[0], c[1] + r * half.sin(), c[2] + r * half.cos()];
        assert!(first.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12), "{first:?} vs {expect:?}");
        // C = p_E + R_E (c_p + r R_x(theta) e3) lies on the arc: its distance from the arc
        // centre (p_E + R_E c_p) is r, and it is the record's contact point (the same cycle's
        // pose).
        let p_e = xyz(&e["translation"]);
        let centre = rotate(q, c);
        let centre = [p_e[0] + centre[0], p_e[1] + centre[1], p_e[2] + centre[2]];
        let p_c = xyz(&cc["translation"]);
        let d = ((p_c[0] - centre[0]).powi(2) + (p_c[1] - centre[1]).powi(2) + (p_c[2] - centre[2]).powi(2))
            .sqrt();
        assert!((d - r).abs() < 1e-9, "C at {d} m from the arc centre");
        let sphere = xyz(&s["entities"][1]["spheres"][0]["pose"]["position"]);
        let gap = p_c.iter().zip(sphere).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-9, "scene {k}: contact point {sphere:?} vs C {p_c:?}");
        // The force arrow points along the force: +x turned by the arrow's orientation.
        if let Some(a) = s["entities"][1]["arrows"].as_array().and_then(|a| a.first()) {
            let dir = rotate(&a["pose"]["orientation"], [1.0, 0.0, 0.0]);
            assert!((dir.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9);
            assert!(a["shaft_length"].as_f64().unwrap() > 0.0);
        }
    }
    // In contact the arrow is there and points down into the phantom's reaction: the tared
    // force the robot applies is along -z in O.
    let last = &scene.last().unwrap().2["entities"][1];
    let dir = rotate(&last["arrows"][0]["pose"]["orientation"], [1.0, 0.0, 0.0]);
    assert!(dir[2] < -0.9, "the pressing force points down: {dir:?}");
}

/// The shipped Foxglove layout names only topics and fields a run's log has.
#[test]
fn the_foxglove_layout_refers_to_what_the_log_holds() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/foxglove/contactus-layout.json");
    let layout: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let log = approach(dir.path(), &[]);
    let buf = std::fs::read(&log).unwrap();
    let topics: std::collections::BTreeSet<String> =
        mcap::MessageStream::new(&buf).unwrap().map(|m| m.unwrap().channel.topic.clone()).collect();
    let cycle = &messages(&log, "/contactus/cycle")[0].2;
    let meas = messages(&log, "/contactus/measurement");
    let in_contact = meas.iter().find(|(_, _, m)| !m["loc"].is_null()).expect("a localised frame").2.clone();
    let panels = layout["configById"].as_object().unwrap();
    // Every panel in the configuration is placed in the layout tree.
    let tree = layout["layout"].to_string();
    for id in panels.keys() {
        assert!(tree.contains(&format!("\"{id}\"")), "panel {id} is not placed");
    }
    let mut checked = 0;
    for (id, cfg) in panels {
        let mut refs: Vec<String> = Vec::new();
        for key in ["imageTopic", "topicPath"] {
            if let Some(t) = cfg.pointer(&format!("/imageMode/{key}")).or_else(|| cfg.get(key)) {
                refs.push(t.as_str().unwrap().to_string());
            }
        }
        if let Some(t) = cfg.get("topics").and_then(|t| t.as_object()) {
            refs.extend(t.keys().cloned());
        }
        for p in cfg.get("paths").and_then(|p| p.as_array()).into_iter().flatten() {
            refs.push(p["value"].as_str().unwrap().to_string());
        }
        for r in refs {
            let (topic, field) = r.split_once('.').map_or((r.as_str(), None), |(t, f)| (t, Some(f)));
            assert!(topics.contains(topic), "{id}: no topic {topic} in the log");
            if let Some(f) = field {
                // `a.b[2]` -> /a/b/2 in the message JSON.
                let pointer = format!("/{}", f.replace(['.', '['], "/").replace(']', ""));
                let msg = if topic == "/contactus/measurement" { &in_contact } else { cycle };
                assert!(
                    msg.pointer(&pointer).is_some_and(|v| v.is_number()),
                    "{id}: {r} is not a number in {msg}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 12, "{checked} references checked");
}
