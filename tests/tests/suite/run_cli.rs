//! `contactus run` and `contactus log` without a robot: everything that must fail before any
//! motion fails with a message naming the cause, and a failed run still leaves a readable log.

use std::path::Path;
use std::process::{Command, Output};

fn contactus(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run contactus")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn closed_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

#[test]
fn an_unknown_configuration_key_is_a_usage_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.toml"), "[law]\nstifness = [1, 1, 1, 1, 1, 1]\n").unwrap();
    let o = contactus(
        &["run", "--robot", "127.0.0.1", "--probe", "igtl://127.0.0.1", "--config", "c.toml"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("law.stifness: unknown key"), "{}", stderr(&o));
}

#[test]
fn an_out_of_range_value_is_a_usage_error_naming_the_key_and_its_range() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.toml"), "[safety]\nforce_max = 0.5\n").unwrap();
    let o = contactus(
        &["run", "--robot", "127.0.0.1", "--probe", "igtl://127.0.0.1", "--config", "c.toml"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("safety.force_max") && e.contains("out of range") && e.contains("1 ..= 1000"), "{e}");
}

#[test]
fn a_bad_probe_or_an_empty_replay_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = contactus(&["run", "--robot", "127.0.0.1", "--probe", "udp://x"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("expected igtl://HOST:PORT or replay:DIR"), "{}", stderr(&o));
    std::fs::create_dir(dir.path().join("empty")).unwrap();
    let o = contactus(&["run", "--robot", "127.0.0.1", "--probe", "replay:empty"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no .pgm or .png files"), "{}", stderr(&o));
}

#[test]
fn a_robot_that_cannot_be_reached_fails_cleanly_and_the_log_is_still_readable() {
    let dir = tempfile::tempdir().unwrap();
    let robot = format!("127.0.0.1:{}", closed_port());
    let probe = format!("igtl://127.0.0.1:{}", closed_port());
    let o = contactus(
        &["run", "--robot", &robot, "--probe", &probe, "--realtime", "ignore", "--log", "fail.mcap"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("error: robot communication"), "{}", stderr(&o));
    let x = contactus(&["log", "export", "fail.mcap", "--csv", "out"], dir.path());
    assert!(x.status.success(), "{}", stderr(&x));
    let events = std::fs::read_to_string(dir.path().join("out/event.csv")).unwrap();
    assert!(events.contains("run failed: robot communication"), "{events}");
}

#[test]
fn exporting_a_file_that_is_not_mcap_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("x.mcap"), b"not an mcap file").unwrap();
    let o = contactus(&["log", "export", "x.mcap", "--csv", "out"], dir.path());
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not a readable MCAP file"), "{}", stderr(&o));
}

#[test]
fn a_truncated_log_exports_what_it_holds_and_says_where_reading_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let robot = format!("127.0.0.1:{}", closed_port());
    let o = contactus(&["run", "--robot", &robot, "--probe", "replay:.", "--log", "f.mcap"], dir.path());
    assert_eq!(o.status.code(), Some(2), "no frames in the directory: {}", stderr(&o));
    let probe = format!("igtl://127.0.0.1:{}", closed_port());
    let o = contactus(
        &["run", "--robot", &robot, "--probe", &probe, "--realtime", "ignore", "--log", "f.mcap"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(1));
    let bytes = std::fs::read(dir.path().join("f.mcap")).unwrap();
    std::fs::write(dir.path().join("t.mcap"), &bytes[..bytes.len() - 40]).unwrap();
    let x = contactus(&["log", "export", "t.mcap", "--csv", "out"], dir.path());
    assert_eq!(x.status.code(), Some(1));
    assert!(stderr(&x).contains("reading stopped early"), "{}", stderr(&x));
    assert!(dir.path().join("out/event.csv").is_file());
}

#[test]
fn a_printed_configuration_with_task_and_load_sections_loads_back_to_the_same_configuration() {
    // GIVEN a file that sets [task] and [robot.load] (sections an earlier printer dropped or
    // moved) beside a preset and a core key
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("lab.toml"),
        "preset = \"contactus\"\n[law]\nforce_target = 12.0\n[task]\nsurface_origin = [0.55, 0.0, 0.52]\n\
         [robot.load]\nmass = 0.4\ncom = [0.0, 0.0, 0.06]\n",
    )
    .unwrap();
    // WHEN `run --print-config --config` prints it, and the printout is printed in turn
    let print = |name: &str| {
        let o = contactus(&["run", "--print-config", "--config", name], dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8(o.stdout).unwrap()
    };
    let text = print("lab.toml");
    std::fs::write(dir.path().join("printed.toml"), &text).unwrap();
    // THEN both load to the same configuration, and printing the printout changes nothing
    let load = |name: &str| contactus::config::load(Some(&dir.path().join(name))).unwrap();
    let (given, printed) = (load("lab.toml"), load("printed.toml"));
    assert_eq!(printed, given);
    assert_eq!(given.task.surface_origin, Some([0.55, 0.0, 0.52]));
    assert_eq!(given.robot.load.map(|l| l.mass), Some(0.4));
    assert_eq!(print("printed.toml"), text);
}

#[test]
fn a_wrist_torque_bound_of_87_nm_is_a_usage_error_naming_safety_tau_max() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.toml"), "[safety]\ntau_max = [87, 87, 87, 87, 87, 87, 87]\n").unwrap();
    let o = contactus(&["run", "--print-config", "--config", "c.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("safety.tau_max: value out of range: element 5 of 7 is 87"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_printed_default_configuration_is_a_valid_configuration_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = contactus(&["run", "--print-config"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("[law]") && text.contains("stiffness = [1500.0"), "{text}");
    std::fs::write(dir.path().join("d.toml"), &text).unwrap();
    // It parses: the run gets as far as connecting to the (absent) robot.
    let robot = format!("127.0.0.1:{}", closed_port());
    let args = [
        "run",
        "--robot",
        &robot,
        "--probe",
        "igtl://127.0.0.1",
        "--config",
        "d.toml",
        "--realtime",
        "ignore",
    ];
    let o = contactus(&args, dir.path());
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("error: robot communication"), "{}", stderr(&o));
}
