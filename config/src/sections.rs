//! The host's sections of a run configuration, as loaded: the probe mount, the robot and its
//! load, telemetry, the probe stream, the task's surface frame and the scan-converted input
//! (`[image.fan]`, read from its keys or from a PLUS device-set file). Their keys, units and
//! bounds are declared in `decl.rs`; the loader in `mod.rs` fills these structs through them.

use std::path::Path;

use contactus_core::Params;
use contactus_fr3::CollisionThresholds;
use serde::{Deserialize, Serialize};

use super::{ConfigError, RunConfig, decl, err};

pub use contactus_core::plan::Limits;

/// Probe mount in the flange frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mount {
    /// Origin of E in the flange frame, m.
    pub translation: [f64; 3],
    /// Roll, pitch, yaw of E in the flange frame, rad (`R = Rz(yaw) Ry(pitch) Rx(roll)`).
    pub rpy: [f64; 3],
}

impl Mount {
    /// `F_T_EE`, column-major 4x4.
    #[must_use]
    pub fn f_t_ee(&self) -> [f64; 16] {
        let [r, p, y] = self.rpy;
        let (sr, cr, sp, cp, sy, cy) = (r.sin(), r.cos(), p.sin(), p.cos(), y.sin(), y.cos());
        let m = [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ];
        let t = self.translation;
        [
            m[0][0], m[1][0], m[2][0], 0.0, m[0][1], m[1][1], m[2][1], 0.0, m[0][2], m[1][2], m[2][2], 0.0,
            t[0], t[1], t[2], 1.0,
        ]
    }
}

/// Robot options.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// Run the robot's automatic error recovery after a reflex.
    pub auto_recover: bool,
    /// franka-rs's low-pass cutoff on the torque command, Hz (1000 disables it).
    pub cutoff_hz: f64,
    /// franka-rs's client-side rate limiter.
    pub limit_rate: bool,
    /// Collision thresholds (see `contactus_fr3::CollisionThresholds`).
    pub lower_torque: [f64; 7],
    /// Upper joint torque thresholds, N m.
    pub upper_torque: [f64; 7],
    /// Lower Cartesian thresholds, N and N m.
    pub lower_force: [f64; 6],
    /// Upper Cartesian thresholds, N and N m.
    pub upper_force: [f64; 6],
    /// The load beyond Desk's end effector (probe and holder), set at connect; unset: the
    /// robot's load is left as it is.
    pub load: Option<LoadSection>,
}

/// `[robot.load]`: the probe and its holder as the FCI's `setLoad` takes them.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSection {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the flange frame, m.
    #[serde(default)]
    pub com: [f64; 3],
    /// Inertia about the centre of mass, kg m^2, 3x3 column-major (default zero: a point
    /// mass).
    #[serde(default)]
    pub inertia: [f64; 9],
}

impl LoadSection {
    /// A section before its keys are read: `mass` is required, the rest default to zero.
    pub const UNSET: Self = Self { mass: f64::NAN, com: [0.0; 3], inertia: [0.0; 9] };

    /// As the core's load.
    #[must_use]
    pub fn load(&self) -> contactus_core::preflight::Load {
        contactus_core::preflight::Load { mass: self.mass, com: self.com, inertia: self.inertia }
    }
}

impl Default for RobotSection {
    fn default() -> Self {
        let c = CollisionThresholds::default();
        Self {
            auto_recover: false,
            cutoff_hz: 100.0,
            limit_rate: false,
            lower_torque: c.lower_torque,
            upper_torque: c.upper_torque,
            lower_force: c.lower_force,
            upper_force: c.upper_force,
            load: None,
        }
    }
}

impl RobotSection {
    /// The collision thresholds.
    #[must_use]
    pub fn collision(&self) -> CollisionThresholds {
        CollisionThresholds {
            lower_torque: self.lower_torque,
            upper_torque: self.upper_torque,
            lower_force: self.lower_force,
            upper_force: self.upper_force,
        }
    }
}

/// Telemetry options.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetrySection {
    /// Write one cycle record every `decimation` cycles (1 = every cycle).
    pub decimation: u32,
    /// What a failed log write (a full disk, a file-size limit) does to the motion.
    pub on_write_error: OnWriteError,
    /// Log every k-th probe frame as an image (`/contactus/frame`, foxglove.RawImage); 0 logs
    /// none. Default 1 (every frame).
    pub frames_every: u32,
}

impl Default for TelemetrySection {
    fn default() -> Self {
        Self { decimation: 10, on_write_error: OnWriteError::Stop, frames_every: 1 }
    }
}

/// The reaction to a failed log write. Either way the log keeps what was written before the
/// failure (readable up to its last complete chunk), nothing more is written to it, the error
/// is printed at once, and the run exits with status 1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OnWriteError {
    /// Stop the motion as Ctrl-C does (torques ramped to zero): an unrecorded scan is not a
    /// measurement. The default.
    #[default]
    Stop,
    /// Go on with the motion unrecorded.
    Continue,
}

contactus_core::named!(OnWriteError { Stop => "stop", Continue => "continue" });

/// Which clock stamps a probe frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Timestamps {
    /// Arrival time at this host (always usable; includes the network latency).
    #[default]
    Arrival,
    /// The sender's message timestamp (only with synchronised clocks); arrival time when 0.
    Message,
}

contactus_core::named!(Timestamps { Arrival => "arrival", Message => "message" });

/// Where the experiment protocols (`--task approach|localize|static|scan`) run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskSection {
    /// Origin of the surface frame S in O, m: the surface point under the probe's lowest arc
    /// point. Unset: the probe starts 5 mm above a horizontal surface (the protocols' hover).
    pub surface_origin: Option<[f64; 3]>,
}

/// Probe stream options.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct StreamSection {
    /// Frame time source.
    pub timestamps: Timestamps,
    /// Largest number of rows (axial samples) a frame file may declare; checked on the header
    /// before anything is decoded (a cap against decompression bombs).
    pub max_rows: usize,
    /// OpenIGTLink: send a version-2 `STATUS` on connect so PLUS answers in version 2 with
    /// metadata (`contactus_igtl::status`); off for a server that cannot skip it.
    pub igtl_hello: bool,
}

impl Default for StreamSection {
    fn default() -> Self {
        Self {
            timestamps: Timestamps::default(),
            max_rows: contactus_images::image_io::MAX_ROWS,
            igtl_hello: true,
        }
    }
}

/// A spacing given as one number (square pixels) or `[along a row, down a column]`, mm.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum SpacingValue {
    /// Square pixels.
    One(f64),
    /// `[x, z]`.
    Two([f64; 2]),
}

impl Default for SpacingValue {
    /// Square pixels of 1 mm (a starting value that the loader overwrites with the file's).
    fn default() -> Self {
        SpacingValue::One(1.0)
    }
}

impl SpacingValue {
    /// `[x, z]`, mm per pixel.
    #[must_use]
    pub fn xz(self) -> [f64; 2] {
        match self {
            SpacingValue::One(s) => [s, s],
            SpacingValue::Two(s) => s,
        }
    }
}

fn default_lines() -> usize {
    contactus_images::fan::DEFAULT_LINES
}

fn default_samples() -> usize {
    contactus_images::fan::DEFAULT_SAMPLES
}

/// `[image.fan]`: the probe stream (OpenIGTLink or a replay directory) sends scan-converted
/// fan images, resampled to `lines x samples` scan lines before the core sees them. Keys,
/// units and frames as in [`contactus_images::fan::FanGeometry`]; PLUS's keys map onto them
/// as tabled in [`contactus_images::fan`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FanSection {
    /// Apex `[column, row]`, pixels.
    pub apex: [f64; 2],
    /// mm per pixel; unset: the stream's (the OpenIGTLink IMAGE header's or its metadata's,
    /// when physical), taken at the first frame.
    #[serde(default)]
    pub spacing_mm: Option<SpacingValue>,
    /// Radius of the first sample, mm.
    pub radius_start_mm: f64,
    /// Radius of the last sample, mm.
    pub radius_stop_mm: f64,
    /// Angle of scan line 0, degrees.
    pub theta_start_deg: f64,
    /// Angle of the last scan line, degrees.
    pub theta_stop_deg: f64,
    /// Output scan lines `N`.
    #[serde(default = "default_lines")]
    pub lines: usize,
    /// Output samples per line `M`.
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// The fan image's width, pixels; unset: the first frame's.
    #[serde(default)]
    pub width: Option<usize>,
    /// The fan image's height, pixels; unset: the first frame's.
    #[serde(default)]
    pub height: Option<usize>,
}

impl FanSection {
    /// A section before its keys are read: the geometry keys are required (or `plus`), the
    /// output size defaults to 128 x 512.
    pub const UNSET: Self = Self {
        apex: [f64::NAN; 2],
        spacing_mm: None,
        radius_start_mm: f64::NAN,
        radius_stop_mm: f64::NAN,
        theta_start_deg: f64::NAN,
        theta_stop_deg: f64::NAN,
        lines: contactus_images::fan::DEFAULT_LINES,
        samples: contactus_images::fan::DEFAULT_SAMPLES,
        width: None,
        height: None,
    };

    /// The geometry; its spacing is NaN (refused by every check) when `spacing_mm` is unset
    /// and the stream has not given one ([`FanSection::geometry_with_spacing`]).
    #[must_use]
    pub fn geometry(&self) -> contactus_images::fan::FanGeometry {
        self.geometry_with_spacing(self.spacing_mm.map_or([f64::NAN; 2], SpacingValue::xz))
    }

    /// The geometry with `spacing` (mm per pixel) in place of `spacing_mm`.
    #[must_use]
    pub fn geometry_with_spacing(&self, spacing: [f64; 2]) -> contactus_images::fan::FanGeometry {
        contactus_images::fan::FanGeometry {
            apex: self.apex,
            spacing_mm: spacing,
            radius_start_mm: self.radius_start_mm,
            radius_stop_mm: self.radius_stop_mm,
            theta_start_deg: self.theta_start_deg,
            theta_stop_deg: self.theta_stop_deg,
        }
    }
}

pub use contactus_images::fan::FAN_SPAN_TOLERANCE;

/// Reads the PLUS device-set configuration `image.fan.plus` names (relative to the run
/// configuration's folder), checks it against `probe.span` and puts its geometry and image
/// size into `fan`; errors name `image.fan.plus`, the PLUS file and its key.
fn read_plus_fan(plus: &Path, fan: &mut FanSection, params: &Params, base: &Path) -> Result<(), ConfigError> {
    let key = "image.fan.plus";
    let path = base.join(plus);
    let read = contactus_images::plus::read(&path).map_err(|e| err(key, e.to_string()))?;
    read.check_span(params.probe.span)
        .map_err(|e| err(key, format!("PLUS configuration {}: {e}", path.display())))?;
    let g = read.geometry;
    *fan = FanSection {
        apex: g.apex,
        spacing_mm: Some(SpacingValue::Two(g.spacing_mm)),
        radius_start_mm: g.radius_start_mm,
        radius_stop_mm: g.radius_stop_mm,
        theta_start_deg: g.theta_start_deg,
        theta_stop_deg: g.theta_stop_deg,
        width: Some(read.width),
        height: Some(read.height),
        ..*fan
    };
    contactus_images::fan::FanTable::new(&g, read.width, read.height, fan.lines, fan.samples)
        .map_err(|e| err(key, format!("PLUS configuration {}: {e}", path.display())))?;
    Ok(())
}

/// Checks `[image.fan]` as a whole (its keys passed their declarations): the required keys,
/// the geometry, its span against `probe.span` and its fit in the image; with `plus`, reads
/// the PLUS file instead.
pub(super) fn check_fan(c: &mut RunConfig, given: &[String], base: &Path) -> Result<(), ConfigError> {
    let key = "image.fan";
    let Some(fan) = c.fan.as_mut() else { return Ok(()) };
    let has = |k: &str| given.iter().any(|g| g == k);
    if let Some(plus) = &c.fan_plus {
        if decl::FAN_GEOMETRY_KEYS.iter().any(|k| has(k)) {
            return Err(err(
                key,
                "with plus = \"FILE\" the geometry comes from the PLUS file: only lines and samples may be given beside it",
            ));
        }
        return read_plus_fan(plus, fan, &c.params, base);
    }
    if let Some(missing) = decl::FAN_REQUIRED_KEYS.iter().find(|k| !has(k)) {
        return Err(err(*missing, "required in [image.fan] (or give image.fan.plus, a PLUS file)"));
    }
    // Without spacing_mm the stream's spacing fills it at the first frame: the rest is checked
    // now (with unit spacing), the fit of the fan in the image then.
    let g = fan.geometry_with_spacing(fan.spacing_mm.map_or([1.0; 2], SpacingValue::xz));
    g.validate().map_err(|e| err(key, e.to_string()))?;
    if (g.span() - c.params.probe.span).abs() > FAN_SPAN_TOLERANCE {
        return Err(err(
            key,
            format!(
                "theta_stop_deg - theta_start_deg = {} deg but probe.span = {} deg: the core spreads the scan lines over probe.span, so they must agree; set probe.span = {:.6} (rad) or correct the angles",
                g.theta_stop_deg - g.theta_start_deg,
                c.params.probe.span.to_degrees(),
                g.span()
            ),
        ));
    }
    match (fan.width, fan.height) {
        (None, None) => {}
        (Some(w), Some(h)) if fan.spacing_mm.is_some() => {
            contactus_images::fan::FanTable::new(&g, w, h, fan.lines, fan.samples)
                .map_err(|e| err(key, e.to_string()))?;
        }
        (Some(w), Some(h)) => g.validate_for(w, h).map_err(|e| err(key, e.to_string()))?,
        _ => {
            return Err(err(
                key,
                "give both width and height, or neither (the first frame's size is then used)",
            ));
        }
    }
    Ok(())
}
