//! `contactus frame`: the command line (flags, one output line per file, exit status) of
//! `contactus_images::frame`, contact state (method.md §2, P1–P2) and contact localisation
//! (§3, L1–L5) of B-mode frame files.
//!
//! A file that cannot be read or processed produces one `error: <file>: <reason>` line on
//! stderr and the other files are still processed; the exit status is then 1.

use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use contactus_core::Layout;
use contactus_core::config::Localizer;
use contactus_core::param::Named as _;
use contactus_images::fan::{DEFAULT_LINES, DEFAULT_SAMPLES, FanGeometry, check_output};
use contactus_images::frame::{ParamFlags, Source, analyse, detect_files, one_line, params_from};
use contactus_images::image_io::{Endian, RawSpec};

use super::{EXIT_FAILURE, EXIT_USAGE};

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
        value_parser = contactus_images::fan::parse_geometry,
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

impl FrameArgs {
    /// The flags that set core parameters.
    fn param_flags(&self) -> ParamFlags {
        ParamFlags {
            mu_c: self.mu_c,
            psi_deg: self.psi_deg,
            direction: self.direction,
            localizer: self.localizer,
            plus_config: self.plus_config.is_some(),
        }
    }
}

/// Runs `contactus frame`.
pub fn run(args: &FrameArgs) -> ExitCode {
    let mut stderr = io::stderr().lock();
    let plus = match &args.plus_config {
        Some(path) => match contactus_images::plus::read(path) {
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
    let params = match params_from(&args.param_flags(), fan_geometry.as_ref()) {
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
    use contactus_core::Params;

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
        let p = params_from(&args.param_flags(), None).unwrap();
        assert_eq!((p.image.mu_c, p.image.mu_leave), (500.0, 500.0));
        assert!((p.probe.span - 60f64.to_radians()).abs() < 1e-15);
        assert_eq!(p.image.direction, -1.0);
        let defaults = params_from(&parse(&["f.pgm"]).unwrap().param_flags(), None).unwrap();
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
            let err = params_from(&parse(argv).unwrap().param_flags(), None).unwrap_err();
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
}
