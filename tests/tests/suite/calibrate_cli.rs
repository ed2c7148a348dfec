//! `contactus calibrate` end to end on the committed SIMUS frames (`fixtures/simus/`): the
//! thresholds land between the air and the contact peaks (summed here, not by the core), the
//! configuration it writes loads and keeps the user's other keys, and with `--detect-fan`
//! the same frames scan-converted to fan images by the simulator's independent forward
//! converter give back the geometry and thresholds in the scan-line units the core sees.
//! `--log` calibrates from a session recorded by `contactus run --robot sim --log` in the test
//! (the approach task: air, touch-down, pressed), refuses logs without frames, without one of
//! the classes or damaged, and a config write that fails (a file-size limit, as a full disk)
//! leaves the old file byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

use contactus_sim::fan::{FanSpec, scan_convert};

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

fn simus(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/simus").join(file)
}

/// Row-major 8-bit greyscale PNG, decoded with the `png` crate: pixels, width, height.
fn load(path: &Path) -> (Vec<u8>, usize, usize) {
    let (px, rows, cols) = contactus_test_support::gray8_png(path);
    (px, cols, rows)
}

/// The column-sum peak A_c, summed here in u64.
fn peak(px: &[u8], w: usize, h: usize) -> f64 {
    (0..w).map(|j| (0..h).map(|m| u64::from(px[m * w + j])).sum::<u64>()).max().unwrap() as f64
}

fn value(text: &str, key: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.trim().strip_prefix('=')))
        .unwrap_or_else(|| panic!("no {key} in\n{text}"))
        .trim()
        .parse()
        .unwrap()
}

const AIR: [&str; 2] = ["air.png", "air_ring.png"];
const CONTACT: [&str; 4] =
    ["dev_d1_r-20.png", "dev_d2_r+10_ring.png", "dev_d3_r+0.png", "dev_d4_r+20_ring.png"];

#[test]
fn thresholds_sit_between_the_air_and_contact_peaks_and_are_written_into_the_config() {
    let hi = AIR.iter().map(|f| load(&simus(f))).map(|(p, w, h)| peak(&p, w, h)).fold(0.0, f64::max);
    let lo =
        CONTACT.iter().map(|f| load(&simus(f))).map(|(p, w, h)| peak(&p, w, h)).fold(f64::INFINITY, f64::min);
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, "# lab settings\n[image]\ndebounce = 1\n").unwrap();
    let mut cmd = Command::new(BIN);
    cmd.arg("calibrate").arg("--config").arg(&cfg).arg("--air");
    cmd.args(AIR.iter().map(|f| simus(f))).arg("--contact").args(CONTACT.iter().map(|f| simus(f)));
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&cfg).unwrap();
    let (mu_c, mu_leave) = (value(&text, "mu_c"), value(&text, "mu_leave"));
    assert!((mu_c - (hi * lo).sqrt()).abs() <= 0.5, "mu_c {mu_c}, air {hi}, contact {lo}");
    assert!(hi < mu_leave && mu_leave < mu_c && mu_c < lo);
    assert!(text.contains("# lab settings") && text.contains("debounce = 1"));
    // the ring-down in air is above the paper's 2000: the reason to calibrate
    assert!(hi > 2000.0);
    // and the file is a valid run configuration with those thresholds
    let loaded = contactus::config::load(Some(&cfg)).unwrap();
    assert_eq!((loaded.params.image.mu_c, loaded.params.image.debounce), (mu_c, 1));
}

#[test]
fn with_the_onset_gate_air_frames_it_rejects_do_not_constrain_mu_c() {
    // GIVEN the ring-down air frame, whose column sums are far above the paper's 2000, and
    // fullwave frames where the probe is just off the surface and sound leaks through the gap
    let calibrate = |localizer: &str, air: &[PathBuf], contact: &[PathBuf]| {
        let o = Command::new(BIN)
            .arg("calibrate")
            .arg("--localizer")
            .arg(localizer)
            .arg("--air")
            .args(air)
            .arg("--contact")
            .args(contact)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).to_string(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let air = vec![simus("air_ring.png")];
    let contact: Vec<PathBuf> = CONTACT.iter().map(|f| simus(f)).collect();
    let (ring, w, h) = load(&air[0]);
    let ring_peak = peak(&ring, w, h);
    // WHEN calibrating for the paper's parabola, the ring-down is an air peak to stay above
    let (code, out, err) = calibrate("parabola", &air, &contact);
    assert_eq!(code, Some(0), "{err}");
    assert!(value(&out, "mu_c") > ring_peak, "{out}");
    // THEN for onset the gate already rejects it (a peak of 0 for the contact state): mu_c
    // drops below the ring-down's column sums, still below every contact peak
    let (code, out, err) = calibrate("onset", &air, &contact);
    assert_eq!(code, Some(0), "{err}");
    assert!(value(&out, "mu_c") < ring_peak, "{out}");
    // and a contact frame the gate misses (air given as contact) is refused, not averaged in
    let (code, _, err) = calibrate("onset", &[simus("air.png")], &[simus("air_ring.png")]);
    assert_eq!(code, Some(1), "{err}");
}

#[test]
fn overlapping_frames_are_refused_naming_the_files() {
    let o = Command::new(BIN)
        .arg("calibrate")
        .arg("--air")
        .arg(simus("dev_d1_r+0.png"))
        .arg("--contact")
        .arg(simus("dev_d4_r+0.png"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not separable") && err.contains("dev_d1_r+0.png"), "{err}");
}

#[test]
fn fan_images_give_back_their_geometry_and_the_scan_line_thresholds() {
    const W: usize = 640;
    const H: usize = 420;
    let spec = FanSpec {
        apex: [319.5, -150.0],
        spacing_mm: [0.3, 0.3],
        radius_start_mm: 50.0,
        radius_stop_mm: 100.0,
        theta_start_deg: -24.0,
        theta_stop_deg: 24.0,
    };
    let dir = tempfile::tempdir().unwrap();
    let to_fan = |name: &str| -> PathBuf {
        let (px, w, h) = load(&simus(name));
        // row-major M x N to scan-line-major N x M
        let lines: Vec<u8> =
            (0..w).flat_map(|j| (0..h).map(move |m| (m, j))).map(|(m, j)| px[m * w + j]).collect();
        let fan = scan_convert(&lines, h, w, &spec, W, H);
        let path = dir.path().join(name);
        let file = std::fs::File::create(&path).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), W as u32, H as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header().unwrap().write_image_data(&fan).unwrap();
        path
    };
    let air: Vec<PathBuf> = AIR.iter().map(|f| to_fan(f)).collect();
    let contact: Vec<PathBuf> = CONTACT.iter().map(|f| to_fan(f)).collect();
    let cfg = dir.path().join("fan.toml");
    let o = Command::new(BIN)
        .args(["calibrate", "--detect-fan", "--spacing", "0.3", "--config"])
        .arg(&cfg)
        .arg("--air")
        .args(&air)
        .arg("--contact")
        .args(&contact)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&cfg).unwrap();
    let theta0 = value(&text, "theta_start_deg");
    let r0 = value(&text, "radius_start_mm");
    assert!((theta0 + 24.0).abs() < 0.3, "theta_start {theta0}\n{text}");
    assert!((r0 - 50.0).abs() < 0.6, "radius_start {r0}\n{text}");
    // thresholds in scan-line units: close to those of the original scan-line frames
    let hi = AIR.iter().map(|f| load(&simus(f))).map(|(p, w, h)| peak(&p, w, h)).fold(0.0, f64::max);
    let lo =
        CONTACT.iter().map(|f| load(&simus(f))).map(|(p, w, h)| peak(&p, w, h)).fold(f64::INFINITY, f64::min);
    let mu_c = value(&text, "mu_c");
    assert!((mu_c / (hi * lo).sqrt() - 1.0).abs() < 0.1, "mu_c {mu_c} against {}", (hi * lo).sqrt());
    let loaded = contactus::config::load(Some(&cfg)).unwrap();
    let g = loaded.fan.expect("[image.fan] written").geometry();
    assert!((g.apex[0] - spec.apex[0]).abs() < 1.5 && (g.apex[1] - spec.apex[1]).abs() < 1.5, "{g:?}");
}

/// `contactus run --robot sim:2 --task <task> --speed max` in `dir` with `extra`, logging to
/// `dir/<name>`; returns the log's path.
fn record(dir: &Path, name: &str, task: &str, extra: &[&str]) -> PathBuf {
    let o = Command::new(BIN)
        .args(["run", "--robot", "sim:2", "--task", task, "--speed", "max"])
        .args(extra)
        .args(["--log", name])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join(name)
}

/// One approach session (air, touch-down, pressed at the task force) shared by the tests.
fn approach_log() -> &'static Path {
    static LOG: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    let (_, path) = LOG.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = record(dir.path(), "approach.mcap", "approach", &[]);
        (dir, path)
    });
    path
}

/// (robot time, value) in file order.
type Series = Vec<(f64, f64)>;

/// (robot time of acquisition, peak) of every logged frame (its measurement has the same
/// publish time) and (robot time, |F_tared|) of every cycle record, read here with the mcap
/// crate and the log's decoders and summed here from the images.
fn frames_and_forces(log: &Path) -> (Series, Series) {
    use base64::Engine as _;
    let buf = std::fs::read(log).unwrap();
    let (mut frames, mut forces, mut acquired) = (Vec::new(), Vec::new(), std::collections::HashMap::new());
    for m in mcap::MessageStream::new(&buf).unwrap().map(Result::unwrap) {
        let v = contactus_log::schema::decode(&m.channel.topic, &m.data).unwrap_or_default();
        if m.channel.topic == "/contactus/frame" {
            assert_eq!(v["encoding"], "mono8");
            let (w, h) = (v["width"].as_u64().unwrap() as usize, v["height"].as_u64().unwrap() as usize);
            let px = base64::engine::general_purpose::STANDARD.decode(v["data"].as_str().unwrap()).unwrap();
            frames.push((m.publish_time, peak(&px, w, h)));
        } else if m.channel.topic == "/contactus/measurement" {
            acquired.insert(m.publish_time, v["t"].as_f64().unwrap());
        } else if m.channel.topic == "/contactus/cycle" {
            let f: f64 = (0..3).map(|i| v["o_f_tared"][i].as_f64().unwrap().powi(2)).sum::<f64>().sqrt();
            forces.push((v["t"].as_f64().unwrap(), f));
        }
    }
    (frames.into_iter().map(|(w, p)| (acquired[&w], p)).collect(), forces)
}

fn calibrate(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(BIN).arg("calibrate").args(args).output().unwrap()
}

#[test]
fn a_recorded_session_calibrates_between_its_frames_in_air_and_pressed() {
    // GIVEN a session that starts in air and ends pressed onto the tissue
    let log = approach_log();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, "# lab settings\n[image]\ndebounce = 1\n").unwrap();
    // WHEN it is calibrated from the log
    let o = calibrate(&["--log".as_ref(), log.as_os_str(), "--config".as_ref(), cfg.as_os_str()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    // THEN the thresholds sit between the frames recorded well before the force last left the
    // air band (< 2 N) on its way to the press and those well after it first reached 10 N
    // (200 ms of robot time either way), summed here from the images
    let (frames, forces) = frames_and_forces(log);
    let pressed = forces.iter().find(|f| f.1 > 10.0).map(|f| f.0).unwrap();
    let left_air = forces.iter().rev().find(|f| f.0 < pressed && f.1 < 2.0).map(|f| f.0).unwrap();
    let (touch, pressed_at) = (left_air - 0.2, pressed + 0.2);
    let air: Vec<f64> = frames.iter().filter(|(t, _)| *t < touch).map(|x| x.1).collect();
    let pressed: Vec<f64> = frames.iter().filter(|(t, _)| *t > pressed_at).map(|x| x.1).collect();
    assert!(
        air.len() >= 3 && pressed.len() >= 3,
        "{} air, {} pressed of {}",
        air.len(),
        pressed.len(),
        frames.len()
    );
    let text = std::fs::read_to_string(&cfg).unwrap();
    let (mu_c, mu_leave) = (value(&text, "mu_c"), value(&text, "mu_leave"));
    let hi = air.iter().copied().fold(0.0, f64::max);
    let lo = pressed.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        hi < mu_leave && mu_leave < mu_c && mu_c < lo,
        "air {hi}, pressed {lo}: {mu_leave} {mu_c}\n{out}"
    );
    // mu_c is the geometric mean of the printed extremes: logged frames' peaks, with the
    // stricter neighbourhoods here inside the calibration's classes
    let number = |after: &str| -> f64 {
        let rest = &out[out.find(after).unwrap_or_else(|| panic!("{after} in {out}")) + after.len()..];
        rest.split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
    };
    let (max_air, min_contact) = (number("max peak "), number("min peak "));
    assert!(frames.iter().any(|f| f.1 == max_air) && frames.iter().any(|f| f.1 == min_contact), "{out}");
    assert!(max_air >= hi && min_contact <= lo, "{out}");
    assert!((mu_c - (max_air * min_contact).sqrt()).abs() <= 0.5, "{out}");
    assert!(text.contains("# lab settings") && text.contains("debounce = 1"));
    let loaded = contactus::config::load(Some(&cfg)).unwrap();
    assert_eq!((loaded.params.image.mu_c, loaded.params.image.debounce), (mu_c, 1));
}

#[test]
fn a_log_without_frames_or_without_one_class_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("none.toml"), "[telemetry]\nframes_every = 0\n").unwrap();
    let none = record(dir.path(), "none.mcap", "approach", &["--duration", "1", "--config", "none.toml"]);
    let o = calibrate(&["--log".as_ref(), none.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no frames") && err.contains("frames_every"), "{err}");
    // holding in air for a second: frames, none of them in contact
    let air = record(dir.path(), "air.mcap", "hold", &["--duration", "1"]);
    let o = calibrate(&["--log".as_ref(), air.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("none of its") && err.contains("is in contact"), "{err}");
    // a force rule that admits no air frame
    let o =
        calibrate(&["--log".as_ref(), approach_log().as_os_str(), "--air-force".as_ref(), "0.001".as_ref()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("is out of contact"), "{err}");
    // and inconsistent thresholds are a usage error
    let o = calibrate(&[
        "--log".as_ref(),
        approach_log().as_os_str(),
        "--air-force".as_ref(),
        "9".as_ref(),
        "--contact-force".as_ref(),
        "3".as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_damaged_log_is_refused_and_the_config_is_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    let old = "# mine\n[image]\nmu_c = 1234.0\n";
    std::fs::write(&cfg, old).unwrap();
    let bytes = std::fs::read(approach_log()).unwrap();
    let cases: [(&str, &[u8], &str); 4] = [
        ("cut.mcap", &bytes[..bytes.len() / 2], "damaged"),
        (
            "flipped.mcap",
            &[&bytes[..bytes.len() / 3], &[0xff; 64][..], &bytes[bytes.len() / 3 + 64..]].concat(),
            "damaged",
        ),
        ("text.mcap", b"[image]\nmu_c = 1\n", "not an MCAP log"),
        ("empty.mcap", b"", "not an MCAP log"),
    ];
    for (name, data, says) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, data).unwrap();
        let o = calibrate(&["--log".as_ref(), path.as_os_str(), "--config".as_ref(), cfg.as_os_str()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(says) && err.contains(name) && !err.contains("panicked"), "{name}: {err}");
        assert_eq!(std::fs::read_to_string(&cfg).unwrap(), old, "{name}");
    }
}

#[test]
fn a_config_write_that_fails_leaves_the_old_file_byte_identical() {
    // GIVEN a config larger than the file-size limit the calibration then runs under (the
    // kernel refuses the write past the limit with EFBIG, as a full disk refuses with ENOSPC)
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    let old = format!("# lab settings\n# {}\n[image]\ndebounce = 1\nmu_c = 1234.0\n", "x".repeat(3000));
    std::fs::write(&cfg, &old).unwrap();
    // WHEN calibrate writes into it with at most 2000 bytes per file
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; exec prlimit --fsize=2000 {BIN} calibrate --log '{}' --config '{}'",
            approach_log().display(),
            cfg.display()
        ))
        .output()
        .unwrap();
    // THEN it fails, saying so, and the old file is there byte for byte, with no temporary left
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot write") && err.contains("unchanged"), "{err}");
    assert_eq!(std::fs::read(&cfg).unwrap(), old.as_bytes());
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["run.toml"]);
    // and without the limit the same call writes it
    let o = calibrate(&["--log".as_ref(), approach_log().as_os_str(), "--config".as_ref(), cfg.as_os_str()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_to_string(&cfg).unwrap().contains("debounce = 1"));
}
