//! `contactus frame`: contact state (method.md §2, P1–P2) and contact localisation (§3,
//! L1–L5) of B-mode frame files, one result per file ([`analyse`], [`Report`]); and
//! `--detect-fan`, the fan geometry proposed from the files' non-zero region
//! ([`detect_files`]).
//!
//! Each file is an independent frame: it gets a fresh [`FrameProcessor`] (out of contact,
//! no hysteresis or debounce history) at `t = 0`, so "contact" means `A_c > mu_c` for that
//! frame alone. A file that cannot be read or processed is a [`FileError`]; the other files
//! are still processed. The command line (flags, output lines, exit status) is the
//! `contactus` crate's.

use std::path::{Path, PathBuf};

use contactus_core::config::{Localizer, ParamId};
use contactus_core::{FrameProcessor, FrameView, Layout, Measurement, Params};
use serde::Serialize;

use crate::fan::{
    DetectError, FAN_SPAN_TOLERANCE, FanError, FanGeometry, FanTable, MAX_FAN_SIDE, accumulate_mask, detect,
};
use crate::image_io::{
    Endian, Frame, ImageError, MAX_ROWS, Pixels, RawSpec, decode_image, decode_image_limited, decode_raw,
    read_image_file, read_raw_file,
};

/// The flags of `contactus frame` that set core parameters (`None`: the paper preset's value).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ParamFlags {
    /// `--mu-c`: the contact threshold, and the leave threshold with it (no hysteresis).
    pub mu_c: Option<f64>,
    /// `--psi-deg`: the probe's arc span, degrees.
    pub psi_deg: Option<f64>,
    /// `--direction`: 1 or -1.
    pub direction: Option<f64>,
    /// `--localizer`.
    pub localizer: Option<Localizer>,
    /// The fan geometry is `--plus-config`'s (named when the span disagrees with `--psi-deg`).
    pub plus_config: bool,
}

/// The core parameters for these flags and fan: the paper preset with the flags applied,
/// validated. The fan's span sets `probe.span` (given as well, `--psi-deg` must agree).
///
/// # Errors
/// A message naming the flag whose value is refused, and the allowed range.
pub fn params_from(args: &ParamFlags, fan: Option<&FanGeometry>) -> Result<Params, String> {
    let mut p = Params::paper();
    if let Some(mu) = args.mu_c {
        p.image.mu_c = mu;
        p.image.mu_leave = mu;
    }
    if let Some(psi) = args.psi_deg {
        p.probe.span = psi.to_radians();
    }
    if let Some(fan) = fan {
        let span = fan.theta_stop_deg - fan.theta_start_deg;
        match args.psi_deg {
            Some(psi) if (psi.to_radians() - fan.span()).abs() > FAN_SPAN_TOLERANCE => {
                let angles = if args.plus_config {
                    "ThetaStopDeg - ThetaStartDeg of --plus-config"
                } else {
                    "THETA_STOP - THETA_START"
                };
                return Err(format!(
                    "--psi-deg {psi} differs from the fan's span of {span} deg ({angles}); the columns are spread over that span, so drop --psi-deg or correct the angles"
                ));
            }
            Some(_) => {}
            None => p.probe.span = fan.span(),
        }
    }
    if let Some(d) = args.direction {
        p.image.direction = d;
    }
    if let Some(l) = args.localizer {
        p.image.localizer = l;
    }
    p.validate().map_err(|e| match e {
        contactus_core::Error::InvalidParameter(id) => describe_invalid(id, args, e),
        other => format!("invalid parameters: {other}"),
    })?;
    Ok(p)
}

fn describe_invalid(id: ParamId, args: &ParamFlags, e: contactus_core::Error) -> String {
    let spec = id.spec();
    let (min, max) = spec.bounds(0);
    let flag = match id {
        ParamId::ImageMuC | ParamId::ImageMuLeave => args.mu_c.map(|v| format!("--mu-c {v}")),
        ParamId::ProbeSpan => args.psi_deg.map(|v| format!("--psi-deg {v}")),
        ParamId::ImageDirection => args.direction.map(|v| format!("--direction {v}")),
        _ => None,
    };
    let range = if id == ParamId::ProbeSpan {
        format!("{:.4} to {:.4} deg", min.to_degrees(), max.to_degrees())
    } else {
        format!("{} to {} {}", short(min), short(max), spec.unit)
    };
    match flag {
        Some(flag) => format!("invalid {flag}: {e} (allowed: finite, {range})"),
        None => format!("invalid parameters: {e} (allowed: finite, {range})"),
    }
}

/// A range bound, in exponent notation when large.
fn short(v: f64) -> String {
    if v.abs() >= 1e6 { format!("{v:e}") } else { format!("{v}") }
}

/// Why one file produced no result.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file does not read or decode.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// The core refuses the frame.
    #[error("frame rejected: {0}")]
    Core(#[from] contactus_core::Error),
    /// The fan image does not resample.
    #[error("fan: {0}")]
    Fan(#[from] FanError),
    /// `--detect-fan` finds no fan.
    #[error("fan not detected: {0}")]
    Detect(#[from] DetectError),
    /// The image does not fit the PLUS configuration, or there is none to detect in.
    #[error("{0}")]
    Plus(String),
}

/// How the files are to be read.
#[derive(Debug, Clone)]
pub enum Source {
    /// PGM or PNG, by signature.
    Image,
    /// Raw frames.
    Raw {
        /// `--raw WxH:TYPE`.
        spec: RawSpec,
        /// Byte order of the pixels.
        endian: Endian,
        /// Storage order.
        layout: Layout,
    },
    /// PGM or PNG fan images, resampled to `lines x samples`.
    Fan {
        /// The fan.
        geometry: FanGeometry,
        /// Scan lines of the resampled frame.
        lines: usize,
        /// Samples per scan line.
        samples: usize,
        /// The PLUS file's fan, whose `OutputImageSizePixel` every image must have, and the
        /// file's name.
        plus: Option<(crate::plus::PlusFan, String)>,
    },
}

/// One line of output (the JSON keys, in this order): [`Report::human`], or the report
/// serialised.
#[derive(Debug, Serialize)]
pub struct Report {
    file: String,
    format: &'static str,
    rows: usize,
    cols: usize,
    peak: f64,
    contact: bool,
    a: Option<f64>,
    b: Option<f64>,
    theta_deg: Option<f64>,
    residual: Option<f64>,
    valid: Option<u16>,
    /// `[width, height]` of the fan image the frame was resampled from.
    #[serde(skip_serializing_if = "Option::is_none")]
    fan: Option<[usize; 2]>,
}

impl Report {
    fn new(path: &Path, frame: &Frame<'_>, m: &Measurement) -> Self {
        let loc = m.loc.filter(|_| m.contact);
        Self {
            fan: None,
            file: path.display().to_string(),
            format: frame.format.name(),
            rows: frame.rows,
            cols: frame.cols,
            peak: m.peak,
            contact: m.contact,
            a: loc.map(|l| l.a),
            b: loc.map(|l| l.b),
            theta_deg: loc.map(|l| l.theta.to_degrees()),
            residual: loc.map(|l| l.residual),
            valid: loc.map(|l| l.valid),
        }
    }

    /// The human-readable line.
    #[must_use]
    pub fn human(&self) -> String {
        let mut s = format!("{}: ", self.file);
        match (self.contact, self.a, self.b, self.theta_deg) {
            (false, ..) => s.push_str(&format!("no contact  peak {}", self.peak)),
            (true, Some(a), Some(b), Some(theta)) => s.push_str(&format!(
                "contact  peak {}  theta_C {theta:+.2} deg  b {b:.2}  a {a:.3}",
                self.peak
            )),
            (true, ..) => s.push_str(&format!("contact  peak {}  (no localisation)", self.peak)),
        }
        if let (Some(residual), Some(valid)) = (self.residual, self.valid) {
            s.push_str(&format!("  residual {residual:.3e}  valid {valid}"));
        }
        s.push_str(&format!("  [{}x{} {}]", self.rows, self.cols, self.format));
        if let Some([w, h]) = self.fan {
            s.push_str(&format!(" from a {w}x{h} fan"));
        }
        s
    }
}

/// The measurement of one frame on its own: a fresh processor, out of contact, at `t = 0`.
///
/// # Errors
/// The core refuses the frame (its shape, a non-finite pixel).
pub fn measure(frame: &Frame<'_>, params: &Params) -> Result<Measurement, contactus_core::Error> {
    // Files are independent frames: a fresh processor each, at t = 0.
    let mut processor = FrameProcessor::new(params);
    let (rows, cols, layout) = (frame.rows, frame.cols, frame.layout);
    match &frame.pixels {
        Pixels::U8(d) => processor.process(&FrameView::new(d, rows, cols, layout)?, 0.0),
        Pixels::U16(d) => processor.process(&FrameView::new(d, rows, cols, layout)?, 0.0),
        Pixels::F32(d) => processor.process(&FrameView::new(d, rows, cols, layout)?, 0.0),
    }
}

/// Reads the file at `path` as `source` says and measures it.
///
/// # Errors
/// Why the file produced no result.
pub fn analyse(path: &Path, source: &Source, params: &Params) -> Result<Report, FileError> {
    let (bytes, frame);
    match source {
        Source::Image => {
            bytes = read_image_file(path)?;
            frame = decode_image(&bytes)?;
        }
        &Source::Raw { spec, endian, layout } => {
            bytes = read_raw_file(path, spec)?;
            frame = decode_raw(&bytes, spec, endian, layout)?;
        }
        Source::Fan { geometry, lines, samples, plus } => {
            bytes = read_image_file(path)?;
            let fan = decode_image_limited(&bytes, MAX_ROWS, MAX_FAN_SIDE)?;
            if let Some((p, file)) = plus {
                p.check_size(fan.cols, fan.rows).map_err(|e| FileError::Plus(format!("{e} in {file}")))?;
            }
            let lines = resample(&fan, geometry, *lines, *samples)?;
            let m = measure(&lines, params)?;
            let mut report = Report::new(path, &lines, &m);
            report.fan = Some([fan.cols, fan.rows]);
            return Ok(report);
        }
    }
    let m = measure(&frame, params)?;
    Ok(Report::new(path, &frame, &m))
}

/// A fan image resampled to scan lines (scan-line-major, `lines` of `samples`).
///
/// # Errors
/// The table does not build for this geometry and image size.
pub fn resample(
    fan: &Frame<'_>,
    geometry: &FanGeometry,
    lines: usize,
    samples: usize,
) -> Result<Frame<'static>, FanError> {
    let table = FanTable::new(geometry, fan.cols, fan.rows, lines, samples)?;
    let pixels = match &fan.pixels {
        Pixels::U8(p) => {
            let mut out = vec![0u8; lines * samples];
            table.convert(p, &mut out)?;
            Pixels::U8(std::borrow::Cow::Owned(out))
        }
        Pixels::U16(p) => {
            let mut out = vec![0u16; lines * samples];
            table.convert(p, &mut out)?;
            Pixels::U16(out)
        }
        Pixels::F32(p) => {
            let mut out = vec![0f32; lines * samples];
            table.convert(p, &mut out)?;
            Pixels::F32(out)
        }
    };
    Ok(Frame { pixels, rows: samples, cols: lines, layout: Layout::ScanLineMajor, format: fan.format })
}

/// `--detect-fan`: the union of the files' non-zero pixels, then the proposed `[image.fan]`
/// section. A file that cannot be read, or whose size differs from the first readable one's,
/// is reported (`failed`) and left out; the others still count.
///
/// # Errors
/// No file is readable, or no fan is found in their union.
pub fn detect_files(
    paths: &[PathBuf],
    spacing: Option<[f64; 2]>,
    failed: &mut Vec<(PathBuf, FileError)>,
) -> Result<String, FileError> {
    let mut union: Option<(usize, usize, Vec<bool>)> = None;
    let mut used: Vec<String> = Vec::new();
    for path in paths {
        let one = |union: &mut Option<(usize, usize, Vec<bool>)>| -> Result<(), FileError> {
            let bytes = read_image_file(path)?;
            let frame = decode_image_limited(&bytes, MAX_ROWS, MAX_FAN_SIDE)?;
            let (w, h) = (frame.cols, frame.rows);
            let (uw, uh, mask) = union.get_or_insert_with(|| (w, h, vec![false; w * h]));
            if (*uw, *uh) != (w, h) {
                return Err(FanError::FrameSize { width: *uw, height: *uh, found_w: w, found_h: h }.into());
            }
            match &frame.pixels {
                Pixels::U8(p) => accumulate_mask(mask, p)?,
                Pixels::U16(p) => accumulate_mask(mask, p)?,
                Pixels::F32(p) => accumulate_mask(mask, p)?,
            }
            Ok(())
        };
        match one(&mut union) {
            Ok(()) => used.push(path.display().to_string()),
            Err(e) => failed.push((path.clone(), e)),
        }
    }
    let Some((w, h, mask)) = union else {
        return Err(FileError::Plus("no readable image to detect a fan in".into()));
    };
    let found = detect(&mask, w, h, spacing)?;
    let label = match used.as_slice() {
        [one] => one.clone(),
        many => format!(
            "the union of {} images ({} ... {})",
            many.len(),
            many.first().map_or("", String::as_str),
            many.last().map_or("", String::as_str)
        ),
    };
    Ok(found.to_toml(&label, spacing.is_some()))
}

/// Makes a message fit on its line.
#[must_use]
pub fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_report_has_nulls_out_of_contact() {
        let frame = Frame {
            pixels: Pixels::U8(std::borrow::Cow::Borrowed(&[0u8; 4][..])),
            rows: 2,
            cols: 2,
            layout: Layout::RowMajor,
            format: crate::image_io::Format::Pgm8,
        };
        let m = measure(&frame, &Params::paper()).unwrap();
        let r = Report::new(Path::new("x.pgm"), &frame, &m);
        let v: serde_json::Value = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(v["contact"], false);
        assert_eq!(v["peak"], 0.0);
        for key in ["a", "b", "theta_deg", "residual", "valid"] {
            assert!(v[key].is_null(), "{key}");
        }
        assert!(r.human().starts_with("x.pgm: no contact  peak 0"), "{}", r.human());
    }
}
