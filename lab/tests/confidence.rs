//! The confidence map against independent oracles (a dense direct solve of the documented
//! system, a featureless image, a shadowing reflector), and the confidence-based contact
//! localiser on the physics-based frames of `fixtures/simus/` (printed, sanity asserted).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::frame::{FrameView, Layout};
use contactus_lab::confidence::{
    ConfidenceParams, confidence_map, confidence_map_u8, coupled_span, coupled_span_u8,
};
use std::fs;
use std::path::PathBuf;
use std::time::Instant;

/// The documented system, assembled densely from the module's equations and solved by
/// Gaussian elimination with partial pivoting; returns the full map (boundary rows included).
fn dense_reference(image: &[f64], m: usize, n: usize, p: &ConfidenceParams) -> Vec<f64> {
    let lo = image.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = image.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let g: Vec<f64> = (0..m * n)
        .map(|k| {
            let i = if hi > lo { (image[k] - lo) / (hi - lo) } else { 0.0 };
            i * (-p.alpha * (k / n) as f64 / (m - 1) as f64).exp()
        })
        .collect();
    // All 8-neighbour edges (each once) with their lateral flag.
    let mut edges = Vec::new();
    for r in 0..m as i64 {
        for c in 0..n as i64 {
            for (dr, dc) in [(0, 1), (1, 0), (1, 1), (1, -1)] {
                let (r2, c2) = (r + dr, c + dc);
                if r2 < m as i64 && c2 >= 0 && c2 < n as i64 {
                    let a = (r * n as i64 + c) as usize;
                    let b = (r2 * n as i64 + c2) as usize;
                    edges.push((a, b, dc != 0));
                }
            }
        }
    }
    let dmax = edges.iter().map(|&(a, b, _)| (g[a] - g[b]).abs()).fold(0.0, f64::max);
    let mut lap = vec![vec![0.0; m * n]; m * n];
    for &(a, b, lateral) in &edges {
        let d = if dmax > 0.0 { (g[a] - g[b]).abs() / dmax } else { 0.0 };
        let h = if lateral { p.gamma } else { 0.0 };
        let w = (-p.beta * (d + h) / (1.0 + p.gamma)).exp() + p.epsilon;
        lap[a][b] -= w;
        lap[b][a] -= w;
        lap[a][a] += w;
        lap[b][b] += w;
    }
    // Dirichlet: row 0 = 1, row m-1 = 0; unknowns = the rest.
    let free: Vec<usize> = (n..(m - 1) * n).collect();
    let f = free.len();
    let mut a = vec![vec![0.0; f + 1]; f];
    for (i, &u) in free.iter().enumerate() {
        for (j, &v) in free.iter().enumerate() {
            a[i][j] = lap[u][v];
        }
        a[i][f] = -(0..n).map(|s| lap[u][s]).sum::<f64>();
    }
    for col in 0..f {
        let piv = (col..f).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).unwrap();
        a.swap(col, piv);
        for row in 0..f {
            if row != col {
                let factor = a[row][col] / a[col][col];
                let pivot_row = a[col].clone();
                for (x, p) in a[row].iter_mut().zip(&pivot_row).skip(col) {
                    *x -= factor * p;
                }
            }
        }
    }
    let mut out = vec![0.0; m * n];
    out[..n].fill(1.0);
    for (i, &u) in free.iter().enumerate() {
        out[u] = a[i][f] / a[i][i];
    }
    out
}

/// A deterministic speckle-like texture in [0, 1).
fn texture(len: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..len)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

#[test]
fn confidence_pcg_equals_dense_direct_solve() {
    let p = ConfidenceParams { depth_step: 1, tolerance: 1e-13, ..ConfidenceParams::default() };
    for (m, n, seed) in [(6, 5, 1), (9, 4, 2), (7, 7, 3)] {
        // Texture plus a bright band, so weights span the whole range down to epsilon.
        let mut image = texture(m * n, seed);
        for c in 0..n / 2 {
            image[(m / 2) * n + c] = 4.0;
        }
        let map = confidence_map(&image, m, n, &p).unwrap();
        let reference = dense_reference(&image, m, n, &p);
        let worst = map.values.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!("{m}x{n}: {} PCG iterations, max |PCG - dense| = {worst:.2e}", map.iterations);
        assert!(worst < 1e-8, "{m}x{n}: PCG differs from the dense solve by {worst:e}");
    }
}

#[test]
fn confidence_uniform_image_falls_with_depth_laterally_constant() {
    let (m, n) = (64, 16);
    for step in [1, 2, 4] {
        let p = ConfidenceParams { depth_step: step, ..ConfidenceParams::default() };
        let map = confidence_map(&vec![0.7; m * n], m, n, &p).unwrap();
        for r in 0..m {
            let row = &map.values[r * n..(r + 1) * n];
            let spread = row.iter().fold(0.0_f64, |a, &v| a.max((v - row[0]).abs()));
            assert!(spread < 1e-6, "step {step} row {r}: lateral spread {spread:e}");
            if r > 0 {
                let above = map.values[(r - 1) * n];
                // Interpolated rows within the first or last half block are flat at 1 or 0.
                assert!(row[0] <= above + 1e-12, "step {step} row {r}: rises with depth");
            }
        }
        assert_eq!(map.values[0], 1.0);
        assert!(map.values[(m - 1) * n].abs() < 1e-12);
        // Strictly falling at the solve's resolution: compare rows a block apart.
        for r in (step..m - step).step_by(step) {
            assert!(map.values[(r + step) * n] < map.values[r * n] - 1e-3, "step {step} row {r}");
        }
    }
}

#[test]
fn confidence_drops_below_a_bright_reflector() {
    let (m, n) = (80, 40);
    let mut image: Vec<f64> = texture(m * n, 7).iter().map(|t| 0.25 + 0.05 * t).collect();
    for r in 20..23 {
        for c in 12..28 {
            image[r * n + c] = 1.0;
        }
    }
    let map = confidence_map(&image, m, n, &ConfidenceParams::default()).unwrap();
    for r in [30, 40, 55] {
        let below = map.get(r, 20).unwrap();
        let beside = map.get(r, 3).unwrap();
        println!("row {r}: below the reflector {below:.3}, beside it {beside:.3}");
        assert!(below < 0.5 * beside, "row {r}: no shadow ({below} vs {beside})");
    }
    // Above the reflector the confidence is not shadowed.
    let above = map.get(15, 20).unwrap();
    assert!(above > 0.5 * map.get(15, 3).unwrap(), "above the reflector: {above}");
}

#[test]
fn confidence_rejects_bad_input() {
    let p = ConfidenceParams::default();
    assert!(confidence_map(&[0.0; 10], 5, 3, &p).is_err());
    assert!(confidence_map(&[f64::NAN; 12], 4, 3, &p).is_err());
    assert!(confidence_map(&[0.0; 4], 2, 2, &p).is_err());
    let bad = ConfidenceParams { depth_step: 0, ..p };
    assert!(confidence_map(&[0.0; 12], 4, 3, &bad).is_err());
    assert_eq!(coupled_span_u8(&[0; 12], 4, 3), None);
}

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/simus")
}

fn load(file: &str) -> (Vec<u8>, usize, usize) {
    contactus_test_support::gray8_png(&dir().join(file))
}

/// Arc mm of a column error: 128 columns over the 48° arc of radius 50 mm.
fn arc_mm(col_err: f64) -> f64 {
    col_err / 63.5 * 24f64.to_radians() * 50.0
}

#[test]
fn confidence_span_on_simus_frames() {
    let manifest = fs::read_to_string(dir().join("manifest.csv")).expect("manifest");
    let mut lines = manifest.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (i_file, i_contact, i_mid, i_ring) = (col("file"), col("contact"), col("mid_col"), col("ring"));
    let mut per_set: Vec<(String, Vec<f64>, usize, usize)> = Vec::new();
    let mut elapsed = 0.0;
    let mut frames = 0;
    println!("file                          truth mid   span (first-last)   mid err mm");
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let (px, rows, cols) = load(f[i_file]);
        assert_eq!((rows, cols), (512, 128));
        let t = Instant::now();
        let span = coupled_span_u8(&px, rows, cols);
        elapsed += t.elapsed().as_secs_f64();
        frames += 1;
        let contact = f[i_contact] == "1";
        let set = f[i_file].split('_').next().unwrap().trim_end_matches(".png");
        let key = format!("{set}{}", if f[i_ring] == "1" { " ring" } else { "" });
        let entry = match per_set.iter_mut().position(|e| e.0 == key) {
            Some(i) => &mut per_set[i],
            None => {
                per_set.push((key.clone(), Vec::new(), 0, 0));
                per_set.last_mut().unwrap()
            }
        };
        entry.3 += 1;
        match (contact, span) {
            (true, Some((a, b))) => {
                assert!(a.is_finite() && b.is_finite() && a <= b && b < cols as f64);
                let mid: f64 = f[i_mid].parse().unwrap();
                let err = arc_mm(0.5 * (a + b) - mid);
                entry.1.push(err);
                entry.2 += 1;
                println!("{:<30}{mid:>6.1}   {a:>5.0}-{b:<5.0}        {err:>+7.2}", f[i_file]);
            }
            (true, None) => println!("{:<30} in contact, read out of contact", f[i_file]),
            (false, s) => {
                if s.is_none() {
                    entry.2 += 1;
                }
                println!("{:<30} out of contact, read {s:?}", f[i_file]);
            }
        }
    }
    println!("\nconfidence-map span midpoint, arc mm (state right / frames):");
    let mut contact_right = 0;
    let mut contact_frames = 0;
    for (key, errs, right, n) in &per_set {
        if errs.is_empty() {
            println!("{key:<12} state {right}/{n}");
            continue;
        }
        let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        let max = errs.iter().fold(0.0_f64, |a, e| a.max(e.abs()));
        println!("{key:<12} RMSE {rmse:.2}  max {max:.2}  state {right}/{n}");
        contact_right += right;
        contact_frames += n;
    }
    for set in ["dev", "check"] {
        let errs: Vec<f64> = per_set
            .iter()
            .filter(|e| e.0.split(' ').next() == Some(set))
            .flat_map(|e| e.1.iter().copied())
            .collect();
        let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
        let max = errs.iter().fold(0.0_f64, |a, e| a.max(e.abs()));
        println!("{set:<12} (ring and not) RMSE {rmse:.2}  max {max:.2}  n {}", errs.len());
    }
    println!("mean time per 512x128 frame (map + span): {:.0} ms", 1e3 * elapsed / frames as f64);
    assert!(
        contact_right * 4 >= contact_frames * 3,
        "in contact on {contact_right} of {contact_frames} contact frames"
    );
}

#[test]
fn confidence_span_frame_view_matches_u8_entry() {
    let (px, rows, cols) = load("dev_d2_r+0.png");
    let row_major = FrameView::new(&px, rows, cols, Layout::RowMajor).unwrap();
    let mut lines = vec![0u8; px.len()];
    for m in 0..rows {
        for j in 0..cols {
            lines[j * rows + m] = px[m * cols + j];
        }
    }
    let line_major = FrameView::new(&lines, rows, cols, Layout::ScanLineMajor).unwrap();
    let expected = coupled_span_u8(&px, rows, cols);
    assert!(expected.is_some());
    assert_eq!(coupled_span(&row_major), expected);
    assert_eq!(coupled_span(&line_major), expected);
    // And the map of the full-resolution solve agrees with the default's to a few percent.
    let full = ConfidenceParams { depth_step: 1, ..ConfidenceParams::default() };
    let t = Instant::now();
    let fine = confidence_map_u8(&px, rows, cols, &full).unwrap();
    let t_fine = t.elapsed();
    let t = Instant::now();
    let coarse = confidence_map_u8(&px, rows, cols, &ConfidenceParams::default()).unwrap();
    let t_coarse = t.elapsed();
    let mean_diff = fine.values.iter().zip(&coarse.values).map(|(a, b)| (a - b).abs()).sum::<f64>()
        / fine.values.len() as f64;
    println!(
        "full resolution: {t_fine:?}, {} iterations; depth step 2: {t_coarse:?}, {} iterations; mean |diff| {mean_diff:.3}",
        fine.iterations, coarse.iterations
    );
    assert!(mean_diff < 0.05, "depth step 2 changes the map by {mean_diff}");
}
