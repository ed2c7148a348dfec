//! Forward scan conversion: scan-line frames -> the fan image a curvilinear scanner displays
//! and streams (PLUS's `ScanConversion` with `TransducerGeometry="CURVILINEAR"`, 3D Slicer).
//!
//! This is the test oracle for the host's fan input (`contactus_images::fan`, fan image -> scan
//! lines): written separately, per output pixel, in f64 and without a table, so a round trip
//! through both checks each against the other.
//!
//! ## Geometry
//!
//! The image plane carries the fan frame F: origin at the apex (the centre of curvature of
//! the array, where the scan lines meet), `x` along the image rows (towards larger columns),
//! `z` down the image (towards larger rows), mm. Pixel `(col, row)` (pixel centres at integer
//! coordinates, `(0, 0)` the first pixel of the first row) lies at
//!
//! ```text
//! x = (col - apex_x) sx      z = (row - apex_y) sy       (sx, sy: mm per pixel)
//! r = sqrt(x^2 + z^2)        theta = atan2(x, z)         (theta > 0 towards larger columns)
//! ```
//!
//! Scan line `j` of `N` lies at `theta_j = theta_start + j (theta_stop - theta_start) / (N - 1)`
//! and sample `m` of `M` at `r_m = r_start + m (r_stop - r_start) / (M - 1)`: column 0 is the
//! line at `theta_start`, the fan's left edge in the image. A pixel whose `(r, theta)` falls
//! outside `[r_start, r_stop] x [theta_start, theta_stop]` is 0; inside, it is the bilinear
//! interpolation of the four nearest samples (two lines, two depths), rounded to the nearest
//! grey level.

/// Geometry of a fan image (module docs). Angles in degrees, lengths in mm, pixels as
/// `[column, row]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FanSpec {
    /// Apex in pixels `[column, row]` (may lie above the image, `row < 0`).
    pub apex: [f64; 2],
    /// Pixel spacing `[along a row, down a column]`, mm per pixel.
    pub spacing_mm: [f64; 2],
    /// Radius of the first sample, mm.
    pub radius_start_mm: f64,
    /// Radius of the last sample, mm.
    pub radius_stop_mm: f64,
    /// Angle of scan line 0, degrees.
    pub theta_start_deg: f64,
    /// Angle of scan line `N - 1`, degrees.
    pub theta_stop_deg: f64,
}

/// Renders the `width x height` fan image (row-major) of a scan-line frame `lines`
/// (scan-line-major: `n` lines of `m` samples, `lines[j * m + s]`).
///
/// # Panics
/// If `lines.len() != n * m`, or `n < 2` or `m < 2` (test code: a wrong call is a bug).
#[must_use]
pub fn scan_convert(
    lines: &[u8],
    m: usize,
    n: usize,
    spec: &FanSpec,
    width: usize,
    height: usize,
) -> Vec<u8> {
    assert!(n >= 2 && m >= 2 && lines.len() == n * m, "scan-line frame of {n} x {m}");
    let mut out = vec![0u8; width * height];
    let (ts, te) = (spec.theta_start_deg.to_radians(), spec.theta_stop_deg.to_radians());
    let (rs, re) = (spec.radius_start_mm, spec.radius_stop_mm);
    let at = |line: usize, sample: usize| f64::from(lines[line * m + sample]);
    for row in 0..height {
        for col in 0..width {
            let x = (col as f64 - spec.apex[0]) * spec.spacing_mm[0];
            let z = (row as f64 - spec.apex[1]) * spec.spacing_mm[1];
            let (r, theta) = (x.hypot(z), x.atan2(z));
            let s = (r - rs) / (re - rs) * (m - 1) as f64;
            let l = (theta - ts) / (te - ts) * (n - 1) as f64;
            if !(0.0..=(m - 1) as f64).contains(&s) || !(0.0..=(n - 1) as f64).contains(&l) {
                continue;
            }
            let (s0, l0) = ((s.floor() as usize).min(m - 2), (l.floor() as usize).min(n - 2));
            let (fs, fl) = (s - s0 as f64, l - l0 as f64);
            let near = at(l0, s0) * (1.0 - fs) + at(l0, s0 + 1) * fs;
            let far = at(l0 + 1, s0) * (1.0 - fs) + at(l0 + 1, s0 + 1) * fs;
            let v = near * (1.0 - fl) + far * fl;
            out[row * width + col] = (v + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: FanSpec = FanSpec {
        apex: [50.0, -10.0],
        spacing_mm: [1.0, 1.0],
        radius_start_mm: 20.0,
        radius_stop_mm: 80.0,
        theta_start_deg: -30.0,
        theta_stop_deg: 30.0,
    };

    #[test]
    fn a_pixel_on_a_scan_line_sample_takes_that_sample_and_outside_the_fan_is_zero() {
        // Line j holds the value 10 + j everywhere.
        let (m, n) = (61, 7);
        let lines: Vec<u8> = (0..n).flat_map(|j| std::iter::repeat_n(10 + j as u8, m)).collect();
        let img = scan_convert(&lines, m, n, &SPEC, 100, 100);
        // The centre line (j = 3, theta 0) straight below the apex, 40 mm deep: row 30.
        assert_eq!(img[30 * 100 + 50], 13);
        // Above the inner arc and beside the fan: 0.
        assert_eq!(img[5 * 100 + 50], 0);
        assert_eq!(img[30 * 100 + 2], 0);
        // Line 0 at -30 deg (towards smaller columns), radius 60 mm.
        let (col, row): (f64, f64) = (50.0 - 60.0 * 0.5, -10.0 + 60.0 * 3f64.sqrt() / 2.0);
        let near = img[row.round() as usize * 100 + col.round() as usize];
        assert!((10..=11).contains(&near), "{near}");
    }
}
