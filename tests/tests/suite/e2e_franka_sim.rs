//! End-to-end: `contactus run` against real peers — franka-sim (PyPI 1.1.7, an FCI v10 server
//! over MuJoCo) as the robot, with the committed scene `fixtures/franka-sim/fr3_probe_scene.xml`,
//! and a pyigtl OpenIGTLink server streaming the fixture frames (`tools/e2e_probe_serve.py`).
//!
//! Needs `./.venv` from `tools/venv.sh`. Without it every test prints a loud `SKIP:` and
//! passes, unless `CONTACTUS_REQUIRE_FRANKA_SIM=1`, which turns the skip into a failure.
//!
//! franka-sim runs in wall-clock time at about 0.85x real time on a loaded 2-core machine, so
//! the assertions are the ones that must hold whatever the load: the run completes, faults are
//! detected and handled, limits are never exceeded, the log is complete and readable. Rate
//! thresholds are wide. franka-sim runs with `--enforce-motion-limits`, so a command outside the
//! FCI's torque range or rate would abort the motion as on a real FR3. Every process a test starts is stopped by its id in a `Drop` guard,
//! also when the test fails. Scenarios run one at a time (a lock), each with its own ports.

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use contactus_tests::Csv;

static SERIAL: Mutex<()> = Mutex::new(());

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

/// The venv's franka-sim and python, or a loud skip (a failure when required).
fn peers() -> Option<(PathBuf, PathBuf)> {
    let venv = root().join(".venv/bin");
    let (server, python) = (venv.join("run-franka-sim-server"), venv.join("python"));
    if server.is_file() && python.is_file() {
        return Some((server, python));
    }
    let msg = format!(
        "SKIP: franka-sim end-to-end tests: {} not found (run tools/venv.sh to create ./.venv with franka-sim and pyigtl)",
        server.display()
    );
    if std::env::var("CONTACTUS_REQUIRE_FRANKA_SIM").as_deref() == Ok("1") {
        panic!("{msg}; CONTACTUS_REQUIRE_FRANKA_SIM=1 makes this a failure");
    }
    eprintln!(
        "\n!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!\n{msg}\n!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!\n"
    );
    None
}

fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

/// A child process stopped by its pid on drop: SIGINT, up to 3 s, then SIGKILL.
struct Proc {
    name: &'static str,
    child: Child,
    output: Arc<Mutex<String>>,
}

impl Proc {
    fn spawn(name: &'static str, mut cmd: Command) -> Proc {
        cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
        let mut child = cmd.spawn().unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        let output = Arc::new(Mutex::new(String::new()));
        for stream in [
            child.stdout.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child.stderr.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            let out = Arc::clone(&output);
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    let mut o = out.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    o.push_str(&line);
                    o.push('\n');
                }
            });
        }
        Proc { name, child, output }
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn text(&self) -> String {
        self.output.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone()
    }

    fn wait_for_output(&self, needle: &str, timeout: Duration) {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if self.text().contains(needle) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("{}: no `{needle}` within {timeout:?}; output:\n{}", self.name, self.text());
    }

    fn signal(&self, sig: &str) {
        let _ = Command::new("kill").args([sig, &self.pid().to_string()]).status();
    }

    fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + timeout;
        loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.signal("-INT");
            if self.wait_timeout(Duration::from_secs(3)).is_none() {
                let _ = self.child.kill();
                let _ = self.child.wait();
            }
        }
    }
}

struct Peers {
    _lock: MutexGuard<'static, ()>,
    robot: Proc,
    robot_port: u16,
    probe: Option<Proc>,
    probe_port: u16,
    dir: tempfile::TempDir,
}

/// Starts franka-sim with the committed scene and the probe server with `probe_args`.
fn start(probe_args: &[&str]) -> Option<Peers> {
    let lock = SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let (server, python) = peers()?;
    let robot_port = free_port();
    let mut cmd = Command::new("setsid");
    cmd.arg("env")
        .arg("--default-signal=INT")
        .arg(&server)
        .arg("--no-gripper")
        // Abort on commands that break the FCI limits (torque range, 1000 N m/s), like the real
        // robot; packet-loss enforcement stays off (it depends on the machine's load).
        .arg("--enforce-motion-limits")
        .arg("--port")
        .arg(robot_port.to_string());
    cmd.env("FR3_MJCF", root().join("fixtures/franka-sim/fr3_probe_scene.xml")).current_dir(root());
    let robot = Proc::spawn("franka-sim", cmd);
    let probe_port = free_port();
    let probe = if probe_args.is_empty() {
        None
    } else {
        let mut cmd = Command::new(&python);
        cmd.arg(root().join("tools/e2e_probe_serve.py")).arg("--port").arg(probe_port.to_string());
        cmd.args(probe_args).current_dir(root());
        Some(Proc::spawn("probe server", cmd))
    };
    robot.wait_for_output("Server ready for new client connection", Duration::from_secs(60));
    if let Some(p) = &probe {
        p.wait_for_output("serving on", Duration::from_secs(30));
    }
    let dir = tempfile::tempdir().expect("tempdir");
    Some(Peers { _lock: lock, robot, robot_port, probe, probe_port, dir })
}

impl Peers {
    fn log(&self) -> PathBuf {
        self.dir.path().join("run.mcap")
    }

    fn contactus(&self, duration: f64, probe: Option<&str>) -> Command {
        self.contactus_with(duration, probe, &root().join("fixtures/franka-sim/e2e.toml"))
    }

    fn contactus_with(&self, duration: f64, probe: Option<&str>, config: &Path) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"));
        let probe = probe.map_or(format!("igtl://127.0.0.1:{}", self.probe_port), str::to_string);
        c.args(["run", "--robot", &format!("127.0.0.1:{}", self.robot_port), "--probe", &probe]);
        c.arg("--config").arg(config);
        c.args(["--realtime", "ignore", "--duration", &duration.to_string()]);
        c.arg("--log").arg(self.log());
        c.current_dir(root());
        c
    }

    /// Runs `contactus run` to its end (at most `limit`).
    fn run(&self, duration: f64, probe: Option<&str>, limit: Duration) -> (ExitStatus, String) {
        let mut p = Proc::spawn("contactus", self.contactus(duration, probe));
        let status = p
            .wait_timeout(limit)
            .unwrap_or_else(|| panic!("contactus did not end within {limit:?}:\n{}", p.text()));
        std::thread::sleep(Duration::from_millis(100)); // let the reader threads drain
        (status, p.text())
    }

    fn export(&self) -> Export {
        let out = self.dir.path().join("csv");
        let o = Command::new(env!("CARGO_BIN_EXE_contactus-under-test"))
            .args(["log", "export"])
            .arg(self.log())
            .arg("--csv")
            .arg(&out)
            .output()
            .expect("contactus log export");
        assert!(o.status.success(), "log export failed: {}", String::from_utf8_lossy(&o.stderr));
        Export {
            cycle: Csv::read(&out.join("cycle.csv")),
            measurement: Csv::read(&out.join("measurement.csv")),
            event: Csv::read(&out.join("event.csv")),
        }
    }
}

struct Export {
    cycle: Csv,
    measurement: Csv,
    event: Csv,
}

impl Export {
    fn events(&self) -> String {
        self.event.col("message").join("\n")
    }

    /// Torques never exceed the FR3 bounds and never change faster than 1 N m per cycle.
    fn assert_torques_within_limits_and_rate(&self) {
        let tau_max = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
        let mut prev: Option<Vec<f64>> = None;
        for (j, max) in tau_max.iter().enumerate() {
            for (i, t) in self.cycle.f64s(&format!("tau_{j}")).iter().enumerate() {
                assert!(t.is_finite() && t.abs() <= max + 1e-9, "cycle row {i}: tau_{j} = {t}");
            }
        }
        let taus: Vec<Vec<f64>> = (0..7).map(|j| self.cycle.f64s(&format!("tau_{j}"))).collect();
        for i in 0..self.cycle.rows.len() {
            let now: Vec<f64> = taus.iter().map(|c| c[i]).collect();
            if let Some(p) = &prev {
                for j in 0..7 {
                    assert!(
                        (now[j] - p[j]).abs() <= 1.0 + 1e-9,
                        "row {i}: joint {j} torque step {} -> {}",
                        p[j],
                        now[j]
                    );
                }
            }
            prev = Some(now);
        }
    }

    /// Every cycle is logged, in order (decimation 1 in the e2e configuration).
    fn assert_cycles_complete(&self, expected: u64) {
        let cycles = self.cycle.f64s("cycle");
        assert_eq!(cycles.len() as u64, expected, "cycle records vs cycles run");
        for (i, c) in cycles.iter().enumerate() {
            assert_eq!(*c as usize, i + 1, "cycle records out of order at row {i}");
        }
    }
}

fn summary_value(out: &str, key: &str) -> f64 {
    let line =
        out.lines().find(|l| l.starts_with("run: ")).unwrap_or_else(|| panic!("no summary line in:\n{out}"));
    let rest = &line[line.find(key).unwrap_or_else(|| panic!("no `{key}` in {line}")) + key.len()..];
    rest.trim_start()
        .split([' ', ','])
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("bad `{key}` in {line}"))
}

fn dedup(v: &[bool]) -> Vec<bool> {
    let mut out: Vec<bool> = Vec::new();
    for &b in v {
        if out.last() != Some(&b) {
            out.push(b);
        }
    }
    out
}

#[test]
fn a_hold_run_logs_every_cycle_and_follows_the_contact_states_of_the_frames() {
    let Some(p) = start(&["--rate", "9"]) else { return };
    let (status, out) = p.run(4.0, None, Duration::from_secs(30));
    assert!(status.success(), "contactus failed:\n{out}");
    let cycles = summary_value(&out, "cycles");
    let rate = summary_value(&out, "loop rate");
    let success = summary_value(&out, "last");
    let min_success = summary_value(&out, "min");
    eprintln!(
        "hold: {cycles} cycles, loop rate {rate} Hz, control_command_success_rate min {min_success} last {success}"
    );
    // The duration is robot time; a cycle whose command came late advances it by 2 ms or more.
    assert!(summary_value(&out, "robot time") >= 4.0, "{out}");
    assert!(cycles >= 3000.0, "a 4 s (robot time) run has about 4000 cycles, got {cycles}");
    assert!(rate > 300.0, "loop rate {rate} Hz");
    let log = p.export();
    log.assert_cycles_complete(cycles as u64);
    log.assert_torques_within_limits_and_rate();
    // The stream is stale until the first frame, then follows the frames: f000-f005 out of
    // contact, f006-f017 in contact, repeating (2 s per period at 9 Hz).
    let contact = dedup(&log.cycle.bools("contact"));
    assert_eq!(contact.first(), Some(&false), "starts out of contact");
    assert!(contact.len() >= 3, "contact-state sequence {contact:?}: expected false, true, false ...");
    let m = log.measurement.bools("contact");
    assert!(m.len() >= 25, "{} measurements in 4 s at 9 Hz", m.len());
    // Frame n of the stream is f(n mod 18); the processor numbers the frames it saw, so with
    // no frame dropped by the client (`lost 0`) the numbers are the stream's.
    if summary_value(&out, "lost") == 0.0 {
        let seq = log.measurement.f64s("seq");
        for (i, (&c, s)) in m.iter().zip(&seq).enumerate() {
            assert_eq!(c, (*s as u64) % 18 >= 6, "measurement {i} (seq {s})");
        }
    }
    assert!(m.contains(&true) && m.contains(&false), "both kinds of frame were measured");
    assert!(
        log.cycle.bools("stale").iter().skip(1000).all(|s| !s),
        "a steady 9 Hz stream is never stale after 1 s"
    );
    // Closed loop through franka-sim's MuJoCo arm: the contact point stays at the start pose
    // (the arc angle moves it by a few mm, the law moves E to compensate), which needs the
    // model pose, the Jacobian and the mount to agree with the simulated arm.
    let norm = |prefix: &str| -> Vec<f64> {
        let c: Vec<Vec<f64>> = (0..3).map(|i| log.cycle.f64s(&format!("{prefix}_{i}"))).collect();
        (0..c[0].len()).map(|k| (c[0][k].powi(2) + c[1][k].powi(2) + c[2][k].powi(2)).sqrt()).collect()
    };
    let (xp, xr) = (norm("x_p"), norm("x_r"));
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    assert!(worst(&xp) < 0.010, "position error of the contact point up to {} m", worst(&xp));
    assert!(worst(&xr) < 0.05, "orientation error up to {} rad", worst(&xr));
    assert!(log.events().contains("run ended"), "events:\n{}", log.events());
    assert!(p.robot.text().contains("Robot state initialized"));
}

#[test]
fn a_probe_stream_that_stops_mid_run_is_reported_stale_and_torques_stay_within_limits() {
    let Some(p) = start(&["--rate", "9", "--stop-after", "1.5"]) else { return };
    let (status, out) = p.run(4.0, None, Duration::from_secs(30));
    assert!(status.success(), "a stale stream is a documented fallback, not a failure:\n{out}");
    let log = p.export();
    log.assert_cycles_complete(summary_value(&out, "cycles") as u64);
    log.assert_torques_within_limits_and_rate();
    let stale = log.cycle.bools("stale");
    let fresh_then_stale = dedup(&stale);
    assert!(
        fresh_then_stale.ends_with(&[false, true]),
        "stale sequence {fresh_then_stale:?}: fresh, then stale"
    );
    let contact = log.cycle.bools("contact");
    assert!(stale.iter().zip(&contact).all(|(s, c)| !(*s && *c)), "contact is reported false while stale");
    let last = stale.len() - 1;
    assert!(stale[last], "the end of the run is stale");
    assert!(
        log.events().contains("disconnected") || log.events().contains("idle"),
        "events:\n{}",
        log.events()
    );
}

#[test]
fn a_corrupt_message_is_rejected_counted_and_the_run_continues() {
    let Some(p) = start(&["--rate", "9", "--corrupt-at", "5"]) else { return };
    let (status, out) = p.run(3.0, None, Duration::from_secs(30));
    assert!(status.success(), "contactus failed:\n{out}");
    assert_eq!(summary_value(&out, "rejected"), 1.0, "{out}");
    let log = p.export();
    assert!(log.events().contains("message rejected: BadCrc"), "events:\n{}", log.events());
    assert!(
        log.measurement.rows.len() >= 15,
        "frames keep arriving after the corrupt one: {}",
        log.measurement.rows.len()
    );
    assert!(p.probe.as_ref().is_some_and(|s| s.text().contains("sent a corrupt message")));
    log.assert_torques_within_limits_and_rate();
}

#[test]
fn the_robot_server_dying_ends_the_run_with_a_clean_error_within_2_s_and_an_intact_log() {
    let Some(mut p) = start(&["--rate", "9"]) else { return };
    let mut run = Proc::spawn("contactus", p.contactus(30.0, None));
    run.wait_for_output("loop", Duration::from_secs(20)); // a status line: the loop is running
    std::thread::sleep(Duration::from_millis(500));
    let _ = p.robot.child.kill(); // SIGKILL: the server dies without a word
    let killed = Instant::now();
    let status = run.wait_timeout(Duration::from_secs(10)).expect("contactus ends after the robot died");
    let took = killed.elapsed();
    let _ = p.robot.child.wait();
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert_eq!(status.code(), Some(1), "exit status 1:\n{out}");
    eprintln!("robot died: contactus ended {took:?} later");
    assert!(took < Duration::from_secs(2), "ended {took:?} after the robot died");
    assert!(out.contains("error: robot communication"), "names the cause:\n{out}");
    let log = p.export();
    assert!(log.cycle.rows.len() > 500, "cycles before the robot died are in the log");
    assert!(log.events().contains("run failed: robot communication"), "events:\n{}", log.events());
    log.assert_torques_within_limits_and_rate();
    let _ = &mut p;
}

#[test]
fn an_interrupt_ramps_the_torques_to_zero_and_finishes_the_motion_with_replayed_frames() {
    let Some(p) = start(&[]) else { return };
    let frames = format!("replay:{}", root().join("fixtures/franka-sim/frames").display());
    let mut run = Proc::spawn("contactus", p.contactus(30.0, Some(&frames)));
    run.wait_for_output("loop", Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(1500));
    run.signal("-INT");
    let status = run.wait_timeout(Duration::from_secs(10)).expect("contactus ends after Ctrl-C");
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert_eq!(status.code(), Some(130), "Ctrl-C ends the motion and exits 128 + SIGINT:\n{out}");
    assert!(out.contains("stopped by SIGINT"), "{out}");
    let log = p.export();
    log.assert_cycles_complete(summary_value(&out, "cycles") as u64);
    log.assert_torques_within_limits_and_rate();
    let last = log.cycle.rows.len() - 1;
    for j in 0..7 {
        assert_eq!(log.cycle.f64s(&format!("tau_{j}"))[last], 0.0, "joint {j} torque at the end");
    }
    assert!(log.measurement.bools("contact").contains(&true), "replayed frames reached the loop");
}

#[test]
fn the_committed_scene_is_what_its_generator_writes() {
    let Some((_, python)) = peers() else { return };
    let o = Command::new(python)
        .arg(root().join("tools/franka_sim_scene.py"))
        .arg("--check")
        .current_dir(root())
        .output()
        .expect("run the scene generator");
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_start_pose_outside_the_workspace_box_is_refused_before_any_motion() {
    let Some(p) = start(&["--rate", "9"]) else { return };
    let config = p.dir.path().join("narrow.toml");
    let base = std::fs::read_to_string(root().join("fixtures/franka-sim/e2e.toml")).unwrap();
    // franka-sim starts with E at x = 0.554 m.
    std::fs::write(&config, format!("{base}\n[limits]\nworkspace_max = [0.5, 0.6, 1.0]\n")).unwrap();
    let mut run = Proc::spawn("contactus", p.contactus_with(5.0, None, &config));
    let status = run.wait_timeout(Duration::from_secs(30)).expect("contactus ends");
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert_eq!(status.code(), Some(1), "{out}");
    assert!(
        out.contains("limits: the start pose of E") && out.contains("outside the workspace box"),
        "{out}"
    );
    let log = p.export();
    assert!(log.cycle.rows.is_empty(), "no cycle ran");
    assert!(log.events().contains("run failed: limits"), "events:\n{}", log.events());
}

#[test]
fn the_approach_protocol_touches_down_on_the_phantom_and_the_box_stops_the_probe() {
    let Some(p) = start(&["--rate", "9"]) else { return };
    // The scene's phantom top is 5 mm below the probe at the start posture, which is where the
    // protocols put the surface when `task.surface_origin` is unset.
    let phantom_top = 0.4998 + 0.02;
    let mut c = p.contactus(4.0, None);
    c.args(["--task", "approach"]);
    let mut run = Proc::spawn("contactus", c);
    let status = run.wait_timeout(Duration::from_secs(30)).expect("contactus ends");
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert!(status.success(), "{out}");
    let log = p.export();
    log.assert_torques_within_limits_and_rate();
    let z = log.cycle.f64s("o_p_c_2");
    let xz = log.cycle.f64s("x_p_2");
    let last = z.len() - 1;
    eprintln!(
        "approach: contact point z {:.4} -> {:.4} m (phantom top {phantom_top:.4}), x_p z {:.4} m",
        z[0], z[last], xz[last]
    );
    assert!((z[0] - (phantom_top + 0.005)).abs() < 0.001, "starts 5 mm above the phantom: {}", z[0]);
    assert!(
        (z[last] - phantom_top).abs() < 0.0025,
        "the contact point ends on the phantom top {phantom_top} m: {} m",
        z[last]
    );
    assert!(
        xz[last] < -0.001,
        "the desired point is 3 mm into the rigid box, which holds the probe back: x_p z = {}",
        xz[last]
    );
}

#[test]
fn a_health_check_reads_franka_sim_without_moving_it() {
    // franka-sim's O_F_ext_hat_K is always zero, so the wrench check passes trivially; what
    // this shows is that the check reads the real FCI state stream without a motion, and judges
    // its clock. franka-sim runs below real time, so only the reading itself is asserted.
    let Some(p) = start(&[]) else { return };
    let mut c =
        p.contactus(2.0, Some(&format!("replay:{}", root().join("fixtures/franka-sim/frames").display())));
    c.arg("--check");
    let mut run = Proc::spawn("contactus", c);
    let status = run.wait_timeout(Duration::from_secs(30)).expect("the check ends");
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert!(out.contains("health check"), "{out}");
    assert!(out.contains("start checks: state finite"), "{out}");
    let states = out
        .lines()
        .find_map(|l| {
            l.split("read ").nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse::<u64>().ok())
        })
        .unwrap_or(0);
    assert!(states > 1000, "read {states} states in 2 s of robot time:\n{out}");
    assert!(
        status.code() == Some(0) || out.contains("FAIL periods"),
        "a failure can only be franka-sim's clock:\n{out}"
    );
    let log = p.export();
    assert_eq!(log.cycle.rows.len(), 0, "no motion: no cycle records");
}

#[test]
fn the_configured_load_is_set_at_connect_and_read_back_from_the_robot() {
    // franka-sim takes `setLoad` and reports the load in its state: the bridge sets the
    // configured 0.4 kg probe holder, reads it back (refusing a mismatch) and checks the total
    // the robot uses; the health check then runs on the loaded robot.
    let Some(p) = start(&[]) else { return };
    let config = p.dir.path().join("load.toml");
    let base = std::fs::read_to_string(root().join("fixtures/franka-sim/e2e.toml")).unwrap();
    std::fs::write(
        &config,
        format!(
            "{base}\n[robot.load]\nmass = 0.4\ncom = [0.0, 0.0, 0.06]\ninertia = [5e-4, 0.0, 0.0, 0.0, 6e-4, 0.0, 0.0, 0.0, 2e-4]\n"
        ),
    )
    .unwrap();
    let replay = format!("replay:{}", root().join("fixtures/franka-sim/frames").display());
    let mut c = p.contactus_with(1.0, Some(&replay), &config);
    c.arg("--check");
    let mut run = Proc::spawn("contactus", c);
    run.wait_timeout(Duration::from_secs(30)).expect("the check ends");
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert!(out.contains("health check"), "connected and checked with the load set:\n{out}");
    assert!(p.export().events().contains("load set: 0.400 kg"), "{out}");
    // An implausible load is refused before anything is sent (a configuration error, exit 2).
    std::fs::write(&config, format!("{base}\n[robot.load]\nmass = 12.0\n")).unwrap();
    let mut run = Proc::spawn("contactus", p.contactus_with(1.0, Some(&replay), &config));
    let status = run.wait_timeout(Duration::from_secs(30)).expect("contactus ends");
    std::thread::sleep(Duration::from_millis(100));
    let out = run.text();
    assert_eq!(status.code(), Some(2), "{out}");
    assert!(out.contains("robot.load.mass") && out.contains("12 is outside 0 ..= 3 kg"), "{out}");
}
