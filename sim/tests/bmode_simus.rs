//! The physics B-mode model against independent reference frames: pymust's SIMUS (a
//! linear-acoustics simulator) rendering the same probe on the same geometries
//! (`tools/simus_frames.py`, frames committed in `fixtures/simus/`, see its README).
//!
//! Per frame and depth band (rows of 128 samples, 12.5 mm), on the band's column-mean profile:
//! - plateau: mean grey of the coupled columns (two columns in from each coupled end);
//! - flank: on the free side, the first column (counted from the coupled edge) where the
//!   profile falls below 3/4, 1/2 and 1/4 of the plateau — the transmit edge, the middle of the
//!   clutter shelf and the end of the receive aperture's reach;
//! - air gap: mean grey between the face and the tissue surface (uncoupled columns);
//! - ring-down, on the air frame: the last row whose mean is above 30 grey (depth extent) and
//!   the largest row mean (level).
//!
//! The truth is SIMUS's frames. The model's empirical constants (clutter `kappa`, `q`, display
//! gain, ring-down level and decay) were fitted on the `dev_*` frames and the air frame only
//! (`fit_the_empirical_constants_on_the_dev_frames`, ignored: run it with `--ignored
//! --nocapture`); the `check_*` frames were not used. Tolerances and their reasons are in
//! `sim/README.md` and beside the constants at the end of this file. The simple model is
//! scored against the same tolerances and must fail them (the test can fail). Set
//! `CONTACTUS_SIMUS_DIR` to read another directory of the same layout.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use std::path::PathBuf;

use contactus_sim::bmode::{BModeModel, BModeParams, PIXELS, ROWS, Renderer};
use contactus_sim::bmode_physics::PhysicsParams;
use contactus_sim::phantom::{LINES, line_angle};

const R: f64 = 0.050;
const BANDS: [(usize, usize); 4] = [(0, 128), (128, 256), (256, 384), (384, 512)];
/// Grey levels per dB of the 55 dB display.
const GREY_PER_DB: f64 = 255.0 / 55.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Set {
    Dev,
    Check,
    Air,
}

struct Entry {
    file: String,
    set: Set,
    d: f64,
    roll: f64,
    ring: bool,
    coupled: Option<(usize, usize)>,
}

fn dir() -> PathBuf {
    std::env::var_os("CONTACTUS_SIMUS_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/simus"), PathBuf::from)
}

/// The manifest; the frames are committed, so a missing one is a broken checkout (fails).
fn manifest() -> Vec<Entry> {
    let path = dir().join("manifest.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "no SIMUS reference frames at {} ({e}): they are committed in fixtures/simus/ \
             (see its README); is the checkout complete?",
            path.display()
        )
    });
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("manifest header").split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).expect("manifest column");
    let (f, d, r, g, a, b) =
        (col("file"), col("d_mm"), col("roll_deg"), col("ring"), col("first"), col("last"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            let num = |i: usize| v[i].parse::<f64>().expect("number");
            let set = if v[f].starts_with("dev_") {
                Set::Dev
            } else if v[f].starts_with("check_") {
                Set::Check
            } else {
                Set::Air
            };
            Entry {
                file: v[f].to_string(),
                set,
                d: num(d) * 1e-3,
                roll: num(r).to_radians(),
                ring: v[g] == "1",
                coupled: v[a].parse::<usize>().ok().zip(v[b].parse::<usize>().ok()),
            }
        })
        .collect()
}

/// A row-major 512 x 128 grey frame.
fn read_png(name: &str) -> Vec<u8> {
    let file = std::fs::File::open(dir().join(name))
        .unwrap_or_else(|e| panic!("reference frame {name} listed in the manifest: {e}"));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png data");
    assert_eq!((info.width, info.height), (LINES as u32, ROWS as u32), "{name}");
    assert_eq!(info.color_type, png::ColorType::Grayscale, "{name}");
    buf.truncate(PIXELS);
    buf
}

fn penetration(d: f64, roll: f64) -> [f64; LINES] {
    std::array::from_fn(|k| d - R * (1.0 - (line_angle(k, 48f64.to_radians()) - roll).cos()))
}

/// Our frame for the geometry, row-major.
fn render(model: BModeModel, d: f64, roll: f64, seed: u64) -> Vec<u8> {
    let mut synth = Renderer::new(model, BModeParams::default(), R, 48f64.to_radians(), seed);
    render_with(&mut synth, d, roll)
}

fn render_with(synth: &mut Renderer, d: f64, roll: f64) -> Vec<u8> {
    let mut px = vec![0u8; PIXELS];
    synth.render(&penetration(d, roll), &mut px);
    (0..ROWS).flat_map(|m| (0..LINES).map(move |j| (m, j))).map(|(m, j)| px[j * ROWS + m]).collect()
}

#[derive(Debug, Clone, Copy, Default)]
struct Band {
    plateau: f64,
    /// Columns from the coupled edge to the 3/4, 1/2, 1/4 crossings.
    flank: [f64; 3],
}

#[derive(Debug, Clone, Default)]
struct Metrics {
    bands: Vec<Band>,
    gap: f64,
}

/// The band's column-mean profile.
fn profile(img: &[u8], (r0, r1): (usize, usize)) -> Vec<f64> {
    (0..LINES)
        .map(|j| (r0..r1).map(|m| f64::from(img[m * LINES + j])).sum::<f64>() / (r1 - r0) as f64)
        .collect()
}

/// The free side is the wider uncoupled side: true when it is left of the coupled columns.
fn free_left((first, last): (usize, usize)) -> bool {
    first >= LINES - 1 - last
}

fn metrics(img: &[u8], e: &Entry) -> Metrics {
    let (first, last) = e.coupled.expect("a contact frame");
    let left = free_left((first, last));
    let bands = BANDS
        .iter()
        .map(|&band| {
            let prof = profile(img, band);
            let (a, b) = (first + 2, last.saturating_sub(2).max(first + 2));
            let plateau = prof[a..=b].iter().sum::<f64>() / (b - a + 1) as f64;
            let flank = [0.75, 0.5, 0.25].map(|frac| {
                let mut n = 0usize;
                loop {
                    let j = if left { first as isize - n as isize } else { (last + n) as isize };
                    if !(0..LINES as isize).contains(&j) || prof[j as usize] < frac * plateau {
                        break n as f64;
                    }
                    n += 1;
                }
            });
            Band { plateau, flank }
        })
        .collect();
    // Air gap: uncoupled columns, from the face to 0.3 mm above the tissue surface.
    let (mut sum, mut n) = (0.0, 0usize);
    for j in (0..LINES).filter(|j| *j < first || *j > last) {
        let t = line_angle(j, 48f64.to_radians()) - e.roll;
        let z_s = (R - e.d) / t.cos() - R - 0.0003;
        let rows = ((z_s / 0.050 * ROWS as f64) as usize).min(ROWS);
        for m in 0..rows {
            sum += f64::from(img[m * LINES + j]);
            n += 1;
        }
    }
    Metrics { bands, gap: if n > 0 { sum / n as f64 } else { 0.0 } }
}

/// Row means of a frame.
fn row_means(img: &[u8]) -> Vec<f64> {
    (0..ROWS)
        .map(|m| img[m * LINES..(m + 1) * LINES].iter().map(|&v| f64::from(v)).sum::<f64>() / LINES as f64)
        .collect()
}

/// Ring-down on an air frame: (last row with a mean above 30 grey, largest row mean).
fn ring(img: &[u8]) -> (usize, f64) {
    let means = row_means(img);
    let extent = means.iter().rposition(|v| *v > 30.0).unwrap_or(0);
    (extent, means.iter().copied().fold(0.0, f64::max))
}

/// Worst absolute errors of one model on one set, per band: plateau, flank 3/4, 1/2, 1/4.
#[derive(Debug, Clone, Copy, Default)]
struct Worst([[f64; 4]; 4]);

impl Worst {
    fn add(&mut self, band: usize, ours: &Band, truth: &Band) {
        let w = &mut self.0[band];
        w[0] = w[0].max((ours.plateau - truth.plateau).abs());
        for q in 0..3 {
            w[q + 1] = w[q + 1].max((ours.flank[q] - truth.flank[q]).abs());
        }
    }
}

/// Tolerance violations of a model's band against the truth.
fn violations(file: &str, name: &str, band: usize, ours: &Band, truth: &Band) -> Vec<String> {
    let mut v = Vec::new();
    if (ours.plateau - truth.plateau).abs() > PLATEAU_TOL[band] {
        v.push(format!("{file} {name} band {band}: plateau {:.1} vs {:.1}", ours.plateau, truth.plateau));
    }
    for (q, tol) in FLANK_TOL[band].iter().enumerate() {
        if (ours.flank[q] - truth.flank[q]).abs() > *tol {
            v.push(format!("{file} {name} band {band}: flank[{q}] {} vs {}", ours.flank[q], truth.flank[q]));
        }
    }
    v
}

fn models() -> [(&'static str, BModeModel); 3] {
    [
        ("fast", BModeModel::Physics(PhysicsParams::fast())),
        ("faithful", BModeModel::Physics(PhysicsParams::faithful())),
        ("simple", BModeModel::Simple),
    ]
}

#[test]
fn the_simus_reference_frames_are_all_committed() {
    let entries = manifest();
    assert_eq!(entries.len(), 60, "manifest rows");
    assert_eq!(entries.iter().filter(|e| e.set == Set::Dev).count(), 40);
    assert_eq!(entries.iter().filter(|e| e.set == Set::Check).count(), 18);
    for e in &entries {
        assert_eq!(read_png(&e.file).len(), PIXELS, "{}", e.file);
    }
}

#[test]
fn the_physics_model_matches_simus_on_plateau_flank_gap_and_ring() {
    let entries = manifest();
    let mut failures = Vec::new();
    let mut simple_violations = 0usize;
    // worst[set][model]
    let mut worst = [[Worst::default(); 3]; 2];
    for (k, e) in entries.iter().enumerate().filter(|(_, e)| e.coupled.is_some() && !e.ring) {
        let s = usize::from(e.set == Set::Check);
        let truth = metrics(&read_png(&e.file), e);
        println!("{}: SIMUS gap {:.1}", e.file, truth.gap);
        for (mi, (name, model)) in models().into_iter().enumerate() {
            let ours = metrics(&render(model, e.d, e.roll, 100 + k as u64), e);
            let physics = name != "simple";
            for (i, (t, o)) in truth.bands.iter().zip(&ours.bands).enumerate() {
                println!(
                    "  {name:8} band {i}: plateau {:5.1} vs {:5.1}  flank 3/4 {:4.0} vs {:4.0}  1/2 {:4.0} vs {:4.0}  1/4 {:4.0} vs {:4.0}",
                    o.plateau,
                    t.plateau,
                    o.flank[0],
                    t.flank[0],
                    o.flank[1],
                    t.flank[1],
                    o.flank[2],
                    t.flank[2]
                );
                worst[s][mi].add(i, o, t);
                let v = violations(&e.file, name, i, o, t);
                if physics {
                    failures.extend(v);
                } else {
                    simple_violations += v.len();
                }
            }
            println!("  {name:8} gap {:.1}", ours.gap);
            if physics && (ours.gap > GAP_MAX || truth.gap > GAP_MAX) {
                failures.push(format!("{} {name}: gap {} (SIMUS {})", e.file, ours.gap, truth.gap));
            }
        }
    }
    let air_ring =
        entries.iter().find(|e| e.coupled.is_none() && e.ring).expect("air_ring.png in the manifest");
    let truth = ring(&read_png(&air_ring.file));
    for (name, model) in models() {
        let model = match model {
            BModeModel::Physics(p) => BModeModel::Physics(p.with_ring(true)),
            m => m,
        };
        let ours = ring(&render(model, -0.001, 0.0, 7));
        let bad = ours.0.abs_diff(truth.0) > RING_EXTENT_TOL || (ours.1 - truth.1).abs() > RING_LEVEL_TOL;
        println!("ring {name}: extent row {} vs {}, level {:.0} vs {:.0}", ours.0, truth.0, ours.1, truth.1);
        if name == "simple" {
            simple_violations += usize::from(bad);
        } else if bad {
            failures.push(format!("ring {name}: {ours:?} vs {truth:?}"));
        }
    }
    let air = entries.iter().find(|e| e.coupled.is_none() && !e.ring).expect("air.png in the manifest");
    let truth = read_png(&air.file);
    for (name, model) in &models()[..2] {
        let ours = render(*model, -0.001, 0.0, 8);
        let mean = |v: &[u8], r: std::ops::Range<usize>| {
            v[r.start * LINES..r.end * LINES].iter().map(|&x| f64::from(x)).sum::<f64>()
                / (r.len() * LINES) as f64
        };
        for r in [0..256, 256..448, 448..512] {
            println!(
                "air {name} rows {r:?}: ours {:.2} vs SIMUS {:.2}",
                mean(&ours, r.clone()),
                mean(&truth, r.clone())
            );
            if mean(&ours, r.clone()) > GAP_MAX || mean(&truth, r.clone()) > GAP_MAX {
                failures.push(format!("air frame {name} rows {r:?} not dark"));
            }
        }
    }
    for (s, set) in ["dev", "check"].iter().enumerate() {
        for (mi, (name, _)) in models().iter().enumerate() {
            for (i, w) in worst[s][mi].0.iter().enumerate() {
                println!(
                    "worst {set:5} {name:8} band {i}: |plateau| {:5.1} grey, |flank| 3/4 {:3.0} 1/2 {:3.0} 1/4 {:3.0} columns",
                    w[0], w[1], w[2], w[3]
                );
            }
        }
    }
    println!("simple model: {simple_violations} tolerance violations");
    assert!(failures.is_empty(), "{failures:#?}");
    // The tolerances discriminate: the simple model (no wedge, no TGC, no log compression)
    // fails them.
    assert!(
        simple_violations > 100,
        "the simple model passes the tolerances: {simple_violations} violations"
    );
}

/// The fit of the empirical constants on the `dev_*` frames (and the air frame with
/// ring-down), printed; the check frames are not read. Fast mode, its own seeds.
///
/// 1. reference offset: the mean plateau difference over the dev frames' bands, in dB;
/// 2. clutter `kappa`, `q`: least squares of the free side's band profiles (41 columns from the
///    coupled edge, every band) on a grid of 1 dB x 0.05;
/// 3. ring-down level and decay: the air frame's ring extent and level (errors in units of
///    their tolerances, squared and summed), on a grid of 0.5 dB x 0.25 dB.
#[test]
#[ignore = "a fit, about a minute: cargo test -p contactus-sim --test bmode_simus -- --ignored --nocapture"]
fn fit_the_empirical_constants_on_the_dev_frames() {
    let entries = manifest();
    let dev: Vec<(&Entry, Vec<u8>)> =
        entries.iter().filter(|e| e.set == Set::Dev && !e.ring).map(|e| (e, read_png(&e.file))).collect();
    let base = PhysicsParams::fast();
    let run = |p: PhysicsParams| -> Vec<Vec<u8>> {
        let mut synth =
            Renderer::new(BModeModel::Physics(p), BModeParams::default(), R, 48f64.to_radians(), 11);
        dev.iter().map(|(e, _)| render_with(&mut synth, e.d, e.roll)).collect()
    };
    // 1. reference offset
    let frames = run(PhysicsParams { reference_db: 0.0, ..base });
    let (mut diff, mut n) = (0.0, 0.0);
    for ((e, truth), ours) in dev.iter().zip(&frames) {
        let (t, o) = (metrics(truth, e), metrics(ours, e));
        for (tb, ob) in t.bands.iter().zip(&o.bands) {
            diff += tb.plateau - ob.plateau;
            n += 1.0;
        }
    }
    let reference = -(diff / n / GREY_PER_DB * 10.0).round() / 10.0;
    println!("reference: mean plateau difference {:.1} grey -> reference_db {reference}", diff / n);
    // 2. clutter
    let flank_sse = |frames: &[Vec<u8>]| -> (f64, usize) {
        let (mut sse, mut n) = (0.0, 0usize);
        for ((e, truth), ours) in dev.iter().zip(frames) {
            let (first, last) = e.coupled.unwrap();
            let left = free_left((first, last));
            for &band in &BANDS {
                let (pt, po) = (profile(truth, band), profile(ours, band));
                for k in 0..=40isize {
                    let j = if left { first as isize - k } else { last as isize + k };
                    if (0..LINES as isize).contains(&j) {
                        sse += (pt[j as usize] - po[j as usize]).powi(2);
                        n += 1;
                    }
                }
            }
        }
        (sse, n)
    };
    let mut best = (f64::INFINITY, 0.0, 0.0);
    for kappa in (-24..=-6).map(f64::from) {
        for qi in 6..=24 {
            let q = f64::from(qi) * 0.05;
            let p = PhysicsParams { reference_db: reference, clutter_db: kappa, clutter_exponent: q, ..base };
            let (sse, n) = flank_sse(&run(p));
            let rms = (sse / n as f64).sqrt() / GREY_PER_DB;
            if rms < best.0 {
                best = (rms, kappa, q);
            }
        }
        println!("  kappa {kappa}: best so far {best:?}");
    }
    println!("clutter: kappa {} dB, q {:.2}, flank profile RMS {:.2} dB", best.1, best.2, best.0);
    // 3. ring-down
    let air = entries.iter().find(|e| e.coupled.is_none() && e.ring).expect("air_ring.png");
    let truth = ring(&read_png(&air.file));
    let mut best_ring = (f64::INFINITY, 0.0, 0.0);
    for level in (-24..=4).map(|i| f64::from(i) * 0.5) {
        for decay in (8..=40).map(|i| f64::from(i) * 0.25) {
            let p = PhysicsParams { reference_db: reference, ring_db: level, ring_decay_db: decay, ..base }
                .with_ring(true);
            let ours = ring(&render(BModeModel::Physics(p), -0.001, 0.0, 7));
            let cost = (ours.0.abs_diff(truth.0) as f64 / RING_EXTENT_TOL as f64).powi(2)
                + ((ours.1 - truth.1) / RING_LEVEL_TOL).powi(2);
            if cost < best_ring.0 {
                best_ring = (cost, level, decay);
            }
        }
    }
    println!(
        "ring-down: level {} dB, decay {} dB per band, cost {:.3} (extent and level in tolerances)",
        best_ring.1, best_ring.2, best_ring.0
    );
}

/// Plateau: mean grey of a 128-row band (12.5 mm) of coupled tissue, grey levels, per band
/// (0–12.5, 12.5–25, 25–37.5, 37.5–50 mm). The band mean of log-compressed speckle moves by
/// about 1 grey between seeds; the rest is the model's depth law: its plateau rises 1.4 dB less
/// from the first band to the last than SIMUS's (`Rx r / rho` against the real near field), so
/// after the one reference offset fitted on the dev frames it sits 5–8 grey high in the first
/// band and 2–6 grey off below. Worst on dev / check (fast, faithful): 8.3 / 6.8, 2.6 / 2.0,
/// 4.6 / 2.9, 5.6 / 5.2.
const PLATEAU_TOL: [f64; 4] = [10.0, 5.0, 6.0, 8.0];
/// Flank crossings at 3/4, 1/2, 1/4 of the plateau, columns from the coupled edge, per band.
/// - 3/4, the transmit edge: a Fresnel edge within a column or two, but its zone widens as
///   `sqrt(lambda z)` and the flank's speckle is laterally coarse at depth, so a band's crossing
///   moves by up to 4–5 columns there (worst dev 2, 4, 5, 4; check 2, 4, 4, 3);
/// - 1/2, the clutter shelf: the shelf lies near half the plateau in grey from the third band
///   on, so this crossing is ill-conditioned there (a 1 dB change of the shelf moves it by
///   several columns; worst dev 2, 3, 4, 8; check 2, 1, 2, 11);
/// - 1/4, the receive aperture's reach: the f-number rule is exact to a column (worst dev 3,
///   1, 1, 1; check 2, 1, 1, 1).
const FLANK_TOL: [[f64; 3]; 4] = [[4.0, 4.0, 4.0], [5.0, 5.0, 3.0], [6.0, 6.0, 3.0], [6.0, 12.0, 3.0]];
/// Largest mean grey of an air gap or an air frame's band, grey levels: dark but for noise,
/// which the TGC lifts to about 2 grey in the deepest rows (SIMUS 2.15, ours 2.1).
const GAP_MAX: f64 = 8.0;
/// Ring-down on the air frame: depth extent, rows (0.1 mm each), and level, grey. The bands are
/// drawn on a line-by-line model (one Gaussian per bounce) while SIMUS's beamformer sums the
/// elements' pulses across the aperture, so the shapes differ; the extent is the last band
/// above 30 grey (one band is 9 rows) and the level the brightest row.
const RING_EXTENT_TOL: usize = 10;
const RING_LEVEL_TOL: f64 = 25.0;
