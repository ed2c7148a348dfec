//! The run configuration's declarations (`contactus_core::config::PARAMS`, the host's
//! `HOST_PARAMS`): every declared number just outside its bounds and every value of the wrong
//! kind refused naming its key, each core declaration reading the field its key names,
//! the relations between keys, the README's parameter table; and the scan-converted input's
//! `[image.fan]` section.

use std::path::Path;

use contactus::config::*;
use contactus_core::Params;
use contactus_core::config::PARAMS;
use contactus_core::param::{Kind, Param, Value as ParamValue};

fn p(text: &str) -> Result<RunConfig, ConfigError> {
    parse(text, Path::new("."))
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
        (("apex = [319.5, -150.0]", "apex = [319.5, -150.0]\ndepth = 1"), "image.fan.depth", "unknown key"),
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
         `CONTACTUS_UPDATE_README=1 cargo test -p contactus-tests --test suite config_declarations::the_readme` and commit README.md"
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
                *v = if n.is_f64() { serde_json::json!(f64::from(*k) + 0.25) } else { serde_json::json!(*k) };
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
            let spec = PARAMS.iter().find(|p| p.name == name).unwrap_or_else(|| panic!("{name} undeclared"));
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
