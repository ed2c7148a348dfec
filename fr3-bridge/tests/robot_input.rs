//! The FR3 state -> core input conversion against the committed URDF (franka-rs model, offline).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::config::FR3_Q_READY;
use contactus_core::types::{Mat3, Vec3};
use contactus_fr3::fr3::{IDENTITY_16, join_pose, robot_input};
use franka::{Model, RobotState};

fn model() -> Model {
    Model::from_urdf(include_str!("../../robot/fr3.urdf")).expect("the committed URDF parses")
}

fn state(q: [f64; 7], dq: [f64; 7]) -> RobotState {
    RobotState { q, dq, time: franka::Duration::from_millis(1234), ..RobotState::default() }
}

#[test]
fn flange_pose_at_the_ready_posture_is_the_known_point() {
    let i = robot_input(&model(), &state(FR3_Q_READY, [0.0; 7]), &IDENTITY_16);
    assert!((i.o_p_e - Vec3::new(0.307, 0.0, 0.590)).norm() < 1e-3, "{:?}", i.o_p_e);
    // The flange points down at the ready posture.
    assert!((i.o_r_e.column(2).into_owned() - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-6);
    assert!((i.t - 1.234).abs() < 1e-12);
}

#[test]
fn the_mount_moves_e_along_the_flange_z_axis_and_the_jacobian_matches_finite_differences() {
    let mount = join_pose(&Vec3::new(0.0, 0.0, 0.1), &Mat3::identity());
    let m = model();
    let q = [0.1, -0.6, 0.2, -2.2, 0.1, 1.7, 0.5];
    let base = robot_input(&m, &state(q, [0.0; 7]), &mount);
    let flange = robot_input(&m, &state(q, [0.0; 7]), &IDENTITY_16);
    let z = flange.o_r_e.column(2).into_owned();
    assert!((base.o_p_e - (flange.o_p_e + z * 0.1)).norm() < 1e-12);
    let h = 1e-7;
    for j in 0..7 {
        let mut qp = q;
        qp[j] += h;
        let p = robot_input(&m, &state(qp, [0.0; 7]), &mount);
        let dp = (p.o_p_e - base.o_p_e) / h;
        let col = base.j_e.fixed_view::<3, 1>(0, j).into_owned();
        assert!((dp - col).norm() < 1e-5, "joint {j}: fd {dp:?} vs jacobian {col:?}");
        // Angular rows: R' R^T ~ [w]x
        let dr = (p.o_r_e - base.o_r_e) / h * base.o_r_e.transpose();
        let w = Vec3::new(dr.m32, dr.m13, dr.m21);
        let wcol = base.j_e.fixed_view::<3, 1>(3, j).into_owned();
        assert!((w - wcol).norm() < 1e-5, "joint {j}: fd {w:?} vs jacobian {wcol:?}");
    }
}

#[test]
fn coriolis_is_zero_at_rest_and_the_wrench_is_passed_through() {
    let mut s = state(FR3_Q_READY, [0.0; 7]);
    s.O_F_ext_hat_K = [1.0, 2.0, -15.0, 0.1, 0.2, 0.3];
    let i = robot_input(&model(), &s, &IDENTITY_16);
    assert!(i.coriolis.norm() < 1e-12);
    assert_eq!(i.o_f_ext.as_slice(), &s.O_F_ext_hat_K);
    let moving = robot_input(&model(), &state(FR3_Q_READY, [0.5; 7]), &IDENTITY_16);
    assert!(moving.coriolis.norm() > 1e-3);
}
