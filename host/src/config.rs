//! Run configuration in TOML: every core parameter (a preset, the paper's by default, with the
//! file's keys over it), the probe mount, the surface point file for the potential contact
//! point, limits, robot options, telemetry, the probe stream, the task's surface frame and
//! scan-converted input.
//!
//! ```toml
//! preset = "paper"   # or "contactus"; the core keys below override it
//! [image]            # core sections: keys as declared in contactus_core::config::PARAMS
//! mu_c = 2000.0
//! localizer = "parabola"
//! [law]
//! stiffness = [1500, 1500, 1500, 100, 100, 100]
//! [mount]            # the host's sections: keys as declared in HOST_PARAMS (config/decl.rs)
//! translation = [0.0, 0.0, 0.107]
//! [surface]
//! points = "surface.xyz"          # relative to this file
//! [robot.load]
//! mass = 0.4
//! [task]
//! surface_origin = [0.55, 0.0, 0.52]
//! [image.fan]
//! plus = "PlusDeviceSet.xml"      # or the geometry keys: apex, radius_start_mm, …
//! ```
//!
//! Everything is optional. Each key is read through its declaration (`contactus_core::param`):
//! an undeclared section or key, a value of the wrong kind or length, a non-finite number and
//! a value outside its bounds (per element) are errors that name the key (`law.stiffness`);
//! then the relations between keys are checked (`Params::validate`, the workspace box, the
//! collision thresholds, the load, the fan). [`config_toml`] prints a configuration that
//! loads back to itself; [`parameter_table`] is the README's table. Units and frames are in
//! each declaration: O is the robot base, F the flange, E the probe mount.

use std::fmt;
use std::path::{Path, PathBuf};

use contactus_core::Params;
use contactus_core::config::{Mode, PARAMS, RELATIONS};
use contactus_core::param::{Kind, MAX_ELEMENTS, Named, Param, Value as ParamValue};
use contactus_fr3::CollisionThresholds;
use serde::{Deserialize, Serialize};
use toml::{Table, Value};

mod decl;
mod print;

pub use decl::{HOST_PARAMS, REACH_MAX, REACH_MIN};
pub use print::{config_toml, defaults_toml, parameter_table};

/// Largest surface point set (the controller's capacity).
pub const SURFACE_CAPACITY: usize = 1024;

/// A configuration error, naming the key (or the file).
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted key (`law.stiffness`), or empty for file-level errors.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            f.write_str(&self.message)
        } else {
            write!(f, "{}: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for ConfigError {}

fn err(key: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError { key: key.into(), message: message.into() }
}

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
        Self { timestamps: Timestamps::default(), max_rows: crate::image_io::MAX_ROWS, igtl_hello: true }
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
    crate::fan::DEFAULT_LINES
}

fn default_samples() -> usize {
    crate::fan::DEFAULT_SAMPLES
}

/// `[image.fan]`: the probe stream (OpenIGTLink or a replay directory) sends scan-converted
/// fan images, resampled to `lines x samples` scan lines before the core sees them. Keys,
/// units and frames as in [`crate::fan::FanGeometry`]; PLUS's keys map onto them as tabled
/// in [`crate::fan`].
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
        lines: crate::fan::DEFAULT_LINES,
        samples: crate::fan::DEFAULT_SAMPLES,
        width: None,
        height: None,
    };

    /// The geometry; its spacing is NaN (refused by every check) when `spacing_mm` is unset
    /// and the stream has not given one ([`FanSection::geometry_with_spacing`]).
    #[must_use]
    pub fn geometry(&self) -> crate::fan::FanGeometry {
        self.geometry_with_spacing(self.spacing_mm.map_or([f64::NAN; 2], SpacingValue::xz))
    }

    /// The geometry with `spacing` (mm per pixel) in place of `spacing_mm`.
    #[must_use]
    pub fn geometry_with_spacing(&self, spacing: [f64; 2]) -> crate::fan::FanGeometry {
        crate::fan::FanGeometry {
            apex: self.apex,
            spacing_mm: spacing,
            radius_start_mm: self.radius_start_mm,
            radius_stop_mm: self.radius_stop_mm,
            theta_start_deg: self.theta_start_deg,
            theta_stop_deg: self.theta_stop_deg,
        }
    }
}

/// Largest difference between the fan's angular span and `probe.span`, rad (0.05 deg).
pub const FAN_SPAN_TOLERANCE: f64 = 0.05 * std::f64::consts::PI / 180.0;

/// Reads the PLUS device-set configuration `image.fan.plus` names (relative to the run
/// configuration's folder), checks it against `probe.span` and puts its geometry and image
/// size into `fan`; errors name `image.fan.plus`, the PLUS file and its key.
fn read_plus_fan(plus: &Path, fan: &mut FanSection, params: &Params, base: &Path) -> Result<(), ConfigError> {
    let key = "image.fan.plus";
    let path = base.join(plus);
    let read = crate::plus::read(&path).map_err(|e| err(key, e.to_string()))?;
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
    crate::fan::FanTable::new(&g, read.width, read.height, fan.lines, fan.samples)
        .map_err(|e| err(key, format!("PLUS configuration {}: {e}", path.display())))?;
    Ok(())
}

/// Checks `[image.fan]` as a whole (its keys passed their declarations): the required keys,
/// the geometry, its span against `probe.span` and its fit in the image; with `plus`, reads
/// the PLUS file instead.
fn check_fan(c: &mut RunConfig, given: &[String], base: &Path) -> Result<(), ConfigError> {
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
            crate::fan::FanTable::new(&g, w, h, fan.lines, fan.samples)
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

/// The core preset a run configuration starts from (`preset = "…"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Preset {
    /// [`Params::paper`]: the method as published. The default.
    #[default]
    Paper,
    /// [`Params::contactus`]: with the options that measured better (`docs/design.md`
    /// "Beyond the paper").
    Contactus,
}

contactus_core::named!(Preset { Paper => "paper", Contactus => "contactus" });

impl Preset {
    /// The preset's core parameters.
    #[must_use]
    pub const fn params(self) -> Params {
        match self {
            Preset::Paper => Params::paper(),
            Preset::Contactus => Params::contactus(),
        }
    }
}

/// A loaded, validated run configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// The preset the core parameters started from.
    pub preset: Preset,
    /// Core parameters (validated).
    pub params: Params,
    /// Probe mount.
    pub mount: Mount,
    /// The surface point file (`surface.points`, as written: relative to the configuration's
    /// folder), if any.
    pub surface_points: Option<PathBuf>,
    /// Surface points for the potential contact point, O, m (possibly empty), read from
    /// `surface_points`.
    pub surface: Vec<[f64; 3]>,
    /// Limits.
    pub limits: Limits,
    /// Robot options.
    pub robot: RobotSection,
    /// Telemetry options.
    pub telemetry: TelemetrySection,
    /// Probe stream options.
    pub stream: StreamSection,
    /// Where the experiment protocols run.
    pub task: TaskSection,
    /// Scan-converted input (`[image.fan]`); `None`: the stream sends scan-line frames.
    pub fan: Option<FanSection>,
    /// The PLUS file the fan's geometry came from (`image.fan.plus`, as written), if any.
    pub fan_plus: Option<PathBuf>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self::of_preset(Preset::Paper)
    }
}

impl RunConfig {
    /// The defaults with the core parameters of `preset`.
    #[must_use]
    pub fn of_preset(preset: Preset) -> Self {
        Self {
            preset,
            params: preset.params(),
            mount: Mount::default(),
            surface_points: None,
            surface: Vec::new(),
            limits: Limits::default(),
            robot: RobotSection::default(),
            telemetry: TelemetrySection::default(),
            stream: StreamSection::default(),
            task: TaskSection::default(),
            fan: None,
            fan_plus: None,
        }
    }
}

/// Largest configuration file read, bytes.
pub const MAX_CONFIG_FILE: u64 = 1 << 20;

/// Loads a configuration file (`None`: the defaults), at most [`MAX_CONFIG_FILE`] bytes.
///
/// # Errors
/// [`ConfigError`] naming the key, or the file when it cannot be read or parsed.
pub fn load(path: Option<&Path>) -> Result<RunConfig, ConfigError> {
    let Some(path) = path else { return Ok(RunConfig::default()) };
    let (bytes, _) = crate::image_io::read_bounded(path, MAX_CONFIG_FILE)
        .map_err(|e| err("", format!("cannot read {}: {e}", path.display())))?;
    if bytes.len() as u64 > MAX_CONFIG_FILE {
        return Err(err(
            "",
            format!(
                "{}: larger than {} KiB, not a configuration file",
                path.display(),
                MAX_CONFIG_FILE >> 10
            ),
        ));
    }
    let text =
        String::from_utf8(bytes).map_err(|_| err("", format!("{}: not UTF-8 text", path.display())))?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse(&text, base)
        .map_err(|e| if e.key.is_empty() { err("", format!("{}: {}", path.display(), e.message)) } else { e })
}

/// Is `name` declared, or a table holding declared keys (`"image"`, `"robot.load"`)?
fn declared(name: &str) -> (bool, bool) {
    let names = || PARAMS.iter().map(|p| p.name).chain(HOST_PARAMS.iter().map(|p| p.name));
    let key = names().any(|n| n == name);
    let table =
        names().any(|n| n.len() > name.len() && n.starts_with(name) && n[name.len()..].starts_with('.'));
    (key, table)
}

/// Every value of the file with its dotted key; an undeclared key or section is an error
/// naming it.
fn leaves(table: &Table, prefix: &str, out: &mut Vec<(String, Value)>) -> Result<(), ConfigError> {
    for (k, v) in table {
        let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match (declared(&name), v) {
            ((true, _), _) => out.push((name, v.clone())),
            ((false, true), Value::Table(t)) => leaves(t, &name, out)?,
            ((false, true), _) => return Err(err(name, "expected a table")),
            ((false, false), Value::Table(_)) => {
                return Err(err(name.clone(), format!("unknown section [{name}]")));
            }
            ((false, false), _) => return Err(err(name, "unknown key")),
        }
    }
    Ok(())
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Float(_) => "a number",
        Value::Integer(_) => "an integer",
        Value::Boolean(_) => "true or false",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
        Value::Datetime(_) => "a date",
    }
}

fn number(key: &str, v: &Value) -> Result<f64, ConfigError> {
    match v {
        Value::Float(f) => Ok(*f),
        Value::Integer(i) => Ok(*i as f64),
        other => Err(err(key, format!("expected a number, got {}", type_name(other)))),
    }
}

/// The file's value as a value of the declared kind (`buf` holds a vector's elements).
fn convert<'a>(
    key: &str,
    kind: Kind,
    v: &'a Value,
    buf: &'a mut [f64; MAX_ELEMENTS],
) -> Result<ParamValue<'a>, ConfigError> {
    Ok(match (kind, v) {
        (Kind::Number, v) => ParamValue::Number(number(key, v)?),
        (Kind::NumberOrVector(_), Value::Float(_) | Value::Integer(_)) => ParamValue::Number(number(key, v)?),
        (Kind::Integer, Value::Integer(i)) => match u64::try_from(*i) {
            Ok(i) => ParamValue::Integer(i),
            Err(_) => return Err(err(key, format!("value out of range: {i} is negative"))),
        },
        (Kind::Integer, other) => {
            return Err(err(key, format!("expected an integer, got {}", type_name(other))));
        }
        (Kind::Vector(n) | Kind::NumberOrVector(n), Value::Array(a)) => {
            if a.len() != n {
                return Err(err(key, format!("expected {n} numbers, got {}", a.len())));
            }
            for (slot, x) in buf.iter_mut().zip(a) {
                *slot = number(key, x)?;
            }
            ParamValue::Vector(buf.get(..n).unwrap_or(&[]))
        }
        (Kind::Vector(n), other) => {
            return Err(err(key, format!("expected an array of {n} numbers, got {}", type_name(other))));
        }
        (Kind::NumberOrVector(n), other) => {
            return Err(err(key, format!("expected a number or {n} numbers, got {}", type_name(other))));
        }
        (Kind::Bool, Value::Boolean(b)) => ParamValue::Bool(*b),
        (Kind::Enum(names), Value::String(s)) => match names
            .iter()
            .position(|n| n.eq_ignore_ascii_case(s.trim()))
        {
            Some(i) => ParamValue::Enum(i),
            None => return Err(err(key, format!("unknown value {s:?}: expected {}", print::one_of(names)))),
        },
        (Kind::Path, Value::String(s)) => ParamValue::Text(s),
        (Kind::Bool, other) => {
            return Err(err(key, format!("expected true or false, got {}", type_name(other))));
        }
        (Kind::Enum(names), other) => {
            return Err(err(key, format!("expected {}, got {}", print::one_of(names), type_name(other))));
        }
        (_, other) => return Err(err(key, format!("expected a string, got {}", type_name(other)))),
    })
}

/// Applies the file's value of `spec`, if it gives one, to `target`.
fn apply<T>(spec: &Param<T>, leaves: &[(String, Value)], target: &mut T) -> Result<(), ConfigError> {
    let Some((key, v)) = leaves.iter().find(|(k, _)| k == spec.name) else { return Ok(()) };
    let mut buf = [0.0; MAX_ELEMENTS];
    let value = convert(key, spec.kind, v, &mut buf)?;
    spec.check(value).map_err(|e| err(key.as_str(), spec.explain(e).to_string()))?;
    (spec.set)(target, value);
    Ok(())
}

/// Parses configuration text; relative paths resolve against `base`.
///
/// Every key is read through its declaration ([`PARAMS`], [`HOST_PARAMS`]): kind, length and
/// bounds per element; then the relations between keys (`Params::validate`, the workspace
/// box, the collision thresholds, the load, the fan) and the surface file.
///
/// # Errors
/// [`ConfigError`] naming the key.
pub fn parse(text: &str, base: &Path) -> Result<RunConfig, ConfigError> {
    let user: Table = text.parse().map_err(|e: toml::de::Error| err("", format!("bad TOML: {e}")))?;
    let mut given = Vec::new();
    leaves(&user, "", &mut given)?;
    let mut c = RunConfig::default();
    // The preset first: the core keys override it.
    let (preset, host) = HOST_PARAMS.split_first().ok_or_else(|| err("", "internal: no declarations"))?;
    apply(preset, &given, &mut c)?;
    c.params = c.preset.params();
    for spec in PARAMS {
        apply(spec, &given, &mut c.params)?;
    }
    for spec in host {
        apply(spec, &given, &mut c)?;
    }
    c.params.validate().map_err(|e| match e {
        contactus_core::Error::InvalidParameter(id) => err(
            id.name(),
            RELATIONS.iter().find(|(r, _)| *r == id).map_or("value out of range", |(_, says)| *says),
        ),
        other => err("", format!("{other}")),
    })?;
    let keys: Vec<String> = given.into_iter().map(|(k, _)| k).collect();
    check_relations(&c, &keys)?;
    check_fan(&mut c, &keys, base)?;
    if let Some(points) = &c.surface_points {
        c.surface = read_points(&base.join(points))?;
    }
    Ok(c)
}

/// The relations between the host's keys (each key passed its own bounds).
fn check_relations(c: &RunConfig, given: &[String]) -> Result<(), ConfigError> {
    let l = &c.limits;
    if (0..3).any(|i| l.workspace_min.get(i) >= l.workspace_max.get(i)) {
        return Err(err("limits.workspace_max", "must be above limits.workspace_min on every axis"));
    }
    let r = &c.robot;
    for (key, lo, hi) in [
        ("robot.upper_torque", &r.lower_torque[..], &r.upper_torque[..]),
        ("robot.upper_force", &r.lower_force[..], &r.upper_force[..]),
    ] {
        if lo.iter().zip(hi).any(|(l, h)| l > h) {
            return Err(err(key, "must be at or above the lower threshold of every element"));
        }
    }
    if let Some(load) = &c.robot.load {
        if !given.iter().any(|k| k == "robot.load.mass") {
            return Err(err("robot.load.mass", "required in [robot.load]"));
        }
        contactus_core::preflight::check_load(&load.load()).map_err(|e| err("robot.load", e.to_string()))?;
    }
    Ok(())
}

/// The core preset of a name: `paper` (`Params::paper`, the method as published, the
/// default) or `contactus` (`Params::contactus`, with the options that measured better;
/// `docs/design.md` "Beyond the paper").
#[must_use]
pub fn preset_named(name: &str) -> Option<Params> {
    Preset::from_name(name).map(Preset::params)
}

/// Reads a surface point file: `x y z` (m, in O) per line, `#` comments, blank lines ignored.
///
/// # Errors
/// The file and line of the first bad line; more than [`SURFACE_CAPACITY`] points.
pub fn read_points(path: &Path) -> Result<Vec<[f64; 3]>, ConfigError> {
    let key = "surface.points";
    // Bounded: 1024 points of three numbers fit in far less; a device such as /dev/zero
    // named by mistake must not hang or exhaust memory.
    const MAX_SURFACE_FILE: u64 = 4 << 20;
    let (bytes, _) = crate::image_io::read_bounded(path, MAX_SURFACE_FILE)
        .map_err(|e| err(key, format!("cannot read {}: {e}", path.display())))?;
    if bytes.len() as u64 > MAX_SURFACE_FILE {
        return Err(err(key, format!("{} is larger than {MAX_SURFACE_FILE} bytes", path.display())));
    }
    let text =
        String::from_utf8(bytes).map_err(|_| err(key, format!("{} is not UTF-8 text", path.display())))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| err(key, format!("{}:{}: not a number", path.display(), n + 1)))?;
        match v[..] {
            [x, y, z] if x.is_finite() && y.is_finite() && z.is_finite() => out.push([x, y, z]),
            _ => {
                return Err(err(
                    key,
                    format!("{}:{}: expected three finite numbers `x y z`", path.display(), n + 1),
                ));
            }
        }
        if out.len() > SURFACE_CAPACITY {
            return Err(err(key, format!("more than {SURFACE_CAPACITY} points")));
        }
    }
    Ok(out)
}

/// Overrides the mode from the command line.
pub fn set_mode(cfg: &mut RunConfig, mode: Mode) {
    cfg.params.law.mode = mode;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str) -> Result<RunConfig, ConfigError> {
        parse(text, Path::new("."))
    }

    #[test]
    fn an_empty_file_is_the_paper_preset_with_default_limits() {
        let c = p("").unwrap();
        assert_eq!(c, RunConfig::default());
        assert_eq!(c.params, Params::paper());
    }

    #[test]
    fn a_printed_configuration_parses_back_to_itself() {
        let c = parse(
            "preset = \"contactus\"\n[law]\nforce_target = 12.0\n[telemetry]\ndecimation = 5\n",
            Path::new("."),
        )
        .unwrap();
        let back = parse(&config_toml(&c), Path::new(".")).unwrap();
        assert_eq!(back, c);
        assert_ne!(back, RunConfig::default());
    }

    #[test]
    fn a_named_preset_is_the_base_and_keys_still_override_it() {
        let c = parse("preset = \"contactus\"\n", Path::new(".")).unwrap();
        assert_eq!(c.params, Params::contactus());
        let c = parse("preset = \"contactus\"\n[law]\nforce_target = 12.0\n", Path::new(".")).unwrap();
        assert_eq!(c.params.law.force_target, 12.0);
        assert_eq!(c.params.law.friction_coulomb, Params::contactus().law.friction_coulomb);
        let e = parse("preset = \"fast\"\n", Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("preset") && e.to_string().contains("contactus"), "{e}");
        assert!(parse("preset = 3\n", Path::new(".")).is_err());
    }

    #[test]
    fn core_keys_override_the_preset_one_by_one() {
        let c = p(
            "[image]\nmu_c = 3000\n[law]\nmode = \"baseline\"\nstiffness = [1000, 1000, 1000, 50, 50, 50]\n",
        )
        .unwrap();
        assert_eq!(c.params.image.mu_c, 3000.0);
        assert_eq!(c.params.image.mu_leave, 2000.0);
        assert_eq!(c.params.law.mode, Mode::Baseline);
        assert_eq!(c.params.law.stiffness[5], 50.0);
    }

    #[test]
    fn a_load_is_read_in_flange_units_and_an_implausible_one_names_robot_load() {
        let c = p("[robot.load]\nmass = 0.4\ncom = [0.0, 0.0, 0.06]\n").unwrap();
        assert_eq!(
            c.robot.load.map(|l| l.load()),
            Some(contactus_core::preflight::Load { mass: 0.4, com: [0.0, 0.0, 0.06], inertia: [0.0; 9] })
        );
        assert_eq!(p("").unwrap().robot.load, None);
        for (toml, key, says) in [
            ("mass = 4.0", "robot.load.mass", "outside 0 ..= 3 kg"),
            ("mass = 0.4\ncom = [0.0, 0.0, 60.0]", "robot.load.com", "element 3 of 3 is 60"),
            ("mass = 0.4\ncom = [0.25, 0.25, 0.0]", "robot.load", "from the flange"),
            ("mass = 0.4\ninertia = [1e-3, 0, 0, 0, 1e-3, 0, 0, 0, 3e-3]", "robot.load", "not a body's"),
        ] {
            let e = p(&format!("[robot.load]\n{toml}\n")).unwrap_err();
            assert_eq!(e.key, key, "{toml}");
            assert!(e.message.contains(says), "{toml}: {e}");
        }
        let e = p("[robot.load]\ncom = [0.0, 0.0, 0.06]\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.message.as_str()), ("robot.load.mass", "required in [robot.load]"));
    }

    #[test]
    fn unknown_keys_and_sections_are_errors_naming_the_key() {
        assert_eq!(p("[image]\nmu_cc = 1.0\n").unwrap_err().key, "image.mu_cc");
        let e = p("[imaging]\nmu_c = 1.0\n").unwrap_err();
        assert!(e.to_string().contains("imaging"), "{e}");
        let e = p("[limits]\nmax_sped = 1.0\n").unwrap_err();
        assert!(e.to_string().contains("max_sped"), "{e}");
    }

    #[test]
    fn out_of_range_and_mistyped_values_name_the_key() {
        let e = p("[law]\nstiffness = [1500, 1500, 1e9, 100, 100, 100]\n").unwrap_err();
        assert_eq!(e.key, "law.stiffness");
        assert!(e.message.contains("out of range"), "{e}");
        assert_eq!(p("[law]\nstiffness = [1, 2]\n").unwrap_err().key, "law.stiffness");
        assert_eq!(p("[tare]\nwindow = 10.5\n").unwrap_err().key, "tare.window");
        let e = p("[law]\nmode = \"fast\"\n").unwrap_err();
        assert_eq!(e.key, "law.mode");
        assert!(e.message.contains("proposed") && e.message.contains("baseline"), "{e}");
        assert_eq!(
            p("[image]\nlocalizer = \"edges\"\n").unwrap().params.image.localizer,
            contactus_core::config::Localizer::Edges
        );
        let onset = p("[image]\nlocalizer = \"onset\"\nonset_contrast_db = 25.0\n").unwrap().params.image;
        assert_eq!(onset.localizer, contactus_core::config::Localizer::Onset);
        assert_eq!((onset.onset_contrast_db, onset.onset_run), (25.0, 0.25));
        assert_eq!(p("[image]\nonset_top = 2.0\n").unwrap_err().key, "image.onset_top");
        assert_eq!(p("[safety]\ndtau_max = 5.0\n").unwrap_err().key, "safety.dtau_max");
        assert_eq!(p("[limits]\nmax_speed = -1.0\n").unwrap_err().key, "limits.max_speed");
        assert_eq!(p("[limits]\nrest_force_max = 0.0\n").unwrap_err().key, "limits.rest_force_max");
        assert_eq!(p("[telemetry]\ndecimation = 0\n").unwrap_err().key, "telemetry.decimation");
    }

    #[test]
    fn the_mount_rotation_is_roll_pitch_yaw_and_column_major() {
        let m = Mount { translation: [0.0, 0.0, 0.1], rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_2] };
        let t = m.f_t_ee();
        // x_E = y_F: first column (0, 1, 0).
        assert!((t[0]).abs() < 1e-12 && (t[1] - 1.0).abs() < 1e-12);
        assert_eq!(t[14], 0.1);
    }

    #[test]
    fn the_printed_defaults_name_every_parameter_and_parse_back_to_the_defaults() {
        let text = defaults_toml();
        for p in PARAMS {
            let key = p.name.rsplit('.').next().unwrap();
            assert!(text.contains(&format!("\n{key} = ")), "{} missing", p.name);
        }
        assert_eq!(p(&text).unwrap(), RunConfig::default());
    }

    const FAN: &str = "[image.fan]\napex = [319.5, -150.0]\nspacing_mm = 0.3\nradius_start_mm = 50\n\
                       radius_stop_mm = 150.0\ntheta_start_deg = -24.0\ntheta_stop_deg = 24.0\n";

    #[test]
    fn a_fan_section_is_read_beside_the_image_parameters_with_default_output_size() {
        let c = p(&format!("[image]\nmu_c = 3000\n{FAN}")).unwrap();
        assert_eq!(c.params.image.mu_c, 3000.0);
        let fan = c.fan.unwrap();
        assert_eq!((fan.lines, fan.samples, fan.width, fan.height), (128, 512, None, None));
        assert_eq!(fan.geometry().spacing_mm, [0.3, 0.3]);
        assert_eq!(fan.geometry().radius_start_mm, 50.0);
        let c = p(&format!("{FAN}spacing_mm = [0.2, 0.3]\nlines = 64\nwidth = 640\nheight = 480\n")
            .replace("spacing_mm = 0.3\n", ""))
        .unwrap();
        let fan = c.fan.unwrap();
        assert_eq!((fan.geometry().spacing_mm, fan.lines, fan.width), ([0.2, 0.3], 64, Some(640)));
        assert_eq!(p("").unwrap().fan, None);
    }

    #[test]
    fn a_bad_fan_section_names_image_fan_and_what_is_wrong() {
        for (change, key, says) in [
            (("radius_stop_mm = 150.0", "radius_stop_mm = 20.0"), "image.fan", "need 0 <= start < stop"),
            (("theta_start_deg = -24.0", "theta_start_deg = 30.0"), "image.fan", "need -90 <= start < stop"),
            (("theta_stop_deg = 24.0", "theta_stop_deg = 36.0"), "image.fan", "set probe.span = 1.047198"),
            (("apex = [319.5, -150.0]", "apex = [319.5]"), "image.fan.apex", "expected 2 numbers, got 1"),
            (("apex = [319.5, -150.0]", ""), "image.fan.apex", "required in [image.fan]"),
            (
                ("apex = [319.5, -150.0]", "apex = [900.0, -60.0]\nwidth = 640\nheight = 480"),
                "image.fan",
                "off the 640x480",
            ),
            (
                ("apex = [319.5, -150.0]", "apex = [319.5, -150.0]\nwidth = 640"),
                "image.fan",
                "both width and height",
            ),
            (("apex = [319.5, -150.0]", "apex = [319.5, -150.0]\nlines = 1"), "image.fan.lines", "2 ..= 256"),
            (
                ("apex = [319.5, -150.0]", "apex = [319.5, -150.0]\ndepth = 1"),
                "image.fan.depth",
                "unknown key",
            ),
        ] {
            let e = p(&FAN.replace(change.0, change.1)).unwrap_err();
            assert_eq!(e.key, key, "{change:?}: {e}");
            assert!(e.message.contains(says), "{change:?}: {e}");
        }
        // A wider fan with the matching span is fine.
        let wide = FAN
            .replace("theta_start_deg = -24.0", "theta_start_deg = -30.0")
            .replace("theta_stop_deg = 24.0", "theta_stop_deg = 30.0");
        assert!(p(&format!("[probe]\nspan = {}\n{wide}", 60f64.to_radians())).is_ok());
    }

    #[test]
    fn surface_points_are_read_relative_to_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("s.xyz"), "# plate\n0.5 0 0.1\n0.6, 0, 0.1\n\n0.5 0.1 0.1\n").unwrap();
        let c = parse("[surface]\npoints = \"s.xyz\"\n", dir.path()).unwrap();
        assert_eq!(c.surface.len(), 3);
        std::fs::write(dir.path().join("bad.xyz"), "0.5 0\n").unwrap();
        let e = parse("[surface]\npoints = \"bad.xyz\"\n", dir.path()).unwrap_err();
        assert!(e.message.contains(":1:"), "{e}");
    }

    #[test]
    fn a_surface_file_that_never_ends_is_refused_not_read_forever() {
        let e = read_points(std::path::Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e.key, "surface.points");
        assert!(e.message.contains("larger than"), "{}", e.message);
    }

    /// Writes the surface file and a copy of a PLUS fixture a full configuration names.
    fn scratch() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("plate.xyz"), "0.5 0 0.1\n0.6 0 0.1\n0.5 0.1 0.1\n0.6 0.1 0.12\n")
            .unwrap();
        let plus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/fan/g1.xml");
        std::fs::copy(plus, dir.path().join("g1.xml")).unwrap();
        dir
    }

    /// Every section set, each key away from its default.
    const EVERY_SECTION: &str = r#"
preset = "contactus"
[image]
mu_c = 3100.5
mu_leave = 2500
localizer = "Onset"
[probe]
radius = 0.06
span = 0.8377580409572781
e_c_p = [0.0, 0.001, 0.12]
[law]
mode = "baseline"
stiffness = [1200, 1300, 1400, 90, 80, 70]
wrench_feedforward = false
friction_smoothing = [0.5, 0.5, 0.5, 0.5, 5.0, 4.0, 5.0]
[tare]
window = 800
[estimator]
roll_compensation = false
[safety]
tau_max = [80, 80, 80, 80, 10, 10, 10]
[mount]
translation = [0.0, 0.0, 0.107]
rpy = [0.0, 0.0, -0.7853981633974483]
[surface]
points = "plate.xyz"
[limits]
workspace_min = [0.2, -0.5, 0.05]
workspace_max = [0.8, 0.5, 0.9]
max_speed = 0.04
rest_force_max = 15.0
[robot]
auto_recover = true
cutoff_hz = 500.0
limit_rate = true
lower_torque = [21, 21, 19, 19, 17, 15, 13]
upper_force = [60, 60, 60, 35, 35, 35]
[robot.load]
mass = 0.4
com = [0.0, 0.0, 0.06]
inertia = [5e-4, 0.0, 0.0, 0.0, 6e-4, 0.0, 0.0, 0.0, 2e-4]
[telemetry]
decimation = 5
on_write_error = "continue"
frames_every = 3
[stream]
timestamps = "message"
max_rows = 4096
igtl_hello = false
[task]
surface_origin = [0.55, 0.0, 0.52]
[image.fan]
apex = [319.5, -150.0]
spacing_mm = [0.2, 0.3]
radius_start_mm = 50.0
radius_stop_mm = 150.0
theta_start_deg = -24.0
theta_stop_deg = 24.0
lines = 64
samples = 256
"#;

    /// print -> load gives the same configuration (the structs compared), and print -> load
    /// -> print the same text.
    fn assert_round_trip(c: &RunConfig, base: &Path) {
        let text = config_toml(c);
        let back = parse(&text, base).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(&back, c, "{text}");
        assert_eq!(config_toml(&back), text);
    }

    #[test]
    fn every_preset_prints_a_file_that_loads_back_to_the_same_configuration() {
        for &preset in Preset::ALL {
            let c = RunConfig::of_preset(preset);
            assert_eq!(c.params, preset_named(preset.name()).unwrap());
            assert_round_trip(&c, Path::new("."));
        }
        assert_ne!(Params::paper(), Params::contactus(), "two presets to tell apart");
    }

    #[test]
    fn a_configuration_with_every_section_set_prints_a_file_that_loads_back_to_it() {
        let dir = scratch();
        let c = parse(EVERY_SECTION, dir.path()).unwrap();
        // GIVEN a configuration whose every section differs from the defaults
        let d = RunConfig::default();
        assert_eq!(c.preset, Preset::Contactus);
        assert_ne!(c.params.image, d.params.image);
        assert_ne!(c.params.probe, d.params.probe);
        assert_ne!(c.params.law, Params::contactus().law);
        assert_ne!(c.params.tare, d.params.tare);
        assert_ne!(c.params.estimator, Params::contactus().estimator);
        assert_ne!(c.params.safety, d.params.safety);
        assert_ne!(c.mount, d.mount);
        assert_eq!(c.surface.len(), 4);
        assert_ne!(c.limits, d.limits);
        assert_ne!(c.robot, d.robot);
        assert!(c.robot.load.is_some());
        assert_ne!(c.telemetry, d.telemetry);
        assert_ne!(c.stream, d.stream);
        assert_eq!(c.task.surface_origin, Some([0.55, 0.0, 0.52]));
        assert_eq!(c.fan.map(|f| (f.lines, f.samples)), Some((64, 256)));
        // WHEN it is printed and loaded again THEN it is the same configuration
        assert_round_trip(&c, dir.path());
        // AND every key the file gave is in the printed file (read with a TOML parser).
        let printed: Table = config_toml(&c).parse().unwrap();
        let mut given = Vec::new();
        leaves(&EVERY_SECTION.parse().unwrap(), "", &mut given).unwrap();
        let mut printed_keys = Vec::new();
        leaves(&printed, "", &mut printed_keys).unwrap();
        for (key, _) in &given {
            assert!(printed_keys.iter().any(|(k, _)| k == key), "{key} not printed");
        }
    }

    #[test]
    fn a_fan_from_a_plus_file_prints_the_file_not_its_geometry_and_loads_back_to_it() {
        let dir = scratch();
        let span = crate::plus::read(&dir.path().join("g1.xml")).unwrap().geometry.span();
        let c = parse(
            &format!("[probe]\nspan = {span}\n[image.fan]\nplus = \"g1.xml\"\nlines = 96\n"),
            dir.path(),
        )
        .unwrap();
        assert!(c.fan.is_some_and(|f| f.width.is_some() && f.lines == 96));
        let text = config_toml(&c);
        assert!(text.contains("plus = \"g1.xml\"") && !text.contains("\napex = "), "{text}");
        assert_round_trip(&c, dir.path());
    }

    #[test]
    fn the_printed_file_shows_each_key_with_its_unit_and_bounds_in_a_comment() {
        let text = defaults_toml();
        assert!(text.contains("# per-joint torque bound, joints 1 to 7, within the FR3's limits (N m; 0 ..= [87, 87, 87, 87, 12, 12, 12])\ntau_max = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]\n"), "{text}");
        assert!(
            text.contains("(\"parabola\", \"edges\", \"onset\" or \"lowest\")\nlocalizer = \"parabola\"\n"),
            "{text}"
        );
        assert!(text.contains("# task.surface_origin: "), "an unset optional key is listed: {text}");
    }

    #[test]
    fn a_wrist_torque_bound_above_the_fr3_wrist_limit_is_refused_naming_safety_tau_max() {
        // The FR3's per-joint torque limits (its datasheet), not read from the code.
        let fr3 = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
        let toml = |v: &[f64]| format!("[safety]\ntau_max = {v:?}\n");
        assert_eq!(p(&toml(&fr3)).unwrap().params.safety.tau_max, fr3);
        for joint in 0..7 {
            let mut v = fr3;
            v[joint] += 0.5;
            let e = p(&toml(&v)).unwrap_err();
            assert_eq!(e.key, "safety.tau_max");
            assert!(e.message.contains(&format!("element {} of 7", joint + 1)), "{e}");
        }
        let e = p("[safety]\ntau_max = [87, 87, 87, 87, 87, 87, 87]\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "safety.tau_max: value out of range: element 5 of 7 is 87, allowed 0 ..= 12 N m"
        );
    }

    #[test]
    fn per_joint_velocities_and_postures_are_bounded_by_each_joint_of_the_fr3() {
        // FR3 joint velocity limits, rad/s, and joint 4's and 6's position ranges, rad (the
        // robot's datasheet).
        let dq = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];
        let set = |v: [f64; 7]| p(&format!("[law]\nfriction_smoothing = {v:?}\n"));
        assert!(set(dq).is_ok());
        let mut too_fast = dq;
        too_fast[5] = 4.5; // allowed on joints 5 and 7, not on joint 6
        assert_eq!(set(too_fast).unwrap_err().key, "law.friction_smoothing");
        too_fast[5] = 4.0;
        too_fast[4] = 4.5;
        assert!(set(too_fast).is_ok());
        let posture = |q4: f64, q6: f64| p(&format!("[law]\nq_nullspace = [0, 0, 0, {q4}, 0, {q6}, 0]\n"));
        assert!(posture(-1.0, 1.0).is_ok());
        assert_eq!(posture(0.0, 1.0).unwrap_err().key, "law.q_nullspace", "joint 4 cannot reach 0");
        assert_eq!(posture(-1.0, 0.0).unwrap_err().key, "law.q_nullspace", "joint 6 cannot reach 0");
    }

    #[test]
    fn huge_and_non_finite_numbers_are_refused_naming_the_key() {
        for (text, key) in [
            ("[limits]\nworkspace_min = [-1e308, -1e308, -1e308]\n", "limits.workspace_min"),
            ("[limits]\nworkspace_max = [1e308, 1e308, 1e308]\n", "limits.workspace_max"),
            ("[task]\nsurface_origin = [0.5, 0.0, 1e308]\n", "task.surface_origin"),
            ("[image]\nmu_c = 1e308\n", "image.mu_c"),
            ("[image]\nmu_c = nan\n", "image.mu_c"),
            ("[law]\nstiffness = [1500, 1500, inf, 100, 100, 100]\n", "law.stiffness"),
            ("[mount]\nrpy = [0.0, -inf, 0.0]\n", "mount.rpy"),
            ("[robot]\ncutoff_hz = nan\n", "robot.cutoff_hz"),
            ("[tare]\ninitial = [0, 0, 0, 0, 0, 1e308]\n", "tare.initial"),
        ] {
            let e = p(text).unwrap_err();
            assert_eq!(e.key, key, "{text}: {e}");
            assert!(e.message.contains("not finite") || e.message.contains("out of range"), "{text}: {e}");
        }
        let inside = p("[limits]\nworkspace_min = [-0.9, -0.9, -0.4]\nworkspace_max = [0.9, 0.9, 1.3]\n");
        assert!(inside.is_ok(), "the FR3's whole reachable box is allowed");
        let e =
            p("[limits]\nworkspace_min = [0.5, 0.0, 0.1]\nworkspace_max = [0.4, 0.6, 1.0]\n").unwrap_err();
        assert_eq!(e.key, "limits.workspace_max");
    }

    #[test]
    fn physically_absurd_geometry_is_refused_naming_the_key() {
        let fan = |k: &str, v: &str| FAN.replace(&format!("{k} = "), &format!("{k} = {v}\n# was "));
        for (text, key) in [
            ("[probe]\nradius = 2.0\n".to_owned(), "probe.radius"),
            ("[probe]\nradius = 0.001\n".to_owned(), "probe.radius"),
            ("[probe]\nspan = 3.1\n".to_owned(), "probe.span"),
            ("[probe]\ne_c_p = [0.0, 0.0, 1.5]\n".to_owned(), "probe.e_c_p"),
            ("[mount]\ntranslation = [0.0, 0.0, 0.6]\n".to_owned(), "mount.translation"),
            ("[mount]\nrpy = [0.0, 7.0, 0.0]\n".to_owned(), "mount.rpy"),
            ("[robot.load]\nmass = 0.4\ncom = [0.0, 0.0, 0.5]\n".to_owned(), "robot.load.com"),
            (fan("radius_stop_mm", "5000.0"), "image.fan.radius_stop_mm"),
            (fan("radius_start_mm", "-5.0"), "image.fan.radius_start_mm"),
            (fan("spacing_mm", "100.0"), "image.fan.spacing_mm"),
            (fan("theta_start_deg", "-400.0"), "image.fan.theta_start_deg"),
            (format!("{FAN}width = 0\nheight = 480\n"), "image.fan.width"),
        ] {
            let e = p(&text).unwrap_err();
            assert_eq!(e.key, key, "{text}: {e}");
            assert!(e.message.contains("out of range"), "{text}: {e}");
        }
    }

    /// A TOML file that sets `spec` to `v` (with whatever its section requires beside it).
    fn setting(name: &str, v: &str) -> String {
        let (section, key) = name.rsplit_once('.').unwrap_or(("", name));
        let mut text =
            if section.is_empty() { format!("{key} = {v}\n") } else { format!("[{section}]\n{key} = {v}\n") };
        if section == "robot.load" && key != "mass" {
            text.push_str("mass = 0.4\n");
        }
        if section == "image.fan" {
            let rest: String = FAN
                .lines()
                .skip(1)
                .filter(|l| !l.starts_with(&format!("{key} =")))
                .map(|l| format!("{l}\n"))
                .collect();
            text.push_str(&rest);
        }
        text
    }

    #[test]
    fn every_declared_number_just_outside_its_bounds_is_refused_naming_its_key() {
        fn each<T>(specs: &[Param<T>]) {
            for spec in specs {
                let n = match spec.kind {
                    Kind::Number | Kind::Integer => 1,
                    Kind::Vector(n) | Kind::NumberOrVector(n) => n,
                    _ => continue,
                };
                for i in 0..n {
                    let (lo, hi) = spec.bounds(i);
                    for bad in [hi + hi.abs().max(1.0), lo - lo.abs().max(1.0)] {
                        if spec.kind == Kind::Integer && bad < 0.0 {
                            continue; // a negative integer is refused as such
                        }
                        let v = match spec.kind {
                            Kind::Integer => format!("{}", bad as u64),
                            Kind::Number => format!("{bad:?}"),
                            _ => {
                                let mut xs: Vec<f64> =
                                    (0..n).map(|j| spec.bounds(j)).map(|(lo, hi)| (lo + hi) / 2.0).collect();
                                xs[i] = bad;
                                format!("{xs:?}")
                            }
                        };
                        let text = setting(spec.name, &v);
                        let e = p(&text).unwrap_err();
                        assert_eq!(e.key, spec.name, "{text}: {e}");
                        assert!(e.message.contains("out of range"), "{text}: {e}");
                    }
                }
            }
        }
        each(PARAMS);
        each(HOST_PARAMS);
    }

    #[test]
    fn a_value_of_the_wrong_kind_is_refused_naming_its_key() {
        for spec in PARAMS.iter().map(|p| p.name).chain(HOST_PARAMS.iter().map(|p| p.name)) {
            let e = p(&setting(spec, "{ a = 1 }")).unwrap_err();
            assert_eq!(e.key, spec, "{e}");
            assert!(e.message.starts_with("expected"), "{e}");
        }
    }

    #[test]
    fn the_readme_parameter_table_is_the_one_the_declarations_generate() {
        // CONTACTUS_UPDATE_README=1 rewrites the table from the declarations.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
        let readme = std::fs::read_to_string(&path).unwrap();
        let (begin, end) = ("<!-- parameters:begin -->\n", "<!-- parameters:end -->");
        let start = readme.find(begin).expect("README.md has a parameters:begin marker") + begin.len();
        let stop = readme.find(end).expect("README.md has a parameters:end marker");
        let table = parameter_table();
        if std::env::var_os("CONTACTUS_UPDATE_README").is_some() {
            std::fs::write(&path, format!("{}{table}{}", &readme[..start], &readme[stop..])).unwrap();
            return;
        }
        assert!(
            readme[start..stop] == table,
            "README.md's parameter table differs from the declarations: run \
             `CONTACTUS_UPDATE_README=1 cargo test -p contactus --lib readme` and commit README.md"
        );
        for name in PARAMS.iter().map(|p| p.name).chain(HOST_PARAMS.iter().map(|p| p.name)) {
            assert!(table.contains(&format!("| `{name}` |")), "{name} has no row");
        }
    }

    #[test]
    fn each_core_declaration_reads_the_field_its_key_names_and_every_field_is_declared() {
        // The oracle: serde's own field names and values of `Params` (its derive, not the
        // declarations), walked as JSON.
        fn json_leaves(v: &serde_json::Value, at: &str, out: &mut Vec<(String, serde_json::Value)>) {
            match v {
                serde_json::Value::Object(m) => {
                    for (k, v) in m {
                        json_leaves(v, &if at.is_empty() { k.clone() } else { format!("{at}.{k}") }, out);
                    }
                }
                other => out.push((at.to_owned(), other.clone())),
            }
        }
        // A parameter set whose every number is different, so that a declaration reading a
        // neighbouring field cannot pass by holding the same value.
        fn distinct(v: &mut serde_json::Value, k: &mut u32) {
            match v {
                serde_json::Value::Object(m) => m.values_mut().for_each(|v| distinct(v, k)),
                serde_json::Value::Array(a) => a.iter_mut().for_each(|v| distinct(v, k)),
                serde_json::Value::Number(n) => {
                    *k += 1;
                    *v = if n.is_f64() {
                        serde_json::json!(f64::from(*k) + 0.25)
                    } else {
                        serde_json::json!(*k)
                    };
                }
                _ => {}
            }
        }
        let mut j = serde_json::to_value(Params::paper()).unwrap();
        distinct(&mut j, &mut 0);
        let unique: Params = serde_json::from_value(j).unwrap();
        for params in [Params::paper(), Params::contactus(), unique] {
            let mut fields = Vec::new();
            json_leaves(&serde_json::to_value(params).unwrap(), "", &mut fields);
            assert_eq!(fields.len(), PARAMS.len(), "one declaration per field of Params");
            for (name, json) in &fields {
                let spec =
                    PARAMS.iter().find(|p| p.name == name).unwrap_or_else(|| panic!("{name} undeclared"));
                let same = match ((spec.get)(&params).unwrap(), json) {
                    (ParamValue::Number(x), j) => j.as_f64() == Some(x),
                    (ParamValue::Integer(i), j) => j.as_u64() == Some(i),
                    (ParamValue::Bool(b), j) => j.as_bool() == Some(b),
                    (ParamValue::Vector(xs), j) => {
                        j.as_array().map(|a| a.iter().map(|x| x.as_f64()).collect::<Vec<_>>())
                            == Some(xs.iter().map(|x| Some(*x)).collect())
                    }
                    (ParamValue::Enum(i), j) => match spec.kind {
                        Kind::Enum(names) => {
                            j.as_str().map(str::to_lowercase).as_deref() == names.get(i).copied()
                        }
                        _ => false,
                    },
                    _ => false,
                };
                assert!(same, "{name}: declaration reads {:?}, the field holds {json}", (spec.get)(&params));
            }
        }
    }

    #[test]
    fn each_declaration_writes_what_it_reads() {
        // Every key set from the contactus preset onto the paper preset (and back) through its
        // declaration gives that preset's value, key by key.
        let (paper, ours) = (Params::paper(), Params::contactus());
        let mut p = paper;
        for spec in PARAMS {
            (spec.set)(&mut p, (spec.get)(&ours).unwrap());
            assert_eq!((spec.get)(&p), (spec.get)(&ours), "{}", spec.name);
        }
        assert_eq!(p, ours);
        let c = parse(EVERY_SECTION, scratch().path()).unwrap();
        let mut d = RunConfig::default();
        for spec in HOST_PARAMS {
            if let Some(v) = (spec.get)(&c) {
                (spec.set)(&mut d, v);
                assert_eq!((spec.get)(&d), Some(v), "{}", spec.name);
            }
        }
    }

    #[test]
    fn a_broken_relation_between_keys_names_the_key_and_the_relation() {
        for (text, key, says) in [
            ("[image]\nmu_c = 1000\nmu_leave = 1500\n", "image.mu_leave", "must not exceed image.mu_c"),
            ("[image]\ndirection = 0.5\n", "image.direction", "1 or -1"),
            ("[tare]\nwindow = 100\ndiscard = 100\n", "tare.discard", "below tare.window"),
            ("[estimator]\nomega = 100\n", "estimator.omega", "safety.period"),
            ("[robot]\nlower_force = [80, 20, 20, 25, 25, 25]\n", "robot.upper_force", "lower threshold"),
        ] {
            let e = p(text).unwrap_err();
            assert_eq!(e.key, key, "{text}");
            assert!(e.message.contains(says), "{text}: {e}");
        }
    }
}
