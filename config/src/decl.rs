//! The host's parameter declarations: the run configuration's own sections (`preset`,
//! `[mount]`, `[surface]`, `[limits]`, `[robot]`, `[robot.load]`, `[telemetry]`, `[stream]`,
//! `[task]`, `[image.fan]`), one [`Param`] each, the same declaration type as the core's
//! [`contactus_core::config::PARAMS`].
//!
//! Frames: O is the robot base, F the flange, E the probe mount. Units as each declaration's
//! unit says (SI, except the fan's pixels, millimetres and degrees, which are PLUS's units).
//! Absolute bounds are physical: a workspace inside the FR3's reach (0.855 m from the base
//! axis at shoulder height: |x|, |y| <= 0.9 m, -0.4 <= z <= 1.3 m), a mount within 0.5 m of
//! the flange, a fan no deeper than 500 mm.

use contactus_core::frame::MAX_COLUMNS;
use contactus_core::param::{Field, Kind, Param, Value, kind_of};
use contactus_core::preflight::{FR3_PAYLOAD, LOAD_COM_MAX};

use super::{FanSection, LoadSection, RunConfig, SpacingValue};

/// Lower corner of the FR3's reachable box in O, m (the bounds of every workspace position).
pub const REACH_MIN: [f64; 3] = [-0.9, -0.9, -0.4];
/// Upper corner of the FR3's reachable box in O, m.
pub const REACH_MAX: [f64; 3] = [0.9, 0.9, 1.3];

/// A field of the run configuration: its kind follows from its type.
macro_rules! field {
    ($name:literal, $($f:ident).+, $unit:literal, $min:expr, $max:expr, $doc:literal) => {{
        fn get(c: &RunConfig) -> Option<Value<'_>> {
            Field::value(&c.$($f).+)
        }
        fn set(c: &mut RunConfig, v: Value<'_>) {
            Field::assign(&mut c.$($f).+, v)
        }
        let (kind, optional) = kind_of(|c: &RunConfig| &c.$($f).+);
        Param { name: $name, kind, unit: $unit, doc: $doc, min: $min, max: $max, optional, get, set }
    }};
}

/// A field of an optional section (an `Option<$sec>` field of the run configuration): unset while the section is;
/// writing it creates the section from `$unset` (whose required keys the loader checks).
/// `$shown` decides whether the key is printed (the fan's geometry is not, when it comes
/// from a PLUS file).
macro_rules! within {
    ($name:literal, [$($opt:ident).+] $sec:ty, $f:ident, $unset:expr, $shown:expr, $unit:literal, $min:expr, $max:expr, $doc:literal) => {{
        fn get(c: &RunConfig) -> Option<Value<'_>> {
            let shown: fn(&RunConfig) -> bool = $shown;
            c.$($opt).+.as_ref().filter(|_| shown(c)).and_then(|s| Field::value(&s.$f))
        }
        fn set(c: &mut RunConfig, v: Value<'_>) {
            Field::assign(&mut c.$($opt).+.get_or_insert($unset).$f, v)
        }
        let (kind, _) = kind_of(|s: &$sec| &s.$f);
        Param { name: $name, kind, unit: $unit, doc: $doc, min: $min, max: $max, optional: true, get, set }
    }};
}

fn always(_: &RunConfig) -> bool {
    true
}

fn fan_geometry_shown(c: &RunConfig) -> bool {
    c.fan_plus.is_none()
}

fn surface_points(c: &RunConfig) -> Option<Value<'_>> {
    c.surface_points.as_deref().and_then(std::path::Path::to_str).map(Value::Text)
}

fn set_surface_points(c: &mut RunConfig, v: Value<'_>) {
    if let Value::Text(s) = v {
        c.surface_points = Some(s.into());
    }
}

fn fan_plus(c: &RunConfig) -> Option<Value<'_>> {
    c.fan_plus.as_deref().and_then(std::path::Path::to_str).map(Value::Text)
}

fn set_fan_plus(c: &mut RunConfig, v: Value<'_>) {
    if let Value::Text(s) = v {
        c.fan_plus = Some(s.into());
        c.fan.get_or_insert(FanSection::UNSET);
    }
}

impl Field for SpacingValue {
    const KIND: Kind = Kind::NumberOrVector(2);
    fn value(&self) -> Option<Value<'_>> {
        Some(match self {
            SpacingValue::One(s) => Value::Number(*s),
            SpacingValue::Two(s) => Value::Vector(s),
        })
    }
    fn assign(&mut self, v: Value<'_>) {
        match v {
            Value::Number(s) => *self = SpacingValue::One(s),
            Value::Vector(&[x, z]) => *self = SpacingValue::Two([x, z]),
            _ => {}
        }
    }
}

/// The host's declarations, in the order the printed configuration lists them (after the
/// core's). `preset` comes first: the loader applies it before any other key.
#[rustfmt::skip]
pub static HOST_PARAMS: &[Param<RunConfig>] = &[
    field!("preset", preset, "", &[], &[], "the core preset the other keys override: paper (the method as published) or contactus (docs/design.md \"Beyond the paper\")"),
    field!("mount.translation", mount.translation, "m", &[-0.5], &[0.5], "origin of E in the flange frame F (x, y, z)"),
    field!("mount.rpy", mount.rpy, "rad", &[-std::f64::consts::PI], &[std::f64::consts::PI], "roll, pitch, yaw of E in F, R = Rz(yaw) Ry(pitch) Rx(roll)"),
    Param {
        name: "surface.points",
        kind: Kind::Path,
        unit: "",
        doc: "surface point file for the potential contact point: `x y z` per line, O, m (at most 1024 points)",
        min: &[],
        max: &[],
        optional: true,
        get: surface_points,
        set: set_surface_points,
    },
    field!("limits.workspace_min", limits.workspace_min, "m", &REACH_MIN, &REACH_MAX, "lower corner of the box in O that E and the task targets must stay in (x, y, z)"),
    field!("limits.workspace_max", limits.workspace_max, "m", &REACH_MIN, &REACH_MAX, "upper corner of that box (above workspace_min on every axis)"),
    field!("limits.max_speed", limits.max_speed, "m/s", &[1e-4], &[0.5], "largest Cartesian speed a task may command"),
    field!("limits.rest_force_max", limits.rest_force_max, "N", &[0.1], &[200.0], "largest deviation of the force at rest from the expected bias at start"),
    field!("robot.auto_recover", robot.auto_recover, "", &[], &[], "run the robot's automatic error recovery after a reflex"),
    field!("robot.cutoff_hz", robot.cutoff_hz, "Hz", &[0.1], &[1000.0], "franka-rs low-pass cutoff on the torque command (1000 disables it)"),
    field!("robot.limit_rate", robot.limit_rate, "", &[], &[], "franka-rs client-side rate limiter"),
    field!("robot.lower_torque", robot.lower_torque, "N m", &[0.0], &[200.0], "lower joint torque collision thresholds, joints 1 to 7"),
    field!("robot.upper_torque", robot.upper_torque, "N m", &[0.0], &[200.0], "upper joint torque collision thresholds, joints 1 to 7 (>= lower_torque)"),
    field!("robot.lower_force", robot.lower_force, "N, N m", &[0.0], &[200.0], "lower Cartesian collision thresholds (fx, fy, fz, mx, my, mz)"),
    field!("robot.upper_force", robot.upper_force, "N, N m", &[0.0], &[200.0], "upper Cartesian collision thresholds (>= lower_force)"),
    within!("robot.load.mass", [robot.load] LoadSection, mass, LoadSection::UNSET, always, "kg", &[0.0], &[FR3_PAYLOAD], "mass of the probe and holder beyond Desk's end effector, set at connect (required in [robot.load]; unset: the robot's load is left as it is)"),
    within!("robot.load.com", [robot.load] LoadSection, com, LoadSection::UNSET, always, "m", &[-LOAD_COM_MAX], &[LOAD_COM_MAX], "centre of mass of that load in F (within 0.3 m of the flange)"),
    within!("robot.load.inertia", [robot.load] LoadSection, inertia, LoadSection::UNSET, always, "kg m^2", &[-1.0], &[1.0], "inertia of that load about its centre of mass, 3x3 column-major (zero: a point mass)"),
    field!("telemetry.decimation", telemetry.decimation, "cycles", &[1.0], &[1000.0], "one cycle record every `decimation` cycles"),
    field!("telemetry.on_write_error", telemetry.on_write_error, "", &[], &[], "what a failed log write does: stop (the motion, as Ctrl-C) or continue (unrecorded)"),
    field!("telemetry.frames_every", telemetry.frames_every, "frames", &[0.0], &[1000.0], "log every k-th probe frame as an image (0: none)"),
    field!("stream.timestamps", stream.timestamps, "", &[], &[], "frame time source: arrival (this host's clock) or message (the sender's, synchronised)"),
    field!("stream.max_rows", stream.max_rows, "rows", &[1.0], &[65536.0], "largest frame height a file may declare (checked before decoding)"),
    field!("stream.igtl_hello", stream.igtl_hello, "", &[], &[], "OpenIGTLink: send a version-2 STATUS on connect (PLUS then answers in version 2)"),
    field!("task.surface_origin", task.surface_origin, "m", &REACH_MIN, &REACH_MAX, "origin of the surface frame S in O (unset: 5 mm below the probe at start)"),
    within!("image.fan.apex", [fan] FanSection, apex, FanSection::UNSET, fan_geometry_shown, "px", &[-1e5], &[1e5], "centre of curvature of the fan image, [column, row] (required in [image.fan] unless plus)"),
    within!("image.fan.spacing_mm", [fan] FanSection, spacing_mm, FanSection::UNSET, fan_geometry_shown, "mm/px", &[1e-3], &[10.0], "pixel spacing, one number or [along a row, down a column] (unset: the stream's, when physical)"),
    within!("image.fan.radius_start_mm", [fan] FanSection, radius_start_mm, FanSection::UNSET, fan_geometry_shown, "mm", &[0.0], &[200.0], "radius of the first sample from the apex (the face; required unless plus)"),
    within!("image.fan.radius_stop_mm", [fan] FanSection, radius_stop_mm, FanSection::UNSET, fan_geometry_shown, "mm", &[0.0], &[500.0], "radius of the last sample (> radius_start_mm; required unless plus)"),
    within!("image.fan.theta_start_deg", [fan] FanSection, theta_start_deg, FanSection::UNSET, fan_geometry_shown, "deg", &[-90.0], &[90.0], "angle of scan line 0, the fan's left edge (required unless plus)"),
    within!("image.fan.theta_stop_deg", [fan] FanSection, theta_stop_deg, FanSection::UNSET, fan_geometry_shown, "deg", &[-90.0], &[90.0], "angle of the last scan line; stop - start = probe.span (required unless plus)"),
    within!("image.fan.lines", [fan] FanSection, lines, FanSection::UNSET, always, "lines", &[2.0], &[MAX_COLUMNS as f64], "output scan lines N"),
    within!("image.fan.samples", [fan] FanSection, samples, FanSection::UNSET, always, "samples", &[2.0], &[contactus_images::fan::MAX_SAMPLES as f64], "output samples per line M"),
    within!("image.fan.width", [fan] FanSection, width, FanSection::UNSET, fan_geometry_shown, "px", &[1.0], &[65536.0], "the fan image's width, with height (unset: the first frame's)"),
    within!("image.fan.height", [fan] FanSection, height, FanSection::UNSET, fan_geometry_shown, "px", &[1.0], &[65536.0], "the fan image's height, with width"),
    Param {
        name: "image.fan.plus",
        kind: Kind::Path,
        unit: "",
        doc: "a PLUS device-set configuration whose ScanConversion element gives the fan (instead of the geometry keys)",
        min: &[],
        max: &[],
        optional: true,
        get: fan_plus,
        set: set_fan_plus,
    },
];

/// The fan's geometry keys: required without `plus`, refused beside it.
pub const FAN_GEOMETRY_KEYS: [&str; 8] = [
    "image.fan.apex",
    "image.fan.spacing_mm",
    "image.fan.radius_start_mm",
    "image.fan.radius_stop_mm",
    "image.fan.theta_start_deg",
    "image.fan.theta_stop_deg",
    "image.fan.width",
    "image.fan.height",
];

/// The fan's keys that a section without `plus` must give.
pub const FAN_REQUIRED_KEYS: [&str; 5] = [
    "image.fan.apex",
    "image.fan.radius_start_mm",
    "image.fan.radius_stop_mm",
    "image.fan.theta_start_deg",
    "image.fan.theta_stop_deg",
];
