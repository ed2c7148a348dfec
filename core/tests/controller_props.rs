//! Property: whatever the robot sends (random values, NaN or infinity anywhere, time jumps),
//! the controller's torque is finite, within the per-joint limits and within the rate limit.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and example code: a failure panics

use contactus_core::controller::{Reference, RobotInput};
use contactus_core::record::{Localization, Measurement};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use contactus_core::{Controller, Params};
use proptest::prelude::*;

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => -2.0f64..2.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => -1e9f64..1e9,
    ]
}

#[derive(Debug, Clone)]
struct Cycle {
    vals: Vec<f64>,
    dt: f64,
    frame: Option<(bool, f64)>,
}

fn cycle() -> impl Strategy<Value = Cycle> {
    (
        proptest::collection::vec(value(), 91),
        prop_oneof![10 => Just(1e-3), 1 => -1.0f64..1.0],
        proptest::option::weighted(0.1, (any::<bool>(), -1.0f64..1.0)),
    )
        .prop_map(|(vals, dt, frame)| Cycle { vals, dt, frame })
}

fn input(c: &Cycle, t: f64) -> RobotInput {
    let v = &c.vals;
    RobotInput {
        t,
        q: Vec7::from_column_slice(&v[0..7]),
        dq: Vec7::from_column_slice(&v[7..14]),
        o_p_e: Vec3::from_column_slice(&v[14..17]),
        o_r_e: nalgebra::Rotation3::new(Vec3::from_column_slice(&v[17..20])).into_inner()
            + Mat3::from_column_slice(&v[20..29]) * 0.0,
        j_e: Jac::from_column_slice(&v[29..71]),
        o_f_ext: Vec6::from_column_slice(&v[71..77]) * 10.0,
        coriolis: Vec7::from_column_slice(&v[77..84]),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    #[test]
    fn torques_stay_finite_bounded_and_rate_limited(cycles in proptest::collection::vec(cycle(), 1..200)) {
        let params = Params::paper();
        let mut ctrl: Controller<16> = Controller::new(&params).unwrap();
        for k in 0..16 {
            ctrl.surface_mut().push([0.01 * (k % 4) as f64, 0.01 * (k / 4) as f64, 0.0]).unwrap();
        }
        let reference = Reference::hold(Vec3::new(0.3, 0.0, 0.4), Mat3::identity());
        let mut t = 0.0;
        let mut prev = Vec7::zeros();
        for c in &cycles {
            t += c.dt;
            if let Some((contact, theta)) = c.frame {
                ctrl.accept(&Measurement {
                    t,
                    seq: 0,
                    peak: 1e4,
                    contact,
                    loc: contact.then_some(Localization { a: 1.0, b: 60.0, residual: 0.0, valid: 90, theta }),
                });
            }
            let out = ctrl.step(&input(c, t), &reference);
            for j in 0..7 {
                prop_assert!(out.tau[j].is_finite());
                prop_assert!(out.tau[j].abs() <= params.safety.tau_max[j]);
                prop_assert!((out.tau[j] - prev[j]).abs() <= params.safety.dtau_max + 1e-12);
            }
            if c.vals[..84].iter().any(|v| !v.is_finite()) {
                prop_assert!(out.diag.fault.is_some(), "a non-finite input is a fault");
            }
            prev = out.tau;
        }
    }
}
