//! Fan geometry read, not typed: the PLUS configuration reader and the fan detector against
//! the scan-converted test set `fixtures/fan/` (made by `tools/fan_testset.py` from the SIMUS
//! scan-line frames with its own PLUS-convention bilinear scan conversion, independent of
//! `images/src/fan.rs`; see that folder's README).
//!
//! - Detection over each image set (the union of its frames' non-zero pixels) finds the
//!   generator's geometry: apex within 3 px, angles within 0.5 deg, radii within 1 mm.
//! - The PLUS reader gives the generator's geometry, and every wrong file is refused with an
//!   error naming the key and the file.
//! - A frame resampled with the PLUS geometry matches the scan lines it was drawn from.

use std::path::{Path, PathBuf};
use std::process::Command;

use contactus_images::fan::{FanGeometry, FanTable, accumulate_mask, detect};
use contactus_images::image_io::{Pixels, decode_image_limited, read_image_file};
use contactus_tests::{Csv, root};

const BIN: &str = env!("CARGO_BIN_EXE_contactus-under-test");

/// Detection tolerances of the issue: apex (Euclidean) px, angles deg, radii mm.
const APEX_PX: f64 = 3.0;
const ANGLE_DEG: f64 = 0.5;
const RADIUS_MM: f64 = 1.0;

fn dir() -> PathBuf {
    let d = root().join("fixtures/fan");
    assert!(
        d.join("manifest.csv").is_file(),
        "fixtures/fan/manifest.csv is missing: run /tmp/simus-venv/bin/python tools/fan_testset.py (see fixtures/fan/README.md)"
    );
    d
}

/// One image set of the manifest: its files and the generator's geometry.
struct Set {
    name: String,
    files: Vec<PathBuf>,
    sources: Vec<String>,
    plus: PathBuf,
    gain_db: f64,
    taper_db: f64,
    depth_db: f64,
    truth: FanGeometry,
    width: usize,
    height: usize,
}

fn sets() -> Vec<Set> {
    let d = dir();
    let csv = Csv::read(&d.join("manifest.csv"));
    let f = |k: &str| csv.f64s(k);
    let (ax, ay, sx, sy) = (f("apex_x"), f("apex_y"), f("sx"), f("sy"));
    let (r0, r1, t0, t1) =
        (f("radius_start_mm"), f("radius_stop_mm"), f("theta_start_deg"), f("theta_stop_deg"));
    let (w, h, gain, taper, depth) = (f("width"), f("height"), f("gain_db"), f("taper_db"), f("depth_db"));
    let (names, files, sources, plus) =
        (csv.col("set"), csv.col("files"), csv.col("sources"), csv.col("plus"));
    (0..names.len())
        .map(|i| Set {
            name: names[i].to_string(),
            files: files[i].split(';').map(|n| d.join(n)).collect(),
            sources: sources[i].split(';').map(str::to_string).collect(),
            plus: d.join(plus[i]),
            gain_db: gain[i],
            taper_db: taper[i],
            depth_db: depth[i],
            truth: FanGeometry {
                apex: [ax[i], ay[i]],
                spacing_mm: [sx[i], sy[i]],
                radius_start_mm: r0[i],
                radius_stop_mm: r1[i],
                theta_start_deg: t0[i],
                theta_stop_deg: t1[i],
            },
            width: w[i] as usize,
            height: h[i] as usize,
        })
        .collect()
}

/// A fan image's 8-bit pixels, row-major, and its size.
fn image(path: &Path) -> (Vec<u8>, usize, usize) {
    let bytes = read_image_file(path).unwrap();
    let f = decode_image_limited(&bytes, 8192, 8192).unwrap();
    let Pixels::U8(p) = &f.pixels else { panic!("{}: not 8-bit", path.display()) };
    (p.to_vec(), f.cols, f.rows)
}

/// `(apex px, angle deg, radius mm)`: the largest errors of a detected geometry.
fn errors(found: &FanGeometry, truth: &FanGeometry) -> (f64, f64, f64) {
    let apex = (found.apex[0] - truth.apex[0]).hypot(found.apex[1] - truth.apex[1]);
    let angle = (found.theta_start_deg - truth.theta_start_deg)
        .abs()
        .max((found.theta_stop_deg - truth.theta_stop_deg).abs());
    let radius = (found.radius_start_mm - truth.radius_start_mm)
        .abs()
        .max((found.radius_stop_mm - truth.radius_stop_mm).abs());
    (apex, angle, radius)
}

fn within(e: (f64, f64, f64)) -> bool {
    e.0 <= APEX_PX && e.1 <= ANGLE_DEG && e.2 <= RADIUS_MM
}

#[test]
fn detection_over_each_image_set_finds_the_generators_geometry_within_3_px_half_a_degree_and_1_mm() {
    let sets = sets();
    assert!(sets.len() >= 12, "{} image sets", sets.len());
    println!("set           gain  taper  depth  frames  apex px  angle deg  radius mm  single frames within");
    let mut failures = Vec::new();
    let mut single_fail = 0;
    for s in &sets {
        let mut mask = vec![false; s.width * s.height];
        let mut singles_ok = 0;
        for f in &s.files {
            let (px, w, h) = image(f);
            assert_eq!((w, h), (s.width, s.height), "{}", f.display());
            accumulate_mask(&mut mask, &px).unwrap();
            let mut one = vec![false; w * h];
            accumulate_mask(&mut one, &px).unwrap();
            let ok = detect(&one, w, h, Some(s.truth.spacing_mm))
                .is_ok_and(|d| within(errors(&d.geometry, &s.truth)));
            singles_ok += usize::from(ok);
        }
        single_fail += s.files.len() - singles_ok;
        let found = detect(&mask, s.width, s.height, Some(s.truth.spacing_mm));
        let Ok(found) = found else {
            failures.push(format!("{}: not detected: {}", s.name, found.unwrap_err()));
            continue;
        };
        let e = errors(&found.geometry, &s.truth);
        println!(
            "{:<12} {:+5.1} {:6.1} {:6.1} {:7} {:8.2} {:10.3} {:10.3}  {singles_ok}/{}",
            s.name,
            s.gain_db,
            s.taper_db,
            s.depth_db,
            s.files.len(),
            e.0,
            e.1,
            e.2,
            s.files.len()
        );
        if !within(e) {
            failures.push(format!("{}: {e:?} ({:?} vs truth {:?})", s.name, found.geometry, s.truth));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    // The sets exercise the accumulation: single frames (partial contact) miss the tolerances.
    assert!(single_fail > sets.len(), "only {single_fail} single frames miss the tolerances");
}

#[test]
fn detect_fan_on_the_command_line_accumulates_a_sequence() {
    let s = sets().into_iter().find(|s| s.name == "g4_light").unwrap();
    let spacing = format!("{}:{}", s.truth.spacing_mm[0], s.truth.spacing_mm[1]);
    let o = Command::new(BIN)
        .args(["frame", "--detect-fan", "--spacing", &spacing])
        .args(&s.files)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let toml = String::from_utf8(o.stdout).unwrap();
    assert!(toml.contains("the union of 3 images"), "{toml}");
    assert_eq!(toml.matches("[image.fan]").count(), 1, "{toml}");
    let line = toml.lines().find_map(|l| l.strip_prefix("# contactus frame --fan ")).expect("--fan line");
    let g: FanGeometry = contactus_images::fan::parse_geometry(line).unwrap();
    assert!(within(errors(&g, &s.truth)), "{g:?} vs {:?}", s.truth);
    // One frame alone (its left part dark: partial contact) does not show the geometry.
    let o = Command::new(BIN)
        .args(["frame", "--detect-fan", "--spacing", &spacing])
        .arg(&s.files[2])
        .output()
        .unwrap();
    let alone = String::from_utf8(o.stdout).unwrap();
    let line = alone.lines().find_map(|l| l.strip_prefix("# contactus frame --fan "));
    assert!(
        line.is_none_or(|l| !within(errors(&contactus_images::fan::parse_geometry(l).unwrap(), &s.truth))),
        "{alone}"
    );
    // Images of two sizes: the odd one is reported and left out, exit 1.
    let other = dir().join("g1_sweep_0.png");
    let o = Command::new(BIN)
        .args(["frame", "--detect-fan", "--spacing", &spacing])
        .args(&s.files)
        .arg(&other)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("g1_sweep_0.png") && err.contains("set up for 456x350"), "{err}");
}

#[test]
fn the_plus_reader_gives_the_generators_geometry() {
    let mut seen = std::collections::BTreeSet::new();
    for s in sets() {
        if !seen.insert(s.plus.clone()) {
            continue;
        }
        let p = contactus_images::plus::read(&s.plus).unwrap();
        assert_eq!((p.width, p.height), (s.width, s.height), "{}", s.name);
        let (g, t) = (p.geometry, s.truth);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6;
        assert!(
            close(g.apex[0], t.apex[0])
                && close(g.apex[1], t.apex[1])
                && g.spacing_mm == t.spacing_mm
                && close(g.radius_start_mm, t.radius_start_mm)
                && close(g.radius_stop_mm, t.radius_stop_mm)
                && close(g.theta_start_deg, t.theta_start_deg)
                && close(g.theta_stop_deg, t.theta_stop_deg),
            "{}: read {g:?}, generated {t:?}",
            s.plus.display()
        );
    }
    assert_eq!(seen.len(), 6);
}

/// Pearson correlation and mean absolute difference of two equally long sample sets.
fn compare(a: &[f64], b: &[f64]) -> (f64, f64) {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb, mut mad) = (0.0, 0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
        mad += (x - y).abs() / n;
    }
    (sab / (saa * sbb).sqrt(), mad)
}

/// The fan image resampled with `g` against its source scan lines (row-major 512 x 128):
/// `(correlation, mean |difference|)` over the samples of lines 4..=123 (away from the dim
/// edges and the interpolation's last column), the first 480 samples.
fn resampled_against_source(fan: &Path, source: &Path, g: &FanGeometry) -> (f64, f64) {
    let (px, w, h) = image(fan);
    let (src, sw, sh) = image(source);
    assert_eq!((sw, sh), (128, 512));
    let t = FanTable::new(g, w, h, 128, 512).unwrap();
    let mut out = vec![0u8; 128 * 512];
    t.convert(&px, &mut out).unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for j in 4..124 {
        for m in 0..480 {
            let s = f64::from(src[m * 128 + j]);
            let r = f64::from(out[j * 512 + m]);
            if s > 0.0 || r > 0.0 {
                a.push(s);
                b.push(r);
            }
        }
    }
    compare(&a, &b)
}

#[test]
fn a_frame_resampled_with_the_plus_geometry_matches_its_scan_lines() {
    // Fine pixels (g3, 0.1 mm) at 0 dB without taper: the fan image keeps the lines' detail.
    let s = sets().into_iter().find(|s| s.name == "g3_sweep").unwrap();
    assert_eq!((s.gain_db, s.taper_db), (0.0, 0.0));
    let p = contactus_images::plus::read(&s.plus).unwrap();
    let source = root().join("fixtures/simus").join(&s.sources[1]);
    let (r, mad) = resampled_against_source(&s.files[1], &source, &p.geometry);
    println!("PLUS geometry: correlation {r:.3}, mean |difference| {mad:.2} levels");
    assert!(r >= 0.9 && mad <= 12.0, "correlation {r}, mean |difference| {mad}");
    // PLUS's half pixel ignored (the apex at TransducerCenterPixel's column): measurably worse.
    let half = FanGeometry { apex: [p.geometry.apex[0] + 0.5, p.geometry.apex[1]], ..p.geometry };
    let (rw, madw) = resampled_against_source(&s.files[1], &source, &half);
    println!("half pixel ignored: correlation {rw:.3}, mean |difference| {madw:.2}");
    assert!(rw < r - 0.01, "the half pixel off correlates {rw} against {r}");
}

fn write(path: &Path, text: &str) -> PathBuf {
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

#[test]
fn every_bad_plus_file_is_refused_naming_the_key_and_the_file() {
    let good = std::fs::read_to_string(dir().join("g1.xml")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        ("missing", good.replace("RadiusStartMm=\"50\"", ""), "RadiusStartMm: missing"),
        ("linear", good.replace("\"CURVILINEAR\"", "\"LINEAR\""), "TransducerGeometry: \"LINEAR\""),
        ("text", good.replace("ThetaStopDeg=\"24\"", "ThetaStopDeg=\"twenty\""), "ThetaStopDeg: \"twenty\""),
        (
            "inf",
            good.replace("RadiusStopMm=\"150\"", "RadiusStopMm=\"inf\""),
            "RadiusStopMm: \"inf\": inf is not finite",
        ),
        ("nan", good.replace("\"0.3 0.3\"", "\"0.3 nan\""), "OutputImageSpacingMmPerPixel: \"0.3 nan\""),
        (
            "negative",
            good.replace("\"0.3 0.3\"", "\"0.3 -0.3\""),
            "OutputImageSpacingMmPerPixel: 0.3 -0.3: both must be positive",
        ),
        (
            "radii",
            good.replace("RadiusStopMm=\"150\"", "RadiusStopMm=\"50\""),
            "RadiusStopMm: 50 mm: must be larger",
        ),
        ("angles", good.replace("ThetaStopDeg=\"24\"", "ThetaStopDeg=\"-30\""), "ThetaStopDeg: -30 deg"),
        ("size", good.replace("\"430 360\"", "\"430\""), "OutputImageSizePixel: \"430\": expected 2 numbers"),
        (
            "centre",
            good.replace("TransducerCenterPixel=\"", "TransducerCenterPixel=\"9"),
            "TransducerCenterPixel:",
        ),
        (
            "two",
            good.replace(
                "</RfProcessing>",
                "<ScanConversion TransducerGeometry=\"CURVILINEAR\"/></RfProcessing>",
            ),
            "ScanConversion: 2 ScanConversion elements",
        ),
        (
            "none",
            good.replace("ScanConversion", "ScanConverter"),
            "ScanConversion: no ScanConversion element",
        ),
        ("xml", good.replace("</PlusConfiguration>", ""), "not well-formed XML"),
        ("big", format!("{good}<!-- {} -->", "x".repeat(1 << 20)), "larger than 1024 KiB"),
    ];
    for (name, text, says) in &cases {
        let f = write(&tmp.path().join(format!("{name}.xml")), text);
        let e = contactus_images::plus::read(&f).unwrap_err().to_string();
        assert!(e.contains(&f.display().to_string()) && e.contains(says), "{name}: {e}");
        // The same through the command line (a usage error) and the run configuration.
        let o = Command::new(BIN)
            .args(["frame", "--plus-config"])
            .arg(&f)
            .arg(dir().join("g1_sweep_0.png"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains("--plus-config") && err.contains(says), "{name}: {err}");
        let cfg =
            write(&tmp.path().join(format!("{name}.toml")), &format!("[image.fan]\nplus = \"{name}.xml\"\n"));
        let e = contactus::config::load(Some(&cfg)).unwrap_err();
        assert_eq!(e.key, "image.fan.plus", "{name}: {e:?}");
        assert!(e.message.contains(says), "{name}: {e:?}");
    }
    // A theta range that does not match probe.span (the paper's 48 deg): g2 is 60 deg.
    let cfg =
        write(&tmp.path().join("span.toml"), &format!("[image.fan]\nplus = {:?}\n", dir().join("g2.xml")));
    let e = contactus::config::load(Some(&cfg)).unwrap_err();
    assert_eq!(e.key, "image.fan.plus");
    assert!(e.message.contains("g2.xml") && e.message.contains("ThetaStopDeg - ThetaStartDeg = 60"), "{e:?}");
    let o = Command::new(BIN)
        .args(["frame", "--psi-deg", "48", "--plus-config"])
        .arg(dir().join("g2.xml"))
        .arg(dir().join("g2_sweep_0.png"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("ThetaStopDeg - ThetaStartDeg"));
    // Frames of another size than OutputImageSizePixel: the file fails, naming the key.
    let o = Command::new(BIN)
        .args(["frame", "--plus-config"])
        .arg(dir().join("g1.xml"))
        .arg(dir().join("g2_sweep_0.png"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("OutputImageSizePixel is 430 360") && err.contains("g1.xml"), "{err}");
    // Geometry keys beside plus are refused: one source of truth.
    let cfg = write(
        &tmp.path().join("both.toml"),
        &format!("[image.fan]\nplus = {:?}\napex = [1.0, 2.0]\n", dir().join("g1.xml")),
    );
    let e = contactus::config::load(Some(&cfg)).unwrap_err();
    assert_eq!(e.key, "image.fan");
    assert!(e.message.contains("only lines and samples"), "{e:?}");
}

#[test]
fn a_plus_file_in_the_run_configuration_and_on_the_command_line_gives_its_fan() {
    let s = sets().into_iter().find(|s| s.name == "g3_sweep").unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let span = (s.truth.theta_stop_deg - s.truth.theta_start_deg).to_radians();
    let cfg = write(
        &tmp.path().join("run.toml"),
        &format!("[probe]\nspan = {span}\n[image.fan]\nplus = {:?}\nlines = 64\n", s.plus),
    );
    let c = contactus::config::load(Some(&cfg)).unwrap();
    let fan = c.fan.unwrap();
    assert_eq!((fan.lines, fan.samples, fan.width, fan.height), (64, 512, Some(s.width), Some(s.height)));
    assert!(errors(&fan.geometry(), &s.truth).0 < 1e-6);
    // `contactus frame --plus-config` measures the fan as `--fan` with the same geometry does.
    let json = |args: &[&str]| {
        let o = Command::new(BIN).args(["frame", "--json"]).args(args).arg(&s.files[1]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let via_plus = json(&["--plus-config", s.plus.to_str().unwrap()]);
    let via_fan = json(&["--fan", &contactus_images::plus::read(&s.plus).unwrap().geometry.to_string()]);
    assert_eq!(via_plus, via_fan);
    assert!(via_plus.contains("\"fan\":[380,330]"), "{via_plus}");
}
