//! Angle mapping: image column to arc angle (method.md §3, L5).
//!
//! `theta_C = direction * ((b - (N-1)/2) / ((N-1)/2)) * Psi_p / 2`. `direction` is +1 when
//! column N-1 lies at positive `theta_C` (about +x_E) and -1 when column 0 does; it is a
//! property of the probe mounting, never a code change.

/// Maps a continuous column coordinate `b` of an `n`-column image to `theta_C`, rad.
/// For `n == 1` the single column is the arc centre (0).
#[must_use]
pub fn column_to_angle(b: f64, n: usize, span: f64, direction: f64) -> f64 {
    if n < 2 {
        return 0.0;
    }
    let half = (n as f64 - 1.0) / 2.0;
    direction * ((b - half) / half) * span / 2.0
}

/// The inverse of [`column_to_angle`]: the column coordinate that images `theta`.
#[must_use]
pub fn angle_to_column(theta: f64, n: usize, span: f64, direction: f64) -> f64 {
    if n < 2 {
        return 0.0;
    }
    let half = (n as f64 - 1.0) / 2.0;
    half + direction * theta / (span / 2.0) * half
}
