//! The printed configuration loading back to itself: every preset, a configuration with every
//! section set (each key it gives printed, `leaves`), a PLUS-file fan, the comments beside the
//! keys; each declaration writing what it reads, on that configuration. The loader's other
//! tests use only the public API: `tests/tests/suite/config_load.rs` and
//! `tests/tests/suite/config_declarations.rs`.

use super::*;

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
    let span = contactus_images::plus::read(&dir.path().join("g1.xml")).unwrap().geometry.span();
    let c =
        parse(&format!("[probe]\nspan = {span}\n[image.fan]\nplus = \"g1.xml\"\nlines = 96\n"), dir.path())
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
