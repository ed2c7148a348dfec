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
use toml::{Table, Value};

mod decl;
mod print;
mod sections;
#[cfg(test)]
mod tests;

pub use decl::{HOST_PARAMS, REACH_MAX, REACH_MIN};
pub use print::{config_toml, defaults_toml, parameter_table};
use sections::check_fan;
pub use sections::*;

/// Largest surface point set (the controller's capacity; a replay rebuilds the run's
/// controller with the same capacity, so the constant is the log crate's).
pub use contactus_log::replay::SURFACE_CAPACITY;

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
    let (bytes, _) = contactus_images::image_io::read_bounded(path, MAX_CONFIG_FILE)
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
    let (bytes, _) = contactus_images::image_io::read_bounded(path, MAX_SURFACE_FILE)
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
