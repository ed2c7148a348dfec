//! `contactus frame`: contact state (method.md §2, P1–P2) and contact localisation (§3,
//! L1–L5) of B-mode frame files, one result line per file.
//!
//! Each file is an independent frame: it gets a fresh [`FrameProcessor`] (out of contact,
//! no hysteresis or debounce history) at `t = 0`, so "contact" means `A_c > mu_c` for that
//! frame alone. A file that cannot be read or processed produces one `error: <file>: <reason>`
//! line on stderr and the other files are still processed; the exit status is then 1.

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use contactus_core::config::{Localizer, ParamId};
use contactus_core::param::Named as _;
use contactus_core::{FrameProcessor, FrameView, Layout, Measurement, Params};
use serde::Serialize;

use super::{EXIT_FAILURE, EXIT_USAGE};
use crate::fan::{
    DEFAULT_LINES, DEFAULT_SAMPLES, DetectError, FanError, FanGeometry, FanTable, MAX_FAN_SIDE,
    accumulate_mask, check_output, detect,
};
use crate::image_io::{
    Endian, Frame, ImageError, MAX_ROWS, Pixels, RawSpec, decode_image, decode_image_limited, decode_raw,
    read_image_file, read_raw_file,
};

/// Long help of `contactus frame`.
pub const LONG_ABOUT: &str = "\
Contact state, column-profile peak and contact angle of B-mode frame files.

A frame has M rows (axial samples, depth) and N columns (scan lines, at most 256). Input
formats, detected by signature:
  PGM  binary P5; maxval <= 255: 8-bit samples, maxval > 255: 16-bit big-endian samples.
       Width = N scan lines, height = M samples, row-major.
  PNG  8- or 16-bit greyscale (no colour, palette or alpha), row-major.
  raw  with --raw WxH:TYPE: W columns by H rows of TYPE (u8, u16, f32) in the --endian byte
       order and the --layout storage order; the file must be exactly W*H*size bytes.
--layout and --endian apply to raw frames only and are usage errors without --raw (PGM and
PNG rasters are always row-major with a fixed byte order). Pixel values are used as stored
(maxval does not rescale them), so --mu-c is in stored-pixel-sum units.

Scan-converted (fan) images, as PLUS and 3D Slicer stream them: --fan gives the geometry
and each PGM/PNG (up to 8192 pixels wide) is resampled (bilinear) to --fan-lines scan lines
of --fan-samples samples before it is measured. The fan frame: apex = centre of curvature of
the array in pixels (column, row; pixel centres at integers; usually above the image, row <
0); x along the rows, z down the image, spacing in mm per pixel; a scan line at angle theta
(degrees from straight down, positive towards larger columns) and radius r (mm from the
apex) lies at pixel (apex_x + r sin(theta) / sx, apex_y + r cos(theta) / sz). Column 0 of the
resampled frame is THETA_START, the fan's left edge as displayed; Psi_p becomes THETA_STOP -
THETA_START. Samples outside the image are 0. PLUS's TransducerCenterPixel (cx, cy) is the
middle element on the face: apex = (cx - 0.5, cy - RadiusStartMm / sy).
--plus-config FILE reads the geometry from a PLUS device-set configuration instead (its one
ScanConversion element, TransducerGeometry=\"CURVILINEAR\"); every file must then have its
OutputImageSizePixel. --detect-fan proposes the geometry from the non-zero region of all the
files together (the union: a sequence of frames that each light part of the fan, or leave
its dim edges at zero, shows the whole of it): side edges -> apex and angles, inner and
outer arcs -> radii. It prints an [image.fan] TOML section for `contactus run --config`
(give --spacing, which an image does not show).

Each file is processed on its own: a fresh frame processor, out of contact, at t = 0. A
file that fails prints one 'error: <file>: <reason>' line on stderr; the other files are
still processed.

Exit status: 0 all files processed, 1 some file failed, 2 usage error or parameter out of
range.";

/// Storage order of a raw frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LayoutArg {
    /// M rows of N pixels.
    Row,
    /// N scan lines of M samples.
    Scanline,
}

impl From<LayoutArg> for Layout {
    fn from(l: LayoutArg) -> Self {
        match l {
            LayoutArg::Row => Layout::RowMajor,
            LayoutArg::Scanline => Layout::ScanLineMajor,
        }
    }
}

/// The parser of `--localizer NAME`: the names of the configuration's `image.localizer`
/// (`Localizer::NAMES`), so the command line, the configuration and its printout agree.
#[must_use]
pub fn localizer_parser() -> impl clap::builder::TypedValueParser<Value = Localizer> {
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(Localizer::NAMES)
        .map(|s| Localizer::from_name(&s).unwrap_or_default())
}

/// Arguments of `contactus frame`.
#[derive(Debug, Args)]
pub struct FrameArgs {
    /// Print one JSON object per file and line instead of the human-readable line.
    #[arg(long)]
    pub json: bool,
    /// Read every FILE as a raw frame of W columns (scan lines) by H rows (samples), pixel
    /// TYPE u8, u16 or f32.
    #[arg(long, value_name = "WxH:TYPE")]
    pub raw: Option<RawSpec>,
    /// Byte order of raw u16/f32 pixels [default: little]. Needs --raw.
    #[arg(long, value_enum, requires = "raw")]
    pub endian: Option<Endian>,
    /// Storage order of raw frames [default: row]. Needs --raw.
    #[arg(long, value_enum, requires = "raw")]
    pub layout: Option<LayoutArg>,
    /// Contact threshold mu_c on the column-sum peak A_c, stored-pixel-sum units; sets the
    /// leave threshold too (no hysteresis) [default: 2000, the paper's].
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    pub mu_c: Option<f64>,
    /// Probe arc span Psi_p, degrees [default: 48, the paper's].
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub psi_deg: Option<f64>,
    /// Mounting direction: 1 if column N-1 lies at positive theta_C, -1 if column 0 does
    /// [default: 1].
    #[arg(long, value_name = "1|-1", value_parser = parse_direction, allow_negative_numbers = true)]
    pub direction: Option<f64>,
    /// Contact-centre estimator: parabola (the paper's fixed-width fit, L1-L4), edges (the
    /// visible edges of the coupled region; without the loop's indentation it uses its
    /// nominal half-width), onset (the midpoint of the lines whose echoes start at the face,
    /// from the frame alone) or lowest (the lowest arc point from those lines' edges, the
    /// visible edge moved in by the nominal half-width when the image cuts the region)
    /// [default: parabola].
    #[arg(long, value_name = "NAME", value_parser = localizer_parser())]
    pub localizer: Option<Localizer>,
    /// The files are scan-converted fan images: resample each to scan lines first. APEX_X,
    /// APEX_Y: the apex (centre of curvature) in pixels, column and row; SPACING: mm per pixel
    /// (SX:SZ when not square); R_START, R_STOP: radii of the first and last sample from the
    /// apex, mm; THETA_START, THETA_STOP: angles of the first (column 0) and last scan line,
    /// degrees, positive towards larger columns. Sets --psi-deg to THETA_STOP - THETA_START
    /// (given as well, they must agree). Example: --fan 319.5,-150,0.3,50,150,-24,24
    #[arg(
        long,
        value_name = "APEX_X,APEX_Y,SPACING,R_START,R_STOP,THETA_START,THETA_STOP",
        allow_hyphen_values = true,
        value_parser = crate::fan::parse_geometry,
        conflicts_with_all = ["raw", "detect_fan", "plus_config"]
    )]
    pub fan: Option<FanGeometry>,
    /// The files are scan-converted fan images whose geometry is the `ScanConversion` element
    /// (TransducerGeometry="CURVILINEAR") of this PLUS device-set configuration (XML, at most
    /// 1 MiB): RadiusStartMm, RadiusStopMm, ThetaStartDeg, ThetaStopDeg,
    /// OutputImageSpacingMmPerPixel, TransducerCenterPixel and OutputImageSizePixel (every
    /// file must have that size). Sets --psi-deg as --fan does.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["raw", "detect_fan"])]
    pub plus_config: Option<PathBuf>,
    /// Scan lines N of the resampled frame [default: 128]. Needs --fan or --plus-config.
    #[arg(long, value_name = "N")]
    pub fan_lines: Option<usize>,
    /// Samples M per resampled scan line [default: 512]. Needs --fan or --plus-config.
    #[arg(long, value_name = "M")]
    pub fan_samples: Option<usize>,
    /// Propose the fan geometry from the non-zero region of all FILEs together (the union
    /// over the sequence) and print it as an [image.fan] TOML section (and the --fan
    /// argument); nothing is measured. The files must have one size.
    #[arg(long, conflicts_with_all = ["raw", "json"])]
    pub detect_fan: bool,
    /// Pixel spacing of the images for --detect-fan, mm per pixel (SX or SX:SZ); without it
    /// the radii come out in pixels.
    #[arg(long, value_name = "MM", requires = "detect_fan", value_parser = parse_spacing)]
    pub spacing: Option<[f64; 2]>,
    /// Frame files (PGM, PNG, or raw with --raw).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
}

pub(crate) fn parse_spacing(s: &str) -> Result<[f64; 2], String> {
    let num = |v: &str| match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("'{s}' is not a spacing; expected a positive number of mm per pixel (or SX:SZ)")),
    };
    match s.split_once(':') {
        Some((x, z)) => Ok([num(x)?, num(z)?]),
        None => num(s).map(|x| [x, x]),
    }
}

fn parse_direction(s: &str) -> Result<f64, String> {
    match s {
        "1" | "+1" => Ok(1.0),
        "-1" => Ok(-1.0),
        _ => Err(format!("'{s}' is not a direction; expected 1 or -1")),
    }
}

/// The core parameters for these arguments: the paper preset with the flags applied, validated.
fn params_from(args: &FrameArgs, fan: Option<&FanGeometry>) -> Result<Params, String> {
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
            Some(psi) if (psi.to_radians() - fan.span()).abs() > crate::config::FAN_SPAN_TOLERANCE => {
                let angles = if args.plus_config.is_some() {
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

fn describe_invalid(id: ParamId, args: &FrameArgs, e: contactus_core::Error) -> String {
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
enum FileError {
    #[error(transparent)]
    Image(#[from] ImageError),
    #[error("frame rejected: {0}")]
    Core(#[from] contactus_core::Error),
    #[error("fan: {0}")]
    Fan(#[from] FanError),
    #[error("fan not detected: {0}")]
    Detect(#[from] DetectError),
    #[error("{0}")]
    Plus(String),
}

/// How the files are to be read.
#[derive(Debug, Clone)]
enum Source {
    /// PGM or PNG, by signature.
    Image,
    /// Raw frames.
    Raw { spec: RawSpec, endian: Endian, layout: Layout },
    /// PGM or PNG fan images, resampled to `lines x samples`; `plus`: the PLUS file's fan,
    /// whose `OutputImageSizePixel` every image must have, and the file's name.
    Fan { geometry: FanGeometry, lines: usize, samples: usize, plus: Option<(crate::plus::PlusFan, String)> },
}

/// One line of output (the JSON keys, in this order).
#[derive(Debug, Serialize)]
struct Report {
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

    fn human(&self) -> String {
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

fn measure(frame: &Frame<'_>, params: &Params) -> Result<Measurement, contactus_core::Error> {
    // Files are independent frames: a fresh processor each, at t = 0.
    let mut processor = FrameProcessor::new(params);
    let (rows, cols, layout) = (frame.rows, frame.cols, frame.layout);
    match &frame.pixels {
        Pixels::U8(d) => processor.process(&FrameView::new(d, rows, cols, layout)?, 0.0),
        Pixels::U16(d) => processor.process(&FrameView::new(d, rows, cols, layout)?, 0.0),
        Pixels::F32(d) => processor.process(&FrameView::new(d, rows, cols, layout)?, 0.0),
    }
}

fn analyse(path: &Path, source: &Source, params: &Params) -> Result<Report, FileError> {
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
pub(crate) fn resample(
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
fn detect_files(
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
fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}

/// Runs `contactus frame`.
pub fn run(args: &FrameArgs) -> ExitCode {
    let mut stderr = io::stderr().lock();
    let plus = match &args.plus_config {
        Some(path) => match crate::plus::read(path) {
            Ok(p) => Some((p, path.display().to_string())),
            Err(e) => {
                let _ = writeln!(stderr, "error: --plus-config: {}", one_line(&e.to_string()));
                return ExitCode::from(EXIT_USAGE);
            }
        },
        None => None,
    };
    let fan_geometry = args.fan.or(plus.as_ref().map(|(p, _)| p.geometry));
    if fan_geometry.is_none() && (args.fan_lines.is_some() || args.fan_samples.is_some()) {
        let _ = writeln!(stderr, "error: --fan-lines and --fan-samples need --fan or --plus-config");
        return ExitCode::from(EXIT_USAGE);
    }
    let params = match params_from(args, fan_geometry.as_ref()) {
        Ok(p) => p,
        Err(msg) => {
            let _ = writeln!(stderr, "error: {}", one_line(&msg));
            return ExitCode::from(EXIT_USAGE);
        }
    };
    let mut stdout = io::stdout().lock();
    if args.detect_fan {
        let mut failed = Vec::new();
        let result = detect_files(&args.files, args.spacing, &mut failed);
        for (path, e) in &failed {
            let _ = writeln!(stderr, "error: {}: {}", path.display(), one_line(&e.to_string()));
        }
        match result {
            Ok(toml) => {
                if writeln!(stdout, "{toml}").is_err() || stdout.flush().is_err() {
                    return ExitCode::from(EXIT_FAILURE);
                }
            }
            Err(e) => {
                let _ = writeln!(stderr, "error: {}", one_line(&e.to_string()));
                return ExitCode::from(EXIT_FAILURE);
            }
        }
        return if failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILURE) };
    }
    let source = match (args.raw, fan_geometry) {
        (_, Some(geometry)) => {
            let (lines, samples) =
                (args.fan_lines.unwrap_or(DEFAULT_LINES), args.fan_samples.unwrap_or(DEFAULT_SAMPLES));
            if let Err(e) = check_output(lines, samples) {
                let _ = writeln!(stderr, "error: --fan-lines/--fan-samples: {e}");
                return ExitCode::from(EXIT_USAGE);
            }
            Source::Fan { geometry, lines, samples, plus }
        }
        (None, None) => Source::Image,
        (Some(spec), None) => Source::Raw {
            spec,
            endian: args.endian.unwrap_or_default(),
            layout: args.layout.map_or(Layout::RowMajor, Layout::from),
        },
    };
    let mut failed = false;
    for path in &args.files {
        match analyse(path, &source, &params) {
            Ok(report) => {
                let line = if args.json {
                    serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
                } else {
                    report.human()
                };
                if let Err(e) = writeln!(stdout, "{line}") {
                    // A closed pipe (`| head`) ends the run quietly; anything else is reported.
                    if e.kind() != io::ErrorKind::BrokenPipe {
                        let _ = writeln!(stderr, "error: writing output: {e}");
                    }
                    return ExitCode::from(EXIT_FAILURE);
                }
            }
            Err(e) => {
                failed = true;
                let _ = stdout.flush();
                let _ = writeln!(stderr, "error: {}: {}", path.display(), one_line(&e.to_string()));
            }
        }
    }
    if stdout.flush().is_err() {
        return ExitCode::from(EXIT_FAILURE);
    }
    if failed { ExitCode::from(EXIT_FAILURE) } else { ExitCode::SUCCESS }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Wrap {
        #[command(flatten)]
        args: FrameArgs,
    }

    fn parse(argv: &[&str]) -> Result<FrameArgs, clap::Error> {
        Wrap::try_parse_from(std::iter::once("frame").chain(argv.iter().copied())).map(|w| w.args)
    }

    #[test]
    fn flags_set_the_paper_parameters_they_name() {
        let args = parse(&["--mu-c", "500", "--psi-deg", "60", "--direction", "-1", "f.pgm"]).unwrap();
        let p = params_from(&args, None).unwrap();
        assert_eq!((p.image.mu_c, p.image.mu_leave), (500.0, 500.0));
        assert!((p.probe.span - 60f64.to_radians()).abs() < 1e-15);
        assert_eq!(p.image.direction, -1.0);
        let defaults = params_from(&parse(&["f.pgm"]).unwrap(), None).unwrap();
        assert_eq!(defaults, Params::paper());
    }

    #[test]
    fn out_of_range_parameters_name_the_flag() {
        for (argv, needle) in [
            (&["--mu-c", "-1", "f"][..], "--mu-c -1"),
            (&["--mu-c", "NaN", "f"][..], "--mu-c NaN"),
            (&["--psi-deg", "0", "f"][..], "--psi-deg 0"),
            (&["--psi-deg", "inf", "f"][..], "--psi-deg inf"),
        ] {
            let err = params_from(&parse(argv).unwrap(), None).unwrap_err();
            assert!(err.contains(needle), "{err}");
        }
    }

    #[test]
    fn direction_accepts_only_plus_or_minus_one() {
        assert_eq!(parse(&["--direction", "-1", "f"]).unwrap().direction, Some(-1.0));
        assert_eq!(parse(&["--direction=+1", "f"]).unwrap().direction, Some(1.0));
        assert!(parse(&["--direction", "2", "f"]).is_err());
        assert!(parse(&["--direction", "0", "f"]).is_err());
    }

    #[test]
    fn layout_and_endian_need_raw() {
        assert!(parse(&["--layout", "scanline", "f.pgm"]).is_err());
        assert!(parse(&["--endian", "big", "f.pgm"]).is_err());
        assert!(parse(&["--raw", "4x4:u16", "--endian", "big", "--layout", "scanline", "f"]).is_ok());
        assert!(parse(&[]).is_err());
    }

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
