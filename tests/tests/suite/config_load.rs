//! The run configuration's loader through its public API: presets, overrides, every
//! section, errors naming their key, the FR3's joint limits, bounded reads.

use std::path::Path;

use contactus::config::*;
use contactus_core::Params;
use contactus_core::config::{Mode, PARAMS};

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
