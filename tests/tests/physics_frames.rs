//! The image side on physics-based frames that the project did not synthesise: the committed
//! SIMUS frames of `fixtures/simus/` (pymust's linear-acoustics simulator, made offline by
//! `tools/simus_frames.py`; see `fixtures/simus/README.md`). The truth is the geometry each
//! frame was simulated from (the coupled elements, the lowest arc point), never an estimate.
//!
//! Targets (issue: physics-grade frames, d = 1–4 mm, roll ±20°, with and without ring-down):
//! the `onset` localiser within 1.0 mm RMSE and 2.5 mm max of arc of the coupled elements'
//! midpoint on both the `dev` set (the one its defaults were tuned on) and the `check` set
//! (other depths, rolls and scatterer seeds); the contact state right on every frame with the
//! threshold `contactus calibrate` derives from the `dev` set's air and contact frames, and
//! for the onset localiser (whose gate needs a line's echoes to start at the face) with the
//! paper's `mu_c` = 2000 as well. The
//! paper's parabola is measured beside it: these frames are the ones where it drifts.

use std::fs;
use std::path::{Path, PathBuf};

use contactus_core::config::Localizer;
use contactus_core::{FrameProcessor, FrameView, Layout, Params};

const RADIUS_MM: f64 = 50.0;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/simus")
}

struct Row {
    file: String,
    set: String,
    contact: bool,
    ring: bool,
    mid_col: f64,
    lowest_col: f64,
}

fn manifest() -> Vec<Row> {
    let text = fs::read_to_string(dir().join("manifest.csv")).expect("fixtures/simus/manifest.csv");
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (f, c, r, m, l) = (col("file"), col("contact"), col("ring"), col("mid_col"), col("lowest_col"));
    lines
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            let v: Vec<&str> = s.split(',').collect();
            let num = |i: usize| v[i].parse::<f64>().unwrap_or(f64::NAN);
            let file = v[f].to_string();
            Row {
                set: file.split('_').next().unwrap_or("").to_string(),
                contact: v[c] == "1",
                ring: v[r] == "1",
                mid_col: num(m),
                lowest_col: num(l),
                file,
            }
        })
        .collect()
}

/// An 8-bit greyscale PNG, decoded with the `png` crate (not the project's reader).
fn load(file: &str) -> (Vec<u8>, usize, usize) {
    let bytes = fs::read(dir().join(file)).expect("frame file");
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Grayscale, png::BitDepth::Eight),
        "{file}"
    );
    buf.truncate(info.buffer_size());
    (buf, info.height as usize, info.width as usize)
}

/// Arc length from column `a` to column `b` on the 48° arc of radius 50 mm, mm.
fn arc_mm(a: f64, b: f64, cols: usize) -> f64 {
    let half = (cols as f64 - 1.0) / 2.0;
    (b - a) / half * (Params::paper().probe.span / 2.0) * RADIUS_MM
}

struct Score {
    n: usize,
    state_right: usize,
    mid: Vec<f64>,
    lowest: Vec<f64>,
}

impl Score {
    fn rmse(v: &[f64]) -> f64 {
        (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
    }
    fn max(v: &[f64]) -> f64 {
        v.iter().fold(0.0, |m: f64, x| m.max(x.abs()))
    }
}

fn score(rows: &[&Row], params: &Params) -> Score {
    let mut s = Score { n: 0, state_right: 0, mid: vec![], lowest: vec![] };
    for r in rows {
        let (px, h, w) = load(&r.file);
        let view = FrameView::new(&px, h, w, Layout::RowMajor).expect("frame");
        let m = FrameProcessor::new(params).process(&view, 0.0).expect("finite frame");
        s.n += 1;
        s.state_right += usize::from(m.contact == r.contact);
        if let (true, Some(loc)) = (r.contact, m.loc) {
            s.mid.push(arc_mm(r.mid_col, loc.b, w));
            s.lowest.push(arc_mm(r.lowest_col, loc.b, w));
        }
    }
    s
}

/// Peak `A_c` of a frame (P1–P2), from the core.
fn peak(file: &str) -> f64 {
    let (px, h, w) = load(file);
    FrameView::new(&px, h, w, Layout::RowMajor).expect("frame").profile().expect("profile").peak()
}

/// The threshold `contactus calibrate` would write for these air and contact frames (its
/// rule, restated: the geometric mean of the brightest air peak and the dimmest contact peak).
fn calibrated_mu_c(air: &[&Row], contact: &[&Row]) -> f64 {
    let hi = air.iter().map(|r| peak(&r.file)).fold(0.0, f64::max);
    let lo = contact.iter().map(|r| peak(&r.file)).fold(f64::INFINITY, f64::min);
    assert!(lo > 2.0 * hi, "air ({hi}) and contact ({lo}) peaks are not separated");
    (hi * lo).sqrt()
}

#[test]
fn the_onset_localizer_meets_the_targets_where_the_parabola_drifts() {
    let all = manifest();
    assert!(all.len() >= 40, "expected the committed SIMUS set, found {} frames", all.len());
    let dev: Vec<&Row> = all.iter().filter(|r| r.set != "check").collect();
    let air: Vec<&Row> = dev.iter().copied().filter(|r| !r.contact).collect();
    let touching: Vec<&Row> = dev.iter().copied().filter(|r| r.contact).collect();
    assert!(!air.is_empty() && air.iter().any(|r| r.ring), "the dev set has air frames with ring-down");
    let mu_c = calibrated_mu_c(&air, &touching);

    println!("set    localizer  frames  state  mid RMSE / max (mm)  lowest RMSE / max (mm)");
    for set in ["dev", "check"] {
        let rows: Vec<&Row> = all.iter().filter(|r| (set == "check") == (r.set == "check")).collect();
        for localizer in [Localizer::Parabola, Localizer::Edges, Localizer::Onset, Localizer::Lowest] {
            let mut p = Params::paper();
            p.image.localizer = localizer;
            p.image.mu_c = mu_c;
            p.image.mu_leave = mu_c;
            let s = score(&rows, &p);
            println!(
                "{set:6} {localizer:9?}  {:6}  {:5}  {:8.2} / {:5.2}       {:8.2} / {:5.2}",
                s.n,
                s.state_right,
                Score::rmse(&s.mid),
                Score::max(&s.mid),
                Score::rmse(&s.lowest),
                Score::max(&s.lowest)
            );
            assert_eq!(s.state_right, s.n, "{set}: contact state wrong with the calibrated mu_c = {mu_c:.0}");
            assert_eq!(
                s.mid.len(),
                rows.iter().filter(|r| r.contact).count(),
                "{set}: a frame in contact not localised"
            );
            if matches!(localizer, Localizer::Onset | Localizer::Lowest) {
                // their gate (a line's echoes must start at the face) keeps the state right
                // with the paper's absolute threshold too
                let mut paper = Params::paper();
                paper.image.localizer = localizer;
                let g = score(&rows, &paper);
                assert_eq!(g.state_right, g.n, "{set}: {localizer:?}-gated contact state with mu_c = 2000");
            }
            match localizer {
                Localizer::Onset => {
                    assert!(Score::rmse(&s.mid) <= 1.0, "{set}: onset RMSE {:.2} mm", Score::rmse(&s.mid));
                    assert!(Score::max(&s.mid) <= 2.5, "{set}: onset max {:.2} mm", Score::max(&s.mid));
                }
                // The frames are the hard case the onset localiser exists for: the paper's
                // parabola must be well off on them, or they do not test anything.
                Localizer::Parabola => {
                    assert!(Score::rmse(&s.mid) > 2.0, "{set}: parabola RMSE {:.2}", Score::rmse(&s.mid))
                }
                // frame by frame, without the loop's indentation: reported, no target
                Localizer::Edges | Localizer::Lowest => {}
            }
        }
    }
}
