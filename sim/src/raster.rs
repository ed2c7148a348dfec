//! The raster both pixel models draw into, and the statistics they share: a frame is
//! [`LINES`] scan lines of [`ROWS`] axial samples, scan-line-major; `normal_quantile` builds
//! their speckle and noise tables. A leaf module: [`crate::bmode`] and [`crate::bmode_physics`]
//! both import it and neither imports the other's internals.

pub use crate::phantom::LINES;

/// Axial samples per scan line.
pub const ROWS: usize = 512;
/// Pixels per frame.
pub const PIXELS: usize = ROWS * LINES;

/// Inverse of the standard normal CDF (Acklam's rational approximation, relative error
/// below 1.2e-9), for the half-normal table.
pub(crate) fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::normal_quantile;

    #[test]
    fn the_normal_quantile_matches_tabulated_values() {
        // Standard normal table: z(0.975) = 1.959964, z(0.01) = -2.326348, z(0.5) = 0.
        assert!((normal_quantile(0.975) - 1.959_964).abs() < 1e-6);
        assert!((normal_quantile(0.01) + 2.326_348).abs() < 1e-6);
        assert!(normal_quantile(0.5).abs() < 1e-12);
        assert!((normal_quantile(1e-6) + 4.753_424).abs() < 1e-5);
    }
}
