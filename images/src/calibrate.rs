//! `contactus calibrate`: the contact threshold from a few frames in air and a few in full
//! contact, written into the run configuration.
//!
//! The paper's `mu_c` = 2000 is in the pixel-sum units of its scanner at its gain and depth;
//! another scanner, gain or depth moves both the air and the contact peaks `A_c` (P1–P2). A
//! lens ring-down in air can leave a column sum above 2000 on its own. Calibration measures
//! both populations on the user's own set-up:
//! ```text
//! hi       = max A_c over the air frames        lo = min A_c over the contact frames
//! mu_c     = sqrt(hi lo)                        (the middle of the gap on a log scale:
//!                                                a gain change scales both peaks)
//! mu_leave = hi^(2/3) lo^(1/3)                  (a third of the way up: hysteresis, so a
//!                                                frame near mu_c does not toggle the state)
//! ```
//! It refuses when `lo < margin * hi` (default 2): the two populations are not separable by a
//! threshold on the peak, and the files responsible are named.
//!
//! With `--log RUN.mcap` the frames are those of a recorded session (`/contactus/frame`, the
//! scan-line frames the core saw), labelled by the robot state recorded around each one: the
//! frame's measurement (`/contactus/measurement`, logged with the same log time) gives its
//! acquisition time on the robot clock, and the cycle records (`/contactus/cycle`) whose robot
//! time `t` is within [`LABEL_WINDOW_S`] of it decide, all of them together (robot time, not
//! log time: at `--speed max` the frames reach the log long after the cycles of their instant):
//! ```text
//! out of contact   every |F_tared| < --air-force (2 N) and the loop's contact diagnostic out
//! in contact       every |F_tared| > --contact-force (5 N)
//! otherwise        not used (touching down, lifting off, no record near the frame)
//! ```
//! `|F_tared|` is the magnitude of the tared, filtered force at E (it bounds the component
//! along the probe from above, so "below 2 N" is at least as strict as along the probe alone).
//! `--force-only` drops the diagnostic from the air rule, for a session recorded with a `mu_c`
//! below the air peak (the diagnostic then never says out). The configuration text is edited by
//! [`write_into`]; the command line (`contactus calibrate`) writes it atomically, so a failed
//! write leaves the old file as it was.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use contactus_core::FrameView;
use contactus_log::read::{Item, walk_log};
use contactus_log::records::{FrameImage, TOPIC_CYCLE, TOPIC_FRAME, TOPIC_MEASUREMENT};
use contactus_log::schema::{decode_cycle, decode_frame, decode_measurement};

use crate::fan::{DEFAULT_LINES, DEFAULT_SAMPLES, FanGeometry, MAX_FAN_SIDE, detect};
use crate::image_io::{MAX_ROWS, Pixels, decode_image, decode_image_limited, read_image_file};

/// The thresholds of one calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Largest air peak.
    pub air_max: f64,
    /// Smallest contact peak.
    pub contact_min: f64,
    /// Contact enter threshold.
    pub mu_c: f64,
    /// Contact leave threshold.
    pub mu_leave: f64,
}

/// The rule of the module documentation.
///
/// # Errors
/// A message when either population is empty, a peak is not finite, or the populations are
/// closer than `margin`.
pub fn thresholds(air: &[f64], contact: &[f64], margin: f64) -> Result<Thresholds, String> {
    if air.is_empty() || contact.is_empty() {
        return Err("need at least one air and one contact frame".into());
    }
    if !(margin.is_finite() && margin >= 1.0) {
        return Err(format!("--margin {margin} must be at least 1"));
    }
    if air.iter().chain(contact).any(|v| !v.is_finite() || *v < 0.0) {
        return Err("a peak is not a finite, non-negative number".into());
    }
    let hi = air.iter().copied().fold(0.0, f64::max);
    let lo = contact.iter().copied().fold(f64::INFINITY, f64::min);
    // An air set of black frames (hi = 0) still needs a positive threshold: use one pixel sum.
    let hi_eff = hi.max(1.0);
    if lo < margin * hi_eff {
        return Err(format!(
            "air and contact frames are not separable: brightest air peak {hi:.0}, dimmest contact peak {lo:.0} \
             (ratio {:.2} < margin {margin})",
            lo / hi_eff
        ));
    }
    let mu_c = (hi_eff * lo).sqrt();
    let mu_leave = hi_eff.powf(2.0 / 3.0) * lo.powf(1.0 / 3.0);
    Ok(Thresholds { air_max: hi, contact_min: lo, mu_c, mu_leave })
}

/// The peak the contact state (P2) sees: `A_c`, or 0 when `gate` and the onset localiser finds
/// no coupled region. The core's own frame path decides: a fresh `FrameProcessor` with
/// `mu_c = 0` is in contact exactly when the peak it feeds P2 is positive.
fn effective_peak<P: contactus_core::frame::Pixel>(
    view: contactus_core::Result<FrameView<'_, P>>,
    gate: bool,
) -> contactus_core::Result<f64> {
    let view = view?;
    let peak = view.profile()?.peak();
    if !gate {
        return Ok(peak);
    }
    let mut params = contactus_core::Params::paper();
    params.image.localizer = contactus_core::config::Localizer::Onset;
    (params.image.mu_c, params.image.mu_leave) = (0.0, 0.0);
    let m = contactus_core::FrameProcessor::new(&params).process(&view, 0.0)?;
    Ok(if m.contact { peak } else { 0.0 })
}

/// Whether the chosen localiser gates the contact state by the onset region.
#[must_use]
pub fn gated(l: contactus_core::config::Localizer) -> bool {
    matches!(l, contactus_core::config::Localizer::Onset | contactus_core::config::Localizer::Lowest)
}

/// Column-sum peak of one frame file (resampled through `fan` first when given), as the
/// contact state sees it (`gate`: 0 for a frame the onset localiser finds no coupled region
/// in).
///
/// # Errors
/// The file does not read, decode or resample, or the core refuses the frame; the message
/// names the file.
pub fn peak(path: &Path, fan: Option<&FanGeometry>, gate: bool) -> Result<f64, String> {
    let name = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let bytes = read_image_file(path).map_err(|e| name(&e))?;
    let frame = match fan {
        None => decode_image(&bytes).map_err(|e| name(&e))?,
        Some(g) => {
            let image = decode_image_limited(&bytes, MAX_ROWS, MAX_FAN_SIDE).map_err(|e| name(&e))?;
            crate::frame::resample(&image, g, DEFAULT_LINES, DEFAULT_SAMPLES).map_err(|e| name(&e))?
        }
    };
    let (rows, cols, layout) = (frame.rows, frame.cols, frame.layout);
    let peak = match &frame.pixels {
        Pixels::U8(d) => effective_peak(FrameView::new(d, rows, cols, layout), gate),
        Pixels::U16(d) => effective_peak(FrameView::new(d, rows, cols, layout), gate),
        Pixels::F32(d) => effective_peak(FrameView::new(d, rows, cols, layout), gate),
    };
    peak.map_err(|e| name(&e))
}

/// Robot-time distance, s, within which the cycle records decide a logged frame's label.
pub const LABEL_WINDOW_S: f64 = 0.05;

/// The labelling rule of `--log` (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelRule {
    /// Out of contact below this tared force magnitude, N.
    pub air_force: f64,
    /// In contact above this tared force magnitude, N.
    pub contact_force: f64,
    /// Air by the force alone (not also the loop's contact diagnostic).
    pub force_only: bool,
    /// Peaks as the onset-gated contact state sees them (0 for a frame without a coupled
    /// region, with an onset-based localiser).
    pub gate: bool,
}

/// The frames of a log, labelled: (name, peak) per class.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoggedFrames {
    /// Frames out of contact.
    pub air: Vec<(String, f64)>,
    /// Frames in contact.
    pub contact: Vec<(String, f64)>,
    /// Frames in the log.
    pub frames: usize,
}

/// Column-sum peak of a logged image (row-major, rows = depth), as the contact state sees it.
fn image_peak(f: &FrameImage, gate: bool) -> Result<f64, String> {
    let (rows, cols) = (f.height as usize, f.width as usize);
    let layout = contactus_core::Layout::RowMajor;
    let peak = match f.bytes_per_pixel {
        1 => effective_peak(FrameView::new(&f.data, rows, cols, layout), gate),
        2 => {
            let px: Vec<u16> = f.data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
            effective_peak(FrameView::new(&px, rows, cols, layout), gate)
        }
        _ => {
            let px: Vec<f32> =
                f.data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            effective_peak(FrameView::new(&px, rows, cols, layout), gate)
        }
    };
    peak.map_err(|e| format!("{e:?}"))
}

/// Reads a log's frames and cycle records and labels every frame by `rule`.
///
/// # Errors
/// The file cannot be read, is not MCAP, is damaged (a record or chunk that does not read: a
/// partial calibration set is not used), or a frame message is not an image.
pub fn logged_frames(path: &Path, rule: &LabelRule) -> Result<LoggedFrames, String> {
    let shown = path.display();
    // The bounded, CRC-checked walk (`contactus_log::read`): any damage refuses the log, since a flipped
    // bit in a frame must not pass for a peak, and a partial calibration set is not used.
    let walker = walk_log(path).map_err(|e| {
        if e.contains("not a readable MCAP file") { format!("{shown}: not an MCAP log ({e})") } else { e }
    })?;
    // (robot time, |F_tared|, contact diagnostic) of every cycle record; (log time, peak) per
    // frame; log time -> robot time of every measurement.
    let mut cycles: Vec<(f64, f64, bool)> = Vec::new();
    let mut peaks: Vec<(u64, f64)> = Vec::new();
    let mut acquired: std::collections::BTreeMap<u64, f64> = std::collections::BTreeMap::new();
    for item in walker {
        let m = match item {
            Item::Message(m) => m,
            Item::Metadata(..) => continue,
            Item::Damage(d) => {
                return Err(format!(
                    "{shown}: the log is damaged ({d}) after {} frames; record the session again",
                    peaks.len()
                ));
            }
        };
        // Frames and their measurements are matched on the time they were made (the publish
        // time; the log time may be a later message's, `contactus_log::writer`).
        if &*m.topic == TOPIC_FRAME {
            let k = peaks.len();
            let peak = decode_frame(&m.data)
                .and_then(|f| image_peak(&f, rule.gate))
                .map_err(|e| format!("{shown}: frame {k}: {e}"))?;
            peaks.push((m.publish_time, peak));
        } else if &*m.topic == TOPIC_MEASUREMENT {
            if let Ok(meas) = decode_measurement(&m.data)
                && meas.t.is_finite()
            {
                acquired.entry(m.publish_time).or_insert(meas.t);
            }
        } else if &*m.topic == TOPIC_CYCLE
            && let Ok(c) = decode_cycle(&m.data)
            && c.t.is_finite()
            && c.o_f_tared.len() == 6
        {
            let f = c.o_f_tared.iter().take(3).map(|x| x * x).sum::<f64>().sqrt();
            cycles.push((c.t, f, c.contact));
        }
    }
    cycles.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = LoggedFrames { frames: peaks.len(), ..LoggedFrames::default() };
    for (k, (log_time, peak)) in peaks.into_iter().enumerate() {
        // A frame without its measurement (cut from the log) has no robot time: not used.
        let Some(&t) = acquired.get(&log_time) else { continue };
        let lo = cycles.partition_point(|c| c.0 < t - LABEL_WINDOW_S);
        let hi = cycles.partition_point(|c| c.0 <= t + LABEL_WINDOW_S);
        let near = cycles.get(lo..hi).unwrap_or(&[]);
        if near.is_empty() {
            continue;
        }
        let name = format!("{shown}: frame {k}");
        if near.iter().all(|&(_, f, c)| f < rule.air_force && (rule.force_only || !c)) {
            out.air.push((name, peak));
        } else if near.iter().all(|&(_, f, _)| f > rule.contact_force) {
            out.contact.push((name, peak));
        }
    }
    Ok(out)
}

/// The fan of the contact frames: detected on the union of their non-zero masks (an air
/// frame can be black inside its fan).
///
/// # Errors
/// A file does not read or decode, the sizes differ, or no fan is found.
pub fn detect_fan(files: &[PathBuf], spacing: Option<[f64; 2]>) -> Result<FanGeometry, String> {
    let mut mask: Vec<bool> = Vec::new();
    let mut size = None;
    for path in files {
        let name = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let bytes = read_image_file(path).map_err(|e| name(&e))?;
        let f = decode_image_limited(&bytes, MAX_ROWS, MAX_FAN_SIDE).map_err(|e| name(&e))?;
        match size {
            None => {
                size = Some((f.cols, f.rows));
                mask = vec![false; f.cols * f.rows];
            }
            Some(s) if s != (f.cols, f.rows) => {
                return Err(name(&format!(
                    "{}x{} differs from the first frame's {}x{}",
                    f.cols, f.rows, s.0, s.1
                )));
            }
            Some(_) => {}
        }
        let lit: Vec<bool> = match &f.pixels {
            Pixels::U8(p) => p.iter().map(|&v| v != 0).collect(),
            Pixels::U16(p) => p.iter().map(|&v| v != 0).collect(),
            Pixels::F32(p) => p.iter().map(|&v| v != 0.0).collect(),
        };
        for (m, l) in mask.iter_mut().zip(lit) {
            *m |= l;
        }
    }
    let (w, h) = size.ok_or("no contact frame")?;
    detect(&mask, w, h, spacing).map(|d| d.geometry).map_err(|e| format!("fan detection: {e}"))
}

/// Sets `image.mu_c` / `image.mu_leave` in the TOML text, keeping everything else.
///
/// # Errors
/// A message when the text is not TOML or `image` is not a table.
pub fn write_into(text: &str, t: &Thresholds, fan: Option<&FanGeometry>) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| e.to_string())?;
    let image = doc
        .entry("image")
        .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()))
        .as_table_like_mut()
        .ok_or("`image` is not a table")?;
    image.insert("mu_c", toml_edit::value(t.mu_c.round()));
    image.insert("mu_leave", toml_edit::value(t.mu_leave.round()));
    if let Some(g) = fan {
        let mut s = toml_edit::Table::new();
        let arr = |v: &[f64]| toml_edit::value(v.iter().copied().collect::<toml_edit::Array>());
        let r3 = |v: f64| (v * 1000.0).round() / 1000.0;
        s.insert("apex", arr(&g.apex.map(r3)));
        s.insert("spacing_mm", arr(&g.spacing_mm));
        s.insert("radius_start_mm", toml_edit::value(r3(g.radius_start_mm)));
        s.insert("radius_stop_mm", toml_edit::value(r3(g.radius_stop_mm)));
        s.insert("theta_start_deg", toml_edit::value(r3(g.theta_start_deg)));
        s.insert("theta_stop_deg", toml_edit::value(r3(g.theta_stop_deg)));
        image.insert("fan", toml_edit::Item::Table(s));
    }
    Ok(doc.to_string())
}

/// The two populations of `--log`, or a message saying why there are none.
///
/// # Errors
/// The forces of `rule` are not `0 < air <= contact` (the message starts with `--`); the log
/// does not read ([`logged_frames`]); it holds no frames, or none of one class.
pub fn from_log(path: &Path, rule: &LabelRule) -> Result<LoggedFrames, String> {
    if !(rule.air_force.is_finite() && rule.contact_force.is_finite() && 0.0 < rule.air_force)
        || rule.air_force > rule.contact_force
    {
        return Err(format!(
            "--air-force {} and --contact-force {} must be finite with 0 < air <= contact",
            rule.air_force, rule.contact_force
        ));
    }
    let got = logged_frames(path, rule)?;
    let shown = path.display();
    if got.frames == 0 {
        return Err(format!(
            "{shown}: the log holds no frames (/contactus/frame); record with [telemetry] frames_every >= 1"
        ));
    }
    let diag = if rule.force_only { "" } else { " and the loop's contact diagnostic out" };
    if got.air.is_empty() {
        return Err(format!(
            "{shown}: none of its {} frames is out of contact (|F| < {} N{diag} around the frame); \
             record the probe in air too{}",
            got.frames,
            rule.air_force,
            if rule.force_only {
                ""
            } else {
                ", or use --force-only if the run's mu_c was below the air peak"
            }
        ));
    }
    if got.contact.is_empty() {
        return Err(format!(
            "{shown}: none of its {} frames is in contact (|F| > {} N around the frame); record the probe pressed \
             onto tissue too",
            got.frames, rule.contact_force
        ));
    }
    Ok(got)
}

/// The thresholds of the two populations (name, peak) ([`thresholds`]).
///
/// # Errors
/// [`thresholds`]'s message, with the brightest air frame and the dimmest contact frame named
/// (it starts with `--margin` for a margin out of range).
pub fn calibrate(
    air: &[(String, f64)],
    contact: &[(String, f64)],
    margin: f64,
) -> Result<Thresholds, String> {
    let a: Vec<f64> = air.iter().map(|x| x.1).collect();
    let c: Vec<f64> = contact.iter().map(|x| x.1).collect();
    thresholds(&a, &c, margin).map_err(|e| {
        let name = |v: &[(String, f64)], max: bool| {
            let pick = if max {
                v.iter().max_by(|x, y| x.1.total_cmp(&y.1))
            } else {
                v.iter().min_by(|x, y| x.1.total_cmp(&y.1))
            };
            pick.map(|x| x.0.clone()).unwrap_or_default()
        };
        format!(
            "{e}; brightest air frame {}, dimmest contact frame {}",
            name(air, true),
            name(contact, false)
        )
    })
}

/// The printed result: a comment with the populations, the `[image]` table and, with a fan,
/// the `[image.fan]` table.
#[must_use]
pub fn report(air: usize, contact: usize, t: &Thresholds, fan: Option<&FanGeometry>) -> String {
    let mut report = String::new();
    let _ = writeln!(
        report,
        "# contactus calibrate: {} air frames (max peak {:.0}), {} contact frames (min peak {:.0})\n[image]\nmu_c = {:.0}\nmu_leave = {:.0}",
        air, t.air_max, contact, t.contact_min, t.mu_c, t.mu_leave
    );
    if let Some(g) = fan {
        let _ = writeln!(
            report,
            "[image.fan]\napex = [{:.3}, {:.3}]\nspacing_mm = [{}, {}]\nradius_start_mm = {:.3}\nradius_stop_mm = {:.3}\ntheta_start_deg = {:.3}\ntheta_stop_deg = {:.3}",
            g.apex[0],
            g.apex[1],
            g.spacing_mm[0],
            g.spacing_mm[1],
            g.radius_start_mm,
            g.radius_stop_mm,
            g.theta_start_deg,
            g.theta_stop_deg
        );
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thresholds_sit_in_the_gap_and_scale_with_the_gain() {
        let t = thresholds(&[100.0, 900.0], &[40_000.0, 90_000.0], 2.0).unwrap();
        assert!(t.air_max < t.mu_leave && t.mu_leave < t.mu_c && t.mu_c < t.contact_min, "{t:?}");
        // a gain of 3 on every frame scales both thresholds by 3
        let g = thresholds(&[300.0, 2700.0], &[120_000.0, 270_000.0], 2.0).unwrap();
        assert!((g.mu_c / t.mu_c - 3.0).abs() < 1e-12 && (g.mu_leave / t.mu_leave - 3.0).abs() < 1e-12);
    }

    #[test]
    fn overlapping_populations_and_bad_margins_are_refused() {
        assert!(thresholds(&[5000.0], &[8000.0], 2.0).unwrap_err().contains("not separable"));
        assert!(thresholds(&[1.0], &[8000.0], 0.5).is_err());
        assert!(thresholds(&[], &[8000.0], 2.0).is_err());
        assert!(thresholds(&[f64::NAN], &[8000.0], 2.0).is_err());
    }
}
