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
//! The truth is SIMUS's frames; tolerances are justified in `sim/README.md`. The simple model's
//! numbers are printed beside ours for the record. Set `CONTACTUS_SIMUS_DIR` to read another
//! directory of the same layout.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use std::path::PathBuf;

use contactus_sim::bmode::{BModeModel, BModeParams, PIXELS, ROWS, Renderer};
use contactus_sim::bmode_physics::PhysicsParams;
use contactus_sim::phantom::{LINES, line_angle};

const R: f64 = 0.050;
const BANDS: [(usize, usize); 4] = [(0, 128), (128, 256), (256, 384), (384, 512)];

struct Entry {
    file: String,
    d: f64,
    roll: f64,
    ring: bool,
    coupled: Option<(usize, usize)>,
}

fn dir() -> PathBuf {
    std::env::var_os("CONTACTUS_SIMUS_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/simus"), PathBuf::from)
}

fn manifest() -> Option<Vec<Entry>> {
    let text = std::fs::read_to_string(dir().join("manifest.csv")).ok()?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next()?.split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).expect("manifest column");
    let (f, d, r, g, a, b) =
        (col("file"), col("d_mm"), col("roll_deg"), col("ring"), col("first"), col("last"));
    Some(
        lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                let num = |i: usize| v[i].parse::<f64>().expect("number");
                Entry {
                    file: v[f].to_string(),
                    d: num(d) * 1e-3,
                    roll: num(r).to_radians(),
                    ring: v[g] == "1",
                    coupled: v[a].parse::<usize>().ok().zip(v[b].parse::<usize>().ok()),
                }
            })
            .collect(),
    )
}

/// A row-major 512 x 128 grey frame.
fn read_png(name: &str) -> Vec<u8> {
    let file = std::fs::File::open(dir().join(name)).expect("reference frame");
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

fn metrics(img: &[u8], e: &Entry) -> Metrics {
    let (first, last) = e.coupled.expect("a contact frame");
    // The free side is the wider uncoupled side.
    let left = first >= LINES - 1 - last;
    let bands = BANDS
        .iter()
        .map(|&(r0, r1)| {
            let prof: Vec<f64> = (0..LINES)
                .map(|j| (r0..r1).map(|m| f64::from(img[m * LINES + j])).sum::<f64>() / (r1 - r0) as f64)
                .collect();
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

/// Ring-down on an air frame: (last row with a mean above 30 grey, largest row mean).
fn ring(img: &[u8]) -> (usize, f64) {
    let means: Vec<f64> = (0..ROWS)
        .map(|m| img[m * LINES..(m + 1) * LINES].iter().map(|&v| f64::from(v)).sum::<f64>() / 128.0)
        .collect();
    let extent = means.iter().rposition(|v| *v > 30.0).unwrap_or(0);
    (extent, means.iter().copied().fold(0.0, f64::max))
}

fn models() -> [(&'static str, BModeModel); 3] {
    [
        ("fast", BModeModel::Physics(PhysicsParams::fast())),
        ("faithful", BModeModel::Physics(PhysicsParams::faithful())),
        ("simple", BModeModel::Simple),
    ]
}

#[test]
fn the_physics_model_matches_simus_on_plateau_flank_gap_and_ring() {
    let Some(entries) = manifest() else {
        eprintln!("SKIP: no SIMUS reference frames in {} (see fixtures/simus/README.md)", dir().display());
        return;
    };
    let mut failures = Vec::new();
    let (mut worst_plateau, mut worst_flank) = (0.0f64, [0.0f64; 3]);
    for (k, e) in entries.iter().enumerate().filter(|(_, e)| e.coupled.is_some() && !e.ring) {
        let truth = metrics(&read_png(&e.file), e);
        println!("{}: SIMUS gap {:.1}", e.file, truth.gap);
        for (name, model) in models() {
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
                if !physics {
                    continue;
                }
                worst_plateau = worst_plateau.max((o.plateau - t.plateau).abs());
                if (o.plateau - t.plateau).abs() > PLATEAU_TOL {
                    failures
                        .push(format!("{} {name} band {i}: plateau {} vs {}", e.file, o.plateau, t.plateau));
                }
                for q in 0..3 {
                    let dq = (o.flank[q] - t.flank[q]).abs();
                    worst_flank[q] = worst_flank[q].max(dq);
                    if dq > FLANK_TOL[q] {
                        failures.push(format!(
                            "{} {name} band {i}: flank[{q}] {} vs {}",
                            e.file, o.flank[q], t.flank[q]
                        ));
                    }
                }
            }
            println!("  {name:8} gap {:.1}", ours.gap);
            if physics && (ours.gap > GAP_MAX || truth.gap > GAP_MAX) {
                failures.push(format!("{} {name}: gap {} (SIMUS {})", e.file, ours.gap, truth.gap));
            }
        }
    }
    if let Some(air) = entries.iter().find(|e| e.coupled.is_none() && e.ring) {
        let truth = ring(&read_png(&air.file));
        for (name, p) in [("fast", PhysicsParams::fast()), ("faithful", PhysicsParams::faithful())] {
            let ours = ring(&render(BModeModel::Physics(p.with_ring(true)), -0.001, 0.0, 7));
            println!(
                "ring {name}: extent row {} vs {}, level {:.0} vs {:.0}",
                ours.0, truth.0, ours.1, truth.1
            );
            if ours.0.abs_diff(truth.0) > RING_EXTENT_TOL || (ours.1 - truth.1).abs() > RING_LEVEL_TOL {
                failures.push(format!("ring {name}: {ours:?} vs {truth:?}"));
            }
        }
        let simple = ring(&render(BModeModel::Simple, -0.001, 0.0, 7));
        println!("ring simple: extent row {}, level {:.0}", simple.0, simple.1);
    }
    if let Some(air) = entries.iter().find(|e| e.coupled.is_none() && !e.ring) {
        let truth = read_png(&air.file);
        let ours = render(BModeModel::Physics(PhysicsParams::fast()), -0.001, 0.0, 8);
        let mean = |v: &[u8], r: std::ops::Range<usize>| {
            v[r.start * LINES..r.end * LINES].iter().map(|&x| f64::from(x)).sum::<f64>()
                / (r.len() * LINES) as f64
        };
        for r in [0..256, 256..448, 448..512] {
            println!(
                "air rows {r:?}: ours {:.2} vs SIMUS {:.2}",
                mean(&ours, r.clone()),
                mean(&truth, r.clone())
            );
            if mean(&ours, r.clone()) > GAP_MAX || mean(&truth, r.clone()) > GAP_MAX {
                failures.push(format!("air frame rows {r:?} not dark"));
            }
        }
    }
    println!("worst |plateau error| {worst_plateau:.1} grey, worst flank errors {worst_flank:?} columns");
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Plateau: mean grey of a 128-row band of coupled tissue, grey levels (README).
const PLATEAU_TOL: f64 = 12.0;
/// Flank crossings at 3/4, 1/2, 1/4 of the plateau, columns (README).
const FLANK_TOL: [f64; 3] = [4.0, 10.0, 4.0];
/// Largest mean grey of an air gap or an air frame's band, grey levels.
const GAP_MAX: f64 = 8.0;
/// Ring-down: depth extent, rows (0.1 mm each), and level, grey.
const RING_EXTENT_TOL: usize = 15;
const RING_LEVEL_TOL: f64 = 30.0;
