//! The run configuration as text, from the parameter declarations: the TOML file
//! `contactus run --print-config` prints (emitted with `toml_edit`, a comment per key with its
//! meaning, unit and bounds), and the README's parameter table.
//!
//! The printed file loads back to the same configuration: every set key is written with its
//! exact value (floats in their shortest round-trip form), unset optional keys are left out.

use contactus_core::config::{PARAMS, RELATIONS};
use contactus_core::param::{Kind, Param, Value};
use toml_edit::{Array, DocumentMut, Item, Table};

use super::{HOST_PARAMS, Preset, RunConfig};

/// The line above each section of the printed file.
const SECTION_DOCS: &[(&str, &str)] = &[
    ("image", "contact state, fit and localisers (method.md §§2-3)"),
    ("probe", "probe geometry in E (method.md §1)"),
    ("law", "impedance law and its options (method.md §5)"),
    ("tare", "contact-conditioned tare (method.md §6)"),
    ("estimator", "estimator between frames (method.md §7)"),
    ("safety", "safety layer"),
    ("mount", "pose of E (the probe mount, also K) in the flange frame"),
    ("surface", "surface points for the potential contact point"),
    ("limits", "workspace and task limits"),
    ("robot", "FCI options and collision thresholds"),
    ("robot.load", "the probe and its holder, as the FCI's setLoad takes them"),
    ("telemetry", "the MCAP log"),
    ("stream", "probe stream"),
    ("task", "where the experiment protocols run"),
    (
        "image.fan",
        "scan-converted input: fan images resampled to scan lines (contactus frame --detect-fan proposes it)",
    ),
];

const HEADER: &str = "\
# contactus run configuration. Every key is optional; a key left out takes its value in the
# preset (the core keys) or its default. Units as each comment says; O is the robot base
# frame, E the probe mount, F the flange. `contactus run --print-config` printed this file.
";

/// `"a", "b" or "c"`.
pub(super) fn one_of(names: &[&str]) -> String {
    match names {
        [] => String::new(),
        [one] => format!("{one:?}"),
        [init @ .., last] => {
            format!("{} or {last:?}", init.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", "))
        }
    }
}

/// A bound, in exponent notation when large.
fn num(x: f64) -> String {
    if x.abs() >= 1e6 { format!("{x:e}") } else { x.to_string() }
}

fn join(xs: impl IntoIterator<Item = f64>) -> String {
    xs.into_iter().map(num).collect::<Vec<_>>().join(", ")
}

/// The allowed values of a parameter, in words: `0 ..= 12`, per element when they differ.
fn allowed<T>(p: &Param<T>) -> String {
    match p.kind {
        Kind::Enum(names) => one_of(names),
        Kind::Bool => "true or false".into(),
        Kind::Path => "a file, relative to this file".into(),
        _ => {
            let n = p.elements();
            let (lo, hi): (Vec<f64>, Vec<f64>) = (0..n).map(|i| p.bounds(i)).unzip();
            let same = |v: &[f64]| v.windows(2).all(|w| w.first() == w.get(1));
            let side = |v: &[f64]| match v.first() {
                Some(x) if same(v) => num(*x),
                _ => format!("[{}]", join(v.iter().copied())),
            };
            let each = if n > 1 && same(&lo) && same(&hi) { " each" } else { "" };
            format!("{} ..= {}{each}", side(&lo), side(&hi))
        }
    }
}

/// The comment above a key: meaning, unit and allowed values.
fn comment<T>(p: &Param<T>) -> String {
    let unit = if p.unit.is_empty() { String::new() } else { format!("{}; ", p.unit) };
    let optional = if p.optional { "; optional" } else { "" };
    format!("{} ({unit}{}{optional})", p.doc, allowed(p))
}

/// A value as a TOML item.
fn item<T>(p: &Param<T>, v: Value<'_>) -> Item {
    match v {
        Value::Number(x) => toml_edit::value(x),
        Value::Integer(i) => toml_edit::value(i64::try_from(i).unwrap_or(i64::MAX)),
        Value::Vector(xs) => toml_edit::value(xs.iter().copied().collect::<Array>()),
        Value::Bool(b) => toml_edit::value(b),
        Value::Enum(i) => match p.kind {
            Kind::Enum(names) => toml_edit::value(names.get(i).copied().unwrap_or("")),
            _ => Item::None,
        },
        Value::Text(s) => toml_edit::value(s),
        _ => Item::None,
    }
}

/// A value in the README's table.
fn shown<T>(p: &Param<T>, v: Option<Value<'_>>) -> String {
    match v {
        None => "unset".into(),
        Some(v) => format!("`{}`", item(p, v).to_string().trim()),
    }
}

/// Puts `p`'s value in `t` into the document, under its table path, with its comment.
fn put<T>(doc: &mut DocumentMut, p: &Param<T>, t: &T) {
    let Some(v) = (p.get)(t) else { return };
    let mut path: Vec<&str> = p.name.split('.').collect();
    let Some(key) = path.pop() else { return };
    let mut table: &mut Table = doc.as_table_mut();
    let mut at = String::new();
    for seg in path {
        at = if at.is_empty() { seg.to_owned() } else { format!("{at}.{seg}") };
        let entry = table.entry(seg).or_insert_with(|| {
            let mut t = Table::new();
            if let Some((_, doc)) = SECTION_DOCS.iter().find(|(s, _)| *s == at) {
                t.decor_mut().set_prefix(format!("\n# {doc}\n"));
            }
            Item::Table(t)
        });
        let Some(next) = entry.as_table_mut() else { return };
        table = next;
    }
    table.insert(key, item(p, v));
    if let Some(mut k) = table.key_mut(key) {
        k.leaf_decor_mut().set_prefix(format!("# {}\n", comment(p)));
    }
}

/// A configuration as a commented TOML file: every set key with its value in `c`, its
/// meaning, unit and allowed values. It loads back to `c` (from the folder `c` was loaded
/// from, when it names a surface or PLUS file).
#[must_use]
pub fn config_toml(c: &RunConfig) -> String {
    let mut doc = DocumentMut::new();
    let (preset, host) = HOST_PARAMS.split_first().map_or((None, HOST_PARAMS), |(p, h)| (Some(p), h));
    if let Some(p) = preset {
        put(&mut doc, p, c);
    }
    for p in PARAMS {
        put(&mut doc, p, &c.params);
    }
    for p in host {
        put(&mut doc, p, c);
    }
    let unset: Vec<String> = host
        .iter()
        .filter(|p| (p.get)(c).is_none())
        .map(|p| format!("# {}: {}\n", p.name, comment(p)))
        .collect();
    let unset = if unset.is_empty() {
        String::new()
    } else {
        format!("\n# Optional keys not set here:\n{}", unset.concat())
    };
    format!("{HEADER}\n{doc}{unset}")
}

/// The default configuration (the paper preset) as a commented TOML file.
#[must_use]
pub fn defaults_toml() -> String {
    config_toml(&RunConfig::default())
}

/// The README's parameter table (Markdown): every declared key with its kind, unit, allowed
/// values, value in each preset and meaning, then the relations between keys.
#[must_use]
pub fn parameter_table() -> String {
    let paper = RunConfig::of_preset(Preset::Paper);
    let ours = RunConfig::of_preset(Preset::Contactus);
    let kind = |k: Kind| match k {
        Kind::Number => "number".to_owned(),
        Kind::Integer => "integer".into(),
        Kind::Vector(n) => format!("{n} numbers"),
        Kind::NumberOrVector(n) => format!("number or {n} numbers"),
        Kind::Bool => "bool".into(),
        Kind::Enum(_) => "name".into(),
        Kind::Path => "path".into(),
        _ => "?".into(),
    };
    let mut out = String::from(
        "| key | kind | unit | allowed | `paper` | `contactus` | meaning |\n|---|---|---|---|---|---|---|\n",
    );
    let mut row = |name: &str, k: Kind, unit: &str, allowed: String, a: String, b: String, doc: &str| {
        out.push_str(&format!(
            "| `{name}` | {} | {unit} | {} | {a} | {b} | {} |\n",
            kind(k),
            allowed.replace('|', "\\|"),
            doc.replace('|', "\\|")
        ));
    };
    // Section by section, in the order the printed file has them: the preset, the core's,
    // then the host's.
    let section = |n: &'static str| n.rsplit_once('.').map_or("", |(s, _)| s);
    let mut sections: Vec<&str> = vec![""];
    for n in PARAMS.iter().map(|p| p.name).chain(HOST_PARAMS.iter().map(|p| p.name)) {
        if !sections.contains(&section(n)) {
            sections.push(section(n));
        }
    }
    for s in sections {
        for p in PARAMS.iter().filter(|p| section(p.name) == s) {
            let (a, b) = (shown(p, (p.get)(&paper.params)), shown(p, (p.get)(&ours.params)));
            row(p.name, p.kind, p.unit, allowed(p), a, b, p.doc);
        }
        for p in HOST_PARAMS.iter().filter(|p| section(p.name) == s) {
            let (a, b) = (shown(p, (p.get)(&paper)), shown(p, (p.get)(&ours)));
            row(p.name, p.kind, p.unit, allowed(p), a, b, p.doc);
        }
    }
    out.push_str("\nBeyond each key's own bounds:\n\n");
    for (id, says) in RELATIONS {
        out.push_str(&format!("- `{}` {says}\n", id.name()));
    }
    out.push_str(
        "- `limits.workspace_max` must be above `limits.workspace_min` on every axis\n\
         - `robot.upper_torque`, `robot.upper_force` must be at or above their lower thresholds\n\
         - `[robot.load]` needs `mass`, and a body's inertia within 0.3 m of the flange\n\
         - `[image.fan]` needs its geometry keys or `plus` (not both); its span must equal `probe.span`\n",
    );
    out
}
