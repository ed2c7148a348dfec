//! Must not compile against a core built without `internals`: `Controller::step` is private
//! outside the crate (error E0624). Checked by tools/visibility/check.sh.
#![no_std]

use contactus_core::controller::{Controller, Reference, RobotInput};
use contactus_core::types::{Jac, Mat3, Vec3, Vec6, Vec7};

pub fn step_directly(c: &mut Controller, input: &RobotInput) -> Vec7 {
    let reference = Reference::hold(Vec3::new(0.4, 0.0, 0.2), Mat3::identity());
    let _ = (Jac::zeros(), Vec6::zeros());
    c.step(input, &reference).tau
}
