//! Scan-converted (fan) input: the geometry of a curvilinear scanner's fan image and its
//! resampling back to the scan-line frame the core reads (method.md §2: `M` axial samples by
//! `N` scan lines, column `j` at `theta_j` linear in `j` over `Psi_p`), as a table of source
//! pixels and bilinear weights computed once from the geometry and applied per frame.
//!
//! Scanners streamed through PLUS (Clarius, Telemed, BK, Interson) or 3D Slicer send the
//! scan-converted image, not the scan lines: a sector of an annulus, zero outside.
//! [`FanTable`] undoes the conversion. Its taps live in storage the caller provides (`S:
//! AsRef<[Tap]>`: a `Vec<Tap>` on a host, a `static` array or a `[Tap; N]` on a board, one
//! [`Tap`] per output sample, [`Tap::BYTES`] each), so building and applying it allocate
//! nothing; [`FanTable::convert`] is the per-frame work.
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
//! at `theta_stop`. The output is [`crate::Layout::ScanLineMajor`]: `out[j * M + m]`.
//!
//! A sample whose bilinear neighbourhood is not inside the image (the fan cut by the image's
//! border) is 0. Neighbours outside the fan (zero in a scanner's image) carry no weight: at the
//! fan's edges a sample comes from the pixels inside, renormalised.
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
//!
//! ## Arithmetic
//!
//! The table is built in f64 with `libm`'s functions (the same bits on every target); the
//! weights are 14-bit fixed point summing to exactly `2^14`, so integer pixels are blended in
//! u32 arithmetic and the output does not depend on the target's floating-point unit.

use core::fmt;

use serde::{Deserialize, Serialize};

use crate::frame::MAX_COLUMNS;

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

/// Why a fan geometry, a table or a fan frame is refused. `Copy`; the payloads are the
/// offending values, so the message names them.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FanError {
    /// A value is NaN or infinite (the field's name).
    NonFinite(&'static str),
    /// A spacing is not positive.
    Spacing([f64; 2]),
    /// `radius_stop <= radius_start` or a negative start.
    Radii {
        /// Start, mm.
        start: f64,
        /// Stop, mm.
        stop: f64,
    },
    /// `theta_stop <= theta_start`, or an angle beyond +-90 deg.
    Angles {
        /// Start, degrees.
        start: f64,
        /// Stop, degrees.
        stop: f64,
    },
    /// Output lines outside `2..=MAX_COLUMNS`.
    Lines(usize),
    /// Output samples outside `2..=MAX_SAMPLES`.
    Samples(usize),
    /// An image size of 1 or 0, or beyond [`MAX_FAN_SIDE`].
    ImageSize {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
    /// The apex is not above the image between its first and last column.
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
    MostlyOutside {
        /// Inside share, percent.
        percent: f64,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A frame whose size is not the one the table was built for.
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
    BufferLength {
        /// Pixels needed.
        expected: usize,
        /// Pixels given.
        found: usize,
    },
    /// The tap storage given to [`FanTable::build`] holds fewer taps than `lines * samples`.
    TableCapacity {
        /// Taps needed.
        needed: usize,
        /// Taps the storage holds.
        capacity: usize,
    },
}

impl fmt::Display for FanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite(name) => write!(f, "{name} must be finite"),
            Self::Spacing(s) => write!(f, "spacing {s:?} mm/pixel: both must be positive"),
            Self::Radii { start, stop } => {
                write!(f, "radius start {start} mm, stop {stop} mm: need 0 <= start < stop")
            }
            Self::Angles { start, stop } => write!(
                f,
                "theta start {start} deg, stop {stop} deg: need -90 <= start < stop <= 90 (column 0 is the start; a mirrored image is image.direction = -1)"
            ),
            Self::Lines(n) => write!(f, "{n} scan lines: need 2 ..= {MAX_COLUMNS}"),
            Self::Samples(n) => write!(f, "{n} samples per line: need 2 ..= {MAX_SAMPLES}"),
            Self::ImageSize { width, height } => {
                write!(f, "fan image of {width}x{height} pixels: need 2 ..= {MAX_FAN_SIDE} on each side")
            }
            Self::ApexOffImage { x, y, width, height } => write!(
                f,
                "apex ({x}, {y}) px is off the {width}x{height} image: its column must be within 0 ..= {} and its row at most {}",
                width.saturating_sub(1),
                height.saturating_sub(1)
            ),
            Self::MostlyOutside { percent, width, height } => write!(
                f,
                "only {percent:.0} % of the fan's samples lie inside the {width}x{height} image (at least 50 % needed): check the spacing (mm per pixel) and the radii"
            ),
            Self::FrameSize { width, height, found_w, found_h } => write!(
                f,
                "fan frame of {found_w}x{found_h} pixels, but the fan geometry is set up for {width}x{height}"
            ),
            Self::BufferLength { expected, found } => {
                write!(f, "buffer of {found} pixels where {expected} are needed")
            }
            Self::TableCapacity { needed, capacity } => {
                write!(f, "fan table storage of {capacity} taps where {needed} are needed")
            }
        }
    }
}

impl core::error::Error for FanError {}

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
        let [r0, r1] = radius_mm;
        let [t0, t1] = theta_deg;
        Self {
            apex: [cx - 0.5, cy - r0 / spacing_mm[1]],
            spacing_mm,
            radius_start_mm: r0,
            radius_stop_mm: r1,
            theta_start_deg: t0,
            theta_stop_deg: t1,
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
        let [ax, ay] = self.apex;
        let [sx, sy] = self.spacing_mm;
        let named = [
            ("apex", ax),
            ("apex", ay),
            ("spacing_mm", sx),
            ("spacing_mm", sy),
            ("radius_start_mm", self.radius_start_mm),
            ("radius_stop_mm", self.radius_stop_mm),
            ("theta_start_deg", self.theta_start_deg),
            ("theta_stop_deg", self.theta_stop_deg),
        ];
        if let Some((name, _)) = named.iter().find(|(_, v)| !v.is_finite()) {
            return Err(FanError::NonFinite(name));
        }
        if !(sx > 0.0 && sy > 0.0) {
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

    /// [`FanGeometry::validate`], then against a `width x height` image: both sides within
    /// `2 ..= MAX_FAN_SIDE`, the apex's column within the image and its row not below the
    /// last row.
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
        let (r, theta) = (libm::hypot(x, z), libm::atan2(x, z).to_degrees());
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
            self.apex[0] + r * libm::sin(theta) / self.spacing_mm[0],
            self.apex[1] + r * libm::cos(theta) / self.spacing_mm[1],
        ]
    }
}

impl fmt::Display for FanGeometry {
    /// The command line's form: `apex_x,apex_y,spacing,r_start,r_stop,theta_start,theta_stop`
    /// (one spacing when the pixels are square, else `sx:sy` in its place).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [sx, sy] = self.spacing_mm;
        write!(f, "{},{},", self.apex[0], self.apex[1])?;
        if sx == sy {
            write!(f, "{sx}")?;
        } else {
            write!(f, "{sx}:{sy}")?;
        }
        write!(
            f,
            ",{},{},{},{}",
            self.radius_start_mm, self.radius_stop_mm, self.theta_start_deg, self.theta_stop_deg
        )
    }
}

/// Checks an output size: `2 ..= MAX_COLUMNS` scan lines, `2 ..= MAX_SAMPLES` samples.
///
/// # Errors
/// [`FanError::Lines`], [`FanError::Samples`].
pub fn check_output(lines: usize, samples: usize) -> Result<(), FanError> {
    if !(2..=MAX_COLUMNS).contains(&lines) {
        return Err(FanError::Lines(lines));
    }
    if !(2..=MAX_SAMPLES).contains(&samples) {
        return Err(FanError::Samples(samples));
    }
    Ok(())
}

/// One output sample of a [`FanTable`]: the first of its four source pixels (row-major index
/// of the upper left one) and the bilinear weights of `[upper left, upper right, lower left,
/// lower right]` in units of `1 / 2^14`, summing to `2^14` (all zero for a sample outside the
/// image). Storage for a table is `[Tap::EMPTY; N]` or `vec![Tap::EMPTY; N]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tap {
    index: u32,
    w: [u16; 4],
}

impl Tap {
    /// A sample outside the image (output 0); the initial value of tap storage.
    pub const EMPTY: Self = Self { index: 0, w: [0; 4] };
    /// Size of one tap, bytes (a 128 x 512 table holds 768 KiB).
    pub const BYTES: usize = core::mem::size_of::<Self>();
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

// The weights of every tap sum to `2^14` or are all zero (`quantise`, `weights`, `Tap::EMPTY`;
// the fields are private), so `blend_int` never exceeds the pixel's largest value and the
// narrowing casts below are exact.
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
        let [a, b, c, d] = p;
        let [wa, wb, wc, wd] = w.map(f32::from);
        let s = wa * a + wb * b + wc * c + wd * d;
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
        let dist = |k: usize| near.get(k).copied().unwrap_or(f64::INFINITY);
        let k = (0..4)
            .filter(|&k| inside.get(k).copied().unwrap_or(false))
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))?;
        let mut w = [0u16; 4];
        *w.get_mut(k)? = ONE as u16;
        return Some(w);
    }
    Some(quantise(exact.map(|e| e / total)))
}

/// Weights summing to 1 as 14-bit fixed point summing to exactly `2^14`.
fn quantise(exact: [f64; 4]) -> [u16; 4] {
    // In 0 ..= 2^14 after the clamp, so the conversion is exact.
    let mut w = exact.map(|e| libm::round(e * f64::from(ONE)).clamp(0.0, f64::from(ONE)) as u32);
    // Rounding may miss the sum by a unit or two: the largest weight takes the difference
    // (the last of equal ones, as `max_by_key` picks).
    let sum: u32 = w.iter().sum();
    let largest = (0..4).max_by_key(|&k| w.get(k).copied().unwrap_or(0)).unwrap_or(0);
    if let Some(l) = w.get_mut(largest) {
        *l = (*l + ONE).saturating_sub(sum);
    }
    w.map(|v| u16::try_from(v).unwrap_or(u16::MAX))
}

/// The resampling table of one geometry and image size: fan image (`width x height`,
/// row-major) -> scan-line frame (`lines` of `samples`, [`crate::Layout::ScanLineMajor`],
/// `out[j * samples + m]`). `S` is the tap storage (module docs); its first `lines *
/// samples` taps are the table.
#[derive(Clone, Debug, PartialEq)]
pub struct FanTable<S> {
    geometry: FanGeometry,
    width: usize,
    height: usize,
    lines: usize,
    samples: usize,
    taps: S,
    inside: usize,
}

/// Taps a table of `lines x samples` needs (`None` on overflow).
#[must_use]
pub fn taps_needed(lines: usize, samples: usize) -> Option<usize> {
    lines.checked_mul(samples)
}

impl<S: AsRef<[Tap]> + AsMut<[Tap]>> FanTable<S> {
    /// Builds the table for `width x height` fan images and `lines x samples` output into
    /// `storage` (at least `lines * samples` taps; the rest is unused). Allocates nothing.
    ///
    /// # Errors
    /// [`FanGeometry::validate_for`]'s errors, [`FanError::Lines`], [`FanError::Samples`],
    /// [`FanError::TableCapacity`], and [`FanError::MostlyOutside`] when less than half of the
    /// samples fall inside the image (a spacing in the wrong unit, radii beyond the displayed
    /// depth).
    pub fn build(
        geometry: &FanGeometry,
        width: usize,
        height: usize,
        lines: usize,
        samples: usize,
        mut storage: S,
    ) -> Result<Self, FanError> {
        geometry.validate_for(width, height)?;
        check_output(lines, samples)?;
        let total = lines * samples;
        let capacity = storage.as_ref().len();
        let taps =
            storage.as_mut().get_mut(..total).ok_or(FanError::TableCapacity { needed: total, capacity })?;
        let g = geometry;
        let (t0, t1) = (g.theta_start_deg.to_radians(), g.theta_stop_deg.to_radians());
        let (r0, r1) = (g.radius_start_mm, g.radius_stop_mm);
        let (w_max, h_max) = ((width - 1) as f64, (height - 1) as f64);
        let mut inside = 0;
        for (j, line) in taps.chunks_exact_mut(samples).enumerate() {
            let theta = t0 + (t1 - t0) * j as f64 / (lines - 1) as f64;
            for (m, tap) in line.iter_mut().enumerate() {
                let r = r0 + (r1 - r0) * m as f64 / (samples - 1) as f64;
                *tap = Tap::EMPTY;
                let [x, y] = g.pixel_at(r, theta);
                if !((0.0..=w_max).contains(&x) && (0.0..=h_max).contains(&y)) {
                    continue;
                }
                // Upper-left neighbour, moved in by one on the last column or row so that all
                // four neighbours exist (the fraction is then 1). `x`, `y` are in range, so
                // the conversions are exact.
                let (c0, row0) =
                    ((libm::floor(x) as usize).min(width - 2), (libm::floor(y) as usize).min(height - 2));
                // Neighbours outside the fan (zero in a scanner's image) do not count: at the
                // fan's edges the sample comes from the pixels inside.
                let in_fan = [(c0, row0), (c0 + 1, row0), (c0, row0 + 1), (c0 + 1, row0 + 1)]
                    .map(|(c, r)| g.contains(c as f64, r as f64));
                // Below MAX_FAN_SIDE^2 = 2^26: fits a u32.
                let index = u32::try_from(row0 * width + c0).unwrap_or(0);
                if let Some(w) = weights(x - c0 as f64, y - row0 as f64, in_fan) {
                    *tap = Tap { index, w };
                    inside += 1;
                }
            }
        }
        if 2 * inside < total {
            return Err(FanError::MostlyOutside {
                percent: 100.0 * inside as f64 / total as f64,
                width,
                height,
            });
        }
        Ok(Self { geometry: *geometry, width, height, lines, samples, taps: storage, inside })
    }
}

impl<S> FanTable<S> {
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

    /// The tap storage, handed back.
    #[must_use]
    pub fn into_storage(self) -> S {
        self.taps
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
}

impl<S: AsRef<[Tap]>> FanTable<S> {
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
        let total = self.lines * self.samples;
        let taps = self.taps.as_ref().get(..total).unwrap_or_default();
        if out.len() != total || taps.len() != total {
            return Err(FanError::BufferLength { expected: total, found: out.len() });
        }
        // One window of `width + 2` pixels from the upper left neighbour holds all four: its
        // first two and its last two. The table keeps `index + width + 2 <= n` (built for this
        // size), so the window is always there; `get` keeps that a property of the table
        // rather than a panic. Index and span are below 2^32 (the image below MAX_FAN_SIDE^2),
        // so on a 64-bit target the sum cannot saturate and the range test is one comparison.
        let span = u32::try_from(self.width).unwrap_or(u32::MAX) as usize + 2;
        let sample = |t: &Tap| -> P {
            let start = t.index as usize;
            let window = image.get(start..start.saturating_add(span));
            match window.and_then(|s| Some((s.first_chunk::<2>()?, s.last_chunk::<2>()?))) {
                Some((&[a, b], &[c, d])) => P::blend([a, b, c, d], t.w),
                None => P::default(),
            }
        };
        // Four independent samples per iteration: the loop's own work and the window test's
        // loop-invariant part are shared by four taps (docs/performance.md, "Fan resampler").
        let mut out4 = out.chunks_exact_mut(4);
        let mut taps4 = taps.chunks_exact(4);
        for (o, t) in (&mut out4).zip(&mut taps4) {
            if let (Some(o), Some(t)) = (o.first_chunk_mut::<4>(), t.first_chunk::<4>()) {
                let [t0, t1, t2, t3] = t;
                *o = [sample(t0), sample(t1), sample(t2), sample(t3)];
            }
        }
        for (o, t) in out4.into_remainder().iter_mut().zip(taps4.remainder()) {
            *o = sample(t);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
