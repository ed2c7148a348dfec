//! `RobotInput::to_array` / `from_array`: the exact layout the run log's input records use.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure panics

use contactus_core::controller::{ROBOT_INPUT_LEN, RobotInput};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};
use rand::{Rng, SeedableRng};

#[test]
fn the_array_has_the_documented_layout_and_round_trips_every_bit() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for _ in 0..200 {
        // Any bit pattern, NaN payloads and infinities included.
        let mut a = [0.0; ROBOT_INPUT_LEN];
        for v in &mut a {
            *v = f64::from_bits(rng.random());
        }
        let x = RobotInput::from_array(&a);
        let back = x.to_array();
        assert!(a.iter().zip(&back).all(|(p, q)| p.to_bits() == q.to_bits()));
        // Layout, checked field by field against nalgebra's own indexing.
        let idx = |k: usize| a[k].to_bits();
        assert_eq!(x.t.to_bits(), idx(0));
        assert_eq!(x.q[6].to_bits(), idx(7));
        assert_eq!(x.dq[0].to_bits(), idx(8));
        assert_eq!(x.o_p_e.z.to_bits(), idx(17));
        assert_eq!(x.o_r_e[(1, 0)].to_bits(), idx(19), "column-major");
        assert_eq!(x.o_r_e[(0, 1)].to_bits(), idx(21), "column-major");
        assert_eq!(x.j_e[(5, 0)].to_bits(), idx(27 + 5));
        assert_eq!(x.j_e[(0, 1)].to_bits(), idx(27 + 6));
        assert_eq!(x.j_e[(5, 6)].to_bits(), idx(27 + 41));
        assert_eq!(x.o_f_ext[5].to_bits(), idx(69 + 5));
        assert_eq!(x.coriolis[6].to_bits(), idx(81));
    }
    let x = RobotInput {
        t: 1.5,
        q: Vec7::from_element(0.1),
        dq: Vec7::zeros(),
        o_p_e: Vec3::new(0.4, 0.0, 0.5),
        o_r_e: Mat3::identity(),
        j_e: Jac::from_fn(|r, c| (r * 7 + c) as f64),
        o_f_ext: Vec6::from_element(-2.0),
        coriolis: Vec7::from_element(0.25),
    };
    assert_eq!(RobotInput::from_array(&x.to_array()), x);
}
