//! The FR3 model terms the simulator builds its robot input and its dynamics from, as one side
//! of the side-by-side harness `tools/perf/run.sh`: writes them on random joint states for the
//! Pinocchio reference (`tools/perf/model_pinocchio.py`), and times each term.
//!
//! ```text
//! perf_model write OUT COUNT    # COUNT random joint states and our terms at each
//! perf_model run CALLS          # each term CALLS times over 256 random states; JSON out
//! ```
//!
//! The terms are `contactus_sim::arm::SimArm`'s with its default parameters (franka-rs 0.4
//! `Model::from_urdf` over `robot/fr3.urdf`, the probe payload `Payload::probe()`, E at the
//! flange, `F_T_EE = I`):
//! - `pose`: `O_T_E`, the pose of E in O (`SimArm::pose_at`: the robot input's `o_p_e`,
//!   `o_r_e`);
//! - `jacobian`: `J_E`, the zero Jacobian of E, 6x7, linear rows first (`SimArm::jacobian_at`:
//!   the robot input's `j_e`);
//! - `coriolis`: `C(q, dq) dq`, N m (`SimArm::coriolis_at`: the robot input's `coriolis`);
//! - `mass`: `M(q)`, the rigid bodies' and the payload's, kg m^2 (franka-rs `mass_q`; the
//!   simulator integrates `M + diag(armature)`, the armature written beside it);
//! - `gravity`: `g(q)` with the payload, Earth's gravity `(0, 0, -9.81)` m/s^2 (franka-rs
//!   `gravity_q`; the FR3 compensates gravity itself, so neither the simulator nor the law uses
//!   it).
//!
//! `OUT` receives `model.json` (the payload, armature, `F_T_EE`, gravity and the URDF's path)
//! and, as NumPy `.npy` (C order, f64): `q`, `dq` `(COUNT, 7)` rad, rad/s; `pose` `(COUNT, 4,
//! 4)` (row index first: `pose[k, r, c]`); `jacobian` `(COUNT, 6, 7)`; `mass` `(COUNT, 7, 7)`;
//! `coriolis`, `gravity` `(COUNT, 7)`.
//!
//! Joint states: `q` uniform within the FR3's joint limits (`bench_inputs::Q_MIN..Q_MAX`),
//! `dq` uniform in +-1 rad/s, seeded.
//!
//! `run` prints one JSON object, `{"pose": {"median_ns", "calls"}, ...}`: each call of each
//! term timed alone with the monotonic clock (the clock's overhead included), over the states
//! cycled, a tenth of the calls as warm-up.

use std::hint::black_box;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use contactus_core::config::FR3_Q_READY;
use contactus_lab::bench_inputs::{self, Q_MAX, Q_MIN, Rng};
use contactus_lab::npy;
use contactus_sim::arm::{ArmParams, IDENTITY_16, SimArm};
use franka::model::DEFAULT_GRAVITY_EARTH;
use rand::Rng as _;

/// The simulator's arm with its default parameters.
fn arm() -> Result<SimArm, String> {
    SimArm::new(ArmParams::default(), FR3_Q_READY).map_err(|e| e.to_string())
}

fn states(rng: &mut Rng, count: usize) -> Vec<([f64; 7], [f64; 7])> {
    (0..count)
        .map(|_| {
            let q = std::array::from_fn(|i| rng.random_range(Q_MIN[i]..Q_MAX[i]));
            let dq = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            (q, dq)
        })
        .collect()
}

/// Our five terms at one state, each as a row-major (C order) list.
struct Terms {
    pose: [f64; 16],
    jacobian: [f64; 42],
    mass: [f64; 49],
    coriolis: [f64; 7],
    gravity: [f64; 7],
}

/// The transpose of a column-major `rows x cols` matrix, i.e. its row-major list.
fn row_major<const N: usize>(col_major: &[f64], rows: usize, cols: usize) -> [f64; N] {
    std::array::from_fn(|k| col_major.get((k % cols) * rows + k / cols).copied().unwrap_or(f64::NAN))
}

fn terms(a: &SimArm, q: &[f64; 7], dq: &[f64; 7]) -> Terms {
    let (p, r) = a.pose_at(q);
    let mut pose = [0.0; 16];
    for i in 0..3 {
        for j in 0..3 {
            pose[4 * i + j] = r[(i, j)];
        }
        pose[4 * i + 3] = p[i];
    }
    pose[15] = 1.0;
    let pl = &a.params().payload;
    Terms {
        pose,
        jacobian: row_major(a.jacobian_at(q).as_slice(), 6, 7),
        mass: row_major(&a.model().mass_q(q, &pl.inertia, pl.mass, &pl.f_x_c), 7, 7),
        coriolis: a.coriolis_at(q, dq).into(),
        gravity: a.model().gravity_q(q, pl.mass, &pl.f_x_c, &DEFAULT_GRAVITY_EARTH),
    }
}

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("[{}]", items.join(", "))
}

fn write(out: &Path, count: usize) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let a = arm()?;
    let mut rng = bench_inputs::rng(11);
    let st = states(&mut rng, count);
    let (mut q, mut dq, mut pose, mut jac, mut mass, mut cor, mut grav) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for (qk, dqk) in &st {
        let t = terms(&a, qk, dqk);
        q.extend_from_slice(qk);
        dq.extend_from_slice(dqk);
        pose.extend_from_slice(&t.pose);
        jac.extend_from_slice(&t.jacobian);
        mass.extend_from_slice(&t.mass);
        cor.extend_from_slice(&t.coriolis);
        grav.extend_from_slice(&t.gravity);
    }
    let file = |name: &str| out.join(format!("{name}.npy"));
    npy::write(&file("q"), &[count, 7], &q)?;
    npy::write(&file("dq"), &[count, 7], &dq)?;
    npy::write(&file("pose"), &[count, 4, 4], &pose)?;
    npy::write(&file("jacobian"), &[count, 6, 7], &jac)?;
    npy::write(&file("mass"), &[count, 7, 7], &mass)?;
    npy::write(&file("coriolis"), &[count, 7], &cor)?;
    npy::write(&file("gravity"), &[count, 7], &grav)?;
    let p = a.params();
    let json = format!(
        "{{\"urdf\": \"robot/fr3.urdf\", \"flange_link\": \"link8\", \"payload\": {{\"mass\": {:e}, \"f_x_c\": {}, \"inertia_col_major\": {}}}, \"armature\": {}, \"f_t_ee_col_major\": {}, \"gravity\": {}}}\n",
        p.payload.mass,
        list(&p.payload.f_x_c),
        list(&p.payload.inertia),
        list(&p.armature),
        list(&p.mount.f_t_ee),
        list(&DEFAULT_GRAVITY_EARTH)
    );
    if p.mount.f_t_ee != IDENTITY_16 {
        return Err(
            "the simulator's default mount is no longer E = flange: model_pinocchio.py assumes it".into()
        );
    }
    let path = out.join("model.json");
    std::fs::write(&path, json).map_err(|e| format!("{}: {e}", path.display()))
}

/// Median of `calls` timed calls of `f(state)` over `st` cycled, after a tenth as warm-up.
fn time<R>(st: &[([f64; 7], [f64; 7])], calls: usize, mut f: impl FnMut(&[f64; 7], &[f64; 7]) -> R) -> u64 {
    let n = st.len().max(1);
    let warm = (calls / 10).max(1);
    let mut samples = Vec::with_capacity(calls);
    for i in 0..warm + calls {
        let Some((q, dq)) = st.get(i % n) else { break };
        let t0 = Instant::now();
        black_box(f(black_box(q), black_box(dq)));
        let ns = t0.elapsed().as_nanos() as u64;
        if i >= warm {
            samples.push(ns);
        }
    }
    samples.sort_unstable();
    samples.get(samples.len() / 2).copied().unwrap_or(0)
}

fn run(calls: usize) -> Result<(), String> {
    let a = arm()?;
    let st = states(&mut bench_inputs::rng(12), 256);
    let pl = a.params().payload;
    let m = a.model();
    let items = [
        ("pose", time(&st, calls, |q, _| a.pose_at(q))),
        ("jacobian", time(&st, calls, |q, _| a.jacobian_at(q))),
        ("mass", time(&st, calls, |q, _| m.mass_q(q, &pl.inertia, pl.mass, &pl.f_x_c))),
        ("coriolis", time(&st, calls, |q, dq| a.coriolis_at(q, dq))),
        ("gravity", time(&st, calls, |q, _| m.gravity_q(q, pl.mass, &pl.f_x_c, &DEFAULT_GRAVITY_EARTH))),
    ];
    let body: Vec<String> =
        items.iter().map(|(k, ns)| format!("\"{k}\": {{\"median_ns\": {ns}, \"calls\": {calls}}}")).collect();
    println!("{{{}}}", body.join(", "));
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).map(String::as_str);
    let number = |i: usize| arg(i).and_then(|s| s.parse::<usize>().ok()).filter(|&n| n > 0);
    let result = match (arg(1), arg(2), number(3)) {
        (Some("write"), Some(out), Some(count)) => write(Path::new(out), count),
        (Some("run"), _, _) if number(2).is_some() => run(number(2).unwrap_or(1)),
        _ => Err("usage: perf_model write OUT COUNT | perf_model run CALLS".into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
