//! Scan-converted (fan) input: the geometry of a curvilinear scanner's fan image, its
//! resampling back to the scan-line frame the core reads (method.md §2: `M` axial samples by
//! `N` scan lines, column `j` at `theta_j` linear in `j` over `Psi_p`), and the geometry's
//! detection from an image's fan mask.
//!
//! Scanners streamed through PLUS (Clarius, Telemed, BK, Interson) or 3D Slicer send the
//! scan-converted image, not the scan lines: a sector of an annulus, zero outside.
//! [`FanTable`] undoes the conversion with bilinear interpolation from a table built once at
//! setup (the only allocation); [`FanTable::convert`] then allocates nothing per frame.
//!
//! **Why here and not in `contactus-core`:** the table is sized by the configured geometry at
//! run time (128 x 512 taps = 768 KiB), which the core's fixed-size, allocation-free types
//! cannot hold without a capacity fixed at compile time or a caller-provided slice; and the
//! conversion adapts one scanner output format to the method's input, as decoding a PNG does
//! (`image_io`), which is the edge's job, not a stage of the method. A board that receives
//! fan images would take this module with a static table.
//!
//! ## Frames and units
//!
//! The image plane carries the fan frame F: origin at the **apex** (the centre of curvature
//! of the array, where the scan lines meet), `x` along the image rows towards larger columns,
//! `z` down the image towards larger rows, mm. Pixel `(col, row)` — pixel centres at integer
//! coordinates, `(0, 0)` the first pixel of the first row, rows stored top to bottom — lies at
//!
//! ```text
//! x = (col - apex_x) sx      z = (row - apex_y) sy      (sx, sy: spacing, mm per pixel)
//! r = sqrt(x^2 + z^2)        theta = atan2(x, z)        (theta > 0 towards larger columns)
//! ```
//!
//! Output scan line `j` of `N` is the ray at `theta_j = theta_start + j (theta_stop -
//! theta_start) / (N - 1)`, and its sample `m` of `M` the point at radius `r_m = r_start + m
//! (r_stop - r_start) / (M - 1)`. So **column 0 is the line at `theta_start`, the fan's edge
//! towards column 0 of the image** (the left edge as displayed), and column `N - 1` the edge
//! at `theta_stop`. The config's `image.direction` then says where the image's right edge
//! lies on the probe: `+1` if the right edge of the displayed fan is at positive `theta_C`,
//! `-1` if the left one is (a scanner's left-right flip is a direction of `-1`). The core maps
//! the columns over `Psi_p = theta_stop - theta_start`, so the two must agree (checked by the
//! configuration and `contactus frame --fan`).
//!
//! A sample whose bilinear neighbourhood is not inside the image (the fan cut by the image's
//! border) is 0; so is every pixel outside the fan in a scanner's image, which is what
//! [`detect`] relies on.
//!
//! ## PLUS's keys
//!
//! PLUS's `<ScanConversion TransducerGeometry="CURVILINEAR" ...>` (vtkPlusUsScanConvertCurvilinear)
//! maps onto [`FanGeometry`] as follows ([`FanGeometry::from_plus`]):
//!
//! | PLUS | ours |
//! | --- | --- |
//! | `OutputImageSpacingMmPerPixel="sx sy"` | `spacing_mm = [sx, sy]` |
//! | `RadiusStartMm`, `RadiusStopMm` | `radius_start_mm`, `radius_stop_mm` |
//! | `ThetaStartDeg`, `ThetaStopDeg` | `theta_start_deg`, `theta_stop_deg` (same sign: positive towards larger columns) |
//! | `TransducerCenterPixel="cx cy"` (the middle element, on the face) | `apex = [cx - 0.5, cy - RadiusStartMm / sy]` (the centre of curvature) |
//! | `OutputImageExtent="0 W-1 0 H-1"` | `width = W`, `height = H` |
//!
//! The half pixel is PLUS's: its converter puts column `j` at `x = (j + 0.5 - cx) sx`. PLUS
//! spaces its `M` input samples `(RadiusStopMm - RadiusStartMm) / M` apart, ending one step
//! short of `RadiusStopMm`; with `RadiusStopMm` copied as is our depth axis is stretched by
//! `M / (M - 1)` (0.2 % for 512 samples), which column sums and the fit across columns do not
//! see.

use std::fmt;

use serde::{Deserialize, Serialize};

/// Largest width or height of a fan image, pixels.
pub const MAX_FAN_SIDE: usize = 8192;
/// Largest number of output samples per scan line.
pub const MAX_SAMPLES: usize = 8192;
/// Default output size: the probe's 128 scan lines of 512 samples (the paper's frame).
pub const DEFAULT_LINES: usize = 128;
/// Default samples per output scan line.
pub const DEFAULT_SAMPLES: usize = 512;

/// Fixed-point scale of the bilinear weights (14 bits: a u16 pixel times the scale still fits
/// a u32, and the weights resolve 1/128 pixel along each axis).
const ONE: u32 = 1 << 14;

/// Geometry of a fan image (module docs): apex in pixels, spacing in mm per pixel, radii in
/// mm from the apex, angles in degrees from the image's downward axis, positive towards
/// larger columns.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FanGeometry {
    /// Apex (centre of curvature of the array) `[column, row]`, pixels, pixel centres at
    /// integers; above the image (`row < 0`) for most scanners.
    pub apex: [f64; 2],
    /// Pixel spacing `[along a row (x), down a column (z)]`, mm per pixel.
    pub spacing_mm: [f64; 2],
    /// Radius of the first sample of every scan line (the probe face), mm.
    pub radius_start_mm: f64,
    /// Radius of the last sample, mm.
    pub radius_stop_mm: f64,
    /// Angle of scan line 0 (column 0 of the output), degrees.
    pub theta_start_deg: f64,
    /// Angle of scan line `N - 1`, degrees.
    pub theta_stop_deg: f64,
}

/// Why a fan geometry or a fan frame is refused. One line each, naming the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FanError {
    /// A value is NaN or infinite.
    #[error("{0} must be finite")]
    NonFinite(&'static str),
    /// A spacing is not positive.
    #[error("spacing {0:?} mm/pixel: both must be positive")]
    Spacing([f64; 2]),
    /// `radius_stop <= radius_start` or a negative start.
    #[error("radius start {start} mm, stop {stop} mm: need 0 <= start < stop")]
    Radii {
        /// Start, mm.
        start: f64,
        /// Stop, mm.
        stop: f64,
    },
    /// `theta_stop <= theta_start`, or an angle beyond +-90 deg.
    #[error(
        "theta start {start} deg, stop {stop} deg: need -90 <= start < stop <= 90 (column 0 is the start; a mirrored image is image.direction = -1)"
    )]
    Angles {
        /// Start, degrees.
        start: f64,
        /// Stop, degrees.
        stop: f64,
    },
    /// Output lines outside `2..=256`.
    #[error("{0} scan lines: need 2 ..= {max}", max = contactus_core::frame::MAX_COLUMNS)]
    Lines(usize),
    /// Output samples outside `2..=MAX_SAMPLES`.
    #[error("{0} samples per line: need 2 ..= {MAX_SAMPLES}")]
    Samples(usize),
    /// An image size of 1 or 0, or beyond [`MAX_FAN_SIDE`].
    #[error("fan image of {width}x{height} pixels: need 2 ..= {MAX_FAN_SIDE} on each side")]
    ImageSize {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
    /// The apex is not above the image between its first and last column.
    #[error(
        "apex ({x}, {y}) px is off the {width}x{height} image: its column must be within 0 ..= {} and its row at most {}",
        width.saturating_sub(1),
        height.saturating_sub(1)
    )]
    ApexOffImage {
        /// Apex column.
        x: f64,
        /// Apex row.
        y: f64,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// Less than half of the fan's samples lie inside the image.
    #[error(
        "only {percent:.0} % of the fan's samples lie inside the {width}x{height} image (at least 50 % needed): check the spacing (mm per pixel) and the radii"
    )]
    MostlyOutside {
        /// Inside share, percent.
        percent: f64,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A frame whose size is not the one the table was built for.
    #[error("fan frame of {found_w}x{found_h} pixels, but the fan geometry is set up for {width}x{height}")]
    FrameSize {
        /// Width of the table.
        width: usize,
        /// Height of the table.
        height: usize,
        /// Width of the frame.
        found_w: usize,
        /// Height of the frame.
        found_h: usize,
    },
    /// A pixel or output buffer of the wrong length.
    #[error("buffer of {found} pixels where {expected} are needed")]
    BufferLength {
        /// Pixels needed.
        expected: usize,
        /// Pixels given.
        found: usize,
    },
}

impl FanGeometry {
    /// The geometry of PLUS's `ScanConversion` element for a curvilinear probe (module docs):
    /// `transducer_center_pixel` = `TransducerCenterPixel`, `spacing_mm` =
    /// `OutputImageSpacingMmPerPixel`, then `RadiusStartMm`, `RadiusStopMm`, `ThetaStartDeg`,
    /// `ThetaStopDeg`.
    #[must_use]
    pub fn from_plus(
        transducer_center_pixel: [f64; 2],
        spacing_mm: [f64; 2],
        radius_mm: [f64; 2],
        theta_deg: [f64; 2],
    ) -> Self {
        let [cx, cy] = transducer_center_pixel;
        Self {
            apex: [cx - 0.5, cy - radius_mm[0] / spacing_mm[1]],
            spacing_mm,
            radius_start_mm: radius_mm[0],
            radius_stop_mm: radius_mm[1],
            theta_start_deg: theta_deg[0],
            theta_stop_deg: theta_deg[1],
        }
    }

    /// The angular span `theta_stop - theta_start`, rad (the `Psi_p` the columns cover).
    #[must_use]
    pub fn span(&self) -> f64 {
        (self.theta_stop_deg - self.theta_start_deg).to_radians()
    }

    /// Checks the geometry on its own: finite values, positive spacing, `0 <= r_start <
    /// r_stop`, `-90 <= theta_start < theta_stop <= 90` degrees.
    ///
    /// # Errors
    /// The first [`FanError`] found.
    pub fn validate(&self) -> Result<(), FanError> {
        let named = [
            ("apex", self.apex[0]),
            ("apex", self.apex[1]),
            ("spacing_mm", self.spacing_mm[0]),
            ("spacing_mm", self.spacing_mm[1]),
            ("radius_start_mm", self.radius_start_mm),
            ("radius_stop_mm", self.radius_stop_mm),
            ("theta_start_deg", self.theta_start_deg),
            ("theta_stop_deg", self.theta_stop_deg),
        ];
        if let Some((name, _)) = named.iter().find(|(_, v)| !v.is_finite()) {
            return Err(FanError::NonFinite(name));
        }
        if !(self.spacing_mm[0] > 0.0 && self.spacing_mm[1] > 0.0) {
            return Err(FanError::Spacing(self.spacing_mm));
        }
        if !(self.radius_start_mm >= 0.0 && self.radius_stop_mm > self.radius_start_mm) {
            return Err(FanError::Radii { start: self.radius_start_mm, stop: self.radius_stop_mm });
        }
        let (start, stop) = (self.theta_start_deg, self.theta_stop_deg);
        if !(start >= -90.0 && stop <= 90.0 && start < stop) {
            return Err(FanError::Angles { start, stop });
        }
        Ok(())
    }

    /// [`FanGeometry::validate`], then against a `width x height` image: the apex's column
    /// within the image and its row not below the last row.
    ///
    /// # Errors
    /// The first [`FanError`] found.
    pub fn validate_for(&self, width: usize, height: usize) -> Result<(), FanError> {
        self.validate()?;
        if !(2..=MAX_FAN_SIDE).contains(&width) || !(2..=MAX_FAN_SIDE).contains(&height) {
            return Err(FanError::ImageSize { width, height });
        }
        let [x, y] = self.apex;
        if !(x >= 0.0 && x <= (width - 1) as f64 && y <= (height - 1) as f64) {
            return Err(FanError::ApexOffImage { x, y, width, height });
        }
        Ok(())
    }

    /// True when pixel `(col, row)` lies inside the fan (radius and angle within range, to a
    /// relative 1e-9: a pixel on the edge is inside).
    #[must_use]
    pub fn contains(&self, col: f64, row: f64) -> bool {
        let x = (col - self.apex[0]) * self.spacing_mm[0];
        let z = (row - self.apex[1]) * self.spacing_mm[1];
        let (r, theta) = (x.hypot(z), x.atan2(z).to_degrees());
        let (er, et) = (1e-9 * self.radius_stop_mm, 1e-9 * 90.0);
        r >= self.radius_start_mm - er
            && r <= self.radius_stop_mm + er
            && theta >= self.theta_start_deg - et
            && theta <= self.theta_stop_deg + et
    }

    /// Image position `[column, row]` (pixels) of the point at radius `r` mm and angle
    /// `theta` rad.
    #[must_use]
    pub fn pixel_at(&self, r: f64, theta: f64) -> [f64; 2] {
        [
            self.apex[0] + r * theta.sin() / self.spacing_mm[0],
            self.apex[1] + r * theta.cos() / self.spacing_mm[1],
        ]
    }
}

impl fmt::Display for FanGeometry {
    /// The `--fan` argument: `apex_x,apex_y,spacing,r_start,r_stop,theta_start,theta_stop`
    /// (one spacing when the pixels are square, else `sx:sy` in its place).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [sx, sy] = self.spacing_mm;
        let spacing = if sx == sy { format!("{sx}") } else { format!("{sx}:{sy}") };
        write!(
            f,
            "{},{},{spacing},{},{},{},{}",
            self.apex[0],
            self.apex[1],
            self.radius_start_mm,
            self.radius_stop_mm,
            self.theta_start_deg,
            self.theta_stop_deg
        )
    }
}

impl std::str::FromStr for FanGeometry {
    type Err = String;

    /// Parses the `--fan` argument (see [`fmt::Display`]); checks it with
    /// [`FanGeometry::validate`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let [ax, ay, sp, rs, re, ts, te] = parts[..] else {
            return Err(format!(
                "`{s}`: expected 7 comma-separated numbers apex_x,apex_y,spacing_mm,r_start_mm,r_stop_mm,theta_start_deg,theta_stop_deg"
            ));
        };
        let num = |name: &str, v: &str| {
            v.parse::<f64>().map_err(|_| format!("`{s}`: {name} `{v}` is not a number"))
        };
        let spacing = match sp.split_once(':') {
            Some((x, y)) => [num("spacing_mm x", x)?, num("spacing_mm y", y)?],
            None => [num("spacing_mm", sp)?; 2],
        };
        let g = Self {
            apex: [num("apex_x", ax)?, num("apex_y", ay)?],
            spacing_mm: spacing,
            radius_start_mm: num("r_start_mm", rs)?,
            radius_stop_mm: num("r_stop_mm", re)?,
            theta_start_deg: num("theta_start_deg", ts)?,
            theta_stop_deg: num("theta_stop_deg", te)?,
        };
        g.validate().map_err(|e| format!("`{s}`: {e}"))?;
        Ok(g)
    }
}

/// Checks an output size: `2 ..= 256` scan lines, `2 ..= MAX_SAMPLES` samples.
///
/// # Errors
/// [`FanError::Lines`], [`FanError::Samples`].
pub fn check_output(lines: usize, samples: usize) -> Result<(), FanError> {
    if !(2..=contactus_core::frame::MAX_COLUMNS).contains(&lines) {
        return Err(FanError::Lines(lines));
    }
    if !(2..=MAX_SAMPLES).contains(&samples) {
        return Err(FanError::Samples(samples));
    }
    Ok(())
}

/// One output sample: the first of its four source pixels (row-major index of the upper
/// left one) and the bilinear weights of `[upper left, upper right, lower left, lower right]`
/// in units of `1 / 2^14`, summing to `2^14` (all zero for a sample outside the image).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Tap {
    index: u32,
    w: [u16; 4],
}

/// The resampling table of one geometry and image size: fan image (`width x height`,
/// row-major) -> scan-line frame (`lines` of `samples`, [`contactus_core::Layout::ScanLineMajor`],
/// `out[j * samples + m]`).
#[derive(Clone, Debug, PartialEq)]
pub struct FanTable {
    geometry: FanGeometry,
    width: usize,
    height: usize,
    lines: usize,
    samples: usize,
    taps: Vec<Tap>,
    inside: usize,
}

/// Pixel types a fan frame may have: u8, u16 (fixed-point blend, rounded) and f32.
pub trait FanPixel: Copy + Default {
    /// `sum(w_k p_k) / 2^14`, rounded for integers.
    #[doc(hidden)]
    fn blend(p: [Self; 4], w: [u16; 4]) -> Self;
}

/// `sum(w_k p_k)` rounded and divided by `2^14`, for integer pixels: at most
/// `65535 * 2^14 + 2^13 < 2^32`, and since the weights sum to `2^14` the result fits the pixel.
#[inline]
fn blend_int<P: Copy + Into<u32>>(p: [P; 4], w: [u16; 4]) -> u32 {
    let s: u32 = p.iter().zip(w).map(|(&p, w)| u32::from(w) * p.into()).sum();
    (s + ONE / 2) >> 14
}

impl FanPixel for u8 {
    #[inline]
    fn blend(p: [Self; 4], w: [u16; 4]) -> Self {
        blend_int(p, w) as u8
    }
}

impl FanPixel for u16 {
    #[inline]
    fn blend(p: [Self; 4], w: [u16; 4]) -> Self {
        blend_int(p, w) as u16
    }
}

impl FanPixel for f32 {
    #[inline]
    fn blend(p: [Self; 4], w: [u16; 4]) -> Self {
        let s =
            f32::from(w[0]) * p[0] + f32::from(w[1]) * p[1] + f32::from(w[2]) * p[2] + f32::from(w[3]) * p[3];
        s * (1.0 / ONE as f32)
    }
}

/// Bilinear weights of fractions `fx`, `fy` in `[0, 1]` over `[upper left, upper right,
/// lower left, lower right]`, restricted to the neighbours that lie inside the fan
/// (`inside`) and renormalised, quantised to sum to exactly `2^14`; `None` when no neighbour
/// is inside.
fn weights(fx: f64, fy: f64, inside: [bool; 4]) -> Option<[u16; 4]> {
    let mut exact = [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy];
    for (e, &i) in exact.iter_mut().zip(&inside) {
        if !i {
            *e = 0.0;
        }
    }
    let total: f64 = exact.iter().sum();
    if total <= 1e-9 {
        // Only neighbours outside carry weight (the point is on a pixel outside): the nearest
        // inside neighbour alone.
        let near = [(fx + fy), (1.0 - fx + fy), (fx + 1.0 - fy), (2.0 - fx - fy)];
        let k = (0..4).filter(|&k| inside[k]).min_by(|&a, &b| near[a].total_cmp(&near[b]))?;
        let mut w = [0u16; 4];
        *w.get_mut(k)? = ONE as u16;
        return Some(w);
    }
    Some(quantise(exact.map(|e| e / total)))
}

/// Weights summing to 1 as 14-bit fixed point summing to exactly `2^14`.
fn quantise(exact: [f64; 4]) -> [u16; 4] {
    let mut w = exact.map(|e| (e * f64::from(ONE)).round().clamp(0.0, f64::from(ONE)) as u32);
    // Rounding may miss the sum by a unit or two: the largest weight takes the difference.
    let sum: u32 = w.iter().sum();
    let largest = (0..4).max_by(|&a, &b| w[a].cmp(&w[b])).unwrap_or(0);
    if let Some(l) = w.get_mut(largest) {
        *l = (*l + ONE).saturating_sub(sum);
    }
    w.map(|v| u16::try_from(v).unwrap_or(u16::MAX))
}

impl FanTable {
    /// Builds the table for `width x height` fan images and `lines x samples` output
    /// (allocates `lines * samples` taps, 12 bytes each, once).
    ///
    /// # Errors
    /// [`FanGeometry::validate_for`]'s errors, [`FanError::Lines`], [`FanError::Samples`],
    /// and [`FanError::MostlyOutside`] when less than half of the samples fall inside the image
    /// (a spacing in the wrong unit, radii beyond the displayed depth).
    pub fn new(
        geometry: &FanGeometry,
        width: usize,
        height: usize,
        lines: usize,
        samples: usize,
    ) -> Result<Self, FanError> {
        geometry.validate_for(width, height)?;
        check_output(lines, samples)?;
        let g = geometry;
        let (t0, t1) = (g.theta_start_deg.to_radians(), g.theta_stop_deg.to_radians());
        let (r0, r1) = (g.radius_start_mm, g.radius_stop_mm);
        let (w_max, h_max) = ((width - 1) as f64, (height - 1) as f64);
        let mut taps = Vec::with_capacity(lines * samples);
        let mut inside = 0;
        for j in 0..lines {
            let theta = t0 + (t1 - t0) * j as f64 / (lines - 1) as f64;
            for m in 0..samples {
                let r = r0 + (r1 - r0) * m as f64 / (samples - 1) as f64;
                let [x, y] = g.pixel_at(r, theta);
                if !((0.0..=w_max).contains(&x) && (0.0..=h_max).contains(&y)) {
                    taps.push(Tap::default());
                    continue;
                }
                // Upper-left neighbour, moved in by one on the last column or row so that all
                // four neighbours exist (the fraction is then 1).
                let (c0, row0) = ((x.floor() as usize).min(width - 2), (y.floor() as usize).min(height - 2));
                // Neighbours outside the fan (zero in a scanner's image) do not count: at the fan's
                // edges the sample comes from the pixels inside.
                let in_fan = [(c0, row0), (c0 + 1, row0), (c0, row0 + 1), (c0 + 1, row0 + 1)]
                    .map(|(c, r)| g.contains(c as f64, r as f64));
                let index = u32::try_from(row0 * width + c0).unwrap_or(0);
                match weights(x - c0 as f64, y - row0 as f64, in_fan) {
                    Some(w) => {
                        taps.push(Tap { index, w });
                        inside += 1;
                    }
                    None => taps.push(Tap::default()),
                }
            }
        }
        let total = lines * samples;
        if 2 * inside < total {
            return Err(FanError::MostlyOutside {
                percent: 100.0 * inside as f64 / total as f64,
                width,
                height,
            });
        }
        Ok(Self { geometry: *geometry, width, height, lines, samples, taps, inside })
    }

    /// The geometry the table was built from.
    #[must_use]
    pub fn geometry(&self) -> &FanGeometry {
        &self.geometry
    }

    /// Fan image size `(width, height)`, pixels.
    #[must_use]
    pub fn image_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Output scan lines `N` (columns of the core's frame).
    #[must_use]
    pub fn lines(&self) -> usize {
        self.lines
    }

    /// Output samples per line `M` (rows of the core's frame).
    #[must_use]
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Output samples that lie inside the image (the others are 0).
    #[must_use]
    pub fn inside(&self) -> usize {
        self.inside
    }

    /// Checks a frame's size against the table's.
    ///
    /// # Errors
    /// [`FanError::FrameSize`].
    pub fn check_size(&self, width: usize, height: usize) -> Result<(), FanError> {
        if (width, height) == (self.width, self.height) {
            Ok(())
        } else {
            Err(FanError::FrameSize {
                width: self.width,
                height: self.height,
                found_w: width,
                found_h: height,
            })
        }
    }

    /// Resamples one fan image (`width * height` pixels, row-major) into `out` (`lines *
    /// samples`, scan-line-major). Allocates nothing.
    ///
    /// # Errors
    /// [`FanError::BufferLength`] for an image or output of the wrong length.
    pub fn convert<P: FanPixel>(&self, image: &[P], out: &mut [P]) -> Result<(), FanError> {
        let n = self.width * self.height;
        if image.len() != n {
            return Err(FanError::BufferLength { expected: n, found: image.len() });
        }
        if out.len() != self.taps.len() {
            return Err(FanError::BufferLength { expected: self.taps.len(), found: out.len() });
        }
        let w = self.width;
        for (o, t) in out.iter_mut().zip(&self.taps) {
            let i = t.index as usize;
            // The table keeps `i + w + 1 < n` (built for this size), so both pairs are always
            // there; `get` keeps that a property of the table rather than a panic.
            let top = image.get(i..).and_then(<[P]>::first_chunk::<2>);
            let bottom = image.get(i + w..).and_then(<[P]>::first_chunk::<2>);
            *o = match (top, bottom) {
                (Some(&[a, b]), Some(&[c, d])) => P::blend([a, b, c, d], t.w),
                _ => P::default(),
            };
        }
        Ok(())
    }
}

/// What [`detect`] found: the geometry and what it could not see.
#[derive(Clone, Debug, PartialEq)]
pub struct Detected {
    /// The proposed geometry.
    pub geometry: FanGeometry,
    /// Image size.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Rows used for the left and right edge lines.
    pub edge_rows: [usize; 2],
    /// RMS distance of the edge points from their fitted lines, pixels.
    pub edge_rms_px: [f64; 2],
    /// True when the outer arc reaches the image border on most rays (`radius_stop_mm` is
    /// then where the image cuts the fan, not the scanner's last sample).
    pub outer_cut: bool,
}

/// Why a fan could not be detected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// Too few rows with non-zero pixels for two edge lines.
    #[error("too few image rows with a fan edge ({0}; at least 10 needed): is the fan's outside zero?")]
    TooFewRows(usize),
    /// The two side edges do not meet above the image's bottom.
    #[error(
        "the fan's side edges do not meet in an apex (parallel or diverging upwards): not a curvilinear fan"
    )]
    NoApex,
    /// The detected geometry fails its own checks.
    #[error("the detected geometry is not usable: {0}")]
    Geometry(#[from] FanError),
    /// No ray found the fan's inner and outer arcs.
    #[error("no scan line from the apex crosses the non-zero region")]
    NoArcs,
}

/// Least-squares line `col = a + b row` through `points` (row, col).
fn fit_line(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (my, mx) = points.iter().fold((0.0, 0.0), |(sy, sx), &(y, x)| (sy + y / n, sx + x / n));
    let (syy, syx) =
        points.iter().fold((0.0, 0.0), |(a, b), &(y, x)| (a + (y - my) * (y - my), b + (y - my) * (x - mx)));
    if syy <= 0.0 {
        return None;
    }
    let b = syx / syy;
    Some((mx - b * my, b))
}

/// Fits a side edge as the outer envelope of its points: `inward` is `+1` for the left edge
/// (a missed edge pixel moves a row's first non-zero pixel towards larger columns) and `-1`
/// for the right one. Zero outside the fan means a row's edge point can only lie on the edge
/// (within its half-pixel quantisation) or inside it, where the edge pixels are dark (low
/// gain, an unlit line) or where an arc takes over the row; never outside. So: a line through
/// the top 55 % of the rows first, then, with a tolerance shrinking from 4 to 1 px, the line
/// through every point that is not more than the tolerance inside it (all points outside it
/// are kept: they pull the line out to the true edge). Returns `(a, b, rows, rms)`.
fn fit_edge(points: &[(f64, f64)], inward: f64) -> Option<(f64, f64, usize, f64)> {
    let top = points.len().saturating_mul(55) / 100;
    let (mut a, mut b) = fit_line(points.get(..top.max(2))?)?;
    let mut used: Vec<(f64, f64)> = Vec::new();
    for tol in [4.0, 3.0, 2.0, 1.5, 1.0, 1.0, 1.0, 1.0] {
        used = points.iter().copied().filter(|&(y, x)| inward * (x - (a + b * y)) <= tol).collect();
        (a, b) = fit_line(&used)?;
    }
    let rms = (used.iter().map(|&(y, x)| (x - (a + b * y)).powi(2)).sum::<f64>() / used.len() as f64).sqrt();
    Some((a, b, used.len(), rms))
}

fn median(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => v.get(n / 2).copied(),
        _ => Some((v.get(n / 2 - 1)? + v.get(n / 2)?) / 2.0),
    }
}

/// ORs the non-zero pixels of one fan image into `mask` (`mask[row * width + col]`), for
/// [`detect`] over a sequence: the union of several frames shows the whole fan when each
/// frame lights only part of it (partial contact) or leaves dim pixels at zero (low gain).
///
/// # Errors
/// [`FanError::BufferLength`] when the image and the mask differ in length.
pub fn accumulate_mask<P: FanPixel + PartialEq>(mask: &mut [bool], image: &[P]) -> Result<(), FanError> {
    if image.len() != mask.len() {
        return Err(FanError::BufferLength { expected: mask.len(), found: image.len() });
    }
    for (m, p) in mask.iter_mut().zip(image) {
        *m |= *p != P::default();
    }
    Ok(())
}

/// Proposes the geometry of a fan image from its mask (`mask[row * width + col]`: the pixel
/// is not zero). `spacing_mm` is not visible in an image; without it the radii come out in
/// pixels (spacing 1).
///
/// Method: per row, the first and last non-zero pixel, moved out by half a pixel to the
/// boundary between zero and non-zero, are points of the left and right side edges (rows cut
/// by the image's sides are left out); a line through each (`fit_edge`) gives the angles
/// (their directions) and the apex (their intersection). Along 64 rays from the apex across
/// the middle 80 % of the fan, the first and last non-zero pixel give the inner and outer
/// radius (medians over the rays, moved out by half a pixel).
///
/// Assumes zero outside the fan (no annotations) and a fan whose apex lies above its inner
/// arc.
///
/// # Errors
/// See [`DetectError`].
pub fn detect(
    mask: &[bool],
    width: usize,
    height: usize,
    spacing_mm: Option<[f64; 2]>,
) -> Result<Detected, DetectError> {
    if !(2..=MAX_FAN_SIDE).contains(&width)
        || !(2..=MAX_FAN_SIDE).contains(&height)
        || mask.len() != width * height
    {
        return Err(FanError::ImageSize { width, height }.into());
    }
    let [sx, sy] = spacing_mm.unwrap_or([1.0, 1.0]);
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (row, px) in mask.chunks_exact(width).enumerate() {
        let (Some(l), Some(r)) = (px.iter().position(|&v| v), px.iter().rposition(|&v| v)) else { continue };
        if l > 0 {
            left.push((row as f64, l as f64 - 0.5));
        }
        if r < width - 1 {
            right.push((row as f64, r as f64 + 0.5));
        }
    }
    let rows = left.len().min(right.len());
    if rows < 10 {
        return Err(DetectError::TooFewRows(rows));
    }
    let ((al, bl, nl, el), (ar, br, nr, er)) = (
        fit_edge(&left, 1.0).ok_or(DetectError::NoApex)?,
        fit_edge(&right, -1.0).ok_or(DetectError::NoApex)?,
    );
    // The edges diverge downwards: the left one leans towards smaller columns (b_l < b_r).
    if bl >= br - 1e-6 {
        return Err(DetectError::NoApex);
    }
    let apex_y = (ar - al) / (bl - br);
    let apex = [al + bl * apex_y, apex_y];
    let theta_start = (bl * sx).atan2(sy);
    let theta_stop = (br * sx).atan2(sy);
    // Radii along rays from the apex, in steps of a quarter pixel.
    let probe = FanGeometry {
        apex,
        spacing_mm: [sx, sy],
        radius_start_mm: 0.0,
        radius_stop_mm: 1.0,
        theta_start_deg: theta_start.to_degrees(),
        theta_stop_deg: theta_stop.to_degrees(),
    };
    let step = 0.25 * sx.min(sy);
    let reach = ((width as f64 * sx).hypot(height as f64 * sy) + (apex_y.abs() * sy)) * 2.0;
    let (mut inner, mut outer) = (Vec::new(), Vec::new());
    let mut cut = 0;
    const RAYS: usize = 64;
    for k in 0..RAYS {
        let theta = theta_start + (theta_stop - theta_start) * (0.1 + 0.8 * k as f64 / (RAYS - 1) as f64);
        let (mut first, mut last, mut left_image) = (None, None, false);
        let mut r = 0.0;
        while r < reach {
            let [x, y] = probe.pixel_at(r, theta);
            let (c, rr) = (x.round(), y.round());
            if c >= 0.0 && rr >= 0.0 && (c as usize) < width && (rr as usize) < height {
                if mask.get(rr as usize * width + c as usize).copied().unwrap_or(false) {
                    first.get_or_insert(r);
                    last = Some(r);
                }
            } else if first.is_some() {
                // Still non-zero where the ray leaves the image: the image cuts the fan.
                left_image = last.is_some_and(|l| r - l <= 2.0 * step);
                break;
            }
            r += step;
        }
        if let (Some(f), Some(l)) = (first, last) {
            inner.push(f);
            outer.push(l);
            cut += usize::from(left_image);
        }
    }
    let half = 0.5 * sx.min(sy);
    let (Some(rs), Some(re)) = (median(&mut inner), median(&mut outer)) else {
        return Err(DetectError::NoArcs);
    };
    let geometry = FanGeometry {
        apex,
        spacing_mm: [sx, sy],
        radius_start_mm: (rs - half).max(0.0),
        radius_stop_mm: re + half,
        theta_start_deg: theta_start.to_degrees(),
        theta_stop_deg: theta_stop.to_degrees(),
    };
    geometry.validate_for(width, height)?;
    Ok(Detected {
        geometry,
        width,
        height,
        edge_rows: [nl, nr],
        edge_rms_px: [el, er],
        outer_cut: 2 * cut > inner.len(),
    })
}

impl Detected {
    /// The `[image.fan]` section of a run configuration, commented, with the `--fan` argument.
    #[must_use]
    pub fn to_toml(&self, file: &str, spacing_given: bool) -> String {
        let g = &self.geometry;
        let r3 = |v: f64| (v * 1000.0).round() / 1000.0;
        let shown = FanGeometry {
            apex: g.apex.map(r3),
            spacing_mm: g.spacing_mm,
            radius_start_mm: r3(g.radius_start_mm),
            radius_stop_mm: r3(g.radius_stop_mm),
            theta_start_deg: r3(g.theta_start_deg),
            theta_stop_deg: r3(g.theta_stop_deg),
        };
        let mut s = format!(
            "# fan geometry proposed from {file} ({}x{} px, mask: non-zero pixels)\n\
             # side edges: {} and {} rows, RMS {:.2} and {:.2} px from their lines\n",
            self.width,
            self.height,
            self.edge_rows[0],
            self.edge_rows[1],
            self.edge_rms_px[0],
            self.edge_rms_px[1]
        );
        if !spacing_given {
            s.push_str(
                "# spacing unknown (give --spacing MM): 1 mm per pixel assumed, so the radii are in pixels\n",
            );
        }
        if self.outer_cut {
            s.push_str("# the image cuts the outer arc: radius_stop_mm is where the fan leaves the image\n");
        }
        s.push_str(&format!(
            "# span {:.3} deg: set probe.span = {:.6} (rad) to match\n\
             # contactus frame --fan {shown}\n\
             [image.fan]\n\
             apex = [{}, {}]\n\
             spacing_mm = [{}, {}]\n\
             radius_start_mm = {}\n\
             radius_stop_mm = {}\n\
             theta_start_deg = {}\n\
             theta_stop_deg = {}\n\
             width = {}\n\
             height = {}\n",
            shown.theta_stop_deg - shown.theta_start_deg,
            shown.span(),
            shown.apex[0],
            shown.apex[1],
            shown.spacing_mm[0],
            shown.spacing_mm[1],
            shown.radius_start_mm,
            shown.radius_stop_mm,
            shown.theta_start_deg,
            shown.theta_stop_deg,
            self.width,
            self.height,
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 640 x 480 fan of 48 deg, 0.3 mm per pixel, radii 50 to 150 mm (the paper's 50 mm
    /// probe face, 100 mm deep), apex 150 px above the image.
    pub(crate) fn geometry() -> FanGeometry {
        FanGeometry {
            apex: [319.5, -150.0],
            spacing_mm: [0.3, 0.3],
            radius_start_mm: 50.0,
            radius_stop_mm: 150.0,
            theta_start_deg: -24.0,
            theta_stop_deg: 24.0,
        }
    }

    #[test]
    fn bad_geometry_is_refused_with_the_value_named() {
        let g = geometry();
        let with = |f: &dyn Fn(&mut FanGeometry)| {
            let mut b = g;
            f(&mut b);
            b
        };
        let cases: [(FanGeometry, &str); 7] = [
            (with(&|b| b.radius_stop_mm = 50.0), "need 0 <= start < stop"),
            (with(&|b| b.radius_start_mm = -1.0), "need 0 <= start < stop"),
            (with(&|b| (b.theta_start_deg, b.theta_stop_deg) = (24.0, -24.0)), "need -90 <= start < stop"),
            (with(&|b| b.theta_stop_deg = 95.0), "need -90 <= start < stop"),
            (with(&|b| b.spacing_mm = [0.0, 0.3]), "must be positive"),
            (with(&|b| b.apex[1] = f64::NAN), "apex must be finite"),
            (with(&|b| b.apex = [700.0, -150.0]), "is off the 640x480 image"),
        ];
        for (bad, says) in cases {
            let e = FanTable::new(&bad, 640, 480, 128, 512).unwrap_err();
            assert!(e.to_string().contains(says), "{bad:?}: {e}");
        }
        let below = with(&|b| b.apex = [319.5, 500.0]);
        assert!(matches!(FanTable::new(&below, 640, 480, 128, 512), Err(FanError::ApexOffImage { .. })));
        // Spacing in metres instead of mm: the fan is 1000 times too large for the image.
        let metres = with(&|b| b.spacing_mm = [0.0003, 0.0003]);
        let e = FanTable::new(&metres, 640, 480, 128, 512).unwrap_err();
        assert!(matches!(e, FanError::MostlyOutside { .. }), "{e}");
        assert!(matches!(FanTable::new(&g, 640, 480, 1, 512), Err(FanError::Lines(1))));
        assert!(matches!(FanTable::new(&g, 640, 480, 300, 512), Err(FanError::Lines(300))));
        assert!(matches!(FanTable::new(&g, 640, 480, 128, 1), Err(FanError::Samples(1))));
        assert!(matches!(FanTable::new(&g, 1, 480, 128, 512), Err(FanError::ImageSize { .. })));
        assert!(FanTable::new(&g, 640, 480, 128, 512).is_ok());
    }

    #[test]
    fn the_fan_argument_parses_round_trips_and_names_what_is_wrong() {
        let g: FanGeometry = "319.5,-150,0.3,50,150,-24,24".parse().unwrap();
        assert_eq!(g, geometry());
        assert_eq!(g.to_string().parse::<FanGeometry>().unwrap(), g);
        let aniso: FanGeometry = "319.5,-150,0.2:0.3,50,150,-24,24".parse().unwrap();
        assert_eq!(aniso.spacing_mm, [0.2, 0.3]);
        assert_eq!(aniso.to_string().parse::<FanGeometry>().unwrap(), aniso);
        assert!("1,2,3".parse::<FanGeometry>().unwrap_err().contains("expected 7"));
        assert!("319.5,x,0.3,50,150,-24,24".parse::<FanGeometry>().unwrap_err().contains("apex_y `x`"));
        assert!("319.5,-150,0.3,150,50,-24,24".parse::<FanGeometry>().unwrap_err().contains("radius"));
    }

    #[test]
    fn plus_keys_map_to_the_apex_through_the_face_and_the_half_pixel() {
        // PLUS's default centre: half the width, RadiusStartMm / sy (the apex at row 0).
        let g = FanGeometry::from_plus([320.0, 120.0], [0.25, 0.25], [30.0, 125.0], [-24.0, 24.0]);
        assert_eq!(g.apex, [319.5, 0.0]);
        assert!((g.span() - 48f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn a_sample_on_a_pixel_centre_takes_that_pixel_and_samples_outside_the_image_are_zero() {
        // Apex at pixel (10, 0), 1 mm per pixel; line 1 of 3 is straight down (theta 0), so
        // its sample m (radius 2 + m) lies exactly on pixel (10, 2 + m).
        let g = FanGeometry {
            apex: [10.0, 0.0],
            spacing_mm: [1.0, 1.0],
            radius_start_mm: 2.0,
            radius_stop_mm: 30.0,
            theta_start_deg: -20.0,
            theta_stop_deg: 20.0,
        };
        let (w, h) = (21, 20);
        let t = FanTable::new(&g, w, h, 3, 29).unwrap();
        let img: Vec<u16> = (0..w * h).map(|i| i as u16).collect();
        let mut out = vec![0u16; 3 * 29];
        t.convert(&img, &mut out).unwrap();
        for m in 0..18 {
            assert_eq!(out[29 + m], ((2 + m) * w + 10) as u16, "sample {m}");
        }
        // Radius 20 and beyond is below the image's last row (19): zero.
        assert!(out[29 + 18..58].iter().all(|&v| v == 0), "{:?}", &out[29 + 18..58]);
        // Between two pixels, the mean (f32, exact).
        let imgf: Vec<f32> = img.iter().map(|&v| f32::from(v)).collect();
        let mut outf = vec![0f32; 3 * 29];
        t.convert(&imgf, &mut outf).unwrap();
        assert_eq!(outf[29 + 5], f32::from(out[29 + 5]));
    }

    #[test]
    fn at_the_fans_edge_the_sample_comes_from_the_pixels_inside() {
        // A uniform fan (100 inside, 0 outside, as a scanner draws it): every output sample is
        // 100, also on the first and last scan line, where half the neighbours are outside.
        let g = geometry();
        let img: Vec<u8> = (0..640 * 480)
            .map(|i| if g.contains((i % 640) as f64, (i / 640) as f64) { 100 } else { 0 })
            .collect();
        let t = FanTable::new(&g, 640, 480, 128, 512).unwrap();
        let mut out = vec![0u8; 128 * 512];
        t.convert(&img, &mut out).unwrap();
        assert_eq!(t.inside(), 128 * 512);
        assert!(out.iter().all(|&v| v == 100), "{:?}", out.iter().filter(|&&v| v != 100).count());
    }

    #[test]
    fn frames_and_buffers_of_the_wrong_size_are_errors_not_panics() {
        let t = FanTable::new(&geometry(), 640, 480, 128, 512).unwrap();
        let mut out = vec![0u8; 128 * 512];
        assert!(matches!(t.convert(&vec![0u8; 640 * 479], &mut out), Err(FanError::BufferLength { .. })));
        assert!(matches!(
            t.convert(&vec![0u8; 640 * 480], &mut out[1..]),
            Err(FanError::BufferLength { .. })
        ));
        let e = t.check_size(800, 600).unwrap_err();
        assert_eq!(e.to_string(), "fan frame of 800x600 pixels, but the fan geometry is set up for 640x480");
        assert!(t.check_size(640, 480).is_ok());
    }

    #[test]
    fn quantised_weights_always_sum_to_one() {
        for i in 0..=64 {
            for k in 0..=64 {
                for inside in [
                    [true; 4],
                    [false, true, true, true],
                    [true, false, false, false],
                    [false, false, true, true],
                ] {
                    let Some(w) = weights(f64::from(i) / 64.0, f64::from(k) / 64.0, inside) else {
                        panic!("{i} {k} {inside:?}: some neighbour is inside");
                    };
                    assert_eq!(w.iter().map(|&v| u32::from(v)).sum::<u32>(), ONE, "{i} {k} {inside:?}");
                    assert!(w.iter().zip(&inside).all(|(&w, &i)| i || w == 0), "{i} {k} {inside:?}: {w:?}");
                }
            }
        }
        // A full white image stays white (no rounding loss at 255).
        let t = FanTable::new(&geometry(), 640, 480, 128, 512).unwrap();
        let mut out = vec![0u8; 128 * 512];
        t.convert(&vec![255u8; 640 * 480], &mut out).unwrap();
        assert_eq!(out.iter().filter(|&&v| v == 255).count(), t.inside());
        assert!(out.iter().all(|&v| v == 255 || v == 0));
    }
}
