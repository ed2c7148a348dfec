//! Frame view and column profile: `I_c(j) = sum_m I[m, j]` (method.md §2, P1).
//!
//! A [`FrameView`] borrows a B-mode frame without copying. Rows are axial samples (depth,
//! `M` of them), columns are lateral scan lines (`N`, at most [`MAX_COLUMNS`]). Two storage
//! orders occur in practice and both are accepted:
//! - [`Layout::RowMajor`]: `M` rows of `N` pixels, `I[m, j] = data[m * N + j]`;
//! - [`Layout::ScanLineMajor`]: `N` scan lines of `M` samples, `I[m, j] = data[j * M + m]`.
//!
//! Integer pixels are summed exactly in integer accumulators (narrow blocks flushed into u64,
//! so any `M` is exact); f32 pixels are summed in f64 and a NaN or infinite pixel is an error.

use crate::error::{Error, Result};

/// Largest number of columns (scan lines) a frame may have.
pub const MAX_COLUMNS: usize = 256;

/// Storage order of a frame buffer; see the module documentation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Layout {
    /// `M` rows of `N` pixels (image rows are depth samples).
    #[default]
    RowMajor,
    /// `N` scan lines of `M` samples each.
    ScanLineMajor,
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
    impl Sealed for f32 {}
}

/// A pixel type the core can sum: `u8`, `u16` or `f32`.
pub trait Pixel: Copy + sealed::Sealed {
    /// Adds every column of the frame into `out[..cols]` (which the caller zeroes).
    #[doc(hidden)]
    fn column_sums(frame: &FrameView<'_, Self>, out: &mut [f64]) -> Result<()>;
    /// The pixel as f64 (exact for every pixel type).
    #[doc(hidden)]
    fn value(self) -> f64;
}

/// A borrowed B-mode frame of `rows x cols` pixels in a given [`Layout`].
#[derive(Clone, Copy, Debug)]
pub struct FrameView<'a, P> {
    data: &'a [P],
    rows: usize,
    cols: usize,
    layout: Layout,
}

impl<'a, P: Pixel> FrameView<'a, P> {
    /// Wraps `data` as a frame of `rows` axial samples by `cols` scan lines.
    ///
    /// # Errors
    /// [`Error::EmptyFrame`] if either size is zero, [`Error::TooManyColumns`] if
    /// `cols > MAX_COLUMNS`, [`Error::SizeMismatch`] if `data.len() != rows * cols`.
    pub fn new(data: &'a [P], rows: usize, cols: usize, layout: Layout) -> Result<Self> {
        if rows == 0 || cols == 0 {
            return Err(Error::EmptyFrame);
        }
        if cols > MAX_COLUMNS {
            return Err(Error::TooManyColumns);
        }
        if rows.checked_mul(cols) != Some(data.len()) {
            return Err(Error::SizeMismatch);
        }
        Ok(Self { data, rows, cols, layout })
    }

    /// Number of axial samples `M`.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of scan lines `N`.
    #[must_use]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Storage order.
    #[must_use]
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The borrowed pixels.
    #[must_use]
    pub fn data(&self) -> &'a [P] {
        self.data
    }

    /// Computes the column profile (P1).
    ///
    /// # Errors
    /// [`Error::NonFinitePixel`] for an f32 frame with a NaN or infinite pixel.
    pub fn profile(&self) -> Result<ColumnProfile> {
        let mut profile = ColumnProfile { sums: [0.0; MAX_COLUMNS], len: self.cols };
        let out = profile.sums.get_mut(..self.cols).ok_or(Error::TooManyColumns)?;
        P::column_sums(self, out)?;
        Ok(profile)
    }
}

/// Column sums `I_c(j)` of one frame, `len` = N entries (P1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnProfile {
    sums: [f64; MAX_COLUMNS],
    len: usize,
}

impl ColumnProfile {
    /// Builds a profile from given column sums (at most [`MAX_COLUMNS`]).
    ///
    /// # Errors
    /// [`Error::EmptyFrame`], [`Error::TooManyColumns`], or [`Error::NonFinite`] for a NaN or
    /// infinite sum.
    pub fn from_sums(sums: &[f64]) -> Result<Self> {
        if sums.is_empty() {
            return Err(Error::EmptyFrame);
        }
        let mut profile = ColumnProfile { sums: [0.0; MAX_COLUMNS], len: sums.len() };
        let out = profile.sums.get_mut(..sums.len()).ok_or(Error::TooManyColumns)?;
        out.copy_from_slice(sums);
        if !sums.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite);
        }
        Ok(profile)
    }

    /// The column sums, one per scan line.
    #[must_use]
    pub fn sums(&self) -> &[f64] {
        self.sums.get(..self.len).unwrap_or(&[])
    }

    /// Number of columns N.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for a profile of zero columns (never produced by a valid frame).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The peak `A_c = max_j I_c(j)` (P2).
    #[must_use]
    pub fn peak(&self) -> f64 {
        self.sums().iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v))
    }
}

/// Exact integer column sums shared by u8 and u16 pixels.
///
/// Pixels are added into narrow accumulators `A` (u16 for u8 pixels, u32 for u16 pixels) over
/// blocks of `block` rows, chosen so that `block * P::MAX <= A::MAX`; each block is flushed
/// into u64 totals, so any number of rows is exact. Row-major frames are processed in strips
/// of `STRIP` columns whose accumulators fit in vector registers (one pass down the block per
/// strip); scan-line-major frames sum each contiguous line in blocks.
fn integer_column_sums<P, A, const STRIP: usize>(frame: &FrameView<'_, P>, block: usize, out: &mut [f64])
where
    P: Copy + Into<A>,
    A: Copy + Default + core::ops::AddAssign + Into<u64>,
{
    let cols = frame.cols;
    match frame.layout {
        Layout::RowMajor => {
            let mut total = [0u64; MAX_COLUMNS];
            let full = cols / STRIP;
            for rows in frame.data.chunks(block.saturating_mul(cols)) {
                // Full strips: fixed-size accumulators and slices, kept in vector registers.
                for (k, tot) in total.chunks_exact_mut(STRIP).take(full).enumerate() {
                    let mut acc = [A::default(); STRIP];
                    for row in rows.chunks_exact(cols) {
                        let seg =
                            row.get(k * STRIP..(k + 1) * STRIP).and_then(|s| <&[P; STRIP]>::try_from(s).ok());
                        if let Some(seg) = seg {
                            for (a, &p) in acc.iter_mut().zip(seg.iter()) {
                                *a += p.into();
                            }
                        }
                    }
                    for (t, a) in tot.iter_mut().zip(acc.iter()) {
                        *t += (*a).into();
                    }
                }
                // The remaining columns (fewer than STRIP).
                if let Some(tot) = total.get_mut(full * STRIP..cols) {
                    let mut acc = [A::default(); STRIP];
                    for row in rows.chunks_exact(cols) {
                        for (a, &p) in acc.iter_mut().zip(row.get(full * STRIP..).unwrap_or(&[])) {
                            *a += p.into();
                        }
                    }
                    for (t, a) in tot.iter_mut().zip(acc.iter()) {
                        *t += (*a).into();
                    }
                }
            }
            for (o, &t) in out.iter_mut().zip(total.iter()) {
                *o = t as f64;
            }
        }
        Layout::ScanLineMajor => {
            for (o, line) in out.iter_mut().zip(frame.data.chunks_exact(frame.rows)) {
                let mut total = 0u64;
                for part in line.chunks(block) {
                    let mut acc = A::default();
                    for &p in part {
                        acc += p.into();
                    }
                    total += acc.into();
                }
                *o = total as f64;
            }
        }
    }
}

/// Columns per strip of [`u8_row_major_sums`]: four vectors of the widest integer vectors
/// the build targets (16 bytes with SSE2 or on a Cortex-M, 32 with AVX2, 64 with AVX-512BW),
/// so that the strip's two sets of accumulators fill the vector registers without spilling.
const PAIR_STRIP: usize = if cfg!(target_feature = "avx512bw") {
    256
} else if cfg!(target_feature = "avx2") {
    128
} else {
    64
};

/// Rows per block of u8 sums: `257 * 255 = 65535`, the largest sum of a u16 accumulator.
const U8_BLOCK: usize = 257;

/// Exact column sums of a row-major u8 frame, with no widening per pixel.
///
/// Two adjacent pixels are read as one little-endian word `w = lo + 256 hi`. Over a block of
/// at most [`U8_BLOCK`] rows, one u16 accumulator per pair sums `w` modulo `2^16` and another
/// sums `hi = w >> 8`, exactly. Then `sum lo = sum w - 256 sum hi (mod 2^16)`, which is exact
/// because `sum lo <= 65535`. Per pair and row that is one shift and two adds on 16-bit lanes,
/// which the compiler vectorises over a strip of [`PAIR_STRIP`] columns held in registers.
/// Columns beyond the last full strip are summed as in [`integer_column_sums`].
fn u8_row_major_sums(data: &[u8], cols: usize, out: &mut [f64]) {
    const WORDS: usize = PAIR_STRIP / 2;
    let mut total = [0u64; MAX_COLUMNS];
    let full = cols / PAIR_STRIP;
    for rows in data.chunks(U8_BLOCK.saturating_mul(cols)) {
        for (k, tot) in total.chunks_exact_mut(PAIR_STRIP).take(full).enumerate() {
            let mut w = [0u16; WORDS];
            let mut h = [0u16; WORDS];
            for row in rows.chunks_exact(cols) {
                // The strip's pixel pairs as a fixed-size array, so the loop below is unrolled
                // over registers.
                let seg = row
                    .get(k * PAIR_STRIP..(k + 1) * PAIR_STRIP)
                    .and_then(|s| <&[[u8; 2]; WORDS]>::try_from(s.as_chunks::<2>().0).ok());
                if let Some(pairs) = seg {
                    for ((w, h), &pair) in w.iter_mut().zip(h.iter_mut()).zip(pairs.iter()) {
                        let x = u16::from_le_bytes(pair);
                        *w = w.wrapping_add(x);
                        *h = h.wrapping_add(x >> 8);
                    }
                }
            }
            let (tot_pairs, _) = tot.as_chunks_mut::<2>();
            for ((t, &w), &h) in tot_pairs.iter_mut().zip(w.iter()).zip(h.iter()) {
                let [t_lo, t_hi] = t;
                *t_lo += u64::from(w.wrapping_sub(h << 8));
                *t_hi += u64::from(h);
            }
        }
        if let Some(tot) = total.get_mut(full * PAIR_STRIP..cols) {
            let mut acc = [0u16; PAIR_STRIP];
            for row in rows.chunks_exact(cols) {
                for (a, &p) in acc.iter_mut().zip(row.get(full * PAIR_STRIP..).unwrap_or(&[])) {
                    *a += u16::from(p);
                }
            }
            for (t, a) in tot.iter_mut().zip(acc.iter()) {
                *t += u64::from(*a);
            }
        }
    }
    for (o, &t) in out.iter_mut().zip(total.iter()) {
        *o = t as f64;
    }
}

impl Pixel for u8 {
    fn column_sums(frame: &FrameView<'_, Self>, out: &mut [f64]) -> Result<()> {
        match frame.layout {
            Layout::RowMajor => u8_row_major_sums(frame.data, frame.cols, out),
            // 257 * 255 = 65535: u16 accumulators over blocks of 257 rows.
            Layout::ScanLineMajor => integer_column_sums::<u8, u16, 64>(frame, U8_BLOCK, out),
        }
        Ok(())
    }

    fn value(self) -> f64 {
        f64::from(self)
    }
}

impl Pixel for u16 {
    fn column_sums(frame: &FrameView<'_, Self>, out: &mut [f64]) -> Result<()> {
        // 65537 * 65535 = u32::MAX: u32 accumulators over blocks of 65537 rows.
        integer_column_sums::<u16, u32, 32>(frame, 65537, out);
        Ok(())
    }

    fn value(self) -> f64 {
        f64::from(self)
    }
}

impl Pixel for f32 {
    fn column_sums(frame: &FrameView<'_, Self>, out: &mut [f64]) -> Result<()> {
        let cols = frame.cols;
        match frame.layout {
            Layout::RowMajor => {
                for row in frame.data.chunks_exact(cols) {
                    for (o, &p) in out.iter_mut().zip(row) {
                        *o += f64::from(p);
                    }
                }
            }
            Layout::ScanLineMajor => {
                for (o, line) in out.iter_mut().zip(frame.data.chunks_exact(frame.rows)) {
                    // Eight independent partial sums (a fixed order, so still deterministic)
                    // instead of one chain of dependent adds.
                    let mut part = [0.0f64; 8];
                    let chunks = line.chunks_exact(8);
                    let tail = chunks.remainder();
                    for c in chunks {
                        for (a, &p) in part.iter_mut().zip(c) {
                            *a += f64::from(p);
                        }
                    }
                    let head = part.iter().sum::<f64>();
                    *o = tail.iter().fold(head, |s, &p| s + f64::from(p));
                }
            }
        }
        // A NaN or infinity in any pixel propagates into its column's sum (inf - inf = NaN),
        // so checking the N sums finds every non-finite pixel without a second pass.
        if out.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(Error::NonFinitePixel) }
    }

    fn value(self) -> f64 {
        f64::from(self)
    }
}
