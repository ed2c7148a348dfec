//! `contactus frame` end to end: synthetic frames written in every supported format, the built
//! binary run on them, its JSON lines parsed and compared with oracles computed here.
//!
//! Tests whose names end in `_needs_fit` assert the contact localisation (a, b, theta) and so
//! need `contactus_core::fit` (L4); everything else holds with any fit, including none.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

const ROWS: usize = 512;
const COLS: usize = 128;
/// Centre column of the coupled band of the synthetic frame.
const BAND_CENTRE: usize = 40;
const BAND_HALF_WIDTH: usize = 30;

/// A frame in memory: `rows x cols` samples, row-major, `at(m, j)`.
#[derive(Clone)]
struct TestFrame {
    rows: usize,
    cols: usize,
    px: Vec<u16>,
}

impl TestFrame {
    fn from_fn(rows: usize, cols: usize, f: impl Fn(usize, usize) -> u16) -> Self {
        let mut px = Vec::with_capacity(rows * cols);
        for m in 0..rows {
            for j in 0..cols {
                px.push(f(m, j));
            }
        }
        Self { rows, cols, px }
    }

    fn at(&self, m: usize, j: usize) -> u16 {
        self.px[m * self.cols + j]
    }

    /// Oracle for P1–P2: the largest column sum, summed here in u64.
    fn max_column_sum(&self) -> f64 {
        (0..self.cols).map(|j| (0..self.rows).map(|m| u64::from(self.at(m, j))).sum::<u64>()).max().unwrap()
            as f64
    }

    /// Samples in storage order.
    fn ordered(&self, layout: &str) -> Vec<u16> {
        match layout {
            "row" => self.px.clone(),
            "scanline" => (0..self.cols)
                .flat_map(|j| (0..self.rows).map(move |m| (m, j)))
                .map(|(m, j)| self.at(m, j))
                .collect(),
            _ => unreachable!(),
        }
    }
}

/// GIVEN a 512 x 128 frame with a bright band of columns centred at column 40 (a smooth
/// bump with a little row-dependent texture, so that a wrong storage order changes the column
/// sums) and dark columns elsewhere (column sums at most 3 x 512 = 1536 < mu_c = 2000).
fn band_frame(scale: u16) -> TestFrame {
    TestFrame::from_fn(ROWS, COLS, |m, j| {
        let d = j.abs_diff(BAND_CENTRE);
        if d < BAND_HALF_WIDTH {
            let bump = 1.0 - (d as f64 / BAND_HALF_WIDTH as f64).powi(2);
            let v = (180.0 * bump).round() as u16 + ((m * 31 + j * 17) % 23) as u16;
            v * scale + (m % 7) as u16
        } else {
            ((m * 7 + j * 3) % 4) as u16
        }
    })
}

/// Every pixel 3: every column sums to 1536, below the paper's mu_c = 2000.
fn dark_frame() -> TestFrame {
    TestFrame::from_fn(ROWS, COLS, |_, _| 3)
}

fn pgm_bytes(f: &TestFrame, maxval: u16) -> Vec<u8> {
    let mut v = format!("P5\n# synthetic B-mode frame\n{} {}\n# maxval follows\n{maxval}\n", f.cols, f.rows)
        .into_bytes();
    for &p in &f.px {
        assert!(p <= maxval);
        if maxval <= 255 {
            v.push(u8::try_from(p).unwrap());
        } else {
            v.extend_from_slice(&p.to_be_bytes());
        }
    }
    v
}

fn png_bytes(f: &TestFrame, sixteen: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, f.cols as u32, f.rows as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(if sixteen { png::BitDepth::Sixteen } else { png::BitDepth::Eight });
    let data: Vec<u8> = if sixteen {
        f.px.iter().flat_map(|p| p.to_be_bytes()).collect()
    } else {
        f.px.iter().map(|&p| u8::try_from(p).unwrap()).collect()
    };
    enc.write_header().unwrap().write_image_data(&data).unwrap();
    out
}

fn raw_bytes(f: &TestFrame, ty: &str, endian: &str, layout: &str) -> Vec<u8> {
    let big = endian == "big";
    f.ordered(layout)
        .into_iter()
        .flat_map(|p| match ty {
            "u8" => vec![u8::try_from(p).unwrap()],
            "u16" => (if big { p.to_be_bytes() } else { p.to_le_bytes() }).to_vec(),
            "f32" => {
                let x = f32::from(p);
                (if big { x.to_be_bytes() } else { x.to_le_bytes() }).to_vec()
            }
            _ => unreachable!(),
        })
        .collect()
}

fn f32_raw(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

struct Run {
    code: Option<i32>,
    stdout: Vec<String>,
    stderr: Vec<String>,
}

impl Run {
    fn json(&self) -> Vec<Value> {
        self.stdout.iter().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"))).collect()
    }

    /// The one JSON line for `path`.
    fn line_for(&self, path: &Path) -> Value {
        let name = path.display().to_string();
        let lines: Vec<Value> = self.json().into_iter().filter(|v| v["file"] == name.as_str()).collect();
        assert_eq!(lines.len(), 1, "one line for {name} in {:?} / {:?}", self.stdout, self.stderr);
        lines.into_iter().next().unwrap()
    }

    /// Asserts exactly one `error: <path>: ` line on stderr for each bad path, and no others.
    fn assert_errors_exactly(&self, bad: &[&Path]) {
        for p in bad {
            let prefix = format!("error: {}: ", p.display());
            let n = self.stderr.iter().filter(|l| l.starts_with(&prefix)).count();
            assert_eq!(n, 1, "one error line for {} in {:?}", p.display(), self.stderr);
        }
        assert_eq!(self.stderr.len(), bad.len(), "stderr: {:?}", self.stderr);
    }
}

fn run(args: &[&str], files: &[&Path]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
        .arg("frame")
        .args(args)
        .args(files)
        .output()
        .expect("the contactus binary runs");
    let lines = |b: &[u8]| String::from_utf8_lossy(b).lines().map(str::to_owned).collect::<Vec<_>>();
    Run { code: out.status.code(), stdout: lines(&out.stdout), stderr: lines(&out.stderr) }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, bytes).unwrap();
    p
}

fn number(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// Runs one invocation and returns its single JSON line, asserting success.
fn single(args: &[&str], file: &Path) -> Value {
    let r = run(args, &[file]);
    assert_eq!(r.code, Some(0), "{:?}", r.stderr);
    r.line_for(file)
}

/// The same frame in every file form `frame` reads, each with the flags it needs.
fn every_encoding(dir: &Path, f: &TestFrame, eight_bit: bool) -> Vec<(PathBuf, Vec<String>)> {
    let mut cases = Vec::new();
    let spec = |ty: &str| format!("{}x{}:{ty}", f.cols, f.rows);
    if eight_bit {
        cases.push((write(dir, "f8.pgm", &pgm_bytes(f, 255)), vec![]));
        cases.push((write(dir, "f8.png", &png_bytes(f, false)), vec![]));
        for layout in ["row", "scanline"] {
            let name = format!("f.{layout}.u8");
            let args = vec!["--raw".into(), spec("u8"), "--layout".into(), layout.into()];
            cases.push((write(dir, &name, &raw_bytes(f, "u8", "little", layout)), args));
        }
    }
    // A 16-bit PGM with an odd maxval just above the largest sample, and with the full range.
    let odd_maxval = (f.px.iter().copied().max().unwrap() + 1).max(300);
    cases.push((write(dir, "f16.pgm", &pgm_bytes(f, odd_maxval)), vec![]));
    cases.push((write(dir, "f16-full.pgm", &pgm_bytes(f, 65_535)), vec![]));
    cases.push((write(dir, "f16.png", &png_bytes(f, true)), vec![]));
    for ty in ["u16", "f32"] {
        for endian in ["little", "big"] {
            for layout in ["row", "scanline"] {
                let name = format!("f.{ty}.{endian}.{layout}");
                let args = vec![
                    "--raw".into(),
                    spec(ty),
                    "--endian".into(),
                    endian.into(),
                    "--layout".into(),
                    layout.into(),
                ];
                cases.push((write(dir, &name, &raw_bytes(f, ty, endian, layout)), args));
            }
        }
    }
    cases
}

#[test]
fn every_format_layout_and_byte_order_of_one_frame_gives_the_same_peak_and_contact() {
    let dir = tempfile::tempdir().unwrap();
    for (frame, eight_bit) in [(band_frame(1), true), (band_frame(300), false)] {
        let expected_peak = frame.max_column_sum();
        assert!(expected_peak > 2000.0);
        let cases = every_encoding(dir.path(), &frame, eight_bit);
        assert_eq!(cases.len(), if eight_bit { 15 } else { 11 });
        let mut first: Option<Value> = None;
        for (path, args) in &cases {
            let mut argv: Vec<&str> = vec!["--json"];
            argv.extend(args.iter().map(String::as_str));
            let v = single(&argv, path);
            let what = path.display();
            assert_eq!(number(&v, "peak"), expected_peak, "{what}");
            assert_eq!(v["contact"], true, "{what}");
            assert_eq!(
                (v["rows"].as_u64(), v["cols"].as_u64()),
                (Some(ROWS as u64), Some(COLS as u64)),
                "{what}"
            );
            // Whatever the fit says, it says it identically for every encoding.
            match &first {
                None => first = Some(v),
                Some(f) => {
                    for key in ["a", "b", "theta_deg", "residual", "valid"] {
                        assert_eq!(v[key], f[key], "{key} of {what}");
                    }
                }
            }
        }
    }
}

#[test]
fn a_dark_frame_is_out_of_contact_with_null_localisation_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let dark = dark_frame();
    assert_eq!(dark.max_column_sum(), 1536.0);
    let cases = every_encoding(dir.path(), &dark, true);
    for (path, args) in &cases {
        let mut argv: Vec<&str> = vec!["--json"];
        argv.extend(args.iter().map(String::as_str));
        let v = single(&argv, path);
        assert_eq!(v["contact"], false, "{}", path.display());
        assert_eq!(number(&v, "peak"), 1536.0);
        for key in ["a", "b", "theta_deg"] {
            assert!(v[key].is_null(), "{key} of {} should be null: {v}", path.display());
        }
    }
}

#[test]
fn mu_c_is_a_strict_threshold_on_the_peak() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "dark.pgm", &pgm_bytes(&dark_frame(), 255));
    assert_eq!(single(&["--json", "--mu-c", "1535"], &path)["contact"], true);
    assert_eq!(single(&["--json", "--mu-c", "1536"], &path)["contact"], false);
    assert_eq!(single(&["--json"], &path)["contact"], false);
}

#[test]
fn bad_image_files_each_give_one_error_line_while_good_files_still_print() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let frame = band_frame(1);
    let good_pgm = write(d, "good.pgm", &pgm_bytes(&frame, 255));
    let good_png = write(d, "good.png", &png_bytes(&frame, true));
    let full = pgm_bytes(&frame, 255);
    let truncated = write(d, "truncated.pgm", &full[..full.len() - 100]);
    let bad_header = write(d, "header.pgm", b"P5\n128 x\n255\n");
    let too_wide = write(d, "wide.pgm", &pgm_bytes(&TestFrame::from_fn(2, 257, |_, _| 1), 255));
    let colour = {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, 4, 4);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header().unwrap().write_image_data(&[200; 48]).unwrap();
        write(d, "colour.png", &out)
    };
    let truncated_png = {
        let b = png_bytes(&frame, false);
        write(d, "truncated.png", &b[..b.len() / 2])
    };
    let unknown = write(d, "notes.txt", b"hello");
    let missing = d.join("missing.pgm");

    let r = run(
        &["--json"],
        &[
            &good_pgm,
            &truncated,
            &colour,
            &missing,
            &bad_header,
            &too_wide,
            &truncated_png,
            &unknown,
            &good_png,
        ],
    );
    assert_eq!(r.code, Some(1));
    r.assert_errors_exactly(&[
        &truncated,
        &colour,
        &missing,
        &bad_header,
        &too_wide,
        &truncated_png,
        &unknown,
    ]);
    assert_eq!(r.stdout.len(), 2, "{:?}", r.stdout);
    for good in [&good_pgm, &good_png] {
        assert_eq!(number(&r.line_for(good), "peak"), frame.max_column_sum());
    }
    // The reasons say what is wrong.
    let reason = |p: &Path| {
        r.stderr.iter().find(|l| l.starts_with(&format!("error: {}: ", p.display()))).unwrap().clone()
    };
    assert!(reason(&truncated).contains("truncated"), "{}", reason(&truncated));
    assert!(reason(&colour).contains("colour"), "{}", reason(&colour));
    assert!(reason(&too_wide).contains("257 columns"), "{}", reason(&too_wide));
    assert!(reason(&missing).contains("cannot read"), "{}", reason(&missing));
}

#[test]
fn raw_files_of_the_wrong_size_are_errors_and_the_right_size_still_prints() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bytes = raw_bytes(&band_frame(1), "u16", "little", "row");
    let good = write(d, "good.raw", &bytes);
    let short = write(d, "short.raw", &bytes[..bytes.len() - 1]);
    let long = write(d, "long.raw", &[&bytes[..], &[0, 0]].concat());
    let empty = write(d, "empty.raw", &[]);
    let r = run(&["--json", "--raw", "128x512:u16"], &[&short, &good, &long, &empty]);
    assert_eq!(r.code, Some(1));
    r.assert_errors_exactly(&[&short, &long, &empty]);
    assert_eq!(r.stdout.len(), 1);
    assert_eq!(number(&r.line_for(&good), "peak"), band_frame(1).max_column_sum());
    assert!(
        r.stderr.iter().any(|l| l.contains("expected 131072 bytes, the file has 131071")),
        "{:?}",
        r.stderr
    );
}

#[test]
fn non_finite_f32_pixels_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let frame: Vec<f32> = band_frame(1).px.iter().map(|&p| f32::from(p)).collect();
    let good = write(d, "good.f32", &f32_raw(&frame));
    let with = |i: usize, v: f32| {
        let mut f = frame.clone();
        f[i] = v;
        f32_raw(&f)
    };
    let nan = write(d, "nan.f32", &with(5 * COLS + 7, f32::NAN));
    let inf = write(d, "inf.f32", &with(0, f32::INFINITY));
    let neg_inf = write(d, "neginf.f32", &with(ROWS * COLS - 1, f32::NEG_INFINITY));
    let r = run(&["--json", "--raw", "128x512:f32"], &[&nan, &inf, &good, &neg_inf]);
    assert_eq!(r.code, Some(1));
    r.assert_errors_exactly(&[&nan, &inf, &neg_inf]);
    assert_eq!(r.stdout.len(), 1);
    r.line_for(&good);
    assert!(r.stderr[0].contains("row 5, column 7 is NaN"), "{}", r.stderr[0]);
    assert!(r.stderr[1].contains("row 0, column 0 is inf"), "{}", r.stderr[1]);
    assert!(r.stderr[2].contains("row 511, column 127 is -inf"), "{}", r.stderr[2]);
}

#[test]
fn usage_errors_exit_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "dark.pgm", &pgm_bytes(&dark_frame(), 255));
    for args in [
        &[][..],
        &["--raw", "128x512"][..],
        &["--raw", "257x512:u8"][..],
        &["--raw", "0x512:u8"][..],
        &["--raw", "128x512:i32"][..],
        &["--layout", "scanline"][..],
        &["--endian", "big"][..],
        &["--raw", "128x512:u8", "--layout", "diagonal"][..],
        &["--direction", "2"][..],
        &["--mu-c", "-1"][..],
        &["--mu-c", "nan"][..],
        &["--psi-deg", "0"][..],
        &["--psi-deg", "500"][..],
    ] {
        let files: &[&Path] = if args.is_empty() { &[] } else { &[&f] };
        let r = run(args, files);
        assert_eq!(r.code, Some(2), "{args:?}: {:?}", r.stderr);
        assert!(r.stdout.is_empty(), "{args:?}");
        assert!(r.stderr.iter().any(|l| l.starts_with("error:")), "{args:?}: {:?}", r.stderr);
    }
}

#[test]
fn human_format_is_one_line_per_file() {
    let dir = tempfile::tempdir().unwrap();
    let dark = write(dir.path(), "dark.pgm", &pgm_bytes(&dark_frame(), 255));
    let band = write(dir.path(), "band.png", &png_bytes(&band_frame(1), false));
    let r = run(&[], &[&dark, &band]);
    assert_eq!(r.code, Some(0), "{:?}", r.stderr);
    assert_eq!(r.stdout.len(), 2);
    assert!(
        r.stdout[0].starts_with(&format!("{}: no contact  peak 1536", dark.display())),
        "{}",
        r.stdout[0]
    );
    assert!(r.stdout[1].starts_with(&format!("{}: contact  peak ", band.display())), "{}", r.stdout[1]);
    assert!(r.stdout[1].ends_with("[512x128 png8]"), "{}", r.stdout[1]);
}

// ---- tests that need the parabola fit (core/src/fit.rs, L4) ----

/// L5 with the paper's span: `theta = direction * (b - (N-1)/2) / ((N-1)/2) * Psi_p / 2`.
fn closed_form_theta_deg(b: f64, n: usize, span_deg: f64, direction: f64) -> f64 {
    let half = (n as f64 - 1.0) / 2.0;
    direction * (b - half) / half * span_deg / 2.0
}

fn localisation(v: &Value) -> (f64, f64, f64) {
    assert_eq!(v["contact"], true, "{v}");
    let get = |k: &str| {
        v[k].as_f64().unwrap_or_else(|| panic!("no {k} in contact: has contactus_core::fit (L4) landed? {v}"))
    };
    (get("a"), get("b"), get("theta_deg"))
}

#[test]
fn an_exact_parabola_profile_is_localised_at_its_vertex_needs_fit() {
    // GIVEN an f32 frame whose every column is constant at g_j = 1 - ((j - b0) / W)^2 with
    // W = N / 1.25 (L3): the normalised profile is exactly f(j; 1, b0) on the valid set, so the
    // global minimum of (L4) is a = 1, b = b0 with zero residual.
    let dir = tempfile::tempdir().unwrap();
    let w = COLS as f64 / 1.25;
    for b0 in [40.0, 63.5, 90.25] {
        let g = |j: usize| (1.0 - ((j as f64 - b0) / w).powi(2)).max(0.0);
        let values: Vec<f32> = (0..ROWS).flat_map(|_| (0..COLS).map(g)).map(|x| (10.0 * x) as f32).collect();
        let path = write(dir.path(), &format!("parabola-{b0}.f32"), &f32_raw(&values));
        let v = single(&["--json", "--raw", "128x512:f32"], &path);
        let (a, b, theta) = localisation(&v);
        // The peak column is the integer column nearest b0, so a = 1 / g(round(b0)).
        let peak_g = (0..COLS).map(g).fold(0.0, f64::max);
        assert!((a - 1.0 / peak_g).abs() < 1e-5, "a = {a} for b0 = {b0}");
        assert!((b - b0).abs() < 1e-4, "b = {b} for b0 = {b0}");
        let expected = closed_form_theta_deg(b0, COLS, 48.0, 1.0);
        assert!((theta - expected).abs() < 1e-4, "theta = {theta}, expected {expected} for b0 = {b0}");
        assert!(number(&v, "residual") < 1e-9, "{v}");
    }
}

#[test]
fn direction_minus_one_flips_the_sign_of_theta_needs_fit() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "band.pgm", &pgm_bytes(&band_frame(1), 255));
    let (a1, b1, t1) = localisation(&single(&["--json"], &path));
    let (a2, b2, t2) = localisation(&single(&["--json", "--direction", "-1"], &path));
    assert_eq!((a1, b1), (a2, b2), "direction changes only the angle");
    assert!(
        t1 < 0.0,
        "the band at column {BAND_CENTRE} of {COLS} lies at negative theta with direction +1: {t1}"
    );
    assert_eq!(t2, -t1);
    // The band is symmetric about its centre up to the row texture.
    assert!((b1 - BAND_CENTRE as f64).abs() < 1.0, "b = {b1}");
}

#[test]
fn psi_deg_scales_theta_linearly_needs_fit() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "band.pgm", &pgm_bytes(&band_frame(1), 255));
    let (_, b, t48) = localisation(&single(&["--json"], &path));
    let (_, _, t96) = localisation(&single(&["--json", "--psi-deg", "96"], &path));
    assert!((t48 - closed_form_theta_deg(b, COLS, 48.0, 1.0)).abs() < 1e-9);
    assert!((t96 - 2.0 * t48).abs() < 1e-9, "{t96} vs 2 x {t48}");
}
