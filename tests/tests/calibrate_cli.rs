//! `contactus calibrate` end to end on the committed SIMUS frames (`fixtures/simus/`): the
//! thresholds land between the air and the contact peaks (summed here, not by the core), the
//! configuration it writes loads and keeps the user's other keys, and with `--detect-fan`
//! the same frames scan-converted to fan images by the simulator's independent forward
//! converter give back the geometry and thresholds in the scan-line units the core sees.

use std::path::{Path, PathBuf};
use std::process::Command;

use contactus_sim::fan::{FanSpec, scan_convert};

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

fn simus(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/simus").join(file)
}

/// Row-major 8-bit greyscale PNG, decoded with the `png` crate.
fn load(path: &Path) -> (Vec<u8>, usize, usize) {
    let mut r =
        png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap())).read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (buf, info.width as usize, info.height as usize)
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
