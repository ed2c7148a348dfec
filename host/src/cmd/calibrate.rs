//! `contactus calibrate`: the command line (flags, output, exit status) of
//! `contactus_images::calibrate`, the contact thresholds `mu_c` / `mu_leave` from a few
//! frames in air and a few in full contact (or from a recorded session's frames, `--log`),
//! written into the run configuration.
//!
//! The configuration is written through [`crate::atomic_file::replace`]: a failed write
//! leaves the old file as it was.

use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use contactus_images::calibrate::{
    LabelRule, calibrate, detect_fan, from_log, gated, peak, report, write_into,
};
use contactus_images::fan::FanGeometry;

use super::{EXIT_FAILURE, EXIT_USAGE};

/// Long help of `contactus calibrate`.
pub const LONG_ABOUT: &str = "\
Derive the contact thresholds mu_c and mu_leave from frames in air and frames in full contact.

Every frame's column-sum peak A_c is computed as `contactus frame` does. With hi the largest
air peak and lo the smallest contact peak:
  mu_c     = sqrt(hi * lo)            (the middle of the gap on a log scale)
  mu_leave = hi^(2/3) * lo^(1/3)      (hysteresis: leave a third of the way up the gap)
Calibration is refused when lo < MARGIN * hi. With --localizer onset or lowest, a frame without
a coupled region counts as a peak of 0 (as the core's contact state sees it), so air frames that
gate rejects leave room, and a contact frame it misses is refused. The values are printed as an [image] table;
with --config FILE they are written into that TOML file (other keys and comments kept).

Frames: PGM (P5) or greyscale PNG, scan-line frames as `contactus frame` reads them. With
--detect-fan they are scan-converted fan images (what PLUS and 3D Slicer stream): the fan's
geometry is detected from the contact frames' non-zero mask (as `contactus frame
--detect-fan`), every frame is resampled to 128 scan lines of 512 samples before its peak is
taken (so mu_c is in the units the core sees), and the geometry is written as [image.fan].

From a recorded session: `--log RUN.mcap` (a `contactus run --log`) takes the logged frames
instead of --air/--contact files. A frame is out of contact when every cycle record within
50 ms of its acquisition (robot time, from the frame's measurement) has a tared force |F| below --air-force (2 N) and the loop's contact diagnostic
out (--force-only: the force alone), in contact when every one has |F| above --contact-force
(5 N); the others are not used. A log without frames, without a frame of either class, or
damaged is refused.

The configuration file is replaced atomically (a temporary file in the same directory,
written, synced, renamed): a failed write (a full disk) leaves the old file as it was.

Exit status: 0 written/printed, 1 a file failed or the populations overlap, 2 usage error.";

/// Arguments of `contactus calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Frames with the probe in air (gel on the face is fine, no tissue).
    #[arg(long, required_unless_present = "log", conflicts_with = "log", num_args = 1.., value_name = "FILE")]
    pub air: Vec<PathBuf>,
    /// Frames with the probe in full contact.
    #[arg(long, required_unless_present = "log", conflicts_with = "log", num_args = 1.., value_name = "FILE")]
    pub contact: Vec<PathBuf>,
    /// A recorded session (`contactus run --log`): its frames, labelled in or out of contact
    /// by the recorded force and contact diagnostic, instead of --air/--contact.
    #[arg(long, value_name = "RUN.mcap", conflicts_with = "detect_fan")]
    pub log: Option<PathBuf>,
    /// With --log: a frame is out of contact below this tared force, N.
    #[arg(long, default_value_t = 2.0, value_name = "N", requires = "log")]
    pub air_force: f64,
    /// With --log: a frame is in contact above this tared force, N.
    #[arg(long, default_value_t = 5.0, value_name = "N", requires = "log")]
    pub contact_force: f64,
    /// With --log: label air frames by the force alone, not also by the loop's contact
    /// diagnostic.
    #[arg(long, requires = "log")]
    pub force_only: bool,
    /// Smallest accepted ratio of the dimmest contact peak to the brightest air peak.
    #[arg(long, default_value_t = 2.0, value_name = "X")]
    pub margin: f64,
    /// The localiser the run will use: with `onset` or `lowest`, a frame without a coupled
    /// region (no line whose echoes start at the face) enters the contact state as a peak of 0,
    /// as in the core, so air frames the gate rejects do not constrain mu_c.
    #[arg(long, default_value = "parabola", value_name = "NAME", value_parser = super::frame::localizer_parser())]
    pub localizer: contactus_core::config::Localizer,
    /// Run configuration (TOML) to write `image.mu_c` and `image.mu_leave` into; created if
    /// missing.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The frames are fan images: detect the fan from the contact frames, resample every
    /// frame to scan lines, and write `[image.fan]` too.
    #[arg(long)]
    pub detect_fan: bool,
    /// mm per fan-image pixel for --detect-fan (SX:SZ when not square) [default: 1, the radii
    /// are then in pixels].
    #[arg(long, value_name = "MM", requires = "detect_fan", value_parser = super::frame::parse_spacing)]
    pub spacing: Option<[f64; 2]>,
}

/// Runs `contactus calibrate`.
pub fn run(args: &CalibrateArgs) -> ExitCode {
    let mut err = io::stderr().lock();
    if let Some(log) = &args.log {
        let rule = LabelRule {
            air_force: args.air_force,
            contact_force: args.contact_force,
            force_only: args.force_only,
            gate: gated(args.localizer),
        };
        let got = match from_log(log, &rule) {
            Ok(x) => x,
            Err(e) => {
                let _ = writeln!(err, "error: {e}");
                return ExitCode::from(if e.starts_with("--") { EXIT_USAGE } else { EXIT_FAILURE });
            }
        };
        drop(err);
        return finish(args, &got.air, &got.contact, None);
    }
    let fan = if args.detect_fan {
        match detect_fan(&args.contact, args.spacing) {
            Ok(g) => Some(g),
            Err(e) => {
                let _ = writeln!(err, "error: {e}");
                return ExitCode::from(EXIT_FAILURE);
            }
        }
    } else {
        None
    };
    let mut read = |files: &[PathBuf]| -> Option<Vec<(String, f64)>> {
        let mut out = Vec::new();
        for f in files {
            match peak(f, fan.as_ref(), gated(args.localizer)) {
                Ok(p) => out.push((f.display().to_string(), p)),
                Err(e) => {
                    let _ = writeln!(err, "error: {e}");
                    return None;
                }
            }
        }
        Some(out)
    };
    let (Some(air), Some(contact)) = (read(&args.air), read(&args.contact)) else {
        return ExitCode::from(EXIT_FAILURE);
    };
    drop(err);
    finish(args, &air, &contact, fan.as_ref())
}

/// The thresholds of the two populations (name, peak), printed and written into the config.
fn finish(
    args: &CalibrateArgs,
    air: &[(String, f64)],
    contact: &[(String, f64)],
    fan: Option<&FanGeometry>,
) -> ExitCode {
    let mut err = io::stderr().lock();
    let t = match calibrate(air, contact, args.margin) {
        Ok(t) => t,
        Err(e) => {
            let _ = writeln!(err, "error: {e}");
            return ExitCode::from(if e.starts_with("--margin") { EXIT_USAGE } else { EXIT_FAILURE });
        }
    };
    let mut out = io::stdout().lock();
    let _ = write!(out, "{}", report(air.len(), contact.len(), &t, fan));
    if let Some(path) = &args.config {
        let text = match std::fs::read_to_string(path) {
            Ok(s) => s,
            Err(e) if e.kind() == io::ErrorKind::NotFound => String::new(),
            Err(e) => {
                let _ = writeln!(err, "error: {}: {e}", path.display());
                return ExitCode::from(EXIT_FAILURE);
            }
        };
        let written = write_into(&text, &t, fan)
            .map_err(|e| format!("{}: {e}", path.display()))
            .and_then(|s| crate::atomic_file::replace(path, s.as_bytes()));
        if let Err(e) = written {
            let _ = writeln!(err, "error: {e} (the old file is unchanged)");
            return ExitCode::from(EXIT_FAILURE);
        }
        let _ = writeln!(out, "# written into {}", path.display());
    }
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use contactus_images::calibrate::{Thresholds, write_into};
    use contactus_images::fan::FanGeometry;

    #[test]
    fn writing_keeps_the_rest_of_the_file() {
        let t = Thresholds { air_max: 1.0, contact_min: 4.0, mu_c: 2.0, mu_leave: 1.6 };
        let text =
            "# my lab\n[image]\n# keep me\ndebounce = 2\nmu_c = 2000.0\n\n[law]\nmode = \"proposed\"\n";
        let out = write_into(text, &t, None).unwrap();
        assert!(out.contains("# my lab") && out.contains("# keep me") && out.contains("debounce = 2"));
        assert!(
            out.contains("mu_c = 2.0")
                && out.contains("mu_leave = 2.0")
                && out.contains("mode = \"proposed\"")
        );
        let fresh = write_into("", &t, None).unwrap();
        assert!(fresh.contains("[image]") && fresh.contains("mu_c = 2.0"));
        assert!(write_into("image = 3\n", &t, None).is_err());
        // with a fan: the section parses back as the run configuration's [image.fan]
        let g = FanGeometry {
            apex: [320.0, -20.5],
            spacing_mm: [0.3, 0.3],
            radius_start_mm: 50.0,
            radius_stop_mm: 150.0,
            theta_start_deg: -24.0,
            theta_stop_deg: 24.0,
        };
        let out = write_into("", &t, Some(&g)).unwrap();
        let cfg = crate::config::parse(&out, std::path::Path::new(".")).unwrap();
        let fan = cfg.fan.expect("[image.fan]");
        assert_eq!((fan.geometry().apex, fan.geometry().theta_stop_deg), (g.apex, 24.0));
    }
}
