//! The loader's tests: presets, overrides, every section, errors naming their key, the
//! printed configuration loading back to itself, bounded reads.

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
    let c =
        p("[image]\nmu_c = 3000\n[law]\nmode = \"baseline\"\nstiffness = [1000, 1000, 1000, 50, 50, 50]\n")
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
    let e = p("[limits]\nworkspace_min = [0.5, 0.0, 0.1]\nworkspace_max = [0.4, 0.6, 1.0]\n").unwrap_err();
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
